//! The runner: system file → checked system → loaded instances → stepping loop → recordings.
//! The library entry points for the CLI and for other crates ([`run_file`], [`run_checked`]).

use crate::algorithm::{
    Bus, Probe, RunError, Sources, Stats, Stepper, Termination, DEFAULT_DIVERGENCE_LIMIT,
};
use crate::check::{check, CheckError, CheckedSystem, TypedValue};
use crate::graph::{gauss_seidel_order, propagation_order, AlgebraicLoop};
use crate::load::load;
use crate::record::{self, Columns, MemoryRecorder, RecordError, Recorder, Traces};
use crate::system::{Algorithm, Overrides, StartValue, SystemError, SystemSpec};
use nsa_fmi2::import::{Fmu, ImportError, Instance, InstanceOptions, OpenOptions};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Any failure of a co-simulation run.
#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    #[error(transparent)]
    System(#[from] SystemError),
    #[error(transparent)]
    Check(Box<CheckError>),
    #[error(transparent)]
    Loop(#[from] AlgebraicLoop),
    #[error("instance '{instance}': {cause}")]
    Load {
        instance: String,
        cause: Box<ImportError>,
    },
    #[error("instance '{instance}': {phase}: {cause}")]
    Init {
        instance: String,
        phase: String,
        cause: Box<ImportError>,
    },
    #[error("{0}")]
    StepMismatch(String),
    #[error("divergence limit {0}: must be a positive number")]
    DivergenceLimit(f64),
    #[error(transparent)]
    Run(Box<RunError>),
    #[error(transparent)]
    Record(#[from] RecordError),
}

impl From<CheckError> for MasterError {
    fn from(e: CheckError) -> Self {
        Self::Check(Box::new(e))
    }
}

impl From<RunError> for MasterError {
    fn from(e: RunError) -> Self {
        Self::Run(Box::new(e))
    }
}

/// Command-line style overrides and outputs of a run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub stop: Option<f64>,
    pub step: Option<f64>,
    pub algorithm: Option<Algorithm>,
    /// `instance.variable = value`, applied after the file's start values.
    pub overrides: Vec<(String, StartValue)>,
    /// `.csv` or `.mcap` file to write.
    pub out: Option<PathBuf>,
    /// Keep every sample in memory ([`RunResult::traces`]).
    pub keep_traces: bool,
    /// Parent of the FMUs' temporary unpack directories.
    pub unpack_in: Option<PathBuf>,
    /// Echo FMU log messages to stderr.
    pub log_to_stderr: bool,
    /// Libraries to load globally before the FMUs (see `nsa_fmi2::import::OpenOptions`).
    pub preload: Vec<PathBuf>,
    /// Run although an instance's declared sample period `Ts`/`T_s` is not a whole multiple
    /// of the communication step (see [`step_findings`]); the finding becomes a warning.
    pub allow_step_mismatch: bool,
    /// Largest magnitude a connected or recorded Real value may reach before the run ends as
    /// diverged (default [`DEFAULT_DIVERGENCE_LIMIT`] = 1e6; non-finite values always end it).
    pub divergence_limit: Option<f64>,
    /// When set (by a signal handler, say), the run stops at the next communication point
    /// with [`RunError::Interrupted`]: the instances are freed, their unpack directories
    /// removed, an MCAP recording is finished with its summary and footer and a CSV one is
    /// left as `NAME.csv.partial` ([`record::partial_path`]).
    pub interrupt: Option<Arc<AtomicBool>>,
}

impl RunOptions {
    /// The `stop`, `step`, `algorithm` and start-value overrides, for [`load`] and
    /// [`SystemSpec::apply`].
    pub fn spec_overrides(&self) -> Overrides {
        Overrides {
            step: self.step,
            stop: self.stop,
            algorithm: self.algorithm,
            starts: self.overrides.clone(),
        }
    }
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// All samples (empty unless `keep_traces`).
    pub traces: Traces,
    pub stats: Stats,
    /// Wall time of the stepping loop (instantiation and initialisation excluded).
    pub wall_s: f64,
    /// The last recorded value of every recorded variable.
    pub final_values: BTreeMap<String, f64>,
    /// The algorithm that actually ran.
    pub algorithm: Algorithm,
    /// Notes about the run (e.g. adaptive fell back to fixed step, an FMU ended the run).
    pub notes: Vec<String>,
    /// Findings of the check (unit mismatches, unconnected inputs) and of
    /// [`step_findings`].
    pub warnings: Vec<String>,
    /// Set when an FMU ended the simulation before the stop time (FMI 2.0 §4.2.3): the run
    /// stopped at [`Termination::time`], a success (see [`crate::algorithm`]).
    pub terminated: Option<Termination>,
}

/// A communication step that does not suit an instance's sampling (see [`step_findings`]).
#[derive(Debug, Clone, PartialEq)]
pub struct StepFinding {
    pub instance: String,
    /// What declares the period: `parameter 'Ts'` or `DefaultExperiment stepSize`.
    pub declared_by: String,
    pub period: f64,
    pub step: f64,
    /// A declared sample period parameter (an error unless allowed), not just a proposed
    /// step size (a warning).
    pub sample_period: bool,
    pub message: String,
}

/// The algorithm that will run: adaptive needs every FMU to declare `canGetAndSetFMUstate`
/// and `canHandleVariableCommunicationStepSize`, else fixed-step Gauss–Seidel (with a note).
pub fn effective_algorithm(sys: &CheckedSystem) -> (Algorithm, Option<String>) {
    let s = &sys.settings;
    if s.algorithm != Algorithm::Adaptive {
        return (s.algorithm, None);
    }
    let unable: Vec<String> = sys
        .instances
        .iter()
        .filter(|i| {
            i.description.co_simulation.as_ref().is_none_or(|c| {
                !(c.can_get_and_set_fmu_state && c.can_handle_variable_communication_step_size)
            })
        })
        .map(|i| i.name.clone())
        .collect();
    if unable.is_empty() {
        return (Algorithm::Adaptive, None);
    }
    (
        Algorithm::GaussSeidel,
        Some(format!(
            "adaptive step needs canGetAndSetFMUstate and canHandleVariableCommunicationStepSize, which {} lack(s): running fixed-step Gauss-Seidel with step {} instead",
            unable.join(", "),
            s.step
        )),
    )
}

/// The fixed communication step `h` against each instance's sampling: a Real parameter named
/// `Ts` or `T_s` (its value in the system, else its start value: a sample period, as the
/// NsaController's), or else the `DefaultExperiment stepSize` the FMU proposes (FMI 2.0
/// §2.2.5). A sample period `P` suits `h` only if `P = m·h` for a whole `m ≥ 1`: then every
/// sample instant `t0 + k·P` is a communication point and the FMU samples its inputs there.
/// Else either `h > P`, and a step covers several sample instants that all see the inputs
/// held from the step's start (the NsaController takes every sample instant in `[t, t + h)`
/// that way, so its feedback runs at `h`, not `Ts`: at h = 10 ms the single joint, tuned for
/// 1 ms, is unstable, yet stays bounded), or `P/h` is not whole and sample instants fall
/// between communication points, where the inputs are up to `h` old. A proposed step size
/// (no `Ts` parameter) is reported only when `h` is coarser than it: a finer step is how a
/// continuous FMU is run more accurately. Only for the fixed-step algorithms (the adaptive
/// one chooses its steps itself).
pub fn step_findings(sys: &CheckedSystem, algorithm: Algorithm) -> Vec<StepFinding> {
    let mut out = Vec::new();
    if algorithm == Algorithm::Adaptive {
        return out;
    }
    let h = sys.settings.step;
    let fname = sys.file.display();
    for inst in &sys.instances {
        let md = &inst.description;
        let param = md.model_variables.iter().enumerate().find(|(_, v)| {
            (v.name == "Ts" || v.name == "T_s")
                && v.causality == nsa_fmi2::description::Causality::Parameter
                && v.kind.base_type() == nsa_fmi2::description::BaseType::Real
        });
        let declared = match param {
            Some((vi, v)) => {
                let given = inst.starts.iter().find_map(|(i, tv)| match tv {
                    TypedValue::Real(x) if *i == vi => Some(*x),
                    _ => None,
                });
                let start = match &v.kind {
                    nsa_fmi2::description::VariableType::Real { start, .. } => *start,
                    _ => None,
                };
                given
                    .or(start)
                    .map(|p| (format!("parameter '{}'", v.name), p, true))
            }
            None => md
                .default_experiment
                .as_ref()
                .and_then(|d| d.step_size)
                .map(|p| ("DefaultExperiment stepSize".to_string(), p, false)),
        };
        let Some((by, p, sample_period)) = declared else {
            continue;
        };
        if !(p > 0.0 && p.is_finite()) {
            continue;
        }
        let m = p / h;
        let whole = m.round() >= 1.0 && (m - m.round()).abs() <= 1e-9 * m.max(1.0);
        // A proposed step size only matters when the step is coarser than it.
        if whole || (!sample_period && h <= p * (1.0 + 1e-9)) {
            continue;
        }
        let why = if !sample_period {
            format!(
                "the step is {} times coarser than the FMU proposes",
                sig4(h / p)
            )
        } else if h > p {
            format!(
                "each step covers {} sample periods, and every sample instant inside a step sees the inputs held from the step's start, so the sampled feedback runs at h, not at the sample period",
                sig4(h / p)
            )
        } else {
            format!(
                "{p:?}/{h:?} = {} is not whole, so sample instants fall between communication points and see inputs up to h old",
                sig4(m)
            )
        };
        let what = if sample_period {
            "sample period"
        } else {
            "proposed step size"
        };
        out.push(StepFinding {
            instance: inst.name.clone(),
            declared_by: by.clone(),
            period: p,
            step: h,
            sample_period,
            message: format!(
                "{fname}: instance '{}': communication step h = {h:?} s is not a whole fraction of its {what} {p:?} s ({by}): {why}; use step = {p:?} (or {p:?}/n)",
                inst.name
            ),
        });
    }
    out
}

/// `x` with four significant digits: fixed-point in [1e-3, 1e6), else in exponent form (a
/// message never prints a 300-digit number).
fn sig4(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

/// Recorder fan-out that also keeps the last sample.
struct Tee {
    sinks: Vec<Box<dyn Recorder>>,
    memory: Option<MemoryRecorder>,
    last: Vec<f64>,
}

impl Recorder for Tee {
    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        self.last.clear();
        self.last.extend_from_slice(values);
        if let Some(m) = self.memory.as_mut() {
            m.sample(t, values)?;
        }
        for s in &mut self.sinks {
            s.sample(t, values)?;
        }
        Ok(())
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        self.end(false)
    }
    fn abandon(&mut self) -> Result<(), RecordError> {
        self.end(true)
    }
}

impl Tee {
    fn end(&mut self, abandon: bool) -> Result<(), RecordError> {
        let mut first = Ok(());
        for s in &mut self.sinks {
            let r = if abandon { s.abandon() } else { s.finish() };
            if let Err(e) = r {
                if first.is_ok() {
                    first = Err(e);
                }
            }
        }
        first
    }
}

/// Reads, checks and runs a `.toml` or `.ssp` system file.
pub fn run_file(
    path: &Path,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<RunResult, MasterError> {
    let spec = load(path, &opts.spec_overrides())?;
    run_checked(&check(&spec)?, opts, progress)
}

/// Checks and runs a system, with the overrides of `opts` put into it first.
pub fn run_spec(
    mut spec: SystemSpec,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<RunResult, MasterError> {
    spec.apply(&opts.spec_overrides());
    run_checked(&check(&spec)?, opts, progress)
}

/// Loaded FMUs and initialised instances of a checked system.
pub struct Loaded {
    /// The opened FMUs, one per FMU file (instances of one file share it).
    pub fmus: Vec<Fmu>,
    pub instances: Vec<Instance>,
}

fn set_start(inst: &Instance, vr: u32, v: &TypedValue) -> Result<(), ImportError> {
    match v {
        TypedValue::Real(x) => inst.set_real(&[vr], &[*x]),
        TypedValue::Integer(i) => inst.set_integer(&[vr], &[*i]),
        TypedValue::Boolean(b) => inst.set_boolean(&[vr], &[*b as i32]),
        TypedValue::String(s) => inst.set_string(&[vr], &[s.as_str()]),
        TypedValue::Float32(x) => inst.set_float32(&[vr], &[*x]),
        TypedValue::Int(ty, i) => inst.set_int(*ty, &[vr], &[*i]),
        TypedValue::Binary(b) => inst.set_binary(&[vr], &[b.as_slice()]),
    }
}

/// Opens every FMU, instantiates, applies start values and initialises (up to
/// `fmi2ExitInitializationMode`).
pub fn load_and_initialize(sys: &CheckedSystem, opts: &RunOptions) -> Result<Loaded, MasterError> {
    let open = OpenOptions {
        unpack_in: opts.unpack_in.clone(),
        preload: opts.preload.clone(),
        ..Default::default()
    };
    let iopts = InstanceOptions {
        log_to_stderr: opts.log_to_stderr,
        logging_on: opts.log_to_stderr,
        ..Default::default()
    };
    let mut fmus = Vec::new();
    let mut instances = Vec::new();
    let s = &sys.settings;
    for ci in &sys.instances {
        let load = |e: ImportError| MasterError::Load {
            instance: ci.name.clone(),
            cause: Box::new(e),
        };
        // One unpacked FMU per file, shared by its instances, unless the FMU allows one
        // instance per process (then each instance gets its own copy, as before).
        let once = ci
            .description
            .co_simulation
            .as_ref()
            .is_some_and(|c| c.can_be_instantiated_only_once_per_process);
        let shared = if once {
            None
        } else {
            fmus.iter().position(|f: &Fmu| f.path() == ci.fmu.as_path())
        };
        let fi = match shared {
            Some(fi) => fi,
            None => {
                // The description parsed by the check, not a second parse; a rewritten
                // archive is refused (ImportError::Changed).
                fmus.push(Fmu::open_described(&ci.described, &open).map_err(load)?);
                fmus.len() - 1
            }
        };
        let fmu = &fmus[fi];
        let inst = fmu.instantiate(&ci.name, &iopts).map_err(load)?;
        let init = |phase: &str| {
            let phase = phase.to_string();
            let name = ci.name.clone();
            move |e: ImportError| MasterError::Init {
                instance: name,
                phase,
                cause: Box::new(e),
            }
        };
        inst.setup_experiment(None, s.start, Some(s.stop))
            .map_err(init("fmi2SetupExperiment"))?;
        // In file order (structural parameters such as a configuration switch come first).
        for (vi, v) in &ci.starts {
            let var = &ci.description.model_variables[*vi];
            set_start(&inst, var.value_reference, v)
                .map_err(init(&format!("setting start value of '{}'", var.name)))?;
        }
        inst.enter_initialization_mode()
            .map_err(init("fmi2EnterInitializationMode"))?;
        inst.exit_initialization_mode()
            .map_err(init("fmi2ExitInitializationMode"))?;
        instances.push(inst);
    }
    Ok(Loaded { fmus, instances })
}

/// The [`step_findings`] of `algorithm` as warnings; a declared sample period the step does
/// not suit is an error ([`MasterError::StepMismatch`]) unless `allow_step_mismatch`. The CLI
/// calls it before the FMUs are loaded, [`run_checked`] again before the run.
pub fn step_warnings(
    sys: &CheckedSystem,
    algorithm: Algorithm,
    allow_step_mismatch: bool,
) -> Result<Vec<String>, MasterError> {
    let mut warnings = Vec::new();
    for f in step_findings(sys, algorithm) {
        if f.sample_period && !allow_step_mismatch {
            return Err(MasterError::StepMismatch(format!(
                "{}, or run it anyway with RunOptions::allow_step_mismatch (`cosim --allow-step-mismatch`)",
                f.message
            )));
        }
        warnings.push(f.message);
    }
    Ok(warnings)
}

/// Runs a checked system.
pub fn run_checked(
    sys: &CheckedSystem,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<RunResult, MasterError> {
    let order = propagation_order(sys)?;
    let mut bus = Bus::new(sys, &order);
    let gs_order = gauss_seidel_order(sys);
    bus.plan_gauss_seidel(&gs_order);
    let (probe, cols): (Probe, Columns) = Probe::new(sys);

    let mut notes = Vec::new();
    let s = &sys.settings;
    let (algorithm, fallback) = effective_algorithm(sys);
    notes.extend(fallback);
    let mut warnings = sys.warnings.clone();
    warnings.extend(step_warnings(sys, algorithm, opts.allow_step_mismatch)?);
    let divergence_limit = opts.divergence_limit.unwrap_or(DEFAULT_DIVERGENCE_LIMIT);
    if divergence_limit.is_nan() || divergence_limit <= 0.0 {
        return Err(MasterError::DivergenceLimit(divergence_limit));
    }

    // Open the file recorder before loading so a bad --out fails fast.
    let mut sinks: Vec<Box<dyn Recorder>> = Vec::new();
    if let Some(out) = &opts.out {
        sinks.push(record::open(out, &cols)?);
    }
    let mut tee = Tee {
        sinks,
        memory: opts.keep_traces.then(|| MemoryRecorder::new(&cols)),
        last: Vec::new(),
    };

    let interrupted = || {
        opts.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    };
    let loaded = match load_and_initialize(sys, opts) {
        Ok(l) => l,
        Err(e) => {
            let _ = if interrupted() {
                tee.abandon()
            } else {
                tee.finish()
            };
            return Err(e);
        }
    };
    if interrupted() {
        let _ = tee.abandon();
        return Err(RunError::Interrupted { time: s.start }.into());
    }
    let mut stepper = Stepper {
        sys,
        instances: &loaded.instances,
        bus,
        sources: Sources::new(sys),
        gs_order,
        probe,
        divergence_limit,
        interrupt: opts.interrupt.clone(),
        warnings: Default::default(),
    };
    let output_interval = s.output_interval.unwrap_or(s.step);
    let started = Instant::now();
    let result = match algorithm {
        Algorithm::Adaptive => stepper.run_adaptive(
            s.start,
            s.stop,
            s.step,
            s.step.max(output_interval),
            s.min_step.unwrap_or(s.step * 1e-3),
            output_interval,
            s.rtol,
            s.atol,
            &mut tee,
            progress,
        ),
        alg => {
            let every = (output_interval / s.step).round().max(1.0) as u64;
            stepper.run_fixed(alg, s.start, s.stop, s.step, every, &mut tee, progress)
        }
    };
    let wall_s = started.elapsed().as_secs_f64();
    // One note per instance whose fmi2DoStep returned fmi2Warning (a success, FMI 2.0
    // §2.1.3, whose reason is in the FMU's log).
    for (i, n, first) in stepper.warnings.counts() {
        notes.push(format!(
            "instance '{}': fmi2DoStep returned fmi2Warning {n} time{} (the first at t = {first}); the FMU's log says why (`cosim --fmu-log`)",
            sys.instances[i].name,
            if n == 1 { "" } else { "s" },
        ));
    }
    // Terminate every instance, then finish the recordings, also after a failure.
    let mut term_err = None;
    if result.is_ok() {
        for inst in &loaded.instances {
            if let Err(e) = inst.terminate() {
                term_err.get_or_insert(MasterError::Init {
                    instance: inst.name().to_string(),
                    phase: "fmi2Terminate".into(),
                    cause: Box::new(e),
                });
            }
        }
    }
    let fin = if matches!(result, Err(RunError::Interrupted { .. })) {
        tee.abandon()
    } else {
        tee.finish()
    };
    let stats = result?;
    fin?;
    if let Some(e) = term_err {
        return Err(e);
    }
    drop(stepper);
    drop(loaded);
    let final_values = cols
        .names
        .iter()
        .cloned()
        .zip(tee.last.iter().copied())
        .collect();
    progress(1.0);
    let terminated = stats.terminated.clone();
    notes.extend(terminated.as_ref().map(Termination::note));
    Ok(RunResult {
        traces: tee.memory.map(|m| m.traces).unwrap_or_default(),
        stats,
        wall_s,
        final_values,
        algorithm,
        notes,
        warnings,
        terminated,
    })
}
