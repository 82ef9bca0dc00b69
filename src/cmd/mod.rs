//! One module per subcommand.

pub mod cosim;
pub mod experiment;
pub mod fmu;
pub mod reproduce;
pub mod verify;
