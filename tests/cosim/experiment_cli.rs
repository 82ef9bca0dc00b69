//! `nsa-cosim experiment --tune-pd / --tune-tsm`: `--json` is honoured (one JSON document on
//! stdout, nothing else) and the tuners report their progress on stderr as they go.

use std::path::Path;
use std::process::Command;

/// The single-joint experiment with a short run and a small tuning budget, in `dir`.
fn small_experiment(dir: &Path) -> std::path::PathBuf {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let text = std::fs::read_to_string(models.join("single-joint-sine.toml")).unwrap();
    let mut out = String::new();
    let mut in_tuning = false;
    for line in text.lines() {
        if line.starts_with('[') {
            in_tuning = line.trim() == "[tuning]";
        }
        let line = if line.starts_with("duration =") {
            "duration = 2.5".to_string()
        } else if line.starts_with("steady_state_window =") {
            "steady_state_window = [1.0, 2.5]".to_string()
        } else if in_tuning && line.starts_with("omega =") {
            "omega = [20.0, 40.0]".to_string()
        } else if in_tuning && line.starts_with("zeta =") {
            "zeta = [0.8]".to_string()
        } else if line.starts_with("max_evaluations =") {
            "max_evaluations = 6".to_string()
        } else {
            line.to_string()
        };
        out.push_str(&line);
        out.push('\n');
    }
    std::fs::copy(models.join("nsa-joint.toml"), dir.join("nsa-joint.toml")).unwrap();
    let file = dir.join("small.toml");
    std::fs::write(&file, out).unwrap();
    file
}

fn tune(flag: &str, json: bool) -> (serde_json::Value, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = small_experiment(dir.path());
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nsa-cosim"));
    cmd.arg("experiment").arg(&file).arg(flag);
    if json {
        cmd.arg("--json");
    }
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{flag}: {stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let v = if json {
        serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{flag} --json: {e}: {stdout}"))
    } else {
        assert!(serde_json::from_str::<serde_json::Value>(&stdout).is_err());
        serde_json::Value::Null
    };
    (v, stderr)
}

#[test]
fn tune_tsm_honours_json_and_reports_progress() {
    let (j, stderr) = tune("--tune-tsm", true);
    let params = j["tsm_params"].as_array().expect("tsm_params");
    assert_eq!(params.len(), 1);
    assert!(params[0]["alpha"].as_f64().unwrap() > 0.0);
    // 25 grid points + at most 6 Nelder–Mead evaluations + the final run.
    let evals = j["evaluations"].as_u64().unwrap();
    assert!((26..=32).contains(&evals), "{evals}");
    assert!(j["metrics"]["rms_error"].is_array());
    assert!(stderr.contains("tuning TSM (closed-loop runs)"), "{stderr}");
    assert!(stderr.contains("/32"), "progress as done/budget: {stderr}");
}

#[test]
fn tune_pd_honours_json_and_reports_progress() {
    let (j, stderr) = tune("--tune-pd", true);
    assert_eq!(j["pd_gains"].as_array().map(Vec::len), Some(1));
    assert!(stderr.contains("tuning PD (closed-loop runs)"), "{stderr}");
    assert!(stderr.contains("/9"), "progress as done/budget: {stderr}");
    let (_, plain) = tune("--tune-pd", false);
    assert!(plain.contains("tuning PD"), "{plain}");
}

#[test]
fn tune_pd_paper_prints_the_law_with_its_damping() {
    let (j, stderr) = tune_with(&["--tune", "pd-paper"], true);
    assert_eq!(j["law"], "pd-paper");
    assert_eq!(j["joints"].as_array().map(Vec::len), Some(1));
    assert!(j["joints"][0]["kp"].as_f64().unwrap() > 0.0);
    let probe = &j["step_probe"];
    assert_eq!(probe["overshoot"].as_array().map(Vec::len), Some(1));
    assert!(probe["damping_ratio"][0].as_f64().is_some());
    assert!(
        stderr.contains("tuning pd-paper (closed-loop runs)"),
        "{stderr}"
    );
    let (plain, _) = tune_with(&["--tune", "pd-paper"], false);
    let plain = plain.as_str().expect("stdout").to_string();
    assert!(plain.contains("law = \"pd-paper\""), "{plain}");
    assert!(plain.contains("damping ratio"), "{plain}");
    let (_, err) = tune_with(&["--tune", "pid"], false);
    assert!(err.contains("--tune pid: unknown law"), "{err}");
}

/// Runs `experiment small.toml ARGS [--json]`: (the JSON document, or stdout as a string, and
/// stderr); a failing run gives (Null, stderr).
fn tune_with(args: &[&str], json: bool) -> (serde_json::Value, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = small_experiment(dir.path());
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nsa-cosim"));
    cmd.arg("experiment").arg(&file).args(args);
    if json {
        cmd.arg("--json");
    }
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    if !out.status.success() {
        return (serde_json::Value::Null, stderr);
    }
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let v = if json {
        serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{args:?} --json: {e}: {stdout}"))
    } else {
        serde_json::Value::String(stdout)
    };
    (v, stderr)
}
