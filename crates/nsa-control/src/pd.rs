//! PD baseline outer law: τ_k* = K_p e + K_d ė + ĝ(q) (gravity compensation for the robot, zero
//! for the single joint). It uses exactly the same inner spring-torque loop, estimator and
//! torque limit as the TSM, so the only difference between the two controllers is the outer
//! law (the paper's "same experimental conditions"). The gains are "optimised" by
//! [`crate::tuner`] and stored in `models/`.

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

    /// τ_k* = K_p e + K_d ė + g.
    #[inline]
    pub fn spring_torque(&self, e: f64, e_dot: f64, gravity: f64) -> f64 {
        self.kp * e + self.kd * e_dot + gravity
    }
}
