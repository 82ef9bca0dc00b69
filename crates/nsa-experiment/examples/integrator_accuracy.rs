//! Accuracy of the plant's integrators on the 3-DOF robot circle (TSM, 12 s at 1 ms), and
//! which part of the model limits the step.
//!
//! `cargo run --release -p nsa-experiment --example integrator_accuracy`
//!
//! Reference: RK4 with a 10× finer substep than today's (25 µs). For each candidate
//! integrator: (a) closed loop — the whole experiment run again, max |q − q_ref| of the link
//! positions over all 12 000 samples; (b) open loop — the reference run's motor-torque
//! sequence replayed into a plant with the candidate integrator (no encoder feedback, so no
//! quantisation flips), same max error. The study is repeated with parts of the model switched
//! off (friction of the links or motors, hysteresis, cable slack smoothing) to see which mode
//! limits the step. Prints numbers only.

use std::path::PathBuf;

use nsa_experiment::Experiment;
use nsa_plant::friction::Friction;
use nsa_plant::hysteresis::BoucWen;
use nsa_plant::integrate::Integrator;
use nsa_plant::{PlantInputs, PlantParams};

fn rk4(n: usize) -> Integrator {
    Integrator::Rk4 {
        max_substep: 1e-3 / n as f64,
    }
}

fn fmt(v: [f64; 3]) -> String {
    format!("{:.2e} {:.2e} {:.2e}", v[0], v[1], v[2])
}

fn study(label: &str, exp: &mut Experiment) -> Result<(), Box<dyn std::error::Error>> {
    let law = exp.law("tsm")?;
    exp.actual.set_integrator(rk4(40));
    let reference = exp.run("tsm", law, true)?.traces.ok_or("traces")?;
    println!("{label}");
    for (name, integ) in [
        ("rk4 n=4 (today)", rk4(4)),
        ("rk4 n=2", rk4(2)),
        ("rk4 n=1", rk4(1)),
    ] {
        exp.actual.set_integrator(integ);
        let tr = exp.run("tsm", law, true)?.traces.ok_or("traces")?;
        let mut closed = [0.0f64; 3];
        for (a, b) in tr.q.iter().zip(&reference.q) {
            for j in 0..3 {
                closed[j] = closed[j].max((a[j] - b[j]).abs());
            }
        }
        let mut plant = exp.plant()?;
        let mut open = [0.0f64; 3];
        for (k, tau) in reference.tau_m.iter().enumerate() {
            let q = plant.outputs();
            for (j, o) in open.iter_mut().enumerate() {
                *o = o.max((q.joints[j].link_position - reference.q[k][j]).abs());
            }
            let inputs = PlantInputs {
                motor_torque: *tau,
                external: exp.disturbance(reference.t[k]),
            };
            plant.advance(exp.file.ts, &inputs)?;
        }
        println!("  {name:16} closed {}   open {}", fmt(closed), fmt(open));
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let base = Experiment::load(&root.join("models/robot-circle.toml"))?;
    println!("max |q - q_ref| over 12 000 samples, joints 1, 2 [rad], 3 [m]; reference RK4 n = 40");
    type Change = fn(&mut nsa_plant::RobotParams);
    let variants: [(&str, Change); 5] = [
        ("the model as it is", |_| {}),
        ("no link friction", |p| {
            p.joint1.link_friction = Friction::NONE;
            p.joint2.link_friction = Friction::NONE;
            p.joint3.link_friction = Friction::NONE;
        }),
        ("no motor friction", |p| {
            p.joint1.motor.friction = Friction::NONE;
            p.joint2.motor.friction = Friction::NONE;
            p.joint3.motor.friction = Friction::NONE;
        }),
        ("no hysteresis", |p| {
            p.joint1.hysteresis = BoucWen::NONE;
            p.joint2.hysteresis = BoucWen::NONE;
        }),
        ("no friction, no hysteresis", |p| {
            for f in [
                &mut p.joint1.link_friction,
                &mut p.joint2.link_friction,
                &mut p.joint3.link_friction,
                &mut p.joint1.motor.friction,
                &mut p.joint2.motor.friction,
                &mut p.joint3.motor.friction,
            ] {
                *f = Friction::NONE;
            }
            p.joint1.hysteresis = BoucWen::NONE;
            p.joint2.hysteresis = BoucWen::NONE;
        }),
    ];
    for (label, change) in variants {
        let mut exp = base.clone();
        if let PlantParams::Robot3dof(p) = &mut exp.actual {
            change(p);
        }
        study(label, &mut exp)?;
    }
    Ok(())
}
