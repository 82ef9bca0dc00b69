//! Experiment (not used by the plant): RK4 with fewer substeps in the macro steps where every
//! velocity is far from a reversal (motor and link velocities beyond K times their friction
//! smoothing ε, spring deflection rates beyond K mrad/s), 4 where one is near, on the robot
//! circle's open-loop replay against the RK4 n = 40 reference (as `integrator_accuracy`).
//! The first row is today's RK4 n = 4 (it reproduces `Plant::advance` exactly).
//!
//! `cargo run --release -p nsa-experiment --example switched_substeps`

use std::path::PathBuf;

use nsa_experiment::Experiment;
use nsa_plant::integrate::{rk4, Integrator};
use nsa_plant::PlantInputs;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut exp = Experiment::load(&root.join("models/robot-circle.toml"))?;
    let law = exp.law("tsm")?;
    exp.actual.set_integrator(Integrator::Rk4 {
        max_substep: 2.5e-5,
    });
    let r = exp.run("tsm", law, true)?.traces.ok_or("traces")?;
    let base = exp.plant()?;
    // The friction smoothing velocities of models/robot-3dof.toml (motors, links).
    let eps_m = 0.5;
    let eps_l = [0.005, 0.005, 0.002];
    for (k_far, n_far, n_near) in [
        (0.0, 4, 4),
        (1e9, 2, 2),
        (2.0, 2, 4),
        (5.0, 2, 4),
        (20.0, 2, 4),
    ] {
        let mut plant = base.clone();
        let mut worst = [0.0f64; 3];
        let mut evals = 0usize;
        for (k, tau) in r.tau_m.iter().enumerate() {
            let o = plant.outputs();
            for (j, w) in worst.iter_mut().enumerate() {
                *w = w.max((o.joints[j].link_position - r.q[k][j]).abs());
            }
            let u = PlantInputs {
                motor_torque: *tau,
                external: [0.0; 3],
            };
            let s = plant.state().to_vec();
            let mut x = [0.0; 15];
            x.copy_from_slice(&s[1..]);
            let mut near = false;
            for i in 0..3 {
                let j = plant.joint(i);
                let f = j.drive_factor();
                let phi_dot = f * x[5 * i + 1] - x[5 * i + 3];
                near |= x[5 * i + 1].abs() < k_far * eps_m
                    || x[5 * i + 3].abs() < k_far * eps_l[i]
                    || (i < 2 && phi_dot.abs() < k_far * 1e-3);
            }
            let n = if near { n_near } else { n_far };
            evals += 4 * n;
            rk4(
                |_t, x, dx| plant.derivative(x, &u, dx),
                s[0],
                &mut x,
                1e-3,
                n,
            );
            let mut s2 = vec![s[0] + 1e-3];
            s2.extend_from_slice(&x);
            plant.set_state(&s2)?;
        }
        println!(
            "far beyond {k_far:5} eps: n = {n_far}, near: n = {n_near}: {:.2} rhs/step, max |dq| {:.2e} {:.2e} {:.2e}",
            evals as f64 / r.tau_m.len() as f64,
            worst[0], worst[1], worst[2]
        );
    }
    Ok(())
}
