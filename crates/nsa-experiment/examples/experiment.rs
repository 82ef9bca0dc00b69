//! Same as `nsa-cosim experiment FILE [--json] [--tune-pd]`, without the CLI crate:
//! `cargo run --release -p nsa-experiment --example experiment -- models/single-joint-sine.toml`.

use std::path::PathBuf;
use std::process::ExitCode;

use nsa_experiment::{format_table, report_json, tune, Experiment};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(file) = args.iter().find(|a| !a.starts_with("--")) else {
        eprintln!("usage: experiment FILE [--json] [--tune-pd]");
        return ExitCode::FAILURE;
    };
    let json = args.iter().any(|a| a == "--json");
    let exp = match Experiment::load(&PathBuf::from(file)) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    if args.iter().any(|a| a == "--tune-pd") {
        match tune::tune_law(&exp, tune::LawFamily::PdCascade) {
            Ok(t) => {
                println!(
                    "# {} runs, cost {:.6e}, grid best {:?}",
                    t.evaluations, t.cost, t.grid_best
                );
                println!("{:?}", t.law);
                print!("{}", format_table(&exp.file.name, &[t.metrics]));
                return ExitCode::SUCCESS;
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    match exp.run_all() {
        Ok(runs) => {
            if json {
                println!("{}", report_json(&exp, &runs));
            } else {
                print!("{}", format_table(&exp.file.name, &runs));
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
