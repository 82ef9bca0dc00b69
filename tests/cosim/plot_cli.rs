//! A user's own run, recorded by `nsa-cosim cosim --out` (0.3 s of the single-joint TSM system
//! file on the packaged FMUs): `nsa-cosim plot` draws it from the CSV and from the MCAP, names
//! an unknown variable and lists the recorded ones; the MCAP carries the provenance, the units
//! of every recorded variable and the system file's text; and the shipped Foxglove layout
//! plots topics and fields that the recorder writes.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn cli() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("run nsa-cosim");
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Width and height from the IHDR chunk of a PNG file, after checking the signature.
fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    if bytes.len() < 24 || &bytes[..8] != b"\x89PNG\r\n\x1a\n" || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let w = u32::from_be_bytes(bytes[16..20].try_into().ok()?);
    let h = u32::from_be_bytes(bytes[20..24].try_into().ok()?);
    Some((w, h))
}

/// Packages the FMUs into `dir/fmu`, writes the single-joint TSM system file pointing at them
/// and records 0.3 s of it to `dir/run.csv` and `dir/run.mcap`. Returns the system file.
fn record_a_run(dir: &Path) -> PathBuf {
    run_ok(cli().args(["fmu", "--out"]).arg(dir.join("fmu")));
    let text = std::fs::read_to_string(root().join("models/single-joint-tsm.system.toml"))
        .expect("system file");
    let text = text.replace("../target/fmu/", "fmu/");
    let sys = dir.join("single-joint-tsm.system.toml");
    std::fs::write(&sys, text).expect("write system file");
    for out in ["run.csv", "run.mcap"] {
        run_ok(
            cli()
                .arg("cosim")
                .arg(&sys)
                .args(["--stop", "0.3", "--out"])
                .arg(dir.join(out)),
        );
    }
    sys
}

/// The metadata records of an MCAP file by name.
fn mcap_metadata(bytes: &[u8]) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    for rec in mcap::read::LinearReader::new(bytes).expect("mcap") {
        if let mcap::records::Record::Metadata(m) = rec.expect("record") {
            out.insert(m.name, m.metadata);
        }
    }
    out
}

/// topic → the fields of its messages (without `time`).
fn mcap_fields(bytes: &[u8]) -> BTreeMap<String, BTreeSet<String>> {
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).expect("mcap") {
        let m = m.expect("message");
        let obj: serde_json::Map<String, serde_json::Value> =
            serde_json::from_slice(&m.data).expect("JSON message");
        out.entry(m.channel.topic.clone())
            .or_default()
            .extend(obj.keys().filter(|k| *k != "time").cloned());
    }
    out
}

/// `/topic."field"` (or `/topic.field`) → (topic, field).
fn split_path(p: &str) -> (String, String) {
    let rest = p
        .strip_prefix('/')
        .unwrap_or_else(|| panic!("{p}: no leading /"));
    let (topic, field) = rest
        .split_once('.')
        .unwrap_or_else(|| panic!("{p}: no field"));
    (topic.to_string(), field.trim_matches('"').to_string())
}

#[test]
fn plot_a_users_run_and_check_what_the_recording_carries() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let sys = record_a_run(d);

    // From the CSV and from the MCAP, a PNG of real size; by full or short variable name.
    for (rec, ys, png) in [
        (
            "run.csv",
            vec!["plant.q_l[1]", "controller.tau_m[1]"],
            "csv.png",
        ),
        (
            "run.mcap",
            vec!["q_l[1]", "controller.s[1]", "phi[1]"],
            "mcap.png",
        ),
    ] {
        let mut cmd = cli();
        cmd.arg("plot").arg(d.join(rec)).arg("--y");
        cmd.args(&ys).arg("--out").arg(d.join(png));
        let stdout = run_ok(&mut cmd);
        assert!(stdout.contains(png), "{stdout}");
        let bytes = std::fs::read(d.join(png)).expect("png written");
        let (w, h) = png_size(&bytes).unwrap_or_else(|| panic!("{png} is not a PNG"));
        assert_eq!(w, 1400, "{png}");
        assert_eq!(h, 120 + 320 * ys.len() as u32, "{png}");
        assert!(bytes.len() > 20_000, "{png}: only {} bytes", bytes.len());
    }
    // Without --out: next to the recording.
    run_ok(
        cli()
            .arg("plot")
            .arg(d.join("run.mcap"))
            .args(["--y", "plant.q_l[1]"]),
    );
    assert!(png_size(&std::fs::read(d.join("run.png")).expect("run.png")).is_some());

    // An unknown variable: named as written, the recorded ones listed, nothing written.
    for rec in ["run.csv", "run.mcap"] {
        let out = cli()
            .arg("plot")
            .arg(d.join(rec))
            .args(["--y", "plant.q_l[1]", "plant.q_link[1]", "--out"])
            .arg(d.join("bad.png"))
            .output()
            .expect("run plot");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success(),
            "{rec}: plot of an unknown variable succeeded"
        );
        assert!(
            stderr.contains("no variable 'plant.q_link[1]'")
                && stderr.contains("plant.q_l[1]")
                && stderr.contains("controller.tau_m[1]")
                && stderr.contains(rec),
            "{rec}: unclear error:\n{stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!d.join("bad.png").exists());
    }

    // The MCAP's metadata: provenance, units from the FMUs, the system file.
    let bytes = std::fs::read(d.join("run.mcap")).expect("mcap");
    let meta = mcap_metadata(&bytes);
    let prov = &meta["provenance"];
    assert_eq!(prov["version"], env!("CARGO_PKG_VERSION"));
    assert!(
        prov["date"].ends_with('Z') && prov["date"].starts_with("20"),
        "{prov:?}"
    );
    assert_eq!(prov["machine.os"], std::env::consts::OS);
    assert!(!prov["commit"].is_empty());
    let units = &meta["units"];
    for (var, unit) in [
        ("plant.q_l[1]", "rad"),
        ("plant.tau_k[1]", "N.m"),
        ("controller.tau_m[1]", "N.m"),
    ] {
        assert_eq!(units.get(var).map(String::as_str), Some(unit), "{units:?}");
    }
    let system = &meta["system"];
    assert_eq!(
        system["text"],
        std::fs::read_to_string(&sys).expect("system file")
    );
    assert!(system["path"].ends_with("single-joint-tsm.system.toml"));

    // The Foxglove layout plots only what the recorder writes: each path's topic is a
    // channel, its field a recorded variable of that instance, and every channel is plotted.
    let fields = mcap_fields(&bytes);
    let layout: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("assets/foxglove-layout.json"))
            .expect("assets/foxglove-layout.json"),
    )
    .expect("layout is JSON");
    let mut plotted = BTreeSet::new();
    let configs = layout["configById"].as_object().expect("configById");
    assert!(!configs.is_empty());
    for (id, cfg) in configs {
        let paths = cfg["paths"].as_array().expect("paths");
        assert!(!paths.is_empty(), "{id}");
        for p in paths {
            let (topic, field) = split_path(p["value"].as_str().expect("path value"));
            let known = fields.get(&topic).unwrap_or_else(|| {
                panic!(
                    "{id}: topic '{topic}' is not recorded (channels: {:?})",
                    fields.keys()
                )
            });
            assert!(
                known.contains(&field),
                "{id}: '{topic}' has no field '{field}': {known:?}"
            );
            plotted.insert(topic);
        }
    }
    assert_eq!(plotted, fields.keys().cloned().collect::<BTreeSet<_>>());
}
