//! nsa-campaign: robustness campaigns over the closed loop of an experiment.
//!
//! A campaign ([`spec`]) names an experiment (`models/*.toml`), the controllers (law names of
//! its `[[controllers]]`) and factors: plant multipliers the controller does not know about,
//! a disturbance, an initial error, a fault of the first encoder sample. [`cases`] draws the
//! cases, [`Campaign::run`] runs every case with every controller, monolithically
//! (`nsa_experiment::Experiment::run`) or through the FMU pair ([`fmu`], instances reused),
//! on K threads, and [`metrics`] turns each run into the campaign's metrics beside the case's
//! a-priori bound on |s| ([`predict`]). [`summary`] gives the quantiles and the win counts,
//! [`fold`] the same streamed case by case in bounded memory (the merge of Parquet partials);
//! [`shard`] carries a shard's results bit-exactly to the merge.
//!
//! **Determinism.** A case's values depend on the seed and its index only; every run starts
//! from the case's initial state (a fresh plant and controller, or `fmi2Reset` instances);
//! results are stored by (case, controller) index. So the results are bitwise the same for
//! any number of threads.

#![forbid(unsafe_code)]
#![allow(clippy::needless_range_loop)]

pub mod cases;
pub mod findings;
pub mod fmu;
pub mod fold;
pub mod metrics;
pub mod predict;
pub mod shard;
pub mod spec;
pub mod summary;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use nsa_control::OuterLaw;
use nsa_experiment::{Experiment, ExperimentError};
use nsa_plant::PlantParams;
use serde::Serialize;

pub use cases::Case;
pub use fmu::{FmuPair, FmuPaths};
pub use metrics::{CaseMetrics, CaseTrace};
pub use spec::{CampaignSpec, SpecError, Through};

/// Why a campaign could not run.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The spec file.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The experiment the spec names.
    #[error("{spec}: experiment {experiment}: {source}")]
    Experiment {
        /// The spec file.
        spec: String,
        /// The experiment file.
        experiment: String,
        /// What the experiment loader said.
        #[source]
        source: ExperimentError,
    },
    /// A controller name that is not a law of the experiment.
    #[error(
        "{spec}: controllers: '{name}' is not a controller of {experiment} (it has: {available})"
    )]
    UnknownController {
        /// The spec file.
        spec: String,
        /// The experiment file.
        experiment: String,
        /// The name.
        name: String,
        /// The names the experiment has.
        available: String,
    },
    /// A factor the experiment's plant does not have.
    #[error("{spec}: factors.{factor}: {reason}")]
    Factor {
        /// The spec file.
        spec: String,
        /// The factor.
        factor: String,
        /// Why.
        reason: String,
    },
    /// One case could not be set up (its plant is not valid, an FMU refused it).
    #[error("{spec}: case {case} ({controller}): {reason}")]
    Case {
        /// The spec file.
        spec: String,
        /// Case index.
        case: usize,
        /// Controller.
        controller: String,
        /// Why.
        reason: String,
    },
}

/// The fundamental frequency of a reference \[Hz\]: the slowest sine's, or the circle's.
fn reference_hz(r: &nsa_control::ReferenceSpec) -> f64 {
    match r {
        nsa_control::ReferenceSpec::JointSine { omega, .. } => {
            let w = omega
                .iter()
                .map(|w| w.abs())
                .filter(|w| *w > 0.0)
                .fold(f64::INFINITY, f64::min);
            if w.is_finite() {
                w / std::f64::consts::TAU
            } else {
                0.0
            }
        }
        nsa_control::ReferenceSpec::CartesianCircle { period, .. } => 1.0 / period,
    }
}

/// One case run with one controller: an entry of `results`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseResult {
    /// Case index.
    pub case: usize,
    /// Controller (law name).
    pub controller: String,
    /// A corner of the ranges' box.
    pub corner: bool,
    /// Every factor's value.
    pub factors: serde_json::Value,
    /// The metrics.
    #[serde(flatten)]
    pub metrics: CaseMetrics,
    /// The a-priori ultimate bound on |s| per joint (TSM), computed before the run.
    pub predicted_s_bound: Option<Vec<f64>>,
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Worker threads (≥ 1).
    pub threads: usize,
    /// FMUs or monolithic.
    pub through: Through,
    /// The FMUs (needed for [`Through::Fmu`]).
    pub fmus: Option<FmuPaths>,
}

/// A loaded campaign: spec, base experiment, laws and cases.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The spec.
    pub spec: CampaignSpec,
    /// The experiment as its file stands.
    pub base: Experiment,
    /// (name, law) per controller of the spec.
    pub laws: Vec<(String, OuterLaw)>,
    /// Every case.
    pub cases: Vec<Case>,
    /// Reference bounds per joint (max|q̇|, max|q̈|, max|q⃛|), for the predictions.
    pub reference_bounds: Vec<(f64, f64, f64)>,
}

impl Campaign {
    /// Load the spec's experiment, check the controllers and factors, draw the cases.
    pub fn new(spec: CampaignSpec) -> Result<Self, CampaignError> {
        let sp = spec.path.display().to_string();
        let ex = spec.experiment.display().to_string();
        let base =
            Experiment::load(&spec.experiment).map_err(|source| CampaignError::Experiment {
                spec: sp.clone(),
                experiment: ex.clone(),
                source,
            })?;
        let mut laws = Vec::new();
        for name in &spec.controllers {
            let law = base
                .law(name)
                .map_err(|_| CampaignError::UnknownController {
                    spec: sp.clone(),
                    experiment: ex.clone(),
                    name: name.clone(),
                    available: base
                        .file
                        .controllers
                        .iter()
                        .map(|c| c.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                })?;
            laws.push((name.clone(), law));
        }
        if matches!(base.nominal, PlantParams::SingleJoint(_)) {
            for f in spec::FACTORS.iter().filter(|f| f.robot_only) {
                if spec.factors.contains_key(f.name) {
                    return Err(CampaignError::Factor {
                        spec: sp,
                        factor: f.name.to_string(),
                        reason: format!("applies to the robot only; {ex} is the single-joint rig"),
                    });
                }
            }
        }
        let cases = cases::generate(&spec);
        let reference_bounds = predict::reference_bounds(&base);
        Ok(Campaign {
            spec,
            base,
            laws,
            cases,
            reference_bounds,
        })
    }

    /// Load a spec file and its campaign.
    pub fn load(path: &std::path::Path) -> Result<Self, CampaignError> {
        Self::new(CampaignSpec::load(path)?)
    }

    /// Replace the number of sampled cases (and draw the cases again).
    pub fn with_cases(mut self, cases: usize, seed: Option<u64>, corners: Option<bool>) -> Self {
        self.spec.cases = cases;
        if let Some(s) = seed {
            self.spec.seed = s;
        }
        if let Some(c) = corners {
            self.spec.corners = c;
        }
        self.cases = cases::generate(&self.spec);
        self
    }

    fn case_error(&self, case: usize, c: usize, reason: String) -> CampaignError {
        CampaignError::Case {
            spec: self.spec.path.display().to_string(),
            case,
            controller: self.laws[c].0.clone(),
            reason,
        }
    }

    /// The experiment of case `i`.
    pub fn case_experiment(&self, i: usize) -> Result<Experiment, CampaignError> {
        cases::apply(&self.base, &self.cases[i])
            .map_err(|e| self.case_error(i, 0, format!("the case's experiment: {e}")))
    }

    fn settings(&self, exp: &Experiment, c: usize) -> metrics::MetricSettings {
        let limits = match &exp.nominal {
            PlantParams::SingleJoint(s) => [s.joint.motor.torque_limit; 3],
            PlantParams::Robot3dof(r) => [
                r.joint1.motor.torque_limit,
                r.joint2.motor.torque_limit,
                r.joint3.motor.torque_limit,
            ],
        };
        metrics::MetricSettings {
            n: exp.n_joints(),
            window: exp.file.steady_state_window,
            ts: exp.file.ts,
            torque_limit: limits,
            robot: matches!(exp.nominal, PlantParams::Robot3dof(_)),
            lc_threshold: self.spec.limit_cycle_threshold,
            lc_window: self.spec.limit_cycle_window_s,
            has_s: matches!(self.laws[c].1, OuterLaw::Tsm { .. }),
            reference_hz: reference_hz(&exp.file.reference),
            disturbance_hz: exp.file.disturbance.as_ref().map_or(0.0, |d| {
                d.amplitude
                    .iter()
                    .zip(&d.frequency_hz)
                    .filter(|(a, _)| **a != 0.0)
                    .map(|(_, f)| f.abs())
                    .fold(0.0, f64::max)
            }),
        }
    }

    /// Case `i` with controller `c`, monolithically: the trace and the failure.
    pub fn trace_monolithic(
        &self,
        i: usize,
        c: usize,
    ) -> Result<(CaseTrace, Option<String>), CampaignError> {
        let exp = self.case_experiment(i)?;
        let (name, law) = &self.laws[c];
        let r = exp
            .run(name, *law, true)
            .map_err(|e| self.case_error(i, c, e.to_string()))?;
        let tr = r.traces.unwrap_or_default();
        let n = exp.n_joints();
        let mut out = CaseTrace::default();
        for k in 0..tr.t.len() {
            out.t.push(tr.t[k]);
            out.e.push(std::array::from_fn(|j| {
                if j < n {
                    tr.q_ref[k][j] - tr.q[k][j]
                } else {
                    0.0
                }
            }));
            out.e_dot.push(tr.e_dot[k]);
            out.s.push(tr.s[k]);
            out.tau_m.push(tr.tau_m[k]);
            out.tau_k_star.push(tr.tau_k_star[k]);
            out.tau_k.push(tr.tau_k[k]);
            out.cart_err2.push(match (tr.p.get(k), tr.p_ref.get(k)) {
                (Some(p), Some(r)) => (0..3).map(|j| (p[j] - r[j]).powi(2)).sum(),
                _ => 0.0,
            });
        }
        Ok((out, r.metrics.failure))
    }

    /// Case `i` with controller `c` through an FMU pair.
    pub fn trace_fmu(
        &self,
        pair: &mut FmuPair,
        i: usize,
        c: usize,
    ) -> Result<(CaseTrace, Option<String>), CampaignError> {
        let exp = self.case_experiment(i)?;
        pair.run(&exp, &self.laws[c].0)
            .map_err(|e| self.case_error(i, c, e))
    }

    /// The result of case `i` with controller `c` from its trace.
    pub fn result(
        &self,
        i: usize,
        c: usize,
        trace: &CaseTrace,
        failure: Option<String>,
    ) -> Result<CaseResult, CampaignError> {
        let exp = self.case_experiment(i)?;
        let predicted = predict::predicted_s_bound(&exp, &self.laws[c].1, &self.reference_bounds);
        Ok(CaseResult {
            case: i,
            controller: self.laws[c].0.clone(),
            corner: self.cases[i].corner,
            factors: self.cases[i].factors_json(),
            metrics: metrics::compute(trace, failure, &self.settings(&exp, c)),
            predicted_s_bound: predicted,
        })
    }

    /// Run every case with every controller. `progress(done, total)` is called after each
    /// run (from the worker threads). Results are ordered by case, then controller in the
    /// spec's order, whatever `threads` is.
    pub fn run(
        &self,
        opts: &RunOptions,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Vec<CaseResult>, CampaignError> {
        let all: Vec<usize> = (0..self.cases.len()).collect();
        self.run_cases(opts, &all, progress)
    }

    /// [`Self::run`] for the cases `cases` only (indices into [`Self::cases`], ascending; a
    /// shard's, see [`shard`]): every one with every controller, ordered by case, then
    /// controller. Each result is the one the whole campaign has for that case, bitwise.
    pub fn run_cases(
        &self,
        opts: &RunOptions,
        cases: &[usize],
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Vec<CaseResult>, CampaignError> {
        let nc = self.laws.len();
        if let Some(&bad) = cases.iter().find(|&&i| i >= self.cases.len()) {
            return Err(CampaignError::Case {
                spec: self.spec.path.display().to_string(),
                case: bad,
                controller: self.laws[0].0.clone(),
                reason: format!("no such case: the campaign has {}", self.cases.len()),
            });
        }
        let total = cases.len() * nc;
        let next = AtomicUsize::new(0);
        let done = AtomicUsize::new(0);
        let stop = AtomicBool::new(false);
        let slots: Mutex<Vec<Option<Result<CaseResult, CampaignError>>>> =
            Mutex::new((0..total).map(|_| None).collect());
        let threads = opts.threads.clamp(1, total.max(1));
        if opts.through == Through::Fmu && opts.fmus.is_none() {
            return Err(CampaignError::Case {
                spec: self.spec.path.display().to_string(),
                case: 0,
                controller: self.laws[0].0.clone(),
                reason: "through = \"fmu\" needs the packaged FMUs".into(),
            });
        }
        std::thread::scope(|scope| {
            for _ in 0..threads {
                scope.spawn(|| {
                    let mut pair: Option<FmuPair> = None;
                    loop {
                        if stop.load(Ordering::Relaxed) {
                            return;
                        }
                        let job = next.fetch_add(1, Ordering::Relaxed);
                        if job >= total {
                            return;
                        }
                        let (i, c) = (cases[job / nc], job % nc);
                        let traced = match opts.through {
                            Through::Monolithic => self.trace_monolithic(i, c),
                            Through::Fmu => {
                                if pair.is_none() {
                                    let paths = opts.fmus.as_ref().expect("checked above");
                                    match FmuPair::open(paths) {
                                        Ok(p) => pair = Some(p),
                                        Err(e) => {
                                            stop.store(true, Ordering::Relaxed);
                                            slots.lock().expect("no panics while held")[job] =
                                                Some(Err(self.case_error(i, c, e)));
                                            return;
                                        }
                                    }
                                }
                                self.trace_fmu(pair.as_mut().expect("opened"), i, c)
                            }
                        };
                        let r = traced.and_then(|(tr, f)| self.result(i, c, &tr, f));
                        if r.is_err() {
                            stop.store(true, Ordering::Relaxed);
                        }
                        slots.lock().expect("no panics while held")[job] = Some(r);
                        progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                    }
                });
            }
        });
        let slots = slots.into_inner().expect("no panics while held");
        // The first error in (case, controller) order, else every result.
        let mut out = Vec::with_capacity(total);
        for s in slots {
            match s {
                Some(Ok(r)) => out.push(r),
                Some(Err(e)) => return Err(e),
                None => {}
            }
        }
        if out.len() != total {
            return Err(CampaignError::Case {
                spec: self.spec.path.display().to_string(),
                case: cases[out.len() / nc],
                controller: self.laws[out.len() % nc].0.clone(),
                reason: "not run: the campaign stopped at an earlier error".into(),
            });
        }
        Ok(out)
    }

    /// The spec part of the JSON document.
    pub fn spec_json(&self) -> serde_json::Value {
        serde_json::json!({
            "file": self.spec.path.display().to_string(),
            "experiment": self.base.file.name,
            "experiment_file": self.spec.experiment.display().to_string(),
            "seed": self.spec.seed,
            "cases_sampled": self.spec.cases,
            "corners": self.spec.corners,
            "factors": self.spec.factors,
            "limit_cycle_threshold": self.spec.limit_cycle_threshold,
            "limit_cycle_window_s": self.spec.limit_cycle_window_s,
            "torque_hf_cutoff": format!("tau_m minus its centred {} ms moving average (first null at {} Hz)", metrics::HF_WINDOW_S * 1e3, 1.0 / metrics::HF_WINDOW_S),
        })
    }

    /// The whole `--json` document: spec, controllers, cases, results, summary, wins.
    pub fn document(&self, through: Through, results: &[CaseResult]) -> serde_json::Value {
        let mut spec = self.spec_json();
        spec["through"] = serde_json::json!(through);
        serde_json::json!({
            "spec": spec,
            "controllers": self.laws.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
            "cases": self.cases.len(),
            "results": results,
            "summary": summary::summary(self, results),
            "wins": summary::wins(self, results),
        })
    }
}
