//! The plant-model parameters that both FMUs expose under the same names: the plant FMU
//! simulates with them, the controller FMU's nominal model (the one the law inverts) uses
//! them, so a master can set a model change on both with one name. Defaults are the values of
//! the compiled-in `models/nsa-joint.toml` (configuration 0) and `models/robot-3dof.toml`
//! (configuration 1); a getter reads the active configuration, a per-joint setter for joint 1
//! writes both configurations (the rig's joint is the robot's joint 1).
//!
//! Friction, hysteresis and encoder parameters are plant-only ([`declare_plant_only`], declared
//! by the plant FMU alone): the controller's model does not contain them.
//!
//! Both FMU crates call this one declaration (it lives in nsa-vocab, feature `table`), so the
//! two cannot differ. Every per-joint
//! parameter is one array declaration (`J_r[1..3]`) whose accessors take the joint index.

use crate::names;
use nsa_fmi2::export::{SetResult, TableBuilder};
use nsa_plant::encoder::Encoder;
use nsa_plant::friction::Friction;
use nsa_plant::joint::{MotorDrive, NsaJointParams};
use nsa_plant::{RobotParams, SingleJointParams};

/// A model that carries both plant parameter sets.
pub trait HasPlantParams: Sized + 'static {
    fn configuration(&self) -> i32;
    fn rig(&self) -> &SingleJointParams;
    fn rig_mut(&mut self) -> &mut SingleJointParams;
    fn robot(&self) -> &RobotParams;
    fn robot_mut(&mut self) -> &mut RobotParams;
    /// Called after any change: the model rebuilds what depends on the parameters.
    fn touch(&mut self) -> SetResult;
}

fn motor<M: HasPlantParams>(m: &M, j: usize) -> &MotorDrive {
    match (m.configuration(), j) {
        (0, _) => &m.rig().joint.motor,
        (_, 0) => &m.robot().joint1.motor,
        (_, 1) => &m.robot().joint2.motor,
        _ => &m.robot().joint3.motor,
    }
}

fn with_motor<M: HasPlantParams>(m: &mut M, j: usize, f: impl Fn(&mut MotorDrive)) {
    match j {
        0 => {
            f(&mut m.rig_mut().joint.motor);
            f(&mut m.robot_mut().joint1.motor);
        }
        1 => f(&mut m.robot_mut().joint2.motor),
        _ => f(&mut m.robot_mut().joint3.motor),
    }
}

fn nsa<M: HasPlantParams>(m: &M, j: usize) -> &NsaJointParams {
    match (m.configuration(), j) {
        (0, _) => &m.rig().joint,
        (_, 0) => &m.robot().joint1,
        _ => &m.robot().joint2,
    }
}

fn with_nsa<M: HasPlantParams>(m: &mut M, j: usize, f: impl Fn(&mut NsaJointParams)) {
    if j == 0 {
        f(&mut m.rig_mut().joint);
        f(&mut m.robot_mut().joint1);
    } else {
        f(&mut m.robot_mut().joint2);
    }
}

fn link_damping<M: HasPlantParams>(m: &M, j: usize) -> f64 {
    match (m.configuration(), j) {
        (0, _) => m.rig().joint.link_damping,
        (_, 0) => m.robot().joint1.link_damping,
        (_, 1) => m.robot().joint2.link_damping,
        _ => m.robot().joint3.link_damping,
    }
}
fn set_link_damping<M: HasPlantParams>(m: &mut M, j: usize, v: f64) -> SetResult {
    match j {
        0 => {
            m.rig_mut().joint.link_damping = v;
            m.robot_mut().joint1.link_damping = v;
        }
        1 => m.robot_mut().joint2.link_damping = v,
        _ => m.robot_mut().joint3.link_damping = v,
    }
    m.touch()
}

fn link_friction<M: HasPlantParams>(m: &M, j: usize) -> &Friction {
    match (m.configuration(), j) {
        (0, _) => &m.rig().joint.link_friction,
        (_, 0) => &m.robot().joint1.link_friction,
        (_, 1) => &m.robot().joint2.link_friction,
        _ => &m.robot().joint3.link_friction,
    }
}
fn with_link_friction<M: HasPlantParams>(m: &mut M, j: usize, f: impl Fn(&mut Friction)) {
    match j {
        0 => {
            f(&mut m.rig_mut().joint.link_friction);
            f(&mut m.robot_mut().joint1.link_friction);
        }
        1 => f(&mut m.robot_mut().joint2.link_friction),
        _ => f(&mut m.robot_mut().joint3.link_friction),
    }
}

fn encoder<M: HasPlantParams>(m: &M, j: usize) -> &Encoder {
    match (m.configuration(), j) {
        (0, _) => &m.rig().joint.encoder,
        (_, 0) => &m.robot().joint1.encoder,
        (_, 1) => &m.robot().joint2.encoder,
        _ => &m.robot().joint3.encoder,
    }
}
fn with_encoder<M: HasPlantParams>(m: &mut M, j: usize, f: impl Fn(&mut Encoder)) {
    match j {
        0 => {
            f(&mut m.rig_mut().joint.encoder);
            f(&mut m.robot_mut().joint1.encoder);
        }
        1 => f(&mut m.robot_mut().joint2.encoder),
        _ => f(&mut m.robot_mut().joint3.encoder),
    }
}

/// Units of a per-joint quantity: revolute joints 1 and 2, prismatic joint 3.
const fn rpp(revolute: &'static str, prismatic: &'static str) -> [&'static str; 3] {
    [revolute, revolute, prismatic]
}

/// One per-joint Real parameter array: `$n` elements named `$name[j]`, read through `$get(m, j)`
/// (a place expression of the joint), written through `$with(m, j, |x| x.$f = v)` for both
/// configurations, then the model rebuilds.
macro_rules! per_joint {
    ($t:ident, $name:expr, $n:literal, $desc:literal, [$($unit:tt)*], $get:ident, $with:ident, $($f:ident).+ $(, $bound:ident($b:expr))*) => {
        $t.real_array($name, $n, $desc)
            .parameter()
            .units(&[$($unit)*])
            $(.$bound($b))*
            .access(
                |m, j| $get(m, j).$($f).+,
                |m, j, v| {
                    $with(m, j, |x| x.$($f).+ = v);
                    m.touch()
                },
            )
    };
}

macro_rules! robot_field {
    ($($name:literal, $desc:literal, $unit:literal, $($path:ident).+);* $(;)?) => {
        fn robot_fields<M: HasPlantParams>(t: &mut TableBuilder<M>) {
            $(
                t.real($name, $desc).parameter().unit($unit).access(
                    |m: &M| m.robot().$($path).+,
                    |m: &mut M, v: f64| {
                        m.robot_mut().$($path).+ = v;
                        m.touch()
                    },
                );
            )*
        }
    };
}
robot_field!(
    "turret_inertia", "Robot: turret inertia I1 about the yaw axis", "kg.m2", masses.turret_inertia;
    "arm_mass", "Robot: arm mass m2", "kg", masses.arm_mass;
    "arm_com", "Robot: arm centre of mass c2 from the pitch axis", "m", masses.arm_com;
    "arm_inertia_axial", "Robot: arm inertia about its axis", "kg.m2", masses.arm_inertia_axial;
    "arm_inertia_perp", "Robot: arm inertia perpendicular to its axis", "kg.m2", masses.arm_inertia_perp;
    "slider_mass", "Robot: slider mass m3", "kg", masses.slider_mass;
    "slider_com", "Robot: slider centre of mass c3 at d3 = 0", "m", masses.slider_com;
    "slider_inertia_axial", "Robot: slider inertia about its axis", "kg.m2", masses.slider_inertia_axial;
    "slider_inertia_perp", "Robot: slider inertia perpendicular to its axis", "kg.m2", masses.slider_inertia_perp;
    "gravity", "Robot: gravitational acceleration", "m/s2", masses.gravity;
    "base_height", "Robot: pitch axis height h0", "m", kinematics.base_height;
    "arm_offset", "Robot: pitch axis to end effector at d3 = 0, l0", "m", kinematics.arm_offset;
    "d3_min", "Robot: lower end of the prismatic stroke", "m", kinematics.d3_min;
    "d3_max", "Robot: upper end of the prismatic stroke", "m", kinematics.d3_max;
    "cable_pulley_radius", "Robot joint 3: pulley radius r_p", "m", joint3.cable.pulley_radius;
    "cable_stiffness", "Robot joint 3: stiffness per cable strand", "N/m", joint3.cable.stiffness;
    "cable_pretension", "Robot joint 3: cable pretension T0", "N", joint3.cable.pretension;
    "cable_damping", "Robot joint 3: cable damping", "N.s/m", joint3.cable.damping;
);

/// Declares the shared plant-model parameters in `t` (both FMUs).
pub fn declare<M: HasPlantParams>(t: &mut TableBuilder<M>) {
    t.real("link_inertia", "Rig: link inertia J_l, Eq. (8)")
        .parameter()
        .unit("kg.m2")
        .min_excluded(0.0)
        .access(
            |m| m.rig().link_inertia,
            |m, v| {
                m.rig_mut().link_inertia = v;
                m.touch()
            },
        );
    per_joint!(
        t,
        "J_r",
        3,
        "Rotor inertia J_r, Eq. (6)",
        ["kg.m2"; 3],
        motor,
        with_motor,
        rotor_inertia
    );
    per_joint!(
        t,
        "J_g",
        3,
        "Reducer inertia J_g at its output, Eq. (6)",
        ["kg.m2"; 3],
        motor,
        with_motor,
        reducer_inertia
    );
    per_joint!(
        t,
        "J_w",
        3,
        "Wire-drive drum / pulley inertia J_w, Eq. (6)",
        ["kg.m2"; 3],
        motor,
        with_motor,
        drum_inertia
    );
    per_joint!(
        t,
        "b_r",
        3,
        "Rotor viscous damping b_r",
        ["N.m.s/rad"; 3],
        motor,
        with_motor,
        rotor_damping
    );
    per_joint!(
        t,
        "b_g",
        3,
        "Reducer viscous damping b_g",
        ["N.m.s/rad"; 3],
        motor,
        with_motor,
        reducer_damping
    );
    per_joint!(
        t,
        "b_w",
        3,
        "Drum viscous damping b_w",
        ["N.m.s/rad"; 3],
        motor,
        with_motor,
        drum_damping
    );
    per_joint!(
        t,
        "R1",
        3,
        "Gear reduction R1, Eq. (2)",
        ["1"; 3],
        motor,
        with_motor,
        r1,
        min_excluded(0.0)
    );
    per_joint!(
        t,
        "R2",
        3,
        "Wire-drive reduction R2, Eq. (4)",
        ["1"; 3],
        motor,
        with_motor,
        r2,
        min_excluded(0.0)
    );
    per_joint!(
        t,
        "torque_limit",
        3,
        "Motor torque saturation tau_max (rotor side)",
        ["N.m"; 3],
        motor,
        with_motor,
        torque_limit,
        min_excluded(0.0)
    );
    t.real_array("link_damping", 3, "Link viscous damping b_l, Eq. (8)")
        .parameter()
        .units(&rpp("N.m.s/rad", "N.s/m"))
        .access(link_damping, set_link_damping);
    per_joint!(
        t,
        "k1",
        2,
        "NSA spring linear stiffness, tau_s = k1 phi + k3 phi^3",
        ["N.m/rad"; 2],
        nsa,
        with_nsa,
        spring.k1
    );
    per_joint!(
        t,
        "k3",
        2,
        "NSA spring cubic stiffness",
        ["N.m/rad3"; 2],
        nsa,
        with_nsa,
        spring.k3
    );
    per_joint!(
        t,
        "spring_damping",
        2,
        "NSA elastic element damping d",
        ["N.m.s/rad"; 2],
        nsa,
        with_nsa,
        spring.damping
    );
    robot_fields::<M>(t);
}

/// Declares the plant-only non-idealities in `t` (the plant FMU): motor and link friction
/// (Coulomb, Stribeck, viscous), the Bouc–Wen hysteresis of the NSA springs, the encoder
/// resolutions, noise σ and seeds. Each is an array over the joints (hysteresis: joints 1–2,
/// the NSA joints); 0 switches the friction, hysteresis and noise off.
pub fn declare_plant_only<M: HasPlantParams>(t: &mut TableBuilder<M>) {
    declare_friction(t);
    declare_hysteresis(t);
    declare_encoders(t);
}

/// The motor and link friction of every joint (Coulomb, static, Stribeck velocity, viscous).
fn declare_friction<M: HasPlantParams>(t: &mut TableBuilder<M>) {
    per_joint!(
        t,
        names::MOTOR_COULOMB,
        3,
        "Motor + gearhead Coulomb friction at the rotor",
        ["N.m"; 3],
        motor,
        with_motor,
        friction.coulomb,
        min(0.0)
    );
    per_joint!(
        t,
        names::MOTOR_STATIC,
        3,
        "Motor friction Stribeck (static) level at the rotor",
        ["N.m"; 3],
        motor,
        with_motor,
        friction.static_level,
        min(0.0)
    );
    per_joint!(
        t,
        names::MOTOR_STRIBECK_VELOCITY,
        3,
        "Motor friction Stribeck velocity",
        ["rad/s"; 3],
        motor,
        with_motor,
        friction.stribeck_velocity,
        min_excluded(0.0)
    );
    per_joint!(
        t,
        names::MOTOR_VISCOUS,
        3,
        "Motor friction viscous coefficient",
        ["N.m.s/rad"; 3],
        motor,
        with_motor,
        friction.viscous,
        min(0.0)
    );
    per_joint!(
        t,
        names::LINK_COULOMB,
        3,
        "Link bearing Coulomb friction (force for joint 3)",
        ["N.m", "N.m", "N"],
        link_friction,
        with_link_friction,
        coulomb,
        min(0.0)
    );
    per_joint!(
        t,
        names::LINK_STATIC,
        3,
        "Link bearing Stribeck (static) friction level",
        ["N.m", "N.m", "N"],
        link_friction,
        with_link_friction,
        static_level,
        min(0.0)
    );
    per_joint!(
        t,
        names::LINK_STRIBECK_VELOCITY,
        3,
        "Link bearing Stribeck velocity",
        ["rad/s", "rad/s", "m/s"],
        link_friction,
        with_link_friction,
        stribeck_velocity,
        min_excluded(0.0)
    );
    per_joint!(
        t,
        names::LINK_VISCOUS,
        3,
        "Link bearing viscous friction (on top of link_damping)",
        ["N.m.s/rad", "N.m.s/rad", "N.s/m"],
        link_friction,
        with_link_friction,
        viscous,
        min(0.0)
    );
}

/// The Bouc–Wen hysteresis of the NSA springs (joints 1–2).
fn declare_hysteresis<M: HasPlantParams>(t: &mut TableBuilder<M>) {
    per_joint!(
        t,
        names::HYSTERESIS_K_H,
        2,
        "Bouc-Wen hysteresis stiffness k_h of the NSA spring (0: no hysteresis)",
        ["N.m/rad"; 2],
        nsa,
        with_nsa,
        hysteresis.k_h,
        min(0.0)
    );
    per_joint!(
        t,
        names::HYSTERESIS_A,
        2,
        "Bouc-Wen A",
        ["1"; 2],
        nsa,
        with_nsa,
        hysteresis.a
    );
    per_joint!(
        t,
        names::HYSTERESIS_BETA,
        2,
        "Bouc-Wen beta",
        ["1/rad"; 2],
        nsa,
        with_nsa,
        hysteresis.beta
    );
    per_joint!(
        t,
        names::HYSTERESIS_GAMMA,
        2,
        "Bouc-Wen gamma",
        ["1/rad"; 2],
        nsa,
        with_nsa,
        hysteresis.gamma
    );
}

/// The encoders: resolutions, the reading noise σ and its seeds.
fn declare_encoders<M: HasPlantParams>(t: &mut TableBuilder<M>) {
    per_joint!(
        t,
        names::MOTOR_COUNTS_PER_REV,
        3,
        "Motor encoder counts per motor revolution (after quadrature)",
        ["1"; 3],
        encoder,
        with_encoder,
        motor_counts_per_rev,
        min_excluded(0.0)
    );
    per_joint!(
        t,
        names::LINK_COUNTS_PER_REV,
        3,
        "Link encoder counts per revolution (joint 3: of its idler pulley)",
        ["1"; 3],
        encoder,
        with_encoder,
        link_counts_per_rev,
        min_excluded(0.0)
    );
    per_joint!(
        t,
        names::NOISE_COUNTS,
        3,
        "Encoder reading noise sigma in counts (0: no noise)",
        ["1"; 3],
        encoder,
        with_encoder,
        noise_counts,
        min(0.0)
    );
    t.integer_array(
        names::NOISE_SEED,
        3,
        "Seed of the encoder noise of the joint",
    )
    .parameter()
    .min(0)
    .access(
        // The seeds of the model files fit an FMI Integer; a larger one reads -1, which
        // the table refuses as a start value below min (so it cannot pass unnoticed).
        |m, j| i32::try_from(encoder(m, j).seed).unwrap_or(-1),
        |m, j, v| {
            let seed = u64::try_from(v)
                .map_err(|_| format!("{}[{}] = {v} must be >= 0", names::NOISE_SEED, j + 1))?;
            with_encoder(m, j, |e| e.seed = seed);
            m.touch()
        },
    );
}
