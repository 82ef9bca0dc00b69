//! Rigid-body dynamics M(q) q̈ + C(q, q̇) q̇ + g(q) = τ of the yaw–pitch–prismatic arm.
//!
//! Bodies (masses and inertias are assumptions, see `models/robot-3dof.toml`):
//! 1. the turret, rotating about z with θ1 only: inertia I1 about z;
//! 2. the arm, rotating with θ1 and θ2: mass m2, centre of mass on the arm axis at distance c2
//!    from the pitch axis, inertia about its centre of mass I2a (about the arm axis) and I2p
//!    (about any perpendicular axis; axisymmetric body);
//! 3. the slider (joint 3), moving along the arm axis: mass m3, centre of mass at
//!    r3 = c3 + d3, inertias I3a, I3p.
//!
//! Derivation. Let e_r = (c1c2, s1c2, s2) be the arm axis, e_θ = (−c1s2, −s1s2, c2) and
//! e_y = (−s1, c1, 0). The arm's angular velocity is ω = θ̇1 ẑ − θ̇2 e_y with ẑ = s2 e_r + c2 e_θ,
//! so in the body frame (e_r, e_θ, e_y): ω = (θ̇1 s2, θ̇1 c2, −θ̇2). A point at distance c on the
//! axis has velocity ċ e_r + c(θ̇1 c2 e_y + θ̇2 e_θ), i.e. |v|² = ċ² + c²(θ̇1² c2² + θ̇2²). Hence
//!
//! T = ½ I1 θ̇1² + ½ Ia θ̇1² s2² + ½ P(d3) (θ̇1² c2² + θ̇2²) + ½ m3 ḋ3²,
//! with Ia = I2a + I3a and P(d3) = I2p + I3p + m2 c2² + m3 r3²,
//!
//! so M(q) = diag(I1 + Ia s2² + P c2², P, m3): diagonal, because spherical coordinates are
//! orthogonal. The potential is V = g (m2 c2 + m3 r3) s2, so
//! g(q) = ∂V/∂q = (0, g (m2 c2 + m3 r3) c2, g m3 s2).
//! C is built from the Christoffel symbols of the first kind,
//! C_kj = Σ_i ½ (∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k) q̇_i,
//! with the non-zero partial derivatives ∂M11/∂θ2 = 2 s2 c2 (Ia − P), ∂M11/∂d3 = 2 m3 r3 c2²,
//! ∂M22/∂d3 = 2 m3 r3. This choice makes Ṁ − 2C skew-symmetric (tested).
//!
//! In the robot, the link-side equation of each joint (Eq. (8) generalised) reads
//! M(q) q̈ + C q̇ + g(q) + B_l q̇ + τ_fric,l(q̇) = τ_k − τ_ext, where τ_k is the vector of NSA spring
//! torques (joints 1, 2) and the cable force (joint 3).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, PlantError};

/// Mass properties of the three bodies.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassProperties {
    /// Turret inertia about z, I1 [kg·m²].
    pub turret_inertia: f64,
    /// Arm mass m2 \[kg\].
    pub arm_mass: f64,
    /// Arm centre of mass distance from the pitch axis c2 \[m\].
    pub arm_com: f64,
    /// Arm inertia about its own axis I2a [kg·m²].
    pub arm_inertia_axial: f64,
    /// Arm inertia about a perpendicular axis through its centre of mass I2p [kg·m²].
    pub arm_inertia_perp: f64,
    /// Slider (joint 3 body plus end effector) mass m3 \[kg\].
    pub slider_mass: f64,
    /// Slider centre of mass distance from the pitch axis at d3 = 0, c3 \[m\].
    pub slider_com: f64,
    /// Slider inertia about the arm axis I3a [kg·m²].
    pub slider_inertia_axial: f64,
    /// Slider inertia about a perpendicular axis through its centre of mass I3p [kg·m²].
    pub slider_inertia_perp: f64,
    /// Gravitational acceleration g [m/s²] (0 disables gravity).
    pub gravity: f64,
}

impl MassProperties {
    /// Validate the parameters.
    pub fn validate(&self, path: &str) -> Result<(), PlantError> {
        positive(&format!("{path}.turret_inertia"), self.turret_inertia)?;
        positive(&format!("{path}.arm_mass"), self.arm_mass)?;
        non_negative(&format!("{path}.arm_com"), self.arm_com)?;
        positive(&format!("{path}.arm_inertia_axial"), self.arm_inertia_axial)?;
        positive(&format!("{path}.arm_inertia_perp"), self.arm_inertia_perp)?;
        positive(&format!("{path}.slider_mass"), self.slider_mass)?;
        non_negative(&format!("{path}.slider_com"), self.slider_com)?;
        non_negative(
            &format!("{path}.slider_inertia_axial"),
            self.slider_inertia_axial,
        )?;
        non_negative(
            &format!("{path}.slider_inertia_perp"),
            self.slider_inertia_perp,
        )?;
        non_negative(&format!("{path}.gravity"), self.gravity)
    }

    #[inline]
    fn r3(&self, q: &[f64; 3]) -> f64 {
        self.slider_com + q[2]
    }

    #[inline]
    fn axial(&self) -> f64 {
        self.arm_inertia_axial + self.slider_inertia_axial
    }

    /// P(d3) = I2p + I3p + m2 c2² + m3 r3².
    #[inline]
    fn pitch_inertia(&self, q: &[f64; 3]) -> f64 {
        let r3 = self.r3(q);
        self.arm_inertia_perp
            + self.slider_inertia_perp
            + self.arm_mass * self.arm_com * self.arm_com
            + self.slider_mass * r3 * r3
    }

    /// Mass matrix M(q) = diag(I1 + Ia s2² + P c2², P, m3).
    pub fn mass_matrix(&self, q: &[f64; 3]) -> Matrix3<f64> {
        let (s2, c2) = q[1].sin_cos();
        let p = self.pitch_inertia(q);
        Matrix3::from_diagonal(&Vector3::new(
            self.turret_inertia + self.axial() * s2 * s2 + p * c2 * c2,
            p,
            self.slider_mass,
        ))
    }

    /// The partial derivatives ∂M/∂q_i, i = 0, 1, 2.
    pub fn mass_matrix_partials(&self, q: &[f64; 3]) -> [Matrix3<f64>; 3] {
        let (s2, c2) = q[1].sin_cos();
        let p = self.pitch_inertia(q);
        let r3 = self.r3(q);
        let dp = 2.0 * self.slider_mass * r3;
        let mut d2 = Matrix3::zeros();
        d2[(0, 0)] = 2.0 * s2 * c2 * (self.axial() - p);
        let mut d3 = Matrix3::zeros();
        d3[(0, 0)] = dp * c2 * c2;
        d3[(1, 1)] = dp;
        [Matrix3::zeros(), d2, d3]
    }

    /// Coriolis/centrifugal matrix C(q, q̇) from the Christoffel symbols.
    pub fn coriolis(&self, q: &[f64; 3], qd: &[f64; 3]) -> Matrix3<f64> {
        let dm = self.mass_matrix_partials(q);
        let mut c = Matrix3::zeros();
        for k in 0..3 {
            for j in 0..3 {
                let mut acc = 0.0;
                for (i, dmi) in dm.iter().enumerate() {
                    acc += 0.5 * (dmi[(k, j)] + dm[j][(k, i)] - dm[k][(i, j)]) * qd[i];
                }
                c[(k, j)] = acc;
            }
        }
        c
    }

    /// Gravity vector g(q) = ∂V/∂q.
    pub fn gravity_vector(&self, q: &[f64; 3]) -> Vector3<f64> {
        let (s2, c2) = q[1].sin_cos();
        let m = self.arm_mass * self.arm_com + self.slider_mass * self.r3(q);
        Vector3::new(
            0.0,
            self.gravity * m * c2,
            self.gravity * self.slider_mass * s2,
        )
    }

    /// What the plant's right-hand side needs of M(q) q̈ + C(q, q̇) q̇ + g(q) = τ, with one
    /// `sin_cos`: the diagonal of M(q) and the bias b = −C(q, q̇) q̇ − g(q), so that
    /// q̈ = M⁻¹ (b + τ).
    ///
    /// Bitwise equal to `mass_matrix(q)` and `-coriolis(q, qd) * qd - gravity_vector(q)`
    /// (nalgebra's product adds the columns in order, c_k0 q̇0 + c_k1 q̇1 + c_k2 q̇2): the same
    /// operations in the same order, with the Christoffel sums' structural zeros (every
    /// ∂M/∂q entry but ∂M11/∂θ2, ∂M11/∂d3 and ∂M22/∂d3) left out — adding an exact zero
    /// changes no bit of a non-zero sum. Tested against the generic formulas.
    #[inline]
    pub fn diagonal_and_bias(&self, q: &[f64; 3], qd: &[f64; 3]) -> ([f64; 3], [f64; 3]) {
        let (s2, c2) = q[1].sin_cos();
        let p = self.pitch_inertia(q);
        let diag = [
            self.turret_inertia + self.axial() * s2 * s2 + p * c2 * c2,
            p,
            self.slider_mass,
        ];
        let r3 = self.r3(q);
        let dp = 2.0 * self.slider_mass * r3;
        // ∂M11/∂θ2, ∂M11/∂d3, ∂M22/∂d3 as in `mass_matrix_partials`.
        let a = 2.0 * s2 * c2 * (self.axial() - p);
        let b = dp * c2 * c2;
        let d = dp;
        // C_kj = Σ_i ½ (∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k) q̇_i, non-zero terms only.
        let c = [
            [
                0.5 * a * qd[1] + 0.5 * b * qd[2],
                0.5 * a * qd[0],
                0.5 * b * qd[0],
            ],
            [0.5 * -a * qd[0], 0.5 * d * qd[2], 0.5 * d * qd[1]],
            [0.5 * -b * qd[0], 0.5 * -d * qd[1], 0.0],
        ];
        let m = self.arm_mass * self.arm_com + self.slider_mass * r3;
        let g = [
            0.0,
            self.gravity * m * c2,
            self.gravity * self.slider_mass * s2,
        ];
        let bias =
            std::array::from_fn(|k| -c[k][0] * qd[0] + -c[k][1] * qd[1] + -c[k][2] * qd[2] - g[k]);
        (diag, bias)
    }

    /// Potential energy V(q) = g (m2 c2 + m3 r3) s2.
    pub fn potential_energy(&self, q: &[f64; 3]) -> f64 {
        let m = self.arm_mass * self.arm_com + self.slider_mass * self.r3(q);
        self.gravity * m * q[1].sin()
    }

    /// Kinetic energy ½ q̇ᵀ M q̇.
    pub fn kinetic_energy(&self, q: &[f64; 3], qd: &[f64; 3]) -> f64 {
        let v = Vector3::from(*qd);
        0.5 * v.dot(&(self.mass_matrix(q) * v))
    }
}
