//! The master on real FMU binaries (the C fixture of nsa-fmi2, compiled per test): coupling
//! semantics against hand-written monolithic recurrences, recording, and bad systems.

use nsa_fmi2_testing::fixture::LinearFmu;
use nsa_master::algorithm::RunError;
use nsa_master::check::CheckError;
use nsa_master::{run_file, Algorithm, MasterError, RunOptions, StartValue};
use std::path::{Path, PathBuf};

struct Env {
    dir: tempfile::TempDir,
    unpack: tempfile::TempDir,
}

impl Env {
    fn new() -> Self {
        Self {
            dir: tempfile::tempdir().expect("tempdir"),
            unpack: tempfile::tempdir().expect("tempdir"),
        }
    }
    fn fmu(&self, spec: &LinearFmu) -> PathBuf {
        spec.build_in(self.dir.path())
    }
    fn system(&self, name: &str, text: &str) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, text).expect("write system");
        p
    }
    fn opts(&self) -> RunOptions {
        RunOptions {
            keep_traces: true,
            unpack_in: Some(self.unpack.path().to_path_buf()),
            ..Default::default()
        }
    }
    fn run(&self, sys: &Path, opts: &RunOptions) -> Result<nsa_master::RunResult, MasterError> {
        run_file(sys, opts, &mut |_| {})
    }
    fn leftovers(&self) -> usize {
        std::fs::read_dir(self.unpack.path()).expect("dir").count()
    }
}

/// Plant: integrator `xp' = u`, `y = xp`, `xp(0) = 1`. Controller: PI with direct
/// feedthrough, `xc' = e` (input e = y), `u = -ki xc - kp e`.
fn pi_loop(env: &Env, algorithm: &str, h: f64, stop: f64) -> PathBuf {
    let plant = LinearFmu {
        x0: 1.0,
        ..LinearFmu::integrator("Plant")
    };
    let ctrl = LinearFmu {
        a: 0.0,
        b: 1.0,
        c: -0.5,
        d: -2.0,
        ..LinearFmu::integrator("Ctrl")
    };
    env.fmu(&plant);
    env.fmu(&ctrl);
    env.system(
        &format!("pi-{algorithm}.toml"),
        &format!(
            r#"connections = ["plant.y -> controller.u", "controller.y -> plant.u"]
[instances.plant]
fmu = "Plant.fmu"
[instances.controller]
fmu = "Ctrl.fmu"
[simulation]
stop = {stop:?}
step = {h:?}
algorithm = "{algorithm}"
record = ["plant.y", "controller.y", "controller.steps"]
"#
        ),
    )
}

fn monolithic(h: f64, n: usize, gauss_seidel: bool) -> (Vec<f64>, Vec<f64>) {
    let (kp, ki) = (2.0, 0.5);
    let (mut xp, mut xc) = (1.0f64, 0.0f64);
    let (mut ys, mut us) = (Vec::new(), Vec::new());
    for _ in 0..=n {
        let y = xp;
        let u = -ki * xc - kp * y;
        ys.push(y);
        us.push(u);
        xp += h * u;
        // Gauss–Seidel: the plant steps first, the controller then sees y(t_k+1).
        xc += h * if gauss_seidel { xp } else { y };
    }
    (ys, us)
}

#[test]
fn coupled_runs_equal_the_monolithic_loop() {
    let env = Env::new();
    let (h, n) = (0.01, 200);
    for (alg, gs) in [("jacobi", false), ("gauss-seidel", true)] {
        let sys = pi_loop(&env, alg, h, h * n as f64);
        let r = env.run(&sys, &env.opts()).expect("run");
        assert_eq!(r.stats.steps, n as u64);
        let y = r.traces.column("plant.y").expect("plant.y");
        let u = r.traces.column("controller.y").expect("controller.y");
        let (ym, um) = monolithic(h, n, gs);
        assert_eq!(y.len(), n + 1);
        for k in 0..=n {
            let tol = 1e-12 * ym[k].abs().max(1e-3);
            assert!(
                (y[k] - ym[k]).abs() <= tol,
                "{alg} y[{k}] {} vs {}",
                y[k],
                ym[k]
            );
            assert!(
                (u[k] - um[k]).abs() <= 1e-12 * um[k].abs().max(1e-3),
                "{alg} u[{k}]"
            );
        }
        // Communication points are t0 + k h exactly.
        for (k, t) in r.traces.time.iter().enumerate() {
            assert_eq!(*t, k as f64 * h, "{alg}: time {k}");
        }
        assert_eq!(r.final_values["controller.steps"], n as f64);
    }
    assert_eq!(env.leftovers(), 0);
}

#[test]
fn last_step_is_shortened_to_stop_and_output_interval_subsamples() {
    let env = Env::new();
    env.fmu(&LinearFmu::integrator("I"));
    let sys = env.system(
        "s.toml",
        r#"[instances.i]
fmu = "I.fmu"
start = { u = 1.0 }
[simulation]
stop = 0.25
step = 0.1
"#,
    );
    let r = env.run(&sys, &env.opts()).expect("run");
    assert_eq!(r.traces.time, vec![0.0, 0.1, 0.2, 0.25]);
    assert!((r.final_values["i.y"] - 0.25).abs() < 1e-15);
    let sys = env.system(
        "s2.toml",
        r#"[instances.i]
fmu = "I.fmu"
start = { u = 1.0 }
[simulation]
stop = 1.0
step = 0.1
output_interval = 0.5
"#,
    );
    let r = env.run(&sys, &env.opts()).expect("run");
    assert_eq!(r.traces.time, vec![0.0, 0.5, 1.0]);
    // --set and --stop overrides win over the file.
    let mut o = env.opts();
    o.overrides = vec![("i.u".into(), StartValue::Float(3.0))];
    o.stop = Some(2.0);
    let r = env.run(&sys, &o).expect("run");
    assert!((r.final_values["i.y"] - 6.0).abs() < 1e-12);
}

#[test]
fn csv_recording_has_header_and_every_sample() {
    let env = Env::new();
    let sys = pi_loop(&env, "gauss-seidel", 0.01, 0.5);
    let csv = env.dir.path().join("out.csv");
    let mut o = env.opts();
    o.out = Some(csv.clone());
    let r = env.run(&sys, &o).expect("run");
    let text = std::fs::read_to_string(&csv).expect("csv");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("time,plant.y,controller.y,controller.steps")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().expect("number")).collect())
        .collect();
    assert_eq!(rows.len(), r.traces.time.len());
    let y = r.traces.column("plant.y").expect("y");
    for (row, y) in rows.iter().zip(y) {
        assert_eq!(row[1], y, "CSV round-trips exactly");
    }
}

#[test]
fn adaptive_step_controls_coupling_error_and_rolls_back() {
    let env = Env::new();
    env.fmu(&LinearFmu {
        x0: 1.0,
        ..LinearFmu::integrator("P")
    });
    env.fmu(&LinearFmu::gain("G", -10.0));
    let sys = env.system(
        "a.toml",
        r#"connections = ["p.y -> g.u", "g.y -> p.u"]
[instances.p]
fmu = "P.fmu"
[instances.g]
fmu = "G.fmu"
[simulation]
stop = 1.0
step = 0.1
algorithm = "adaptive"
rtol = 1e-3
atol = 1e-9
output_interval = 0.1
"#,
    );
    let r = env.run(&sys, &env.opts()).expect("adaptive run");
    assert_eq!(r.algorithm, Algorithm::Adaptive);
    assert!(r.stats.rejected > 0, "the initial step 0.1 is too large");
    assert!(r.stats.min_step < 1e-3);
    // Output points stay on the grid.
    for (k, t) in r.traces.time.iter().enumerate() {
        assert!((t - 0.1 * k as f64).abs() < 1e-12, "t[{k}] = {t}");
    }
    let exact = (-10.0f64).exp();
    let y = r.final_values["p.y"];
    assert!(
        ((y - exact) / exact).abs() < 2e-2,
        "y(1) = {y}, exact {exact}"
    );
    // The same system at the initial fixed step is far off (it even changes sign).
    let mut o = env.opts();
    o.algorithm = Some(Algorithm::GaussSeidel);
    let f = env.run(&sys, &o).expect("fixed");
    assert!(((f.final_values["p.y"] - exact) / exact).abs() > 0.5);

    // Without the capability: fixed step, with a note.
    env.fmu(&LinearFmu {
        can_get_and_set_state: false,
        ..LinearFmu::gain("G", -10.0)
    });
    let r = env.run(&sys, &env.opts()).expect("fallback run");
    assert_eq!(r.algorithm, Algorithm::GaussSeidel);
    assert!(r.notes.iter().any(|n| n.contains("g")), "{:?}", r.notes);
    assert_eq!(env.leftovers(), 0);
}

#[test]
fn discard_in_fixed_step_names_instance_and_time() {
    let env = Env::new();
    env.fmu(&LinearFmu::integrator("I"));
    let sys = env.system(
        "d.toml",
        r#"[instances.integ]
fmu = "I.fmu"
start = { discard_after = 0.35 }
[simulation]
stop = 1.0
step = 0.1
"#,
    );
    let csv = env.dir.path().join("partial.csv");
    let mut o = env.opts();
    o.out = Some(csv.clone());
    match env.run(&sys, &o) {
        Err(MasterError::Run(e)) if matches!(*e, RunError::Discard { .. }) => {
            let RunError::Discard { instance, time, .. } = *e else {
                unreachable!()
            };
            assert_eq!(instance, "integ");
            assert!((time - 0.3).abs() < 1e-12);
        }
        other => panic!("expected a discard, got {other:?}"),
    }
    // What was recorded before the failure is on disk.
    let text = std::fs::read_to_string(&csv).expect("csv");
    assert_eq!(text.lines().count(), 1 + 4, "{text}");
    assert_eq!(env.leftovers(), 0);
}

fn expect_check(env: &Env, name: &str, text: &str) -> CheckError {
    let sys = env.system(name, text);
    match env.run(&sys, &env.opts()) {
        Err(MasterError::Check(e)) => *e,
        other => panic!("{name}: expected a check error, got {other:?}"),
    }
}

#[test]
fn bad_systems_are_rejected_before_running() {
    let env = Env::new();
    env.fmu(&LinearFmu::integrator("I"));
    env.fmu(&LinearFmu::gain("G", 2.0));
    let head = "[instances.a]\nfmu = \"I.fmu\"\n[instances.b]\nfmu = \"G.fmu\"\n[simulation]\nstop = 1.0\nstep = 0.1\n";
    let with = |c: &str| format!("connections = [{c}]\n{head}");

    let e = expect_check(&env, "v.toml", &with(r#""a.nope -> b.u""#));
    assert!(
        matches!(&e, CheckError::UnknownVariable { instance, variable, .. } if instance == "a" && variable == "nope"),
        "{e}"
    );
    assert!(e.to_string().contains("v.toml"), "{e}");

    let e = expect_check(&env, "i.toml", &with(r#""c.y -> b.u""#));
    assert!(
        matches!(&e, CheckError::UnknownInstance { instance, .. } if instance == "c"),
        "{e}"
    );

    let e = expect_check(&env, "c1.toml", &with(r#""a.u -> b.u""#));
    assert!(
        matches!(&e, CheckError::Causality { variable, found: "input", .. } if variable == "u"),
        "{e}"
    );
    let e = expect_check(&env, "c2.toml", &with(r#""a.y -> b.y""#));
    assert!(
        matches!(
            &e,
            CheckError::Causality {
                found: "output",
                ..
            }
        ),
        "{e}"
    );

    let e = expect_check(&env, "t.toml", &with(r#""a.steps -> b.u""#));
    assert!(
        matches!(
            &e,
            CheckError::TypeMismatch {
                from_type: "Integer",
                to_type: "Real",
                ..
            }
        ),
        "{e}"
    );

    let e = expect_check(&env, "m.toml", &with(r#""a.y -> b.u", "b.y -> b.u""#));
    assert!(matches!(&e, CheckError::MultipleSources { .. }), "{e}");

    let e = expect_check(
        &env,
        "s.toml",
        &with(r#""a.y -> b.u""#).replace("stop = 1.0", "stop = -1.0"),
    );
    assert!(matches!(&e, CheckError::Settings { .. }), "{e}");

    let e = expect_check(
        &env,
        "sv.toml",
        &head.replace(
            "fmu = \"G.fmu\"",
            "fmu = \"G.fmu\"\nstart = { d = \"text\" }",
        ),
    );
    assert!(
        matches!(&e, CheckError::StartValue { variable, .. } if variable == "d"),
        "{e}"
    );
    let e = expect_check(
        &env,
        "so.toml",
        &head.replace("fmu = \"G.fmu\"", "fmu = \"G.fmu\"\nstart = { y = 1.0 }"),
    );
    assert!(matches!(&e, CheckError::StartValue { .. }), "{e}");

    let e = expect_check(&env, "f.toml", &head.replace("G.fmu", "missing.fmu"));
    assert!(
        matches!(&e, CheckError::Fmu { instance, .. } if instance == "b"),
        "{e}"
    );
    assert!(e.to_string().contains("missing.fmu"), "{e}");

    // Algebraic loop: two feedthrough gains in a cycle.
    env.fmu(&LinearFmu::gain("H", 0.5));
    let sys = env.system(
        "loop.toml",
        "connections = [\"g.y -> h.u\", \"h.y -> g.u\"]\n[instances.g]\nfmu = \"G.fmu\"\n[instances.h]\nfmu = \"H.fmu\"\n[simulation]\nstop = 1.0\nstep = 0.1\n",
    );
    match env.run(&sys, &env.opts()) {
        Err(MasterError::Loop(l)) => {
            let t = l.to_string();
            assert!(t.contains("g.y -> h.u") && t.contains("h.y -> g.u"), "{t}");
        }
        other => panic!("expected an algebraic loop, got {other:?}"),
    }

    // Unit mismatch is a warning, unconnected inputs too.
    env.fmu(&LinearFmu {
        unit: Some("m".into()),
        ..LinearFmu::integrator("Um")
    });
    env.fmu(&LinearFmu {
        unit: Some("rad".into()),
        ..LinearFmu::gain("Ur", 1.0)
    });
    let sys = env.system(
        "units.toml",
        "connections = [\"a.y -> b.u\"]\n[instances.a]\nfmu = \"Um.fmu\"\n[instances.b]\nfmu = \"Ur.fmu\"\n[simulation]\nstop = 0.1\nstep = 0.1\n",
    );
    let r = env.run(&sys, &env.opts()).expect("runs with warnings");
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("'m'") && w.contains("'rad'")),
        "{:?}",
        r.warnings
    );
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("instance 'a': input u") && w.contains("not connected")),
        "{:?}",
        r.warnings
    );
    assert_eq!(env.leftovers(), 0, "no unpack directory left behind");
}

#[test]
fn ssp_export_import_roundtrip_runs_the_same() {
    let env = Env::new();
    let sys = pi_loop(&env, "gauss-seidel", 0.01, 0.3);
    let mut spec = nsa_master::SystemSpec::load(&sys).expect("load");
    spec.instances
        .get_mut("plant")
        .expect("plant")
        .start
        .insert("x0".into(), StartValue::Float(2.0));
    let ssp = env.dir.path().join("pi.ssp");
    nsa_master::ssp::export_ssp(&spec, &ssp).expect("export");
    let back = nsa_master::SystemSpec::load(&ssp).expect("import");
    assert_eq!(back.connections, spec.connections);
    assert_eq!(back.simulation, spec.simulation);
    assert_eq!(back.instances["plant"].start["x0"], StartValue::Float(2.0));
    let a = nsa_master::run_spec(spec, &env.opts(), &mut |_| {}).expect("toml run");
    let b = run_file(&ssp, &env.opts(), &mut |_| {}).expect("ssp run");
    assert_eq!(a.traces, b.traces);
    assert_eq!(a.traces.column("plant.y").expect("y")[0], 2.0);
}

#[test]
fn mcap_is_complete_even_when_the_run_fails() {
    let env = Env::new();
    env.fmu(&LinearFmu::integrator("I"));
    let sys = env.system(
        "m.toml",
        r#"[instances.integ]
fmu = "I.fmu"
start = { u = 1.0, discard_after = 0.55 }
[simulation]
stop = 1.0
step = 0.1
"#,
    );
    let out = env.dir.path().join("partial.mcap");
    let mut o = env.opts();
    o.out = Some(out.clone());
    assert!(env.run(&sys, &o).is_err(), "the FMU discards at t = 0.55");
    let bytes = std::fs::read(&out).expect("mcap");
    // A finished MCAP file ends with the magic bytes after its footer.
    assert_eq!(&bytes[bytes.len() - 8..], b"\x89MCAP0\r\n");
    let mut times = Vec::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap stream") {
        let m = m.expect("message");
        assert_eq!(m.channel.topic, "integ");
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("json");
        let t = v["time"].as_f64().expect("time");
        assert_eq!(m.log_time, (t * 1e9).round() as u64);
        assert!(
            (v["y"].as_f64().expect("y") - t).abs() < 1e-12,
            "y = t for u = 1"
        );
        times.push(t);
    }
    assert_eq!(times.len(), 6, "samples at 0, 0.1, ..., 0.5: {times:?}");
}

/// Gauss–Seidel stepping order with a *sampled* controller: the same PI fixture with its
/// output `y` declared `variability="discrete"` (depending directly on its input) steps first
/// although the file lists the plant first, and the plant then steps on the controller's
/// output read after the controller stepped; with the continuous PI (above) the plant steps
/// first. Both differ from Jacobi.
#[test]
fn gauss_seidel_steps_a_sampled_output_first() {
    let env = Env::new();
    let plant = LinearFmu {
        x0: 1.0,
        ..LinearFmu::integrator("Plant")
    };
    env.fmu(&plant);
    let ctrl = LinearFmu {
        a: 0.0,
        b: 1.0,
        c: -0.5,
        d: -2.0,
        ..LinearFmu::integrator("Sampled")
    };
    let so = env.dir.path().join("Sampled.so");
    nsa_fmi2_testing::fixture::compile_with(
        env.dir.path(),
        &ctrl.guid,
        false,
        &[ctrl.a, ctrl.b, ctrl.c, ctrl.d, ctrl.x0],
        &so,
    )
    .expect("compile");
    let xml = ctrl.model_description();
    let declared = r#"name="y" valueReference="1" causality="output" variability="continuous""#;
    assert!(xml.contains(declared), "fixture XML changed");
    let xml = xml.replace(
        declared,
        r#"name="y" valueReference="1" causality="output" variability="discrete""#,
    );
    nsa_fmi2_testing::fixture::write_fmu(
        &env.dir.path().join("Sampled.fmu"),
        &[
            ("modelDescription.xml", xml.into_bytes()),
            (
                "binaries/linux64/Sampled.so",
                std::fs::read(&so).expect("read so"),
            ),
        ],
    )
    .expect("zip");
    let (h, n) = (0.01, 200);
    let sys = env.system(
        "sampled.toml",
        &format!(
            r#"connections = ["plant.y -> controller.u", "controller.y -> plant.u"]
[instances.plant]
fmu = "Plant.fmu"
[instances.controller]
fmu = "Sampled.fmu"
[simulation]
stop = {:?}
step = {h:?}
algorithm = "gauss-seidel"
record = ["plant.y", "controller.y"]
"#,
            h * n as f64
        ),
    );
    let spec = nsa_master::SystemSpec::load(&sys).expect("system");
    let checked = nsa_master::check::check(&spec).expect("check");
    let order: Vec<&str> = nsa_master::graph::gauss_seidel_order(&checked)
        .into_iter()
        .map(|i| checked.instances[i].name.as_str())
        .collect();
    assert_eq!(order, ["controller", "plant"]);
    let r = env.run(&sys, &env.opts()).expect("run");
    let y = r.traces.column("plant.y").expect("plant.y");
    // Controller first: xc_k+1 = xc_k + h y_k; the plant then reads c xc_k+1 + d y_k.
    let (kp, ki) = (2.0, 0.5);
    let (mut xp, mut xc) = (1.0f64, 0.0f64);
    let mut differs_from_jacobi = false;
    let jac = monolithic(h, n, false).0;
    for k in 0..=n {
        assert!(
            (y[k] - xp).abs() <= 1e-12 * xp.abs().max(1e-3),
            "y[{k}] {} vs {xp}",
            y[k]
        );
        differs_from_jacobi |= (y[k] - jac[k]).abs() > 1e-9;
        let e = xp;
        xc += h * e;
        xp += h * (-ki * xc - kp * e);
    }
    assert!(differs_from_jacobi, "Gauss–Seidel equal to Jacobi");
}

/// A `step` that gives more than `MAX_MACRO_STEPS` macro steps (it ran for ever before) is
/// refused by the check, naming the file and the setting; the run is under a watchdog so a
/// regression fails instead of hanging.
#[test]
fn a_step_giving_too_many_macro_steps_is_refused() {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let env = Env::new();
        env.fmu(&LinearFmu::integrator("I"));
        let mut errors = Vec::new();
        for (name, step) in [("tiny.toml", "1e-300"), ("many.toml", "1e-10")] {
            let text = format!(
                "[instances.a]\nfmu = \"I.fmu\"\n[simulation]\nstop = 1.0\nstep = {step}\n"
            );
            let e = expect_check(&env, name, &text);
            errors.push((
                name,
                matches!(&e, CheckError::Settings { .. }),
                e.to_string(),
            ));
        }
        let _ = tx.send(errors);
    });
    let errors = rx
        .recv_timeout(std::time::Duration::from_secs(30))
        .expect("the check returns within 30 s");
    for (name, settings, text) in errors {
        assert!(settings, "{name}: {text}");
        assert!(text.contains(name), "{name}: {text}");
        assert!(
            text.contains("step = ") && text.contains("macro steps"),
            "{name}: {text}"
        );
    }
}
