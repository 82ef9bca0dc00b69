//! Decides the deployed single-joint rows (models/single-joint-sine.toml, laws `tsm` and
//! `tsm-optimised`) and prints each result as JSON, with the wall time apart.
//!
//! ```text
//! cargo run --release -p nsa-verification --example deployed [-- --threads N] [--row NAME]
//! ```

use std::path::Path;

use nsa_experiment::Experiment;
use nsa_verification::deployed::rows::{analyse, single_joint_rows, Settings};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let threads = value("--threads").map_or(Ok(1), |v| v.parse::<usize>());
    let Ok(threads) = threads else {
        eprintln!("--threads needs a whole number");
        std::process::exit(2);
    };
    let only = value("--row");
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let exp = match Experiment::load(&models.join("single-joint-sine.toml")) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let settings = Settings {
        threads,
        ..Settings::default()
    };
    for row in single_joint_rows() {
        if only.as_ref().is_some_and(|n| *n != row.name) {
            continue;
        }
        match analyse(&exp, &row, &settings) {
            Ok(r) => {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&r).expect("serialisable")
                );
                let tries: Vec<String> = r
                    .attempts
                    .iter()
                    .map(|a| format!("{:.2} s", a.seconds))
                    .collect();
                eprintln!(
                    "{}: {:.1} s in all on {threads} thread(s); reachability attempts {}",
                    row.name,
                    r.seconds,
                    tries.join(", ")
                );
            }
            Err(e) => {
                eprintln!("{}: {e}", row.name);
                std::process::exit(1);
            }
        }
    }
}
