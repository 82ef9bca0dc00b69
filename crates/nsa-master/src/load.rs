//! Reading a system file: a `.toml` ([`crate::system`] describes it) or an `.ssp`
//! ([`crate::ssp::read`]) becomes one [`SystemSpec`], with the caller's [`Overrides`] in it.
//! Every way of reading a system file ([`load`], [`SystemSpec::load`],
//! [`SystemSpec::from_toml`]) ends here.

use crate::ssp::read::import_ssp_with;
use crate::system::{Overrides, SystemError, SystemSpec};
use std::path::Path;

/// Reads a `.toml` or `.ssp` system file and puts the caller's overrides into it (they win
/// over the file's; an `.ssp` that lacks a step or stop time the overrides give is accepted).
pub fn load(path: &Path, overrides: &Overrides) -> Result<SystemSpec, SystemError> {
    let mut spec = match path.extension().and_then(|e| e.to_str()) {
        Some("toml") => {
            let text = std::fs::read_to_string(path).map_err(|cause| SystemError::Io {
                file: path.to_path_buf(),
                cause,
            })?;
            SystemSpec::from_toml(&text, path)?
        }
        Some("ssp") => import_ssp_with(path, overrides)?,
        _ => {
            return Err(SystemError::Extension {
                file: path.to_path_buf(),
            })
        }
    };
    spec.apply(overrides);
    Ok(spec)
}

impl SystemSpec {
    /// Reads a `.toml` or `.ssp` system file as it is ([`load`] without overrides).
    pub fn load(path: &Path) -> Result<Self, SystemError> {
        load(path, &Overrides::default())
    }

    /// Parses TOML text; `source` is the path FMU paths are relative to.
    pub fn from_toml(text: &str, source: &Path) -> Result<Self, SystemError> {
        let mut spec: SystemSpec = toml::from_str(text).map_err(|e| SystemError::Toml {
            file: source.to_path_buf(),
            message: e.to_string(),
        })?;
        spec.source = source.to_path_buf();
        Ok(spec)
    }
}
