//! The integration tests of `nsa-experiment`, one test binary (`cargo test --release -p
//! nsa-experiment --test experiment`; one file: `--test experiment -- model_ranges::`). The
//! monolithic runs are pure functions of their inputs: no environment variable, global cache
//! or current directory is shared between the modules.

mod describing;
mod experiments;
mod integrator_accuracy;
mod model_ranges;
mod probe;
