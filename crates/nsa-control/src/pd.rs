//! The two PD baselines (gains "optimised" by the experiment crate's tuner with the same cost as
//! the TSM, stored in `models/`):
//!
//! * `pd-cascade` ([`crate::OuterLaw::Pd`]): τ_k* = K_p e + K_d ė + ĝ(q) (gravity compensation
//!   for the robot, zero for the single joint) through exactly the same inner spring-torque loop,
//!   estimator and torque limit as the TSM, so the only difference from the TSM is the outer law.
//!   Stronger than the paper's baseline.
//! * `pd-paper` ([`crate::OuterLaw::PdPaper`]): the paper's §5 "sensor-based PD
//!   trajectory-tracking controller", τ_m = K_p e + K_d ė on the link-encoder error straight to
//!   the motor (no inner loop, no gravity compensation), same estimator and torque limit.

use serde::{Deserialize, Serialize};

use crate::error::{check, ControlError};

/// PD gains of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdGains {
    /// K_p [Nm/rad or N/m].
    pub kp: f64,
    /// K_d [Nm·s/rad or N·s/m].
    pub kd: f64,
}

impl PdGains {
    /// Validate (K_p > 0, K_d ≥ 0).
    pub fn validate(&self, path: &str) -> Result<(), ControlError> {
        check(format!("{path}.kp"), self.kp, self.kp > 0.0, "must be > 0")?;
        check(
            format!("{path}.kd"),
            self.kd,
            self.kd >= 0.0,
            "must be >= 0",
        )
    }

    /// K_p e + K_d ė + g: the spring torque τ_k* of `pd-cascade`, or (g = 0) the motor torque of
    /// `pd-paper`.
    #[inline]
    pub fn spring_torque(&self, e: f64, e_dot: f64, gravity: f64) -> f64 {
        self.kp * e + self.kd * e_dot + gravity
    }
}
