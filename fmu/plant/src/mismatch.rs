//! Real-plant / nominal-model mismatch factors, applied exactly as the monolithic experiment
//! applies them (`nsa_experiment::apply_mismatch`): real value = nominal × factor.
//!
//! Written here rather than imported so that the FMU binary depends on the physics crate only,
//! not on the experiment runner; the coupled-FMU test (fmu/controller/tests/fmu_coupled.rs)
//! runs experiments with non-unit factors against `nsa_experiment`, so the two cannot drift
//! apart unnoticed.

use nsa_plant::joint::{MotorDrive, NsaJointParams};
use nsa_plant::PlantParams;

/// The four factors (all 1 by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mismatch {
    /// Link inertia (single joint) or all link masses and inertias (robot).
    pub link_inertia: f64,
    /// Link viscous damping.
    pub link_damping: f64,
    /// NSA spring curve (k1, k3) and cable stiffness.
    pub stiffness: f64,
    /// Motor-side inertias of Eq. (6).
    pub motor_inertia: f64,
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

fn motor(m: &Mismatch, mo: &mut MotorDrive) {
    mo.rotor_inertia *= m.motor_inertia;
    mo.reducer_inertia *= m.motor_inertia;
    mo.drum_inertia *= m.motor_inertia;
}

fn nsa(m: &Mismatch, j: &mut NsaJointParams) {
    j.spring.k1 *= m.stiffness;
    j.spring.k3 *= m.stiffness;
    j.link_damping *= m.link_damping;
    motor(m, &mut j.motor);
}

/// The real plant's parameters: `nominal` with the factors applied.
pub fn apply_mismatch(nominal: &PlantParams, m: &Mismatch) -> PlantParams {
    let mut p = *nominal;
    match &mut p {
        PlantParams::SingleJoint(s) => {
            s.link_inertia *= m.link_inertia;
            nsa(m, &mut s.joint);
        }
        PlantParams::Robot3dof(r) => {
            nsa(m, &mut r.joint1);
            nsa(m, &mut r.joint2);
            r.joint3.cable.stiffness *= m.stiffness;
            r.joint3.link_damping *= m.link_damping;
            motor(m, &mut r.joint3.motor);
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
