//! Real-plant / nominal-model mismatch: the real plant's parameters are the nominal ones times
//! four factors, while the controller keeps the nominal model.
//!
//! The paper tunes and runs its controllers on one model; it has no mismatch. We add it (as
//! an experiment setting, all factors 1 by default) to test the robustness the paper claims
//! for the TSM law against the parameter errors a real rig has. It lives here, beside the
//! parameters it transforms, so that the monolithic experiment (`nsa-experiment`) and the plant
//! FMU (`fmu/plant`) apply exactly the same transformation.

use serde::{Deserialize, Serialize};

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
        positive("mismatch.motor_inertia", self.motor_inertia)
    }

    /// The real plant's parameters: `nominal` with the factors applied (see [`apply_mismatch`]).
    pub fn apply(&self, nominal: &PlantParams) -> PlantParams {
        apply_mismatch(nominal, self)
    }

    fn motor(&self, mo: &mut MotorDrive) {
        mo.rotor_inertia *= self.motor_inertia;
        mo.reducer_inertia *= self.motor_inertia;
        mo.drum_inertia *= self.motor_inertia;
    }

    fn nsa(&self, j: &mut NsaJointParams) {
        j.spring.k1 *= self.stiffness;
        j.spring.k3 *= self.stiffness;
        j.link_damping *= self.link_damping;
        self.motor(&mut j.motor);
    }
}

/// The real plant's parameters: `nominal` with the factors of `m` applied (real = nominal ×
/// factor). Parameters no factor names (friction, hysteresis, encoders, gear ratios, geometry)
/// are kept.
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
            m.motor(&mut r.joint3.motor);
            let ms = &mut r.masses;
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
}
