//! Benchmark: the coupled controller + plant FMUs of the paper's experiments through nsa-master
//! against the monolithic run of the same experiment (nsa-experiment), measured in the same
//! process, one after the other.
//!
//! `cargo bench -p nsa-master --bench coupled [-- [--rk4-events] FMU_DIR]` (FMU_DIR defaults
//! to target/fmu, written by `cargo run --release -- fmu`). With `--rk4-events` both sides
//! integrate the plant with the event-locating RK4 (`plant.integrator = 1` in the system, the
//! plant file's integrator `Integrator::RK4_EVENTS` in the monolithic loop). For each models/*.system.toml: wall time of the
//! co-simulation and of the monolithic loop (neither records anything; fastest of 11 runs each,
//! interleaved), steps per second, real-time factor, ratio co-sim / monolithic, and the largest
//! deviation of the co-simulated link positions (recorded run) from the monolithic ones.

use nsa_experiment::Experiment;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn fastest(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[0]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let fmu_dir = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target/fmu"));
    for f in ["NsaController.fmu", "NsaRobot.fmu"] {
        if !fmu_dir.join(f).exists() {
            return Err(format!(
                "{} missing: run `cargo run --release -- fmu --out {}` first",
                fmu_dir.join(f).display(),
                fmu_dir.display()
            )
            .into());
        }
    }
    let events = std::env::args().any(|a| a == "--rk4-events");
    println!(
        "plant integrator: {}",
        if events {
            "rk4-events (plant.integrator = 1)"
        } else {
            "rk4, 4 substeps (the default)"
        }
    );
    println!("system                    steps  co-sim [s]  mono [s]  ratio  steps/s   x real time  max|dq| [rad]");
    for (system, experiment, label) in [
        ("single-joint-tsm", "single-joint-sine", "tsm"),
        ("single-joint-pd-cascade", "single-joint-sine", "pd-cascade"),
        ("single-joint-pd-paper", "single-joint-sine", "pd-paper"),
        ("robot-circle-tsm", "robot-circle", "tsm"),
        ("robot-circle-pd-cascade", "robot-circle", "pd-cascade"),
        ("robot-circle-pd-paper", "robot-circle", "pd-paper"),
    ] {
        let mut spec =
            nsa_master::SystemSpec::load(&root.join(format!("models/{system}.system.toml")))?;
        for inst in spec.instances.values_mut() {
            let name = inst.fmu.file_name().ok_or("fmu path")?.to_owned();
            inst.fmu = fmu_dir.join(name);
        }
        if events {
            spec.instances
                .get_mut("plant")
                .ok_or("no instance 'plant'")?
                .start
                .insert("integrator".into(), nsa_master::system::StartValue::Int(1));
        }
        let sys = nsa_master::check::check(&spec)?;
        // Timing without recording (the monolithic loop records nothing either).
        let mut bare = spec.clone();
        bare.simulation.record = Some(Vec::new());
        let bare = nsa_master::check::check(&bare)?;
        let mut exp = Experiment::load(&root.join(format!("models/{experiment}.toml")))?;
        if events {
            exp.actual
                .set_integrator(nsa_plant::integrate::Integrator::RK4_EVENTS);
        }
        let law = exp.law(label)?;
        let opts = nsa_master::RunOptions {
            keep_traces: true,
            ..Default::default()
        };
        let (mut co, mut mono) = (Vec::new(), Vec::new());
        let mut steps = 0;
        for _ in 0..11 {
            let r =
                nsa_master::run_checked(&bare, &nsa_master::RunOptions::default(), &mut |_| {})?;
            co.push(r.wall_s);
            steps = r.stats.steps;
            let t = Instant::now();
            let m = exp.run(label, law, false)?;
            mono.push(t.elapsed().as_secs_f64());
            std::hint::black_box(m);
        }
        // Accuracy: every recorded sample of q against the monolithic trace.
        let r = nsa_master::run_checked(&sys, &opts, &mut |_| {})?;
        let tr = exp.run(label, law, true)?.traces.ok_or("traces")?;
        let mut worst = 0.0f64;
        for j in 0..exp.n_joints() {
            let q = r
                .traces
                .column(&format!("plant.q_l[{}]", j + 1))
                .ok_or("q_l not recorded")?;
            for (k, t) in r.traces.time.iter().enumerate() {
                let i = ((t - exp.file.t0) / exp.file.ts).round() as usize;
                if i < tr.q.len() {
                    worst = worst.max((q[k] - tr.q[i][j]).abs());
                }
            }
        }
        let (c, m) = (fastest(co), fastest(mono));
        let h = spec.simulation.step;
        println!(
            "{system:<24} {steps:>6}  {c:>10.4}  {m:>8.4}  {:>5.2}  {:>8.0}  {:>11.0}  {worst:.1e}",
            c / m,
            steps as f64 / c,
            steps as f64 * h / c,
        );
    }
    Ok(())
}
