//! nsa-experiment: the monolithic closed-loop experiments of the paper (§5.2 single joint,
//! §5.3 robot circle), controller and plant in one process. This is the reference that the
//! FMI co-simulation must reproduce (to 1e-9), so the loop is exactly
//!
//! ```text
//! for k in 0..N {
//!     t_k = t0 + k·T_s                       (never accumulated by summing)
//!     y   = plant encoder readings at t_k
//!     u   = controller.sample(t_k, y)         (compute + commit)
//!     plant.advance(T_s, u)                   (zero-order hold)
//! }
//! ```
//!
//! with N = round(duration/T_s), metrics (see [`metrics`]) over the steady-state window.
//! [`system_file`](mod@system_file) writes the same experiment as a co-simulation system file of the FMU pair.

#![forbid(unsafe_code)]
// Per-joint loops index several parallel arrays by joint number.
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod describing;
pub mod error;
pub mod mechanism;
pub mod metrics;
pub mod probe;
pub mod system_file;
pub mod tune;

use std::path::{Path, PathBuf};

use nsa_control::{ControlModel, Controller, ControllerConfig, OuterLaw, Reference};
use nsa_plant::{Plant, PlantInputs, PlantParams};

pub use config::{ControllerEntry, Disturbance, ExperimentFile, Mismatch, TuningSpec};
pub use error::ExperimentError;
pub use metrics::RunMetrics;
pub use system_file::{
    start_values, system_file, Start, StartValue, StartValues, SystemFileError, SystemFileOptions,
};

/// The smallest sampling period `ts` an experiment file may give \[s\] (the controller
/// FMU's declared minimum of `Ts`).
pub const MIN_TS: f64 = 1e-6;
/// The largest sampling period `ts` \[s\].
pub const MAX_TS: f64 = 1.0;
/// The most samples round(duration / ts) a run may have: 1e8 (28 h at 1 kHz); more would
/// run for days without a word.
pub const MAX_SAMPLES: f64 = 1e8;

/// A loaded, validated experiment.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// The file's contents.
    pub file: ExperimentFile,
    /// Where it was loaded from.
    pub path: PathBuf,
    /// Nominal plant parameters (the controller's model).
    pub nominal: PlantParams,
    /// Real plant parameters (nominal with the mismatch applied).
    pub actual: PlantParams,
    /// Validated reference.
    pub reference: Reference,
    /// Fault injection (robustness campaigns, `nsa-campaign`): the controller's first encoder
    /// sample (k = 0, link and motor encoders) reads 0 instead of the plant's reading, as a
    /// master that hands out inputs before it has read the plant's outputs would do. Off
    /// (false) for every experiment file; not a key of the file.
    pub first_sample_fault: bool,
    /// Initial tracking error (robustness campaigns): the real plant starts at rest at
    /// q_exp(t0) + `initial_offset` (rad, m for the robot's joint 3) while the controller's
    /// reference still starts at q_exp(t0). All 0 for every experiment file.
    pub initial_offset: [f64; 3],
}

/// Full time histories of a run (sample times t_k, values at t_k before the step).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Traces {
    /// t_k.
    pub t: Vec<f64>,
    /// Reference joint positions.
    pub q_ref: Vec<[f64; 3]>,
    /// True link positions.
    pub q: Vec<[f64; 3]>,
    /// Controller's e (from encoder readings).
    pub e: Vec<[f64; 3]>,
    /// Controller's ė.
    pub e_dot: Vec<[f64; 3]>,
    /// Sliding variable s.
    pub s: Vec<[f64; 3]>,
    /// Commanded spring torque τ_k*.
    pub tau_k_star: Vec<[f64; 3]>,
    /// Actual spring torque τ_k.
    pub tau_k: Vec<[f64; 3]>,
    /// Applied motor torque.
    pub tau_m: Vec<[f64; 3]>,
    /// Reference end-effector position (robot).
    pub p_ref: Vec<[f64; 3]>,
    /// True end-effector position (robot).
    pub p: Vec<[f64; 3]>,
}

/// Result of one run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Metrics.
    pub metrics: RunMetrics,
    /// Traces, if requested.
    pub traces: Option<Traces>,
}

/// Apply a mismatch to nominal parameters (real = nominal × factor); defined next to the
/// parameters in [`nsa_plant::mismatch`], shared with the plant FMU.
pub use nsa_plant::apply_mismatch;

impl Experiment {
    /// Load an experiment file and its plant file.
    pub fn load(path: &Path) -> Result<Self, ExperimentError> {
        let text = std::fs::read_to_string(path).map_err(|e| ExperimentError::Load {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        let file: ExperimentFile = toml::from_str(&text).map_err(|e| ExperimentError::Load {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        let plant_path = path.parent().unwrap_or(Path::new(".")).join(&file.plant);
        let nominal = PlantParams::load(&plant_path)?;
        // The plant file's own values (integrator.max_substep, ...), named with that file.
        Plant::new(&nominal).map_err(|e| ExperimentError::Load {
            path: plant_path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::from_parts(file, path.to_path_buf(), nominal)
    }

    /// Build from already parsed parts.
    pub fn from_parts(
        file: ExperimentFile,
        path: PathBuf,
        nominal: PlantParams,
    ) -> Result<Self, ExperimentError> {
        let bad = |name: &str, reason: &str| ExperimentError::Invalid {
            path: path.display().to_string(),
            name: name.to_string(),
            reason: reason.to_string(),
        };
        if !(file.ts.is_finite() && (MIN_TS..=MAX_TS).contains(&file.ts)) {
            return Err(bad(
                "ts",
                &format!(
                    "ts = {:e} s is outside the allowed range [{MIN_TS:e}, {MAX_TS:e}] s",
                    file.ts
                ),
            ));
        }
        let max_duration = MAX_SAMPLES * file.ts;
        if !(file.duration.is_finite() && file.duration >= file.ts && file.duration <= max_duration)
        {
            return Err(bad(
                "duration",
                &format!(
                    "duration = {:e} s is outside the allowed range [ts, {MAX_SAMPLES:e} ts] = [{:e}, {max_duration:e}] s (at most {MAX_SAMPLES:e} samples)",
                    file.duration, file.ts
                ),
            ));
        }
        if !file.t0.is_finite() {
            return Err(bad("t0", "must be finite"));
        }
        let [a, b] = file.steady_state_window;
        if !(a.is_finite()
            && b.is_finite()
            && a >= file.t0
            && a < b
            && b <= file.t0 + file.duration + 1e-9)
        {
            return Err(bad(
                "steady_state_window",
                "needs t0 <= a < b <= t0 + duration",
            ));
        }
        if !(file.abort_error.is_finite() && file.abort_error > 0.0) {
            return Err(bad("abort_error", "must be finite and > 0"));
        }
        for (name, v) in [
            ("mismatch.link_inertia", file.mismatch.link_inertia),
            ("mismatch.link_damping", file.mismatch.link_damping),
            ("mismatch.stiffness", file.mismatch.stiffness),
            ("mismatch.motor_inertia", file.mismatch.motor_inertia),
            ("mismatch.friction", file.mismatch.friction),
            ("mismatch.hysteresis", file.mismatch.hysteresis),
            ("mismatch.encoder_noise", file.mismatch.encoder_noise),
            ("mismatch.payload", file.mismatch.payload),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(name, "factor must be finite and > 0"));
            }
        }
        if file.controllers.is_empty() {
            return Err(bad("controllers", "at least one controller is needed"));
        }
        let n = nominal.n_joints();
        if matches!(nominal, PlantParams::SingleJoint(_)) && file.mismatch.payload != 1.0 {
            return Err(bad(
                "mismatch.payload",
                "applies to the robot's tool; the single-joint rig needs 1",
            ));
        }
        if let Some(d) = &file.disturbance {
            for (name, v) in [
                ("bias", &d.bias),
                ("amplitude", &d.amplitude),
                ("frequency_hz", &d.frequency_hz),
            ] {
                if !(v.is_empty() || v.len() == n) || v.iter().any(|x| !x.is_finite()) {
                    return Err(bad(
                        &format!("disturbance.{name}"),
                        "needs n_joints finite entries or none",
                    ));
                }
            }
        }
        // Validate both plants and every controller now, not mid-run: the nominal plant
        // first, so that a bad parameter is reported with the value written in the plant
        // file, then the factors, then the real plant they make.
        Plant::new(&nominal)?;
        file.mismatch.validate()?;
        let actual = apply_mismatch(&nominal, &file.mismatch);
        Plant::new(&actual)?;
        let model = ControlModel::from_params(&nominal)?;
        let reference = Reference::new(&file.reference, n, model.kinematics())?;
        for c in &file.controllers {
            OuterLaw::from_spec(&c.law, n)?;
        }
        file.inner.validate()?;
        file.estimator.validate()?;
        Ok(Experiment {
            file,
            path,
            nominal,
            actual,
            reference,
            first_sample_fault: false,
            initial_offset: [0.0; 3],
        })
    }

    /// Number of joints.
    pub fn n_joints(&self) -> usize {
        self.nominal.n_joints()
    }

    /// Number of samples N = round(duration / T_s).
    pub fn n_samples(&self) -> usize {
        (self.file.duration / self.file.ts).round() as usize
    }

    /// The validated outer law of the named controller.
    pub fn law(&self, name: &str) -> Result<OuterLaw, ExperimentError> {
        let find = |n: &str| self.file.controllers.iter().find(|c| c.name == n);
        // `pd` stays the name of today's cascaded PD where a file has no entry of that name.
        let entry = find(name)
            .or_else(|| (name == "pd").then(|| find("pd-cascade")).flatten())
            .ok_or_else(|| ExperimentError::NoController(name.to_string()))?;
        Ok(OuterLaw::from_spec(&entry.law, self.n_joints())?)
    }

    /// A controller for `law`, in its initial state.
    pub fn controller(&self, law: OuterLaw) -> Result<Controller, ExperimentError> {
        let model = ControlModel::from_params(&self.nominal)?;
        let cfg = ControllerConfig {
            ts: self.file.ts,
            law,
            inner: self.file.inner,
            estimator: self.file.estimator,
        };
        Ok(Controller::new(cfg, model, self.reference)?)
    }

    /// The real plant at its initial state: at rest at the reference's initial configuration
    /// q_ref(t0), springs in static equilibrium with gravity.
    pub fn plant(&self) -> Result<Plant, ExperimentError> {
        let mut plant = Plant::new(&self.actual)?;
        let n = self.n_joints();
        let q0 = self.initial_position()?;
        plant.set_rest_configuration(self.file.t0, &q0[..n])?;
        Ok(plant)
    }

    /// The real plant's initial rest position: q_exp(t0) + [`Self::initial_offset`].
    pub fn initial_position(&self) -> Result<[f64; 3], ExperimentError> {
        let r0 = self.reference.sample(self.file.t0)?;
        // No offset: exactly q_exp(t0) (adding 0.0 would turn a -0.0 into +0.0).
        Ok(std::array::from_fn(|i| match self.initial_offset[i] {
            0.0 => r0.q[i],
            d => r0.q[i] + d,
        }))
    }

    /// External disturbance at time t.
    pub fn disturbance(&self, t: f64) -> [f64; 3] {
        let mut d = [0.0; 3];
        if let Some(dist) = &self.file.disturbance {
            for i in 0..self.n_joints() {
                let b = dist.bias.get(i).copied().unwrap_or(0.0);
                let a = dist.amplitude.get(i).copied().unwrap_or(0.0);
                let f = dist.frequency_hz.get(i).copied().unwrap_or(0.0);
                d[i] = b + a * (std::f64::consts::TAU * f * t).sin();
            }
        }
        d
    }

    /// The controller model's motor torque limit of joint `i` \[N·m\].
    pub fn nominal_torque_limit(&self, i: usize) -> Result<f64, ExperimentError> {
        Ok(ControlModel::from_params(&self.nominal)?.drives[i.min(2)].torque_limit)
    }

    /// Error units per joint.
    pub fn error_units(&self) -> Vec<&'static str> {
        match self.nominal {
            PlantParams::SingleJoint(_) => vec!["rad"],
            PlantParams::Robot3dof(_) => vec!["rad", "rad", "m"],
        }
    }

    /// Run one controller. A diverging run (|e| > abort_error, plant or controller error)
    /// ends early with `metrics.failure` set, never with a panic.
    pub fn run(
        &self,
        label: &str,
        law: OuterLaw,
        record: bool,
    ) -> Result<RunResult, ExperimentError> {
        let mut ctrl = self.controller(law)?;
        let mut plant = self.plant()?;
        let n = self.n_joints();
        let ts = self.file.ts;
        let t0 = self.file.t0;
        let robot = matches!(self.nominal, PlantParams::Robot3dof(_));
        let mut acc = metrics::MetricsAccumulator::new(n, self.file.steady_state_window, robot);
        let mut traces = record.then(Traces::default);
        let mut failure = None;
        let big = self.file.abort_error;
        for k in 0..self.n_samples() {
            let t = t0 + k as f64 * ts;
            // One evaluation of the outputs gives both what the controller sees (the
            // encoder readings, the same numbers `plant.encoders()` computes) and the true
            // link positions of the metrics.
            let po = plant.outputs();
            let mut y = nsa_plant::EncoderReadings {
                n_joints: n,
                motor: std::array::from_fn(|i| po.joints[i].motor_encoder),
                link: std::array::from_fn(|i| po.joints[i].link_encoder),
            };
            // The fault as the experiment file sets it, or as a campaign case does.
            if k == 0 && (self.file.first_sample_fault || self.first_sample_fault) {
                y = first_sample_fault(&y);
            }
            let out = match ctrl.sample(t, &y) {
                Ok(o) => o,
                Err(e) => {
                    failure = Some(format!("controller error at t = {t}: {e}"));
                    break;
                }
            };
            let r = &out.diagnostics.reference;
            let mut e = [0.0; 3];
            for i in 0..n {
                e[i] = r.q[i] - po.joints[i].link_position;
            }
            let mut cart2 = 0.0;
            if let Some(p) = r.p {
                for j in 0..3 {
                    cart2 += (po.end_effector[j] - p[j]).powi(2);
                }
            }
            acc.add(t, &e, cart2, &out.motor_torque, &out.diagnostics.saturated);
            if let Some(tr) = traces.as_mut() {
                let d = &out.diagnostics;
                tr.t.push(t);
                tr.q_ref.push(r.q);
                tr.q.push(std::array::from_fn(|i| po.joints[i].link_position));
                tr.e.push(d.e);
                tr.e_dot.push(d.e_dot);
                tr.s.push(d.s);
                tr.tau_k_star.push(d.tau_k_star);
                tr.tau_k
                    .push(std::array::from_fn(|i| po.joints[i].spring_torque));
                tr.tau_m.push(out.motor_torque);
                if let Some(p) = r.p {
                    tr.p_ref.push(p);
                    tr.p.push(po.end_effector);
                }
            }
            if let Some(i) = (0..n).find(|&i| e[i].is_nan() || e[i].abs() > big) {
                failure = Some(format!(
                    "diverged: |e[{i}]| = {:.3e} exceeds abort_error = {big} at t = {t}",
                    e[i].abs()
                ));
                break;
            }
            let inputs = PlantInputs {
                motor_torque: out.motor_torque,
                external: self.disturbance(t),
            };
            if let Err(err) = plant.advance(ts, &inputs) {
                failure = Some(format!("plant error at t = {t}: {err}"));
                break;
            }
        }
        Ok(RunResult {
            metrics: acc.finish(label, self.error_units(), failure),
            traces,
        })
    }

    /// Run every controller of the file.
    pub fn run_all(&self) -> Result<Vec<RunMetrics>, ExperimentError> {
        self.file
            .controllers
            .iter()
            .map(|c| {
                let law = OuterLaw::from_spec(&c.law, self.n_joints())?;
                Ok(self.run(&c.name, law, false)?.metrics)
            })
            .collect()
    }
}

/// The encoder readings of the first-sample fault ([`ExperimentFile::first_sample_fault`]):
/// every link and motor reading 0.
pub fn first_sample_fault(y: &nsa_plant::EncoderReadings) -> nsa_plant::EncoderReadings {
    nsa_plant::EncoderReadings {
        n_joints: y.n_joints,
        ..Default::default()
    }
}

/// The JSON object printed by `experiment --json`.
pub fn report_json(exp: &Experiment, runs: &[RunMetrics]) -> serde_json::Value {
    serde_json::json!({
        "experiment": exp.file.name,
        "runs": runs,
    })
}

/// The readable table printed by `experiment` without `--json`.
pub fn format_table(name: &str, runs: &[RunMetrics]) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(o, "experiment: {name}");
    for r in runs {
        let _ = writeln!(
            o,
            "\n  controller {:<20} window [{}, {}] s",
            r.controller, r.steady_state_window_s[0], r.steady_state_window_s[1]
        );
        if let Some(f) = &r.failure {
            let _ = writeln!(o, "    FAILED: {f}");
        }
        let _ = writeln!(
            o,
            "    {:<8}{:>14}{:>14}{:>6}{:>16}{:>10}{:>16}",
            "joint", "max|e|", "rms e", "unit", "max|tau_m| Nm", "sat %", "tau_m HF rms"
        );
        for i in 0..r.rms_error.len() {
            let _ = writeln!(
                o,
                "    {:<8}{:>14.4e}{:>14.4e}{:>6}{:>16.4e}{:>10.2}{:>16.4e}",
                i + 1,
                r.max_abs_error[i],
                r.rms_error[i],
                r.error_units[i],
                r.max_abs_actuation[i],
                100.0 * r.saturation_fraction[i],
                r.torque_hf_rms[i]
            );
        }
        if let Some(c) = r.cartesian_rmse_mm {
            let _ = writeln!(o, "    Cartesian RMSE: {c:.4} mm");
        }
    }
    o
}
