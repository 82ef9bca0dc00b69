//! The numbers and phrases the rows and the renderers of the claims table share: the one
//! number formatter of the tables ([`num`]) and the words for what an analysis returned
//! (a run's failure, a list of violations, which prediction a trace has).

use crate::reduced::Violation;
use crate::traces::{PredictionModel, TraceReport};

/// A number in the claims tables (claims.md, the JUnit summaries, the rows' details and the
/// reproduce report, which calls this one): 4 decimals from 1e-3 to 1e4 (and 0), else 4
/// significant digits in exponent form, "never" for an infinite time, "–" for no value.
///
/// ```
/// use nsa_verification::claims::text::num;
/// assert_eq!(num(f64::NAN), "–");
/// assert_eq!(num(f64::INFINITY), "never");
/// assert_eq!(num(0.5), "0.5000");
/// assert_eq!(num(2.5e-5), "2.500e-5");
/// ```
pub fn num(x: f64) -> String {
    if x.is_nan() {
        "–".into()
    } else if x.is_infinite() {
        "never".into()
    } else if x == 0.0 || (1e-3..1e4).contains(&x.abs()) {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

/// A count that may not exist ("none").
pub fn count(n: Option<usize>) -> String {
    n.map_or("none".into(), |n| n.to_string())
}

/// A run's failure, or "none".
pub(crate) fn failure_text(f: &Option<String>) -> String {
    f.clone().unwrap_or_else(|| "none".into())
}

/// The violations of the checks, or "none".
pub(crate) fn violations_of(v: &[Violation]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.iter()
            .map(|v| format!("{:?}: {}", v.check, v.detail))
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// The violations of a trace's checks, or "none".
pub(crate) fn violations_text(r: &TraceReport) -> String {
    violations_of(&r.checks.violations)
}

/// In words: which prediction a trace report has.
pub(crate) fn trace_model_text(r: &TraceReport) -> String {
    match &r.model {
        PredictionModel::FullPlant => format!(
            "a-priori d'_max = {:.3} rad/s^2 for the declared full plant (terms: {})",
            r.checks.bound.d_max,
            r.checks
                .bound
                .terms
                .iter()
                .filter(|(_, v)| *v > 0.0)
                .map(|(n, v)| format!("{n} {v:.3}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        PredictionModel::NotCovered { reason } => format!(
            "no a-priori prediction for the full NSA joint: {reason}; measured max |d_bar| = {:.3} rad/s^2 (not a bound, nothing is predicted from it)",
            r.checks.d_measured_max
        ),
    }
}
