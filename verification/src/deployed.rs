//! The deployed loop, proved or refuted a priori: rigorous affine-arithmetic reachability of
//! the exact sampled map of the controller and the plant as shipped.
//!
//! * [`affine`]: the affine arithmetic (outward rounded, on [`crate::certify::interval::Num`]).
//! * [`plant`], [`controller`]: the plant's and the controller's arithmetic over `Num`,
//!   operation for operation.
//! * [`single_joint`]: the experiment-1 loop's sample as one generic step.

pub mod affine;
pub mod controller;
pub mod plant;
pub mod single_joint;
