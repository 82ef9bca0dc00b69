//! Friction: Coulomb + viscous + Stribeck, smoothed with tanh.
//!
//! τ_f(v) = (F_c + (F_s − F_c) exp(−(v/v_s)²)) tanh(v/ε) + b_v v.
//!
//! The tanh smoothing (width ε) replaces sgn(v) so that the right-hand side of the ODE is
//! smooth and the fixed-step RK4 is well posed (no stick–slip event detection). ε must be small
//! against the operating velocities but large enough that F_s/(ε J) stays well below 1/h of the
//! integrator substep; the values in `models/` respect this.

use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, PlantError};

/// Smoothed Coulomb + Stribeck + viscous friction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// Coulomb level F_c [Nm or N].
    pub coulomb: f64,
    /// Static (breakaway) level F_s ≥ F_c [Nm or N].
    pub static_level: f64,
    /// Stribeck velocity v_s [rad/s or m/s].
    pub stribeck_velocity: f64,
    /// Viscous coefficient b_v [Nm·s/rad or N·s/m].
    pub viscous: f64,
    /// tanh smoothing velocity ε [rad/s or m/s].
    pub smoothing_velocity: f64,
}

impl Friction {
    /// No friction at all.
    pub const NONE: Friction = Friction {
        coulomb: 0.0,
        static_level: 0.0,
        stribeck_velocity: 1.0,
        viscous: 0.0,
        smoothing_velocity: 1.0,
    };

    /// Validate the parameters.
    pub fn validate(&self, path: &str) -> Result<(), PlantError> {
        non_negative(&format!("{path}.coulomb"), self.coulomb)?;
        non_negative(&format!("{path}.static_level"), self.static_level)?;
        positive(&format!("{path}.stribeck_velocity"), self.stribeck_velocity)?;
        non_negative(&format!("{path}.viscous"), self.viscous)?;
        positive(
            &format!("{path}.smoothing_velocity"),
            self.smoothing_velocity,
        )
    }

    /// Friction force/torque opposing velocity v.
    ///
    /// Two library calls are skipped where their result is known exactly, so the value is
    /// bitwise the plain formula's (tested): exp(−r²) is +0 for −r² < −746 (it underflows
    /// below −745.13), and tanh(a) is ±1 for |a| ≥ 22 (1 − tanh(22) ≈ 1.6·10⁻¹⁹ is below half
    /// an ulp of 1; glibc's tanh returns exactly ±1 there by the same test). Away from zero
    /// velocity — most of the time on the motor side — the friction law then costs a few
    /// multiplications instead of two transcendental calls.
    #[inline]
    pub fn force(&self, v: f64) -> f64 {
        let r = v / self.stribeck_velocity;
        let e = -r * r;
        let stribeck = if e < -746.0 { 0.0 } else { e.exp() };
        let level = self.coulomb + (self.static_level - self.coulomb) * stribeck;
        let a = v / self.smoothing_velocity;
        let sign = if a.abs() >= 22.0 {
            1.0f64.copysign(a)
        } else {
            a.tanh()
        };
        level * sign + self.viscous * v
    }
}
