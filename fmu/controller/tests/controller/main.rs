//! The integration tests of the controller FMU crate (with the plant FMU for the coupled
//! runs), one test binary (`cargo test --release -p nsa-controller-fmu --test controller`;
//! one file: `--test controller -- fmu_state::`). The modules share the two loaded FMU
//! libraries (`fmu_support::{controller, plant}`, `OnceLock`s); every instance is its own,
//! neither FMU is `canBeInstantiatedOnlyOncePerProcess`, and no test sets an environment
//! variable or changes the current directory.

mod fmu_support;

mod fmu_bounded;
mod fmu_coupled;
mod fmu_defaults;
mod fmu_import;
mod fmu_misuse;
mod fmu_state;
mod variables_page;
