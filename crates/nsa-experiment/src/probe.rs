//! An instrumented twin of the closed loop, for finding out *why* a run misbehaves.
//!
//! [`run`] is the loop of [`crate::Experiment::run`] with the controller of
//! [`nsa_control::Controller`] written out step by step from the same public pieces
//! (estimators, [`nsa_control::TsmParams`], the nominal [`nsa_control::ControlModel`], the
//! inner loop's formula of [`nsa_control::inner`]), so that every internal signal of every joint
//! can be recorded ([`ProbeTrace`]) and one mechanism at a time can be switched off or one
//! limit widened ([`Knobs`]). With [`Knobs::default`] the twin is the shipped controller
//! bit for bit (tested against [`crate::Experiment::run`] on the failing 20 mrad case, with and
//! without the first-sample fault), so a difference an ablation makes is the ablated
//! mechanism's and nothing else's. The shipped law, the plant and the experiment files are not
//! changed by any knob: they act on this twin and on a copy of the real plant's parameters.
//!
//! Laws: the corrected TSM and both PDs (`pd-cascade`, `pd-paper`); the paper-literal TSM is
//! refused (it diverges and has nothing to explain).

use nsa_control::estimator::{smoothing, MAX_LINK_RATE};
use nsa_control::inner::desired_deflection;
use nsa_control::model::LinkModel;
use nsa_control::tsm::TsmMode;
use nsa_control::{ControlModel, ControllerState, OuterLaw};
use nsa_plant::{EncoderReadings, Plant, PlantInputs, PlantParams};

use crate::{Experiment, ExperimentError};

/// What the twin changes. Every field at its default is the shipped loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knobs {
    /// Motor torque limit τ_max × this factor, in the real plant's drive and in the
    /// controller's output clamp; the inner loop's anti-windup range stays the nominal one.
    pub torque_limit: f64,
    /// The anti-windup range e_max = τ_max/K_p of the inner loop's position error × this factor
    /// (∞: no clamp).
    pub anti_windup: f64,
    /// The TSM's divisor β + χγ|ė|^(γ−1) replaced by β (the |ė|^(γ−1) term dropped from ṡ
    /// only; s itself is unchanged).
    pub no_gamma_gain: bool,
    /// The controller gets the plant's true link velocity instead of the link estimator's.
    pub exact_link_velocity: bool,
    /// The controller gets the plant's true motor velocity instead of the motor estimator's.
    pub exact_motor_velocity: bool,
    /// Cut-off of the link velocity filter \[Hz\] instead of the experiment's.
    pub link_cutoff_hz: Option<f64>,
    /// Cut-off of the motor velocity filter \[Hz\] instead of the experiment's.
    pub motor_cutoff_hz: Option<f64>,
    /// The controller reads the true link and motor positions (no quantisation, no noise).
    pub exact_positions: bool,
    /// Cut-off of the φ* rate filter \[Hz\] instead of the experiment's (∞: the raw
    /// backward difference).
    pub deflection_rate_cutoff_hz: Option<f64>,
    /// The φ* rate term is 0: the inner loop's desired motor speed is θ̂̇_l/f alone.
    pub no_deflection_rate: bool,
    /// The controller's gravity model ĝ(q) is the real plant's g(q) (its M̂, Ĉ stay nominal).
    pub exact_gravity: bool,
    /// The controller's rigid-body model (M̂, Ĉ, ĝ) is the real plant's.
    pub exact_rigid_body: bool,
    /// The controller's spring curve (for φ* = τ_s⁻¹(τ_k*)) is the real plant's.
    pub exact_spring: bool,
    /// The real plant's NSA springs linear: the curve replaced by its tangent at the
    /// deflection that holds the real gravity at q_exp(t0) (k1 = that stiffness, k3 = 0).
    pub linear_spring_plant: bool,
    /// The controller's spring curve linear likewise (its tangent at the same deflection), so
    /// its inverse φ* = τ_s⁻¹(τ_k*) is linear.
    pub linear_spring_model: bool,
    /// The real plant has no Bouc–Wen hysteresis (k_h = 0).
    pub plant_no_hysteresis: bool,
    /// The real plant has no Coulomb, Stribeck or viscous friction (motor and link).
    pub plant_no_friction: bool,
    /// The real plant's encoders have no reading noise (their quantisation stays).
    pub plant_no_encoder_noise: bool,
    /// The knobs act from this time on (the loop before it is the shipped one): 0 ablates a
    /// whole run, a time inside a limit cycle asks whether the mechanism *sustains* it. The
    /// plant-side knobs then swap the real plant for the ablated one in the same state.
    pub from_t: f64,
}

impl Default for Knobs {
    fn default() -> Self {
        Knobs {
            torque_limit: 1.0,
            anti_windup: 1.0,
            no_gamma_gain: false,
            exact_link_velocity: false,
            exact_motor_velocity: false,
            link_cutoff_hz: None,
            motor_cutoff_hz: None,
            exact_positions: false,
            deflection_rate_cutoff_hz: None,
            no_deflection_rate: false,
            exact_gravity: false,
            exact_rigid_body: false,
            exact_spring: false,
            linear_spring_plant: false,
            linear_spring_model: false,
            plant_no_hysteresis: false,
            plant_no_friction: false,
            plant_no_encoder_noise: false,
            from_t: 0.0,
        }
    }
}

/// Every signal of one sample, per joint (values at t_k, before the plant's step).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ProbeSample {
    /// Reference position, velocity, acceleration.
    pub q_ref: [f64; 3],
    /// Reference velocity.
    pub qd_ref: [f64; 3],
    /// Reference acceleration.
    pub qdd_ref: [f64; 3],
    /// True link position and velocity.
    pub q: [f64; 3],
    /// True link velocity.
    pub qd: [f64; 3],
    /// True motor angle θ_r and speed θ̇_r.
    pub theta_r: [f64; 3],
    /// True motor speed.
    pub omega_r: [f64; 3],
    /// What the controller used as link position (the encoder reading unless exact).
    pub q_used: [f64; 3],
    /// What the controller used as link velocity (the estimate unless exact).
    pub qd_used: [f64; 3],
    /// What the controller used as motor speed.
    pub omega_r_used: [f64; 3],
    /// The controller's e and ė.
    pub e: [f64; 3],
    /// ė.
    pub e_dot: [f64; 3],
    /// Sliding variable s (TSM; 0 for a PD).
    pub s: [f64; 3],
    /// The divisor β + χγ|ė|^(γ−1) (TSM; 1 for a PD).
    pub surface_gain: [f64; 3],
    /// Desired link acceleration a.
    pub a: [f64; 3],
    /// Commanded spring torque τ_k* (0 for `pd-paper`).
    pub tau_k_star: [f64; 3],
    /// The gravity model's term ĝ(q) in τ_k*, and the real plant's g(q) at the same q.
    pub g_model: [f64; 3],
    /// The real plant's gravity at the encoder reading.
    pub g_true: [f64; 3],
    /// Desired deflection φ* and its filtered rate.
    pub phi_star: [f64; 3],
    /// Filtered φ* rate.
    pub phi_star_rate: [f64; 3],
    /// Desired motor angle θ_r* = (θ̃_l + φ*)/f.
    pub theta_r_star: [f64; 3],
    /// The inner loop's position error θ_r* − θ̃_r before the anti-windup clamp.
    pub pos_err: [f64; 3],
    /// Whether the anti-windup clamp cut it.
    pub clamped: [bool; 3],
    /// The inner loop's command, term by term: the feed-forward f τ_k* + J_eq θ̈_ff/f + b_eq θ̇_r*,
    /// the position term K_p clamp(θ_r* − θ̃_r) and the speed term K_d (θ̇_r* − θ̂̇_r).
    pub tau_feedforward: [f64; 3],
    /// K_p clamp(θ_r* − θ̃_r).
    pub tau_position: [f64; 3],
    /// K_d (θ̇_r* − θ̂̇_r).
    pub tau_speed: [f64; 3],
    /// Motor torque before the limit.
    pub tau_m_unsat: [f64; 3],
    /// Applied motor torque.
    pub tau_m: [f64; 3],
    /// Whether the limit cut it.
    pub saturated: [bool; 3],
    /// The real spring torque τ_k and deflection φ.
    pub tau_k: [f64; 3],
    /// Real deflection.
    pub phi: [f64; 3],
    /// Squared Cartesian error ‖p − p_exp‖² (robot).
    pub cart_err2: f64,
}

/// The samples of a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ProbeTrace {
    /// Number of joints.
    pub n: usize,
    /// t_k.
    pub t: Vec<f64>,
    /// One record per sample.
    pub samples: Vec<ProbeSample>,
    /// Why the run stopped early, if it did.
    pub failure: Option<String>,
    /// The torque limit per joint that the controller's clamp used.
    pub torque_limit: [f64; 3],
    /// The anti-windup range e_max per joint \[motor rad\].
    pub anti_windup_range: [f64; 3],
}

impl ProbeTrace {
    /// One signal of joint `i` over the run.
    pub fn column(&self, i: usize, f: impl Fn(&ProbeSample) -> [f64; 3]) -> Vec<f64> {
        self.samples.iter().map(|s| f(s)[i]).collect()
    }

    /// The sample indices with a ≤ t_k ≤ b.
    pub fn window(&self, a: f64, b: f64) -> std::ops::Range<usize> {
        let lo = self.t.partition_point(|&t| t < a - 1e-12);
        let hi = self.t.partition_point(|&t| t <= b + 1e-12);
        lo..hi.max(lo)
    }
}

/// The tangent stiffness per revolute joint of the real and the model spring at the
/// deflection that holds the real gravity at q_exp(t0) (`Knobs::linear_spring`).
fn tangent_springs(exp: &Experiment) -> Result<[(f64, f64); 3], ExperimentError> {
    let truth = ControlModel::from_params(&exp.actual)?;
    let nominal = ControlModel::from_params(&exp.nominal)?;
    let q0 = exp.reference.sample(exp.file.t0)?.q;
    let g = truth.gravity(&q0);
    Ok(std::array::from_fn(|i| {
        let phi0 = truth.drives[i].coupling.deflection_for_torque(g[i]);
        (
            truth.drives[i].coupling.stiffness(phi0),
            nominal.drives[i].coupling.stiffness(phi0),
        )
    }))
}

fn linearised(spring: &mut nsa_plant::spring::NonlinearSpring, k: f64) {
    spring.k1 = k;
    spring.k3 = 0.0;
}

/// The real plant's parameters with the plant-side knobs applied.
fn ablated_plant(actual: &PlantParams, k: &Knobs, tangents: &[(f64, f64); 3]) -> PlantParams {
    let mut p = *actual;
    let mut index = 0;
    let drive = |m: &mut nsa_plant::joint::MotorDrive| {
        m.torque_limit *= k.torque_limit;
        if k.plant_no_friction {
            m.friction.coulomb = 0.0;
            m.friction.static_level = 0.0;
            m.friction.viscous = 0.0;
        }
    };
    let mut nsa = |j: &mut nsa_plant::joint::NsaJointParams| {
        drive(&mut j.motor);
        if k.linear_spring_plant {
            linearised(&mut j.spring, tangents[index].0);
        }
        if k.plant_no_encoder_noise {
            j.encoder.noise_counts = 0.0;
        }
        index += 1;
        if k.plant_no_hysteresis {
            j.hysteresis.k_h = 0.0;
        }
        if k.plant_no_friction {
            j.link_friction.coulomb = 0.0;
            j.link_friction.static_level = 0.0;
            j.link_friction.viscous = 0.0;
        }
    };
    match &mut p {
        PlantParams::SingleJoint(s) => nsa(&mut s.joint),
        PlantParams::Robot3dof(r) => {
            nsa(&mut r.joint1);
            nsa(&mut r.joint2);
            drive(&mut r.joint3.motor);
            if k.plant_no_encoder_noise {
                r.joint3.encoder.noise_counts = 0.0;
            }
            if k.plant_no_friction {
                r.joint3.link_friction.coulomb = 0.0;
                r.joint3.link_friction.static_level = 0.0;
                r.joint3.link_friction.viscous = 0.0;
            }
        }
    }
    p
}

/// Records sample t of the trace, stops a diverged run (|e| above `abort_error`), and advances
/// the plant over the sample with the held motor torque; the failure's text when the run ends.
fn record_and_advance(
    exp: &Experiment,
    plant: &mut Plant,
    tr: &mut ProbeTrace,
    t: f64,
    r: &nsa_control::RefSample,
    mut d: ProbeSample,
    po: &nsa_plant::PlantOutputs,
) -> Result<(), String> {
    let (n, big, ts) = (tr.n, exp.file.abort_error, exp.file.ts);
    if let Some(p) = r.p {
        d.cart_err2 = (0..3).map(|j| (po.end_effector[j] - p[j]).powi(2)).sum();
    }
    tr.t.push(t);
    tr.samples.push(d);
    let e_true: [f64; 3] = std::array::from_fn(|i| r.q[i] - d.q[i]);
    if let Some(i) = (0..n).find(|&i| e_true[i].is_nan() || e_true[i].abs() > big) {
        return Err(format!(
            "diverged: |e[{i}]| = {:.3e} exceeds abort_error = {big} at t = {t}",
            e_true[i].abs()
        ));
    }
    let inputs = PlantInputs {
        motor_torque: d.tau_m,
        external: exp.disturbance(t),
    };
    plant
        .advance(ts, &inputs)
        .map_err(|err| format!("plant error at t = {t}: {err}"))
}

/// The estimators of one sample, exactly as `Controller::compute_with_reference`, with the
/// knobs' exact velocities; the true and the used signals into `d`. Returns the next controller
/// state (estimators only) and which link estimators restarted at a jump.
fn estimate(
    st: &ControllerState,
    y: &EncoderReadings,
    po: &nsa_plant::PlantOutputs,
    kn: &Knobs,
    (lam_l, lam_m, ts): (f64, f64, f64),
    n: usize,
    d: &mut ProbeSample,
) -> (ControllerState, [bool; 3]) {
    let r = (d.q_ref, d.qd_ref);
    let mut next = *st;
    next.samples += 1;
    let mut restarted = [false; 3];
    for i in 0..n {
        let max_step = MAX_LINK_RATE * ts;
        let prev = &st.link[i];
        restarted[i] = prev.initialised && (y.link[i] - prev.prev).abs() > max_step;
        next.link[i] = prev.update_guarded(y.link[i], ts, lam_l, max_step);
        next.motor[i] = st.motor[i].update(y.motor[i], ts, lam_m);
        d.q[i] = po.joints[i].link_position;
        d.qd[i] = po.joints[i].link_velocity;
        d.theta_r[i] = po.joints[i].motor_position;
        d.omega_r[i] = po.joints[i].motor_velocity;
        d.tau_k[i] = po.joints[i].spring_torque;
        d.phi[i] = po.joints[i].deflection;
        d.q_used[i] = y.link[i];
        d.qd_used[i] = next.link[i].vel;
        d.omega_r_used[i] = next.motor[i].vel;
        if kn.exact_link_velocity {
            d.qd_used[i] = po.joints[i].link_velocity;
        }
        if kn.exact_motor_velocity {
            d.omega_r_used[i] = po.joints[i].motor_velocity;
        }
        d.e[i] = r.0[i] - d.q_used[i];
        d.e_dot[i] = r.1[i] - d.qd_used[i];
        d.surface_gain[i] = 1.0;
    }
    (next, restarted)
}

/// The inner loop of `nsa_control::inner::motor_torque` term by term for joint i, with the
/// knobs' changes, and the φ* rate filter it reads; into `d` and `next`.
#[allow(clippy::too_many_arguments)]
fn inner_loop(
    i: usize,
    dr: &nsa_control::model::DriveModel,
    kn: &Knobs,
    inner: &nsa_control::inner::InnerGains,
    kp: f64,
    e_max: f64,
    lam_phi: f64,
    ts: f64,
    (st, next): (&ControllerState, &mut ControllerState),
    restarted: bool,
    y: &EncoderReadings,
    qdd_ref: f64,
    d: &mut ProbeSample,
) {
    let phi_star = desired_deflection(dr, d.tau_k_star[i]);
    if st.samples == 0 {
        next.phi_star_rate[i] = 0.0;
    } else if restarted {
        next.phi_star_rate[i] = st.phi_star_rate[i];
    } else {
        let raw = (phi_star - st.phi_star_prev[i]) / ts;
        next.phi_star_rate[i] = st.phi_star_rate[i] + lam_phi * (raw - st.phi_star_rate[i]);
    }
    next.phi_star_prev[i] = phi_star;
    let rate = if kn.no_deflection_rate {
        0.0
    } else {
        next.phi_star_rate[i]
    };
    // The inner loop of `nsa_control::inner::motor_torque`, term by term.
    let f = dr.drive_factor;
    let kd = 2.0 * inner.damping_ratio * inner.bandwidth * dr.j_eq;
    let theta_r_star = (y.link[i] + phi_star) / f;
    let omega_r_star = (d.qd_used[i] + rate) / f;
    let raw_err = theta_r_star - y.motor[i];
    let pos_err = raw_err.clamp(-e_max, e_max);
    d.tau_m_unsat[i] = f * d.tau_k_star[i]
        + dr.j_eq * qdd_ref / f
        + dr.b_eq * omega_r_star
        + kp * pos_err
        + kd * (omega_r_star - d.omega_r_used[i]);
    d.tau_feedforward[i] = f * d.tau_k_star[i] + dr.j_eq * qdd_ref / f + dr.b_eq * omega_r_star;
    d.tau_position[i] = kp * pos_err;
    d.tau_speed[i] = kd * (omega_r_star - d.omega_r_used[i]);
    d.phi_star[i] = phi_star;
    d.phi_star_rate[i] = rate;
    d.theta_r_star[i] = theta_r_star;
    d.pos_err[i] = raw_err;
    d.clamped[i] = raw_err.abs() > e_max;
}

/// The controller's model with the knobs' model changes: the true rigid body, the true
/// springs, or linear springs at the tangents.
fn ablated_model(
    knobs: &Knobs,
    nominal: &ControlModel,
    truth: &ControlModel,
    tangents: &[(f64, f64); 3],
    n: usize,
) -> ControlModel {
    let mut ablated_model = *nominal;
    if knobs.exact_rigid_body {
        ablated_model.link = truth.link;
    }
    if knobs.exact_spring {
        for i in 0..n {
            ablated_model.drives[i].coupling = truth.drives[i].coupling;
        }
    }
    if knobs.linear_spring_model {
        for i in 0..n {
            if let nsa_plant::joint::Coupling::Spring { spring, .. } =
                &mut ablated_model.drives[i].coupling
            {
                linearised(spring, tangents[i].1);
            }
        }
    }
    ablated_model
}

/// The outer law of the sample (the corrected TSM with the knobs' changes, or a PD), into
/// `d`'s a, τ_k* or direct motor torque; true when the law gives the motor torque itself.
fn outer_law(
    law: &OuterLaw,
    kn: &Knobs,
    model: &ControlModel,
    d: &mut ProbeSample,
    r: &nsa_control::RefSample,
    n: usize,
) -> bool {
    let (q, qd) = (d.q_used, d.qd_used);
    let direct = match law {
        OuterLaw::Tsm {
            params, reaching, ..
        } => {
            for i in 0..n {
                let p = &params[i];
                d.s[i] = p.surface(d.e[i], d.e_dot[i]);
                d.surface_gain[i] = if kn.no_gamma_gain {
                    p.beta
                } else {
                    p.surface_gain(d.e_dot[i])
                };
                let edd = if kn.no_gamma_gain {
                    (p.reaching_rate(d.s[i], *reaching) - p.alpha * d.e_dot[i]) / p.beta
                } else {
                    p.required_error_acceleration(d.e[i], d.e_dot[i], *reaching)
                };
                d.a[i] = r.qdd[i] - edd;
            }
            d.tau_k_star = model.inverse_dynamics(&q, &qd, &d.a);
            false
        }
        OuterLaw::Pd { gains } => {
            for i in 0..n {
                d.a[i] = r.qdd[i];
                d.tau_k_star[i] = gains[i].spring_torque(d.e[i], d.e_dot[i], d.g_model[i]);
            }
            false
        }
        OuterLaw::PdPaper { gains } => {
            for i in 0..n {
                d.a[i] = r.qdd[i];
                d.tau_m_unsat[i] = gains[i].spring_torque(d.e[i], d.e_dot[i], 0.0);
            }
            d.g_model = [0.0; 3];
            true
        }
    };
    if kn.exact_gravity && !direct {
        if let LinkModel::Robot { .. } = model.link {
            for i in 0..n {
                d.tau_k_star[i] += d.g_true[i] - d.g_model[i];
            }
        }
    }
    direct
}

/// Run the experiment's controller `law` through the instrumented twin with `knobs`, from
/// the experiment's initial state (its `initial_offset` and `first_sample_fault` included).
pub fn run(exp: &Experiment, law: &OuterLaw, knobs: &Knobs) -> Result<ProbeTrace, ExperimentError> {
    if let OuterLaw::Tsm {
        mode: TsmMode::PaperLiteral,
        ..
    } = law
    {
        return Err(ExperimentError::Invalid {
            path: exp.path.display().to_string(),
            name: "law".into(),
            reason: "the probe runs the corrected TSM and the PDs, not the paper-literal law"
                .into(),
        });
    }
    let n = exp.n_joints();
    let ts = exp.file.ts;
    let nominal = ControlModel::from_params(&exp.nominal)?;
    let truth = ControlModel::from_params(&exp.actual)?;
    let tangents = tangent_springs(exp)?;
    let ablated_model = ablated_model(knobs, &nominal, &truth, &tangents, n);
    let shipped = Knobs::default();
    let plant_side = knobs.torque_limit != 1.0
        || knobs.plant_no_friction
        || knobs.plant_no_hysteresis
        || knobs.linear_spring_plant
        || knobs.plant_no_encoder_noise;
    let mut plant = Plant::new(&ablated_plant(
        &exp.actual,
        if knobs.from_t <= exp.file.t0 {
            knobs
        } else {
            &shipped
        },
        &tangents,
    ))?;
    let q0 = exp.initial_position()?;
    plant.set_rest_configuration(exp.file.t0, &q0[..n])?;
    let mut swapped = knobs.from_t <= exp.file.t0;
    let inner = exp.file.inner;
    let lam_phi_of = |k: &Knobs| match k.deflection_rate_cutoff_hz {
        Some(f) if f.is_infinite() => 1.0,
        Some(f) => smoothing(f, ts),
        None => smoothing(inner.deflection_rate_cutoff_hz, ts),
    };
    let mut tr = ProbeTrace {
        n,
        ..Default::default()
    };
    let kp_of = |i: usize| nominal.drives[i].j_eq * inner.bandwidth * inner.bandwidth;
    let limits = |k: &Knobs| -> ([f64; 3], [f64; 3]) {
        let mut lim = [0.0; 3];
        let mut aw = [0.0; 3];
        for i in 0..n {
            lim[i] = nominal.drives[i].torque_limit * k.torque_limit;
            aw[i] = nominal.drives[i].torque_limit / kp_of(i) * k.anti_windup;
        }
        (lim, aw)
    };
    (tr.torque_limit, tr.anti_windup_range) = limits(knobs);
    let mut st = ControllerState::default();
    for k in 0..exp.n_samples() {
        let t = exp.file.t0 + k as f64 * ts;
        let on = t >= knobs.from_t;
        let kn = if on { knobs } else { &shipped };
        if on && !swapped {
            swapped = true;
            if plant_side {
                let state = plant.state().to_vec();
                plant = Plant::new(&ablated_plant(&exp.actual, knobs, &tangents))?;
                plant.set_state(&state)?;
            }
        }
        let model = if on { ablated_model } else { nominal };
        let lam_phi = lam_phi_of(kn);
        let lam_l = smoothing(
            kn.link_cutoff_hz
                .unwrap_or(exp.file.estimator.link_cutoff_hz),
            ts,
        );
        let lam_m = smoothing(
            kn.motor_cutoff_hz
                .unwrap_or(exp.file.estimator.motor_cutoff_hz),
            ts,
        );
        let (torque_limit, anti_windup_range) = limits(kn);
        let po = plant.outputs();
        let mut y = EncoderReadings {
            n_joints: n,
            motor: std::array::from_fn(|i| po.joints[i].motor_encoder),
            link: std::array::from_fn(|i| po.joints[i].link_encoder),
        };
        if kn.exact_positions {
            y.motor = std::array::from_fn(|i| po.joints[i].motor_position);
            y.link = std::array::from_fn(|i| po.joints[i].link_position);
        }
        if k == 0 && (exp.file.first_sample_fault || exp.first_sample_fault) {
            y = crate::first_sample_fault(&y);
        }
        let r = exp.reference.sample(t)?;
        let mut d = ProbeSample {
            q_ref: r.q,
            qd_ref: r.qd,
            qdd_ref: r.qdd,
            ..Default::default()
        };
        // Estimators, exactly as `Controller::compute_with_reference`.
        let (mut next, restarted) = estimate(&st, &y, &po, kn, (lam_l, lam_m, ts), n, &mut d);
        let q = d.q_used;
        d.g_model = model.gravity(&q);
        d.g_true = truth.gravity(&q);
        let direct = outer_law(law, kn, &model, &mut d, &r, n);
        for i in 0..n {
            let dr = &model.drives[i];
            if !direct {
                inner_loop(
                    i,
                    dr,
                    kn,
                    &inner,
                    kp_of(i),
                    anti_windup_range[i],
                    lam_phi,
                    ts,
                    (&st, &mut next),
                    restarted[i],
                    &y,
                    r.qdd[i],
                    &mut d,
                );
            }
            let u = d.tau_m_unsat[i];
            if !u.is_finite() {
                tr.failure = Some(format!("controller diverged on joint {i} at t = {t}"));
                break;
            }
            let lim = torque_limit[i];
            d.tau_m[i] = u.clamp(-lim, lim);
            d.saturated[i] = u.abs() > lim;
        }
        if tr.failure.is_some() {
            break;
        }
        st = next;
        if let Err(why) = record_and_advance(exp, &mut plant, &mut tr, t, &r, d, &po) {
            tr.failure = Some(why);
            break;
        }
    }
    Ok(tr)
}
