//! Cases through the FMU pair (`NsaController.fmu`, `NsaRobot.fmu`), with the instances
//! reused across cases.
//!
//! A worker opens (unpacks and loads) both FMUs and instantiates each once. Every case then
//! starts with `fmi2Reset` (FMI 2.0 §4.2.4 / §2.1.6: the slave returns to the state after
//! `fmi2Instantiate`, every variable at its default), sets the case's start values (the list
//! of `nsa_experiment::start_values`, the one mapping "experiment → FMU start values", plus
//! every plant-only campaign factor explicitly), `fmi2SetupExperiment(t0, stop)`,
//! `fmi2EnterInitializationMode`, `fmi2ExitInitializationMode`, and steps. Nothing is unpacked
//! or instantiated per case.
//!
//! The coupling is the Jacobi step of nsa-master with h = T_s (see
//! `nsa_experiment::system_file`): at t_k = t0 + k·T_s the plant's encoders go to the
//! controller (whose torque depends directly on them, FMI 2.0 §2.2.7 `dependencies`), the
//! torque goes to the plant with the disturbance τ_ext(t_k) of
//! `nsa_experiment::Experiment::disturbance`, then both step from t_k by T_s. With
//! `first_sample_fault` the controller's encoder inputs at k = 0 are 0, as in the monolithic
//! hook. The result is sample by sample the monolithic loop (tests/cosim/campaign_cli.rs checks it).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nsa_experiment::system_file::{start_values, Start, StartValue, SystemOverrides};
use nsa_experiment::Experiment;
use nsa_fmi2::import::{Fmu, ImportError, Instance, InstanceOptions, StepStatus};

use crate::metrics::CaseTrace;

/// Where the two FMUs are.
#[derive(Debug, Clone, PartialEq)]
pub struct FmuPaths {
    /// `NsaController.fmu`.
    pub controller: PathBuf,
    /// `NsaRobot.fmu`.
    pub plant: PathBuf,
}

impl FmuPaths {
    /// The two FMUs in `dir` under their packaged names.
    pub fn in_dir(dir: &Path) -> Self {
        FmuPaths {
            controller: dir.join(nsa_experiment::system_file::CONTROLLER_FMU),
            plant: dir.join(nsa_experiment::system_file::PLANT_FMU),
        }
    }
}

struct Side {
    _fmu: Fmu,
    inst: Instance,
    vr: HashMap<String, u32>,
    fresh: bool,
}

impl Side {
    fn open(path: &Path, name: &str) -> Result<Self, String> {
        let fmu = Fmu::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let vr = fmu
            .description()
            .model_variables
            .iter()
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        let inst = fmu
            .instantiate(name, &InstanceOptions::default())
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Side {
            _fmu: fmu,
            inst,
            vr,
            fresh: true,
        })
    }

    fn vr(&self, name: &str) -> Result<u32, String> {
        self.vr.get(name).copied().ok_or_else(|| {
            format!(
                "{}: no variable '{name}' in the FMU",
                self.inst.fmu_path().display()
            )
        })
    }

    fn vrs(&self, base: &str, n: usize) -> Result<Vec<u32>, String> {
        (1..=n).map(|j| self.vr(&format!("{base}[{j}]"))).collect()
    }

    fn set(&self, s: &Start) -> Result<(), ImportError> {
        let vr = [self.vr.get(&s.name).copied().unwrap_or(u32::MAX)];
        match s.value {
            StartValue::Real(x) => self.inst.set_real(&vr, &[x]),
            StartValue::Integer(i) => self.inst.set_integer(&vr, &[i]),
            StartValue::Boolean(b) => self.inst.set_boolean(&vr, &[b as i32]),
        }
    }

    /// Reset (unless fresh), set the start values, initialise.
    fn start(&mut self, starts: &[Start], t0: f64, stop: f64) -> Result<(), String> {
        let ctx = |what: &str, e: ImportError| format!("{}: {what}: {e}", self.inst.name());
        if !self.fresh {
            self.inst.reset().map_err(|e| ctx("fmi2Reset", e))?;
        }
        self.fresh = false;
        for s in starts {
            if !self.vr.contains_key(&s.name) {
                return Err(format!(
                    "{}: no variable '{}' in the FMU",
                    self.inst.fmu_path().display(),
                    s.name
                ));
            }
            self.set(s)
                .map_err(|e| ctx(&format!("setting start value of '{}'", s.name), e))?;
        }
        self.inst
            .setup_experiment(None, t0, Some(stop))
            .map_err(|e| ctx("fmi2SetupExperiment", e))?;
        self.inst
            .enter_initialization_mode()
            .map_err(|e| ctx("fmi2EnterInitializationMode", e))?;
        self.inst
            .exit_initialization_mode()
            .map_err(|e| ctx("fmi2ExitInitializationMode", e))
    }
}

/// A loaded FMU pair, reused for any number of cases (one per worker thread).
pub struct FmuPair {
    ctrl: Side,
    plant: Side,
}

/// The plant-only factors, set on every case (a reset restores their default 1 anyway; set
/// explicitly so that no case can inherit another's).
fn plant_only(exp: &Experiment) -> [Start; 4] {
    let m = exp.file.mismatch;
    [
        ("mismatch_friction", m.friction),
        ("mismatch_hysteresis", m.hysteresis),
        ("mismatch_encoder_noise", m.encoder_noise),
        ("mismatch_payload", m.payload),
    ]
    .map(|(name, v)| Start {
        name: name.to_string(),
        value: StartValue::Real(v),
        comment: None,
    })
}

impl FmuPair {
    /// Open, load and instantiate both FMUs.
    pub fn open(paths: &FmuPaths) -> Result<Self, String> {
        Ok(FmuPair {
            ctrl: Side::open(&paths.controller, nsa_experiment::system_file::CONTROLLER)?,
            plant: Side::open(&paths.plant, nsa_experiment::system_file::PLANT)?,
        })
    }

    /// Run controller `controller` of the case experiment `exp`; the trace and why it
    /// stopped early (or `None`). An error is a setup failure (a missing variable, an
    /// initialisation the FMU refused).
    pub fn run(
        &mut self,
        exp: &Experiment,
        controller: &str,
    ) -> Result<(CaseTrace, Option<String>), String> {
        let n = exp.n_joints();
        let q0 = exp.initial_position().map_err(|e| e.to_string())?;
        let over = SystemOverrides {
            q0: exp
                .initial_offset
                .iter()
                .any(|d| *d != 0.0)
                .then(|| q0[..n].to_vec()),
            ..SystemOverrides::default()
        };
        let sv = start_values(exp, controller, &over).map_err(|e| e.to_string())?;
        let ts = exp.file.ts;
        let t0 = exp.file.t0;
        let steps = exp.n_samples();
        let stop = t0 + steps as f64 * ts;
        let mut plant_starts = sv.plant.clone();
        plant_starts.extend(plant_only(exp));
        self.ctrl.start(&sv.controller, t0, stop)?;
        self.plant.start(&plant_starts, t0, stop)?;
        let (c, p) = (&self.ctrl, &self.plant);
        let robot = n == 3;
        let enc_in: Vec<u32> = [c.vrs("enc_l", n)?, c.vrs("enc_m", n)?].concat();
        let enc_out: Vec<u32> = [p.vrs("enc_l", n)?, p.vrs("enc_m", n)?].concat();
        let c_out: Vec<u32> = [
            c.vrs("tau_m", n)?,
            c.vrs("e_dot", n)?,
            c.vrs("s", n)?,
            c.vrs("tau_k_star", n)?,
            c.vrs("q_exp", n)?,
        ]
        .concat();
        let mut p_names = vec![p.vrs("q_l", n)?, p.vrs("tau_k", n)?];
        if robot {
            p_names.push(p.vrs("p_ee", 3)?);
        }
        let p_out: Vec<u32> = p_names.concat();
        let tau_in = p.vrs("tau_m", n)?;
        let ext_in = p.vrs("tau_ext", n)?;
        let mut enc = vec![0.0; 2 * n];
        let mut co = vec![0.0; 5 * n];
        let mut po = vec![0.0; p_out.len()];
        let mut tr = CaseTrace::default();
        let big = exp.file.abort_error;
        let fail = |what: &str, t: f64, e: ImportError| Some(format!("{what} at t = {t}: {e}"));
        let mut failure = None;
        for k in 0..steps {
            let t = t0 + k as f64 * ts;
            if let Err(e) = p.inst.get_real(&enc_out, &mut enc) {
                failure = fail("plant encoders", t, e);
                break;
            }
            if k == 0 && exp.first_sample_fault {
                enc.iter_mut().for_each(|x| *x = 0.0);
            }
            if let Err(e) = c.inst.set_real(&enc_in, &enc) {
                failure = fail("controller encoder inputs", t, e);
                break;
            }
            if let Err(e) = c.inst.get_real(&c_out, &mut co) {
                failure = fail("controller error", t, e);
                break;
            }
            if let Err(e) = p.inst.get_real(&p_out, &mut po) {
                failure = fail("plant outputs", t, e);
                break;
            }
            let three = |v: &[f64], off: usize| -> [f64; 3] {
                std::array::from_fn(|i| if i < n { v[off + i] } else { 0.0 })
            };
            let tau = three(&co, 0);
            let q_exp = three(&co, 4 * n);
            let q = three(&po, 0);
            let e: [f64; 3] = std::array::from_fn(|i| q_exp[i] - q[i]);
            let mut cart2 = 0.0;
            if robot {
                if let Some(pr) = exp.reference.sample(t).ok().and_then(|r| r.p) {
                    for j in 0..3 {
                        cart2 += (po[2 * n + j] - pr[j]).powi(2);
                    }
                }
            }
            tr.t.push(t);
            tr.e.push(e);
            tr.e_dot.push(three(&co, n));
            tr.s.push(three(&co, 2 * n));
            tr.tau_k_star.push(three(&co, 3 * n));
            tr.tau_m.push(tau);
            tr.tau_k.push(three(&po, n));
            tr.cart_err2.push(cart2);
            if let Some(i) = (0..n).find(|&i| e[i].is_nan() || e[i].abs() > big) {
                failure = Some(format!(
                    "diverged: |e[{i}]| = {:.3e} exceeds abort_error = {big} at t = {t}",
                    e[i].abs()
                ));
                break;
            }
            let d = exp.disturbance(t);
            let r = p
                .inst
                .set_real(&tau_in, &tau[..n])
                .and_then(|_| p.inst.set_real(&ext_in, &d[..n]));
            if let Err(e) = r {
                failure = fail("plant inputs", t, e);
                break;
            }
            for (side, what) in [(c, "controller"), (p, "plant")] {
                match side.inst.do_step(t, ts, true) {
                    Ok(StepStatus::Ok) | Ok(StepStatus::Warning) => {}
                    Ok(s) => {
                        failure = Some(format!("{what} fmi2DoStep at t = {t}: {s:?}"));
                    }
                    Err(e) => failure = fail(&format!("{what} fmi2DoStep"), t, e),
                }
            }
            if failure.is_some() {
                break;
            }
        }
        Ok((tr, failure))
    }
}
