//! The controller's per-joint arithmetic, transcribed over [`Num`] operation for operation from
//! `nsa_control` (velocity estimator with its jump guard, the corrected TSM law through
//! [`crate::certify::interval`], inverse dynamics, the inverse spring curve, the φ* rate
//! filter, the inner loop with its clamp, the torque limit).
//!
//! Branches on the state (the jump guard) are decided by [`Num::decide_gt`]: always at f64,
//! and for an enclosure only when it lies on one side; otherwise the step reports
//! [`Undecided`] instead of guessing.

use nsa_control::estimator::VelocityEstimator;
use nsa_control::inner::InnerGains;
use nsa_control::model::DriveModel;
use nsa_plant::spring::NonlinearSpring;

use crate::certify::interval::Num;

/// Site names of the controller's non-linear elements.
pub mod site {
    pub const LAW: &str = "TSM law (sig, |e_dot|^(gamma-1), division, sat(s/delta))";
    pub const CARDANO: &str = "inverse spring curve (Cardano)";
    pub const NEWTON: &str = "inverse spring curve (Newton steps)";
    pub const INNER_CLAMP: &str = "inner-loop position-error clamp";
    pub const TORQUE_LIMIT: &str = "motor torque limit";
}

/// A branch the enclosure could not decide.
#[derive(Debug, Clone, PartialEq)]
pub struct Undecided {
    /// What was to be decided.
    pub what: &'static str,
    /// The enclosure's range at that point.
    pub range: (f64, f64),
}

/// [`VelocityEstimator`] over [`Num`].
#[derive(Debug, Clone, Copy)]
pub struct Estimator<T> {
    pub initialised: bool,
    pub prev: T,
    pub vel: T,
    pub acc: T,
}

impl<T: Num> Estimator<T> {
    /// A fresh estimator (`VelocityEstimator::default()`).
    pub fn fresh() -> Self {
        Estimator {
            initialised: false,
            prev: T::c(0.0),
            vel: T::c(0.0),
            acc: T::c(0.0),
        }
    }

    /// From the real estimator's state.
    pub fn of(e: &VelocityEstimator) -> Self {
        Estimator {
            initialised: e.initialised,
            prev: T::c(e.prev),
            vel: T::c(e.vel),
            acc: T::c(e.acc),
        }
    }

    /// `VelocityEstimator::update`.
    pub fn update(&self, x: T, ts: f64, lambda: f64) -> Self {
        if !self.initialised {
            return Estimator {
                initialised: true,
                prev: x,
                vel: T::c(0.0),
                acc: T::c(0.0),
            };
        }
        self.differentiate(x, ts, lambda)
    }

    /// `VelocityEstimator::update_guarded`: the new estimator and, once initialised, the jump
    /// |x − x_prev| and whether the guard (jump > max_step, decided by the enclosure) rejected
    /// the reading.
    pub fn update_guarded(
        &self,
        x: T,
        ts: f64,
        lambda: f64,
        max_step: f64,
    ) -> Result<(Self, Option<(T, bool)>), Undecided> {
        if !self.initialised {
            return Ok((self.update(x, ts, lambda), None));
        }
        let jump = (x - self.prev).abs();
        match jump.decide_gt(max_step) {
            Some(true) => Ok((Estimator { prev: x, ..*self }, Some((jump, true)))),
            Some(false) => Ok((self.differentiate(x, ts, lambda), Some((jump, false)))),
            None => Err(Undecided {
                what: "the link estimator's jump guard",
                range: range_of(jump),
            }),
        }
    }

    fn differentiate(&self, x: T, ts: f64, lambda: f64) -> Self {
        let vel = self.vel + T::c(lambda) * ((x - self.prev) / T::c(ts) - self.vel);
        let acc = self.acc + T::c(lambda) * ((vel - self.vel) / T::c(ts) - self.acc);
        Estimator {
            initialised: true,
            prev: x,
            vel,
            acc,
        }
    }
}

fn range_of<T: Num>(x: T) -> (f64, f64) {
    let r = x.enclosure();
    (r.lo, r.hi)
}

/// `NonlinearSpring::deflection_for_torque`: Cardano for φ³ + pφ − q = 0 (p = k1/k3,
/// q = τ/k3), then three Newton steps. `None` where the real function's non-finite branch
/// would be taken (τ not finite), which an analysis cannot follow.
pub fn deflection_for_torque<T: Num>(s: &NonlinearSpring, tau: T) -> Option<T> {
    if !tau.finite() {
        return None;
    }
    T::site(site::CARDANO);
    let mut phi = if s.k3 == 0.0 {
        tau / T::c(s.k1)
    } else {
        let p = s.k1 / s.k3;
        let q = tau / T::c(s.k3);
        let disc = (T::c(0.25) * q * q + T::c(p * p * p / 27.0)).sqrt();
        (T::c(0.5) * q + disc).cbrt() + (T::c(0.5) * q - disc).cbrt()
    };
    T::site(site::NEWTON);
    for _ in 0..3 {
        let f = crate::deployed::plant::spring_torque(s, phi) - tau;
        let k = T::c(s.k1) + T::c(3.0 * s.k3) * phi * phi;
        phi = phi - f / k;
    }
    Some(phi)
}

/// What `inner::motor_torque` computes, and the clamp's argument.
#[derive(Debug, Clone, Copy)]
pub struct InnerOut<T> {
    /// τ_m before the torque limit.
    pub tau_m: T,
    /// θ_r* − θ̃_r before the clamp to ±e_max.
    pub pos_err: T,
    /// e_max = τ_max / K_p.
    pub e_max: f64,
}

/// The joint's measured and estimated signals (`inner::JointSignals`).
#[derive(Debug, Clone, Copy)]
pub struct Signals<T> {
    pub q: T,
    pub qd: T,
    pub theta_r: T,
    pub omega_r: T,
}

/// `inner::motor_torque`: f τ_k* + J_eq θ̈_ff/f + b_eq θ̇_r* + K_p clamp(θ_r* − θ̃_r) +
/// K_d (θ̇_r* − θ̂̇_r).
pub fn motor_torque<T: Num>(
    drive: &DriveModel,
    gains: &InnerGains,
    y: &Signals<T>,
    tau_k_star: T,
    phi_star: T,
    phi_star_rate: T,
    qdd_ff: f64,
) -> InnerOut<T> {
    let f = drive.drive_factor;
    let kp = drive.j_eq * gains.bandwidth * gains.bandwidth;
    let kd = 2.0 * gains.damping_ratio * gains.bandwidth * drive.j_eq;
    let theta_r_star = (y.q + phi_star) / T::c(f);
    let omega_r_star = (y.qd + phi_star_rate) / T::c(f);
    let e_max = drive.torque_limit / kp;
    let raw = theta_r_star - y.theta_r;
    T::site(site::INNER_CLAMP);
    let pos_err = raw.clamp(-e_max, e_max);
    let tau_m = T::c(f) * tau_k_star
        + T::c(drive.j_eq * qdd_ff / f)
        + T::c(drive.b_eq) * omega_r_star
        + T::c(kp) * pos_err
        + T::c(kd) * (omega_r_star - y.omega_r);
    InnerOut {
        tau_m,
        pos_err: raw,
        e_max,
    }
}
