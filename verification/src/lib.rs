//! nsa-verification
