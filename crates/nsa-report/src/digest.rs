//! SHA-256 digests of the deterministic outputs of a reproduction: `summary.json` without what
//! measures the machine rather than the model, and every run's CSV, byte for byte.
//!
//! `reproduce` writes them to `DIR/digests.sha256` ([`FILE`]); the digests of the quick mode are
//! recorded in `tests/digests/reproduce-quick.sha256` (checked by `tests/cosim/reproduce_quick.rs`),
//! those of the full run in `tests/digests/reproduce-full.sha256` (checked by
//! `scripts/check-reproduce-digest.sh`). A change of any simulation result, any metric, any
//! verification or campaign number changes a digest.
//!
//! The same digests record the outputs of the `campaign` and `cosim` commands:
//! `tests/digests/campaign.sha256` (both shipped campaign specs, one sampled case plus the
//! corners, through the FMUs and monolithically: the `--json` document, `results.csv` and
//! `summary.json`) and `tests/digests/cosim.sha256` (every committed `models/*.system.toml`:
//! the CSV recording, the `--json` result without its wall time, the exported
//! `SystemStructure.ssd`), both checked by `tests/cosim/output_digests.rs`.
//!
//! One line per file, `<64 hex digits>  <name>`, sorted by name, as `sha256sum` prints them;
//! the summary's line is named [`SUMMARY`], a JSON document's digest of its deterministic part
//! ([`deterministic_json`]) is named `<file>:deterministic`.
//!
//! The outputs of `nsa-cosim verify --json --out DIR` are digested the same way
//! ([`verify_digests`]): `claims.md`, `claims.json`, the JSON printed on stdout ([`STDOUT`]) and,
//! with `--certify`, `certificates.json` without its wall times ([`CERTIFICATES`]). Those of the
//! default run are recorded in `tests/digests/verify.sha256`, those of `verify --certify` in
//! `tests/digests/verify-certify.sha256` (both checked by `tests/cosim/verify_cli.rs`).

use anyhow::Context;
use sha2::{Digest, Sha256};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The digest file in the output directory.
pub const FILE: &str = "digests.sha256";
/// The name of the summary's line: the digest is of [`deterministic_summary`], not the file.
pub const SUMMARY: &str = "summary.json:deterministic";
/// Top-level keys of `summary.json` left out of the digest: the provenance (version, commit,
/// date, machine) and the stage wall times.
pub const VOLATILE_TOP: [&str; 2] = ["provenance", "timings_s"];
/// Keys left out of each entry of `runs` (wall time of the stepping loop) and of `robustness`
/// (wall time, and the thread count, which the results do not depend on).
pub const VOLATILE_ENTRY: [&str; 2] = ["wall_s", "threads"];

/// The name of the line of `verify --json`'s standard output.
pub const STDOUT: &str = "stdout:--json";
/// The name of the line of `certificates.json`: the digest is of the file without its
/// top-level `timing` (the certificates' wall times).
pub const CERTIFICATES: &str = "certificates.json:deterministic";
/// Top-level keys of the `cosim --json` result left out of its digest: the wall time of the
/// run and the step rate computed from it.
pub const VOLATILE_COSIM: [&str; 2] = ["wall_s", "steps_per_s"];

/// Lowercase hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in d {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// `summary.json` without the volatile keys ([`VOLATILE_TOP`], [`VOLATILE_ENTRY`] in `runs` and
/// `robustness`), pretty-printed: the same bytes for the same results on any machine.
pub fn deterministic_summary(summary_json: &str) -> anyhow::Result<String> {
    let mut v = json_object(summary_json, "summary.json")?;
    let top = v
        .as_object_mut()
        .context("summary.json is not a JSON object")?;
    for k in VOLATILE_TOP {
        top.remove(k);
    }
    for list in ["runs", "robustness"] {
        if let Some(entries) = top.get_mut(list).and_then(|l| l.as_array_mut()) {
            for e in entries.iter_mut().filter_map(|e| e.as_object_mut()) {
                for k in VOLATILE_ENTRY {
                    e.remove(k);
                }
            }
        }
    }
    Ok(serde_json::to_string_pretty(&v)? + "\n")
}

/// A JSON document (`what` names it in errors) that must be an object.
fn json_object(text: &str, what: &str) -> anyhow::Result<serde_json::Value> {
    let v: serde_json::Value =
        serde_json::from_str(text).with_context(|| format!("{what} is not valid JSON"))?;
    anyhow::ensure!(v.is_object(), "{what} is not a JSON object");
    Ok(v)
}

/// A JSON object without its top-level keys `volatile`, pretty-printed: what a `campaign`
/// document or a `cosim --json` result ([`VOLATILE_COSIM`]) depends on, the same bytes for the
/// same results on any machine.
pub fn deterministic_json(text: &str, volatile: &[&str]) -> anyhow::Result<String> {
    let mut v = json_object(text, "the document")?;
    if let Some(top) = v.as_object_mut() {
        for k in volatile {
            top.remove(*k);
        }
    }
    Ok(serde_json::to_string_pretty(&v)? + "\n")
}

/// Digest lines `<hex>  <name>` of `(name, hex)` pairs, sorted by name (then digest).
pub fn lines(mut digests: Vec<(String, String)>) -> String {
    digests.sort();
    digests
        .iter()
        .map(|(name, hex)| format!("{hex}  {name}\n"))
        .collect()
}

/// The digest lines of a summary's text and the CSVs `(name, path)`.
pub fn digests(summary_json: &str, csvs: &[(String, PathBuf)]) -> anyhow::Result<String> {
    let mut digests = vec![(
        SUMMARY.to_string(),
        sha256_hex(deterministic_summary(summary_json)?.as_bytes()),
    )];
    for (name, path) in csvs {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        digests.push((name.clone(), sha256_hex(&bytes)));
    }
    Ok(lines(digests))
}

/// `text` (a JSON object) without the top-level keys `volatile`, pretty-printed.
fn without_top_keys(text: &str, volatile: &[&str], what: &str) -> anyhow::Result<String> {
    let mut v: serde_json::Value =
        serde_json::from_str(text).with_context(|| format!("{what} is not valid JSON"))?;
    let top = v
        .as_object_mut()
        .with_context(|| format!("{what} is not a JSON object"))?;
    for k in volatile {
        top.remove(*k);
    }
    Ok(serde_json::to_string_pretty(&v)? + "\n")
}

/// The digest lines of a `verify --json --out dir` run: `claims.md`, `claims.json`, the
/// standard output `stdout` ([`STDOUT`]) and, if the directory has one (`--certify`),
/// `certificates.json` without its `timing` ([`CERTIFICATES`]).
pub fn verify_digests(dir: &Path, stdout: &[u8]) -> anyhow::Result<String> {
    let read = |name: &str| {
        let p = dir.join(name);
        std::fs::read(&p).with_context(|| format!("reading {}", p.display()))
    };
    let mut lines = vec![
        (STDOUT.to_string(), sha256_hex(stdout)),
        ("claims.md".to_string(), sha256_hex(&read("claims.md")?)),
        ("claims.json".to_string(), sha256_hex(&read("claims.json")?)),
    ];
    if dir.join("certificates.json").exists() {
        let text = String::from_utf8(read("certificates.json")?)
            .context("certificates.json is not UTF-8")?;
        let det = without_top_keys(&text, &["timing"], "certificates.json")?;
        lines.push((CERTIFICATES.to_string(), sha256_hex(det.as_bytes())));
    }
    lines.sort();
    Ok(lines
        .iter()
        .map(|(name, hex)| format!("{hex}  {name}\n"))
        .collect())
}

/// The digest lines of an existing output directory: its `summary.json` and `runs/*.csv`.
pub fn digests_of_dir(out: &Path) -> anyhow::Result<String> {
    let sp = out.join("summary.json");
    let summary =
        std::fs::read_to_string(&sp).with_context(|| format!("reading {}", sp.display()))?;
    let runs = out.join("runs");
    let mut csvs = Vec::new();
    for entry in std::fs::read_dir(&runs).with_context(|| format!("listing {}", runs.display()))? {
        let path = entry
            .with_context(|| format!("listing {}", runs.display()))?
            .path();
        if path.extension().is_some_and(|e| e == "csv") {
            let name = path
                .file_name()
                .map(|n| format!("runs/{}", n.to_string_lossy()))
                .unwrap_or_default();
            csvs.push((name, path));
        }
    }
    if csvs.is_empty() {
        anyhow::bail!("{}: no run CSVs (runs/*.csv)", out.display());
    }
    digests(&summary, &csvs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_sha256() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn volatile_keys_do_not_change_the_digest_but_results_do() {
        let a = r#"{"status":"complete","timings_s":{"total":1.5},"provenance":{"date":"x"},
                    "runs":[{"metrics":{"rms":0.1},"wall_s":0.2}],
                    "robustness":[{"cases":3,"wall_s":1.0,"threads":2}]}"#;
        let b = r#"{"status":"complete","timings_s":{"total":9.5},"provenance":{"date":"y"},
                    "runs":[{"metrics":{"rms":0.1},"wall_s":7.0}],
                    "robustness":[{"cases":3,"wall_s":4.0,"threads":64}]}"#;
        let c = a.replace("0.1", "0.10000000000000002");
        let d = a.replace("\"cases\":3", "\"cases\":4");
        let da = deterministic_summary(a).unwrap();
        assert_eq!(da, deterministic_summary(b).unwrap());
        assert!(!da.contains("wall_s") && !da.contains("threads") && !da.contains("date"));
        assert_ne!(da, deterministic_summary(&c).unwrap());
        assert_ne!(da, deterministic_summary(&d).unwrap());
        assert!(deterministic_summary("[1]").is_err());
        assert!(deterministic_summary("{").is_err());
    }

    #[test]
    fn only_the_named_top_level_keys_leave_a_json_digest() {
        let a = r#"{"steps":10,"wall_s":0.5,"steps_per_s":20.0,"outputs":{"y":1.5,"wall_s":2}}"#;
        let b = a.replace("0.5", "0.7").replace("20.0", "14.2");
        let d = deterministic_json(a, &VOLATILE_COSIM).unwrap();
        assert_eq!(d, deterministic_json(&b, &VOLATILE_COSIM).unwrap());
        assert!(
            d.contains("\"steps\"") && d.contains("\"wall_s\": 2"),
            "{d}"
        );
        assert!(!d.contains("steps_per_s") && !d.contains("0.5"), "{d}");
        let c = a.replace("1.5", "1.6");
        assert_ne!(d, deterministic_json(&c, &VOLATILE_COSIM).unwrap());
        assert!(deterministic_json("[1]", &[]).is_err());
        assert!(deterministic_json("{", &[]).is_err());
    }

    #[test]
    fn lines_are_sorted_and_name_each_file() {
        let dir = tempfile::tempdir().unwrap();
        let (p1, p2) = (dir.path().join("b.csv"), dir.path().join("a.csv"));
        std::fs::write(&p1, "time\n0\n").unwrap();
        std::fs::write(&p2, "abc").unwrap();
        let text = digests(
            "{}",
            &[("runs/b.csv".into(), p1), ("runs/a.csv".into(), p2.clone())],
        )
        .unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(
            lines[0],
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad  runs/a.csv"
        );
        assert!(lines[1].ends_with("  runs/b.csv"));
        assert!(lines[2].ends_with(&format!("  {SUMMARY}")));
        std::fs::remove_file(&p2).unwrap();
        let err = digests("{}", &[("runs/a.csv".into(), p2)]).unwrap_err();
        assert!(format!("{err:#}").contains("a.csv"), "{err:#}");
    }

    #[test]
    fn verify_digests_leave_out_the_certificates_wall_times_only() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("claims.md"), "abc").unwrap();
        std::fs::write(dir.path().join("claims.json"), "{}").unwrap();
        let plain = verify_digests(dir.path(), b"{}\n").unwrap();
        let names: Vec<&str> = plain.lines().map(|l| &l[66..]).collect();
        assert_eq!(names, ["claims.json", "claims.md", STDOUT]);
        assert!(plain.starts_with(
            "44136fa355b3678a1146ad16f7e8649e94fb4fc21fe77e8310c060f61caaff8a  claims.json\n\
             ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad  claims.md\n"
        ));
        assert_ne!(plain, verify_digests(dir.path(), b"{ }\n").unwrap());
        let cert = |timing: f64, verdict: &str| {
            let text = format!(
                r#"{{"certificates":[{{"verdict":"{verdict}"}}],"timing":[{{"seconds":{timing}}}]}}"#
            );
            std::fs::write(dir.path().join("certificates.json"), text).unwrap();
            verify_digests(dir.path(), b"{}\n").unwrap()
        };
        let a = cert(1.5, "certified");
        assert_eq!(a.lines().count(), 4);
        assert!(a.contains(&format!("  {CERTIFICATES}\n")));
        assert_eq!(a, cert(7.25, "certified"));
        assert_ne!(a, cert(1.5, "refuted"));
        std::fs::write(dir.path().join("certificates.json"), "[1]").unwrap();
        assert!(verify_digests(dir.path(), b"").is_err());
        std::fs::remove_file(dir.path().join("claims.md")).unwrap();
        let err = verify_digests(dir.path(), b"").unwrap_err();
        assert!(format!("{err:#}").contains("claims.md"), "{err:#}");
    }
}
