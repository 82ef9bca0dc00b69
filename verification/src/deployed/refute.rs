//! The other side of a row: the real plant simulated over the box (its corners, encoder-noise
//! seeds and disturbance waves), and a violation proved with point enclosures.
//!
//! * [`simulate`] runs `nsa_plant::Plant` and `nsa_control::Controller` in f64 exactly as
//!   `nsa_experiment::Experiment::run` does (the same loop, with the case's link inertia,
//!   damping, noise seed, initial offset, first-sample fault and a held external torque per
//!   sample): the deployed code, not the transcription.
//! * [`prove`] evaluates the transcription of [`crate::deployed::single_joint`] in affine
//!   arithmetic with every input a point (the case's parameters and its noise and disturbance
//!   values): the enclosure of e(t_k) holds the exact-real loop's value and the f64 run's, so a
//!   claimed band B is refuted at t_k when the enclosure lies wholly beyond it.

use serde::Serialize;

use nsa_control::OuterLaw;
use nsa_experiment::Experiment;
use nsa_plant::{Plant, PlantInputs, PlantParams};

use crate::certify::interval::Interval;
use crate::deployed::reach::{reach, BoxSpec, End, InputModel, Options};
use crate::deployed::single_joint::SingleJoint;
pub use crate::deployed::wave::Wave;
use crate::error::VerifyError;

/// One simulated point of a box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Case {
    /// J_l, b_l of the real plant.
    pub inertia: f64,
    pub damping: f64,
    /// The encoder noise seed.
    pub seed: u64,
    pub disturbance: Wave,
    /// Initial offset of the plant's rest position \[rad\].
    pub offset: f64,
    pub fault: bool,
}

/// What a simulation showed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    pub case: Case,
    /// max |e| over the steady window and before it \[rad\], and when the window's was reached.
    pub band: f64,
    pub transient: f64,
    pub t_worst: f64,
    /// Window samples with the motor torque at its limit, and with the inner clamp active.
    pub saturated: usize,
    pub clamped: usize,
    /// A run that ended early (diverged, plant or controller error), and its last sample.
    pub failure: Option<String>,
    pub k_last: usize,
}

/// The experiment with the case's plant: J_l, b_l and the noise seed replaced.
pub fn case_experiment(exp: &Experiment, case: &Case) -> Result<Experiment, VerifyError> {
    let mut e = exp.clone();
    let PlantParams::SingleJoint(mut p) = e.actual else {
        return Err(VerifyError::Setup(
            "a single-joint experiment is needed".into(),
        ));
    };
    p.link_inertia = case.inertia;
    p.joint.link_damping = case.damping;
    p.joint.encoder.seed = case.seed;
    e.actual = PlantParams::SingleJoint(p);
    e.initial_offset = [case.offset, 0.0, 0.0];
    e.first_sample_fault = case.fault;
    Plant::new(&e.actual).map_err(|err| VerifyError::Case(format!("{case:?}: {err}")))?;
    Ok(e)
}

/// The real plant and controller in f64 for one case (`Experiment::run`'s loop).
pub fn simulate(exp: &Experiment, law: &OuterLaw, case: &Case) -> Result<Outcome, VerifyError> {
    let e = case_experiment(exp, case)?;
    let run = |m: String| VerifyError::Run {
        run: format!("{case:?}"),
        detail: m,
    };
    let mut plant = e.plant().map_err(|x| run(x.to_string()))?;
    let mut ctrl = e.controller(*law).map_err(|x| run(x.to_string()))?;
    let (ts, t0) = (e.file.ts, e.file.t0);
    let [a, b] = e.file.steady_state_window;
    let lim = ctrl.model().drives[0].torque_limit;
    let kp = ctrl.model().drives[0].j_eq * e.file.inner.bandwidth * e.file.inner.bandwidth;
    let mut out = Outcome {
        case: *case,
        band: 0.0,
        transient: 0.0,
        t_worst: f64::NAN,
        saturated: 0,
        clamped: 0,
        failure: None,
        k_last: 0,
    };
    for k in 0..e.n_samples() {
        let t = t0 + k as f64 * ts;
        out.k_last = k;
        let po = plant.outputs();
        let mut y = nsa_plant::EncoderReadings {
            n_joints: 1,
            motor: std::array::from_fn(|i| po.joints[i].motor_encoder),
            link: std::array::from_fn(|i| po.joints[i].link_encoder),
        };
        if k == 0 && case.fault {
            y = nsa_experiment::first_sample_fault(&y);
        }
        let o = match ctrl.sample(t, &y) {
            Ok(o) => o,
            Err(err) => {
                out.failure = Some(format!("controller at t = {t}: {err}"));
                break;
            }
        };
        let err = o.diagnostics.reference.q[0] - po.joints[0].link_position;
        if t >= a - 1e-9 && t <= b + 1e-9 {
            if err.abs() > out.band {
                out.band = err.abs();
                out.t_worst = t;
            }
            out.saturated += usize::from(o.diagnostics.saturated[0]);
            // The clamp is active when |θ_r* − θ̃_r| > τ_max/K_p.
            let th_star =
                (y.link[0] + o.diagnostics.phi_star[0]) / ctrl.model().drives[0].drive_factor;
            out.clamped += usize::from((th_star - y.motor[0]).abs() > lim / kp);
        } else {
            out.transient = out.transient.max(err.abs());
        }
        if !err.is_finite() || err.abs() > e.file.abort_error {
            out.failure = Some(format!("diverged: |e| = {:.3e} at t = {t}", err.abs()));
            break;
        }
        let inputs = PlantInputs {
            motor_torque: o.motor_torque,
            external: [case.disturbance.at(k), 0.0, 0.0],
        };
        if let Err(x) = plant.advance(ts, &inputs) {
            out.failure = Some(format!("plant at t = {t}: {x}"));
            break;
        }
    }
    Ok(out)
}

/// The corners of the box, each with every seed and wave (deterministic order).
pub fn corner_cases(
    inertia: Interval,
    damping: Interval,
    seeds: &[u64],
    waves: &[Wave],
    offset: f64,
    fault: bool,
) -> Vec<Case> {
    let mut v = Vec::new();
    for j in [inertia.lo, inertia.hi] {
        for b in [damping.lo, damping.hi] {
            for &seed in seeds {
                for &w in waves {
                    v.push(Case {
                        inertia: j,
                        damping: b,
                        seed,
                        disturbance: w,
                        offset,
                        fault,
                    });
                }
            }
        }
    }
    v
}

/// Simulate every case on `threads` threads; results in the cases' order (deterministic).
pub fn simulate_all(
    exp: &Experiment,
    law: &OuterLaw,
    cases: &[Case],
    threads: usize,
) -> Result<Vec<Outcome>, VerifyError> {
    crate::deployed::parallel_map(cases, threads, |c| simulate(exp, law, c))
}

/// A band violation proved with point enclosures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Proof {
    pub case: Case,
    /// The sample and its time.
    pub k: usize,
    pub t: f64,
    /// The enclosure of e(t_k) \[rad\] (exact-real loop and f64 run), if the point run got there.
    pub e: Option<Interval>,
    /// Whether it lies wholly beyond ±B.
    pub proved: bool,
    /// Why the point run stopped early, if it did.
    pub stopped: Option<String>,
}

/// The transcription at the case's point (parameters, its seed's noise, its disturbance, all
/// points) in affine arithmetic up to sample `k`: the enclosure of e(t_k), and whether
/// |e(t_k)| > `band` is proved.
pub fn prove(
    exp: &Experiment,
    law: &OuterLaw,
    case: &Case,
    k: usize,
    band: f64,
    opt: &Options,
) -> Result<Proof, VerifyError> {
    let e = case_experiment(exp, case)?;
    let lp = SingleJoint::new(&e, law)?;
    let b = BoxSpec {
        inertia: Interval::point(case.inertia),
        damping: Interval::point(case.damping),
        inputs: InputModel::Point {
            wave: case.disturbance,
        },
        offset: Interval::point(case.offset),
        fault: case.fault,
    };
    let r = reach(
        &lp,
        &b,
        &Options {
            max_samples: k + 1,
            ..*opt
        },
    )?;
    let (t, _) = lp.reference_at(k)?;
    let enc = r.e.get(k).copied();
    Ok(Proof {
        case: *case,
        k,
        t,
        e: enc,
        proved: enc.is_some_and(|x| x.lo > band || x.hi < -band),
        stopped: match r.end {
            End::Completed => None,
            End::Stopped { t, reason } => Some(format!("at t = {t}: {reason}")),
        },
    })
}
