//! Typed errors of the experiment crate.

use nsa_control::ControlError;
use nsa_plant::PlantError;
use thiserror::Error;

/// Errors while loading or running an experiment.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// I/O or parse failure of a file.
    #[error("{path}: {reason}")]
    Load {
        /// File.
        path: String,
        /// Why.
        reason: String,
    },
    /// A value of the experiment file is invalid.
    #[error("{path}: invalid `{name}`: {reason}")]
    Invalid {
        /// File.
        path: String,
        /// Field.
        name: String,
        /// Why.
        reason: String,
    },
    /// Plant construction failed.
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    /// Controller construction failed.
    #[error("controller: {0}")]
    Control(#[from] ControlError),
    /// The requested controller is not in the file.
    #[error("no controller named `{0}` in the experiment")]
    NoController(String),
}
