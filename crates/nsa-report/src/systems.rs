//! The co-simulation system files of `reproduce` (`DIR/systems/<experiment>-<controller>.toml`):
//! a thin caller of the one generator, `nsa_experiment::system_file` (see its module doc for
//! the coupling, start values and the choice of Jacobi). Unlike the committed
//! `models/*.system.toml`, these output every sample (the report compares every sample with
//! the monolithic run) and name the packaged FMUs of `DIR/fmu/`.

use nsa_experiment::system_file::{system_file, SystemFileError, SystemFileOptions};
use nsa_experiment::Experiment;

/// The TOML text of the system running controller `label` of `exp`, with the FMU paths as
/// given (relative to where the file will be written).
pub fn system_toml(
    exp: &Experiment,
    label: &str,
    controller_fmu: &str,
    plant_fmu: &str,
) -> Result<String, SystemFileError> {
    let opts = SystemFileOptions {
        controller_fmu: controller_fmu.to_string(),
        plant_fmu: plant_fmu.to_string(),
        header: vec![format!(
            "Written by `nsa-cosim reproduce` from {}; run it again with \
             `nsa-cosim cosim <this file>`.",
            exp.path.display()
        )],
        output_interval: None,
    };
    system_file(exp, label, &opts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nsa_experiment::system_file::CONTROLLER;
    use std::path::Path;

    fn models() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
    }

    #[test]
    fn system_files_parse_as_nsa_master_systems() {
        for (file, n) in [("single-joint-sine.toml", 1), ("robot-circle.toml", 3)] {
            let exp = Experiment::load(&models().join(file)).expect("experiment");
            for (label, code) in [
                ("tsm", 0),
                ("pd-cascade", 1),
                ("pd-paper", 3),
                ("tsm-optimised", 0),
            ] {
                let text = system_toml(&exp, label, "../fmu/C.fmu", "../fmu/P.fmu").expect("toml");
                let spec = nsa_master::SystemSpec::from_toml(&text, Path::new("/x/s.toml"))
                    .expect("parses as a system file");
                assert_eq!(spec.connections.len(), 3 * n);
                assert_eq!(spec.instances[CONTROLLER].fmu, Path::new("../fmu/C.fmu"));
                let law = match &spec.instances[CONTROLLER].start["law"] {
                    nsa_master::StartValue::Int(i) => *i,
                    other => panic!("law = {other:?}"),
                };
                assert_eq!(law, code, "{label}");
                assert_eq!(
                    spec.simulation.step, exp.file.ts,
                    "the master must step at the controller's sample period"
                );
                assert_eq!(spec.simulation.output_interval, None, "every sample");
                let steps = (spec.simulation.stop - spec.simulation.start) / spec.simulation.step;
                assert!((steps - exp.n_samples() as f64).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn unknown_controller_is_an_error() {
        let exp = Experiment::load(&models().join("single-joint-sine.toml")).expect("experiment");
        let e = system_toml(&exp, "nope", "a", "b").expect_err("accepted");
        assert!(e.to_string().contains("nope"));
    }
}
