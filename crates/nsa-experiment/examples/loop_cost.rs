//! Benchmark: the monolithic closed loop of an experiment (plant + controller in one process,
//! no FMI), macro steps per second.
//!
//! `cargo run --release -p nsa-experiment --example loop_cost [-- EXPERIMENT [CONTROLLER [RUNS]]]`
//! (defaults: models/robot-circle.toml, tsm, 5 runs). Prints the fastest and the median run;
//! under `valgrind --tool=callgrind` with RUNS = 1 it shows what a macro step costs, part by
//! part (`Plant::advance`, `Controller::sample`). No timing is asserted anywhere.

use std::path::PathBuf;
use std::time::Instant;

use nsa_experiment::Experiment;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut args = std::env::args().skip(1);
    let file = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("models/robot-circle.toml"));
    let label = args.next().unwrap_or_else(|| "tsm".to_string());
    let runs: usize = args.next().map(|a| a.parse()).transpose()?.unwrap_or(5);
    let exp = Experiment::load(&file)?;
    let law = exp.law(&label)?;
    let mut walls = Vec::new();
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        let r = exp.run(&label, law, false)?;
        walls.push(t.elapsed().as_secs_f64());
        if let Some(f) = r.metrics.failure {
            return Err(f.into());
        }
    }
    walls.sort_by(|a, b| a.total_cmp(b));
    let steps = exp.n_samples() as f64;
    println!(
        "{} {label}: {} steps, fastest {:.4} s ({:.0} steps/s), median {:.4} s ({:.0} steps/s)",
        file.display(),
        steps,
        walls[0],
        steps / walls[0],
        walls[walls.len() / 2],
        steps / walls[walls.len() / 2]
    );
    Ok(())
}
