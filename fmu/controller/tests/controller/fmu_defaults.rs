//! The FMU defaults run the paper: with no start value set, the two FMUs coupled
//! at T_s are the monolithic single-joint experiment (models/single-joint-sine.toml,
//! controller `tsm`), bitwise, over its full 12 s. And the plant's non-idealities can be
//! switched off through start values alone: friction, hysteresis and encoder
//! noise at 0 give, bitwise, the monolithic loop with those switched off in its plant model.
//! With the robot configuration set, the defaults still form a stable tracking loop.

use crate::fmu_support::*;
use nsa_experiment::Experiment;
use nsa_plant::PlantParams;

/// (u, q) of joints 1..n at every sample of the monolithic run of controller `label`, as bits.
fn monolithic(exp: &Experiment, label: &str, steps: usize) -> Vec<Vec<u64>> {
    let law = exp.law(label).expect("law");
    let run = exp.run(label, law, true).expect("monolithic run");
    assert!(run.metrics.failure.is_none(), "{:?}", run.metrics.failure);
    let tr = run.traces.expect("traces");
    let n = exp.n_joints();
    (0..steps)
        .map(|k| {
            let u = tr.tau_m[k][..n].iter();
            let q = tr.q[k][..n].iter();
            u.chain(q).map(|x| x.to_bits()).collect()
        })
        .collect()
}

/// Steps an initialized pair `steps` times from t0 at h = T_s (Jacobi, y before u).
fn coupled(c: &Inst, p: &Inst, n: usize, t0: f64, ts: f64, steps: usize) -> Vec<Vec<u64>> {
    (0..steps)
        .map(|k| master_step(c, p, n, t0 + k as f64 * ts, ts))
        .collect()
}

fn first_difference(a: &[Vec<u64>], b: &[Vec<u64>]) -> Option<usize> {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).position(|(x, y)| x != y)
}

#[test]
fn with_no_start_values_the_fmus_run_the_single_joint_experiment_bitwise() {
    let exp = experiment("single-joint-sine");
    let steps = exp.n_samples();
    assert_eq!(steps, 12_000);
    let c = Inst::new(controller(), "controller");
    let p = Inst::new(plant(), "plant");
    for i in [&c, &p] {
        i.setup(0.0);
        i.enter();
        i.exit();
    }
    let ours = coupled(&c, &p, 1, 0.0, 1e-3, steps);
    let mono = monolithic(&exp, "tsm", steps);
    assert_eq!(first_difference(&ours, &mono), None);
}

/// The plant model with friction, hysteresis and encoder noise switched off.
fn ideal(p: &PlantParams) -> PlantParams {
    use nsa_plant::friction::Friction;
    let off = |f: &mut Friction| {
        f.coulomb = 0.0;
        f.static_level = 0.0;
        f.viscous = 0.0;
    };
    let mut p = *p;
    match &mut p {
        PlantParams::SingleJoint(r) => {
            off(&mut r.joint.motor.friction);
            off(&mut r.joint.link_friction);
            r.joint.hysteresis.k_h = 0.0;
            r.joint.encoder.noise_counts = 0.0;
        }
        PlantParams::Robot3dof(r) => {
            for j in [&mut r.joint1, &mut r.joint2] {
                off(&mut j.motor.friction);
                off(&mut j.link_friction);
                j.hysteresis.k_h = 0.0;
                j.encoder.noise_counts = 0.0;
            }
            off(&mut r.joint3.motor.friction);
            off(&mut r.joint3.link_friction);
            r.joint3.encoder.noise_counts = 0.0;
        }
    }
    p
}

#[test]
fn non_idealities_switched_off_by_start_values_match_the_monolithic_ablation_bitwise() {
    for (name, horizon) in [("single-joint-sine", 12.0), ("robot-circle", 2.0)] {
        let exp = experiment(name);
        let ablated =
            Experiment::from_parts(exp.file.clone(), exp.path.clone(), ideal(&exp.nominal))
                .expect("ablated experiment");
        let n = exp.n_joints();
        let steps = (horizon / exp.file.ts).round() as usize;
        let (c, p) = (
            Inst::new(controller(), "controller"),
            Inst::new(plant(), "plant"),
        );
        configure(&c, &p, &exp, "tsm");
        for j in 1..=n {
            for v in [
                "motor_friction_coulomb",
                "motor_friction_static",
                "motor_friction_viscous",
                "link_friction_coulomb",
                "link_friction_static",
                "link_friction_viscous",
                "encoder_noise_counts",
            ] {
                p.set(&format!("{v}[{j}]"), 0.0);
            }
        }
        for j in 1..=n.min(2) {
            p.set(&format!("hysteresis_k_h[{j}]"), 0.0);
        }
        for i in [&c, &p] {
            i.setup(exp.file.t0);
            i.enter();
            i.exit();
        }
        let ours = coupled(&c, &p, n, exp.file.t0, exp.file.ts, steps);
        let mono = monolithic(&ablated, "tsm", steps);
        assert_eq!(first_difference(&ours, &mono), None, "{name}");
        // The ablation is not the experiment: the switched-off effects did act there.
        let full = monolithic(&exp, "tsm", steps);
        assert!(
            first_difference(&full, &mono).is_some(),
            "{name}: ablation changed nothing"
        );
    }
}

#[test]
fn robot_defaults_give_a_stable_tracking_loop() {
    // TSM: small steady error; PD (default gains, not tuned): bounded, no divergence. Joint 1
    // and the inner loop have the rig experiment's values (the defaults run that experiment),
    // which on the robot leave about 1.3e-2 rad after 2 s, as the book says
    // (docs/src/reference/fmu-variables.md, "Defaults run the paper").
    for (law, bound) in [(0, 2e-2), (1, 0.2)] {
        let c = Inst::new(controller(), "c");
        let p = Inst::new(plant(), "p");
        for i in [&c, &p] {
            i.set_int("configuration", 1);
        }
        c.set_int("law", law);
        for i in [&c, &p] {
            i.setup(0.0);
            i.enter();
            i.exit();
        }
        let n = 3;
        let e = c.vrs(&names("e", n));
        let ts = 1e-3;
        let (mut worst, mut late) = (0.0f64, 0.0f64);
        for k in 0..3000 {
            let t = k as f64 * ts;
            master_step(&c, &p, n, t, ts);
            for x in c.get_reals(&e) {
                worst = worst.max(x.abs());
                if t > 2.0 {
                    late = late.max(x.abs());
                }
            }
        }
        eprintln!("law {law}: max |e| {worst:.3e}, after 2 s {late:.3e}");
        assert!(worst < 0.5, "law {law}: |e| reached {worst}");
        assert!(late < bound, "law {law}: |e| = {late} after 2 s");
    }
}
