//! Errors of the verification crate.

use thiserror::Error;

use crate::predictions::PredictionError;

/// What went wrong while verifying.
#[derive(Debug, Error)]
pub enum VerifyError {
    /// A prediction was asked for outside its conditions.
    #[error("prediction: {0}")]
    Prediction(#[from] PredictionError),
    /// A generated or given case is invalid.
    #[error("invalid case: {0}")]
    Case(String),
    /// The a-priori analysis has no fixed point for this case: it is outside what the
    /// predictions cover (reported as such, never as a pass).
    #[error("not covered a priori: {0}")]
    NotCovered(String),
    /// The loop could not be set up (model file, controller model, FMUs).
    #[error("setup: {0}")]
    Setup(String),
    /// The simulated state became non-finite.
    #[error("closed loop diverged (non-finite state) at t = {t} s")]
    Diverged { t: f64 },
    /// A co-simulation or monolithic run failed.
    #[error("run '{run}': {detail}")]
    Run { run: String, detail: String },
    /// Writing the claims table.
    #[error("writing {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}
