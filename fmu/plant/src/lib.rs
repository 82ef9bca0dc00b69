//! nsa-plant-fmu
