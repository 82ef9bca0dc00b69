//! The binary as the pip wheel installs it (`<prefix>/bin/nsa-cosim` with the prebuilt FMU
//! libraries and the experiment files in `<prefix>/share/nsa-cosim/`, src/cmd/install.rs):
//! `fmu`, `verify` and `reproduce` run from a directory outside the source tree with no cargo
//! on PATH; a wrong `NSA_COSIM_FMU_DIR` / `NSA_COSIM_MODELS_DIR` is an error naming it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if src.is_dir() {
            copy_dir(&src, &dst);
        } else {
            std::fs::copy(&src, &dst).unwrap();
        }
    }
}

/// `<tmp>/prefix/{bin/nsa-cosim, share/nsa-cosim/{lib*.so, models/}}`, as the wheel lays it out.
fn installed(tmp: &Path) -> PathBuf {
    let prefix = tmp.join("prefix");
    let (bin, share) = (prefix.join("bin"), prefix.join("share").join("nsa-cosim"));
    std::fs::create_dir_all(&bin).unwrap();
    std::fs::create_dir_all(&share).unwrap();
    std::fs::copy(env!("CARGO_BIN_EXE_nsa-cosim"), bin.join("nsa-cosim")).unwrap();
    let libs = nsa_fmi2::export::package::build_workspace_libraries(&root()).unwrap();
    for stem in ["nsa_controller_fmu", "nsa_plant_fmu"] {
        let so = format!("lib{stem}.so");
        std::fs::copy(libs.join(&so), share.join(&so)).unwrap();
    }
    copy_dir(&root().join("models"), &share.join("models"));
    bin.join("nsa-cosim")
}

/// Runs the installed binary in `cwd` (outside the source tree), with a PATH of one empty
/// directory and no CARGO variable: any attempt to build (or to run any other program) fails.
fn run(exe: &Path, cwd: &Path, env: &[(&str, &Path)], args: &[&str]) -> Output {
    let empty_path = exe.parent().unwrap().parent().unwrap().join("empty-path");
    std::fs::create_dir_all(&empty_path).unwrap();
    let mut cmd = Command::new(exe);
    cmd.current_dir(cwd)
        .args(args)
        .env("PATH", &empty_path)
        .env_remove("CARGO")
        .env_remove("NSA_COSIM_FMU_DIR")
        .env_remove("NSA_COSIM_MODELS_DIR");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("run the installed nsa-cosim")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn installed_binary_packages_verifies_and_reproduces_without_cargo() {
    let tmp = tempfile::tempdir().unwrap();
    let exe = installed(tmp.path());
    let work = tmp.path().join("work");
    std::fs::create_dir_all(&work).unwrap();

    let o = run(&exe, &work, &[], &["fmu", "--out", "fmus"]);
    assert!(o.status.success(), "fmu: {}", text(&o));
    for f in ["NsaController.fmu", "NsaRobot.fmu"] {
        let p = work.join("fmus").join(f);
        assert!(p.is_file(), "{} missing: {}", p.display(), text(&o));
        nsa_fmi2::import::read_model_description(&p).unwrap_or_else(|e| panic!("{e}"));
    }

    let o = run(
        &exe,
        &work,
        &[],
        &["verify", "--no-robot", "--cases", "40", "--out", "v"],
    );
    assert!(o.status.success(), "verify: {}", text(&o));
    assert!(work.join("v").join("claims.json").is_file());

    let o = run(&exe, &work, &[], &["reproduce", "--quick", "--out", "r"]);
    assert!(o.status.success(), "reproduce: {}", text(&o));
    let summary = std::fs::read_to_string(work.join("r").join("summary.json")).unwrap();
    assert!(summary.contains("single"), "summary.json: {summary}");
}

#[test]
fn wrong_install_overrides_are_errors_naming_them() {
    let tmp = tempfile::tempdir().unwrap();
    let exe = installed(tmp.path());
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();

    let o = run(
        &exe,
        tmp.path(),
        &[("NSA_COSIM_FMU_DIR", &empty)],
        &["fmu", "--out", "x"],
    );
    assert!(!o.status.success());
    let t = text(&o);
    assert!(
        t.contains("NSA_COSIM_FMU_DIR") && t.contains(&empty.display().to_string()),
        "{t}"
    );
    assert!(t.contains("no FMU library"), "{t}");

    let missing = tmp.path().join("nowhere");
    let o = run(
        &exe,
        tmp.path(),
        &[("NSA_COSIM_MODELS_DIR", &missing)],
        &["verify", "--no-robot", "--cases", "1", "--out", "v"],
    );
    assert!(!o.status.success());
    let t = text(&o);
    assert!(
        t.contains("NSA_COSIM_MODELS_DIR") && t.contains("single-joint-sine.toml"),
        "{t}"
    );
}
