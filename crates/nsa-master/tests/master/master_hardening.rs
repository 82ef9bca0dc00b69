//! The master's import side does bounded work per FMU: each FMU's model description is parsed
//! once per run and its archive unpacked once, however many instances it has.

use nsa_master::run::load_and_initialize;
use nsa_master::{run_file, RunOptions, SystemSpec};
use std::path::{Path, PathBuf};

use nsa_fmi2_testing::oscillator_fmu;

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
    let checked = nsa_master::check::check(&spec).expect("check");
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

#[test]
fn an_ssd_above_the_size_limit_is_refused_before_it_is_read_whole() {
    use std::io::Write;
    let dir = tempfile::tempdir().expect("tempdir");
    let ssp = dir.path().join("bomb.ssp");
    let limit = nsa_fmi2::import::DEFAULT_MAX_DESCRIPTION_BYTES;
    let mut ssd = br#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="s"><ssd:System name="s"/></ssd:SystemStructureDescription>"#
        .to_vec();
    ssd.resize(limit as usize + 1, b' ');
    let mut z = zip::ZipWriter::new(std::fs::File::create(&ssp).expect("create"));
    let o = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    z.start_file("SystemStructure.ssd", o).expect("entry");
    z.write_all(&ssd).expect("write");
    z.finish().expect("finish");
    assert!(std::fs::metadata(&ssp).expect("meta").len() < (1 << 20));
    let err = nsa_master::ssp::import_ssp(&ssp).expect_err("refused");
    let t = err.to_string();
    for part in [
        ssp.display().to_string(),
        "SystemStructure.ssd".into(),
        limit.to_string(),
        "NSA_MAX_DESCRIPTION_BYTES".into(),
    ] {
        assert!(t.contains(&part), "{part} missing in: {t}");
    }
}

/// Rewrites the .ssp `from` into `to`: the FMU entry renamed to `fmu_entry` and every
/// component source in the SSD set to `source`.
fn rewrite_ssp(from: &Path, to: &Path, fmu_entry: &str, source: &str) {
    use std::io::{Read, Write};
    let mut a = zip::ZipArchive::new(std::fs::File::open(from).expect("open")).expect("zip");
    let mut z = zip::ZipWriter::new(std::fs::File::create(to).expect("create"));
    let o = zip::write::SimpleFileOptions::default();
    for i in 0..a.len() {
        let mut e = a.by_index(i).expect("entry");
        let name = e.name().expect("name").to_string();
        let mut bytes = Vec::new();
        e.read_to_end(&mut bytes).expect("read");
        if name == "SystemStructure.ssd" {
            let text = String::from_utf8(bytes).expect("utf8");
            let start = text.find("source=\"").expect("a source") + 8;
            let end = start + text[start..].find('"').expect("end");
            let text = format!("{}{}{}", &text[..start], source, &text[end..]);
            z.start_file(name, o).expect("entry");
            z.write_all(text.as_bytes()).expect("write");
        } else if name.ends_with(".fmu") {
            z.start_file(fmu_entry, o).expect("entry");
            z.write_all(&bytes).expect("write");
        } else if !name.ends_with('/') {
            z.start_file(name, o).expect("entry");
            z.write_all(&bytes).expect("write");
        }
    }
    z.finish().expect("finish");
}

#[test]
fn ssp_component_sources_stay_inside_the_archive_and_are_percent_decoded() {
    let dir = tempfile::tempdir().expect("tempdir");
    let sys = write_system(
        dir.path(),
        "one.toml",
        "[instances.osc]\nfmu = \"OSC\"\n[simulation]\nstop = 0.5\nstep = 0.1\n",
    );
    let spec = SystemSpec::load(&sys).expect("spec");
    let ssp = dir.path().join("one.ssp");
    nsa_master::ssp::export_ssp(&spec, &ssp).expect("export");

    // `%20` is a space.
    let spaced = dir.path().join("spaced.ssp");
    rewrite_ssp(
        &ssp,
        &spaced,
        "resources/my osc.fmu",
        "resources/my%20osc.fmu",
    );
    let spec = nsa_master::ssp::import_ssp(&spaced).expect("a source with %20 loads");
    let inst = &spec.instances["osc"];
    assert!(spec.fmu_path(inst).ends_with("resources/my osc.fmu"));
    nsa_master::check::check(&spec).expect("and checks");

    // Outside the archive: refused, naming the file, the component and the source.
    let outside = oscillator_fmu().display().to_string();
    for source in [
        "../../Oscillator.fmu".to_string(),
        "resources/../../x.fmu".to_string(),
        format!("file://{outside}"),
        outside.clone(),
        "http://example.invalid/x.fmu".to_string(),
    ] {
        let bad = dir.path().join("bad.ssp");
        rewrite_ssp(&ssp, &bad, "resources/Oscillator.fmu", &source);
        let err = nsa_master::ssp::import_ssp(&bad)
            .map(|_| ())
            .expect_err(&format!("source {source} must be refused"));
        let t = err.to_string();
        assert!(
            t.contains(&bad.display().to_string())
                && t.contains("component 'osc'")
                && t.contains(&source),
            "{t}"
        );
    }
}

#[test]
fn an_fmu_that_warns_at_every_step_gets_one_note_with_the_count() {
    use nsa_fmi2_testing::fixture::LinearFmu;
    let dir = tempfile::tempdir().expect("tempdir");
    let warns = LinearFmu {
        warn_every_step: true,
        ..LinearFmu::integrator("Warner")
    };
    let fmu = dir.path().join("Warner.fmu");
    warns.build(dir.path(), &fmu).expect("build the fixture");
    let quiet = LinearFmu::integrator("Quiet");
    let quiet_fmu = dir.path().join("Quiet.fmu");
    quiet
        .build(dir.path(), &quiet_fmu)
        .expect("build the fixture");
    let sys = dir.path().join("warns.toml");
    std::fs::write(
        &sys,
        format!(
            "connections = [\"w.y -> q.u\"]\n[instances.w]\nfmu = \"{}\"\nstart = {{ u = 1.0 }}\n[instances.q]\nfmu = \"{}\"\n[simulation]\nstop = 1.0\nstep = 0.1\n",
            fmu.display(),
            quiet_fmu.display()
        ),
    )
    .expect("write");
    let r = run_file(&sys, &RunOptions::default(), &mut |_| {}).expect("a warning is a success");
    assert_eq!(r.stats.steps, 10);
    let notes: Vec<&String> = r
        .notes
        .iter()
        .filter(|n| n.contains("fmi2Warning"))
        .collect();
    assert_eq!(notes.len(), 1, "{:?}", r.notes);
    assert!(
        notes[0].contains("instance 'w'")
            && notes[0].contains("10 times")
            && notes[0].contains("t = 0"),
        "{}",
        notes[0]
    );
}
