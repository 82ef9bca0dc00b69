//! A counterexample of the full robot proved with point enclosures and confirmed by the real
//! plant: the experiment's plant and gains, an initial offset on one joint, and one concrete
//! encoder-noise sequence within the encoders' own bound.
//!
//! The noise sequence is chosen as the run goes: for each reading, w = ⌊m⌋ + ½ − m with m the
//! midpoint of the enclosure of x/Δ, so that x/Δ + w sits mid-count (|w| ≤ ½ count, inside the
//! bound 8.572 σ = 1.71 counts of the robot's encoders). The quantiser then decides its count
//! for the whole enclosure, the controller receives point readings, and the enclosure of the
//! plant state only carries the rounding of the arithmetic (affine arithmetic,
//! [`crate::deployed::affine`], order reduced every sample). The same sequence replayed through
//! the real `Plant` and `Controller` in f64 is the confirmation; the proof is the first sample
//! of the claim's window at which the enclosure of |e_i| lies wholly above the claimed band.

use serde::Serialize;

use nsa_control::RefSample;
use nsa_experiment::Experiment;
use nsa_plant::{EncoderReadings, PlantInputs};

use crate::certify::interval::Interval;
use crate::deployed::affine::{Affine, Form, Limits, Scope};
use crate::deployed::controller::Estimator;
use crate::deployed::reach::failure_reason;
use crate::deployed::reduce::{self, Basis};
use crate::deployed::robot_step::{RobotLoop, RobotSample, RobotState};
use crate::error::VerifyError;

/// Non-persistent symbols kept by the reduction after each sample.
pub const KEEP: usize = 400;

/// The result of one proof attempt.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotProof {
    /// The joint (0-based) and its initial offset \[rad or m\].
    pub joint: usize,
    pub offset: f64,
    /// The claimed band on |e_joint| in the window \[rad or m\].
    pub band: f64,
    /// The sample and time of the proof, and the enclosure of e_joint there.
    pub k: Option<usize>,
    pub t: Option<f64>,
    pub e: Option<Interval>,
    /// The f64 replay (the real plant and controller) at that sample, and whether it lies in
    /// the enclosure.
    pub e_real: Option<f64>,
    pub consistent: bool,
    /// The largest |w| of the chosen sequence \[counts\] and the encoders' bound.
    pub max_noise: f64,
    pub noise_bound: f64,
    /// The window's start \[s\]; the real replay's max |e_joint| over the window.
    pub from_s: f64,
    pub real_window_max: f64,
    /// Proved: the enclosure lies wholly above the band, the replay agrees, |w| within bound.
    pub proved: bool,
    /// Why the point run stopped early, if it did.
    pub stopped: Option<String>,
    /// The widest enclosure of e_joint seen up to the proof \[rad or m\].
    pub max_width: f64,
}

/// The chosen noise for a reading of `x` with resolution `res`: mid-count for the enclosure.
pub(crate) fn centring(x: Interval, res: f64) -> f64 {
    let m = x.mid() / res;
    m.floor() + 0.5 - m
}

pub(crate) fn save(st: &RobotState<Affine>) -> Vec<Form> {
    let mut v: Vec<Form> = st.x.iter().map(|a| a.form()).collect();
    for i in 0..3 {
        for e in [&st.link[i], &st.motor[i]] {
            v.extend([e.prev.form(), e.vel.form(), e.acc.form()]);
        }
        v.push(st.phi_star_prev[i].form());
        v.push(st.phi_star_rate[i].form());
    }
    v
}

pub(crate) fn restore(f: &[Form], like: &RobotState<Affine>) -> RobotState<Affine> {
    let a: Vec<Affine> = f.iter().map(Affine::from_form).collect();
    let mut st = *like;
    st.x.copy_from_slice(&a[..15]);
    for i in 0..3 {
        let b = 15 + 8 * i;
        let est = |o: usize, init: bool| Estimator {
            initialised: init,
            prev: a[b + o],
            vel: a[b + o + 1],
            acc: a[b + o + 2],
        };
        st.link[i] = est(0, like.link[i].initialised);
        st.motor[i] = est(3, like.motor[i].initialised);
        st.phi_star_prev[i] = a[b + 6];
        st.phi_star_rate[i] = a[b + 7];
    }
    st
}

/// What [`point_walk`] fed and saw: the noise sequence (per sample, per joint \[link, motor\]
/// counts), its largest |w|, and why the run stopped early, if it did.
pub(crate) struct PointWalk {
    pub ws: Vec<[[f64; 2]; 3]>,
    pub max_noise: f64,
    pub stopped: Option<String>,
}

/// The point-enclosure run of the robot loop `lp` from the plant state `plant_state`, as both
/// robot proofs take it: at each sample, `readings(k, t, r, state)` chooses the noise of the
/// sample's readings from the state before the step (None stops the run), the step runs, and
/// `after(k, t, sample)` sees its outputs (true stops the run). After each step the plant's
/// forms are reduced together to `keep` symbols (their correlations kept); the controller's are
/// boxed one by one, each in a symbol of its own (their inputs are point readings: no
/// correlation to keep, and a shared basis would lend them the plant's widths).
pub(crate) fn point_walk(
    lp: &RobotLoop,
    plant_state: &[f64],
    keep: usize,
    mut readings: impl FnMut(usize, f64, &RefSample, &RobotState<Affine>) -> Option<[[f64; 2]; 3]>,
    mut after: impl FnMut(usize, f64, &RobotSample<Affine>) -> bool,
) -> Result<PointWalk, VerifyError> {
    let mut walk = PointWalk {
        ws: Vec::new(),
        max_noise: 0.0,
        stopped: None,
    };
    let scope = Scope::open(Limits::default()).map_err(VerifyError::Setup)?;
    let st0 = lp
        .initial_state::<Affine>(plant_state)
        .ok_or_else(|| VerifyError::Setup("robot plant state of 16 entries expected".into()))?;
    let mut forms = save(&st0);
    let mut like = st0;
    for k in 0..lp.n_samples {
        let (t, r) = lp.reference_at(k)?;
        scope.reset();
        let st = restore(&forms, &like);
        let Some(w) = readings(k, t, &r, &st) else {
            break;
        };
        for wi in w.iter().flatten() {
            walk.max_noise = walk.max_noise.max(wi.abs());
        }
        walk.ws.push(w);
        let (next, s) = match lp.step(k, &r, &st, &w, false) {
            Ok(x) => x,
            Err(f) => {
                walk.stopped = Some(format!("at t = {t}: {}", failure_reason(&f, &scope)));
                break;
            }
        };
        if let Some(why) = scope.failure() {
            walk.stopped = Some(format!("at t = {t}: {why}"));
            break;
        }
        if after(k, t, &s) {
            break;
        }
        let mut f = save(&next);
        reduce::reduce(&mut f[..15], 0, keep, Basis::Pca, &scope).map_err(VerifyError::Setup)?;
        reduce::reduce(&mut f[15..], 0, 0, Basis::Raw, &scope).map_err(VerifyError::Setup)?;
        forms = f;
        like = next;
    }
    Ok(walk)
}

/// The real plant and controller in f64 with the noise sequence `w` (per sample, per joint
/// \[link, motor\] counts) replayed: the plant's state (t, then 15 entries) at each sample
/// before its step, and after the last step.
pub(crate) fn replay_states(
    exp: &Experiment,
    law: &nsa_control::OuterLaw,
    lp: &RobotLoop,
    w: &[[[f64; 2]; 3]],
) -> Result<Vec<Vec<f64>>, VerifyError> {
    let run = |m: String| VerifyError::Run {
        run: "robot replay".into(),
        detail: m,
    };
    let mut plant = exp.plant().map_err(|x| run(x.to_string()))?;
    let mut ctrl = exp.controller(*law).map_err(|x| run(x.to_string()))?;
    let mut out = Vec::with_capacity(w.len());
    for (k, wk) in w.iter().enumerate() {
        let (t, _) = lp.reference_at(k)?;
        let s = plant.state().to_vec();
        let mut y = EncoderReadings {
            n_joints: 3,
            ..Default::default()
        };
        for i in 0..3 {
            let (rl, rm) = lp.resolutions(i);
            y.link[i] = crate::deployed::plant::quantise(s[1 + 5 * i + 2], rl, wk[i][0]);
            y.motor[i] = crate::deployed::plant::quantise(s[1 + 5 * i], rm, wk[i][1]);
        }
        if crate::mutation::active(crate::mutation::Mutant::DeployedRobotReplayOwnNoise) {
            // The plant's own readings (its seeded noise), not the chosen sequence.
            y = plant.encoders();
        }
        out.push(s);
        let o = ctrl.sample(t, &y).map_err(|x| run(x.to_string()))?;
        let inputs = PlantInputs {
            motor_torque: o.motor_torque,
            external: [0.0; 3],
        };
        plant
            .advance(exp.file.ts, &inputs)
            .map_err(|x| run(x.to_string()))?;
    }
    out.push(plant.state().to_vec());
    Ok(out)
}

/// [`replay_states`] as e_joint per sample of `w`.
fn replay(
    exp: &Experiment,
    law: &nsa_control::OuterLaw,
    lp: &RobotLoop,
    w: &[[[f64; 2]; 3]],
    joint: usize,
) -> Result<Vec<f64>, VerifyError> {
    let states = replay_states(exp, law, lp, w)?;
    states[..w.len()]
        .iter()
        .enumerate()
        .map(|(k, s)| Ok(lp.reference_at(k)?.1.q[joint] - s[1 + 5 * joint + 2]))
        .collect()
}

/// Prove that joint `joint` of the robot of `exp` (law `law`, the plant's own parameters) from
/// the initial offset `offset` on that joint has |e_joint| > `band` at a sample of the window
/// [`from_s`, end], with a noise sequence chosen as in the module docs, and replay it in f64.
pub fn prove_offset(
    exp: &Experiment,
    law: &nsa_control::OuterLaw,
    joint: usize,
    offset: f64,
    band: f64,
    from_s: f64,
) -> Result<RobotProof, VerifyError> {
    let mut e = exp.clone();
    e.initial_offset = [0.0; 3];
    e.initial_offset[joint] = offset;
    let lp = RobotLoop::new(&e, law)?;
    let plant = e.plant().map_err(|x| VerifyError::Setup(x.to_string()))?;
    let noise_bound = (0..3)
        .map(|i| lp.joints[i].encoder.noise_counts * crate::deployed::plant::NOISE_SIGMAS)
        .fold(f64::INFINITY, f64::min);
    let mut out = RobotProof {
        joint,
        offset,
        band,
        k: None,
        t: None,
        e: None,
        e_real: None,
        consistent: false,
        max_noise: 0.0,
        noise_bound,
        from_s,
        real_window_max: 0.0,
        proved: false,
        stopped: None,
        max_width: 0.0,
    };
    let walk = point_walk(
        &lp,
        plant.state(),
        KEEP,
        |_, _, _, st| {
            Some(std::array::from_fn(|i| {
                let (rl, rm) = lp.resolutions(i);
                [
                    centring(st.x[5 * i + 2].range(), rl),
                    centring(st.x[5 * i].range(), rm),
                ]
            }))
        },
        |k, t, s| {
            let ej = s.e[joint].range();
            out.max_width = out.max_width.max(ej.hi - ej.lo);
            let in_window = t >= from_s - 1e-9;
            if in_window && (ej.lo > band || ej.hi < -band) {
                out.k = Some(k);
                out.t = Some(t);
                out.e = Some(ej);
                return true;
            }
            false
        },
    )?;
    let ws = walk.ws;
    (out.max_noise, out.stopped) = (walk.max_noise, walk.stopped);
    let real = replay(&e, law, &lp, &ws, joint)?;
    if let (Some(k), Some(ej)) = (out.k, out.e) {
        let v = real[k];
        out.e_real = Some(v);
        out.consistent = ej.contains(v);
    }
    out.proved = out.k.is_some() && out.consistent && out.max_noise <= out.noise_bound;
    // The replay over the whole window (the run continues past the proof's sample).
    let full = if out.k.is_some() && ws.len() < lp.n_samples {
        let mut w2 = ws.clone();
        // After the proof the sequence continues with w = 0 (within the bound).
        w2.resize(lp.n_samples, [[0.0; 2]; 3]);
        replay(&e, law, &lp, &w2, joint)?
    } else {
        real
    };
    out.real_window_max = full
        .iter()
        .enumerate()
        .filter(|(k, _)| {
            let t = lp.t0 + *k as f64 * lp.ts;
            t >= from_s - 1e-9
        })
        .map(|(_, v)| v.abs())
        .fold(0.0, f64::max);
    Ok(out)
}
