//! `nsa-cosim verify` refuses arguments that would pass vacuously or crash (issue 12, item 6):
//! `--cases 0` and `--threads` above the limit are argument errors before anything runs.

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

#[test]
fn verify_refuses_zero_cases_and_absurd_thread_counts_without_running() {
    let (out, dir) = verify(&["--monolithic", "--cases", "0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "--cases 0 must fail: {err}");
    assert!(err.contains("--cases") && err.contains("vacuous"), "{err}");
    assert!(
        !dir.path().join("claims.json").exists() && !dir.path().join("claims.md").exists(),
        "nothing is written"
    );
    let (out, _dir) = verify(&["--monolithic", "--threads", "50000"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--threads") && err.contains("limit of 1024") && !err.contains("panicked"),
        "{err}"
    );
}
