//! Typed errors of the plant crate.

use thiserror::Error;

/// Everything that can go wrong while building or advancing a plant.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlantError {
    /// A parameter is outside its physical range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Dotted path of the parameter, e.g. `joint1.spring.k1`.
        name: String,
        /// The offending value.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// An input (torque, step size, ...) is NaN or infinite.
    #[error("non-finite input `{name}`[{index}] = {value}")]
    NonFiniteInput {
        /// Name of the input.
        name: &'static str,
        /// Joint index (or 0 for scalars).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The communication step size is not a positive finite number.
    #[error("invalid step size h = {0} (must be finite and > 0)")]
    InvalidStep(f64),
    /// The state vector given to `set_state` has the wrong length or non-finite entries.
    #[error("invalid state vector: {0}")]
    InvalidState(String),
    /// The integration produced a non-finite state (the closed loop diverged).
    #[error("state became non-finite at t = {t} (component {index}): the simulation diverged")]
    Diverged {
        /// Plant time at the start of the failing step.
        t: f64,
        /// Index in the flat state vector.
        index: usize,
    },
    /// The adaptive integrator could not meet its tolerance.
    #[error("adaptive integrator failed at t = {t}: {reason}")]
    Integrator {
        /// Time reached when the integrator gave up.
        t: f64,
        /// Why.
        reason: &'static str,
    },
    /// The mass matrix could not be factorised (should not happen for valid parameters).
    #[error("mass matrix not positive definite at q = {q:?}")]
    SingularMass {
        /// Configuration.
        q: [f64; 3],
    },
    /// Inverse kinematics asked for an unreachable point.
    #[error("point {p:?} is unreachable: {reason}")]
    Unreachable {
        /// The Cartesian target.
        p: [f64; 3],
        /// Why.
        reason: &'static str,
    },
    /// A parameter file could not be read or parsed.
    #[error("cannot load plant parameters from {path}: {reason}")]
    Load {
        /// File path.
        path: String,
        /// Parser or I/O message.
        reason: String,
    },
}

/// Check that `value` is finite and strictly positive.
pub(crate) fn positive(name: &str, value: f64) -> Result<(), PlantError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(PlantError::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// Check that `value` is finite and non-negative.
pub(crate) fn non_negative(name: &str, value: f64) -> Result<(), PlantError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(PlantError::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be finite and >= 0",
        })
    }
}
