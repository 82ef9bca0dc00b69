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
