//! Experiment 2 (the 3-DOF robot on the circle) against the paper's numbers (`exp2-*`,
//! informational).

use crate::claims::catalogue;
use crate::claims::context::Ctx;
use crate::claims::model::{Check, Verdict};
use crate::error::VerifyError;
use nsa_experiment::Experiment;

use crate::claims::text::failure_text;

/// Step 10: experiment 2 (3-DOF circle) against the paper (informational).
pub(crate) fn exp2_checks(ctx: &Ctx, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let Ctx { opts, src, .. } = ctx;
    let src = *src;
    let rp = opts.models.join("robot-circle.toml");
    let rexp = Experiment::load(&rp).map_err(|e| VerifyError::Setup(format!("{e}")))?;
    let run = |name: &str| ctx.runner.metrics(&rexp, name);
    let (mt, mp) = (run("tsm")?, run("pd-cascade")?);
    let (ct, cp) = (
        mt.cartesian_rmse_mm.unwrap_or(f64::NAN),
        mp.cartesian_rmse_mm.unwrap_or(f64::NAN),
    );
    checks.push(Check::new(catalogue::EXP2_RMSE,
        format!("RMSE (with the square Eq. (35) omits) over the window; TSM {ct:.3} mm, PD {cp:.3} mm"),
        1.23 / 2.37,
        ct / cp,
        src,
        if ct < cp {
            Verdict::Holds
        } else {
            Verdict::DoesNotHold
        },
        None,
        format!(
            "informational; failures: tsm {}, pd {}",
            failure_text(&mt.failure),
            failure_text(&mp.failure)
        ),
    ).informational("ratio"));
    if rexp
        .file
        .controllers
        .iter()
        .any(|c| c.name == "tsm-optimised")
    {
        let mo = run("tsm-optimised")?;
        let co = mo.cartesian_rmse_mm.unwrap_or(f64::NAN);
        checks.push(
            Check::new(
                catalogue::EXP2_RMSE_OPTIMISED,
                format!("TSM-optimised {co:.3} mm, PD {cp:.3} mm"),
                1.23 / 2.37,
                co / cp,
                src,
                if co < cp {
                    Verdict::Holds
                } else {
                    Verdict::DoesNotHold
                },
                None,
                format!("informational; failure: {}", failure_text(&mo.failure)),
            )
            .informational("ratio"),
        );
    }
    let better = (0..mt.rms_error.len().min(mp.rms_error.len()))
        .filter(|&i| mt.rms_error[i] < mp.rms_error[i])
        .count();
    checks.push(
        Check::new(
            catalogue::EXP2_JOINTS,
            format!(
                "RMS joint errors TSM {:?}, PD {:?}",
                mt.rms_error
                    .iter()
                    .map(|x| format!("{x:.2e}"))
                    .collect::<Vec<_>>(),
                mp.rms_error
                    .iter()
                    .map(|x| format!("{x:.2e}"))
                    .collect::<Vec<_>>()
            ),
            3.0,
            better as f64,
            src,
            if better == 3 && mt.rms_error.iter().take(2).all(|e| *e < 0.002) {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            None,
            "informational: measured = number of joints where TSM beats PD".into(),
        )
        .informational("joints"),
    );
    Ok(())
}
