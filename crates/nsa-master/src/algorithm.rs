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
//!
//! **An FMU may end the simulation** (FMI 2.0 §4.2.2–4.2.3): its `fmi2DoStep` returns
//! `fmi2Discard` and `fmi2GetBooleanStatus(fmi2Terminated)` is `fmi2True`;
//! `fmi2GetRealStatus(fmi2LastSuccessfulTime)` gives the time `T` it reached. Every algorithm
//! then stops at `T` and the run succeeds with a [`Termination`] in [`Stats::terminated`]. The
//! last sample is recorded at `T` when every FMU is at `T`, read after a last communication
//! point at `T` (the inputs of the FMU that ended it are not set: it is in `stepFailed`):
//!
//! * `T` = the end of the step: the other FMUs take the step as well (Jacobi, Gauss–Seidel,
//!   adaptive alike), all are at `t_k+1`;
//! * adaptive, `T` inside the step: every FMU is rolled back and `T` becomes the stop time;
//!   adaptive, `T` = the start of the step: rolled back, `t_k` is the end;
//! * fixed step, `T` inside or at the start of the step: only with one FMU, or when it is
//!   the first to step, are all FMUs at `T`; otherwise some already stepped to `t_k+1` (or
//!   have not yet) and cannot go back, so no sample at `T` is recorded (it would mix times):
//!   the last sample is the last communication point recorded, and
//!   [`Termination::elsewhere`] lists who is where.
//!
//! An FMI 3.0 FMU says the same through `fmi3DoStep`'s `terminateSimulation` (with `fmi3OK`:
//! it completed the step up to `lastSuccessfulTime`), handled alike (FMI 3.0 §4.2.1); an
//! `earlyReturn`, which the master does not allow, is a discard.
//!
//! A discard without `fmi2Terminated` stays an error (fixed step) or a retry (adaptive).
//!
//! **Divergence:** after every macro step (and at `t0`) the connected Real outputs, and at
//! every output point the recorded Real variables, are checked: a value that is not finite or
//! exceeds [`Stepper::divergence_limit`] in magnitude ([`DEFAULT_DIVERGENCE_LIMIT`] = 1e6)
//! ends the run with [`RunError::Diverged`] naming instance, variable and time (a recorded
//! value is written to the recording first). The check reads the values the coupling and
//! the recording already hold: no FMU call, no allocation.

use crate::check::CheckedSystem;
use crate::record::{Columns, Recorder};
use crate::system::Algorithm;
use nsa_fmi2::description::BaseType;
use nsa_fmi2::import::{FmuState, ImportError, Instance, StepStatus};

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
    #[error("adaptive step: step size fell below min_step = {min_step:?} at t = {time} (instance '{instance}' discarded)")]
    StepTooSmall {
        instance: String,
        time: f64,
        min_step: f64,
    },
    #[error("instance '{instance}' at t = {time}: the simulation diverged: {variable} = {value:?} {}", diverged_reason(*.value, *.limit))]
    Diverged {
        instance: String,
        /// The FMU variable (a connected or recorded Real output) as the FMU names it.
        variable: String,
        time: f64,
        value: f64,
        limit: f64,
    },
    #[error("interrupted at t = {time} (the run was asked to stop)")]
    Interrupted { time: f64 },
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
}

fn diverged_reason(value: f64, limit: f64) -> String {
    if value.is_finite() {
        format!("exceeds the divergence limit {limit:e} in magnitude")
    } else {
        "is not finite".to_string()
    }
}

/// How a batch carries its values from the source's getter to the target's setter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lane {
    /// FMI 2.0's Real, FMI 3.0's Float64.
    Real,
    /// FMI 2.0's Integer (and Enumeration), FMI 3.0's Int32, on both sides.
    Integer,
    Boolean,
    String,
    Float32,
    Binary,
    /// Any other pair of integer C types (source, target): FMI 3.0's 8-, 16- and 64-bit and
    /// unsigned integers, and an FMI 3.0 Enumeration (Int64) on either side. The values are
    /// widened to `i128` (exact for every type) and range-checked by the target's setter.
    Int(BaseType, BaseType),
}

impl Lane {
    /// The lane of a connection between variables of the C types `from` and `to` (which
    /// [`crate::check`] has matched).
    fn of(from: BaseType, to: BaseType) -> Self {
        match (from, to) {
            (BaseType::Real, BaseType::Real) => Self::Real,
            (BaseType::Integer, BaseType::Integer) => Self::Integer,
            (BaseType::Boolean, BaseType::Boolean) => Self::Boolean,
            (BaseType::String, BaseType::String) => Self::String,
            (BaseType::Float32, BaseType::Float32) => Self::Float32,
            (BaseType::Binary, BaseType::Binary) => Self::Binary,
            (a, b) => Self::Int(a, b),
        }
    }
}

/// One get/set batch: consecutive connections (in propagation order) with the same source,
/// target and [`Lane`]. Buffers are allocated once (String and Binary values are copied out
/// of the FMU at every propagation).
#[derive(Debug)]
struct Batch {
    src: usize,
    dst: usize,
    lane: Lane,
    src_vrs: Vec<u32>,
    dst_vrs: Vec<u32>,
    reals: Vec<f64>,
    ints: Vec<i32>,
    f32s: Vec<f32>,
    wides: Vec<i128>,
    /// Real batches: the index into [`CheckedSystem::connections`] of each value (for the
    /// divergence message only).
    conns: Vec<usize>,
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
            let lane = Lane::of(c.from.ctype, c.to.ctype);
            let extend = batches.last().is_some_and(|b| {
                b.src == c.from.instance && b.dst == c.to.instance && b.lane == lane
            });
            if !extend {
                batches.push(Batch {
                    src: c.from.instance,
                    dst: c.to.instance,
                    lane,
                    src_vrs: Vec::new(),
                    dst_vrs: Vec::new(),
                    reals: Vec::new(),
                    ints: Vec::new(),
                    f32s: Vec::new(),
                    wides: Vec::new(),
                    conns: Vec::new(),
                });
            }
            if lane == Lane::Real {
                let var =
                    &sys.instances[c.from.instance].description.model_variables[c.from.var_index];
                in_estimate.push(var.variability != nsa_fmi2::description::Variability::Constant);
            }
            if let Some(b) = batches.last_mut() {
                b.src_vrs.push(c.from.vr);
                b.dst_vrs.push(c.to.vr);
                match lane {
                    Lane::Real => {
                        b.reals.push(0.0);
                        b.conns.push(ci);
                    }
                    Lane::Float32 => b.f32s.push(0.0),
                    Lane::Int(..) => b.wides.push(0),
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
        match b.lane {
            Lane::Real => {
                src.get_real(&b.src_vrs, &mut b.reals)
                    .map_err(|e| (b.src, e))?;
                dst.set_real(&b.dst_vrs, &b.reals).map_err(|e| (b.dst, e))
            }
            Lane::Integer => {
                src.get_integer(&b.src_vrs, &mut b.ints)
                    .map_err(|e| (b.src, e))?;
                dst.set_integer(&b.dst_vrs, &b.ints).map_err(|e| (b.dst, e))
            }
            Lane::Boolean => {
                src.get_boolean(&b.src_vrs, &mut b.ints)
                    .map_err(|e| (b.src, e))?;
                dst.set_boolean(&b.dst_vrs, &b.ints).map_err(|e| (b.dst, e))
            }
            Lane::Float32 => {
                src.get_float32(&b.src_vrs, &mut b.f32s)
                    .map_err(|e| (b.src, e))?;
                dst.set_float32(&b.dst_vrs, &b.f32s).map_err(|e| (b.dst, e))
            }
            Lane::Int(from, to) => {
                src.get_int(from, &b.src_vrs, &mut b.wides)
                    .map_err(|e| (b.src, e))?;
                dst.set_int(to, &b.dst_vrs, &b.wides)
                    .map_err(|e| (b.dst, e))
            }
            Lane::String => {
                let v = src.get_string(&b.src_vrs).map_err(|e| (b.src, e))?;
                let refs: Vec<&str> = v.iter().map(String::as_str).collect();
                dst.set_string(&b.dst_vrs, &refs).map_err(|e| (b.dst, e))
            }
            Lane::Binary => {
                let v = src.get_binary(&b.src_vrs).map_err(|e| (b.src, e))?;
                let refs: Vec<&[u8]> = v.iter().map(Vec::as_slice).collect();
                dst.set_binary(&b.dst_vrs, &refs).map_err(|e| (b.dst, e))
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

    /// Propagates every connection whose target is not `skip[target]` (instances that ended
    /// the simulation are in `stepFailed`, where FMI 2.0 §4.2.4 allows no `fmi2SetXXX`).
    fn propagate_all_but(
        &mut self,
        inst: &[Instance],
        skip: &[bool],
    ) -> Result<(), (usize, ImportError)> {
        for b in &mut self.batches {
            if !skip[b.dst] {
                Self::run_batch(b, inst)?;
            }
        }
        Ok(())
    }

    /// The first Real coupling value of the last propagation that is not finite or whose
    /// magnitude exceeds `limit`: `(connection index, value)`. No allocation.
    #[inline]
    pub fn diverged(&self, limit: f64) -> Option<(usize, f64)> {
        for b in &self.batches {
            for (v, &ci) in b.reals.iter().zip(&b.conns) {
                if !v.is_finite() || v.abs() > limit {
                    return Some((ci, *v));
                }
            }
        }
        None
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
        self.apply_but(inst, t, &[])
    }

    /// [`Sources::apply`] except into the instances with `skip[instance]`.
    fn apply_but(
        &mut self,
        inst: &[Instance],
        t: f64,
        skip: &[bool],
    ) -> Result<(), (usize, ImportError)> {
        for g in &mut self.groups {
            if skip.get(g.instance).copied().unwrap_or(false) {
                continue;
            }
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
    /// The time of the last recorded sample (NaN before the first).
    last_t: f64,
}

#[derive(Debug, Default)]
struct ProbeGroup {
    real_vrs: Vec<u32>,
    real_cols: Vec<usize>,
    int_vrs: Vec<u32>,
    int_cols: Vec<usize>,
    bool_vrs: Vec<u32>,
    bool_cols: Vec<usize>,
    /// FMI 3.0's Float32 and other integer types: (C type, vr, column), read one by one.
    other: Vec<(BaseType, u32, usize)>,
}

impl Probe {
    pub fn new(sys: &CheckedSystem) -> (Self, Columns) {
        let mut per_instance: Vec<ProbeGroup> = (0..sys.instances.len())
            .map(|_| ProbeGroup::default())
            .collect();
        let mut cols = Columns {
            instance_names: sys.instances.iter().map(|i| i.name.clone()).collect(),
            system_file: Some(sys.file.clone()),
            ..Default::default()
        };
        for (j, r) in sys.recorded.iter().enumerate() {
            let g = &mut per_instance[r.instance];
            match r.ctype {
                BaseType::Real => {
                    g.real_vrs.push(r.vr);
                    g.real_cols.push(j);
                }
                BaseType::Integer => {
                    g.int_vrs.push(r.vr);
                    g.int_cols.push(j);
                }
                BaseType::Boolean => {
                    g.bool_vrs.push(r.vr);
                    g.bool_cols.push(j);
                }
                // Float32 and the integers (check.rs records no String or Binary).
                t => g.other.push((t, r.vr, j)),
            }
            cols.names.push(r.name.clone());
            cols.instance_of.push(r.instance);
            let desc = &sys.instances[r.instance].description;
            let var = desc.model_variables.get(r.var_index);
            cols.units.push(var.and_then(|v| desc.unit_of(v)));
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
                last_t: f64::NAN,
            },
            cols,
        )
    }

    /// The first Real (or Float32) column of `self.row` that is not finite or exceeds `limit`
    /// in magnitude: `(column, value)`. Integer and Boolean columns are not checked (a step
    /// counter may exceed any limit). No allocation.
    #[inline]
    pub fn diverged(&self, limit: f64) -> Option<(usize, f64)> {
        for g in &self.per_instance {
            let f32_cols = g.other.iter().filter(|o| o.0 == BaseType::Float32);
            for c in g.real_cols.iter().copied().chain(f32_cols.map(|o| o.2)) {
                let v = self.row[c];
                if !v.is_finite() || v.abs() > limit {
                    return Some((c, v));
                }
            }
        }
        None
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
            for &(ty, vr, c) in &g.other {
                self.row[c] = read_other(&inst[i], ty, vr).map_err(|e| (i, e))?;
            }
        }
        Ok(())
    }
}

/// A recorded FMI 3.0 Float32 (exactly, as an f64) or integer of C type `ty`: an integer the
/// recording's f64 cannot hold exactly (beyond 2^53 in magnitude, as a 64-bit one can be) is
/// refused, naming it, rather than rounded.
fn read_other(inst: &Instance, ty: BaseType, vr: u32) -> Result<f64, ImportError> {
    if ty == BaseType::Float32 {
        let mut f = [0f32];
        inst.get_float32(&[vr], &mut f)?;
        return Ok(f64::from(f[0]));
    }
    let mut v = [0i128];
    inst.get_int(ty, &[vr], &mut v)?;
    let x = v[0] as f64;
    if x as i128 != v[0] {
        return Err(ImportError::Usage {
            instance: inst.name().to_string(),
            message: format!(
                "the {} value {} of value reference {vr} has no exact f64, which the recording holds (it is exact up to 2^53 in magnitude); record another variable",
                ty.as_str(),
                v[0]
            ),
        });
    }
    Ok(x)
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
    /// Set when an FMU ended the simulation before the stop time (see [`Termination`]).
    pub terminated: Option<Termination>,
}

/// An FMU ended the simulation (FMI 2.0 §4.2.2–4.2.3: its `fmi2DoStep` returned
/// `fmi2Discard` and `fmi2GetBooleanStatus(fmi2Terminated)` was `fmi2True`; FMI 3.0 §4.2.1:
/// its `fmi3DoStep` returned `terminateSimulation = true`, whatever the status); the run stops
/// at its last successful time ([`Termination::time`]) and is a success.
#[derive(Debug, Clone, PartialEq)]
pub struct Termination {
    /// The instance that ended the simulation.
    pub instance: String,
    /// Its `fmi2LastSuccessfulTime`: where the run ends ([`Stats::end_time`]).
    pub time: f64,
    /// The time of the last recorded sample: [`Termination::time`] when every instance got
    /// there, else the last communication point recorded before.
    pub last_sample: f64,
    /// The instances that are not at [`Termination::time`] (`(name, their time)`): then no
    /// sample at `time` is recorded, since it would mix times (empty in the usual cases: a
    /// single FMU, the adaptive algorithm, or an FMU that ends its step at `t + h`).
    pub elsewhere: Vec<(String, f64)>,
    /// Whether the instance is an FMI 3.0 one (it said so through `fmi3DoStep`'s
    /// `terminateSimulation` and `lastSuccessfulTime`).
    pub fmi3: bool,
}

impl Termination {
    /// One line for the user: who ended the run, when, and what the last sample is.
    pub fn note(&self) -> String {
        let how = if self.fmi3 {
            format!(
                "its fmi3DoStep returned terminateSimulation = true and lastSuccessfulTime = {}",
                self.time
            )
        } else {
            format!(
                "its fmi2DoStep returned fmi2Discard with fmi2Terminated = true and fmi2LastSuccessfulTime = {}",
                self.time
            )
        };
        let mut s = format!(
            "terminated by instance '{}' at t = {} ({how})",
            self.instance, self.time
        );
        if self.elsewhere.is_empty() {
            s.push_str(&format!("; the last sample is at t = {}", self.time));
        } else {
            let others: Vec<String> = self
                .elsewhere
                .iter()
                .map(|(n, t)| format!("'{n}' at t = {t}"))
                .collect();
            s.push_str(&format!(
                "; no sample at t = {} is recorded because {} had already stepped past or not reached it; the last sample is at t = {}",
                self.time,
                others.join(", "),
                self.last_sample
            ));
        }
        s
    }
}

/// How a macro step that an FMU ended looks (see [`Stepper::macro_step`]).
#[derive(Debug)]
pub struct Ended {
    /// The first instance (in stepping order) that ended the simulation.
    pub instance: usize,
    /// Its `fmi2LastSuccessfulTime` (the grid time `t_k+1` if it completed the step).
    pub time: f64,
    /// Per instance: the time it is at now.
    times: Vec<f64>,
    /// Per instance: whether it ended the simulation (it is in `stepFailed`).
    ended: Vec<bool>,
}

/// The default of [`Stepper::divergence_limit`] (and of `RunOptions::divergence_limit`):
/// a coupling or recorded Real value beyond 1e6 in magnitude ends the run. The robot's
/// signals (angles in rad, torques in N·m, encoder counts as angles) stay below 1e3.
pub const DEFAULT_DIVERGENCE_LIMIT: f64 = 1e6;

/// What became of an adaptive step in which an FMU ended the simulation.
enum AfterEnd {
    /// Every FMU is at the end: the run is over.
    Over,
    /// Every FMU is back at the step's start; the run goes on to the new stop time `end`
    /// (with half the step if a later FMU discarded it: `later_discard`).
    StopAt { end: f64, later_discard: bool },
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
    /// After every macro step, a connected or recorded Real value that is not finite or whose
    /// magnitude exceeds this ends the run with [`RunError::Diverged`] (`f64::INFINITY`: only
    /// non-finite values).
    pub divergence_limit: f64,
    /// Checked at every communication point: once set, the run ends with
    /// [`RunError::Interrupted`] (results up to there are unchanged).
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// The fmi2Warning statuses of fmi2DoStep, counted per instance (a success, FMI 2.0
    /// §2.1.3, but not one to pass over in silence).
    pub warnings: StepWarnings,
}

/// How often each instance's `fmi2DoStep` returned fmi2Warning, and when first.
#[derive(Debug, Default)]
pub struct StepWarnings(std::cell::RefCell<Vec<(u64, f64)>>);

impl StepWarnings {
    #[cold]
    fn note(&self, i: usize, t: f64) {
        let mut v = self.0.borrow_mut();
        if v.len() <= i {
            v.resize(i + 1, (0, f64::NAN));
        }
        if v[i].0 == 0 {
            v[i].1 = t;
        }
        v[i].0 += 1;
    }

    /// `(instance index, count, time of the first)` for every instance that warned.
    pub fn counts(&self) -> Vec<(usize, u64, f64)> {
        self.0
            .borrow()
            .iter()
            .enumerate()
            .filter(|(_, (n, _))| *n > 0)
            .map(|(i, (n, t))| (i, *n, *t))
            .collect()
    }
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

/// Tolerance for comparing times within a step of size `h` at `t` (that of the FMUs' own
/// check of `currentCommunicationPoint`).
fn time_tol(t: f64, h: f64) -> f64 {
    1e-9 * t.abs().max(h)
}

impl Stepper<'_> {
    fn name(&self, i: usize) -> String {
        self.sys.instances[i].name.clone()
    }

    /// One DoStep; `Ok(false)` on fmi2Discard.
    #[inline]
    fn step_one(&self, i: usize, t: f64, h: f64, no_prior: bool) -> Result<bool, RunError> {
        match self.instances[i].do_step(t, h, no_prior) {
            Ok(StepStatus::Ok) => Ok(true),
            Ok(StepStatus::Warning) => {
                self.warnings.note(i, t);
                Ok(true)
            }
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

    /// After a discarded step from `t`: `Some(fmi2LastSuccessfulTime)` if the instance asks to
    /// end the simulation (`fmi2GetBooleanStatus(fmi2Terminated)`, FMI 2.0 §4.2.3), `None` if
    /// not. An FMU that cannot answer the status query (it may return `fmi2Discard` for "not
    /// available") has not asked to end it.
    fn termination(&self, i: usize, t: f64) -> Result<Option<f64>, RunError> {
        let inst = &self.instances[i];
        if !inst.terminated_status().unwrap_or(false) {
            return Ok(None);
        }
        inst.last_successful_time()
            .map(Some)
            .map_err(|e| fmu_err(self.sys, t, "fmi2GetRealStatus(fmi2LastSuccessfulTime)")((i, e)))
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

    /// [`Stepper::communicate`] without setting inputs of the instances that ended the
    /// simulation (FMI 2.0 §4.2.4: no `fmi2SetXXX` in `stepFailed`; their outputs are read).
    fn communicate_but(&mut self, t: f64, ended: &[bool]) -> Result<(), RunError> {
        self.sources
            .apply_but(self.instances, t, ended)
            .map_err(fmu_err(self.sys, t, "setting source inputs"))?;
        self.bus
            .propagate_all_but(self.instances, ended)
            .map_err(fmu_err(self.sys, t, "propagating outputs"))
    }

    /// The divergence check of the coupling values of the last propagation (at `t`).
    #[inline]
    fn check_coupling(&self, t: f64) -> Result<(), RunError> {
        match self.bus.diverged(self.divergence_limit) {
            None => Ok(()),
            Some((ci, value)) => Err(self.coupling_diverged(ci, t, value)),
        }
    }

    #[cold]
    #[inline(never)]
    fn coupling_diverged(&self, ci: usize, t: f64, value: f64) -> RunError {
        let from = &self.sys.connections[ci].from;
        self.diverged(from.instance, from.var_index, t, value)
    }

    #[cold]
    #[inline(never)]
    fn diverged(&self, instance: usize, var_index: usize, time: f64, value: f64) -> RunError {
        let inst = &self.sys.instances[instance];
        RunError::Diverged {
            instance: inst.name.clone(),
            variable: inst.description.model_variables[var_index].name.clone(),
            time,
            value,
            limit: self.divergence_limit,
        }
    }

    /// One fixed macro step `t → t + h` (inputs already set at `t`), then the communication
    /// point `t_next` (sources evaluated at `t_next`, the grid time `t0 + (k+1)·h`, which may
    /// differ from `t + h` in the last bit), then the divergence check of the coupling values.
    /// `Ok(Some(_))` if an FMU ended the simulation in this step (see [`Ended`]).
    #[inline]
    pub fn macro_step(
        &mut self,
        alg: Algorithm,
        t: f64,
        h: f64,
        t_next: f64,
    ) -> Result<Option<Ended>, RunError> {
        match alg {
            Algorithm::Jacobi => {
                for i in 0..self.instances.len() {
                    if !self.step_one(i, t, h, true)? {
                        return self.end_fixed(alg, i, t, h, t_next).map(Some);
                    }
                }
            }
            _ => {
                for k in 0..self.gs_order.len() {
                    let i = self.gs_order[k];
                    if !self.step_one(i, t, h, true)? {
                        return self.end_fixed(alg, k, t, h, t_next).map(Some);
                    }
                    self.bus.propagate_from(self.instances, i).map_err(fmu_err(
                        self.sys,
                        t_next,
                        "propagating outputs",
                    ))?;
                }
            }
        }
        self.communicate(t_next)?;
        self.check_coupling(t_next)?;
        Ok(None)
    }

    /// The fixed-step macro step after the instance at position `pos` of the stepping order
    /// returned fmi2Discard. Without fmi2Terminated that is [`RunError::Discard`]. With it, the
    /// instance ended the simulation at its last successful time `T`: if `T` is the end of the
    /// step (`t_next`), the instances after it in the stepping order still take the step (as
    /// the algorithm prescribes: Jacobi on the inputs of `t`, Gauss–Seidel on the outputs just
    /// propagated), so that every instance is at `t_next`; otherwise they are left at `t`.
    #[cold]
    #[inline(never)]
    fn end_fixed(
        &mut self,
        alg: Algorithm,
        pos: usize,
        t: f64,
        h: f64,
        t_next: f64,
    ) -> Result<Ended, RunError> {
        let order: Vec<usize> = match alg {
            Algorithm::Jacobi => (0..self.instances.len()).collect(),
            _ => self.gs_order.clone(),
        };
        let x = order[pos];
        let Some(tx) = self.termination(x, t)? else {
            return Err(self.discard_error(x, t, h));
        };
        let tol = time_tol(t, h);
        let mut times = vec![t; self.instances.len()];
        let mut ended = vec![false; self.instances.len()];
        for &j in &order[..pos] {
            times[j] = t_next;
        }
        ended[x] = true;
        let full = (tx - t_next).abs() <= tol;
        times[x] = if full { t_next } else { tx };
        if full {
            let gs = alg != Algorithm::Jacobi;
            let prop = |s: &mut Self, j: usize| {
                s.bus.propagate_from(s.instances, j).map_err(fmu_err(
                    s.sys,
                    t_next,
                    "propagating outputs",
                ))
            };
            if gs {
                prop(self, x)?;
            }
            for &j in &order[pos + 1..] {
                if self.step_one(j, t, h, true)? {
                    times[j] = t_next;
                    if gs {
                        prop(self, j)?;
                    }
                } else {
                    match self.termination(j, t)? {
                        Some(tj) => {
                            times[j] = if (tj - t_next).abs() <= tol {
                                t_next
                            } else {
                                tj
                            };
                            ended[j] = true;
                        }
                        None => return Err(self.discard_error(j, t, h)),
                    }
                }
            }
        }
        Ok(Ended {
            instance: x,
            time: times[x],
            times,
            ended,
        })
    }

    /// Ends the run after [`Ended`]: if every instance is at the termination time `T`, sets
    /// the inputs at `T` (not those of the instances that ended it, which are in `stepFailed`)
    /// and records the sample at `T` (unless it was recorded already); otherwise records
    /// nothing more (a sample would mix times) and says which instances are elsewhere.
    fn conclude(
        &mut self,
        e: Ended,
        t: f64,
        h: f64,
        rec: &mut dyn Recorder,
    ) -> Result<Termination, RunError> {
        let tol = time_tol(t, h);
        let elsewhere: Vec<(String, f64)> = e
            .times
            .iter()
            .enumerate()
            .filter(|(_, &u)| (u - e.time).abs() > tol)
            .map(|(j, &u)| (self.name(j), u))
            .collect();
        if elsewhere.is_empty() {
            if (e.time - t).abs() > tol {
                // Everybody moved to T: a communication point there.
                self.communicate_but(e.time, &e.ended)?;
                self.check_coupling(e.time)?;
                self.record(e.time, rec)?;
            } else if self.probe.last_t != t {
                // Nobody moved: the communication point t, not recorded (between outputs).
                self.record(t, rec)?;
            }
        }
        Ok(Termination {
            instance: self.name(e.instance),
            time: if elsewhere.is_empty() && (e.time - t).abs() <= tol {
                t
            } else {
                e.time
            },
            last_sample: self.probe.last_t,
            elsewhere,
            fmi3: self.instances[e.instance].is_fmi3(),
        })
    }

    fn record(&mut self, t: f64, rec: &mut dyn Recorder) -> Result<(), RunError> {
        self.probe.read(self.instances).map_err(fmu_err(
            self.sys,
            t,
            "reading recorded variables",
        ))?;
        rec.sample(t, &self.probe.row)?;
        self.probe.last_t = t;
        // Recorded first, so that the file shows the diverged sample.
        if let Some((c, value)) = self.probe.diverged(self.divergence_limit) {
            let r = &self.sys.recorded[c];
            return Err(self.diverged(r.instance, r.var_index, t, value));
        }
        Ok(())
    }

    /// [`RunError::Interrupted`] at `t` once [`Stepper::interrupt`] is set.
    fn check_interrupt(&self, t: f64) -> Result<(), RunError> {
        match &self.interrupt {
            Some(f) if f.load(std::sync::atomic::Ordering::Relaxed) => {
                Err(RunError::Interrupted { time: t })
            }
            _ => Ok(()),
        }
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
        self.check_coupling(t0)?;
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
            self.check_interrupt(t)?;
            if let Some(ended) = self.macro_step(alg, t, dt, t_next)? {
                let term = self.conclude(ended, t, dt, rec)?;
                if term.time > t {
                    stats.steps += 1;
                    stats.min_step = stats.min_step.min(term.time - t);
                    stats.max_step = stats.max_step.max(term.time - t);
                }
                stats.end_time = term.time;
                stats.terminated = Some(term);
                return Ok(stats);
            }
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
    ///
    /// An FMU that ends the simulation (FMI 2.0 §4.2.3) at `T`: if `T` is the end of the step,
    /// the other FMUs take the step too and the run ends there; if it is inside the step,
    /// every FMU is rolled back and `T` becomes the stop time, so all of them reach `T` by
    /// ordinary steps (the step is not shrunk for it as for a plain discard); if it is the
    /// start of the step, the rolled-back communication point is the end.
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
        let mut stop = stop;
        let span = stop - t0;
        self.communicate(t0)?;
        self.check_coupling(t0)?;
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
        // (instance, time) of an FMU that ended the simulation inside a step (stop = time).
        let mut pending: Option<(usize, f64)> = None;
        while t < stop {
            self.check_interrupt(t)?;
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
            // (position in gs_order, instance, its last successful time)
            let mut ended_by: Option<(usize, usize, f64)> = None;
            for k in 0..self.gs_order.len() {
                let i = self.gs_order[k];
                if !self.step_one(i, t, dt, false)? {
                    match self.termination(i, t)? {
                        Some(ti) => ended_by = Some((k, i, ti)),
                        None => discarded = Some(i),
                    }
                    break;
                }
                self.bus.propagate_from(self.instances, i).map_err(fmu_err(
                    self.sys,
                    t_next,
                    "propagating outputs",
                ))?;
            }
            if let Some((k, x, tx)) = ended_by {
                let step = (t, dt, t_next);
                match self.adaptive_ended(k, x, tx, step, &states, &mut stats, rec)? {
                    AfterEnd::Over => return Ok(stats),
                    AfterEnd::StopAt { end, later_discard } => {
                        last_reject = None;
                        // Ended inside the step: every FMU steps on to `end`, the new stop time.
                        stop = end;
                        pending = Some((x, end));
                        if later_discard {
                            h = (0.5 * dt).max(h_min);
                        }
                        continue;
                    }
                }
            }
            let err = if discarded.is_some() {
                f64::INFINITY
            } else {
                self.coupling_error(t_next, &before, &mut after, (rtol, atol))?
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
                self.check_coupling(t_next)?;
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
                self.roll_back(&states, t)?;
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
        if let Some((x, end)) = pending {
            stats.terminated = Some(Termination {
                instance: self.name(x),
                time: end,
                last_sample: self.probe.last_t,
                elsewhere: Vec::new(),
                fmi3: self.instances[x].is_fmi3(),
            });
        }
        Ok(stats)
    }

    /// The rest of an adaptive step in which instance `x` (at position `k` of the
    /// Gauss–Seidel order) ended the simulation at `tx`: if that is the end of the step from
    /// `t` by `dt` to `t_next`, the other FMUs take the step too and, unless one of them ends or
    /// discards it earlier, the run is over there; else every FMU is rolled back to `t`
    /// (`states`) and the run is over at `t` or goes on to the new stop time.
    #[allow(clippy::too_many_arguments)]
    fn adaptive_ended(
        &mut self,
        k: usize,
        x: usize,
        tx: f64,
        (t, dt, t_next): (f64, f64, f64),
        states: &[FmuState<'_>],
        stats: &mut Stats,
        rec: &mut dyn Recorder,
    ) -> Result<AfterEnd, RunError> {
        let tol = time_tol(t, dt);
        let mut ended = vec![false; self.instances.len()];
        ended[x] = true;
        // Where it ended: the end of the step (then the others step as well), inside
        // it, or at its start.
        let mut end = tx;
        // A later FMU that discarded the step to t_next without ending the simulation.
        let mut later_discard = false;
        if (tx - t_next).abs() <= tol {
            end = t_next;
            self.bus.propagate_from(self.instances, x).map_err(fmu_err(
                self.sys,
                t_next,
                "propagating outputs",
            ))?;
            for kk in k + 1..self.gs_order.len() {
                let i = self.gs_order[kk];
                if self.step_one(i, t, dt, false)? {
                    self.bus.propagate_from(self.instances, i).map_err(fmu_err(
                        self.sys,
                        t_next,
                        "propagating outputs",
                    ))?;
                    continue;
                }
                match self.termination(i, t)? {
                    // It ended the simulation at t_next too.
                    Some(ti) if (ti - t_next).abs() <= tol => ended[i] = true,
                    // Earlier: every FMU is rolled back and steps to that time.
                    Some(ti) => {
                        end = ti.min(t_next);
                        break;
                    }
                    // Rolled back and retried with half the step, up to t_next.
                    None => {
                        later_discard = true;
                        break;
                    }
                }
            }
        }
        if end == t_next && !later_discard {
            // Every FMU is at t_next: the last communication point.
            stats.steps += 1;
            stats.min_step = stats.min_step.min(dt);
            stats.max_step = stats.max_step.max(dt);
            stats.end_time = t_next;
            self.communicate_but(t_next, &ended)?;
            self.check_coupling(t_next)?;
            self.record(t_next, rec)?;
            stats.terminated = Some(self.ended_at(x, t_next));
            return Ok(AfterEnd::Over);
        }
        self.roll_back(states, t)?;
        stats.rejected += 1;
        if end <= t + tol {
            // It cannot go past t: t is the end.
            if self.probe.last_t != t {
                self.record(t, rec)?;
            }
            stats.end_time = t;
            stats.terminated = Some(self.ended_at(x, t));
            return Ok(AfterEnd::Over);
        }
        Ok(AfterEnd::StopAt { end, later_discard })
    }

    /// The error estimate of a step to `t_next`: the largest change of a coupling signal the
    /// estimate watches from `before` (at the step's start) to its value at `t_next` (into
    /// `after`), relative to `atol + rtol·max(|before|, |after|)`.
    fn coupling_error(
        &mut self,
        t_next: f64,
        before: &[f64],
        after: &mut Vec<f64>,
        (rtol, atol): (f64, f64),
    ) -> Result<f64, RunError> {
        self.communicate(t_next)?;
        self.bus.coupling_values(after);
        Ok(before
            .iter()
            .zip(after.iter())
            .zip(&self.bus.in_estimate)
            .filter(|(_, &c)| c)
            .map(|((a, b), _)| (b - a).abs() / (atol + rtol * a.abs().max(b.abs())))
            .fold(0.0, f64::max))
    }

    /// The termination by instance `x` of a run whose last communication point is `t`.
    fn ended_at(&self, x: usize, t: f64) -> Termination {
        Termination {
            instance: self.name(x),
            time: t,
            last_sample: t,
            elsewhere: Vec::new(),
            fmi3: self.instances[x].is_fmi3(),
        }
    }

    /// Every instance back to its state of `t` (`states`), and the communication point `t`
    /// set up again.
    fn roll_back(&mut self, states: &[FmuState<'_>], t: f64) -> Result<(), RunError> {
        for (i, (inst, s)) in self.instances.iter().zip(states).enumerate() {
            inst.set_state(s)
                .map_err(|e| fmu_err(self.sys, t, "fmi2SetFMUstate (rollback)")((i, e)))?;
        }
        self.communicate(t)
    }
}
