//! The rows of the deployed loop (`verify --certify`): `deployed-single-joint-tsm`,
//! `-tsm-optimised` ([`crate::deployed::rows`]), `deployed-robot-joint{1,2,3}` and
//! `deployed-robot-joint{1,2,3}-attraction` ([`crate::deployed::robot_joints`]). Each is
//! certified (with the band it proves, expected to hold within its stated factor), refuted
//! (with the confirmed counterexample) or undecided (with the reason); never "no prediction".

use std::path::Path;
use std::time::Instant;

use nsa_experiment::Experiment;

use crate::claims::catalogue::Claim;
use crate::claims::model::{Basis, Check, ClaimsReport, Verdict};
use crate::claims::text::num;
use crate::deployed::robot_joints::{
    robot_evidence, RobotEvidence, RobotRun, DAMPING_REL, INERTIA_REL, RECOVERY_BAND, SETTLE,
};
use crate::deployed::robot_layer::JointLayer;
use crate::deployed::rows::{analyse, single_joint_rows, RowResult, Settings};
use crate::error::VerifyError;

/// What the deployed rows cost \[s\] (wall time, not part of the result).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeployedCost {
    pub single_joint: f64,
    pub robot: f64,
}

/// Append the deployed rows to `report` (models under `models`, up to `threads` threads; the
/// rows do not depend on it) and count those that fail their expectation.
pub fn add_deployed(
    report: &mut ClaimsReport,
    models: &Path,
    threads: usize,
) -> Result<DeployedCost, VerifyError> {
    let t = Instant::now();
    let exp = Experiment::load(&models.join("single-joint-sine.toml"))
        .map_err(|e| VerifyError::Setup(format!("{e}")))?;
    let settings = Settings {
        threads: threads.max(1),
        ..Settings::default()
    };
    let mut rows = Vec::new();
    for row in single_joint_rows() {
        rows.push(single_joint_row(&analyse(&exp, &row, &settings)?));
    }
    let single_joint = t.elapsed().as_secs_f64();
    let t = Instant::now();
    rows.extend(robot_rows(&robot_evidence(models, threads.max(1))?));
    let robot = t.elapsed().as_secs_f64();
    report.failed_checks += rows.iter().filter(|r| r.failed).count();
    report.strict_failures.extend(
        rows.iter()
            .filter(|c| c.own_prediction && c.verdict == Verdict::DoesNotHold)
            .map(|c| c.id.clone()),
    );
    report.checks.extend(rows);
    Ok(DeployedCost {
        single_joint,
        robot,
    })
}

/// The unit of joint `joint`'s error (joint 3 is prismatic).
fn units(joint: usize) -> &'static str {
    if joint == 2 {
        "m"
    } else {
        "rad"
    }
}

fn check(claim: Claim, computed: String, verdict: Verdict, units: &str) -> Check {
    Check {
        id: claim.id.into_owned(),
        claim: claim.claim.into_owned(),
        paper: claim.paper.into_owned(),
        computed,
        predicted: f64::NAN,
        measured: f64::NAN,
        source: String::new(),
        verdict,
        expected: None,
        failed: false,
        detail: String::new(),
        basis: Basis::APriori,
        tightness: f64::NAN,
        units: units.into(),
        min_tightness: None,
        own_prediction: true,
    }
}

/// The row of one single-joint analysis.
pub(crate) fn single_joint_row(r: &RowResult) -> Check {
    use crate::deployed::rows::Verdict as V;
    let d = &r.declared;
    let claim = Claim::owned(
        r.row.name.clone(),
        format!(
            "Single joint, the shipped '{}' law on the full NSA joint as deployed (controller \
             and plant step, bitwise the shipped loop at f64): for J_l in [{}, {}] kg m^2, b_l \
             in [{}, {}] N m s/rad, encoder noise |w| <= {} counts on top of the quantisation \
             and |tau_ext| <= {} N m held per sample, from the experiment's start, |e(t_k)| \
             stays in a band certified on the deployed loop on the window [{}, {}] s; at the \
             least, where the box meets the box of the reduced-loop certificate for the same \
             gains and the experiment's sine (J/J^, b/b^ within +-10 %, D = 0.01 N m), the \
             deployed loop keeps that certificate's promise: once |s| <= S_t with e, e_dot in \
             its region, |s| <= S_t at every later sample",
            r.row.law,
            num(d.inertia.lo),
            num(d.inertia.hi),
            num(d.damping.lo),
            num(d.damping.hi),
            num(d.noise_bound),
            num(d.disturbance),
            d.window[0],
            d.window[1]
        ),
        "bounded D is rejected to a neighbourhood of s = 0 (Eq. (34)); TSM error about 0.001 \
         rad (§5.2)"
            .into(),
    );
    let sim = &r.simulated;
    let measured = format!(
        "the real plant over {} cases of the box (corners x seeds x +-D waves, and the centre): \
         worst |e| = {} rad in the window (J_l = {}, b_l = {}, seed {}, at t = {} s)",
        sim.cases,
        num(sim.worst.band),
        num(sim.worst.case.inertia),
        num(sim.worst.case.damping),
        sim.worst.case.seed,
        num(sim.worst.t_worst)
    );
    let mut c = match &r.verdict {
        V::Certified {
            band,
            transient,
            factor,
            ..
        } => {
            let mut c = check(
                claim,
                format!(
                    "certified: |e| <= {} rad on the window (transient <= {} rad) over the \
                     whole box, {} sub-boxes; {measured}",
                    num(*band),
                    num(*transient),
                    r.sub_boxes
                ),
                Verdict::Holds,
                "rad",
            );
            c.predicted = *band;
            c.tightness = 1.0 / factor;
            c.expected = Some(Verdict::Holds);
            c.min_tightness = Some(1.0 / r.row.stated_factor);
            c
        }
        V::Refuted { case, proof } => {
            let mut c = check(
                claim,
                format!(
                    "refuted: J_l = {}, b_l = {}, seed {}, offset {} rad diverges (the real \
                     plant: {}); the point enclosure of e at t = {} s is {:?}, beyond the \
                     abort level",
                    num(case.case.inertia),
                    num(case.case.damping),
                    case.case.seed,
                    num(case.case.offset),
                    case.failure.as_deref().unwrap_or("-"),
                    num(proof.t),
                    proof.e
                ),
                Verdict::DoesNotHold,
                "rad",
            );
            c.detail = format!("{proof:?}");
            c
        }
        V::TheoryRefuted { promise, exit } => {
            let mut c = check(
                claim,
                theory_text(promise, exit, &measured),
                Verdict::DoesNotHold,
                "rad",
            );
            c.detail = format!("{exit:?}");
            // The row tests the shipped controller against the theory, not a prediction of ours.
            c.own_prediction = false;
            c
        }
        V::Undecided { reason } => {
            let mut c = check(
                claim,
                format!("undecided; {measured}"),
                Verdict::Undecided,
                "rad",
            );
            c.detail = reason.clone();
            c
        }
    };
    c.measured = sim.worst.band;
    c.source = "nsa_plant::Plant + nsa_control::Controller in f64 over the box".into();
    if let Some(f) = c.min_tightness {
        let t = c.tightness;
        c = c.a_priori(t, "rad", Some(f));
    }
    c
}

/// The computed text of a row whose theory's promise the deployed loop breaks.
fn theory_text(
    p: &crate::deployed::theory::Promise,
    x: &crate::deployed::theory::BandExit,
    measured: &str,
) -> String {
    let iv = |i: Option<crate::certify::interval::Interval>| {
        i.map_or("-".to_string(), |i| format!("[{:.6e}, {:.6e}]", i.lo, i.hi))
    };
    let c = &x.candidate;
    format!(
        "refuted: the theory's band |s| <= {} rad/s (the reduced-loop certificate {}, {} on \
         the reduced loop) is left by the deployed loop at J_l = {}, b_l = {}, tau_ext {:?}, \
         link-reading bias {:?} counts (noise |w| <= {} counts, the bound {} counts): the point \
         enclosure of s at t = {} s is {} with e, e_dot in the region, at t = {} s it is {}, \
         above S_t; the real plant and controller with the same sequence: s = {}, {} rad/s; \
         continued, max|s| over the window = {} S_t; {measured}",
        num(p.band),
        p.certificate,
        if p.certified {
            "certified"
        } else {
            "not certified"
        },
        num(c.inertia),
        num(c.damping),
        c.disturbance,
        c.link_bias,
        num(x.max_noise),
        num(x.noise_bound),
        num(x.t_in.unwrap_or(f64::NAN)),
        iv(x.s_in),
        num(x.t_out.unwrap_or(f64::NAN)),
        iv(x.s_out),
        num(x.s_real_in.unwrap_or(f64::NAN)),
        num(x.s_real_out.unwrap_or(f64::NAN)),
        num(x.real_window_max),
    )
}

fn runs_text(runs: &[RobotRun], joint: usize) -> String {
    runs.iter()
        .map(|r| {
            format!(
                "{}: max|e{}| {} {}{}{}",
                r.what,
                joint + 1,
                num(r.max_error.get(joint).copied().unwrap_or(f64::NAN)),
                units(joint),
                if r.saturation.get(joint).copied().unwrap_or(0.0) > 0.0 {
                    format!(", at the torque limit {:.1} %", 100.0 * r.saturation[joint])
                } else {
                    String::new()
                },
                r.failure
                    .as_ref()
                    .map_or(String::new(), |f| format!(", failed: {f}"))
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The rows `deployed-robot-joint{i}` and `deployed-robot-joint{i}-attraction`.
pub(crate) fn robot_rows(ev: &RobotEvidence) -> Vec<Check> {
    let mut out = Vec::new();
    for joint in 0..3 {
        out.push(robot_joint_row(ev, joint));
    }
    for joint in 0..3 {
        out.push(attraction_row(ev, joint));
    }
    out
}

/// What the box reachability of the robot step from rest showed.
fn reach_text(ev: &RobotEvidence) -> String {
    let r = &ev.reach;
    format!(
        "the box reachability of the 3-joint deployed step from rest (link-mass factor in [{}, \
         {}], damping factor in [{}, {}], every reading's noise a fresh symbol within the \
         encoders' bound, {} kept symbols) {}; it enclosed {} samples (to t = {} s), |e| <= \
         [{}, {}, {}] there, the last enclosures {} wide; with the quantisation alone (no \
         noise) it {}",
        num(r.mass_factor.lo),
        num(r.mass_factor.hi),
        num(r.damping_factor.lo),
        num(r.damping_factor.hi),
        crate::deployed::robot_reach::KEEP,
        r.stopped
            .as_ref()
            .map_or("encloses the whole run".to_string(), |s| format!(
                "stops {s}"
            )),
        r.samples,
        num(r.t_last),
        num(r.e_bound[0]),
        num(r.e_bound[1]),
        num(r.e_bound[2]),
        r.e_width_last
            .iter()
            .map(|w| num(*w))
            .collect::<Vec<_>>()
            .join(", "),
        ev.reach_quantisation_only
            .stopped
            .as_ref()
            .map_or("encloses the whole run".to_string(), |s| format!(
                "stops {s}"
            )),
    )
}

/// The computed text of a robot row's boundary-layer search, and whether an exit is proved.
fn layer_text(l: &JointLayer, u: &str) -> (bool, String) {
    let iv = |i: Option<crate::certify::interval::Interval>| {
        i.map_or("-".to_string(), |i| format!("[{:.6e}, {:.6e}]", i.lo, i.hi))
    };
    let search = format!(
        "{} of {} candidates (the box's centre and corners x mid-count readings, the joint's \
         link reading unbiased, +-1 count, +-1-count square waves) leave the layer in the f64 \
         transcription (bitwise the real loop); max|s{j}|/delta{j} over [{}, {}] s: {} over \
         the search (J x{}, b x{}, bias {:?}), {} for the experiment's plant with unbiased \
         readings",
        l.exits,
        l.candidates,
        l.window[0],
        l.window[1],
        num(l.max_ratio),
        num(l.max_ratio_at.mass_factor),
        num(l.max_ratio_at.damping_factor),
        l.max_ratio_at.link_bias,
        num(l.nominal_ratio),
        j = l.joint + 1,
    );
    match &l.exit {
        Some(x) if x.proved => {
            let c = &x.candidate;
            (
                true,
                format!(
                    "refuted: the layer |s{j}| <= {} {u}/s is left at J x{}, b x{} (factors on \
                     the experiment's mismatch), link-reading bias {:?} counts (noise |w| <= {} \
                     counts, the bound {} counts): the point enclosure of s{j} at t = {} s is \
                     {} (in the layer), at t = {} s it is {} (outside); the real plant and \
                     controller with the same sequence: s{j} = {}, {}; {search}",
                    num(l.delta),
                    num(c.mass_factor),
                    num(c.damping_factor),
                    c.link_bias,
                    num(x.max_noise),
                    num(x.noise_bound),
                    num(x.t_in.unwrap_or(f64::NAN)),
                    iv(x.s_in),
                    num(x.t.unwrap_or(f64::NAN)),
                    iv(x.s),
                    num(x.s_real_in.unwrap_or(f64::NAN)),
                    num(x.s_real.unwrap_or(f64::NAN)),
                    j = l.joint + 1,
                ),
            )
        }
        Some(x) => (
            false,
            format!(
                "no exit from the layer |s{}| <= {} proved: the earliest candidates' point \
                 enclosures {}; {search}",
                l.joint + 1,
                num(l.delta),
                x.stopped
                    .as_deref()
                    .unwrap_or("were not confirmed by the real plant's replay")
            ),
        ),
        None => (
            false,
            format!(
                "no candidate leaves the layer |s{}| <= {}: no counterexample; {search}",
                l.joint + 1,
                num(l.delta)
            ),
        ),
    }
}

fn robot_joint_row(ev: &RobotEvidence, joint: usize) -> Check {
    let u = units(joint);
    let l = &ev.layer[joint];
    let claim = Claim::owned(
        format!("deployed-robot-joint{}", joint + 1),
        format!(
            "Joint {j} of the full 3-DOF robot as deployed, the shipped TSM gains on the circle: \
             for the link-mass factor x(1 +- {INERTIA_REL}) and the damping factor x(1 +- \
             {DAMPING_REL}) around the experiment's, every encoder-noise sequence within the \
             encoders' bound, from rest on the reference, |e{j}| stays in a certified band on \
             the window [4, 12] s; at the least, the joint keeps the promise of the law's \
             Lyapunov argument with the saturated reaching law (V = s^2/2, sat(s/delta) of Eq. \
             (16)): the boundary layer |s{j}| <= delta{j} = {} {u}/s of the true state (s{j} = 0 \
             at rest on the reference), once in it, is never left",
            num(l.delta),
            j = joint + 1,
        ),
        "each joint of the 3-DOF robot tracks under the TSM law (§5.3, Figure 9), robust by \
         Eq. (24)-(34); finite-time reaching of the sliding surface (§4)"
            .into(),
    );
    let reduced = match &ev.reduced_band[joint] {
        Ok(b) => format!("the reduced per-joint loop's band |s| <= {} (not about the deployed loop)", num(*b)),
        Err(e) => format!("the reduced per-joint prediction (coupling and gravity error bounded over the workspace): {e}"),
    };
    let worst = ev
        .corners
        .iter()
        .map(|r| r.max_error.get(joint).copied().unwrap_or(f64::NAN))
        .fold(0.0, f64::max);
    let failed: Vec<&RobotRun> = ev.corners.iter().filter(|r| r.failure.is_some()).collect();
    let (refuted, layer) = layer_text(l, u);
    let rest = format!(
        "no band certified: {reduced}; {}; the real robot over the box's corners and centre: \
         worst max|e{}| = {} {u} in the window{}",
        reach_text(ev),
        joint + 1,
        num(worst),
        if failed.is_empty() {
            ", no run fails".to_string()
        } else {
            format!("; {} run(s) fail", failed.len())
        }
    );
    let (verdict, computed) = if refuted {
        (Verdict::DoesNotHold, format!("{layer}; {rest}"))
    } else {
        (Verdict::Undecided, format!("undecided: {layer}; {rest}"))
    };
    let mut c = check(claim, computed, verdict, u);
    // The row tests the shipped controller against the theory, not a prediction of ours.
    c.own_prediction = false;
    c.measured = worst;
    c.source = "the f64 transcription and nsa_plant::Plant + nsa_control::Controller (replay); \
                nsa_experiment::Experiment::run over the box's corners"
        .into();
    c.detail = format!("{:?}; {}", l.exit, runs_text(&ev.corners, joint));
    c
}

fn attraction_row(ev: &RobotEvidence, joint: usize) -> Check {
    let u = units(joint);
    let band = RECOVERY_BAND[joint];
    let largest = ev.offsets[joint]
        .iter()
        .map(|r| r.offset[joint].abs())
        .fold(0.0, f64::max);
    let claim = Claim::owned(
        format!("deployed-robot-joint{}-attraction", joint + 1),
        format!(
            "Joint {} of the full 3-DOF robot as deployed returns from every initial offset up \
             to {} {u} (and from the first-sample fault) to |e{}| <= {} {u}, from t0 + {SETTLE} \
             s to the end of the circle; the region of offsets it provably returns from is \
             predicted before any run, and a run failing inside it fails the row",
            joint + 1,
            num(largest),
            joint + 1,
            num(band)
        ),
        "(not a paper claim: the region of attraction of the deployed loop)".into(),
    );
    let runs: Vec<&RobotRun> = ev.offsets[joint]
        .iter()
        .chain(std::iter::once(&ev.fault))
        .collect();
    let radius = ev.certified_radius[joint];
    // Inside the certified region: its offsets, and the first-sample fault from rest.
    let inside = |r: &RobotRun| radius.is_some_and(|rad| r.offset[joint].abs() <= rad);
    let bad: Vec<&RobotRun> = runs
        .iter()
        .copied()
        .filter(|r| inside(r) && !r.recovered(joint))
        .collect();
    let shown: Vec<RobotRun> = runs.iter().map(|r| (*r).clone()).collect();
    let recovered: Vec<String> = runs
        .iter()
        .filter(|r| !r.fault && r.recovered(joint))
        .map(|r| num(r.offset[joint]))
        .collect();
    let not: Vec<String> = runs
        .iter()
        .filter(|r| !r.fault && !r.recovered(joint))
        .map(|r| num(r.offset[joint]))
        .collect();
    let outside = format!(
        "the real robot recovers from offsets {} {u}{}; with the first-sample fault it {}",
        if recovered.is_empty() {
            "none".into()
        } else {
            recovered.join(", ")
        },
        if not.is_empty() {
            " (every tested offset)".to_string()
        } else {
            format!(", not from {} {u}", not.join(", "))
        },
        if ev.fault.recovered(joint) {
            "recovers"
        } else {
            "does not recover"
        }
    );
    let empty = format!("certified region: empty ({})", reach_text(ev));
    let (verdict, computed) = match radius {
        None => match &ev.proofs[joint] {
            Some(p) if p.proved => (
                Verdict::DoesNotHold,
                format!(
                    "refuted on the full robot: from {} {u} on joint {} (the experiment's plant, \
                     a noise sequence with |w| <= {} counts, within the encoders' bound {} \
                     counts) the point enclosure of e{} at t = {} s is [{:.6e}, {:.6e}] {u}, \
                     above the band; the real plant and controller with the same sequence: e{} = {} {u} \
                     there, max|e{}| = {} {u} from t0 + {SETTLE} s; {empty}; outside it {outside}",
                    num(p.offset),
                    joint + 1,
                    num(p.max_noise),
                    num(p.noise_bound),
                    joint + 1,
                    num(p.t.unwrap_or(f64::NAN)),
                    p.e.map_or(f64::NAN, |e| e.lo),
                    p.e.map_or(f64::NAN, |e| e.hi),
                    joint + 1,
                    num(p.e_real.unwrap_or(f64::NAN)),
                    joint + 1,
                    num(p.real_window_max),
                ),
            ),
            Some(p) => (
                Verdict::Undecided,
                format!(
                    "{empty}; outside it {outside}; the failure from {} {u} is not proved: \
                     the point enclosure {}",
                    num(p.offset),
                    p.stopped.as_deref().unwrap_or("did not exceed the band")
                ),
            ),
            None => (Verdict::Undecided, format!("{empty}; outside it {outside}")),
        },
        Some(rad) => (
            if bad.is_empty() {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            format!(
                "certified region |offset| <= {} {u}; {} run(s) inside it fail to recover; \
                 {outside}",
                num(rad),
                bad.len()
            ),
        ),
    };
    let mut c = check(claim, computed, verdict, u);
    c.predicted = radius.unwrap_or(f64::NAN);
    c.measured = runs
        .iter()
        .filter(|r| !r.fault && r.recovered(joint))
        .map(|r| r.offset[joint].abs())
        .fold(f64::NAN, f64::max);
    c.expected = radius.map(|_| Verdict::Holds);
    c.failed = c.expected.is_some_and(|e| e != c.verdict);
    // Without a certified region the row tests the shipped controller, not our prediction.
    c.own_prediction = radius.is_some();
    c.source = "nsa_experiment::Experiment::run from the offsets (predicted: the certified \
                radius; measured: the largest offset recovered from)"
        .into();
    c.detail = runs_text(&shown, joint);
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mutation::{self, Mutant};

    fn models() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models")
    }

    /// The robot rows: the from-rest rows refuted against the law's boundary layer (an exit
    /// proved with point enclosures and replayed), the attraction rows undecided but joint
    /// 2's, refuted with the proved counterexample from 20 mrad (never "no prediction"); a
    /// claimed region containing 20 and 40 mrad (the mutant) fails that row.
    #[test]
    fn the_robot_rows_are_decided_where_proved_and_a_claimed_region_is_checked() {
        let t = std::time::Instant::now();
        let rows = robot_rows(&robot_evidence(&models(), 2).unwrap());
        eprintln!("robot evidence: {:.1} s", t.elapsed().as_secs_f64());
        for r in &rows {
            eprintln!("{}: {:?}: {}", r.id, r.verdict, r.computed);
        }
        let ids: Vec<&str> = rows.iter().map(|r| r.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "deployed-robot-joint1",
                "deployed-robot-joint2",
                "deployed-robot-joint3",
                "deployed-robot-joint1-attraction",
                "deployed-robot-joint2-attraction",
                "deployed-robot-joint3-attraction"
            ]
        );
        for (i, r) in rows.iter().enumerate() {
            let want = if i < 3 || i == 4 {
                Verdict::DoesNotHold
            } else {
                Verdict::Undecided
            };
            assert_eq!(r.verdict, want, "{r:?}");
            assert!(!r.failed, "{r:?}");
            assert_eq!(r.basis, Basis::APriori);
        }
        for r in &rows[..3] {
            assert!(
                r.computed.starts_with("refuted: the layer |s"),
                "{}",
                r.computed
            );
        }
        assert!(
            rows[4].computed.contains("not from 0.0200, 0.0400 rad")
                && rows[4]
                    .computed
                    .starts_with("refuted on the full robot: from 0.0200 rad"),
            "{}",
            rows[4].computed
        );
        mutation::set(Mutant::DeployedRegionClaimed);
        let ev = robot_evidence(&models(), 1);
        mutation::set(Mutant::None);
        let rows = robot_rows(&ev.unwrap());
        assert!(rows[4].failed, "{:?}", rows[4]);
        assert_eq!(rows[4].verdict, Verdict::DoesNotHold);
        assert!(!rows[3].failed && !rows[5].failed, "{rows:?}");
    }
}
