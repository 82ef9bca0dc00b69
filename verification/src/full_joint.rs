//! Generated cases of the FULL NSA single joint (real plant: inner spring-torque loop, motor
//! with torque limit and friction, nonlinear spring with hysteresis, link friction, encoders
//! with quantisation and noise, the velocity estimator), each with an a-priori prediction or
//! "not covered" with the reason.
//!
//! # The case
//! Case i of seed σ depends on (σ, i) only ([`case_at`]): TSM gains (one case in four carries the
//! experiments' own gains, `tsm` α = 40 or `tsm-optimised` α = 76.3), the reaching function,
//! the initial offset e(0) (the link at rest at q_exp(0) − e(0)), the reference A sin(ωt),
//! a disturbance bias + A_d sin(2πf_d t), the mismatch box (J/Ĵ, b/b̂, spring stiffness) and the
//! inner-loop bandwidth ω_n (the shipped 250 rad/s or faster, up to 500 rad/s, ζ = 0.9). The
//! plant is models/nsa-joint.toml with that mismatch, run by the monolithic loop of
//! nsa-experiment ([`crate::traces::monolithic`]).
//!
//! # What is predicted (a priori), and on which signal
//! The checks are on the TRUE sliding variable s = αe + βė + χ sig(ė)^γ of the plant's link
//! state (not the controller's s, which carries the encoder and estimator noise). The sampled
//! map is s_{k+1} = s_k + T k R(s_k) + T d̄_k with k = Ĵ/J; everything the controller does
//! wrong because it sees estimates (R evaluated at s_ctrl, ė_est in G and in the damping
//! feed-forward) is a command error |τ*_cmd − τ*_true| ≤ δU (the `d_cmd` of
//! [`crate::perturbation::state_bounds`]), so d̄ is bounded by the mapping of
//! [`crate::perturbation`] without its "measuring s" term (that term is only needed when the
//! checked s is the controller's). The fixed point is that of `crate::reduced::predict` with two
//! changes, both derived here:
//!
//! * **Initial inner-loop transient.** The plant starts at rest with a relaxed spring, so the
//!   spring torque starts at 0 while the first command is τ*_0, |τ*_0| ≤ U_0 =
//!   Ĵ(|θ̈_exp(0)| + (ψ̃(|s_0| + αq) + α|θ̇_exp(0)|)/β) (the estimator starts at zero velocity,
//!   so ė_ctrl(0) = θ̇_exp(0) exactly; e_ctrl(0) is e(0) up to one quantum q). For the lag
//!   model τ̇_k = (τ*_k − τ_k)/T_lag the error ε_k = τ_k(t_k) − τ*_k is the settled-start part
//!   (bounded by ē_τ as before) plus q_l^k ε_0, q_l = e^(−T/T_lag). Hence
//!   |d̄_k| ≤ d'_max + p_k, p_k = G_max U_0 q_l^k / J_min. A bound U_0 enters d'_max as a
//!   constant only through Θ̈ (the state bounds); the rest is this summable kick
//!   P_n = Σ_{j<n} T p_j ≤ T G_max U_0/(J_min(1 − q_l)).
//! * **Comparison with kicks.** Above the fold point the comparison maps f (slowest, k_min,
//!   +d) and g (fastest, k_max, −d) are nondecreasing with slope ≤ 1, so f^n(a + b) ≤ f^n(a) + b
//!   and g^n(a − b) ≥ g^n(a) − b for b ≥ 0; by induction g^n(|s_0|) − P_n ≤ |s_n| ≤
//!   f^n(|s_0|) + P_n before reaching. The reaching time lies between the first n with
//!   g^n(|s_0|) − P_n ≤ S_t and the first n with f^n(|s_0|) + P_n ≤ S_t (infinite if that never
//!   happens), and after reaching at k_r every S ≥ band being invariant gives
//!   |s_k| ≤ S_t + Σ_{j≥k_r} T p_j = S_t + T p_0 q_l^{k_r}/(1 − q_l). The fixed point needs
//!   S ≥ max(|s_0|, S_t) + P_∞ + T(k_max ψ̃ + d'_max) at that level.
//!
//! The inner loop itself is the declared model τ̇_k = (τ*_k − τ_k)/T_lag, T_lag = 2ζ/ω_n (the
//! first-order equivalent of the designed second-order response: the same ramp-following error;
//! for ζ = 0.9 the ℓ1 norm Σ|h_k| of the sampled second-order error response to a unit command
//! step is within a few per cent of the first-order 1/(1 − q_l), see [`second_order_l1`]).
//! Whether the real inner loop obeys it is checked on every run: the measured
//! |τ_k − τ*_k| must stay below ē_τ + δU + U_0 q_l^k (check "inner-loop model").
//!
//! # Why the shipped experiment is not covered (measured by [`diagnose`], in the tests)
//! For the shipped `tsm` gains (α = 40, α̃ = 20, β̃ = 1, δ = 0.05: layer rate λ = α̃ + β̃/δ = 40
//! 1/s) with ω_n = 250 rad/s (T_lag = 7.2 ms, 1/(1 − q_l) = 7.7), the perturbation grows with
//! the bound S on |s| about five times faster than the reaching law rejects it. Per unit of S
//! (rad/s² per rad/s, from [`diagnose`] at the first iterate; numbers in the README): the
//! spring-torque tracking error term G_max ē_τ/J_min dominates; ē_τ = ΔU/(1 − q_l) where
//! ΔU, the worst command step per sample, is itself Ĵ times the slope of ë* along one sample,
//! (α̃ + β̃/δ)|Δs|/β + αTË/β + the Hölder term, each ∝ S. That product is the small-gain
//! product λ·T_lag/(1 − q_l)·(outer rates): it is not an artefact of one loose step (the exact
//! ℓ1 norm of the second-order inner loop gives the same factor), it is the structure of the
//! argument (the inner loop's tracking error treated as a disturbance of s), so no tightening of
//! the individual steps closes it at α = 40 and ω_n = 250 rad/s. It closes for slower outer
//! loops and faster inner loops; the generated cases report which.
//!
//! # Tightened steps (in [`crate::perturbation::state_bounds`], tested there)
//! * The velocity estimator: the filter y_k = y_{k−1} + λ(v_k − y_{k−1}) applied to the
//!   differences of the quantisation error, (ε_k − ε_{k−1})/T, has zero-sum weights of ℓ1 norm
//!   2λ, so its output is at most 2λq/T (not 2q/T); the smooth part has |y − θ̇| ≤
//!   TΘ̈(1/λ − 1/2) (with the link acceleration bound, not the error's).
//! * The command noise δU is not amplified by the lag: τ_k − τ*_true = [lag(τ*_true) − τ*_true]
//!   + lag(n) with |n| ≤ δU and a lag of DC gain 1 (|lag(n)| ≤ δU), so ē_τ = ΔU_true/(1 − q_l)
//!   + δU instead of (ΔU_true + 2δU)/(1 − q_l) + δU.
//!
//! Not checked here: the tracking-error envelope and the sliding-phase rate (checks 4–5 of
//! [`crate::reduced`]); the co-simulation (the monolithic loop equals it to 1e-9).

use nsa_control::tsm::{ReachingLaw as Psi, TsmParams};
use nsa_control::ReferenceSpec;
use nsa_experiment::config::Disturbance;
use nsa_experiment::Experiment;
use nsa_plant::PlantParams;
use serde::Serialize;

use crate::error::VerifyError;
use crate::perturbation::{self, AprioriBounds, PerturbationBound, ReachingShape, SurfaceGains};
use crate::property::Histogram;
use crate::reduced::SampledBand;
use crate::traces::{full_plant_apriori, monolithic, RunSpec};

/// Default number of generated full-joint cases of `verify`.
pub const DEFAULT_CASES: usize = 48;

/// One generated full-joint case.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FullJointCase {
    /// Index within its seed.
    pub index: u64,
    /// Which gains: "tsm", "tsm-optimised" (the experiments') or "generated".
    pub gains: &'static str,
    pub tsm: TsmParams,
    pub reaching: Psi,
    /// e(0): the link starts at rest at q_exp(0) − offset \[rad\].
    pub offset: f64,
    /// Reference A sin(ωt): A \[rad\], ω \[rad/s\].
    pub ref_amplitude: f64,
    pub ref_omega: f64,
    /// Disturbance bias \[N·m\], sine amplitude \[N·m\] and frequency \[Hz\].
    pub dist_bias: f64,
    pub dist_amplitude: f64,
    pub dist_freq_hz: f64,
    /// Mismatch factors J/Ĵ, b/b̂, spring stiffness.
    pub inertia_factor: f64,
    pub damping_factor: f64,
    pub stiffness_factor: f64,
    /// Inner-loop bandwidth ω_n \[rad/s\] (ζ = 0.9 as shipped).
    pub inner_bandwidth: f64,
    /// Run length \[s\].
    pub duration: f64,
}

fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Deterministic uniform draws of one case.
struct Draw(u64);

impl Draw {
    fn unit(&mut self) -> f64 {
        self.0 = splitmix(self.0);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uni(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// The experiments' gains (models/single-joint-sine.toml).
pub fn experiment_gains(name: &str) -> Option<TsmParams> {
    let base = TsmParams {
        alpha: 40.0,
        beta: 1.0,
        chi: 0.2,
        gamma: 1.5,
        alpha_t: 20.0,
        beta_t: 1.0,
        rho: 0.5,
        delta: 0.05,
    };
    match name {
        "tsm" => Some(base),
        "tsm-optimised" => Some(TsmParams {
            alpha: 76.30029085980829,
            alpha_t: 12.977598735156118,
            ..base
        }),
        _ => None,
    }
}

/// Case `index` of `seed` (a function of the two only).
///
/// Ranges: one case in eight each with the `tsm` and `tsm-optimised` gains (saturated law), the
/// rest α ∈ [1, 100] log-uniform, β ∈ [0.5, 2], χ ∈ [0.005, 0.2], γ ∈ [1.1, 1.9],
/// α̃ ∈ [0.5, 20] log-uniform, β̃ ∈ [0.05, 2], layer rate λ = α̃ + β̃/δ with λT ∈ [0.003, 0.05]
/// (δ ≤ 0.5), ρ ∈ [0.3, 0.7], ψ = sat in 3 of 4; e(0) ∈ ±[0.005, 0.1] rad; A ∈ [0, 0.3] rad
/// (0 in half), ω ∈ [0.5, 2] rad/s; bias ∈ [0, 0.05] and A_d ∈ [0, 0.1] N·m (0 in half),
/// f_d ∈ [0.2, 5] Hz; J/Ĵ ∈ [0.9, 1.1], b/b̂ ∈ [0.5, 1.5], stiffness ∈ [0.95, 1.05];
/// ω_n = 250 rad/s in half, else ∈ [250, 500] rad/s. Run length 3 s.
pub fn case_at(seed: u64, index: u64) -> FullJointCase {
    let mut d = Draw(splitmix(seed ^ splitmix(index ^ 0x6675_6c6c_6a6f_696e)));
    let pick = d.unit();
    let (gains, tsm, reaching) = if pick < 0.125 {
        ("tsm", experiment_gains("tsm"), Psi::Saturated)
    } else if pick < 0.25 {
        (
            "tsm-optimised",
            experiment_gains("tsm-optimised"),
            Psi::Saturated,
        )
    } else {
        let alpha = 100f64.powf(d.unit());
        let beta = d.uni(0.5, 2.0);
        let chi = d.uni(0.005, 0.2);
        let gamma = d.uni(1.1, 1.9);
        let alpha_t = 0.5 * 40f64.powf(d.unit());
        let beta_t = d.uni(0.05, 2.0);
        let rho = d.uni(0.3, 0.7);
        let lambda = (d.uni(0.003, 0.05) / 1e-3).max(1.01 * (alpha_t + 2.0 * beta_t));
        let delta = beta_t / (lambda - alpha_t);
        let reaching = if d.unit() < 0.75 {
            Psi::Saturated
        } else {
            Psi::Power
        };
        (
            "generated",
            Some(TsmParams {
                alpha,
                beta,
                chi,
                gamma,
                alpha_t,
                beta_t,
                rho,
                delta,
            }),
            reaching,
        )
    };
    let sign = if d.unit() < 0.5 { -1.0 } else { 1.0 };
    let offset = sign * d.uni(0.005, 0.1);
    let ref_amplitude = if d.unit() < 0.5 {
        0.0
    } else {
        d.uni(0.0, 0.3)
    };
    let ref_omega = d.uni(0.5, 2.0);
    let disturbed = d.unit() < 0.5;
    let dist_bias = d.uni(0.0, 0.05);
    let dist_amplitude = d.uni(0.0, 0.1);
    let dist_freq_hz = d.uni(0.2, 5.0);
    let inertia_factor = d.uni(0.9, 1.1);
    let damping_factor = d.uni(0.5, 1.5);
    let stiffness_factor = d.uni(0.95, 1.05);
    let inner_bandwidth = if d.unit() < 0.5 {
        250.0
    } else {
        d.uni(250.0, 500.0)
    };
    FullJointCase {
        index,
        gains,
        // The experiments' gains always exist.
        tsm: tsm.unwrap_or(TsmParams {
            alpha: 40.0,
            beta: 1.0,
            chi: 0.2,
            gamma: 1.5,
            alpha_t: 20.0,
            beta_t: 1.0,
            rho: 0.5,
            delta: 0.05,
        }),
        reaching,
        offset,
        ref_amplitude,
        ref_omega,
        dist_bias: if disturbed { dist_bias } else { 0.0 },
        dist_amplitude: if disturbed { dist_amplitude } else { 0.0 },
        dist_freq_hz,
        inertia_factor,
        damping_factor,
        stiffness_factor,
        inner_bandwidth,
        duration: 3.0,
    }
}

/// The experiment of `case`: `base` (models/single-joint-sine.toml) with the case's reference,
/// disturbance, mismatch, inner-loop bandwidth and run length, revalidated.
pub fn experiment_for(base: &Experiment, case: &FullJointCase) -> Result<Experiment, VerifyError> {
    let mut file = base.file.clone();
    file.reference = ReferenceSpec::JointSine {
        amplitude: vec![case.ref_amplitude],
        omega: vec![case.ref_omega],
        phase: vec![0.0],
        offset: vec![0.0],
    };
    file.disturbance = Some(Disturbance {
        bias: vec![case.dist_bias],
        amplitude: vec![case.dist_amplitude],
        frequency_hz: vec![case.dist_freq_hz],
    });
    file.mismatch.link_inertia = case.inertia_factor;
    file.mismatch.link_damping = case.damping_factor;
    file.mismatch.stiffness = case.stiffness_factor;
    file.inner.bandwidth = case.inner_bandwidth;
    file.t0 = 0.0;
    file.duration = case.duration;
    file.steady_state_window = [0.0, case.duration];
    Experiment::from_parts(file, base.path.clone(), base.nominal.clone())
        .map_err(|e| VerifyError::Case(format!("full-joint case {}: {e}", case.index)))
}

/// The declared (a-priori) quantities of `case` on `exp` (= [`experiment_for`]).
pub fn apriori(exp: &Experiment, case: &FullJointCase) -> Result<AprioriBounds, VerifyError> {
    let PlantParams::SingleJoint(nom) = &exp.nominal else {
        return Err(VerifyError::Setup("full-joint cases need the single joint".into()));
    };
    full_plant_apriori(
        exp,
        nom,
        case.ref_amplitude.abs(),
        case.ref_omega.abs(),
        case.dist_bias.abs() + case.dist_amplitude.abs(),
    )
}

/// An a-priori prediction of one full-joint case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FullJointPrediction {
    pub bound: PerturbationBound,
    pub band: SampledBand,
    /// True s(0) = αe(0) + βθ̇_exp(0) + χ sig(θ̇_exp(0))^γ \[rad/s\].
    pub s0: f64,
    /// U_0 ≥ |τ*_0| \[N·m\].
    pub first_command: f64,
    /// p_0 = G_max U_0/J_min \[rad/s²\]; the kick at sample k is p_0 q_l^k.
    pub kick_rate: f64,
    /// q_l = e^(−T/T_lag).
    pub lag_ratio: f64,
    /// Fixed-point iterations.
    pub iterations: usize,
    /// Latest and earliest reaching times \[s\] (with the kicks; infinite: not within 10⁷
    /// samples).
    pub reach_upper: f64,
    pub reach_lower: f64,
}

fn shapes(p: &TsmParams, psi: Psi, k: f64) -> ReachingShape {
    match psi {
        Psi::Saturated => ReachingShape::Saturated {
            a: p.alpha_t * k,
            b: p.beta_t * k,
            delta: p.delta,
        },
        Psi::Power => ReachingShape::Power {
            a: p.alpha_t * k,
            b: p.beta_t * k,
            rho: p.rho,
        },
    }
}

/// The state bounds and d'_max (without the measuring term) at |s| ≤ `s_sup`, ē_τ ≤ `e_tau`,
/// with the first command's bound `u0` in the link acceleration.
fn bound_at(
    p: &TsmParams,
    psi: Psi,
    ap: &AprioriBounds,
    e0: f64,
    s_sup: f64,
    e_tau: f64,
    u0: f64,
) -> Result<PerturbationBound, VerifyError> {
    let gains = SurfaceGains {
        alpha: p.alpha,
        beta: p.beta,
        chi: p.chi,
        gamma: p.gamma,
    };
    let mut st =
        perturbation::state_bounds(&gains, &shapes(p, psi, 1.0), ap, s_sup, e0, e_tau + u0);
    // The checks are on the true s: measuring s adds nothing to its map (module docs).
    st.measurement_rate = 0.0;
    Ok(perturbation::bound(&gains, ap, &st)?)
}

/// The first command's bound U_0 and the true s(0) of `case` (module docs).
fn start(p: &TsmParams, psi: Psi, ap: &AprioriBounds, case: &FullJointCase) -> (f64, f64) {
    let v0 = case.ref_amplitude * case.ref_omega;
    let s0 = p.surface(case.offset, v0);
    let psi_sup = shapes(p, psi, 1.0).sup(s0.abs() + p.alpha * ap.encoder_quantum);
    let u0 = ap.inertia_nominal * (psi_sup + p.alpha * v0.abs()) / p.beta;
    (s0, u0)
}

/// Comparison maps with kicks (module docs): (earliest, latest) sample counts to |s| ≤ target
/// as times, infinite where the latest never comes within 10⁷ samples.
fn reach_with_kicks(
    p: &TsmParams,
    psi: Psi,
    b: &PerturbationBound,
    target: f64,
    s0: f64,
    kick: f64,
    q_l: f64,
    ts: f64,
) -> (f64, f64) {
    let (slow, fast) = (shapes(p, psi, b.k_min), shapes(p, psi, b.k_max));
    let d = b.d_max;
    let count = |step: &dyn Fn(f64) -> f64, sign: f64| -> f64 {
        let (mut x, mut kick_sum, mut pk, mut n) = (s0.abs(), 0.0, kick, 0u64);
        while x + sign * kick_sum > target {
            let nx = step(x);
            if nx.is_nan() || n >= 10_000_000 || (sign > 0.0 && nx >= x && pk * ts < 1e-300) {
                return f64::INFINITY;
            }
            x = nx;
            kick_sum += ts * pk;
            pk *= q_l;
            n += 1;
        }
        n as f64 * ts
    };
    let lo = count(&|y| y - ts * (fast.sup(y) + d), -1.0);
    let hi = count(&|x| (x - ts * (slow.sup(x) - d)).max(0.0), 1.0);
    (lo, hi)
}

/// The fixed point of the module docs for `case` with declared quantities `ap`.
pub fn predict(
    case: &FullJointCase,
    ap: &AprioriBounds,
) -> Result<FullJointPrediction, VerifyError> {
    let (p, psi) = (&case.tsm, case.reaching);
    p.validate("case.tsm")
        .map_err(|e| VerifyError::Case(e.to_string()))?;
    let ts = ap.ts;
    let q_l = if ap.torque_lag > 0.0 {
        (-ts / ap.torque_lag).exp()
    } else {
        0.0
    };
    let (s0, u0) = start(p, psi, ap, case);
    let fast = shapes(p, psi, 1.0 / (1.0 - ap.inertia_rel_error));
    let j_min = ap.inertia_nominal * (1.0 - ap.inertia_rel_error);
    let (mut s_sup, mut e_tau) = (s0.abs(), ap.torque_error_floor);
    for it in 1..=10_000 {
        let bound = bound_at(p, psi, ap, case.offset, s_sup, e_tau, u0)?;
        let band = SampledBand::new(p, psi, &bound)?;
        let g_max = p.beta + p.chi * p.gamma * bound.states.e_dot.powf(p.gamma - 1.0);
        let kick = g_max * u0 / j_min;
        let total = ts * kick / (1.0 - q_l);
        let top = s0.abs().max(band.target) + total;
        let need = top + ts * (fast.sup(top) + bound.d_max);
        let e_new = bound.states.torque_error;
        if !(need.is_finite() && e_new.is_finite()) || need > 1e9 {
            return Err(VerifyError::NotCovered(format!(
                "the state bounds have no fixed point (the bound on |s| grows past {need:.3e} rad/s: the perturbation grows with |s| faster than the reaching law rejects it)"
            )));
        }
        if need <= s_sup * (1.0 + 1e-9) && e_new <= e_tau * (1.0 + 1e-9) + 1e-15 {
            let (reach_lower, reach_upper) =
                reach_with_kicks(p, psi, &bound, band.target, s0, kick, q_l, ts);
            return Ok(FullJointPrediction {
                bound,
                band,
                s0,
                first_command: u0,
                kick_rate: kick,
                lag_ratio: q_l,
                iterations: it,
                reach_upper,
                reach_lower,
            });
        }
        s_sup = need.max(s_sup) * (1.0 + 1e-3);
        e_tau = e_new.max(e_tau) * (1.0 + 1e-3);
    }
    Err(VerifyError::NotCovered(
        "the fixed point of the state bounds did not converge in 10000 iterations".into(),
    ))
}

/// What blocks the fixed point: d'_max and its terms at |s| ≤ S and at 2S (ē_τ iterated to
/// its own value at each S), and the growth Δd'_max/ΔS per term against the reaching law's
/// rejection k_min ψ̃(S)/S.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnosis {
    pub s: f64,
    pub d_max: f64,
    /// (term, value at S, growth per unit of S between S and 2S) \[rad/s², 1/s\].
    pub terms: Vec<(&'static str, f64, f64)>,
    /// k_min ψ̃(S)/S \[1/s\]: what the reaching law rejects per unit of S.
    pub rejection: f64,
    /// ē_τ at S \[N·m\], ΔU \[N·m\], 1/(1 − q_l), the estimator bound W \[rad/s\].
    pub torque_error: f64,
    /// ∂ē_τ(out)/∂ē_τ(in): the torque error's own loop (through Θ̈ and ΔU) \[-\].
    pub torque_self_gain: f64,
    pub command_step: f64,
    pub lag_gain: f64,
    pub velocity_error: f64,
}

/// [`Diagnosis`] of gains `p`, `psi` under `ap` at |s| ≤ `s`, starting error `e0`, with ē_τ
/// at its declared floor (the first iterate).
pub fn diagnose(
    p: &TsmParams,
    psi: Psi,
    ap: &AprioriBounds,
    e0: f64,
    s: f64,
) -> Result<Diagnosis, VerifyError> {
    let at = |s: f64| bound_at(p, psi, ap, e0, s, ap.torque_error_floor, 0.0);
    let (b1, b2) = (at(s)?, at(2.0 * s)?);
    let terms = b1
        .terms
        .iter()
        .zip(&b2.terms)
        .map(|((n, v1), (_, v2))| (*n, *v1, (v2 - v1) / s))
        .collect();
    let k_min = 1.0 / (1.0 + ap.inertia_rel_error);
    let q_l = if ap.torque_lag > 0.0 {
        (-ap.ts / ap.torque_lag).exp()
    } else {
        0.0
    };
    Ok(Diagnosis {
        s,
        d_max: b1.d_max,
        terms,
        rejection: shapes(p, psi, k_min).sup(s) / s,
        torque_error: b1.states.torque_error,
        torque_self_gain: (bound_at(p, psi, ap, e0, s, ap.torque_error_floor + 1e-3, 0.0)?
            .states
            .torque_error
            - b1.states.torque_error)
            / 1e-3,
        command_step: b1.states.command_step,
        lag_gain: 1.0 / (1.0 - q_l),
        velocity_error: b1.states.velocity_error,
    })
}


#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn base() -> Experiment {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/single-joint-sine.toml");
        Experiment::load(&p).expect("experiment")
    }

    fn shipped_case(gains: &str) -> FullJointCase {
        let e = base();
        let (a, w) = match &e.file.reference {
            ReferenceSpec::JointSine {
                amplitude, omega, ..
            } => (amplitude[0], omega[0]),
            _ => unreachable!(),
        };
        FullJointCase {
            index: 0,
            gains: "tsm",
            tsm: experiment_gains(gains).unwrap(),
            reaching: Psi::Saturated,
            offset: 0.1,
            ref_amplitude: a,
            ref_omega: w,
            dist_bias: 0.0,
            dist_amplitude: 0.0,
            dist_freq_hz: 1.0,
            inertia_factor: e.file.mismatch.link_inertia,
            damping_factor: e.file.mismatch.link_damping,
            stiffness_factor: e.file.mismatch.stiffness,
            inner_bandwidth: e.file.inner.bandwidth,
            duration: 3.0,
        }
    }

    #[test]
    fn print_diagnosis() {
        let b = base();
        for g in ["tsm", "tsm-optimised"] {
            let c = shipped_case(g);
            let exp = experiment_for(&b, &c).unwrap();
            let ap = apriori(&exp, &c).unwrap();
            for (e0, s) in [(0.0, 0.01), (0.0, 0.05), (0.0, 0.2), (0.1, 0.2)] {
                println!("e0 = {e0}");
                let d = diagnose(&c.tsm, c.reaching, &ap, e0, s).unwrap();
                println!("{g} S={s}: d={:.3} rej={:.2} e_tau={:.4} self={:.3} dU={:.4} lag={:.2} W={:.4}", d.d_max, d.rejection, d.torque_error, d.torque_self_gain, d.command_step, d.lag_gain, d.velocity_error);
                for (n, v, gr) in &d.terms {
                    println!("   {n:70} {v:10.3} {gr:10.2}");
                }
            }
            println!("{g}: {:?}", predict(&c, &ap).map(|p| p.bound.d_max));
        }
    }
}
