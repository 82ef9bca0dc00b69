//! The FMI bookkeeping shared by every exported model: one [`Instance`] per `fmi2Component`,
//! and one generic function per FMI function that [`crate::export_fmu!`] wraps in the
//! `extern "C"` symbol of the same name.
//!
//! Every function checks, in this order: the component pointer, the state mask (logging
//! "fmi2DoStep: not allowed in state X"), the pointer arguments, then the values; and runs the
//! body inside `catch_unwind`, so no panic crosses the C boundary (a panic logs, moves the
//! instance to `fatal` and returns `fmi2Fatal`).
//!
//! Error policy: a call rejected for its arguments or the call sequence returns `fmi2Error`
//! and leaves the instance unchanged (it was rejected before any effect), so the importer may
//! go on; a failure of the model itself moves the instance to `error` (or `stepFailed` for
//! `fmi2Discard`), as the state chart says.

use std::ffi::{CStr, CString};
use std::os::raw::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::description::BaseType;
use crate::export::log::{emit, LogCategory, LogSettings, Logger};
use crate::export::model::{CoSimModel, ModelError};
use crate::export::serialize::{
    frame, unframe, InstancePart, StateError, StateReader, StateWriter,
};
use crate::export::state::*;
use crate::export::table::{Accessor, TableBuilder, TableError, Variable, VariableTable};
use crate::types::*;

pub mod fmi3;

/// Implemented by [`crate::export_fmu!`]: gives the generic glue the model's one table.
pub trait Exported: CoSimModel {
    fn table() -> Result<&'static VariableTable<Self>, &'static TableError>;
}

/// Builds the table of `M` (what the macro caches in a `OnceLock`).
pub fn build_table<M: CoSimModel>() -> Result<VariableTable<M>, TableError> {
    let mut b = TableBuilder::new(M::info());
    M::variables(&mut b);
    b.finish(&M::default())
}

/// Default absolute tolerance, in seconds, on `currentCommunicationPoint` (see
/// [`CoSimModel::time_tolerance`]): a step is accepted when `|tc - t| <= tol`, where `t` is the
/// FMU's own time (FMI 2.0 §4.2.2). One nanosecond: an absolute bound, unlike a tolerance
/// relative to `|t|`, which at `t = -1e20` would accept a `tc` that is 1e10 s away.
pub const COMMUNICATION_POINT_ATOL: f64 = 1e-9;

const INSTANCE_MAGIC: u64 = 0x4e53_415f_494e_5354;
const STATE_MAGIC: u64 = 0x4e53_415f_5354_4154;

/// A saved FMU state (`fmi2FMUstate` points to one of these).
struct SavedState<M> {
    magic: u64,
    model: M,
    part: InstancePart,
}

/// One instance of a model. `#[repr(C)]` with the magic word first, at offset 0, so that the
/// check of a component pointer reads only the first 8 bytes behind it (the private `instance` function).
#[repr(C)]
pub struct Instance<M: Exported> {
    /// [`INSTANCE_MAGIC`] while the instance is live; must stay the first field.
    magic: u64,
    name: CString,
    logger: Logger,
    env: fmi2ComponentEnvironment,
    log: LogSettings,
    table: &'static VariableTable<M>,
    state: FmiState,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    model: M,
    dirty: bool,
    last_step_status: fmi2Status,
    /// The last `fmi2DoStep` ended in [`ModelError::Terminate`] (answer of
    /// `fmi2GetBooleanStatus(fmi2Terminated)`); cleared by a restored state and `fmi2Reset`.
    terminated: bool,
    /// Strict error handling ([`STRICT_ENV`]): every `fmi2Error` enters state `error`.
    strict: bool,
    saved: Vec<*mut SavedState<M>>,
    /// FMI 3.0 only: `earlyReturnAllowed` of `fmi3InstantiateCoSimulation` (whether
    /// `fmi3DoStep` may report `earlyReturn` when the model ends the simulation mid-step).
    early_return_allowed: bool,
    /// Created by `fmi3InstantiateCoSimulation`: states are named as in FMI 3.0's chart.
    fmi3: bool,
}

/// Environment variable that selects strict error handling for the instances created while it
/// is `1` (read by `fmi2Instantiate`).
///
/// What an `fmi2Error` does to an instance, function by function (FMI 2.0.3 §2.1.3: "the
/// simulation cannot be continued with this FMU instance"; only `fmi2SetFMUstate`,
/// `fmi2Reset` and `fmi2FreeInstance` lead on, and the getters may be used to inquire):
///
/// * an error **of the model** (a computation that failed: `fmi2DoStep`, `fmi2GetReal` of a
///   value the model cannot compute, `fmi2ExitInitializationMode`, ...) always enters state
///   `error`;
/// * by default (lenient), an error **the layer detects before anything happened** (a NULL or
///   unknown argument, a value out of its declared range, a call not allowed in the current
///   state, an invalid FMU state to restore) leaves the instance in the state it was in, and
///   says so in the log: nothing was changed, so the instance can go on;
/// * with `NSA_FMI_STRICT=1`, those errors enter state `error` too, as the standard's text
///   reads literally: afterwards only `fmi2Reset`, `fmi2FreeInstance`, `fmi2SetFMUstate`,
///   `fmi2SetDebugLogging` and the `fmi2Get*` functions are accepted.
///
/// `fmi2Discard` never enters `error` (§4.2.3: the master decides whether to go on).
pub const STRICT_ENV: &str = "NSA_FMI_STRICT";

impl<M: Exported> Drop for Instance<M> {
    fn drop(&mut self) {
        for p in self.saved.drain(..) {
            // SAFETY: every pointer in `saved` came from Box::into_raw and is removed from the
            // list when freed, so each is dropped exactly once.
            drop(unsafe { Box::from_raw(p) });
        }
    }
}

/// Why a call failed: the status to return, the message, and the state to enter (if any).
pub struct Failure {
    status: fmi2Status,
    message: String,
    enter: Option<FmiState>,
}

impl Failure {
    fn error(message: impl Into<String>) -> Self {
        Self {
            status: fmi2Status::fmi2Error,
            message: message.into(),
            enter: None,
        }
    }
    fn model(e: ModelError, on_error: FmiState) -> Self {
        match e {
            ModelError::Discard(m) => Self {
                status: fmi2Status::fmi2Discard,
                message: m,
                enter: Some(FmiState::StepFailed),
            },
            ModelError::Error(m) => Self {
                status: fmi2Status::fmi2Error,
                message: m,
                enter: Some(on_error),
            },
            e @ ModelError::Terminate { .. } => Self {
                status: fmi2Status::fmi2Error,
                message: format!("{e} (only fmi2DoStep can end the simulation)"),
                enter: Some(on_error),
            },
        }
    }
}

impl From<StateError> for Failure {
    fn from(e: StateError) -> Self {
        Failure::error(format!("rejected state bytes: {e}"))
    }
}

type Outcome = Result<fmi2Status, Failure>;
const OK: Outcome = Ok(fmi2Status::fmi2OK);

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without message".to_string()
    }
}

/// A slice from a C pointer and length; NULL with `n > 0` is an error naming the argument.
///
/// # Safety
/// If non-NULL, `p` must point to `n` valid elements.
unsafe fn in_slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], Failure> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Failure::error(format!("{what} is NULL but nvr = {n}")));
    }
    // SAFETY: the caller promises `n` elements at a non-NULL `p`.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// # Safety
/// If non-NULL, `p` must point to `n` writable elements.
unsafe fn out_slice<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T], Failure> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Failure::error(format!("{what} is NULL but nvr = {n}")));
    }
    // SAFETY: as above.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

fn non_null<T>(p: *const T, what: &str) -> Result<(), Failure> {
    if p.is_null() {
        Err(Failure::error(format!("{what} is NULL")))
    } else {
        Ok(())
    }
}

/// The instance behind a component pointer, if it is one (NULL and foreign pointers whose
/// first word is not our magic are refused).
///
/// The magic word is read through the raw pointer, unaligned, before any reference to the
/// instance is formed: a foreign pointer is never treated as an `Instance`, and only its
/// first 8 bytes are read (the magic is at offset 0 of the `#[repr(C)]` [`Instance`]).
///
/// # Safety
/// `c` must be NULL, or point to at least 8 readable bytes; if those hold the magic word, it
/// must be a pointer returned by `fmi2Instantiate` of this model and not freed (the FMI 2.0
/// standard, §2.1.4, requires the importer to pass the component it was given).
unsafe fn instance<'a, M: Exported>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
    if c.is_null() {
        return None;
    }
    // SAFETY: non-NULL and, per the contract, 8 readable bytes; read_unaligned needs no
    // alignment of a foreign pointer.
    let magic = unsafe { std::ptr::read_unaligned(c as *const u64) };
    if magic != INSTANCE_MAGIC {
        return None;
    }
    // SAFETY: the magic is ours, so per the contract `c` is a live Instance<M>.
    Some(unsafe { &mut *(c as *mut Instance<M>) })
}

/// Runs `f` on the instance behind `c` after the state check, catching panics.
///
/// # Safety
/// `c` must be NULL or a pointer returned by `fmi2Instantiate` of this model and not freed.
pub unsafe fn call<M: Exported>(
    c: fmi2Component,
    fname: &str,
    mask: Mask,
    f: impl FnOnce(&mut Instance<M>) -> Outcome,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    match unsafe { instance::<M>(c) } {
        Some(inst) => inst.call(fname, mask, f),
        None => fmi2Status::fmi2Error,
    }
}

impl<M: Exported> Instance<M> {
    /// The name of the current state in the chart of the instance's FMI version.
    fn state_name(&self) -> &'static str {
        if self.fmi3 {
            self.state.name3()
        } else {
            self.state.name()
        }
    }

    fn log(&self, status: fmi2Status, category: LogCategory, message: &str) {
        if self.log.is_enabled(category) {
            emit(self.logger, self.env, &self.name, status, category, message);
        }
    }

    fn call(
        &mut self,
        fname: &str,
        mask: Mask,
        f: impl FnOnce(&mut Self) -> Outcome,
    ) -> fmi2Status {
        self.log(fmi2Status::fmi2OK, LogCategory::Calls, fname);
        if mask & self.state.bit() == 0 {
            self.log(
                fmi2Status::fmi2Error,
                LogCategory::StatusError,
                &format!("{fname}: not allowed in state {}", self.state_name()),
            );
            self.strict_error(fname);
            return fmi2Status::fmi2Error;
        }
        match catch_unwind(AssertUnwindSafe(|| f(self))) {
            Ok(Ok(s)) => s,
            Ok(Err(fail)) => {
                let strict = fail.enter.is_none() && fail.status == fmi2Status::fmi2Error;
                if let Some(s) = fail.enter {
                    self.state = s;
                }
                self.log(
                    fail.status,
                    LogCategory::for_status(fail.status),
                    &format!("{fname}: {}", fail.message),
                );
                if strict {
                    self.strict_error(fname);
                }
                fail.status
            }
            Err(p) => {
                self.state = FmiState::Fatal;
                self.log(
                    fmi2Status::fmi2Fatal,
                    LogCategory::StatusFatal,
                    &format!("{fname}: panic in the model: {}", panic_message(&*p)),
                );
                fmi2Status::fmi2Fatal
            }
        }
    }

    /// Strict error handling ([`STRICT_ENV`]): an `fmi2Error` the layer detected enters state
    /// `error` (never out of `fatal`).
    fn strict_error(&mut self, fname: &str) {
        if self.strict && !matches!(self.state, FmiState::Error | FmiState::Fatal) {
            self.state = FmiState::Error;
            self.log(
                fmi2Status::fmi2Error,
                LogCategory::StatusError,
                &format!("{fname}: {STRICT_ENV}=1: the instance enters state error"),
            );
        }
    }

    /// The variable with value reference `vr`, which must be of type `want`.
    fn var(&self, vr: fmi2ValueReference, want: BaseType) -> Result<&'static Variable<M>, Failure> {
        let table = self.table;
        let v = table.by_vr(vr).ok_or_else(|| {
            Failure::error(format!(
                "unknown value reference {vr} (this FMU has {} variables, vr 0..{})",
                table.variables().len(),
                table.variables().len().saturating_sub(1)
            ))
        })?;
        let have = v.accessor.base_type();
        if have != want {
            return Err(Failure::error(format!(
                "value reference {vr} is the {} variable '{}', not a {}",
                have.as_str(),
                v.name,
                want.as_str()
            )));
        }
        Ok(v)
    }

    /// Brings the outputs up to date before a get.
    fn refresh(&mut self) -> Result<(), Failure> {
        if self.dirty {
            self.model
                .calculate_values()
                .map_err(|e| Failure::model(e, FmiState::Error))?;
            self.dirty = false;
        }
        Ok(())
    }

    fn part(&self) -> InstancePart {
        InstancePart {
            fmi_state: self.state.to_byte(),
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            last_step_status: self.last_step_status.0 as u8,
        }
    }

    fn restore_part(&mut self, p: &InstancePart) -> Result<(), Failure> {
        self.state = FmiState::from_byte(p.fmi_state)
            .ok_or_else(|| Failure::error(format!("invalid FMI state byte {}", p.fmi_state)))?;
        self.time = p.time;
        self.start_time = p.start_time;
        self.stop_time = p.stop_time;
        self.last_step_status = fmi2Status::from_raw(i32::from(p.last_step_status))
            .ok_or_else(|| Failure::error("invalid status byte"))?;
        // A saved state does not carry the termination request (not in the serialized format).
        self.terminated = false;
        self.dirty = true;
        Ok(())
    }

    fn owns(&self, s: fmi2FMUstate) -> Option<usize> {
        self.saved.iter().position(|&p| p as fmi2FMUstate == s)
    }

    fn saved(&self, s: fmi2FMUstate) -> Result<&SavedState<M>, Failure> {
        match self.owns(s) {
            // SAFETY: owned, live pointers only.
            Some(i) => Ok(unsafe { &*self.saved[i] }),
            None => Err(Failure::error(format!(
                "{s:p} is not an FMU state of this instance (freed already, or from another instance)"
            ))),
        }
    }

    fn store(&mut self, target: *mut fmi2FMUstate, model: M, part: InstancePart) {
        // SAFETY: `target` was checked non-NULL by the caller.
        let current = unsafe { *target };
        if let Some(i) = self.owns(current) {
            // SAFETY: owned, live pointer.
            let s = unsafe { &mut *self.saved[i] };
            s.model = model;
            s.part = part;
        } else {
            let p = Box::into_raw(Box::new(SavedState {
                magic: STATE_MAGIC,
                model,
                part,
            }));
            self.saved.push(p);
            // SAFETY: checked non-NULL.
            unsafe { *target = p as fmi2FMUstate };
        }
    }

    fn serialize(&self, s: &SavedState<M>) -> Vec<u8> {
        debug_assert_eq!(s.magic, STATE_MAGIC);
        let mut w = StateWriter::new();
        s.model.write_state(&mut w);
        frame(self.table.guid(), &s.part, &w.into_bytes())
    }

    /// A new instance in state `instantiated` (what both `fmi2Instantiate` and
    /// `fmi3InstantiateCoSimulation` return, after their argument checks).
    fn boxed(
        name: CString,
        logger: Logger,
        env: fmi2ComponentEnvironment,
        logging_on: bool,
        table: &'static VariableTable<M>,
    ) -> Box<Self> {
        Box::new(Instance::<M> {
            magic: INSTANCE_MAGIC,
            name,
            logger,
            env,
            log: LogSettings::new(logging_on),
            table,
            state: FmiState::Instantiated,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            model: M::default(),
            dirty: true,
            last_step_status: fmi2Status::fmi2OK,
            terminated: false,
            strict: std::env::var_os(STRICT_ENV).is_some_and(|v| v == "1"),
            saved: Vec::new(),
            early_return_allowed: false,
            fmi3: false,
        })
    }

    /// Reads the values of `vrs` into `out` (checked, then computed, then converted):
    /// the body of `fmi2GetReal`/`fmi3GetFloat64` and the other getters. `time_vr` is FMI 3.0's
    /// independent variable `time`, which is no table variable and reads the FMU's time.
    fn get_values<T>(
        &mut self,
        vrs: &[fmi2ValueReference],
        out: &mut [T],
        base: BaseType,
        time_vr: Option<fmi2ValueReference>,
        conv: impl Fn(Val) -> T,
    ) -> Outcome {
        // Check every reference before anything is computed; then look each up again (an
        // index into the table) rather than collect them: no allocation per call.
        for &r in vrs {
            if Some(r) != time_vr {
                self.var(r, base)?;
            }
        }
        self.refresh()?;
        for (o, &r) in out.iter_mut().zip(vrs) {
            *o = if Some(r) == time_vr {
                conv(Val::R(self.time))
            } else {
                conv(read(self.var(r, base)?, &self.model))
            };
        }
        OK
    }

    /// Writes `vals` to `vrs`: everything is validated first, so a rejected call changes
    /// nothing (the body of `fmi2SetReal`/`fmi3SetFloat64` and the other setters).
    fn set_values<T: Copy>(
        &mut self,
        vrs: &[fmi2ValueReference],
        vals: &[T],
        base: BaseType,
        conv: impl Fn(T) -> Result<Val, String>,
    ) -> Outcome {
        // Convert and look up again after the validation (pure, cheap) rather than collect
        // the validated pairs: no allocation per call.
        let checked = |inst: &Self, r: fmi2ValueReference, x: T| {
            let v = inst.var(r, base)?;
            v.settable_in(inst.state).map_err(Failure::error)?;
            let x: Val =
                conv(x).map_err(|m| Failure::error(format!("'{}' (vr {r}): {m}", v.name)))?;
            check_value(v, x)?;
            Ok::<_, Failure>((v, x))
        };
        for (&r, &x) in vrs.iter().zip(vals) {
            checked(self, r, x)?;
        }
        for (&r, &x) in vrs.iter().zip(vals) {
            // Cannot fail: the same lookup and conversion passed above.
            let v = self.var(r, base)?;
            let x: Val = conv(x).map_err(Failure::error)?;
            write(v, &mut self.model, x).map_err(|m| {
                Failure::error(format!(
                    "'{}' (vr {}) rejected the value: {m}",
                    v.name, v.value_reference
                ))
            })?;
            self.dirty = true;
        }
        OK
    }

    /// `fmi2SetupExperiment`, and the first half of `fmi3EnterInitializationMode`.
    fn setup(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<(), Failure> {
        if !start_time.is_finite() {
            return Err(Failure::error(format!(
                "startTime {start_time} is not finite"
            )));
        }
        if let Some(stop) = stop_time {
            if !stop.is_finite() || stop < start_time {
                return Err(Failure::error(format!(
                    "stopTime {stop} is not a finite time >= startTime {start_time}"
                )));
            }
        }
        self.start_time = start_time;
        self.time = start_time;
        self.stop_time = stop_time;
        Ok(())
    }

    /// `fmi2EnterInitializationMode` (after `setup`, for FMI 3.0).
    fn enter_initialization(&mut self) -> Outcome {
        let t0 = self.start_time;
        self.model
            .enter_initialization(t0)
            .map_err(|e| Failure::model(e, FmiState::Error))?;
        self.state = FmiState::InitializationMode;
        self.dirty = true;
        OK
    }

    /// `fmi2ExitInitializationMode` / `fmi3ExitInitializationMode` (into step mode).
    fn exit_initialization(&mut self) -> Outcome {
        self.model
            .exit_initialization()
            .map_err(|e| Failure::model(e, FmiState::Error))?;
        self.state = FmiState::StepComplete;
        self.dirty = true;
        OK
    }

    /// `fmi2Reset` / `fmi3Reset`: back to `instantiated` with the model's defaults.
    fn reset_all(&mut self) -> Outcome {
        self.model = M::default();
        self.state = FmiState::Instantiated;
        self.time = 0.0;
        self.start_time = 0.0;
        self.stop_time = None;
        self.dirty = true;
        self.last_step_status = fmi2Status::fmi2OK;
        self.terminated = false;
        OK
    }

    /// `fmi2SetDebugLogging` / `fmi3SetDebugLogging`.
    ///
    /// # Safety
    /// `categories` must be NULL or point to `n` C strings.
    unsafe fn set_logging(&mut self, on: bool, n: usize, categories: *const fmi2String) -> Outcome {
        // SAFETY: forwarded contract.
        let names = unsafe { in_slice(categories, n, "categories")? };
        let mut parsed = Vec::with_capacity(n);
        for (i, &p) in names.iter().enumerate() {
            non_null(p, &format!("categories[{i}]"))?;
            // SAFETY: non-NULL, and the importer promises C strings.
            let s = unsafe { CStr::from_ptr(p) }.to_string_lossy();
            let cat = LogCategory::parse(&s).map_err(|e| {
                let valid: Vec<&str> = LogCategory::ALL.iter().map(|c| c.name()).collect();
                Failure::error(format!("{e} (valid: {}, logAll)", valid.join(", ")))
            })?;
            parsed.push(cat);
        }
        self.log.apply(on, &parsed);
        OK
    }
}

/// The value of one scalar, as read from or written to the model.
#[derive(Clone, Copy)]
enum Val {
    R(f64),
    I(i32),
    B(bool),
}

fn read<M>(v: &Variable<M>, m: &M) -> Val {
    match &v.accessor {
        Accessor::Real { get, .. } => Val::R(get(m)),
        Accessor::Integer { get, .. } => Val::I(get(m)),
        Accessor::Boolean { get, .. } => Val::B(get(m)),
    }
}

fn write<M>(v: &Variable<M>, m: &mut M, x: Val) -> Result<(), String> {
    match (&v.accessor, x) {
        (Accessor::Real { set: Some(s), .. }, Val::R(x)) => s(m, x),
        (Accessor::Integer { set: Some(s), .. }, Val::I(x)) => s(m, x),
        (Accessor::Boolean { set: Some(s), .. }, Val::B(x)) => s(m, x),
        _ => Err(format!("variable '{}' has no setter of this type", v.name)),
    }
}

fn check_value<M>(v: &Variable<M>, x: Val) -> Result<(), Failure> {
    let f = match x {
        Val::R(x) => x,
        Val::I(i) => f64::from(i),
        Val::B(_) => return Ok(()),
    };
    if !f.is_finite() {
        return Err(Failure::error(format!(
            "value {f} for '{}' (vr {}) is not finite",
            v.name, v.value_reference
        )));
    }
    if v.min.is_some_and(|m| f < m) || v.max.is_some_and(|m| f > m) {
        return Err(Failure::error(format!(
            "value {f} for '{}' (vr {}) is outside [{}, {}]",
            v.name,
            v.value_reference,
            v.min.map_or("-inf".into(), |m| m.to_string()),
            v.max.map_or("inf".into(), |m| m.to_string())
        )));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The FMI functions. Each is `unsafe`: the caller (the C importer) must pass pointers that are
// NULL or valid for the sizes it gives, as the FMI standard requires.
// ---------------------------------------------------------------------------------------------

pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// The table, or why there is none; a panic while building it (in the model's `Default` or
/// `variables`) is caught and reported as text, never unwound into C.
fn table_or_reason<M: Exported>() -> Result<&'static VariableTable<M>, String> {
    match catch_unwind(M::table) {
        Ok(Ok(t)) => Ok(t),
        Ok(Err(e)) => Err(e.to_string()),
        Err(p) => Err(format!(
            "panic while building the table: {}",
            panic_message(&*p)
        )),
    }
}

/// One of the table's documents (written on first use, see [`VariableTable::xml`]), or why
/// there is none; a panic while writing it is caught too.
fn document<M: Exported>(
    pick: fn(&'static VariableTable<M>) -> Result<&'static CString, &'static TableError>,
) -> Result<&'static CString, String> {
    let t = table_or_reason::<M>()?;
    match catch_unwind(AssertUnwindSafe(|| pick(t))) {
        Ok(Ok(c)) => Ok(c),
        Ok(Err(e)) => Err(e.to_string()),
        Err(p) => Err(format!(
            "panic while writing the model description: {}",
            panic_message(&*p)
        )),
    }
}

/// `nsa_fmu_model_description`: the XML (NULL if the table is invalid or the XML cannot be
/// written).
pub fn model_description<M: Exported>() -> *const c_char {
    document::<M>(VariableTable::xml_c).map_or(std::ptr::null(), |c| c.as_ptr())
}

/// `nsa_fmu_model_description3`: the FMI 3.0 XML (NULL if the table is invalid or the XML
/// cannot be written).
pub fn model_description3<M: Exported>() -> *const c_char {
    document::<M>(VariableTable::xml3_c).map_or(std::ptr::null(), |c| c.as_ptr())
}

/// `nsa_fmu_documentation_html`: the documentation page (NULL if the table is invalid or
/// the documents cannot be written).
pub fn documentation_html<M: Exported>() -> *const c_char {
    document::<M>(VariableTable::html_c).map_or(std::ptr::null(), |c| c.as_ptr())
}

/// `nsa_fmu_table_error`: why the table is invalid or its documents cannot be written (NULL
/// if both are fine).
pub fn table_error<M: Exported>() -> *const c_char {
    match document::<M>(VariableTable::html_c) {
        Ok(_) => std::ptr::null(),
        // Leaked once per call on an invalid table only (a packaging-time diagnostic).
        Err(e) => CString::new(e).unwrap_or_default().into_raw(),
    }
}

/// # Safety
/// Pointers must be NULL or valid C strings / a valid callback struct.
pub unsafe fn instantiate<M: Exported>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    _resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let r = catch_unwind(|| {
        if functions.is_null() {
            // No logger to report through: say it on stderr, the only channel left.
            eprintln!("fmi2Instantiate: the callback functions pointer is NULL");
            return std::ptr::null_mut();
        }
        // SAFETY: non-NULL, and the importer promises a valid struct.
        let cb = unsafe { *functions };
        let anon = CString::new("?").unwrap_or_default();
        let fail = |name: &CString, msg: String| {
            emit(
                Logger::Fmi2(cb.logger),
                cb.componentEnvironment,
                name,
                fmi2Status::fmi2Error,
                LogCategory::StatusError,
                &format!("fmi2Instantiate: {msg}"),
            );
            std::ptr::null_mut()
        };
        if instance_name.is_null() {
            return fail(&anon, "instanceName is NULL".into());
        }
        // SAFETY: non-NULL C string from the importer.
        let name = unsafe { CStr::from_ptr(instance_name) }.to_owned();
        if name.to_string_lossy().trim().is_empty() {
            // FMI 2.0.3 §2.1.5: instanceName is a unique, non-empty identifier of the
            // instance; every log message of the instance is tagged with it.
            return fail(&anon, "instanceName is empty or blank".into());
        }
        let table = match table_or_reason::<M>() {
            Ok(t) => t,
            Err(e) => return fail(&name, format!("the variable table is invalid: {e}")),
        };
        if fmu_type == fmi2Type::fmi2ModelExchange {
            return fail(
                &name,
                "fmuType is fmi2ModelExchange, but this FMU implements Co-Simulation only".into(),
            );
        }
        if fmu_type != fmi2Type::fmi2CoSimulation {
            return fail(
                &name,
                format!(
                    "fmuType {} is not an fmi2Type (0 = fmi2ModelExchange, 1 = fmi2CoSimulation)",
                    fmu_type.0
                ),
            );
        }
        if guid.is_null() {
            return fail(&name, "fmuGUID is NULL".into());
        }
        // SAFETY: non-NULL C string.
        let given = unsafe { CStr::from_ptr(guid) }.to_string_lossy();
        if given != table.guid() {
            return fail(
                &name,
                format!(
                    "fmuGUID {given} does not match this FMU's GUID {} (modelDescription.xml of another version?)",
                    table.guid()
                ),
            );
        }
        let inst = Instance::<M>::boxed(
            name,
            Logger::Fmi2(cb.logger),
            cb.componentEnvironment,
            logging_on != FMI2_FALSE,
            table,
        );
        inst.log(fmi2Status::fmi2OK, LogCategory::Calls, "fmi2Instantiate");
        Box::into_raw(inst) as fmi2Component
    });
    r.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// `c` must be NULL or a live component of this model; it is invalid afterwards.
pub unsafe fn free_instance<M: Exported>(c: fmi2Component) {
    // SAFETY: forwarded contract.
    unsafe { free_instance_as::<M>("fmi2FreeInstance", c) }
}

/// # Safety
/// As [`free_instance`].
unsafe fn free_instance_as<M: Exported>(fname: &str, c: fmi2Component) {
    // SAFETY: forwarded contract.
    let Some(inst) = (unsafe { instance::<M>(c) }) else {
        return;
    };
    if inst.call(fname, MASK_FREE_INSTANCE, |_| OK) != fmi2Status::fmi2OK {
        return;
    }
    inst.magic = 0;
    let p = c as *mut Instance<M>;
    // SAFETY: created by Box::into_raw in instantiate; the magic is cleared so a second free
    // of the same pointer is refused (as far as the memory is still readable).
    let _ = catch_unwind(AssertUnwindSafe(|| drop(unsafe { Box::from_raw(p) })));
}

/// # Safety
/// `categories` must be NULL or point to `n` C strings.
pub unsafe fn set_debug_logging<M: Exported>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2SetDebugLogging", MASK_SET_DEBUG_LOGGING, |inst| {
            inst.set_logging(logging_on != FMI2_FALSE, n, categories)
        })
    }
}

/// # Safety
/// `c` must be NULL or a live component of this model.
pub unsafe fn setup_experiment<M: Exported>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2SetupExperiment", MASK_SETUP_EXPERIMENT, |inst| {
            let stop = (stop_time_defined != FMI2_FALSE).then_some(stop_time);
            inst.setup(start_time, stop)?;
            OK
        })
    }
}

/// # Safety
/// `c` must be NULL or a live component of this model.
pub unsafe fn enter_initialization_mode<M: Exported>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(
            c,
            "fmi2EnterInitializationMode",
            MASK_ENTER_INITIALIZATION_MODE,
            |inst| inst.enter_initialization(),
        )
    }
}

/// # Safety
/// `c` must be NULL or a live component of this model.
pub unsafe fn exit_initialization_mode<M: Exported>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(
            c,
            "fmi2ExitInitializationMode",
            MASK_EXIT_INITIALIZATION_MODE,
            |inst| inst.exit_initialization(),
        )
    }
}

/// # Safety
/// `c` must be NULL or a live component of this model.
pub unsafe fn terminate<M: Exported>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2Terminate", MASK_TERMINATE, |inst| {
            inst.state = FmiState::Terminated;
            OK
        })
    }
}

/// # Safety
/// `c` must be NULL or a live component of this model.
pub unsafe fn reset<M: Exported>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { call::<M>(c, "fmi2Reset", MASK_RESET, |inst| inst.reset_all()) }
}

macro_rules! getter {
    ($fn:ident, $cname:literal, $cty:ty, $base:expr, $conv:expr) => {
        /// # Safety
        /// `vr` and `value` must be NULL or valid for `nvr` elements.
        pub unsafe fn $fn<M: Exported>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *mut $cty,
        ) -> fmi2Status {
            // SAFETY: forwarded contract.
            unsafe {
                call::<M>(c, $cname, MASK_GET, |inst| {
                    let vrs = in_slice(vr, nvr, "vr")?;
                    let out = out_slice(value, nvr, "value")?;
                    inst.get_values(vrs, out, $base, None, $conv)
                })
            }
        }
    };
}

getter!(
    get_real,
    "fmi2GetReal",
    fmi2Real,
    BaseType::Real,
    |v| match v {
        Val::R(x) => x,
        _ => f64::NAN,
    }
);
getter!(
    get_integer,
    "fmi2GetInteger",
    fmi2Integer,
    BaseType::Integer,
    |v| match v {
        Val::I(x) => x,
        _ => 0,
    }
);
getter!(
    get_boolean,
    "fmi2GetBoolean",
    fmi2Boolean,
    BaseType::Boolean,
    |v| match v {
        Val::B(true) => FMI2_TRUE,
        _ => FMI2_FALSE,
    }
);

macro_rules! setter {
    ($fn:ident, $cname:literal, $cty:ty, $base:expr, $conv:expr) => {
        /// # Safety
        /// `vr` and `value` must be NULL or valid for `nvr` elements.
        pub unsafe fn $fn<M: Exported>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *const $cty,
        ) -> fmi2Status {
            // SAFETY: forwarded contract.
            unsafe {
                call::<M>(c, $cname, MASK_SET, |inst| {
                    let vrs = in_slice(vr, nvr, "vr")?;
                    let vals = in_slice(value, nvr, "value")?;
                    inst.set_values(vrs, vals, $base, $conv)
                })
            }
        }
    };
}

setter!(set_real, "fmi2SetReal", fmi2Real, BaseType::Real, |x| Ok(
    Val::R(x)
));
setter!(
    set_integer,
    "fmi2SetInteger",
    fmi2Integer,
    BaseType::Integer,
    |x| Ok(Val::I(x))
);
setter!(
    set_boolean,
    "fmi2SetBoolean",
    fmi2Boolean,
    BaseType::Boolean,
    |x| match x {
        FMI2_TRUE => Ok(Val::B(true)),
        FMI2_FALSE => Ok(Val::B(false)),
        other => Err(format!("{other} is neither fmi2True (1) nor fmi2False (0)")),
    }
);

/// `fmi2GetString`: these FMUs have no String variables, so any value reference is refused
/// (with the reason: unknown, or of another type).
///
/// # Safety
/// `vr` and `value` must be NULL or valid for `nvr` elements.
pub unsafe fn get_string<M: Exported>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2GetString", MASK_GET, |inst| {
            let vrs = in_slice(vr, nvr, "vr")?;
            out_slice(value, nvr, "value")?;
            for &r in vrs {
                inst.var(r, BaseType::String)?;
            }
            OK
        })
    }
}

/// `fmi2SetString`: see [`get_string`].
///
/// # Safety
/// `vr` and `value` must be NULL or valid for `nvr` elements.
pub unsafe fn set_string<M: Exported>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2SetString", MASK_SET, |inst| {
            let vrs = in_slice(vr, nvr, "vr")?;
            in_slice(value, nvr, "value")?;
            for &r in vrs {
                inst.var(r, BaseType::String)?;
            }
            OK
        })
    }
}

/// # Safety
/// `state` must be NULL or a valid pointer to an `fmi2FMUstate`.
pub unsafe fn get_fmu_state<M: Exported>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { get_fmu_state_as::<M>("fmi2GetFMUstate", c, state) }
}

/// The body of `fmi2GetFMUstate` and its FMI 3.0 twin, named `fname` in the log.
///
/// # Safety
/// As the FMI 2.0 function.
pub(crate) unsafe fn get_fmu_state_as<M: Exported>(
    fname: &str,
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, fname, MASK_FMU_STATE, |inst| {
            non_null(state, "FMUstate")?;
            let cur = *state;
            if !cur.is_null() && inst.owns(cur).is_none() {
                return Err(Failure::error(format!(
                    "*FMUstate = {cur:p} is neither NULL nor a state of this instance"
                )));
            }
            let model = inst.model.clone();
            let part = inst.part();
            inst.store(state, model, part);
            OK
        })
    }
}

/// # Safety
/// As [`call`]; `state` is checked against this instance's states.
pub unsafe fn set_fmu_state<M: Exported>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { set_fmu_state_as::<M>("fmi2SetFMUstate", c, state) }
}

/// The body of `fmi2SetFMUstate` and its FMI 3.0 twin, named `fname` in the log.
///
/// # Safety
/// As the FMI 2.0 function.
pub(crate) unsafe fn set_fmu_state_as<M: Exported>(
    fname: &str,
    c: fmi2Component,
    state: fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, fname, MASK_FMU_STATE, |inst| {
            non_null(state, "FMUstate")?;
            let s = inst.saved(state)?;
            let (model, part) = (s.model.clone(), s.part);
            inst.restore_part(&part)?;
            inst.model = model;
            OK
        })
    }
}

/// # Safety
/// `state` must be NULL or a valid pointer to an `fmi2FMUstate`.
pub unsafe fn free_fmu_state<M: Exported>(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { free_fmu_state_as::<M>("fmi2FreeFMUstate", c, state) }
}

/// The body of `fmi2FreeFMUstate` and its FMI 3.0 twin, named `fname` in the log.
///
/// # Safety
/// As the FMI 2.0 function.
pub(crate) unsafe fn free_fmu_state_as<M: Exported>(
    fname: &str,
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, fname, MASK_FMU_STATE, |inst| {
            non_null(state, "FMUstate")?;
            let cur = *state;
            if cur.is_null() {
                return OK;
            }
            let i = inst.owns(cur).ok_or_else(|| {
                Failure::error(format!(
                    "*FMUstate = {cur:p} is not a state of this instance (freed twice?)"
                ))
            })?;
            let p = inst.saved.swap_remove(i);
            drop(Box::from_raw(p));
            *state = std::ptr::null_mut();
            OK
        })
    }
}

/// # Safety
/// `size` must be NULL or valid.
pub unsafe fn serialized_fmu_state_size<M: Exported>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { serialized_fmu_state_size_as::<M>("fmi2SerializedFMUstateSize", c, state, size) }
}

/// The body of `fmi2SerializedFMUstateSize` and its FMI 3.0 twin, named `fname` in the log.
///
/// # Safety
/// As the FMI 2.0 function.
pub(crate) unsafe fn serialized_fmu_state_size_as<M: Exported>(
    fname: &str,
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, fname, MASK_FMU_STATE, |inst| {
            non_null(size, "size")?;
            let s = inst.saved(state)?;
            *size = inst.serialize(s).len();
            OK
        })
    }
}

/// # Safety
/// `bytes` must be NULL or valid for `size` bytes.
pub unsafe fn serialize_fmu_state<M: Exported>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        serialize_fmu_state_as::<M>("fmi2SerializeFMUstate", c, state, bytes as *mut u8, size)
    }
}

/// The body of `fmi2SerializeFMUstate` and its FMI 3.0 twin, named `fname` in the log.
///
/// # Safety
/// As the FMI 2.0 function.
pub(crate) unsafe fn serialize_fmu_state_as<M: Exported>(
    fname: &str,
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut u8,
    size: usize,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, fname, MASK_FMU_STATE, |inst| {
            non_null(bytes, "serializedState")?;
            let s = inst.saved(state)?;
            let data = inst.serialize(s);
            if size < data.len() {
                return Err(Failure::error(format!(
                    "size {size} is smaller than the serialized state ({} bytes, see fmi2SerializedFMUstateSize)",
                    data.len()
                )));
            }
            std::ptr::copy_nonoverlapping(data.as_ptr(), bytes, data.len());
            OK
        })
    }
}

/// # Safety
/// `bytes` must be NULL or valid for `size` bytes; `state` NULL or valid.
pub unsafe fn de_serialize_fmu_state<M: Exported>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        de_serialize_fmu_state_as::<M>(
            "fmi2DeSerializeFMUstate",
            c,
            bytes as *const u8,
            size,
            state,
        )
    }
}

/// The body of `fmi2DeSerializeFMUstate` and its FMI 3.0 twin, named `fname` in the log.
///
/// # Safety
/// As the FMI 2.0 function.
pub(crate) unsafe fn de_serialize_fmu_state_as<M: Exported>(
    fname: &str,
    c: fmi2Component,
    bytes: *const u8,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, fname, MASK_FMU_STATE, |inst| {
            non_null(state, "FMUstate")?;
            non_null(bytes, "serializedState")?;
            let data = std::slice::from_raw_parts(bytes, size);
            let (part, payload) = unframe(inst.table.guid(), data)?;
            // Only what fmi2GetFMUstate could have saved: a state in which it is allowed
            // (FMI 2.0 §4.2.4, not fatal), finite times, a valid status.
            match FmiState::from_byte(part.fmi_state) {
                Some(st) if MASK_FMU_STATE & st.bit() != 0 => {}
                Some(st) => {
                    return Err(Failure::error(format!(
                        "rejected state bytes: FMI state {} cannot have been saved",
                        st.name()
                    )))
                }
                None => {
                    return Err(Failure::error(format!(
                        "rejected state bytes: invalid FMI state byte {}",
                        part.fmi_state
                    )))
                }
            }
            if fmi2Status::from_raw(i32::from(part.last_step_status)).is_none() {
                return Err(Failure::error(
                    "rejected state bytes: invalid instance part",
                ));
            }
            for (what, t) in [
                ("time", part.time),
                ("start time", part.start_time),
                ("stop time", part.stop_time.unwrap_or(0.0)),
            ] {
                if !t.is_finite() {
                    return Err(Failure::error(format!(
                        "rejected state bytes: the {what} {t} is not finite"
                    )));
                }
            }
            let mut model = M::default();
            let mut r = StateReader::new(payload);
            model.read_state(&mut r)?;
            r.finish()?;
            // A non-NULL *FMUstate that is ours is overwritten; anything else gets a new state.
            if inst.owns(*state).is_none() {
                *state = std::ptr::null_mut();
            }
            inst.store(state, model, part);
            OK
        })
    }
}

/// # Safety
/// `c` must be NULL or a live component of this model.
pub unsafe fn get_directional_derivative<M: Exported>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(
            c,
            "fmi2GetDirectionalDerivative",
            MASK_GET_DIRECTIONAL_DERIVATIVE,
            |_| {
                Err(Failure::error(
                    "not supported by this FMU (providesDirectionalDerivative=\"false\")",
                ))
            },
        )
    }
}

/// # Safety
/// `c` must be NULL or a live component of this model.
pub unsafe fn set_real_input_derivatives<M: Exported>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(
            c,
            "fmi2SetRealInputDerivatives",
            MASK_SET_REAL_INPUT_DERIVATIVES,
            |_| {
                Err(Failure::error(
                    "not supported by this FMU (canInterpolateInputs=\"false\")",
                ))
            },
        )
    }
}

/// # Safety
/// `c` must be NULL or a live component of this model.
pub unsafe fn get_real_output_derivatives<M: Exported>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(
            c,
            "fmi2GetRealOutputDerivatives",
            MASK_GET_REAL_OUTPUT_DERIVATIVES,
            |_| {
                Err(Failure::error(
                    "not supported by this FMU (maxOutputDerivativeOrder=\"0\")",
                ))
            },
        )
    }
}

/// How a step that the model accepted ended.
enum Stepped {
    /// The FMU reached `tc + h`.
    Completed,
    /// The model ended the simulation at the FMU's time (now in `[tc, tc + h]`).
    Terminated(String),
}

impl<M: Exported> Instance<M> {
    /// The body of `fmi2DoStep` and `fmi3DoStep`: the argument checks, then the model's step.
    fn step(&mut self, tc: f64, h: f64) -> Result<Stepped, Failure> {
        if !tc.is_finite() || !h.is_finite() {
            return Err(Failure::error(format!(
                "currentCommunicationPoint {tc} and communicationStepSize {h} must be finite"
            )));
        }
        if h <= 0.0 {
            return Err(Failure::error(format!(
                "communicationStepSize {h} must be > 0"
            )));
        }
        if !self.time.is_finite() {
            return Err(Failure::error(format!(
                "the FMU time {} is not finite (a restored FMU state?): set a valid state first",
                self.time
            )));
        }
        let tol = self.model.time_tolerance();
        // Both times are finite here, so the difference is never NaN.
        if (tc - self.time).abs() > tol {
            return Err(Failure::error(format!(
                "currentCommunicationPoint {tc:?} is not the FMU time {:?} (difference {:e}, allowed {tol:e} s)",
                self.time,
                tc - self.time
            )));
        }
        if tc + h <= tc {
            return Err(Failure::error(format!(
                "communicationStepSize {h:e} is below the resolution of the time {tc:?} (tc + h == tc)"
            )));
        }
        if let Some(stop) = self.stop_time {
            if tc + h > stop + tol {
                return Err(Failure::error(format!(
                    "the step to {:?} passes stopTime {stop:?}",
                    tc + h
                )));
            }
        }
        self.model.check_step(tc, h).map_err(Failure::error)?;
        self.terminated = false;
        match self.model.do_step(tc, h) {
            Ok(()) => {
                self.time = tc + h;
                self.dirty = true;
                self.last_step_status = fmi2Status::fmi2OK;
                Ok(Stepped::Completed)
            }
            // FMI 2.0 §4.2.2/§4.2.3 and FMI 3.0 §4.2.1: the FMU ends the simulation (fmi2Discard
            // with fmi2Terminated, or terminateSimulation of fmi3DoStep) and says how far it got.
            Err(ModelError::Terminate { time, message }) => {
                self.dirty = true;
                if !(time >= tc - tol && time <= tc + h + tol) {
                    let fail = Failure::model(
                        ModelError::Error(format!(
                            "the model ended the simulation at t = {time:?}, outside the step [{tc:?}, {:?}]",
                            tc + h
                        )),
                        FmiState::Error,
                    );
                    self.last_step_status = fail.status;
                    return Err(fail);
                }
                self.time = time.clamp(tc, tc + h);
                self.terminated = true;
                self.last_step_status = fmi2Status::fmi2Discard;
                // Either API: no further step; fmi2Terminate / fmi3Terminate, the getters, a
                // restored state or a reset lead on.
                self.state = FmiState::StepFailed;
                Ok(Stepped::Terminated(message))
            }
            Err(e) => {
                let fail = Failure::model(e, FmiState::Error);
                self.last_step_status = fail.status;
                self.dirty = true;
                Err(fail)
            }
        }
    }
}

/// # Safety
/// `c` must be NULL or a live component of this model.
pub unsafe fn do_step<M: Exported>(
    c: fmi2Component,
    tc: fmi2Real,
    h: fmi2Real,
    _no_set_prior: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2DoStep", MASK_DO_STEP, |inst| {
            match inst.step(tc, h)? {
                Stepped::Completed => OK,
                Stepped::Terminated(message) => Err(Failure {
                    status: fmi2Status::fmi2Discard,
                    message: format!(
                        "the model ends the simulation at t = {:?} (fmi2Terminated): {message}",
                        inst.time
                    ),
                    enter: Some(FmiState::StepFailed),
                }),
            }
        })
    }
}

/// # Safety
/// `c` must be NULL or a live component of this model.
pub unsafe fn cancel_step<M: Exported>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2CancelStep", !0, |inst| {
            Err(Failure::error(format!(
                "not allowed in state {}: fmi2DoStep runs synchronously (canRunAsynchronuously=\"false\"), so no step is ever in progress",
                inst.state.name()
            )))
        })
    }
}

fn kind_name(k: fmi2StatusKind) -> &'static str {
    match k {
        fmi2StatusKind::fmi2DoStepStatus => "fmi2DoStepStatus",
        fmi2StatusKind::fmi2PendingStatus => "fmi2PendingStatus",
        fmi2StatusKind::fmi2LastSuccessfulTime => "fmi2LastSuccessfulTime",
        fmi2StatusKind::fmi2Terminated => "fmi2Terminated",
        _ => "an invalid fmi2StatusKind",
    }
}

/// FMI 2.0.3 §2.1.3 / §4.2.3: "fmi2Discard is returned also if the slave is not able to
/// return the required status information"; the instance stays in its state.
fn no_kind(fname: &str, k: fmi2StatusKind) -> Failure {
    Failure {
        status: fmi2Status::fmi2Discard,
        message: format!(
            "status kind {} is not available through {fname} (no asynchronous steps here)",
            kind_name(k)
        ),
        enter: None,
    }
}

/// # Safety
/// `value` must be NULL or valid.
pub unsafe fn get_status<M: Exported>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2GetStatus", MASK_GET_STATUS, |inst| {
            non_null(value, "value")?;
            match kind {
                fmi2StatusKind::fmi2DoStepStatus => {
                    *value = inst.last_step_status;
                    OK
                }
                k => Err(no_kind("fmi2GetStatus", k)),
            }
        })
    }
}

/// # Safety
/// `value` must be NULL or valid.
pub unsafe fn get_real_status<M: Exported>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2GetRealStatus", MASK_GET_STATUS, |inst| {
            non_null(value, "value")?;
            match kind {
                fmi2StatusKind::fmi2LastSuccessfulTime => {
                    *value = inst.time;
                    OK
                }
                k => Err(no_kind("fmi2GetRealStatus", k)),
            }
        })
    }
}

/// # Safety
/// `value` must be NULL or valid.
pub unsafe fn get_integer_status<M: Exported>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2GetIntegerStatus", MASK_GET_STATUS, |_| {
            non_null(value, "value")?;
            Err(no_kind("fmi2GetIntegerStatus", kind))
        })
    }
}

/// # Safety
/// `value` must be NULL or valid.
pub unsafe fn get_boolean_status<M: Exported>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2GetBooleanStatus", MASK_GET_STATUS, |inst| {
            non_null(value, "value")?;
            match kind {
                // FMI 2.0 §4.2.3: true if the slave wants to end the simulation (its last
                // fmi2DoStep returned fmi2Discard through ModelError::Terminate).
                fmi2StatusKind::fmi2Terminated => {
                    *value = if inst.terminated {
                        FMI2_TRUE
                    } else {
                        FMI2_FALSE
                    };
                    OK
                }
                k => Err(no_kind("fmi2GetBooleanStatus", k)),
            }
        })
    }
}

/// # Safety
/// `value` must be NULL or valid.
pub unsafe fn get_string_status<M: Exported>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        call::<M>(c, "fmi2GetStringStatus", MASK_GET_STATUS, |_| {
            non_null(value, "value")?;
            Err(no_kind("fmi2GetStringStatus", kind))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::table::ModelInfo;
    use std::sync::OnceLock;

    #[derive(Default, Clone)]
    struct Tiny {
        x: f64,
    }

    impl CoSimModel for Tiny {
        fn info() -> ModelInfo {
            ModelInfo {
                model_name: "Tiny".into(),
                model_identifier: "Tiny".into(),
                description: String::new(),
                author: String::new(),
                version: "0".into(),
                license: String::new(),
                default_experiment: Default::default(),
                variable_step: true,
            }
        }
        fn variables(t: &mut TableBuilder<Self>) {
            t.real("x", "state").output().get(|m| m.x);
        }
        fn do_step(&mut self, _t: f64, h: f64) -> Result<(), ModelError> {
            self.x += h;
            Ok(())
        }
        fn write_state(&self, w: &mut StateWriter) {
            w.f64(self.x);
        }
        fn read_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
            self.x = r.f64()?;
            Ok(())
        }
    }

    impl Exported for Tiny {
        fn table() -> Result<&'static VariableTable<Self>, &'static TableError> {
            static T: OnceLock<Result<VariableTable<Tiny>, TableError>> = OnceLock::new();
            T.get_or_init(build_table::<Tiny>).as_ref()
        }
    }

    #[test]
    fn the_magic_word_is_at_offset_0() {
        assert_eq!(std::mem::offset_of!(Instance<Tiny>, magic), 0);
    }

    #[test]
    fn a_foreign_16_byte_block_is_refused_reading_its_first_word_only() {
        // Valgrind reported reads 4 KB past such a block when the magic was not first.
        let block: Box<[u8; 16]> = Box::new([0x4e; 16]);
        let c = Box::into_raw(block);
        // SAFETY: `c` points to 16 readable bytes that do not start with the magic word, which
        // is what the contract of `instance` asks of a foreign pointer.
        let status = unsafe { do_step::<Tiny>(c as fmi2Component, 0.0, 1e-3, FMI2_TRUE) };
        assert_eq!(status, fmi2Status::fmi2Error);
        // An unaligned foreign pointer too.
        // SAFETY: one byte into the 16-byte block, still inside it.
        let odd = unsafe { (c as *mut u8).add(1) };
        // SAFETY: `odd` points to 15 readable bytes, 8 of which are read, not the magic word.
        assert!(unsafe { instance::<Tiny>(odd as fmi2Component) }.is_none());
        // SAFETY: `c` came from Box::into_raw above and is freed once.
        drop(unsafe { Box::from_raw(c) });
    }
}
