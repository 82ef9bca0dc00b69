//! `nsa-cosim experiment FILE [--json] [--tune-pd]`: run a monolithic experiment.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use nsa_experiment::{format_table, report_json, tune, Experiment};

#[derive(clap::Args, Debug, Default)]
pub struct Args {
    /// Experiment file, e.g. models/single-joint-sine.toml.
    pub file: PathBuf,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Tune the PD gains (grid + Nelder-Mead) and print them instead of running.
    #[arg(long)]
    pub tune_pd: bool,
    /// Tune the TSM's (alpha, alpha_t) per joint with the same cost and budget as --tune-pd.
    #[arg(long)]
    pub tune_tsm: bool,
    /// Run only this controller (by name).
    #[arg(long)]
    pub controller: Option<String>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let exp =
        Experiment::load(&args.file).with_context(|| format!("loading {}", args.file.display()))?;
    if args.tune_tsm {
        let t = tune::tune_tsm(&exp)?;
        println!(
            "# tuned TSM (alpha, alpha_t) for {} ({} closed-loop runs, robust cost {:.6e})",
            exp.file.name, t.evaluations, t.cost
        );
        println!("joints = [");
        for p in &t.params {
            println!(
                "  {{ alpha = {:?}, beta = {:?}, chi = {:?}, gamma = {:?}, alpha_t = {:?}, beta_t = {:?}, rho = {:?}, delta = {:?} }},",
                p.alpha, p.beta, p.chi, p.gamma, p.alpha_t, p.beta_t, p.rho, p.delta
            );
        }
        println!("]");
        print!("{}", format_table(&exp.file.name, &[t.metrics]));
        return Ok(ExitCode::SUCCESS);
    }
    if args.tune_pd {
        let t = tune::tune_pd(&exp)?;
        if args.json {
            println!(
                "{}",
                serde_json::json!({
                    "experiment": exp.file.name,
                    "pd_gains": t.gains.iter().map(|g| serde_json::json!({"kp": g.kp, "kd": g.kd})).collect::<Vec<_>>(),
                    "cost": t.cost,
                    "evaluations": t.evaluations,
                    "grid_best_omega_zeta": [t.grid_best.0, t.grid_best.1],
                    "metrics": t.metrics,
                })
            );
        } else {
            println!("# tuned PD gains for {} ({} closed-loop runs, cost {:.6e}, grid best omega = {}, zeta = {})", exp.file.name, t.evaluations, t.cost, t.grid_best.0, t.grid_best.1);
            let items: Vec<String> = t
                .gains
                .iter()
                .map(|g| format!("{{ kp = {:?}, kd = {:?} }}", g.kp, g.kd))
                .collect();
            println!("joints = [ {} ]", items.join(", "));
            print!("{}", format_table(&exp.file.name, &[t.metrics]));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let runs = match &args.controller {
        Some(name) => vec![exp.run(name, exp.law(name)?, false)?.metrics],
        None => exp.run_all()?,
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report_json(&exp, &runs))?
        );
    } else {
        print!("{}", format_table(&exp.file.name, &runs));
    }
    Ok(ExitCode::SUCCESS)
}
