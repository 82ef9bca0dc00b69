//! What the SSP reader and writer share: the namespaces and annotation types of the SSD, and
//! the error of a file.

use crate::system::SystemError;
use std::path::Path;

pub const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
pub const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
pub const NS_NSA: &str = "urn:nsa-cosim:simulation";
pub const ANNOTATION_TYPE: &str = "org.nsa-cosim.simulation";
/// OMSimulator's annotation type and namespace (it matches the `oms:` prefix literally).
pub const OMS_ANNOTATION_TYPE: &str = "org.openmodelica";
pub const NS_OMS: &str =
    "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd";

/// An error about SSP file `file`.
pub fn ssp_err(file: &Path, m: impl Into<String>) -> SystemError {
    SystemError::Ssp {
        file: file.to_path_buf(),
        message: m.into(),
    }
}
