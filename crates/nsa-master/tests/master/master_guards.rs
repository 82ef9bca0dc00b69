//! The master's guard rails on real FMU binaries: an FMU that ends the simulation
//! (fmi2Discard + fmi2Terminated, FMI 2.0 §4.2.3: the run stops at its last successful time,
//! records it and succeeds, in every algorithm), divergence (a non-finite or exploding value
//! ends the run naming instance, variable and time), and the communication step against a
//! declared sample period. The FMU is the export layer's fixture, the oscillator
//! `nsa-fmi2-fixture-oscillator` (parameter `stop_at`), built and packaged here.

use nsa_master::algorithm::RunError;
use nsa_master::{run_file, MasterError, RunOptions};
use std::path::{Path, PathBuf};

use nsa_fmi2_testing::{oscillator_fmu, oscillator_fmu3};

struct Env {
    dir: tempfile::TempDir,
}

impl Env {
    fn new() -> Self {
        Self {
            dir: tempfile::tempdir().expect("tempdir"),
        }
    }
    fn system(&self, name: &str, text: &str) -> PathBuf {
        let p = self.dir.path().join(name);
        let text = text.replace("OSC", &oscillator_fmu().display().to_string());
        std::fs::write(&p, text).expect("write system");
        p
    }
    fn run(&self, sys: &Path, opts: &RunOptions) -> Result<nsa_master::RunResult, MasterError> {
        run_file(sys, opts, &mut |_| {})
    }
}

fn opts() -> RunOptions {
    RunOptions {
        keep_traces: true,
        ..Default::default()
    }
}

/// One oscillator that ends the simulation at `stop_at`.
fn single(env: &Env, algorithm: &str, stop_at: f64, stop: f64, output_interval: f64) -> PathBuf {
    env.system(
        &format!(
            "single-{algorithm}-{}.toml",
            stop_at.to_bits() ^ output_interval.to_bits()
        ),
        &format!(
            r#"[instances.osc]
fmu = "OSC"
start = {{ stop_at = {stop_at:?} }}
[simulation]
stop = {stop:?}
step = 0.1
output_interval = {output_interval:?}
algorithm = "{algorithm}"
record = ["osc.x", "osc.v"]
"#
        ),
    )
}

fn last_row(r: &nsa_master::RunResult) -> (f64, Vec<f64>) {
    let t = *r.traces.time.last().expect("a sample");
    let w = r.traces.width();
    (t, r.traces.values[r.traces.values.len() - w..].to_vec())
}

#[test]
fn an_fmu_ends_the_run_at_its_last_successful_time_in_every_algorithm() {
    let env = Env::new();
    for alg in ["jacobi", "gauss-seidel", "adaptive"] {
        // Inside a step (0.2 -> 0.3): the FMU gets to 0.25.
        let r = env
            .run(&single(&env, alg, 0.25, 1.0, 0.1), &opts())
            .unwrap_or_else(|e| panic!("{alg}: {e}"));
        let term = r.terminated.as_ref().expect("terminated");
        assert_eq!(term.instance, "osc", "{alg}");
        assert_eq!(term.time, 0.25, "{alg}");
        assert_eq!(term.last_sample, 0.25, "{alg}");
        assert!(term.elsewhere.is_empty(), "{alg}: {term:?}");
        assert_eq!(r.stats.end_time, 0.25, "{alg}");
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("terminated by instance 'osc' at t = 0.25")),
            "{alg}: {:?}",
            r.notes
        );
        // The last sample is the FMU at 0.25: bitwise the run that stops there.
        let reference = env
            .run(&single(&env, alg, 1e300, 0.25, 0.1), &opts())
            .unwrap_or_else(|e| panic!("{alg}: {e}"));
        assert!(reference.terminated.is_none());
        assert_eq!(last_row(&r), last_row(&reference), "{alg}");
        assert_eq!(r.traces.time, reference.traces.time, "{alg}");

        // On the grid, between output points (0.3 with outputs every 0.2): the step from 0.3
        // makes no progress; 0.3 is recorded as the last sample.
        let r = env
            .run(&single(&env, alg, 0.3, 1.0, 0.2), &opts())
            .unwrap_or_else(|e| panic!("{alg}: {e}"));
        let term = r.terminated.as_ref().expect("terminated");
        // (0.3 as the grid computes it, 0.1 * 3 = 0.30000000000000004)
        assert!(
            (term.time - 0.3).abs() < 1e-12 && term.last_sample == term.time,
            "{alg}: {term:?}"
        );
        let (t, _) = last_row(&r);
        assert!((t - 0.3).abs() < 1e-12, "{alg}: last sample at {t}");
        assert!(r.traces.time.iter().all(|&x| x <= 0.3 + 1e-12), "{alg}");
    }
}

/// FMI 3.0 §4.2.1: the oscillator's FMI 3.0 archive ends the simulation through
/// `fmi3DoStep`'s `terminateSimulation` (with `fmi3OK` and `lastSuccessfulTime`, not a
/// discard): the run stops there as it does for the FMI 2.0 archive, in every algorithm, with
/// the same samples bit for bit, and the note names the FMI 3.0 outputs. (A master that reads
/// only the status steps on and the FMU refuses the next step.)
#[test]
fn an_fmi3_fmu_ends_the_run_through_terminate_simulation_as_the_fmi2_one_does() {
    let env = Env::new();
    let fmi3 = oscillator_fmu3().display().to_string();
    for alg in ["jacobi", "gauss-seidel", "adaptive"] {
        for (stop_at, oi) in [(0.25, 0.1), (0.3, 0.2)] {
            let sys2 = single(&env, alg, stop_at, 1.0, oi);
            let text = std::fs::read_to_string(&sys2)
                .expect("read")
                .replace(&oscillator_fmu().display().to_string(), &fmi3);
            let sys3 = env.system(&format!("fmi3-{alg}-{stop_at}.toml"), &text);
            let r2 = env
                .run(&sys2, &opts())
                .unwrap_or_else(|e| panic!("{alg}: {e}"));
            let r3 = env
                .run(&sys3, &opts())
                .unwrap_or_else(|e| panic!("{alg} FMI 3.0: {e}"));
            let (t2, t3) = (
                r2.terminated.as_ref().expect("FMI 2.0 terminated"),
                r3.terminated.as_ref().expect("FMI 3.0 terminated"),
            );
            assert_eq!(
                (t3.time, t3.last_sample, &t3.elsewhere),
                (t2.time, t2.last_sample, &t2.elsewhere),
                "{alg} {stop_at}"
            );
            assert_eq!(r3.traces, r2.traces, "{alg} {stop_at}");
            assert_eq!(r3.stats.end_time, r2.stats.end_time, "{alg} {stop_at}");
            assert!(
                r3.notes.iter().any(|n| n.contains(
                    "its fmi3DoStep returned terminateSimulation = true and lastSuccessfulTime"
                )),
                "{alg}: {:?}",
                r3.notes
            );
        }
    }
}

/// Two oscillators, `a` ends the run, `b` is driven by `a.x`.
fn pair(env: &Env, algorithm: &str, stop_at: f64, stop: f64) -> PathBuf {
    env.system(
        &format!(
            "pair-{algorithm}-{}.toml",
            stop_at.to_bits() ^ stop.to_bits()
        ),
        &format!(
            r#"connections = ["a.x -> b.F"]
[instances.a]
fmu = "OSC"
start = {{ stop_at = {stop_at:?} }}
[instances.b]
fmu = "OSC"
[simulation]
stop = {stop:?}
step = 0.1
algorithm = "{algorithm}"
record = ["a.x", "b.x"]
"#
        ),
    )
}

#[test]
fn with_several_fmus_the_last_sample_is_consistent_or_said_to_be_missing() {
    let env = Env::new();
    // Adaptive rolls back and steps every FMU to 0.25: b's last sample is b at 0.25.
    let r = env
        .run(&pair(&env, "adaptive", 0.25, 1.0), &opts())
        .expect("runs");
    let term = r.terminated.as_ref().expect("terminated");
    assert_eq!((term.instance.as_str(), term.time), ("a", 0.25));
    assert!(term.elsewhere.is_empty(), "{term:?}");
    let reference = env
        .run(&pair(&env, "adaptive", 1e300, 0.25), &opts())
        .expect("runs");
    assert_eq!(last_row(&r), last_row(&reference));

    // Jacobi: a steps first and gets to 0.25, b is still at 0.2 and cannot get there from
    // its step of 0.1: no sample at 0.25 (it would mix times), the note says so.
    let r = env
        .run(&pair(&env, "jacobi", 0.25, 1.0), &opts())
        .expect("runs");
    let term = r.terminated.as_ref().expect("terminated");
    assert_eq!(term.time, 0.25);
    assert_eq!(term.elsewhere, vec![("b".to_string(), 0.2)]);
    assert!((term.last_sample - 0.2).abs() < 1e-12, "{term:?}");
    assert!((last_row(&r).0 - 0.2).abs() < 1e-12);
    let note = r.notes.last().expect("a note");
    assert!(
        note.contains("no sample at t = 0.25 is recorded because 'b' at t = 0.2"),
        "{note}"
    );

    // Gauss–Seidel, a ends at the end of a step (stop_at = 0.3 is reached by the step
    // 0.2 -> 0.3, the step from 0.3 makes no progress): a steps first (b depends on it), so
    // nobody moved: the sample at 0.3 is the last one, and it is consistent.
    let r = env
        .run(&pair(&env, "gauss-seidel", 0.3, 1.0), &opts())
        .expect("runs");
    let term = r.terminated.as_ref().expect("terminated");
    assert!(term.elsewhere.is_empty(), "{term:?}");
    assert!((term.time - 0.3).abs() < 1e-12 && (last_row(&r).0 - 0.3).abs() < 1e-12);
}

#[test]
fn divergence_ends_the_run_naming_instance_variable_and_time() {
    let env = Env::new();
    // No spring, no damping, a constant force of 1e8 N on 1 kg: x = 5e7 t^2 passes 1e6 at
    // t = 0.141 s; x is recorded every 0.1 s, v (= 1e8 t) is connected to b.F from t = 0.1.
    let sys = env.system(
        "grow.toml",
        r#"connections = ["a.v -> b.F"]
[instances.a]
fmu = "OSC"
start = { k = 0.0, c = 0.0, x0 = 0.0, F = 1e8 }
[instances.b]
fmu = "OSC"
[simulation]
stop = 1.0
step = 0.1
algorithm = "jacobi"
record = ["a.x"]
"#,
    );
    let e = env.run(&sys, &opts()).expect_err("diverges");
    let msg = e.to_string();
    match &e {
        MasterError::Run(r) => match r.as_ref() {
            RunError::Diverged {
                instance,
                variable,
                time,
                ..
            } => {
                assert_eq!((instance.as_str(), variable.as_str()), ("a", "v"), "{msg}");
                assert!((time - 0.1).abs() < 1e-12, "{msg}");
            }
            other => panic!("not a divergence: {other}"),
        },
        other => panic!("not a run error: {other}"),
    }
    assert!(
        msg.contains("instance 'a' at t = 0.1: the simulation diverged: v = 10000000.0")
            && msg.contains("exceeds the divergence limit 1e6"),
        "{msg}"
    );
    // Without the connection and with a limit of 1e7, the recorded x passes it at t = 0.5
    // (x = 1.25e7); the sample is recorded first.
    let alone = env.system(
        "grow-alone.toml",
        r#"[instances.a]
fmu = "OSC"
start = { k = 0.0, c = 0.0, x0 = 0.0, F = 1e8 }
[simulation]
stop = 1.0
step = 0.1
record = ["a.x"]
"#,
    );
    let csv = env.dir.path().join("grow.csv");
    let o = RunOptions {
        divergence_limit: Some(1e7),
        out: Some(csv.clone()),
        ..opts()
    };
    let msg = env.run(&alone, &o).expect_err("diverges").to_string();
    assert!(
        msg.contains("instance 'a' at t = 0.5: the simulation diverged: x = 12500000.0 exceeds the divergence limit 1e7"),
        "{msg}"
    );
    let text = std::fs::read_to_string(&csv).expect("csv");
    assert_eq!(text.lines().last(), Some("0.5,12500000.0"), "{text}");
    // A non-finite output (a = F/m with F = 1e308, m = 1e-3) at t0.
    let sys = env.system(
        "inf.toml",
        r#"[instances.a]
fmu = "OSC"
start = { m = 1e-3, F = 1e308 }
[simulation]
stop = 1.0
step = 0.1
record = ["a.a"]
"#,
    );
    let msg = env.run(&sys, &opts()).expect_err("diverges").to_string();
    assert!(
        msg.contains("instance 'a' at t = 0: the simulation diverged: a = inf is not finite"),
        "{msg}"
    );
    let bad = RunOptions {
        divergence_limit: Some(-1.0),
        ..opts()
    };
    let msg = env.run(&sys, &bad).expect_err("bad limit").to_string();
    assert!(
        msg.contains("divergence limit -1: must be a positive number"),
        "{msg}"
    );
}

#[test]
fn a_step_that_is_not_a_whole_fraction_of_the_proposed_step_size_warns() {
    // The oscillator proposes stepSize = 0.01 (DefaultExperiment): 0.025 is not a whole
    // fraction (a warning), 0.005 is (none). A proposed step size is not a sample period, so
    // it is never an error.
    let env = Env::new();
    let sys = |h: f64| {
        env.system(
            &format!("h{h}.toml"),
            &format!(
                "[instances.osc]\nfmu = \"OSC\"\n[simulation]\nstop = 0.1\nstep = {h:?}\nrecord = [\"osc.x\"]\n"
            ),
        )
    };
    let r = env.run(&sys(0.025), &opts()).expect("runs");
    assert!(
        r.warnings.iter().any(|w| w.contains(
            "instance 'osc': communication step h = 0.025 s is not a whole fraction of its proposed step size 0.01 s (DefaultExperiment stepSize)"
        )),
        "{:?}",
        r.warnings
    );
    let r = env.run(&sys(0.005), &opts()).expect("runs");
    assert!(
        !r.warnings.iter().any(|w| w.contains("communication step")),
        "{:?}",
        r.warnings
    );
}
