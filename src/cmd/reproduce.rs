//! `nsa-cosim reproduce [--out DIR] [--quick]` (also what `cargo run --release` runs): the
//! paper end to end through the FMUs. The pipeline is the library `nsa-report`
//! ([`nsa_report::reproduce`], stages and outputs documented there); this module parses the
//! arguments and lends it what only the CLI has: the FMU packager (`cmd::fmu::package_all`) and
//! the signal handlers (`cmd::interrupt`).
//!
//! If a verification check expected to hold fails, the report is written (saying so) and the
//! exit status is 1.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory (created if missing).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Few verification cases (for tests and a quick look); the experiments stay full length.
    #[arg(long)]
    pub quick: bool,
}

impl Default for Args {
    fn default() -> Self {
        Args {
            out: PathBuf::from("out"),
            quick: false,
        }
    }
}

/// The CLI's side of the pipeline.
struct Cli;

impl nsa_report::reproduce::Host for Cli {
    fn package_fmus(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        crate::cmd::fmu::package_all(dir)
    }
    fn check_interrupt(&self, what: &str) -> anyhow::Result<()> {
        Ok(super::interrupt::check(|| what.to_string())?)
    }
    fn interrupt_flag(&self) -> Option<Arc<AtomicBool>> {
        super::interrupt::flag()
    }
    fn verification_progress(&self) -> nsa_verification::Progress {
        super::progress::StageProgress::new("reproduce: verify").verification_hook()
    }
}

/// The experiment files: `models/` of the source tree, or the installed copy
/// (see `cmd::install`).
fn models_dir() -> anyhow::Result<PathBuf> {
    crate::cmd::install::models_dir()
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // SIGINT/SIGTERM stop the run at the next communication point or stage (exit 130/143).
    super::interrupt::flag();
    let models = models_dir()?;
    // Paths in the report are shown relative to the tree that holds `models/` (the source
    // tree, or the installed share directory).
    let root = models
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| models.clone());
    let opts = nsa_report::reproduce::Options {
        out: args.out,
        quick: args.quick,
        models,
        root,
    };
    let outcome = nsa_report::reproduce::run(&opts, &Cli)?;
    if outcome.unexpected_failures.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "error: verification checks expected to hold failed: {}",
            outcome.unexpected_failures.join(", ")
        );
        Ok(ExitCode::FAILURE)
    }
}
