//! The controller's sensitivity to one encoder count, proved with point enclosures.
//!
//! At a given loop state, the deployed controller is evaluated (in affine arithmetic with
//! every input a point, so each result encloses the exact-real and the f64 value) for the
//! readings it sees and for the link (or motor) reading one count higher: the difference of
//! the two motor torques before the limit is enclosed by [a − d, b − c] from the enclosures
//! [a, b] and [c, d]. A link count moves the motor position demand θ_r* through the velocity
//! estimate, the TSM law's gain on ė, the inverse spring curve and the factor 1/f = R1R2 of
//! the drive, and K_p turns it into torque: this is the number that says how hard the encoder
//! shakes the actuator.

use serde::Serialize;

use crate::certify::interval::Interval;
use crate::deployed::affine::{Affine, Limits, Scope};
use crate::deployed::controller::Estimator;
use crate::deployed::single_joint::{Inputs, Params, SingleJoint, State};
use crate::error::VerifyError;

/// τ_m's change for one count more on each encoder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CountGain {
    /// The time of the state \[s\].
    pub t: f64,
    /// Δτ_m for one link count, one motor count \[N m\] (proved enclosures).
    pub link: Interval,
    pub motor: Interval,
    /// τ_max \[N m\].
    pub torque_limit: f64,
}

/// The gains at sample k from the f64 state `st` (its encoder noise `w` as the plant drew it).
pub fn count_gain(
    lp: &SingleJoint,
    k: usize,
    st: &State<f64>,
    w: (f64, f64),
) -> Result<CountGain, VerifyError> {
    let (t, r) = lp.reference_at(k)?;
    let _scope = Scope::open(Limits::default()).map_err(VerifyError::Setup)?;
    let tau = |dl: f64, dm: f64| -> Result<Interval, VerifyError> {
        let s = lift(st);
        let c = Affine::constant;
        let inp = Inputs {
            w_link: c(w.0 + dl),
            w_motor: c(w.1 + dm),
            external: c(0.0),
        };
        let p = Params {
            inertia: c(lp.inertia),
            link_damping: c(lp.link_damping),
        };
        let (_, out) = lp
            .step(k, &r, &s, &inp, &p, false)
            .map_err(|f| VerifyError::NotCovered(format!("count gain at t = {t}: {f:?}")))?;
        Ok(out.tau_m_unsaturated.range())
    };
    let base = tau(0.0, 0.0)?;
    let diff = |x: Interval| x - base;
    Ok(CountGain {
        t,
        link: diff(tau(1.0, 0.0)?),
        motor: diff(tau(0.0, 1.0)?),
        torque_limit: lp.drive.torque_limit,
    })
}

/// The nominal loop's f64 state at sample k (the experiment's parameters and noise, no
/// disturbance), and the noise it reads there.
pub fn nominal_state(lp: &SingleJoint, k: usize) -> Result<(State<f64>, (f64, f64)), VerifyError> {
    let (_, r0) = lp.reference_at(0)?;
    let mut st = lp.initial_state(r0.q[0]);
    let p = Params {
        inertia: lp.inertia,
        link_damping: lp.link_damping,
    };
    for i in 0..k {
        let (t, r) = lp.reference_at(i)?;
        let (wl, wm) = lp.noise(st.t_plant);
        let inp = Inputs {
            w_link: wl,
            w_motor: wm,
            external: 0.0,
        };
        st = lp
            .step(i, &r, &st, &inp, &p, false)
            .map_err(|f| VerifyError::Run {
                run: "nominal".into(),
                detail: format!("t = {t}: {f:?}"),
            })?
            .0;
    }
    let w = lp.noise(st.t_plant);
    Ok((st, w))
}

/// A f64 state as point forms.
pub fn lift(s: &State<f64>) -> State<Affine> {
    let c = Affine::constant;
    let est = |e: &Estimator<f64>| Estimator {
        initialised: e.initialised,
        prev: c(e.prev),
        vel: c(e.vel),
        acc: c(e.acc),
    };
    State {
        x: s.x.map(c),
        t_plant: s.t_plant,
        samples: s.samples,
        link: est(&s.link),
        motor: est(&s.motor),
        phi_star_prev: c(s.phi_star_prev),
        phi_star_rate: c(s.phi_star_rate),
    }
}
