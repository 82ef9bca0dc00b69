//! The single joint's full-plant traces against the a-priori prediction where the analysis
//! covers the joint (`eq24-34-trace-*`), and the lumped perturbation against its bound
//! (`eq24-34-trace-mapping`).

use crate::claims::catalogue;
use crate::claims::context::{Ctx, JointRuns};
use crate::claims::model::{Check, Verdict};
use crate::claims::text::{num, trace_model_text, violations_text};
use crate::reduced::CheckKind;
use crate::traces::{PredictionModel, TraceReport};

/// The row of `verify --certify` that decides the shipped single-joint law on the full joint as
/// deployed, named by the trace rows the perturbation bound leaves undecided.
const DEPLOYED_ROW: &str = "deployed-single-joint-tsm";

/// Step 8: the full-plant trace rows (a priori where the analysis covers the joint) and the
/// perturbation mapping.
pub(crate) fn full_plant_trace_checks(ctx: &Ctx, runs: &JointRuns, checks: &mut Vec<Check>) {
    let Ctx { src, .. } = ctx;
    let src = *src;
    let JointRuns {
        rep_sat, rep_pow, ..
    } = runs;
    // Full-plant traces: predictions only where the a-priori analysis covers the joint.
    for (claim, rep, kind, pred, meas, what, units) in [
        (
            catalogue::EQ24_34_TRACE_BAND,
            &rep_sat,
            CheckKind::BandAfterReaching,
            rep_sat.checks.band.target,
            rep_sat.checks.s_max_after.unwrap_or(f64::NAN),
            "max |s| after reaching <= band",
            "rad/s",
        ),
        (
            catalogue::EQ24_34_TRACE_ERROR,
            &rep_sat,
            CheckKind::ErrorEnvelope,
            rep_sat.checks.e_bound,
            rep_sat.checks.e_end,
            "|e| within the envelope decaying to S_c/alpha (measured: |e| at the end)",
            "rad",
        ),
        (
            catalogue::EQ24_34_TRACE_POWER,
            &rep_pow,
            CheckKind::ReachingTime,
            rep_pow.checks.reach_predicted,
            rep_pow.checks.reach_measured.unwrap_or(f64::INFINITY),
            "power law sig(s)^rho: reaching time to the band within the exact bounds",
            "s",
        ),
    ] {
        let covered = matches!(rep.model, PredictionModel::FullPlant);
        let c = Check::new(
            claim,
            format!("{what}; {}", trace_model_text(rep)),
            pred,
            meas,
            src,
            if covered {
                verdict_of(rep, &[kind])
            } else {
                Verdict::Undecided
            },
            covered.then_some(Verdict::HoldsAfterCorrection),
            if covered {
                violations_text(rep)
            } else {
                format!(
                    "undecided a priori: the perturbation bound of the declared full plant has no fixed point, so nothing is proved or refuted here; the deployed loop's own verdict is row {DEPLOYED_ROW} (verify --certify); measured: {} {units}",
                    num(meas)
                )
            },
        );
        checks.push(if covered {
            c.a_priori(meas / pred, units, Some(TRACE_MIN_TIGHTNESS))
        } else {
            c.informational(units).own()
        });
    }
    checks.push(
        Check::new(catalogue::EQ24_34_TRACE_MAPPING,
            format!(
                "crate::perturbation with the declared full-plant quantities; {}",
                trace_model_text(rep_sat)
            ),
            rep_sat.formula_d_max,
            rep_sat.checks.d_measured_max,
            src,
            match rep_sat.model {
                PredictionModel::FullPlant if rep_sat.checks.d_measured_max <= rep_sat.formula_d_max => Verdict::Holds,
                PredictionModel::FullPlant => Verdict::DoesNotHold,
                PredictionModel::NotCovered { .. } => Verdict::Undecided,
            },
            matches!(rep_sat.model, PredictionModel::FullPlant).then_some(Verdict::Holds),
            format!(
                "measured max |d_bar| on the controller's s = {:.3} rad/s^2; measured maxima (for comparison with the a-priori state bounds): |e_dot| {:.3} rad/s, |e_ddot| {:.3} rad/s^2, |tau_k - tau_k*| {:.3} N·m",
                rep_sat.checks.d_measured_max,
                rep_sat.measured.e_dot,
                rep_sat.measured.e_ddot,
                rep_sat.measured.torque_error
            ),
        )
    );
    let mapping = checks.pop().map(|c| match rep_sat.model {
        PredictionModel::FullPlant => {
            let t = c.measured / c.predicted;
            c.a_priori(t, "rad/s^2", Some(TRACE_MIN_TIGHTNESS))
        }
        PredictionModel::NotCovered { .. } => {
            let mut c = c.informational("rad/s^2").own();
            c.detail = format!(
                "undecided a priori (the bound has no fixed point); the deployed loop's own verdict is row {DEPLOYED_ROW} (verify --certify); {}",
                c.detail
            );
            c
        }
    });
    checks.extend(mapping);
}

/// The stated factor of a covered full-plant trace row: measured/predicted (for the reaching
/// time measured/latest) reaches it.
const TRACE_MIN_TIGHTNESS: f64 = 0.25;

/// Does not hold if a trace check of one of `kinds` was violated, else holds after correction.
fn verdict_of(r: &TraceReport, kinds: &[CheckKind]) -> Verdict {
    if r.checks.violations.iter().any(|v| kinds.contains(&v.check)) {
        Verdict::DoesNotHold
    } else {
        Verdict::HoldsAfterCorrection
    }
}
