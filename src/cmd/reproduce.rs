//! `nsa-cosim reproduce [--out DIR] [--quick]` (also what `cargo run --release` runs): the
//! paper end to end through the FMUs.
//!
//! Stages (each announced on stderr, each failure a clear error and a non-zero exit):
//!
//! 1. build and package both FMUs into `DIR/fmu/` (`cmd::fmu::package_all`);
//! 2. write the system files `DIR/systems/<experiment>-<controller>.toml`, generated from the
//!    experiment files `models/single-joint-sine.toml` and `models/robot-circle.toml`
//!    (`report::systems`), and their SSP exports `DIR/systems/*.ssp`;
//! 3. co-simulate TSM and PD of both experiments through the master (`nsa_master::run_spec`),
//!    recording every sample to `DIR/runs/<name>.mcap` and `DIR/runs/<name>.csv`;
//! 4. run the same experiments in the monolithic loop (`nsa-experiment`) and compare;
//! 5. run the verification (`nsa_verification::claims::verify` on the packaged FMUs, files in
//!    `DIR/verify/`; `--quick`: few generated reduced-loop cases);
//! 6. draw the plots `DIR/plots/*.png`;
//! 7. run the shipped robustness campaigns `models/campaigns/*.toml` through the packaged
//!    FMUs (`nsa-campaign`, instances reused), files in `DIR/campaigns/<name>/`; `--quick`:
//!    [`QUICK_CASES`] sampled cases, no corners;
//! 8. write `DIR/report.md` and `DIR/summary.json` and print a summary table.
//!
//! `report.md` and `summary.json` are removed first and written last, only when every stage
//! succeeded, so a partial run never leaves a report that claims success. If a verification
//! check expected to hold fails, the report is written (saying so) and the exit status is 1.

use crate::report::{self, figures, markdown, summary, systems, verification, RunData};
use anyhow::{bail, Context};
use nsa_experiment::Experiment;
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory (created if missing).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Few verification cases (for tests and a quick look); the experiments stay full length.
    #[arg(long)]
    pub quick: bool,
}

impl Default for Args {
    fn default() -> Self {
        Args {
            out: PathBuf::from("out"),
            quick: false,
        }
    }
}

/// The experiments reproduced, in `models/`.
pub const EXPERIMENTS: [&str; 2] = ["single-joint-sine", "robot-circle"];
/// The controllers compared in each (the paper's comparison).
/// `pd-paper` is the paper's baseline (PD on the link error straight to the motor).
pub const CONTROLLERS: [&str; 2] = ["tsm", "pd-paper"];
/// Also run when the experiment file has them: the TSM tuned by the same optimiser as the PDs
/// (not in the paper, which optimised only the PD), and the cascaded PD (a PD through the TSM's
/// inner loop, stronger than the paper's baseline); see the experiment files.
pub const OPTIONAL_CONTROLLERS: [&str; 2] = ["tsm-optimised", "pd-cascade"];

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

const STAGES: usize = 8;

/// The shipped robustness campaigns, in `models/campaigns/`.
pub const CAMPAIGNS: [&str; 2] = ["single-joint", "robot-circle"];
/// Sampled cases of each campaign with `--quick` (no corners).
pub const QUICK_CASES: usize = 3;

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

/// The experiment files: `models/` of the source tree, or the installed copy
/// (see `cmd::install`).
fn models_dir() -> anyhow::Result<PathBuf> {
    crate::cmd::install::models_dir()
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

/// One co-simulation run and its monolithic counterpart.
struct Pair {
    cosim: RunData,
    mono: RunData,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // SIGINT/SIGTERM stop the run at the next communication point or stage (exit 130/143).
    super::interrupt::flag();
    // Absolute, so that every path handed on (FMUs to the verification's own system files)
    // resolves wherever it is used from.
    let out = std::path::absolute(&args.out)
        .with_context(|| format!("resolving the output directory {}", args.out.display()))?;
    let mut pg = Progress::new();
    // A stale report must not survive a run that fails later.
    let report_path = out.join("report.md");
    let summary_path = out.join("summary.json");
    remove_if_exists(&report_path)?;
    remove_if_exists(&summary_path)?;
    for d in ["fmu", "systems", "runs", "plots"] {
        std::fs::create_dir_all(out.join(d))
            .with_context(|| format!("creating {}", out.join(d).display()))?;
    }

    // 1. FMUs.
    super::interrupt::check(|| "reproduce".to_string())?;
    pg.stage("building and packaging the FMUs");
    let fmus = crate::cmd::fmu::package_all(&out.join("fmu")).context("packaging the FMUs")?;
    let [controller_fmu, plant_fmu] = fmus.as_slice() else {
        bail!("expected two FMUs (controller, plant), got {}", fmus.len());
    };
    let fmu_rel = |p: &Path| -> anyhow::Result<String> {
        let name = p
            .file_name()
            .with_context(|| format!("FMU path {} has no file name", p.display()))?;
        Ok(format!("../fmu/{}", name.to_string_lossy()))
    };
    let (c_rel, p_rel) = (fmu_rel(controller_fmu)?, fmu_rel(plant_fmu)?);

    // 2. Systems.
    super::interrupt::check(|| "reproduce".to_string())?;
    pg.stage("writing the system files and their SSP exports");
    let models = models_dir()?;
    let mut exps = Vec::new();
    for name in EXPERIMENTS {
        let path = models.join(format!("{name}.toml"));
        let exp = Experiment::load(&path)
            .with_context(|| format!("loading the experiment {}", path.display()))?;
        exps.push(exp);
    }
    let mut system_files = Vec::new();
    let mut ssp_files = Vec::new();
    let mut specs = Vec::new();
    for exp in &exps {
        for label in controllers(exp) {
            let name = format!("{}-{label}", exp.file.name);
            let text = systems::system_toml(exp, label, &c_rel, &p_rel)?;
            let path = out.join("systems").join(format!("{name}.toml"));
            std::fs::write(&path, &text).with_context(|| format!("writing {}", path.display()))?;
            let spec = nsa_master::SystemSpec::load(&path)?;
            let ssp = out.join("systems").join(format!("{name}.ssp"));
            nsa_master::ssp::export_ssp(&spec, &ssp)
                .with_context(|| format!("exporting {}", ssp.display()))?;
            system_files.push(rel(&out, &path));
            ssp_files.push(rel(&out, &ssp));
            specs.push((exp, label, name, spec));
        }
    }

    // 3. Co-simulation runs.
    super::interrupt::check(|| "reproduce".to_string())?;
    pg.stage("co-simulating the controllers of both experiments through the master");
    let mut cosim: BTreeMap<String, RunData> = BTreeMap::new();
    // (φ, τ_k) of joint 1 of the single joint's runs, for the NSA characteristic figure.
    let mut nsa_loops: BTreeMap<String, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for (exp, label, name, spec) in &specs {
        let mcap = out.join("runs").join(format!("{name}.mcap"));
        let csv = out.join("runs").join(format!("{name}.csv"));
        let opts = nsa_master::RunOptions {
            out: Some(mcap.clone()),
            keep_traces: true,
            interrupt: super::interrupt::flag(),
            ..Default::default()
        };
        let tty = pg.tty;
        let mut progress = |f: f64| {
            if tty {
                eprint!("\r      {name}: {:3.0} %", 100.0 * f);
            }
        };
        let res = nsa_master::run_spec(spec.clone(), &opts, &mut progress);
        super::interrupt::check(|| format!("reproduce: co-simulation of {name}"))?;
        let res = res.with_context(|| format!("co-simulation of {name}"))?;
        if tty {
            eprint!("\r");
        }
        write_csv(&csv, &res.traces)?;
        if exp.file.name == EXPERIMENTS[0] && CONTROLLERS.contains(label) {
            if let (Some(phi), Some(tau)) = (
                res.traces.column("plant.phi[1]"),
                res.traces.column("plant.tau_k[1]"),
            ) {
                nsa_loops.insert(label.to_string(), (phi, tau));
            }
        }
        let source = format!(
            "co-simulation of NsaController + NsaRobot FMUs, nsa-master {} h = {} s",
            res.algorithm.as_str(),
            spec.simulation.step
        );
        let mut run = RunData::from_cosim(exp, label, &trim(&res.traces, exp), source, res.wall_s)?;
        if let Some(f) = &run.metrics.failure {
            bail!("co-simulation of {name} failed: {f}");
        }
        run.recordings = vec![rel(&out, &csv), rel(&out, &mcap)];
        run.probe = Some(nsa_experiment::tune::step_probe(exp, exp.law(label)?)?);
        eprintln!(
            "      {name}: {} steps in {:.2} s",
            res.stats.steps, res.wall_s
        );
        cosim.insert(name.clone(), run);
    }

    // 4. Monolithic reference runs.
    super::interrupt::check(|| "reproduce".to_string())?;
    pg.stage("running the monolithic loop for comparison");
    let mut pairs: BTreeMap<String, Pair> = BTreeMap::new();
    let mut deviations = Vec::new();
    // The TSM runs' full monolithic traces (bitwise the co-simulation's) for the actuator and
    // sliding-surface figures of stage 6.
    let mut tsm_traces: BTreeMap<String, nsa_experiment::Traces> = BTreeMap::new();
    for exp in &exps {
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
                tsm_traces.insert(exp.file.name.clone(), traces.clone());
            }
            let cs = cosim
                .remove(&name)
                .with_context(|| format!("no co-simulation run {name}"))?;
            let (dq, samples) = cs.max_deviation(&mono);
            if samples == 0 {
                bail!("{name}: the co-simulation and the monolithic run share no sample times");
            }
            deviations.push(summary::Deviation {
                run: format!("{}/{label}", exp.file.name),
                bitwise_identical: dq.iter().all(|d| *d == 0.0),
                max_abs_dq: dq,
                samples,
            });
            pairs.insert(name, Pair { cosim: cs, mono });
        }
    }
    let get = |exp: &str, c: &str| -> anyhow::Result<&Pair> {
        pairs
            .get(&format!("{exp}-{c}"))
            .with_context(|| format!("missing run {exp}-{c}"))
    };
    let (s_tsm, s_pd) = (
        get(EXPERIMENTS[0], "tsm")?,
        get(EXPERIMENTS[0], "pd-paper")?,
    );
    let (c_tsm, c_pd) = (
        get(EXPERIMENTS[1], "tsm")?,
        get(EXPERIMENTS[1], "pd-paper")?,
    );
    let opt = |exp: &str| pairs.get(&format!("{exp}-tsm-optimised")).map(|p| &p.cosim);
    let (s_opt, c_opt) = (opt(EXPERIMENTS[0]), opt(EXPERIMENTS[1]));
    let casc = |exp: &str| pairs.get(&format!("{exp}-pd-cascade")).map(|p| &p.cosim);
    let (s_casc, c_casc) = (casc(EXPERIMENTS[0]), casc(EXPERIMENTS[1]));

    // 5. Verification.
    super::interrupt::check(|| "reproduce".to_string())?;
    pg.stage(if args.quick {
        "running the verification (quick: few property cases)"
    } else {
        "running the verification"
    });
    let ver = verification::run(
        &models,
        nsa_verification::traces::FmuPaths {
            controller: controller_fmu.clone(),
            plant: plant_fmu.clone(),
        },
        &out,
        args.quick,
    )?;

    let mut sliding_text = ver.sliding_text.clone();
    for (r, exp) in [(&s_tsm.cosim, &exps[0]), (&c_tsm.cosim, &exps[1])] {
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
        sliding_text.push(format!(
            "During the tracking experiment {} (TSM, co-simulation), max abs(s) per joint over \
             the window [{a}, {b}] s: {} (boundary layer δ: {}).",
            r.experiment,
            max_s.join(", "),
            deltas.join(", ")
        ));
    }

    // 6. Plots.
    super::interrupt::check(|| "reproduce".to_string())?;
    pg.stage("drawing the plots");
    let plot_dir = out.join("plots");
    let mut plots = vec![
        figures::single_joint_tracking(
            &s_tsm.cosim,
            &s_pd.cosim,
            Some(report::torque_limits(&exps[0])[0]),
            &plot_dir,
        )?,
        figures::sliding_surface(&ver.sliding, &plot_dir)?,
        figures::circle_cartesian(&c_tsm.cosim, &c_pd.cosim, &exps[1].reference, &plot_dir)?,
        figures::circle_joint_errors(&c_tsm.cosim, &c_pd.cosim, &plot_dir)?,
        figures::circle_motor_torques(
            &c_tsm.cosim,
            &c_pd.cosim,
            &report::torque_limits(&exps[1]),
            &plot_dir,
        )?,
    ];
    if let (Some(t), Some(p), nsa_plant::PlantParams::SingleJoint(sj)) =
        (nsa_loops.get("tsm"), nsa_loops.get("pd"), &exps[0].actual)
    {
        plots.push(figures::nsa_characteristic(
            &[
                ("PD", report::plots::palette::PD, &p.0, &p.1),
                ("TSM", report::plots::palette::TSM, &t.0, &t.1),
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
            (tsm_traces.get(&exp.file.name), exp.law("tsm")?)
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
    for p in &mut plots {
        *p = rel(&out, p);
    }

    // 7. Robustness campaigns.
    pg.stage(if args.quick {
        "running the robustness campaigns through the FMUs (quick: few cases)"
    } else {
        "running the robustness campaigns through the FMUs"
    });
    let mut robustness = Vec::new();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    for name in CAMPAIGNS {
        let path = models.join("campaigns").join(format!("{name}.toml"));
        let mut c = nsa_campaign::Campaign::load(&path)?;
        if args.quick {
            c = c.with_cases(QUICK_CASES, None, Some(false));
        }
        let t = Instant::now();
        let through = c.spec.through;
        let results = crate::cmd::campaign::run_campaign(
            &c,
            through,
            threads,
            Some(nsa_campaign::FmuPaths {
                controller: controller_fmu.clone(),
                plant: plant_fmu.clone(),
            }),
            true,
        )
        .with_context(|| format!("campaign {}", path.display()))?;
        let wall_s = t.elapsed().as_secs_f64();
        let doc = c.document(through, &results);
        let dir = out.join("campaigns").join(name);
        crate::cmd::campaign::write_outputs(&c, through, &results, &doc, &dir)?;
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
        robustness.push(report::campaign::Robustness {
            spec: format!("models/campaigns/{name}.toml"),
            experiment: c.base.file.name.clone(),
            through,
            cases: c.cases.len(),
            controllers: c.laws.iter().map(|(n, _)| n.clone()).collect(),
            summary: doc["summary"].clone(),
            wins: doc["wins"].clone(),
            findings: report::campaign::findings(&c, &results, &doc),
            files: files.iter().map(|p| rel(&out, p)).collect(),
            wall_s,
            threads,
        });
    }

    // 8. Report.
    super::interrupt::check(|| "reproduce".to_string())?;
    pg.stage("writing report.md and summary.json");
    pg.finish();
    let mut timings = pg.timings.clone();
    timings.push(("total".into(), pg.total()));
    let experiment_files: Vec<PathBuf> = exps.iter().map(|e| e.path.clone()).collect();
    let fmus_rel: Vec<PathBuf> = fmus.iter().map(|p| rel(&out, p)).collect();
    let text = markdown::render(&markdown::ReportInputs {
        quick: args.quick,
        single: (&s_tsm.cosim, &s_pd.cosim),
        circle: (&c_tsm.cosim, &c_pd.cosim),
        optimised: (s_opt, c_opt),
        cascade: (s_casc, c_casc),
        monolithic: pairs.values().map(|p| &p.mono).collect(),
        deviations: &deviations,
        claims: &ver.claims,
        verification: &ver.summary,
        verification_notes: &ver.notes,
        verification_files: &ver.files,
        plots: &plots,
        fmus: &fmus_rel,
        systems: &system_files,
        ssps: &ssp_files,
        experiment_files: &experiment_files,
        master: "fixed-step Jacobi, communication step = controller sample period T_s = 1 ms"
            .into(),
        timings_s: &timings,
        sliding_text,
        robustness: report::campaign::markdown(&robustness, args.quick),
    });
    let sum = summary::build(summary::Inputs {
        quick: args.quick,
        single: (&s_tsm.cosim, &s_pd.cosim),
        circle: (&c_tsm.cosim, &c_pd.cosim),
        optimised: (s_opt, c_opt),
        cascade: (s_casc, c_casc),
        deviations: deviations.clone(),
        verification: ver.summary.clone(),
        robustness: robustness.iter().map(|r| r.json()).collect(),
        timings_s: timings.iter().cloned().collect(),
    });
    let json = serde_json::to_string_pretty(&sum).context("serialising summary.json")?;
    // Both written to temporary names first, then renamed: a failure while writing leaves
    // neither file half-written nor one without the other.
    let tmp = |p: &Path| p.with_extension("partial");
    for (path, body) in [(&report_path, text), (&summary_path, json + "\n")] {
        std::fs::write(tmp(path), body)
            .with_context(|| format!("writing {}", tmp(path).display()))?;
    }
    for path in [&summary_path, &report_path] {
        std::fs::rename(tmp(path), path)
            .with_context(|| format!("renaming {} to {}", tmp(path).display(), path.display()))?;
    }

    print_table(
        &s_tsm.cosim,
        &s_pd.cosim,
        &c_tsm.cosim,
        &c_pd.cosim,
        &ver.summary,
    );
    println!("report: {}", report_path.display());
    eprintln!("total {:.1} s", pg.total());
    if ver.summary.unexpected_failures.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "error: verification checks expected to hold failed: {}",
            ver.summary.unexpected_failures.join(", ")
        );
        Ok(ExitCode::FAILURE)
    }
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

fn print_table(
    st: &RunData,
    sp: &RunData,
    ct: &RunData,
    cp: &RunData,
    ver: &summary::VerificationSummary,
) {
    use report::paper;
    println!();
    println!(
        "{:<34}{:>14}{:>14}{:>14}{:>14}",
        "", "TSM ours", "TSM paper", "PD ours", "PD paper"
    );
    println!(
        "{:<34}{:>14.3e}{:>14}{:>14.3e}{:>14}",
        "single joint max|e| [rad]",
        st.metrics.max_abs_error[0],
        format!("~{}", paper::SINGLE_JOINT_TSM_MAX_RAD),
        sp.metrics.max_abs_error[0],
        format!("<{}", paper::SINGLE_JOINT_PD_MAX_RAD)
    );
    println!(
        "{:<34}{:>14.3}{:>14}{:>14.3}{:>14}",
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
