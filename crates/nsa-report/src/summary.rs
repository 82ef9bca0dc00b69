//! `summary.json`: the headline numbers of a complete reproduction, machine-readable.
//!
//! Shape (every key always present; numbers are `null` only where a quantity does not exist,
//! e.g. the Cartesian RMSE of the single joint):
//!
//! ```json
//! {
//!   "status": "complete",
//!   "quick": false,
//!   "single_joint": {
//!     "paper": {"tsm_max_abs_error_rad": 0.001, "pd_max_abs_error_rad": 0.002},
//!     "tsm": {"max_abs_error_rad": x, "rms_error_rad": x, "max_abs_actuation_nm": x},
//!     "pd":  {...},            (the paper's baseline, law "pd-paper"; "pd_law" names it)
//!     "tsm_optimised": {...} or null,
//!     "pd_cascade": {...} or null,
//!     "tsm_better_than_pd": true
//!   },
//!   "circle": {
//!     "paper": {"tsm_rmse_mm": 1.23, "pd_rmse_mm": 2.37},
//!     "tsm": {"cartesian_rmse_mm": x, "max_abs_error": [..], "rms_error": [..], "error_units": [..]},
//!     "pd":  {...},
//!     "tsm_optimised": {...} or null,
//!     "pd_cascade": {...} or null,
//!     "tsm_better_than_pd": true
//!   },
//!   "cosim_vs_monolithic": [{"run": "single-joint-sine/tsm", "max_abs_dq": [..], "samples": n,
//!                            "bitwise_identical": true}],
//!   "verification": {"checks": n, "violations": k, "cases": n, "unexpected_failures": [..]},
//!   "runs": [{"experiment", "controller", "source", "metrics": {...}, "recordings": [..], "wall_s",
//!            "step_probe": {"step", "overshoot", "damping_ratio", "saturation_fraction", "failure"}}],
//!   "timings_s": {"stage": seconds, ..., "total": seconds},
//!   "provenance": {"version", "commit", "date", "machine": {"os", "arch", "cpus"}}
//! }
//! ```
//!
//! What measures the machine rather than the model (`provenance`, `timings_s`, the `wall_s`
//! of each run and campaign, a campaign's `threads`) is left out of the digest
//! ([`crate::digest::deterministic_summary`]); everything else is bitwise the same on every
//! machine.

use super::{paper, RunData};
use serde::Serialize;
use std::collections::BTreeMap;

/// Headline numbers of one single-joint run.
#[derive(Debug, Clone, Serialize)]
pub struct JointRun {
    pub max_abs_error_rad: f64,
    pub rms_error_rad: f64,
    pub max_abs_actuation_nm: f64,
}

/// Headline numbers of one robot run.
#[derive(Debug, Clone, Serialize)]
pub struct CircleRun {
    pub cartesian_rmse_mm: Option<f64>,
    pub max_abs_error: Vec<f64>,
    pub rms_error: Vec<f64>,
    pub error_units: Vec<&'static str>,
}

/// Deviation of a co-simulation run from the monolithic loop.
#[derive(Debug, Clone, Serialize)]
pub struct Deviation {
    pub run: String,
    /// Per joint: max |q_cosim − q_monolithic| over the shared samples [rad or m].
    pub max_abs_dq: Vec<f64>,
    pub samples: usize,
    /// Every shared sample's link positions are bitwise equal.
    pub bitwise_identical: bool,
}

/// What the verification found.
#[derive(Debug, Clone, Serialize)]
pub struct VerificationSummary {
    pub checks: usize,
    pub violations: usize,
    pub cases: usize,
    /// Property cases the a-priori analysis does not cover (neither passes nor violations).
    pub uncovered: usize,
    /// Ids of checks expected to hold that did not.
    pub unexpected_failures: Vec<String>,
}

/// One run, in full.
#[derive(Debug, Clone, Serialize)]
pub struct RunEntry {
    pub experiment: String,
    pub controller: String,
    pub source: String,
    pub metrics: nsa_experiment::RunMetrics,
    pub recordings: Vec<String>,
    pub wall_s: f64,
    /// The law's step probe (overshoot, damping ratio per joint; the tuner's damping measure).
    pub step_probe: Option<nsa_experiment::tune::StepProbe>,
}

/// The whole file.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub status: &'static str,
    pub quick: bool,
    pub single_joint: serde_json::Value,
    pub circle: serde_json::Value,
    pub cosim_vs_monolithic: Vec<Deviation>,
    pub verification: VerificationSummary,
    pub runs: Vec<RunEntry>,
    /// The shipped robustness campaigns (`report::campaign::Robustness::json`).
    pub robustness: Vec<serde_json::Value>,
    pub timings_s: BTreeMap<String, f64>,
    /// Version, commit, date and machine of this run.
    pub provenance: crate::provenance::Provenance,
}

fn joint_run(r: &RunData) -> JointRun {
    JointRun {
        max_abs_error_rad: r.metrics.max_abs_error.first().copied().unwrap_or(f64::NAN),
        rms_error_rad: r.metrics.rms_error.first().copied().unwrap_or(f64::NAN),
        max_abs_actuation_nm: r
            .metrics
            .max_abs_actuation
            .first()
            .copied()
            .unwrap_or(f64::NAN),
    }
}

fn circle_run(r: &RunData) -> CircleRun {
    CircleRun {
        cartesian_rmse_mm: r.metrics.cartesian_rmse_mm,
        max_abs_error: r.metrics.max_abs_error.clone(),
        rms_error: r.metrics.rms_error.clone(),
        error_units: r.metrics.error_units.clone(),
    }
}

/// The runs the summary is made of.
pub struct Inputs<'a> {
    pub quick: bool,
    pub single: (&'a RunData, &'a RunData),
    pub circle: (&'a RunData, &'a RunData),
    /// The TSM tuned like the PD (single joint, circle), when the experiments have one.
    pub optimised: (Option<&'a RunData>, Option<&'a RunData>),
    /// The cascaded PD (through the inner loop), when the experiments have one.
    pub cascade: (Option<&'a RunData>, Option<&'a RunData>),
    pub deviations: Vec<Deviation>,
    pub verification: VerificationSummary,
    pub robustness: Vec<serde_json::Value>,
    pub timings_s: BTreeMap<String, f64>,
    pub provenance: crate::provenance::Provenance,
}

/// Builds the summary (TSM first in each pair).
pub fn build(inp: Inputs<'_>) -> Summary {
    let (st, sp) = inp.single;
    let (ct, cp) = inp.circle;
    let (jt, jp) = (joint_run(st), joint_run(sp));
    let (rt, rp) = (circle_run(ct), circle_run(cp));
    let better_circle = match (rt.cartesian_rmse_mm, rp.cartesian_rmse_mm) {
        (Some(a), Some(b)) => serde_json::json!(a < b),
        _ => serde_json::Value::Null,
    };
    let single_joint = serde_json::json!({
        "paper": {
            "tsm_max_abs_error_rad": paper::SINGLE_JOINT_TSM_MAX_RAD,
            "pd_max_abs_error_rad": paper::SINGLE_JOINT_PD_MAX_RAD,
        },
        "tsm_better_than_pd": jt.max_abs_error_rad < jp.max_abs_error_rad,
        "tsm": jt,
        "pd": jp,
        "pd_law": sp.controller,
        "tsm_optimised": inp.optimised.0.map(joint_run),
        "pd_cascade": inp.cascade.0.map(joint_run),
    });
    let circle = serde_json::json!({
        "paper": {
            "tsm_rmse_mm": paper::CIRCLE_TSM_RMSE_MM,
            "pd_rmse_mm": paper::CIRCLE_PD_RMSE_MM,
        },
        "tsm_better_than_pd": better_circle,
        "tsm": rt,
        "pd": rp,
        "pd_law": cp.controller,
        "tsm_optimised": inp.optimised.1.map(circle_run),
        "pd_cascade": inp.cascade.1.map(circle_run),
    });
    let runs = super::runs_in_order(inp.single, inp.circle, inp.optimised, inp.cascade)
        .into_iter()
        .map(|r| RunEntry {
            experiment: r.experiment.clone(),
            controller: r.controller.clone(),
            source: r.source.clone(),
            metrics: r.metrics.clone(),
            recordings: r
                .recordings
                .iter()
                .map(|p| p.display().to_string())
                .collect(),
            wall_s: r.wall_s,
            step_probe: r.probe.clone(),
        })
        .collect();
    Summary {
        status: if inp.verification.unexpected_failures.is_empty() {
            "complete"
        } else {
            "verification-failed"
        },
        quick: inp.quick,
        single_joint,
        circle,
        cosim_vs_monolithic: inp.deviations,
        verification: inp.verification,
        runs,
        robustness: inp.robustness,
        timings_s: inp.timings_s,
        provenance: inp.provenance,
    }
}
