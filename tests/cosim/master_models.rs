//! The system files in models/ (*.system.toml) are exactly what the generator writes from the
//! experiment files; run by nsa-master on the packaged FMUs (`nsa-cosim fmu`), they reproduce
//! the monolithic experiments of nsa-experiment sample by sample to 1e-9 relative, with Jacobi
//! and with Gauss–Seidel (2 s horizon); and the CLI reports bad systems with a non-zero exit.

use nsa_experiment::Experiment;
use nsa_fmi2_testing::fixture::LinearFmu;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn cli() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
}

/// Packages both FMUs into a fresh directory with the CLI.
fn package(dir: &Path) {
    let out = cli()
        .args(["fmu", "--out"])
        .arg(dir)
        .output()
        .expect("run nsa-cosim fmu");
    assert!(
        out.status.success(),
        "nsa-cosim fmu failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-6)
}

/// A recorded column of joint `j` (0-based) of a co-simulation.
fn column(name: &str, r: &nsa_master::RunResult, var: &str, j: usize) -> Vec<f64> {
    r.traces
        .column(&format!("{var}[{}]", j + 1))
        .unwrap_or_else(|| panic!("{name}: {var}[{}] not recorded", j + 1))
}

/// Compares a co-simulation with the monolithic traces sample by sample: time, and q, e, s,
/// τ_m of each of the `n` joints, each to 1e-9 relative (asserted). Returns the largest
/// |difference| and how many of the compared values were bitwise equal, out of how many.
fn compare_with_monolithic(
    name: &str,
    r: &nsa_master::RunResult,
    tr: &nsa_experiment::Traces,
    n: usize,
    k_max: usize,
) -> (f64, usize, usize) {
    let (mut worst, mut bitwise, mut total) = (0.0f64, 0usize, 0usize);
    for j in 0..n {
        let col = |v: &str| column(name, r, v, j);
        let (tau, q, e, s) = (
            col("controller.tau_m"),
            col("plant.q_l"),
            col("controller.e"),
            col("controller.s"),
        );
        for k in 0..k_max {
            let t = tr.t[k];
            assert_eq!(r.traces.time[k], t, "{name}: time {k}");
            for (what, a, b) in [
                ("q", q[k], tr.q[k][j]),
                ("e", e[k], tr.e[k][j]),
                ("s", s[k], tr.s[k][j]),
                ("tau_m", tau[k], tr.tau_m[k][j]),
            ] {
                assert!(
                    close(a, b),
                    "{name}: {what}[{}] at t = {t}: co-simulation {a:e}, monolithic {b:e}",
                    j + 1
                );
                worst = worst.max((a - b).abs());
                total += 1;
                bitwise += usize::from(a.to_bits() == b.to_bits());
            }
        }
    }
    (worst, bitwise, total)
}

/// Both fixed-step algorithms: Jacobi, and Gauss–Seidel, whose order steps the sampled
/// controller first (its `tau_m` outputs are discrete and depend directly on the encoder
/// inputs, see nsa_master::graph), so that it too equals the monolithic loop — and is bitwise
/// equal to the Jacobi run.
#[test]
fn system_files_reproduce_the_monolithic_experiments() {
    use nsa_master::Algorithm;
    let fmus = tempfile::tempdir().expect("tempdir");
    package(fmus.path());
    let cases = [
        ("single-joint-tsm", "single-joint-sine", "tsm", 1),
        (
            "single-joint-pd-cascade",
            "single-joint-sine",
            "pd-cascade",
            1,
        ),
        ("single-joint-pd-paper", "single-joint-sine", "pd-paper", 1),
        ("robot-circle-tsm", "robot-circle", "tsm", 3),
        ("robot-circle-pd-cascade", "robot-circle", "pd-cascade", 3),
        ("robot-circle-pd-paper", "robot-circle", "pd-paper", 3),
    ];
    let opts = nsa_master::RunOptions {
        keep_traces: true,
        ..Default::default()
    };
    let spec = |system: &str, alg: Algorithm| {
        let path = root().join("models").join(format!("{system}.system.toml"));
        let mut spec = nsa_master::SystemSpec::load(&path).expect("system file");
        for (name, inst) in spec.instances.iter_mut() {
            let file = inst.fmu.file_name().expect("fmu file name").to_owned();
            assert!(
                file == "NsaController.fmu" || file == "NsaRobot.fmu",
                "{system}: {name}"
            );
            inst.fmu = fmus.path().join(file);
        }
        spec.simulation.stop = 2.0;
        spec.simulation.output_interval = None; // every step
        spec.simulation.algorithm = alg;
        spec
    };
    for (system, experiment, label, n) in cases {
        let exp = Experiment::load(&root().join("models").join(format!("{experiment}.toml")))
            .expect("experiment");
        let law = exp.law(label).expect("law");
        let mono = exp.run(label, law, true).expect("monolithic run");
        let tr = mono.traces.expect("traces");

        // The Gauss–Seidel stepping order: the controller first, whatever the file order.
        let gs = spec(system, Algorithm::GaussSeidel);
        let checked = nsa_master::check::check(&gs).expect("check");
        let order: Vec<&str> = nsa_master::graph::gauss_seidel_order(&checked)
            .into_iter()
            .map(|i| checked.instances[i].name.as_str())
            .collect();
        assert_eq!(order, ["controller", "plant"], "{system}");

        let jac = nsa_master::run_spec(spec(system, Algorithm::Jacobi), &opts, &mut |_| {})
            .expect("Jacobi co-simulation");
        let gs = nsa_master::run_spec(gs, &opts, &mut |_| {}).expect("Gauss–Seidel co-simulation");
        for (alg, r) in [("Jacobi", &jac), ("Gauss–Seidel", &gs)] {
            let k_max = r.traces.time.len();
            assert_eq!(k_max, 2001, "{system} ({alg})");
            let name = format!("{system} ({alg})");
            let (worst, _, _) = compare_with_monolithic(&name, r, &tr, n, k_max);
            eprintln!("{name}: 2000 steps, largest |co-sim - monolithic| = {worst:e}");
        }
        for j in 0..n {
            for v in [
                "controller.tau_m",
                "plant.q_l",
                "controller.e",
                "controller.s",
            ] {
                assert_eq!(
                    column(system, &gs, v, j),
                    column(system, &jac, v, j),
                    "{system}: {v}[{}] Gauss–Seidel vs Jacobi",
                    j + 1
                );
            }
        }
        // The run moves and tracks (the former Gauss–Seidel order gave |e| in the hundreds).
        let q1 = gs.traces.column("plant.q_l[1]").expect("q");
        assert!(q1.iter().any(|q| q.abs() > 0.05), "{system}: no motion");
        let e1 = gs.traces.column("controller.e[1]").expect("e");
        assert!(e1.iter().all(|e| e.abs() < 0.5), "{system}: |e| too large");
    }
}

/// An experiment with a disturbance, written by the generator (the disturbance as master
/// sources on `plant.tau_ext[i]`) and co-simulated through the FMUs, equals the monolithic
/// run that applies `Experiment::disturbance(t_k)`: bitwise, as the master evaluates the
/// same formula at the same t_k (checked at 1e-9 relative, bitwise counted and required).
#[test]
fn a_disturbed_experiment_through_the_fmus_equals_the_monolithic_run() {
    use nsa_experiment::system_file::{system_file_with, SystemFileOptions, SystemOverrides};
    let fmus = tempfile::tempdir().expect("tempdir");
    package(fmus.path());
    let cases = [
        // (experiment, controller, joints, duration, bias, amplitude, frequency)
        (
            "single-joint-sine",
            "tsm",
            1,
            2.0,
            vec![0.02],
            vec![0.05],
            vec![0.5],
        ),
        (
            "robot-circle",
            "pd-paper",
            3,
            1.0,
            vec![0.0, -0.3, 1.5],
            vec![0.4, 0.0, 2.0],
            vec![1.5, 0.0, 0.7],
        ),
    ];
    for (experiment, label, n, duration, bias, amplitude, frequency_hz) in cases {
        let mut exp = Experiment::load(&root().join("models").join(format!("{experiment}.toml")))
            .expect("experiment");
        let undisturbed = exp
            .run(label, exp.law(label).expect("law"), true)
            .expect("undisturbed run")
            .traces
            .expect("traces");
        exp.file.disturbance = Some(nsa_experiment::Disturbance {
            bias,
            amplitude,
            frequency_hz,
        });
        exp.file.duration = duration;
        let mono = exp
            .run(label, exp.law(label).expect("law"), true)
            .expect("monolithic run");
        assert!(mono.metrics.failure.is_none(), "{:?}", mono.metrics.failure);
        let tr = mono.traces.expect("traces");

        let fmu = |f: &str| fmus.path().join(f).to_string_lossy().into_owned();
        let opts = SystemFileOptions {
            controller_fmu: fmu("NsaController.fmu"),
            plant_fmu: fmu("NsaRobot.fmu"),
            header: vec![],
            output_interval: None,
        };
        let mut record = Vec::new();
        for j in 1..=n {
            for v in ["controller.tau_m", "controller.e", "controller.s"] {
                record.push(format!("{v}[{j}]"));
            }
            for v in ["plant.q_l", "plant.tau_ext"] {
                record.push(format!("{v}[{j}]"));
            }
        }
        let over = SystemOverrides {
            record: Some(record),
            ..Default::default()
        };
        let text = system_file_with(&exp, label, &opts, &over).expect("system file");
        assert!(text.contains("sources = ["), "{text}");
        let path = fmus
            .path()
            .join(format!("{experiment}-{label}.system.toml"));
        std::fs::write(&path, &text).expect("write");
        let run_opts = nsa_master::RunOptions {
            keep_traces: true,
            ..Default::default()
        };
        let r = nsa_master::run_file(&path, &run_opts, &mut |_| {}).expect("co-simulation");
        let k_max = r.traces.time.len();
        assert_eq!(k_max, tr.t.len() + 1, "{experiment}: N + 1 points");
        let (worst, bitwise, total) = compare_with_monolithic(experiment, &r, &tr, n, tr.t.len());
        let mut moved = 0.0f64;
        for j in 0..n {
            let d = column(experiment, &r, "plant.tau_ext", j);
            for (k, &t) in tr.t.iter().enumerate() {
                // The input the plant steps on from t_k is the monolithic disturbance at t_k.
                assert_eq!(
                    d[k].to_bits(),
                    exp.disturbance(t)[j].to_bits(),
                    "{experiment}: tau_ext[{}] at t = {t}",
                    j + 1
                );
                moved = moved.max((tr.q[k][j] - undisturbed.q[k][j]).abs());
            }
        }
        // The disturbance changed the run (so the equality above is not the undisturbed one).
        assert!(
            moved > 1e-5,
            "{experiment}: disturbance has no effect ({moved:e})"
        );
        assert_eq!(
            bitwise, total,
            "{experiment}: {bitwise} of {total} values bitwise equal, largest |diff| {worst:e}"
        );
        eprintln!(
            "{experiment}-{label} with disturbance: {} steps, bitwise equal to the monolithic run, \
             largest effect of the disturbance on q: {moved:e}",
            tr.t.len()
        );
    }
}

/// The committed models/*.system.toml are exactly what the generator
/// (`nsa_experiment::system_file::model_system_files`, also behind `nsa-cosim experiment FILE
/// --write-systems models/`) writes from the experiment files now: no file drifts from its
/// experiment, none is missing, none is stale.
#[test]
fn committed_system_files_are_what_the_generator_writes() {
    let models = root().join("models");
    let mut expected = std::collections::BTreeSet::new();
    for experiment in ["single-joint-sine", "robot-circle"] {
        let exp = Experiment::load(&models.join(format!("{experiment}.toml"))).expect("experiment");
        let files = nsa_experiment::system_file::model_system_files(&exp).expect("generator");
        assert_eq!(files.len(), 3, "{experiment}: tsm, pd-cascade and pd-paper");
        for f in files {
            let path = models.join(&f.file_name);
            let committed = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            if committed != f.text {
                let line = committed
                    .lines()
                    .zip(f.text.lines())
                    .position(|(a, b)| a != b)
                    .unwrap_or(committed.lines().count().min(f.text.lines().count()));
                panic!(
                    "{} differs from what the generator writes (first at line {}); regenerate \
                     with `cargo run --release -- experiment models/{experiment}.toml \
                     --write-systems models/`",
                    path.display(),
                    line + 1
                );
            }
            expected.insert(f.file_name);
        }
    }
    let committed: std::collections::BTreeSet<String> = std::fs::read_dir(&models)
        .expect("models/")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".system.toml"))
        .collect();
    assert_eq!(
        committed, expected,
        "models/*.system.toml not written by the generator"
    );
}

/// `--write-systems DIR` writes exactly the generator's files (what regenerates models/).
#[test]
fn cli_write_systems_writes_the_generator_output() {
    let dir = tempfile::tempdir().expect("tempdir");
    let exp_path = root().join("models/robot-circle.toml");
    let out = cli()
        .arg("experiment")
        .arg(&exp_path)
        .arg("--write-systems")
        .arg(dir.path())
        .output()
        .expect("run nsa-cosim experiment");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let exp = Experiment::load(&exp_path).expect("experiment");
    let files = nsa_experiment::system_file::model_system_files(&exp).expect("generator");
    let mut written: Vec<String> = std::fs::read_dir(dir.path())
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    let mut names: Vec<String> = files.iter().map(|f| f.file_name.clone()).collect();
    names.sort();
    assert_eq!(
        written, names,
        "no temporary file left, nothing else written"
    );
    for f in &files {
        let text = std::fs::read_to_string(dir.path().join(&f.file_name)).expect("read");
        assert_eq!(text, f.text, "{}", f.file_name);
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(stdout.lines().count(), files.len(), "{stdout}");

    // A directory that cannot be created is an error naming it, not a panic.
    let blocker = dir.path().join("a-file");
    std::fs::write(&blocker, "x").expect("write");
    let out = cli()
        .arg("experiment")
        .arg(&exp_path)
        .arg("--write-systems")
        .arg(blocker.join("sub"))
        .output()
        .expect("run nsa-cosim experiment");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("a-file"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

fn run_cosim(args: &[&str], tmp: &Path) -> std::process::Output {
    cli()
        .arg("cosim")
        .args(args)
        .env("TMPDIR", tmp)
        .env("NSA_FMU_CACHE", "off") // these tests check the uncached temporary unpack
        .output()
        .expect("run nsa-cosim cosim")
}

#[test]
fn cli_reports_guid_mismatch_and_leaves_no_temp_dir() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = LinearFmu::integrator("Guid");
    let so = dir.path().join("Guid.so");
    nsa_fmi2_testing::fixture::compile(dir.path(), &spec.guid, false, &so).expect("compile");
    let xml = spec
        .model_description()
        .replace("{Guid-0001}", "{another-guid}");
    let fmu = dir.path().join("guid.fmu");
    nsa_fmi2_testing::fixture::write_fmu(
        &fmu,
        &[
            ("modelDescription.xml", xml.into_bytes()),
            (
                "binaries/linux64/Guid.so",
                std::fs::read(&so).expect("read so"),
            ),
        ],
    )
    .expect("zip");
    let sys = dir.path().join("s.toml");
    std::fs::write(
        &sys,
        "[instances.g]\nfmu = \"guid.fmu\"\n[simulation]\nstop = 1.0\nstep = 0.1\n",
    )
    .expect("write");
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = run_cosim(&[sys.to_str().expect("utf8")], tmp.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("wrong GUID {another-guid}"), "{err}");
    assert!(err.contains("instance 'g'"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        std::fs::read_dir(tmp.path()).expect("tmp").count(),
        0,
        "temporary unpack directory left behind"
    );

    // --json on a good run prints the summary.
    let good = tempfile::tempdir().expect("tempdir");
    spec.build(good.path(), &good.path().join("i.fmu"))
        .expect("build");
    let sys = good.path().join("s.toml");
    std::fs::write(
        &sys,
        "[instances.i]\nfmu = \"i.fmu\"\nstart = { u = 2.0 }\n[simulation]\nstop = 1.0\nstep = 0.01\n",
    )
    .expect("write");
    let out = run_cosim(
        &[sys.to_str().expect("utf8"), "--json", "--set", "i.u=3"],
        tmp.path(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(j["steps"], 100);
    assert!(j["steps_per_s"].as_f64().expect("number") > 0.0);
    let y = j["outputs"]["i.y"].as_f64().expect("i.y");
    assert!((y - 3.0).abs() < 1e-12, "{y}");
}

#[test]
fn adaptive_step_handles_the_sampled_controller() {
    // The controller's torque is held over each sample: a jump the adaptive error estimate
    // cannot shrink by shortening the step. The run must finish (jumps are accepted as
    // discontinuities) and stay close to the exact fixed-step run.
    let fmus = tempfile::tempdir().expect("tempdir");
    package(fmus.path());
    let path = root().join("models/single-joint-tsm.system.toml");
    let mut spec = nsa_master::SystemSpec::load(&path).expect("system file");
    for inst in spec.instances.values_mut() {
        let file = inst.fmu.file_name().expect("fmu file name").to_owned();
        inst.fmu = fmus.path().join(file);
    }
    spec.simulation.stop = 0.5;
    let run = |alg| {
        let opts = nsa_master::RunOptions {
            algorithm: Some(alg),
            ..Default::default()
        };
        nsa_master::run_spec(spec.clone(), &opts, &mut |_| {}).expect("run")
    };
    let fixed = run(nsa_master::Algorithm::Jacobi);
    let adaptive = run(nsa_master::Algorithm::Adaptive);
    assert_eq!(adaptive.algorithm, nsa_master::Algorithm::Adaptive);
    assert_eq!(adaptive.stats.end_time, 0.5);
    assert!(adaptive.stats.rejected > 0);
    let (qa, qf) = (
        adaptive.final_values["plant.q_l[1]"],
        fixed.final_values["plant.q_l[1]"],
    );
    assert!(qf.abs() > 0.1, "the joint moved");
    assert!(
        (qa - qf).abs() < 1e-3 * qf.abs(),
        "adaptive q = {qa}, fixed q = {qf}"
    );
}

/// The plant FMU's `integrator = 1` (the event-locating RK4, `Integrator::RK4_EVENTS`) through
/// both FMI versions: an experiment whose plant integrates with it, written by the generator
/// (which sets `plant.integrator = 1`) and co-simulated through the FMI 2.0 pair and the FMI
/// 3.0 pair (one variable table serves both), equals the monolithic loop with the same
/// integrator bit for bit, at every sample of q, e, s and τ_m, for 2 s of both experiments.
/// The default RK4 run differs from it (so a plant FMU that ignored `integrator` fails the
/// comparison). Through `nsa-cosim cosim`, the committed system file with
/// `--set plant.integrator=1` writes byte for byte the CSV of the generated rk4-events file,
/// which differs from the committed one by that start value alone; `--set
/// plant.integrator=2` is refused naming the variable and its codes.
#[test]
fn rk4_events_through_both_fmi_versions_equals_the_monolithic_loop() {
    use nsa_experiment::system_file::{system_file_with, SystemFileOptions, SystemOverrides};
    use nsa_plant::integrate::Integrator;
    let tmp = tempfile::tempdir().expect("tempdir");
    let fmus = tmp.path().join("target/fmu");
    let out = cli()
        .args(["fmu", "--fmi-version", "both", "--out"])
        .arg(&fmus)
        .output()
        .expect("run nsa-cosim fmu");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (experiment, label, n) in [("single-joint-sine", "tsm", 1), ("robot-circle", "tsm", 3)] {
        let mut exp = Experiment::load(&root().join("models").join(format!("{experiment}.toml")))
            .expect("experiment");
        exp.file.duration = 2.0;
        let law = exp.law(label).expect("law");
        let rk4 = exp
            .run(label, law, true)
            .expect("rk4 run")
            .traces
            .expect("traces");
        exp.actual.set_integrator(Integrator::RK4_EVENTS);
        let mono = exp.run(label, law, true).expect("rk4-events run");
        assert!(mono.metrics.failure.is_none(), "{:?}", mono.metrics.failure);
        let tr = mono.traces.expect("traces");
        assert!(
            tr.q.iter().zip(&rk4.q).any(|(a, b)| a != b),
            "{experiment}: rk4-events and rk4 give the same run"
        );
        let mut record = Vec::new();
        for j in 1..=n {
            for v in [
                "controller.tau_m",
                "controller.e",
                "controller.s",
                "plant.q_l",
            ] {
                record.push(format!("{v}[{j}]"));
            }
        }
        let over = SystemOverrides {
            record: Some(record),
            ..Default::default()
        };
        for (version, dir) in [("FMI 2.0", fmus.clone()), ("FMI 3.0", fmus.join("fmi3"))] {
            let fmu = |f: &str| dir.join(f).to_string_lossy().into_owned();
            let opts = SystemFileOptions {
                controller_fmu: fmu("NsaController.fmu"),
                plant_fmu: fmu("NsaRobot.fmu"),
                header: vec![],
                output_interval: None,
            };
            let text = system_file_with(&exp, label, &opts, &over).expect("system file");
            assert!(text.contains("\nintegrator = 1"), "{text}");
            let path = tmp.path().join(format!("{experiment}-events.system.toml"));
            std::fs::write(&path, &text).expect("write");
            let run_opts = nsa_master::RunOptions {
                keep_traces: true,
                ..Default::default()
            };
            let r = nsa_master::run_file(&path, &run_opts, &mut |_| {}).expect("co-simulation");
            let name = format!("{experiment} rk4-events ({version})");
            assert_eq!(r.traces.time.len(), tr.t.len() + 1, "{name}: N + 1 points");
            let (worst, bitwise, total) = compare_with_monolithic(&name, &r, &tr, n, tr.t.len());
            assert_eq!(
                bitwise, total,
                "{name}: {bitwise} of {total} values bitwise equal, largest |diff| {worst:e}"
            );
            eprintln!("{name}: {} steps bitwise the monolithic loop", tr.t.len());
        }
    }

    // Through the CLI: the committed robot system file, and the generator's file for the
    // experiment with rk4-events, both in DIR/models beside DIR/target/fmu.
    let models = tmp.path().join("models");
    std::fs::create_dir_all(&models).expect("mkdir");
    let committed = std::fs::read_to_string(root().join("models/robot-circle-tsm.system.toml"))
        .expect("committed system file");
    let mut exp = Experiment::load(&root().join("models/robot-circle.toml")).expect("experiment");
    exp.actual.set_integrator(Integrator::RK4_EVENTS);
    let files = nsa_experiment::system_file::model_system_files(&exp).expect("generator");
    let events = &files
        .iter()
        .find(|f| f.controller == "tsm")
        .expect("tsm file")
        .text;
    let added: Vec<&str> = events
        .lines()
        .filter(|l| !committed.lines().any(|c| c == *l))
        .collect();
    assert_eq!(added.len(), 1, "{added:?}");
    assert!(added[0].starts_with("integrator = 1"), "{added:?}");
    assert_eq!(events.lines().count(), committed.lines().count() + 1);
    std::fs::write(models.join("committed.system.toml"), &committed).expect("write");
    std::fs::write(models.join("events.system.toml"), events).expect("write");
    let csv = |file: &str, set: &[&str], out: &str| {
        let mut c = cli();
        c.current_dir(tmp.path()).args([
            "cosim",
            &format!("models/{file}"),
            "--stop",
            "1",
            "--out",
            out,
        ]);
        for s in set {
            c.args(["--set", s]);
        }
        let o = c.output().expect("run nsa-cosim cosim");
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
            std::fs::read(tmp.path().join(out)).ok(),
        )
    };
    let (ok, err, set) = csv("committed.system.toml", &["plant.integrator=1"], "set.csv");
    assert!(ok, "{err}");
    let (ok, err, generated) = csv("events.system.toml", &[], "generated.csv");
    assert!(ok, "{err}");
    let (ok, err, default) = csv("committed.system.toml", &[], "default.csv");
    assert!(ok, "{err}");
    assert!(
        set.is_some() && set == generated,
        "--set plant.integrator=1 vs the generated file"
    );
    assert!(set != default, "--set plant.integrator=1 changed nothing");
    let (ok, err, _) = csv("committed.system.toml", &["plant.integrator=2"], "bad.csv");
    assert!(!ok, "integrator = 2 accepted");
    assert!(
        err.contains("integrator") && !err.contains("panicked"),
        "{err}"
    );
    eprintln!("--set plant.integrator=2: {}", err.trim());
}
