//! The vocabulary of the two FMUs of this workspace, `NsaController` (fmu/controller) and
//! `NsaRobot` (fmu/plant), in one place that exports no FMI symbol: the compiled-in model
//! files and their parsed defaults ([`default_params`]), the FMU variable names ([`names`]),
//! the integer codes of the enumeration parameters ([`Configuration`], [`Law`], [`Reaching`],
//! [`Reference`], [`PlantIntegrator`], each with `TryFrom<i32>` naming the FMU variable and the bad value), and
//! (feature `table`) the plant-parameter declaration both FMUs share (`plant_params`).
//!
//! The FMUs declare their variables with these names and decode their Integer parameters with
//! these enums; the system-file generator of nsa-experiment writes start values and
//! connections with the same names and codes, so a rename or a renumbering is one edit here
//! and the compiler finds every user.

use nsa_plant::integrate::Integrator;
use nsa_plant::{PlantParams, RobotParams, SingleJointParams};

pub mod names;
#[cfg(feature = "table")]
pub mod plant_params;

/// `models/nsa-joint.toml` (the single-joint rig of the paper's first experiment), compiled in.
pub const SINGLE_JOINT_TOML: &str = include_str!("../../../models/nsa-joint.toml");
/// `models/robot-3dof.toml` (the 3-DOF robot), compiled in.
pub const ROBOT_TOML: &str = include_str!("../../../models/robot-3dof.toml");
/// `models/single-joint-sine.toml` (experiment 1, paper §5.2: 0.5 sin 2t, 12 s at 1 kHz),
/// compiled in: the FMUs' defaults run it (controller `tsm`).
pub const SINGLE_JOINT_SINE_TOML: &str = include_str!("../../../models/single-joint-sine.toml");
/// The controller of [`SINGLE_JOINT_SINE_TOML`] whose gains are the controller FMU's defaults.
pub const DEFAULT_CONTROLLER: &str = "tsm";

/// The default plant parameter sets of both configurations (the compiled-in model files), as
/// both FMUs use them: the plant simulates them, the controller's nominal model inverts them.
/// Parsed once per process (every `Default` of both FMUs asks for them, about 0.8 million
/// instructions a parse), then copied.
pub fn default_params() -> (SingleJointParams, RobotParams) {
    static PARSED: std::sync::OnceLock<(SingleJointParams, RobotParams)> =
        std::sync::OnceLock::new();
    *PARSED.get_or_init(parse_default_params)
}

fn parse_default_params() -> (SingleJointParams, RobotParams) {
    let rig = match PlantParams::from_toml_str(SINGLE_JOINT_TOML, "models/nsa-joint.toml") {
        Ok(PlantParams::SingleJoint(p)) => p,
        // A build-time constant: the unit test `compiled_in_model_files_parse` guards it.
        other => panic!("models/nsa-joint.toml is not a single-joint file: {other:?}"),
    };
    let robot = match PlantParams::from_toml_str(ROBOT_TOML, "models/robot-3dof.toml") {
        Ok(PlantParams::Robot3dof(p)) => p,
        other => panic!("models/robot-3dof.toml is not a robot file: {other:?}"),
    };
    (rig, robot)
}

/// An Integer FMU parameter set to a code that is not one of its enumeration's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{variable} = {value} is not one of {allowed}")]
pub struct BadCode {
    /// The FMU variable, as in modelDescription.xml (`law`).
    pub variable: &'static str,
    /// The value given.
    pub value: i32,
    /// The codes it takes, with their meaning.
    pub allowed: &'static str,
}

macro_rules! codes {
    (
        $(#[$doc:meta])*
        $name:ident, $var:expr, $allowed:literal { $($(#[$vdoc:meta])* $v:ident = $code:literal),+ $(,)? }
    ) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vdoc])* $v = $code),+
        }
        impl $name {
            /// The FMU variable that holds this enumeration.
            pub const VARIABLE: &'static str = $var;
            /// Every code with its meaning (for the variable's description and errors).
            pub const ALLOWED: &'static str = $allowed;
            /// Every value, in code order.
            pub const ALL: &'static [$name] = &[$($name::$v),+];
            /// The smallest code (the variable's declared `min`).
            pub const MIN: i32 = { let c = [$($code),+]; c[0] };
            /// The largest code (the variable's declared `max`).
            pub const MAX: i32 = { let c = [$($code),+]; c[c.len() - 1] };
            /// The integer code the FMU variable holds.
            pub const fn code(self) -> i32 {
                self as i32
            }
        }
        impl TryFrom<i32> for $name {
            type Error = BadCode;
            fn try_from(value: i32) -> Result<Self, BadCode> {
                match value {
                    $($code => Ok($name::$v),)+
                    _ => Err(BadCode { variable: $var, value, allowed: $allowed }),
                }
            }
        }
        impl From<$name> for i32 {
            fn from(v: $name) -> i32 {
                v.code()
            }
        }
    };
}

codes! {
    /// `configuration` of both FMUs: which plant (and nominal model) they are.
    Configuration, names::CONFIGURATION,
    "0 = single-joint rig (models/nsa-joint.toml), 1 = 3-DOF robot (models/robot-3dof.toml)" {
        /// The single-joint rig of the paper's first experiment (1 joint).
        SingleJoint = 0,
        /// The 3-DOF robot (3 joints, joint 3 prismatic).
        Robot = 1,
    }
}

codes! {
    /// `law` of the controller FMU: the outer control law.
    Law, names::LAW,
    "0 = TSM (re-derived Eq. (13)-(16)), 1 = PD-CASCADE (PD through the inner spring-torque loop, alias pd), 2 = PAPER-LITERAL TSM (Eq. (15) as printed; expected to fail), 3 = PD-PAPER (the paper's PD on the link error straight to the motor torque; gains kp, kd), 4 = TSM-AWARE (the TSM whose desired deflection inverts the NSA curve at the operating point and linearly for the feedback; TSM gains)" {
        /// TSM, Eq. (13)-(16), through the inner spring-torque loop.
        Tsm = 0,
        /// `pd-cascade`: PD (plus gravity compensation) through the same inner loop.
        PdCascade = 1,
        /// Eq. (15) exactly as printed, straight to the motor torque (expected to fail).
        TsmPaperLiteral = 2,
        /// `pd-paper`: the paper's §5 PD on the link error straight to the motor torque.
        PdPaper = 3,
        /// `tsm-aware`: the TSM whose desired deflection inverts the NSA curve exactly at the
        /// operating point and through its local stiffness for the feedback.
        TsmAware = 4,
    }
}

codes! {
    /// `reaching` of the controller FMU: the TSM reaching law.
    Reaching, names::REACHING,
    "0 = saturated psi = sat(s/delta) (Eq. (16)), 1 = power sig(s)^rho (Eq. (14))" {
        /// ψ = sat(s/δ), Eq. (16).
        Saturated = 0,
        /// ψ = sig(s)^ρ, Eq. (14).
        Power = 1,
    }
}

codes! {
    /// `reference` of the controller FMU: the built-in reference.
    Reference, names::REFERENCE,
    "0 = joint sines, 1 = Cartesian circle through IK" {
        /// Joint sines A sin(ω t + φ) + o.
        JointSine = 0,
        /// A Cartesian circle through the closed-form inverse kinematics (robot only).
        Circle = 1,
    }
}

codes! {
    /// `integrator` of the plant FMU: how the plant integrates each step.
    PlantIntegrator, names::INTEGRATOR,
    "0 = rk4 (RK4, n = ceil(h / max_substep) equal substeps; the default), 1 = rk4-events (RK4 restarted at the friction and hysteresis switching instants, one step per 1 ms between events; max_substep unused)" {
        /// `Integrator::Rk4` with the `max_substep` parameter.
        Rk4 = 0,
        /// `Integrator::RK4_EVENTS` (the event-locating RK4 with its shipped settings).
        Rk4Events = 1,
    }
}

impl PlantIntegrator {
    /// The plant integrator this code selects: RK4 with `max_substep`, or
    /// [`Integrator::RK4_EVENTS`].
    pub fn integrator(self, max_substep: f64) -> Integrator {
        match self {
            PlantIntegrator::Rk4 => Integrator::Rk4 { max_substep },
            PlantIntegrator::Rk4Events => Integrator::RK4_EVENTS,
        }
    }
    /// The code of an integrator, if the FMU can express it: RK4 with any `max_substep`
    /// (which goes to the FMU's `max_substep`), and the event-locating RK4 with exactly the
    /// settings of [`Integrator::RK4_EVENTS`]; `None` for any other (Dopri5, other event
    /// settings).
    pub fn of(i: &Integrator) -> Option<Self> {
        match i {
            Integrator::Rk4 { .. } => Some(PlantIntegrator::Rk4),
            _ if *i == Integrator::RK4_EVENTS => Some(PlantIntegrator::Rk4Events),
            _ => None,
        }
    }
}

impl Configuration {
    /// Number of joints of the configuration.
    pub const fn n_joints(self) -> usize {
        match self {
            Configuration::SingleJoint => 1,
            Configuration::Robot => 3,
        }
    }
    /// The configuration of a plant parameter set.
    pub fn of(p: &PlantParams) -> Self {
        match p {
            PlantParams::SingleJoint(_) => Configuration::SingleJoint,
            PlantParams::Robot3dof(_) => Configuration::Robot,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compiled_in_model_files_parse() {
        let (rig, robot) = default_params();
        assert!(rig.link_inertia > 0.0);
        assert!(robot.masses.gravity > 0.0);
    }

    #[test]
    fn codes_round_trip_and_bad_codes_name_the_variable() {
        for l in Law::ALL {
            assert_eq!(Law::try_from(l.code()), Ok(*l));
        }
        assert_eq!((Law::MIN, Law::MAX), (0, 4));
        assert_eq!((Configuration::MIN, Configuration::MAX), (0, 1));
        let e = Law::try_from(7).unwrap_err();
        assert_eq!(e.variable, "law");
        assert!(
            e.to_string().starts_with("law = 7 is not one of 0 = TSM"),
            "{e}"
        );
        let e = Reference::try_from(-1).unwrap_err();
        assert!(e.to_string().starts_with("reference = -1 "), "{e}");
        assert_eq!(Reaching::try_from(2).unwrap_err().variable, names::REACHING);
        let e = PlantIntegrator::try_from(2).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("integrator = 2 is not one of 0 = rk4"),
            "{e}"
        );
    }

    /// The codes select the integrators they name, and only the expressible ones have a code.
    #[test]
    fn integrator_codes_select_the_plant_integrators() {
        let rk4 = Integrator::Rk4 { max_substep: 1e-4 };
        assert_eq!(PlantIntegrator::Rk4.integrator(1e-4), rk4);
        assert_eq!(
            PlantIntegrator::Rk4Events.integrator(1e-4),
            Integrator::RK4_EVENTS
        );
        assert_eq!(PlantIntegrator::of(&rk4), Some(PlantIntegrator::Rk4));
        assert_eq!(
            PlantIntegrator::of(&Integrator::RK4_EVENTS),
            Some(PlantIntegrator::Rk4Events)
        );
        let Integrator::Rk4Events { band, .. } = Integrator::RK4_EVENTS else {
            unreachable!()
        };
        let mut other = Integrator::RK4_EVENTS;
        if let Integrator::Rk4Events { band: b, .. } = &mut other {
            *b = band * 2.0;
        }
        assert_eq!(PlantIntegrator::of(&other), None);
        let dopri = Integrator::Dopri5 {
            rtol: 1e-8,
            atol: 1e-10,
            max_step: 1e-3,
        };
        assert_eq!(PlantIntegrator::of(&dopri), None);
    }
}
