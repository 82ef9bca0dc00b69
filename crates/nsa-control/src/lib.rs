//! nsa-control
