//! Test-side loader for the FMU tests: builds both FMU cdylibs once (`cargo build --release -p
//! nsa-controller-fmu -p nsa-plant-fmu`) and loads them through the importer's raw loader
//! (`nsa_fmi2::import::RawLibrary`, via `nsa_fmi2_testing`) to call their C functions
//! directly. Value references are looked up by name in each library's own XML.

#![allow(dead_code, non_snake_case)]

use std::path::PathBuf;
use std::ptr::null_mut;
use std::sync::OnceLock;

use nsa_experiment::system_file::{start_values, Start, StartValue, SystemOverrides};
use nsa_experiment::Experiment;
use nsa_fmi2::types::*;
// Each test binary uses its own subset of these.
use nsa_fmi2_testing::{build_release, callbacks, instantiate};
#[allow(unused_imports)]
pub use nsa_fmi2_testing::{logger, workspace_root, Lib, Log, Msg};

/// Builds both FMU libraries once per test binary; returns the release directory.
pub fn release_dir() -> PathBuf {
    build_release(&["nsa-controller-fmu", "nsa-plant-fmu"])
}

fn load(stem: &str) -> Lib {
    Lib::load(&release_dir().join(format!("lib{stem}.so")))
}

pub fn controller() -> &'static Lib {
    static L: OnceLock<Lib> = OnceLock::new();
    L.get_or_init(|| load("nsa_controller_fmu"))
}

pub fn plant() -> &'static Lib {
    static L: OnceLock<Lib> = OnceLock::new();
    L.get_or_init(|| load("nsa_plant_fmu"))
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
        let callbacks = callbacks(&log, true);
        let c = instantiate(
            &lib.api,
            name,
            &lib.guid,
            fmi2Type::fmi2CoSimulation,
            &callbacks,
        );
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

/// Sets `starts` on `inst`, in order, each through the setter of its type: one instance's
/// list from [`nsa_experiment::start_values`], the same list the system files render.
pub fn set_starts(inst: &Inst, starts: &[Start]) {
    for st in starts {
        match st.value {
            StartValue::Real(x) => inst.set(&st.name, x),
            StartValue::Integer(i) => inst.set_int(&st.name, i),
            StartValue::Boolean(b) => inst.set_bool(&st.name, b),
        }
    }
}

/// Sets both FMUs' start values for controller `label` of `exp`
/// ([`nsa_experiment::start_values`] with no overrides).
pub fn configure(c: &Inst, p: &Inst, exp: &Experiment, label: &str) {
    let sv = start_values(exp, label, &SystemOverrides::default())
        .unwrap_or_else(|e| panic!("start values: {e}"));
    set_starts(c, &sv.controller);
    set_starts(p, &sv.plant);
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
    let c = Inst::new(controller(), &format!("controller-{tag}"));
    let p = Inst::new(plant(), &format!("plant-{tag}"));
    configure(&c, &p, exp, label);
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

// ---- FMU states ----

/// fmi2GetFMUstate, asserted OK.
pub fn get_state(i: &Inst) -> fmi2FMUstate {
    let mut s: fmi2FMUstate = null_mut();
    i.ok(
        unsafe { (i.lib.api.fmi2GetFMUstate)(i.c, &mut s) },
        "get state",
    );
    s
}

/// fmi2SerializedFMUstateSize + fmi2SerializeFMUstate, asserted OK.
pub fn serialize(i: &Inst, s: fmi2FMUstate) -> Vec<u8> {
    let mut n = 0usize;
    i.ok(
        unsafe { (i.lib.api.fmi2SerializedFMUstateSize)(i.c, s, &mut n) },
        "size",
    );
    let mut b = vec![0u8; n];
    i.ok(
        unsafe { (i.lib.api.fmi2SerializeFMUstate)(i.c, s, b.as_mut_ptr() as *mut fmi2Byte, n) },
        "serialize",
    );
    b
}

/// fmi2DeSerializeFMUstate: the state, or the status it returned.
pub fn deserialize(i: &Inst, b: &[u8]) -> Result<fmi2FMUstate, fmi2Status> {
    let mut s: fmi2FMUstate = null_mut();
    match unsafe {
        (i.lib.api.fmi2DeSerializeFMUstate)(i.c, b.as_ptr() as *const fmi2Byte, b.len(), &mut s)
    } {
        st if st == fmi2Status::fmi2OK => Ok(s),
        e => Err(e),
    }
}
