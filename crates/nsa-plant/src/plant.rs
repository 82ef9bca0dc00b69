//! The plant: one NSA joint driving a link (experiment 1) or the 3-DOF robot (experiment 2).
//!
//! # State vector (flat, exported/imported exactly)
//! `state()` = [t, (θ_r, θ̇_r, θ_l, θ̇_l, z) for each joint], length 1 + 5·n_joints: time first,
//! then per joint the motor angle and velocity (rotor side, before the gear), the link
//! coordinate and velocity (rad, or m for joint 3) and the hysteresis state z (always 0 for
//! the cable joint). The encoder noise is a pure function of this state (see
//! [`crate::encoder`]), so `set_state(state())` restores the plant bitwise.
//!
//! # Stepping
//! `advance(h, inputs)` integrates [t, t+h] with the motor torques held constant (zero-order
//! hold), by RK4 with n = ⌈h/max_substep⌉ equal substeps, by RK4 restarted at the non-smooth
//! instants of the right-hand side ([`Plant::switching_functions`],
//! [`crate::integrate::rk4_events`]), or by adaptive Dormand–Prince 5(4).
//! Any h > 0 is accepted. Non-finite inputs are rejected with an error; a non-finite state after
//! the step (diverged closed loop) is reported as [`PlantError::Diverged`] and the state is left
//! unchanged.

use nalgebra::Vector3;

use crate::dynamics::MassProperties;
use crate::error::{positive, PlantError};
use crate::integrate::{
    dopri5, rk4, rk4_events, rk4_substeps, EventSettings, EventStats, Integrator,
    IntegratorFailure, MAX_EVENTS_LIMIT,
};
use crate::joint::Joint;
use crate::kinematics::Kinematics;
use crate::params::PlantParams;

/// Maximum number of joints.
pub const MAX_JOINTS: usize = 3;
/// State entries per joint.
pub const STATE_PER_JOINT: usize = 5;
const NX: usize = MAX_JOINTS * STATE_PER_JOINT;
/// Switching functions per joint ([`Plant::switching_functions`]).
pub const SWITCHING_PER_JOINT: usize = 4;
/// Length of [`Plant::switching_functions`]' result.
pub const N_SWITCHING: usize = MAX_JOINTS * SWITCHING_PER_JOINT;

/// Inputs held over one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlantInputs {
    /// Motor torque command per joint \[Nm\] (saturated at ±τ_max inside the plant).
    pub motor_torque: [f64; MAX_JOINTS],
    /// External torque/force on the link per joint [Nm or N] (τ_ext of Eq. (8); a disturbance).
    pub external: [f64; MAX_JOINTS],
}

/// Per-joint outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointOutputs {
    /// Link position θ_l \[rad\] (or d3 \[m\]).
    pub link_position: f64,
    /// Link velocity.
    pub link_velocity: f64,
    /// Motor position θ_r \[rad\] (rotor side, before the gear).
    pub motor_position: f64,
    /// Motor velocity θ̇_r [rad/s].
    pub motor_velocity: f64,
    /// Deflection φ \[rad\] (or cable stretch \[m\]).
    pub deflection: f64,
    /// Elastic torque τ_k \[Nm\] (or cable force \[N\]).
    pub spring_torque: f64,
    /// Quantised link encoder reading.
    pub link_encoder: f64,
    /// Quantised motor encoder reading.
    pub motor_encoder: f64,
}

/// All outputs at the current time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlantOutputs {
    /// Plant time.
    pub t: f64,
    /// Number of valid joints in `joints`.
    pub n_joints: usize,
    /// Per joint (only the first `n_joints` are meaningful).
    pub joints: [JointOutputs; MAX_JOINTS],
    /// End-effector position by forward kinematics \[m\] (zeros for the single-joint rig).
    pub end_effector: [f64; 3],
}

/// Encoder readings: what the controller is allowed to see.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EncoderReadings {
    /// Number of valid joints.
    pub n_joints: usize,
    /// Motor angle readings \[rad\].
    pub motor: [f64; MAX_JOINTS],
    /// Link readings \[rad\] or \[m\].
    pub link: [f64; MAX_JOINTS],
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Body {
    SingleLink {
        inertia: f64,
    },
    Robot {
        kin: Kinematics,
        masses: MassProperties,
    },
}

/// The plant.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    params: PlantParams,
    joints: [Joint; MAX_JOINTS],
    n: usize,
    body: Body,
    integrator: Integrator,
    /// Per joint, the constant factors of the right-hand side, computed once from `joints`.
    constants: [JointConstants; MAX_JOINTS],
    /// [t, x...].
    s: [f64; 1 + NX],
}

/// The constant factors [`Joint::motor_acceleration`] recomputes on every call (two of them
/// with two divisions each), computed once by the same expressions, so the right-hand side
/// that uses them is bitwise the same.
#[derive(Debug, Clone, Copy, PartialEq)]
struct JointConstants {
    /// ℓ/(R1R2), [`Joint::drive_factor`].
    drive: f64,
    /// b_eq of Eq. (7), [`crate::joint::MotorDrive::b_eq`].
    b_eq: f64,
    /// J_eq of Eq. (7), [`crate::joint::MotorDrive::j_eq`].
    j_eq: f64,
    /// Which of the joint's switching functions (θ̇_r, θ̇_l, φ̇, z) mark a non-smooth instant
    /// of its right-hand side ([`Plant::switching_functions`]).
    watch: [bool; 4],
    /// The smoothing velocity ε of the motor friction.
    eps_motor: f64,
}

impl JointConstants {
    fn of(j: &Joint) -> Self {
        JointConstants {
            drive: j.drive_factor(),
            b_eq: j.motor.b_eq(),
            j_eq: j.motor.j_eq(),
            watch: j.switching_watch(),
            eps_motor: j.motor.friction.smoothing_velocity,
        }
    }
}

impl Plant {
    /// Build a plant at rest at the origin from validated parameters.
    pub fn new(params: &PlantParams) -> Result<Self, PlantError> {
        let (joints, n, body) = match params {
            PlantParams::SingleJoint(p) => {
                positive("link_inertia", p.link_inertia)?;
                let j = Joint::from_nsa(&p.joint, "joint")?;
                (
                    [j, j, j],
                    1,
                    Body::SingleLink {
                        inertia: p.link_inertia,
                    },
                )
            }
            PlantParams::Robot3dof(p) => {
                p.kinematics.validate("kinematics")?;
                p.masses.validate("masses")?;
                (
                    [
                        Joint::from_nsa(&p.joint1, "joint1")?,
                        Joint::from_nsa(&p.joint2, "joint2")?,
                        Joint::from_cable(&p.joint3, "joint3")?,
                    ],
                    3,
                    Body::Robot {
                        kin: p.kinematics,
                        masses: p.masses,
                    },
                )
            }
        };
        let integrator = params.integrator();
        validate_integrator(&integrator)?;
        Ok(Plant {
            params: *params,
            joints,
            n,
            body,
            integrator,
            constants: joints.map(|j| JointConstants::of(&j)),
            s: [0.0; 1 + NX],
        })
    }

    /// The parameters the plant was built from.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// Number of joints (1 or 3).
    pub fn n_joints(&self) -> usize {
        self.n
    }

    /// Joint model `i`.
    pub fn joint(&self, i: usize) -> &Joint {
        &self.joints[i.min(MAX_JOINTS - 1)]
    }

    /// Kinematics (None for the single-joint rig).
    pub fn kinematics(&self) -> Option<&Kinematics> {
        match &self.body {
            Body::Robot { kin, .. } => Some(kin),
            Body::SingleLink { .. } => None,
        }
    }

    /// Mass properties (None for the single-joint rig).
    pub fn masses(&self) -> Option<&MassProperties> {
        match &self.body {
            Body::Robot { masses, .. } => Some(masses),
            Body::SingleLink { .. } => None,
        }
    }

    /// The integrator in use.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// Change the integrator.
    pub fn set_integrator(&mut self, integrator: Integrator) -> Result<(), PlantError> {
        validate_integrator(&integrator)?;
        self.integrator = integrator;
        Ok(())
    }

    /// Plant time.
    pub fn time(&self) -> f64 {
        self.s[0]
    }

    /// Length of the flat state vector: 1 + 5·n_joints.
    pub fn state_len(&self) -> usize {
        1 + STATE_PER_JOINT * self.n
    }

    /// The flat state vector [t, (θ_r, θ̇_r, θ_l, θ̇_l, z) per joint].
    pub fn state(&self) -> &[f64] {
        &self.s[..self.state_len()]
    }

    /// Restore a state exported by [`Plant::state`] (bitwise exact).
    pub fn set_state(&mut self, state: &[f64]) -> Result<(), PlantError> {
        if state.len() != self.state_len() {
            return Err(PlantError::InvalidState(format!(
                "length {} but this plant has {} entries (1 + 5 x {} joints)",
                state.len(),
                self.state_len(),
                self.n
            )));
        }
        if let Some(i) = state.iter().position(|v| !v.is_finite()) {
            return Err(PlantError::InvalidState(format!(
                "entry {i} is not finite ({})",
                state[i]
            )));
        }
        self.s[..state.len()].copy_from_slice(state);
        Ok(())
    }

    /// Put the plant at rest at link configuration `q` (length n_joints) with every spring in
    /// static equilibrium with gravity: φ_i = τ_k⁻¹(g_i(q)), θ_r,i = (q_i + φ_i)·R1R2/ℓ, z = 0.
    /// Time is set to `t0`.
    pub fn set_rest_configuration(&mut self, t0: f64, q: &[f64]) -> Result<(), PlantError> {
        if q.len() != self.n {
            return Err(PlantError::InvalidState(format!(
                "rest configuration has {} entries, plant has {} joints",
                q.len(),
                self.n
            )));
        }
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(PlantError::NonFiniteInput {
                name: "rest configuration",
                index: i,
                value: q[i],
            });
        }
        if !t0.is_finite() {
            return Err(PlantError::NonFiniteInput {
                name: "t0",
                index: 0,
                value: t0,
            });
        }
        let mut qa = [0.0; 3];
        qa[..self.n].copy_from_slice(q);
        let g = match &self.body {
            Body::Robot { masses, .. } => masses.gravity_vector(&qa),
            Body::SingleLink { .. } => Vector3::zeros(),
        };
        self.s = [0.0; 1 + NX];
        self.s[0] = t0;
        for i in 0..self.n {
            let j = &self.joints[i];
            let phi = j.coupling.deflection_for_torque(g[i]);
            let x = &mut self.s[1 + STATE_PER_JOINT * i..1 + STATE_PER_JOINT * (i + 1)];
            x[0] = (qa[i] + phi) / j.drive_factor();
            x[2] = qa[i];
        }
        Ok(())
    }

    /// Right-hand side ẋ = f(x, u) of the ODE on the (padded) 15-entry state.
    pub fn derivative(&self, x: &[f64; NX], u: &PlantInputs, dx: &mut [f64; NX]) {
        let mut tau_k = [0.0; MAX_JOINTS];
        for i in 0..self.n {
            let j = &self.joints[i];
            let c = &self.constants[i];
            let b = STATE_PER_JOINT * i;
            let (th_r, w_r, q, v, z) = (x[b], x[b + 1], x[b + 2], x[b + 3], x[b + 4]);
            let f = c.drive;
            let phi = f * th_r - q;
            let phi_dot = f * w_r - v;
            tau_k[i] = j.coupling.torque(phi, phi_dot, z);
            dx[b] = w_r;
            // Joint::motor_acceleration, Eq. (7), with its constant factors cached.
            dx[b + 1] = (j.motor.saturate(u.motor_torque[i])
                - c.b_eq * w_r
                - j.motor.friction.force(w_r)
                - f * tau_k[i])
                / c.j_eq;
            dx[b + 2] = v;
            dx[b + 4] = j.coupling.hysteresis_rate(z, phi_dot);
        }
        match &self.body {
            Body::SingleLink { inertia } => {
                let j = &self.joints[0];
                dx[3] = (tau_k[0] - j.link_dissipation(x[3]) - u.external[0]) / inertia;
            }
            Body::Robot { masses, .. } => {
                let q = [x[2], x[7], x[12]];
                let qd = [x[3], x[8], x[13]];
                // M is diagonal: its Cholesky factor is diag(√M_ii), and the solve
                // L Lᵀ q̈ = rhs is q̈_i = (rhs_i / √M_ii) / √M_ii, bitwise what the generic
                // `mass_matrix(q).cholesky()?.solve(rhs)` computes (tested), without the
                // general 3×3 factorisation; it fails (NaN) where that fails, on M_ii ≤ 0.
                let (m, mut rhs) = masses.diagonal_and_bias(&q, &qd);
                for i in 0..3 {
                    rhs[i] += tau_k[i] - self.joints[i].link_dissipation(qd[i]) - u.external[i];
                }
                if m.iter().all(|&mi| mi > 0.0) {
                    for (i, d) in [3, 8, 13].into_iter().enumerate() {
                        let l = m[i].sqrt();
                        dx[d] = rhs[i] / l / l;
                    }
                } else {
                    dx[3] = f64::NAN;
                    dx[8] = f64::NAN;
                    dx[13] = f64::NAN;
                }
            }
        }
    }

    /// The switching functions at state x of the event-locating RK4, for a band of `band`
    /// times the motor friction's smoothing velocity ε_m: per joint (θ̇_r − bε_m, θ̇_r + bε_m,
    /// θ̇_l, z) (θ̇_r in place of the first for b = 0), with +1 in place of those that mark
    /// nothing for that joint.
    ///
    /// [`Plant::derivative`] is smooth (C^∞) in x except where one of these changes sign:
    /// * the motor velocity θ̇_r and the link velocity θ̇_l, where the friction's smoothed
    ///   sgn, tanh(v/ε), is steepest (slope F_s/ε), for a friction law with a Coulomb or
    ///   static level. On the links (ε = 2–5 mm/s or mrad/s) the whole rise of tanh takes far
    ///   less than a 1 ms step: it is a kink at v = 0, located. On the motors (ε = 0.5 rad/s,
    ///   F_s/(ε J_eq) ≈ 500 s⁻¹) the rise lasts over several steps: the edges of the band
    ///   |θ̇_r| < bε_m are located, and inside it the steps are shorter;
    /// * the hysteretic state z (|z| in the Bouc–Wen rate), for a Bouc–Wen law with β or γ.
    ///
    /// Not located: the deflection rate φ̇ (|φ̇| in the Bouc–Wen rate) is a kink too, but a
    /// weak one (it makes z̈, not ż, jump, by 2β z φ̈) that the chattering motor velocity
    /// crosses every few steps; locating it made the robot circle's open-loop replay 2× more
    /// accurate for 3.3 more evaluations per step (docs/src/development/benchmarks.md). The
    /// other branches of f are not instants of non-smoothness: the cable's smooth maximum is
    /// C^∞, the friction law's two shortcuts return the exact values of the smooth formula (see
    /// [`crate::friction::Friction::force`]), and the motor torque's saturation acts on an
    /// input held constant over the step.
    pub fn switching_functions(&self, x: &[f64; NX], band: f64) -> [f64; N_SWITCHING] {
        let mut g = [1.0; N_SWITCHING];
        for i in 0..self.n {
            let c = &self.constants[i];
            let b = STATE_PER_JOINT * i;
            let w = x[b + 1];
            let bm = band * c.eps_motor;
            let gi = &mut g[SWITCHING_PER_JOINT * i..SWITCHING_PER_JOINT * (i + 1)];
            if c.watch[0] {
                if bm > 0.0 {
                    gi[0] = w - bm;
                    gi[1] = w + bm;
                } else {
                    gi[0] = w;
                }
            }
            if c.watch[1] {
                gi[2] = x[b + 3];
            }
            if c.watch[3] {
                gi[3] = x[b + 4];
            }
        }
        g
    }

    /// Which of [`Plant::switching_functions`] are kinks of f (their instants are refined):
    /// zero link velocity and z = 0, and zero motor velocity when there is no band (the band
    /// edges are not kinks).
    pub fn kinks(band: f64) -> [bool; N_SWITCHING] {
        std::array::from_fn(|j| match j % SWITCHING_PER_JOINT {
            0 => band <= 0.0,
            1 => false,
            _ => true,
        })
    }

    /// Whether some motor velocity with friction lies inside its band |θ̇_r| < band·ε_m at x.
    pub fn in_friction_band(&self, x: &[f64; NX], band: f64) -> bool {
        (0..self.n).any(|i| {
            let c = &self.constants[i];
            c.watch[0] && x[STATE_PER_JOINT * i + 1].abs() < band * c.eps_motor
        })
    }

    /// Integrate over [t, t+h] with inputs held constant. The step and the new time are
    /// snapped to whole nanoseconds when they are within 10 ps of one
    /// ([`crate::integrate::snap_time`]), so that masters whose time arithmetic differs in
    /// the last bits integrate the same plant bit for bit.
    pub fn advance(&mut self, h: f64, inputs: &PlantInputs) -> Result<(), PlantError> {
        self.advance_with_stats(h, inputs).map(|_| ())
    }

    /// [`Plant::advance`], returning what the integrator did: right-hand-side evaluations,
    /// events located and fallbacks (for RK4, 4 evaluations per substep; for Dormand–Prince,
    /// 7 per accepted or rejected step).
    pub fn advance_with_stats(
        &mut self,
        h: f64,
        inputs: &PlantInputs,
    ) -> Result<EventStats, PlantError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(PlantError::InvalidStep(h));
        }
        let h = crate::integrate::snap_time(h);
        for i in 0..self.n {
            if !inputs.motor_torque[i].is_finite() {
                return Err(PlantError::NonFiniteInput {
                    name: "motor_torque",
                    index: i,
                    value: inputs.motor_torque[i],
                });
            }
            if !inputs.external[i].is_finite() {
                return Err(PlantError::NonFiniteInput {
                    name: "external",
                    index: i,
                    value: inputs.external[i],
                });
            }
        }
        let t0 = self.s[0];
        let mut x = [0.0; NX];
        x.copy_from_slice(&self.s[1..]);
        let rhs = |_t: f64, x: &[f64; NX], dx: &mut [f64; NX]| self.derivative(x, inputs, dx);
        let mut stats = EventStats::default();
        match self.integrator {
            Integrator::Rk4 { max_substep } => {
                let n = rk4_substeps(h, max_substep);
                rk4(rhs, t0, &mut x, h, n);
                stats.evaluations = 4 * n;
            }
            Integrator::Rk4Events {
                max_step,
                max_events,
                fallback_substeps,
                band,
                band_substeps,
            } => {
                stats = rk4_events(
                    rhs,
                    |x| self.switching_functions(x, band),
                    Self::kinks(band),
                    |x| band > 0.0 && self.in_friction_band(x, band),
                    t0,
                    &mut x,
                    h,
                    EventSettings {
                        segments: rk4_substeps(h, max_step),
                        max_events,
                        fallback_substeps,
                        fine_substeps: band_substeps,
                    },
                );
            }
            Integrator::Dopri5 {
                rtol,
                atol,
                max_step,
            } => {
                let s = dopri5(rhs, t0, &mut x, h, rtol, atol, max_step, None).map_err(|e| {
                    PlantError::Integrator {
                        t: t0,
                        reason: match e {
                            IntegratorFailure::StepTooSmall => "step size underflow",
                            IntegratorFailure::TooManySteps => "too many steps",
                            IntegratorFailure::NonFinite => "non-finite derivative",
                        },
                    }
                })?;
                stats.evaluations = 1 + 6 * (s.accepted + s.rejected);
            }
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(PlantError::Diverged {
                t: t0,
                index: 1 + i,
            });
        }
        self.s[1..].copy_from_slice(&x);
        self.s[0] = crate::integrate::snap_time(t0 + h);
        Ok(stats)
    }

    /// Link configuration q (padded to 3).
    fn link_q(&self) -> [f64; 3] {
        let mut q = [0.0; 3];
        for (i, qi) in q.iter_mut().enumerate().take(self.n) {
            *qi = self.s[1 + STATE_PER_JOINT * i + 2];
        }
        q
    }

    /// Encoder readings at the current time.
    pub fn encoders(&self) -> EncoderReadings {
        let t = self.s[0];
        let mut r = EncoderReadings {
            n_joints: self.n,
            ..Default::default()
        };
        for i in 0..self.n {
            let j = &self.joints[i];
            let b = 1 + STATE_PER_JOINT * i;
            r.motor[i] = j.encoder.read_motor(self.s[b], t, i);
            r.link[i] = j.encoder.read_link(self.s[b + 2], j.prismatic, t, i);
        }
        r
    }

    /// All outputs (true values and encoder readings) at the current time.
    pub fn outputs(&self) -> PlantOutputs {
        let enc = self.encoders();
        let mut out = PlantOutputs {
            t: self.s[0],
            n_joints: self.n,
            ..Default::default()
        };
        for i in 0..self.n {
            let j = &self.joints[i];
            let b = 1 + STATE_PER_JOINT * i;
            let (th_r, w_r, q, v, z) = (
                self.s[b],
                self.s[b + 1],
                self.s[b + 2],
                self.s[b + 3],
                self.s[b + 4],
            );
            let f = j.drive_factor();
            let phi = f * th_r - q;
            out.joints[i] = JointOutputs {
                link_position: q,
                link_velocity: v,
                motor_position: th_r,
                motor_velocity: w_r,
                deflection: phi,
                spring_torque: j.coupling.torque(phi, f * w_r - v, z),
                link_encoder: enc.link[i],
                motor_encoder: enc.motor[i],
            };
        }
        if let Body::Robot { kin, .. } = &self.body {
            out.end_effector = kin.forward(&self.link_q());
        }
        out
    }

    /// Total mechanical energy: motor kinetic energy Σ ½J_eq θ̇_r², link kinetic energy,
    /// elastic potential energy and gravity potential energy (hysteresis excluded). Conserved
    /// when friction, damping, hysteresis and inputs are zero.
    pub fn energy(&self) -> f64 {
        let mut e = 0.0;
        for i in 0..self.n {
            let j = &self.joints[i];
            let b = 1 + STATE_PER_JOINT * i;
            e += 0.5 * j.motor.j_eq() * self.s[b + 1] * self.s[b + 1];
            e += j
                .coupling
                .energy(j.drive_factor() * self.s[b] - self.s[b + 2]);
        }
        match &self.body {
            Body::SingleLink { inertia } => e += 0.5 * inertia * self.s[4] * self.s[4],
            Body::Robot { masses, .. } => {
                let q = self.link_q();
                let qd = [self.s[4], self.s[9], self.s[14]];
                e += masses.kinetic_energy(&q, &qd) + masses.potential_energy(&q);
            }
        }
        e
    }
}

/// The smallest RK4 `max_substep` a plant accepts \[s\] (the plant FMU's declared minimum):
/// below it one 1 ms sample would take more than 1000 substeps.
pub const MIN_MAX_SUBSTEP: f64 = 1e-6;

/// A count of substeps in [1, 1000].
fn substeps_in_range(name: &str, n: usize) -> Result<(), PlantError> {
    if (1..=1000).contains(&n) {
        Ok(())
    } else {
        Err(PlantError::InvalidParameter {
            name: name.into(),
            value: n as f64,
            reason: "is outside the allowed range [1, 1000]",
        })
    }
}

fn validate_integrator(i: &Integrator) -> Result<(), PlantError> {
    match *i {
        Integrator::Rk4 { max_substep } => {
            positive("integrator.max_substep", max_substep)?;
            if max_substep < MIN_MAX_SUBSTEP {
                return Err(PlantError::InvalidParameter {
                    name: "integrator.max_substep".into(),
                    value: max_substep,
                    reason: "is below the allowed range [1e-6, inf) s",
                });
            }
            Ok(())
        }
        Integrator::Rk4Events {
            max_step,
            max_events,
            fallback_substeps,
            band,
            band_substeps,
        } => {
            if !(band.is_finite() && band >= 0.0) {
                return Err(PlantError::InvalidParameter {
                    name: "integrator.band".into(),
                    value: band,
                    reason: "must be finite and >= 0",
                });
            }
            substeps_in_range("integrator.band_substeps", band_substeps)?;
            positive("integrator.max_step", max_step)?;
            if max_step < MIN_MAX_SUBSTEP {
                return Err(PlantError::InvalidParameter {
                    name: "integrator.max_step".into(),
                    value: max_step,
                    reason: "is below the allowed range [1e-6, inf) s",
                });
            }
            if max_events > MAX_EVENTS_LIMIT {
                return Err(PlantError::InvalidParameter {
                    name: "integrator.max_events".into(),
                    value: max_events as f64,
                    reason: "is above the allowed range [0, 64]",
                });
            }
            substeps_in_range("integrator.fallback_substeps", fallback_substeps)?;
            Ok(())
        }
        Integrator::Dopri5 {
            rtol,
            atol,
            max_step,
        } => {
            positive("integrator.rtol", rtol)?;
            positive("integrator.atol", atol)?;
            positive("integrator.max_step", max_step)
        }
    }
}
