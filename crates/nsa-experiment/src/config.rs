//! Experiment files (`models/<experiment>.toml`).
//!
//! An experiment names its plant file (relative to itself), the sampling period, duration and
//! steady-state window, the reference, the parameter mismatch between the real plant and the
//! controller's model, an optional external disturbance, the shared inner loop and estimator,
//! and a list of controllers (outer laws) to run under identical conditions.

use nsa_control::{EstimatorParams, InnerGains, OuterLawSpec, ReferenceSpec};
use serde::{Deserialize, Serialize};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    /// Experiment name (goes into the JSON output).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Plant parameter file, relative to the experiment file.
    pub plant: String,
    /// Sampling period T_s \[s\].
    pub ts: f64,
    /// Number of samples is round(duration / ts).
    pub duration: f64,
    /// Start time t0 \[s\].
    #[serde(default)]
    pub t0: f64,
    /// Metrics window [a, b] \[s\] (steady state, after the start transient).
    pub steady_state_window: [f64; 2],
    /// Abort the run as unstable if any |e| exceeds this (rad or m).
    #[serde(default = "default_abort")]
    pub abort_error: f64,
    /// Reference.
    pub reference: ReferenceSpec,
    /// Real plant vs controller model.
    #[serde(default)]
    pub mismatch: Mismatch,
    /// External disturbance on the links.
    #[serde(default)]
    pub disturbance: Option<Disturbance>,
    /// Inner spring-torque loop (shared by all controllers).
    pub inner: InnerGains,
    /// Velocity estimator (shared).
    pub estimator: EstimatorParams,
    /// Controllers to run.
    pub controllers: Vec<ControllerEntry>,
    /// Settings of the tuner (`--tune LAW`, `--tune-pd`, `--tune-tsm`).
    #[serde(default)]
    pub tuning: Option<TuningSpec>,
    /// Fault injection: the controller's FIRST encoder sample (k = 0, link and motor encoders of
    /// every joint) reads 0 instead of the plant's value, as a third-party master that hands the
    /// controller its inputs before the plant's outputs were set did. Default false. The
    /// campaign sets this field on a loaded experiment (`exp.file.first_sample_fault = true`).
    #[serde(default)]
    pub first_sample_fault: bool,
}

fn default_abort() -> f64 {
    5.0
}

/// One controller to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerEntry {
    /// Label in the output ("tsm", "pd", ...).
    pub name: String,
    /// The outer law.
    #[serde(flatten)]
    pub law: OuterLawSpec,
}

/// Multiplicative mismatch (real plant value = nominal × factor, the controller keeps the
/// nominal model): the `[mismatch]` table, defined with the parameters it scales in
/// [`nsa_plant::mismatch`].
pub use nsa_plant::Mismatch;

/// External load τ_ext,i(t) = bias_i + amplitude_i sin(2π f_i t) on each link (e.g. a cable
/// harness drag plus an unbalanced payload swinging); vectors of length n_joints or empty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// Constant part [Nm or N].
    #[serde(default)]
    pub bias: Vec<f64>,
    /// Sine amplitude [Nm or N].
    #[serde(default)]
    pub amplitude: Vec<f64>,
    /// Sine frequency \[Hz\].
    #[serde(default)]
    pub frequency_hz: Vec<f64>,
}

/// Default of [`TuningSpec::allowed_overshoot`]: 25 %, the overshoot of a second-order loop with
/// ζ ≈ 0.40.
pub const DEFAULT_ALLOWED_OVERSHOOT: f64 = 0.25;

/// Settings of the tuner (the same cost and budget for every law, see
/// [`crate::tune`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuningSpec {
    /// Grid of natural frequencies ω [rad/s]: K_p,i = m_i ω², K_d,i = 2 ζ ω m_i with m_i the
    /// nominal link inertia at the start configuration.
    pub omega: Vec<f64>,
    /// Grid of damping ratios ζ.
    pub zeta: Vec<f64>,
    /// Evaluation budget of Nelder–Mead.
    pub max_evaluations: usize,
    /// Fraction of the window the motor may spend saturated before the cost is penalised.
    #[serde(default = "default_sat")]
    pub allowed_saturation: f64,
    /// Overshoot of the step probe above which the cost is penalised (damping penalty).
    #[serde(default = "default_overshoot")]
    pub allowed_overshoot: f64,
}

fn default_sat() -> f64 {
    0.02
}

fn default_overshoot() -> f64 {
    DEFAULT_ALLOWED_OVERSHOOT
}
