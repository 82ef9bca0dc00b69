//! The reaching phase: the finite reaching time of Eq. (17)-(22) with the corrected lemma
//! constant (`eq20-22-reaching`) and the printed bound Eq. (23), on the nominal case
//! (`eq23-printed`) and over generated gains (`eq23-printed-cases`).

use crate::claims::catalogue;
use crate::claims::context::{Ctx, JointRuns};
use crate::claims::model::{Check, Verdict};
use crate::error::VerifyError;
use nsa_control::tsm::ReachingLaw;

use crate::claims::text::num;
use crate::predictions::PowerLaw;
use crate::reduced::{ReducedCase, TS};
use crate::traces::time_to_fraction;

/// Step 4: Eq. (17)-(22) reaching time and the printed Eq. (23) on the nominal case.
pub(crate) fn reaching_checks(
    ctx: &Ctx,
    runs: &JointRuns,
    checks: &mut Vec<Check>,
) -> Result<(), VerifyError> {
    let Ctx { lp, .. } = ctx;
    let JointRuns {
        tr_pow,
        rep_pow,
        settle_pow,
        ..
    } = runs;
    let settle_pow = *settle_pow;
    // Eq. (17)–(22): finite-time reaching with the corrected lemma constant.
    let nom = ReducedCase {
        reaching: ReachingLaw::Power,
        ..ReducedCase::nominal()
    };
    let law = PowerLaw::new(nom.tsm.alpha_t, nom.tsm.beta_t, nom.tsm.rho)?;
    let s0 = nom.s0();
    let exact = law.reaching_time(s0)?;
    let lemma = law.lemma_time(s0)?;
    let qband = law.quasi_sliding_band(TS, 0.0)?.max(1e-4);
    let to_band = law.time_to_band(s0, 0.0, qband)?;
    let tr = lp.simulate(&nom, 2.0 * exact + 0.5)?;
    let t_meas =
        tr.s.iter()
            .position(|s| s.abs() <= qband)
            .map_or(f64::INFINITY, |k| tr.t[k]);
    let close = (t_meas - to_band).abs() <= 0.03 * to_band + 2.0 * TS;
    checks.push(
        Check::new(catalogue::EQ20_22_REACHING,
            format!(
                "constant is 2^((1+rho)/2) b~, not 2b~; then the lemma gives exactly t_r = ln(1 + a~|s0|^(1-rho)/b~)/(a~(1-rho)) = {exact:.4} s (lemma {lemma:.4} s) for a~={}, b~={}, rho={}, s0={s0:.3} rad/s; time to the sampled band {qband:.1e} rad/s: {to_band:.4} s; two-sided: measured within 3 % + 2T of it",
                law.a, law.b, law.rho
            ),
            to_band,
            t_meas,
            "reduced loop, exact model, no disturbance (time to the quasi-sliding band)",
            if close && (exact - lemma).abs() < 1e-9 * exact {
                Verdict::HoldsAfterCorrection
            } else {
                Verdict::DoesNotHold
            },
            Some(Verdict::HoldsAfterCorrection),
            "requires 0 < rho < 1 (the paper only asks rho > 0); sampled loop chatters in a band of order (b~T)^(1/(1-rho))".into(),
        )
        .a_priori(t_meas / to_band, "s", Some(0.9)),
    );

    // Eq. (23) as printed: refuted only where the exact time holds (reduced loop, exact model).
    let p23 = nom.tsm;
    let small = 0.01 * s0.abs();
    let printed23 = law.paper_eq23_time(s0)?;
    let t_small =
        tr.s.iter()
            .position(|s| s.abs() <= small)
            .map_or(f64::INFINITY, |k| tr.t[k]);
    let exact_holds = t_small <= exact + TS;
    let t_full = time_to_fraction(tr_pow, settle_pow, 0.02);
    let plaw = PowerLaw::new(rep_pow.tsm.alpha_t, rep_pow.tsm.beta_t, rep_pow.tsm.rho)?;
    let (printed_full, exact_full) = (
        plaw.paper_eq23_time(rep_pow.checks.s0)?,
        plaw.reaching_time(rep_pow.checks.s0)?,
    );
    checks.push(
        Check::new(catalogue::EQ23_PRINTED,
            format!(
                "alpha~ and beta~ swapped: for a~={} > b~={} the printed value {printed23:.4} s is below the exact {exact:.4} s (s0 = {s0:.3} rad/s); refuted only if the loop reaches |s| <= 1% |s0| within the exact time + T (so the corrected time holds) but after the printed time + T",
                p23.alpha_t, p23.beta_t
            ),
            printed23,
            t_small,
            "reduced loop, exact model, power law, no disturbance",
            if t_small > printed23 + TS && exact_holds {
                Verdict::DoesNotHold
            } else {
                Verdict::Holds
            },
            Some(Verdict::DoesNotHold),
            format!(
                "measured first time |s| <= {small:.3e} rad/s: {t_small:.4} s; the corrected time {exact:.4} s {}. Full plant (power law, from t_w, s0 = {:.3} rad/s): time to |s| <= 2 % |s0| {} s against printed {} s and exact {} s{}",
                if exact_holds { "holds" } else { "is exceeded: no fair refutation" },
                rep_pow.checks.s0,
                num(t_full),
                num(printed_full),
                num(exact_full),
                if t_full > exact_full + TS {
                    ": the exact time is exceeded too, so the full plant cannot refute Eq. (23) fairly"
                } else {
                    ""
                }
            ),
        )
        .refutation("s"),
    );
    Ok(())
}

/// Step 5: the printed Eq. (23) over generated gains.
pub(crate) fn eq23_cases_check(ctx: &Ctx, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let Ctx { opts, .. } = ctx;
    let eq23 = crate::property::eq23_cases(opts.cases.clamp(1, 500), opts.seed)?;
    checks.push(
        Check::new(catalogue::EQ23_PRINTED_CASES,
            format!(
                "{} generated gain sets (power law, exact model): printed value below the exact time in {}; the exact (corrected) time was exceeded in {} (expected 0)",
                eq23.cases, eq23.underestimating, eq23.exact_exceeded
            ),
            eq23.underestimating as f64,
            eq23.violated as f64,
            "reduced loop: cases needing longer than the printed T to reach |s| <= 1% |s0|",
            if eq23.violated > 0 && eq23.exact_exceeded == 0 {
                Verdict::DoesNotHold
            } else {
                Verdict::Holds
            },
            Some(Verdict::DoesNotHold),
            format!(
                "violated in {} cases ({} with a~ > b~); corrected time never exceeded: {}",
                eq23.violated,
                eq23.violated_alpha_gt_beta,
                eq23.exact_exceeded == 0
            ),
        )
        .refutation("cases"),
    );
    Ok(())
}
