//! The coupled pair NsaController + NsaRobot, stepped by a small master at the controller's
//! sample rate, reproduces the monolithic experiment of nsa-experiment (`Experiment::run`):
//! same torque commands, same link motion, same diagnostics, to 1e-9 relative, for TSM and PD
//! on every experiment file in models/ whose plant the FMUs carry (2 s horizon).

mod fmu_support;

use fmu_support::*;
use nsa_control::{OuterLawSpec, ReachingLaw, ReferenceSpec, TsmMode};
use nsa_experiment::Experiment;
use nsa_plant::PlantParams;

const HORIZON: f64 = 2.0;

/// Sets the controller FMU's parameters from an experiment and one of its controllers.
fn configure_controller(c: &Inst, exp: &Experiment, law: &OuterLawSpec) {
    let n = exp.n_joints();
    c.set_int(
        "configuration",
        if matches!(exp.nominal, PlantParams::SingleJoint(_)) {
            0
        } else {
            1
        },
    );
    c.set("Ts", exp.file.ts);
    match law {
        OuterLawSpec::Tsm {
            joints,
            mode,
            reaching,
        } => {
            c.set_int("law", if *mode == TsmMode::PaperLiteral { 2 } else { 0 });
            c.set_int(
                "reaching",
                if *reaching == ReachingLaw::Power {
                    1
                } else {
                    0
                },
            );
            for (j, p) in joints.iter().enumerate() {
                let k = j + 1;
                for (name, v) in [
                    ("alpha", p.alpha),
                    ("beta", p.beta),
                    ("chi", p.chi),
                    ("gamma", p.gamma),
                    ("alpha_t", p.alpha_t),
                    ("beta_t", p.beta_t),
                    ("rho", p.rho),
                    ("delta", p.delta),
                ] {
                    c.set(&format!("{name}[{k}]"), v);
                }
            }
        }
        OuterLawSpec::Pd { joints } => {
            c.set_int("law", 1);
            for (j, g) in joints.iter().enumerate() {
                c.set(&format!("kp[{}]", j + 1), g.kp);
                c.set(&format!("kd[{}]", j + 1), g.kd);
            }
        }
    }
    let f = &exp.file;
    c.set("inner_bandwidth", f.inner.bandwidth);
    c.set("inner_damping_ratio", f.inner.damping_ratio);
    c.set("deflection_rate_cutoff", f.inner.deflection_rate_cutoff_hz);
    c.set("link_velocity_cutoff", f.estimator.link_cutoff_hz);
    c.set("motor_velocity_cutoff", f.estimator.motor_cutoff_hz);
    match &f.reference {
        ReferenceSpec::JointSine {
            amplitude,
            omega,
            phase,
            offset,
        } => {
            c.set_int("reference", 0);
            for j in 0..n {
                let k = j + 1;
                c.set(&format!("ref_amplitude[{k}]"), amplitude[j]);
                c.set(&format!("ref_omega[{k}]"), omega[j]);
                c.set(
                    &format!("ref_phase[{k}]"),
                    phase.get(j).copied().unwrap_or(0.0),
                );
                c.set(
                    &format!("ref_offset[{k}]"),
                    offset.get(j).copied().unwrap_or(0.0),
                );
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
            c.set_int("reference", 1);
            for j in 0..3 {
                let k = j + 1;
                c.set(&format!("circle_centre[{k}]"), centre[j]);
                c.set(&format!("circle_u[{k}]"), u[j]);
                c.set(&format!("circle_v[{k}]"), v[j]);
            }
            c.set("circle_radius", *radius);
            c.set("circle_period", *period);
            c.set("circle_start_angle", *start_angle);
            c.set("circle_ramp_time", *ramp_time);
        }
    }
}

/// Sets the plant FMU's parameters from an experiment.
fn configure_plant(p: &Inst, exp: &Experiment) {
    p.set_int(
        "configuration",
        if matches!(exp.nominal, PlantParams::SingleJoint(_)) {
            0
        } else {
            1
        },
    );
    let q0 = exp
        .reference
        .sample(exp.file.t0)
        .expect("reference at t0")
        .q;
    for (j, q) in q0.iter().enumerate().take(exp.n_joints()) {
        p.set(&format!("q0[{}]", j + 1), *q);
    }
    let m = exp.file.mismatch;
    p.set("mismatch_link_inertia", m.link_inertia);
    p.set("mismatch_link_damping", m.link_damping);
    p.set("mismatch_stiffness", m.stiffness);
    p.set("mismatch_motor_inertia", m.motor_inertia);
}

fn names(prefix: &str, n: usize) -> Vec<String> {
    (1..=n).map(|j| format!("{prefix}[{j}]")).collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-6)
}

/// Runs one controller of `exp` both ways and compares sample by sample.
fn compare(exp: &Experiment, label: &str) -> usize {
    let entry = exp
        .file
        .controllers
        .iter()
        .find(|c| c.name == label)
        .unwrap_or_else(|| panic!("{}: no controller {label}", exp.file.name));
    let law = exp.law(label).unwrap();
    let mono = exp.run(label, law, true).unwrap();
    assert!(
        mono.metrics.failure.is_none(),
        "{label}: {:?}",
        mono.metrics.failure
    );
    let tr = mono.traces.unwrap();

    let n = exp.n_joints();
    let (t0, ts) = (exp.file.t0, exp.file.ts);
    let c = Inst::new(controller(), "controller");
    let p = Inst::new(plant(), "plant");
    configure_controller(&c, exp, &entry.law);
    configure_plant(&p, exp);
    for i in [&c, &p] {
        i.setup(t0);
        i.enter();
        i.exit();
    }
    let (enc_l, enc_m) = (p.vrs(&names("enc_l", n)), p.vrs(&names("enc_m", n)));
    let q_l = p.vrs(&names("q_l", n));
    let (c_enc_l, c_enc_m) = (c.vrs(&names("enc_l", n)), c.vrs(&names("enc_m", n)));
    let tau_c = c.vrs(&names("tau_m", n));
    let (e_c, s_c) = (c.vrs(&names("e", n)), c.vrs(&names("s", n)));
    let (tau_p, ext_p) = (p.vrs(&names("tau_m", n)), p.vrs(&names("tau_ext", n)));

    let steps = ((HORIZON / ts).round() as usize).min(tr.t.len());
    let mut worst = 0.0f64;
    for k in 0..steps {
        let t = t0 + k as f64 * ts;
        assert_eq!(t, tr.t[k]);
        // Master: y(t_k) from the plant into the controller, u(t_k) back into the plant.
        let yl = p.get_reals(&enc_l);
        let ym = p.get_reals(&enc_m);
        let q = p.get_reals(&q_l);
        p.ok(c.set_reals(&c_enc_l, &yl), "set enc_l");
        p.ok(c.set_reals(&c_enc_m, &ym), "set enc_m");
        let u = c.get_reals(&tau_c);
        let e = c.get_reals(&e_c);
        let s = c.get_reals(&s_c);
        p.ok(p.set_reals(&tau_p, &u), "set tau_m");
        p.ok(p.set_reals(&ext_p, &exp.disturbance(t)[..n]), "set tau_ext");
        for j in 0..n {
            for (what, a, b) in [
                ("tau_m", u[j], tr.tau_m[k][j]),
                ("q", q[j], tr.q[k][j]),
                ("e", e[j], tr.e[k][j]),
                ("s", s[j], tr.s[k][j]),
            ] {
                assert!(
                    close(a, b),
                    "{} {label}: {what}[{}] at t = {t}: co-simulation {a:e}, monolithic {b:e}",
                    exp.file.name,
                    j + 1
                );
                worst = worst.max((a - b).abs());
            }
        }
        c.ok(c.step(t, ts), "controller step");
        p.ok(p.step(t, ts), "plant step");
    }
    eprintln!(
        "{} {label}: {steps} samples, largest |co-sim - monolithic| = {worst:e}",
        exp.file.name
    );
    steps
}

/// Experiment files in models/ whose plant file is one the FMUs compile in.
fn experiments() -> Vec<Experiment> {
    let dir = workspace_root().join("models");
    let mut out = Vec::new();
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let is_experiment = text.contains("[[controllers]]");
        let ours = text.contains("plant = \"nsa-joint.toml\"")
            || text.contains("plant = \"robot-3dof.toml\"");
        if is_experiment && ours {
            out.push(Experiment::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display())));
        }
    }
    assert!(!out.is_empty(), "no experiment files in {}", dir.display());
    out
}

#[test]
fn coupled_fmus_reproduce_the_monolithic_experiments() {
    for exp in experiments() {
        for label in ["tsm", "pd"] {
            if exp.file.controllers.iter().any(|c| c.name == label) {
                assert!(compare(&exp, label) > 1000);
            }
        }
    }
}
