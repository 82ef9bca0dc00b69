//! nsa-master: a co-simulation master for any FMI 2.0 Co-Simulation FMUs.
//!
//! One module per role, each importing only the ones before it in this list: [`system`] (the
//! [`SystemSpec`]: instances, start values, connections, sources, settings; plain data),
//! [`ssp`] (reading an `.ssp` into a `SystemSpec`, exporting a `SystemSpec` as one),
//! [`load`](mod@load) (reading any system file, TOML or SSP, into one `SystemSpec` with the caller's
//! overrides), [`check`](mod@check) (a `SystemSpec` against the FMUs' model descriptions, before
//! anything runs), [`graph`] (feedthrough order, algebraic loops, Gauss–Seidel order),
//! [`provenance`], [`record`] (CSV, MCAP, memory), [`algorithm`] (Jacobi, Gauss–Seidel,
//! variable step with rollback), [`run`] (the runner the CLI and other crates call).
//! `tests/master/module_graph.rs` checks that the modules import each other without a
//! circle.

// No unsafe code in the master: every FFI call goes through nsa_fmi2::import.
#![forbid(unsafe_code)]

pub mod algorithm;
pub mod check;
pub mod graph;
pub mod load;
pub mod provenance;
pub mod record;
pub mod run;
pub mod ssp;
pub mod system;

pub use check::check;
pub use load::load;
pub use run::{run_checked, run_file, run_spec, MasterError, RunOptions, RunResult};
pub use system::{Algorithm, Overrides, StartValue, SystemSpec};
