//! nsa-master
