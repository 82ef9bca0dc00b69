//! Closed-form kinematics of the yaw–pitch–prismatic arm (joints θ1, θ2, d3).
//!
//! Geometry (assumed; the paper gives no dimensions, see `models/robot-3dof.toml`): joint 1 is
//! a yaw about the vertical z axis through the base; joint 2 a pitch (elevation) about a
//! horizontal axis at height h0 on the yaw axis; joint 3 slides along the arm. The end effector
//! sits at distance r = l0 + d3 from the pitch axis. With c_i = cos θ_i, s_i = sin θ_i:
//!
//! p(q) = ( r c1 c2,  r s1 c2,  h0 + r s2 )                       (forward kinematics)
//!
//! Inverse kinematics (closed form, unique for r > 0, c2 > 0): with v = p − (0, 0, h0),
//! θ1 = atan2(v_y, v_x), θ2 = atan2(v_z, √(v_x² + v_y²)), d3 = |v| − l0.
//!
//! Jacobian J = ∂p/∂q, columns
//! ∂p/∂θ1 = (−r s1 c2, r c1 c2, 0), ∂p/∂θ2 = (−r c1 s2, −r s1 s2, r c2), ∂p/∂d3 = (c1 c2, s1 c2, s2),
//! det J = r² c2 (singular only at r = 0 or on the vertical c2 = 0). The time derivative J̇ is
//! written out term by term in [`Kinematics::jacobian_dot`]; joint velocities and accelerations of
//! a Cartesian path follow as q̇ = J⁻¹ṗ and q̈ = J⁻¹(p̈ − J̇q̇).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{positive, PlantError};

/// (q, q̇, q̈) of a joint-space motion.
pub type JointMotion = ([f64; 3], [f64; 3], [f64; 3]);

/// Geometry of the arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kinematics {
    /// Height of the pitch axis above the base h0 \[m\].
    pub base_height: f64,
    /// Distance from the pitch axis to the end effector at d3 = 0, l0 \[m\].
    pub arm_offset: f64,
    /// Lower stroke limit of joint 3 \[m\] (IK rejects points outside the stroke).
    pub d3_min: f64,
    /// Upper stroke limit of joint 3 \[m\].
    pub d3_max: f64,
}

impl Kinematics {
    /// Validate the geometry.
    pub fn validate(&self, path: &str) -> Result<(), PlantError> {
        positive(&format!("{path}.base_height"), self.base_height)?;
        positive(&format!("{path}.arm_offset"), self.arm_offset)?;
        if !(self.d3_min.is_finite() && self.d3_max.is_finite() && self.d3_min < self.d3_max) {
            return Err(PlantError::InvalidParameter {
                name: format!("{path}.d3_max"),
                value: self.d3_max,
                reason: "stroke needs finite d3_min < d3_max",
            });
        }
        if self.arm_offset + self.d3_min <= 0.0 {
            return Err(PlantError::InvalidParameter {
                name: format!("{path}.d3_min"),
                value: self.d3_min,
                reason: "arm_offset + d3_min must be > 0",
            });
        }
        Ok(())
    }

    /// Forward kinematics p(q).
    pub fn forward(&self, q: &[f64; 3]) -> [f64; 3] {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let r = self.arm_offset + q[2];
        [r * c1 * c2, r * s1 * c2, self.base_height + r * s2]
    }

    /// Inverse kinematics q(p); errors on the vertical singularity or outside the stroke.
    pub fn inverse(&self, p: &[f64; 3]) -> Result<[f64; 3], PlantError> {
        if p.iter().any(|v| !v.is_finite()) {
            return Err(PlantError::Unreachable {
                p: *p,
                reason: "non-finite coordinates",
            });
        }
        let (x, y, z) = (p[0], p[1], p[2] - self.base_height);
        let rho = x.hypot(y);
        if rho < 1e-9 {
            return Err(PlantError::Unreachable {
                p: *p,
                reason: "on the vertical axis (kinematic singularity c2 = 0)",
            });
        }
        let r = rho.hypot(z);
        let d3 = r - self.arm_offset;
        if d3 < self.d3_min - 1e-12 || d3 > self.d3_max + 1e-12 {
            return Err(PlantError::Unreachable {
                p: *p,
                reason: "outside the stroke of joint 3",
            });
        }
        Ok([y.atan2(x), z.atan2(rho), d3])
    }

    /// Jacobian J(q) = ∂p/∂q.
    pub fn jacobian(&self, q: &[f64; 3]) -> Matrix3<f64> {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let r = self.arm_offset + q[2];
        Matrix3::new(
            -r * s1 * c2,
            -r * c1 * s2,
            c1 * c2,
            r * c1 * c2,
            -r * s1 * s2,
            s1 * c2,
            0.0,
            r * c2,
            s2,
        )
    }

    /// J̇(q, q̇) = Σ_i ∂J/∂q_i q̇_i, written out column by column.
    pub fn jacobian_dot(&self, q: &[f64; 3], qd: &[f64; 3]) -> Matrix3<f64> {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let r = self.arm_offset + q[2];
        let (w1, w2, rd) = (qd[0], qd[1], qd[2]);
        // Column 1: d/dt (−r s1 c2, r c1 c2, 0).
        let a11 = -rd * s1 * c2 - r * c1 * c2 * w1 + r * s1 * s2 * w2;
        let a21 = rd * c1 * c2 - r * s1 * c2 * w1 - r * c1 * s2 * w2;
        // Column 2: d/dt (−r c1 s2, −r s1 s2, r c2).
        let a12 = -rd * c1 * s2 + r * s1 * s2 * w1 - r * c1 * c2 * w2;
        let a22 = -rd * s1 * s2 - r * c1 * s2 * w1 - r * s1 * c2 * w2;
        let a32 = rd * c2 - r * s2 * w2;
        // Column 3: d/dt (c1 c2, s1 c2, s2).
        let a13 = -s1 * c2 * w1 - c1 * s2 * w2;
        let a23 = c1 * c2 * w1 - s1 * s2 * w2;
        let a33 = c2 * w2;
        Matrix3::new(a11, a12, a13, a21, a22, a23, 0.0, a32, a33)
    }

    /// Joint velocity and acceleration of a Cartesian motion (p, ṗ, p̈):
    /// q = IK(p), q̇ = J⁻¹ṗ, q̈ = J⁻¹(p̈ − J̇q̇).
    pub fn inverse_motion(
        &self,
        p: &[f64; 3],
        pd: &[f64; 3],
        pdd: &[f64; 3],
    ) -> Result<JointMotion, PlantError> {
        let q = self.inverse(p)?;
        let jac = self.jacobian(&q);
        let lu = jac.lu();
        let qd_v = lu
            .solve(&Vector3::from(*pd))
            .ok_or(PlantError::Unreachable {
                p: *p,
                reason: "singular Jacobian",
            })?;
        let qd = [qd_v[0], qd_v[1], qd_v[2]];
        let rhs = Vector3::from(*pdd) - self.jacobian_dot(&q, &qd) * qd_v;
        let qdd_v = lu.solve(&rhs).ok_or(PlantError::Unreachable {
            p: *p,
            reason: "singular Jacobian",
        })?;
        Ok((q, qd, [qdd_v[0], qdd_v[1], qdd_v[2]]))
    }
}
