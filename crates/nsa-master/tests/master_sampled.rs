//! Gauss–Seidel on our sampled controller + plant FMUs (the system files in models/): the
//! controller steps first (its `tau_m` outputs are sampled: discrete, depending directly on the
//! encoder inputs, see `graph`), so the run equals the monolithic loop of nsa-experiment
//! `y_k = plant(t_k); u_k = C(y_k); plant.advance(h, u_k)` to 1e-9 relative, and is bitwise
//! equal to the Jacobi run (2 s horizon each).

use nsa_experiment::Experiment;
use nsa_master::{Algorithm, RunOptions, SystemSpec};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Builds the two FMU libraries (`cargo build --release -p nsa-controller-fmu -p
/// nsa-plant-fmu`) and packages them into `dir`.
fn package(dir: &Path) {
    let release = nsa_fmi2_testing::build_release(&["nsa-controller-fmu", "nsa-plant-fmu"]);
    for lib in ["libnsa_controller_fmu.so", "libnsa_plant_fmu.so"] {
        nsa_fmi2::export::package::package_library(&release.join(lib), dir)
            .unwrap_or_else(|e| panic!("packaging {lib}: {e}"));
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-6)
}

fn spec(system: &str, fmus: &Path, alg: Algorithm) -> SystemSpec {
    let path = root().join("models").join(format!("{system}.system.toml"));
    let mut spec = SystemSpec::load(&path).expect("system file");
    for inst in spec.instances.values_mut() {
        let file = inst.fmu.file_name().expect("fmu file name").to_owned();
        inst.fmu = fmus.join(file);
    }
    spec.simulation.stop = 2.0;
    spec.simulation.output_interval = None; // every step
    spec.simulation.algorithm = alg;
    spec
}

#[test]
fn gauss_seidel_on_the_sampled_controller_equals_the_monolithic_loop() {
    let fmus = tempfile::tempdir().expect("tempdir");
    package(fmus.path());
    let cases = [
        ("single-joint-tsm", "single-joint-sine", "tsm", 1),
        ("single-joint-pd", "single-joint-sine", "pd", 1),
        ("robot-circle-tsm", "robot-circle", "tsm", 3),
    ];
    let opts = RunOptions {
        keep_traces: true,
        ..Default::default()
    };
    for (system, experiment, label, n) in cases {
        // The stepping order: the controller first, whatever the file order.
        let gs = spec(system, fmus.path(), Algorithm::GaussSeidel);
        let checked = nsa_master::check::check(&gs, &[]).expect("check");
        let order: Vec<&str> = nsa_master::graph::gauss_seidel_order(&checked)
            .into_iter()
            .map(|i| checked.instances[i].name.as_str())
            .collect();
        assert_eq!(order, ["controller", "plant"], "{system}");

        let r = nsa_master::run_spec(gs, &opts, &mut |_| {}).expect("Gauss–Seidel run");
        let jac = nsa_master::run_spec(
            spec(system, fmus.path(), Algorithm::Jacobi),
            &opts,
            &mut |_| {},
        )
        .expect("Jacobi run");
        let exp = Experiment::load(&root().join("models").join(format!("{experiment}.toml")))
            .expect("experiment");
        let law = exp.law(label).expect("law");
        let mono = exp.run(label, law, true).expect("monolithic run");
        let tr = mono.traces.expect("traces");
        let k_max = r.traces.time.len();
        assert_eq!(k_max, 2001, "{system}");
        let mut worst = 0.0f64;
        for j in 0..n {
            let col = |res: &nsa_master::RunResult, v: &str| -> Vec<f64> {
                res.traces
                    .column(&format!("{v}[{}]", j + 1))
                    .unwrap_or_else(|| panic!("{system}: {v}[{}] not recorded", j + 1))
            };
            for v in [
                "controller.tau_m",
                "plant.q_l",
                "controller.e",
                "controller.s",
            ] {
                assert_eq!(
                    col(&r, v),
                    col(&jac, v),
                    "{system}: {v}[{}] GS vs Jacobi",
                    j + 1
                );
            }
            let (tau, q, e, s) = (
                col(&r, "controller.tau_m"),
                col(&r, "plant.q_l"),
                col(&r, "controller.e"),
                col(&r, "controller.s"),
            );
            for k in 0..k_max {
                assert_eq!(r.traces.time[k], tr.t[k], "{system}: time {k}");
                for (what, a, b) in [
                    ("q", q[k], tr.q[k][j]),
                    ("e", e[k], tr.e[k][j]),
                    ("s", s[k], tr.s[k][j]),
                    ("tau_m", tau[k], tr.tau_m[k][j]),
                ] {
                    assert!(
                        close(a, b),
                        "{system}: {what}[{}] at t = {}: Gauss–Seidel {a:e}, monolithic {b:e}",
                        j + 1,
                        tr.t[k]
                    );
                    worst = worst.max((a - b).abs());
                }
            }
        }
        // The run moves and tracks (the diverging order gave |e| in the hundreds of rad).
        let q1 = r.traces.column("plant.q_l[1]").expect("q");
        assert!(q1.iter().any(|q| q.abs() > 0.05), "{system}: no motion");
        let e1 = r.traces.column("controller.e[1]").expect("e");
        assert!(e1.iter().all(|e| e.abs() < 0.5), "{system}: |e| too large");
        eprintln!("{system}: Gauss–Seidel, 2000 steps, largest |co-sim - monolithic| = {worst:e}");
    }
}
