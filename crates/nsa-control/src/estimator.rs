//! Velocity (and acceleration) estimation from quantised encoder positions.
//!
//! No velocity sensor (paper §5.1 reads encoders only). Backward difference followed by a
//! first-order low pass, discretised exactly for a step input over one sample:
//!
//! v_k = v_{k−1} + λ ((x_k − x_{k−1})/T_s − v_{k−1}),  λ = 1 − exp(−2π f_c T_s),
//!
//! and the same filter once more on the differences of v for an acceleration estimate (used only
//! by the paper-literal law, which needs θ̈_r). On the first sample the estimator initialises to
//! x and zero velocity.
//!
//! **Implausible jumps** ([`VelocityEstimator::update_guarded`], used for the link encoders): a
//! reading more than [`MAX_LINK_RATE`]·T_s away from the previous one is not differentiated; the
//! estimator restarts from it, keeping its velocity and acceleration estimates. A master that
//! hands the controller a wrong first sample (0 instead of q0) otherwise makes the first
//! difference (q0 − 0)/T_s a velocity spike of λ q0/T_s (18 rad/s on robot joint 2), which threw
//! the 3-DOF TSM loop into a sustained saturated limit cycle on joint 2.

use serde::{Deserialize, Serialize};

use crate::error::{check, ControlError};

/// Filter settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorParams {
    /// Cut-off of the link velocity filter f_c \[Hz\].
    pub link_cutoff_hz: f64,
    /// Cut-off of the motor velocity filter \[Hz\].
    pub motor_cutoff_hz: f64,
}

impl EstimatorParams {
    /// Validate (0 < f_c).
    pub fn validate(&self) -> Result<(), ControlError> {
        check(
            "estimator.link_cutoff_hz".into(),
            self.link_cutoff_hz,
            self.link_cutoff_hz > 0.0,
            "must be > 0",
        )?;
        check(
            "estimator.motor_cutoff_hz".into(),
            self.motor_cutoff_hz,
            self.motor_cutoff_hz > 0.0,
            "must be > 0",
        )
    }
}

/// Fastest link motion the link velocity estimator believes \[rad/s or m/s\]: 10, an order of
/// magnitude above what the torque-limited NSA links reach in the experiments (≤ 1.1 rad/s), so
/// a normal run never meets it.
pub const MAX_LINK_RATE: f64 = 10.0;

/// λ = 1 − exp(−2π f_c T_s).
#[inline]
pub fn smoothing(cutoff_hz: f64, ts: f64) -> f64 {
    1.0 - (-std::f64::consts::TAU * cutoff_hz * ts).exp()
}

/// State of one differentiating filter (plain Copy data).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VelocityEstimator {
    /// Whether a first sample has been seen.
    pub initialised: bool,
    /// Previous position x_{k−1}.
    pub prev: f64,
    /// Velocity estimate v_k.
    pub vel: f64,
    /// Acceleration estimate.
    pub acc: f64,
}

impl VelocityEstimator {
    /// The estimator after sample x (pure: returns the new state).
    #[inline]
    pub fn update(&self, x: f64, ts: f64, lambda: f64) -> Self {
        if !self.initialised {
            return VelocityEstimator {
                initialised: true,
                prev: x,
                vel: 0.0,
                acc: 0.0,
            };
        }
        self.differentiate(x, ts, lambda)
    }

    /// As [`VelocityEstimator::update`], but a reading more than `max_step` away from the
    /// previous one restarts the estimator from it (position x, velocity and acceleration kept):
    /// an implausible jump is a wrong reading, not a motion (see the module docs).
    #[inline]
    pub fn update_guarded(&self, x: f64, ts: f64, lambda: f64, max_step: f64) -> Self {
        if !self.initialised {
            return self.update(x, ts, lambda);
        }
        if (x - self.prev).abs() > max_step {
            return VelocityEstimator { prev: x, ..*self };
        }
        self.differentiate(x, ts, lambda)
    }

    #[inline]
    fn differentiate(&self, x: f64, ts: f64, lambda: f64) -> Self {
        let vel = self.vel + lambda * ((x - self.prev) / ts - self.vel);
        let acc = self.acc + lambda * ((vel - self.vel) / ts - self.acc);
        VelocityEstimator {
            initialised: true,
            prev: x,
            vel,
            acc,
        }
    }
}
