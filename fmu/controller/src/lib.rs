//! nsa-controller-fmu
