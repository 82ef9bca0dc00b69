//! The coupled pair NsaController + NsaRobot, stepped by a small master at the controller's
//! sample rate, reproduces the monolithic experiment of nsa-experiment (`Experiment::run`):
//! same torque commands, same link motion, same diagnostics, to 1e-9 relative, for TSM and PD
//! on every experiment file in models/ whose plant the FMUs carry (2 s horizon).

use crate::fmu_support::*;
use nsa_experiment::Experiment;

const HORIZON: f64 = 2.0;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-6)
}

/// Runs one controller of `exp` both ways and compares sample by sample.
fn compare(exp: &Experiment, label: &str) -> usize {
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
    configure(&c, &p, exp, label);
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
        for label in ["tsm", "pd-cascade", "pd-paper"] {
            if exp.file.controllers.iter().any(|c| c.name == label) {
                assert!(compare(&exp, label) > 1000);
            }
        }
    }
}

/// How a master computes its communication points and steps.
#[derive(Clone, Copy, Debug)]
enum TimeArithmetic {
    /// t_k = t0 + k·h, step h (nsa-master).
    Multiplied,
    /// t_{k+1} = t_k + h, step h (OMSimulator: t = 11.999999999998789 after 12 000 steps).
    Accumulated,
    /// t_k = t0 + k·h, step t_{k+1} − t_k (FMPy).
    Differenced,
}

/// The bits of (u, q) at every sample of controller `label` of `exp` over `horizon`, with
/// the master's time computed as `arith` says.
fn run_with(exp: &Experiment, label: &str, horizon: f64, arith: TimeArithmetic) -> Vec<Vec<u64>> {
    let (c, p) = pair(exp, label, &format!("{arith:?}"));
    let n = exp.n_joints();
    let (t0, ts) = (exp.file.t0, exp.file.ts);
    let steps = (horizon / ts).round() as usize;
    let mut t_acc = t0;
    let mut out = Vec::with_capacity(steps);
    for k in 0..steps {
        let grid = |k: usize| t0 + k as f64 * ts;
        let (t, h) = match arith {
            TimeArithmetic::Multiplied => (grid(k), ts),
            TimeArithmetic::Accumulated => (t_acc, ts),
            TimeArithmetic::Differenced => (grid(k), grid(k + 1) - grid(k)),
        };
        out.push(master_step(&c, &p, n, t, h));
        t_acc += ts;
    }
    out
}

/// The closed loop does not depend on the importer's time arithmetic: the encoder noise is
/// indexed by the noise period, not hashed from the bits of the time, and the plant snaps
/// steps and times that are whole nanoseconds to within 10 ps. It once did: an accumulated
/// time grid gave other encoder counts and a loop a few 1e-5 rad away.
#[test]
fn results_do_not_depend_on_the_masters_time_arithmetic() {
    for (name, horizon) in [("single-joint-sine", 12.0), ("robot-circle", 4.0)] {
        let exp = experiment(name);
        let reference = run_with(&exp, "tsm", horizon, TimeArithmetic::Multiplied);
        for arith in [TimeArithmetic::Accumulated, TimeArithmetic::Differenced] {
            let other = run_with(&exp, "tsm", horizon, arith);
            let first = reference.iter().zip(&other).position(|(a, b)| a != b);
            assert_eq!(
                first, None,
                "{name}: {arith:?} time differs from t0 + k·h from sample {first:?} on"
            );
        }
    }
}
