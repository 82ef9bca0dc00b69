//! nsa-control: the controllers of the NSA robot, sampled at T_s with zero-order hold.
//!
//! * [`tsm`]: the terminal sliding mode law of Eq. (13)–(16), re-derived (the printed
//!   Eq. (15)/(28) is kept as `TsmMode::PaperLiteral`);
//! * [`pd`]: the PD baselines (`pd-paper`: the paper's PD straight to the motor; `pd-cascade`:
//!   a PD through the inner loop); [`tuner`]: the optimiser of the "optimised parameters";
//! * [`inner`]: the spring-torque loop the TSM and `pd-cascade` share;
//! * [`aware`]: what `tsm-aware` adds to the TSM, and the encoder count gain;
//! * [`estimator`]: velocities from quantised encoder positions;
//! * [`mod@reference`]: joint sine and Cartesian circle references;
//! * [`model`]: the controller's nominal model of the plant;
//! * [`controller`]: the sampled controller with an explicit compute/commit split.

#![forbid(unsafe_code)]
// Per-joint loops index several parallel arrays by joint number.
#![allow(clippy::needless_range_loop)]

pub mod aware;
pub mod controller;
pub mod error;
pub mod estimator;
pub mod inner;
pub mod model;
pub mod pd;
pub mod reference;
pub mod tsm;
pub mod tuner;

#[cfg(test)]
mod laws_tests;

pub use controller::{
    ControlOutput, Controller, ControllerConfig, ControllerState, Diagnostics, OuterLaw,
    OuterLawSpec, CONTROLLER_STATE_LEN,
};
pub use error::ControlError;
pub use estimator::EstimatorParams;
pub use inner::InnerGains;
pub use model::ControlModel;
pub use pd::PdGains;
pub use reference::{RefSample, Reference, ReferenceSpec};
pub use tsm::{ReachingLaw, TsmMode, TsmParams};
