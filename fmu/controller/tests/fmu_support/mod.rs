//! Test-side loader for the FMU tests: builds both FMU cdylibs once (`cargo build --release -p
//! nsa-controller-fmu -p nsa-plant-fmu`) and loads them through the importer's raw loader
//! (`nsa_fmi2::import::RawLibrary`, via `nsa_fmi2_testing`) to call their C functions
//! directly. Value references are looked up by name in each library's own XML.

#![allow(dead_code, non_snake_case)]

use std::path::PathBuf;
use std::sync::OnceLock;

use nsa_control::{OuterLawSpec, ReachingLaw, ReferenceSpec, TsmMode};
use nsa_experiment::Experiment;
use nsa_fmi2::types::*;
// Each test binary uses its own subset of these.
use nsa_fmi2_testing::{build_release, callbacks, instantiate};
#[allow(unused_imports)]
pub use nsa_fmi2_testing::{logger, workspace_root, Lib, Log, Msg};
use nsa_plant::PlantParams;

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
