//! Test-side loader for the FMU tests: builds both FMU cdylibs once (`cargo build --release -p
//! nsa-controller-fmu -p nsa-plant-fmu`), loads them with libloading and calls their C
//! functions directly. Value references are looked up by name in each library's own XML.
//!
//! The logger is a non-variadic `extern "C"` function transmuted to the variadic
//! `fmi2CallbackLogger` type (Rust cannot define C-variadic functions on stable); the export
//! layer always calls it as `(env, name, status, category, "%s", message)`, which passes the
//! same registers either way on the x86-64 System V and AArch64 Linux ABIs.

#![allow(dead_code, non_snake_case)]

use std::collections::HashMap;
use std::ffi::{c_char, c_void, CStr, CString};
use std::path::PathBuf;
use std::process::Command;
use std::sync::{Mutex, OnceLock};

use nsa_control::{OuterLawSpec, ReachingLaw, ReferenceSpec, TsmMode};
use nsa_experiment::Experiment;
use nsa_fmi2::types::*;
use nsa_plant::PlantParams;

pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Builds both FMU libraries once per test binary; returns the release directory.
pub fn release_dir() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .current_dir(workspace_root())
            .args([
                "build",
                "--release",
                "-p",
                "nsa-controller-fmu",
                "-p",
                "nsa-plant-fmu",
            ])
            .status()
            .expect("running cargo build for the FMU crates");
        assert!(status.success(), "building the FMU crates failed");
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| workspace_root().join("target"));
        let target = if target.is_absolute() {
            target
        } else {
            workspace_root().join(target)
        };
        target.join("release")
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

/// A loaded FMU library with its XML, GUID and value references.
pub struct Lib {
    pub api: Api,
    pub xml: String,
    pub guid: String,
    vrs: HashMap<String, u32>,
}

impl Lib {
    fn load(stem: &str) -> Lib {
        let api = Api::load(&release_dir().join(format!("lib{stem}.so")));
        let p = unsafe { (api.xml)() };
        assert!(
            !p.is_null(),
            "{stem}: nsa_fmu_model_description returned NULL"
        );
        let xml = unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
        let md = nsa_fmi2::xml_read::parse_model_description(&xml).expect("own XML parses");
        let vrs = md
            .model_variables
            .iter()
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        Lib {
            api,
            guid: md.guid.clone(),
            xml,
            vrs,
        }
    }
    /// The value reference of `name` (panics with the name if unknown: a test bug).
    pub fn vr(&self, name: &str) -> u32 {
        *self
            .vrs
            .get(name)
            .unwrap_or_else(|| panic!("no variable {name}"))
    }
}

pub fn controller() -> &'static Lib {
    static L: OnceLock<Lib> = OnceLock::new();
    L.get_or_init(|| Lib::load("nsa_controller_fmu"))
}

pub fn plant() -> &'static Lib {
    static L: OnceLock<Lib> = OnceLock::new();
    L.get_or_init(|| Lib::load("nsa_plant_fmu"))
}

/// One instance with its own log; freed on drop.
pub struct Inst {
    pub lib: &'static Lib,
    pub c: fmi2Component,
    pub log: Box<Log>,
    callbacks: Box<fmi2CallbackFunctions>,
}

unsafe impl Send for Inst {}

impl Inst {
    pub fn new(lib: &'static Lib, name: &str) -> Inst {
        let log = Box::new(Log::default());
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: logger(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*log as *const Log as *mut c_void,
        });
        let n = CString::new(name).unwrap();
        let g = CString::new(lib.guid.clone()).unwrap();
        let c = unsafe {
            (lib.api.fmi2Instantiate)(
                n.as_ptr(),
                fmi2Type::fmi2CoSimulation,
                g.as_ptr(),
                std::ptr::null(),
                &*callbacks,
                FMI2_FALSE,
                FMI2_FALSE,
            )
        };
        assert!(!c.is_null(), "instantiate {name}: {:?}", log.take());
        Inst {
            lib,
            c,
            log,
            callbacks,
        }
    }
    pub fn ok(&self, s: fmi2Status, what: &str) {
        assert_eq!(s, fmi2Status::fmi2OK, "{what}: {:#?}", self.log.take());
    }
    pub fn setup(&self, t0: f64) {
        self.ok(
            unsafe {
                (self.lib.api.fmi2SetupExperiment)(self.c, FMI2_FALSE, 0.0, t0, FMI2_FALSE, 0.0)
            },
            "setup",
        );
    }
    pub fn enter(&self) {
        self.ok(
            unsafe { (self.lib.api.fmi2EnterInitializationMode)(self.c) },
            "enter",
        );
    }
    pub fn exit(&self) {
        self.ok(
            unsafe { (self.lib.api.fmi2ExitInitializationMode)(self.c) },
            "exit",
        );
    }
    pub fn step(&self, t: f64, h: f64) -> fmi2Status {
        unsafe { (self.lib.api.fmi2DoStep)(self.c, t, h, FMI2_TRUE) }
    }
    pub fn set(&self, name: &str, v: f64) {
        let vr = [self.lib.vr(name)];
        self.ok(
            unsafe { (self.lib.api.fmi2SetReal)(self.c, vr.as_ptr(), 1, [v].as_ptr()) },
            name,
        );
    }
    pub fn set_int(&self, name: &str, v: i32) {
        let vr = [self.lib.vr(name)];
        self.ok(
            unsafe { (self.lib.api.fmi2SetInteger)(self.c, vr.as_ptr(), 1, [v].as_ptr()) },
            name,
        );
    }
    pub fn set_bool(&self, name: &str, v: bool) {
        let vr = [self.lib.vr(name)];
        let x = if v { FMI2_TRUE } else { FMI2_FALSE };
        self.ok(
            unsafe { (self.lib.api.fmi2SetBoolean)(self.c, vr.as_ptr(), 1, [x].as_ptr()) },
            name,
        );
    }
    pub fn set_reals(&self, vrs: &[u32], v: &[f64]) -> fmi2Status {
        unsafe { (self.lib.api.fmi2SetReal)(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) }
    }
    pub fn get(&self, name: &str) -> f64 {
        self.get_reals(&[self.lib.vr(name)])[0]
    }
    pub fn get_reals(&self, vrs: &[u32]) -> Vec<f64> {
        let mut out = vec![0.0; vrs.len()];
        let s = unsafe {
            (self.lib.api.fmi2GetReal)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.ok(s, "get_real");
        out
    }
    pub fn vrs(&self, names: &[String]) -> Vec<u32> {
        names.iter().map(|n| self.lib.vr(n)).collect()
    }
}

impl Drop for Inst {
    fn drop(&mut self) {
        unsafe { (self.lib.api.fmi2FreeInstance)(self.c) };
        let _ = &self.callbacks;
    }
}

// ---- setting both FMUs up from an experiment file ----

/// Sets the controller FMU's parameters from an experiment and one of its controllers.
pub fn configure_controller(c: &Inst, exp: &Experiment, law: &OuterLawSpec) {
    let n = exp.n_joints();
    c.set_int(
        "configuration",
        if matches!(exp.nominal, PlantParams::SingleJoint(_)) {
            0
        } else {
            1
        },
    );
    c.set("Ts", exp.file.ts);
    match law {
        OuterLawSpec::Tsm {
            joints,
            mode,
            reaching,
        } => {
            c.set_int("law", if *mode == TsmMode::PaperLiteral { 2 } else { 0 });
            c.set_int(
                "reaching",
                if *reaching == ReachingLaw::Power {
                    1
                } else {
                    0
                },
            );
            for (j, p) in joints.iter().enumerate() {
                let k = j + 1;
                for (name, v) in [
                    ("alpha", p.alpha),
                    ("beta", p.beta),
                    ("chi", p.chi),
                    ("gamma", p.gamma),
                    ("alpha_t", p.alpha_t),
                    ("beta_t", p.beta_t),
                    ("rho", p.rho),
                    ("delta", p.delta),
                ] {
                    c.set(&format!("{name}[{k}]"), v);
                }
            }
        }
        OuterLawSpec::Pd { joints } => {
            c.set_int("law", 1);
            for (j, g) in joints.iter().enumerate() {
                c.set(&format!("kp[{}]", j + 1), g.kp);
                c.set(&format!("kd[{}]", j + 1), g.kd);
            }
        }
    }
    let f = &exp.file;
    c.set("inner_bandwidth", f.inner.bandwidth);
    c.set("inner_damping_ratio", f.inner.damping_ratio);
    c.set("deflection_rate_cutoff", f.inner.deflection_rate_cutoff_hz);
    c.set("link_velocity_cutoff", f.estimator.link_cutoff_hz);
    c.set("motor_velocity_cutoff", f.estimator.motor_cutoff_hz);
    match &f.reference {
        ReferenceSpec::JointSine {
            amplitude,
            omega,
            phase,
            offset,
        } => {
            c.set_int("reference", 0);
            for j in 0..n {
                let k = j + 1;
                c.set(&format!("ref_amplitude[{k}]"), amplitude[j]);
                c.set(&format!("ref_omega[{k}]"), omega[j]);
                c.set(
                    &format!("ref_phase[{k}]"),
                    phase.get(j).copied().unwrap_or(0.0),
                );
                c.set(
                    &format!("ref_offset[{k}]"),
                    offset.get(j).copied().unwrap_or(0.0),
                );
            }
        }
        ReferenceSpec::CartesianCircle {
            centre,
            radius,
            period,
            u,
            v,
            start_angle,
            ramp_time,
        } => {
            c.set_int("reference", 1);
            for j in 0..3 {
                let k = j + 1;
                c.set(&format!("circle_centre[{k}]"), centre[j]);
                c.set(&format!("circle_u[{k}]"), u[j]);
                c.set(&format!("circle_v[{k}]"), v[j]);
            }
            c.set("circle_radius", *radius);
            c.set("circle_period", *period);
            c.set("circle_start_angle", *start_angle);
            c.set("circle_ramp_time", *ramp_time);
        }
    }
}

/// Sets the plant FMU's parameters from an experiment.
pub fn configure_plant(p: &Inst, exp: &Experiment) {
    p.set_int(
        "configuration",
        if matches!(exp.nominal, PlantParams::SingleJoint(_)) {
            0
        } else {
            1
        },
    );
    let q0 = exp
        .reference
        .sample(exp.file.t0)
        .expect("reference at t0")
        .q;
    for (j, q) in q0.iter().enumerate().take(exp.n_joints()) {
        p.set(&format!("q0[{}]", j + 1), *q);
    }
    let m = exp.file.mismatch;
    p.set("mismatch_link_inertia", m.link_inertia);
    p.set("mismatch_link_damping", m.link_damping);
    p.set("mismatch_stiffness", m.stiffness);
    p.set("mismatch_motor_inertia", m.motor_inertia);
}

pub fn names(prefix: &str, n: usize) -> Vec<String> {
    (1..=n).map(|j| format!("{prefix}[{j}]")).collect()
}

/// The experiment file `models/<name>.toml`.
pub fn experiment(name: &str) -> Experiment {
    let p = workspace_root().join("models").join(format!("{name}.toml"));
    Experiment::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A coupled pair for controller `label` of `exp`, initialized at t0.
pub fn pair(exp: &Experiment, label: &str, tag: &str) -> (Inst, Inst) {
    let entry = exp
        .file
        .controllers
        .iter()
        .find(|c| c.name == label)
        .unwrap_or_else(|| panic!("no controller {label}"));
    let c = Inst::new(controller(), &format!("controller-{tag}"));
    let p = Inst::new(plant(), &format!("plant-{tag}"));
    configure_controller(&c, exp, &entry.law);
    configure_plant(&p, exp);
    for i in [&c, &p] {
        i.setup(exp.file.t0);
        i.enter();
        i.exit();
    }
    (c, p)
}

/// One master step at t: y -> controller -> u -> plant, then both step by h.
/// Returns (u, q) at t (before the step) as bit patterns.
pub fn master_step(c: &Inst, p: &Inst, n: usize, t: f64, h: f64) -> Vec<u64> {
    let yl = p.get_reals(&p.vrs(&names("enc_l", n)));
    let ym = p.get_reals(&p.vrs(&names("enc_m", n)));
    let q = p.get_reals(&p.vrs(&names("q_l", n)));
    c.ok(c.set_reals(&c.vrs(&names("enc_l", n)), &yl), "set enc_l");
    c.ok(c.set_reals(&c.vrs(&names("enc_m", n)), &ym), "set enc_m");
    let u = c.get_reals(&c.vrs(&names("tau_m", n)));
    p.ok(p.set_reals(&p.vrs(&names("tau_m", n)), &u), "set tau_m");
    c.ok(c.step(t, h), "controller step");
    p.ok(p.step(t, h), "plant step");
    u.iter().chain(q.iter()).map(|x| x.to_bits()).collect()
}
