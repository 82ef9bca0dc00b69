//! The verification stage of `reproduce`: runs `nsa_verification::claims::verify` on the FMUs
//! packaged for this run (its single-joint traces are co-simulations of the two FMUs through
//! the master), writes its own files (`DIR/verify/claims.md`, `claims.json`, `traces.json`) and
//! turns its result into the claims table, the summary counts and the marks of the s(t) figure.

use super::figures::SlidingMarks;
use super::markdown::ClaimRow;
use super::plots::palette;
use super::summary::VerificationSummary;
use anyhow::Context;
use nsa_verification::claims::text::num;
use nsa_verification::claims::{self, ClaimsReport, Verdict, VerifyOptions};
use nsa_verification::traces::{FmuPaths, TraceSource};
use std::path::{Path, PathBuf};

/// What the report needs from the verification.
pub struct Outcome {
    pub claims: Vec<ClaimRow>,
    pub summary: VerificationSummary,
    pub notes: Vec<String>,
    pub sliding: SlidingMarks,
    pub sliding_text: Vec<String>,
    /// Files written by the verification (relative to the output directory).
    pub files: Vec<PathBuf>,
}

/// Generated reduced-loop cases: full run and `--quick`.
pub const CASES_FULL: usize = 10_000;
pub const CASES_QUICK: usize = 40;
/// Seed of the generated cases (the `verify` command's default).
pub const SEED: u64 = 2022;
/// The trace of the s(t) figure: the single-joint TSM (saturated law) run started with an
/// initial error.
pub const SLIDING_TRACE: &str = "tsm-saturated-offset";

/// A number with its units.
fn with_units(x: f64, units: &str) -> String {
    if units.is_empty() || !x.is_finite() {
        num(x)
    } else {
        format!("{} {units}", num(x))
    }
}

/// Runs the verification with the packaged FMUs; `out` is the output directory of
/// `reproduce` (files go to `out/verify/`), `progress` where its stages are shown.
pub fn run(
    models: &Path,
    fmus: FmuPaths,
    out: &Path,
    quick: bool,
    progress: nsa_verification::Progress,
) -> anyhow::Result<Outcome> {
    let dir = out.join("verify");
    let opts = VerifyOptions {
        cases: if quick { CASES_QUICK } else { CASES_FULL },
        seed: SEED,
        threads: 0,
        models: models.to_path_buf(),
        fmus: Some(fmus),
        scratch: dir.join("scratch"),
        robot: true,
        full_joint_cases: nsa_verification::full_joint::DEFAULT_CASES,
        progress,
    };
    let r = claims::verify(&opts).context("running the verification (claims::verify)")?;
    let written = claims::render::write(&r, &dir).context("writing the verification's files")?;
    // The scratch directory (system files and unpacked FMUs of the verification's runs) is
    // not a result.
    let _ = std::fs::remove_dir_all(&opts.scratch);
    let files = written
        .iter()
        .map(|p| {
            p.strip_prefix(out)
                .map(Path::to_path_buf)
                .unwrap_or_else(|_| p.clone())
        })
        .collect();
    outcome(&r, files)
}

fn outcome(r: &ClaimsReport, files: Vec<PathBuf>) -> anyhow::Result<Outcome> {
    let claims = claim_rows(r);
    let unexpected: Vec<String> = r
        .checks
        .iter()
        .filter(|c| c.failed)
        .map(|c| c.id.clone())
        .collect();
    let notes = notes(r);
    let (sliding_text, sliding) = sliding(r)?;
    Ok(Outcome {
        claims,
        summary: VerificationSummary {
            checks: r.checks.len(),
            violations: r.violations,
            cases: r.cases,
            uncovered: r.property.uncovered,
            unexpected_failures: unexpected,
        },
        notes,
        sliding,
        sliding_text,
        files,
    })
}

/// The claims table's rows, one per check.
fn claim_rows(r: &ClaimsReport) -> Vec<ClaimRow> {
    r.checks
        .iter()
        .map(|c| ClaimRow {
            id: c.id.clone(),
            claim: c.claim.clone(),
            paper: c.paper.clone(),
            computed: c.computed.clone(),
            predicted: with_units(c.predicted, &c.units),
            measured: with_units(c.measured, &c.units),
            source: c.source.clone(),
            verdict: format!(
                "**{}**{}",
                c.verdict.text(),
                if c.failed { " (UNEXPECTED)" } else { "" }
            ),
            expected: format!(
                "{}; {}{}",
                c.expected.map_or("informational", Verdict::text),
                c.basis.text(),
                if c.tightness.is_finite() {
                    format!(
                        ", tightness {}{}",
                        num(c.tightness),
                        c.min_tightness
                            .map_or(String::new(), |f| format!(" (stated factor >= {})", num(f)))
                    )
                } else {
                    String::new()
                }
            ),
        })
        .collect()
}

/// The verification's notes, the histograms of the generated cases, and each check's detail.
fn notes(r: &ClaimsReport) -> Vec<String> {
    let mut notes: Vec<String> = r.notes.clone();
    for h in &r.property.histograms {
        notes.push(format!(
            "Generated cases, {} ({} covered cases): counts per tenth [0, 0.1), ..., [0.9, 1], above 1: {}; min / p10 / p50 / p90 / max {}.",
            h.name,
            h.n(),
            h.counts
                .iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            h.quantiles.map(num).join(" / ")
        ));
    }
    notes.extend(
        r.checks
            .iter()
            .filter(|c| !c.detail.is_empty())
            .map(|c| format!("**{}**: {}", c.id, c.detail)),
    );
    notes
}

/// The s(t) trace of the single joint: the lines of the report on it (predicted reaching time,
/// band and ultimate bound against what was measured) and the marks of its figure.
fn sliding(r: &ClaimsReport) -> anyhow::Result<(Vec<String>, SlidingMarks)> {
    let tr = r
        .traces
        .iter()
        .find(|t| t.name == SLIDING_TRACE)
        .with_context(|| {
            format!(
                "the verification returned no trace '{SLIDING_TRACE}' (has: {})",
                r.traces
                    .iter()
                    .map(|t| t.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
    let t0 = tr.t.first().copied().context("the s(t) trace is empty")?;
    let reach_abs = t0 + tr.predicted_reach_time;
    let entered =
        tr.t.iter()
            .zip(&tr.s)
            .find(|(t, s)| **t >= t0 + tr.window_start && s.abs() <= tr.band)
            .map(|(t, _)| *t - t0);
    let after =
        tr.t.iter()
            .zip(&tr.s)
            .filter(|(t, _)| **t >= reach_abs)
            .fold(0.0f64, |m, (_, s)| m.max(s.abs()));
    let source = match tr.source {
        TraceSource::Cosimulation => "co-simulation of the two FMUs through nsa-master",
        TraceSource::Monolithic => "monolithic loop (nsa-experiment)",
    };
    let sliding_text = vec![
        format!(
            "Trace `{}` ({source}): single joint, TSM with the saturated reaching law of \
             Eq. (16), started with an initial error. The checks start after the actuator \
             transient, at t_w = {:.3} s.",
            tr.name, tr.window_start
        ),
        if tr.band.is_finite() {
            format!(
                "Predicted a priori: abs(s) enters the band {} rad/s by t = {:.3} s (the latest \
                 sample of the exact comparison map from t_w); measured: {}.",
                num(tr.band),
                tr.predicted_reach_time,
                entered.map_or("never within the trace".to_string(), |m| format!(
                    "{m:.3} s"
                ))
            )
        } else {
            "No a-priori prediction for the full joint: the declared plant's state bounds \
             have no fixed point (see the eq24-34-trace rows), so no band or reaching time is \
             drawn; the curve is the measured s(t)."
                .to_string()
        },
        format!(
            "Predicted ultimate bound s* = {} rad/s; measured max abs(s) after the predicted \
             reaching time: {} rad/s. Asymptotic error bound s*/α: {} rad.",
            num(tr.ultimate_bound),
            if tr.band.is_finite() {
                num(after)
            } else {
                num(f64::NAN)
            },
            num(tr.e_bound)
        ),
    ];
    let sliding = SlidingMarks {
        t: tr.t.clone(),
        s: tr.s.clone(),
        vlines: vec![
            (
                t0 + tr.window_start,
                format!("actuator transient over, t_w = {:.3} s", tr.window_start),
                palette::GREY,
            ),
            (
                reach_abs,
                format!("predicted reaching time ({:.3} s)", tr.predicted_reach_time),
                palette::BOUND,
            ),
        ]
        .into_iter()
        .filter(|(x, _, _)| x.is_finite())
        .collect(),
        bands: vec![
            (
                tr.band,
                format!("predicted band ±{}", num(tr.band)),
                palette::BOUND,
            ),
            (
                tr.ultimate_bound,
                format!("ultimate bound s* = {}", num(tr.ultimate_bound)),
                palette::PAPER,
            ),
        ]
        .into_iter()
        .filter(|(b, _, _)| b.is_finite())
        .collect(),
        reach: Some(reach_abs).filter(|x| x.is_finite()),
        source: format!(
            "single joint, TSM, initial error ({})",
            match tr.source {
                TraceSource::Cosimulation => "FMU co-simulation",
                TraceSource::Monolithic => "monolithic loop",
            }
        ),
    };
    Ok((sliding_text, sliding))
}
