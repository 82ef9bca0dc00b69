//! The verification stage of `reproduce`: calls the verification crate and turns what it
//! returns into the claims table, the summary counts and the marks of the s(t) figure.

use super::figures::SlidingMarks;
use super::markdown::ClaimRow;
use super::summary::VerificationSummary;
use super::RunData;
use anyhow::Context;
use nsa_control::{OuterLaw, ReachingLaw};
use nsa_experiment::Experiment;
use nsa_verification::predictions::SaturatedLaw;

/// What the report needs from the verification.
pub struct Outcome {
    pub claims: Vec<ClaimRow>,
    pub summary: VerificationSummary,
    pub notes: Vec<String>,
    pub sliding: SlidingMarks,
    pub sliding_text: Vec<String>,
}

/// Property cases of the reduced loop: full and `--quick`.
pub const CASES_FULL: usize = 400;
pub const CASES_QUICK: usize = 24;

/// Runs the verification. `single` is the experiment of the single joint, `tsm` its TSM
/// co-simulation run (for the s(t) figure).
pub fn run(single: &Experiment, tsm: &RunData, quick: bool) -> anyhow::Result<Outcome> {
    let cases = if quick { CASES_QUICK } else { CASES_FULL };
    let prop = nsa_verification::property::run_cases(cases, 2022, 0)
        .context("running the property cases of the reduced closed loop")?;

    let law = single.law("tsm")?;
    let OuterLaw::Tsm {
        params, reaching, ..
    } = law
    else {
        anyhow::bail!("{}: controller 'tsm' is not a TSM law", single.file.name);
    };
    let p = params[0];
    let s = tsm.s.first().context("TSM run has no sliding variable")?;
    let s0 = s.first().copied().context("TSM run is empty")?;
    let t0 = tsm.t.first().copied().unwrap_or(0.0);
    let mut sliding_text = Vec::new();
    let reaching_time = if reaching == ReachingLaw::Saturated {
        let sat = SaturatedLaw::new(p.alpha_t, p.beta_t, p.delta)?;
        let t = sat.time_to_layer(s0)?;
        let measured = tsm
            .t
            .iter()
            .zip(s)
            .find(|(_, s)| s.abs() <= p.delta)
            .map(|(t, _)| *t - t0);
        sliding_text.push(format!(
            "Single-joint TSM co-simulation: s(0) = {s0:.4} rad; the unperturbed reaching law \
             ṡ = −α̃s − β̃ sat(s/δ) (α̃ = {}, β̃ = {}, δ = {}) predicts entry into the layer \
             abs(s) ≤ δ after {:.4} s; measured: {}.",
            p.alpha_t,
            p.beta_t,
            p.delta,
            t,
            measured.map_or("never within the run".to_string(), |m| format!("{m:.4} s"))
        ));
        Some((
            t0 + t,
            format!("predicted entry into abs(s) ≤ δ ({t:.3} s)"),
        ))
    } else {
        None
    };
    let sliding = SlidingMarks {
        t: tsm.t.clone(),
        s: s.clone(),
        reaching_time,
        bound: Some((p.delta, format!("boundary layer δ = {}", p.delta))),
        source: "single-joint TSM co-simulation".into(),
    };
    let claims = vec![ClaimRow {
        id: "reduced-loop-properties".into(),
        claim: "finite-time reaching, band after reaching, error envelope, sliding rate α/β on the reduced closed loop".into(),
        paper: "Theorem of §4 (Eq. (17)–(34))".into(),
        predicted: "0 violations".into(),
        measured: format!("{} of {} cases violate", prop.violations, prop.cases),
        verdict: if prop.violations == 0 { "holds".into() } else { "does not hold".into() },
    }];
    let unexpected = if prop.violations == 0 {
        Vec::new()
    } else {
        vec!["reduced-loop-properties".to_string()]
    };
    Ok(Outcome {
        claims,
        summary: VerificationSummary {
            checks: 1,
            violations: prop.violations,
            cases: prop.cases,
            unexpected_failures: unexpected,
        },
        notes: vec![format!(
            "Property cases: worst measured/predicted reaching time {:.3}, worst band ratio {:.3}, sliding-rate ratio range [{:.3}, {:.3}].",
            prop.worst_reach_ratio, prop.worst_band_ratio, prop.rate_ratio_range[0], prop.rate_ratio_range[1]
        )],
        sliding,
        sliding_text,
    })
}
