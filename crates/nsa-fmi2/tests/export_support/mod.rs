//! Test-side loader for the export-layer tests: builds the fixture cdylib
//! (`nsa-fmi2-fixture-oscillator`) once, loads it with libloading and calls the C functions
//! directly. The logger records every message per instance.
//!
//! The logger is a non-variadic `extern "C"` function transmuted to the variadic
//! `fmi2CallbackLogger` type: Rust cannot define C-variadic functions on stable, and the
//! export layer always calls the logger as `(env, name, status, category, "%s", message)`, which
//! on the x86-64 System V and AArch64 Linux ABIs passes the same registers either way.

#![allow(dead_code, non_snake_case)]

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::PathBuf;
use std::process::Command;
use std::sync::{Mutex, OnceLock};

use nsa_fmi2::types::*;

/// Workspace root (two levels above this crate).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Builds the fixture (release) once per test binary and returns the path of its `.so`.
pub fn fixture_so() -> PathBuf {
    static SO: OnceLock<PathBuf> = OnceLock::new();
    SO.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .current_dir(workspace_root())
            .args(["build", "--release", "-p", "nsa-fmi2-fixture-oscillator"])
            .status()
            .expect("running cargo build for the fixture");
        assert!(status.success(), "building the fixture failed");
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| workspace_root().join("target"));
        let so = target.join("release/libnsa_fmi2_fixture_oscillator.so");
        assert!(so.exists(), "{} missing after the build", so.display());
        so
    })
    .clone()
}

/// One log message: status, category, text.
#[derive(Debug, Clone, PartialEq)]
pub struct Msg {
    pub status: fmi2Status,
    pub category: String,
    pub text: String,
}

/// The per-instance log (pointed to by `componentEnvironment`).
#[derive(Default, Debug)]
pub struct Log {
    pub msgs: Mutex<Vec<Msg>>,
}

impl Log {
    pub fn take(&self) -> Vec<Msg> {
        std::mem::take(&mut *self.msgs.lock().unwrap())
    }
    /// Asserts that some message contains `needle` (and returns the log for inspection).
    pub fn expect(&self, needle: &str) -> Vec<Msg> {
        let msgs = self.take();
        assert!(
            msgs.iter().any(|m| m.text.contains(needle)),
            "no log message contains {needle:?}; got {msgs:#?}"
        );
        msgs
    }
}

unsafe extern "C" fn record(
    env: fmi2ComponentEnvironment,
    _name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    format: fmi2String,
    arg: *const c_char,
) {
    let log = unsafe { &*(env as *const Log) };
    let fmt = unsafe { CStr::from_ptr(format) }.to_string_lossy();
    assert_eq!(fmt, "%s", "the layer must log with format \"%s\"");
    let text = unsafe { CStr::from_ptr(arg) }
        .to_string_lossy()
        .into_owned();
    let category = unsafe { CStr::from_ptr(category) }
        .to_string_lossy()
        .into_owned();
    log.msgs.lock().unwrap().push(Msg {
        status,
        category,
        text,
    });
}

type Fixed = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    *const c_char,
);

/// The recording logger as a `fmi2CallbackLogger`.
pub fn logger() -> fmi2CallbackLogger {
    let f: Fixed = record;
    // SAFETY: see the module comment (same register assignment for this call shape).
    Some(unsafe {
        std::mem::transmute::<
            Fixed,
            unsafe extern "C" fn(
                fmi2ComponentEnvironment,
                fmi2String,
                fmi2Status,
                fmi2String,
                fmi2String,
                ...
            ),
        >(f)
    })
}

macro_rules! api {
    ($($name:ident : $ty:ty),* $(,)?) => {
        /// Every FMI 2.0 CS function of the loaded library.
        pub struct Api {
            _lib: libloading::Library,
            pub xml: unsafe extern "C" fn() -> *const c_char,
            $(pub $name: $ty,)*
        }
        impl Api {
            pub fn load(path: &std::path::Path) -> Api {
                unsafe {
                    let lib = libloading::Library::new(path).expect("dlopen the fixture");
                    let xml = *lib
                        .get::<unsafe extern "C" fn() -> *const c_char>(b"nsa_fmu_model_description\0")
                        .expect("nsa_fmu_model_description");
                    $(let $name = *lib
                        .get::<$ty>(concat!(stringify!($name), "\0").as_bytes())
                        .expect(stringify!($name));)*
                    Api { _lib: lib, xml, $($name,)* }
                }
            }
        }
    };
}

api! {
    fmi2GetTypesPlatform: fmi2GetTypesPlatformTYPE,
    fmi2GetVersion: fmi2GetVersionTYPE,
    fmi2SetDebugLogging: fmi2SetDebugLoggingTYPE,
    fmi2Instantiate: fmi2InstantiateTYPE,
    fmi2FreeInstance: fmi2FreeInstanceTYPE,
    fmi2SetupExperiment: fmi2SetupExperimentTYPE,
    fmi2EnterInitializationMode: fmi2EnterInitializationModeTYPE,
    fmi2ExitInitializationMode: fmi2ExitInitializationModeTYPE,
    fmi2Terminate: fmi2TerminateTYPE,
    fmi2Reset: fmi2ResetTYPE,
    fmi2GetReal: fmi2GetRealTYPE,
    fmi2GetInteger: fmi2GetIntegerTYPE,
    fmi2GetBoolean: fmi2GetBooleanTYPE,
    fmi2GetString: fmi2GetStringTYPE,
    fmi2SetReal: fmi2SetRealTYPE,
    fmi2SetInteger: fmi2SetIntegerTYPE,
    fmi2SetBoolean: fmi2SetBooleanTYPE,
    fmi2SetString: fmi2SetStringTYPE,
    fmi2GetFMUstate: fmi2GetFMUstateTYPE,
    fmi2SetFMUstate: fmi2SetFMUstateTYPE,
    fmi2FreeFMUstate: fmi2FreeFMUstateTYPE,
    fmi2SerializedFMUstateSize: fmi2SerializedFMUstateSizeTYPE,
    fmi2SerializeFMUstate: fmi2SerializeFMUstateTYPE,
    fmi2DeSerializeFMUstate: fmi2DeSerializeFMUstateTYPE,
    fmi2GetDirectionalDerivative: fmi2GetDirectionalDerivativeTYPE,
    fmi2SetRealInputDerivatives: fmi2SetRealInputDerivativesTYPE,
    fmi2GetRealOutputDerivatives: fmi2GetRealOutputDerivativesTYPE,
    fmi2DoStep: fmi2DoStepTYPE,
    fmi2CancelStep: fmi2CancelStepTYPE,
    fmi2GetStatus: fmi2GetStatusTYPE,
    fmi2GetRealStatus: fmi2GetRealStatusTYPE,
    fmi2GetIntegerStatus: fmi2GetIntegerStatusTYPE,
    fmi2GetBooleanStatus: fmi2GetBooleanStatusTYPE,
    fmi2GetStringStatus: fmi2GetStringStatusTYPE,
}

/// The loaded fixture, shared by the tests of one binary.
pub fn api() -> &'static Api {
    static API: OnceLock<Api> = OnceLock::new();
    API.get_or_init(|| Api::load(&fixture_so()))
}

/// The fixture's XML.
pub fn xml() -> String {
    let p = unsafe { (api().xml)() };
    assert!(!p.is_null());
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// The value of attribute `attr` of the first element that contains `anchor` (a tiny
/// string scan; the XML tests parse properly).
pub fn guid() -> String {
    let x = xml();
    let i = x.find("guid=\"").expect("guid attribute") + 6;
    x[i..i + x[i..].find('"').unwrap()].to_string()
}

/// The value reference of the variable `name` from the XML.
pub fn vr(name: &str) -> fmi2ValueReference {
    let x = xml();
    let key = format!("name=\"{name}\" valueReference=\"");
    let i = x.find(&key).unwrap_or_else(|| panic!("no variable {name}")) + key.len();
    x[i..i + x[i..].find('"').unwrap()].parse().unwrap()
}

/// One instance with its own log; freed on drop.
pub struct Inst {
    pub c: fmi2Component,
    pub log: Box<Log>,
    callbacks: Box<fmi2CallbackFunctions>,
}

unsafe impl Send for Inst {}

impl std::fmt::Debug for Inst {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Inst({:p})", self.c)
    }
}

impl Inst {
    pub fn new(name: &str) -> Inst {
        Self::try_new(name, &guid(), fmi2Type::fmi2CoSimulation, true).expect("instantiate")
    }

    pub fn try_new(
        name: &str,
        guid: &str,
        ty: fmi2Type,
        with_logger: bool,
    ) -> Result<Inst, Box<Log>> {
        let log = Box::new(Log::default());
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: if with_logger { logger() } else { None },
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*log as *const Log as *mut c_void,
        });
        let name = CString::new(name).unwrap();
        let guid = CString::new(guid).unwrap();
        let c = unsafe {
            (api().fmi2Instantiate)(
                name.as_ptr(),
                ty,
                guid.as_ptr(),
                std::ptr::null(),
                &*callbacks,
                FMI2_FALSE,
                FMI2_FALSE,
            )
        };
        if c.is_null() {
            Err(log)
        } else {
            Ok(Inst { c, log, callbacks })
        }
    }

    pub fn setup(&self, t0: f64) -> fmi2Status {
        unsafe { (api().fmi2SetupExperiment)(self.c, FMI2_FALSE, 0.0, t0, FMI2_FALSE, 0.0) }
    }
    pub fn enter(&self) -> fmi2Status {
        unsafe { (api().fmi2EnterInitializationMode)(self.c) }
    }
    pub fn exit(&self) -> fmi2Status {
        unsafe { (api().fmi2ExitInitializationMode)(self.c) }
    }
    /// setup(0) + enter + exit, all OK.
    pub fn initialized(name: &str) -> Inst {
        let i = Inst::new(name);
        assert_eq!(i.setup(0.0), fmi2Status::fmi2OK);
        assert_eq!(i.enter(), fmi2Status::fmi2OK);
        assert_eq!(i.exit(), fmi2Status::fmi2OK);
        i
    }
    pub fn step(&self, t: f64, h: f64) -> fmi2Status {
        unsafe { (api().fmi2DoStep)(self.c, t, h, FMI2_TRUE) }
    }
    pub fn set_real(&self, vr: &[fmi2ValueReference], v: &[f64]) -> fmi2Status {
        assert_eq!(vr.len(), v.len());
        unsafe { (api().fmi2SetReal)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    pub fn get_real(&self, vr: &[fmi2ValueReference]) -> Result<Vec<f64>, fmi2Status> {
        let mut out = vec![0.0; vr.len()];
        let s = unsafe { (api().fmi2GetReal)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) };
        if s == fmi2Status::fmi2OK {
            Ok(out)
        } else {
            Err(s)
        }
    }
    pub fn set_integer(&self, vr: &[fmi2ValueReference], v: &[i32]) -> fmi2Status {
        unsafe { (api().fmi2SetInteger)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    pub fn set_boolean(&self, vr: &[fmi2ValueReference], v: &[i32]) -> fmi2Status {
        unsafe { (api().fmi2SetBoolean)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
}

impl Drop for Inst {
    fn drop(&mut self) {
        unsafe { (api().fmi2FreeInstance)(self.c) };
        let _ = &self.callbacks;
    }
}
