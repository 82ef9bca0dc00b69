//! The box reachability of the deployed robot from rest: the robot step of
//! [`crate::deployed::robot_step`] in affine arithmetic over the declared box (the link-mass
//! factor and the link-damping factor as persistent symbols), with every encoder reading's noise
//! a fresh symbol within the encoders' bound on top of the quantisation, order reduced every
//! sample. It either encloses the whole run (a band for every joint on the window) or stops;
//! where it stops, the result says when, why and at which site of the loop the first
//! enclosure without a finite bound arose.

use serde::Serialize;

use nsa_experiment::Experiment;

use crate::certify::interval::Interval;
use crate::deployed::affine::{Affine, Limits, Scope};
use crate::deployed::reach::failure_reason;
use crate::deployed::reduce::{self, Basis};
use crate::deployed::robot_proof::{restore, save};
use crate::deployed::robot_step::{Readings, RobotLoop};
use crate::error::VerifyError;

/// Non-persistent symbols kept by the reduction after each sample.
pub const KEEP: usize = 200;
/// The analysis stops when an enclosure of |e_i| may exceed this \[rad or m\].
pub const BLOWUP: f64 = 0.5;

/// What the box reachability of the robot from rest showed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotReach {
    /// The box: link-mass and link-damping factors relative to the experiment's.
    pub mass_factor: Interval,
    pub damping_factor: Interval,
    /// The noise bound per joint \[counts\].
    pub noise_bound: [f64; 3],
    /// Samples enclosed, and the time of the last one \[s\].
    pub samples: usize,
    pub t_last: f64,
    /// Where it stopped (None: the whole run is enclosed).
    pub stopped: Option<String>,
    /// Per joint: the largest |e_i| bound over the samples enclosed \[rad or m\] and the width
    /// of the last enclosure of e_i.
    pub e_bound: [f64; 3],
    pub e_width_last: [f64; 3],
}

/// The box reachability of the robot of `exp` under `law` from rest on the reference, the
/// noise bound scaled by `noise_scale` (1: the encoders' bound; 0: the quantisation alone).
pub fn robot_reach(
    exp: &Experiment,
    law: &nsa_control::OuterLaw,
    mass_rel: f64,
    damping_rel: f64,
    noise_scale: f64,
) -> Result<RobotReach, VerifyError> {
    let lp = RobotLoop::new(exp, law)?;
    let plant = exp.plant().map_err(|x| VerifyError::Setup(x.to_string()))?;
    let rel = |r: f64| {
        Interval::new(1.0 - r, 1.0 + r)
            .ok_or_else(|| VerifyError::Case(format!("bad relative width {r}")))
    };
    let noise_bound: [f64; 3] = std::array::from_fn(|i| {
        crate::certify::interval::next_up(
            noise_scale * lp.joints[i].encoder.noise_counts * crate::deployed::plant::NOISE_SIGMAS,
        )
    });
    let mut out = RobotReach {
        mass_factor: rel(mass_rel)?,
        damping_factor: rel(damping_rel)?,
        noise_bound,
        samples: 0,
        t_last: f64::NAN,
        stopped: None,
        e_bound: [0.0; 3],
        e_width_last: [0.0; 3],
    };
    let scope = Scope::open(Limits::default()).map_err(VerifyError::Setup)?;
    let phi = Affine::uncertain(out.mass_factor, "link-mass factor").form();
    let psi = Affine::uncertain(out.damping_factor, "link-damping factor").form();
    let persistent = scope.symbols();
    let st0 = lp
        .initial_state::<Affine>(plant.state())
        .ok_or_else(|| VerifyError::Setup("robot plant state of 16 entries expected".into()))?;
    let mut forms = save(&st0);
    let mut like = st0;
    for k in 0..lp.n_samples {
        let (t, r) = lp.reference_at(k)?;
        scope.reset();
        let st = restore(&forms, &like);
        let w: [[Affine; 2]; 3] = std::array::from_fn(|i| {
            let n = Interval::symmetric(noise_bound[i]);
            [
                Affine::uncertain(n, "encoder noise"),
                Affine::uncertain(n, "encoder noise"),
            ]
        });
        let params = (Affine::from_form(&phi), Affine::from_form(&psi));
        let (next, s) = match lp.step_with(k, &r, &st, Readings::Set(&w), Some(params), false) {
            Ok(x) => x,
            Err(f) => {
                out.stopped = Some(format!("at t = {t}: {}", failure_reason(&f, &scope)));
                break;
            }
        };
        if let Some(why) = scope.failure() {
            out.stopped = Some(format!("at t = {t}: {why}"));
            break;
        }
        for i in 0..3 {
            let e = s.e[i].range();
            out.e_bound[i] = out.e_bound[i].max(e.mag());
            out.e_width_last[i] = e.width();
        }
        out.samples = k + 1;
        out.t_last = t;
        if let Some(i) = (0..3).find(|&i| out.e_bound[i] > BLOWUP) {
            out.stopped = Some(format!(
                "at t = {t}: |e{}| may exceed {BLOWUP} (bound {:.3e})",
                i + 1,
                out.e_bound[i]
            ));
            break;
        }
        let mut f = save(&next);
        reduce::reduce(&mut f, persistent, KEEP, Basis::Pca, &scope).map_err(VerifyError::Setup)?;
        forms = f;
        like = next;
    }
    Ok(out)
}
