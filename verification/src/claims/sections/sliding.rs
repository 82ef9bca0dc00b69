//! The boundary layer of Eq. (16) (`eq16-boundary-layer`) and the sliding phase on s = 0
//! (`sliding-phase`), on the reduced loop's nominal case.

use crate::claims::catalogue;
use crate::claims::context::{Ctx, JointRuns};
use crate::claims::model::{Check, Verdict};
use crate::claims::text::{trace_model_text, violations_of};
use crate::error::VerifyError;
use crate::predictions::SaturatedLaw;
use crate::reduced::{CheckKind, ReducedCase};

/// Step 6: Eq. (16) boundary layer and the sliding phase (reduced loop, nominal case).
pub(crate) fn boundary_layer_and_sliding_checks(
    ctx: &Ctx,
    runs: &JointRuns,
    checks: &mut Vec<Check>,
) -> Result<(), VerifyError> {
    let Ctx { src, prop, lp, .. } = ctx;
    let src = *src;
    let JointRuns {
        rep_sat, rep_slide, ..
    } = runs;
    // Eq. (16): boundary layer, on the reduced loop's nominal case (exact model).
    let sat_case = ReducedCase::nominal();
    let sat_rep = lp.check(&sat_case)?;
    let sc = &sat_rep.checks;
    let sl = SaturatedLaw::new(
        sat_case.tsm.alpha_t,
        sat_case.tsm.beta_t,
        sat_case.tsm.delta,
    )?;
    let sat_meas = sc.reach_measured.unwrap_or(f64::INFINITY);
    checks.push(
        Check::new(catalogue::EQ16_BOUNDARY_LAYER,
            format!(
                "outside the layer |s| = (|s0| + b~/a~)e^(-a~t) - b~/a~: enters |s| <= delta at {:.4} s (no disturbance); inside s_dot = -(a~ + b~/delta)s = -{:.1} s: exponential, NOT finite time; with the a-priori d'_max = {:.3} rad/s^2: reaches |s| <= {:.3e} rad/s between {:.4} s and {:.4} s (exact bounds of the sampled map)",
                sl.time_to_layer(sc.s0)?,
                sl.layer_decay_rate(),
                sc.bound.d_max,
                sc.band.target,
                sc.reach_lower,
                sc.reach_predicted
            ),
            sc.reach_predicted,
            sat_meas,
            "reduced loop, nominal case (exact model)",
            if sc.violations.is_empty() && sc.reach_measured.is_some() {
                Verdict::HoldsAfterCorrection
            } else {
                Verdict::DoesNotHold
            },
            Some(Verdict::HoldsAfterCorrection),
            format!(
                "lower bound {:.4} s, measured {:.4} s, upper bound {:.4} s; violations: {}; full plant: {}",
                sc.reach_lower,
                sat_meas,
                sc.reach_predicted,
                violations_of(&sc.violations),
                trace_model_text(rep_sat)
            ),
        )
        .a_priori(sat_meas / sc.reach_predicted, "s", Some(0.25)),
    );

    // Sliding phase on the reduced loop's nominal case (a/b = 10), two-sided.
    let nominal_rate = sat_rep.checks.rate;
    let (rate_pred, rate_meas, rate_detail, rate_ok) = match nominal_rate {
        Some(r) => (
            r.predicted,
            r.rate,
            format!(
                "window [{:.3}, {:.3}] s, allowed [{:.3}, {:.3}] 1/s",
                r.window[0], r.window[1], r.lo, r.hi
            ),
            r.rate >= r.lo * (1.0 - 1e-6) && r.rate <= r.hi * (1.0 + 1e-6),
        ),
        None => (f64::NAN, f64::NAN, "no sliding window".into(), false),
    };
    let slide_verdict = if rate_ok
        && prop.rate_windows > 0
        && !prop
            .by_check
            .iter()
            .any(|(k, _)| *k == CheckKind::SlidingRate)
    {
        Verdict::HoldsAfterCorrection
    } else {
        Verdict::DoesNotHold
    };
    checks.push(
        Check::new(catalogue::SLIDING_PHASE,
            "on s = 0: e_dot ~ -(a/b) e (the x term is higher order): exponential with rate a/b, never finite time; the finite-time claim covers only the reaching phase; two-sided: the fitted rate lies in [(1-sigma)a/((1+c)b), (1+sigma)a/b]".into(),
            rate_pred,
            rate_meas,
            "reduced loop, nominal case (a/b = 10)",
            slide_verdict,
            Some(Verdict::HoldsAfterCorrection),
            format!(
                "{rate_detail}; reduced loop: {} of {} cases had a window, measured/predicted in [{:.3}, {:.3}]; full plant ({src}, a/b = 10): {}",
                prop.rate_windows,
                prop.cases,
                prop.rate_ratio_range[0],
                prop.rate_ratio_range[1],
                match rep_slide.checks.rate {
                    Some(r) => format!("rate {:.3} 1/s on [{:.3}, {:.3}] s", r.rate, r.window[0], r.window[1]),
                    None => format!("no sliding window, min |s|/(a|e|) = {:.3}: the lumped perturbation keeps the loop in its band around s = 0, never on it", rep_slide.sliding_ratio_min),
                }
            ),
        )
        .a_priori(rate_meas / rate_pred, "1/s", Some(0.9)),
    );
    Ok(())
}
