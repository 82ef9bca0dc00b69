//! `--shard K/N --parquet` and the streaming `nsa-cosim merge` of Parquet partials: the merged
//! summary is the JSON merge's byte for byte (the same `--json` document, claims.json and
//! claims.md); bad partials (truncated, another run's, a shard twice, a column missing,
//! formats mixed) are refused with the file named.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::Arc;

use super::shard_cli::{fails, ok, root, s};

const BASE: [&str; 6] = [
    "--cases",
    "120",
    "--monolithic",
    "--no-robot",
    "--threads",
    "1",
];

/// The N shards of `verify` (seed `seed`) in `dir`, as Parquet (or JSON) partials.
fn shards(dir: &Path, n: usize, seed: &str, parquet: bool) -> Vec<PathBuf> {
    (0..n)
        .map(|k| {
            let sh = format!("{k}/{n}");
            let mut a = vec!["verify", "--shard", &sh, "--seed", seed, "--out", s(dir)];
            a.extend(BASE);
            if parquet {
                a.push("--parquet");
            }
            ok(&a);
            let ext = if parquet { "parquet" } else { "json" };
            dir.join(format!("partial-{k}-of-{n}.{ext}"))
        })
        .collect()
}

fn merge(parts: &[PathBuf], out: &Path) -> Output {
    let mut a = vec!["merge", "--json", "--out", s(out)];
    a.extend(parts.iter().map(|p| s(p)));
    ok(&a)
}

#[test]
fn the_streaming_merge_of_parquet_partials_equals_the_json_merge() {
    let dir = tempfile::tempdir().unwrap();
    let json = shards(&dir.path().join("json"), 3, "9", false);
    let pq = shards(&dir.path().join("pq"), 4, "9", true);
    for p in &pq {
        assert!(p.exists(), "{}", p.display());
        assert!(
            !p.with_extension("parquet.tmp").exists(),
            "no temporary left"
        );
    }
    let (jd, pd) = (dir.path().join("jm"), dir.path().join("pm"));
    let a = merge(&json, &jd);
    let b = merge(&pq, &pd);
    assert_eq!(
        String::from_utf8_lossy(&a.stdout),
        String::from_utf8_lossy(&b.stdout)
    );
    for f in ["claims.json", "claims.md"] {
        assert_eq!(
            std::fs::read(jd.join(f)).unwrap(),
            std::fs::read(pd.join(f)).unwrap(),
            "{f}"
        );
    }
}

/// `src` rewritten to `dst` without column `drop` and with `rows` rows from row `skip` on,
/// metadata kept.
fn rewrite(src: &Path, dst: &Path, drop: &str, skip: usize, rows: usize) {
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let b = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(src).unwrap()).unwrap();
    let kv = b.metadata().file_metadata().key_value_metadata().cloned();
    let schema = b.schema().clone();
    let keep: Vec<usize> = (0..schema.fields().len())
        .filter(|&i| schema.field(i).name() != drop)
        .collect();
    let props = parquet::file::properties::WriterProperties::builder()
        .set_key_value_metadata(kv)
        .build();
    let out_schema = Arc::new(schema.project(&keep).unwrap());
    let mut w = parquet::arrow::ArrowWriter::try_new(
        std::fs::File::create(dst).unwrap(),
        out_schema,
        Some(props),
    )
    .unwrap();
    let (mut skip, mut left) = (skip, rows);
    for batch in b.build().unwrap() {
        let batch = batch.unwrap().project(&keep).unwrap();
        let from = skip.min(batch.num_rows());
        skip -= from;
        let take = left.min(batch.num_rows() - from);
        w.write(&batch.slice(from, take)).unwrap();
        left -= take;
    }
    w.close().unwrap();
}

#[test]
fn bad_parquet_partials_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let a = shards(&dir.path().join("a"), 2, "9", true);
    let args = |parts: &[&Path]| -> Vec<String> {
        let mut v = vec!["merge".to_string(), "--out".into()];
        v.push(s(&dir.path().join("m")).into());
        v.extend(parts.iter().map(|p| s(p).to_string()));
        v
    };
    let refuse = |parts: &[&Path]| {
        let v = args(parts);
        fails(&v.iter().map(String::as_str).collect::<Vec<_>>())
    };
    // Truncated (as an interrupted copy leaves it).
    let bytes = std::fs::read(&a[1]).unwrap();
    let cut = dir.path().join("partial-1-of-2.parquet");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = refuse(&[&a[0], &cut]);
    assert!(
        e.contains(s(&cut)) && e.contains("not a complete Parquet file"),
        "{e}"
    );
    // Another run's shard (another seed).
    let b = shards(&dir.path().join("b"), 2, "10", true);
    let e = refuse(&[&a[0], &b[1]]);
    assert!(
        e.contains(s(&a[0])) && e.contains(s(&b[1])) && e.contains("not shards of the same run"),
        "{e}"
    );
    assert!(e.contains("seed"), "names what differs: {e}");
    // A shard twice.
    let e = refuse(&[&a[0], &a[0], &a[1]]);
    assert!(e.contains("given twice") && e.contains(s(&a[0])), "{e}");
    // A shard missing.
    let e = refuse(&[&a[0]]);
    assert!(
        e.contains("incomplete") && e.contains("shard(s) 1 of 2"),
        "{e}"
    );
    // A column missing.
    let gone = dir.path().join("gone").join("partial-1-of-2.parquet");
    std::fs::create_dir_all(gone.parent().unwrap()).unwrap();
    rewrite(&a[1], &gone, "d_max", 0, usize::MAX);
    let e = refuse(&[&a[0], &gone]);
    assert!(
        e.contains(s(&gone)) && e.contains("no column \"d_max\""),
        "{e}"
    );
    // A shard's rows cut short (its metadata intact).
    let short = dir.path().join("short").join("partial-1-of-2.parquet");
    std::fs::create_dir_all(short.parent().unwrap()).unwrap();
    rewrite(&a[1], &short, "", 0, 50);
    let e = refuse(&[&a[0], &short]);
    assert!(
        e.contains(s(&short)) && e.contains("ends after 50 rows"),
        "{e}"
    );
    // A row out of place (shard 1 of 2 without its first case).
    rewrite(&a[1], &short, "", 1, usize::MAX);
    let e = refuse(&[&a[0], &short]);
    assert!(
        e.contains(s(&short)) && e.contains("row 0 is case 3, expected case 1"),
        "{e}"
    );
    // JSON and Parquet partials of one run mixed.
    let j = shards(&dir.path().join("j"), 2, "9", false);
    let e = refuse(&[&a[0], &j[1]]);
    assert!(e.contains("one format") && e.contains(s(&j[1])), "{e}");
}

#[test]
fn parquet_needs_a_shard_and_the_case_count_has_a_typo_guard() {
    let e = fails(&["verify", "--parquet"]);
    assert!(e.contains("--shard"), "{e}");
    let e = fails(&["verify", "--cases", "100000001", "--shard", "0/1"]);
    assert!(e.contains("100000001") && e.contains("100000000"), "{e}");
}

/// A small campaign spec (monolithic, the rig, 3 factors, corners: 4 + 9 cases).
fn spec(dir: &Path) -> PathBuf {
    let p = dir.join("spec.toml");
    let exp = root().join("models").join("single-joint-sine.toml");
    std::fs::write(
        &p,
        format!(
            "experiment = {:?}\ncontrollers = [\"tsm\", \"pd-paper\", \"pd-cascade\"]\ncases = 9\n\
             seed = 4\nthrough = \"monolithic\"\ncorners = true\n[factors]\n\
             link_inertia = [0.7, 1.5]\nfriction = [0.5, 3.0]\n\
             encoder_noise = {{ values = [1.0, 5.0] }}\n",
            exp.display().to_string()
        ),
    )
    .unwrap();
    p
}

#[test]
fn the_streamed_campaign_summary_equals_the_json_merge() {
    let dir = tempfile::tempdir().unwrap();
    let sp = spec(dir.path());
    let shards = |n: usize, parquet: bool| -> Vec<PathBuf> {
        let out = dir.path().join(format!("parts-{n}-{parquet}"));
        (0..n)
            .map(|k| {
                let sh = format!("{k}/{n}");
                let mut a = vec!["campaign", s(&sp), "--threads", "1", "--shard", &sh];
                a.extend(["--out", s(&out)]);
                if parquet {
                    a.push("--parquet");
                }
                ok(&a);
                let ext = if parquet { "parquet" } else { "json" };
                out.join(format!("partial-{k}-of-{n}.{ext}"))
            })
            .collect()
    };
    let (jd, pd) = (dir.path().join("jm"), dir.path().join("pm"));
    merge(&shards(2, false), &jd);
    let streamed = merge(&shards(3, true), &pd);
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(p.join("summary.json")).unwrap()).unwrap()
    };
    let want = read(&jd);
    let mut have = read(&pd);
    assert_eq!(have.to_string(), want.to_string());
    let findings = have.as_object_mut().unwrap().remove("findings").unwrap();
    assert_eq!(
        serde_json::from_slice::<serde_json::Value>(&streamed.stdout).unwrap(),
        have,
        "--json prints the summary document (without the findings in words)"
    );
    assert!(want["influence"].as_array().unwrap().len() >= 2);
    // The findings exercise the limit cycles (with their median frequency), the listed factor
    // and the wins by factor half: a streamed fold that dropped any of them would differ above.
    let text = findings.to_string();
    for part in ["limit cycle (", "Hz", "by encoder_noise", "depends most on"] {
        assert!(text.contains(part), "no {part:?} in the findings: {text}");
    }
    // The text output (table and findings) of the two merges is the same too.
    let plain = |parts: &[PathBuf]| -> Vec<u8> {
        let mut a = vec!["merge"];
        a.extend(parts.iter().map(|p| s(p)));
        ok(&a).stdout
    };
    let (a, b) = (plain(&shards(2, false)), plain(&shards(3, true)));
    assert_eq!(String::from_utf8_lossy(&b), String::from_utf8_lossy(&a));
    assert!(
        String::from_utf8_lossy(&a).contains("\n- "),
        "the findings are printed"
    );
}
