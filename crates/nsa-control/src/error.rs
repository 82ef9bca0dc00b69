//! Typed errors of the control crate.

use nsa_plant::PlantError;
use thiserror::Error;

/// Everything that can go wrong in a controller.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ControlError {
    /// A controller parameter is outside its admissible range.
    #[error("invalid controller parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Dotted name, e.g. `tsm[0].gamma`.
        name: String,
        /// Offending value.
        value: f64,
        /// The admissible range.
        reason: &'static str,
    },
    /// A measurement or time given to the controller is not finite.
    #[error("non-finite controller input `{name}`[{index}] = {value}")]
    NonFiniteInput {
        /// Input name.
        name: &'static str,
        /// Joint index.
        index: usize,
        /// Value.
        value: f64,
    },
    /// The number of joints of two parts disagree.
    #[error("joint count mismatch: {what} has {got} joints, expected {expected}")]
    JointCount {
        /// Which part.
        what: &'static str,
        /// Found.
        got: usize,
        /// Expected.
        expected: usize,
    },
    /// The reference could not be evaluated (e.g. a Cartesian point out of reach).
    #[error("reference at t = {t}: {source}")]
    Reference {
        /// Time.
        t: f64,
        /// Kinematic failure.
        #[source]
        source: PlantError,
    },
    /// The plant model the controller is built on is invalid.
    #[error("controller model: {0}")]
    Model(#[from] PlantError),
    /// The controller computed a non-finite command (the paper-literal law diverging, say).
    #[error("non-finite command for joint {joint} at t = {t}: the control law diverged")]
    Diverged {
        /// Joint.
        joint: usize,
        /// Time.
        t: f64,
    },
}

pub(crate) fn check(
    name: String,
    value: f64,
    ok: bool,
    reason: &'static str,
) -> Result<(), ControlError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            name,
            value,
            reason,
        })
    }
}
