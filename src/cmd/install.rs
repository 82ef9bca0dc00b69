//! Where `nsa-cosim` finds the FMU libraries and the model files it runs with, so that an
//! installed binary (the pip wheel, see `docs/src/getting-started/wheel.md`) works without the source
//! tree and without `cargo`:
//!
//! 1. `NSA_COSIM_FMU_DIR` / `NSA_COSIM_MODELS_DIR`, when set (an error if they name no such
//!    directory or the directory lacks what is needed);
//! 2. the installation's data directory beside the binary, `<exe dir>/../share/nsa-cosim/`
//!    (`lib*.so`, the prebuilt FMU libraries, and `models/`): where the wheel puts them;
//! 3. the source tree the binary was built from (`CARGO_MANIFEST_DIR`), if it is still
//!    there: the FMU libraries are then built with cargo (`src/cmd/fmu.rs`) and the models
//!    read from `models/`.
//!
//! Anything else is an error that says what was looked for where, and how to fix it.

use std::path::{Path, PathBuf};

/// A directory with prebuilt FMU libraries (`lib<name>.so`, each built with
/// `nsa_fmi2::export_fmu!`), used instead of building them.
pub const ENV_FMU_DIR: &str = "NSA_COSIM_FMU_DIR";
/// A directory with the experiment files (`single-joint-sine.toml`, ..., `campaigns/`).
pub const ENV_MODELS_DIR: &str = "NSA_COSIM_MODELS_DIR";

/// `<exe dir>/../share/nsa-cosim`, if it is a directory (symbolic links to the binary
/// resolved first).
pub fn share_dir() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let exe = exe.canonicalize().unwrap_or(exe);
    let dir = exe.parent()?.parent()?.join("share").join("nsa-cosim");
    dir.is_dir().then_some(dir)
}

/// The source tree this binary was built from, if it is still there.
pub fn source_tree() -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    (root.join("Cargo.toml").is_file() && root.join("fmu").is_dir()).then_some(root)
}

/// Where the FMU libraries come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FmuLibraries {
    /// Prebuilt: the `lib*.so` files of this directory, in name order.
    Prebuilt(Vec<PathBuf>),
    /// Built with cargo in this source tree.
    SourceTree(PathBuf),
}

/// The `lib*.so` files of `dir`, in name order.
pub fn libraries_in(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| anyhow::anyhow!("{}: cannot list the directory: {e}", dir.display()))?;
    let mut libs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("lib") && n.ends_with(".so"))
        })
        .collect();
    libs.sort();
    Ok(libs)
}

/// Where the FMU libraries come from (see the module doc for the order).
pub fn fmu_libraries() -> anyhow::Result<FmuLibraries> {
    if let Some(dir) = std::env::var_os(ENV_FMU_DIR) {
        let dir = PathBuf::from(dir);
        if !dir.is_dir() {
            anyhow::bail!("{ENV_FMU_DIR}={}: not a directory", dir.display());
        }
        let libs = libraries_in(&dir)?;
        if libs.is_empty() {
            anyhow::bail!(
                "{ENV_FMU_DIR}={}: holds no FMU library (lib<name>.so)",
                dir.display()
            );
        }
        return Ok(FmuLibraries::Prebuilt(libs));
    }
    if let Some(share) = share_dir() {
        let libs = libraries_in(&share)?;
        if !libs.is_empty() {
            return Ok(FmuLibraries::Prebuilt(libs));
        }
    }
    if let Some(root) = source_tree() {
        return Ok(FmuLibraries::SourceTree(root));
    }
    anyhow::bail!(
        "no FMU libraries: none beside the binary ({}), {ENV_FMU_DIR} is not set, and the source \
         tree it was built from ({}) is gone; reinstall nsa-cosim (pip install nsa_cosim-*.whl) \
         or set {ENV_FMU_DIR} to a directory holding libnsa_controller_fmu.so and \
         libnsa_plant_fmu.so",
        expected_share_dir(),
        env!("CARGO_MANIFEST_DIR")
    )
}

/// The directory of the experiment files (see the module doc for the order).
pub fn models_dir() -> anyhow::Result<PathBuf> {
    let marker = "single-joint-sine.toml";
    if let Some(dir) = std::env::var_os(ENV_MODELS_DIR) {
        let dir = PathBuf::from(dir);
        if !dir.join(marker).is_file() {
            anyhow::bail!(
                "{ENV_MODELS_DIR}={}: has no {marker} (not a copy of the project's models/)",
                dir.display()
            );
        }
        return Ok(dir);
    }
    if let Some(share) = share_dir() {
        let dir = share.join("models");
        if dir.join(marker).is_file() {
            return Ok(dir);
        }
    }
    if let Some(root) = source_tree() {
        return Ok(root.join("models"));
    }
    anyhow::bail!(
        "no experiment files: none beside the binary ({}/models), {ENV_MODELS_DIR} is not set, \
         and the source tree it was built from ({}) is gone; reinstall nsa-cosim or set \
         {ENV_MODELS_DIR} to a copy of the project's models/",
        expected_share_dir(),
        env!("CARGO_MANIFEST_DIR")
    )
}

/// `<exe dir>/../share/nsa-cosim` as text, for the error messages.
fn expected_share_dir() -> String {
    std::env::current_exe()
        .ok()
        .and_then(|e| Some(e.parent()?.parent()?.join("share").join("nsa-cosim")))
        .map_or("<exe dir>/../share/nsa-cosim".into(), |d| {
            d.display().to_string()
        })
}
