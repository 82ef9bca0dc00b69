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
//!   (bounded by ē_τ as before) plus q_l^k ε_0. The linear lag e^(−T/T_lag) holds only for
//!   small errors: the inner loop clamps its motor position error at τ_max/K_p (anti-windup),
//!   and a first command of ~1 N·m is far beyond that range (k₁f τ_max/K_p ≈ 0.03 N·m), so the
//!   motor then follows the velocity feed-forward, the deflection-rate filter's smoothed rate of
//!   φ* (cut-off f_φ = 5 Hz, a 32 ms time constant; measured on the runs: the spring torque
//!   rises towards a 0.9 N·m first command by ≈ 6 mN·m per ms). The declared kick therefore
//!   decays with q_l = max(e^(−T/T_lag), e^(−2πf_φT)) (a model of the loop, not a proof; the
//!   inner-loop check below tests it on every run). Hence
//!   |d̄_k| ≤ d'_max + p_k, p_k = G_max U_0 q_l^k / J_min. A bound U_0 enters d'_max as a
//!   constant only through Θ̈ (the state bounds); the rest is this summable kick
//!   P_n = Σ_{j<n} T p_j ≤ T G_max U_0/(J_min(1 − q_l)).
//! * **Comparison with kicks.** Above the fold point the comparison maps f (slowest, k_min,
//!   +d) and g (fastest, k_max, −d) are nondecreasing with slope ≤ 1, so f^n(a + b) ≤ f^n(a) + b
//!   and g^n(a − b) ≥ g^n(a) − b for b ≥ 0. Before reaching, |s_{n+1}| ≤ f(|s_n|) + T p_n and
//!   |s_{n+1}| ≥ g(|s_n|) − T p_n, so by induction (f, g nondecreasing) y_n ≤ |s_n| ≤ z_n for
//!   the worst sequences z_{n+1} = f(z_n) + T p_n, y_{n+1} = g(y_n) − T p_n from |s_0|
//!   (z_n ≤ f^n(|s_0|) + P_n). The reaching time lies between the first n with y_n ≤ S_t and
//!   the first n with z_n ≤ S_t (infinite if that never happens), and after reaching at k_r
//!   every S ≥ band being invariant gives
//!   |s_k| ≤ S_t + Σ_{j≥k_r} T p_j = S_t + T p_0 q_l^{k_r}/(1 − q_l). The fixed point needs
//!   S ≥ max(|s_0|, S_t) + P_∞ + T(k_max ψ̃ + d'_max) at that level.
//!
//! The inner loop itself is the declared model τ̇_k = (τ*_k − τ_k)/T_lag, T_lag = 2ζ/ω_n (the
//! first-order equivalent of the designed second-order response: the same ramp-following error).
//! Replacing 1/(1 − q_l) by the ℓ1 norm Σ|h_k| of the sampled second-order error response
//! would not help: that error g (g(0) = 1, flat start, undershoot e^(−πζ/√(1−ζ²)) = 0.15 % at
//! ζ = 0.9) has ∫|g| ≈ ∫g = 2ζ/ω_n = T_lag, so Σ|h_k| ≈ T_lag/T + 1/2 ≈ 1/(1 − q_l) (7.7 at
//! ω_n = 250 rad/s); it was not implemented. Whether the real inner loop obeys the model is
//! checked on every run: the measured |τ_k − τ*_true,k| must stay below ē_τ + U_0 q_l^k (check
//! "inner-loop model"; τ*_true is the law evaluated on the plant's true state), and so are the
//! estimator's bounds |ė_ctrl − ė| ≤ W, |s_ctrl − s| ≤ W_s (check "measurement"; the encoder
//! noise enters at 5σ, a declared level, not a hard bound of a Gaussian).
//!
//! # Why the shipped experiment is not covered (numbers from [`diagnose`])
//! For the shipped `tsm` gains (α = 40, α̃ = 20, β̃ = 1, δ = 0.05: layer rate λ = α̃ + β̃/δ = 40
//! 1/s) with ω_n = 250 rad/s (T_lag = 7.2 ms, 1/(1 − q_l) = 7.7) and f_c = 25 Hz, at e(0) = 0 and
//! |s| ≤ 0.05 rad/s: d'_max = 32.7 rad/s², of which the spring-torque tracking error term
//! G_max ē_τ/J_min is 30.2 (92 %); ē_τ = 1.24 N·m = 0.62 (lag, ΔU_true/(1 − q_l)) + 0.10
//! (hysteresis floor) + 0.02 (spring-curve error) + 0.50 (command noise δU from the estimator
//! and the encoder). Between S and 2S that term grows by 280 rad/s² per rad/s while the reaching
//! law rejects k_min ψ̃(S)/S = 36 1/s, and ē_τ's own loop (ē_τ → Θ̈ → W and ΔU → ē_τ) has gain
//! 1.42 > 1 before S enters at all. Both paths are small-gain products of the outer loop's rates
//! (λ + α ≈ 80 1/s) with the lags of the loop: the estimator's T(1/λ_f − 1/2) = 6.4 ms (f_c =
//! 25 Hz) and the inner loop's T/(1 − q_l) = 7.7 ms. At `tsm-optimised` (α = 76.3) the gain is
//! 1.9. That is the structure of the argument (lags treated as disturbances of s), not one loose
//! step: no tightening of the individual steps closes it at these gains. It closes for slower
//! outer loops (α ≲ 5, λ ≲ 20 1/s) with β̃ above the constant part of the perturbation
//! (hysteresis 0.1 N·m and friction 0.03 N·m over J: ≈ 3 rad/s², plus the command noise); the
//! generated cases report where.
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

use nsa_control::tsm::{ReachingLaw, TsmParams};
use nsa_control::ReferenceSpec;
use nsa_experiment::config::Disturbance;
use nsa_experiment::Experiment;
use nsa_plant::encoder::{splitmix64, uniform, unit};
use nsa_plant::PlantParams;
use serde::Serialize;

use crate::error::VerifyError;
use crate::perturbation::{self, AprioriBounds, PerturbationBound, ReachingShape, SurfaceGains};
use crate::property::Histogram;
use crate::reduced::SampledBand;
use crate::traces::{full_plant_apriori, monolithic, JointTrace, RunSpec};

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
    pub reaching: ReachingLaw,
    /// e(0): the link starts at rest at q_exp(0) − offset \[rad\].
    pub offset: f64,
    /// κ > 0: [`case_for`] sets e(0) so that α|e(0)| = κ S_t (S_t the target band predicted for
    /// the case at e(0) ≈ 0; 0: the drawn offset is kept).
    pub reach_factor: f64,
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
    /// Cut-off of the link velocity filter \[Hz\] (25 as shipped).
    pub estimator_cutoff_hz: f64,
    /// Run length \[s\].
    pub duration: f64,
}

/// Deterministic uniform draws of one case.
struct Draw(u64);

impl Draw {
    /// The next 64 bits: the state is iterated through splitmix64 (x ← splitmix64(x)), not
    /// advanced by the golden gamma as in `nsa_plant::encoder::SplitMix64`; the generated
    /// cases are those of this stream.
    fn next(&mut self) -> u64 {
        self.0 = splitmix64(self.0);
        self.0
    }
    fn unit(&mut self) -> f64 {
        unit(self.next())
    }
    fn uni(&mut self, lo: f64, hi: f64) -> f64 {
        uniform(self.next(), lo, hi)
    }
}

/// The `tsm` gains of models/single-joint-sine.toml (a test compares them with the file).
const TSM_GAINS: TsmParams = TsmParams {
    alpha: 40.0,
    beta: 1.0,
    chi: 0.2,
    gamma: 1.5,
    alpha_t: 20.0,
    beta_t: 1.0,
    rho: 0.5,
    delta: 0.05,
};

/// The experiments' gains (models/single-joint-sine.toml).
pub fn experiment_gains(name: &str) -> Option<TsmParams> {
    let base = TSM_GAINS;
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
/// rest α ∈ [1, 20] log-uniform, β ∈ [0.5, 2], χ ∈ [0.001, 0.05], γ ∈ [1.5, 1.9] (the
/// Hölder bound χγ(TË)^(γ−1) of the surface gain's change is poor for γ near 1), the layer
/// rate λ = α̃ + β̃/δ ∈ [3, 20] 1/s with α̃ ∈ [0.4, 0.9]λ (above the layer only α̃ rejects a
/// growing perturbation, while the command's Lipschitz bound is λ) and β̃ ∈ [5, 15]
/// log-uniform (β̃ must exceed the constant part of the perturbation: hysteresis, friction
/// and command noise over J, ≈ 5–10 rad/s²), so δ = β̃/(λ − α̃) ≥ 0.25,
/// ρ ∈ [0.3, 0.7], ψ = sat in 3 of 4; |e(0)| ∈ [0.002, 0.5] rad log-uniform; A ∈ [0, 0.3] rad
/// (0 in half), ω ∈ [0.5, 2] rad/s; bias ∈ [0, 0.05] and A_d ∈ [0, 0.1] N·m (0 in half),
/// f_d ∈ [0.2, 5] Hz; J/Ĵ ∈ [0.9, 1.1], b/b̂ ∈ [0.5, 1.5], stiffness ∈ [0.95, 1.05]; the
/// shipped inner loop and estimator (ω_n = 250 rad/s, f_c = 25 Hz) in one case in four, else
/// ω_n ∈ [250, 400] rad/s and f_c ∈ [25, 60] Hz. Run length 3 s. Every plant parameter not
/// named (friction, hysteresis, encoders, motor, torque limit) is that of models/nsa-joint.toml.
pub fn case_at(seed: u64, index: u64) -> FullJointCase {
    let mut d = Draw(splitmix64(seed ^ splitmix64(index ^ 0x6675_6c6c_6a6f_696e)));
    let pick = d.unit();
    let (gains, tsm, reaching) = if pick < 0.125 {
        ("tsm", experiment_gains("tsm"), ReachingLaw::Saturated)
    } else if pick < 0.25 {
        (
            "tsm-optimised",
            experiment_gains("tsm-optimised"),
            ReachingLaw::Saturated,
        )
    } else {
        let alpha = 20f64.powf(d.unit());
        let beta = d.uni(0.5, 2.0);
        let chi = d.uni(0.001, 0.05);
        let gamma = d.uni(1.5, 1.9);
        let lambda = d.uni(0.003, 0.02) / 1e-3;
        let alpha_t = lambda * d.uni(0.4, 0.9);
        let beta_t = 5.0 * 3f64.powf(d.unit());
        let rho = d.uni(0.3, 0.7);
        let delta = beta_t / (lambda - alpha_t);
        let reaching = if d.unit() < 0.75 {
            ReachingLaw::Saturated
        } else {
            ReachingLaw::Power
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
    let offset = sign * 0.002 * 250f64.powf(d.unit());
    let reach_factor = if d.unit() < 0.5 { d.uni(1.5, 4.0) } else { 0.0 };
    let ref_amplitude = if d.unit() < 0.5 { 0.0 } else { d.uni(0.0, 0.3) };
    let ref_omega = d.uni(0.5, 2.0);
    let disturbed = d.unit() < 0.5;
    let dist_bias = d.uni(0.0, 0.05);
    let dist_amplitude = d.uni(0.0, 0.1);
    let dist_freq_hz = d.uni(0.2, 5.0);
    let inertia_factor = d.uni(0.9, 1.1);
    let damping_factor = d.uni(0.5, 1.5);
    let stiffness_factor = d.uni(0.95, 1.05);
    let shipped_loops = d.unit() < 0.25;
    let inner_bandwidth = if shipped_loops {
        250.0
    } else {
        d.uni(250.0, 400.0)
    };
    let estimator_cutoff_hz = if shipped_loops {
        25.0
    } else {
        d.uni(25.0, 60.0)
    };
    FullJointCase {
        index,
        gains,
        // The experiments' gains always exist.
        tsm: tsm.unwrap_or(TSM_GAINS),
        reaching,
        offset,
        reach_factor,
        ref_amplitude,
        ref_omega,
        dist_bias: if disturbed { dist_bias } else { 0.0 },
        dist_amplitude: if disturbed { dist_amplitude } else { 0.0 },
        dist_freq_hz,
        inertia_factor,
        damping_factor,
        stiffness_factor,
        inner_bandwidth,
        estimator_cutoff_hz,
        duration: 3.0,
    }
}

/// [`case_at`] with the reaching tests placed a priori: where `reach_factor` κ > 0 and the case
/// at e(0) = ±0.002 rad is covered with target S_t, e(0) = ±κ S_t/α, repeated with the target
/// of that start (at most four rounds, |e(0)| ≤ 1 rad), so that the case starts outside its
/// band (a reaching test) unless the larger start leaves the coverage. Uses
/// declared quantities only (no run), so case i still depends on (seed, i) and `base` only.
pub fn case_for(base: &Experiment, seed: u64, index: u64) -> FullJointCase {
    let mut c = case_at(seed, index);
    if c.reach_factor > 0.0 {
        let sign = c.offset.signum();
        let target = |c: &FullJointCase| {
            experiment_for(base, c)
                .and_then(|e| apriori(&e, c))
                .and_then(|ap| predict(c, &ap, base.file.inner.deflection_rate_cutoff_hz))
                .map(|p| (p.band.target, p.s0.abs()))
        };
        let mut probe = FullJointCase {
            offset: 0.002 * sign,
            ..c
        };
        // The band grows with the start (the state bounds do): up to four a-priori rounds
        // of e(0) = κ S_t(e(0))/α.
        for _ in 0..4 {
            let Ok((t, s0)) = target(&probe) else {
                break;
            };
            if s0 > 1.2 * t && probe.offset != 0.002 * sign {
                break;
            }
            probe.offset = (c.reach_factor * t / c.tsm.alpha).min(1.0) * sign;
            c.offset = probe.offset;
        }
    }
    c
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
    file.estimator.link_cutoff_hz = case.estimator_cutoff_hz;
    file.t0 = 0.0;
    file.duration = case.duration;
    file.steady_state_window = [0.0, case.duration];
    Experiment::from_parts(file, base.path.clone(), base.nominal)
        .map_err(|e| VerifyError::Case(format!("full-joint case {}: {e}", case.index)))
}

/// The declared (a-priori) quantities of `case` on `exp` (= [`experiment_for`]).
pub fn apriori(exp: &Experiment, case: &FullJointCase) -> Result<AprioriBounds, VerifyError> {
    let PlantParams::SingleJoint(nom) = &exp.nominal else {
        return Err(VerifyError::Setup(
            "full-joint cases need the single joint".into(),
        ));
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
    /// The kick's decay per sample, max(e^(−T/T_lag), e^(−2π f_φ T)).
    pub lag_ratio: f64,
    /// Fixed-point iterations.
    pub iterations: usize,
    /// Latest and earliest reaching times \[s\] (with the kicks; infinite: not within 10⁷
    /// samples).
    pub reach_upper: f64,
    pub reach_lower: f64,
}

/// The state bounds and d'_max (without the measuring term) at |s| ≤ `s_sup`, ē_τ ≤ `e_tau`,
/// with the first command's bound `u0` in the link acceleration.
fn bound_at(
    p: &TsmParams,
    psi: ReachingLaw,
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
    let mut st = perturbation::state_bounds(
        &gains,
        &ReachingShape::scaled(p, psi, 1.0),
        ap,
        s_sup,
        e0,
        e_tau + u0,
    );
    // The checks are on the true s: measuring s adds nothing to its map (module docs).
    st.measurement_rate = 0.0;
    Ok(perturbation::bound(&gains, ap, &st)?)
}

/// The first command's bound U_0 and the true s(0) of `case` (module docs).
fn start(p: &TsmParams, psi: ReachingLaw, ap: &AprioriBounds, case: &FullJointCase) -> (f64, f64) {
    let v0 = case.ref_amplitude * case.ref_omega;
    let s0 = p.surface(case.offset, v0);
    let psi_sup = ReachingShape::scaled(p, psi, 1.0).sup(s0.abs() + p.alpha * ap.encoder_quantum);
    let u0 = ap.inertia_nominal * (psi_sup + p.alpha * v0.abs()) / p.beta;
    (s0, u0)
}

/// Comparison maps with kicks (module docs): (earliest, latest) sample counts to |s| ≤ target
/// as times, infinite where the latest never comes within 10⁷ samples.
fn reach_with_kicks(
    p: &TsmParams,
    psi: ReachingLaw,
    b: &PerturbationBound,
    target: f64,
    s0: f64,
    (kick, q_l): (f64, f64),
    ts: f64,
) -> (f64, f64) {
    let (slow, fast) = (
        ReachingShape::scaled(p, psi, b.k_min),
        ReachingShape::scaled(p, psi, b.k_max),
    );
    let d = b.d_max;
    // The worst sequences themselves: z ↦ f(z) + T p_n and y ↦ g(y) − T p_n (module docs).
    let count = |step: &dyn Fn(f64, f64) -> f64, upper: bool| -> f64 {
        let (mut x, mut pk, mut n) = (s0.abs(), kick, 0u64);
        while x > target {
            let nx = step(x, ts * pk);
            if nx.is_nan() || n >= 10_000_000 || (upper && nx >= x && ts * pk <= 1e-12 * x) {
                return f64::INFINITY;
            }
            x = nx;
            pk *= q_l;
            n += 1;
        }
        n as f64 * ts
    };
    let lo = count(&|y, k| y - ts * (fast.sup(y) + d) - k, false);
    let hi = count(&|x, k| x - ts * (slow.sup(x) - d) + k, true);
    (lo, hi)
}

/// The fixed point of the module docs for `case` with declared quantities `ap`.
///
/// `kick_cutoff_hz` is the inner loop's deflection-rate filter cut-off f_φ
/// (`[inner] deflection_rate_cutoff_hz`): the initial error decays as the slower of the lag and
/// that filter (module docs).
pub fn predict(
    case: &FullJointCase,
    ap: &AprioriBounds,
    kick_cutoff_hz: f64,
) -> Result<FullJointPrediction, VerifyError> {
    let (p, psi) = (&case.tsm, case.reaching);
    p.validate("case.tsm")
        .map_err(|e| VerifyError::Case(e.to_string()))?;
    if !(kick_cutoff_hz.is_finite() && kick_cutoff_hz > 0.0) {
        return Err(VerifyError::Case(format!(
            "deflection-rate cut-off must be > 0 Hz (got {kick_cutoff_hz})"
        )));
    }
    let ts = ap.ts;
    let q_lag = if ap.torque_lag > 0.0 {
        (-ts / ap.torque_lag).exp()
    } else {
        0.0
    };
    let q_l = if crate::mutation::active(crate::mutation::Mutant::FullJointLagOnlyKick) {
        // Injected bug: the linear lag's decay for a step far outside its linear range.
        q_lag
    } else {
        q_lag.max((-std::f64::consts::TAU * kick_cutoff_hz * ts).exp())
    };
    let (s0, u0) = start(p, psi, ap, case);
    let fast = ReachingShape::scaled(p, psi, 1.0 / (1.0 - ap.inertia_rel_error));
    let j_min = ap.inertia_nominal * (1.0 - ap.inertia_rel_error);
    let (mut s_sup, mut e_tau) = (s0.abs(), ap.torque_error_floor);
    for it in 1..=10_000 {
        let bound = bound_at(p, psi, ap, case.offset, s_sup, e_tau, u0).map_err(|e| {
            VerifyError::NotCovered(format!("the state bounds have no fixed point ({e})"))
        })?;
        let band = SampledBand::new(p, psi, &bound).map_err(|e| {
            VerifyError::NotCovered(format!("the band leaves the theorem's conditions ({e})"))
        })?;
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
                reach_with_kicks(p, psi, &bound, band.target, s0, (kick, q_l), ts);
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
    /// ē_τ's parts \[N·m\]: the lag's ΔU_true/(1 − q_l), the declared floor (hysteresis), the
    /// spring-curve error × U, the command noise δU (estimation and quantisation).
    pub torque_parts: [f64; 4],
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
    psi: ReachingLaw,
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
    let st = &b1.states;
    let u = ap.inertia_nominal * (ap.ref_acc_max + st.required_error_acc)
        + (ap.damping_max - ap.damping_abs_error).max(0.0) * st.link_velocity;
    let lag_gain = 1.0 / (1.0 - q_l);
    let rel = ap.torque_rel_error * u;
    // ē_τ = ΔU_true L + floor + rel + δU and ΔU = ΔU_true + 2δU (L = 1/(1 − q_l), or 0).
    let l = if ap.torque_lag > 0.0 { lag_gain } else { 0.0 };
    let d_cmd =
        (st.torque_error - ap.torque_error_floor - rel - l * st.command_step) / (1.0 - 2.0 * l);
    let lag_part = l * (st.command_step - 2.0 * d_cmd);
    Ok(Diagnosis {
        torque_parts: [lag_part, ap.torque_error_floor, rel, d_cmd],
        s,
        d_max: b1.d_max,
        terms,
        rejection: ReachingShape::scaled(p, psi, k_min).sup(s) / s,
        torque_error: b1.states.torque_error,
        torque_self_gain: (bound_at(p, psi, ap, e0, s, ap.torque_error_floor + 1e-3, 0.0)?
            .states
            .torque_error
            - b1.states.torque_error)
            / 1e-3,
        command_step: b1.states.command_step,
        lag_gain,
        velocity_error: b1.states.velocity_error,
    })
}

/// Which full-joint check a violation belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FullJointCheck {
    /// |d̄_k| ≤ d'_max + p_k on the true s.
    PerturbationMapping,
    /// The first |s_k| ≤ S_t between the earliest and latest sample of the comparison.
    ReachingTime,
    /// After reaching, |s_k| ≤ S_t + the remaining kicks.
    BandAfterReaching,
    /// The declared inner-loop model: |τ_k − τ*_true,k| ≤ ē_τ + U_0 q_l^k.
    InnerLoopModel,
    /// The estimator bounds: |ė_ctrl − ė| ≤ W and |s_ctrl − s| ≤ W_s.
    Measurement,
    /// The run diverged or failed although the prediction bounds it.
    Run,
}

/// One failed check of a case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FullJointViolation {
    pub check: FullJointCheck,
    pub detail: String,
}

/// Records the first violation of `check` in a case; later ones of the same check add nothing.
fn flag_first(
    violations: &mut Vec<FullJointViolation>,
    check: FullJointCheck,
    detail: impl FnOnce() -> String,
) {
    if !violations.iter().any(|v| v.check == check) {
        violations.push(FullJointViolation {
            check,
            detail: detail(),
        });
    }
}

/// The outcome of one case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FullJointOutcome {
    pub case: FullJointCase,
    /// The prediction (None: not covered, see `not_covered`).
    pub prediction: Option<FullJointPrediction>,
    /// Why the case is not covered a priori.
    pub not_covered: Option<String>,
    /// The case starts outside its target band (a reaching test).
    pub reaching_test: bool,
    /// Measured first time |s_k| ≤ S_t \[s\].
    pub reach_measured: Option<f64>,
    /// max_k |d̄_k|/(d'_max + p_k) \[-\].
    pub d_ratio: f64,
    /// measured/latest and earliest/measured reaching time (NaN unless a reached reaching test).
    pub reach_ratio: f64,
    pub lower_ratio: f64,
    /// max |s| after reaching / its allowed bound \[-\].
    pub band_ratio: f64,
    /// max_k |τ_k − τ*_true,k|/(ē_τ + U_0 q_l^k) \[-\].
    pub torque_ratio: f64,
    /// max_k |ė_ctrl − ė|/W \[-\].
    pub velocity_ratio: f64,
    pub violations: Vec<FullJointViolation>,
}

/// `x` with the rounding allowance of the checks.
fn tol(x: f64) -> f64 {
    x * (1.0 + 1e-9) + 1e-12
}

/// Run and check `case` on `base` (module docs). An uncovered case is not run.
pub fn run_case(base: &Experiment, case: &FullJointCase) -> Result<FullJointOutcome, VerifyError> {
    let nan = f64::NAN;
    let mut out = FullJointOutcome {
        case: *case,
        prediction: None,
        not_covered: None,
        reaching_test: false,
        reach_measured: None,
        d_ratio: nan,
        reach_ratio: nan,
        lower_ratio: nan,
        band_ratio: nan,
        torque_ratio: nan,
        velocity_ratio: nan,
        violations: Vec::new(),
    };
    let exp = experiment_for(base, case)?;
    let ap = apriori(&exp, case)?;
    let pred = match prediction_of(&exp, case, &ap)? {
        Ok(p) => p,
        Err(reason) => {
            out.not_covered = Some(reason);
            return Ok(out);
        }
    };
    let spec = RunSpec {
        law: "tsm".into(),
        reaching: Some(case.reaching),
        offset: case.offset,
        duration: case.duration,
        tsm: Some(case.tsm),
    };
    let tr = monolithic(&exp, &spec)?;
    if let Some(f) = &tr.failure {
        out.violations.push(FullJointViolation {
            check: FullJointCheck::Run,
            detail: f.clone(),
        });
    }
    let truth = true_state(&exp, &tr, case, &ap)?;
    check_mapping(&mut out, &pred, &tr, &truth, ap.ts);
    check_reaching_and_band(&mut out, &pred, &tr, &truth.s, ap.ts);
    check_inner_loop(&mut out, &pred, &tr, &truth.tau);
    check_measurement(&mut out, &pred, &tr, &truth);
    out.prediction = Some(pred);
    Ok(out)
}

/// The a-priori prediction of `case`, or why it is not covered.
fn prediction_of(
    exp: &Experiment,
    case: &FullJointCase,
    ap: &AprioriBounds,
) -> Result<Result<FullJointPrediction, String>, VerifyError> {
    let mut pred = match predict(case, ap, exp.file.inner.deflection_rate_cutoff_hz) {
        Ok(p) => p,
        Err(e @ VerifyError::NotCovered(_)) => return Ok(Err(e.to_string())),
        Err(VerifyError::Prediction(e)) => {
            return Ok(Err(format!("outside the theorem's conditions: {e}")))
        }
        Err(e) => return Err(e),
    };
    if crate::mutation::active(crate::mutation::Mutant::FullJointHalfBound) {
        // Injected bug: the prediction's bound on |d̄_k|, d'_max + p_k, halved (band and
        // reaching times with it).
        pred.bound.d_max *= 0.5;
        pred.kick_rate *= 0.5;
        let (p, psi) = (&case.tsm, case.reaching);
        pred.band = SampledBand::new(p, psi, &pred.bound)?;
        let (lo, hi) = reach_with_kicks(
            p,
            psi,
            &pred.bound,
            pred.band.target,
            pred.s0,
            (pred.kick_rate, pred.lag_ratio),
            ap.ts,
        );
        pred.reach_lower = lo;
        pred.reach_upper = hi;
    }
    Ok(Ok(pred))
}

/// The true e, ė, s of a run and the true-state command τ*_true = Ĵ(θ̈_exp − ë*) + b̂ θ̇ (what
/// the command would be without estimation), per sample.
struct TrueState {
    s: Vec<f64>,
    e_dot: Vec<f64>,
    tau: Vec<f64>,
}

fn true_state(
    exp: &Experiment,
    tr: &JointTrace,
    case: &FullJointCase,
    ap: &AprioriBounds,
) -> Result<TrueState, VerifyError> {
    let (p, psi) = (case.tsm, case.reaching);
    let n = tr.t.len();
    let b_nom = (ap.damping_max - ap.damping_abs_error).max(0.0);
    let mut truth = TrueState {
        s: Vec::with_capacity(n),
        e_dot: Vec::with_capacity(n),
        tau: Vec::with_capacity(n),
    };
    for k in 0..n {
        let r = exp
            .reference
            .sample(tr.t[k])
            .map_err(|e| VerifyError::Setup(format!("reference: {e}")))?;
        let (e, ed) = (tr.e_true[k], r.qd[0] - tr.qd[k]);
        truth.s.push(p.surface(e, ed));
        truth.e_dot.push(ed);
        let edd = p.required_error_acceleration(e, ed, psi);
        truth
            .tau
            .push(ap.inertia_nominal * (r.qdd[0] - edd) + b_nom * tr.qd[k]);
    }
    Ok(truth)
}

/// Check 1, the perturbation mapping: |d̄_k| ≤ d'_max + p_k on the true s.
fn check_mapping(
    out: &mut FullJointOutcome,
    pred: &FullJointPrediction,
    tr: &JointTrace,
    truth: &TrueState,
    ts: f64,
) {
    let (p, psi) = (out.case.tsm, out.case.reaching);
    let s_true = &truth.s;
    let (d, q_l, p0) = (pred.bound.d_max, pred.lag_ratio, pred.kick_rate);
    let k_true = 1.0 / out.case.inertia_factor;
    let mut d_ratio = 0.0f64;
    let mut pk = p0;
    for k in 0..s_true.len().saturating_sub(1) {
        let db = (s_true[k + 1] - s_true[k]) / ts - k_true * p.reaching_rate(s_true[k], psi);
        let allowed = d + pk;
        d_ratio = d_ratio.max(db.abs() / allowed);
        if db.abs() > tol(allowed) {
            flag_first(
                &mut out.violations,
                FullJointCheck::PerturbationMapping,
                || {
                    format!(
                        "|d_bar| = {:.4e} > {allowed:.4e} rad/s² at t = {:.4} s",
                        db.abs(),
                        tr.t[k]
                    )
                },
            );
        }
        pk *= q_l;
    }
    out.d_ratio = d_ratio;
}

/// Checks 2 and 3: the two-sided reaching time to the band on the true s, and the band kept
/// after reaching (with the decaying kicks).
fn check_reaching_and_band(
    out: &mut FullJointOutcome,
    pred: &FullJointPrediction,
    tr: &JointTrace,
    s_true: &[f64],
    ts: f64,
) {
    let (q_l, p0) = (pred.lag_ratio, pred.kick_rate);
    let n = s_true.len();
    let target = pred.band.target;
    out.reaching_test = s_true.first().is_some_and(|s| s.abs() > target);
    let k_r = s_true.iter().position(|s| s.abs() <= target);
    out.reach_measured = k_r.map(|k| k as f64 * ts);
    let duration = n as f64 * ts;
    if out.reaching_test {
        match out.reach_measured {
            Some(t) => {
                out.reach_ratio = t / pred.reach_upper;
                out.lower_ratio = pred.reach_lower / t;
                if t > pred.reach_upper + 1e-9 || t < pred.reach_lower - 1e-9 {
                    out.violations.push(FullJointViolation {
                        check: FullJointCheck::ReachingTime,
                        detail: format!(
                            "reached |s| <= {target:.4e} rad/s at {t:.4} s, predicted in [{:.4}, {:.4}] s",
                            pred.reach_lower, pred.reach_upper
                        ),
                    });
                }
            }
            None if pred.reach_upper <= duration && tr.failure.is_none() => {
                out.violations.push(FullJointViolation {
                    check: FullJointCheck::ReachingTime,
                    detail: format!(
                        "never reached |s| <= {target:.4e} rad/s in {duration:.3} s, predicted by {:.4} s",
                        pred.reach_upper
                    ),
                })
            }
            None => {}
        }
    }
    if let Some(k) = k_r {
        let allowed = target + ts * p0 * q_l.powi(k as i32) / (1.0 - q_l);
        let sm = s_true[k..].iter().fold(0.0f64, |m, s| m.max(s.abs()));
        out.band_ratio = sm / allowed;
        if sm > tol(allowed) {
            out.violations.push(FullJointViolation {
                check: FullJointCheck::BandAfterReaching,
                detail: format!("max |s| after reaching {sm:.4e} > {allowed:.4e} rad/s"),
            });
        }
    }
}

/// Check 4, the declared inner-loop model: |τ_k − τ*_true,k| ≤ ē_τ + U_0 q_l^k.
fn check_inner_loop(
    out: &mut FullJointOutcome,
    pred: &FullJointPrediction,
    tr: &JointTrace,
    tau_true: &[f64],
) {
    let q_l = pred.lag_ratio;
    let e_tau = pred.bound.states.torque_error;
    let (mut torque_ratio, mut uk) = (0.0f64, pred.first_command);
    for (k, (tau, tau_t)) in tr.tau_k.iter().zip(tau_true).enumerate() {
        let allowed = e_tau + uk;
        let err = (tau - tau_t).abs();
        torque_ratio = torque_ratio.max(err / allowed);
        if err > tol(allowed) {
            flag_first(&mut out.violations, FullJointCheck::InnerLoopModel, || {
                format!(
                    "|tau_k - tau*_true| = {err:.4e} > {allowed:.4e} N·m at t = {:.4} s",
                    tr.t[k]
                )
            });
        }
        uk *= q_l;
    }
    out.torque_ratio = torque_ratio;
}

/// Check 5, the estimator's bounds (W, W_s of the state bounds) on the controller's ė and s.
fn check_measurement(
    out: &mut FullJointOutcome,
    pred: &FullJointPrediction,
    tr: &JointTrace,
    truth: &TrueState,
) {
    let (s_true, ed_true) = (&truth.s, &truth.e_dot);
    let n = s_true.len();
    let st = &pred.bound.states;
    let mut velocity_ratio = 0.0f64;
    for k in 0..n {
        let (dv, ds) = (
            (tr.e_dot[k] - ed_true[k]).abs(),
            (tr.s[k] - s_true[k]).abs(),
        );
        velocity_ratio = velocity_ratio.max(dv / st.velocity_error);
        if dv > tol(st.velocity_error) || ds > tol(st.surface_error) {
            flag_first(&mut out.violations, FullJointCheck::Measurement, || {
                format!(
                    "|e_dot_ctrl - e_dot| = {dv:.4e} (W = {:.4e}) or |s_ctrl - s| = {ds:.4e} (W_s = {:.4e}) at t = {:.4} s",
                    st.velocity_error, st.surface_error, tr.t[k]
                )
            });
        }
    }
    out.velocity_ratio = velocity_ratio;
}

/// Counts, coverage by gain class and tightness over a batch of full-joint cases.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FullJointSummary {
    pub seed: u64,
    pub cases: usize,
    /// Cases with an a-priori prediction.
    pub covered: usize,
    /// Covered cases that start outside their target band.
    pub reaching_tests: usize,
    /// Covered cases with at least one violation.
    pub violations: usize,
    /// Violations per check.
    pub by_check: Vec<(FullJointCheck, usize)>,
    /// (class, cases, covered): "tsm", "tsm-optimised", "alpha < 5", "5 <= alpha < 15",
    /// "alpha >= 15" (generated gains), "shipped inner loop and estimator".
    pub coverage: Vec<(String, usize, usize)>,
    /// Measured/predicted over the covered cases.
    pub histograms: Vec<Histogram>,
    /// The first violation (case index and text).
    pub first_violation: Option<(u64, String)>,
    /// The first reason a case is not covered (case index and text).
    pub first_not_covered: Option<(u64, String)>,
}

/// Fold outcomes (in index order) into the summary.
pub fn summarise(seed: u64, outs: &[FullJointOutcome]) -> FullJointSummary {
    let mut s = FullJointSummary {
        seed,
        cases: outs.len(),
        ..Default::default()
    };
    let kinds = [
        FullJointCheck::PerturbationMapping,
        FullJointCheck::ReachingTime,
        FullJointCheck::BandAfterReaching,
        FullJointCheck::InnerLoopModel,
        FullJointCheck::Measurement,
        FullJointCheck::Run,
    ];
    s.by_check = kinds.iter().map(|k| (*k, 0)).collect();
    let class = |o: &FullJointOutcome| -> &'static str {
        match o.case.gains {
            "tsm" => "tsm",
            "tsm-optimised" => "tsm-optimised",
            _ if o.case.tsm.alpha < 5.0 => "alpha < 5",
            _ if o.case.tsm.alpha < 15.0 => "5 <= alpha < 15",
            _ => "alpha >= 15",
        }
    };
    let names = [
        "tsm",
        "tsm-optimised",
        "alpha < 5",
        "5 <= alpha < 15",
        "alpha >= 15",
    ];
    let mut cov: Vec<(String, usize, usize)> =
        names.iter().map(|n| (n.to_string(), 0, 0)).collect();
    cov.push(("shipped inner loop and estimator".into(), 0, 0));
    let (mut hd, mut hr, mut hl, mut hb, mut ht, mut hv) = (
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    );
    for o in outs {
        let covered = o.prediction.is_some();
        let c = names.iter().position(|n| *n == class(o)).unwrap_or(0);
        cov[c].1 += 1;
        cov[c].2 += usize::from(covered);
        if o.case.inner_bandwidth == 250.0 && o.case.estimator_cutoff_hz == 25.0 {
            cov[5].1 += 1;
            cov[5].2 += usize::from(covered);
        }
        if !covered {
            if s.first_not_covered.is_none() {
                s.first_not_covered =
                    Some((o.case.index, o.not_covered.clone().unwrap_or_default()));
            }
            continue;
        }
        s.covered += 1;
        s.reaching_tests += usize::from(o.reaching_test);
        if !o.violations.is_empty() {
            s.violations += 1;
            if s.first_violation.is_none() {
                s.first_violation = Some((
                    o.case.index,
                    o.violations
                        .iter()
                        .map(|v| format!("{:?}: {}", v.check, v.detail))
                        .collect::<Vec<_>>()
                        .join("; "),
                ));
            }
        }
        for v in &o.violations {
            if let Some(e) = s.by_check.iter_mut().find(|(k, _)| *k == v.check) {
                e.1 += 1;
            }
        }
        let push = |h: &mut Vec<f64>, x: f64| {
            if x.is_finite() {
                h.push(x)
            }
        };
        push(&mut hd, o.d_ratio);
        push(&mut hr, o.reach_ratio);
        push(&mut hl, o.lower_ratio);
        push(&mut hb, o.band_ratio);
        push(&mut ht, o.torque_ratio);
        push(&mut hv, o.velocity_ratio);
    }
    s.coverage = cov;
    s.histograms = vec![
        Histogram::of("perturbation mapping: max |d_bar| / (d'_max + p_k)", hd),
        Histogram::of("reaching: measured / latest", hr),
        Histogram::of("reaching: earliest / measured", hl),
        Histogram::of("band after reaching: max |s| / allowed", hb),
        Histogram::of("inner-loop model: max |tau_k - tau*_true| / bound", ht),
        Histogram::of("estimator: max |e_dot_ctrl - e_dot| / W", hv),
    ];
    s
}

/// Cases 0..`n` of `seed` on `threads` threads (0: all cores), results in index order (bitwise
/// independent of the thread count: case i depends on (seed, i) only).
pub fn run_cases(
    base: &Experiment,
    n: usize,
    seed: u64,
    threads: usize,
) -> Result<FullJointSummary, VerifyError> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |x| x.get())
    } else {
        threads
    }
    .clamp(1, n.max(1));
    let mutant = crate::mutation::current();
    let mut slots: Vec<Option<Result<FullJointOutcome, VerifyError>>> =
        (0..n).map(|_| None).collect();
    std::thread::scope(|sc| {
        let handles: Vec<_> = (0..threads)
            .map(|w| {
                sc.spawn(move || {
                    crate::mutation::set(mutant);
                    (w..n)
                        .step_by(threads)
                        .map(|i| (i, run_case(base, &case_for(base, seed, i as u64))))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for h in handles {
            // A panicked worker leaves its slots empty: reported below.
            if let Ok(v) = h.join() {
                for (i, r) in v {
                    slots[i] = Some(r);
                }
            }
        }
    });
    let mut outs = Vec::with_capacity(n);
    for (i, s) in slots.into_iter().enumerate() {
        match s {
            Some(Ok(o)) => outs.push(o),
            Some(Err(e)) => return Err(e),
            None => {
                return Err(VerifyError::Case(format!(
                    "full-joint case {i}: its worker thread panicked"
                )))
            }
        }
    }
    Ok(summarise(seed, &outs))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn base() -> Experiment {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/single-joint-sine.toml");
        Experiment::load(&p).expect("experiment")
    }

    /// The generator's copy of the experiments' gains is the file's: re-tuning
    /// models/single-joint-sine.toml without updating [`experiment_gains`] fails here.
    #[test]
    fn experiment_gains_are_those_of_the_model_file() {
        let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
        for name in ["tsm", "tsm-optimised"] {
            let file =
                crate::certify::experiment_gains(&models, "single-joint-sine.toml", name).unwrap();
            assert_eq!(experiment_gains(name), Some(file), "{name}");
        }
        assert_eq!(experiment_gains("pd-paper"), None);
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
            reaching: ReachingLaw::Saturated,
            offset: 0.1,
            reach_factor: 0.0,
            ref_amplitude: a,
            ref_omega: w,
            dist_bias: 0.0,
            dist_amplitude: 0.0,
            dist_freq_hz: 1.0,
            inertia_factor: e.file.mismatch.link_inertia,
            damping_factor: e.file.mismatch.link_damping,
            stiffness_factor: e.file.mismatch.stiffness,
            inner_bandwidth: e.file.inner.bandwidth,
            estimator_cutoff_hz: e.file.estimator.link_cutoff_hz,
            duration: 3.0,
        }
    }

    /// The shipped experiment is not covered, and the diagnosis names the spring-torque
    /// tracking error as the term that blocks: at e(0) = 0 and |s| ≤ 0.05 rad/s it is the largest
    /// term, and it alone grows with S faster than the reaching law rejects (fails if the
    /// torque-error term were dropped from the bound, or the shipped case became covered).
    #[test]
    fn the_shipped_gains_are_blocked_by_the_torque_error() {
        let b = base();
        for g in ["tsm", "tsm-optimised"] {
            let c = shipped_case(g);
            let exp = experiment_for(&b, &c).unwrap();
            let ap = apriori(&exp, &c).unwrap();
            assert!(
                matches!(
                    predict(&c, &ap, exp.file.inner.deflection_rate_cutoff_hz),
                    Err(VerifyError::NotCovered(_))
                ),
                "{g}"
            );
            let d = diagnose(&c.tsm, c.reaching, &ap, 0.0, 0.05).unwrap();
            let (name, v, growth) = d
                .terms
                .iter()
                .copied()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert!(name.starts_with("spring-torque"), "{g}: {name}");
            assert!(v > 0.5 * d.d_max && growth > d.rejection, "{g}: {d:?}");
            // Its own loop (ē_τ → Θ̈ → W, ΔU → ē_τ) has gain above 1 already.
            assert!(d.torque_self_gain > 1.0, "{g}: {d:?}");
        }
    }

    /// The declared levels follow the plant's friction, hysteresis and encoder-noise factors
    /// (a box that ignored them would be wrong for a plant with worn gears).
    #[test]
    fn declared_levels_follow_the_plant_factors() {
        let c = shipped_case("tsm");
        let mut exp = experiment_for(&base(), &c).unwrap();
        let a1 = apriori(&exp, &c).unwrap();
        exp.file.mismatch.friction = 2.0;
        exp.file.mismatch.hysteresis = 3.0;
        exp.file.mismatch.encoder_noise = 2.0;
        let a2 = apriori(&exp, &c).unwrap();
        let res = std::f64::consts::TAU / 131072.0;
        assert_eq!(a1.disturbance_max, 0.03);
        assert!((a2.disturbance_max - 0.06).abs() < 1e-15, "{a2:?}");
        assert!((a2.torque_error_floor - 3.0 * a1.torque_error_floor).abs() < 1e-15);
        assert!((a1.encoder_quantum - 2.0 * res).abs() < 1e-15, "{a1:?}");
        assert!((a2.encoder_quantum - 3.0 * res).abs() < 1e-15, "{a2:?}");
    }

    /// Case i depends on (seed, i) only.
    #[test]
    fn cases_are_functions_of_seed_and_index() {
        assert_eq!(case_at(3, 7), case_at(3, 7));
        assert_ne!(case_at(3, 7), case_at(4, 7));
        assert_ne!(case_at(3, 7), case_at(3, 8));
        let b = base();
        assert_eq!(case_for(&b, 1, 15), case_for(&b, 1, 15));
    }

    /// The comparison with kicks: without a kick it is the exact sampled interval of
    /// `SampledBand::reach_interval`; with one, the worst-case sequences (slowest map plus every
    /// kick, fastest map minus every kick) reach the target inside the interval.
    #[test]
    fn reach_interval_with_kicks_holds_for_the_worst_sequences() {
        let p = TsmParams {
            alpha: 2.0,
            beta: 1.0,
            chi: 0.01,
            gamma: 1.7,
            alpha_t: 8.0,
            beta_t: 6.0,
            rho: 0.5,
            delta: 1.0,
        };
        let b = PerturbationBound {
            k_min: 0.9,
            k_max: 1.1,
            d_max: 3.0,
            terms: Vec::new(),
            states: Default::default(),
        };
        let band = SampledBand::new(&p, ReachingLaw::Saturated, &b).unwrap();
        let ts = 1e-3;
        let s0 = 6.0;
        let exact = band.reach_interval(s0, b.d_max);
        let none = reach_with_kicks(
            &p,
            ReachingLaw::Saturated,
            &b,
            band.target,
            s0,
            (0.0, 0.9),
            ts,
        );
        assert_eq!(none, exact);
        let (kick, q) = (200.0, 0.95);
        let (lo, hi) = reach_with_kicks(
            &p,
            ReachingLaw::Saturated,
            &b,
            band.target,
            s0,
            (kick, q),
            ts,
        );
        assert!(
            lo <= exact.0 && hi > exact.1 && hi.is_finite(),
            "{lo} {hi} {exact:?}"
        );
        // The real sampled map s ↦ s + T(k R(s) + d̄_k) with k in [k_min, k_max] and any
        // |d̄_k| ≤ d + p_k (extremes and pseudo-random mixtures) reaches inside [lo, hi].
        let mut seed = 7u64;
        for trial in 0..200 {
            let (mut x, mut pk, mut n) = (s0, kick, 0u64);
            while x.abs() > band.target && n < 100_000 {
                seed = splitmix64(seed);
                let u = unit(seed);
                let (k, w) = match trial {
                    0 => (0.9, 1.0),
                    1 => (1.1, -1.0),
                    _ => (0.9 + 0.2 * u, 2.0 * ((seed >> 7) & 1) as f64 - 1.0),
                };
                x += ts * (k * p.reaching_rate(x, ReachingLaw::Saturated) + w * (b.d_max + pk));
                pk *= q;
                n += 1;
            }
            let t = n as f64 * ts;
            assert!(
                t >= lo - 1e-12 && t <= hi + 1e-12,
                "trial {trial}: {t} not in [{lo}, {hi}]"
            );
        }
    }

    /// Generated cases: bitwise the same on one and two threads; some are covered and none of
    /// the covered ones violates a check.
    #[test]
    fn generated_cases_hold_and_do_not_depend_on_threads() {
        let b = base();
        let one = run_cases(&b, 48, 2022, 1).unwrap();
        let two = run_cases(&b, 48, 2022, 2).unwrap();
        assert_eq!(
            serde_json::to_string(&one).unwrap(),
            serde_json::to_string(&two).unwrap()
        );
        assert!(one.covered >= 2, "{one:?}");
        assert_eq!(one.violations, 0, "{:?}", one.first_violation);
    }

    /// The inner-loop check can fail: with the first command's error decaying at the linear
    /// lag's rate (what the runs refuted) the measured spring torque leaves the declared model.
    #[test]
    fn the_lag_only_kick_is_refuted_by_the_inner_loop_check() {
        let b = base();
        crate::mutation::set(crate::mutation::Mutant::FullJointLagOnlyKick);
        let s = run_cases(&b, 48, 2022, 2);
        crate::mutation::set(crate::mutation::Mutant::None);
        let s = s.unwrap();
        let inner = s
            .by_check
            .iter()
            .find(|(k, _)| *k == FullJointCheck::InnerLoopModel)
            .map_or(0, |x| x.1);
        assert!(inner >= 1, "{s:?}");
    }

    /// A deliberately wrong prediction (the bound d'_max + p_k halved) shows violations on
    /// covered cases (seed 2022: one perturbation-mapping violation among 7 covered cases; the
    /// band check alone would not catch it, its worst tightness there is 0.91).
    #[test]
    fn a_halved_bound_is_caught() {
        let b = base();
        crate::mutation::set(crate::mutation::Mutant::FullJointHalfBound);
        let s = run_cases(&b, 48, 2022, 2);
        crate::mutation::set(crate::mutation::Mutant::None);
        let s = s.unwrap();
        assert!(s.covered >= 2 && s.violations >= 1, "{s:?}");
    }
}
