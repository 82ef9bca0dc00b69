//! Real-plant / nominal-model mismatch: the real plant's parameters are the nominal ones times
//! four factors, while the controller keeps the nominal model.
//!
//! The paper tunes and runs its controllers on one model; it has no mismatch. We add it (as
//! an experiment setting, all factors 1 by default) to test the robustness the paper claims
//! for the TSM law against the parameter errors a real rig has. It lives here, beside the
//! parameters it transforms, so that the monolithic experiment (`nsa-experiment`) and the plant
//! FMU (`fmu/plant`) apply exactly the same transformation.

use serde::{Deserialize, Serialize};

use crate::friction::Friction;
use crate::joint::{MotorDrive, NsaJointParams};
use crate::params::PlantParams;

/// Multiplicative mismatch factors: real value = nominal × factor. All default to 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mismatch {
    /// Link side inertia: J_l of Eq. (8) on the single-joint rig; every link mass and inertia
    /// of M(q) on the robot. Physically a payload or an inertia identification error.
    #[serde(default = "one")]
    pub link_inertia: f64,
    /// Link viscous damping b_l of Eq. (8) (all joints, including the cable joint's slider
    /// damping). Physically unidentified bearing / guide damping.
    #[serde(default = "one")]
    pub link_damping: f64,
    /// Elastic element: the NSA spring curve τ_s = k1 φ + k3 φ³ (k1 and k3 alike, so the shape
    /// of the curve is kept) and the cable stiffness of joint 3. Physically a spring curve
    /// calibration error.
    #[serde(default = "one")]
    pub stiffness: f64,
    /// Motor side inertia J_eq of Eq. (6)–(7): all three of J_r, J_g and J_w. Physically an
    /// error in the data-sheet rotor, reducer and drum inertias.
    #[serde(default = "one")]
    pub motor_inertia: f64,
    /// Friction levels of every motor drive and link bearing (Coulomb, static and viscous
    /// parts; the Stribeck and smoothing velocities are kept). Physically worn gears or cold
    /// grease. Not in the controller's model at any value.
    #[serde(default = "one")]
    pub friction: f64,
    /// Height of the Bouc–Wen hysteresis loop of every NSA spring (its stiffness k_h; the
    /// loop's shape parameters are kept). Not in the controller's model.
    #[serde(default = "one")]
    pub hysteresis: f64,
    /// Standard deviation of the encoder reading jitter (`noise_counts` of every encoder).
    #[serde(default = "one")]
    pub encoder_noise: f64,
    /// Robot only: the slider (end-effector link) mass and inertias, i.e. a payload carried at
    /// the tool, on top of `link_inertia`. Must stay 1 on the single-joint rig.
    #[serde(default = "one")]
    pub payload: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for Mismatch {
    fn default() -> Self {
        Mismatch {
            link_inertia: 1.0,
            link_damping: 1.0,
            stiffness: 1.0,
            motor_inertia: 1.0,
            friction: 1.0,
            hysteresis: 1.0,
            encoder_noise: 1.0,
            payload: 1.0,
        }
    }
}

impl Mismatch {
    /// Checks every factor: finite, > 0 (≥ 0 for the damping, which may be switched off).
    /// Errors name the factor as written (`mismatch.link_inertia`).
    pub fn validate(&self) -> Result<(), crate::PlantError> {
        use crate::error::{non_negative, positive};
        positive("mismatch.link_inertia", self.link_inertia)?;
        non_negative("mismatch.link_damping", self.link_damping)?;
        positive("mismatch.stiffness", self.stiffness)?;
        positive("mismatch.motor_inertia", self.motor_inertia)?;
        // The plant-only factors may switch their effect off (0), never reverse it.
        non_negative("mismatch.friction", self.friction)?;
        non_negative("mismatch.hysteresis", self.hysteresis)?;
        non_negative("mismatch.encoder_noise", self.encoder_noise)?;
        positive("mismatch.payload", self.payload)
    }

    /// The real plant's parameters: `nominal` with the factors applied (see [`apply_mismatch`]).
    pub fn apply(&self, nominal: &PlantParams) -> PlantParams {
        apply_mismatch(nominal, self)
    }

    fn motor(&self, mo: &mut MotorDrive) {
        mo.rotor_inertia *= self.motor_inertia;
        mo.reducer_inertia *= self.motor_inertia;
        mo.drum_inertia *= self.motor_inertia;
        self.friction(&mut mo.friction);
    }

    fn friction(&self, f: &mut Friction) {
        f.coulomb *= self.friction;
        f.static_level *= self.friction;
        f.viscous *= self.friction;
    }

    fn nsa(&self, j: &mut NsaJointParams) {
        j.spring.k1 *= self.stiffness;
        j.spring.k3 *= self.stiffness;
        j.link_damping *= self.link_damping;
        j.hysteresis.k_h *= self.hysteresis;
        j.encoder.noise_counts *= self.encoder_noise;
        self.friction(&mut j.link_friction);
        self.motor(&mut j.motor);
    }

    /// True when every factor is exactly 1 (the real plant is the nominal one).
    pub fn is_identity(&self) -> bool {
        *self == Mismatch::default()
    }
}

/// The real plant's parameters: `nominal` with the factors of `m` applied (real = nominal ×
/// factor). Parameters no factor names (gear ratios, geometry, torque limits, encoder
/// resolution) are kept. With the four original factors only (friction, hysteresis,
/// encoder_noise, payload = 1) every product is by exactly 1, so the real plant of the
/// existing experiments is bitwise what it was before these factors existed.
pub fn apply_mismatch(nominal: &PlantParams, m: &Mismatch) -> PlantParams {
    let mut p = *nominal;
    match &mut p {
        PlantParams::SingleJoint(s) => {
            s.link_inertia *= m.link_inertia;
            m.nsa(&mut s.joint);
        }
        PlantParams::Robot3dof(r) => {
            m.nsa(&mut r.joint1);
            m.nsa(&mut r.joint2);
            r.joint3.cable.stiffness *= m.stiffness;
            r.joint3.link_damping *= m.link_damping;
            r.joint3.encoder.noise_counts *= m.encoder_noise;
            m.friction(&mut r.joint3.link_friction);
            m.motor(&mut r.joint3.motor);
            let ms = &mut r.masses;
            ms.slider_mass *= m.payload;
            ms.slider_inertia_axial *= m.payload;
            ms.slider_inertia_perp *= m.payload;
            ms.turret_inertia *= m.link_inertia;
            ms.arm_mass *= m.link_inertia;
            ms.arm_inertia_axial *= m.link_inertia;
            ms.arm_inertia_perp *= m.link_inertia;
            ms.slider_mass *= m.link_inertia;
            ms.slider_inertia_axial *= m.link_inertia;
            ms.slider_inertia_perp *= m.link_inertia;
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn load(name: &str) -> PlantParams {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../models")
            .join(name);
        PlantParams::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    }

    #[test]
    fn unit_factors_keep_the_nominal_parameters() {
        for name in ["nsa-joint.toml", "robot-3dof.toml"] {
            let nominal = load(name);
            assert_eq!(Mismatch::default().apply(&nominal), nominal, "{name}");
        }
    }

    #[test]
    fn each_factor_scales_only_its_parameters() {
        let m = Mismatch {
            link_inertia: 2.0,
            link_damping: 3.0,
            stiffness: 0.5,
            motor_inertia: 1.5,
            ..Mismatch::default()
        };
        let PlantParams::SingleJoint(n) = load("nsa-joint.toml") else {
            panic!("nsa-joint.toml is a single joint");
        };
        let PlantParams::SingleJoint(r) = m.apply(&PlantParams::SingleJoint(n)) else {
            panic!("the configuration must be kept");
        };
        assert_eq!(r.link_inertia, 2.0 * n.link_inertia);
        assert_eq!(r.joint.link_damping, 3.0 * n.joint.link_damping);
        assert_eq!(r.joint.spring.k1, 0.5 * n.joint.spring.k1);
        assert_eq!(r.joint.spring.k3, 0.5 * n.joint.spring.k3);
        let rel = (r.joint.motor.j_eq() - 1.5 * n.joint.motor.j_eq()).abs() / n.joint.motor.j_eq();
        assert!(rel < 1e-12, "J_eq scales with motor_inertia: {rel}");
        assert_eq!(r.joint.motor.b_eq(), n.joint.motor.b_eq());
        assert_eq!(r.joint.hysteresis, n.joint.hysteresis);

        let PlantParams::Robot3dof(n) = load("robot-3dof.toml") else {
            panic!("robot-3dof.toml is the robot");
        };
        let PlantParams::Robot3dof(r) = m.apply(&PlantParams::Robot3dof(n)) else {
            panic!("the configuration must be kept");
        };
        assert_eq!(r.joint3.cable.stiffness, 0.5 * n.joint3.cable.stiffness);
        assert_eq!(r.joint3.link_damping, 3.0 * n.joint3.link_damping);
        assert_eq!(r.masses.slider_mass, 2.0 * n.masses.slider_mass);
        assert_eq!(r.masses.turret_inertia, 2.0 * n.masses.turret_inertia);
        assert_eq!(r.joint2.spring.k1, 0.5 * n.joint2.spring.k1);
        assert_eq!(r.joint1.motor.r1, n.joint1.motor.r1);
    }

    #[test]
    fn plant_only_factors_scale_friction_hysteresis_noise_and_payload() {
        let m = Mismatch {
            friction: 2.0,
            hysteresis: 3.0,
            encoder_noise: 4.0,
            payload: 5.0,
            ..Mismatch::default()
        };
        assert!(!m.is_identity() && Mismatch::default().is_identity());
        let PlantParams::SingleJoint(n) = load("nsa-joint.toml") else {
            panic!("nsa-joint.toml is a single joint");
        };
        let PlantParams::SingleJoint(r) = m.apply(&PlantParams::SingleJoint(n)) else {
            panic!("the configuration must be kept");
        };
        assert_eq!(
            r.joint.link_friction.coulomb,
            2.0 * n.joint.link_friction.coulomb
        );
        assert_eq!(
            r.joint.motor.friction.static_level,
            2.0 * n.joint.motor.friction.static_level
        );
        assert_eq!(
            r.joint.motor.friction.stribeck_velocity,
            n.joint.motor.friction.stribeck_velocity
        );
        assert_eq!(r.joint.hysteresis.k_h, 3.0 * n.joint.hysteresis.k_h);
        assert_eq!(
            r.joint.encoder.noise_counts,
            4.0 * n.joint.encoder.noise_counts
        );
        assert_eq!(r.link_inertia, n.link_inertia);
        let PlantParams::Robot3dof(n) = load("robot-3dof.toml") else {
            panic!("robot-3dof.toml is the robot");
        };
        let PlantParams::Robot3dof(r) = m.apply(&PlantParams::Robot3dof(n)) else {
            panic!("the configuration must be kept");
        };
        assert_eq!(r.masses.slider_mass, 5.0 * n.masses.slider_mass);
        assert_eq!(r.masses.arm_mass, n.masses.arm_mass);
        assert_eq!(
            r.joint3.encoder.noise_counts,
            4.0 * n.joint3.encoder.noise_counts
        );
        assert_eq!(
            r.joint3.motor.friction.coulomb,
            2.0 * n.joint3.motor.friction.coulomb
        );
        assert_eq!(r.joint2.hysteresis.k_h, 3.0 * n.joint2.hysteresis.k_h);
    }
}
