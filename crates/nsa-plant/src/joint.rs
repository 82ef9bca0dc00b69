//! The NSA joint: motor, reducer, wire drive, elastic element and link (paper §2.2).
//!
//! # Motor side, Eq. (1)–(7)
//! Motor rotor, gear reducer (ratio R1) and wire-drive drum (ratio R2):
//!
//! (1) J_r θ̈_r + b_r θ̇_r = τ_m − τ_r,
//! (2) θ_r = R1 θ_g,
//! (3) J_g θ̈_g + b_g θ̇_g = R1 τ_r − τ_g,
//! (4) θ_g = R2 θ_w,
//! (5) J_w θ̈_w + b_w θ̇_w = R2 τ_g − τ_k.
//!
//! Eliminate the internal torques: from (5), τ_g = (J_w θ̈_w + b_w θ̇_w + τ_k)/R2; from (3),
//! τ_r = (J_g θ̈_g + b_g θ̇_g + τ_g)/R1; insert into (1) and use θ_g = θ_r/R1,
//! θ_w = θ_r/(R1R2):
//!
//! (6) (J_r + J_g/R1² + J_w/(R1²R2²)) θ̈_r + (b_r + b_g/R1² + b_w/(R1²R2²)) θ̇_r = τ_m − τ_k/(R1R2),
//! (7) J_eq θ̈_r + b_eq θ̇_r = τ_m − τ_k/(R1R2).
//!
//! We add smoothed motor friction τ_fric,m (see [`crate::friction`]) on the left of (7) and
//! saturate τ_m at ±τ_max (motor driver current limit).
//!
//! # Link side, Eq. (8)
//! J_l θ̈_l + b_l θ̇_l + τ_fric,l = τ_k − τ_ext (in the robot J_l θ̈_l is replaced by the row of
//! M(q) q̈ + C q̇ + g, see [`crate::dynamics`]).
//!
//! # Elastic coupling
//! Deflection φ = ℓ θ_r/(R1R2) − θ_l, with lever ℓ = 1 for the revolute NSA (φ in rad) and
//! ℓ = r_p (pulley radius) for the cable-driven prismatic joint 3 (φ is the cable stretch in m,
//! θ_l = d3). Then the motor equation becomes J_eq θ̈_r + b_eq θ̇_r + τ_fric,m = τ_m − ℓ τ_k/(R1R2),
//! which reduces to Eq. (7) for ℓ = 1 and keeps the power balance exact for ℓ ≠ 1.
//! τ_k = τ_s(φ) + d φ̇ + τ_h (NSA) or the cable force F(φ) + c φ̇ (joint 3).

use serde::{Deserialize, Serialize};

use crate::cable::Cable;
use crate::encoder::Encoder;
use crate::error::{non_negative, positive, PlantError};
use crate::friction::Friction;
use crate::hysteresis::BoucWen;
use crate::spring::NonlinearSpring;

/// Motor, reducer and wire drive of one joint (Eq. (1)–(7)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorDrive {
    /// Rotor inertia J_r [kg·m²].
    pub rotor_inertia: f64,
    /// Reducer inertia J_g [kg·m²] (at the reducer output).
    pub reducer_inertia: f64,
    /// Wire-drive drum inertia J_w [kg·m²].
    pub drum_inertia: f64,
    /// Rotor damping b_r [Nm·s/rad].
    pub rotor_damping: f64,
    /// Reducer damping b_g [Nm·s/rad].
    pub reducer_damping: f64,
    /// Drum damping b_w [Nm·s/rad].
    pub drum_damping: f64,
    /// Gear reduction R1 [-].
    pub r1: f64,
    /// Wire-drive reduction R2 [-].
    pub r2: f64,
    /// Motor torque limit τ_max \[Nm\] (at the rotor).
    pub torque_limit: f64,
    /// Motor-side friction (at the rotor).
    pub friction: Friction,
}

impl MotorDrive {
    /// Validate the parameters.
    pub fn validate(&self, path: &str) -> Result<(), PlantError> {
        positive(&format!("{path}.rotor_inertia"), self.rotor_inertia)?;
        non_negative(&format!("{path}.reducer_inertia"), self.reducer_inertia)?;
        non_negative(&format!("{path}.drum_inertia"), self.drum_inertia)?;
        non_negative(&format!("{path}.rotor_damping"), self.rotor_damping)?;
        non_negative(&format!("{path}.reducer_damping"), self.reducer_damping)?;
        non_negative(&format!("{path}.drum_damping"), self.drum_damping)?;
        positive(&format!("{path}.r1"), self.r1)?;
        positive(&format!("{path}.r2"), self.r2)?;
        positive(&format!("{path}.torque_limit"), self.torque_limit)?;
        self.friction.validate(&format!("{path}.friction"))
    }

    /// Total reduction R1 R2.
    #[inline]
    pub fn ratio(&self) -> f64 {
        self.r1 * self.r2
    }

    /// J_eq = J_r + J_g/R1² + J_w/(R1²R2²) (Eq. (6)–(7)).
    #[inline]
    pub fn j_eq(&self) -> f64 {
        let r1 = self.r1 * self.r1;
        self.rotor_inertia
            + self.reducer_inertia / r1
            + self.drum_inertia / (r1 * self.r2 * self.r2)
    }

    /// b_eq = b_r + b_g/R1² + b_w/(R1²R2²) (Eq. (6)–(7)).
    #[inline]
    pub fn b_eq(&self) -> f64 {
        let r1 = self.r1 * self.r1;
        self.rotor_damping
            + self.reducer_damping / r1
            + self.drum_damping / (r1 * self.r2 * self.r2)
    }

    /// Saturate a motor torque command at ±τ_max.
    #[inline]
    pub fn saturate(&self, tau: f64) -> f64 {
        tau.clamp(-self.torque_limit, self.torque_limit)
    }
}

/// Parameters of one revolute NSA joint (joints 1 and 2 of the robot, and the single-joint rig).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NsaJointParams {
    /// Motor side.
    pub motor: MotorDrive,
    /// Nonlinear spring of the NSA.
    pub spring: NonlinearSpring,
    /// Hysteresis of the elastic element.
    pub hysteresis: BoucWen,
    /// Link-side viscous damping b_l [Nm·s/rad] (Eq. (8)).
    pub link_damping: f64,
    /// Link-side bearing friction.
    pub link_friction: Friction,
    /// Encoders.
    pub encoder: Encoder,
}

/// Parameters of the cable-driven prismatic joint 3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableJointParams {
    /// Motor side.
    pub motor: MotorDrive,
    /// Cable.
    pub cable: Cable,
    /// Link-side viscous damping [N·s/m].
    pub link_damping: f64,
    /// Slider friction (guide).
    pub link_friction: Friction,
    /// Encoders (the link encoder reads an idler pulley of radius `encoder.link_pulley_radius`).
    pub encoder: Encoder,
}

/// The elastic element between drive and link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Coupling {
    /// Revolute NSA: nonlinear spring + damping + hysteresis.
    Spring {
        /// Spring.
        spring: NonlinearSpring,
        /// Hysteresis.
        hysteresis: BoucWen,
    },
    /// Prismatic cable drive.
    Cable(Cable),
}

impl Coupling {
    /// Lever ℓ between drive output angle and link coordinate (1 or r_p).
    #[inline]
    pub fn lever(&self) -> f64 {
        match self {
            Coupling::Spring { .. } => 1.0,
            Coupling::Cable(c) => c.pulley_radius,
        }
    }

    /// τ_k = elastic(φ) + damping φ̇ + hysteresis(z).
    #[inline]
    pub fn torque(&self, phi: f64, phi_dot: f64, z: f64) -> f64 {
        match self {
            Coupling::Spring { spring, hysteresis } => {
                spring.torque_with_damping(phi, phi_dot) + hysteresis.torque(z)
            }
            Coupling::Cable(c) => c.force_with_damping(phi, phi_dot),
        }
    }

    /// Static elastic curve (no damping, no hysteresis).
    #[inline]
    pub fn static_torque(&self, phi: f64) -> f64 {
        match self {
            Coupling::Spring { spring, .. } => spring.torque(phi),
            Coupling::Cable(c) => c.force(phi),
        }
    }

    /// Inverse of the static curve.
    #[inline]
    pub fn deflection_for_torque(&self, tau: f64) -> f64 {
        match self {
            Coupling::Spring { spring, .. } => spring.deflection_for_torque(tau),
            Coupling::Cable(c) => c.stretch_for_force(tau),
        }
    }

    /// Tangent stiffness of the static curve.
    #[inline]
    pub fn stiffness(&self, phi: f64) -> f64 {
        match self {
            Coupling::Spring { spring, .. } => spring.stiffness(phi),
            Coupling::Cable(c) => c.stiffness_at(phi),
        }
    }

    /// Potential energy of the static curve.
    #[inline]
    pub fn energy(&self, phi: f64) -> f64 {
        match self {
            Coupling::Spring { spring, .. } => spring.energy(phi),
            Coupling::Cable(c) => c.energy(phi),
        }
    }

    /// Rate of the hysteresis state ż (0 for the cable).
    #[inline]
    pub fn hysteresis_rate(&self, z: f64, phi_dot: f64) -> f64 {
        match self {
            Coupling::Spring { hysteresis, .. } => hysteresis.rate(z, phi_dot),
            Coupling::Cable(_) => 0.0,
        }
    }
}

/// One joint as the plant uses it (either kind).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joint {
    /// Motor side.
    pub motor: MotorDrive,
    /// Elastic element.
    pub coupling: Coupling,
    /// Link-side viscous damping b_l.
    pub link_damping: f64,
    /// Link-side friction.
    pub link_friction: Friction,
    /// Encoders.
    pub encoder: Encoder,
    /// True for the prismatic joint (link coordinate in metres).
    pub prismatic: bool,
}

impl Joint {
    /// Build from NSA parameters, validating them.
    pub fn from_nsa(p: &NsaJointParams, path: &str) -> Result<Self, PlantError> {
        p.motor.validate(&format!("{path}.motor"))?;
        p.spring.validate(&format!("{path}.spring"))?;
        p.hysteresis.validate(&format!("{path}.hysteresis"))?;
        non_negative(&format!("{path}.link_damping"), p.link_damping)?;
        p.link_friction.validate(&format!("{path}.link_friction"))?;
        p.encoder.validate(&format!("{path}.encoder"), false)?;
        Ok(Joint {
            motor: p.motor,
            coupling: Coupling::Spring {
                spring: p.spring,
                hysteresis: p.hysteresis,
            },
            link_damping: p.link_damping,
            link_friction: p.link_friction,
            encoder: p.encoder,
            prismatic: false,
        })
    }

    /// Build from cable-joint parameters, validating them.
    pub fn from_cable(p: &CableJointParams, path: &str) -> Result<Self, PlantError> {
        p.motor.validate(&format!("{path}.motor"))?;
        p.cable.validate(&format!("{path}.cable"))?;
        non_negative(&format!("{path}.link_damping"), p.link_damping)?;
        p.link_friction.validate(&format!("{path}.link_friction"))?;
        p.encoder.validate(&format!("{path}.encoder"), true)?;
        Ok(Joint {
            motor: p.motor,
            coupling: Coupling::Cable(p.cable),
            link_damping: p.link_damping,
            link_friction: p.link_friction,
            encoder: p.encoder,
            prismatic: true,
        })
    }

    /// Drive-to-link factor ℓ/(R1R2): link-side drive coordinate = factor · θ_r.
    #[inline]
    pub fn drive_factor(&self) -> f64 {
        self.coupling.lever() / self.motor.ratio()
    }

    /// Deflection φ = ℓ θ_r/(R1R2) − θ_l.
    #[inline]
    pub fn deflection(&self, theta_r: f64, theta_l: f64) -> f64 {
        self.drive_factor() * theta_r - theta_l
    }

    /// Motor acceleration from Eq. (7) with friction and the lever:
    /// θ̈_r = (sat(τ_m) − b_eq θ̇_r − τ_fric,m(θ̇_r) − ℓ τ_k/(R1R2)) / J_eq.
    #[inline]
    pub fn motor_acceleration(&self, tau_m: f64, omega_r: f64, tau_k: f64) -> f64 {
        (self.motor.saturate(tau_m)
            - self.motor.b_eq() * omega_r
            - self.motor.friction.force(omega_r)
            - self.drive_factor() * tau_k)
            / self.motor.j_eq()
    }

    /// Where this joint's right-hand side is not smooth, in the order (θ̇_r, θ̇_l, φ̇, z) (see
    /// [`crate::plant::Plant::switching_functions`]): at zero motor or link velocity if that
    /// friction law has a Coulomb or static level, at φ̇ = 0 and z = 0 if the Bouc–Wen law
    /// has β or γ (only the NSA spring has hysteresis).
    pub fn switching_watch(&self) -> [bool; 4] {
        let kinked = |f: &Friction| f.coulomb != 0.0 || f.static_level != 0.0;
        let hysteretic = match &self.coupling {
            Coupling::Spring { hysteresis, .. } => {
                hysteresis.beta != 0.0 || hysteresis.gamma != 0.0
            }
            Coupling::Cable(_) => false,
        };
        [
            kinked(&self.motor.friction),
            kinked(&self.link_friction),
            hysteretic,
            hysteretic,
        ]
    }

    /// Link-side dissipative force b_l θ̇_l + τ_fric,l(θ̇_l).
    #[inline]
    pub fn link_dissipation(&self, v: f64) -> f64 {
        self.link_damping * v + self.link_friction.force(v)
    }
}
