//! One FMI layer for the whole workspace, serving FMI 2.0 and FMI 3.0 (the export side emits
//! both APIs from one library; the import side reads both): the C types ([`types`], FMI
//! 3.0's in [`types3`]), the model description
//! data model ([`description`]), the export side that the FMU crates build on (feature
//! `export`), and the import side that the master uses (feature `import`); the packager
//! (`export::package`) needs both (feature `package`). An FMU crate enables only `export`,
//! so it compiles neither zip, libloading nor the packager.

#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

pub mod description;
#[cfg(feature = "export")]
pub mod export;
#[cfg(feature = "import")]
pub mod import;
pub mod types;
pub mod types3;
mod xml_escape;
#[cfg(feature = "import")]
pub mod xml_read;
#[cfg(feature = "export")]
pub mod xml_write;

pub use xml_escape::escape_xml;
