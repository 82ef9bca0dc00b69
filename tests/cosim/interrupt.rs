//! SIGINT and SIGTERM during `nsa-cosim cosim`: exit 130 / 143, the unpacked FMUs removed
//! from `$TMPDIR`, a CSV recording left as `NAME.csv.partial` only (never a `NAME.csv` that
//! looks complete), an MCAP recording finished with its summary and footer.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The export layer's oscillator fixture, built and packaged into `dir`.
fn oscillator(dir: &Path) -> PathBuf {
    let so = nsa_fmi2_testing::build_release(&["nsa-fmi2-fixture-oscillator"])
        .join("libnsa_fmi2_fixture_oscillator.so");
    nsa_fmi2::export::package::package_library(&so, dir).unwrap_or_else(|e| panic!("{e}"))
}

/// A run of 1e8 macro steps (minutes): it is still running when the signal comes.
fn long_system(dir: &Path, fmu: &Path) -> PathBuf {
    let sys = dir.join("long.toml");
    std::fs::write(
        &sys,
        format!(
            "[instances.osc]\nfmu = \"{}\"\n[simulation]\nstop = 1e5\nstep = 1e-3\nrecord = [\"osc.x\", \"osc.v\"]\n",
            fmu.display()
        ),
    )
    .expect("write system");
    sys
}

fn size(p: &Path) -> u64 {
    std::fs::metadata(p).map(|m| m.len()).unwrap_or(0)
}

/// Waits (bounded) until `grows` has more than 64 KiB: the stepping loop is recording.
fn wait_recording(child: &mut Child, grows: &Path) {
    let deadline = Instant::now() + Duration::from_secs(120);
    while size(grows) <= 64 << 10 {
        if let Some(status) = child.try_wait().expect("try_wait") {
            panic!("nsa-cosim ended before the signal: {status}");
        }
        assert!(Instant::now() < deadline, "no recording after 120 s");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Sends `signal` (`INT`, `TERM`) and waits (bounded) for the exit.
fn interrupt(mut child: Child, signal: &str) -> (Option<i32>, String) {
    let ok = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(child.id().to_string())
        .status()
        .expect("kill");
    assert!(ok.success());
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            let mut err = String::new();
            use std::io::Read;
            if let Some(mut e) = child.stderr.take() {
                let _ = e.read_to_string(&mut err);
            }
            return (status.code(), err);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("nsa-cosim did not stop within 60 s of SIG{signal}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn start(sys: &Path, out: &Path, tmp: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_nsa-cosim"))
        .arg("cosim")
        .arg(sys)
        .arg("--out")
        .arg(out)
        .env("TMPDIR", tmp)
        .env("NSA_FMU_CACHE", "off") // the clean-up guarantee of the uncached temporary unpack
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start nsa-cosim")
}

fn entries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("ls")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn sigint_leaves_a_partial_csv_and_no_unpacked_fmu_and_exits_130() {
    let dir = tempfile::tempdir().expect("tempdir");
    let tmp = tempfile::tempdir().expect("tmpdir");
    let sys = long_system(dir.path(), &oscillator(dir.path()));
    let csv = dir.path().join("run.csv");
    let partial = dir.path().join("run.csv.partial");
    let mut child = start(&sys, &csv, tmp.path());
    wait_recording(&mut child, &partial);
    assert!(
        !entries(tmp.path()).is_empty(),
        "the FMU is unpacked in TMPDIR while it runs"
    );
    let (code, err) = interrupt(child, "INT");
    assert_eq!(code, Some(130), "stderr: {err}");
    assert!(err.contains("interrupted by SIGINT"), "{err}");
    assert!(!csv.exists(), "an interrupted run must not leave run.csv");
    let text = std::fs::read_to_string(&partial).expect("partial csv");
    assert!(text.starts_with("time,osc.x,osc.v\n"), "{}", &text[..40]);
    assert!(text.lines().count() > 100);
    assert_eq!(entries(tmp.path()), Vec::<String>::new(), "TMPDIR cleaned");
}

#[test]
fn sigterm_finishes_the_mcap_with_its_summary_and_exits_143() {
    let dir = tempfile::tempdir().expect("tempdir");
    let tmp = tempfile::tempdir().expect("tmpdir");
    let sys = long_system(dir.path(), &oscillator(dir.path()));
    let out = dir.path().join("run.mcap");
    let mut child = start(&sys, &out, tmp.path());
    wait_recording(&mut child, &out);
    let (code, err) = interrupt(child, "TERM");
    assert_eq!(code, Some(143), "stderr: {err}");
    assert!(err.contains("interrupted by SIGTERM"), "{err}");
    let bytes = std::fs::read(&out).expect("read mcap");
    let summary = mcap::Summary::read(&bytes)
        .expect("a readable MCAP")
        .expect("with a summary section");
    let stats = summary.stats.expect("statistics in the summary");
    assert!(stats.message_count > 100, "{}", stats.message_count);
    let mut n = 0u64;
    for m in mcap::MessageStream::new(&bytes).expect("messages") {
        m.expect("a valid message");
        n += 1;
    }
    assert_eq!(n, stats.message_count);
    assert_eq!(entries(tmp.path()), Vec::<String>::new(), "TMPDIR cleaned");
}
