//! Benchmark: what one macro step of the 3-DOF robot plant costs, part by part.
//!
//! `cargo run --release -p nsa-plant --example plant_cost [-- ITERATIONS]`
//!
//! Times (median of 7 repetitions of ITERATIONS calls, default 200 000, with
//! `std::time::Instant`) the right-hand side ẋ = f(x, u) and its parts — M(q) with its
//! Cholesky solve, C(q, q̇) q̇, g(q), the six smoothed friction laws, the two springs' and the
//! cable's elastic torques, the Bouc–Wen rates — the spring's inverse τ_k⁻¹ (used by the
//! controller's inner loop, Eq. (17)–(18)), and `Plant::advance` over 1 ms with the RK4
//! substep counts n = 1, 2, 4. No timing is asserted anywhere: this prints numbers only.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use nalgebra::Vector3;
use nsa_plant::integrate::Integrator;
use nsa_plant::joint::Coupling;
use nsa_plant::{Plant, PlantInputs, PlantParams};

fn median_ns(iters: usize, mut f: impl FnMut(usize)) -> f64 {
    let mut v: Vec<f64> = (0..7)
        .map(|_| {
            let t = Instant::now();
            for i in 0..iters {
                f(i);
            }
            t.elapsed().as_secs_f64() * 1e9 / iters as f64
        })
        .collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v[3]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let iters: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(200_000);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let params = PlantParams::load(&root.join("models/robot-3dof.toml"))?;
    let mut plant = Plant::new(&params)?;
    plant.set_rest_configuration(0.0, &[0.0, 0.127, 0.174])?;
    let masses = *plant.masses().ok_or("robot plant")?;
    let inputs = PlantInputs {
        motor_torque: [0.01, 0.02, -0.01],
        external: [0.0; 3],
    };
    // A state away from rest: moving links, deflected springs.
    let mut x = [0.0; 15];
    x.copy_from_slice(&plant.state()[1..]);
    for (i, v) in [0.3, -0.2, 0.05].into_iter().enumerate() {
        x[5 * i + 1] = 200.0 * v;
        x[5 * i + 3] = v;
    }
    let q = [x[2], x[7], x[12]];
    let qd = [x[3], x[8], x[13]];
    let mut dx = [0.0; 15];

    println!("3-DOF robot plant, {iters} calls per repetition, median of 7 [ns per call]");
    let t_rhs = median_ns(iters, |_| {
        plant.derivative(black_box(&x), black_box(&inputs), &mut dx);
        black_box(&dx);
    });
    println!("  rhs f(x, u) (whole)                {t_rhs:8.1}");
    let t = median_ns(iters, |_| {
        let m = masses.mass_matrix(black_box(&q));
        black_box(m.cholesky().map(|c| c.solve(&Vector3::new(1.0, 2.0, 3.0))));
    });
    println!("    M(q) + Cholesky solve            {t:8.1}");
    let t = median_ns(iters, |_| {
        black_box(masses.coriolis(black_box(&q), black_box(&qd)) * Vector3::from(qd));
    });
    println!("    C(q, qd) qd                      {t:8.1}");
    let t = median_ns(iters, |_| {
        black_box(masses.gravity_vector(black_box(&q)));
    });
    println!("    g(q)                             {t:8.1}");
    let t = median_ns(iters, |_| {
        let mut s = 0.0;
        for i in 0..3 {
            let j = plant.joint(i);
            s += j.motor.friction.force(black_box(x[5 * i + 1]));
            s += j.link_friction.force(black_box(x[5 * i + 3]));
        }
        black_box(s);
    });
    println!("    6 friction laws (exp + tanh)     {t:8.1}");
    let t = median_ns(iters, |_| {
        let mut s = 0.0;
        for i in 0..3 {
            let j = plant.joint(i);
            let f = j.drive_factor();
            let phi = f * x[5 * i] - x[5 * i + 2];
            let phi_dot = f * x[5 * i + 1] - x[5 * i + 3];
            s += j
                .coupling
                .torque(black_box(phi), black_box(phi_dot), x[5 * i + 4]);
            s += j.coupling.hysteresis_rate(x[5 * i + 4], phi_dot);
        }
        black_box(s);
    });
    println!("    2 springs + cable + Bouc-Wen     {t:8.1}");
    let spring = match plant.joint(0).coupling {
        Coupling::Spring { spring, .. } => spring,
        Coupling::Cable(_) => return Err("joint 1 is not a spring".into()),
    };
    let t = median_ns(iters, |i| {
        black_box(spring.deflection_for_torque(black_box(0.5 + 1e-6 * i as f64)));
    });
    println!("  spring inverse (controller)        {t:8.1}");
    for n in [1usize, 2, 4] {
        let mut p = plant.clone();
        p.set_integrator(Integrator::Rk4 {
            max_substep: 1e-3 / n as f64,
        })?;
        let start = p.state().to_vec();
        let t = median_ns(iters / 4, |k| {
            if k % 1000 == 0 {
                p.set_state(&start).expect("state");
            }
            p.advance(1e-3, black_box(&inputs)).expect("advance");
        });
        println!(
            "  advance 1 ms, RK4 n = {n}            {t:8.1}   ({:.2} rhs per call, {:.0} k steps/s)",
            t / t_rhs,
            1e6 / t
        );
    }
    Ok(())
}
