//! The split by side (features `export`, `import`, `package`): an FMU crate depends on the
//! export side only, so it compiles neither zip, libloading, tempfile, the C shim's `cc` nor
//! the packager. Checked on the workspace's real dependency graph (`cargo tree`, offline).

use std::process::Command;

/// The normal (non-dev) dependencies of `package`, one crate name per line.
fn normal_deps(package: &str) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "tree",
            "--offline",
            "--locked",
            "-e",
            "normal,build",
            "--prefix",
            "none",
            "-p",
            package,
        ])
        .output()
        .expect("run cargo tree");
    assert!(
        out.status.success(),
        "cargo tree -p {package}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

#[test]
fn the_fmu_crates_do_not_depend_on_the_import_side() {
    for fmu in [
        "nsa-plant-fmu",
        "nsa-controller-fmu",
        "nsa-fmi2-fixture-oscillator",
    ] {
        let deps = normal_deps(fmu);
        assert!(deps.iter().any(|d| d == "nsa-fmi2"), "{fmu}: {deps:?}");
        for import_only in ["zip", "libloading", "tempfile", "cc"] {
            assert!(
                !deps.iter().any(|d| d == import_only),
                "{fmu} depends on {import_only}: {deps:?}"
            );
        }
    }
}

#[test]
fn the_master_has_the_import_side() {
    let deps = normal_deps("nsa-master");
    for d in ["zip", "libloading", "nsa-fmi2"] {
        assert!(
            deps.iter().any(|x| x == d),
            "nsa-master lacks {d}: {deps:?}"
        );
    }
}
