//! The plant-model parameters that both FMUs expose under the same names: the plant FMU
//! simulates with them, the controller FMU's nominal model (the one the law inverts) uses
//! them, so a master can set a model change on both with one name. Defaults are the values of
//! the compiled-in `models/nsa-joint.toml` (configuration 0) and `models/robot-3dof.toml`
//! (configuration 1); a getter reads the active configuration, a per-joint setter for joint 1
//! writes both configurations (the rig's joint is the robot's joint 1).
//!
//! Friction, hysteresis and encoder parameters are plant-only and not exposed (they keep the
//! file values); the controller's model does not contain them.
//!
//! This file is compiled into both FMU crates (`#[path]` include from fmu/controller), so the
//! two declarations cannot differ.

use nsa_fmi2::export::{SetResult, TableBuilder};
use nsa_plant::joint::MotorDrive;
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

macro_rules! motor_field {
    ($get:ident, $set:ident, $f:ident) => {
        fn $get<M: HasPlantParams, const J: usize>(m: &M) -> f64 {
            motor(m, J).$f
        }
        fn $set<M: HasPlantParams, const J: usize>(m: &mut M, v: f64) -> SetResult {
            with_motor(m, J, |d| d.$f = v);
            m.touch()
        }
    };
}
motor_field!(j_r, set_j_r, rotor_inertia);
motor_field!(j_g, set_j_g, reducer_inertia);
motor_field!(j_w, set_j_w, drum_inertia);
motor_field!(b_r, set_b_r, rotor_damping);
motor_field!(b_g, set_b_g, reducer_damping);
motor_field!(b_w, set_b_w, drum_damping);
motor_field!(r1, set_r1, r1);
motor_field!(r2, set_r2, r2);
motor_field!(tau_max, set_tau_max, torque_limit);

fn link_damping<M: HasPlantParams, const J: usize>(m: &M) -> f64 {
    match (m.configuration(), J) {
        (0, _) => m.rig().joint.link_damping,
        (_, 0) => m.robot().joint1.link_damping,
        (_, 1) => m.robot().joint2.link_damping,
        _ => m.robot().joint3.link_damping,
    }
}
fn set_link_damping<M: HasPlantParams, const J: usize>(m: &mut M, v: f64) -> SetResult {
    match J {
        0 => {
            m.rig_mut().joint.link_damping = v;
            m.robot_mut().joint1.link_damping = v;
        }
        1 => m.robot_mut().joint2.link_damping = v,
        _ => m.robot_mut().joint3.link_damping = v,
    }
    m.touch()
}

macro_rules! spring_field {
    ($get:ident, $set:ident, $f:ident) => {
        fn $get<M: HasPlantParams, const J: usize>(m: &M) -> f64 {
            match (m.configuration(), J) {
                (0, _) => m.rig().joint.spring.$f,
                (_, 0) => m.robot().joint1.spring.$f,
                _ => m.robot().joint2.spring.$f,
            }
        }
        fn $set<M: HasPlantParams, const J: usize>(m: &mut M, v: f64) -> SetResult {
            if J == 0 {
                m.rig_mut().joint.spring.$f = v;
                m.robot_mut().joint1.spring.$f = v;
            } else {
                m.robot_mut().joint2.spring.$f = v;
            }
            m.touch()
        }
    };
}
spring_field!(k1, set_k1, k1);
spring_field!(k3, set_k3, k3);
spring_field!(d_s, set_d_s, damping);

type Get<M> = fn(&M) -> f64;
type Set<M> = fn(&mut M, f64) -> SetResult;

macro_rules! robot_field {
    ($($name:literal, $desc:literal, $unit:literal, $($path:ident).+);* $(;)?) => {
        fn robot_fields<M: HasPlantParams>() -> Vec<(&'static str, &'static str, &'static str, Get<M>, Set<M>)> {
            vec![$((
                $name,
                $desc,
                $unit,
                (|m: &M| m.robot().$($path).+) as Get<M>,
                (|m: &mut M, v: f64| {
                    m.robot_mut().$($path).+ = v;
                    m.touch()
                }) as Set<M>,
            )),*]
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

fn three<M: HasPlantParams>(
    a: [(Get<M>, Set<M>); 3],
) -> impl Iterator<Item = (usize, (Get<M>, Set<M>))> {
    a.into_iter().enumerate()
}

/// Declares the shared plant-model parameters in `t`.
pub fn declare<M: HasPlantParams>(t: &mut TableBuilder<M>) {
    t.real("link_inertia", "Rig: link inertia J_l, Eq. (8)")
        .parameter()
        .unit("kg.m2")
        .access(
            |m| m.rig().link_inertia,
            |m, v| {
                m.rig_mut().link_inertia = v;
                m.touch()
            },
        );
    type Motor<M> = (
        &'static str,
        &'static str,
        &'static str,
        [(Get<M>, Set<M>); 3],
    );
    let motors: [Motor<M>; 9] = [
        (
            "J_r",
            "Rotor inertia J_r, Eq. (6)",
            "kg.m2",
            [
                (j_r::<M, 0>, set_j_r::<M, 0>),
                (j_r::<M, 1>, set_j_r::<M, 1>),
                (j_r::<M, 2>, set_j_r::<M, 2>),
            ],
        ),
        (
            "J_g",
            "Reducer inertia J_g at its output, Eq. (6)",
            "kg.m2",
            [
                (j_g::<M, 0>, set_j_g::<M, 0>),
                (j_g::<M, 1>, set_j_g::<M, 1>),
                (j_g::<M, 2>, set_j_g::<M, 2>),
            ],
        ),
        (
            "J_w",
            "Wire-drive drum / pulley inertia J_w, Eq. (6)",
            "kg.m2",
            [
                (j_w::<M, 0>, set_j_w::<M, 0>),
                (j_w::<M, 1>, set_j_w::<M, 1>),
                (j_w::<M, 2>, set_j_w::<M, 2>),
            ],
        ),
        (
            "b_r",
            "Rotor viscous damping b_r",
            "N.m.s/rad",
            [
                (b_r::<M, 0>, set_b_r::<M, 0>),
                (b_r::<M, 1>, set_b_r::<M, 1>),
                (b_r::<M, 2>, set_b_r::<M, 2>),
            ],
        ),
        (
            "b_g",
            "Reducer viscous damping b_g",
            "N.m.s/rad",
            [
                (b_g::<M, 0>, set_b_g::<M, 0>),
                (b_g::<M, 1>, set_b_g::<M, 1>),
                (b_g::<M, 2>, set_b_g::<M, 2>),
            ],
        ),
        (
            "b_w",
            "Drum viscous damping b_w",
            "N.m.s/rad",
            [
                (b_w::<M, 0>, set_b_w::<M, 0>),
                (b_w::<M, 1>, set_b_w::<M, 1>),
                (b_w::<M, 2>, set_b_w::<M, 2>),
            ],
        ),
        (
            "R1",
            "Gear reduction R1, Eq. (2)",
            "1",
            [
                (r1::<M, 0>, set_r1::<M, 0>),
                (r1::<M, 1>, set_r1::<M, 1>),
                (r1::<M, 2>, set_r1::<M, 2>),
            ],
        ),
        (
            "R2",
            "Wire-drive reduction R2, Eq. (4)",
            "1",
            [
                (r2::<M, 0>, set_r2::<M, 0>),
                (r2::<M, 1>, set_r2::<M, 1>),
                (r2::<M, 2>, set_r2::<M, 2>),
            ],
        ),
        (
            "torque_limit",
            "Motor torque saturation tau_max (rotor side)",
            "N.m",
            [
                (tau_max::<M, 0>, set_tau_max::<M, 0>),
                (tau_max::<M, 1>, set_tau_max::<M, 1>),
                (tau_max::<M, 2>, set_tau_max::<M, 2>),
            ],
        ),
    ];
    for (name, desc, unit, acc) in motors {
        for (j, (g, s)) in three(acc) {
            let v = t.real(&format!("{name}[{}]", j + 1), desc).parameter();
            let v = if unit == "1" { v } else { v.unit(unit) };
            v.access(g, s);
        }
    }
    let damping = [
        (
            link_damping::<M, 0> as Get<M>,
            set_link_damping::<M, 0> as Set<M>,
        ),
        (link_damping::<M, 1>, set_link_damping::<M, 1>),
        (link_damping::<M, 2>, set_link_damping::<M, 2>),
    ];
    for (j, (g, s)) in three(damping) {
        t.real(
            &format!("link_damping[{}]", j + 1),
            "Link viscous damping b_l, Eq. (8)",
        )
        .parameter()
        .unit(if j == 2 { "N.s/m" } else { "N.m.s/rad" })
        .access(g, s);
    }
    type Spring<M> = (
        &'static str,
        &'static str,
        &'static str,
        [(Get<M>, Set<M>); 2],
    );
    let springs: [Spring<M>; 3] = [
        (
            "k1",
            "NSA spring linear stiffness, tau_s = k1 phi + k3 phi^3",
            "N.m/rad",
            [(k1::<M, 0>, set_k1::<M, 0>), (k1::<M, 1>, set_k1::<M, 1>)],
        ),
        (
            "k3",
            "NSA spring cubic stiffness",
            "N.m/rad3",
            [(k3::<M, 0>, set_k3::<M, 0>), (k3::<M, 1>, set_k3::<M, 1>)],
        ),
        (
            "spring_damping",
            "NSA elastic element damping d",
            "N.m.s/rad",
            [
                (d_s::<M, 0>, set_d_s::<M, 0>),
                (d_s::<M, 1>, set_d_s::<M, 1>),
            ],
        ),
    ];
    for (name, desc, unit, acc) in springs {
        for (j, (g, s)) in acc.into_iter().enumerate() {
            t.real(&format!("{name}[{}]", j + 1), desc)
                .parameter()
                .unit(unit)
                .access(g, s);
        }
    }
    for (name, desc, unit, g, s) in robot_fields::<M>() {
        t.real(name, desc).parameter().unit(unit).access(g, s);
    }
}
