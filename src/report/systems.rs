//! The co-simulation system files of `reproduce`, written from the experiment files.
//!
//! The experiment file (`models/single-joint-sine.toml`, `models/robot-circle.toml`) is the one
//! source of truth for a run: the same file drives the monolithic loop of `nsa-experiment`, so
//! the system file is generated from it rather than kept by hand beside it (where the two could
//! drift apart). Each system couples one `NsaController` and one `NsaRobot` instance:
//!
//! ```text
//! plant.enc_l[i] -> controller.enc_l[i]     (link encoders)
//! plant.enc_m[i] -> controller.enc_m[i]     (motor encoders)
//! controller.tau_m[i] -> plant.tau_m[i]     (motor torque, held over T_s)
//! ```
//!
//! Start values: the controller's configuration, sample period T_s, outer law and its gains,
//! inner loop, estimator and reference; the plant's configuration, initial rest position q(t0)
//! = q_exp(t0) and the experiment's mismatch factors.
//!
//! The master steps **Jacobi** with h = T_s from t0 to t0 + duration: at t_k it propagates the
//! outputs in feedthrough order (plant encoders y_k → controller, whose torque output depends
//! directly on them → u_k → plant), then steps both FMUs from t_k with those inputs, which is
//! exactly the monolithic loop `y_k → u_k = C(y_k) → plant.advance(T_s, u_k)`. Gauss–Seidel is
//! *not* used: its stepping order puts the controller after the plant (the controller depends
//! on the plant), so the controller's `fmi2DoStep(t_k)`, which commits the sample t_k, would see
//! the plant's outputs at t_{k+1} instead of y_k, a one-sample skew of its internal state (the
//! TSM run diverges with it).
//! The unconnected inputs (the controller's external reference, the plant's `tau_ext`) keep
//! their start value 0; an experiment with a disturbance is refused, as no FMU generates it.

use nsa_control::{OuterLawSpec, ReachingLaw, ReferenceSpec, TsmMode};
use nsa_experiment::Experiment;
use nsa_plant::PlantParams;
use std::fmt::Write as _;

/// Why a system file could not be written for an experiment.
#[derive(Debug, thiserror::Error)]
pub enum SystemFileError {
    #[error("{experiment}: no controller named '{controller}' in the experiment file")]
    NoController {
        experiment: String,
        controller: String,
    },
    #[error(
        "{experiment}: the experiment has an external disturbance, which no FMU of the system \
         generates (the plant's tau_ext inputs stay 0): refusing to run it through the FMUs"
    )]
    Disturbance { experiment: String },
    #[error("{experiment}: reference at t0: {message}")]
    Reference { experiment: String, message: String },
}

/// A float in TOML form that parses back to the same f64.
fn num(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

/// Instance names used in every system file (and so in the CSV/MCAP columns).
pub const CONTROLLER: &str = "controller";
/// See [`CONTROLLER`].
pub const PLANT: &str = "plant";

/// The TOML text of the system running controller `label` of `exp`, with the FMU paths as
/// given (relative to where the file will be written).
pub fn system_toml(
    exp: &Experiment,
    label: &str,
    controller_fmu: &str,
    plant_fmu: &str,
) -> Result<String, SystemFileError> {
    let name = exp.file.name.clone();
    let entry = exp
        .file
        .controllers
        .iter()
        .find(|c| c.name == label)
        .ok_or_else(|| SystemFileError::NoController {
            experiment: name.clone(),
            controller: label.to_string(),
        })?;
    if let Some(d) = &exp.file.disturbance {
        if d.bias.iter().chain(&d.amplitude).any(|x| *x != 0.0) {
            return Err(SystemFileError::Disturbance { experiment: name });
        }
    }
    let n = exp.n_joints();
    let robot = matches!(exp.nominal, PlantParams::Robot3dof(_));
    let configuration = i64::from(robot);
    let f = &exp.file;

    let mut c: Vec<(String, String)> = vec![
        ("configuration".into(), configuration.to_string()),
        ("Ts".into(), num(f.ts)),
    ];
    match &entry.law {
        OuterLawSpec::Tsm {
            joints,
            mode,
            reaching,
        } => {
            let law = if *mode == TsmMode::PaperLiteral { 2 } else { 0 };
            c.push(("law".into(), law.to_string()));
            let r = if *reaching == ReachingLaw::Power {
                1
            } else {
                0
            };
            c.push(("reaching".into(), r.to_string()));
            for (j, p) in joints.iter().enumerate() {
                let k = j + 1;
                for (v, x) in [
                    ("alpha", p.alpha),
                    ("beta", p.beta),
                    ("chi", p.chi),
                    ("gamma", p.gamma),
                    ("alpha_t", p.alpha_t),
                    ("beta_t", p.beta_t),
                    ("rho", p.rho),
                    ("delta", p.delta),
                ] {
                    c.push((format!("{v}[{k}]"), num(x)));
                }
            }
        }
        OuterLawSpec::Pd { joints } => {
            c.push(("law".into(), "1".into()));
            for (j, g) in joints.iter().enumerate() {
                c.push((format!("kp[{}]", j + 1), num(g.kp)));
                c.push((format!("kd[{}]", j + 1), num(g.kd)));
            }
        }
    }
    c.push(("inner_bandwidth".into(), num(f.inner.bandwidth)));
    c.push(("inner_damping_ratio".into(), num(f.inner.damping_ratio)));
    c.push((
        "deflection_rate_cutoff".into(),
        num(f.inner.deflection_rate_cutoff_hz),
    ));
    c.push((
        "link_velocity_cutoff".into(),
        num(f.estimator.link_cutoff_hz),
    ));
    c.push((
        "motor_velocity_cutoff".into(),
        num(f.estimator.motor_cutoff_hz),
    ));
    match &f.reference {
        ReferenceSpec::JointSine {
            amplitude,
            omega,
            phase,
            offset,
        } => {
            c.push(("reference".into(), "0".into()));
            for j in 0..n {
                let k = j + 1;
                let at = |v: &Vec<f64>| v.get(j).copied().unwrap_or(0.0);
                c.push((format!("ref_amplitude[{k}]"), num(at(amplitude))));
                c.push((format!("ref_omega[{k}]"), num(at(omega))));
                c.push((format!("ref_phase[{k}]"), num(at(phase))));
                c.push((format!("ref_offset[{k}]"), num(at(offset))));
            }
        }
        ReferenceSpec::CartesianCircle {
            centre,
            radius,
            period,
            u,
            v,
            start_angle,
            ramp_time,
        } => {
            c.push(("reference".into(), "1".into()));
            for j in 0..3 {
                let k = j + 1;
                c.push((format!("circle_centre[{k}]"), num(centre[j])));
                c.push((format!("circle_u[{k}]"), num(u[j])));
                c.push((format!("circle_v[{k}]"), num(v[j])));
            }
            c.push(("circle_radius".into(), num(*radius)));
            c.push(("circle_period".into(), num(*period)));
            c.push(("circle_start_angle".into(), num(*start_angle)));
            c.push(("circle_ramp_time".into(), num(*ramp_time)));
        }
    }

    let q0 = exp
        .reference
        .sample(f.t0)
        .map_err(|e| SystemFileError::Reference {
            experiment: name.clone(),
            message: e.to_string(),
        })?
        .q;
    let m = f.mismatch;
    let mut p: Vec<(String, String)> = vec![("configuration".into(), configuration.to_string())];
    for (j, q) in q0.iter().enumerate().take(n) {
        p.push((format!("q0[{}]", j + 1), num(*q)));
    }
    p.push(("mismatch_link_inertia".into(), num(m.link_inertia)));
    p.push(("mismatch_link_damping".into(), num(m.link_damping)));
    p.push(("mismatch_stiffness".into(), num(m.stiffness)));
    p.push(("mismatch_motor_inertia".into(), num(m.motor_inertia)));

    let mut connections = Vec::new();
    let mut record = Vec::new();
    for i in 1..=n {
        connections.push(format!("{PLANT}.enc_l[{i}] -> {CONTROLLER}.enc_l[{i}]"));
        connections.push(format!("{PLANT}.enc_m[{i}] -> {CONTROLLER}.enc_m[{i}]"));
        connections.push(format!("{CONTROLLER}.tau_m[{i}] -> {PLANT}.tau_m[{i}]"));
    }
    for v in ["q_exp", "e", "e_dot", "s", "tau_k_star", "tau_m"] {
        for i in 1..=n {
            record.push(format!("{CONTROLLER}.{v}[{i}]"));
        }
    }
    for v in ["q_l", "qd_l", "enc_l", "phi", "tau_k"] {
        for i in 1..=n {
            record.push(format!("{PLANT}.{v}[{i}]"));
        }
    }
    if robot {
        for j in 1..=3 {
            record.push(format!("{PLANT}.p_ee[{j}]"));
        }
    }

    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Co-simulation of experiment '{}', controller '{label}' (written by `nsa-cosim reproduce`",
        f.name
    );
    let _ = writeln!(
        out,
        "# from {}; run it again with `nsa-cosim cosim <this file>`).",
        exp.path.display()
    );
    let _ = writeln!(out, "connections = [");
    for cn in &connections {
        let _ = writeln!(out, "  \"{cn}\",");
    }
    let _ = writeln!(out, "]\n");
    for (inst, fmu, starts) in [(CONTROLLER, controller_fmu, &c), (PLANT, plant_fmu, &p)] {
        let _ = writeln!(out, "[instances.{inst}]");
        let _ = writeln!(out, "fmu = {fmu:?}");
        let _ = writeln!(out, "[instances.{inst}.start]");
        for (k, v) in starts {
            let _ = writeln!(out, "\"{k}\" = {v}");
        }
        out.push('\n');
    }
    let _ = writeln!(out, "[simulation]");
    let _ = writeln!(out, "start = {}", num(f.t0));
    let _ = writeln!(out, "stop = {}", num(f.t0 + exp.n_samples() as f64 * f.ts));
    let _ = writeln!(out, "step = {}", num(f.ts));
    let _ = writeln!(out, "algorithm = \"jacobi\"");
    let _ = writeln!(out, "record = [");
    for r in &record {
        let _ = writeln!(out, "  \"{r}\",");
    }
    let _ = writeln!(out, "]");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn models() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
    }

    #[test]
    fn system_files_parse_and_carry_the_experiment() {
        for (file, n) in [("single-joint-sine.toml", 1), ("robot-circle.toml", 3)] {
            let exp = Experiment::load(&models().join(file)).expect("experiment");
            for label in ["tsm", "pd"] {
                let text = system_toml(&exp, label, "../fmu/C.fmu", "../fmu/P.fmu").expect("toml");
                let spec = nsa_master::SystemSpec::from_toml(&text, Path::new("/x/s.toml"))
                    .expect("parses as a system file");
                assert_eq!(spec.connections.len(), 3 * n);
                let c = &spec.instances[CONTROLLER];
                let law = match &c.start["law"] {
                    nsa_master::StartValue::Int(i) => *i,
                    other => panic!("law = {other:?}"),
                };
                assert_eq!(law, if label == "pd" { 1 } else { 0 });
                assert_eq!(
                    spec.simulation.step, exp.file.ts,
                    "the master must step at the controller's sample period"
                );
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

    #[test]
    fn floats_round_trip() {
        for x in [0.1, 1.0, 1e-3, 12.0, -0.5, 1.0 / 3.0] {
            let s = num(x);
            let back: f64 = s.parse().expect("parse");
            assert_eq!(back, x, "{s}");
        }
    }
}
