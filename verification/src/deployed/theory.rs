//! The theory's promise for the shipped gains, checked on the deployed single joint.
//!
//! # The claim (fixed before the analysis)
//! The reduced-loop certificate of [`crate::certify`] for the law's gains, the ±10 % box on J
//! and b and the experiment's sine tracked as a bounded disturbance
//! ([`certify::tracking_box`] of the first of [`certify::standard_boxes`], D = 0.01 N m plus
//! the reference's residual), proves band invariance for the reduced loop: from a state of
//! its region R (|e| ≤ E, |ė| ≤ Ė) with |s| ≤ S_t, every later sample has |s| ≤ S_t. The
//! row's claim is that the deployed loop keeps that promise where the two boxes meet:
//! for J_l/Ĵ_l and b_l/b̂_l in both the certificate's box and the row's declared box, with the
//! true state's s = αe + βė + χ sig(ė)^γ (e = θ_exp − θ_l, ė = θ̇_exp − θ̇_l at the sample),
//! once |s(t_k)| ≤ S_t with the state in R, |s(t_j)| ≤ S_t at every later sample j, for
//! every encoder noise within the encoders' bound and every held |τ_ext| ≤ D.
//!
//! # The counterexample
//! The point of the shared box chosen before the run is its centre; τ_ext = 0. The noise is
//! chosen as the run goes (as [`crate::deployed::robot_proof`] does): w = ⌊m⌋ + ½ − m with m
//! the midpoint of the enclosure of x/Δ, so every reading sits mid-count (|w| ≤ ½ count,
//! inside the bound 8.572 σ), the quantiser decides its count for the whole enclosure and the
//! controller gets point readings. The transcription of [`crate::deployed::single_joint`]
//! runs in affine arithmetic; a refutation is a sample k_in whose enclosures prove |s| ≤ S_t,
//! |e| ≤ E, |ė| ≤ Ė and a later sample k_out whose enclosure proves |s| > S_t. The same
//! noise sequence replayed through the real `Plant` and `Controller` in f64 must give values
//! of s inside both enclosures (the confirmation).

use serde::Serialize;

use nsa_control::{OuterLaw, ReferenceSpec};
use nsa_experiment::Experiment;
use nsa_plant::{EncoderReadings, PlantInputs};

use crate::certify::interval::{surface, Interval, Num};
use crate::certify::{self, CertVerdict};
use crate::deployed::affine::{Affine, Limits, Scope};
use crate::deployed::reach::{failure_reason, restore, save, save_forms, saved_meta, Saved};
use crate::deployed::reduce::{self, Basis};
use crate::deployed::refute::{case_experiment, Case, Wave};
use crate::deployed::robot_proof::centring;
use crate::deployed::single_joint::{Inputs, Params, SingleJoint, State};
use crate::error::VerifyError;
use crate::reduced::ReducedLoop;

/// Non-persistent symbols kept by the reduction of the plant's forms after each sample.
pub const KEEP: usize = 60;

/// The theory's promise for a law's gains (computed a priori by the certificate code).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Promise {
    /// The certificate's name and verdict.
    pub certificate: String,
    pub certified: bool,
    /// S_t \[rad/s\], and the region's E \[rad\], Ė \[rad/s\].
    pub band: f64,
    pub e_max: f64,
    pub e_dot_max: f64,
    /// The certificate's relative box half-widths μ_J, μ_b and its D (with D_ref) \[N m\].
    pub inertia_rel: f64,
    pub damping_rel: f64,
    pub disturbance: f64,
}

/// The reduced-loop certificate of `law`'s gains for tracking the experiment's sine.
pub fn promise(exp: &Experiment, law: &OuterLaw) -> Result<Promise, VerifyError> {
    let OuterLaw::Tsm { params, .. } = law else {
        return Err(VerifyError::Setup(
            "the theory's promise needs a TSM law".into(),
        ));
    };
    let ReferenceSpec::JointSine {
        amplitude, omega, ..
    } = &exp.file.reference
    else {
        return Err(VerifyError::Setup(
            "the theory's promise needs a joint-sine reference".into(),
        ));
    };
    let first = |v: &Vec<f64>| v.first().copied().unwrap_or(0.0);
    let lp = ReducedLoop::nominal()?;
    let base = certify::standard_boxes(params[0])[0].clone();
    let cb = certify::tracking_box(&base, &lp, first(amplitude), first(omega))?;
    let c = certify::certify(&cb, &lp)?;
    Ok(Promise {
        certificate: cb.name.clone(),
        certified: c.verdict == CertVerdict::Certified,
        band: c.prediction.target,
        e_max: cb.e_max,
        e_dot_max: cb.e_dot_max,
        inertia_rel: cb.inertia_rel_error,
        damping_rel: cb.damping_rel_error,
        disturbance: cb.disturbance_max,
    })
}

/// A proved departure of the deployed loop from the theory's band.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BandExit {
    /// The point of the shared box (parameters, τ_ext, the link reading's bias).
    pub candidate: Candidate,
    /// The shared box.
    pub shared_inertia: Interval,
    pub shared_damping: Interval,
    /// The last sample before the exit with |s| ≤ S_t and the state in R proved, its time
    /// and the enclosure of s there; then the exit's sample, time and enclosure of s.
    pub k_in: Option<usize>,
    pub t_in: Option<f64>,
    pub s_in: Option<Interval>,
    pub k_out: Option<usize>,
    pub t_out: Option<f64>,
    pub s_out: Option<Interval>,
    /// s of the f64 replay (the real plant and controller) at k_in and k_out.
    pub s_real_in: Option<f64>,
    pub s_real_out: Option<f64>,
    /// max |s| / S_t of the f64 replay over the steady window (the run continued past the
    /// exit with the same noise policy).
    pub real_window_max: f64,
    /// Both replay values lie in their enclosures.
    pub consistent: bool,
    /// The largest |w| of the chosen sequence \[counts\] and the encoders' bound.
    pub max_noise: f64,
    pub noise_bound: f64,
    /// Proved: both samples proved, the replay agrees, |w| within the bound.
    pub proved: bool,
    /// Why the point run stopped early, if it did.
    pub stopped: Option<String>,
    /// The widest enclosure of s up to the exit \[rad/s\].
    pub max_width: f64,
}

/// s of the true state before sample k's step.
fn true_surface<T: Num>(lp: &SingleJoint, q: f64, qd: f64, x: &[T; 5]) -> (T, T, T) {
    let e = T::c(q) - x[2];
    let e_dot = T::c(qd) - x[3];
    (surface(&lp.tsm, e, e_dot), e, e_dot)
}

/// The shared box of `promise` and the declared intervals, around the controller's Ĵ_l, b̂_l.
pub fn shared_box(
    lp: &SingleJoint,
    promise: &Promise,
    inertia: Interval,
    damping: Interval,
) -> Option<(Interval, Interval)> {
    let around = |x: f64, r: f64| Interval::new(x * (1.0 - r), x * (1.0 + r));
    let j = around(lp.model_inertia, promise.inertia_rel)?.intersect(&inertia)?;
    let b = around(lp.drive.link_damping, promise.damping_rel)?.intersect(&damping)?;
    Some((j, b))
}

/// A point of the search: the plant's J_l, b_l, the held τ_ext and a bias of the link reading
/// in counts on top of the mid-count noise (|bias| ≤ 1, so |w| ≤ 1.5 counts).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Candidate {
    pub inertia: f64,
    pub damping: f64,
    pub disturbance: Wave,
    pub link_bias: Wave,
}

impl Candidate {
    /// The noise of sample k for readings of the enclosures `link`, `motor`.
    fn noise(&self, k: usize, link: Interval, motor: Interval, res: (f64, f64)) -> (f64, f64) {
        (
            centring(link, res.0) + self.link_bias.at(k),
            centring(motor, res.1),
        )
    }
}

/// The candidates of the search, in order: the shared box's centre and corners; each with
/// τ_ext = 0, ±D constant and ±D square waves of half periods 1, 5, 50 and 500 samples; each
/// with the link reading unbiased, biased by ±1 count and by a ±1-count square wave of half
/// periods 5 and 50 samples.
fn candidates(j: Interval, b: Interval, d: f64) -> Vec<Candidate> {
    let waves = |a: f64| {
        let mut v: Vec<Wave> = [0.0, a, -a]
            .into_iter()
            .map(|value| Wave::Constant { value })
            .collect();
        v.extend([1, 5, 50, 500].map(|half_period| Wave::Square {
            amplitude: a,
            half_period,
        }));
        v
    };
    let biases: Vec<Wave> = waves(1.0)
        .into_iter()
        .filter(|w| !matches!(w, Wave::Square { half_period, .. } if *half_period == 1 || *half_period == 500))
        .collect();
    let mut v = Vec::new();
    for (inertia, damping) in [
        (j.mid(), b.mid()),
        (j.lo, b.lo),
        (j.lo, b.hi),
        (j.hi, b.lo),
        (j.hi, b.hi),
    ] {
        for &disturbance in &waves(d) {
            for &link_bias in &biases {
                v.push(Candidate {
                    inertia,
                    damping,
                    disturbance,
                    link_bias,
                });
            }
        }
    }
    v
}

/// The f64 loop (bitwise the real one) of a candidate with the same noise policy: the first
/// sample with |s| > S_t after one in the band with the state in R (None: never).
fn scan(lp: &SingleJoint, promise: &Promise, c: Candidate) -> Result<Option<usize>, VerifyError> {
    let (_, r0) = lp.reference_at(0)?;
    let mut st: State<f64> = lp.initial_state(r0.q[0]);
    let enc = &lp.joint.encoder;
    let (rl, rm) = (enc.link_resolution(false), enc.motor_resolution());
    let p = Params {
        inertia: c.inertia,
        link_damping: c.damping,
    };
    let mut inside = false;
    for k in 0..lp.n_samples {
        let (_, r) = lp.reference_at(k)?;
        let (s, e, e_dot) = true_surface(lp, r.q[0], r.qd[0], &st.x);
        if s.abs() <= promise.band && e.abs() <= promise.e_max && e_dot.abs() <= promise.e_dot_max {
            inside = true;
        } else if inside && s.abs() > promise.band {
            return Ok(Some(k));
        }
        let w = c.noise(
            k,
            Interval::point(st.x[2]),
            Interval::point(st.x[0]),
            (rl, rm),
        );
        let inp = Inputs {
            w_link: w.0,
            w_motor: w.1,
            external: c.disturbance.at(k),
        };
        match lp.step(k, &r, &st, &inp, &p, false) {
            Ok((n, _)) => st = n,
            Err(_) => return Ok(None),
        }
    }
    Ok(None)
}

/// Proof attempts per tier (unbiased readings, then biased), earliest exits first.
pub const ATTEMPTS: usize = 3;

/// Look for an exit of the deployed loop of `exp` under `law` from the theory's band in the
/// shared box (see the module docs): the candidates' f64 runs find their first exits, the
/// earliest [`ATTEMPTS`] are tried with point enclosures (the plant's forms reduced to `keep`
/// symbols), and the first proved one is replayed in f64. None if the boxes do not meet.
pub fn band_exit(
    exp: &Experiment,
    law: &OuterLaw,
    promise: &Promise,
    declared: (Interval, Interval, f64),
    keep: usize,
) -> Result<Option<BandExit>, VerifyError> {
    let lp0 = SingleJoint::new(exp, law)?;
    let Some((sj, sb)) = shared_box(&lp0, promise, declared.0, declared.1) else {
        return Ok(None);
    };
    let mut found = Vec::new();
    for c in candidates(sj, sb, declared.2) {
        let lp = SingleJoint::new(&case_experiment(exp, &case_of(&lp0, c))?, law)?;
        if let Some(k) = scan(&lp, promise, c)? {
            found.push((k, c));
        }
    }
    // Unbiased readings first, then the earliest exits (stable: ties keep the order).
    let biased = |c: &Candidate| c.link_bias != Wave::Constant { value: 0.0 };
    found.sort_by_key(|f| (biased(&f.1), f.0));
    let mut last = None;
    for tier in [false, true] {
        let tried = found.iter().filter(|f| biased(&f.1) == tier).take(ATTEMPTS);
        for &(_, c) in tried {
            let x = prove_exit(exp, law, promise, &lp0, (sj, sb), c, keep)?;
            if x.proved {
                return Ok(Some(x));
            }
            last = Some(x);
        }
    }
    Ok(last)
}

fn case_of(lp: &SingleJoint, c: Candidate) -> Case {
    Case {
        inertia: c.inertia,
        damping: c.damping,
        seed: lp.joint.encoder.seed,
        disturbance: c.disturbance,
        offset: 0.0,
        fault: false,
    }
}

/// The point enclosure of one candidate and its replay.
fn prove_exit(
    exp: &Experiment,
    law: &OuterLaw,
    promise: &Promise,
    lp0: &SingleJoint,
    shared: (Interval, Interval),
    c: Candidate,
    keep: usize,
) -> Result<BandExit, VerifyError> {
    let case = case_of(lp0, c);
    let e = case_experiment(exp, &case)?;
    let lp = SingleJoint::new(&e, law)?;
    let mut out = BandExit {
        candidate: c,
        shared_inertia: shared.0,
        shared_damping: shared.1,
        k_in: None,
        t_in: None,
        s_in: None,
        k_out: None,
        t_out: None,
        s_out: None,
        s_real_in: None,
        s_real_out: None,
        real_window_max: f64::NAN,
        consistent: false,
        max_noise: 0.0,
        noise_bound: lp.noise_bound(),
        proved: false,
        stopped: None,
        max_width: 0.0,
    };
    let mut ws = point_run(&lp, promise, keep, &mut out)?;
    if let (Some(ki), Some(ko)) = (out.k_in, out.k_out) {
        let real = replay(&e, law, &lp, &ws, c)?;
        out.s_real_in = real.get(ki).copied();
        out.s_real_out = real.get(ko).copied();
        out.consistent = matches!((out.s_in, out.s_real_in), (Some(x), Some(v)) if x.contains(v))
            && matches!((out.s_out, out.s_real_out), (Some(x), Some(v)) if x.contains(v));
        // The run continues past the exit with the same noise policy on the f64 state.
        ws.truncate(ko + 1);
        let full = replay_continued(&e, law, &lp, &ws, c)?;
        out.real_window_max = full / promise.band;
    }
    out.proved = out.k_out.is_some() && out.consistent && out.max_noise <= out.noise_bound;
    Ok(out)
}

/// The point run of [`band_exit`]: fills the samples of `out`, returns the noise sequence.
fn point_run(
    lp: &SingleJoint,
    promise: &Promise,
    keep: usize,
    out: &mut BandExit,
) -> Result<Vec<(f64, f64)>, VerifyError> {
    let band = promise.band;
    let scope = Scope::open(Limits::default()).map_err(VerifyError::Setup)?;
    let (_, r0) = lp.reference_at(0)?;
    let mut saved: Saved = save(&lp.initial_state(Affine::constant(r0.q[0])));
    let c = Affine::constant;
    let enc = &lp.joint.encoder;
    let (rl, rm) = (enc.link_resolution(false), enc.motor_resolution());
    let mut ws = Vec::new();
    let mut inside: Option<(usize, f64, Interval)> = None;
    for k in 0..lp.n_samples {
        let (t, r) = lp.reference_at(k)?;
        scope.reset();
        let st: State<Affine> = restore(&saved);
        let w = out
            .candidate
            .noise(k, st.x[2].range(), st.x[0].range(), (rl, rm));
        out.max_noise = out.max_noise.max(w.0.abs()).max(w.1.abs());
        ws.push(w);
        let (s, e, e_dot) = true_surface(lp, r.q[0], r.qd[0], &st.x);
        let (s, e, e_dot) = (s.range(), e.range(), e_dot.range());
        out.max_width = out.max_width.max(s.width());
        if s.lo >= -band
            && s.hi <= band
            && e.mag() <= promise.e_max
            && e_dot.mag() <= promise.e_dot_max
        {
            inside = Some((k, t, s));
        } else if let Some((ki, ti, si)) = inside {
            if s.lo > band || s.hi < -band {
                (out.k_in, out.t_in, out.s_in) = (Some(ki), Some(ti), Some(si));
                (out.k_out, out.t_out, out.s_out) = (Some(k), Some(t), Some(s));
                break;
            }
        }
        let inp = Inputs {
            w_link: c(w.0),
            w_motor: c(w.1),
            external: c(out.candidate.disturbance.at(k)),
        };
        let p = Params {
            inertia: c(out.candidate.inertia),
            link_damping: c(out.candidate.damping),
        };
        let next = match lp.step(k, &r, &st, &inp, &p, false) {
            Ok((n, _)) => n,
            Err(f) => {
                out.stopped = Some(format!("at t = {t}: {}", failure_reason(&f, &scope)));
                break;
            }
        };
        if let Some(why) = scope.failure() {
            out.stopped = Some(format!("at t = {t}: {why}"));
            break;
        }
        let mut f = save_forms(&next);
        // The plant's forms reduced together; the controller's (from point readings) boxed one
        // by one, as in the robot's proof.
        reduce::reduce(&mut f[..5], 0, keep, Basis::Pca, &scope).map_err(VerifyError::Setup)?;
        reduce::reduce(&mut f[5..], 0, 0, Basis::Raw, &scope).map_err(VerifyError::Setup)?;
        saved = Saved {
            forms: f,
            ..saved_meta(&next)
        };
    }
    Ok(ws)
}

/// The real plant and controller in f64 with the noise sequence `ws` replayed: s of the true
/// state at each sample.
fn replay(
    exp: &Experiment,
    law: &OuterLaw,
    lp: &SingleJoint,
    ws: &[(f64, f64)],
    c: Candidate,
) -> Result<Vec<f64>, VerifyError> {
    Ok(replay_with(exp, law, lp, ws, c, ws.len())?.0)
}

/// The replay of `ws`, continued to `n` samples with the noise centred on the f64 state:
/// s per sample and max |s| / S_t over the steady window is computed by the caller.
fn replay_with(
    exp: &Experiment,
    law: &OuterLaw,
    lp: &SingleJoint,
    ws: &[(f64, f64)],
    c: Candidate,
    n: usize,
) -> Result<(Vec<f64>, Vec<f64>), VerifyError> {
    let run = |m: String| VerifyError::Run {
        run: "single-joint replay".into(),
        detail: m,
    };
    let mut plant = exp.plant().map_err(|x| run(x.to_string()))?;
    let mut ctrl = exp.controller(*law).map_err(|x| run(x.to_string()))?;
    let enc = &lp.joint.encoder;
    let (rl, rm) = (enc.link_resolution(false), enc.motor_resolution());
    let mut out = Vec::with_capacity(n);
    let mut times = Vec::with_capacity(n);
    for k in 0..n {
        let (t, r) = lp.reference_at(k)?;
        let s = plant.state().to_vec();
        let mut w = ws
            .get(k)
            .copied()
            .unwrap_or_else(|| c.noise(k, Interval::point(s[3]), Interval::point(s[1]), (rl, rm)));
        if crate::mutation::active(crate::mutation::Mutant::DeployedTheoryReplayOwnNoise) {
            w = (0.0, 0.0);
        }
        let mut y = EncoderReadings {
            n_joints: 1,
            ..Default::default()
        };
        y.link[0] = crate::deployed::plant::quantise(s[3], rl, w.0);
        y.motor[0] = crate::deployed::plant::quantise(s[1], rm, w.1);
        if crate::mutation::active(crate::mutation::Mutant::DeployedTheoryReplayOwnNoise) {
            // The plant's own readings (its seeded noise), not the chosen sequence.
            let po = plant.outputs();
            y.link[0] = po.joints[0].link_encoder;
            y.motor[0] = po.joints[0].motor_encoder;
        }
        let x = [s[1], s[2], s[3], s[4], s[5]];
        out.push(true_surface(lp, r.q[0], r.qd[0], &x).0);
        times.push(t);
        let o = ctrl.sample(t, &y).map_err(|x| run(x.to_string()))?;
        let inputs = PlantInputs {
            motor_torque: o.motor_torque,
            external: [c.disturbance.at(k), 0.0, 0.0],
        };
        plant
            .advance(exp.file.ts, &inputs)
            .map_err(|x| run(x.to_string()))?;
    }
    Ok((out, times))
}

/// max |s| over the steady window of the replay of `ws` continued to the horizon.
fn replay_continued(
    exp: &Experiment,
    law: &OuterLaw,
    lp: &SingleJoint,
    ws: &[(f64, f64)],
    c: Candidate,
) -> Result<f64, VerifyError> {
    let (s, t) = replay_with(exp, law, lp, ws, c, lp.n_samples)?;
    Ok(s.iter()
        .zip(&t)
        .filter(|(_, t)| **t >= lp.window[0] - 1e-9)
        .map(|(s, _)| s.abs())
        .fold(0.0, f64::max))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mutation::{self, Mutant};

    fn setup() -> (Experiment, OuterLaw, (Interval, Interval, f64)) {
        let models = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models");
        let exp = Experiment::load(&models.join("single-joint-sine.toml")).unwrap();
        let law = exp.law("tsm").unwrap();
        let lp = SingleJoint::new(&exp, &law).unwrap();
        let j = Interval::new(0.9 * lp.inertia, 1.1 * lp.inertia).unwrap();
        let b = Interval::new(0.5 * lp.link_damping, 1.5 * lp.link_damping).unwrap();
        (exp, law, (j, b, 0.01))
    }

    /// The exit of the shipped TSM from its certified band is proved and confirmed; the same
    /// search against a band ten times wider finds no exit, and a replay that reads the plant's
    /// own noisy encoders instead of the chosen sequence (the mutant) is not a confirmation.
    #[test]
    fn a_band_exit_is_proved_only_where_there_is_one_and_only_if_the_replay_agrees() {
        let (exp, law, declared) = setup();
        let p = promise(&exp, &law).unwrap();
        assert!(p.certified, "{p:?}");
        let x = band_exit(&exp, &law, &p, declared, KEEP).unwrap().unwrap();
        assert!(x.proved && x.consistent, "{x:?}");
        let (si, so) = (x.s_in.unwrap(), x.s_out.unwrap());
        assert!(
            si.mag() <= p.band && (so.lo > p.band || so.hi < -p.band),
            "{x:?}"
        );
        assert!(
            x.max_noise <= x.noise_bound && x.real_window_max > 1.0,
            "{x:?}"
        );
        let wide = Promise {
            band: 10.0 * p.band,
            ..p.clone()
        };
        let none = band_exit(&exp, &law, &wide, declared, KEEP).unwrap();
        assert!(none.as_ref().is_none_or(|x| !x.proved), "{none:?}");
        mutation::set(Mutant::DeployedTheoryReplayOwnNoise);
        let bad = band_exit(&exp, &law, &p, declared, KEEP);
        mutation::set(Mutant::None);
        let bad = bad.unwrap().unwrap();
        assert!(!bad.proved && !bad.consistent, "{bad:?}");
    }
}
