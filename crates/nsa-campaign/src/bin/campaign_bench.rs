//! Benchmark (not a test): cases per second of a campaign on one thread, monolithically and
//! through the FMUs with the instances reused (`fmi2Reset` per case), and, for comparison,
//! through the FMUs unpacked and instantiated anew for every case.
//!
//! ```text
//! cargo run --release -p nsa-cosim -- fmu --out target/fmu
//! cargo run --release -p nsa-campaign --bin campaign_bench -- [SPEC.toml] [--fmus DIR] [--cases N]
//! ```
//!
//! Default spec `models/campaigns/single-joint.toml`, FMUs in `target/fmu`, 20 cases (its
//! first corners). Both ways run [`REPEATS`] times interleaved, the fastest of each counts.
//! Prints one line per way of running: runs, seconds, runs per second and runs per minute
//! per core, and the FMU/monolithic time ratio.

use std::path::PathBuf;
use std::time::Instant;

use nsa_campaign::{Campaign, FmuPair, FmuPaths};

/// Interleaved repetitions of both ways; the fastest of each is reported.
const REPEATS: usize = 3;

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut spec = root.join("models/campaigns/single-joint.toml");
    let mut fmus = root.join("target/fmu");
    let mut cases = 20usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--fmus" => fmus = args.next().ok_or("--fmus needs a directory")?.into(),
            "--cases" => {
                cases = args
                    .next()
                    .and_then(|n| n.parse().ok())
                    .filter(|n| *n > 0)
                    .ok_or("--cases needs a positive integer")?
            }
            "--bench" => {}
            s if !s.starts_with('-') => spec = s.into(),
            other => return Err(format!("unknown argument '{other}'")),
        }
    }
    let c = Campaign::load(&spec).map_err(|e| e.to_string())?;
    let cases = cases.min(c.cases.len());
    let nc = c.laws.len();
    let runs = cases * nc;
    let paths = FmuPaths::in_dir(&fmus);
    let report = |what: &str, secs: f64, base: Option<f64>| {
        let ratio = base.map_or(String::new(), |b| format!(", {:.2}x monolithic", secs / b));
        println!(
            "{what:<34} {runs} runs in {secs:.2} s: {:.1} runs/s, {:.0} runs/min/core{ratio}",
            runs as f64 / secs,
            60.0 * runs as f64 / secs
        );
    };
    println!(
        "{}: {} x {:?}, {} s per run at T_s = {} s",
        spec.display(),
        cases,
        c.laws.iter().map(|l| &l.0).collect::<Vec<_>>(),
        c.base.file.duration,
        c.base.file.ts
    );
    // Interleaved repetitions, fastest of each (the machine is shared: the minimum is the
    // least disturbed measurement).
    let mut pair = FmuPair::open(&paths)?;
    let (mut mono, mut reuse) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..REPEATS {
        let t = Instant::now();
        for i in 0..cases {
            for k in 0..nc {
                c.trace_monolithic(i, k).map_err(|e| e.to_string())?;
            }
        }
        mono = mono.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        for i in 0..cases {
            for k in 0..nc {
                c.trace_fmu(&mut pair, i, k).map_err(|e| e.to_string())?;
            }
        }
        reuse = reuse.min(t.elapsed().as_secs_f64());
    }
    report("monolithic", mono, None);
    report("FMUs, instances reused (fmi2Reset)", reuse, Some(mono));
    let t = Instant::now();
    let few = nc.min(runs);
    for k in 0..few {
        let mut pair = FmuPair::open(&paths)?;
        c.trace_fmu(&mut pair, 0, k).map_err(|e| e.to_string())?;
    }
    let fresh = t.elapsed().as_secs_f64() * runs as f64 / few as f64;
    report("FMUs, unpacked per run (estimate)", fresh, Some(mono));
    Ok(())
}
