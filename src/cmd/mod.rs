//! One module per subcommand.

pub mod cosim;
pub mod experiment;
pub mod fmu;
pub mod interrupt;
pub mod progress;
pub mod reproduce;
pub mod verify;
