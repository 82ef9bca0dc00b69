//! Experiment 1 (single joint, θ_exp = 0.5 sin(2t)): each law's steady-state error against the
//! declared model's prediction (`exp1-*-error-predicted`), across gains and mismatch boxes
//! (`exp1-variants-error-predicted`), and against the paper's numbers (`exp1-*`, informational).

use crate::claims::catalogue;
use crate::claims::context::Ctx;
use crate::claims::model::{Check, Verdict};
use crate::error::VerifyError;
use nsa_experiment::Experiment;

use crate::claims::catalogue::Claim;
use crate::claims::text::{failure_text, num};
use crate::traces::{window_max, with_mismatch, JointTrace, RunSpec};

/// The full-length run of `law` on the single-joint experiment.
pub(crate) fn full_run_spec(exp: &Experiment, law: &str) -> RunSpec {
    RunSpec {
        law: law.into(),
        reaching: None,
        offset: 0.0,
        duration: exp.file.duration,
        tsm: None,
    }
}

/// Step 9: experiment 1 (single joint, theta_exp = 0.5 sin(2t)) against our predictions and
/// the paper.
pub(crate) fn exp1_checks(ctx: &Ctx, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let Ctx { runner, exp, .. } = ctx;
    let full = |law: &str| full_run_spec(exp, law);
    let [a, b] = exp.file.steady_state_window;
    let tr_tsm = runner.run(exp, &full("tsm"))?;
    let tr_pd = runner.run(exp, &full("pd-cascade"))?;
    let (e_tsm, e_pd) = (window_max(&tr_tsm, a, b), window_max(&tr_pd, a, b));
    // A priori: the declared model of the joint (the reduced loop with the file's mismatch,
    // the inner loop's lag 2ζ/ω_n, the link friction and the spring-curve error), predicting
    // the steady-state error of the full joint: an estimate with a stated factor, not a bound.
    // The optimised TSM (alpha = 75, the deployed gains), where the file has it.
    let has_opt = exp
        .file
        .controllers
        .iter()
        .any(|c| c.name == "tsm-optimised");
    let tr_opt = if has_opt {
        Some(runner.run(exp, &full("tsm-optimised"))?)
    } else {
        None
    };
    let mut predicted_rows = vec![
        (
            catalogue::EXP1_TSM_ERROR_PREDICTED,
            "tsm",
            e_tsm,
            tr_tsm.failure.clone(),
        ),
        (
            catalogue::EXP1_PD_ERROR_PREDICTED,
            "pd-cascade",
            e_pd,
            tr_pd.failure.clone(),
        ),
    ];
    if let Some(t) = &tr_opt {
        predicted_rows.push((
            catalogue::EXP1_TSM_OPTIMISED_ERROR_PREDICTED,
            "tsm-optimised",
            window_max(t, a, b),
            t.failure.clone(),
        ));
    }
    exp1_predicted_checks(ctx, predicted_rows, checks)?;
    exp1_variants_check(ctx, checks)?;
    exp1_paper_checks(ctx, &tr_tsm, &tr_pd, tr_opt.as_ref(), checks);
    Ok(())
}

/// Step 9a: each law's steady-state error against the declared model's prediction.
pub(crate) fn exp1_predicted_checks(
    ctx: &Ctx,
    rows: Vec<(Claim, &str, f64, Option<String>)>,
    checks: &mut Vec<Check>,
) -> Result<(), VerifyError> {
    let Ctx { src, exp, .. } = ctx;
    let src = *src;
    let [a, b] = ctx.exp.file.steady_state_window;
    for (claim, law, e_meas, fail) in rows {
        let fail = &fail;
        let pr = crate::traces::declared_prediction(exp, law, None)?;
        let e_model = pr.predicted;
        let ratio = e_meas / e_model;
        checks.push(
            Check::new(claim,
                format!("max(max |e| over [{a}, {b}] s of the declared model ({}), the |e| amplitude of the declared loop's stable cycle (harmonic balance with the clamp, the motor-torque limit, the spring inverse and the Bouc–Wen hysteresis)); stated factor: measured within [1/3, 3] x predicted", pr.model_text),
                e_model,
                e_meas,
                src,
                if (1.0 / 3.0..=3.0).contains(&ratio) {
                    Verdict::Holds
                } else {
                    Verdict::DoesNotHold
                },
                Some(Verdict::Holds),
                format!(
                    "measured/predicted {ratio:.3}; forced {:.3e} rad, {}; the prediction omits the encoders (quantisation, noise) and, in the cycle, friction and the forced swing; failure: {}",
                    pr.forced,
                    pr.cycle_text(),
                    failure_text(fail)
                ),
            )
            .a_priori(ratio, "rad", Some(1.0 / 3.0)),
        );
    }
    Ok(())
}

/// Step 9b: the full joint over gains and mismatch boxes, each predicted before it runs.
pub(crate) fn exp1_variants_check(ctx: &Ctx, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let Ctx {
        runner, src, exp, ..
    } = ctx;
    let src = *src;
    let full = |law: &str| full_run_spec(exp, law);
    let [a, b] = exp.file.steady_state_window;
    // The full joint for a subset of cases: the file's TSM with alpha in {20, 40, 75} and two
    // declared mismatch boxes, each predicted by the declared model before it runs.
    let p_file = match exp
        .law("tsm")
        .map_err(|e| VerifyError::Setup(format!("{e}")))?
    {
        nsa_control::OuterLaw::Tsm { params, .. } => params[0],
        _ => return Err(VerifyError::Setup("'tsm' is not a TSM law".into())),
    };
    let mut variant_rows = Vec::new();
    let mut worst = 0.0f64;
    let mut all_in = true;
    let mut ratios = Vec::new();
    for alpha in [20.0, 40.0, 75.0] {
        for (jf, bf, kf) in [
            (
                exp.file.mismatch.link_inertia,
                exp.file.mismatch.link_damping,
                exp.file.mismatch.stiffness,
            ),
            (1.2, 0.8, 1.05),
        ] {
            let ev = with_mismatch(exp, jf, bf, kf);
            let g = nsa_control::tsm::TsmParams { alpha, ..p_file };
            let pr = crate::traces::declared_prediction(&ev, "tsm", Some(g))?;
            let pred = pr.predicted;
            let tv = runner.run(
                &ev,
                &RunSpec {
                    tsm: Some(g),
                    ..full("tsm")
                },
            )?;
            let meas = if tv.failure.is_some() {
                f64::INFINITY
            } else {
                window_max(&tv, a, b)
            };
            let q = meas / pred;
            worst = if q.is_nan() {
                f64::INFINITY
            } else {
                worst.max(q.max(1.0 / q))
            };
            all_in &= (1.0 / 3.0..=3.0).contains(&q);
            ratios.push(q);
            variant_rows.push(format!(
                "alpha {alpha}, J x{jf}, b x{bf}, spring x{kf}: measured {meas:.3e} rad / predicted {pred:.3e} rad = {q:.2} (forced {:.3e}, {})",
                pr.forced,
                pr.cycle_text()
            ));
        }
    }
    checks.push(
        Check::new(catalogue::EXP1_VARIANTS_ERROR_PREDICTED,
            "6 full-joint runs (TSM of the file with alpha in {20, 40, 75}, the file's mismatch and J x1.2, b x0.8, spring x1.05), each against max(the declared model's max |e| over the steady-state window, the |e| amplitude of the declared loop's stable cycle); stated factor 3 either way on every case".into(),
            3.0,
            worst,
            src,
            if all_in {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            None,
            format!(
                "informational (verify --strict fails on it when it does not hold): worst factor {} (median ratio {}); {}",
                num(worst),
                num(median(&ratios)),
                variant_rows.join("; ")
            ),
        )
        .informational("factor (max of ratio, 1/ratio)")
        .own(),
    );
    Ok(())
}

/// The median of `v` (NaN for none; NaNs sort last).
fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// Step 9c: the paper's numbers for experiment 1 (informational).
pub(crate) fn exp1_paper_checks(
    ctx: &Ctx,
    tr_tsm: &JointTrace,
    tr_pd: &JointTrace,
    tr_opt: Option<&JointTrace>,
    checks: &mut Vec<Check>,
) {
    let Ctx { src, exp, .. } = ctx;
    let src = *src;
    let [a, b] = exp.file.steady_state_window;
    let (e_tsm, e_pd) = (window_max(tr_tsm, a, b), window_max(tr_pd, a, b));
    checks.push(
        Check::new(
            catalogue::EXP1_TSM_ERROR,
            format!("max |e| over the steady-state window [{a}, {b}] s"),
            0.001,
            e_tsm,
            src,
            if e_tsm <= 0.0015 {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            None,
            format!(
                "informational (plant parameters assumed); failure: {}",
                failure_text(&tr_tsm.failure)
            ),
        )
        .informational("rad"),
    );
    checks.push(
        Check::new(
            catalogue::EXP1_PD_ERROR,
            format!("max |e| over [{a}, {b}] s"),
            0.002,
            e_pd,
            src,
            if e_pd < 0.002 {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            None,
            format!("informational; failure: {}", failure_text(&tr_pd.failure)),
        )
        .informational("rad"),
    );
    checks.push(
        Check::new(
            catalogue::EXP1_TSM_BETTER,
            "ratio max|e|_TSM / max|e|_PD < 1".into(),
            1.0,
            e_tsm / e_pd,
            src,
            if e_tsm < e_pd {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            None,
            format!("TSM {e_tsm:.3e} rad, PD {e_pd:.3e} rad"),
        )
        .informational("ratio"),
    );

    if let Some(tr_opt) = &tr_opt {
        let e_opt = window_max(tr_opt, a, b);
        checks.push(
            Check::new(
                catalogue::EXP1_TSM_OPTIMISED_BETTER,
                "ratio max|e|_TSM-optimised / max|e|_PD < 1".into(),
                1.0,
                e_opt / e_pd,
                src,
                if e_opt < e_pd {
                    Verdict::Holds
                } else {
                    Verdict::DoesNotHold
                },
                None,
                format!(
                    "informational: TSM-optimised {e_opt:.3e} rad, PD {e_pd:.3e} rad; failure: {}",
                    failure_text(&tr_opt.failure)
                ),
            )
            .informational("ratio"),
        );
    }
}
