//! The co-simulation algorithms: fixed-step Jacobi and Gauss–Seidel, and a variable step with
//! rollback.
//!
//! **Communication points** of the fixed-step algorithms are `t_k = t0 + k·h`, computed from
//! `k`, never by summing `h` (summing drifts, and strict FMUs such as the FMI reference FMUs
//! reject a `currentCommunicationPoint` that differs from their own time); the step size passed
//! is `h` itself. If `(stop − t0)/h` is not whole, the last step is shortened to end exactly at
//! `stop`.
//!
//! **At every communication point** (also at `t0`) the sources (time-varying inputs, see
//! [`crate::system`]) are evaluated at that point and set — at `t_k = t0 + k·h` computed from
//! `k`, the time the monolithic loop evaluates its disturbance at — then all connections are
//! propagated, output → input, in the feedthrough order of [`crate::graph::propagation_order`];
//! only then do the FMUs step. Sources come first as they depend on nothing, and an FMU with
//! feedthrough from the driven input then hands on outputs of the new value. A controller whose outputs depend directly on its inputs (a sampled controller
//! computing `u_k = C(y_k)` at `t_k`) thus sees the plant output of the same instant, and the
//! coupled run reproduces the monolithic loop `y_k = plant(t_k); u_k = C(y_k);
//! plant.advance(h, u_k)` step for step:
//!
//! * Jacobi: every FMU steps `t_k → t_k+1` on the inputs of `t_k`.
//! * Gauss–Seidel: FMUs step in [`crate::graph::gauss_seidel_order`]; after each step its
//!   outputs are propagated at once, so later FMUs step on inputs of `t_k+1`. A sampled
//!   controller (discrete outputs depending on its inputs) steps first on `y_k` and, after its
//!   step, holds `u_k`, which the plant then steps on: the monolithic loop again, bitwise equal
//!   to Jacobi (a controller stepped after the plant would sample `y_k+1`, and diverged).
//!
//! **Variable step** (`adaptive`), for systems whose FMUs all declare
//! `canGetAndSetFMUstate` and `canHandleVariableCommunicationStepSize` (otherwise fixed-step
//! Gauss–Seidel with a note): every FMU's state is saved, the step is taken as in Gauss–Seidel,
//! and the coupling signals (all connected Real outputs) are compared before and after. With
//! zero-order-hold coupling the local coupling error is first order in the change of those
//! signals over the step, so `err = max |Δu| / (atol + rtol·|u|)`; `err > 1` rolls every FMU back
//! (`fmi2SetFMUstate`) and retries with a smaller step, else the step is accepted and the next
//! one scaled by `0.9/err` (clamped to [0.2, 2]). A discarded `fmi2DoStep` is also retried with
//! half the step. Steps also end on every output point, so recorded samples lie on the grid.
//!
//! `fmi2Discard`, `fmi2Error` and `fmi2Fatal` from `fmi2DoStep` in the fixed-step algorithms
//! stop the run with an error naming the instance and the time.

use crate::check::CheckedSystem;
use crate::record::{Columns, Recorder};
use crate::system::Algorithm;
use nsa_fmi2::description::BaseType;
use nsa_fmi2::import::{ImportError, Instance, StepStatus};

/// Errors while running.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("instance '{instance}' at t = {time}: {phase}: {cause}")]
    Fmu {
        instance: String,
        time: f64,
        phase: &'static str,
        cause: Box<ImportError>,
    },
    #[error("instance '{instance}': fmi2DoStep from t = {time} with h = {step} returned fmi2Discard (last successful time {last_successful}); fixed-step algorithms cannot retry")]
    Discard {
        instance: String,
        time: f64,
        step: f64,
        last_successful: String,
    },
    #[error("instance '{instance}' at t = {time}: fmi2DoStep returned fmi2Pending; asynchronous steps are not supported")]
    Pending { instance: String, time: f64 },
    #[error("adaptive step: step size fell below min_step = {min_step} at t = {time} (instance '{instance}' discarded)")]
    StepTooSmall {
        instance: String,
        time: f64,
        min_step: f64,
    },
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
}

fn c_type(b: BaseType) -> BaseType {
    match b {
        BaseType::Enumeration => BaseType::Integer,
        t => t,
    }
}

/// One get/set batch: consecutive connections (in propagation order) with the same source,
/// target and C type. Buffers are allocated once.
#[derive(Debug)]
struct Batch {
    src: usize,
    dst: usize,
    ty: BaseType,
    src_vrs: Vec<u32>,
    dst_vrs: Vec<u32>,
    reals: Vec<f64>,
    ints: Vec<i32>,
}

/// The connections, as batches in propagation order.
#[derive(Debug)]
pub struct Bus {
    batches: Vec<Batch>,
    /// Gauss–Seidel: per instance, the batches to run right after it stepped (those whose
    /// target steps later in the same macro step); see [`Bus::plan_gauss_seidel`].
    after_step: Vec<Vec<usize>>,
    /// Per Real coupling value (in `coupling_values` order): whether it enters the adaptive
    /// error estimate (every non-constant source). Discrete ones are included: a sampled
    /// controller's held output (`variability="discrete"`) jumps at its sample instants; the
    /// estimate then shrinks the step around the jump until the jump test accepts it, so
    /// communication points land close to the sample instant and the controller samples inputs
    /// close to `t_k` (left out, the steps grew and the single-joint TSM run at 0.5 s was
    /// 1.2e-3 off the fixed-step run instead of 3e-5).
    in_estimate: Vec<bool>,
}

impl Bus {
    /// Builds the batches from the checked system and the propagation order.
    pub fn new(sys: &CheckedSystem, order: &[usize]) -> Self {
        let mut batches: Vec<Batch> = Vec::new();
        let mut in_estimate = Vec::new();
        for &ci in order {
            let c = &sys.connections[ci];
            let ty = c_type(c.from.base);
            let extend = batches
                .last()
                .is_some_and(|b| b.src == c.from.instance && b.dst == c.to.instance && b.ty == ty);
            if !extend {
                batches.push(Batch {
                    src: c.from.instance,
                    dst: c.to.instance,
                    ty,
                    src_vrs: Vec::new(),
                    dst_vrs: Vec::new(),
                    reals: Vec::new(),
                    ints: Vec::new(),
                });
            }
            if ty == BaseType::Real {
                let var =
                    &sys.instances[c.from.instance].description.model_variables[c.from.var_index];
                in_estimate.push(var.variability != nsa_fmi2::description::Variability::Constant);
            }
            if let Some(b) = batches.last_mut() {
                b.src_vrs.push(c.from.vr);
                b.dst_vrs.push(c.to.vr);
                match ty {
                    BaseType::Real => b.reals.push(0.0),
                    _ => b.ints.push(0),
                }
            }
        }
        let after_step = vec![Vec::new(); sys.instances.len()];
        let mut bus = Self {
            batches,
            after_step,
            in_estimate,
        };
        let all: Vec<usize> = (0..sys.instances.len()).collect();
        bus.plan_gauss_seidel(&all);
        bus
    }

    /// Precomputes, for the stepping order `order`, which batches to run after each step:
    /// those from the instance just stepped to one that steps later. Batches into instances
    /// that already stepped are left to the propagation at the next communication point.
    pub fn plan_gauss_seidel(&mut self, order: &[usize]) {
        let pos = |i: usize| order.iter().position(|&x| x == i).unwrap_or(usize::MAX);
        for list in &mut self.after_step {
            list.clear();
        }
        for (bi, b) in self.batches.iter().enumerate() {
            if pos(b.dst) > pos(b.src) && b.src < self.after_step.len() {
                self.after_step[b.src].push(bi);
            }
        }
    }

    /// Number of get/set batches.
    pub fn batch_count(&self) -> usize {
        self.batches.len()
    }

    fn run_batch(b: &mut Batch, inst: &[Instance]) -> Result<(), (usize, ImportError)> {
        let (src, dst) = (&inst[b.src], &inst[b.dst]);
        match b.ty {
            BaseType::Real => {
                src.get_real(&b.src_vrs, &mut b.reals)
                    .map_err(|e| (b.src, e))?;
                dst.set_real(&b.dst_vrs, &b.reals).map_err(|e| (b.dst, e))
            }
            BaseType::Integer => {
                src.get_integer(&b.src_vrs, &mut b.ints)
                    .map_err(|e| (b.src, e))?;
                dst.set_integer(&b.dst_vrs, &b.ints).map_err(|e| (b.dst, e))
            }
            BaseType::Boolean => {
                src.get_boolean(&b.src_vrs, &mut b.ints)
                    .map_err(|e| (b.src, e))?;
                dst.set_boolean(&b.dst_vrs, &b.ints).map_err(|e| (b.dst, e))
            }
            _ => {
                let v = src.get_string(&b.src_vrs).map_err(|e| (b.src, e))?;
                let refs: Vec<&str> = v.iter().map(String::as_str).collect();
                dst.set_string(&b.dst_vrs, &refs).map_err(|e| (b.dst, e))
            }
        }
    }

    /// Propagates every connection in feedthrough order.
    pub fn propagate_all(&mut self, inst: &[Instance]) -> Result<(), (usize, ImportError)> {
        for b in &mut self.batches {
            Self::run_batch(b, inst)?;
        }
        Ok(())
    }

    /// Gauss–Seidel: propagates what instance `src` feeds to instances stepping after it.
    #[inline]
    pub fn propagate_from(
        &mut self,
        inst: &[Instance],
        src: usize,
    ) -> Result<(), (usize, ImportError)> {
        for k in 0..self.after_step[src].len() {
            let bi = self.after_step[src][k];
            Self::run_batch(&mut self.batches[bi], inst)?;
        }
        Ok(())
    }

    /// The Real coupling values of the last propagation, into `out` (cleared first).
    fn coupling_values(&self, out: &mut Vec<f64>) {
        out.clear();
        for b in &self.batches {
            out.extend_from_slice(&b.reals);
        }
    }
}

/// The sources, grouped per target instance (one `fmi2SetReal` per instance and point).
/// Buffers are allocated once; [`Sources::apply`] does not allocate.
#[derive(Debug, Default)]
pub struct Sources {
    groups: Vec<SourceGroup>,
}

#[derive(Debug)]
struct SourceGroup {
    instance: usize,
    vrs: Vec<u32>,
    signals: Vec<crate::system::Signal>,
    values: Vec<f64>,
}

impl Sources {
    /// From the checked system's sources.
    pub fn new(sys: &CheckedSystem) -> Self {
        let mut groups: Vec<SourceGroup> = Vec::new();
        for s in &sys.sources {
            let at = match groups.iter().position(|g| g.instance == s.to.instance) {
                Some(at) => at,
                None => {
                    groups.push(SourceGroup {
                        instance: s.to.instance,
                        vrs: Vec::new(),
                        signals: Vec::new(),
                        values: Vec::new(),
                    });
                    groups.len() - 1
                }
            };
            let g = &mut groups[at];
            g.vrs.push(s.to.vr);
            g.signals.push(s.signal.clone());
            g.values.push(0.0);
        }
        Self { groups }
    }

    /// Number of sources.
    pub fn len(&self) -> usize {
        self.groups.iter().map(|g| g.vrs.len()).sum()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.groups.is_empty()
    }

    /// Evaluates every source at `t` and sets the inputs.
    #[inline]
    pub fn apply(&mut self, inst: &[Instance], t: f64) -> Result<(), (usize, ImportError)> {
        for g in &mut self.groups {
            for (v, s) in g.values.iter_mut().zip(&g.signals) {
                *v = s.eval(t);
            }
            inst[g.instance]
                .set_real(&g.vrs, &g.values)
                .map_err(|e| (g.instance, e))?;
        }
        Ok(())
    }
}

/// Reads the recorded variables of every instance into one sample row.
#[derive(Debug)]
pub struct Probe {
    /// Per instance: (real vrs, their columns), (integer vrs, columns), (boolean vrs, columns).
    per_instance: Vec<ProbeGroup>,
    reals: Vec<f64>,
    ints: Vec<i32>,
    pub row: Vec<f64>,
}

#[derive(Debug, Default)]
struct ProbeGroup {
    real_vrs: Vec<u32>,
    real_cols: Vec<usize>,
    int_vrs: Vec<u32>,
    int_cols: Vec<usize>,
    bool_vrs: Vec<u32>,
    bool_cols: Vec<usize>,
}

impl Probe {
    pub fn new(sys: &CheckedSystem) -> (Self, Columns) {
        let mut per_instance: Vec<ProbeGroup> = (0..sys.instances.len())
            .map(|_| ProbeGroup::default())
            .collect();
        let mut cols = Columns {
            instance_names: sys.instances.iter().map(|i| i.name.clone()).collect(),
            ..Default::default()
        };
        for (j, r) in sys.recorded.iter().enumerate() {
            let g = &mut per_instance[r.instance];
            match c_type(r.base) {
                BaseType::Real => {
                    g.real_vrs.push(r.vr);
                    g.real_cols.push(j);
                }
                BaseType::Integer => {
                    g.int_vrs.push(r.vr);
                    g.int_cols.push(j);
                }
                _ => {
                    g.bool_vrs.push(r.vr);
                    g.bool_cols.push(j);
                }
            }
            cols.names.push(r.name.clone());
            cols.instance_of.push(r.instance);
        }
        let max = per_instance
            .iter()
            .map(|g| g.real_vrs.len().max(g.int_vrs.len()).max(g.bool_vrs.len()))
            .max()
            .unwrap_or(0);
        (
            Self {
                per_instance,
                reals: vec![0.0; max],
                ints: vec![0; max],
                row: vec![0.0; sys.recorded.len()],
            },
            cols,
        )
    }

    /// Fills `self.row`.
    pub fn read(&mut self, inst: &[Instance]) -> Result<(), (usize, ImportError)> {
        for (i, g) in self.per_instance.iter().enumerate() {
            let n = g.real_vrs.len();
            if n > 0 {
                inst[i]
                    .get_real(&g.real_vrs, &mut self.reals[..n])
                    .map_err(|e| (i, e))?;
                for (k, &c) in g.real_cols.iter().enumerate() {
                    self.row[c] = self.reals[k];
                }
            }
            let n = g.int_vrs.len();
            if n > 0 {
                inst[i]
                    .get_integer(&g.int_vrs, &mut self.ints[..n])
                    .map_err(|e| (i, e))?;
                for (k, &c) in g.int_cols.iter().enumerate() {
                    self.row[c] = self.ints[k] as f64;
                }
            }
            let n = g.bool_vrs.len();
            if n > 0 {
                inst[i]
                    .get_boolean(&g.bool_vrs, &mut self.ints[..n])
                    .map_err(|e| (i, e))?;
                for (k, &c) in g.bool_cols.iter().enumerate() {
                    self.row[c] = if self.ints[k] != 0 { 1.0 } else { 0.0 };
                }
            }
        }
        Ok(())
    }
}

/// What a run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    /// Accepted macro steps.
    pub steps: u64,
    /// Rejected (rolled back) steps of the adaptive algorithm.
    pub rejected: u64,
    /// The time reached.
    pub end_time: f64,
    /// Smallest and largest accepted step.
    pub min_step: f64,
    pub max_step: f64,
}

/// Everything the stepping loop needs.
pub struct Stepper<'a> {
    pub sys: &'a CheckedSystem,
    pub instances: &'a [Instance],
    pub bus: Bus,
    /// Time-varying inputs, set at every communication point before the propagation.
    pub sources: Sources,
    pub gs_order: Vec<usize>,
    pub probe: Probe,
}

fn fmu_err<'s>(
    sys: &'s CheckedSystem,
    time: f64,
    phase: &'static str,
) -> impl Fn((usize, ImportError)) -> RunError + 's {
    move |(i, e)| RunError::Fmu {
        instance: sys.instances[i].name.clone(),
        time,
        phase,
        cause: Box::new(e),
    }
}

impl Stepper<'_> {
    fn name(&self, i: usize) -> String {
        self.sys.instances[i].name.clone()
    }

    /// One DoStep; `Ok(false)` on fmi2Discard.
    #[inline]
    fn step_one(&self, i: usize, t: f64, h: f64, no_prior: bool) -> Result<bool, RunError> {
        match self.instances[i].do_step(t, h, no_prior) {
            Ok(StepStatus::Ok) | Ok(StepStatus::Warning) => Ok(true),
            Ok(StepStatus::Discard) => Ok(false),
            Ok(StepStatus::Pending) => Err(RunError::Pending {
                instance: self.name(i),
                time: t,
            }),
            Err(e) => Err(RunError::Fmu {
                instance: self.name(i),
                time: t,
                phase: "fmi2DoStep",
                cause: Box::new(e),
            }),
        }
    }

    fn discard_error(&self, i: usize, t: f64, h: f64) -> RunError {
        RunError::Discard {
            instance: self.name(i),
            time: t,
            step: h,
            last_successful: self.instances[i]
                .last_successful_time()
                .map(|x| x.to_string())
                .unwrap_or_else(|_| "unknown".into()),
        }
    }

    /// Sets the sources at `t`, then propagates every connection (a communication point).
    #[inline]
    pub fn communicate(&mut self, t: f64) -> Result<(), RunError> {
        self.sources.apply(self.instances, t).map_err(fmu_err(
            self.sys,
            t,
            "setting source inputs",
        ))?;
        self.bus
            .propagate_all(self.instances)
            .map_err(fmu_err(self.sys, t, "propagating outputs"))
    }

    /// One fixed macro step `t → t + h` (inputs already set at `t`), then the communication
    /// point `t_next` (sources evaluated at `t_next`, the grid time `t0 + (k+1)·h`, which may
    /// differ from `t + h` in the last bit).
    #[inline]
    pub fn macro_step(
        &mut self,
        alg: Algorithm,
        t: f64,
        h: f64,
        t_next: f64,
    ) -> Result<(), RunError> {
        match alg {
            Algorithm::Jacobi => {
                for i in 0..self.instances.len() {
                    if !self.step_one(i, t, h, true)? {
                        return Err(self.discard_error(i, t, h));
                    }
                }
            }
            _ => {
                for k in 0..self.gs_order.len() {
                    let i = self.gs_order[k];
                    if !self.step_one(i, t, h, true)? {
                        return Err(self.discard_error(i, t, h));
                    }
                    self.bus.propagate_from(self.instances, i).map_err(fmu_err(
                        self.sys,
                        t_next,
                        "propagating outputs",
                    ))?;
                }
            }
        }
        self.communicate(t_next)
    }

    fn record(&mut self, t: f64, rec: &mut dyn Recorder) -> Result<(), RunError> {
        self.probe.read(self.instances).map_err(fmu_err(
            self.sys,
            t,
            "reading recorded variables",
        ))?;
        rec.sample(t, &self.probe.row)?;
        Ok(())
    }

    /// Runs fixed-step Jacobi or Gauss–Seidel from `t0` to `stop`.
    #[allow(clippy::too_many_arguments)]
    pub fn run_fixed(
        &mut self,
        alg: Algorithm,
        t0: f64,
        stop: f64,
        h: f64,
        record_every: u64,
        rec: &mut dyn Recorder,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Stats, RunError> {
        let span = stop - t0;
        let ratio = span / h;
        let whole = (ratio - ratio.round()).abs() <= 1e-9 * ratio.max(1.0);
        let n = if whole {
            ratio.round() as u64
        } else {
            ratio.ceil() as u64
        }
        .max(1);
        let every = record_every.max(1);
        self.communicate(t0)?;
        self.record(t0, rec)?;
        let mut stats = Stats {
            min_step: f64::INFINITY,
            ..Default::default()
        };
        for k in 0..n {
            // Eq. of the communication grid: t_k = t0 + k h (never a running sum).
            let t = t0 + k as f64 * h;
            let t_next = if k + 1 == n {
                stop
            } else {
                t0 + (k + 1) as f64 * h
            };
            // The step size handed to the FMUs is h itself (as in the monolithic loop), only a
            // shortened last step differs; t + h may differ from t_k+1 in the last bit, which
            // FMUs tolerate (they compare times with a tolerance), whereas a step size of
            // t_k+1 - t_k would differ from h by an ulp and change a chaotic closed loop.
            let dt = if k + 1 == n && !whole { stop - t } else { h };
            self.macro_step(alg, t, dt, t_next)?;
            stats.steps += 1;
            stats.min_step = stats.min_step.min(dt);
            stats.max_step = stats.max_step.max(dt);
            stats.end_time = t_next;
            if (k + 1) % every == 0 || k + 1 == n {
                self.record(t_next, rec)?;
            }
            if (k & 1023) == 1023 {
                progress((t_next - t0) / span);
            }
        }
        Ok(stats)
    }

    /// Runs the variable-step algorithm (all FMUs must support state rollback).
    #[allow(clippy::too_many_arguments)]
    pub fn run_adaptive(
        &mut self,
        t0: f64,
        stop: f64,
        h0: f64,
        h_max: f64,
        h_min: f64,
        output_interval: f64,
        rtol: f64,
        atol: f64,
        rec: &mut dyn Recorder,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Stats, RunError> {
        let span = stop - t0;
        self.communicate(t0)?;
        self.record(t0, rec)?;
        let mut stats = Stats {
            min_step: f64::INFINITY,
            ..Default::default()
        };
        let mut before = Vec::new();
        let mut after = Vec::new();
        let mut t = t0;
        let mut h = h0.min(h_max);
        let mut j: u64 = 1; // index of the next output point t0 + j * output_interval
        let mut last_reject: Option<(f64, f64)> = None;
        while t < stop {
            let next_out = (t0 + j as f64 * output_interval).min(stop);
            let lands = t + h >= next_out - 1e-9 * h;
            let (dt, t_next) = if lands {
                (next_out - t, next_out)
            } else {
                (h, t + h)
            };
            self.bus.coupling_values(&mut before);
            let states: Vec<_> = self
                .instances
                .iter()
                .enumerate()
                .map(|(i, inst)| inst.get_state().map_err(|e| (i, e)))
                .collect::<Result<_, _>>()
                .map_err(fmu_err(self.sys, t, "fmi2GetFMUstate"))?;
            let mut discarded: Option<usize> = None;
            for k in 0..self.gs_order.len() {
                let i = self.gs_order[k];
                if !self.step_one(i, t, dt, false)? {
                    discarded = Some(i);
                    break;
                }
                self.bus.propagate_from(self.instances, i).map_err(fmu_err(
                    self.sys,
                    t_next,
                    "propagating outputs",
                ))?;
            }
            let err = if discarded.is_some() {
                f64::INFINITY
            } else {
                self.communicate(t_next)?;
                self.bus.coupling_values(&mut after);
                before
                    .iter()
                    .zip(&after)
                    .zip(&self.bus.in_estimate)
                    .filter(|(_, &c)| c)
                    .map(|((a, b), _)| (b - a).abs() / (atol + rtol * a.abs().max(b.abs())))
                    .fold(0.0, f64::max)
            };
            // A coupling signal that jumps (a sampled controller's held output) changes by the
            // same amount however small the step: if a retry with a smaller step did not
            // reduce the estimate (the step shrank by 2-5x, a first-order error would too), it is
            // a discontinuity, not an integration error, and the step is accepted.
            let jump = discarded.is_none()
                && last_reject.is_some_and(|(dt_prev, err_prev): (f64, f64)| {
                    dt < 0.6 * dt_prev && err > 0.7 * err_prev
                });
            if err <= 1.0 || jump || (dt <= h_min && discarded.is_none()) {
                last_reject = None;
                t = t_next;
                stats.steps += 1;
                stats.min_step = stats.min_step.min(dt);
                stats.max_step = stats.max_step.max(dt);
                stats.end_time = t;
                if lands {
                    self.record(t, rec)?;
                    j += 1;
                }
                let factor = if err > 0.0 {
                    (0.9 / err).clamp(0.2, 2.0)
                } else {
                    2.0
                };
                // A step shortened only to land on an output point does not shrink h.
                if !(lands && dt < h && err <= 0.9) {
                    h = (dt * factor).clamp(h_min, h_max);
                }
                if (stats.steps & 255) == 255 {
                    progress((t - t0) / span);
                }
            } else {
                if dt <= h_min {
                    return Err(RunError::StepTooSmall {
                        instance: discarded.map(|i| self.name(i)).unwrap_or_default(),
                        time: t,
                        min_step: h_min,
                    });
                }
                for (i, (inst, s)) in self.instances.iter().zip(&states).enumerate() {
                    inst.set_state(s)
                        .map_err(|e| fmu_err(self.sys, t, "fmi2SetFMUstate (rollback)")((i, e)))?;
                }
                self.communicate(t)?;
                stats.rejected += 1;
                last_reject = Some((dt, err));
                let factor = if err.is_finite() {
                    (0.9 / err).clamp(0.2, 0.5)
                } else {
                    0.5
                };
                h = (dt * factor).max(h_min);
            }
            drop(states);
        }
        Ok(stats)
    }
}
