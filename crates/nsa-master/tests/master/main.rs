//! The integration tests of `nsa-master`, one test binary (`cargo test --release -p
//! nsa-master --test master`; one file: `--test master -- master_ssp::`). Every test builds
//! or unpacks its FMUs in its own temporary directory and passes size limits explicitly; no
//! test sets an environment variable, installs a signal handler or changes the current
//! directory.

mod master_coupled;
mod master_guards;
mod master_hardening;
mod master_sources;
mod master_ssp;
mod module_graph;
