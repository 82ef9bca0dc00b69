//! The FMU unpack cache across processes: two `nsa-cosim cosim` runs started together with
//! one `NSA_FMU_CACHE` directory both succeed, load the same single entry (nothing unpacked
//! into `$TMPDIR`) and write bitwise the same recording; a later run reuses the entry.

use std::path::Path;
use std::process::{Command, Stdio};

fn system(dir: &Path, fmu: &Path) -> std::path::PathBuf {
    let sys = dir.join("osc.toml");
    std::fs::write(
        &sys,
        format!(
            "[instances.osc]\nfmu = \"{}\"\n[simulation]\nstop = 2.0\nstep = 1e-3\nrecord = [\"osc.x\", \"osc.v\"]\n",
            fmu.display()
        ),
    )
    .expect("write system");
    sys
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("ls")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn concurrent_processes_share_one_cache_entry_and_write_the_same_results() {
    let fmu = nsa_fmi2_testing::oscillator_fmu();
    let dir = tempfile::tempdir().expect("tempdir");
    let (cache, tmp) = (dir.path().join("cache"), dir.path().join("tmp"));
    std::fs::create_dir(&tmp).expect("tmp");
    let sys = system(dir.path(), fmu);
    let start = |out: &str| {
        Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
            .arg("cosim")
            .arg(&sys)
            .arg("--out")
            .arg(dir.path().join(out))
            .env("NSA_FMU_CACHE", &cache)
            .env("TMPDIR", &tmp)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start nsa-cosim")
    };
    let (a, b) = (start("a.csv"), start("b.csv"));
    for (name, child) in [("a", a), ("b", b)] {
        let out = child.wait_with_output().expect("wait");
        assert!(
            out.status.success(),
            "run {name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let read = |f: &str| std::fs::read(dir.path().join(f)).expect("csv");
    assert_eq!(read("a.csv"), read("b.csv"), "bitwise the same recording");
    let entries: Vec<String> = names(&cache)
        .into_iter()
        .filter(|n| n.len() == 64 && !n.contains('.'))
        .collect();
    assert_eq!(entries.len(), 1, "one entry: {:?}", names(&cache));
    let key = &entries[0];
    assert_eq!(names(&cache), vec![key.clone(), format!("{key}.lock")]);
    assert!(cache.join(key).join(".nsa-unpacked").is_file());
    assert!(names(&tmp).is_empty(), "nothing unpacked into TMPDIR");
    // A third run reuses the entry (a marker inside it survives) and writes the same results.
    std::fs::write(cache.join(key).join("marker"), b"x").expect("marker");
    let out = start("c.csv").wait_with_output().expect("wait");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(read("c.csv"), read("a.csv"));
    assert!(
        cache.join(key).join("marker").exists(),
        "the entry was reused"
    );
}
