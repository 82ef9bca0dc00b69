//! SSP (System Structure and Parameterization) export and import: placeholder until written.

use crate::system::{SystemError, SystemSpec};
use std::path::Path;

/// Reads an `.ssp` archive.
pub fn import_ssp(path: &Path) -> Result<SystemSpec, SystemError> {
    Err(SystemError::Ssp {
        file: path.to_path_buf(),
        message: "SSP import is not implemented yet".into(),
    })
}
