//! Nonlinear (hardening) spring of the NSA.
//!
//! The NSA's elastic element is designed so that its stiffness rises with the transmitted load
//! (paper §2.1: "when the external torque is small, the NSA performs with a low stiffness; while
//! when the external torque is large, the NSA performs with a high stiffness"). The paper does not
//! give the curve; we use the odd cubic
//!
//! τ_s(φ) = k1 φ + k3 φ³,   k(φ) = dτ_s/dφ = k1 + 3 k3 φ²,
//!
//! which is monotone (k ≥ k1 > 0), odd, and with k1 = 30 Nm/rad and k3 chosen so that
//! k(φ_max) = 400 Nm/rad spans the 30 → 400 Nm/rad range asked for (assumption, see
//! `models/nsa-joint.toml`). The full elastic torque of Eq. (5)/(8), τ_k, adds viscous damping of
//! the elastic element, d φ̇, and the hysteresis torque of [`crate::hysteresis`].

use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, PlantError};

/// Cubic hardening spring τ_s = k1 φ + k3 φ³ with viscous damping d φ̇.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NonlinearSpring {
    /// Linear stiffness at zero deflection k1 [Nm/rad].
    pub k1: f64,
    /// Cubic coefficient k3 [Nm/rad³].
    pub k3: f64,
    /// Damping of the elastic element d [Nm·s/rad].
    pub damping: f64,
}

impl NonlinearSpring {
    /// Validate the parameters (k1 > 0, k3 ≥ 0, d ≥ 0).
    pub fn validate(&self, path: &str) -> Result<(), PlantError> {
        positive(&format!("{path}.k1"), self.k1)?;
        non_negative(&format!("{path}.k3"), self.k3)?;
        non_negative(&format!("{path}.damping"), self.damping)
    }

    /// Static spring torque τ_s(φ) = k1 φ + k3 φ³.
    #[inline]
    pub fn torque(&self, phi: f64) -> f64 {
        self.k1 * phi + self.k3 * phi * phi * phi
    }

    /// Tangent stiffness k(φ) = k1 + 3 k3 φ² (rises with |φ|, i.e. with load).
    #[inline]
    pub fn stiffness(&self, phi: f64) -> f64 {
        self.k1 + 3.0 * self.k3 * phi * phi
    }

    /// Potential energy U(φ) = k1 φ²/2 + k3 φ⁴/4.
    #[inline]
    pub fn energy(&self, phi: f64) -> f64 {
        let p2 = phi * phi;
        0.5 * self.k1 * p2 + 0.25 * self.k3 * p2 * p2
    }

    /// Elastic torque including damping: τ_s(φ) + d φ̇.
    #[inline]
    pub fn torque_with_damping(&self, phi: f64, phi_dot: f64) -> f64 {
        self.torque(phi) + self.damping * phi_dot
    }

    /// Inverse of the static curve: the deflection φ with τ_s(φ) = τ.
    ///
    /// Closed form (Cardano) for the depressed cubic φ³ + pφ − q = 0 with p = k1/k3 > 0,
    /// q = τ/k3, which has exactly one real root; then two Newton steps polish the result to
    /// machine precision (Cardano loses digits by cancellation for small τ). Used by the
    /// controller's inner loop to turn a desired spring torque into a desired deflection.
    pub fn deflection_for_torque(&self, tau: f64) -> f64 {
        if !tau.is_finite() {
            return tau / self.k1;
        }
        let mut phi = if self.k3 == 0.0 {
            tau / self.k1
        } else {
            let p = self.k1 / self.k3;
            let q = tau / self.k3;
            let disc = (0.25 * q * q + p * p * p / 27.0).sqrt();
            (0.5 * q + disc).cbrt() + (0.5 * q - disc).cbrt()
        };
        for _ in 0..3 {
            let f = self.torque(phi) - tau;
            phi -= f / self.stiffness(phi);
        }
        phi
    }
}
