//! nsa-experiment
