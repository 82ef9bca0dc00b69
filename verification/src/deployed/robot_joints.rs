//! The deployed robot rows' evidence: what can be said a priori about each joint of the full
//! 3-DOF robot with the shipped TSM gains on the circle (models/robot-circle.toml), and the real
//! robot (`nsa_experiment::Experiment::run`, plant and controller in f64: the deployed code)
//! over the row's box and from the attraction rows' offsets.
//!
//! # The declared box (each joint)
//! The experiment's plant (its mismatch: link masses × 1.10, damping × 1.5, springs × 0.95,
//! motor inertia × 1.05) with the link-mass factor ± 10 % and the damping factor ± 50 %
//! (the same relative box as the single-joint rows), the encoders' own noise and quantisation,
//! at rest on the reference at t0 (controller fresh); the band is claimed on the steady window
//! [4, 12] s.
//!
//! # What the analysis proves
//! Against the law's boundary layer, a refutation per joint ([`crate::deployed::robot_layer`]:
//! from rest each joint leaves |s_i| ≤ δ_i at a point of the box, proved with point enclosures
//! and replayed). No band, and the rows say why: the reduced per-joint prediction of
//! [`crate::robot`] (coupling and gravity model error bounded over the workspace) has no fixed
//! point for the shipped gains on joints 2 and 3 with the file's mismatch (its message is the
//! reason; joint 1's band is about the reduced loop, not the deployed one), and the box
//! reachability of the 3-joint deployed step ([`crate::deployed::robot_reach`]) stops in its
//! first sample at the motor friction (the readings' set spans a count). The certified
//! region of attraction is therefore empty; the offset runs are reported against it, and a run
//! that fails to recover from inside a (non-empty) certified region would fail the row.
//!
//! # Recovery
//! A run *recovers* on joint i when its max |e_i| over [[`SETTLE`], 12] s is at most the
//! smallest tested offset ([`RECOVERY_BAND`]): within half a second the error is below where
//! the smallest start put it, and stays there. Where a run from an offset does not recover, the
//! smallest such offset is proved a counterexample on the full robot with point enclosures
//! ([`crate::deployed::robot_proof`]): the region of attraction lies inside it.

use serde::Serialize;

use nsa_experiment::Experiment;

use crate::deployed::parallel_map;
use crate::deployed::robot_layer::{layer_evidence, JointLayer};
use crate::deployed::robot_proof::{prove_offset, RobotProof};
use crate::deployed::robot_reach::{robot_reach, RobotReach};
use crate::error::VerifyError;
use crate::robot::{predict_case, RobotCase, RobotSetup};

/// The initial offsets of the attraction runs: rad for joints 1 and 2, and a quarter of them
/// in metres for the prismatic joint 3 (20 mrad ↔ 5 mm, the offset the full-trace rows use).
pub const OFFSETS: [f64; 4] = [0.005, 0.01, 0.02, 0.04];

/// The offset of joint `joint` (0-based) for a nominal offset `o` of [`OFFSETS`].
pub fn joint_offset(joint: usize, o: f64) -> f64 {
    if joint == 2 {
        0.25 * o
    } else {
        o
    }
}

/// The recovery band of each joint \[rad, rad, m\]: the smallest tested offset.
pub const RECOVERY_BAND: [f64; 3] = [0.005, 0.005, 0.00125];

/// The settling time of the attraction claim \[s\]: the recovery band holds from t0 + SETTLE.
pub const SETTLE: f64 = 0.5;

/// Relative half-widths of the link-mass and damping factors of the box.
pub const INERTIA_REL: f64 = 0.10;
pub const DAMPING_REL: f64 = 0.50;

/// One run of the real robot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotRun {
    /// What was varied: "nominal", "corner J x0.90 b x0.50", "offset joint 2 +20 mrad", ...
    pub what: String,
    /// The factors on the file's link-mass and damping mismatch.
    pub inertia_factor: f64,
    pub damping_factor: f64,
    /// The initial offset per joint \[rad or m\], and the first-sample fault.
    pub offset: [f64; 3],
    pub fault: bool,
    /// max |e_i| over the steady window, and the fraction of window samples at the torque
    /// limit, per joint.
    pub max_error: Vec<f64>,
    pub saturation: Vec<f64>,
    /// A run that ended early.
    pub failure: Option<String>,
}

impl RobotRun {
    /// Did joint `joint` recover (max |e| in the window within its recovery band)?
    pub fn recovered(&self, joint: usize) -> bool {
        self.failure.is_none()
            && self
                .max_error
                .get(joint)
                .is_some_and(|e| *e <= RECOVERY_BAND[joint])
    }
}

/// What the analysis and the real robot show for the three joints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotEvidence {
    /// Per joint: the reduced per-joint prediction's band on s \[rad/s or m/s\] from rest,
    /// or why there is none.
    pub reduced_band: Vec<Result<f64, String>>,
    /// Per joint: the certified radius of initial offsets (None: the certified region is
    /// empty).
    pub certified_radius: Vec<Option<f64>>,
    /// The box's corners and its centre, from rest.
    pub corners: Vec<RobotRun>,
    /// Per joint: the runs from [`OFFSETS`] on that joint (nominal plant of the file).
    pub offsets: Vec<Vec<RobotRun>>,
    /// The first-sample fault (nominal plant of the file, from rest).
    pub fault: RobotRun,
    /// Per joint: the proof of the smallest offset from which the real robot does not recover
    /// (None: every tested offset recovers).
    pub proofs: Vec<Option<RobotProof>>,
    /// The box reachability of the deployed robot step from rest (where it stops): with the
    /// encoders' noise bound, and with the quantisation alone.
    pub reach: RobotReach,
    pub reach_quantisation_only: RobotReach,
    /// Per joint: the search for an exit from the law's boundary layer from rest over the box
    /// ([`crate::deployed::robot_layer`]).
    pub layer: Vec<JointLayer>,
}

struct Spec {
    what: String,
    /// The window of the metrics: the file's, or [SETTLE, end] for the attraction runs.
    settle: bool,
    inertia_factor: f64,
    damping_factor: f64,
    offset: [f64; 3],
    fault: bool,
}

fn run_one(exp: &Experiment, s: &Spec) -> Result<RobotRun, VerifyError> {
    let mut e = exp.clone();
    e.file.mismatch.link_inertia *= s.inertia_factor;
    e.file.mismatch.link_damping *= s.damping_factor;
    e.actual = e.file.mismatch.apply(&e.nominal);
    e.initial_offset = s.offset;
    e.first_sample_fault = s.fault;
    if s.settle {
        e.file.steady_state_window = [e.file.t0 + SETTLE, e.file.t0 + e.file.duration];
    }
    let law = e
        .law("tsm")
        .map_err(|x| VerifyError::Setup(format!("robot-circle: {x}")))?;
    let r = e.run("tsm", law, false).map_err(|x| VerifyError::Run {
        run: format!("robot-circle tsm, {}", s.what),
        detail: x.to_string(),
    })?;
    Ok(RobotRun {
        what: s.what.clone(),
        inertia_factor: s.inertia_factor,
        damping_factor: s.damping_factor,
        offset: s.offset,
        fault: s.fault,
        max_error: r.metrics.max_abs_error,
        saturation: r.metrics.saturation_fraction,
        failure: r.metrics.failure,
    })
}

fn specs() -> Vec<Spec> {
    let mut v = Vec::new();
    let plain = |what: String, fi: f64, fd: f64, offset: [f64; 3], fault: bool| Spec {
        settle: offset != [0.0; 3] || fault,
        what,
        inertia_factor: fi,
        damping_factor: fd,
        offset,
        fault,
    };
    for fi in [1.0 - INERTIA_REL, 1.0 + INERTIA_REL] {
        for fd in [1.0 - DAMPING_REL, 1.0 + DAMPING_REL] {
            v.push(plain(
                format!("corner J x{fi:.2} b x{fd:.2}"),
                fi,
                fd,
                [0.0; 3],
                false,
            ));
        }
    }
    v.push(plain("nominal".into(), 1.0, 1.0, [0.0; 3], false));
    for joint in 0..3 {
        for o in OFFSETS {
            let mut off = [0.0; 3];
            off[joint] = joint_offset(joint, o);
            v.push(plain(
                format!("offset joint {} +{}", joint + 1, off[joint]),
                1.0,
                1.0,
                off,
                false,
            ));
        }
    }
    v.push(plain("first-sample fault".into(), 1.0, 1.0, [0.0; 3], true));
    v
}

/// The evidence for the robot rows (models/robot-circle.toml under `models`), the runs on up
/// to `threads` threads (the result does not depend on it).
pub fn robot_evidence(
    models: &std::path::Path,
    threads: usize,
) -> Result<RobotEvidence, VerifyError> {
    let path = models.join("robot-circle.toml");
    let exp = Experiment::load(&path).map_err(|e| VerifyError::Setup(format!("{e}")))?;
    let setup = RobotSetup::from_experiment(&exp)?;
    let reduced_band = (0..3)
        .map(|joint| reduced_band(&exp, &setup, joint))
        .collect::<Result<Vec<_>, _>>()?;
    let specs = specs();
    let mut runs = parallel_map(&specs, threads, |s| run_one(&exp, s))?.into_iter();
    let corners: Vec<RobotRun> = runs.by_ref().take(5).collect();
    let offsets: Vec<Vec<RobotRun>> = (0..3)
        .map(|_| runs.by_ref().take(OFFSETS.len()).collect())
        .collect();
    let fault = runs
        .next()
        .ok_or_else(|| VerifyError::Case("the first-sample fault run is missing".into()))?;
    let law = exp
        .law("tsm")
        .map_err(|x| VerifyError::Setup(format!("robot-circle: {x}")))?;
    let failing: Vec<(usize, Option<f64>)> = (0..3)
        .map(|j| {
            let o = offsets[j]
                .iter()
                .find(|r| !r.recovered(j))
                .map(|r| r.offset[j]);
            (j, o)
        })
        .collect();
    let proofs = parallel_map(&failing, threads, |(j, o)| match o {
        Some(o) => {
            prove_offset(&exp, &law, *j, *o, RECOVERY_BAND[*j], exp.file.t0 + SETTLE).map(Some)
        }
        None => Ok(None),
    })?;
    let reach = robot_reach(&exp, &law, INERTIA_REL, DAMPING_REL, 1.0)?;
    let reach_quantisation_only = robot_reach(&exp, &law, INERTIA_REL, DAMPING_REL, 0.0)?;
    let layer = layer_evidence(&exp, &law, INERTIA_REL, DAMPING_REL, threads)?;
    Ok(RobotEvidence {
        layer,
        reach,
        reach_quantisation_only,
        proofs,
        certified_radius: (0..3).map(certified_radius).collect(),
        reduced_band,
        corners,
        offsets,
        fault,
    })
}

/// The certified radius of initial offsets of joint `joint` \[rad or m\]: none, since no
/// analysis of the deployed robot step certifies a band (see the module docs); the reduced
/// band is about the reduced loop and certifies nothing about the deployed one.
fn certified_radius(joint: usize) -> Option<f64> {
    if crate::mutation::active(crate::mutation::Mutant::DeployedRegionClaimed) {
        return Some(joint_offset(joint, OFFSETS[OFFSETS.len() - 1]));
    }
    None
}

/// The reduced per-joint prediction's band on s from rest with the file's mismatch (nothing
/// of a run enters it), or why it has none.
fn reduced_band(
    exp: &Experiment,
    setup: &RobotSetup,
    joint: usize,
) -> Result<Result<f64, String>, VerifyError> {
    let (params, reaching) = match exp.law("tsm") {
        Ok(nsa_control::OuterLaw::Tsm {
            params, reaching, ..
        }) => (params, reaching),
        _ => {
            return Err(VerifyError::Setup(
                "robot-circle.toml: no TSM controller named tsm".into(),
            ))
        }
    };
    let a = setup.amplitude[joint];
    let case = RobotCase {
        joint,
        tsm: params[joint],
        reaching,
        e0: 0.0,
        e_dot0: 0.0,
        ref_scale: if a > 0.0 {
            1.0 + setup.fit_residual[joint] / a
        } else {
            1.0
        },
        omega: setup.omega,
        dist_amplitude: 0.0,
        dist_freq_hz: 1.0,
        dist_phase: 0.0,
        link_inertia: exp.file.mismatch.link_inertia,
        payload: exp.file.mismatch.payload,
        damping_factor: exp.file.mismatch.link_damping,
    };
    Ok(predict_case(setup, &case)
        .map(|p| p.prediction.band.target)
        .map_err(|e| e.to_string()))
}
