//! Checks against traces of the full NSA single joint: the two FMUs (NsaController, NsaRobot)
//! co-simulated through the master's library runner (`nsa_master::run_spec`), or, when no
//! packaged FMUs are given, the monolithic loop of `nsa_experiment` (the FMU tests show the two
//! agree to 1e-9; the report says which source was used).
//!
//! The run starts with an initial error: the link rests at q0 = q_exp(0) − offset while the
//! reference moves. The checks are those of [`crate::reduced`] on the controller's own s, e, ė
//! (what the sampled law acts on), with the a-priori perturbation bound of
//! [`crate::perturbation`] for the declared full plant ([`full_plant_apriori`]: the
//! experiment's mismatch, its disturbance, the link friction and hysteresis levels, the spring
//! curve's error, the inner loop as the lag 2ζ/ω_n, the encoder quantum and the velocity
//! filter), started from the state at the window start, which is chosen a priori from the
//! declared inner loop ([`apriori_settle_time`]). Nothing measured enters the bound.
//! Where that bound has no fixed point (as for the shipped experiment) there is no prediction:
//! [`PredictionModel::NotCovered`], and the checks carry NaN predictions instead of a bound
//! fitted to the run. [`declared_model_error`] predicts the steady-state error of experiment 1
//! from the declared model (an estimate, checked with a stated factor).

use std::path::{Path, PathBuf};

use nsa_control::tsm::{ReachingLaw, TsmParams};
use nsa_control::{OuterLaw, OuterLawSpec, ReferenceSpec};
use nsa_experiment::system_file::{system_file_with, SystemFileOptions, SystemOverrides};
use nsa_experiment::Experiment;
use nsa_plant::{PlantInputs, PlantParams};
use serde::Serialize;

use crate::error::VerifyError;
use crate::perturbation::{AprioriBounds, MeasuredMaxima};
use crate::reduced::{evaluate_trace, Checks, ReducedTrace, Truth};

/// Where a trace came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TraceSource {
    /// NsaController.fmu + NsaRobot.fmu through nsa-master.
    Cosimulation,
    /// nsa-experiment's monolithic loop (same code, one process).
    Monolithic,
}

/// The packaged FMUs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FmuPaths {
    pub controller: PathBuf,
    pub plant: PathBuf,
}

/// One joint's time histories at the samples t_k.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct JointTrace {
    pub t: Vec<f64>,
    /// Controller's s (Eq. (13)).
    pub s: Vec<f64>,
    /// Controller's e (encoder) and ė (estimated).
    pub e: Vec<f64>,
    pub e_dot: Vec<f64>,
    /// True link position and velocity.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    /// Actual and commanded spring torque.
    pub tau_k: Vec<f64>,
    pub tau_k_star: Vec<f64>,
    /// True tracking error q_exp − q.
    pub e_true: Vec<f64>,
    /// Why the run stopped early, if it did.
    pub failure: Option<String>,
}

impl JointTrace {
    /// The trace from sample `k0` on (the run's failure kept).
    pub fn from_sample(&self, k0: usize) -> JointTrace {
        let cut = |v: &Vec<f64>| v.get(k0..).map(<[f64]>::to_vec).unwrap_or_default();
        JointTrace {
            t: cut(&self.t),
            s: cut(&self.s),
            e: cut(&self.e),
            e_dot: cut(&self.e_dot),
            q: cut(&self.q),
            qd: cut(&self.qd),
            tau_k: cut(&self.tau_k),
            tau_k_star: cut(&self.tau_k_star),
            e_true: cut(&self.e_true),
            failure: self.failure.clone(),
        }
    }
}

/// A single-joint run with an initial error.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Controller label in the experiment file.
    pub law: String,
    /// Replace the outer law's reaching function (None: as in the file).
    pub reaching: Option<ReachingLaw>,
    /// Initial error: q0 = q_exp(t0) − offset, in rad.
    pub offset: f64,
    /// Run length, in s.
    pub duration: f64,
    /// Replace the TSM gains of the file (None: as in the file).
    pub tsm: Option<TsmParams>,
}

fn law_of(exp: &Experiment, spec: &RunSpec) -> Result<(OuterLaw, OuterLawSpec), VerifyError> {
    let entry = exp
        .file
        .controllers
        .iter()
        .find(|c| c.name == spec.law)
        .ok_or_else(|| VerifyError::Setup(format!("no controller '{}'", spec.law)))?;
    let mut ls = entry.law.clone();
    if let OuterLawSpec::Tsm {
        reaching, joints, ..
    } = &mut ls
    {
        if let Some(psi) = spec.reaching {
            *reaching = psi;
        }
        if let (Some(p), Some(j)) = (spec.tsm, joints.first_mut()) {
            *j = p;
        }
    }
    let law = OuterLaw::from_spec(&ls, exp.n_joints())
        .map_err(|e| VerifyError::Setup(format!("controller '{}': {e}", spec.law)))?;
    Ok((law, ls))
}

fn ref_q0(exp: &Experiment) -> Result<[f64; 3], VerifyError> {
    Ok(exp
        .reference
        .sample(exp.file.t0)
        .map_err(|e| VerifyError::Setup(format!("reference: {e}")))?
        .q)
}

/// The monolithic run (nsa-experiment's controller and plant, this crate's loop so that the
/// initial link angle can be offset; otherwise identical to `Experiment::run`).
pub fn monolithic(exp: &Experiment, spec: &RunSpec) -> Result<JointTrace, VerifyError> {
    if exp.n_joints() != 1 {
        return Err(VerifyError::Setup(
            "trace checks need the single joint".into(),
        ));
    }
    let run = |d: String| VerifyError::Run {
        run: spec.law.clone(),
        detail: d,
    };
    let (law, _) = law_of(exp, spec)?;
    let mut ctrl = exp.controller(law).map_err(|e| run(e.to_string()))?;
    let mut plant = exp.plant().map_err(|e| run(e.to_string()))?;
    let q0 = ref_q0(exp)?[0] - spec.offset;
    plant
        .set_rest_configuration(exp.file.t0, &[q0])
        .map_err(|e| run(e.to_string()))?;
    let (ts, t0) = (exp.file.ts, exp.file.t0);
    let n = (spec.duration / ts).round() as usize;
    let mut tr = JointTrace::default();
    for k in 0..n {
        let t = t0 + k as f64 * ts;
        let y = plant.encoders();
        let out = match ctrl.sample(t, &y) {
            Ok(o) => o,
            Err(e) => {
                tr.failure = Some(format!("controller error at t = {t}: {e}"));
                break;
            }
        };
        let po = plant.outputs();
        let d = &out.diagnostics;
        let j = &po.joints[0];
        tr.t.push(t);
        tr.s.push(d.s[0]);
        tr.e.push(d.e[0]);
        tr.e_dot.push(d.e_dot[0]);
        tr.q.push(j.link_position);
        tr.qd.push(j.link_velocity);
        tr.tau_k.push(j.spring_torque);
        tr.tau_k_star.push(d.tau_k_star[0]);
        let et = d.reference.q[0] - j.link_position;
        tr.e_true.push(et);
        if !et.is_finite() || et.abs() > exp.file.abort_error {
            tr.failure = Some(format!(
                "diverged: |e| = {:.3e} exceeds abort_error = {} at t = {t}",
                et.abs(),
                exp.file.abort_error
            ));
            break;
        }
        let u = PlantInputs {
            motor_torque: out.motor_torque,
            external: exp.disturbance(t),
        };
        if let Err(e) = plant.advance(ts, &u) {
            tr.failure = Some(format!("plant error at t = {t}: {e}"));
            break;
        }
    }
    Ok(tr)
}

/// The single-joint variables the trace checks record.
fn joint_record() -> Vec<String> {
    [
        "controller.s[1]",
        "controller.e[1]",
        "controller.e_dot[1]",
        "controller.tau_k_star[1]",
        "controller.q_exp[1]",
        "plant.q_l[1]",
        "plant.qd_l[1]",
        "plant.tau_k[1]",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// The system file for the two FMUs, from nsa-experiment's one generator
/// ([`nsa_experiment::system_file::system_file_with`]): start values from the experiment, encoders →
/// controller, motor torque → plant, Jacobi coupling (exactly the monolithic loop; with
/// Gauss–Seidel through nsa-master the corrected TSM diverged on this pair, which we report
/// rather than hide), every step of the `record`ed variables kept. What the run varies is
/// passed as overrides: the law of [`law_of`] (reaching function, TSM gains), the plant's rest
/// position q0 = q_exp(t0) − `spec.offset` on joint 1, the run length `spec.duration`.
fn system_file(
    exp: &Experiment,
    spec: &RunSpec,
    fmus: &FmuPaths,
    record: &[String],
) -> Result<String, VerifyError> {
    let (_, law) = law_of(exp, spec)?;
    let mut q0 = ref_q0(exp)?[..exp.n_joints()].to_vec();
    if let Some(q) = q0.first_mut() {
        *q -= spec.offset;
    }
    // The system file is written to the scratch directory and its FMU paths are resolved
    // against the file's own directory: a relative path as the caller gave it (relative to the
    // working directory) would point elsewhere. Absolute paths mean the same thing from anywhere.
    let absolute = |p: &Path| {
        std::path::absolute(p)
            .map(|a| a.display().to_string())
            .map_err(|e| VerifyError::Io {
                path: p.display().to_string(),
                source: e,
            })
    };
    let opts = SystemFileOptions {
        controller_fmu: absolute(&fmus.controller)?,
        plant_fmu: absolute(&fmus.plant)?,
        header: vec![format!(
            "Written by nsa-verification (trace checks): {}.",
            variant(spec).join("; ")
        )],
        output_interval: None,
    };
    let over = SystemOverrides {
        law: Some(law),
        q0: Some(q0),
        duration: Some(spec.duration),
        record: Some(record.to_vec()),
    };
    system_file_with(exp, &spec.law, &opts, &over).map_err(|e| VerifyError::Run {
        run: spec.law.clone(),
        detail: format!("system file: {e}"),
    })
}

/// What a trace run changes relative to the experiment file, in words (for the file header).
fn variant(spec: &RunSpec) -> Vec<String> {
    let mut v = Vec::new();
    match spec.reaching {
        Some(ReachingLaw::Power) => v.push("power reaching law".to_string()),
        Some(ReachingLaw::Saturated) => v.push("saturated reaching law".to_string()),
        None => {}
    }
    if spec.tsm.is_some() {
        v.push("TSM gains of the check, not of the file".to_string());
    }
    if spec.offset != 0.0 {
        v.push(format!(
            "joint 1 starts {} rad below the reference",
            spec.offset
        ));
    }
    v.push(format!("{} s", spec.duration));
    v
}

fn run_master(
    exp: &Experiment,
    spec: &RunSpec,
    fmus: &FmuPaths,
    scratch: &Path,
    record: &[String],
) -> Result<Result<nsa_master::RunResult, String>, VerifyError> {
    let text = system_file(exp, spec, fmus, record)?;
    let tag = format!(
        "{}-{}-{}-off{}-{}s{}",
        exp.file.name,
        spec.law,
        match spec.reaching {
            Some(ReachingLaw::Power) => "power",
            Some(ReachingLaw::Saturated) => "sat",
            None => "file",
        },
        spec.offset,
        spec.duration,
        if spec.tsm.is_some() { "-gains" } else { "" }
    );
    let src = scratch.join(format!("verify-{tag}.system.toml"));
    std::fs::create_dir_all(scratch).map_err(|e| VerifyError::Io {
        path: scratch.display().to_string(),
        source: e,
    })?;
    std::fs::write(&src, &text).map_err(|e| VerifyError::Io {
        path: src.display().to_string(),
        source: e,
    })?;
    let sys = nsa_master::SystemSpec::from_toml(&text, &src).map_err(|e| VerifyError::Run {
        run: spec.law.clone(),
        detail: format!("system file {}: {e}", src.display()),
    })?;
    let opts = nsa_master::RunOptions {
        keep_traces: true,
        unpack_in: Some(scratch.to_path_buf()),
        ..Default::default()
    };
    Ok(nsa_master::run_spec(sys, &opts, &mut |_| {}).map_err(|e| e.to_string()))
}

/// Tracking metrics of a co-simulated run over the experiment's steady-state window, as
/// `nsa_experiment::metrics` defines them (true link positions; Cartesian RMSE in mm).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CosimMetrics {
    pub rms_error: Vec<f64>,
    pub max_abs_error: Vec<f64>,
    pub cartesian_rmse_mm: Option<f64>,
    pub failure: Option<String>,
}

/// Run controller `law` of `exp` (full length, no offset) through the FMUs and the master.
pub fn cosim_metrics(
    exp: &Experiment,
    law: &str,
    fmus: &FmuPaths,
    scratch: &Path,
) -> Result<CosimMetrics, VerifyError> {
    let n = exp.n_joints();
    let robot = matches!(exp.nominal, PlantParams::Robot3dof(_));
    let spec = RunSpec {
        law: law.into(),
        reaching: None,
        offset: 0.0,
        duration: exp.file.duration,
        tsm: None,
    };
    let mut record = Vec::new();
    for k in 1..=n {
        record.push(format!("controller.q_exp[{k}]"));
        record.push(format!("plant.q_l[{k}]"));
    }
    if robot {
        for k in 1..=3 {
            record.push(format!("plant.p_ee[{k}]"));
        }
    }
    let res = match run_master(exp, &spec, fmus, scratch, &record)? {
        Ok(r) => r,
        Err(e) => {
            return Ok(CosimMetrics {
                rms_error: vec![f64::NAN; n],
                max_abs_error: vec![f64::NAN; n],
                cartesian_rmse_mm: None,
                failure: Some(format!("co-simulation stopped: {e}")),
            })
        }
    };
    let tr = &res.traces;
    let col = |name: &str| {
        tr.column(name).ok_or_else(|| VerifyError::Run {
            run: law.into(),
            detail: format!("no recorded column '{name}'"),
        })
    };
    let [a, b] = exp.file.steady_state_window;
    let idx: Vec<usize> = (0..tr.time.len())
        .filter(|&k| tr.time[k] >= a - 1e-12 && tr.time[k] <= b + 1e-12)
        .collect();
    let mut rms = Vec::new();
    let mut mx = Vec::new();
    for k in 1..=n {
        let (r, q) = (
            col(&format!("controller.q_exp[{k}]"))?,
            col(&format!("plant.q_l[{k}]"))?,
        );
        let e: Vec<f64> = idx.iter().map(|&i| r[i] - q[i]).collect();
        let m = e.len().max(1) as f64;
        rms.push((e.iter().map(|x| x * x).sum::<f64>() / m).sqrt());
        mx.push(e.iter().fold(0.0f64, |z, x| z.max(x.abs())));
    }
    let cart = if robot {
        let p: Vec<Vec<f64>> = (1..=3)
            .map(|k| col(&format!("plant.p_ee[{k}]")))
            .collect::<Result<_, _>>()?;
        let mut sum = 0.0;
        for &i in &idx {
            let r = exp
                .reference
                .sample(tr.time[i])
                .map_err(|e| VerifyError::Setup(format!("reference: {e}")))?;
            let pr = r.p.unwrap_or([f64::NAN; 3]);
            sum += (0..3).map(|j| (p[j][i] - pr[j]).powi(2)).sum::<f64>();
        }
        Some(1e3 * (sum / idx.len().max(1) as f64).sqrt())
    } else {
        None
    };
    Ok(CosimMetrics {
        rms_error: rms,
        max_abs_error: mx,
        cartesian_rmse_mm: cart,
        failure: None,
    })
}

/// The co-simulation run through the master's library runner. A run the master stops with an
/// error (e.g. the controller FMU reporting a non-finite command) is returned as a trace with
/// `failure` set, not as an error: divergence is a result here.
pub fn cosimulation(
    exp: &Experiment,
    spec: &RunSpec,
    fmus: &FmuPaths,
    scratch: &Path,
) -> Result<JointTrace, VerifyError> {
    if exp.n_joints() != 1 {
        return Err(VerifyError::Setup(
            "trace checks need the single joint".into(),
        ));
    }
    let res = match run_master(exp, spec, fmus, scratch, &joint_record())? {
        Ok(r) => r,
        Err(e) => {
            return Ok(JointTrace {
                failure: Some(format!("co-simulation stopped: {e}")),
                ..Default::default()
            })
        }
    };
    let tr = &res.traces;
    let col = |name: &str| {
        tr.column(name).ok_or_else(|| VerifyError::Run {
            run: spec.law.clone(),
            detail: format!("no recorded column '{name}'"),
        })
    };
    let q_exp = col("controller.q_exp[1]")?;
    let q = col("plant.q_l[1]")?;
    let e_true: Vec<f64> = q_exp.iter().zip(&q).map(|(r, q)| r - q).collect();
    let failure = e_true
        .iter()
        .position(|e| !e.is_finite() || e.abs() > exp.file.abort_error)
        .map(|k| {
            format!(
                "diverged: |e| = {:.3e} exceeds abort_error = {} at t = {}",
                e_true[k].abs(),
                exp.file.abort_error,
                tr.time[k]
            )
        });
    Ok(JointTrace {
        t: tr.time.clone(),
        s: col("controller.s[1]")?,
        e: col("controller.e[1]")?,
        e_dot: col("controller.e_dot[1]")?,
        q,
        qd: col("plant.qd_l[1]")?,
        tau_k: col("plant.tau_k[1]")?,
        tau_k_star: col("controller.tau_k_star[1]")?,
        e_true,
        failure,
    })
}

/// The declared model behind a trace's a-priori prediction.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PredictionModel {
    /// The full declared plant (inner-loop lag, estimation, quantisation, hysteresis, friction).
    FullPlant,
    /// The declared plant's a-priori bounds have no fixed point (`reason`): no prediction, the
    /// checks carry NaN predictions and no verdict of their own.
    NotCovered { reason: String },
}

/// The checks of [`crate::reduced`] on a single-joint TSM trace, with the bound of
/// [`crate::perturbation`] (see the module docs for what is a priori and what is measured).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TraceReport {
    pub source: TraceSource,
    pub law: String,
    pub reaching: ReachingLaw,
    pub tsm: TsmParams,
    /// The a priori bounds used.
    pub apriori: AprioriBounds,
    /// The maxima measured from the trace.
    pub measured: MeasuredMaxima,
    /// The a-priori bound d'_max (the formula; nothing measured is added).
    pub formula_d_max: f64,
    /// Measured max |s_true − s_ctrl| (velocity estimation; reported, its a-priori bound
    /// `checks.bound.states.surface_error` is what the checks use).
    pub w_max: f64,
    /// min of |s_true|/(α|e_true|) over samples with |e_true| above the rate-fit floor: how
    /// close the loop comes to the sliding regime |s| ≪ α|e| (NaN if no such sample).
    pub sliding_ratio_min: f64,
    pub checks: Checks,
    /// Which declared model the a-priori prediction could be computed for.
    pub model: PredictionModel,
    /// Start of the checked window, in s (relative to t0).
    pub window_start: f64,
    /// Largest |true e| over the last quarter of the run.
    pub e_true_tail_max: f64,
}

/// The experiment `exp` with the declared mismatch factors link inertia `jf`, link damping
/// `bf` and spring stiffness `kf`, its actual plant rebuilt from them.
pub fn with_mismatch(exp: &Experiment, jf: f64, bf: f64, kf: f64) -> Experiment {
    let mut ev = exp.clone();
    ev.file.mismatch.link_inertia = jf;
    ev.file.mismatch.link_damping = bf;
    ev.file.mismatch.stiffness = kf;
    ev.actual = nsa_experiment::apply_mismatch(&ev.nominal, &ev.file.mismatch);
    ev
}

/// Max |e_true| over samples with t in [a, b].
pub fn window_max(tr: &JointTrace, a: f64, b: f64) -> f64 {
    tr.t.iter()
        .zip(&tr.e_true)
        .filter(|(t, _)| **t >= a - 1e-12 && **t <= b + 1e-12)
        .fold(0.0f64, |m, (_, e)| m.max(e.abs()))
}

/// The time from `from` \[s after the first sample\] until |s| first falls to `frac` × its value
/// at `from`, measured from `from` \[s\] (infinite if never).
pub fn time_to_fraction(tr: &JointTrace, from: f64, frac: f64) -> f64 {
    let Some(&t0) = tr.t.first() else {
        return f64::INFINITY;
    };
    let Some(k0) = tr.t.iter().position(|t| *t - t0 >= from - 1e-12) else {
        return f64::INFINITY;
    };
    let lim = frac * tr.s[k0].abs();
    tr.s[k0..]
        .iter()
        .position(|s| s.abs() <= lim)
        .map_or(f64::INFINITY, |k| tr.t[k0 + k] - tr.t[k0])
}

/// The start of the checked window: the end of the actuator transient, i.e. the first sample
/// after which the spring-torque error |τ_k − τ*_k| never again exceeds 10 % of its largest
/// value. The theorem assumes the commanded torque is delivered up to a bounded error; at the
/// start the reaching law asks for a torque step the soft, geared NSA cannot deliver at once
/// (torque limit, motor inertia), so the error there is of the order of the command itself.
/// Every bound is then measured and applied on [t_w, end] only: the comparison arguments start
/// at any t_w with bounds valid from then on, so this choice changes what is tested, not the
/// validity of the test. Returned relative to the first sample.
pub fn actuator_settle_time(tr: &JointTrace) -> f64 {
    let err: Vec<f64> = tr
        .tau_k
        .iter()
        .zip(&tr.tau_k_star)
        .map(|(a, b)| (a - b).abs())
        .collect();
    let peak = err.iter().fold(0.0f64, |m, x| m.max(*x));
    match err.iter().rposition(|x| *x > 0.1 * peak) {
        Some(k) if k + 1 < tr.t.len() => tr.t[k + 1] - tr.t[0],
        _ => 0.0,
    }
}

/// The start of the checked window chosen a priori, from the declared inner loop only: the
/// first command's spring-torque error decays at best as q_l^k with
/// q_l = max(e^(−T/T_lag), e^(−2π f_φ T)) (T_lag = 2ζ/ω_n, f_φ the deflection-rate filter's
/// cut-off: the model of the transient `crate::full_joint` uses), so the window starts at the
/// first sample where q_l^k ≤ 0.1. No run enters it ([`actuator_settle_time`] is the measured
/// counterpart, reported for comparison only). Returned relative to the first sample \[s\].
pub fn apriori_settle_time(exp: &Experiment) -> f64 {
    let ts = exp.file.ts;
    let inner = &exp.file.inner;
    let lag = 2.0 * inner.damping_ratio / inner.bandwidth;
    let q_lag = if lag > 0.0 { (-ts / lag).exp() } else { 0.0 };
    let q_phi = (-std::f64::consts::TAU * inner.deflection_rate_cutoff_hz * ts).exp();
    let q = q_lag.max(q_phi);
    if !(q > 0.0 && q < 1.0) {
        return 0.0;
    }
    (0.1f64.ln() / q.ln()).ceil() * ts
}

/// Hysteresis loop half-height of the Bouc–Wen element, k_h A/(β + γ) \[N·m\] (the bound of
/// its hysteretic torque for n = 1).
fn hysteresis_bound(h: &nsa_plant::hysteresis::BoucWen) -> f64 {
    if h.k_h == 0.0 {
        0.0
    } else {
        (h.k_h * h.a / (h.beta + h.gamma)).abs()
    }
}

/// Declared (a-priori) quantities of the full single joint: the experiment's mismatch as the
/// parameter box, its disturbance plus the link friction level (not in the controller's model),
/// the hysteresis half-height and the spring-curve mismatch as torque errors, the inner loop as
/// the first-order equivalent T_lag = 2ζ/ω_n of its designed second-order response (the same
/// ramp-following error), the link encoder's quantum plus 5σ of its declared noise, and the
/// velocity filter's smoothing.
pub fn full_plant_apriori(
    exp: &Experiment,
    nom: &nsa_plant::SingleJointParams,
    ref_amp: f64,
    ref_omega: f64,
    dist: f64,
) -> Result<AprioriBounds, VerifyError> {
    let m = exp.file.mismatch;
    let b_nom = nom.joint.link_damping;
    let enc = &nom.joint.encoder;
    // The plant's factors apply to the declared levels too (all 1 in the shipped files).
    let q = enc.link_resolution(false) * (1.0 + 5.0 * (enc.noise_counts * m.encoder_noise).abs());
    let inner = &exp.file.inner;
    Ok(AprioriBounds {
        ts: exp.file.ts,
        inertia_nominal: nom.link_inertia,
        inertia_rel_error: (m.link_inertia - 1.0).abs(),
        damping_abs_error: b_nom * (m.link_damping - 1.0).abs(),
        damping_max: b_nom * m.link_damping.max(1.0),
        // Disturbance plus the link's Coulomb/Stribeck friction (not in the model).
        disturbance_max: dist + (nom.joint.link_friction.static_level * m.friction).abs(),
        ref_vel_max: ref_amp * ref_omega,
        ref_acc_max: ref_amp * ref_omega * ref_omega,
        ref_jerk_max: ref_amp * ref_omega * ref_omega * ref_omega,
        torque_lag: 2.0 * inner.damping_ratio / inner.bandwidth,
        torque_error_floor: hysteresis_bound(&nom.joint.hysteresis) * m.hysteresis.abs(),
        torque_rel_error: (m.stiffness - 1.0).abs(),
        encoder_quantum: q,
        estimator_gain: nsa_control::estimator::smoothing(
            exp.file.estimator.link_cutoff_hz,
            exp.file.ts,
        ),
    })
}

/// The a-priori estimate of experiment 1's steady-state error for controller `law` (TSM or PD): the
/// declared model of the joint run before (and without) the full plant — the reduced loop with
/// the controller's nominal Ĵ, b̂, the file's mismatch factors on the link (J, b), the inner
/// loop as its first-order equivalent lag 2ζ/ω_n, the plant file's link friction and the
/// spring-curve error (1 − stiffness factor)·τ_k as extra torques, the same reference and
/// start (at rest on q_exp(t0)), the law fed the link velocity of the controller's
/// differentiating filter. Returns max |e| over the steady-state window and a description.
/// Hysteresis, encoder quantisation and the motor-torque limit are not in it.
pub fn declared_model_error(exp: &Experiment, law: &str) -> Result<(f64, String), VerifyError> {
    declared_model_error_with(exp, law, None)
}

/// [`declared_model_error`] with the TSM gains replaced by `gains` (as [`RunSpec::tsm`]).
pub fn declared_model_error_with(
    exp: &Experiment,
    law: &str,
    gains: Option<TsmParams>,
) -> Result<(f64, String), VerifyError> {
    let PlantParams::SingleJoint(nom) = &exp.nominal else {
        return Err(VerifyError::Setup(
            "the declared-model prediction needs the single joint".into(),
        ));
    };
    let ReferenceSpec::JointSine {
        amplitude,
        omega,
        phase,
        offset,
    } = &exp.file.reference
    else {
        return Err(VerifyError::Setup(
            "the declared-model prediction needs a joint-sine reference".into(),
        ));
    };
    let first = |v: &Vec<f64>| v.first().copied().unwrap_or(0.0);
    if first(phase) != 0.0 || first(offset) != 0.0 || exp.file.t0 != 0.0 {
        return Err(VerifyError::Setup(
            "the declared-model prediction needs a sine without phase and offset from t0 = 0"
                .into(),
        ));
    }
    let spec = RunSpec {
        law: law.into(),
        reaching: None,
        offset: 0.0,
        duration: exp.file.duration,
        tsm: gains,
    };
    // The PD runs with the file's TSM gains for the record of s (unused by its law).
    let (variant, params, reaching) = match law_of(exp, &spec)?.0 {
        OuterLaw::Tsm {
            params, reaching, ..
        } => (crate::reduced::OuterVariant::Corrected, params[0], reaching),
        OuterLaw::Pd { gains } => {
            let tsm = match law_of(
                exp,
                &RunSpec {
                    law: "tsm".into(),
                    ..spec.clone()
                },
            )?
            .0
            {
                OuterLaw::Tsm { params, .. } => params[0],
                _ => return Err(VerifyError::Setup("'tsm' is not a TSM law".into())),
            };
            (
                crate::reduced::OuterVariant::Pd(gains[0]),
                tsm,
                ReachingLaw::Saturated,
            )
        }
        // The paper's PD commands the motor torque directly, without the inner spring-torque
        // loop the reduced loop models: no declared-model prediction for it.
        OuterLaw::PdPaper { .. } => {
            return Err(VerifyError::Setup(format!(
                "'{}' (pd-paper) commands the motor torque directly; the reduced loop models the \
                 spring-torque loop of the tsm and pd-cascade laws only",
                spec.law
            )))
        }
    };
    let model = nsa_control::ControlModel::from_params(&exp.nominal)
        .map_err(|e| VerifyError::Setup(format!("controller model: {e}")))?;
    let lp = crate::reduced::ReducedLoop::from_model(model)?;
    let m = exp.file.mismatch;
    let (a, w) = (first(amplitude), first(omega));
    let lag = 2.0 * exp.file.inner.damping_ratio / exp.file.inner.bandwidth;
    let dist = exp
        .file
        .disturbance
        .as_ref()
        .map_or(0.0, |d| first(&d.bias).abs() + first(&d.amplitude).abs());
    if dist != 0.0 {
        return Err(VerifyError::Setup(
            "the declared-model prediction has no disturbance model yet".into(),
        ));
    }
    let case = crate::reduced::ReducedCase {
        tsm: params,
        reaching,
        e0: 0.0,
        e_dot0: 0.0,
        ref_amplitude: a,
        ref_omega: w,
        dist_amplitude: 0.0,
        dist_freq_hz: 0.0,
        dist_phase: 0.0,
        inertia_factor: m.link_inertia,
        damping_factor: m.link_damping,
        lag,
    };
    // At rest on q_exp(0) = 0 while the reference moves at Aω: e(0) = 0, ė(0) = Aω; the
    // reduced case starts at θ_l = r(0) − e0, θ̇_l = ṙ(0) − ė0, so ė0 = Aω.
    let case = crate::reduced::ReducedCase {
        e_dot0: a * w,
        ..case
    };
    let friction = nom.joint.link_friction;
    let stiff = m.stiffness;
    // The law sees the link velocity through the controller's differentiating filter (its
    // lag, 1/(2π f_c) = 6.4 ms at 25 Hz, adds to the inner loop's in the sliding dynamics).
    let lambda = nsa_control::estimator::smoothing(exp.file.estimator.link_cutoff_hz, exp.file.ts);
    let tr = lp.simulate_estimated(
        &case,
        exp.file.duration,
        variant,
        &move |_, qd, tau| -friction.force(qd) - (1.0 - stiff) * tau,
        Some(lambda),
    )?;
    let [lo, hi] = exp.file.steady_state_window;
    let e_max =
        tr.t.iter()
            .zip(&tr.e)
            .filter(|(t, _)| **t >= lo - 1e-12 && **t <= hi + 1e-12)
            .fold(0.0f64, |mm, (_, e)| mm.max(e.abs()));
    Ok((
        e_max,
        format!(
            "reduced loop with J = {:.2} J^, b = {:.2} b^, inner-loop lag {:.1} ms, link friction {} N·m, spring-curve error {:.0} %, link velocity through the {} Hz filter",
            m.link_inertia,
            m.link_damping,
            1e3 * lag,
            friction.static_level,
            100.0 * (1.0 - stiff).abs(),
            exp.file.estimator.link_cutoff_hz
        ),
    ))
}

/// The declared loop's self-sustained cycle for controller `law` (TSM gains `gains` as
/// [`RunSpec::tsm`]): the harmonic balance of [`nsa_experiment::describing::predict`] with the
/// hysteresis, computed from the model files alone. The loop is the full joint's sampled
/// linear loop (motor and link with the real spring's tangent at zero deflection, the two
/// velocity filters, the φ* rate filter, the inner loop's gains; the controller with its
/// nominal model, the real plant the nominal one with the file's factors), linearised at rest
/// at zero deflection (the single joint has no gravity; the forced motion's deflection stays
/// within a few mrad, where the NSA curve is at its tangent k1), with four nonlinear elements by their
/// describing functions: the inner loop's anti-windup clamp, the motor-torque limit, the
/// controller's inverse of the nominal spring curve and the real spring's Bouc–Wen
/// hysteresis (its declared k_h, A, β, γ times the file's factor, as an equivalent stiffness
/// and damping). It omits the friction, the encoders (quantisation and noise) and the forced
/// motion (the reference's slow swing of the deflection). Returns the largest cycle the
/// balance finds stable in amplitude in 0.5–60 Hz (None: no stable cycle) and the small-signal
/// spectral radius (the hysteresis at its initial slope k_h A).
pub fn declared_cycle(
    exp: &Experiment,
    law: &str,
    gains: Option<TsmParams>,
) -> Result<(Option<nsa_experiment::describing::CycleSolution>, f64), VerifyError> {
    let spec = RunSpec {
        law: law.into(),
        reaching: None,
        offset: 0.0,
        duration: exp.file.duration,
        tsm: gains,
    };
    let (outer, _) = law_of(exp, &spec)?;
    let opts = nsa_experiment::describing::DfOptions {
        hysteresis: true,
        ..Default::default()
    };
    let pred = nsa_experiment::describing::predict(exp, &outer, 0, [0.0; 3], &opts)
        .map_err(|e| VerifyError::Setup(format!("harmonic balance of '{law}': {e}")))?;
    let cycle = pred
        .solutions
        .iter()
        .filter(|c| c.stable)
        .max_by(|a, b| a.error_amplitude.total_cmp(&b.error_amplitude))
        .copied();
    Ok((cycle, pred.small_signal_spectral_radius))
}

/// The a-priori prediction of experiment 1's steady-state error for `law` (TSM gains `gains`):
/// the larger of the declared model's forced error ([`declared_model_error_with`]) and the
/// first-harmonic error amplitude of the declared loop's stable cycle ([`declared_cycle`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DeclaredPrediction {
    /// max(forced, cycle) \[rad\].
    pub predicted: f64,
    /// The declared model's max |e| over the steady-state window \[rad\].
    pub forced: f64,
    /// The predicted cycle (None: the balance has no stable one).
    pub cycle: Option<nsa_experiment::describing::CycleSolution>,
    /// The small-signal spectral radius of the declared loop.
    pub small_signal_radius: f64,
    /// The forced model's description.
    pub model_text: String,
}

impl DeclaredPrediction {
    /// The cycle in words: "cycle e1 … rad at … Hz" or "no stable cycle".
    pub fn cycle_text(&self) -> String {
        match &self.cycle {
            Some(c) => format!(
                "cycle |e|1 {:.3e} rad at {:.1} Hz (deflection {:.2e} rad, hysteresis k {:.1} N·m/rad, motor torque DF gain {:.2})",
                c.error_amplitude,
                c.frequency_hz,
                c.deflection_amplitude,
                c.hysteresis_stiffness,
                c.saturation_gain
            ),
            None => format!(
                "no stable cycle (small-signal radius {:.4})",
                self.small_signal_radius
            ),
        }
    }
}

/// [`DeclaredPrediction`] for `law` with the TSM gains `gains` (as [`RunSpec::tsm`]).
pub fn declared_prediction(
    exp: &Experiment,
    law: &str,
    gains: Option<TsmParams>,
) -> Result<DeclaredPrediction, VerifyError> {
    let (forced, model_text) = declared_model_error_with(exp, law, gains)?;
    let (cycle, small_signal_radius) = declared_cycle(exp, law, gains)?;
    let amp = cycle.map_or(0.0, |c| c.error_amplitude);
    Ok(DeclaredPrediction {
        predicted: forced.max(amp),
        forced,
        cycle,
        small_signal_radius,
        model_text,
    })
}

/// Evaluate a TSM trace of `exp` run with `spec` on [t0 + `from`, end].
pub fn check_trace(
    exp: &Experiment,
    spec: &RunSpec,
    full: &JointTrace,
    source: TraceSource,
    from: f64,
) -> Result<TraceReport, VerifyError> {
    let k0 = ((from / exp.file.ts).round().max(0.0) as usize).min(full.t.len());
    let tr = &full.from_sample(k0);
    let (law, _) = law_of(exp, spec)?;
    let OuterLaw::Tsm {
        params, reaching, ..
    } = law
    else {
        return Err(VerifyError::Setup(format!(
            "'{}' is not a TSM law",
            spec.law
        )));
    };
    let p = params[0];
    let PlantParams::SingleJoint(nom) = exp.nominal else {
        return Err(VerifyError::Setup(
            "trace checks need the single joint".into(),
        ));
    };
    if let Some(f) = &tr.failure {
        // The run's own error, not the symptom it leaves behind (an empty trace).
        return Err(VerifyError::Run {
            run: spec.law.clone(),
            detail: f.clone(),
        });
    }
    if tr.t.len() < 3 {
        return Err(VerifyError::Run {
            run: spec.law.clone(),
            detail: format!("trace too short ({} samples)", tr.t.len()),
        });
    }
    let ts = exp.file.ts;
    let m = exp.file.mismatch;
    let (amp, om, dist) = declared_reference_and_disturbance(exp);
    let ap = full_plant_apriori(exp, &nom, amp, om, dist)?;
    let n = tr.t.len();
    let maxabs = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    // Measured maxima: reported beside the a-priori state bounds, never used in them.
    let measured = measured_maxima(tr, &p, reaching, ts);
    // The prediction starts from the state at the window start (its initial condition);
    // every bound after that is a priori. Where the declared plant's bounds have no fixed
    // point there is no prediction, and the checks say so instead of fitting one.
    let pred = crate::reduced::predict(&p, reaching, &ap, tr.s[0], tr.e_true[0]);
    let model = match &pred {
        Ok(_) => PredictionModel::FullPlant,
        Err(e) => PredictionModel::NotCovered {
            reason: e.to_string(),
        },
    };
    let k_true = 1.0 / m.link_inertia;
    let d_bar: Vec<f64> =
        tr.s.windows(2)
            .map(|w| (w[1] - w[0]) / ts - k_true * p.reaching_rate(w[0], reaching))
            .collect();
    let (e_dot_true, s_true) = true_surface(exp, tr, &p)?;
    // Measured |s_true − s_ctrl| (reported); the checks use its a-priori bound W_s.
    let w_max = s_true
        .iter()
        .zip(&tr.s)
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));

    let rt = ReducedTrace {
        t: tr.t.clone(),
        s: tr.s.clone(),
        e: tr.e.clone(),
        e_dot: tr.e_dot.clone(),
        d_bar,
        maxima: measured,
    };
    // Rate fit only well above the link encoder's quantum (30 counts).
    let floor = 30.0 * nom.joint.encoder.link_resolution(false);
    let duration = tr.t[n - 1] - tr.t[0] + ts;
    let checks = match &pred {
        Ok(pr) => {
            let truth = Truth {
                e: &tr.e_true,
                e_dot: &e_dot_true,
                s: &s_true,
                w_max: pr.bound.states.surface_error,
            };
            evaluate_trace(&p, &pr.bound, &pr.band, &rt, duration, floor, Some(truth))
        }
        Err(_) => crate::reduced::unpredicted(&rt, &tr.e_true, duration),
    };
    let sliding_ratio_min = s_true
        .iter()
        .zip(&tr.e_true)
        .filter(|(_, e)| e.abs() >= floor)
        .map(|(s, e)| s.abs() / (p.alpha * e.abs()))
        .fold(f64::NAN, f64::min);
    let tail = &tr.e_true[(3 * n) / 4..];
    Ok(TraceReport {
        source,
        law: spec.law.clone(),
        reaching,
        tsm: p,
        apriori: ap,
        measured,
        formula_d_max: checks.bound.d_max,
        w_max,
        sliding_ratio_min,
        checks,
        model,
        window_start: from,
        e_true_tail_max: maxabs(tail),
    })
}

/// The single joint's declared reference amplitude and frequency and disturbance level (bias +
/// amplitude), the inputs of the a-priori bounds.
fn declared_reference_and_disturbance(exp: &Experiment) -> (f64, f64, f64) {
    let (amp, om) = match &exp.file.reference {
        ReferenceSpec::JointSine {
            amplitude, omega, ..
        } => (
            amplitude.first().copied().unwrap_or(0.0).abs(),
            omega.first().copied().unwrap_or(0.0).abs(),
        ),
        ReferenceSpec::CartesianCircle { .. } => (0.0, 0.0),
    };
    let dist = exp.file.disturbance.as_ref().map_or(0.0, |d| {
        d.bias.first().copied().unwrap_or(0.0).abs()
            + d.amplitude.first().copied().unwrap_or(0.0).abs()
    });
    (amp, om, dist)
}

/// The maxima measured on the trace `tr` (sample period `ts`).
fn measured_maxima(
    tr: &JointTrace,
    p: &TsmParams,
    reaching: ReachingLaw,
    ts: f64,
) -> MeasuredMaxima {
    let maxabs = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let diffmax = |v: &[f64]| {
        v.windows(2)
            .fold(0.0f64, |a, w| a.max(((w[1] - w[0]) / ts).abs()))
    };
    MeasuredMaxima {
        e_dot: maxabs(&tr.e_dot),
        e_ddot: diffmax(&tr.e_dot),
        link_velocity: maxabs(&tr.qd),
        link_acceleration: diffmax(&tr.qd),
        required_error_acc: tr.e.iter().zip(&tr.e_dot).fold(0.0f64, |a, (e, ed)| {
            a.max(p.required_error_acceleration(*e, *ed, reaching).abs())
        }),
        torque_error: tr
            .tau_k
            .iter()
            .zip(&tr.tau_k_star)
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs())),
    }
}

/// The true ė and s per sample of `tr` (from the plant's link state and the analytic
/// reference).
fn true_surface(
    exp: &Experiment,
    tr: &JointTrace,
    p: &TsmParams,
) -> Result<(Vec<f64>, Vec<f64>), VerifyError> {
    let n = tr.t.len();
    let mut e_dot_true = Vec::with_capacity(n);
    let mut s_true = Vec::with_capacity(n);
    for k in 0..n {
        let r = exp
            .reference
            .sample(tr.t[k])
            .map_err(|e| VerifyError::Setup(format!("reference: {e}")))?;
        let ed = r.qd[0] - tr.qd[k];
        e_dot_true.push(ed);
        s_true.push(p.surface(tr.e_true[k], ed));
    }
    Ok((e_dot_true, s_true))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nsa_master::system::StartValue;

    fn exp() -> Experiment {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/single-joint-sine.toml");
        Experiment::load(&p).expect("experiment")
    }

    /// A run that failed is reported with its own error, not with the empty trace it left.
    #[test]
    fn a_failed_run_reports_its_own_error() {
        let spec = RunSpec {
            law: "tsm".into(),
            reaching: None,
            offset: 0.0,
            duration: 1.0,
            tsm: None,
        };
        let failed = JointTrace {
            failure: Some("co-simulation stopped: cannot open x.fmu".into()),
            ..Default::default()
        };
        let err = check_trace(&exp(), &spec, &failed, TraceSource::Cosimulation, 0.0)
            .expect_err("a failed run is no trace");
        let text = err.to_string();
        assert!(text.contains("cannot open x.fmu"), "{text}");
        assert!(!text.contains("too short"), "{text}");
    }

    fn float(v: Option<&StartValue>) -> f64 {
        match v {
            Some(StartValue::Float(x)) => *x,
            other => panic!("not a float start value: {other:?}"),
        }
    }

    /// The shared generator gets what the run varies: law, gains, reaching function, initial
    /// error, length, recorded variables.
    #[test]
    fn system_file_carries_the_run_spec() {
        let exp = exp();
        let fmus = FmuPaths {
            controller: PathBuf::from("/x/C.fmu"),
            plant: PathBuf::from("/x/P.fmu"),
        };
        let (_, base) = law_of(
            &exp,
            &RunSpec {
                law: "tsm".into(),
                reaching: None,
                offset: 0.0,
                duration: 1.0,
                tsm: None,
            },
        )
        .expect("law");
        let OuterLawSpec::Tsm { joints, .. } = base else {
            panic!("tsm is not a TSM law");
        };
        let mut gains = joints[0];
        gains.alpha *= 3.0;
        let spec = RunSpec {
            law: "tsm".into(),
            reaching: Some(ReachingLaw::Power),
            offset: 0.25,
            duration: 2.5,
            tsm: Some(gains),
        };
        let record = joint_record();
        let text = system_file(&exp, &spec, &fmus, &record).expect("system file");
        let sys = nsa_master::SystemSpec::from_toml(&text, Path::new("/x/s.toml")).expect("toml");
        let c = &sys.instances["controller"];
        let p = &sys.instances["plant"];
        assert_eq!(c.fmu, fmus.controller);
        assert_eq!(p.fmu, fmus.plant);
        assert_eq!(
            c.start.0[0].0, "configuration",
            "configuration must come first"
        );
        assert_eq!(c.start.get("reaching"), Some(&StartValue::Int(1)));
        assert_eq!(c.start.get("law"), Some(&StartValue::Int(0)));
        assert_eq!(float(c.start.get("alpha[1]")), gains.alpha);
        let q_ref = ref_q0(&exp).expect("reference")[0];
        assert_eq!(float(p.start.get("q0[1]")), q_ref - 0.25);
        let s = &sys.simulation;
        assert_eq!(s.stop - s.start, 2.5);
        assert_eq!(s.step, exp.file.ts);
        assert_eq!(s.algorithm, nsa_master::system::Algorithm::Jacobi);
        assert_eq!(s.output_interval, None);
        assert_eq!(s.record.as_deref(), Some(record.as_slice()));
        assert!(text.contains("power reaching law"), "{text}");

        // The paper-literal controller keeps its mode.
        let lit = RunSpec {
            law: "tsm-paper-literal".into(),
            reaching: None,
            offset: 0.1,
            duration: 1.0,
            tsm: None,
        };
        let text = system_file(&exp, &lit, &fmus, &record).expect("system file");
        let sys = nsa_master::SystemSpec::from_toml(&text, Path::new("/x/s.toml")).expect("toml");
        assert_eq!(
            sys.instances["controller"].start.get("law"),
            Some(&StartValue::Int(2))
        );
    }
}
