//! nsa-plant
