//! `nsa-cosim cosim` guard rails, end to end through the CLI: an FMU that ends the simulation
//! (exit 0, the note on stderr and in `--json`, the last CSV row at its last successful
//! time), divergence (non-zero exit naming instance, variable and time), a communication step
//! that does not suit the controller's sample period Ts (an error unless
//! `--allow-step-mismatch`), and no warning at all for the committed system files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn cosim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
        .arg("cosim")
        .args(args)
        .output()
        .expect("run nsa-cosim cosim")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The export layer's oscillator fixture, built and packaged into `dir`.
fn oscillator(dir: &Path) -> PathBuf {
    let so = nsa_fmi2_testing::build_release(&["nsa-fmi2-fixture-oscillator"])
        .join("libnsa_fmi2_fixture_oscillator.so");
    nsa_fmi2::export::package::package_library(&so, dir).unwrap_or_else(|e| panic!("{e}"))
}

/// Packages both FMUs with the CLI into `dir` and copies the committed system file there,
/// pointing at them.
fn committed(system: &str, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join("models").join(system)).expect("read");
    let text = text.replace("../target/fmu/", &format!("{}/", dir.display()));
    let p = dir.join(system);
    std::fs::write(&p, text).expect("write");
    p
}

fn package(dir: &Path) {
    let out = Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
        .args(["fmu", "--out"])
        .arg(dir)
        .output()
        .expect("run nsa-cosim fmu");
    assert!(out.status.success(), "fmu: {}", stderr(&out));
}

#[test]
fn an_fmu_that_ends_the_simulation_ends_the_run_with_exit_0() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fmu = oscillator(dir.path());
    let sys = dir.path().join("ends.toml");
    std::fs::write(
        &sys,
        format!(
            "[instances.osc]\nfmu = \"{}\"\nstart = {{ stop_at = 0.25 }}\n[simulation]\nstop = 1.0\nstep = 0.1\nrecord = [\"osc.x\"]\n",
            fmu.display()
        ),
    )
    .expect("write");
    let csv = dir.path().join("run.csv");
    let o = cosim(&[
        sys.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
        "--set",
        "osc.F=0",
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("note: terminated by instance 'osc' at t = 0.25")
            && err.contains("the last sample is at t = 0.25")
            && err.contains("to t = 0.25"),
        "{err}"
    );
    let text = std::fs::read_to_string(&csv).expect("csv");
    let last = text.lines().last().expect("rows");
    assert!(last.starts_with("0.25,"), "last row {last}");
    assert_eq!(
        text.lines().count(),
        1 + 4,
        "header and t = 0, 0.1, 0.2, 0.25: {text}"
    );

    let o = cosim(&[sys.to_str().unwrap(), "--json", "--set", "osc.F=0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(j["terminated"]["instance"], "osc");
    assert_eq!(j["terminated"]["time"], 0.25);
    assert_eq!(j["end_time"], 0.25);
    // Without stop_at: "terminated" is null.
    let o = cosim(&[sys.to_str().unwrap(), "--json", "--set", "osc.stop_at=10"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert!(j["terminated"].is_null(), "{j}");
    assert_eq!(j["end_time"], 1.0);
}

#[test]
fn divergence_is_a_non_zero_exit_naming_instance_variable_and_time() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fmu = oscillator(dir.path());
    let sys = dir.path().join("grow.toml");
    // x = 5e7 t^2 (no spring, no damping, F = 1e8 N on 1 kg) passes 1e6 at t = 0.141 s.
    std::fs::write(
        &sys,
        format!(
            "[instances.osc]\nfmu = \"{}\"\nstart = {{ k = 0.0, c = 0.0, x0 = 0.0, F = 1e8 }}\n[simulation]\nstop = 1.0\nstep = 0.1\nrecord = [\"osc.x\"]\n",
            fmu.display()
        ),
    )
    .expect("write");
    let o = cosim(&[sys.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("instance 'osc' at t = 0.2: the simulation diverged: x = 2000000.0 exceeds the divergence limit 1e6"),
        "{err}"
    );
    let o = cosim(&[sys.to_str().unwrap(), "--divergence-limit", "1e8"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_step_that_does_not_suit_the_controller_sample_period_is_an_error_unless_allowed() {
    let dir = tempfile::tempdir().expect("tempdir");
    package(dir.path());
    let sys = committed("single-joint-tsm.system.toml", dir.path());
    let s = sys.to_str().unwrap();
    // 10 ms against Ts = 1 ms: the single joint is unstable, yet bounded (it used to exit 0).
    let o = cosim(&[s, "--step", "0.01"]);
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("instance 'controller': communication step h = 0.01 s is not a whole fraction of its sample period 0.001 s (parameter 'Ts')")
            && err.contains("--allow-step-mismatch"),
        "{err}"
    );
    let o = cosim(&[
        s,
        "--step",
        "0.01",
        "--stop",
        "0.1",
        "--allow-step-mismatch",
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: ") && err.contains("(parameter 'Ts')"),
        "{err}"
    );
    // Ts = 2 h: every sample instant is a communication point, no finding.
    let o = cosim(&[s, "--step", "0.0005", "--stop", "0.1"]);
    let err = stderr(&o);
    assert!(o.status.success() && !err.contains("warning"), "{err}");
}

/// Numbers in messages are printed shortest (`1e-300`), never as 300 digits, and each cause
/// of an error is printed once.
#[test]
fn messages_print_numbers_shortest_and_each_cause_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    package(dir.path());
    let sys = committed("single-joint-tsm.system.toml", dir.path());
    let o = cosim(&[
        sys.to_str().unwrap(),
        "--stop",
        "0.01",
        "--set",
        "controller.Ts=1e-300",
    ]);
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("1e-300"), "{err}");
    assert!(
        !err.contains("0.00000000000"),
        "a number printed digit by digit: {err}"
    );
    assert!(err.len() < 1000, "{} bytes: {err}", err.len());
}

#[test]
fn the_committed_system_files_run_without_any_warning() {
    let dir = tempfile::tempdir().expect("tempdir");
    package(dir.path());
    for system in [
        "single-joint-tsm.system.toml",
        "single-joint-pd-cascade.system.toml",
        "single-joint-pd-paper.system.toml",
        "robot-circle-tsm.system.toml",
        "robot-circle-pd-cascade.system.toml",
        "robot-circle-pd-paper.system.toml",
    ] {
        let sys = committed(system, dir.path());
        let o = cosim(&[sys.to_str().unwrap(), "--stop", "2"]);
        let err = stderr(&o);
        assert!(o.status.success(), "{system}: {err}");
        assert!(!err.contains("warning"), "{system}: {err}");
    }
}
