//! Hardening of the master's import side (issue 12): each FMU's model description is parsed
//! once per run and its archive unpacked once, however many instances it has.

use nsa_master::run::load_and_initialize;
use nsa_master::{run_file, RunOptions, SystemSpec};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Builds the export layer's oscillator fixture once and packages it as `Oscillator.fmu`.
fn oscillator_fmu() -> &'static Path {
    static FMU: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &FMU.get_or_init(|| {
        let so = nsa_fmi2_testing::build_release(&["nsa-fmi2-fixture-oscillator"])
            .join("libnsa_fmi2_fixture_oscillator.so");
        let dir = tempfile::tempdir().expect("tempdir");
        let fmu = nsa_fmi2::export::package::package_library(&so, dir.path())
            .unwrap_or_else(|e| panic!("{e}"));
        (dir, fmu)
    })
    .1
}

fn write_system(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    let text = text.replace("OSC", &oscillator_fmu().display().to_string());
    std::fs::write(&p, text).expect("write system");
    p
}

const THREE_OSCILLATORS: &str = r#"connections = ["a.x -> b.F", "b.x -> c.F"]
[instances.a]
fmu = "OSC"
[instances.b]
fmu = "OSC"
[instances.c]
fmu = "OSC"
[simulation]
stop = 0.5
step = 0.1
record = ["a.x", "c.x"]
"#;

#[test]
fn each_description_is_parsed_once_per_run_and_each_fmu_unpacked_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let sys = write_system(dir.path(), "three.toml", THREE_OSCILLATORS);
    oscillator_fmu();
    let before = nsa_fmi2::xml_read::parses_on_this_thread();
    let r = run_file(&sys, &RunOptions::default(), &mut |_| {}).expect("runs");
    assert!(r.stats.steps > 0);
    assert_eq!(
        nsa_fmi2::xml_read::parses_on_this_thread() - before,
        1,
        "three instances of one FMU: one parse for the check and the load together"
    );

    // One unpacked copy for the three instances.
    let spec = SystemSpec::load(&sys).expect("spec");
    let checked = nsa_master::check::check(&spec, &[]).expect("check");
    let unpack = tempfile::tempdir().expect("unpack dir");
    let opts = RunOptions {
        unpack_in: Some(unpack.path().to_path_buf()),
        ..Default::default()
    };
    let loaded = load_and_initialize(&checked, &opts).expect("load");
    assert_eq!(loaded.instances.len(), 3);
    assert_eq!(loaded.fmus.len(), 1);
    assert_eq!(std::fs::read_dir(unpack.path()).expect("ls").count(), 1);
    drop(loaded);
    assert_eq!(std::fs::read_dir(unpack.path()).expect("ls").count(), 0);
}
