//! The safe trait a co-simulation model implements. The model never sees the FMI C API: it
//! holds its parameters, inputs, states and outputs as plain fields, the variable table maps
//! them to value references, and the export layer does all FMI bookkeeping.

use crate::export::serialize::{StateError, StateReader, StateWriter};
use crate::export::table::{ModelInfo, TableBuilder};

/// A failure reported by the model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The step could not be completed but the instance is intact (`fmi2Discard`, state
    /// `stepFailed`; the importer may restore a state and retry).
    #[error("{0}")]
    Discard(String),
    /// The instance cannot continue (`fmi2Error`, state `error`).
    #[error("{0}")]
    Error(String),
    /// The model ends the simulation (FMI 2.0 §4.2.2–4.2.3): it advanced to `time`
    /// (`t <= time <= t + h`; the model's state and outputs are those at `time`) and will not
    /// go further. Only meaningful from [`CoSimModel::do_step`]: `fmi2DoStep` returns
    /// `fmi2Discard` (state `stepFailed`), `fmi2GetBooleanStatus(fmi2Terminated)` then returns
    /// `fmi2True` and `fmi2GetRealStatus(fmi2LastSuccessfulTime)` returns `time`. Elsewhere it
    /// is treated as [`ModelError::Error`].
    #[error("terminated at t = {time}: {message}")]
    Terminate { time: f64, message: String },
}

/// A co-simulation model. `Default` gives the start values (the XML start values are read
/// from it), `Clone` gives `fmi2GetFMUstate`/`fmi2SetFMUstate`.
pub trait CoSimModel: Default + Clone + Send + 'static {
    /// Model name, identifier, description, default experiment.
    fn info() -> ModelInfo;

    /// Declares every variable with its accessors (see [`TableBuilder`]).
    fn variables(table: &mut TableBuilder<Self>);

    /// Called by `fmi2EnterInitializationMode`, after `fmi2SetupExperiment`.
    fn enter_initialization(&mut self, _start_time: f64) -> Result<(), ModelError> {
        Ok(())
    }

    /// Called by `fmi2ExitInitializationMode`: derive what depends on parameters, check them.
    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        Ok(())
    }

    /// Recomputes the outputs from the current state and inputs without committing anything.
    /// The layer calls it before a `fmi2GetXXX` whenever something was set or stepped since
    /// the last call.
    fn calculate_values(&mut self) -> Result<(), ModelError> {
        Ok(())
    }

    /// Checks, before [`CoSimModel::do_step`] and without changing anything, that the step
    /// from `t` to `t + h` is one the model can take with bounded work (FMI 2.0 §4.2.2 lets
    /// `fmi2DoStep` return `fmi2Error` for a step it refuses). An `Err` is returned by the
    /// layer as `fmi2Error` with the text logged, and leaves the instance as it was: the
    /// text should name `h`, the limit and what to change.
    fn check_step(&self, _t: f64, _h: f64) -> Result<(), String> {
        Ok(())
    }

    /// The absolute tolerance, in seconds, within which `fmi2DoStep`'s
    /// `currentCommunicationPoint` must equal the FMU's own time (FMI 2.0 §4.2.2: it must be
    /// the end of the previous step). A model with its own time step (a sample period) ties
    /// it to that; the default is [`crate::export::COMMUNICATION_POINT_ATOL`].
    fn time_tolerance(&self) -> f64 {
        crate::export::COMMUNICATION_POINT_ATOL
    }

    /// Advances the model from `t` to `t + h` (h > 0, checked by the layer, and accepted by
    /// [`CoSimModel::check_step`]).
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError>;

    /// Writes everything needed to continue bitwise identically (parameters included).
    fn write_state(&self, w: &mut StateWriter);

    /// Reads what [`CoSimModel::write_state`] wrote, into `self` (a default instance).
    fn read_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError>;
}
