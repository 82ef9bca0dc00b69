//! Elastic cable of the prismatic joint 3 (cable–pulley drive), which can go slack.
//!
//! The paper blames the long cable of joint 3 for "vibration and flab" (§5.3). Model: a closed
//! cable loop over a drive pulley (radius r_p, after the reducer) pulls the slider from both
//! sides. Each side is an elastic strand of stiffness k (N/m) with pretension T_0. With the
//! drive-side cable coordinate x_d = r_p θ_r/(R1R2) and slider position d3, the stretch is
//! δ = x_d − d3 (the "deflection" φ of this joint, in metres); side 1 sees T_0 + kδ, side 2
//! T_0 − kδ. A strand cannot push: its tension is max(0, ·). We use the smooth maximum
//!
//! T(x) = ½ (x + √(x² + ε²)),
//!
//! (ε in newtons, small), so the ODE stays smooth. The net force on the slider is
//! F(δ) = T(T_0 + kδ) − T(T_0 − kδ) + c δ̇ (c: strand damping). While both sides are taut
//! (|kδ| < T_0) the stiffness is 2k; once a side goes slack it halves to k — this is the slack
//! nonlinearity. The potential energy is U(δ) = [G(T_0 + kδ) + G(T_0 − kδ) − 2G(T_0)]/k with the
//! antiderivative G(x) = ¼ (x² + x√(x²+ε²) + ε² ln(x + √(x²+ε²))), so that dU/dδ = F.

use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, PlantError};

/// Two-strand elastic cable with pretension and smooth slack.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cable {
    /// Drive pulley radius r_p \[m\] (lever between the reducer output and the cable).
    pub pulley_radius: f64,
    /// Stiffness of one strand k [N/m].
    pub stiffness: f64,
    /// Pretension T_0 \[N\].
    pub pretension: f64,
    /// Strand damping c [N·s/m] (total, acts on δ̇).
    pub damping: f64,
    /// Slack smoothing ε \[N\].
    pub slack_smoothing: f64,
}

#[inline]
fn smooth_max0(x: f64, eps: f64) -> f64 {
    0.5 * (x + (x * x + eps * eps).sqrt())
}

#[inline]
fn smooth_max0_slope(x: f64, eps: f64) -> f64 {
    0.5 * (1.0 + x / (x * x + eps * eps).sqrt())
}

#[inline]
fn smooth_max0_integral(x: f64, eps: f64) -> f64 {
    let r = (x * x + eps * eps).sqrt();
    0.25 * (x * x + x * r + eps * eps * (x + r).ln())
}

impl Cable {
    /// Validate the parameters.
    pub fn validate(&self, path: &str) -> Result<(), PlantError> {
        positive(&format!("{path}.pulley_radius"), self.pulley_radius)?;
        positive(&format!("{path}.stiffness"), self.stiffness)?;
        non_negative(&format!("{path}.pretension"), self.pretension)?;
        non_negative(&format!("{path}.damping"), self.damping)?;
        positive(&format!("{path}.slack_smoothing"), self.slack_smoothing)
    }

    /// Tensions of the two strands (T1, T2) at stretch δ; both ≥ 0.
    #[inline]
    pub fn tensions(&self, delta: f64) -> (f64, f64) {
        let kd = self.stiffness * delta;
        (
            smooth_max0(self.pretension + kd, self.slack_smoothing),
            smooth_max0(self.pretension - kd, self.slack_smoothing),
        )
    }

    /// Static net force F(δ) = T1 − T2 (monotone increasing in δ).
    #[inline]
    pub fn force(&self, delta: f64) -> f64 {
        let (t1, t2) = self.tensions(delta);
        t1 - t2
    }

    /// Net force with strand damping.
    #[inline]
    pub fn force_with_damping(&self, delta: f64, delta_dot: f64) -> f64 {
        self.force(delta) + self.damping * delta_dot
    }

    /// Tangent stiffness dF/dδ = k (T'(T_0+kδ) + T'(T_0−kδ)) ∈ (0, 2k].
    #[inline]
    pub fn stiffness_at(&self, delta: f64) -> f64 {
        let kd = self.stiffness * delta;
        self.stiffness
            * (smooth_max0_slope(self.pretension + kd, self.slack_smoothing)
                + smooth_max0_slope(self.pretension - kd, self.slack_smoothing))
    }

    /// Potential energy U(δ), U(0) = 0.
    pub fn energy(&self, delta: f64) -> f64 {
        let kd = self.stiffness * delta;
        let e = self.slack_smoothing;
        (smooth_max0_integral(self.pretension + kd, e)
            + smooth_max0_integral(self.pretension - kd, e)
            - 2.0 * smooth_max0_integral(self.pretension, e))
            / self.stiffness
    }

    /// Inverse of the static force curve: δ with F(δ) = f. Safeguarded Newton (bracketed by
    /// |δ| ≤ |f|/k + T_0/k + ε/k, where F is monotone with slope ≥ a positive bound).
    pub fn stretch_for_force(&self, f: f64) -> f64 {
        if !f.is_finite() {
            return f / self.stiffness;
        }
        let k = self.stiffness;
        let bound = (f.abs() + self.pretension + self.slack_smoothing) / k + 1e-12;
        let (mut lo, mut hi) = (-bound, bound);
        // Initial guess: both strands taut.
        let mut d = (f / (2.0 * k)).clamp(lo, hi);
        for _ in 0..60 {
            let r = self.force(d) - f;
            if r > 0.0 {
                hi = d;
            } else {
                lo = d;
            }
            let slope = self.stiffness_at(d);
            let mut next = d - r / slope;
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            if (next - d).abs() <= 1e-15 * (1.0 + d.abs()) {
                return next;
            }
            d = next;
        }
        d
    }
}
