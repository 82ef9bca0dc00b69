//! `nsa-cosim fmu --out DIR`: builds both FMU cdylibs and packages them as FMI 2.0 FMUs.
//!
//! Like `cargo fmi bundle`, the packager does not link the FMU crates (their exported C symbols
//! would clash with each other): it runs `cargo build --release --workspace --lib` (the same
//! feature resolution as `cargo build --release`, so nothing is compiled twice), loads each
//! built `.so`, asks it for its `modelDescription.xml`
//! (`nsa_fmu_model_description`) and documentation page (`nsa_fmu_documentation_html`),
//! both generated from the FMU's one variable table, and writes `DIR/<modelIdentifier>.fmu`:
//!
//! ```text
//! modelDescription.xml
//! binaries/linux64/<modelIdentifier>.so
//! documentation/index.html
//! ```

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Directory to write the .fmu files to (created if missing).
    #[arg(long, default_value = "target/fmu")]
    pub out: PathBuf,
}

/// The FMU crates: (cargo package, library file stem).
pub const FMU_CRATES: [(&str, &str); 2] = [
    ("nsa-controller-fmu", "nsa_controller_fmu"),
    ("nsa-plant-fmu", "nsa_plant_fmu"),
];

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    for p in package_all(&args.out)? {
        println!("{}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Builds the workspace's libraries (release; see
/// [`nsa_fmi2::export::package::build_workspace_libraries`] for why the whole workspace) and
/// packages both FMU crates into `out`; returns the .fmu paths.
pub fn package_all(out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let release = nsa_fmi2::export::package::build_workspace_libraries(&workspace_root())?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    FMU_CRATES
        .iter()
        .map(|(_, stem)| package_library(&release.join(format!("lib{stem}.so")), out))
        .collect()
}

/// The workspace root: where this crate's manifest is.
fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Packages one built FMU library as `out/<modelIdentifier>.fmu`
/// (see [`nsa_fmi2::export::package`]).
pub fn package_library(so: &Path, out: &Path) -> anyhow::Result<PathBuf> {
    Ok(nsa_fmi2::export::package::package_library(so, out)?)
}
