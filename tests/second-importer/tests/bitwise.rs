//! Our two FMUs, imported and coupled by the `fmi` crate (an importer independent of ours),
//! give bit for bit the CSV that `nsa-cosim cosim` writes for the same system file.
//!
//! Needs the release binary of the workspace (`cargo build --release`, or `$NSA_COSIM`); the
//! test packages the FMUs with it into `target/fmu`, where the system files look for them.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use nsa_second_importer::{first_difference, read_csv, run_system, Recording};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn nsa_cosim() -> PathBuf {
    let exe = std::env::var_os("NSA_COSIM")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target/release/nsa-cosim"));
    assert!(
        exe.is_file(),
        "{} is missing: build the workspace first (cargo build --release) or set NSA_COSIM",
        exe.display()
    );
    exe
}

fn run(cmd: &mut Command) {
    let out = cmd.current_dir(root()).output().expect("nsa-cosim runs");
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Packages the FMUs once per test process (`nsa-cosim fmu`, default `target/fmu`).
fn package_fmus() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| run(Command::new(nsa_cosim()).arg("fmu")));
}

/// `nsa-cosim cosim SYSTEM --out CSV [extra...]`, read back.
fn ours(system: &Path, extra: &[&str]) -> Recording {
    package_fmus();
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("nsa.csv");
    run(Command::new(nsa_cosim())
        .arg("cosim")
        .arg(system)
        .arg("--out")
        .arg(&csv)
        .args(extra));
    read_csv(&csv).unwrap()
}

fn theirs(system: &Path, stop: Option<f64>) -> Recording {
    package_fmus();
    run_system(system, stop).unwrap_or_else(|e| panic!("the fmi crate's run: {e}"))
}

fn assert_bitwise_over_12_s(system: &str) {
    let system = root().join(system);
    let ours = ours(&system, &[]);
    let theirs = theirs(&system, None);
    let last = theirs.rows.last().expect("recorded rows")[0];
    assert_eq!(last, 12.0, "the system file's run is 12 s long");
    assert!(theirs.header.len() > 1, "variables are recorded");
    if let Some(d) = first_difference(&ours, &theirs) {
        panic!("{}: nsa-cosim vs the fmi crate: {d}", system.display());
    }
}

#[test]
fn single_joint_tsm_12_s_is_bitwise_nsa_cosims() {
    assert_bitwise_over_12_s("models/single-joint-tsm.system.toml");
}

#[test]
fn robot_circle_tsm_12_s_is_bitwise_nsa_cosims() {
    assert_bitwise_over_12_s("models/robot-circle-tsm.system.toml");
}

/// The comparison can fail: our master run with one gain changed in its last bits
/// (`--set`) differs from the fmi crate's run of the file as written.
#[test]
fn a_gain_changed_in_the_last_bits_is_seen() {
    let system = root().join("models/single-joint-tsm.system.toml");
    let changed = format!(
        "controller.alpha[1]={:?}",
        f64::from_bits(40f64.to_bits() + 1)
    );
    let ours = ours(&system, &["--stop", "1", "--set", &changed]);
    let theirs = theirs(&system, Some(1.0));
    let d = first_difference(&ours, &theirs).expect("a difference");
    assert!(d.contains("row "), "{d}");
}

#[test]
fn one_ulp_anywhere_is_a_difference() {
    let a = Recording {
        header: vec!["time".into(), "x".into()],
        rows: vec![vec![0.0, 1.0], vec![0.01, 2.0]],
    };
    let mut b = Recording {
        header: a.header.clone(),
        rows: a.rows.clone(),
    };
    assert_eq!(first_difference(&a, &b), None);
    b.rows[1][1] = f64::from_bits(2f64.to_bits() + 1);
    let d = first_difference(&a, &b).expect("one ulp differs");
    assert!(d.contains("row 1") && d.contains("'x'"), "{d}");
    b.rows[1][1] = 2.0;
    assert_eq!(first_difference(&a, &b), None);
    b.header[1] = "y".into();
    assert!(first_difference(&a, &b).unwrap().contains("headers differ"));
}
