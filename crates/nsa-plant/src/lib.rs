//! nsa-plant: physics of the compliant robot with nonlinear stiffness actuators (NSA) of
//! "A Trajectory Tracking Control Based on a Terminal Sliding Mode for a Compliant Robot with
//! Nonlinear Stiffness Joints" (Micromachines 2022, 13, 409).
//!
//! One module per concept: [`spring`], [`hysteresis`], [`friction`], [`joint`] (Eq. (1)–(8)),
//! [`cable`], [`kinematics`], [`dynamics`], [`integrate`], [`encoder`], [`params`] (and the
//! real-plant [`mismatch`] factors applied to them) and the [`plant`] that assembles them. Nothing here knows about FMI.

#![forbid(unsafe_code)]
// Per-joint loops index several parallel arrays (state, inputs, outputs) by joint number.
#![allow(clippy::needless_range_loop)]

pub mod cable;
pub mod dynamics;
pub mod encoder;
pub mod error;
pub mod friction;
pub mod hysteresis;
pub mod integrate;
pub mod joint;
pub mod kinematics;
pub mod mismatch;
pub mod params;
pub mod plant;
pub mod spring;

pub use error::PlantError;
pub use mismatch::{apply_mismatch, Mismatch};
pub use params::{PlantParams, RobotParams, SingleJointParams};
pub use plant::{
    EncoderReadings, JointOutputs, Plant, PlantInputs, PlantOutputs, MAX_JOINTS, STATE_PER_JOINT,
};
