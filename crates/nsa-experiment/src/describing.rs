//! A describing-function (harmonic-balance) prediction of a joint's saturated limit cycle,
//! computed from the experiment's parameters alone: no run, no measured value enters it.
//!
//! # The loop, linearised where it is linear
//! One joint of the robot (or the rig) about an operating point q0 (the other joints held),
//! the sampled controller at T_s with zero-order hold, perturbation variables throughout:
//!
//! * plant (real parameters): J_eq θ̈_r = u − b_eq θ̇_r − f τ_k, M θ̈_l = τ_k − b_l θ̇_l − g' θ_l,
//!   τ_k = k (f θ_r − θ_l) + d (f θ̇_r − θ̇_l), with M = M_ii(q0), k the real spring's tangent
//!   stiffness at the deflection that holds the real gravity g_i(q0), d its damping, g' the
//!   gravity stiffness ∂g_i/∂q_i; friction, hysteresis, quantisation and noise left out (the
//!   ablations of [`crate::mechanism`] show none of them is needed for the cycle); discretised
//!   exactly (matrix exponential, ZOH);
//! * estimators, exactly the shipped filters: v̂_k = v̂_{k−1} + λ((x_k − x_{k−1})/T_s − v̂_{k−1})
//!   on the link and the motor encoder;
//! * the corrected TSM outside its boundary layer (in the cycle |s| ≫ δ, so sat(s/δ) = ±1 and
//!   the β̃ term is a relay of amplitude β̃, two orders below α̃|s|: left out),
//!   s = αe + β_e ė, a = (α̃ s + α ė)/β_d with e = −θ_l, ė = −v̂_l. With
//!   [`DfOptions::chi_terms`] the χ terms enter as equivalent gains at the cycle's ė amplitude
//!   E, iterated until E is the cycle's own: β_e = β + χ N_γ(E) (N_γ the describing function of
//!   sig(·)^γ), β_d = β + χγ⟨|ė|^(γ−1)⟩ (the divisor averaged over the cycle); else both are β;
//! * τ_k* = M̂ a + b̂_l v̂_l + ĝ' θ_l (nominal model), the φ* rate filter, θ_r* = (θ_l + φ*)/f,
//!   θ̇_r* = (v̂_l + φ̇*)/f and the inner loop's command v = f τ_k* + b_eq θ̇_r* + K_p w1 +
//!   K_d (θ̇_r* − ω̂_r).
//!
//! # Three nonlinear elements
//! w1 = clamp(x1, ±e_max), x1 = θ_r* − θ̃_r (the anti-windup clamp, e_max = τ_max/K_p);
//! u = w2 = sat(x2, ±τ_max), x2 = v (the motor torque limit); w3 = τ̂_s⁻¹(τ0 + x3) − φ0,
//! x3 = τ_k* (the controller's inverse of the NSA curve about its operating command τ0: soft,
//! k1 = 30 N·m/rad, near zero torque, stiff at large torque). The linear part is x = G(z) w,
//! G = C (zI − A)⁻¹ B + D (10 states: the plant's 4, the two estimators' 4, the φ* filter's
//! 2). With each element replaced by its describing function N_j(|X_j|) (the saturations'
//! closed form (2/π)(asin r + r√(1 − r²)), r = limit/X; the inverse's first-harmonic gain,
//! tabulated), a cycle x = Re(X e^{jωt}) needs (I − G(e^{jωT_s}) diag N) X = 0: for X1 real,
//! rows 2–3 give X2, X3 (a fixed point over the gains they imply) and row 1 the residual
//! 1 − (G N X)_1/X1, whose zeros in (ω, |X1|) are found on a grid and refined by Newton's
//! method. A cycle is stable in amplitude when the loop linearised with the gains of a 2 %
//! larger cycle decays and with those of a 2 % smaller one grows.
//!
//! With [`DfOptions::hysteresis`] a fourth element enters: the real spring's Bouc–Wen
//! hysteresis τ_h = k_h z, which acts inside the continuous plant on the deflection
//! φ = f θ_r − θ_l. It is replaced by its first-harmonic equivalent at the cycle's deflection
//! amplitude Φ and frequency ω ([`bouc_wen_df`]: a stiffness n_r(Φ) added to k and a damping
//! n_q(Φ)/ω added to d, the plant discretised with them), and Φ is iterated with the χ gains
//! until it is the cycle's own. The cascaded PD (`pd-cascade`, τ_k* = K_p e + K_d ė + ĝ) has
//! the same loop with its outer law in place of the TSM's (no χ terms).
//!
//! What it leaves out, stated: the cycle's mean shift (the runs' cycle is lopsided: e swings
//! about ~24 mrad, not about the static 2–3 mrad), the torque limit's small offset u0 = f·g
//! in the balance (kept in [`reduced_run`]), the plant spring's stiffening over the cycle's
//! deflection swing, the other joints, and the harmonics the saturations make.
//! [`reduced_run`] simulates the same 10-state loop with the three elements exactly.

use nalgebra::{Complex, DMatrix, DVector};
use nsa_control::tsm::TsmParams;
use nsa_control::{ControlModel, OuterLaw};
use nsa_plant::PlantParams;
use serde::Serialize;

use crate::{Experiment, ExperimentError};

/// Number of states of the sampled linear loop.
const NZ: usize = 10;

/// What the prediction includes, and the ablations it can predict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DfOptions {
    /// The χ terms of the TSM as equivalent gains at the cycle's ė amplitude (else χ = 0).
    pub chi_terms: bool,
    /// The controller's inverse of the nominal spring curve, φ* = τ_s⁻¹(τ_k*), as a third
    /// nonlinear element (its describing function about the operating command τ0); else its
    /// tangent 1/k̂.
    pub spring_inverse: bool,
    /// Motor torque limit × this factor (the anti-windup range stays the nominal one).
    pub torque_limit_factor: f64,
    /// Cut-off of the link velocity filter \[Hz\] instead of the experiment's.
    pub link_cutoff_hz: Option<f64>,
    /// Cut-off of the φ* rate filter \[Hz\] instead of the experiment's.
    pub deflection_rate_cutoff_hz: Option<f64>,
    /// Lowest and highest frequency searched \[Hz\].
    pub band_hz: (f64, f64),
    /// The real plant's Bouc–Wen hysteresis of the spring as its first-harmonic equivalent
    /// (an added stiffness and damping at the cycle's deflection amplitude and frequency,
    /// [`bouc_wen_df`]); else left out.
    pub hysteresis: bool,
}

impl Default for DfOptions {
    fn default() -> Self {
        DfOptions {
            chi_terms: true,
            spring_inverse: true,
            torque_limit_factor: 1.0,
            link_cutoff_hz: None,
            deflection_rate_cutoff_hz: None,
            band_hz: (0.5, 60.0),
            hysteresis: false,
        }
    }
}

/// The linear parameters of one joint at its operating point (all derived from the files).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointLinearisation {
    /// Joint index (0-based).
    pub joint: usize,
    /// Operating configuration q0.
    pub q0: [f64; 3],
    /// Real M_ii(q0) and the controller's M̂_ii(q0) [kg·m²].
    pub inertia: f64,
    /// Nominal inertia.
    pub inertia_model: f64,
    /// Real and model gravity torque at q0 \[N·m\].
    pub gravity: f64,
    /// Model gravity.
    pub gravity_model: f64,
    /// ∂g_i/∂q_i, real and model \[N·m/rad\].
    pub gravity_stiffness: f64,
    /// Model gravity stiffness.
    pub gravity_stiffness_model: f64,
    /// Real spring: deflection holding the real gravity, tangent stiffness, damping.
    pub deflection: f64,
    /// Real tangent stiffness \[N·m/rad\].
    pub stiffness: f64,
    /// Model tangent stiffness at the same deflection.
    pub stiffness_model: f64,
    /// The controller's operating command τ0 = τ̂_s(φ0): the nominal curve at the real
    /// deflection (the inner loop holds φ* at φ) \[N·m\].
    pub spring_torque_model: f64,
    /// Spring damping \[N·m·s/rad\].
    pub spring_damping: f64,
    /// Real J_eq, b_eq; f = ℓ/(R1R2).
    pub j_eq: f64,
    /// Real b_eq.
    pub b_eq: f64,
    /// Model J_eq.
    pub j_eq_model: f64,
    /// Model b_eq.
    pub b_eq_model: f64,
    /// Drive factor f.
    pub drive_factor: f64,
    /// Real and model link damping.
    pub link_damping: f64,
    /// Model link damping.
    pub link_damping_model: f64,
    /// Motor torque limit \[N·m\].
    pub torque_limit: f64,
    /// Inner-loop gains K_p, K_d and the anti-windup range e_max = τ_max/K_p \[motor rad\].
    pub kp: f64,
    /// K_d.
    pub kd: f64,
    /// e_max.
    pub anti_windup_range: f64,
    /// e_max as a spring torque: K_s f e_max with the real tangent stiffness \[N·m\].
    pub anti_windup_spring_torque: f64,
}

/// One harmonic-balance solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CycleSolution {
    /// Frequency \[Hz\].
    pub frequency_hz: f64,
    /// First-harmonic amplitude of the inner loop's position error x1 \[motor rad\].
    pub pos_err_amplitude: f64,
    /// First-harmonic amplitude of the unsaturated command x2 \[N·m\].
    pub command_amplitude: f64,
    /// First-harmonic amplitude of the commanded spring torque τ_k* \[N·m\].
    pub command_torque_amplitude: f64,
    /// Describing-function gains of the clamp and of the torque limit.
    pub clamp_gain: f64,
    /// N2.
    pub saturation_gain: f64,
    /// The spring inverse's describing-function gain over its tangent 1/k̂ at the operating
    /// point (> 1: the cycle reaches the soft, low-torque part of the curve).
    pub inverse_gain_ratio: f64,
    /// First-harmonic amplitude of the applied motor torque N2·|X2| \[N·m\].
    pub torque_amplitude: f64,
    /// First-harmonic amplitude of the link error \[rad\].
    pub error_amplitude: f64,
    /// First-harmonic amplitude of the controller's ė \[rad/s\].
    pub error_rate_amplitude: f64,
    /// Whether the cycle is stable in amplitude: the sampled loop with the gains of a 2 %
    /// larger cycle decays (spectral radius < 1) and with those of a 2 % smaller one grows.
    pub stable: bool,
    /// Spectral radius with the gains of the 2 % larger cycle.
    pub spectral_radius_larger: f64,
    /// Spectral radius with the gains of the 2 % smaller cycle.
    pub spectral_radius_smaller: f64,
    /// First-harmonic amplitude of the spring deflection φ = f θ_r − θ_l \[rad\].
    pub deflection_amplitude: f64,
    /// The hysteresis's equivalent stiffness and damping at this cycle (0 without it)
    /// \[N·m/rad, N·m·s/rad\].
    pub hysteresis_stiffness: f64,
    /// Equivalent damping of the hysteresis.
    pub hysteresis_damping: f64,
}

/// The prediction for one joint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DfPrediction {
    /// The linear data.
    pub linearisation: JointLinearisation,
    /// Spectral radius of the small-signal closed loop (< 1: the operating point is stable).
    pub small_signal_spectral_radius: f64,
    /// The harmonic-balance solutions, smallest first.
    pub solutions: Vec<CycleSolution>,
}

/// The outer law of the studied joint: the corrected TSM, or the cascaded PD
/// τ_k* = K_p e + K_d ė + ĝ (the same inner loop).
#[derive(Debug, Clone, Copy)]
enum Outer {
    Tsm(TsmParams),
    Pd { kp: f64, kd: f64 },
}

impl Outer {
    /// The TSM's β (the χ terms' equivalents start from it); 1 for the PD (unused).
    fn beta(&self) -> f64 {
        match self {
            Outer::Tsm(p) => p.beta,
            Outer::Pd { .. } => 1.0,
        }
    }
}

fn tsm_params(law: &OuterLaw, joint: usize) -> Result<Outer, String> {
    match law {
        OuterLaw::Tsm { params, .. } => Ok(Outer::Tsm(params[joint])),
        OuterLaw::Pd { gains } => Ok(Outer::Pd {
            kp: gains[joint].kp,
            kd: gains[joint].kd,
        }),
        _ => Err(
            "the describing-function prediction is for the TSM and the cascaded PD (pd-cascade)"
                .into(),
        ),
    }
}

/// The linear data of `joint` at configuration `q0` (real plant = the experiment's `actual`).
pub fn linearise(
    exp: &Experiment,
    joint: usize,
    q0: [f64; 3],
) -> Result<JointLinearisation, ExperimentError> {
    let nominal = ControlModel::from_params(&exp.nominal)?;
    let truth = ControlModel::from_params(&exp.actual)?;
    let i = joint;
    let (inertia, inertia_model) = match (&exp.actual, &exp.nominal) {
        (PlantParams::Robot3dof(a), PlantParams::Robot3dof(n)) => (
            a.masses.mass_matrix(&q0)[(i, i)],
            n.masses.mass_matrix(&q0)[(i, i)],
        ),
        (PlantParams::SingleJoint(a), PlantParams::SingleJoint(n)) => {
            (a.link_inertia, n.link_inertia)
        }
        _ => unreachable!("the real plant is the nominal one with factors"),
    };
    let g = |m: &ControlModel, q: &[f64; 3]| m.gravity(q)[i];
    let h = 1e-6;
    let mut qp = q0;
    qp[i] += h;
    let mut qm = q0;
    qm[i] -= h;
    let gs = (g(&truth, &qp) - g(&truth, &qm)) / (2.0 * h);
    let gs_model = (g(&nominal, &qp) - g(&nominal, &qm)) / (2.0 * h);
    let dr = &truth.drives[i];
    let dn = &nominal.drives[i];
    let gravity = g(&truth, &q0);
    let phi0 = dr.coupling.deflection_for_torque(gravity);
    let k = dr.coupling.stiffness(phi0);
    let d = dr.coupling.torque(phi0, 1.0, 0.0) - dr.coupling.torque(phi0, 0.0, 0.0);
    let inner = exp.file.inner;
    let kp = dn.j_eq * inner.bandwidth * inner.bandwidth;
    let kd = 2.0 * inner.damping_ratio * inner.bandwidth * dn.j_eq;
    let e_max = dn.torque_limit / kp;
    Ok(JointLinearisation {
        joint,
        q0,
        inertia,
        inertia_model,
        gravity,
        gravity_model: g(&nominal, &q0),
        gravity_stiffness: gs,
        gravity_stiffness_model: gs_model,
        deflection: phi0,
        stiffness: k,
        stiffness_model: dn.coupling.stiffness(phi0),
        spring_torque_model: dn.coupling.static_torque(phi0),
        spring_damping: d,
        j_eq: dr.j_eq,
        b_eq: dr.b_eq,
        j_eq_model: dn.j_eq,
        b_eq_model: dn.b_eq,
        drive_factor: dn.drive_factor,
        link_damping: dr.link_damping,
        link_damping_model: dn.link_damping,
        torque_limit: dn.torque_limit,
        kp,
        kd,
        anti_windup_range: e_max,
        anti_windup_spring_torque: k * dn.drive_factor * e_max,
    })
}

/// The sampled linear loop: z_{k+1} = A z_k + B w_k, x_k = C z_k + D w_k, with
/// x = (x1 = θ_r* − θ̃_r, x2 = the unsaturated command, x3 = τ_k*) and
/// w = (clamp(x1), sat(x2), φ* − φ0).
#[derive(Debug, Clone)]
struct Loop {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    /// z ↦ the link error e = −θ_l, and z, w ↦ the controller's ė = −v̂_l.
    e_row: DVector<f64>,
    edot_row: DVector<f64>,
}

fn expm(m: &DMatrix<f64>) -> DMatrix<f64> {
    let norm = m.iter().fold(0.0f64, |a, x| a.max(x.abs())) * m.nrows() as f64;
    let squarings = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scaled = m / 2f64.powi(squarings);
    let n = m.nrows();
    let mut term = DMatrix::<f64>::identity(n, n);
    let mut sum = term.clone();
    for k in 1..=24 {
        term = &term * &scaled / k as f64;
        sum += &term;
    }
    for _ in 0..squarings {
        sum = &sum * &sum;
    }
    sum
}

/// Effective TSM gains (β_e in s, β_d the divisor) at ė amplitude `edot_amp`.
fn tsm_gains(p: &TsmParams, edot_amp: f64) -> (f64, f64) {
    if edot_amp <= 0.0 {
        return (p.beta, p.beta);
    }
    // First harmonic of sig(E sin θ)^γ over E, and the mean of |E sin θ|^(γ−1): midpoint
    // rule over one period.
    let n = 400;
    let (mut b1, mut mean) = (0.0, 0.0);
    for k in 0..n {
        let th = std::f64::consts::TAU * (k as f64 + 0.5) / n as f64;
        let x = edot_amp * th.sin();
        b1 += x.abs().powf(p.gamma).copysign(x) * th.sin();
        mean += x.abs().powf(p.gamma - 1.0);
    }
    let n_gamma = 2.0 * b1 / n as f64 / edot_amp;
    mean /= n as f64;
    (p.beta + p.chi * n_gamma, p.beta + p.chi * p.gamma * mean)
}

/// The filter settings a prediction uses (the experiment's, or an ablation's).
#[derive(Debug, Clone, Copy)]
struct Filters {
    lam_l: f64,
    lam_m: f64,
    lam_phi: f64,
}

fn filters(exp: &Experiment, opts: &DfOptions) -> Filters {
    let ts = exp.file.ts;
    let lam = |fc: f64| nsa_control::estimator::smoothing(fc, ts);
    Filters {
        lam_l: lam(opts
            .link_cutoff_hz
            .unwrap_or(exp.file.estimator.link_cutoff_hz)),
        lam_m: lam(exp.file.estimator.motor_cutoff_hz),
        lam_phi: lam(opts
            .deflection_rate_cutoff_hz
            .unwrap_or(exp.file.inner.deflection_rate_cutoff_hz)),
    }
}

fn build_loop(
    ts: f64,
    lin: &JointLinearisation,
    p: &Outer,
    gains: (f64, f64),
    fl: Filters,
) -> Loop {
    let f = lin.drive_factor;
    // Continuous plant x = [θ_r, ω_r, θ_l, v], input u (column 4 of the augmented matrix).
    let (k, d) = (lin.stiffness, lin.spring_damping);
    let mut ac = DMatrix::<f64>::zeros(5, 5);
    ac[(0, 1)] = 1.0;
    // J_eq ω̇ = u − b_eq ω − f (k (f θ − q) + d (f ω − v))
    ac[(1, 0)] = -f * k * f / lin.j_eq;
    ac[(1, 1)] = (-lin.b_eq - f * d * f) / lin.j_eq;
    ac[(1, 2)] = f * k / lin.j_eq;
    ac[(1, 3)] = f * d / lin.j_eq;
    ac[(1, 4)] = 1.0 / lin.j_eq;
    ac[(2, 3)] = 1.0;
    // M v̇ = k (f θ − q) + d (f ω − v) − b_l v − g' q
    ac[(3, 0)] = k * f / lin.inertia;
    ac[(3, 1)] = d * f / lin.inertia;
    ac[(3, 2)] = (-k - lin.gravity_stiffness) / lin.inertia;
    ac[(3, 3)] = (-d - lin.link_damping) / lin.inertia;
    let e = expm(&(ac * ts));
    let (beta_e, beta_d) = gains;
    // The controller at sample k, linear in z_k = [x_k (4); c_{k−1} (6)] and w_k:
    // (x1, x2, x3, ė, c_k) with c = [q_prev, v̂_l, θ_prev, ω̂_r, φ*_prev, φ̇*].
    let ctrl = |z: &[f64], w: &[f64]| -> ([f64; 3], f64, [f64; 6]) {
        let (th, q) = (z[0], z[2]);
        let c = &z[4..10];
        let vl = c[1] + fl.lam_l * ((q - c[0]) / ts - c[1]);
        let wm = c[3] + fl.lam_m * ((th - c[2]) / ts - c[3]);
        let (err, edot) = (-q, -vl);
        let tks = match p {
            Outer::Tsm(p) => {
                let s = p.alpha * err + beta_e * edot;
                let acc = (p.alpha_t * s + p.alpha * edot) / beta_d;
                lin.inertia_model * acc
                    + lin.link_damping_model * vl
                    + lin.gravity_stiffness_model * q
            }
            Outer::Pd { kp, kd } => kp * err + kd * edot + lin.gravity_stiffness_model * q,
        };
        let phis = w[2];
        let rate = c[5] + fl.lam_phi * ((phis - c[4]) / ts - c[5]);
        let th_star = (q + phis) / f;
        let w_star = (vl + rate) / f;
        let x1 = th_star - th;
        let x2 = f * tks + lin.b_eq_model * w_star + lin.kp * w[0] + lin.kd * (w_star - wm);
        ([x1, x2, tks], edot, [q, vl, th, wm, phis, rate])
    };
    let mut a = DMatrix::<f64>::zeros(NZ, NZ);
    let mut b = DMatrix::<f64>::zeros(NZ, NW);
    let mut c = DMatrix::<f64>::zeros(NW, NZ);
    let mut d = DMatrix::<f64>::zeros(NW, NW);
    let mut e_row = DVector::<f64>::zeros(NZ);
    e_row[2] = -1.0;
    let mut edot_row = DVector::<f64>::zeros(NZ);
    for col in 0..NZ + NW {
        let mut z = [0.0; NZ];
        let mut w = [0.0; NW];
        if col < NZ {
            z[col] = 1.0;
        } else {
            w[col - NZ] = 1.0;
        }
        let (x, edot, cn) = ctrl(&z, &w);
        for r in 0..NW {
            if col < NZ {
                c[(r, col)] = x[r];
            } else {
                d[(r, col - NZ)] = x[r];
            }
        }
        if col < NZ {
            edot_row[col] = edot;
        }
        for r in 0..6 {
            if col < NZ {
                a[(4 + r, col)] = cn[r];
            } else {
                b[(4 + r, col - NZ)] = cn[r];
            }
        }
        if col < 4 {
            for r in 0..4 {
                a[(r, col)] = e[(r, col)];
            }
        }
    }
    for r in 0..4 {
        b[(r, 1)] = e[(r, 4)];
    }
    Loop {
        a,
        b,
        c,
        d,
        e_row,
        edot_row,
    }
}

/// Number of nonlinear elements: the clamp, the torque limit, the spring-curve inverse.
const NW: usize = 3;

/// (zI − A)⁻¹ B and G = C (zI − A)⁻¹ B + D at z = e^{jωT}.
fn response(l: &Loop, omega: f64, ts: f64) -> (DMatrix<Complex<f64>>, DMatrix<Complex<f64>>) {
    let z = Complex::from_polar(1.0, omega * ts);
    let m = DMatrix::<Complex<f64>>::from_fn(NZ, NZ, |r, c| {
        let id = if r == c { z } else { Complex::new(0.0, 0.0) };
        id - Complex::new(l.a[(r, c)], 0.0)
    });
    let bc = l.b.map(|x| Complex::new(x, 0.0));
    let zb = m
        .lu()
        .solve(&bc)
        .unwrap_or_else(|| DMatrix::from_element(NZ, NW, Complex::new(f64::NAN, 0.0)));
    let g = l.c.map(|x| Complex::new(x, 0.0)) * &zb + l.d.map(|x| Complex::new(x, 0.0));
    (zb, g)
}

/// Describing function of a unit-slope saturation at `limit` for amplitude `x`.
pub fn saturation_df(x: f64, limit: f64) -> f64 {
    if x <= limit {
        return 1.0;
    }
    let r = limit / x;
    std::f64::consts::FRAC_2_PI * (r.asin() + r * (1.0 - r * r).sqrt())
}

/// Steps per period and periods of the Bouc–Wen describing function's integration.
const BW_STEPS: usize = 1024;
/// Periods integrated before the measured one (the loop is periodic after the first).
const BW_PERIODS: usize = 4;

/// Describing function of the Bouc–Wen hysteresis torque τ_h = k_h z (n = 1,
/// ż = A φ̇ − β|φ̇|z − γ φ̇|z|, `nsa_plant::hysteresis`) for a deflection φ = Φ sin θ about its
/// centre: the in-phase and quadrature gains (n_r, n_q) \[N·m/rad\] of its first harmonic,
/// τ_h ≈ Φ (n_r sin θ + n_q cos θ), so that the element acts as a stiffness n_r and a
/// damping n_q/ω at frequency ω. The model is rate-independent (ż is homogeneous of degree 1
/// in φ̇), so z is integrated over θ (dz/dθ = ż(z, dφ/dθ), RK4, 1024 steps per period) from
/// z = 0 and the fifth period is analysed. For Φ → 0, n_r → k_h A and
/// n_q → 0; for Φ ≫ A/(β+γ) the loop saturates and both fall like 1/Φ.
pub fn bouc_wen_df(h: &nsa_plant::hysteresis::BoucWen, amp: f64) -> (f64, f64) {
    if h.k_h == 0.0 || amp <= 0.0 {
        return (h.k_h * h.a, 0.0);
    }
    let dth = std::f64::consts::TAU / BW_STEPS as f64;
    let f = |th: f64, z: f64| h.rate(z, amp * th.cos());
    let mut z = 0.0;
    let (mut b1, mut a1) = (0.0, 0.0);
    for k in 0..BW_STEPS * (BW_PERIODS + 1) {
        let th = k as f64 * dth;
        if k >= BW_STEPS * BW_PERIODS {
            let y = h.torque(z);
            b1 += y * th.sin();
            a1 += y * th.cos();
        }
        let k1 = f(th, z);
        let k2 = f(th + 0.5 * dth, z + 0.5 * dth * k1);
        let k3 = f(th + 0.5 * dth, z + 0.5 * dth * k2);
        let k4 = f(th + dth, z + dth * k3);
        z += dth / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    let scale = 2.0 / BW_STEPS as f64 / amp;
    (b1 * scale, a1 * scale)
}

/// Deflection amplitudes of the hysteresis's describing-function table \[rad\].
const HYSTERESIS_TABLE: (f64, f64, usize) = (1e-6, 1.0, 121);

/// The real plant's spring hysteresis, tabulated: (ln Φ, n_r, n_q) of [`bouc_wen_df`].
#[derive(Debug, Clone)]
struct Hysteresis {
    table: Vec<(f64, f64, f64)>,
}

impl Hysteresis {
    fn new(h: &nsa_plant::hysteresis::BoucWen) -> Self {
        let (lo, hi, n) = HYSTERESIS_TABLE;
        let table = (0..n)
            .map(|k| {
                let la = lo.ln() + (hi.ln() - lo.ln()) * k as f64 / (n - 1) as f64;
                let (nr, nq) = bouc_wen_df(h, la.exp());
                (la, nr, nq)
            })
            .collect();
        Hysteresis { table }
    }

    /// (n_r, n_q) at deflection amplitude `amp`, interpolated in ln Φ (the table's ends
    /// beyond it: n_r, n_q fall like 1/Φ above it, are constant below it).
    fn gains(&self, amp: f64) -> (f64, f64) {
        let t = &self.table;
        let la = amp.max(1e-300).ln();
        if la <= t[0].0 {
            return (t[0].1, t[0].2);
        }
        let last = t[t.len() - 1];
        if la >= last.0 {
            let r = (last.0 - la).exp();
            return (last.1 * r, last.2 * r);
        }
        let step = t[1].0 - t[0].0;
        let k = (((la - t[0].0) / step) as usize).min(t.len() - 2);
        let u = (la - t[k].0) / step;
        (
            t[k].1 + u * (t[k + 1].1 - t[k].1),
            t[k].2 + u * (t[k + 1].2 - t[k].2),
        )
    }

    /// The plant of `lin` with the hysteresis as its equivalent stiffness and damping at
    /// deflection amplitude `amp` and frequency `omega` \[rad/s\].
    fn plant(&self, lin: &JointLinearisation, amp: f64, omega: f64) -> JointLinearisation {
        let (nr, nq) = self.gains(amp);
        JointLinearisation {
            stiffness: lin.stiffness + nr,
            spring_damping: lin.spring_damping + nq / omega,
            ..*lin
        }
    }
}

/// The three nonlinear elements, each as a function of its input's deviation from the
/// operating point: the clamp, the torque limit (its operating torque u0 = f·g holds gravity,
/// so its limits are asymmetric about it) and the spring curve's inverse about τ0.
#[derive(Debug, Clone)]
struct Elements {
    e_max: f64,
    tau_max: f64,
    /// u0 = f τ_k0, the static motor torque.
    u0: f64,
    /// The nominal curve and its operating command τ0 (None: the linear tangent 1/k̂).
    inverse: Option<(nsa_plant::joint::Coupling, f64)>,
    tangent: f64,
    /// The inverse's describing function on a log grid of amplitudes (ln A, N), built once.
    inverse_table: Vec<(f64, f64)>,
}

/// Amplitudes of the spring inverse's describing-function table \[N·m\].
const INVERSE_TABLE: (f64, f64, usize) = (1e-3, 1e3, 241);

/// Quadrature points per period of the dual-input describing functions.
const QUAD: usize = 256;

impl Elements {
    fn output(&self, j: usize, x: f64) -> f64 {
        match j {
            0 => x.clamp(-self.e_max, self.e_max),
            1 => (self.u0 + x).clamp(-self.tau_max, self.tau_max) - self.u0,
            _ => match self.inverse {
                Some((curve, tau0)) => {
                    curve.deflection_for_torque(tau0 + x) - curve.deflection_for_torque(tau0)
                }
                None => self.tangent * x,
            },
        }
    }

    /// The first-harmonic gain of element j at amplitude a about its operating point: the
    /// closed form for the two saturations (the torque limit's small offset u0 left out), the
    /// table for the spring inverse.
    fn gain(&self, j: usize, a: f64) -> f64 {
        match j {
            0 => saturation_df(a, self.e_max),
            1 => saturation_df(a, self.tau_max),
            _ => {
                if self.inverse.is_none() || self.inverse_table.is_empty() {
                    return self.tangent;
                }
                let t = &self.inverse_table;
                let la = a.max(1e-300).ln();
                if la <= t[0].0 {
                    return t[0].1;
                }
                if la >= t[t.len() - 1].0 {
                    return t[t.len() - 1].1;
                }
                let step = t[1].0 - t[0].0;
                let k = (((la - t[0].0) / step) as usize).min(t.len() - 2);
                let u = (la - t[k].0) / step;
                t[k].1 + u * (t[k + 1].1 - t[k].1)
            }
        }
    }

    fn with_table(mut self) -> Self {
        if self.inverse.is_some() {
            let (lo, hi, n) = INVERSE_TABLE;
            self.inverse_table = (0..n)
                .map(|k| {
                    let la = lo.ln() + (hi.ln() - lo.ln()) * k as f64 / (n - 1) as f64;
                    (la, self.didf(2, 0.0, la.exp()).1)
                })
                .collect();
        }
        self
    }

    /// Dual-input describing function of element j: for x = b + a sin θ, the mean output and
    /// the first-harmonic gain.
    fn didf(&self, j: usize, b: f64, a: f64) -> (f64, f64) {
        if a <= 1e-12 {
            let h = 1e-7 * (1.0 + b.abs());
            let slope = (self.output(j, b + h) - self.output(j, b - h)) / (2.0 * h);
            return (self.output(j, b), slope);
        }
        let (mut m, mut b1) = (0.0, 0.0);
        for k in 0..QUAD {
            let th = std::f64::consts::TAU * (k as f64 + 0.5) / QUAD as f64;
            let y = self.output(j, b + a * th.sin());
            m += y;
            b1 += y * th.sin();
        }
        (m / QUAD as f64, 2.0 * b1 / QUAD as f64 / a)
    }
}

/// A harmonic-balance state: the residual, the first-harmonic phasors (X1 real), the gains.
#[derive(Debug, Clone, Copy)]
struct Balance {
    residual: Complex<f64>,
    xs: [Complex<f64>; NW],
    gains: [f64; NW],
}

/// Given ω and |X1| (X1 real): the amplitudes X2, X3 from rows 2–3 of X = G N X, iterated
/// (damped) to a fixed point over the gains they imply, with every element's input centred
/// on its operating point (no bias: the symmetric describing functions); and the residual of
/// row 1, 1 − (G N X)_1 / X1.
fn balance(g: &DMatrix<Complex<f64>>, el: &Elements, x1: f64) -> Balance {
    let one = Complex::new(1.0, 0.0);
    let zero = Complex::new(0.0, 0.0);
    let mut amp = [x1, 0.0, 0.0];
    let mut xs = [Complex::new(x1, 0.0), zero, zero];
    let eval = |amp: &[f64; NW]| -> [f64; NW] { std::array::from_fn(|j| el.gain(j, amp[j])) };
    let mut n = eval(&amp);
    for _ in 0..200 {
        let m11 = one - g[(1, 1)] * n[1];
        let m12 = -g[(1, 2)] * n[2];
        let m21 = -g[(2, 1)] * n[1];
        let m22 = one - g[(2, 2)] * n[2];
        let r1 = g[(1, 0)] * n[0] * x1;
        let r2 = g[(2, 0)] * n[0] * x1;
        let det = m11 * m22 - m12 * m21;
        xs = [
            Complex::new(x1, 0.0),
            (r1 * m22 - m12 * r2) / det,
            (m11 * r2 - m21 * r1) / det,
        ];
        let mut moved = 0.0f64;
        for j in 1..NW {
            let target = xs[j].norm().max(1e-300);
            let next = if amp[j] > 0.0 {
                (0.5 * (amp[j].ln() + target.ln())).exp()
            } else {
                target
            };
            moved = moved.max((next / amp[j].max(1e-300)).ln().abs());
            amp[j] = next;
        }
        n = eval(&amp);
        if moved < 1e-11 {
            break;
        }
    }
    let row0 = (0..NW).fold(zero, |acc, j| acc + g[(0, j)] * n[j] * xs[j]);
    Balance {
        residual: one - row0 / x1,
        xs,
        gains: n,
    }
}

fn spectral_radius(l: &Loop, n: &[f64; NW]) -> f64 {
    // Small signals: w = N x, x = C z + D w, so w = (I − N D)⁻¹ N C z and
    // z+ = (A + B (I − N D)⁻¹ N C) z.
    let nd = DMatrix::<f64>::from_diagonal(&DVector::from_row_slice(n));
    let id = DMatrix::<f64>::identity(NW, NW);
    let Some(inv) = (id - &nd * &l.d).try_inverse() else {
        return f64::INFINITY;
    };
    let acl = &l.a + &l.b * inv * nd * &l.c;
    acl.complex_eigenvalues()
        .iter()
        .fold(0.0f64, |m, e| m.max(e.norm()))
}

fn elements(
    lin: &JointLinearisation,
    exp: &Experiment,
    opts: &DfOptions,
) -> Result<Elements, ExperimentError> {
    let nominal = ControlModel::from_params(&exp.nominal)?;
    let curve = nominal.drives[lin.joint].coupling;
    Ok(Elements {
        e_max: lin.anti_windup_range,
        tau_max: lin.torque_limit * opts.torque_limit_factor,
        u0: lin.drive_factor * lin.gravity,
        inverse: opts
            .spring_inverse
            .then_some((curve, lin.spring_torque_model)),
        tangent: 1.0 / lin.stiffness_model,
        inverse_table: Vec::new(),
    }
    .with_table())
}

/// The studied joint's TSM gains, or the experiment file's error naming the law.
fn law_params(exp: &Experiment, law: &OuterLaw, joint: usize) -> Result<Outer, ExperimentError> {
    tsm_params(law, joint).map_err(|reason| ExperimentError::Invalid {
        path: exp.path.display().to_string(),
        name: "law".into(),
        reason,
    })
}

/// Everything one harmonic-balance solve needs: the loop's data, its elements, the search grid.
struct Solver<'a> {
    ts: f64,
    lin: &'a JointLinearisation,
    p: Outer,
    el: &'a Elements,
    fl: Filters,
    hysteresis: Option<Hysteresis>,
    band_hz: (f64, f64),
}

impl Solver<'_> {
    /// The sampled loop with the TSM gains `gains` at frequency `omega`, the hysteresis (if
    /// any) as its equivalent at deflection amplitude `phi`.
    fn loop_at(&self, gains: (f64, f64), phi: Option<f64>, omega: f64) -> Loop {
        match (&self.hysteresis, phi) {
            (Some(h), Some(phi)) => build_loop(
                self.ts,
                &h.plant(self.lin, phi, omega),
                &self.p,
                gains,
                self.fl,
            ),
            _ => build_loop(self.ts, self.lin, &self.p, gains, self.fl),
        }
    }

    /// The harmonic-balance solutions in the band for the TSM gains `gains` and the
    /// hysteresis at deflection amplitude `phi`: zeros of the residual on a (ω, |X1|) grid,
    /// refined by Newton's method.
    fn solve(&self, gains: (f64, f64), phi: Option<f64>) -> Vec<CycleSolution> {
        let (ts, lin, el) = (self.ts, self.lin, self.el);
        let (f_lo, f_hi) = self.band_hz;
        let (nf, na) = (100, 60);
        let (a_lo, a_hi) = (
            (0.5 * lin.anti_windup_range).ln(),
            (1e3 * lin.anti_windup_range).ln(),
        );
        let freq = |k: usize| f_lo * (f_hi / f_lo).powf(k as f64 / (nf - 1) as f64);
        let amp = |k: usize| (a_lo + (a_hi - a_lo) * k as f64 / (na - 1) as f64).exp();
        // Without hysteresis the loop does not depend on ω: built once.
        let fixed =
            (self.hysteresis.is_none() || phi.is_none()).then(|| self.loop_at(gains, None, 0.0));
        let at = |omega: f64| -> std::borrow::Cow<'_, Loop> {
            match &fixed {
                Some(l) => std::borrow::Cow::Borrowed(l),
                None => std::borrow::Cow::Owned(self.loop_at(gains, phi, omega)),
            }
        };
        let resid =
            |omega: f64, x1: f64| balance(&response(&at(omega), omega, ts).1, el, x1).residual;
        let grid: Vec<Vec<Complex<f64>>> = (0..nf)
            .map(|i| {
                let omega = std::f64::consts::TAU * freq(i);
                let g = response(&at(omega), omega, ts).1;
                (0..na).map(|j| balance(&g, el, amp(j)).residual).collect()
            })
            .collect();
        let mut refined: Vec<(f64, f64)> = Vec::new();
        for i in 0..nf - 1 {
            for j in 0..na - 1 {
                let cs = [
                    grid[i][j],
                    grid[i + 1][j],
                    grid[i][j + 1],
                    grid[i + 1][j + 1],
                ];
                let re = cs.iter().any(|c| c.re > 0.0) && cs.iter().any(|c| c.re < 0.0);
                let im = cs.iter().any(|c| c.im > 0.0) && cs.iter().any(|c| c.im < 0.0);
                if !(re && im) {
                    continue;
                }
                // Newton on (ω, ln|X1|) from the cell's corner.
                let (mut w, mut la) = (std::f64::consts::TAU * freq(i), amp(j).ln());
                for _ in 0..60 {
                    let r0 = resid(w, la.exp());
                    let (hw, ha) = (1e-7 * w, 1e-7);
                    let rw = (resid(w + hw, la.exp()) - r0) / hw;
                    let ra = (resid(w, (la + ha).exp()) - r0) / ha;
                    let det = rw.re * ra.im - ra.re * rw.im;
                    if !det.is_finite() || det.abs() < 1e-300 {
                        break;
                    }
                    let dw = (r0.re * ra.im - ra.re * r0.im) / det;
                    let da = (rw.re * r0.im - r0.re * rw.im) / det;
                    w -= dw.clamp(-0.1 * w, 0.1 * w);
                    la -= da.clamp(-0.3, 0.3);
                    if dw.abs() < 1e-10 * w && da.abs() < 1e-10 {
                        break;
                    }
                }
                let ok = w.is_finite()
                    && la.is_finite()
                    && resid(w, la.exp()).norm() < 1e-7
                    && w >= std::f64::consts::TAU * f_lo
                    && w <= std::f64::consts::TAU * f_hi;
                if ok
                    && !refined
                        .iter()
                        .any(|(w2, a2)| (w2 / w - 1.0).abs() < 1e-5 && (a2 - la).abs() < 1e-5)
                {
                    refined.push((w, la));
                }
            }
        }
        refined
            .into_iter()
            .map(|(w, la)| self.cycle(gains, phi, w, la.exp()))
            .collect()
    }

    /// The cycle at ω = `omega`, |X1| = `x1` with its amplitudes, gains and stability.
    fn cycle(&self, gains: (f64, f64), phi: Option<f64>, omega: f64, x1: f64) -> CycleSolution {
        let (el, ts) = (self.el, self.ts);
        let l = self.loop_at(gains, phi, omega);
        let (zb, g) = response(&l, omega, ts);
        let bal = balance(&g, el, x1);
        let w: Vec<Complex<f64>> = (0..NW).map(|j| bal.xs[j] * bal.gains[j]).collect();
        let zamp: Vec<Complex<f64>> = (0..NZ)
            .map(|r| (0..NW).fold(Complex::new(0.0, 0.0), |a, j| a + zb[(r, j)] * w[j]))
            .collect();
        let dot = |row: &DVector<f64>| -> f64 {
            (0..NZ)
                .map(|r| zamp[r] * row[r])
                .fold(Complex::new(0.0, 0.0), |a, b| a + b)
                .norm()
        };
        // Stability in amplitude: the sampled loop linearised with the first-harmonic gains of
        // a 2 % larger cycle decays, with those of a 2 % smaller one it grows (the hysteresis's
        // equivalent at the scaled deflection too).
        let scaled = |k: f64| -> f64 {
            let mut n = [0.0; NW];
            for j in 0..NW {
                n[j] = el.gain(j, k * bal.xs[j].norm());
            }
            match phi {
                Some(phi) if self.hysteresis.is_some() => {
                    spectral_radius(&self.loop_at(gains, Some(k * phi), omega), &n)
                }
                _ => spectral_radius(&l, &n),
            }
        };
        let (up, down) = (scaled(1.02), scaled(0.98));
        let deflection = (zamp[0] * self.lin.drive_factor - zamp[2]).norm();
        let (h_k, h_d) = match (&self.hysteresis, phi) {
            (Some(h), Some(phi)) => {
                let (nr, nq) = h.gains(phi);
                (nr, nq / omega)
            }
            _ => (0.0, 0.0),
        };
        CycleSolution {
            frequency_hz: omega / std::f64::consts::TAU,
            pos_err_amplitude: x1,
            command_amplitude: bal.xs[1].norm(),
            command_torque_amplitude: bal.xs[2].norm(),
            clamp_gain: bal.gains[0],
            saturation_gain: bal.gains[1],
            inverse_gain_ratio: bal.gains[2] / el.tangent,
            torque_amplitude: bal.gains[1] * bal.xs[1].norm(),
            error_amplitude: dot(&l.e_row),
            error_rate_amplitude: dot(&l.edot_row),
            stable: up < 1.0 && down > 1.0,
            spectral_radius_larger: up,
            spectral_radius_smaller: down,
            deflection_amplitude: deflection,
            hysteresis_stiffness: h_k,
            hysteresis_damping: h_d,
        }
    }

    /// The cycles whose amplitude-dependent equivalents are their own: the χ gains at the
    /// cycle's ė amplitude E ([`DfOptions::chi_terms`]) and the hysteresis's at its deflection
    /// amplitude Φ. From several starting (E, Φ), follow the cycle found nearest the assumed
    /// one to a fixed point (damped in the logarithms); keep the converged ones.
    fn self_consistent(&self, chi: bool) -> Vec<CycleSolution> {
        let hyst = self.hysteresis.is_some();
        let e_starts: &[f64] = if chi { &[0.1, 0.3, 1.0, 3.0] } else { &[1.0] };
        let phi_starts: &[f64] = if hyst { &[1e-3, 1e-2] } else { &[1.0] };
        let mut solutions: Vec<CycleSolution> = Vec::new();
        for &e_start in e_starts {
            for &phi_start in phi_starts {
                let (mut e, mut phi) = (e_start, phi_start);
                for _ in 0..30 {
                    let gains = match self.p {
                        Outer::Tsm(p) if chi => tsm_gains(&p, e),
                        _ => (self.p.beta(), self.p.beta()),
                    };
                    let found = self.solve(gains, hyst.then_some(phi));
                    let dist = |c: &CycleSolution| -> f64 {
                        let de = if chi {
                            (c.error_rate_amplitude / e).ln().abs()
                        } else {
                            0.0
                        };
                        let dp = if hyst {
                            (c.deflection_amplitude / phi).ln().abs()
                        } else {
                            0.0
                        };
                        de + dp
                    };
                    // The cycle nearest the assumed one.
                    let Some(best) = found.iter().min_by(|a, b| dist(a).total_cmp(&dist(b))) else {
                        break;
                    };
                    if dist(best) < 1e-4 {
                        if !solutions.iter().any(|s| {
                            (s.frequency_hz / best.frequency_hz - 1.0).abs() < 1e-3
                                && (s.pos_err_amplitude / best.pos_err_amplitude - 1.0).abs() < 1e-3
                        }) {
                            solutions.push(*best);
                        }
                        break;
                    }
                    if chi {
                        e = (0.5 * (e.ln() + best.error_rate_amplitude.ln())).exp();
                    }
                    if hyst {
                        phi = (0.5 * (phi.ln() + best.deflection_amplitude.ln())).exp();
                    }
                }
            }
        }
        solutions
    }
}

/// Solve the harmonic balance for `joint` of the experiment's controller `law` at `q0`.
pub fn predict(
    exp: &Experiment,
    law: &OuterLaw,
    joint: usize,
    q0: [f64; 3],
    opts: &DfOptions,
) -> Result<DfPrediction, ExperimentError> {
    let p = law_params(exp, law, joint)?;
    let lin = linearise(exp, joint, q0)?;
    let el = elements(&lin, exp, opts)?;
    let hysteresis = if opts.hysteresis {
        match ControlModel::from_params(&exp.actual)?.drives[joint].coupling {
            nsa_plant::joint::Coupling::Spring { hysteresis, .. } if hysteresis.k_h != 0.0 => {
                Some(Hysteresis::new(&hysteresis))
            }
            _ => None,
        }
    } else {
        None
    };
    let solver = Solver {
        ts: exp.file.ts,
        lin: &lin,
        p,
        el: &el,
        fl: filters(exp, opts),
        hysteresis,
        band_hz: opts.band_hz,
    };
    // The small-signal loop: the hysteresis at vanishing deflection (its initial slope k_h A,
    // no loop area).
    let small = solver.loop_at((p.beta(), p.beta()), Some(0.0), 1.0);
    let rho = spectral_radius(&small, &[1.0, 1.0, el.tangent]);
    // The χ terms exist for the TSM only.
    let chi = opts.chi_terms && matches!(p, Outer::Tsm(_));
    let mut solutions = if chi || solver.hysteresis.is_some() {
        solver.self_consistent(chi)
    } else {
        solver.solve((p.beta(), p.beta()), None)
    };
    solutions.sort_by(|a, b| a.pos_err_amplitude.total_cmp(&b.pos_err_amplitude));
    Ok(DfPrediction {
        linearisation: lin,
        small_signal_spectral_radius: rho,
        solutions,
    })
}

/// The reduced loop of the prediction (the 10-state linear model with the clamp, the torque
/// limit and the nominal spring curve's inverse exactly, nothing else) run from rest at a
/// link offset: per sample (e, τ_m, x1, x2).
pub fn reduced_run(
    exp: &Experiment,
    law: &OuterLaw,
    joint: usize,
    q0: [f64; 3],
    offset: f64,
    duration: f64,
    opts: &DfOptions,
) -> Result<Vec<[f64; 4]>, ExperimentError> {
    let p = law_params(exp, law, joint)?;
    let lin = linearise(exp, joint, q0)?;
    let el = elements(&lin, exp, opts)?;
    let l = build_loop(
        exp.file.ts,
        &lin,
        &p,
        (p.beta(), p.beta()),
        filters(exp, opts),
    );
    let mut z = DVector::<f64>::zeros(NZ);
    z[0] = offset / lin.drive_factor;
    z[2] = offset;
    z[4] = offset;
    z[6] = z[0];
    let n = (duration / exp.file.ts).round() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let x3 = (l.c.row(2) * &z)[0];
        let w3 = el.output(2, x3);
        if k == 0 {
            // The φ* rate filter starts at 0 (its previous φ* is the first one).
            z[8] = w3;
        }
        let x1 = (l.c.row(0) * &z)[0] + l.d[(0, 2)] * w3;
        let w1 = el.output(0, x1);
        let x2 = (l.c.row(1) * &z)[0] + l.d[(1, 0)] * w1 + l.d[(1, 2)] * w3;
        let w2 = el.output(1, x2);
        out.push([-z[2], el.u0 + w2, x1, x2]);
        let w = DVector::from_vec(vec![w1, w2, w3]);
        z = &l.a * &z + &l.b * w;
    }
    Ok(out)
}

/// The dominant mode of the sampled loop linearised with element gains `gains` (clamp,
/// torque limit, and the spring inverse as a multiple of its tangent 1/k̂).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Mode {
    /// The gains (clamp N1, limit N2, inverse / tangent).
    pub gains: [f64; 3],
    /// |λ| of the dominant eigenvalue (> 1: unstable).
    pub radius: f64,
    /// Its frequency arg(λ)/(2π T_s) \[Hz\].
    pub frequency_hz: f64,
}

fn dominant(l: &Loop, n: &[f64; NW], ts: f64) -> (f64, f64) {
    let nd = DMatrix::<f64>::from_diagonal(&DVector::from_row_slice(n));
    let id = DMatrix::<f64>::identity(NW, NW);
    let Some(inv) = (id - &nd * &l.d).try_inverse() else {
        return (f64::INFINITY, 0.0);
    };
    let acl = &l.a + &l.b * inv * nd * &l.c;
    acl.complex_eigenvalues()
        .iter()
        .map(|e| (e.norm(), e.arg().abs() / (std::f64::consts::TAU * ts)))
        .fold((0.0, 0.0), |m, e| if e.0 > m.0 { e } else { m })
}

/// The dominant mode for each set of gains.
pub fn modes(
    exp: &Experiment,
    law: &OuterLaw,
    joint: usize,
    q0: [f64; 3],
    gains: &[[f64; 3]],
    opts: &DfOptions,
) -> Result<Vec<Mode>, ExperimentError> {
    let p = law_params(exp, law, joint)?;
    let lin = linearise(exp, joint, q0)?;
    let l = build_loop(
        exp.file.ts,
        &lin,
        &p,
        (p.beta(), p.beta()),
        filters(exp, opts),
    );
    Ok(gains
        .iter()
        .map(|g| {
            let n = [g[0], g[1], g[2] / lin.stiffness_model];
            let (radius, frequency_hz) = dominant(&l, &n, exp.file.ts);
            Mode {
                gains: *g,
                radius,
                frequency_hz,
            }
        })
        .collect())
}
