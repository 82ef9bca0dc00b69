//! Hysteresis of the elastic element: Bouc–Wen model.
//!
//! The paper attributes part of the NSA's position error to hysteresis of the elastic element
//! (§1, §2.1) without giving a model. We use the classical Bouc–Wen model with exponent n = 1,
//! driven by the spring deflection rate φ̇:
//!
//! ż = A φ̇ − β |φ̇| z − γ φ̇ |z|,        τ_h = k_h z.
//!
//! With n = 1 the right-hand side is Lipschitz in (φ̇, z), so the ODE is well posed for the
//! fixed-step integrator. For β + γ > 0 and β − γ ≥ 0 the state stays bounded by
//! |z| ≤ A / (β + γ) (the loop saturates), so τ_h is a bounded, rate-independent loop of
//! amplitude k_h A/(β+γ) around the spring curve. Setting k_h = 0 removes hysteresis.
//! The hysteretic torque dissipates energy; it is part of the "energy loss caused by the
//! deformation of the nonlinear elastic component" of the paper's τ_dis in Eq. (24).

use serde::{Deserialize, Serialize};

use crate::error::{non_negative, PlantError};

/// Bouc–Wen hysteresis (n = 1) on the spring deflection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoucWen {
    /// Torque per unit hysteretic state k_h [Nm/rad].
    pub k_h: f64,
    /// Bouc–Wen A [-].
    pub a: f64,
    /// Bouc–Wen β [1/rad].
    pub beta: f64,
    /// Bouc–Wen γ [1/rad].
    pub gamma: f64,
}

impl BoucWen {
    /// No hysteresis.
    pub const NONE: BoucWen = BoucWen {
        k_h: 0.0,
        a: 0.0,
        beta: 0.0,
        gamma: 0.0,
    };

    /// Validate: all non-negative and β ≥ γ (boundedness condition).
    pub fn validate(&self, path: &str) -> Result<(), PlantError> {
        non_negative(&format!("{path}.k_h"), self.k_h)?;
        non_negative(&format!("{path}.a"), self.a)?;
        non_negative(&format!("{path}.beta"), self.beta)?;
        non_negative(&format!("{path}.gamma"), self.gamma)?;
        if self.beta < self.gamma {
            return Err(PlantError::InvalidParameter {
                name: format!("{path}.beta"),
                value: self.beta,
                reason: "Bouc-Wen needs beta >= gamma for a bounded loop",
            });
        }
        Ok(())
    }

    /// ż = A φ̇ − β |φ̇| z − γ φ̇ |z|.
    #[inline]
    pub fn rate(&self, z: f64, phi_dot: f64) -> f64 {
        self.a * phi_dot - self.beta * phi_dot.abs() * z - self.gamma * phi_dot * z.abs()
    }

    /// Hysteretic torque τ_h = k_h z.
    #[inline]
    pub fn torque(&self, z: f64) -> f64 {
        self.k_h * z
    }
}
