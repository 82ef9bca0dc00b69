//! Benchmark of the master's own cost per macro step (a bench binary, not a test).
//!
//! `cargo run --release -p nsa-master --example master-overhead [-- --steps N]`
//!   builds two trivial C FMUs (the nsa-fmi2 fixture: an integrator and a feedthrough gain,
//!   coupled in a loop) and measures, in the same process:
//!   * `master`: the Gauss–Seidel stepping loop of nsa-master (`Stepper::run_fixed`, nothing
//!     recorded except the first and last sample);
//!   * `direct`: the very same FMI calls (two fmi2DoStep, the same fmi2GetReal/fmi2SetReal
//!     batches) written out by hand in a loop, i.e. the FMUs' own work plus the FFI calls;
//!   * overhead = master − direct, per macro step, in ns (median of repeated runs).
//!
//! `... --example master-overhead -- --system SYSTEM.toml [--steps N]` runs any system file's
//!   FMUs through the same loop (no recording) and reports ns per macro step and steps/s.

#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

use nsa_fmi2_testing::fixture::LinearFmu;
use nsa_master::algorithm::{Bus, Probe, Sources, Stepper};
use nsa_master::check::check;
use nsa_master::graph::{gauss_seidel_order, propagation_order};
use nsa_master::record::{RecordError, Recorder};
use nsa_master::run::{load_and_initialize, RunOptions};
use nsa_master::{Algorithm, SystemSpec};
use std::path::PathBuf;
use std::time::Instant;

/// Counts heap allocations, to show that the stepping loop makes none.
struct Counting;
static ALLOCATIONS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
// SAFETY: every request is forwarded unchanged to the system allocator, which upholds the
// GlobalAlloc contract; the counter is an atomic and allocates nothing.
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        // SAFETY: the caller's contract for `alloc` (non-zero size layout) is forwarded.
        unsafe { std::alloc::System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        // SAFETY: `p` was allocated by `alloc` above, i.e. by System, with layout `l`.
        unsafe { std::alloc::System.dealloc(p, l) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.load(std::sync::atomic::Ordering::Relaxed)
}

struct Null;
impl Recorder for Null {
    fn sample(&mut self, _: f64, _: &[f64]) -> Result<(), RecordError> {
        Ok(())
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

type Res<T> = Result<T, Box<dyn std::error::Error>>;

/// (ns per macro step, heap allocations during the loop)
fn master_ns(spec: &SystemSpec, steps: u64) -> Res<(f64, u64)> {
    let sys = check(spec)?;
    let loaded = load_and_initialize(&sys, &RunOptions::default())?;
    let order = propagation_order(&sys)?;
    let (probe, _) = Probe::new(&sys);
    let gs_order = gauss_seidel_order(&sys);
    let mut bus = Bus::new(&sys, &order);
    bus.plan_gauss_seidel(&gs_order);
    let mut st = Stepper {
        sys: &sys,
        instances: &loaded.instances,
        bus,
        sources: Sources::new(&sys),
        gs_order,
        probe,
        divergence_limit: nsa_master::algorithm::DEFAULT_DIVERGENCE_LIMIT,
        interrupt: None,
        warnings: Default::default(),
    };
    let h = spec.simulation.step;
    let a0 = allocations();
    let t0 = Instant::now();
    st.run_fixed(
        Algorithm::GaussSeidel,
        0.0,
        h * steps as f64,
        h,
        u64::MAX,
        &mut Null,
        &mut |_| {},
    )?;
    let ns = t0.elapsed().as_secs_f64() * 1e9 / steps as f64;
    Ok((ns, allocations() - a0))
}

/// The same calls as the master makes for the integrator/gain loop, by hand.
fn direct_ns(spec: &SystemSpec, steps: u64) -> Res<f64> {
    let sys = check(spec)?;
    let loaded = load_and_initialize(&sys, &RunOptions::default())?;
    let (p, g) = (&loaded.instances[0], &loaded.instances[1]);
    let (y, u) = ([1u32], [0u32]);
    let mut buf = [0.0f64];
    let h = spec.simulation.step;
    // Propagation at t0: p.y -> g.u, g.y -> p.u.
    p.get_real(&y, &mut buf)?;
    g.set_real(&u, &buf)?;
    g.get_real(&y, &mut buf)?;
    p.set_real(&u, &buf)?;
    let t0 = Instant::now();
    for k in 0..steps {
        let t = k as f64 * h;
        p.do_step(t, h, true)?;
        p.get_real(&y, &mut buf)?;
        g.set_real(&u, &buf)?;
        g.do_step(t, h, true)?;
        g.get_real(&y, &mut buf)?;
        p.set_real(&u, &buf)?;
        p.get_real(&y, &mut buf)?;
        g.set_real(&u, &buf)?;
        g.get_real(&y, &mut buf)?;
        p.set_real(&u, &buf)?;
    }
    let ns = t0.elapsed().as_secs_f64() * 1e9 / steps as f64;
    std::hint::black_box(buf);
    Ok(ns)
}

fn main() -> Res<()> {
    let mut args = std::env::args().skip(1);
    let mut steps: u64 = 2_000_000;
    let mut system: Option<PathBuf> = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--steps" => steps = args.next().ok_or("--steps N")?.parse()?,
            "--system" => system = Some(args.next().ok_or("--system FILE")?.into()),
            _ => return Err(format!("unknown argument {a}").into()),
        }
    }
    if let Some(path) = system {
        let spec = SystemSpec::load(&path)?;
        let sys = check(&spec)?;
        for w in &sys.warnings {
            eprintln!("warning: {w}");
        }
        let mut runs = Vec::new();
        let mut allocs = 0;
        for _ in 0..3 {
            let (ns, a) = master_ns(&spec, steps)?;
            runs.push(ns);
            allocs = allocs.max(a);
        }
        let ns = median(runs);
        println!(
            "{}: {} FMUs, {} steps of {} s: {:.0} ns per macro step, {:.0} steps/s, {:.1}x real time, {} heap allocations by the master in the loop (FMU binaries use their own allocator)",
            path.display(),
            sys.instances.len(),
            steps,
            spec.simulation.step,
            ns,
            1e9 / ns,
            spec.simulation.step * 1e9 / ns,
            allocs
        );
        return Ok(());
    }
    let dir = tempfile::tempdir()?;
    let p = LinearFmu::integrator("BenchIntegrator");
    let g = LinearFmu::gain("BenchGain", -1.0);
    p.build(dir.path(), &dir.path().join("p.fmu"))?;
    g.build(dir.path(), &dir.path().join("g.fmu"))?;
    let text = r#"connections = ["p.y -> g.u", "g.y -> p.u"]
[instances.p]
fmu = "p.fmu"
[instances.g]
fmu = "g.fmu"
[simulation]
stop = 1.0
step = 1e-3
"#;
    let spec = SystemSpec::from_toml(text, &dir.path().join("bench.toml"))?;
    // BTreeMap order: g before p; the direct loop indexes [0] = g?  Make sure of the order.
    let sys = check(&spec)?;
    if sys.instances[0].name != "g" {
        return Err("unexpected instance order".into());
    }
    // Swap roles so that direct_ns sees (integrator, gain).
    let text_direct = text
        .replace("[instances.p]", "[instances.a_p]")
        .replace("[instances.g]", "[instances.b_g]")
        .replace("p.y -> g.u", "a_p.y -> b_g.u")
        .replace("g.y -> p.u", "b_g.y -> a_p.u");
    let spec_direct = SystemSpec::from_toml(&text_direct, &dir.path().join("bench.toml"))?;
    let (mut m, mut d) = (Vec::new(), Vec::new());
    let mut allocs = 0;
    for _ in 0..5 {
        let (ns, a) = master_ns(&spec_direct, steps)?;
        m.push(ns);
        allocs = allocs.max(a);
        d.push(direct_ns(&spec_direct, steps)?);
    }
    let (m, d) = (median(m), median(d));
    println!("two trivial C FMUs (integrator + feedthrough gain, Gauss-Seidel), {steps} macro steps, median of 5:");
    println!("  master loop : {m:8.1} ns per macro step");
    println!("  direct calls: {d:8.1} ns per macro step (same FMI calls by hand)");
    println!("  overhead    : {:8.1} ns per macro step", m - d);
    println!("  heap allocations in the master loop: {allocs} (first and last sample recorded)");
    Ok(())
}
