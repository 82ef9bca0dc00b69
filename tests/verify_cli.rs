//! `nsa-cosim verify`: writes the claims table (markdown + JSON of the documented shape) and
//! exits 0 when every check meets its expectation; the traces come from the two FMUs through
//! nsa-master (default) or the monolithic loop (`--monolithic`).

use std::process::Command;

fn verify(args: &[&str]) -> (std::process::Output, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
        .arg("verify")
        .args(args)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    (out, dir)
}

fn check_json(text: &str, cases: u64) -> serde_json::Value {
    let j: serde_json::Value = serde_json::from_str(text).unwrap();
    assert_eq!(j["cases"].as_u64(), Some(cases));
    assert_eq!(j["violations"].as_u64(), Some(0));
    let checks = j["checks"].as_array().unwrap();
    assert!(checks.len() >= 10);
    for c in checks {
        for key in ["id", "claim", "predicted", "measured", "verdict"] {
            assert!(c.get(key).is_some(), "{key} missing in {c}");
        }
    }
    let verdict = |id: &str| {
        checks
            .iter()
            .find(|c| c["id"] == id)
            .map(|c| c["verdict"].as_str().unwrap_or("").to_string())
            .unwrap_or_default()
    };
    assert_eq!(verdict("eq15-printed"), "does-not-hold");
    assert_eq!(verdict("eq23-printed"), "does-not-hold");
    assert_eq!(verdict("eq24-34-property"), "holds-after-correction");
    j
}

#[test]
fn verify_monolithic_writes_the_claims_table_and_succeeds() {
    let (out, dir) = verify(&["--cases", "24", "--monolithic", "--no-robot", "--json"]);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j = check_json(&String::from_utf8_lossy(&out.stdout), 24);
    assert_eq!(j["trace_source"], "monolithic");
    let md = std::fs::read_to_string(dir.path().join("claims.md")).unwrap();
    assert!(md.contains("| id | claim | paper says |"));
    let file = std::fs::read_to_string(dir.path().join("claims.json")).unwrap();
    check_json(&file, 24);
    assert!(dir.path().join("traces.json").exists());
}

#[test]
fn verify_through_the_fmus_and_the_master() {
    let (out, dir) = verify(&["--cases", "16", "--no-robot"]);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let file = std::fs::read_to_string(dir.path().join("claims.json")).unwrap();
    let j = check_json(&file, 16);
    assert_eq!(j["trace_source"], "cosimulation", "{}", j["notes"]);
}

/// The default invocation, `verify` with no `--out`, from another working directory: the
/// default output directory is relative (`out/verify`), and the system files the trace runs
/// write into `out/verify/scratch/` must still find the FMUs (they once named them by a path
/// relative to the working directory, resolved against the scratch directory instead).
#[test]
fn verify_with_the_default_output_directory() {
    let cwd = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
        .current_dir(cwd.path())
        .args(["verify", "--cases", "8", "--no-robot", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j = check_json(&String::from_utf8_lossy(&out.stdout), 8);
    assert_eq!(j["trace_source"], "cosimulation", "{}", j["notes"]);
    // Progress of the long stages on stderr (one line per tenth when not a terminal).
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("verify: reduced-loop cases: 8/8"),
        "{stderr}"
    );
    assert!(stderr.contains("verify: trace runs"), "{stderr}");
    let dir = cwd.path().join("out").join("verify");
    assert!(dir.join("claims.json").exists());
    assert!(dir.join("fmu").join("NsaRobot.fmu").exists());
}
