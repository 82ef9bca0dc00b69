//! The deterministic outputs of `nsa-cosim campaign` and `nsa-cosim cosim` are bitwise those
//! recorded in `tests/digests/campaign.sha256` and `tests/digests/cosim.sha256` (see
//! `nsa_report::digest`): a change of any simulation result, metric, finding or exported SSD
//! changes a line.
//!
//! Both tests run on a copy of `models/` in a temporary directory (the working directory of
//! every run), with the FMUs packaged into its `target/fmu/`, where the committed system files
//! find them (`../target/fmu/*.fmu`); the paths the outputs name (the spec and experiment
//! files) are therefore the same relative ones on every machine.
//!
//! Each test also proves it can fail: the same comparison on the outputs with one digit
//! changed reports a difference, and for `cosim` a run with one start value changed
//! (`--set controller.alpha[1]=41`) does not give the recorded recording.

use nsa_report::digest;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `nsa-cosim ARGS` in `dir`; its stdout, after asserting success.
fn run(dir: &Path, args: &[&str]) -> Vec<u8> {
    let out = Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
        .current_dir(dir)
        .env("TMPDIR", dir)
        .args(args)
        .output()
        .expect("run nsa-cosim");
    assert!(
        out.status.success(),
        "nsa-cosim {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// A copy of `models/` (system files, experiments, campaign specs) in a fresh directory, with
/// both FMUs packaged into its `target/fmu/`.
fn tree() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    copy_dir(&root().join("models"), &dir.path().join("models"));
    run(dir.path(), &["fmu", "--out", "target/fmu"]);
    dir
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read models/") {
        let p = e.expect("entry").path();
        let dest = to.join(p.file_name().expect("name"));
        if p.is_dir() {
            copy_dir(&p, &dest);
        } else {
            std::fs::copy(&p, &dest).expect("copy");
        }
    }
}

/// The digest of a file's bytes, or, for a `:deterministic` name, of the deterministic part
/// of the JSON document.
fn digest_of(name: &str, bytes: &[u8]) -> String {
    if name.ends_with(".json:deterministic") {
        let text = std::str::from_utf8(bytes).expect("JSON is UTF-8");
        let volatile: &[&str] = if name.starts_with("cosim/") {
            &digest::VOLATILE_COSIM
        } else {
            &digest::VOLATILE_TOP
        };
        let det =
            digest::deterministic_json(text, volatile).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        digest::sha256_hex(det.as_bytes())
    } else {
        digest::sha256_hex(bytes)
    }
}

/// The outputs `(name, bytes)` as digest lines, compared with the recorded file `recorded`
/// (under tests/digests/); then the same with one digit of one output changed, which must
/// differ.
fn check_recorded(recorded: &str, outputs: &[(String, Vec<u8>)], what: &str) {
    let text = digest::lines(
        outputs
            .iter()
            .map(|(n, b)| (n.clone(), digest_of(n, b)))
            .collect(),
    );
    let path = root().join("tests/digests").join(recorded);
    let want = std::fs::read_to_string(&path).expect("recorded digests");
    assert!(
        text == want,
        "the deterministic outputs of {what} changed. If that is intended, record the new \
         digests in {}:\n--- recorded\n{want}--- this run\n{text}",
        path.display()
    );
    // One digit of the first output that has one, changed: the check fails.
    let (name, bytes) = outputs
        .iter()
        .find(|(_, b)| b.iter().any(u8::is_ascii_digit))
        .expect("an output with a digit");
    let mut mutated = bytes.clone();
    let at = mutated
        .iter()
        .rposition(u8::is_ascii_digit)
        .expect("a digit");
    mutated[at] = if mutated[at] == b'9' {
        b'1'
    } else {
        mutated[at] + 1
    };
    let mutant = digest::lines(
        outputs
            .iter()
            .map(|(n, b)| {
                let b = if n == name { &mutated } else { b };
                (n.clone(), digest_of(n, b))
            })
            .collect(),
    );
    assert_ne!(
        mutant, want,
        "{name} with one digit changed passes the check"
    );
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Both shipped campaign specs with one sampled case (plus the spec's corners), through the
/// FMUs and monolithically: the `--json` document, `results.csv` and `summary.json`.
#[test]
fn campaign_outputs_are_the_recorded_ones() {
    let dir = tree();
    let mut outputs = Vec::new();
    for spec in ["single-joint", "robot-circle"] {
        let mut documents = Vec::new();
        for through in ["fmu", "monolithic"] {
            let out = format!("out/{spec}/{through}");
            let file = format!("models/campaigns/{spec}.toml");
            let mut args = vec![
                "campaign",
                &file,
                "--cases",
                "1",
                "--through",
                through,
                "--threads",
                "2",
                "--json",
                "--out",
                &out,
            ];
            if through == "fmu" {
                args.extend(["--fmus", "target/fmu"]);
            }
            let json = run(dir.path(), &args);
            let name = |f: &str| format!("campaign/{spec}/{through}/{f}");
            let out = dir.path().join(&out);
            outputs.push((name("results.csv"), read(&out.join("results.csv"))));
            outputs.push((
                name("summary.json:deterministic"),
                read(&out.join("summary.json")),
            ));
            let doc: serde_json::Value = serde_json::from_slice(&json).expect("--json document");
            documents.push(doc);
            outputs.push((name("document.json:deterministic"), json));
        }
        // Through the FMUs the results are the monolithic ones.
        assert_eq!(documents[0]["results"], documents[1]["results"], "{spec}");
    }
    check_recorded("campaign.sha256", &outputs, "`campaign`");
}

/// Every committed system file run as it is (the CSV recording and the `--json` result), with
/// the other two algorithms, with overrides, and exported as SSP (its `SystemStructure.ssd`);
/// the exported `.ssp` runs to the same recording.
#[test]
fn cosim_outputs_are_the_recorded_ones() {
    let dir = tree();
    let d = dir.path();
    std::fs::create_dir_all(d.join("out")).expect("mkdir");
    let mut outputs = Vec::new();
    let mut systems: Vec<String> = std::fs::read_dir(d.join("models"))
        .expect("models/")
        .filter_map(|e| {
            let n = e.ok()?.file_name().into_string().ok()?;
            n.strip_suffix(".system.toml").map(str::to_string)
        })
        .collect();
    systems.sort();
    assert_eq!(systems.len(), 6, "{systems:?}");
    // (output name, extra arguments)
    let mut runs: Vec<(String, String, Vec<&str>)> = Vec::new();
    for s in &systems {
        runs.push((s.clone(), s.clone(), vec![]));
    }
    for s in ["single-joint-tsm", "robot-circle-tsm"] {
        runs.push((
            format!("{s}-gauss-seidel"),
            s.into(),
            vec!["--algorithm", "gauss-seidel"],
        ));
        runs.push((
            format!("{s}-adaptive"),
            s.into(),
            vec!["--algorithm", "adaptive", "--stop", "2"],
        ));
    }
    let set = [
        "--set",
        "plant.mismatch_link_inertia=1.3",
        "--set",
        "controller.law=1",
        "--stop",
        "3",
        "--step",
        "0.0005",
    ];
    runs.push((
        "single-joint-tsm-set".into(),
        "single-joint-tsm".into(),
        set.to_vec(),
    ));
    for (name, system, extra) in &runs {
        let file = format!("models/{system}.system.toml");
        let csv = format!("out/{name}.csv");
        let mut args = vec!["cosim", file.as_str(), "--json", "--out", csv.as_str()];
        args.extend(extra.iter().copied());
        let json = run(d, &args);
        outputs.push((format!("cosim/{name}.csv"), read(&d.join(&csv))));
        outputs.push((format!("cosim/{name}.json:deterministic"), json));
    }
    // Export as SSP, as it is and with overrides; the export of the file as it is runs to the
    // same recording as the file.
    let mut exports: Vec<(String, String, Vec<&str>)> = systems
        .iter()
        .map(|s| (s.clone(), s.clone(), vec![]))
        .collect();
    exports.push((
        "robot-circle-tsm-set".into(),
        "robot-circle-tsm".into(),
        vec![
            "--set",
            "plant.mismatch_payload=2",
            "--stop",
            "5",
            "--algorithm",
            "adaptive",
        ],
    ));
    for (name, system, extra) in &exports {
        let file = format!("models/{system}.system.toml");
        let ssp = format!("out/{name}.ssp");
        let mut args = vec!["cosim", file.as_str(), "--export-ssp", ssp.as_str()];
        args.extend(extra.iter().copied());
        run(d, &args);
        outputs.push((format!("cosim/{name}.ssd"), ssd_of(&d.join(&ssp))));
        if extra.is_empty() {
            let csv = format!("out/{name}-ssp.csv");
            run(d, &["cosim", ssp.as_str(), "--out", csv.as_str()]);
            assert!(
                read(&d.join(&csv)) == read(&d.join(format!("out/{name}.csv"))),
                "{name}: the exported .ssp records otherwise than the system file"
            );
        }
    }
    check_recorded("cosim.sha256", &outputs, "`cosim`");
    // One start value changed: the recording is another.
    let args = [
        "cosim",
        "models/single-joint-tsm.system.toml",
        "--out",
        "out/mutant.csv",
        "--set",
        "controller.alpha[1]=41",
    ];
    run(d, &args);
    assert!(
        read(&d.join("out/mutant.csv")) != read(&d.join("out/single-joint-tsm.csv")),
        "alpha[1] = 41 records what alpha[1] = 40 does"
    );
}

/// `SystemStructure.ssd` of an exported `.ssp`.
fn ssd_of(ssp: &Path) -> Vec<u8> {
    use std::io::Read;
    let f = std::fs::File::open(ssp).expect("open .ssp");
    let mut z = zip::ZipArchive::new(f).expect("an .ssp is a zip archive");
    let mut e = z
        .by_name("SystemStructure.ssd")
        .expect("SystemStructure.ssd in the .ssp");
    let mut bytes = Vec::new();
    e.read_to_end(&mut bytes).expect("read SystemStructure.ssd");
    bytes
}
