//! A safe co-simulation instance of an imported FMU.

use super::library::Library;
use super::logger::{nsa_fmi2_logger, LogRecord, LogSink};
use super::{Fmu, ImportError};
use crate::description::ModelDescription;
use crate::types::*;
use std::cell::Cell;
use std::ffi::{CStr, CString};
use std::marker::PhantomData;
use std::os::raw::c_void;
use std::path::PathBuf;
use std::sync::Arc;

extern "C" {
    fn calloc(nobj: usize, size: usize) -> *mut c_void;
    fn free(obj: *mut c_void);
}

/// How an instance is created.
#[derive(Debug, Clone)]
pub struct InstanceOptions {
    /// `loggingOn` of fmi2Instantiate.
    pub logging_on: bool,
    /// Echo every FMU message to stderr as well as keeping it in the sink.
    pub log_to_stderr: bool,
    /// How many messages the sink keeps (oldest dropped first).
    pub log_capacity: usize,
    /// `visible` of fmi2Instantiate.
    pub visible: bool,
}

impl Default for InstanceOptions {
    fn default() -> Self {
        Self {
            logging_on: false,
            log_to_stderr: false,
            log_capacity: 256,
            visible: false,
        }
    }
}

/// What a `fmi2DoStep` that did not fail returned. `fmi2Error` and `fmi2Fatal` are
/// [`ImportError::Call`] errors instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStatus {
    Ok,
    Warning,
    /// The FMU could not complete the step; `fmi2GetRealStatus(fmi2LastSuccessfulTime)` says
    /// how far it got ([`Instance::last_successful_time`]).
    Discard,
    /// Asynchronous step still running (only for FMUs that can run asynchronously).
    Pending,
}

/// One co-simulation instance. `Send` (it may be moved to another thread, as FMI 2.0 allows
/// for one instance used by one thread at a time) but not `Sync`. The shared library and the
/// unpacked directory stay alive as long as any instance does (`Arc<Library>`); `Drop` frees
/// the instance (`fmi2FreeInstance`).
pub struct Instance {
    comp: fmi2Component,
    lib: Arc<Library>,
    desc: Arc<ModelDescription>,
    fmu_path: PathBuf,
    name: String,
    _cname: CString,
    sink: Box<LogSink>,
    _callbacks: Box<fmi2CallbackFunctions>,
    _not_sync: PhantomData<Cell<()>>,
}

// SAFETY: the component pointer is only used through `&self` methods of this non-`Sync` type,
// so at most one thread calls into the instance at a time; the sink is behind a Mutex.
unsafe impl Send for Instance {}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.name)
            .field("fmu", &self.fmu_path)
            .finish()
    }
}

impl Instance {
    pub(crate) fn new(fmu: &Fmu, name: &str, opts: &InstanceOptions) -> Result<Self, ImportError> {
        let usage = |m: String| ImportError::Usage {
            instance: name.to_string(),
            message: m,
        };
        let cname = CString::new(name).map_err(|_| usage("name contains a NUL byte".into()))?;
        let desc = fmu.description_arc();
        let guid = CString::new(desc.guid.as_str())
            .map_err(|_| usage("the GUID contains a NUL byte".into()))?;
        let uri = CString::new(fmu.resource_uri())
            .map_err(|_| usage("the resource path contains a NUL byte".into()))?;
        let sink = Box::new(LogSink::new(opts.log_to_stderr, opts.log_capacity));
        let env = &*sink as *const LogSink as *mut c_void;
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(nsa_fmi2_logger),
            allocateMemory: Some(calloc),
            freeMemory: Some(free),
            stepFinished: None,
            componentEnvironment: env,
        });
        let lib = fmu.library().clone();
        // SAFETY: all pointers are valid NUL-terminated strings / a callback struct that
        // outlive the instance (owned by it, boxed so they do not move).
        let comp = unsafe {
            (lib.functions().fmi2Instantiate)(
                cname.as_ptr(),
                fmi2Type::fmi2CoSimulation,
                guid.as_ptr(),
                uri.as_ptr(),
                &*callbacks,
                opts.visible as fmi2Boolean,
                opts.logging_on as fmi2Boolean,
            )
        };
        if comp.is_null() {
            return Err(ImportError::Instantiate {
                instance: name.to_string(),
                path: fmu.path().to_path_buf(),
                log: sink.take(),
            });
        }
        Ok(Self {
            comp,
            lib,
            desc,
            fmu_path: fmu.path().to_path_buf(),
            name: name.to_string(),
            _cname: cname,
            sink,
            _callbacks: callbacks,
            _not_sync: PhantomData,
        })
    }

    /// The instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The model description of the FMU.
    pub fn description(&self) -> &ModelDescription {
        &self.desc
    }

    /// The FMU file this instance comes from.
    pub fn fmu_path(&self) -> &std::path::Path {
        &self.fmu_path
    }

    /// The messages logged so far (copy).
    pub fn log(&self) -> Vec<LogRecord> {
        self.sink.records()
    }

    /// Takes the messages logged so far.
    pub fn take_log(&self) -> Vec<LogRecord> {
        self.sink.take()
    }

    fn fns(&self) -> &super::library::Functions {
        self.lib.functions()
    }

    #[inline]
    fn check(&self, function: &'static str, s: fmi2Status) -> Result<fmi2Status, ImportError> {
        match s {
            fmi2Status::fmi2OK | fmi2Status::fmi2Warning => Ok(s),
            _ => Err(self.call_error(function, s)),
        }
    }

    #[cold]
    fn call_error(&self, function: &'static str, status: fmi2Status) -> ImportError {
        ImportError::Call {
            instance: self.name.clone(),
            function,
            status,
            log: self.sink.take(),
        }
    }

    fn usage(&self, message: impl Into<String>) -> ImportError {
        ImportError::Usage {
            instance: self.name.clone(),
            message: message.into(),
        }
    }

    fn same_len(&self, f: &str, a: usize, b: usize) -> Result<(), ImportError> {
        if a == b {
            Ok(())
        } else {
            Err(self.usage(format!("{f}: {a} value references but {b} values")))
        }
    }

    /// `fmi2SetDebugLogging` for all categories (`categories` empty) or the given ones.
    pub fn set_debug_logging(&self, on: bool, categories: &[&str]) -> Result<(), ImportError> {
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).map_err(|_| self.usage("category contains NUL")))
            .collect::<Result<_, _>>()?;
        let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `ptrs` holds `ptrs.len()` NUL-terminated strings
        // owned by `owned`, alive across the call (or NULL for none, FMI 2.0 §2.1.5).
        let s = unsafe {
            (self.fns().fmi2SetDebugLogging)(
                self.comp,
                on as fmi2Boolean,
                ptrs.len(),
                if ptrs.is_empty() {
                    std::ptr::null()
                } else {
                    ptrs.as_ptr()
                },
            )
        };
        self.check("fmi2SetDebugLogging", s).map(|_| ())
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(
        &self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), ImportError> {
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); only scalars are passed.
        let s = unsafe {
            (self.fns().fmi2SetupExperiment)(
                self.comp,
                tolerance.is_some() as fmi2Boolean,
                tolerance.unwrap_or(0.0),
                start_time,
                stop_time.is_some() as fmi2Boolean,
                stop_time.unwrap_or(0.0),
            )
        };
        self.check("fmi2SetupExperiment", s).map(|_| ())
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&self) -> Result<(), ImportError> {
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time).
        let s = unsafe { (self.fns().fmi2EnterInitializationMode)(self.comp) };
        self.check("fmi2EnterInitializationMode", s).map(|_| ())
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&self) -> Result<(), ImportError> {
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time).
        let s = unsafe { (self.fns().fmi2ExitInitializationMode)(self.comp) };
        self.check("fmi2ExitInitializationMode", s).map(|_| ())
    }

    /// `fmi2Terminate`.
    pub fn terminate(&self) -> Result<(), ImportError> {
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time).
        let s = unsafe { (self.fns().fmi2Terminate)(self.comp) };
        self.check("fmi2Terminate", s).map(|_| ())
    }

    /// `fmi2Reset`.
    pub fn reset(&self) -> Result<(), ImportError> {
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time).
        let s = unsafe { (self.fns().fmi2Reset)(self.comp) };
        self.check("fmi2Reset", s).map(|_| ())
    }

    /// `fmi2GetReal` into `out` (same length as `vrs`).
    #[inline]
    pub fn get_real(&self, vrs: &[u32], out: &mut [f64]) -> Result<(), ImportError> {
        self.same_len("fmi2GetReal", vrs.len(), out.len())?;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `vrs` and `out` are valid for `vrs.len()` elements
        // (same_len checked it), `out` writable.
        let s = unsafe {
            (self.fns().fmi2GetReal)(self.comp, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetReal", s).map(|_| ())
    }

    /// `fmi2SetReal`.
    #[inline]
    pub fn set_real(&self, vrs: &[u32], values: &[f64]) -> Result<(), ImportError> {
        self.same_len("fmi2SetReal", vrs.len(), values.len())?;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `vrs` and `values` are valid for `vrs.len()`
        // elements (same_len checked it).
        let s = unsafe {
            (self.fns().fmi2SetReal)(self.comp, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetReal", s).map(|_| ())
    }

    /// `fmi2GetInteger`.
    #[inline]
    pub fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> Result<(), ImportError> {
        self.same_len("fmi2GetInteger", vrs.len(), out.len())?;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `vrs` and `out` are valid for `vrs.len()` elements
        // (same_len checked it), `out` writable.
        let s = unsafe {
            (self.fns().fmi2GetInteger)(self.comp, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetInteger", s).map(|_| ())
    }

    /// `fmi2SetInteger`.
    #[inline]
    pub fn set_integer(&self, vrs: &[u32], values: &[i32]) -> Result<(), ImportError> {
        self.same_len("fmi2SetInteger", vrs.len(), values.len())?;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `vrs` and `values` are valid for `vrs.len()`
        // elements (same_len checked it).
        let s = unsafe {
            (self.fns().fmi2SetInteger)(self.comp, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetInteger", s).map(|_| ())
    }

    /// `fmi2GetBoolean` in the C representation (0 = false).
    #[inline]
    pub fn get_boolean(&self, vrs: &[u32], out: &mut [fmi2Boolean]) -> Result<(), ImportError> {
        self.same_len("fmi2GetBoolean", vrs.len(), out.len())?;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `vrs` and `out` are valid for `vrs.len()` elements
        // (same_len checked it), `out` writable.
        let s = unsafe {
            (self.fns().fmi2GetBoolean)(self.comp, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetBoolean", s).map(|_| ())
    }

    /// `fmi2SetBoolean` in the C representation (0 = false).
    #[inline]
    pub fn set_boolean(&self, vrs: &[u32], values: &[fmi2Boolean]) -> Result<(), ImportError> {
        self.same_len("fmi2SetBoolean", vrs.len(), values.len())?;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `vrs` and `values` are valid for `vrs.len()`
        // elements (same_len checked it).
        let s = unsafe {
            (self.fns().fmi2SetBoolean)(self.comp, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetBoolean", s).map(|_| ())
    }

    /// `fmi2GetString` (copied out: the FMU's buffers are only valid until its next call).
    pub fn get_string(&self, vrs: &[u32]) -> Result<Vec<String>, ImportError> {
        let mut ptrs: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `vrs` and `ptrs` have `vrs.len()` elements, `ptrs`
        // writable.
        let s = unsafe {
            (self.fns().fmi2GetString)(self.comp, vrs.as_ptr(), vrs.len(), ptrs.as_mut_ptr())
        };
        self.check("fmi2GetString", s)?;
        Ok(ptrs
            .iter()
            .map(|&p| {
                if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: `p` is a non-null string the FMU returned from fmi2GetString,
                    // valid until its next call into this instance (FMI 2.0 §2.1.7), which
                    // cannot come before this copy.
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                }
            })
            .collect())
    }

    /// `fmi2SetString`.
    pub fn set_string(&self, vrs: &[u32], values: &[&str]) -> Result<(), ImportError> {
        self.same_len("fmi2SetString", vrs.len(), values.len())?;
        let owned: Vec<CString> = values
            .iter()
            .map(|v| CString::new(*v).map_err(|_| self.usage("string value contains NUL")))
            .collect::<Result<_, _>>()?;
        let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `vrs` and `ptrs` have the same length (same_len
        // checked it), each a NUL-terminated string owned by `owned`, alive across the call.
        let s = unsafe {
            (self.fns().fmi2SetString)(self.comp, vrs.as_ptr(), vrs.len(), ptrs.as_ptr())
        };
        self.check("fmi2SetString", s).map(|_| ())
    }

    /// `fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint)`.
    #[inline]
    pub fn do_step(
        &self,
        current_communication_point: f64,
        step_size: f64,
        no_set_fmu_state_prior: bool,
    ) -> Result<StepStatus, ImportError> {
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); only scalars are passed.
        let s = unsafe {
            (self.fns().fmi2DoStep)(
                self.comp,
                current_communication_point,
                step_size,
                no_set_fmu_state_prior as fmi2Boolean,
            )
        };
        match s {
            fmi2Status::fmi2OK => Ok(StepStatus::Ok),
            fmi2Status::fmi2Warning => Ok(StepStatus::Warning),
            fmi2Status::fmi2Discard => Ok(StepStatus::Discard),
            fmi2Status::fmi2Pending => Ok(StepStatus::Pending),
            _ => Err(self.call_error("fmi2DoStep", s)),
        }
    }

    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`, after a discarded step.
    pub fn last_successful_time(&self) -> Result<f64, ImportError> {
        let mut t = 0.0;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `t` is a writable f64 on the stack.
        let s = unsafe {
            (self.fns().fmi2GetRealStatus)(
                self.comp,
                fmi2StatusKind::fmi2LastSuccessfulTime,
                &mut t,
            )
        };
        self.check("fmi2GetRealStatus", s).map(|_| t)
    }

    /// `fmi2GetBooleanStatus(fmi2Terminated)`: whether the FMU wants the simulation to end.
    pub fn terminated_status(&self) -> Result<bool, ImportError> {
        let mut b: fmi2Boolean = 0;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `b` is a writable fmi2Boolean on the stack.
        let s = unsafe {
            (self.fns().fmi2GetBooleanStatus)(self.comp, fmi2StatusKind::fmi2Terminated, &mut b)
        };
        self.check("fmi2GetBooleanStatus", s).map(|_| b != 0)
    }

    fn cs_flag(&self, f: impl Fn(&crate::description::CoSimulation) -> bool) -> bool {
        self.desc.co_simulation.as_ref().is_some_and(f)
    }

    /// Whether the FMU declares `canGetAndSetFMUstate`.
    pub fn can_get_and_set_state(&self) -> bool {
        self.cs_flag(|c| c.can_get_and_set_fmu_state)
    }

    /// `fmi2GetFMUstate`: a new saved state, freed (`fmi2FreeFMUstate`) when dropped.
    pub fn get_state(&self) -> Result<FmuState<'_>, ImportError> {
        if !self.can_get_and_set_state() {
            return Err(self.usage("the FMU does not declare canGetAndSetFMUstate"));
        }
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `ptr` is a writable out-pointer (NULL asks the FMU
        // for a new state, FMI 2.0 §2.1.8).
        let s = unsafe { (self.fns().fmi2GetFMUstate)(self.comp, &mut ptr) };
        self.check("fmi2GetFMUstate", s)?;
        if ptr.is_null() {
            return Err(self.usage("fmi2GetFMUstate returned OK but no state"));
        }
        Ok(FmuState { inst: self, ptr })
    }

    /// `fmi2GetFMUstate` into an existing handle (the FMU may reuse its memory).
    pub fn update_state(&self, state: &mut FmuState<'_>) -> Result<(), ImportError> {
        self.owns(state)?;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `state.ptr` is a state of this instance (owns
        // checked it), handed back for reuse (FMI 2.0 §2.1.8).
        let s = unsafe { (self.fns().fmi2GetFMUstate)(self.comp, &mut state.ptr) };
        self.check("fmi2GetFMUstate", s).map(|_| ())
    }

    fn owns(&self, state: &FmuState<'_>) -> Result<(), ImportError> {
        if std::ptr::eq(state.inst, self) {
            Ok(())
        } else {
            Err(self.usage(format!(
                "the FMU state belongs to instance '{}'",
                state.inst.name
            )))
        }
    }

    /// `fmi2SetFMUstate`: roll back to a saved state of this instance.
    pub fn set_state(&self, state: &FmuState<'_>) -> Result<(), ImportError> {
        self.owns(state)?;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `state.ptr` is a state of this instance (owns
        // checked it).
        let s = unsafe { (self.fns().fmi2SetFMUstate)(self.comp, state.ptr) };
        self.check("fmi2SetFMUstate", s).map(|_| ())
    }

    /// `fmi2SerializedFMUstateSize` + `fmi2SerializeFMUstate`.
    pub fn serialize_state(&self, state: &FmuState<'_>) -> Result<Vec<u8>, ImportError> {
        self.owns(state)?;
        if !self.cs_flag(|c| c.can_serialize_fmu_state) {
            return Err(self.usage("the FMU does not declare canSerializeFMUstate"));
        }
        let mut size = 0usize;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `state.ptr` is a state of this instance (owns
        // checked it); `size` is writable.
        let s = unsafe { (self.fns().fmi2SerializedFMUstateSize)(self.comp, state.ptr, &mut size) };
        self.check("fmi2SerializedFMUstateSize", s)?;
        let mut buf = vec![0u8; size];
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `state.ptr` is a state of this instance (owns
        // checked it); `buf` is writable for `size` bytes.
        let s = unsafe {
            (self.fns().fmi2SerializeFMUstate)(
                self.comp,
                state.ptr,
                buf.as_mut_ptr() as *mut fmi2Byte,
                size,
            )
        };
        self.check("fmi2SerializeFMUstate", s)?;
        Ok(buf)
    }

    /// `fmi2DeSerializeFMUstate`: a new state handle from serialized bytes.
    pub fn deserialize_state(&self, bytes: &[u8]) -> Result<FmuState<'_>, ImportError> {
        if !self.cs_flag(|c| c.can_serialize_fmu_state) {
            return Err(self.usage("the FMU does not declare canSerializeFMUstate"));
        }
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `bytes` is readable for `bytes.len()` bytes; `ptr`
        // is a writable out-pointer.
        let s = unsafe {
            (self.fns().fmi2DeSerializeFMUstate)(
                self.comp,
                bytes.as_ptr() as *const fmi2Byte,
                bytes.len(),
                &mut ptr,
            )
        };
        self.check("fmi2DeSerializeFMUstate", s)?;
        if ptr.is_null() {
            return Err(self.usage("fmi2DeSerializeFMUstate returned OK but no state"));
        }
        Ok(FmuState { inst: self, ptr })
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: `comp` came from fmi2Instantiate and is freed exactly once; every FmuState
        // borrows the instance, so none outlives it. The sink and callbacks are dropped after.
        unsafe { (self.lib.functions().fmi2FreeInstance)(self.comp) };
    }
}

/// A saved FMU state (`fmi2FMUstate`) of one instance, freed with `fmi2FreeFMUstate` on drop.
/// It borrows its instance, so it can neither outlive it nor be used with another one.
pub struct FmuState<'a> {
    inst: &'a Instance,
    ptr: fmi2FMUstate,
}

impl std::fmt::Debug for FmuState<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuState")
            .field("instance", &self.inst.name)
            .finish()
    }
}

impl Drop for FmuState<'_> {
    fn drop(&mut self) {
        if !self.ptr.is_null() {
            // SAFETY: `self.inst.comp` is live (the state borrows its instance); `self.ptr` is
            // a non-null state of it, freed once here (fmi2FreeFMUstate sets it to NULL).
            let s = unsafe {
                (self.inst.lib.functions().fmi2FreeFMUstate)(self.inst.comp, &mut self.ptr)
            };
            if s > fmi2Status::fmi2Warning {
                eprintln!(
                    "warning: instance '{}': fmi2FreeFMUstate returned {}",
                    self.inst.name,
                    s.name()
                );
            }
        }
    }
}
