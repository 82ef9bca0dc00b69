//! The integration tests of `nsa-fmi2`, one test binary (`cargo test --release -p nsa-fmi2
//! --test fmi2`; one file: `--test fmi2 -- export_xml::`). The export-layer modules share
//! one loaded fixture library (`export_support::fixture`, a `OnceLock`); the import modules
//! pass their cache directory and size limits explicitly (no process environment).
//!
//! Kept as its own test binary: `tests/export_strict.rs`. It sets `NSA_FMI_STRICT`, which
//! every `fmi2Instantiate` of the process reads, so here it would turn the instances of the
//! other modules strict while it runs.

mod export_support;

mod export_misuse;
mod export_sequences;
mod export_sequences3;
mod export_state;
mod export_threads;
mod export_xml;
mod features;
mod import_cache;
mod import_fmu;
mod import_reference;
