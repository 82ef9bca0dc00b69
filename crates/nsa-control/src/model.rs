//! The controller's (nominal) model of the plant: what the controller believes.
//!
//! Built from a plant parameter file. It holds per joint the drive data of Eq. (7) (R1R2, lever
//! ℓ, J_eq, b_eq, τ_max) and the static elastic curve (for the inverse φ* = τ_s⁻¹(τ_k*)), plus
//! the link model: J_l, b_l for the single joint, M(q), C(q, q̇), g(q), B for the robot. The
//! model deliberately contains no Coulomb/Stribeck friction and no hysteresis: those are the
//! "nonlinear factors" (the lumped D of Eq. (25)) the outer law must reject. When the experiment
//! perturbs the plant (parameter mismatch), the controller keeps this nominal model.

use nalgebra::Vector3;
use nsa_plant::dynamics::MassProperties;
use nsa_plant::joint::{Coupling, Joint};
use nsa_plant::kinematics::Kinematics;
use nsa_plant::{PlantParams, MAX_JOINTS};

use crate::error::ControlError;

/// Drive model of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveModel {
    /// ℓ/(R1R2): link-side drive coordinate per motor radian.
    pub drive_factor: f64,
    /// J_eq (Eq. (7)).
    pub j_eq: f64,
    /// b_eq (Eq. (7)).
    pub b_eq: f64,
    /// Motor torque limit.
    pub torque_limit: f64,
    /// Elastic element (static curve used for the inverse).
    pub coupling: Coupling,
    /// Link viscous damping b_l.
    pub link_damping: f64,
    /// One count of the link encoder Δ_l \[rad or m\] (the count gain of `crate::aware`).
    pub link_count: f64,
}

impl DriveModel {
    fn from_joint(j: &Joint) -> Self {
        DriveModel {
            drive_factor: j.drive_factor(),
            j_eq: j.motor.j_eq(),
            b_eq: j.motor.b_eq(),
            torque_limit: j.motor.torque_limit,
            coupling: j.coupling,
            link_damping: j.link_damping,
            link_count: j.encoder.link_resolution(j.prismatic),
        }
    }
}

/// Link-side model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkModel {
    /// Single joint: Ĵ_l.
    Single {
        /// Link inertia.
        inertia: f64,
    },
    /// Robot: rigid-body model and kinematics.
    Robot {
        /// Mass properties.
        masses: MassProperties,
        /// Kinematics.
        kinematics: Kinematics,
    },
}

/// The controller's model of the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlModel {
    /// Number of joints.
    pub n: usize,
    /// Per joint.
    pub drives: [DriveModel; MAX_JOINTS],
    /// Link side.
    pub link: LinkModel,
}

impl ControlModel {
    /// Build from (nominal) plant parameters, validating them.
    pub fn from_params(p: &PlantParams) -> Result<Self, ControlError> {
        let plant = nsa_plant::Plant::new(p)?;
        let n = plant.n_joints();
        let drives = std::array::from_fn(|i| DriveModel::from_joint(plant.joint(i.min(n - 1))));
        let link = match p {
            PlantParams::SingleJoint(s) => LinkModel::Single {
                inertia: s.link_inertia,
            },
            PlantParams::Robot3dof(r) => LinkModel::Robot {
                masses: r.masses,
                kinematics: r.kinematics,
            },
        };
        Ok(ControlModel { n, drives, link })
    }

    /// Kinematics, if a robot.
    pub fn kinematics(&self) -> Option<&Kinematics> {
        match &self.link {
            LinkModel::Robot { kinematics, .. } => Some(kinematics),
            LinkModel::Single { .. } => None,
        }
    }

    /// Model gravity ĝ(q) (zero for the single joint).
    pub fn gravity(&self, q: &[f64; 3]) -> [f64; 3] {
        match &self.link {
            LinkModel::Single { .. } => [0.0; 3],
            LinkModel::Robot { masses, .. } => {
                let g = masses.gravity_vector(q);
                [g[0], g[1], g[2]]
            }
        }
    }

    /// Model-based link torque for a desired link acceleration a:
    /// single joint Ĵ_l a + b̂_l q̇; robot M̂(q) a + Ĉ(q, q̇) q̇ + ĝ(q) + B̂ q̇.
    pub fn inverse_dynamics(&self, q: &[f64; 3], qd: &[f64; 3], a: &[f64; 3]) -> [f64; 3] {
        match &self.link {
            LinkModel::Single { inertia } => [
                inertia * a[0] + self.drives[0].link_damping * qd[0],
                0.0,
                0.0,
            ],
            LinkModel::Robot { masses, .. } => {
                let qd_v = Vector3::from(*qd);
                let t = masses.mass_matrix(q) * Vector3::from(*a)
                    + masses.coriolis(q, qd) * qd_v
                    + masses.gravity_vector(q);
                std::array::from_fn(|i| t[i] + self.drives[i].link_damping * qd[i])
            }
        }
    }

    /// The diagonal of M̂(q) (single joint: Ĵ_l).
    pub fn inertia_diagonal(&self, q: &[f64; 3]) -> [f64; 3] {
        match &self.link {
            LinkModel::Single { inertia } => [*inertia, 0.0, 0.0],
            LinkModel::Robot { masses, .. } => {
                let m = masses.mass_matrix(q);
                [m[(0, 0)], m[(1, 1)], m[(2, 2)]]
            }
        }
    }

    /// Inertia-only term (the printed Eq. (15) uses J_e a + b_e θ̇_e; the robot uses M̂ a + B̂ q̇).
    pub fn inertia_and_damping(&self, q: &[f64; 3], qd: &[f64; 3], a: &[f64; 3]) -> [f64; 3] {
        match &self.link {
            LinkModel::Single { inertia } => [
                inertia * a[0] + self.drives[0].link_damping * qd[0],
                0.0,
                0.0,
            ],
            LinkModel::Robot { masses, .. } => {
                let t = masses.mass_matrix(q) * Vector3::from(*a);
                std::array::from_fn(|i| t[i] + self.drives[i].link_damping * qd[i])
            }
        }
    }
}
