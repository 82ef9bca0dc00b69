//! `nsa-cosim experiment FILE [--json] [--tune-pd] [--tune-tsm] [--controller NAME]
//! [--write-systems DIR]`: run a monolithic experiment, or write its co-simulation system files.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use nsa_experiment::system_file::{model_system_files, MODEL_CONTROLLERS};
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
    /// Write the experiment's co-simulation system files (`<stem>-{tsm,pd}.system.toml`, as
    /// committed in models/, FMU paths relative to models/) into DIR instead of running:
    /// `--write-systems models/` regenerates the committed files.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["json", "tune_pd", "tune_tsm", "controller"])]
    pub write_systems: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let exp =
        Experiment::load(&args.file).with_context(|| format!("loading {}", args.file.display()))?;
    if let Some(dir) = &args.write_systems {
        return write_systems(&exp, dir);
    }
    let progress = super::progress::StageProgress::new("experiment");
    if args.tune_tsm {
        let t = tune::tune_tsm_with_progress(&exp, &mut |done, total| {
            progress.report("tuning TSM (closed-loop runs)", done, total)
        })?;
        if args.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&serde_json::json!({
                    "experiment": exp.file.name,
                    "tsm_params": t.params,
                    "cost": t.cost,
                    "evaluations": t.evaluations,
                    "metrics": t.metrics,
                }))?
            );
            return Ok(ExitCode::SUCCESS);
        }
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
        let t = tune::tune_pd_with_progress(&exp, &mut |done, total| {
            progress.report("tuning PD (closed-loop runs)", done, total)
        })?;
        if args.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&serde_json::json!({
                    "experiment": exp.file.name,
                    "pd_gains": t.gains.iter().map(|g| serde_json::json!({"kp": g.kp, "kd": g.kd})).collect::<Vec<_>>(),
                    "cost": t.cost,
                    "evaluations": t.evaluations,
                    "grid_best_omega_zeta": [t.grid_best.0, t.grid_best.1],
                    "metrics": t.metrics,
                }))?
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

/// Writes `nsa_experiment::system_file::model_system_files(exp)` into `dir` (each file written
/// to a temporary name and renamed, so an interrupted run leaves no half file) and prints the
/// paths written.
fn write_systems(exp: &Experiment, dir: &Path) -> anyhow::Result<ExitCode> {
    let files = model_system_files(exp)
        .with_context(|| format!("generating the system files of {}", exp.path.display()))?;
    if files.is_empty() {
        anyhow::bail!(
            "{}: none of the controllers {:?} is in the experiment, no system file to write",
            exp.path.display(),
            MODEL_CONTROLLERS
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for f in &files {
        let path = dir.join(&f.file_name);
        let tmp = dir.join(format!(".{}.tmp", f.file_name));
        std::fs::write(&tmp, &f.text).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
        println!("{}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
