//! Plant parameter files (`models/*.toml`), loaded with serde. All values in SI units; each
//! value in the files carries a comment saying whether it comes from the paper, the literature
//! or is an assumption.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::dynamics::MassProperties;
use crate::error::PlantError;
use crate::integrate::Integrator;
use crate::joint::{CableJointParams, NsaJointParams};
use crate::kinematics::Kinematics;

/// The single-joint rig of experiment 1 (paper §5.2): one NSA revolute joint driving a link
/// inertia about a vertical axis, so no gravity acts on it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SingleJointParams {
    /// The NSA joint.
    pub joint: NsaJointParams,
    /// Link (load) inertia J_l [kg·m²] of Eq. (8).
    pub link_inertia: f64,
    /// Integrator used by `Plant::advance`.
    #[serde(default)]
    pub integrator: Integrator,
}

/// The 3-DOF robot (paper §2.1, Figure 1): yaw NSA, pitch NSA, cable-driven prismatic joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotParams {
    /// Yaw joint θ1.
    pub joint1: NsaJointParams,
    /// Pitch joint θ2.
    pub joint2: NsaJointParams,
    /// Prismatic joint d3.
    pub joint3: CableJointParams,
    /// Geometry.
    pub kinematics: Kinematics,
    /// Mass properties.
    pub masses: MassProperties,
    /// Integrator used by `Plant::advance`.
    #[serde(default)]
    pub integrator: Integrator,
}

/// A plant parameter file: either configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
// Both variants are a few hundred bytes of plain numbers; keeping them inline keeps the type Copy.
#[allow(clippy::large_enum_variant)]
pub enum PlantParams {
    /// `kind = "single-joint"`.
    SingleJoint(SingleJointParams),
    /// `kind = "robot-3dof"`.
    #[serde(rename = "robot-3dof")]
    Robot3dof(RobotParams),
}

impl PlantParams {
    /// Parse from TOML text.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, PlantError> {
        toml::from_str(text).map_err(|e| PlantError::Load {
            path: origin.to_string(),
            reason: e.to_string(),
        })
    }

    /// Load from a file.
    pub fn load(path: &Path) -> Result<Self, PlantError> {
        let text = std::fs::read_to_string(path).map_err(|e| PlantError::Load {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Number of joints (1 or 3).
    pub fn n_joints(&self) -> usize {
        match self {
            PlantParams::SingleJoint(_) => 1,
            PlantParams::Robot3dof(_) => 3,
        }
    }

    /// The integrator setting.
    pub fn integrator(&self) -> Integrator {
        match self {
            PlantParams::SingleJoint(p) => p.integrator,
            PlantParams::Robot3dof(p) => p.integrator,
        }
    }

    /// Replace the integrator setting.
    pub fn set_integrator(&mut self, integrator: Integrator) {
        match self {
            PlantParams::SingleJoint(p) => p.integrator = integrator,
            PlantParams::Robot3dof(p) => p.integrator = integrator,
        }
    }
}
