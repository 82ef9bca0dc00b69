//! The reproduction pipeline behind `nsa-cosim reproduce [--out DIR] [--quick]`: the paper end
//! to end through the FMUs. The CLI parses the arguments and supplies what only it can do
//! ([`Host`]: packaging the FMUs, signals); everything else is here, one named step per stage.
//!
//! Stages (each announced on stderr, each failure a clear error):
//!
//! 1. build and package both FMUs into `DIR/fmu/` ([`Host::package_fmus`]);
//! 2. write the system files `DIR/systems/<experiment>-<controller>.toml`, generated from the
//!    experiment files `models/single-joint-sine.toml` and `models/robot-circle.toml`
//!    ([`crate::systems`]), and their SSP exports `DIR/systems/*.ssp`;
//! 3. co-simulate TSM and PD of both experiments through the master (`nsa_master::run_spec`),
//!    recording every sample to `DIR/runs/<name>.mcap` and `DIR/runs/<name>.csv`;
//! 4. run the same experiments in the monolithic loop (`nsa-experiment`) and compare;
//! 5. run the verification (`nsa_verification::claims::verify` on the packaged FMUs, files in
//!    `DIR/verify/`; `--quick`: few generated reduced-loop cases), called through
//!    [`crate::verification::run`];
//! 6. draw the plots `DIR/plots/*.png`;
//! 7. run the shipped robustness campaigns `models/campaigns/*.toml` through the packaged
//!    FMUs (`nsa-campaign`, instances reused), files in `DIR/campaigns/<name>/`; `--quick`:
//!    [`QUICK_CASES`] sampled cases, no corners;
//! 8. write `DIR/report.md`, `DIR/summary.json` and `DIR/digests.sha256`
//!    ([`crate::digest`]) and print a summary table.
//!
//! `report.md` and `summary.json` are removed first and written last, only when every stage
//! succeeded, so a partial run never leaves a report that claims success. If a verification
//! check expected to hold fails, the report is written (saying so) and
//! [`Outcome::unexpected_failures`] names the checks (the CLI exits with status 1).

use crate::summary::{self, Deviation, VerificationSummary};
use crate::{campaign, digest, figures, markdown, provenance, systems, verification, RunData};
use anyhow::{bail, Context};
use nsa_experiment::Experiment;
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

/// The experiments reproduced, in `models/`.
pub const EXPERIMENTS: [&str; 2] = ["single-joint-sine", "robot-circle"];
/// The controllers compared in each (the paper's comparison).
/// `pd-paper` is the paper's baseline (PD on the link error straight to the motor).
pub const CONTROLLERS: [&str; 2] = ["tsm", "pd-paper"];
/// Also run when the experiment file has them: the TSM tuned by the same optimiser as the PDs
/// (not in the paper, which optimised only the PD), and the cascaded PD (a PD through the TSM's
/// inner loop, stronger than the paper's baseline); see the experiment files.
pub const OPTIONAL_CONTROLLERS: [&str; 2] = ["tsm-optimised", "pd-cascade"];
/// The shipped robustness campaigns, in `models/campaigns/`.
pub const CAMPAIGNS: [&str; 2] = ["single-joint", "robot-circle"];
/// Sampled cases of each campaign with `--quick` (no corners).
pub const QUICK_CASES: usize = 3;

const STAGES: usize = 8;

/// What the CLI decides: where to write, how much to run, where the model files are.
#[derive(Debug, Clone)]
pub struct Options {
    /// Output directory (created if missing; made absolute by [`run`]).
    pub out: PathBuf,
    /// Few verification and campaign cases; the experiments stay full length.
    pub quick: bool,
    /// The `models/` directory (experiment files, campaigns, model TOMLs).
    pub models: PathBuf,
    /// The directory experiment file paths are shown relative to in the report.
    pub root: PathBuf,
}

/// What only the caller can do for the pipeline.
pub trait Host {
    /// Builds and packages both FMUs into `dir`: the controller FMU, then the plant FMU.
    fn package_fmus(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>>;
    /// `Err` when the run must stop (a signal arrived); `what` names where it stopped. Called
    /// between stages and after each co-simulation.
    fn check_interrupt(&self, what: &str) -> anyhow::Result<()>;
    /// The flag the master checks at every communication point, if any.
    fn interrupt_flag(&self) -> Option<Arc<AtomicBool>>;
    /// Where the verification (stage 5) shows its progress.
    fn verification_progress(&self) -> nsa_verification::Progress;
}

/// The end of a run that got through every stage.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// `DIR/report.md`.
    pub report: PathBuf,
    /// Ids of verification checks expected to hold that failed (empty: success).
    pub unexpected_failures: Vec<String>,
    /// Wall time of the whole run \[s\].
    pub total_s: f64,
}

/// The controllers run for `exp`.
fn controllers(exp: &Experiment) -> Vec<&'static str> {
    let mut v = CONTROLLERS.to_vec();
    for c in OPTIONAL_CONTROLLERS {
        if exp.file.controllers.iter().any(|e| e.name == c) {
            v.push(c);
        }
    }
    v
}

/// Stage announcements and timings.
struct Progress {
    started: Instant,
    stage: usize,
    current: Option<(String, Instant)>,
    timings: Vec<(String, f64)>,
    tty: bool,
}

impl Progress {
    fn new() -> Self {
        Progress {
            started: Instant::now(),
            stage: 0,
            current: None,
            timings: Vec::new(),
            tty: std::io::stderr().is_terminal(),
        }
    }
    fn stage(&mut self, name: &str) {
        self.finish();
        self.stage += 1;
        eprintln!("[{}/{STAGES}] {name} ...", self.stage);
        self.current = Some((name.to_string(), Instant::now()));
    }
    fn finish(&mut self) {
        if let Some((name, t)) = self.current.take() {
            let s = t.elapsed().as_secs_f64();
            eprintln!("      done in {s:.1} s");
            self.timings.push((name, s));
        }
    }
    fn total(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }
}

fn rel(out: &Path, p: &Path) -> PathBuf {
    p.strip_prefix(out)
        .map(Path::to_path_buf)
        .unwrap_or_else(|_| p.to_path_buf())
}

fn remove_if_exists(p: &Path) -> anyhow::Result<()> {
    match std::fs::remove_file(p) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e).with_context(|| format!("removing the stale {}", p.display())),
    }
}

/// The packaged FMUs (stage 1).
struct Fmus {
    controller: PathBuf,
    plant: PathBuf,
    /// Both, relative to the output directory.
    rel: Vec<PathBuf>,
}

/// One generated system (stage 2).
struct System<'e> {
    exp: &'e Experiment,
    label: &'static str,
    /// `<experiment>-<controller>`.
    name: String,
    spec: nsa_master::SystemSpec,
}

/// The system files and SSP exports written (stage 2).
struct Systems<'e> {
    runs: Vec<System<'e>>,
    files: Vec<PathBuf>,
    ssps: Vec<PathBuf>,
}

/// The co-simulation runs (stage 3).
struct Cosims {
    runs: BTreeMap<String, RunData>,
    /// (φ, τ_k) of joint 1 of the single joint's TSM and PD runs, for the NSA characteristic
    /// figure, by controller label.
    nsa_loops: BTreeMap<String, (Vec<f64>, Vec<f64>)>,
}

/// One co-simulation run and its monolithic counterpart.
struct Pair {
    cosim: RunData,
    mono: RunData,
}

/// Co-simulation against the monolithic loop (stage 4).
struct Comparison {
    pairs: BTreeMap<String, Pair>,
    deviations: Vec<Deviation>,
    /// The TSM runs' full monolithic traces (bitwise the co-simulation's), by experiment, for
    /// the actuator and sliding-surface figures.
    tsm_traces: BTreeMap<String, nsa_experiment::Traces>,
}

/// The runs the report is about, picked from the [`Comparison`].
struct Headline<'a> {
    single: (&'a RunData, &'a RunData),
    circle: (&'a RunData, &'a RunData),
    optimised: (Option<&'a RunData>, Option<&'a RunData>),
    cascade: (Option<&'a RunData>, Option<&'a RunData>),
}

/// Runs the whole pipeline (see the module documentation).
pub fn run(opts: &Options, host: &dyn Host) -> anyhow::Result<Outcome> {
    // Absolute, so that every path handed on (FMUs to the verification's own system files)
    // resolves wherever it is used from.
    let out = std::path::absolute(&opts.out)
        .with_context(|| format!("resolving the output directory {}", opts.out.display()))?;
    let mut pg = Progress::new();
    prepare_output(&out)?;

    host.check_interrupt("reproduce")?;
    pg.stage("building and packaging the FMUs");
    let fmus = package_fmus(host, &out)?;

    host.check_interrupt("reproduce")?;
    pg.stage("writing the system files and their SSP exports");
    let exps = load_experiments(&opts.models)?;
    let systems = write_systems(&exps, &fmus, &out)?;

    host.check_interrupt("reproduce")?;
    pg.stage("co-simulating the controllers of both experiments through the master");
    let cosims = cosimulate(&systems, &out, host, pg.tty)?;

    host.check_interrupt("reproduce")?;
    pg.stage("running the monolithic loop for comparison");
    let cmp = compare_with_monolithic(&exps, cosims.runs)?;
    let head = headline(&cmp)?;

    host.check_interrupt("reproduce")?;
    pg.stage(if opts.quick {
        "running the verification (quick: few property cases)"
    } else {
        "running the verification"
    });
    let fmu_paths = nsa_verification::traces::FmuPaths {
        controller: fmus.controller.clone(),
        plant: fmus.plant.clone(),
    };
    let ver = verification::run(
        &opts.models,
        fmu_paths,
        &out,
        opts.quick,
        host.verification_progress(),
    )?;
    let sliding_text = sliding_text(&ver, &head, &exps)?;

    host.check_interrupt("reproduce")?;
    pg.stage("drawing the plots");
    let plots = draw_plots(&head, &cmp, &cosims.nsa_loops, &ver, &exps, &out)?;

    pg.stage(if opts.quick {
        "running the robustness campaigns through the FMUs (quick: few cases)"
    } else {
        "running the robustness campaigns through the FMUs"
    });
    let robustness = run_campaigns(opts, &fmus, &out)?;

    host.check_interrupt("reproduce")?;
    pg.stage("writing report.md and summary.json");
    pg.finish();
    let mut timings = pg.timings.clone();
    timings.push(("total".into(), pg.total()));
    let written = Written {
        fmus: &fmus,
        systems: &systems,
        plots: &plots,
        experiment_files: exps.iter().map(|e| e.path.clone()).collect(),
    };
    let report = write_report(
        opts,
        &out,
        &head,
        &cmp,
        &ver,
        sliding_text,
        &robustness,
        &written,
        &timings,
    )?;

    print_table(&head, &ver.summary);
    println!("report: {}", report.display());
    eprintln!("total {:.1} s", pg.total());
    Ok(Outcome {
        report,
        unexpected_failures: ver.summary.unexpected_failures.clone(),
        total_s: pg.total(),
    })
}

/// Removes a stale report (it must not survive a run that fails later) and creates the output
/// directories.
fn prepare_output(out: &Path) -> anyhow::Result<()> {
    for f in ["report.md", "summary.json", digest::FILE] {
        remove_if_exists(&out.join(f))?;
    }
    for d in ["fmu", "systems", "runs", "plots"] {
        std::fs::create_dir_all(out.join(d))
            .with_context(|| format!("creating {}", out.join(d).display()))?;
    }
    Ok(())
}

/// Stage 1: both FMUs in `out/fmu/`.
fn package_fmus(host: &dyn Host, out: &Path) -> anyhow::Result<Fmus> {
    let all = host
        .package_fmus(&out.join("fmu"))
        .context("packaging the FMUs")?;
    let [controller, plant] = all.as_slice() else {
        bail!("expected two FMUs (controller, plant), got {}", all.len());
    };
    Ok(Fmus {
        controller: controller.clone(),
        plant: plant.clone(),
        rel: all.iter().map(|p| rel(out, p)).collect(),
    })
}

/// The experiment files of [`EXPERIMENTS`].
fn load_experiments(models: &Path) -> anyhow::Result<Vec<Experiment>> {
    EXPERIMENTS
        .iter()
        .map(|name| {
            let path = models.join(format!("{name}.toml"));
            Experiment::load(&path)
                .with_context(|| format!("loading the experiment {}", path.display()))
        })
        .collect()
}

/// Stage 2: one system file and its SSP export per experiment and controller, the FMUs
/// referenced relative to `out/systems/`.
fn write_systems<'e>(
    exps: &'e [Experiment],
    fmus: &Fmus,
    out: &Path,
) -> anyhow::Result<Systems<'e>> {
    let fmu_rel = |p: &Path| -> anyhow::Result<String> {
        let name = p
            .file_name()
            .with_context(|| format!("FMU path {} has no file name", p.display()))?;
        Ok(format!("../fmu/{}", name.to_string_lossy()))
    };
    let (c_rel, p_rel) = (fmu_rel(&fmus.controller)?, fmu_rel(&fmus.plant)?);
    let mut s = Systems {
        runs: Vec::new(),
        files: Vec::new(),
        ssps: Vec::new(),
    };
    for exp in exps {
        for label in controllers(exp) {
            let name = format!("{}-{label}", exp.file.name);
            let text = systems::system_toml(exp, label, &c_rel, &p_rel)?;
            let path = out.join("systems").join(format!("{name}.toml"));
            std::fs::write(&path, &text).with_context(|| format!("writing {}", path.display()))?;
            let spec = nsa_master::SystemSpec::load(&path)?;
            let ssp = out.join("systems").join(format!("{name}.ssp"));
            nsa_master::ssp::export_ssp(&spec, &ssp)
                .with_context(|| format!("exporting {}", ssp.display()))?;
            s.files.push(rel(out, &path));
            s.ssps.push(rel(out, &ssp));
            s.runs.push(System {
                exp,
                label,
                name,
                spec,
            });
        }
    }
    Ok(s)
}

/// Stage 3: every system through the master, recorded to `out/runs/<name>.{mcap,csv}`.
fn cosimulate(
    systems: &Systems<'_>,
    out: &Path,
    host: &dyn Host,
    tty: bool,
) -> anyhow::Result<Cosims> {
    let mut c = Cosims {
        runs: BTreeMap::new(),
        nsa_loops: BTreeMap::new(),
    };
    for sys in &systems.runs {
        let (exp, label, name) = (sys.exp, sys.label, &sys.name);
        let mcap = out.join("runs").join(format!("{name}.mcap"));
        let csv = out.join("runs").join(format!("{name}.csv"));
        let opts = nsa_master::RunOptions {
            out: Some(mcap.clone()),
            keep_traces: true,
            interrupt: host.interrupt_flag(),
            ..Default::default()
        };
        let mut progress = |f: f64| {
            if tty {
                eprint!("\r      {name}: {:3.0} %", 100.0 * f);
            }
        };
        let res = nsa_master::run_spec(sys.spec.clone(), &opts, &mut progress);
        host.check_interrupt(&format!("reproduce: co-simulation of {name}"))?;
        let res = res.with_context(|| format!("co-simulation of {name}"))?;
        if tty {
            eprint!("\r");
        }
        write_csv(&csv, &res.traces)?;
        if exp.file.name == EXPERIMENTS[0] && CONTROLLERS.contains(&label) {
            if let (Some(phi), Some(tau)) = (
                res.traces.column("plant.phi[1]"),
                res.traces.column("plant.tau_k[1]"),
            ) {
                c.nsa_loops.insert(label.to_string(), (phi, tau));
            }
        }
        let source = format!(
            "co-simulation of NsaController + NsaRobot FMUs, nsa-master {} h = {} s",
            res.algorithm.as_str(),
            sys.spec.simulation.step
        );
        let mut run = RunData::from_cosim(exp, label, &trim(&res.traces, exp), source, res.wall_s)?;
        if let Some(f) = &run.metrics.failure {
            bail!("co-simulation of {name} failed: {f}");
        }
        run.recordings = vec![rel(out, &csv), rel(out, &mcap)];
        run.probe = Some(nsa_experiment::tune::step_probe(exp, exp.law(label)?)?);
        eprintln!(
            "      {name}: {} steps in {:.2} s",
            res.stats.steps, res.wall_s
        );
        c.runs.insert(name.clone(), run);
    }
    Ok(c)
}

/// Stage 4: the same experiments in the monolithic loop, each paired with its co-simulation
/// and their largest link-position difference.
fn compare_with_monolithic(
    exps: &[Experiment],
    mut cosim: BTreeMap<String, RunData>,
) -> anyhow::Result<Comparison> {
    let mut c = Comparison {
        pairs: BTreeMap::new(),
        deviations: Vec::new(),
        tsm_traces: BTreeMap::new(),
    };
    for exp in exps {
        for label in controllers(exp) {
            let name = format!("{}-{label}", exp.file.name);
            let law = exp.law(label)?;
            let t = Instant::now();
            let r = exp.run(label, law, true)?;
            let wall = t.elapsed().as_secs_f64();
            let traces = r
                .traces
                .as_ref()
                .with_context(|| format!("monolithic {name} returned no traces"))?;
            if let Some(f) = &r.metrics.failure {
                bail!("monolithic run of {name} failed: {f}");
            }
            let mono = RunData::from_monolithic(exp, r.metrics.clone(), traces, wall);
            if label == "tsm" {
                c.tsm_traces.insert(exp.file.name.clone(), traces.clone());
            }
            let cs = cosim
                .remove(&name)
                .with_context(|| format!("no co-simulation run {name}"))?;
            let (dq, samples) = cs.max_deviation(&mono);
            if samples == 0 {
                bail!("{name}: the co-simulation and the monolithic run share no sample times");
            }
            c.deviations.push(Deviation {
                run: format!("{}/{label}", exp.file.name),
                bitwise_identical: dq.iter().all(|d| *d == 0.0),
                max_abs_dq: dq,
                samples,
            });
            c.pairs.insert(name, Pair { cosim: cs, mono });
        }
    }
    Ok(c)
}

/// The co-simulated TSM and PD runs of both experiments, and the optional ones.
fn headline(cmp: &Comparison) -> anyhow::Result<Headline<'_>> {
    let get = |exp: &str, c: &str| -> anyhow::Result<&RunData> {
        cmp.pairs
            .get(&format!("{exp}-{c}"))
            .map(|p| &p.cosim)
            .with_context(|| format!("missing run {exp}-{c}"))
    };
    let opt = |exp: &str, c: &str| cmp.pairs.get(&format!("{exp}-{c}")).map(|p| &p.cosim);
    let [s, c] = EXPERIMENTS;
    Ok(Headline {
        single: (get(s, "tsm")?, get(s, "pd-paper")?),
        circle: (get(c, "tsm")?, get(c, "pd-paper")?),
        optimised: (opt(s, "tsm-optimised"), opt(c, "tsm-optimised")),
        cascade: (opt(s, "pd-cascade"), opt(c, "pd-cascade")),
    })
}

/// The verification's sliding-surface lines plus, for each experiment's TSM co-simulation,
/// max abs(s) per joint over the steady-state window against the boundary layer δ of the
/// reaching law Eq. (16).
fn sliding_text(
    ver: &verification::Outcome,
    head: &Headline<'_>,
    exps: &[Experiment],
) -> anyhow::Result<Vec<String>> {
    let mut lines = ver.sliding_text.clone();
    for (r, exp) in [(head.single.0, &exps[0]), (head.circle.0, &exps[1])] {
        let [a, b] = r.metrics.steady_state_window_s;
        let max_s: Vec<String> =
            r.s.iter()
                .map(|s| {
                    let m =
                        r.t.iter()
                            .zip(s)
                            .filter(|(t, _)| **t >= a && **t <= b)
                            .fold(0.0f64, |m, (_, s)| m.max(s.abs()));
                    format!("{m:.3e}")
                })
                .collect();
        let deltas: Vec<String> = match exp.law("tsm")? {
            nsa_control::OuterLaw::Tsm { params, .. } => params[..exp.n_joints()]
                .iter()
                .map(|p| format!("{}", p.delta))
                .collect(),
            _ => Vec::new(),
        };
        lines.push(format!(
            "During the tracking experiment {} (TSM, co-simulation), max abs(s) per joint over \
             the window [{a}, {b}] s: {} (boundary layer δ: {}).",
            r.experiment,
            max_s.join(", "),
            deltas.join(", ")
        ));
    }
    Ok(lines)
}

/// Stage 6: the figures in `out/plots/`, returned relative to `out`.
fn draw_plots(
    head: &Headline<'_>,
    cmp: &Comparison,
    nsa_loops: &BTreeMap<String, (Vec<f64>, Vec<f64>)>,
    ver: &verification::Outcome,
    exps: &[Experiment],
    out: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    let plot_dir = out.join("plots");
    let ((s_tsm, s_pd), (c_tsm, c_pd)) = (head.single, head.circle);
    let mut plots = vec![
        figures::single_joint_tracking(
            s_tsm,
            s_pd,
            Some(crate::torque_limits(&exps[0])[0]),
            &plot_dir,
        )?,
        figures::sliding_surface(&ver.sliding, &plot_dir)?,
        figures::circle_cartesian(c_tsm, c_pd, &exps[1].reference, &plot_dir)?,
        figures::circle_joint_errors(c_tsm, c_pd, &plot_dir)?,
        figures::circle_motor_torques(c_tsm, c_pd, &crate::torque_limits(&exps[1]), &plot_dir)?,
    ];
    if let (Some(t), Some(p), nsa_plant::PlantParams::SingleJoint(sj)) = (
        nsa_loops.get("tsm"),
        nsa_loops.get("pd-paper"),
        &exps[0].actual,
    ) {
        plots.push(figures::nsa_characteristic(
            &[
                ("PD", crate::plots::palette::PD, &p.0, &p.1),
                ("TSM", crate::plots::palette::TSM, &t.0, &t.1),
            ],
            &sj.joint.spring,
            &plot_dir,
        )?);
    }
    for (exp, file) in [
        (&exps[0], "single_joint_tsm_inner_loop_surface.png"),
        (&exps[1], "circle_tsm_inner_loop_surface.png"),
    ] {
        if let (Some(tr), nsa_control::OuterLaw::Tsm { params, .. }) =
            (cmp.tsm_traces.get(&exp.file.name), exp.law("tsm")?)
        {
            plots.push(figures::tsm_inner_loop_and_surface(
                &format!(
                    "{}, TSM: inner loop (spring torque vs command), phase portrait with s = 0 and ±δ, log abs(s)",
                    exp.file.name
                ),
                file,
                tr,
                &params[..exp.n_joints()],
                exp.file.steady_state_window,
                &plot_dir,
            )?);
        }
    }
    Ok(plots.iter().map(|p| rel(out, p)).collect())
}

/// Stage 7: the shipped campaigns through the packaged FMUs, files in `out/campaigns/<name>/`.
fn run_campaigns(
    opts: &Options,
    fmus: &Fmus,
    out: &Path,
) -> anyhow::Result<Vec<campaign::Robustness>> {
    let mut robustness = Vec::new();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    for name in CAMPAIGNS {
        let path = opts.models.join("campaigns").join(format!("{name}.toml"));
        let mut c = nsa_campaign::Campaign::load(&path)?;
        if opts.quick {
            c = c.with_cases(QUICK_CASES, None, Some(false));
        }
        let t = Instant::now();
        let through = c.spec.through;
        let fmu_paths = nsa_campaign::FmuPaths {
            controller: fmus.controller.clone(),
            plant: fmus.plant.clone(),
        };
        let results = campaign::run_campaign(&c, through, threads, Some(fmu_paths), true)
            .with_context(|| format!("campaign {}", path.display()))?;
        let wall_s = t.elapsed().as_secs_f64();
        let doc = c.document(through, &results);
        let dir = out.join("campaigns").join(name);
        campaign::write_outputs(&c, through, &results, &doc, &dir)?;
        let mut files = vec![dir.join("results.csv"), dir.join("summary.json")];
        for png in [
            "cdf_max_abs_error.png",
            "robustness_map.png",
            "worst_cases.png",
            "s_vs_bound.png",
        ] {
            let p = dir.join("plots").join(png);
            if p.exists() {
                files.push(p);
            }
        }
        eprintln!(
            "      {name}: {} cases x {} controllers in {wall_s:.1} s",
            c.cases.len(),
            c.laws.len()
        );
        robustness.push(campaign::Robustness {
            spec: format!("models/campaigns/{name}.toml"),
            experiment: c.base.file.name.clone(),
            through,
            cases: c.cases.len(),
            controllers: c.laws.iter().map(|(n, _)| n.clone()).collect(),
            summary: doc["summary"].clone(),
            wins: doc["wins"].clone(),
            findings: campaign::findings(&c, &results, &doc),
            files: files.iter().map(|p| rel(out, p)).collect(),
            wall_s,
            threads,
        });
    }
    Ok(robustness)
}

/// The files written by the earlier stages, for the report's Files section.
struct Written<'a> {
    fmus: &'a Fmus,
    systems: &'a Systems<'a>,
    plots: &'a [PathBuf],
    experiment_files: Vec<PathBuf>,
}

/// Stage 8: `report.md`, `summary.json` and `digests.sha256`, each written to a temporary name
/// first and renamed, so a failure while writing leaves no file half-written and no report
/// without its summary.
#[allow(clippy::too_many_arguments)]
fn write_report(
    opts: &Options,
    out: &Path,
    head: &Headline<'_>,
    cmp: &Comparison,
    ver: &verification::Outcome,
    sliding_text: Vec<String>,
    robustness: &[campaign::Robustness],
    written: &Written<'_>,
    timings: &[(String, f64)],
) -> anyhow::Result<PathBuf> {
    let prov = provenance::Provenance::current();
    let text = markdown::render(&markdown::ReportInputs {
        quick: opts.quick,
        single: head.single,
        circle: head.circle,
        optimised: head.optimised,
        cascade: head.cascade,
        monolithic: cmp.pairs.values().map(|p| &p.mono).collect(),
        deviations: &cmp.deviations,
        claims: &ver.claims,
        verification: &ver.summary,
        verification_notes: &ver.notes,
        verification_files: &ver.files,
        plots: written.plots,
        fmus: &written.fmus.rel,
        systems: &written.systems.files,
        ssps: &written.systems.ssps,
        experiment_files: &written.experiment_files,
        root: &opts.root,
        master: "fixed-step Jacobi, communication step = controller sample period T_s = 1 ms"
            .into(),
        timings_s: timings,
        sliding_text,
        robustness: campaign::markdown(robustness, opts.quick),
        provenance: &prov,
    });
    let sum = summary::build(summary::Inputs {
        quick: opts.quick,
        single: head.single,
        circle: head.circle,
        optimised: head.optimised,
        cascade: head.cascade,
        deviations: cmp.deviations.clone(),
        verification: ver.summary.clone(),
        robustness: robustness.iter().map(|r| r.json()).collect(),
        timings_s: timings.iter().cloned().collect(),
        provenance: prov,
    });
    let json = serde_json::to_string_pretty(&sum).context("serialising summary.json")? + "\n";
    let csvs: Vec<(String, PathBuf)> = written
        .systems
        .runs
        .iter()
        .map(|s| {
            let f = format!("runs/{}.csv", s.name);
            (f.clone(), out.join(f))
        })
        .collect();
    let digests = digest::digests(&json, &csvs)?;
    let report_path = out.join("report.md");
    let files = [
        (report_path.clone(), text),
        (out.join("summary.json"), json),
        (out.join(digest::FILE), digests),
    ];
    let tmp = |p: &Path| p.with_extension("partial");
    for (path, body) in &files {
        std::fs::write(tmp(path), body)
            .with_context(|| format!("writing {}", tmp(path).display()))?;
    }
    // The report last: it is what a reader looks for first.
    for (path, _) in files.iter().rev() {
        std::fs::rename(tmp(path), path)
            .with_context(|| format!("renaming {} to {}", tmp(path).display(), path.display()))?;
    }
    Ok(report_path)
}

/// The first `N = round(duration / T_s)` samples: the ones the monolithic loop has (the master
/// also records the state after the last step, at t0 + N·T_s).
fn trim(tr: &nsa_master::record::Traces, exp: &Experiment) -> nsa_master::record::Traces {
    let n = exp.n_samples().min(tr.time.len());
    let w = tr.width();
    nsa_master::record::Traces {
        names: tr.names.clone(),
        time: tr.time[..n].to_vec(),
        values: tr.values[..n * w].to_vec(),
    }
}

fn write_csv(path: &Path, tr: &nsa_master::record::Traces) -> anyhow::Result<()> {
    use nsa_master::record::Recorder;
    let cols = nsa_master::record::Columns {
        names: tr.names.clone(),
        ..Default::default()
    };
    let mut rec = nsa_master::record::CsvRecorder::create(path, &cols)?;
    let w = tr.width();
    for (k, t) in tr.time.iter().enumerate() {
        rec.sample(*t, &tr.values[k * w..(k + 1) * w])?;
    }
    rec.finish()?;
    Ok(())
}

/// The headline numbers on stdout, ours beside the paper's, against the PD reading nearest
/// the paper's PD figures (the report's headline choice, `markdown::nearest_pd_of`).
fn print_table(head: &Headline<'_>, ver: &VerificationSummary) {
    use crate::paper;
    let ((st, paper_single), (ct, paper_circle)) = (head.single, head.circle);
    let (pd_name, sp, cp) =
        crate::markdown::nearest_pd_of((paper_single, paper_circle), head.cascade);
    println!();
    println!(
        "{:<34}{:>14}{:>14}{:>24}{:>14}",
        "",
        "TSM ours",
        "TSM paper",
        format!("PD ours ({pd_name})"),
        "PD paper"
    );
    println!(
        "{:<34}{:>14.3e}{:>14}{:>24.3e}{:>14}",
        "single joint max|e| [rad]",
        st.metrics.max_abs_error[0],
        format!("~{}", paper::SINGLE_JOINT_TSM_MAX_RAD),
        sp.metrics.max_abs_error[0],
        format!("<{}", paper::SINGLE_JOINT_PD_MAX_RAD)
    );
    println!(
        "{:<34}{:>14.3}{:>14}{:>24.3}{:>14}",
        "circle Cartesian RMSE [mm]",
        ct.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN),
        paper::CIRCLE_TSM_RMSE_MM,
        cp.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN),
        paper::CIRCLE_PD_RMSE_MM
    );
    println!(
        "verification: {} checks, {} unexpected failures; {} property cases ({} covered a priori), {} violations",
        ver.checks,
        ver.unexpected_failures.len(),
        ver.cases,
        ver.cases - ver.uncovered,
        ver.violations
    );
}
