//! A safe co-simulation instance of an imported FMU.

use super::library::{Api, Functions, Functions3, Library};
use super::logger::{nsa_fmi2_logger, nsa_fmi3_log_message, LogRecord, LogSink};
use super::{Fmu, ImportError};
use crate::description::{BaseType, ModelDescription};
use crate::types::*;
use crate::types3::{FMI3_FALSE, FMI3_TRUE};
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

/// The longest Binary value [`Instance::get_binary`] copies out of an FMU: 64 MiB.
pub const MAX_BINARY_BYTES: usize = 64 << 20;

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
    fns: Fns,
    /// FMI 3.0: the experiment of [`Self::setup_experiment`], passed to
    /// fmi3EnterInitializationMode (which takes what FMI 2.0 splits over two calls).
    experiment: Cell<(Option<f64>, f64, Option<f64>)>,
    /// FMI 3.0: `terminateSimulation` and `lastSuccessfulTime` of the last fmi3DoStep (what
    /// FMI 2.0 asks fmi2GetBooleanStatus / fmi2GetRealStatus for).
    last_step: Cell<(bool, f64)>,
    /// Keeps the binary loaded (and its unpack directory alive) as long as the instance.
    _lib: Arc<Library>,
    desc: Arc<ModelDescription>,
    fmu_path: PathBuf,
    name: String,
    _cname: CString,
    sink: Box<LogSink>,
    _callbacks: Option<Box<fmi2CallbackFunctions>>,
    _not_sync: PhantomData<Cell<()>>,
}

// SAFETY: the component pointer is only used through `&self` methods of this non-`Sync` type,
// so at most one thread calls into the instance at a time; the sink is behind a Mutex.
unsafe impl Send for Instance {}

/// The function table an instance calls, by FMI version (copied from its [`Library`]).
#[derive(Clone, Copy)]
enum Fns {
    V2(Functions),
    V3(Functions3),
}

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
        let uri = CString::new(fmu.resource_location())
            .map_err(|_| usage("the resource path contains a NUL byte".into()))?;
        let sink = Box::new(LogSink::new(opts.log_to_stderr, opts.log_capacity).named(name));
        let env = &*sink as *const LogSink as *mut c_void;
        let lib = fmu.library().clone();
        let (fns, comp, callbacks) = match lib.api() {
            Api::Fmi2(raw) => {
                let callbacks = Box::new(fmi2CallbackFunctions {
                    logger: Some(nsa_fmi2_logger),
                    allocateMemory: Some(calloc),
                    freeMemory: Some(free),
                    stepFinished: None,
                    componentEnvironment: env,
                });
                // SAFETY: all pointers are valid NUL-terminated strings / a callback struct
                // that outlive the instance (owned by it, boxed so they do not move).
                let comp = unsafe {
                    (raw.fmi2Instantiate)(
                        cname.as_ptr(),
                        fmi2Type::fmi2CoSimulation,
                        guid.as_ptr(),
                        uri.as_ptr(),
                        &*callbacks,
                        opts.visible as fmi2Boolean,
                        opts.logging_on as fmi2Boolean,
                    )
                };
                (Fns::V2(*raw.functions()), comp, Some(callbacks))
            }
            Api::Fmi3(raw) => {
                // SAFETY: the strings are NUL-terminated and owned by the instance; the
                // environment is the boxed sink, which outlives the instance; no event mode,
                // no early return, no intermediate update (FMI 3.0 §4.3.1).
                let comp = unsafe {
                    (raw.fmi3InstantiateCoSimulation)(
                        cname.as_ptr(),
                        guid.as_ptr(),
                        uri.as_ptr(),
                        opts.visible as u8,
                        opts.logging_on as u8,
                        FMI3_FALSE,
                        FMI3_FALSE,
                        std::ptr::null(),
                        0,
                        env,
                        Some(nsa_fmi3_log_message),
                        None,
                    )
                };
                (Fns::V3(*raw.functions()), comp, None)
            }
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
            fns,
            experiment: Cell::new((None, 0.0, None)),
            last_step: Cell::new((false, 0.0)),
            _lib: lib,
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

    /// Whether the FMU is an FMI 3.0 one.
    pub fn is_fmi3(&self) -> bool {
        matches!(self.fns, Fns::V3(_))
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

    /// `fmi2SetDebugLogging` / `fmi3SetDebugLogging` for all categories (`categories` empty)
    /// or the given ones.
    pub fn set_debug_logging(&self, on: bool, categories: &[&str]) -> Result<(), ImportError> {
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).map_err(|_| self.usage("category contains NUL")))
            .collect::<Result<_, _>>()?;
        let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        let list = if ptrs.is_empty() {
            std::ptr::null()
        } else {
            ptrs.as_ptr()
        };
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `list` holds `ptrs.len()`
        // NUL-terminated strings owned by `owned`, alive across the call (or NULL for none).
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2SetDebugLogging",
                    (t.fmi2SetDebugLogging)(self.comp, on as fmi2Boolean, ptrs.len(), list),
                ),
                Fns::V3(t) => (
                    "fmi3SetDebugLogging",
                    (t.fmi3SetDebugLogging)(self.comp, on as u8, ptrs.len(), list),
                ),
            }
        };
        self.check(f, s).map(|_| ())
    }

    /// `fmi2SetupExperiment`; for FMI 3.0 the experiment is kept and passed to
    /// `fmi3EnterInitializationMode` by [`Self::enter_initialization_mode`].
    pub fn setup_experiment(
        &self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), ImportError> {
        let t = match &self.fns {
            Fns::V2(t) => t,
            Fns::V3(_) => {
                self.experiment.set((tolerance, start_time, stop_time));
                return Ok(());
            }
        };
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); only scalars are passed.
        let s = unsafe {
            (t.fmi2SetupExperiment)(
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

    /// `fmi2EnterInitializationMode`, or `fmi3EnterInitializationMode` with the experiment of
    /// [`Self::setup_experiment`] (tolerance, start and stop time).
    pub fn enter_initialization_mode(&self) -> Result<(), ImportError> {
        let (tol, start, stop) = self.experiment.get();
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); only scalars are passed.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2EnterInitializationMode",
                    (t.fmi2EnterInitializationMode)(self.comp),
                ),
                Fns::V3(t) => (
                    "fmi3EnterInitializationMode",
                    (t.fmi3EnterInitializationMode)(
                        self.comp,
                        tol.is_some() as u8,
                        tol.unwrap_or(0.0),
                        start,
                        stop.is_some() as u8,
                        stop.unwrap_or(0.0),
                    ),
                ),
            }
        };
        self.check(f, s).map(|_| ())
    }

    /// A call without arguments beyond the instance: `fmi2X` or `fmi3X` by version.
    fn call0(
        &self,
        v2: (
            &'static str,
            fn(&Functions) -> unsafe extern "C" fn(fmi2Component) -> fmi2Status,
        ),
        v3: (
            &'static str,
            fn(&Functions3) -> unsafe extern "C" fn(fmi2Component) -> fmi2Status,
        ),
    ) -> Result<(), ImportError> {
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); the function takes only the instance.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (v2.0, (v2.1)(t)(self.comp)),
                Fns::V3(t) => (v3.0, (v3.1)(t)(self.comp)),
            }
        };
        self.check(f, s).map(|_| ())
    }

    /// `fmi2ExitInitializationMode` / `fmi3ExitInitializationMode`.
    pub fn exit_initialization_mode(&self) -> Result<(), ImportError> {
        self.call0(
            ("fmi2ExitInitializationMode", |t| {
                t.fmi2ExitInitializationMode
            }),
            ("fmi3ExitInitializationMode", |t| {
                t.fmi3ExitInitializationMode
            }),
        )
    }

    /// `fmi2Terminate` / `fmi3Terminate`.
    pub fn terminate(&self) -> Result<(), ImportError> {
        self.call0(
            ("fmi2Terminate", |t| t.fmi2Terminate),
            ("fmi3Terminate", |t| t.fmi3Terminate),
        )
    }

    /// `fmi2Reset` / `fmi3Reset`.
    pub fn reset(&self) -> Result<(), ImportError> {
        self.call0(
            ("fmi2Reset", |t| t.fmi2Reset),
            ("fmi3Reset", |t| t.fmi3Reset),
        )
    }

    /// `fmi2GetReal` / `fmi3GetFloat64` into `out` (same length as `vrs`).
    #[inline]
    pub fn get_real(&self, vrs: &[u32], out: &mut [f64]) -> Result<(), ImportError> {
        self.same_len("fmi2GetReal", vrs.len(), out.len())?;
        let n = vrs.len();
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `vrs` and `out` are valid for `n`
        // elements (same_len checked it), `out` writable; scalars: nValues = n.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2GetReal",
                    (t.fmi2GetReal)(self.comp, vrs.as_ptr(), n, out.as_mut_ptr()),
                ),
                Fns::V3(t) => (
                    "fmi3GetFloat64",
                    (t.fmi3GetFloat64)(self.comp, vrs.as_ptr(), n, out.as_mut_ptr(), n),
                ),
            }
        };
        self.check(f, s).map(|_| ())
    }

    /// `fmi2SetReal` / `fmi3SetFloat64`.
    #[inline]
    pub fn set_real(&self, vrs: &[u32], values: &[f64]) -> Result<(), ImportError> {
        self.same_len("fmi2SetReal", vrs.len(), values.len())?;
        let n = vrs.len();
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `vrs` and `values` are valid for `n`
        // elements (same_len checked it); scalars: nValues = n.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2SetReal",
                    (t.fmi2SetReal)(self.comp, vrs.as_ptr(), n, values.as_ptr()),
                ),
                Fns::V3(t) => (
                    "fmi3SetFloat64",
                    (t.fmi3SetFloat64)(self.comp, vrs.as_ptr(), n, values.as_ptr(), n),
                ),
            }
        };
        self.check(f, s).map(|_| ())
    }

    /// `fmi2GetInteger` / `fmi3GetInt32`.
    #[inline]
    pub fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> Result<(), ImportError> {
        self.same_len("fmi2GetInteger", vrs.len(), out.len())?;
        let n = vrs.len();
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `vrs` and `out` are valid for `n`
        // elements (same_len checked it), `out` writable; scalars: nValues = n.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2GetInteger",
                    (t.fmi2GetInteger)(self.comp, vrs.as_ptr(), n, out.as_mut_ptr()),
                ),
                Fns::V3(t) => (
                    "fmi3GetInt32",
                    (t.fmi3GetInt32)(self.comp, vrs.as_ptr(), n, out.as_mut_ptr(), n),
                ),
            }
        };
        self.check(f, s).map(|_| ())
    }

    /// `fmi2SetInteger` / `fmi3SetInt32`.
    #[inline]
    pub fn set_integer(&self, vrs: &[u32], values: &[i32]) -> Result<(), ImportError> {
        self.same_len("fmi2SetInteger", vrs.len(), values.len())?;
        let n = vrs.len();
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `vrs` and `values` are valid for `n`
        // elements (same_len checked it); scalars: nValues = n.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2SetInteger",
                    (t.fmi2SetInteger)(self.comp, vrs.as_ptr(), n, values.as_ptr()),
                ),
                Fns::V3(t) => (
                    "fmi3SetInt32",
                    (t.fmi3SetInt32)(self.comp, vrs.as_ptr(), n, values.as_ptr(), n),
                ),
            }
        };
        self.check(f, s).map(|_| ())
    }

    /// `fmi2GetBoolean` in FMI 2.0's C representation (0 = false); for FMI 3.0,
    /// `fmi3GetBoolean` (a one-byte C `bool`), each byte checked to be 0 or 1.
    #[inline]
    pub fn get_boolean(&self, vrs: &[u32], out: &mut [fmi2Boolean]) -> Result<(), ImportError> {
        self.same_len("fmi2GetBoolean", vrs.len(), out.len())?;
        let n = vrs.len();
        let t = match &self.fns {
            Fns::V2(t) => {
                // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop;
                // `&self` and !Sync keep one caller at a time); `vrs` and `out` are valid for
                // `n` elements (same_len checked it), `out` writable.
                let s = unsafe { (t.fmi2GetBoolean)(self.comp, vrs.as_ptr(), n, out.as_mut_ptr()) };
                return self.check("fmi2GetBoolean", s).map(|_| ());
            }
            Fns::V3(t) => t,
        };
        let mut bytes = vec![FMI3_FALSE; n];
        // SAFETY: as above, with `bytes` writable for `n` one-byte booleans.
        let s = unsafe { (t.fmi3GetBoolean)(self.comp, vrs.as_ptr(), n, bytes.as_mut_ptr(), n) };
        self.check("fmi3GetBoolean", s)?;
        for (o, b) in out.iter_mut().zip(&bytes) {
            *o = match *b {
                FMI3_FALSE => FMI2_FALSE,
                FMI3_TRUE => FMI2_TRUE,
                other => {
                    return Err(self.usage(format!(
                        "fmi3GetBoolean returned the byte {other}, which is no C bool"
                    )))
                }
            };
        }
        Ok(())
    }

    /// `fmi2SetBoolean` in FMI 2.0's C representation (0 = false); for FMI 3.0,
    /// `fmi3SetBoolean` with each value as a one-byte C `bool`.
    #[inline]
    pub fn set_boolean(&self, vrs: &[u32], values: &[fmi2Boolean]) -> Result<(), ImportError> {
        self.same_len("fmi2SetBoolean", vrs.len(), values.len())?;
        let n = vrs.len();
        let bytes: Vec<u8> = values.iter().map(|&v| (v != 0) as u8).collect();
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `vrs`, `values` and `bytes` are valid
        // for `n` elements (same_len checked it).
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2SetBoolean",
                    (t.fmi2SetBoolean)(self.comp, vrs.as_ptr(), n, values.as_ptr()),
                ),
                Fns::V3(t) => (
                    "fmi3SetBoolean",
                    (t.fmi3SetBoolean)(self.comp, vrs.as_ptr(), n, bytes.as_ptr(), n),
                ),
            }
        };
        self.check(f, s).map(|_| ())
    }

    fn v3(&self, what: &str) -> Result<&Functions3, ImportError> {
        match &self.fns {
            Fns::V3(t) => Ok(t),
            Fns::V2(_) => Err(self.usage(format!(
                "{what} is an FMI 3.0 type; this FMU is an FMI 2.0 one"
            ))),
        }
    }

    /// `fmi2GetString` / `fmi3GetString` (copied out: the FMU's buffers are only valid until
    /// its next call).
    pub fn get_string(&self, vrs: &[u32]) -> Result<Vec<String>, ImportError> {
        let n = vrs.len();
        let mut ptrs: Vec<fmi2String> = vec![std::ptr::null(); n];
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `vrs` and `ptrs` have `n` elements,
        // `ptrs` writable; scalars: nValues = n.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2GetString",
                    (t.fmi2GetString)(self.comp, vrs.as_ptr(), n, ptrs.as_mut_ptr()),
                ),
                Fns::V3(t) => (
                    "fmi3GetString",
                    (t.fmi3GetString)(self.comp, vrs.as_ptr(), n, ptrs.as_mut_ptr(), n),
                ),
            }
        };
        self.check(f, s)?;
        Ok(ptrs
            .iter()
            .map(|&p| {
                if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: `p` is a non-null string the FMU returned from its GetString,
                    // valid until its next call into this instance (FMI 2.0 §2.1.7, FMI 3.0
                    // §2.2.6.2), which cannot come before this copy.
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                }
            })
            .collect())
    }

    /// `fmi2SetString` / `fmi3SetString`.
    pub fn set_string(&self, vrs: &[u32], values: &[&str]) -> Result<(), ImportError> {
        self.same_len("SetString", vrs.len(), values.len())?;
        let owned: Vec<CString> = values
            .iter()
            .map(|v| CString::new(*v).map_err(|_| self.usage("string value contains NUL")))
            .collect::<Result<_, _>>()?;
        let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        let n = vrs.len();
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `vrs` and `ptrs` have the same length
        // (same_len checked it), each a NUL-terminated string owned by `owned`, alive across
        // the call.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2SetString",
                    (t.fmi2SetString)(self.comp, vrs.as_ptr(), n, ptrs.as_ptr()),
                ),
                Fns::V3(t) => (
                    "fmi3SetString",
                    (t.fmi3SetString)(self.comp, vrs.as_ptr(), n, ptrs.as_ptr(), n),
                ),
            }
        };
        self.check(f, s).map(|_| ())
    }

    /// `fmi3GetFloat32` (FMI 3.0 only).
    pub fn get_float32(&self, vrs: &[u32], out: &mut [f32]) -> Result<(), ImportError> {
        self.same_len("fmi3GetFloat32", vrs.len(), out.len())?;
        let t = self.v3("Float32")?;
        let n = vrs.len();
        // SAFETY: `self.comp` is live (from fmi3InstantiateCoSimulation, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `vrs` and `out` are valid for `n`
        // elements (same_len checked it), `out` writable; scalars: nValues = n.
        let s = unsafe { (t.fmi3GetFloat32)(self.comp, vrs.as_ptr(), n, out.as_mut_ptr(), n) };
        self.check("fmi3GetFloat32", s).map(|_| ())
    }

    /// `fmi3SetFloat32` (FMI 3.0 only).
    pub fn set_float32(&self, vrs: &[u32], values: &[f32]) -> Result<(), ImportError> {
        self.same_len("fmi3SetFloat32", vrs.len(), values.len())?;
        let t = self.v3("Float32")?;
        let n = vrs.len();
        // SAFETY: as in get_float32, `values` readable for `n` elements.
        let s = unsafe { (t.fmi3SetFloat32)(self.comp, vrs.as_ptr(), n, values.as_ptr(), n) };
        self.check("fmi3SetFloat32", s).map(|_| ())
    }

    /// The integer variables `vrs` of the C type `ty` into `out`, widened to `i128` (which
    /// holds every integer type exactly): `ty` is Integer (`fmi2GetInteger`, or FMI 3.0's
    /// `fmi3GetInt32`), or one of FMI 3.0's Int8, UInt8, Int16, UInt16, UInt32, Int64 (an FMI
    /// 3.0 Enumeration's C type), UInt64, each read with the getter of its own name.
    pub fn get_int(&self, ty: BaseType, vrs: &[u32], out: &mut [i128]) -> Result<(), ImportError> {
        self.same_len("GetInt", vrs.len(), out.len())?;
        if ty == BaseType::Integer {
            let mut buf = vec![0i32; vrs.len()];
            self.get_integer(vrs, &mut buf)?;
            for (o, v) in out.iter_mut().zip(&buf) {
                *o = *v as i128;
            }
            return Ok(());
        }
        let t = self.v3(ty.as_str())?;
        let n = vrs.len();
        macro_rules! get {
            ($f:ident, $c:ty) => {{
                let mut buf: Vec<$c> = vec![0; n];
                // SAFETY: `self.comp` is live (from fmi3InstantiateCoSimulation, freed only
                // in Drop; `&self` and !Sync keep one caller at a time); `vrs` and `buf` are
                // valid for `n` elements, `buf` writable; scalars: nValues = n.
                let s = unsafe { (t.$f)(self.comp, vrs.as_ptr(), n, buf.as_mut_ptr(), n) };
                self.check(stringify!($f), s)?;
                for (o, v) in out.iter_mut().zip(&buf) {
                    *o = *v as i128;
                }
                Ok(())
            }};
        }
        match ty {
            BaseType::Int8 => get!(fmi3GetInt8, i8),
            BaseType::UInt8 => get!(fmi3GetUInt8, u8),
            BaseType::Int16 => get!(fmi3GetInt16, i16),
            BaseType::UInt16 => get!(fmi3GetUInt16, u16),
            BaseType::UInt32 => get!(fmi3GetUInt32, u32),
            BaseType::Int64 => get!(fmi3GetInt64, i64),
            BaseType::UInt64 => get!(fmi3GetUInt64, u64),
            other => Err(self.usage(format!("get_int: {} is no integer C type", other.as_str()))),
        }
    }

    /// Sets the integer variables `vrs` of the C type `ty` (see [`Self::get_int`]); a value
    /// outside the range of `ty` is refused, naming it, before anything is called.
    pub fn set_int(&self, ty: BaseType, vrs: &[u32], values: &[i128]) -> Result<(), ImportError> {
        self.same_len("SetInt", vrs.len(), values.len())?;
        let (lo, hi) = ty
            .int_range()
            .ok_or_else(|| self.usage(format!("set_int: {} is no integer C type", ty.as_str())))?;
        if let Some((vr, v)) = vrs
            .iter()
            .zip(values)
            .find(|(_, v)| !(lo..=hi).contains(*v))
        {
            return Err(self.usage(format!(
                "value {v} for value reference {vr} is outside the range of {} ({lo}..={hi})",
                ty.as_str()
            )));
        }
        if ty == BaseType::Integer {
            let buf: Vec<i32> = values.iter().map(|&v| v as i32).collect();
            return self.set_integer(vrs, &buf);
        }
        let t = self.v3(ty.as_str())?;
        let n = vrs.len();
        macro_rules! set {
            ($f:ident, $c:ty) => {{
                // In range (checked above), so the cast is exact.
                let buf: Vec<$c> = values.iter().map(|&v| v as $c).collect();
                // SAFETY: `self.comp` is live (as in get_int); `vrs` and `buf` are valid for
                // `n` elements; scalars: nValues = n.
                let s = unsafe { (t.$f)(self.comp, vrs.as_ptr(), n, buf.as_ptr(), n) };
                self.check(stringify!($f), s).map(|_| ())
            }};
        }
        match ty {
            BaseType::Int8 => set!(fmi3SetInt8, i8),
            BaseType::UInt8 => set!(fmi3SetUInt8, u8),
            BaseType::Int16 => set!(fmi3SetInt16, i16),
            BaseType::UInt16 => set!(fmi3SetUInt16, u16),
            BaseType::UInt32 => set!(fmi3SetUInt32, u32),
            BaseType::Int64 => set!(fmi3SetInt64, i64),
            BaseType::UInt64 => set!(fmi3SetUInt64, u64),
            other => Err(self.usage(format!("set_int: {} is no integer C type", other.as_str()))),
        }
    }

    /// `fmi3GetBinary` (FMI 3.0 only), copied out (the FMU's buffers are valid until its next
    /// call); a value longer than `MAX_BINARY_BYTES` (64 MiB) is refused.
    pub fn get_binary(&self, vrs: &[u32]) -> Result<Vec<Vec<u8>>, ImportError> {
        let t = self.v3("Binary")?;
        let n = vrs.len();
        let mut sizes = vec![0usize; n];
        let mut ptrs: Vec<*const u8> = vec![std::ptr::null(); n];
        // SAFETY: `self.comp` is live (from fmi3InstantiateCoSimulation, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `vrs`, `sizes` and `ptrs` have `n`
        // elements, the latter two writable; scalars: nValues = n.
        let s = unsafe {
            (t.fmi3GetBinary)(
                self.comp,
                vrs.as_ptr(),
                n,
                sizes.as_mut_ptr(),
                ptrs.as_mut_ptr(),
                n,
            )
        };
        self.check("fmi3GetBinary", s)?;
        let mut out = Vec::with_capacity(n);
        for ((vr, &size), &p) in vrs.iter().zip(&sizes).zip(&ptrs) {
            if size > MAX_BINARY_BYTES {
                return Err(self.usage(format!(
                    "fmi3GetBinary: value reference {vr} has {size} bytes, more than {MAX_BINARY_BYTES}"
                )));
            }
            if size == 0 {
                out.push(Vec::new());
            } else if p.is_null() {
                return Err(self.usage(format!(
                    "fmi3GetBinary: value reference {vr} has {size} bytes at NULL"
                )));
            } else {
                // SAFETY: the FMU returned `size` bytes at the non-null `p`, valid until its
                // next call into this instance (FMI 3.0 §2.2.6.2), which cannot come before
                // this copy.
                out.push(unsafe { std::slice::from_raw_parts(p, size) }.to_vec());
            }
        }
        Ok(out)
    }

    /// `fmi3SetBinary` (FMI 3.0 only).
    pub fn set_binary(&self, vrs: &[u32], values: &[&[u8]]) -> Result<(), ImportError> {
        self.same_len("fmi3SetBinary", vrs.len(), values.len())?;
        let t = self.v3("Binary")?;
        let n = vrs.len();
        let sizes: Vec<usize> = values.iter().map(|v| v.len()).collect();
        let ptrs: Vec<*const u8> = values.iter().map(|v| v.as_ptr()).collect();
        // SAFETY: `self.comp` is live (as in get_binary); `vrs`, `sizes` and `ptrs` have `n`
        // elements, each pointer readable for its size (borrowed from `values` across the
        // call); scalars: nValues = n.
        let s = unsafe {
            (t.fmi3SetBinary)(self.comp, vrs.as_ptr(), n, sizes.as_ptr(), ptrs.as_ptr(), n)
        };
        self.check("fmi3SetBinary", s).map(|_| ())
    }

    /// `fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint)`, or `fmi3DoStep`, whose outputs
    /// map to the same status: `earlyReturn` (the step ended before `t + h`) or
    /// `terminateSimulation` (the FMU ends the simulation, also with `fmi3OK`) is
    /// [`StepStatus::Discard`], with `lastSuccessfulTime` and `terminateSimulation` kept for
    /// [`Self::last_successful_time`] and [`Self::terminated_status`].
    #[inline]
    pub fn do_step(
        &self,
        current_communication_point: f64,
        step_size: f64,
        no_set_fmu_state_prior: bool,
    ) -> Result<StepStatus, ImportError> {
        let t3 = match &self.fns {
            Fns::V2(t) => {
                // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop;
                // `&self` and !Sync keep one caller at a time); only scalars are passed.
                let s = unsafe {
                    (t.fmi2DoStep)(
                        self.comp,
                        current_communication_point,
                        step_size,
                        no_set_fmu_state_prior as fmi2Boolean,
                    )
                };
                return match s {
                    fmi2Status::fmi2OK => Ok(StepStatus::Ok),
                    fmi2Status::fmi2Warning => Ok(StepStatus::Warning),
                    fmi2Status::fmi2Discard => Ok(StepStatus::Discard),
                    fmi2Status::fmi2Pending => Ok(StepStatus::Pending),
                    _ => Err(self.call_error("fmi2DoStep", s)),
                };
            }
            Fns::V3(t) => t,
        };
        let (mut event, mut terminate, mut early) = (FMI3_FALSE, FMI3_FALSE, FMI3_FALSE);
        let mut last = current_communication_point;
        // SAFETY: `self.comp` is live (from fmi3InstantiateCoSimulation, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); the four out-pointers are writable
        // locals of the right types.
        let s = unsafe {
            (t3.fmi3DoStep)(
                self.comp,
                current_communication_point,
                step_size,
                no_set_fmu_state_prior as u8,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        let flag = |b: u8, name: &str| match b {
            FMI3_FALSE => Ok(false),
            FMI3_TRUE => Ok(true),
            other => Err(self.usage(format!(
                "fmi3DoStep set {name} to the byte {other}, which is no C bool"
            ))),
        };
        let (terminate, early) = (
            flag(terminate, "terminateSimulation")?,
            flag(early, "earlyReturn")?,
        );
        self.last_step.set((terminate, last));
        // An FMU that asks to end the simulation has ended its step (at lastSuccessfulTime,
        // FMI 3.0 §4.2.1) whatever the status says: no further fmi3DoStep may follow, as after
        // FMI 2.0's fmi2Discard with fmi2Terminated.
        let ended = early || terminate;
        match s {
            fmi2Status::fmi2OK | fmi2Status::fmi2Warning if ended => Ok(StepStatus::Discard),
            fmi2Status::fmi2OK => Ok(StepStatus::Ok),
            fmi2Status::fmi2Warning => Ok(StepStatus::Warning),
            fmi2Status::fmi2Discard => Ok(StepStatus::Discard),
            _ => Err(self.call_error("fmi3DoStep", s)),
        }
    }

    /// How far the last discarded step got: `fmi2GetRealStatus(fmi2LastSuccessfulTime)`, or
    /// the `lastSuccessfulTime` of the last `fmi3DoStep`.
    pub fn last_successful_time(&self) -> Result<f64, ImportError> {
        let t = match &self.fns {
            Fns::V2(t) => t,
            Fns::V3(_) => return Ok(self.last_step.get().1),
        };
        let mut time = 0.0;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `time` is a writable f64 on the stack.
        let s = unsafe {
            (t.fmi2GetRealStatus)(self.comp, fmi2StatusKind::fmi2LastSuccessfulTime, &mut time)
        };
        self.check("fmi2GetRealStatus", s).map(|_| time)
    }

    /// Whether the FMU wants the simulation to end: `fmi2GetBooleanStatus(fmi2Terminated)`, or
    /// the `terminateSimulation` of the last `fmi3DoStep`.
    pub fn terminated_status(&self) -> Result<bool, ImportError> {
        let t = match &self.fns {
            Fns::V2(t) => t,
            Fns::V3(_) => return Ok(self.last_step.get().0),
        };
        let mut b: fmi2Boolean = 0;
        // SAFETY: `self.comp` is live (from fmi2Instantiate, freed only in Drop; `&self` and
        // !Sync keep one caller at a time); `b` is a writable fmi2Boolean on the stack.
        let s =
            unsafe { (t.fmi2GetBooleanStatus)(self.comp, fmi2StatusKind::fmi2Terminated, &mut b) };
        self.check("fmi2GetBooleanStatus", s).map(|_| b != 0)
    }

    fn cs_flag(&self, f: impl Fn(&crate::description::CoSimulation) -> bool) -> bool {
        self.desc.co_simulation.as_ref().is_some_and(f)
    }

    /// Whether the FMU declares `canGetAndSetFMUstate`.
    pub fn can_get_and_set_state(&self) -> bool {
        self.cs_flag(|c| c.can_get_and_set_fmu_state)
    }

    /// `fmi2GetFMUstate` / `fmi3GetFMUState` into `ptr` (NULL asks for a new state).
    fn get_state_into(&self, ptr: &mut fmi2FMUstate) -> Result<(), ImportError> {
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `ptr` is a writable in/out pointer:
        // NULL or a state of this instance handed back for reuse (FMI 2.0 §2.1.8, FMI 3.0
        // §2.3.8).
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => ("fmi2GetFMUstate", (t.fmi2GetFMUstate)(self.comp, ptr)),
                Fns::V3(t) => ("fmi3GetFMUState", (t.fmi3GetFMUState)(self.comp, ptr)),
            }
        };
        self.check(f, s).map(|_| ())
    }

    /// `fmi2GetFMUstate` / `fmi3GetFMUState`: a new saved state, freed when dropped.
    pub fn get_state(&self) -> Result<FmuState<'_>, ImportError> {
        if !self.can_get_and_set_state() {
            return Err(self.usage("the FMU does not declare canGetAndSetFMUstate"));
        }
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        self.get_state_into(&mut ptr)?;
        if ptr.is_null() {
            return Err(self.usage("GetFMUstate returned OK but no state"));
        }
        Ok(FmuState { inst: self, ptr })
    }

    /// `fmi2GetFMUstate` / `fmi3GetFMUState` into an existing handle (the FMU may reuse its
    /// memory).
    pub fn update_state(&self, state: &mut FmuState<'_>) -> Result<(), ImportError> {
        self.owns(state)?;
        self.get_state_into(&mut state.ptr)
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

    /// `fmi2SetFMUstate` / `fmi3SetFMUState`: roll back to a saved state of this instance.
    pub fn set_state(&self, state: &FmuState<'_>) -> Result<(), ImportError> {
        self.owns(state)?;
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `state.ptr` is a state of this
        // instance (owns checked it).
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => ("fmi2SetFMUstate", (t.fmi2SetFMUstate)(self.comp, state.ptr)),
                Fns::V3(t) => ("fmi3SetFMUState", (t.fmi3SetFMUState)(self.comp, state.ptr)),
            }
        };
        self.check(f, s).map(|_| ())
    }

    /// `SerializedFMUstateSize` + `SerializeFMUstate` of FMI 2.0 or 3.0.
    pub fn serialize_state(&self, state: &FmuState<'_>) -> Result<Vec<u8>, ImportError> {
        self.owns(state)?;
        if !self.cs_flag(|c| c.can_serialize_fmu_state) {
            return Err(self.usage("the FMU does not declare canSerializeFMUstate"));
        }
        let mut size = 0usize;
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `state.ptr` is a state of this
        // instance (owns checked it); `size` is writable.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2SerializedFMUstateSize",
                    (t.fmi2SerializedFMUstateSize)(self.comp, state.ptr, &mut size),
                ),
                Fns::V3(t) => (
                    "fmi3SerializedFMUStateSize",
                    (t.fmi3SerializedFMUStateSize)(self.comp, state.ptr, &mut size),
                ),
            }
        };
        self.check(f, s)?;
        let mut buf = vec![0u8; size];
        // SAFETY: as above; `buf` is writable for `size` bytes.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2SerializeFMUstate",
                    (t.fmi2SerializeFMUstate)(
                        self.comp,
                        state.ptr,
                        buf.as_mut_ptr() as *mut fmi2Byte,
                        size,
                    ),
                ),
                Fns::V3(t) => (
                    "fmi3SerializeFMUState",
                    (t.fmi3SerializeFMUState)(self.comp, state.ptr, buf.as_mut_ptr(), size),
                ),
            }
        };
        self.check(f, s)?;
        Ok(buf)
    }

    /// `fmi2DeSerializeFMUstate` / `fmi3DeserializeFMUState`: a new state handle from
    /// serialized bytes.
    pub fn deserialize_state(&self, bytes: &[u8]) -> Result<FmuState<'_>, ImportError> {
        if !self.cs_flag(|c| c.can_serialize_fmu_state) {
            return Err(self.usage("the FMU does not declare canSerializeFMUstate"));
        }
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: `self.comp` is live (from the instantiate function, freed only in Drop;
        // `&self` and !Sync keep one caller at a time); `bytes` is readable for `bytes.len()`
        // bytes; `ptr` is a writable out-pointer.
        let (f, s) = unsafe {
            match &self.fns {
                Fns::V2(t) => (
                    "fmi2DeSerializeFMUstate",
                    (t.fmi2DeSerializeFMUstate)(
                        self.comp,
                        bytes.as_ptr() as *const fmi2Byte,
                        bytes.len(),
                        &mut ptr,
                    ),
                ),
                Fns::V3(t) => (
                    "fmi3DeserializeFMUState",
                    (t.fmi3DeserializeFMUState)(self.comp, bytes.as_ptr(), bytes.len(), &mut ptr),
                ),
            }
        };
        self.check(f, s)?;
        if ptr.is_null() {
            return Err(self.usage("DeserializeFMUstate returned OK but no state"));
        }
        Ok(FmuState { inst: self, ptr })
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: `comp` came from the instantiate function and is freed exactly once; every
        // FmuState borrows the instance, so none outlives it. The sink and callbacks are
        // dropped after.
        unsafe {
            match &self.fns {
                Fns::V2(t) => (t.fmi2FreeInstance)(self.comp),
                Fns::V3(t) => (t.fmi3FreeInstance)(self.comp),
            }
        };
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
                match &self.inst.fns {
                    Fns::V2(t) => (t.fmi2FreeFMUstate)(self.inst.comp, &mut self.ptr),
                    Fns::V3(t) => (t.fmi3FreeFMUState)(self.inst.comp, &mut self.ptr),
                }
            };
            if s > fmi2Status::fmi2Warning {
                eprintln!(
                    "warning: instance '{}': FreeFMUstate returned {}",
                    self.inst.name,
                    s.name()
                );
            }
        }
    }
}
