//! The paper's promise for the shipped robot gains, checked on the deployed robot from rest.
//!
//! # The claim (fixed before the analysis, the same for the three joints)
//! The TSM law with the saturated reaching law ψ(s) = sat(s/δ) (Eq. (14) with Eq. (16)) is
//! built on V = s²/2: outside the boundary layer V̇ = s ṡ ≤ −(α̃|s| + β̃)|s| + |d||s| < 0 while
//! the lumped error |d| stays below β̃ + α̃δ, so the layer |s| ≤ δ is reached in finite time
//! and, once reached, never left (§4's finite-time reaching, with our boundary layer). Every
//! band a certificate of the deployed joint could prove rests on that promise, so the row's
//! claim contains it: joint i of the deployed robot, from rest on the circle with the shipped
//! gains, for every parameter point of the row's box and every encoder-noise sequence within
//! the encoders' bound, once |s_i(t_k)| ≤ δ_i at a sample, |s_i(t_j)| ≤ δ_i at every later
//! sample (so on the steady window [4, 12] s too), with s_i = α_i e_i + β_i ė_i +
//! χ_i sig(ė_i)^γ_i of the true state (e_i = q_exp,i − q_i, ė_i = q̇_exp,i − q̇_i) and δ_i the
//! law's own layer. At rest on the reference s_i(t0) = 0 is in the layer. Nothing of a run
//! enters the claim. It has the form of the single-joint rows' claim
//! ([`crate::deployed::theory`]: the certificate's band, once entered, is kept), with the
//! law's layer as the band.
//!
//! The reduced per-joint band of [`crate::robot`] (the other candidate claim) is not used:
//! for the shipped gains with the file's mismatch it exists for joint 1 only (its state
//! bounds have no fixed point on joints 2 and 3), so it would not give the three joints the
//! same claim.
//!
//! # The counterexample search
//! Points chosen before the run: the experiment's plant (the box's centre) and the box's four
//! corners (link-mass factor × (1 ± 0.10), damping factor × (1 ± 0.5)); on each, the noise
//! chosen as the run goes (as [`crate::deployed::robot_proof`] does): every reading mid-count
//! (w = ⌊m⌋ + ½ − m, m the midpoint of the enclosure of x/Δ), and for the row's joint the link
//! reading unbiased, biased by ±1 count, or by a ±1-count square wave of half periods 5 and
//! 50 samples (|w| ≤ 1.5 counts, inside the bound 8.572 σ = 1.71 counts). The f64 loop of
//! [`crate::deployed::robot_step`] (bitwise the real one) finds each candidate's first exit
//! from the layer after a sample in it; the [`ATTEMPTS`] earliest are proved with point
//! enclosures (the plant's forms reduced to [`KEEP`] symbols): a sample k_in whose enclosure
//! of s_i lies in the layer, and a later sample whose enclosure lies wholly outside it. The
//! same sequence replayed through the real `Plant` and `Controller` in f64 must give values of
//! s_i inside both enclosures (the confirmation). The earliest exits are tried first because
//! the point enclosures of the robot grow with time (under the order reduction, from the
//! rounding alone, they stop at about 0.6 s with 400 kept symbols), not because of their size.
//!
//! Where no candidate leaves the layer, there is no counterexample, and without a completed
//! box reachability ([`crate::deployed::robot_reach`]) there is no certificate either: the
//! row stays undecided, with the largest |s_i|/δ_i the search met.

use serde::Serialize;

use nsa_control::tsm::TsmParams;
use nsa_control::OuterLaw;
use nsa_experiment::Experiment;

use crate::certify::interval::{surface, Interval, Num};
use crate::deployed::parallel_map;
use crate::deployed::robot_proof::{centring, point_walk, replay_states};
use crate::deployed::robot_step::{RobotLoop, RobotState};
use crate::deployed::wave::Wave;
use crate::error::VerifyError;

/// Non-persistent symbols kept by the reduction of the plant's forms after each sample.
pub const KEEP: usize = 400;

/// Proof attempts per joint, earliest exits first.
pub const ATTEMPTS: usize = 2;

/// A point of the search: factors on the experiment's link-mass and damping mismatch, and
/// the bias of the row's joint's link reading in counts on top of the mid-count noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LayerCandidate {
    pub mass_factor: f64,
    pub damping_factor: f64,
    pub link_bias: Wave,
}

/// A proved exit of joint i from its boundary layer in the window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LayerExit {
    pub candidate: LayerCandidate,
    /// The last sample before the exit whose enclosure of s_i lies in the layer, its time and
    /// that enclosure.
    pub k_in: Option<usize>,
    pub t_in: Option<f64>,
    pub s_in: Option<Interval>,
    /// The sample and time of the proof and the enclosure of s_i there \[rad/s or m/s\].
    pub k: Option<usize>,
    pub t: Option<f64>,
    pub s: Option<Interval>,
    /// s_i of the replay through the real plant and controller at k_in and at the exit.
    pub s_real_in: Option<f64>,
    pub s_real: Option<f64>,
    pub consistent: bool,
    /// The largest |w| of the chosen sequence \[counts\] and the encoders' bound.
    pub max_noise: f64,
    pub noise_bound: f64,
    /// Proved: the enclosure lies wholly outside the layer, the replay agrees, |w| in bound.
    pub proved: bool,
    /// Why the point run stopped early, if it did.
    pub stopped: Option<String>,
    /// The widest enclosure of s_i up to the proof.
    pub max_width: f64,
}

/// What the search shows for one joint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointLayer {
    /// The joint (0-based), its layer δ_i and the window \[s\].
    pub joint: usize,
    pub delta: f64,
    pub window: [f64; 2],
    /// Candidates run, and those whose f64 run leaves the layer in the window.
    pub candidates: usize,
    pub exits: usize,
    /// The largest |s_i|/δ_i over the window of all candidates' f64 runs, and where.
    pub max_ratio: f64,
    pub max_ratio_at: LayerCandidate,
    /// max |s_i|/δ_i over the window of the unbiased run of the experiment's plant.
    pub nominal_ratio: f64,
    /// The first proved exit, or the last attempt (None: no candidate left the layer).
    pub exit: Option<LayerExit>,
}

/// The TSM parameters of the law (one per joint).
fn tsm_params(law: &OuterLaw) -> Result<[TsmParams; 3], VerifyError> {
    match law {
        OuterLaw::Tsm { params, .. } => Ok([params[0], params[1], params[2]]),
        _ => Err(VerifyError::Setup("the layer claim needs a TSM law".into())),
    }
}

/// The candidates of the search, in order (see the module docs).
pub fn candidates(mass_rel: f64, damping_rel: f64) -> Vec<LayerCandidate> {
    let biases = [
        Wave::Constant { value: 0.0 },
        Wave::Constant { value: 1.0 },
        Wave::Constant { value: -1.0 },
        Wave::Square {
            amplitude: 1.0,
            half_period: 5,
        },
        Wave::Square {
            amplitude: 1.0,
            half_period: 50,
        },
    ];
    let mut points = vec![(1.0, 1.0)];
    for fm in [1.0 - mass_rel, 1.0 + mass_rel] {
        for fd in [1.0 - damping_rel, 1.0 + damping_rel] {
            points.push((fm, fd));
        }
    }
    let mut v = Vec::new();
    for (mass_factor, damping_factor) in points {
        for link_bias in biases {
            v.push(LayerCandidate {
                mass_factor,
                damping_factor,
                link_bias,
            });
        }
    }
    v
}

/// The experiment with the candidate's plant.
fn experiment_at(exp: &Experiment, c: &LayerCandidate) -> Experiment {
    let mut e = exp.clone();
    e.file.mismatch.link_inertia *= c.mass_factor;
    e.file.mismatch.link_damping *= c.damping_factor;
    e.actual = e.file.mismatch.apply(&e.nominal);
    e
}

/// The noise of sample k for readings of the enclosures `x` (the plant's 15 states as ranges).
fn noise(
    lp: &RobotLoop,
    joint: usize,
    c: &LayerCandidate,
    k: usize,
    x: &[Interval; 15],
) -> [[f64; 2]; 3] {
    std::array::from_fn(|i| {
        let (rl, rm) = lp.resolutions(i);
        let bias = if i == joint { c.link_bias.at(k) } else { 0.0 };
        [centring(x[5 * i + 2], rl) + bias, centring(x[5 * i], rm)]
    })
}

/// s_i of the true state x at reference sample r.
fn true_surface<T: Num>(p: &TsmParams, joint: usize, q: f64, qd: f64, x: &[T; 15]) -> T {
    surface(p, T::c(q) - x[5 * joint + 2], T::c(qd) - x[5 * joint + 3])
}

/// The f64 loop (bitwise the real one) of a candidate: the first window sample with
/// |s_i| > δ_i, and max |s_i|/δ_i over the window.
fn scan(
    exp: &Experiment,
    law: &OuterLaw,
    joint: usize,
    c: &LayerCandidate,
) -> Result<(Option<usize>, f64), VerifyError> {
    let e = experiment_at(exp, c);
    let p = tsm_params(law)?[joint];
    let lp = RobotLoop::new(&e, law)?;
    let plant = e.plant().map_err(|x| VerifyError::Setup(x.to_string()))?;
    let mut st: RobotState<f64> = lp
        .initial_state(plant.state())
        .ok_or_else(|| VerifyError::Setup("robot plant state of 16 entries expected".into()))?;
    let (mut first, mut ratio, mut inside) = (None, 0.0f64, false);
    for k in 0..lp.n_samples {
        let (t, r) = lp.reference_at(k)?;
        let s = true_surface(&p, joint, r.q[joint], r.qd[joint], &st.x);
        if s.abs() <= p.delta {
            inside = true;
        } else if inside && first.is_none() {
            first = Some(k);
        }
        if t >= lp.window[0] - 1e-9 {
            ratio = ratio.max(s.abs() / p.delta);
        }
        let x = st.x.map(Interval::point);
        let w = noise(&lp, joint, c, k, &x);
        match lp.step(k, &r, &st, &w, false) {
            Ok((n, _)) => st = n,
            Err(_) => break,
        }
    }
    Ok((first, ratio))
}

/// The point enclosure of joint `joint` at one candidate (the plant's forms reduced to `keep`
/// symbols) up to the first sample whose enclosure of s_i lies wholly outside the layer after
/// one inside it, and its replay through the real plant and controller.
pub fn prove_exit(
    exp: &Experiment,
    law: &OuterLaw,
    joint: usize,
    c: LayerCandidate,
    keep: usize,
) -> Result<LayerExit, VerifyError> {
    let e = experiment_at(exp, &c);
    let p = tsm_params(law)?[joint];
    let lp = RobotLoop::new(&e, law)?;
    let plant = e.plant().map_err(|x| VerifyError::Setup(x.to_string()))?;
    let noise_bound = (0..3)
        .map(|i| lp.joints[i].encoder.noise_counts * crate::deployed::plant::NOISE_SIGMAS)
        .fold(f64::INFINITY, f64::min);
    let mut out = LayerExit {
        candidate: c,
        k_in: None,
        t_in: None,
        s_in: None,
        k: None,
        t: None,
        s: None,
        s_real_in: None,
        s_real: None,
        consistent: false,
        max_noise: 0.0,
        noise_bound,
        proved: false,
        stopped: None,
        max_width: 0.0,
    };
    let walk = point_walk(
        &lp,
        plant.state(),
        keep,
        |k, t, r, st| {
            let s = true_surface(&p, joint, r.q[joint], r.qd[joint], &st.x).range();
            out.max_width = out.max_width.max(s.width());
            if s.lo >= -p.delta && s.hi <= p.delta {
                (out.k_in, out.t_in, out.s_in) = (Some(k), Some(t), Some(s));
            } else if out.k_in.is_some() && (s.lo > p.delta || s.hi < -p.delta) {
                (out.k, out.t, out.s) = (Some(k), Some(t), Some(s));
                return None;
            }
            Some(noise(&lp, joint, &c, k, &st.x.map(|a| a.range())))
        },
        |_, _, _| false,
    )?;
    let ws = walk.ws;
    (out.max_noise, out.stopped) = (walk.max_noise, walk.stopped);
    if let (Some(k), Some(s)) = (out.k, out.s) {
        // The replay runs the chosen noise up to sample k; the state at k is what it reaches.
        let states = replay_states(&e, law, &lp, &ws)?;
        let at = |k: usize| -> Result<Option<f64>, VerifyError> {
            let (_, r) = lp.reference_at(k)?;
            Ok(states.get(k).map(|x| {
                let x15: [f64; 15] = std::array::from_fn(|i| x[1 + i]);
                true_surface(&p, joint, r.q[joint], r.qd[joint], &x15)
            }))
        };
        let v = at(k)?;
        out.s_real = v;
        out.s_real_in = match out.k_in {
            Some(ki) => at(ki)?,
            None => None,
        };
        out.consistent = v.is_some_and(|v| s.contains(v))
            && matches!((out.s_in, out.s_real_in), (Some(x), Some(v)) if x.contains(v));
    }
    out.proved = out.k.is_some() && out.consistent && out.max_noise <= out.noise_bound;
    Ok(out)
}

/// The search of the module docs for the robot of `exp` under `law` over the box
/// (`mass_rel`, `damping_rel`), the f64 runs on up to `threads` threads (the result does not
/// depend on it).
pub fn layer_evidence(
    exp: &Experiment,
    law: &OuterLaw,
    mass_rel: f64,
    damping_rel: f64,
    threads: usize,
) -> Result<Vec<JointLayer>, VerifyError> {
    let params = tsm_params(law)?;
    let cands = candidates(mass_rel, damping_rel);
    let jobs: Vec<(usize, LayerCandidate)> = (0..3)
        .flat_map(|j| cands.iter().map(move |c| (j, *c)))
        .collect();
    let scans = parallel_map(&jobs, threads, |(j, c)| scan(exp, law, *j, c))?;
    let mut tries = Vec::new();
    let mut out = Vec::new();
    for (joint, p) in params.iter().enumerate() {
        let mine: Vec<(LayerCandidate, Option<usize>, f64)> = jobs
            .iter()
            .zip(&scans)
            .filter(|((j, _), _)| *j == joint)
            .map(|((_, c), (k, ratio))| (*c, *k, *ratio))
            .collect();
        let (max_ratio_at, max_ratio) = mine
            .iter()
            .map(|m| (m.0, m.2))
            .fold((cands[0], 0.0), |a, b| if b.1 > a.1 { b } else { a });
        // The earliest exits first (the cheapest proofs, with the tightest enclosures);
        // ties keep the candidates' order.
        let mut found: Vec<(usize, LayerCandidate)> =
            mine.iter().filter_map(|m| m.1.map(|k| (k, m.0))).collect();
        found.sort_by_key(|f| f.0);
        tries.extend(found.iter().take(ATTEMPTS).map(|f| (joint, f.1)));
        out.push(JointLayer {
            joint,
            delta: p.delta,
            window: exp.file.steady_state_window,
            candidates: mine.len(),
            exits: found.len(),
            max_ratio,
            max_ratio_at,
            nominal_ratio: mine.first().map_or(f64::NAN, |m| m.2),
            exit: None,
        });
    }
    // Per joint (the joints in parallel): the attempts in order, up to the first proved one.
    let proofs = parallel_map(&[0usize, 1, 2], threads, |&joint| {
        let mut last = None;
        for (_, c) in tries.iter().filter(|t| t.0 == joint) {
            let p = prove_exit(exp, law, joint, *c, KEEP)?;
            let done = p.proved;
            last = Some(p);
            if done {
                break;
            }
        }
        Ok::<_, VerifyError>(last)
    })?;
    for (row, p) in out.iter_mut().zip(proofs) {
        row.exit = p;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mutation::{self, Mutant};

    /// Each joint's exit from its layer is proved and confirmed by the real plant, with noise
    /// within the encoders' bound; a replay that reads the plant's own noisy encoders instead
    /// of the chosen sequence (the mutant) confirms none of them.
    #[test]
    fn the_layer_exits_are_proved_and_only_a_faithful_replay_confirms_them() {
        let models = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models");
        let exp = Experiment::load(&models.join("robot-circle.toml")).unwrap();
        let law = exp.law("tsm").unwrap();
        let ev = layer_evidence(&exp, &law, 0.1, 0.5, 2).unwrap();
        for l in &ev {
            let x = l.exit.as_ref().unwrap();
            assert!(x.proved && x.consistent, "{x:?}");
            let (si, so) = (x.s_in.unwrap(), x.s.unwrap());
            assert!(
                si.mag() <= l.delta && (so.lo > l.delta || so.hi < -l.delta),
                "{x:?}"
            );
            assert!(x.max_noise <= x.noise_bound, "{x:?}");
            assert!(x.k.unwrap() == x.k_in.unwrap() + 1 || x.k > x.k_in, "{x:?}");
        }
        mutation::set(Mutant::DeployedRobotReplayOwnNoise);
        let bad = layer_evidence(&exp, &law, 0.1, 0.5, 2);
        mutation::set(Mutant::None);
        for l in bad.unwrap() {
            assert!(l.exit.as_ref().is_none_or(|x| !x.proved), "{l:?}");
        }
    }
}
