//! One FMI 2.0 layer for the whole workspace: the C types ([`types`]), the model description
//! data model ([`description`]), the export side that the FMU crates build on, and the import
//! side that the master uses.

pub mod description;
pub mod export;
pub mod import;
pub mod types;
pub mod xml_read;
pub mod xml_write;
