//! The deployed 3-DOF robot loop (experiment 2) as one generic step over [`Trig`] (a [`Num`]
//! with sin/cos and the cable's inverse): the sample k of `nsa_experiment::Experiment::run`,
//!
//! ```text
//! y   = quantised encoder readings of the plant (noise w per channel, given)
//! u   = Controller::compute_with_reference(t_k, y, r(t_k)), committed  (corrected TSM, 3 joints)
//! plant.advance(T_s, u, 0)                                            (RK4, n substeps, 15 states)
//! ```
//!
//! operation for operation: the estimators with the jump guard, the TSM law, the robot model's
//! inverse dynamics M̂(q̃) a + Ĉ(q̃, q̂̇) q̂̇ + ĝ(q̃) + B̂ q̂̇ (nalgebra's products written out,
//! structural zeros included), the inverse spring curve and the cable's stretch, the φ* rate
//! filter, the inner loop with its clamp, the torque limits; the plant's right-hand side with
//! the diagonal mass matrix and bias of `MassProperties::diagonal_and_bias`, the NSA couplings,
//! the cable, friction, Bouc–Wen. At `f64` it is the real loop bit for bit (tested against
//! `Plant` + `Controller` over 12 s); at an affine enclosure with point inputs it encloses the
//! exact-real loop and the f64 run (the refutation of [`crate::deployed::robot_proof`]).
//!
//! The cable's inverse `Cable::stretch_for_force` is an iteration with a convergence test; at
//! f64 it is the real function, for an enclosure it is the monotone root of the cable's force
//! bracketed rigorously and widened by [`CABLE_SOLVER_TOLERANCE`] (the iteration's stopping
//! rule, |δ_{n+1} − δ_n| ≤ 10⁻¹⁵ (1 + |δ|), after Newton steps: a declared bound on the f64
//! solver's distance from the root, checked by a test over the force range).

use nsa_control::model::{DriveModel, LinkModel};
use nsa_control::tsm::{ReachingLaw, TsmParams};
use nsa_control::{InnerGains, OuterLaw, RefSample};
use nsa_experiment::Experiment;
use nsa_plant::cable::Cable;
use nsa_plant::dynamics::MassProperties;
use nsa_plant::integrate::{rk4_substeps, snap_time};
use nsa_plant::joint::{Coupling, Joint};
use nsa_plant::PlantParams;

use crate::certify::interval::{self, Interval, Num};
use crate::deployed::affine::Affine;
use crate::deployed::controller::{self, Estimator, Signals};
use crate::deployed::plant as pl;
use crate::deployed::single_joint::{corrected_tsm, CorrectedTsm, StepFailure};
use crate::error::VerifyError;

/// The f64 cable solver's declared distance from the exact root, relative to 1 + |δ|.
pub const CABLE_SOLVER_TOLERANCE: f64 = 1e-14;

/// A [`Num`] with what the robot needs besides: sin/cos and the cable's inverse.
pub trait Trig: Num {
    /// (sin x, cos x) (`f64::sin_cos`).
    fn sin_cos(self) -> (Self, Self);
    /// `Cable::stretch_for_force` (see the module docs); None where it cannot be enclosed.
    fn cable_stretch(c: &Cable, f: Self) -> Option<Self>;
    /// The encoder reading Δ⌊x/Δ + w⌋ (`Encoder::quantise` with the noise w given).
    fn reading(x: Self, res: f64, w: f64) -> Self {
        pl::quantise(x, res, Self::c(w))
    }
}

impl Trig for f64 {
    fn sin_cos(self) -> (f64, f64) {
        f64::sin_cos(self)
    }
    fn cable_stretch(c: &Cable, f: f64) -> Option<f64> {
        Some(c.stretch_for_force(f))
    }
}

impl Trig for Affine {
    /// sin and cos by their first-order Taylor form at the range's midpoint m: f(m) (enclosed
    /// by the outward-rounded interval sin/cos) + f'(m)(x − m) + [−r²/2, r²/2] (|f''| ≤ 1).
    fn sin_cos(self) -> (Affine, Affine) {
        let r = self.range();
        let m = r.mid();
        let rad = interval::next_up((r.hi - m).max(m - r.lo));
        let rest = interval::next_up(0.5 * rad * rad);
        let pm = Interval::point(m);
        let (sm, cm) = (pm.sin(), pm.cos());
        let dx = self - Affine::constant(m);
        let site = "sin/cos (robot model)";
        let s = Affine::uncertain(sm, site)
            + Affine::uncertain(cm, site) * dx
            + Affine::uncertain(Interval::symmetric(rest), site);
        let c = Affine::uncertain(cm, site) - Affine::uncertain(sm, site) * dx
            + Affine::uncertain(Interval::symmetric(rest), site);
        (s, c)
    }
    fn cable_stretch(c: &Cable, f: Affine) -> Option<Affine> {
        let r = f.range();
        let lo = cable_root_bound(c, r.lo, false)?;
        let hi = cable_root_bound(c, r.hi, true)?;
        Some(Affine::uncertain(
            Interval::new(lo, hi)?,
            "cable stretch (controller)",
        ))
    }
    /// Where the enclosure of x/Δ + w decides the count n, the reading is the f64 value
    /// fl(Δ n) the deployed code computes (a constant); else the quantiser's enclosure.
    fn reading(x: Affine, res: f64, w: f64) -> Affine {
        let y = (x / Affine::constant(res) + Affine::constant(w)).range();
        if y.lo.is_finite() && y.hi.is_finite() && y.lo.floor() == y.hi.floor() {
            return Affine::constant(res * y.lo.floor());
        }
        pl::quantise(x, res, Affine::constant(w))
    }
}

/// The cable's force over an interval of stretch (outward rounded): T(T0 + kδ) − T(T0 − kδ)
/// with T(x) = ½ (x + √(x² + ε²)).
fn cable_force_interval(c: &Cable, d: Interval) -> Interval {
    let k = Interval::point(c.stiffness);
    let t0 = Interval::point(c.pretension);
    let e2 = Interval::point(c.slack_smoothing) * Interval::point(c.slack_smoothing);
    let half = Interval::point(0.5);
    let smooth = |x: Interval| half * (x + (x * x + e2).sqrt());
    let kd = k * d;
    smooth(t0 + kd) - smooth(t0 - kd)
}

/// A rigorous bound on the exact root δ(f) of the cable's force (increasing in δ), widened by
/// the f64 solver's tolerance: below it (`upper` false) or above it.
fn cable_root_bound(c: &Cable, f: f64, upper: bool) -> Option<f64> {
    let d = c.stretch_for_force(f);
    let mut step = CABLE_SOLVER_TOLERANCE * (1.0 + d.abs());
    for _ in 0..40 {
        let x = if upper { d + step } else { d - step };
        let fx = cable_force_interval(c, Interval::point(x));
        let ok = if upper { fx.lo >= f } else { fx.hi <= f };
        if ok && x.is_finite() {
            // The solver's result lies within the tolerance of the root: widen once more.
            let w = CABLE_SOLVER_TOLERANCE * (1.0 + x.abs());
            return Some(if upper { x + w } else { x - w });
        }
        step *= 2.0;
    }
    None
}

/// The experiment's constants of the robot loop, as the real code computes them.
#[derive(Debug, Clone)]
pub struct RobotLoop {
    pub ts: f64,
    pub t0: f64,
    pub n_samples: usize,
    pub window: [f64; 2],
    tsm: [TsmParams; 3],
    reaching: ReachingLaw,
    drives: [DriveModel; 3],
    model_masses: MassProperties,
    inner: InnerGains,
    lam_l: f64,
    lam_m: f64,
    lam_phi: f64,
    max_step: f64,
    /// The real plant's joints and masses (the experiment's mismatch applied).
    pub joints: [Joint; 3],
    masses: MassProperties,
    h: f64,
    substeps: usize,
    controller: nsa_control::Controller,
}

/// The loop's state after a sample: the plant's 15 states and clock, the controller's state.
#[derive(Debug, Clone, Copy)]
pub struct RobotState<T> {
    pub x: [T; 15],
    pub t_plant: f64,
    pub samples: u64,
    pub link: [Estimator<T>; 3],
    pub motor: [Estimator<T>; 3],
    pub phi_star_prev: [T; 3],
    pub phi_star_rate: [T; 3],
}

/// The encoder noise of one sample (counts; \[link, motor\] per joint): given values, or
/// numbers of the arithmetic (a set).
#[derive(Debug, Clone, Copy)]
pub enum Readings<'a, T> {
    Point(&'a [[f64; 2]; 3]),
    Set(&'a [[T; 2]; 3]),
}

/// What one sample shows besides the next state.
#[derive(Debug, Clone, Copy)]
pub struct RobotSample<T> {
    /// e_i = q_exp,i(t_k) − q_i(t_k) (true), and τ_m,i after the controller's limit.
    pub e: [T; 3],
    pub tau_m: [T; 3],
}

impl RobotLoop {
    /// The loop of the experiment's TSM controller `law` (corrected mode, 3-DOF robot).
    pub fn new(exp: &Experiment, law: &OuterLaw) -> Result<Self, VerifyError> {
        let setup = |m: String| VerifyError::Setup(m);
        let PlantParams::Robot3dof(actual) = exp.actual else {
            return Err(setup("the robot loop needs a 3-DOF robot plant".into()));
        };
        let CorrectedTsm {
            params,
            reaching,
            ctrl,
            plant,
            max_substep,
        } = corrected_tsm(exp, law, "the robot transcription")?;
        let model = ctrl.model();
        let LinkModel::Robot { masses, .. } = model.link else {
            return Err(setup("robot controller model expected".into()));
        };
        let cfg = ctrl.config();
        let ts = cfg.ts;
        let h = snap_time(ts);
        let smoothing = nsa_control::estimator::smoothing;
        Ok(RobotLoop {
            ts,
            t0: exp.file.t0,
            n_samples: exp.n_samples(),
            window: exp.file.steady_state_window,
            tsm: [params[0], params[1], params[2]],
            reaching,
            drives: [model.drives[0], model.drives[1], model.drives[2]],
            model_masses: masses,
            inner: cfg.inner,
            lam_l: smoothing(cfg.estimator.link_cutoff_hz, ts),
            lam_m: smoothing(cfg.estimator.motor_cutoff_hz, ts),
            lam_phi: smoothing(cfg.inner.deflection_rate_cutoff_hz, ts),
            max_step: nsa_control::estimator::MAX_LINK_RATE * ts,
            joints: [*plant.joint(0), *plant.joint(1), *plant.joint(2)],
            masses: actual.masses,
            h,
            substeps: rk4_substeps(h, max_substep),
            controller: ctrl,
        })
    }

    /// t_k = t0 + k T_s and the controller's reference there (the real reference code).
    pub fn reference_at(&self, k: usize) -> Result<(f64, RefSample), VerifyError> {
        let t = self.t0 + k as f64 * self.ts;
        let r = self
            .controller
            .reference()
            .sample(t)
            .map_err(|e| VerifyError::Setup(format!("reference at t = {t}: {e}")))?;
        Ok((t, r))
    }

    /// The resolutions (link, motor) of joint i's encoders \[rad or m, rad\].
    pub fn resolutions(&self, i: usize) -> (f64, f64) {
        let j = &self.joints[i];
        (
            j.encoder.link_resolution(j.prismatic),
            j.encoder.motor_resolution(),
        )
    }

    /// The state of the real plant `state` (t, then 15 entries), controller fresh, as points.
    pub fn initial_state<T: Num>(&self, state: &[f64]) -> Option<RobotState<T>> {
        if state.len() != 16 {
            return None;
        }
        Some(RobotState {
            x: std::array::from_fn(|i| T::c(state[1 + i])),
            t_plant: state[0],
            samples: 0,
            link: [Estimator::fresh(); 3],
            motor: [Estimator::fresh(); 3],
            phi_star_prev: [T::c(0.0); 3],
            phi_star_rate: [T::c(0.0); 3],
        })
    }

    /// One sample k from `st` with the encoder noise `w` (counts; \[link, motor\] per joint)
    /// and no external torque. `fault`: the first sample's readings are 0.
    pub fn step<T: Trig>(
        &self,
        k: usize,
        r: &RefSample,
        st: &RobotState<T>,
        w: &[[f64; 2]; 3],
        fault: bool,
    ) -> Result<(RobotState<T>, RobotSample<T>), StepFailure> {
        self.step_with(k, r, st, Readings::Point(w), None, fault)
    }

    /// [`RobotLoop::step`] with the readings' noise as numbers of the arithmetic (a set for an
    /// enclosure) and the plant's parameters scaled (`box_params`: the link-mass factor φ,
    /// which scales M(q), C(q, q̇) and g(q) together as the mismatch's `link_inertia` scales
    /// every mass and inertia, and the link-damping factor ψ, relative to the experiment's).
    /// At φ = ψ = 1 the scaled right-hand side is the exact-real one but not the f64
    /// program's operation order: an enclosure with the factors encloses the exact-real loop.
    pub fn step_with<T: Trig>(
        &self,
        k: usize,
        r: &RefSample,
        st: &RobotState<T>,
        readings: Readings<'_, T>,
        box_params: Option<(T, T)>,
        fault: bool,
    ) -> Result<(RobotState<T>, RobotSample<T>), StepFailure> {
        let mut link = [T::c(0.0); 3];
        let mut motor = [T::c(0.0); 3];
        if !(fault && k == 0) {
            for i in 0..3 {
                let (rl, rm) = self.resolutions(i);
                T::site(pl::site::QUANTISER);
                (link[i], motor[i]) = match readings {
                    Readings::Point(w) => (
                        T::reading(st.x[5 * i + 2], rl, w[i][0]),
                        T::reading(st.x[5 * i], rm, w[i][1]),
                    ),
                    Readings::Set(w) => (
                        pl::quantise(st.x[5 * i + 2], rl, w[i][0]),
                        pl::quantise(st.x[5 * i], rm, w[i][1]),
                    ),
                };
            }
        }
        if link.iter().chain(&motor).any(|v| !v.finite()) {
            return Err(StepFailure::NonFinite("encoder readings"));
        }
        let e: [T; 3] = std::array::from_fn(|i| T::c(r.q[i]) - st.x[5 * i + 2]);
        let mut next = *st;
        next.samples += 1;
        let mut restarted = [false; 3];
        for i in 0..3 {
            let (est, guard) = st.link[i]
                .update_guarded(link[i], self.ts, self.lam_l, self.max_step)
                .map_err(StepFailure::Branch)?;
            restarted[i] = guard.is_some_and(|g| g.1);
            next.link[i] = est;
            next.motor[i] = st.motor[i].update(motor[i], self.ts, self.lam_m);
        }
        let qd: [T; 3] = std::array::from_fn(|i| next.link[i].vel);
        T::site(controller::site::LAW);
        let a: [T; 3] = std::array::from_fn(|i| {
            let (ei, edi) = (T::c(r.q[i]) - link[i], T::c(r.qd[i]) - qd[i]);
            T::c(r.qdd[i])
                - interval::required_error_acceleration(&self.tsm[i], ei, edi, self.reaching)
        });
        let tau_k_star = inverse_dynamics(&self.model_masses, &self.drives, &link, &qd, &a);
        let mut tau_m = [T::c(0.0); 3];
        for i in 0..3 {
            let dr = &self.drives[i];
            let phi_star = match dr.coupling {
                Coupling::Spring { spring, .. } => {
                    controller::deflection_for_torque(&spring, tau_k_star[i])
                }
                Coupling::Cable(c) => {
                    if tau_k_star[i].finite() {
                        T::cable_stretch(&c, tau_k_star[i])
                    } else {
                        None
                    }
                }
            }
            .ok_or(StepFailure::NonFinite("commanded spring torque"))?;
            next.phi_star_rate[i] = if st.samples == 0 {
                T::c(0.0)
            } else if restarted[i] {
                st.phi_star_rate[i]
            } else {
                let raw = (phi_star - st.phi_star_prev[i]) / T::c(self.ts);
                st.phi_star_rate[i] + T::c(self.lam_phi) * (raw - st.phi_star_rate[i])
            };
            next.phi_star_prev[i] = phi_star;
            let sig = Signals {
                q: link[i],
                qd: qd[i],
                theta_r: motor[i],
                omega_r: next.motor[i].vel,
            };
            let io = controller::motor_torque(
                dr,
                &self.inner,
                &sig,
                tau_k_star[i],
                phi_star,
                next.phi_star_rate[i],
                r.qdd[i],
            );
            if !io.tau_m.finite() {
                return Err(StepFailure::NonFinite(
                    "motor torque (the controller's divergence check)",
                ));
            }
            T::site(controller::site::TORQUE_LIMIT);
            tau_m[i] = io.tau_m.clamp(-dr.torque_limit, dr.torque_limit);
        }
        T::site(pl::site::MOTOR_SATURATION);
        let u: [T; 3] = std::array::from_fn(|i| {
            let l = self.joints[i].motor.torque_limit;
            tau_m[i].clamp(-l, l)
        });
        let rhs = |x: &[T; 15]| self.derivative(x, &u, box_params);
        pl::rk4(rhs, &mut next.x, self.h, self.substeps);
        if next.x.iter().any(|v| !v.finite()) {
            return Err(StepFailure::NonFinite("plant state"));
        }
        next.t_plant = snap_time(st.t_plant + self.h);
        Ok((next, RobotSample { e, tau_m }))
    }

    /// `Plant::derivative` of the robot with the torques already saturated and no external
    /// torque.
    fn derivative<T: Trig>(&self, x: &[T; 15], u: &[T; 3], scale: Option<(T, T)>) -> [T; 15] {
        let mut dx = [T::c(0.0); 15];
        let mut tau_k = [T::c(0.0); 3];
        for i in 0..3 {
            let j = &self.joints[i];
            let b = 5 * i;
            let (th_r, w_r, q, v, z) = (x[b], x[b + 1], x[b + 2], x[b + 3], x[b + 4]);
            let f = T::c(j.drive_factor());
            let phi = f * th_r - q;
            let phi_dot = f * w_r - v;
            tau_k[i] = match &j.coupling {
                Coupling::Spring { spring, hysteresis } => {
                    pl::coupling_torque(spring, hysteresis, phi, phi_dot, z)
                }
                Coupling::Cable(c) => cable_force(c, phi, phi_dot),
            };
            dx[b] = w_r;
            T::site(pl::site::MOTOR_FRICTION);
            let fm = pl::friction(&j.motor.friction, w_r);
            dx[b + 1] =
                (u[i] - T::c(j.motor.b_eq()) * w_r - fm - f * tau_k[i]) / T::c(j.motor.j_eq());
            dx[b + 2] = v;
            dx[b + 4] = match &j.coupling {
                Coupling::Spring { hysteresis, .. } => pl::hysteresis_rate(hysteresis, z, phi_dot),
                Coupling::Cable(_) => T::c(0.0),
            };
        }
        let q = [x[2], x[7], x[12]];
        let qd = [x[3], x[8], x[13]];
        let (mut m, mut rhs) = diagonal_and_bias(&self.masses, &q, &qd);
        if let Some((phi, _)) = scale {
            T::site(pl::site::LINK_INERTIA);
            m = m.map(|v| phi * v);
            rhs = rhs.map(|v| phi * v);
        }
        for i in 0..3 {
            T::site(pl::site::LINK_FRICTION);
            let b = match scale {
                Some((_, psi)) => psi * T::c(self.joints[i].link_damping),
                None => T::c(self.joints[i].link_damping),
            };
            let diss = b * qd[i] + pl::friction(&self.joints[i].link_friction, qd[i]);
            rhs[i] = rhs[i] + (tau_k[i] - diss - T::c(0.0));
        }
        T::site(pl::site::LINK_INERTIA);
        if m.iter().all(|mi| mi.decide_gt(0.0) == Some(true)) {
            for (i, d) in [3, 8, 13].into_iter().enumerate() {
                let l = m[i].sqrt();
                dx[d] = rhs[i] / l / l;
            }
        } else {
            let nan = T::c(f64::NAN);
            dx[3] = nan;
            dx[8] = nan;
            dx[13] = nan;
        }
        dx
    }
}

/// `Cable::force_with_damping`: T(T0 + kδ) − T(T0 − kδ) + c δ̇, T(x) = ½ (x + √(x² + ε²)).
fn cable_force<T: Num>(c: &Cable, d: T, d_dot: T) -> T {
    T::site(pl::site::SPRING);
    let eps2 = c.slack_smoothing * c.slack_smoothing;
    let smooth = |x: T| T::c(0.5) * (x + (x * x + T::c(eps2)).sqrt());
    let kd = T::c(c.stiffness) * d;
    let t1 = smooth(T::c(c.pretension) + kd);
    let t2 = smooth(T::c(c.pretension) - kd);
    t1 - t2 + T::c(c.damping) * d_dot
}

/// The robot's P(d3), diag M(q), r3 and sin/cos of q2 (`MassProperties`' private helpers).
struct Geometry<T> {
    s2: T,
    c2: T,
    r3: T,
    p: T,
    m00: T,
}

fn geometry<T: Trig>(ms: &MassProperties, q: &[T; 3]) -> Geometry<T> {
    let (s2, c2) = q[1].sin_cos();
    let r3 = T::c(ms.slider_com) + q[2];
    let k = ms.arm_inertia_perp + ms.slider_inertia_perp + ms.arm_mass * ms.arm_com * ms.arm_com;
    let p = T::c(k) + T::c(ms.slider_mass) * r3 * r3;
    let axial = ms.arm_inertia_axial + ms.slider_inertia_axial;
    let m00 = T::c(ms.turret_inertia) + T::c(axial) * s2 * s2 + p * c2 * c2;
    Geometry { s2, c2, r3, p, m00 }
}

/// `MassProperties::diagonal_and_bias`: diag M(q) and b = −C(q, q̇) q̇ − g(q).
fn diagonal_and_bias<T: Trig>(ms: &MassProperties, q: &[T; 3], qd: &[T; 3]) -> ([T; 3], [T; 3]) {
    let g = geometry(ms, q);
    let (s2, c2, p) = (g.s2, g.c2, g.p);
    let diag = [g.m00, p, T::c(ms.slider_mass)];
    let axial = ms.arm_inertia_axial + ms.slider_inertia_axial;
    let dp = T::c(2.0 * ms.slider_mass) * g.r3;
    let a = T::c(2.0) * s2 * c2 * (T::c(axial) - p);
    let b = dp * c2 * c2;
    let d = dp;
    let h = T::c(0.5);
    let c = [
        [h * a * qd[1] + h * b * qd[2], h * a * qd[0], h * b * qd[0]],
        [h * -a * qd[0], h * d * qd[2], h * d * qd[1]],
        [h * -b * qd[0], h * -d * qd[1], T::c(0.0)],
    ];
    let m = T::c(ms.arm_mass * ms.arm_com) + T::c(ms.slider_mass) * g.r3;
    let grav = [
        T::c(0.0),
        T::c(ms.gravity) * m * c2,
        T::c(ms.gravity * ms.slider_mass) * s2,
    ];
    let bias =
        std::array::from_fn(|k| -c[k][0] * qd[0] + -c[k][1] * qd[1] + -c[k][2] * qd[2] - grav[k]);
    (diag, bias)
}

/// `ControlModel::inverse_dynamics` of the robot: M̂(q) a + Ĉ(q, q̇) q̇ + ĝ(q) + B̂ q̇, with
/// nalgebra's matrix-vector products written out (column by column, zeros included) and the
/// Coriolis matrix from the generic Christoffel sums of `MassProperties::coriolis`.
fn inverse_dynamics<T: Trig>(
    ms: &MassProperties,
    drives: &[DriveModel; 3],
    q: &[T; 3],
    qd: &[T; 3],
    a: &[T; 3],
) -> [T; 3] {
    let g = geometry(ms, q);
    let zero = T::c(0.0);
    let mm = [
        [g.m00, zero, zero],
        [zero, g.p, zero],
        [zero, zero, T::c(ms.slider_mass)],
    ];
    // ∂M/∂q_i (`mass_matrix_partials`).
    let axial = ms.arm_inertia_axial + ms.slider_inertia_axial;
    let dp = T::c(2.0 * ms.slider_mass) * g.r3;
    let mut dm = [[[zero; 3]; 3]; 3];
    dm[1][0][0] = T::c(2.0) * g.s2 * g.c2 * (T::c(axial) - g.p);
    dm[2][0][0] = dp * g.c2 * g.c2;
    dm[2][1][1] = dp;
    let mut c = [[zero; 3]; 3];
    for k in 0..3 {
        for j in 0..3 {
            let mut acc = T::c(0.0);
            for (i, dmi) in dm.iter().enumerate() {
                acc = acc + T::c(0.5) * (dmi[k][j] + dm[j][k][i] - dm[k][i][j]) * qd[i];
            }
            c[k][j] = acc;
        }
    }
    let mv = |m: &[[T; 3]; 3], v: &[T; 3]| -> [T; 3] {
        std::array::from_fn(|r| v[0] * m[r][0] + v[1] * m[r][1] + v[2] * m[r][2])
    };
    let ma = mv(&mm, a);
    let cq = mv(&c, qd);
    let m = T::c(ms.arm_mass * ms.arm_com) + T::c(ms.slider_mass) * g.r3;
    let grav = [
        zero,
        T::c(ms.gravity) * m * g.c2,
        T::c(ms.gravity * ms.slider_mass) * g.s2,
    ];
    std::array::from_fn(|i| ma[i] + cq[i] + grav[i] + T::c(drives[i].link_damping) * qd[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cable() -> Cable {
        let exp = Experiment::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/robot-circle.toml"),
        )
        .unwrap();
        let PlantParams::Robot3dof(r) = exp.nominal else {
            panic!("robot expected")
        };
        r.joint3.cable
    }

    /// The f64 cable solver's result is within [`CABLE_SOLVER_TOLERANCE`] (1 + |δ|) of the
    /// exact root over forces of ±3 pretensions (both strands taut, one slack): the force
    /// enclosed at δ ∓ tol brackets f, and the rigorous bounds of [`cable_root_bound`] hold δ.
    #[test]
    fn the_cable_solver_is_within_its_declared_tolerance_of_the_root() {
        let c = cable();
        let fmax = 3.0 * c.pretension.max(1.0);
        for k in -2000..=2000 {
            let f = fmax * k as f64 / 2000.0;
            let d = c.stretch_for_force(f);
            let tol = CABLE_SOLVER_TOLERANCE * (1.0 + d.abs());
            let below = cable_force_interval(&c, Interval::point(d - tol));
            let above = cable_force_interval(&c, Interval::point(d + tol));
            assert!(
                below.hi <= f && above.lo >= f,
                "f = {f}: {below:?} {above:?}"
            );
            let lo = cable_root_bound(&c, f, false).unwrap();
            let hi = cable_root_bound(&c, f, true).unwrap();
            assert!(lo <= d && d <= hi, "f = {f}");
        }
    }
}
