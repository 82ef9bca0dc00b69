//! The rows of the 3-DOF robot ([`crate::robot`]): each joint as a reduced loop over generated
//! cases (`robot-joint*-generated`) and each joint in the full robot's run on the circle
//! (`robot-joint*-full-trace*`).

use std::path::Path;

use crate::claims::catalogue;
use crate::claims::model::{Check, Verdict};
use crate::error::VerifyError;
use crate::property::Histogram;
use crate::robot::{full_robot_traces, run_joints, units, FullRobotJoint};

fn quantiles(h: &Histogram) -> String {
    let q = h.quantiles;
    format!(
        "{} [n {}: min {:.3}, p10 {:.3}, median {:.3}, p90 {:.3}, max {:.3}]",
        h.name,
        h.n(),
        q[0],
        q[1],
        q[2],
        q[3],
        q[4]
    )
}

/// The rows `robot-joint{1,2,3}-generated`: `n` generated cases per joint of `seed`, a priori
/// (the prediction of every covered case from the model files and the case's declared
/// quantities only). A violation fails the row, and so does a mapping bound looser than the
/// stated factor 0.25 in every covered case, or no covered reaching test.
pub(crate) fn generated_rows(
    models: &Path,
    seed: u64,
    threads: usize,
    n: usize,
) -> Result<Vec<Check>, VerifyError> {
    let (setup, joints) = run_joints(models, seed, threads, n)?;
    let mut out = Vec::new();
    for (joint, s) in joints.iter().enumerate() {
        let ok = s.violations == 0 && s.covered > 0 && s.reaching_nontrivial > 0;
        let uncovered: usize = s.uncovered.iter().map(|(_, k)| k).sum();
        let reasons = s
            .uncovered
            .iter()
            .map(|(r, k)| format!("{k} {r}"))
            .collect::<Vec<_>>()
            .join(", ");
        let detail = format!(
            "joint {j} ({u}); {n} cases: {cov} covered a priori, {uncovered} not covered ({reasons}); {nt} covered reaching tests (starting outside the band); deployed gains exactly: {cd} of {dt} covered; the file's own mismatch (link inertia {fi}, payload {fp}, damping {fd}): {cf} of {ft} covered; alpha >= half the deployed: {ca}; disturbance above half the range: {cl}; payload != 1 (box not a point): {cp}; violations {v} {by:?}{first}; sliding-rate windows {rw}; inertia factor boxes within [{r0:.4}, {r1:.4}], mu <= {mu:.4}, coupling bound <= {cm:.4e} {tu}; worst measured/latest reaching {wr:.3}, earliest/measured {wl:.3}, max|s| after/band {wb:.4}; {h}; reference: c_j + lambda A_j sin(w t + phi_j) fitted to the circle, residual {res:.2e} {pu}",
            j = joint + 1,
            u = units(joint),
            cov = s.covered,
            nt = s.reaching_nontrivial,
            cd = s.covered_deployed,
            dt = s.deployed_cases,
            fi = setup.mismatch.link_inertia,
            fp = setup.mismatch.payload,
            fd = setup.mismatch.link_damping,
            cf = s.covered_file_mismatch,
            ft = s.file_mismatch_cases,
            ca = s.covered_alpha_ge_half_deployed,
            cl = s.covered_large_disturbance,
            cp = s.covered_with_payload,
            v = s.violations,
            by = s.by_check,
            first = s
                .first_violation
                .as_ref()
                .map(|(k, d)| format!(" (first: case {k}: {d})"))
                .unwrap_or_default(),
            rw = s.rate_windows,
            r0 = s.ratio_range[0],
            r1 = s.ratio_range[1],
            mu = s.mu_max,
            cm = s.coupling_max,
            tu = if joint == 2 { "N" } else { "N·m" },
            wr = s.worst_reach_ratio,
            wl = s.worst_lower_ratio,
            wb = s.worst_band_ratio,
            h = s.histograms.iter().map(quantiles).collect::<Vec<_>>().join("; "),
            res = setup.fit_residual[joint],
            pu = if joint == 2 { "m" } else { "rad" },
        );
        out.push(
            Check::new(
                catalogue::robot_joint_generated(joint),
                "row i of M(q)q_dd + C q_dot + g = tau with the controller's M^(q)a + C^ q_dot + g^ + B^ q_dot: J_i(q) q_dd_i = J^_i a_i + (b^_i - b_i) q_dot_i + tau_d,i (Eq. (26)), M diagonal; inertia factor box M_ii/M^_ii over the workspace by interval evaluation on 16x16 cells, with the ZOH change of M^_ii; coupling (C q_dot + g) - (C^ q_dot + g^) bounded on the box from the reference's velocities and the predicted |e|, |q_dot| (outer fixed point); then the a-priori d'_max, band and two-sided reaching time of crate::reduced::predict and the five checks; stated factor: the mapping bound approached within 4x by the median covered case (max|d_bar|/d'_max at the median >= 0.25)".into(),
                1.0,
                s.worst_d_ratio,
                "reduced loop of each robot joint (generated cases): max measured |d_bar|/d'_max",
                if ok {
                    Verdict::HoldsAfterCorrection
                } else {
                    Verdict::DoesNotHold
                },
                Some(Verdict::HoldsAfterCorrection),
                detail,
            )
            .a_priori(
                s.histograms[0].quantiles[2],
                if joint == 2 {
                    "m/s^2 (ratio of s-accelerations; joint 3: m, m/s, N)"
                } else {
                    "rad/s^2 (ratio of s-accelerations; joints 1-2: rad, rad/s, N·m)"
                },
                Some(0.25),
            ),
        );
    }
    Ok(out)
}

/// The stated factor of a covered full-trace row: max|s| over the window reaches this fraction
/// of the a-priori band.
const FULL_TRACE_MIN_TIGHTNESS: f64 = 0.25;

/// The rows `robot-joint{1,2,3}-full-trace[-offset]` of the full robot's run on the circle
/// ([`full_robot_traces`]): an a-priori row that fails when max|s| leaves the full declared
/// plant's band where its fixed point closes, otherwise informational, with the reason and the
/// reduced loop's band for comparison (not a prediction of the full plant).
pub(crate) fn full_trace_rows(models: &Path) -> Result<Vec<Check>, VerifyError> {
    Ok(full_robot_traces(models)?
        .iter()
        .map(full_trace_row)
        .collect())
}

/// The row of `verify --certify` that decides joint `joint` (0-based) of the deployed robot: from
/// rest, or (with an initial offset) its region of attraction.
fn deployed_row(joint: usize, offset: bool) -> String {
    let n = joint + 1;
    if offset {
        format!("deployed-robot-joint{n}-attraction")
    } else {
        format!("deployed-robot-joint{n}")
    }
}

fn full_trace_row(r: &FullRobotJoint) -> Check {
    let (joint, s_max, e_max, [w0, w1]) = (r.joint, r.s_max, r.e_max, r.window);
    let (su, eu) = if joint == 2 {
        ("m/s", "m")
    } else {
        ("rad/s", "rad")
    };
    let claim = catalogue::robot_joint_full_trace(joint, r.offset);
    let src = "monolithic (nsa-experiment), robot-circle.toml, controller tsm: max |s| (controller's) over the steady-state window";
    let reduced_text = match &r.reduced_band {
        Ok(band) => {
            format!("reduced loop of the joint (exact state, ideal spring): band {band:.4e} {su}")
        }
        Err(e) => format!("reduced loop of the joint: {e}"),
    };
    match &r.full_band {
        Ok(band) => {
            let band = *band;
            Check::new(
                claim,
                format!("a priori, full declared plant (inner-loop lag, hysteresis, friction, encoder, estimator): band {band:.4e} {su}; {reduced_text}"),
                band,
                s_max,
                src,
                if s_max <= band {
                    Verdict::HoldsAfterCorrection
                } else {
                    Verdict::DoesNotHold
                },
                Some(Verdict::HoldsAfterCorrection),
                format!("max |e_true| over the window {e_max:.4e} {eu}"),
            )
            .a_priori(s_max / band, su, Some(FULL_TRACE_MIN_TIGHTNESS))
        }
        Err(reason) => Check::new(
            claim,
            format!("no a-priori prediction for the full declared plant of this joint: {reason}; {reduced_text} (for comparison only: it omits the inner loop, the encoder and the estimator)"),
            r.reduced_band.as_ref().map_or(f64::NAN, |b| *b),
            s_max,
            src,
            Verdict::Undecided,
            None,
            format!(
                "undecided a priori (the perturbation bound has no fixed point); the deployed loop's own verdict is row {} (verify --certify); informational: measured max |s| {s_max:.4e} {su}, max |e_true| {e_max:.4e} {eu} over [{w0}, {w1}] s; units {}",
                deployed_row(joint, r.offset),
                units(joint)
            ),
        )
        .informational(su),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::claims::model::Basis;
    use crate::robot::CASES_PER_JOINT;

    fn models() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
    }

    /// The full robot's rows: no joint's full declared plant closes a priori (the inner-loop
    /// lag and the estimator each break the fixed point, see the README), so all six are
    /// informational with finite measurements; a prediction that starts closing turns its row
    /// a-priori and this test must then be revisited.
    #[test]
    fn the_full_robot_rows_are_measured_and_informational() {
        let r = full_trace_rows(&models()).unwrap();
        assert_eq!(r.len(), 6);
        for c in &r {
            assert!(c.measured.is_finite() && c.measured > 0.0, "{c:?}");
            assert_eq!(c.basis, Basis::Informational, "{c:?}");
            assert_eq!(c.verdict, Verdict::Undecided, "{c:?}");
            assert!(c.detail.contains("deployed-robot-joint"), "{c:?}");
            assert!(!c.failed);
        }
    }

    #[test]
    fn the_rows_hold_without_a_mutant() {
        let r = generated_rows(&models(), 5, 0, CASES_PER_JOINT).unwrap();
        assert_eq!(r.len(), 3);
        for c in &r {
            assert!(!c.failed, "{c:?}");
            assert_eq!(c.basis, Basis::APriori);
            assert!(c.tightness >= 0.25 && c.tightness <= 1.0, "{c:?}");
        }
    }

    /// Each row fails (so `verify` exits 1) when the plant's inertia leaves the declared box
    /// (1.5 x) and when the law's alpha_t s term has its sign flipped.
    #[test]
    fn injected_bugs_make_each_row_fail() {
        for m in [
            crate::mutation::Mutant::RobotInertiaOutsideBox,
            crate::mutation::Mutant::FlippedAlphaS,
        ] {
            crate::mutation::set(m);
            let r = generated_rows(&models(), 5, 0, CASES_PER_JOINT);
            crate::mutation::set(crate::mutation::Mutant::None);
            for c in r.unwrap() {
                assert!(c.failed, "{m:?}: {} did not fail: {}", c.id, c.detail);
            }
        }
    }
}
