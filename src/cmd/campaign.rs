//! `nsa-cosim campaign SPEC.toml [--json] [--out DIR] [--cases N] [--seed S] [--threads K]
//! [--through fmu|monolithic]`: a robustness campaign (the engine is the `nsa-campaign`
//! crate; the spec format is documented there and in the README).
//!
//! Without `--json` it prints a table of quantiles per controller, the win counts and the
//! findings in words; with `--json` the document `{"spec", "controllers", "cases", "results",
//! "summary", "wins"}`. `--out DIR` writes `results.csv` (one row per case and controller),
//! `summary.json` and the plots. Through the FMUs (the spec's default) the FMUs are packaged
//! first (into `DIR/fmu`, or `target/fmu` without `--out`), unless `--fmus DIR` names a
//! directory that already holds `NsaController.fmu` and `NsaRobot.fmu`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use nsa_campaign::{Campaign, CaseResult, FmuPaths, Through};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The campaign spec (TOML).
    pub spec: PathBuf,
    /// Print the JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write results.csv, summary.json and the plots to DIR.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Number of sampled cases instead of the spec's (corners still come on top).
    #[arg(long)]
    pub cases: Option<usize>,
    /// Seed instead of the spec's.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads (default: the available cores). The results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run through the FMUs or monolithically (default: the spec's `through`).
    #[arg(long)]
    pub through: Option<Through>,
    /// Use the FMUs already packaged in DIR instead of packaging them.
    #[arg(long)]
    pub fmus: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut campaign = Campaign::load(&args.spec)?;
    if args.cases.is_some() || args.seed.is_some() {
        let n = args.cases.unwrap_or(campaign.spec.cases);
        if n == 0 || n > nsa_campaign::spec::MAX_CASES {
            anyhow::bail!(
                "--cases {n}: out of range (allowed: 1 to {})",
                nsa_campaign::spec::MAX_CASES
            );
        }
        campaign = campaign.with_cases(n, args.seed, None);
    }
    let through = args.through.unwrap_or(campaign.spec.through);
    let threads = match args.threads {
        Some(0) => anyhow::bail!("--threads 0: needs at least 1"),
        Some(k) => k,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let fmus = match (through, &args.fmus) {
        (Through::Monolithic, _) => None,
        (Through::Fmu, Some(dir)) => Some(FmuPaths::in_dir(dir)),
        (Through::Fmu, None) => {
            let dir = args
                .out
                .as_ref()
                .map_or(PathBuf::from("target/fmu"), |o| o.join("fmu"));
            crate::cmd::fmu::package_all(&dir).context("packaging the FMUs")?;
            Some(FmuPaths::in_dir(&dir))
        }
    };
    let results = run_campaign(&campaign, through, threads, fmus, !args.json)?;
    let doc = campaign.document(through, &results);
    if let Some(out) = &args.out {
        write_outputs(&campaign, through, &results, &doc, out)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print!("{}", crate::report::campaign::table(&campaign, &doc));
        for line in crate::report::campaign::findings(&campaign, &results, &doc) {
            println!("- {line}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs the campaign with a progress line on stderr (if `progress`).
pub fn run_campaign(
    campaign: &Campaign,
    through: Through,
    threads: usize,
    fmus: Option<FmuPaths>,
    progress: bool,
) -> anyhow::Result<Vec<CaseResult>> {
    nsa_report::campaign::run_campaign(campaign, through, threads, fmus, progress)
}

/// results.csv, summary.json and the plots in `out`.
pub fn write_outputs(
    campaign: &Campaign,
    through: Through,
    results: &[CaseResult],
    doc: &serde_json::Value,
    out: &Path,
) -> anyhow::Result<()> {
    nsa_report::campaign::write_outputs(campaign, through, results, doc, out)
}
