//! The sampled controller: reference → estimator → outer law → inner loop → saturation.
//!
//! Runs at T_s (1 kHz in the experiments, as on the paper's DSP, §5.1) with zero-order hold:
//! the caller samples the encoders at t_k, calls [`Controller::sample`] (or [`Controller::compute`]
//! then [`Controller::commit`]) and holds the returned motor torques over [t_k, t_k + T_s).
//!
//! The split compute/commit exists for the FMU adapter: `compute(t_k, y)` is a pure function of
//! (committed state, t_k, y) returning the outputs *and* the next state; `commit(next)` stores it
//! once per sample. The state ([`ControllerState`]) is plain `Copy` data, so saving/restoring it
//! is exact; [`ControllerState::to_vec`]/[`ControllerState::from_slice`] give a flat form.

use nsa_plant::{EncoderReadings, MAX_JOINTS};
use serde::{Deserialize, Serialize};

use crate::aware;
use crate::error::{check, ControlError};
use crate::estimator::{smoothing, EstimatorParams, VelocityEstimator, MAX_LINK_RATE};
use crate::inner::{
    desired_deflection, motor_torque, scheduled_deflection, InnerGains, JointSignals,
};
use crate::model::ControlModel;
use crate::pd::PdGains;
use crate::reference::{RefSample, Reference};
use crate::tsm::{ReachingLaw, TsmMode, TsmParams};

/// Outer law as written in an experiment file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "kebab-case", deny_unknown_fields)]
pub enum OuterLawSpec {
    /// TSM with one parameter set per joint.
    Tsm {
        /// Per joint.
        joints: Vec<TsmParams>,
        /// Corrected (default) or paper-literal.
        #[serde(default)]
        mode: TsmMode,
        /// Reaching law ψ (default: saturated, Eq. (16)).
        #[serde(default)]
        reaching: ReachingLaw,
    },
    /// The cascaded PD: a PD on the link error (plus gravity compensation) commands the spring
    /// torque τ_k*, which the inner loop of [`crate::inner`] delivers, exactly like the TSM
    /// (`law = "pd-cascade"`; `"pd"` is accepted as an alias).
    #[serde(rename = "pd-cascade", alias = "pd")]
    Pd {
        /// Per joint.
        joints: Vec<PdGains>,
    },
    /// The paper's baseline (§5, "sensor-based PD trajectory-tracking controller"): a PD on the
    /// link-encoder error commands the MOTOR torque directly, τ_m = K_p e + K_d ė (no inner
    /// spring-torque loop, no model-based gravity compensation, no feed-forward), saturated at
    /// ±τ_max (`law = "pd-paper"`).
    PdPaper {
        /// Per joint (K_p in N·m per rad or per m of link error, K_d likewise per unit/s).
        joints: Vec<PdGains>,
    },
}

/// Validated outer law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OuterLaw {
    /// TSM.
    Tsm {
        /// Per joint.
        params: [TsmParams; MAX_JOINTS],
        /// Mode.
        mode: TsmMode,
        /// Reaching law.
        reaching: ReachingLaw,
    },
    /// Cascaded PD (outer PD + gravity compensation → τ_k* → inner loop).
    Pd {
        /// Per joint.
        gains: [PdGains; MAX_JOINTS],
    },
    /// The paper's PD: τ_m = K_p e + K_d ė, no inner loop.
    PdPaper {
        /// Per joint.
        gains: [PdGains; MAX_JOINTS],
    },
}

impl OuterLaw {
    /// Validate a spec for `n` joints.
    pub fn from_spec(spec: &OuterLawSpec, n: usize) -> Result<Self, ControlError> {
        match spec {
            OuterLawSpec::Tsm {
                joints,
                mode,
                reaching,
            } => {
                if joints.len() != n {
                    return Err(ControlError::JointCount {
                        what: "tsm.joints",
                        got: joints.len(),
                        expected: n,
                    });
                }
                for (i, p) in joints.iter().enumerate() {
                    p.validate(&format!("tsm.joints[{i}]"))?;
                }
                Ok(OuterLaw::Tsm {
                    params: std::array::from_fn(|i| joints[i.min(n - 1)]),
                    mode: *mode,
                    reaching: *reaching,
                })
            }
            OuterLawSpec::Pd { joints } | OuterLawSpec::PdPaper { joints } => {
                let (what, path) = match spec {
                    OuterLawSpec::Pd { .. } => ("pd-cascade.joints", "pd-cascade.joints"),
                    _ => ("pd-paper.joints", "pd-paper.joints"),
                };
                if joints.len() != n {
                    return Err(ControlError::JointCount {
                        what,
                        got: joints.len(),
                        expected: n,
                    });
                }
                for (i, g) in joints.iter().enumerate() {
                    g.validate(&format!("{path}[{i}]"))?;
                }
                let gains = std::array::from_fn(|i| joints[i.min(n - 1)]);
                Ok(match spec {
                    OuterLawSpec::Pd { .. } => OuterLaw::Pd { gains },
                    _ => OuterLaw::PdPaper { gains },
                })
            }
        }
    }

    /// "tsm", "tsm-paper-literal", "tsm-aware", "pd-cascade" or "pd-paper".
    pub fn name(&self) -> &'static str {
        match self {
            OuterLaw::Tsm {
                mode: TsmMode::Corrected,
                ..
            } => "tsm",
            OuterLaw::Tsm {
                mode: TsmMode::PaperLiteral,
                ..
            } => "tsm-paper-literal",
            OuterLaw::Tsm {
                mode: TsmMode::ActuatorAware,
                ..
            } => "tsm-aware",
            OuterLaw::Pd { .. } => "pd-cascade",
            OuterLaw::PdPaper { .. } => "pd-paper",
        }
    }
}

/// Full controller configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Sampling period T_s > 0 \[s\].
    pub ts: f64,
    /// Outer law.
    pub law: OuterLaw,
    /// Inner loop.
    pub inner: InnerGains,
    /// Velocity estimation.
    pub estimator: EstimatorParams,
}

/// Everything the controller remembers between samples (plain data, exact save/restore).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControllerState {
    /// Number of committed samples.
    pub samples: u64,
    /// Link velocity estimators.
    pub link: [VelocityEstimator; MAX_JOINTS],
    /// Motor velocity estimators.
    pub motor: [VelocityEstimator; MAX_JOINTS],
    /// Previous desired deflection φ*_{k−1}.
    pub phi_star_prev: [f64; MAX_JOINTS],
    /// Filtered rate of φ*.
    pub phi_star_rate: [f64; MAX_JOINTS],
    /// `tsm-aware`: the second stage of the link velocity estimate (0 for the other laws).
    pub law_rate: [f64; MAX_JOINTS],
    /// `tsm-aware`: the integral torque τ_I (0 for the other laws).
    pub integral_torque: [f64; MAX_JOINTS],
}

/// Entries per joint in [`ControllerState::to_vec`].
const STATE_PER_JOINT: usize = 12;

/// Length of [`ControllerState::to_vec`].
pub const CONTROLLER_STATE_LEN: usize = 1 + MAX_JOINTS * STATE_PER_JOINT;

impl ControllerState {
    /// Flat form: [samples, per joint (link: init, prev, vel, acc; motor: init, prev, vel, acc;
    /// φ*_prev; φ̇*; the law's second velocity stage; τ_I)]. Exact (u64 sample counts below
    /// 2^53).
    pub fn to_vec(&self) -> Vec<f64> {
        let mut v = Vec::with_capacity(CONTROLLER_STATE_LEN);
        v.push(self.samples as f64);
        for i in 0..MAX_JOINTS {
            for e in [&self.link[i], &self.motor[i]] {
                v.extend_from_slice(&[f64::from(u8::from(e.initialised)), e.prev, e.vel, e.acc]);
            }
            v.push(self.phi_star_prev[i]);
            v.push(self.phi_star_rate[i]);
            v.push(self.law_rate[i]);
            v.push(self.integral_torque[i]);
        }
        v
    }

    /// Inverse of [`ControllerState::to_vec`].
    pub fn from_slice(v: &[f64]) -> Result<Self, ControlError> {
        if v.len() != CONTROLLER_STATE_LEN {
            return Err(ControlError::JointCount {
                what: "controller state vector (entries)",
                got: v.len(),
                expected: CONTROLLER_STATE_LEN,
            });
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(ControlError::NonFiniteInput {
                name: "controller state",
                index: i,
                value: v[i],
            });
        }
        let mut s = ControllerState {
            samples: v[0] as u64,
            ..Default::default()
        };
        for i in 0..MAX_JOINTS {
            let b = 1 + STATE_PER_JOINT * i;
            let est = |o: usize| VelocityEstimator {
                initialised: v[b + o] != 0.0,
                prev: v[b + o + 1],
                vel: v[b + o + 2],
                acc: v[b + o + 3],
            };
            s.link[i] = est(0);
            s.motor[i] = est(4);
            s.phi_star_prev[i] = v[b + 8];
            s.phi_star_rate[i] = v[b + 9];
            s.law_rate[i] = v[b + 10];
            s.integral_torque[i] = v[b + 11];
        }
        Ok(s)
    }
}

/// Per-joint diagnostics of one sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Diagnostics {
    /// Reference sample.
    pub reference: RefSample,
    /// e = θ_exp − θ̃_l.
    pub e: [f64; MAX_JOINTS],
    /// ė = θ̇_exp − θ̂̇_l.
    pub e_dot: [f64; MAX_JOINTS],
    /// Sliding variable s (Eq. (13)); 0 for PD.
    pub s: [f64; MAX_JOINTS],
    /// Desired link acceleration a (TSM) or θ̈_exp (PD).
    pub a: [f64; MAX_JOINTS],
    /// Commanded spring torque τ_k* (NaN-free; 0 for the laws without inner loop: paper-literal
    /// TSM, paper PD).
    pub tau_k_star: [f64; MAX_JOINTS],
    /// Desired deflection φ*.
    pub phi_star: [f64; MAX_JOINTS],
    /// Motor torque before saturation.
    pub tau_m_unsaturated: [f64; MAX_JOINTS],
    /// Whether the torque limit clipped the command.
    pub saturated: [bool; MAX_JOINTS],
}

/// Output of one sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControlOutput {
    /// Number of joints.
    pub n_joints: usize,
    /// Motor torque commands (saturated at ±τ_max) to hold over the next period.
    pub motor_torque: [f64; MAX_JOINTS],
    /// Diagnostics.
    pub diagnostics: Diagnostics,
}

/// The controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    config: ControllerConfig,
    model: ControlModel,
    reference: Reference,
    state: ControllerState,
    /// The filters' smoothing factors λ of the link velocity, the motor velocity and the φ*
    /// rate ([`smoothing`] of their cut-offs and T_s), which depend on the configuration only:
    /// computed once here rather than at every sample (three `exp`), the same values.
    lambda: [f64; 3],
}

impl Controller {
    /// Build and validate (T_s > 0 and every sub-parameter).
    pub fn new(
        config: ControllerConfig,
        model: ControlModel,
        reference: Reference,
    ) -> Result<Self, ControlError> {
        check(
            "ts".into(),
            config.ts,
            config.ts > 0.0,
            "sampling period must be > 0",
        )?;
        config.inner.validate()?;
        config.estimator.validate()?;
        let lambda = [
            smoothing(config.estimator.link_cutoff_hz, config.ts),
            smoothing(config.estimator.motor_cutoff_hz, config.ts),
            smoothing(config.inner.deflection_rate_cutoff_hz, config.ts),
        ];
        Ok(Controller {
            config,
            model,
            reference,
            state: ControllerState::default(),
            lambda,
        })
    }

    /// Number of joints.
    pub fn n_joints(&self) -> usize {
        self.model.n
    }

    /// Configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Model.
    pub fn model(&self) -> &ControlModel {
        &self.model
    }

    /// Reference.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Committed state.
    pub fn state(&self) -> &ControllerState {
        &self.state
    }

    /// Restore a state.
    pub fn set_state(&mut self, s: ControllerState) {
        self.state = s;
    }

    /// The cut-off of `tsm-aware`'s second velocity stage: [`aware::SECOND_STAGE_RATIO`] × the
    /// link filter's.
    fn second_stage_cutoff_hz(&self) -> f64 {
        aware::SECOND_STAGE_RATIO * self.config.estimator.link_cutoff_hz
    }

    /// One joint's count-gain inputs for the TSM laws at pose `q`, operating torque `tau_op`,
    /// with the velocity estimate moving `lambda_law` per unit of Δ/T_s.
    fn count_inputs(
        &self,
        i: usize,
        q: &[f64; 3],
        tau_op: f64,
        lambda_law: f64,
    ) -> Option<aware::CountGainInputs<'_>> {
        let OuterLaw::Tsm {
            params, reaching, ..
        } = &self.config.law
        else {
            return None;
        };
        let ts = self.config.ts;
        let drive = &self.model.drives[i];
        Some(aware::CountGainInputs {
            law: &params[i],
            reaching: *reaching,
            drive,
            inner: &self.config.inner,
            inertia: self.model.inertia_diagonal(q)[i],
            phi_op: desired_deflection(drive, tau_op),
            lambda_law,
            lambda_phi: smoothing(self.config.inner.deflection_rate_cutoff_hz, ts),
            ts,
            count: drive.link_count,
        })
    }

    /// The weights of `tsm-aware`'s second velocity stage per joint
    /// ([`aware::second_stage_weight`]) at the operating point of the reference's
    /// acceleration and τ_I, with the one-stage estimate `qd`.
    fn second_stage_weights(&self, q: &[f64; 3], qd: &[f64; 3], r: &RefSample) -> [f64; 3] {
        let lam_l = smoothing(self.config.estimator.link_cutoff_hz, self.config.ts);
        let tau_op = self.model.inverse_dynamics(q, qd, &r.qdd);
        let mut w = [0.0; 3];
        for i in 0..self.model.n {
            let op = tau_op[i] + self.state.integral_torque[i];
            if let Some(c) = self.count_inputs(i, q, op, lam_l) {
                w[i] = aware::second_stage_weight(&c);
            }
        }
        w
    }

    /// The a priori count gain of joint `i` ([`aware::link_count_gain`]): Δτ_m for one count
    /// more on its link encoder at a sample on the surface (e = ė = 0) at pose `q`, the
    /// spring at the deflection of the torque `tau_op` (for `tsm-aware`, τ_I included). For
    /// `tsm` and `tsm-aware` (whose velocity estimate moves λ_l (1 − w + w λ₂) instead of λ_l
    /// per count, w its second stage's weight there); `None` for the other laws.
    pub fn link_count_gain(&self, i: usize, q: &[f64; 3], tau_op: f64) -> Option<f64> {
        let OuterLaw::Tsm { mode, .. } = &self.config.law else {
            return None;
        };
        let lam_l = smoothing(self.config.estimator.link_cutoff_hz, self.config.ts);
        let lambda_law = match mode {
            TsmMode::Corrected => lam_l,
            TsmMode::ActuatorAware => {
                let w = aware::second_stage_weight(&self.count_inputs(i, q, tau_op, lam_l)?);
                let lam2 = smoothing(self.second_stage_cutoff_hz(), self.config.ts);
                lam_l * (1.0 - w + w * lam2)
            }
            TsmMode::PaperLiteral => return None,
        };
        Some(aware::link_count_gain(
            &self.count_inputs(i, q, tau_op, lambda_law)?,
        ))
    }

    /// Commit the state returned by [`Controller::compute`].
    pub fn commit(&mut self, next: ControllerState) {
        self.state = next;
    }

    /// Compute and commit in one go (the monolithic loop).
    pub fn sample(&mut self, t: f64, y: &EncoderReadings) -> Result<ControlOutput, ControlError> {
        let (out, next) = self.compute(t, y)?;
        self.commit(next);
        Ok(out)
    }

    /// Outputs for sample (t, y) from the committed state, and the state to commit; pure.
    /// The reference is the controller's own, evaluated at t.
    pub fn compute(
        &self,
        t: f64,
        y: &EncoderReadings,
    ) -> Result<(ControlOutput, ControllerState), ControlError> {
        if !t.is_finite() {
            return Err(ControlError::NonFiniteInput {
                name: "t",
                index: 0,
                value: t,
            });
        }
        let r = self.reference.sample(t)?;
        self.compute_with_reference(t, y, &r)
    }

    /// As [`Controller::compute`] but with an externally supplied reference sample (q, q̇, q̈
    /// per joint; `p` only used for diagnostics), e.g. a reference coming from another FMU.
    pub fn compute_with_reference(
        &self,
        t: f64,
        y: &EncoderReadings,
        r: &RefSample,
    ) -> Result<(ControlOutput, ControllerState), ControlError> {
        let r = *r;
        let n = self.model.n;
        self.check_inputs(t, y, &r)?;
        let ts = self.config.ts;
        let [lam_l, lam_m, lam_phi] = self.lambda;
        let mut next = self.state;
        next.samples += 1;
        let mut sig = [JointSignals::default(); MAX_JOINTS];
        let mut restarted = [false; MAX_JOINTS];
        let mut q = [0.0; 3];
        let mut qd = [0.0; 3];
        for i in 0..n {
            // A link reading that jumps implausibly far is not differentiated (a wrong first
            // sample otherwise starts a limit cycle, see the estimator module); the φ* rate
            // filter below, whose φ*_{k−1} came from the previous reading, restarts with it.
            let max_step = MAX_LINK_RATE * ts;
            let prev = &self.state.link[i];
            restarted[i] = prev.initialised && (y.link[i] - prev.prev).abs() > max_step;
            next.link[i] = prev.update_guarded(y.link[i], ts, lam_l, max_step);
            next.motor[i] = self.state.motor[i].update(y.motor[i], ts, lam_m);
            sig[i] = JointSignals {
                q: y.link[i],
                qd: next.link[i].vel,
                theta_r: y.motor[i],
                omega_r: next.motor[i].vel,
                alpha_r: next.motor[i].acc,
            };
            q[i] = y.link[i];
            qd[i] = next.link[i].vel;
        }
        let aware = matches!(
            self.config.law,
            OuterLaw::Tsm {
                mode: TsmMode::ActuatorAware,
                ..
            }
        );
        if aware {
            // `tsm-aware` reads the link velocity partly through a second stage of the link
            // filter (crate::aware, departure 1): the law, the model torque and the inner loop.
            let w = self.second_stage_weights(&q, &qd, &r);
            let lam2 = smoothing(self.second_stage_cutoff_hz(), ts);
            for i in 0..n {
                next.law_rate[i] = aware::second_stage(self.state.law_rate[i], qd[i], lam2);
                qd[i] += w[i] * (next.law_rate[i] - qd[i]);
                sig[i].qd = qd[i];
            }
        }
        let mut d = Diagnostics {
            reference: r,
            ..Default::default()
        };
        for i in 0..n {
            d.e[i] = r.q[i] - q[i];
            d.e_dot[i] = r.qd[i] - qd[i];
        }
        let mut out = ControlOutput {
            n_joints: n,
            ..Default::default()
        };
        // `direct`: the law gives the motor torque itself (paper-literal TSM, paper PD) and the
        // inner spring-torque loop is not used.
        let direct = self.outer_law(&q, &qd, &sig, &r, &mut d);
        // The actuator-aware law's operating point: the model torque of the reference's
        // acceleration alone (no feedback) and the integral torque τ_I (crate::aware,
        // departure 2), which τ_k* carries as well.
        let mut tau_ff = [0.0; 3];
        if aware {
            tau_ff = self.model.inverse_dynamics(&q, &qd, &r.qdd);
            for i in 0..n {
                tau_ff[i] += self.state.integral_torque[i];
                d.tau_k_star[i] += self.state.integral_torque[i];
            }
        }
        // The inner loop's position term before its clamp (`tsm-aware`'s anti-windup).
        let mut pos_term = [0.0; 3];
        for i in 0..n {
            let dr = &self.model.drives[i];
            if !direct {
                let phi_star = if aware {
                    // τ_k* becomes the spring torque of the scheduled deflection.
                    let (phi, tau) = scheduled_deflection(dr, d.tau_k_star[i], tau_ff[i]);
                    d.tau_k_star[i] = tau;
                    phi
                } else {
                    desired_deflection(dr, d.tau_k_star[i])
                };
                if self.state.samples == 0 {
                    next.phi_star_rate[i] = 0.0;
                } else if restarted[i] {
                    // φ*_{k−1} belongs to the rejected reading: no new difference, rate kept.
                    next.phi_star_rate[i] = self.state.phi_star_rate[i];
                } else {
                    let raw = (phi_star - self.state.phi_star_prev[i]) / ts;
                    next.phi_star_rate[i] =
                        self.state.phi_star_rate[i] + lam_phi * (raw - self.state.phi_star_rate[i]);
                }
                next.phi_star_prev[i] = phi_star;
                let io = motor_torque(
                    dr,
                    &self.config.inner,
                    &sig[i],
                    d.tau_k_star[i],
                    phi_star,
                    next.phi_star_rate[i],
                    r.qdd[i],
                );
                d.phi_star[i] = phi_star;
                d.tau_m_unsaturated[i] = io.tau_m;
                pos_term[i] = io.position_term;
            }
            let u = d.tau_m_unsaturated[i];
            if !u.is_finite() {
                return Err(ControlError::Diverged { joint: i, t });
            }
            out.motor_torque[i] = u.clamp(-dr.torque_limit, dr.torque_limit);
            d.saturated[i] = u.abs() > dr.torque_limit;
        }
        if let (true, OuterLaw::Tsm { params, .. }) = (aware, &self.config.law) {
            // τ_I with conditional integration (crate::aware, departures 2 and 3).
            let m = self.model.inertia_diagonal(&q);
            for i in 0..n {
                next.integral_torque[i] = aware::integrate(
                    &params[i],
                    &self.model.drives[i],
                    self.state.integral_torque[i],
                    (d.s[i], m[i], ts),
                    (d.tau_m_unsaturated[i], pos_term[i]),
                );
            }
        }
        out.diagnostics = d;
        Ok((out, next))
    }

    /// The time, the encoder readings (as many as the model has joints) and the reference
    /// sample must be finite.
    fn check_inputs(&self, t: f64, y: &EncoderReadings, r: &RefSample) -> Result<(), ControlError> {
        let n = self.model.n;
        if !t.is_finite() {
            return Err(ControlError::NonFiniteInput {
                name: "t",
                index: 0,
                value: t,
            });
        }
        if y.n_joints != n {
            return Err(ControlError::JointCount {
                what: "encoder readings",
                got: y.n_joints,
                expected: n,
            });
        }
        for i in 0..n {
            for (name, v) in [("link encoder", y.link[i]), ("motor encoder", y.motor[i])] {
                if !v.is_finite() {
                    return Err(ControlError::NonFiniteInput {
                        name,
                        index: i,
                        value: v,
                    });
                }
            }
        }
        for i in 0..n {
            for (name, v) in [
                ("reference q", r.q[i]),
                ("reference qd", r.qd[i]),
                ("reference qdd", r.qdd[i]),
            ] {
                if !v.is_finite() {
                    return Err(ControlError::NonFiniteInput {
                        name,
                        index: i,
                        value: v,
                    });
                }
            }
        }
        Ok(())
    }

    /// The outer law at the sample: the sliding variable and required acceleration (TSM) and
    /// the commanded spring torque τ_k* or, for a law that gives the motor torque itself
    /// (paper-literal TSM, paper PD; then `true`), the unsaturated motor torque, into `d`.
    fn outer_law(
        &self,
        q: &[f64; 3],
        qd: &[f64; 3],
        sig: &[JointSignals; MAX_JOINTS],
        r: &RefSample,
        d: &mut Diagnostics,
    ) -> bool {
        let n = self.model.n;
        match self.config.law {
            OuterLaw::Tsm {
                params,
                mode,
                reaching,
            } => {
                for i in 0..n {
                    let p = &params[i];
                    d.s[i] = p.surface(d.e[i], d.e_dot[i]);
                    d.a[i] = match mode {
                        TsmMode::Corrected | TsmMode::ActuatorAware => {
                            r.qdd[i] - p.required_error_acceleration(d.e[i], d.e_dot[i], reaching)
                        }
                        TsmMode::PaperLiteral => {
                            p.paper_literal_acceleration(d.e[i], d.e_dot[i], r.qdd[i])
                        }
                    };
                }
                match mode {
                    TsmMode::Corrected | TsmMode::ActuatorAware => {
                        d.tau_k_star = self.model.inverse_dynamics(q, qd, &d.a);
                        false
                    }
                    TsmMode::PaperLiteral => {
                        // Eq. (15) as printed: τ_m = (1/R1R2)(J_e a + b_e θ̇_e) + J_eq θ̈_r + b_eq θ̇_r.
                        let tl = self.model.inertia_and_damping(q, qd, &d.a);
                        for i in 0..n {
                            let dr = &self.model.drives[i];
                            d.tau_m_unsaturated[i] = dr.drive_factor * tl[i]
                                + dr.j_eq * sig[i].alpha_r
                                + dr.b_eq * sig[i].omega_r;
                        }
                        true
                    }
                }
            }
            OuterLaw::Pd { gains } => {
                let g = self.model.gravity(q);
                for i in 0..n {
                    d.a[i] = r.qdd[i];
                    d.tau_k_star[i] = gains[i].spring_torque(d.e[i], d.e_dot[i], g[i]);
                }
                false
            }
            OuterLaw::PdPaper { gains } => {
                for i in 0..n {
                    d.a[i] = r.qdd[i];
                    d.tau_m_unsaturated[i] = gains[i].spring_torque(d.e[i], d.e_dot[i], 0.0);
                }
                true
            }
        }
    }
}
