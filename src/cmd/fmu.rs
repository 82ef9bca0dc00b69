//! `nsa-cosim fmu --out DIR`: builds both FMU cdylibs and packages them as FMI 2.0 FMUs.
//!
//! Like `cargo fmi bundle`, the packager does not link the FMU crates (their exported C symbols
//! would clash with each other): it runs `cargo build --release -p nsa-controller-fmu -p
//! nsa-plant-fmu`, loads each built `.so`, asks it for its `modelDescription.xml`
//! (`nsa_fmu_model_description`) and documentation page (`nsa_fmu_documentation_html`),
//! both generated from the FMU's one variable table, and writes `DIR/<modelIdentifier>.fmu`:
//!
//! ```text
//! modelDescription.xml
//! binaries/linux64/<modelIdentifier>.so
//! documentation/index.html
//! ```

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::{bail, Context};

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

/// Builds both FMU crates (release) and packages them into `out`; returns the .fmu paths.
pub fn package_all(out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let root = workspace_root();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let mut cmd = Command::new(&cargo);
    cmd.current_dir(&root).args(["build", "--release"]);
    for (pkg, _) in FMU_CRATES {
        cmd.args(["-p", pkg]);
    }
    let status = cmd
        .status()
        .with_context(|| format!("running `{cargo} build --release` for the FMU crates"))?;
    if !status.success() {
        bail!("`{cargo} build --release` of the FMU crates failed ({status})");
    }
    let release = target_dir(&cargo, &root)?.join("release");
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

/// `CARGO_TARGET_DIR`, else `target_directory` of `cargo metadata`.
fn target_dir(cargo: &str, root: &Path) -> anyhow::Result<PathBuf> {
    if let Some(d) = std::env::var_os("CARGO_TARGET_DIR") {
        let d = PathBuf::from(d);
        return Ok(if d.is_absolute() { d } else { root.join(d) });
    }
    let out = Command::new(cargo)
        .current_dir(root)
        .args(["metadata", "--format-version", "1", "--no-deps"])
        .output()
        .context("running `cargo metadata`")?;
    if !out.status.success() {
        bail!(
            "`cargo metadata` failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).context("parsing `cargo metadata` output")?;
    let dir = v
        .get("target_directory")
        .and_then(|d| d.as_str())
        .context("`cargo metadata` has no target_directory")?;
    Ok(PathBuf::from(dir))
}

/// Packages one built FMU library as `out/<modelIdentifier>.fmu`
/// (see [`nsa_fmi2::export::package`]).
pub fn package_library(so: &Path, out: &Path) -> anyhow::Result<PathBuf> {
    Ok(nsa_fmi2::export::package::package_library(so, out)?)
}
