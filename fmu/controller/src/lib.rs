//! `NsaController`: the sampled controller of nsa-control as an FMI 2.0 Co-Simulation FMU.
//!
//! # Laws (Integer parameter `law`)
//! - 0: TSM, the re-derived law of Eq. (13)-(16) (outer TSM commands a spring torque, the inner
//!   loop of `nsa_control::inner` tracks it);
//! - 1: `pd-cascade` (alias `pd`): PD baseline (plus gravity compensation) with the same inner
//!   loop;
//! - 2: **paper-literal TSM**: Eq. (15) exactly as printed, applied directly as the motor
//!   torque. Kept to show that the printed law fails; do not use it to control anything;
//! - 3: `pd-paper`: the paper's §5 baseline, a PD on the link-encoder error commanding the motor
//!   torque directly (no inner loop, no gravity compensation); gains `kp[j]`, `kd[j]` as for 1.
//!
//! # Sampling (period `Ts`, default 1 ms): zero-order hold
//! Sample instants are t_k = t_start + k Ts (a communication point within 1e-6 Ts of t_k counts
//! as t_k). The outputs change only when a new sample is taken, and a sample at t_k is taken
//! from the inputs present at t_k:
//! - at a sample instant, after an input was set at that instant (`fmi2SetReal` of the encoder
//!   readings y_k), `fmi2GetReal` of `tau_m[j]` returns u_k = C(state, y_k), computed without
//!   committing (the outputs depend directly on the inputs: ModelStructure says so; they are
//!   `variability="discrete"`: held between samples);
//! - `fmi2DoStep(t_k, h)` commits that sample from the inputs present at the step (and any
//!   further sample instant inside (t_k, t_k + h), with the inputs held);
//! - after the step the outputs **hold** the committed u_k until an input is set after that
//!   commit: reading them at t_k+1 before new inputs arrived returns u_k, not C(state_k+1, y_k)
//!   (a sample of t_k+1 from the stale y_k, which no monolithic loop ever computes). A
//!   Gauss–Seidel master that steps the controller first and then passes its outputs to the
//!   plant thus hands the plant the same u_k the monolithic loop uses.
//!
//! So a master that sets y, gets u and steps both FMUs at 1 kHz (Jacobi, or Gauss–Seidel with
//! the controller first) reproduces the monolithic loop
//! `u_k = controller.sample(t_k, y_k); plant.advance(Ts, u_k)` exactly. The start values of
//! the inputs count as set at the start time.
//!
//! # Reference
//! Built in (`reference` = 0: joint sines A sin(ω t + φ) + o; 1: Cartesian circle through the
//! closed-form inverse kinematics), or external (`use_external_reference` = true: the inputs
//! `q_ref[j]`, `qd_ref[j]`, `qdd_ref[j]` at the sample instant).
//!
//! # Parameters
//! Every gain, the sample period, the reference parameters and the nominal plant-model
//! parameters the law uses (drive inertias, damping and ratios, torque limits, springs, link
//! damping, masses, geometry, cable: `plant_params`, the same declaration as the plant FMU),
//! with defaults from the compiled-in `models/*.toml`. The gain defaults
//! are this adapter's choice (no experiment file held them when it was written); experiments
//! set their own values through the parameters.

use nsa_control::{
    ControlModel, ControlOutput, Controller, ControllerConfig, ControllerState, EstimatorParams,
    InnerGains, OuterLaw, OuterLawSpec, PdGains, ReachingLaw, Reference, ReferenceSpec, TsmMode,
    TsmParams, CONTROLLER_STATE_LEN,
};
use nsa_fmi2::description::DefaultExperiment;
use nsa_fmi2::export::{
    CoSimModel, Exported, ModelError, ModelInfo, SetResult, StateError, StateReader, StateWriter,
    TableBuilder,
};
use nsa_plant::{EncoderReadings, PlantParams, RobotParams, SingleJointParams, MAX_JOINTS};

/// The plant-model parameters shared with the plant FMU (one file, compiled into both).
#[path = "../../plant/src/plant_params.rs"]
mod plant_params;

/// `models/nsa-joint.toml`, compiled in.
pub const SINGLE_JOINT_TOML: &str = include_str!("../../../models/nsa-joint.toml");
/// `models/robot-3dof.toml`, compiled in.
pub const ROBOT_TOML: &str = include_str!("../../../models/robot-3dof.toml");

/// `law` values.
pub const LAW_TSM: i32 = 0;
pub const LAW_PD: i32 = 1;
pub const LAW_TSM_PAPER_LITERAL: i32 = 2;
/// `law` = 3: the paper's PD (`pd-paper`), τ_m = K_p e + K_d ė straight to the motor.
pub const LAW_PD_PAPER: i32 = 3;
/// `reference` values.
pub const REF_JOINT_SINE: i32 = 0;
pub const REF_CIRCLE: i32 = 1;

/// Relative (to Ts) tolerance for recognising a communication point as a sample instant; also
/// the tolerance of `fmi2DoStep`'s communication point check: `SAMPLE_TOL * Ts` seconds.
pub const SAMPLE_TOL: f64 = 1e-6;

/// The smallest sample period `Ts` the FMU accepts (declared as its `min`): smaller periods
/// cost more than a million samples per simulated second.
pub const MIN_TS: f64 = 1e-6;

/// The most controller samples one `fmi2DoStep` computes (including the catch-up from the
/// controller's own clock to the communication point); a step that needs more is refused with
/// `fmi2Error` (FMI 2.0 §4.2.2), so every call does bounded work.
pub const MAX_SAMPLES_PER_STEP: u64 = 1_000_000;

fn default_params() -> (SingleJointParams, RobotParams) {
    let rig = match PlantParams::from_toml_str(SINGLE_JOINT_TOML, "models/nsa-joint.toml") {
        Ok(PlantParams::SingleJoint(p)) => p,
        // A build-time constant, guarded by the unit test `compiled_in_model_files_parse`.
        other => panic!("models/nsa-joint.toml is not a single-joint file: {other:?}"),
    };
    let robot = match PlantParams::from_toml_str(ROBOT_TOML, "models/robot-3dof.toml") {
        Ok(PlantParams::Robot3dof(p)) => p,
        other => panic!("models/robot-3dof.toml is not a robot file: {other:?}"),
    };
    (rig, robot)
}

/// Built-in circle parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    pub centre: [f64; 3],
    pub radius: f64,
    pub period: f64,
    pub u: [f64; 3],
    pub v: [f64; 3],
    pub start_angle: f64,
    pub ramp_time: f64,
}

/// The FMU model.
#[derive(Debug, Clone)]
pub struct ControllerFmu {
    pub configuration: i32,
    rig: SingleJointParams,
    robot: RobotParams,
    pub law: i32,
    pub reaching: i32,
    pub ts: f64,
    pub tsm: [TsmParams; MAX_JOINTS],
    pub pd: [PdGains; MAX_JOINTS],
    pub inner: InnerGains,
    pub estimator: EstimatorParams,
    pub reference: i32,
    pub amplitude: [f64; 3],
    pub omega: [f64; 3],
    pub phase: [f64; 3],
    pub offset: [f64; 3],
    pub circle: Circle,
    pub use_external_reference: bool,
    // inputs
    pub enc_l: [f64; 3],
    pub enc_m: [f64; 3],
    pub q_ref: [f64; 3],
    pub qd_ref: [f64; 3],
    pub qdd_ref: [f64; 3],
    // run state
    t0: f64,
    now: f64,
    k_next: u64,
    /// An input was set since the last committed sample (or since initialization): a get at
    /// a sample instant takes a new (uncommitted) sample; otherwise the outputs hold.
    inputs_fresh: bool,
    ctrl: Option<Controller>,
    held: ControlOutput,
    out: ControlOutput,
    /// The last uncommitted sample `calculate_values` computed, for `do_step` to commit
    /// instead of computing it again (see [`PendingSample`]).
    pending: Option<PendingSample>,
}

/// A sample computed (by `calculate_values`) but not committed: u_k and the next controller
/// state for sample index `k` from the inputs whose bit patterns are `inputs`.
///
/// `Controller::compute` is a pure function of the controller (parameters and committed
/// state), t_k and the inputs, so when `do_step` commits sample `k` and the inputs are still
/// bitwise these, committing this result is bitwise identical to computing it again. Anything
/// that changes the controller (a parameter set, a rebuild, a state restore, initialization)
/// drops it; a commit consumes it.
#[derive(Debug, Clone, Copy)]
struct PendingSample {
    k: u64,
    inputs: [[u64; 3]; 5],
    out: ControlOutput,
    next: ControllerState,
}

impl Default for ControllerFmu {
    fn default() -> Self {
        let (rig, robot) = default_params();
        let tsm = TsmParams {
            alpha: 20.0,
            beta: 1.0,
            chi: 0.1,
            gamma: 1.5,
            alpha_t: 20.0,
            beta_t: 2.0,
            rho: 0.5,
            delta: 0.05,
        };
        ControllerFmu {
            configuration: 1,
            rig,
            robot,
            law: LAW_TSM,
            reaching: 0,
            ts: 1e-3,
            tsm: [tsm; 3],
            pd: [PdGains { kp: 20.0, kd: 1.0 }; 3],
            inner: InnerGains {
                bandwidth: 200.0,
                damping_ratio: 1.0,
                deflection_rate_cutoff_hz: 50.0,
            },
            estimator: EstimatorParams {
                link_cutoff_hz: 50.0,
                motor_cutoff_hz: 100.0,
            },
            reference: REF_JOINT_SINE,
            amplitude: [0.5, 0.3, 0.05],
            omega: [2.0, 2.0, 2.0],
            phase: [0.0; 3],
            offset: [0.0, 0.0, 0.1],
            circle: Circle {
                centre: [0.35, 0.0, 0.35],
                radius: 0.05,
                period: 4.0,
                u: [0.0, 1.0, 0.0],
                v: [0.0, 0.0, 1.0],
                start_angle: 0.0,
                ramp_time: 1.0,
            },
            use_external_reference: false,
            enc_l: [0.0; 3],
            enc_m: [0.0; 3],
            q_ref: [0.0; 3],
            qd_ref: [0.0; 3],
            qdd_ref: [0.0; 3],
            t0: 0.0,
            now: 0.0,
            k_next: 0,
            inputs_fresh: true,
            ctrl: None,
            held: ControlOutput::default(),
            out: ControlOutput::default(),
            pending: None,
        }
    }
}

fn err(e: impl std::fmt::Display) -> ModelError {
    ModelError::Error(e.to_string())
}

/// A sine with ω = 1 whose value and first two derivatives at `t` are (q, qd, qdd): the
/// external reference expressed in the controller's reference type.
fn sine_through(t: f64, q: f64, qd: f64, qdd: f64) -> (f64, f64, f64) {
    // A sin θ = -qdd, A cos θ = qd, offset = q - A sin θ = q + qdd, phase = θ - t.
    let a = qd.hypot(qdd);
    let theta = (-qdd).atan2(qd);
    (a, theta - t, q + qdd)
}

impl ControllerFmu {
    fn n(&self) -> usize {
        if self.configuration == 0 {
            1
        } else {
            3
        }
    }

    fn plant_params(&self) -> PlantParams {
        if self.configuration == 0 {
            PlantParams::SingleJoint(self.rig)
        } else {
            PlantParams::Robot3dof(self.robot)
        }
    }

    fn config(&self) -> Result<ControllerConfig, ModelError> {
        let n = self.n();
        let spec = match self.law {
            LAW_PD => OuterLawSpec::Pd {
                joints: self.pd[..n].to_vec(),
            },
            LAW_PD_PAPER => OuterLawSpec::PdPaper {
                joints: self.pd[..n].to_vec(),
            },
            l => OuterLawSpec::Tsm {
                joints: self.tsm[..n].to_vec(),
                mode: if l == LAW_TSM_PAPER_LITERAL {
                    TsmMode::PaperLiteral
                } else {
                    TsmMode::Corrected
                },
                reaching: if self.reaching == 1 {
                    ReachingLaw::Power
                } else {
                    ReachingLaw::Saturated
                },
            },
        };
        Ok(ControllerConfig {
            ts: self.ts,
            law: OuterLaw::from_spec(&spec, n).map_err(err)?,
            inner: self.inner,
            estimator: self.estimator,
        })
    }

    fn reference_spec(&self) -> ReferenceSpec {
        let n = self.n();
        if self.reference == REF_CIRCLE {
            let c = self.circle;
            ReferenceSpec::CartesianCircle {
                centre: c.centre,
                radius: c.radius,
                period: c.period,
                u: c.u,
                v: c.v,
                start_angle: c.start_angle,
                ramp_time: c.ramp_time,
            }
        } else {
            ReferenceSpec::JointSine {
                amplitude: self.amplitude[..n].to_vec(),
                omega: self.omega[..n].to_vec(),
                phase: self.phase[..n].to_vec(),
                offset: self.offset[..n].to_vec(),
            }
        }
    }

    fn build(&mut self) -> Result<(), ModelError> {
        let model = ControlModel::from_params(&self.plant_params()).map_err(err)?;
        let reference = Reference::new(&self.reference_spec(), self.n(), model.kinematics())
            .map_err(|e| ModelError::Error(format!("reference: {e}")))?;
        let c = Controller::new(self.config()?, model, reference).map_err(err)?;
        self.ctrl = Some(c);
        self.pending = None;
        Ok(())
    }

    fn touch(&mut self) -> SetResult {
        self.ctrl = None;
        self.pending = None;
        Ok(())
    }

    /// The bit patterns of every input `compute` reads.
    fn input_bits(&self) -> [[u64; 3]; 5] {
        let bits = |a: &[f64; 3]| a.map(f64::to_bits);
        [
            bits(&self.enc_l),
            bits(&self.enc_m),
            bits(&self.q_ref),
            bits(&self.qd_ref),
            bits(&self.qdd_ref),
        ]
    }

    /// The sample k_next from the current inputs, in `self.pending`: kept if it was computed
    /// from these very inputs (bitwise) by the same controller, else computed now. (Borrowed,
    /// not returned by value: the sample is some 600 bytes.)
    fn sample_next(&mut self) -> Result<&PendingSample, ModelError> {
        let inputs = self.input_bits();
        let fresh = matches!(
            &self.pending,
            Some(p) if p.k == self.k_next && p.inputs == inputs && self.ctrl.is_some()
        );
        if !fresh {
            let (out, next) = self.compute(self.t_next())?;
            self.pending = Some(PendingSample {
                k: self.k_next,
                inputs,
                out,
                next,
            });
        }
        self.pending
            .as_ref()
            .ok_or_else(|| ModelError::Error("no pending sample".into()))
    }

    fn controller(&mut self) -> Result<&Controller, ModelError> {
        if self.ctrl.is_none() {
            self.build()?;
        }
        self.ctrl
            .as_ref()
            .ok_or_else(|| ModelError::Error("controller not built".into()))
    }

    /// The time of the next sample instant t_k.
    fn t_next(&self) -> f64 {
        self.t0 + self.k_next as f64 * self.ts
    }

    fn is_sample_instant(&self, t: f64) -> bool {
        (t - self.t_next()).abs() <= SAMPLE_TOL * self.ts
    }

    /// u_k and the next controller state for the sample at t_k with the current inputs.
    fn compute(&mut self, tk: f64) -> Result<(ControlOutput, ControllerState), ModelError> {
        let n = self.n();
        let y = EncoderReadings {
            n_joints: n,
            motor: self.enc_m,
            link: self.enc_l,
        };
        let external = self.use_external_reference;
        let (q, qd, qdd) = (self.q_ref, self.qd_ref, self.qdd_ref);
        let c = self.controller()?;
        if !external {
            return c.compute(tk, &y).map_err(err);
        }
        let mut sine = Reference::Sine {
            n,
            amplitude: [0.0; 3],
            omega: [1.0; 3],
            phase: [0.0; 3],
            offset: [0.0; 3],
        };
        if let Reference::Sine {
            amplitude,
            phase,
            offset,
            ..
        } = &mut sine
        {
            for i in 0..n {
                (amplitude[i], phase[i], offset[i]) = sine_through(tk, q[i], qd[i], qdd[i]);
            }
        }
        let mut ext = Controller::new(*c.config(), *c.model(), sine).map_err(err)?;
        ext.set_state(*c.state());
        ext.compute(tk, &y).map_err(err)
    }
}

// ---- accessors: const generic joint index so that each is a plain fn pointer ----

type Get = fn(&ControllerFmu) -> f64;
type Set = fn(&mut ControllerFmu, f64) -> SetResult;

macro_rules! array_param {
    ($get:ident, $set:ident, |$m:ident| $place:expr) => {
        fn $get<const J: usize>($m: &ControllerFmu) -> f64 {
            $place[J]
        }
        fn $set<const J: usize>($m: &mut ControllerFmu, v: f64) -> SetResult {
            $place[J] = v;
            $m.touch()
        }
    };
}
macro_rules! joint_field {
    ($get:ident, $set:ident, $arr:ident . $field:ident) => {
        fn $get<const J: usize>(m: &ControllerFmu) -> f64 {
            m.$arr[J].$field
        }
        fn $set<const J: usize>(m: &mut ControllerFmu, v: f64) -> SetResult {
            m.$arr[J].$field = v;
            m.touch()
        }
    };
}
macro_rules! input {
    ($get:ident, $set:ident, $arr:ident) => {
        fn $get<const J: usize>(m: &ControllerFmu) -> f64 {
            m.$arr[J]
        }
        fn $set<const J: usize>(m: &mut ControllerFmu, v: f64) -> SetResult {
            m.$arr[J] = v;
            m.inputs_fresh = true;
            Ok(())
        }
    };
}
macro_rules! three {
    ($g:ident, $s:ident) => {
        [($g::<0>, $s::<0>), ($g::<1>, $s::<1>), ($g::<2>, $s::<2>)] as [(Get, Set); 3]
    };
    ($g:ident) => {
        [$g::<0>, $g::<1>, $g::<2>] as [Get; 3]
    };
}

joint_field!(alpha, set_alpha, tsm.alpha);
joint_field!(beta, set_beta, tsm.beta);
joint_field!(chi, set_chi, tsm.chi);
joint_field!(gamma, set_gamma, tsm.gamma);
joint_field!(alpha_t, set_alpha_t, tsm.alpha_t);
joint_field!(beta_t, set_beta_t, tsm.beta_t);
joint_field!(rho, set_rho, tsm.rho);
joint_field!(delta, set_delta, tsm.delta);
joint_field!(kp, set_kp, pd.kp);
joint_field!(kd, set_kd, pd.kd);
array_param!(amp, set_amp, |m| m.amplitude);
array_param!(omg, set_omg, |m| m.omega);
array_param!(phs, set_phs, |m| m.phase);
array_param!(ofs, set_ofs, |m| m.offset);
array_param!(centre, set_centre, |m| m.circle.centre);
array_param!(cu, set_cu, |m| m.circle.u);
array_param!(cv, set_cv, |m| m.circle.v);
input!(enc_l, set_enc_l, enc_l);
input!(enc_m, set_enc_m, enc_m);
input!(q_ref, set_q_ref, q_ref);
input!(qd_ref, set_qd_ref, qd_ref);
input!(qdd_ref, set_qdd_ref, qdd_ref);

fn tau_m<const J: usize>(m: &ControllerFmu) -> f64 {
    m.out.motor_torque[J]
}
macro_rules! diag {
    ($get:ident, $field:ident) => {
        fn $get<const J: usize>(m: &ControllerFmu) -> f64 {
            m.out.diagnostics.$field[J]
        }
    };
}
diag!(e, e);
diag!(e_dot, e_dot);
diag!(s, s);
diag!(tau_k_star, tau_k_star);
fn q_exp<const J: usize>(m: &ControllerFmu) -> f64 {
    m.out.diagnostics.reference.q[J]
}

fn unit3(j: usize, revolute: &'static str, prismatic: &'static str) -> &'static str {
    if j == 2 {
        prismatic
    } else {
        revolute
    }
}

impl plant_params::HasPlantParams for ControllerFmu {
    fn configuration(&self) -> i32 {
        self.configuration
    }
    fn rig(&self) -> &SingleJointParams {
        &self.rig
    }
    fn rig_mut(&mut self) -> &mut SingleJointParams {
        &mut self.rig
    }
    fn robot(&self) -> &RobotParams {
        &self.robot
    }
    fn robot_mut(&mut self) -> &mut RobotParams {
        &mut self.robot
    }
    fn touch(&mut self) -> SetResult {
        ControllerFmu::touch(self)
    }
}

const INPUTS: [&str; 15] = [
    "enc_l[1]",
    "enc_l[2]",
    "enc_l[3]",
    "enc_m[1]",
    "enc_m[2]",
    "enc_m[3]",
    "q_ref[1]",
    "q_ref[2]",
    "q_ref[3]",
    "qd_ref[1]",
    "qd_ref[2]",
    "qd_ref[3]",
    "qdd_ref[1]",
    "qdd_ref[2]",
    "qdd_ref[3]",
];

impl CoSimModel for ControllerFmu {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "NsaController".into(),
            model_identifier: "NsaController".into(),
            description: "Sampled TSM (Eq. (13)-(16)) / PD controller of the NSA robot, with the paper-literal law as a marked mode".into(),
            author: "nsa-cosim".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            license: "MIT OR Apache-2.0".into(),
            default_experiment: DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(2.0),
                tolerance: None,
                step_size: Some(1e-3),
            },
            variable_step: true,
        }
    }

    fn variables(t: &mut TableBuilder<Self>) {
        t.documentation(include_str!("../documentation.html"));
        t.integer("configuration", "0 = single-joint rig (1 joint), 1 = 3-DOF robot (3 joints); selects the nominal model from models/*.toml")
            .parameter()
            .min(0)
            .max(1)
            .access(|m| m.configuration, |m, v| {
                m.configuration = v;
                m.touch()
            });
        t.integer("law", "0 = TSM (re-derived Eq. (13)-(16)), 1 = PD-CASCADE (PD through the inner spring-torque loop, alias pd), 2 = PAPER-LITERAL TSM (Eq. (15) as printed; expected to fail), 3 = PD-PAPER (the paper's PD on the link error straight to the motor torque; gains kp, kd)")
            .parameter()
            .min(0)
            .max(3)
            .access(|m| m.law, |m, v| {
                m.law = v;
                m.touch()
            });
        t.integer("reaching", "TSM reaching law: 0 = saturated psi = sat(s/delta) (Eq. (16)), 1 = power sig(s)^rho (Eq. (14))")
            .parameter()
            .min(0)
            .max(1)
            .access(|m| m.reaching, |m, v| {
                m.reaching = v;
                m.touch()
            });
        t.real(
            "Ts",
            "Sample period (outputs are held between sample instants)",
        )
        .parameter()
        .unit("s")
        .min(MIN_TS)
        .access(
            |m| m.ts,
            |m, v| {
                if !(v.is_finite() && v >= MIN_TS) {
                    return Err(format!("Ts = {v} must be a finite period >= {MIN_TS} s"));
                }
                m.ts = v;
                m.touch()
            },
        );
        type Tsm = (&'static str, &'static str, &'static str, [(Get, Set); 3]);
        let tsm: [Tsm; 8] = [
            (
                "alpha",
                "TSM alpha > 0, Eq. (13)",
                "1",
                three!(alpha, set_alpha),
            ),
            (
                "beta",
                "TSM beta > 0, Eq. (13)",
                "s",
                three!(beta, set_beta),
            ),
            ("chi", "TSM chi > 0, Eq. (13)", "1", three!(chi, set_chi)),
            (
                "gamma",
                "TSM 1 < gamma < 2, Eq. (13)",
                "1",
                three!(gamma, set_gamma),
            ),
            (
                "alpha_t",
                "TSM reaching gain alpha~ > 0, Eq. (14)",
                "1",
                three!(alpha_t, set_alpha_t),
            ),
            (
                "beta_t",
                "TSM reaching gain beta~ > 0, Eq. (14)",
                "1",
                three!(beta_t, set_beta_t),
            ),
            (
                "rho",
                "TSM 0 < rho < 1, Eq. (14)",
                "1",
                three!(rho, set_rho),
            ),
            (
                "delta",
                "TSM boundary layer delta > 0, Eq. (16)",
                "1",
                three!(delta, set_delta),
            ),
        ];
        for (name, desc, _unit, acc) in tsm {
            for (j, (g, s)) in acc.into_iter().enumerate() {
                t.real(&format!("{name}[{}]", j + 1), desc)
                    .parameter()
                    .access(g, s);
            }
        }
        for (j, (g, s)) in three!(kp, set_kp).into_iter().enumerate() {
            t.real(&format!("kp[{}]", j + 1), "PD proportional gain K_p > 0")
                .parameter()
                .unit(unit3(j, "N.m/rad", "N/m"))
                .access(g, s);
        }
        for (j, (g, s)) in three!(kd, set_kd).into_iter().enumerate() {
            t.real(&format!("kd[{}]", j + 1), "PD derivative gain K_d >= 0")
                .parameter()
                .unit(unit3(j, "N.m.s/rad", "N.s/m"))
                .access(g, s);
        }
        t.real(
            "inner_bandwidth",
            "Inner motor-position loop bandwidth omega_m",
        )
        .parameter()
        .unit("rad/s")
        .access(
            |m| m.inner.bandwidth,
            |m, v| {
                m.inner.bandwidth = v;
                m.touch()
            },
        );
        t.real("inner_damping_ratio", "Inner loop damping ratio zeta")
            .parameter()
            .access(
                |m| m.inner.damping_ratio,
                |m, v| {
                    m.inner.damping_ratio = v;
                    m.touch()
                },
            );
        t.real("deflection_rate_cutoff", "Cut-off of the phi* rate filter")
            .parameter()
            .unit("Hz")
            .access(
                |m| m.inner.deflection_rate_cutoff_hz,
                |m, v| {
                    m.inner.deflection_rate_cutoff_hz = v;
                    m.touch()
                },
            );
        t.real(
            "link_velocity_cutoff",
            "Cut-off of the link velocity estimator",
        )
        .parameter()
        .unit("Hz")
        .access(
            |m| m.estimator.link_cutoff_hz,
            |m, v| {
                m.estimator.link_cutoff_hz = v;
                m.touch()
            },
        );
        t.real(
            "motor_velocity_cutoff",
            "Cut-off of the motor velocity estimator",
        )
        .parameter()
        .unit("Hz")
        .access(
            |m| m.estimator.motor_cutoff_hz,
            |m, v| {
                m.estimator.motor_cutoff_hz = v;
                m.touch()
            },
        );
        // The nominal plant model the law uses (same names as in the plant FMU).
        plant_params::declare(t);
        // Reference.
        t.integer(
            "reference",
            "Built-in reference: 0 = joint sines, 1 = Cartesian circle through IK",
        )
        .parameter()
        .min(0)
        .max(1)
        .access(
            |m| m.reference,
            |m, v| {
                m.reference = v;
                m.touch()
            },
        );
        type Arr = (&'static str, &'static str, [(Get, Set); 3]);
        let sines: [Arr; 4] = [
            (
                "ref_amplitude",
                "Joint sine amplitude A",
                three!(amp, set_amp),
            ),
            (
                "ref_omega",
                "Joint sine angular frequency omega",
                three!(omg, set_omg),
            ),
            ("ref_phase", "Joint sine phase phi", three!(phs, set_phs)),
            ("ref_offset", "Joint sine offset o", three!(ofs, set_ofs)),
        ];
        for (name, desc, acc) in sines {
            for (j, (g, s)) in acc.into_iter().enumerate() {
                let unit = match name {
                    "ref_omega" => "rad/s",
                    "ref_phase" => "rad",
                    _ => unit3(j, "rad", "m"),
                };
                t.real(&format!("{name}[{}]", j + 1), desc)
                    .parameter()
                    .unit(unit)
                    .access(g, s);
            }
        }
        let circle: [Arr; 3] = [
            (
                "circle_centre",
                "Circle centre c",
                three!(centre, set_centre),
            ),
            (
                "circle_u",
                "Circle first in-plane unit vector u",
                three!(cu, set_cu),
            ),
            (
                "circle_v",
                "Circle second in-plane unit vector v",
                three!(cv, set_cv),
            ),
        ];
        for (name, desc, acc) in circle {
            for (j, (g, s)) in acc.into_iter().enumerate() {
                let p = t.real(&format!("{name}[{}]", j + 1), desc).parameter();
                let p = if name == "circle_centre" {
                    p.unit("m")
                } else {
                    p
                };
                p.access(g, s);
            }
        }
        t.real("circle_radius", "Circle radius R")
            .parameter()
            .unit("m")
            .access(
                |m| m.circle.radius,
                |m, v| {
                    m.circle.radius = v;
                    m.touch()
                },
            );
        t.real("circle_period", "Circle period 2 pi / Omega")
            .parameter()
            .unit("s")
            .access(
                |m| m.circle.period,
                |m, v| {
                    m.circle.period = v;
                    m.touch()
                },
            );
        t.real("circle_start_angle", "Circle phase at t = 0")
            .parameter()
            .unit("rad")
            .access(
                |m| m.circle.start_angle,
                |m, v| {
                    m.circle.start_angle = v;
                    m.touch()
                },
            );
        t.real(
            "circle_ramp_time",
            "Smooth-start ramp time T_r of the circle",
        )
        .parameter()
        .unit("s")
        .access(
            |m| m.circle.ramp_time,
            |m, v| {
                m.circle.ramp_time = v;
                m.touch()
            },
        );
        t.boolean(
            "use_external_reference",
            "Use the inputs q_ref, qd_ref, qdd_ref instead of the built-in reference",
        )
        .parameter()
        .access(
            |m| m.use_external_reference,
            |m, v| {
                m.use_external_reference = v;
                m.touch()
            },
        );
        // Inputs.
        type In = (
            &'static str,
            &'static str,
            &'static str,
            &'static str,
            [(Get, Set); 3],
        );
        let inputs: [In; 5] = [
            (
                "enc_l",
                "Measured link position (link encoder)",
                "rad",
                "m",
                three!(enc_l, set_enc_l),
            ),
            (
                "enc_m",
                "Measured motor position (motor encoder, rotor side)",
                "rad",
                "rad",
                three!(enc_m, set_enc_m),
            ),
            (
                "q_ref",
                "External reference position (if use_external_reference)",
                "rad",
                "m",
                three!(q_ref, set_q_ref),
            ),
            (
                "qd_ref",
                "External reference velocity",
                "rad/s",
                "m/s",
                three!(qd_ref, set_qd_ref),
            ),
            (
                "qdd_ref",
                "External reference acceleration",
                "rad/s2",
                "m/s2",
                three!(qdd_ref, set_qdd_ref),
            ),
        ];
        for (name, desc, ru, pu, acc) in inputs {
            for (j, (g, s)) in acc.into_iter().enumerate() {
                t.real(&format!("{name}[{}]", j + 1), desc)
                    .input()
                    .unit(unit3(j, ru, pu))
                    .access(g, s);
            }
        }
        // Outputs: all depend directly on the inputs at the sample instant, and are held
        // (discrete) between samples.
        type Out = (
            &'static str,
            &'static str,
            &'static str,
            &'static str,
            [Get; 3],
        );
        let outs: [Out; 6] = [
            (
                "tau_m",
                "Motor torque command (rotor side, saturated, held over the sample period)",
                "N.m",
                "N.m",
                three!(tau_m),
            ),
            ("e", "Tracking error e = q_exp - q", "rad", "m", three!(e)),
            (
                "e_dot",
                "Tracking error rate",
                "rad/s",
                "m/s",
                three!(e_dot),
            ),
            (
                "s",
                "Sliding variable s, Eq. (13) (0 for PD)",
                "rad",
                "m",
                three!(s),
            ),
            (
                "tau_k_star",
                "Commanded spring torque tau_k* (0 in paper-literal mode)",
                "N.m",
                "N",
                three!(tau_k_star),
            ),
            (
                "q_exp",
                "Reference position q_exp",
                "rad",
                "m",
                three!(q_exp),
            ),
        ];
        for (name, desc, ru, pu, gets) in outs {
            for (j, g) in gets.into_iter().enumerate() {
                t.real(&format!("{name}[{}]", j + 1), desc)
                    .output()
                    .discrete()
                    .unit(unit3(j, ru, pu))
                    .depends_on(&INPUTS)
                    .get(g);
            }
        }
    }

    fn enter_initialization(&mut self, start_time: f64) -> Result<(), ModelError> {
        self.t0 = start_time;
        self.now = start_time;
        self.k_next = 0;
        self.inputs_fresh = true;
        self.ctrl = None;
        self.pending = None;
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        self.controller()?;
        Ok(())
    }

    fn calculate_values(&mut self) -> Result<(), ModelError> {
        if self.inputs_fresh && self.is_sample_instant(self.now) {
            self.out = self.sample_next()?.out;
        } else {
            self.controller()?;
            self.out = self.held;
        }
        Ok(())
    }

    fn time_tolerance(&self) -> f64 {
        SAMPLE_TOL * self.ts
    }

    fn check_step(&self, t: f64, h: f64) -> Result<(), String> {
        // The samples do_step computes: t_k for k >= k_next while t_k < t + h - SAMPLE_TOL Ts.
        let n = ((t + h - SAMPLE_TOL * self.ts - self.t_next()) / self.ts).ceil();
        if n.is_nan() {
            return Err(format!(
                "the number of samples from the controller clock t_next = {} to t + h = {} (Ts = {}) is not a number (a restored FMU state?)",
                self.t_next(),
                t + h,
                self.ts
            ));
        }
        if n > MAX_SAMPLES_PER_STEP as f64 {
            return Err(format!(
                "the step from the controller clock t_next = {:?} to t + h = {:?} needs {n:e} samples of Ts = {} s, more than the limit of {MAX_SAMPLES_PER_STEP} per fmi2DoStep: use communicationStepSize <= {:e} s or a larger Ts",
                self.t_next(),
                t + h,
                self.ts,
                MAX_SAMPLES_PER_STEP as f64 * self.ts
            ));
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        // Every sample instant in [t, t + h) (within SAMPLE_TOL Ts), inputs held; check_step
        // bounded their number, the counter guards against a clock that does not advance.
        let mut committed = false;
        let mut samples = 0u64;
        while self.t_next() < t + h - SAMPLE_TOL * self.ts {
            samples += 1;
            if samples > MAX_SAMPLES_PER_STEP {
                return Err(ModelError::Error(format!(
                    "more than {MAX_SAMPLES_PER_STEP} samples in one step: the controller clock t_next = {:?} does not advance by Ts = {}",
                    self.t_next(),
                    self.ts
                )));
            }
            committed = true;
            self.sample_next()?;
            let missing = || ModelError::Error("no pending sample or controller".into());
            let p = self.pending.take().ok_or_else(missing)?;
            self.ctrl.as_mut().ok_or_else(missing)?.commit(p.next);
            self.held = p.out;
            self.k_next += 1;
        }
        self.now = t + h;
        // Inputs set after the last committed sample (e.g. between sample instants) are the
        // ones present at the next sample instant: only a commit makes them stale.
        if committed {
            self.inputs_fresh = false;
        }
        Ok(())
    }

    fn write_state(&self, w: &mut StateWriter) {
        // Every parameter and input, through the same table that drives fmi2Get/Set.
        if let Ok(table) = <Self as Exported>::table() {
            table.write_settable(self, w);
        }
        w.f64(self.t0);
        w.f64(self.now);
        w.u64(self.k_next);
        match &self.ctrl {
            None => w.bool(false),
            Some(c) => {
                w.bool(true);
                w.f64s(&c.state().to_vec());
            }
        }
        w.f64s(&self.held.motor_torque);
        let d = &self.held.diagnostics;
        for a in [&d.e, &d.e_dot, &d.s, &d.tau_k_star, &d.reference.q] {
            w.f64s(a);
        }
        w.bool(self.inputs_fresh);
    }

    fn read_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        let table = <Self as Exported>::table().map_err(|e| StateError::Invalid {
            offset: 0,
            what: e.to_string(),
        })?;
        table.read_settable(self, r)?;
        self.t0 = r.f64()?;
        self.now = r.f64()?;
        self.k_next = r.u64()?;
        let at = r.position();
        self.ctrl = None;
        self.pending = None;
        if r.bool()? {
            let mut s = Vec::with_capacity(CONTROLLER_STATE_LEN);
            for _ in 0..CONTROLLER_STATE_LEN {
                s.push(r.f64()?);
            }
            let st = ControllerState::from_slice(&s).map_err(|e| StateError::Invalid {
                offset: at,
                what: e.to_string(),
            })?;
            self.build().map_err(|e| StateError::Invalid {
                offset: at,
                what: e.to_string(),
            })?;
            if let Some(c) = self.ctrl.as_mut() {
                c.set_state(st);
            }
        }
        self.held.motor_torque = r.f64s::<3>()?;
        let d = &mut self.held.diagnostics;
        d.e = r.f64s::<3>()?;
        d.e_dot = r.f64s::<3>()?;
        d.s = r.f64s::<3>()?;
        d.tau_k_star = r.f64s::<3>()?;
        d.reference.q = r.f64s::<3>()?;
        // After the variables: their setters mark the inputs fresh.
        self.inputs_fresh = r.bool()?;
        Ok(())
    }
}

nsa_fmi2::export_fmu!(ControllerFmu);

#[cfg(test)]
mod tests {
    use super::*;
    use nsa_fmi2::export::build_table;

    #[test]
    fn compiled_in_model_files_parse() {
        let (rig, robot) = default_params();
        assert!(rig.link_inertia > 0.0 && robot.masses.gravity > 0.0);
    }

    #[test]
    fn defaults_build_a_controller_for_every_law_and_configuration() {
        for configuration in [0, 1] {
            for law in [LAW_TSM, LAW_PD, LAW_TSM_PAPER_LITERAL, LAW_PD_PAPER] {
                for reference in [REF_JOINT_SINE, REF_CIRCLE] {
                    if configuration == 0 && reference == REF_CIRCLE {
                        continue;
                    }
                    let mut m = ControllerFmu {
                        configuration,
                        law,
                        reference,
                        ..Default::default()
                    };
                    m.build().unwrap_or_else(|e| {
                        panic!("config {configuration} law {law} ref {reference}: {e}")
                    });
                }
            }
        }
    }

    #[test]
    fn table_outputs_depend_on_the_inputs() {
        let t = build_table::<ControllerFmu>().expect("valid table");
        let md = t.model_description();
        let n_in = md
            .model_variables
            .iter()
            .filter(|v| v.causality == nsa_fmi2::description::Causality::Input)
            .count();
        for o in &md.model_structure.outputs {
            assert_eq!(o.dependencies.as_ref().map(|d| d.len()), Some(n_in));
        }
    }

    /// Steps `m` from its time by one Ts; before the step, the encoders are set to `before`
    /// and the outputs computed (if `before` is given), then set to `y`.
    fn step_with(m: &mut ControllerFmu, before: Option<f64>, y: f64) -> ControlOutput {
        if let Some(b) = before {
            m.enc_l[0] = b;
            m.inputs_fresh = true;
            m.calculate_values().expect("calculate_values");
        }
        m.enc_l[0] = y;
        m.inputs_fresh = true;
        let t = m.now;
        m.do_step(t, m.ts).expect("do_step");
        m.held
    }

    #[test]
    fn do_step_commits_the_computed_sample_only_for_the_same_inputs() {
        let mut fresh = ControllerFmu {
            configuration: 0,
            ..Default::default()
        };
        fresh.enter_initialization(0.0).expect("init");
        fresh.exit_initialization().expect("init");
        let (mut cached, mut changed) = (fresh.clone(), fresh.clone());
        let bits = |m: &ControllerFmu| {
            let st = m
                .ctrl
                .as_ref()
                .map(|c| c.state().to_vec())
                .unwrap_or_default();
            let mut v: Vec<u64> = st.iter().map(|x| x.to_bits()).collect();
            v.extend(m.held.motor_torque.iter().map(|x| x.to_bits()));
            v.extend(m.held.diagnostics.s.iter().map(|x| x.to_bits()));
            v
        };
        for k in 0..50 {
            let y = 0.01 * (k as f64 * 0.3).sin();
            // Reference: no get before the step (the sample is computed in do_step).
            step_with(&mut fresh, None, y);
            // The get at the same inputs is committed as is.
            step_with(&mut cached, Some(y), y);
            // A get with other inputs must not be committed: the step uses the new inputs.
            step_with(&mut changed, Some(y + 0.2), y);
            assert_eq!(bits(&fresh), bits(&cached), "sample {k}");
            assert_eq!(bits(&fresh), bits(&changed), "sample {k}");
        }
        assert!(fresh.held.motor_torque[0] != 0.0);
    }

    #[test]
    fn the_sine_through_a_point_matches_value_and_derivatives() {
        let t = 1.234;
        let (a, ph, o) = sine_through(t, 0.3, -0.7, 2.1);
        let x = t + ph;
        assert!((a * x.sin() + o - 0.3).abs() < 1e-14);
        assert!((a * x.cos() + 0.7).abs() < 1e-14);
        assert!((-a * x.sin() - 2.1).abs() < 1e-14);
    }
}
