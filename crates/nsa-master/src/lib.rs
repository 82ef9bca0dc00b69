//! nsa-master: a co-simulation master for any FMI 2.0 Co-Simulation FMUs.
//!
//! One module per concept: [`system`] (the TOML system file), [`check`] (everything checked
//! before anything runs), [`graph`] (feedthrough order, algebraic loops, Gauss–Seidel order),
//! [`algorithm`] (Jacobi, Gauss–Seidel, variable step with rollback), [`record`] (CSV, MCAP,
//! memory), [`ssp`] (SSP export/import), [`run`] (the runner the CLI and other crates call).

// No unsafe code in the master: every FFI call goes through nsa_fmi2::import.
#![forbid(unsafe_code)]

pub mod algorithm;
pub mod check;
pub mod graph;
pub mod provenance;
pub mod record;
pub mod run;
pub mod ssp;
pub mod system;

pub use run::{run_checked, run_file, run_spec, MasterError, RunOptions, RunResult};
pub use system::{Algorithm, StartValue, SystemSpec};
