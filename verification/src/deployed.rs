//! The deployed loop, proved or refuted a priori: rigorous affine-arithmetic reachability of
//! the exact sampled map of the controller and the plant as shipped.
//!
//! * [`affine`]: the affine arithmetic (outward rounded, on [`crate::certify::interval::Num`]).

pub mod affine;
