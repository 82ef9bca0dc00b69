//! The perturbation mapping of Eq. (24)–(34), derived again for the law we implement.
//!
//! # Setting
//! The corrected TSM outer law (`nsa_control::tsm`) commands, at sample k, the spring torque
//! τ*_k = Ĵ a_k + b̂ θ̇_k with a_k = θ̈_exp,k − ë*_k and
//! ë*_k = (R(s_k) − αė_k)/G_k, G = ∂s/∂ė = β + χγ|ė|^(γ−1), R(s) = −α̃s − β̃ψ(s) the reaching
//! law (Eq. (14)/(16)). The link (Eq. (26), single joint) obeys
//! J θ̈_l = τ_k(t) − b θ̇_l + τ_d(t), where τ_k(t) = τ*_k + e_τ(t) (e_τ: the spring-torque tracking
//! error of the inner loop; 0 in the reduced loop with an ideal spring) and τ_d lumps the
//! disturbance torque and whatever the model omits (link friction, for the full plant).
//!
//! # The mapping
//! With k = Ĵ/J = 1 + ε and Δ(t) = θ̈_l(t) − a_k, over one sample t ∈ [t_k, t_k + T):
//!
//! ṡ(t) = αė(t) + G(t) ë(t),  ë(t) = ë*_k + (θ̈_exp(t) − θ̈_exp,k) − Δ(t),
//! Δ(t) = ε a_k + [(b̂ − b)θ̇_k + b(θ̇_k − θ̇(t)) + e_τ(t) + τ_d(t)]/J.
//!
//! Substituting a_k = θ̈_exp,k − ë*_k and G(t)ë*_k = R(s_k) − αė_k + (G(t) − G_k)ë*_k gives
//!
//! ṡ(t) = k R(s_k) + d'(t), with
//! d'(t) = α(ė(t) − ė_k) − εαė_k + k(G(t) − G_k)ë*_k + G(t)(θ̈_exp(t) − θ̈_exp,k)
//!         − εG(t)θ̈_exp,k − G(t)[(b̂ − b)θ̇_k + b(θ̇_k − θ̇(t)) + e_τ(t) + τ_d(t)]/J.
//!
//! So the paper's "d = −(β + χγ|ė|^(γ−1))Δ" splits into a *multiplicative* part (the inertia
//! error scales the commanded reaching law by k, which only changes α̃, β̃ to kα̃, kβ̃) and an
//! additive residual d'. Over one sample s_{k+1} = s_k + T k R(s_k) + T d̄_k with d̄_k the mean of
//! d' — the sampled map analysed in [`crate::predictions`].
//!
//! # The bound
//! Using |ė(t) − ė_k| ≤ TË, |G(t) − G_k| ≤ χγ(TË)^(γ−1) (Hölder: ||x|^p − |y|^p| ≤ |x − y|^p for
//! 0 < p ≤ 1, here p = γ − 1), |θ̈_exp(t) − θ̈_exp,k| ≤ T·jerk, |θ̇(t) − θ̇_k| ≤ TΘ̈:
//!
//! |d'| ≤ αTË + ε̄αĖ + k_max χγ(TË)^(γ−1)|ë*|max + G_max(T·jerk + ε̄ Ä_ref)
//!        + G_max(|b̂ − b|Θ̇ + b_max TΘ̈ + ē_τ + τ̄_d)/J_min,  G_max = β + χγĖ^(γ−1).
//!
//! **Everything is a priori** (known before the run): T, the inertia error |J − Ĵ| ≤ μĴ (so
//! k ∈ [1/(1+μ), 1/(1−μ)], ε̄ = μ/(1−μ), J_min = Ĵ(1−μ)), the damping error |b − b̂|, b_max,
//! the disturbance amplitude τ̄_d (plus the link friction level for the full plant), the
//! reference bounds, the inner-loop lag and a declared torque-error floor. The state magnitudes
//! Ė, Ë, Θ̇, Θ̈, |ë*|max and ē_τ are not measured: [`state_bounds`] derives them from a bound
//! S on |s| (and |e(0)|) by the argument below, and `crate::reduced::predict` closes the loop
//! with a fixed point in S (S must be invariant under the d'_max it implies). No measured value
//! of the run enters a bound.
//!
//! # State bounds from |s| ≤ S (continuous time)
//! * |e| ≤ E = max(|e(0)|, S/α): where |e| > S/α, βė + χ sig(ė)^γ = s − αe has the sign of
//!   −e, so |e| does not grow.
//! * |ė| ≤ Ė, the root of βx + χx^γ = S + αE (the left side is increasing in |ė|).
//! * |ë*| ≤ (ψ̃(S) + αĖ)/β, ψ̃(S) = α̃S + β̃ψ(S) (G ≥ β).
//! * |θ̇| ≤ Θ̇ = Ė + max|θ̇_exp|; the commanded torque |τ*| ≤ U = Ĵ(Ä_ref + |ë*|max) + b̂Θ̇;
//!   |θ̈| ≤ Θ̈ = (U + b_max Θ̇ + τ̄_d + ē_τ)/J_min; |ë| ≤ Ë = Ä_ref + Θ̈.
//! * Command step per sample: |Δs| ≤ T(αĖ + G_max Ë), |Δė| ≤ TË, so (Hölder for
//!   |ė|^(γ−1) and, for the power law, 2^(1−ρ)|Δs|^ρ for sig(s)^ρ)
//!   |Δë*| ≤ ΔR/β + (ψ̃(S) + αĖ) χγ(TË)^(γ−1)/β² + αTË/β and
//!   |Δτ*| ≤ ΔU = Ĵ(T·jerk + |Δë*|) + b̂TΘ̈.
//! * Inner-loop lag τ̇_k = (τ*_k − τ_k)/T_lag (starting settled, τ_k(0) = τ*_0): the error
//!   ε_k = τ_k(t_k) − τ*_k obeys ε_{k+1} = qε_k + (τ*_k − τ*_{k+1}), q = e^(−T/T_lag), and
//!   within a sample |τ_k − τ*_k| decays, so ē_τ ≤ ΔU/(1 − q) + the declared floor.
//!
//! # The velocity estimator and the command noise (full plant)
//! The link encoder reads x̃_k = θ_k + ε_k with |ε_k| ≤ q (quantum plus the declared noise), the
//! estimator y_k = y_{k−1} + λ((x̃_k − x̃_{k−1})/T − y_{k−1}) starts at y_0 = 0 on a link at rest.
//! * Smooth part (ε = 0): the error r_k = y_k − θ̇_k obeys
//!   r_k = (1 − λ)r_{k−1} − (1 − λ)(θ̇_k − θ̇_{k−1}) + λ(v_k − θ̇_k), v_k the mean of θ̇ over the
//!   sample, so |r| ≤ ((1 − λ)TΘ̈ + λTΘ̈/2)/λ = TΘ̈(1/λ − 1/2).
//! * Quantisation part: y^q_k = Σ_j λ(1 − λ)^j (ε_{k−j} − ε_{k−j−1})/T; the weights of the ε's
//!   are λ, −λ²(1 − λ)^(j−1), …, −λ(1 − λ)^(k−1): zero sum, ℓ1 norm 2λ, so |y^q| ≤ 2λq/T
//!   (the worst case of one difference, 2q/T, is smoothed by the filter's gain λ).
//! * W = TΘ̈(1/λ − 1/2) + 2λq/T; per sample |r_k − r_{k−1}| ≤ λ|v_k − θ̇_{k−1}| + |Δθ̇| + λW
//!   + 2λq/T ≤ ΔW = 2TΘ̈ + 2λ(1 + λ)q/T.
//! * The command computed from the estimates differs from the true-state command by
//!   |n| ≤ δU. The lag acts on τ*_true + n: τ_k − τ*_true = [lag(τ*_true) − τ*_true] + lag(n),
//!   and a first-order lag (DC gain 1, positive impulse response) keeps |lag(n)| ≤ δU, so
//!   ē_τ = ΔU_true/(1 − q) + δU + floor + relative error × U: the noise is not accumulated
//!   by the lag (the measured command's step ΔU_true + 2δU is reported as `command_step`).

use serde::Serialize;

use crate::predictions::PredictionError;

/// Bounds known before the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AprioriBounds {
    /// Sample period T \[s\].
    pub ts: f64,
    /// Nominal link inertia Ĵ of the controller model.
    pub inertia_nominal: f64,
    /// μ: |J − Ĵ| ≤ μ Ĵ, 0 ≤ μ < 1.
    pub inertia_rel_error: f64,
    /// |b − b̂|.
    pub damping_abs_error: f64,
    /// Upper bound on the true link damping b.
    pub damping_max: f64,
    /// τ̄_d: amplitude bound of the disturbance torque (plus omitted friction).
    pub disturbance_max: f64,
    /// max |θ̇_exp| \[rad/s\].
    pub ref_vel_max: f64,
    /// max |θ̈_exp| \[rad/s²\].
    pub ref_acc_max: f64,
    /// max |θ⃛_exp| \[rad/s³\].
    pub ref_jerk_max: f64,
    /// First-order lag T_lag of the spring torque behind its command \[s\] (0: exact).
    pub torque_lag: f64,
    /// Declared state-independent bound on the spring-torque error |τ_k − τ*_k| \[N·m\]
    /// (0 in the reduced loop).
    pub torque_error_floor: f64,
    /// Declared relative error of the delivered torque (e.g. the spring curve's mismatch): adds
    /// this times the command bound U to ē_τ \[-\].
    pub torque_rel_error: f64,
    /// Link-encoder quantum plus the declared noise bound, q \[rad\] (0: exact state).
    pub encoder_quantum: f64,
    /// Smoothing λ = 1 − e^(−2πf_cT) of the velocity estimator (0: exact velocity).
    pub estimator_gain: f64,
}

/// Bounds on the state magnitudes over the whole run, derived a priori by [`state_bounds`]
/// (never measured).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct StateBounds {
    /// S ≥ sup |s| \[rad/s\].
    pub s: f64,
    /// E ≥ sup |e| \[rad\].
    pub e: f64,
    /// Ė ≥ sup |ė| \[rad/s\].
    pub e_dot: f64,
    /// Ë ≥ sup |ë| \[rad/s²\].
    pub e_ddot: f64,
    /// Θ̇ ≥ sup |θ̇_l| \[rad/s\].
    pub link_velocity: f64,
    /// Θ̈ ≥ sup |θ̈_l| \[rad/s²\].
    pub link_acceleration: f64,
    /// ≥ sup |ë*| \[rad/s²\].
    pub required_error_acc: f64,
    /// ē_τ ≥ sup |τ_k − τ*_k| \[N·m\].
    pub torque_error: f64,
    /// ΔU ≥ sup |τ*_{k+1} − τ*_k| \[N·m\].
    pub command_step: f64,
    /// W ≥ sup |ė_est − ė| (velocity estimation) \[rad/s\].
    pub velocity_error: f64,
    /// W_s ≥ sup |s_ctrl − s| (the controller's s from quantised e and estimated ė) \[rad/s\].
    pub surface_error: f64,
    /// ≥ sup |Δ(s_ctrl − s)|/T: what measuring s adds to the measured d̄ \[rad/s²\].
    pub measurement_rate: f64,
}

/// The reaching law R(s) = −(α̃s + β̃ψ(s)) as far as the state bounds need it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReachingShape {
    /// ψ = sat(s/δ).
    Saturated { a: f64, b: f64, delta: f64 },
    /// ψ = sig(s)^ρ.
    Power { a: f64, b: f64, rho: f64 },
}

impl ReachingShape {
    /// The reaching law of `p` with ψ = `psi`, its gains α̃, β̃ scaled by `k` (the inertia
    /// error's factor k = Ĵ/J; 1 for the commanded law).
    pub fn scaled(
        p: &nsa_control::tsm::TsmParams,
        psi: nsa_control::tsm::ReachingLaw,
        k: f64,
    ) -> Self {
        match psi {
            nsa_control::tsm::ReachingLaw::Saturated => ReachingShape::Saturated {
                a: p.alpha_t * k,
                b: p.beta_t * k,
                delta: p.delta,
            },
            nsa_control::tsm::ReachingLaw::Power => ReachingShape::Power {
                a: p.alpha_t * k,
                b: p.beta_t * k,
                rho: p.rho,
            },
        }
    }

    /// ψ̃(x) = α̃x + β̃ψ(x) for x ≥ 0: the largest |R| on |s| ≤ x.
    pub fn sup(&self, x: f64) -> f64 {
        match *self {
            ReachingShape::Saturated { a, b, delta } => a * x + b * (x / delta).min(1.0),
            ReachingShape::Power { a, b, rho } => a * x + b * x.powf(rho),
        }
    }

    /// The largest |R(s₁) − R(s₂)| with |s₁ − s₂| ≤ ds.
    pub fn increment(&self, ds: f64) -> f64 {
        match *self {
            ReachingShape::Saturated { a, b, delta } => (a + b / delta) * ds,
            ReachingShape::Power { a, b, rho } => a * ds + b * 2f64.powf(1.0 - rho) * ds.powf(rho),
        }
    }
}

/// The state bounds of the module docs for |s| ≤ `s_sup` everywhere, |e(0)| ≤ `e0`, and a
/// spring-torque error already known to be at most `torque_error` (the caller iterates this
/// to a fixed point, see `crate::reduced::predict`). Returns the bounds with the new ē_τ.
pub fn state_bounds(
    g: &SurfaceGains,
    law: &ReachingShape,
    ap: &AprioriBounds,
    s_sup: f64,
    e0: f64,
    torque_error: f64,
) -> StateBounds {
    let t = ap.ts;
    let mu = ap.inertia_rel_error;
    let j_min = ap.inertia_nominal * (1.0 - mu);
    let b_nom = (ap.damping_max - ap.damping_abs_error).max(0.0);
    let e = e0.abs().max(s_sup / g.alpha);
    let rhs = s_sup + g.alpha * e;
    // Root of βx + χx^γ = rhs by bisection on [0, rhs/β].
    let (mut lo, mut hi) = (0.0f64, rhs / g.beta);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if g.beta * m + g.chi * m.powf(g.gamma) > rhs {
            hi = m;
        } else {
            lo = m;
        }
    }
    let e_dot = hi;
    let r_sup = law.sup(s_sup);
    let edd_star = (r_sup + g.alpha * e_dot) / g.beta;
    let qd = e_dot + ap.ref_vel_max;
    let u = ap.inertia_nominal * (ap.ref_acc_max + edd_star) + b_nom * qd;
    let qdd = (u + ap.damping_max * qd + ap.disturbance_max + torque_error) / j_min;
    let e_ddot = ap.ref_acc_max + qdd;
    let g_max = g.beta + g.chi * g.gamma * e_dot.powf(g.gamma - 1.0);
    let ds = t * (g.alpha * e_dot + g_max * e_ddot);
    let de = t * e_ddot;
    let d_edd_star = law.increment(ds) / g.beta
        + (r_sup + g.alpha * e_dot) * g.chi * g.gamma * de.powf(g.gamma - 1.0) / (g.beta * g.beta)
        + g.alpha * de / g.beta;
    // Measurement (module docs, "The velocity estimator"): the filter of the exact differences
    // keeps |y − θ̇| ≤ TΘ̈(1/λ − 1/2); the filter of the quantisation error's differences has
    // zero-sum weights of ℓ1 norm 2λ, so it adds at most 2λq/T. Per sample the error changes
    // by at most 2TΘ̈ + 2λ(1 + λ)q/T.
    let q = ap.encoder_quantum;
    let (w, dw) = if ap.estimator_gain > 0.0 {
        let lam = ap.estimator_gain;
        (
            t * qdd * (1.0 / lam - 0.5) + 2.0 * lam * q / t,
            2.0 * t * qdd + 2.0 * lam * (1.0 + lam) * q / t,
        )
    } else {
        (0.0, 0.0)
    };
    let g_w = g.beta + g.chi * g.gamma * (e_dot + w).powf(g.gamma - 1.0);
    let w_s = g.alpha * q + g_w * w;
    // The command computed from the estimates differs from the one of the true state by
    // at most δU (same Lipschitz/Hölder argument as for Δë*).
    let d_cmd = if w > 0.0 || q > 0.0 {
        let de_star = law.increment(w_s) / g.beta
            + (r_sup + g.alpha * e_dot) * g.chi * g.gamma * w.powf(g.gamma - 1.0)
                / (g.beta * g.beta)
            + g.alpha * w / g.beta;
        ap.inertia_nominal * de_star + b_nom * w
    } else {
        0.0
    };
    // The command step of the true state; the measured command's step adds 2δU.
    let du_true = ap.inertia_nominal * (t * ap.ref_jerk_max + d_edd_star) + b_nom * t * qdd;
    let du = du_true + 2.0 * d_cmd;
    // The lag acts on τ*_true + n with |n| ≤ δU: the error to τ*_true is
    // [lag(τ*_true) − τ*_true] + lag(n), and a lag of DC gain 1 keeps |lag(n)| ≤ δU, so only
    // the true command's steps accumulate (module docs).
    let lag = if ap.torque_lag > 0.0 {
        du_true / (1.0 - (-t / ap.torque_lag).exp())
    } else {
        0.0
    };
    StateBounds {
        s: s_sup,
        e,
        e_dot,
        e_ddot,
        link_velocity: qd,
        link_acceleration: qdd,
        required_error_acc: edd_star,
        torque_error: lag + ap.torque_error_floor + ap.torque_rel_error * u + d_cmd,
        command_step: du,
        velocity_error: w,
        surface_error: w_s,
        // Per sample: α·2q from e, G_W·ΔW from ė, and the change of the secant slope of
        // βx + χ sig(x)^γ along the sample (Hölder, |Δė| + ΔW) times W.
        measurement_rate: (2.0 * g.alpha * q
            + g_w * dw
            + g.chi * g.gamma * (de + dw).powf(g.gamma - 1.0) * w)
            / t,
    }
}

/// Maxima measured from a trace: reported beside the [`StateBounds`] (their tightness), never
/// used in a bound.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct MeasuredMaxima {
    /// Ė = max |ė|.
    pub e_dot: f64,
    /// Ë = max |ë|.
    pub e_ddot: f64,
    /// Θ̇ = max |θ̇_l|.
    pub link_velocity: f64,
    /// Θ̈ = max |θ̈_l|.
    pub link_acceleration: f64,
    /// max |ë*|.
    pub required_error_acc: f64,
    /// ē_τ = max |τ_k − τ*_k| (0 for an ideal spring).
    pub torque_error: f64,
}

impl MeasuredMaxima {
    /// Elementwise maximum.
    pub fn merge(&mut self, o: &MeasuredMaxima) {
        self.e_dot = self.e_dot.max(o.e_dot);
        self.e_ddot = self.e_ddot.max(o.e_ddot);
        self.link_velocity = self.link_velocity.max(o.link_velocity);
        self.link_acceleration = self.link_acceleration.max(o.link_acceleration);
        self.required_error_acc = self.required_error_acc.max(o.required_error_acc);
        self.torque_error = self.torque_error.max(o.torque_error);
    }
}

/// Surface parameters the mapping needs (α, β, χ, γ of Eq. (13)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SurfaceGains {
    pub alpha: f64,
    pub beta: f64,
    pub chi: f64,
    pub gamma: f64,
}

/// The result: the gain interval of the commanded reaching law and the residual bound.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PerturbationBound {
    /// k_min = 1/(1+μ).
    pub k_min: f64,
    /// k_max = 1/(1−μ).
    pub k_max: f64,
    /// d'_max: the sum of [`Self::terms`].
    pub d_max: f64,
    /// Each term of the bound, named (for the report).
    pub terms: Vec<(&'static str, f64)>,
    /// The a-priori state bounds the terms were computed from.
    pub states: StateBounds,
}

/// The bound of the module docs.
pub fn bound(
    g: &SurfaceGains,
    ap: &AprioriBounds,
    m: &StateBounds,
) -> Result<PerturbationBound, PredictionError> {
    let mu = ap.inertia_rel_error;
    if !(mu.is_finite() && (0.0..1.0).contains(&mu)) {
        return Err(PredictionError::OutOfRange {
            name: "inertia relative error mu",
            value: mu,
            range: "[0, 1)",
        });
    }
    for (name, v) in [
        ("sample period", ap.ts),
        ("nominal inertia", ap.inertia_nominal),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(PredictionError::NotPositive { name, value: v });
        }
    }
    for (name, v) in [
        ("damping error", ap.damping_abs_error),
        ("damping max", ap.damping_max),
        ("disturbance max", ap.disturbance_max),
        ("reference velocity max", ap.ref_vel_max),
        ("reference acceleration max", ap.ref_acc_max),
        ("reference jerk max", ap.ref_jerk_max),
        ("torque lag", ap.torque_lag),
        ("torque error floor", ap.torque_error_floor),
        ("torque relative error", ap.torque_rel_error),
        ("encoder quantum", ap.encoder_quantum),
        ("estimator gain", ap.estimator_gain),
        ("bound on the measurement rate", m.measurement_rate),
        ("bound on |e_dot|", m.e_dot),
        ("bound on |e_ddot|", m.e_ddot),
        ("bound on |link velocity|", m.link_velocity),
        ("bound on |link acceleration|", m.link_acceleration),
        (
            "bound on |required error acceleration|",
            m.required_error_acc,
        ),
        ("bound on |torque error|", m.torque_error),
    ] {
        if !v.is_finite() || v < 0.0 {
            return Err(PredictionError::OutOfRange {
                name,
                value: v,
                range: "[0, inf) (finite)",
            });
        }
    }
    let t = ap.ts;
    let k_min = 1.0 / (1.0 + mu);
    let k_max = 1.0 / (1.0 - mu);
    let eps = mu / (1.0 - mu);
    let j_min = ap.inertia_nominal * (1.0 - mu);
    let g_max = g.beta + g.chi * g.gamma * m.e_dot.powf(g.gamma - 1.0);
    let terms = vec![
        ("intersample change of alpha*e_dot", g.alpha * t * m.e_ddot),
        ("inertia error x alpha*e_dot", eps * g.alpha * m.e_dot),
        (
            "intersample change of the surface gain",
            k_max * g.chi * g.gamma * (t * m.e_ddot).powf(g.gamma - 1.0) * m.required_error_acc,
        ),
        (
            "intersample change of the reference acceleration",
            g_max * t * ap.ref_jerk_max,
        ),
        (
            "inertia error x reference acceleration",
            g_max * eps * ap.ref_acc_max,
        ),
        (
            "damping error x link velocity",
            g_max * ap.damping_abs_error * m.link_velocity / j_min,
        ),
        (
            "intersample change of the damping torque",
            g_max * ap.damping_max * t * m.link_acceleration / j_min,
        ),
        (
            "disturbance torque (and omitted friction)",
            g_max * ap.disturbance_max / j_min,
        ),
        (
            "spring-torque tracking error (inner-loop lag, declared floor, estimation)",
            g_max * m.torque_error / j_min,
        ),
        (
            "measuring s (encoder quantum, velocity estimation)",
            m.measurement_rate,
        ),
    ];
    let d_max = terms.iter().map(|(_, v)| v).sum();
    Ok(PerturbationBound {
        k_min,
        k_max,
        d_max,
        terms,
        states: *m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `state_bounds` at a point where every step is computed by hand (the mutation
    /// benchmark's missed `*` → `+` / `/` in the Hölder and estimator terms).
    #[test]
    fn state_bounds_match_hand_values() {
        let g = SurfaceGains {
            alpha: 2.0,
            beta: 1.0,
            chi: 1.0,
            gamma: 1.5,
        };
        let law = ReachingShape::Saturated {
            a: 1.0,
            b: 1.0,
            delta: 1.0,
        };
        let mut a = AprioriBounds {
            ts: 0.01,
            inertia_nominal: 1.0,
            inertia_rel_error: 0.0,
            damping_abs_error: 0.0,
            damping_max: 1.0,
            disturbance_max: 1.0,
            ref_vel_max: 0.0,
            ref_acc_max: 0.0,
            ref_jerk_max: 0.0,
            torque_lag: 0.0,
            torque_error_floor: 0.0,
            torque_rel_error: 0.0,
            encoder_quantum: 0.0,
            estimator_gain: 0.0,
        };
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1.0);
        // S = 1: E = S/alpha = 0.5, Edot = root of x + x^1.5 = 2, i.e. 1; sup R = 2,
        // edd* = (2 + 2)/1 = 4, U = 4 + 1 = 5, qdd = (5 + 1 + 1)/1 = 7; dS = T(2 + 2.5 * 7),
        // dE = 7T, d edd* = 2 dS + 4 * 1.5 * dE^0.5 + 2 dE, dU = d edd* + T * 7.
        let st = state_bounds(&g, &law, &a, 1.0, 0.0, 0.0);
        assert!(close(st.e, 0.5) && close(st.e_dot, 1.0), "{st:?}");
        assert!(close(st.required_error_acc, 4.0) && close(st.link_acceleration, 7.0));
        let (t, ds): (f64, f64) = (0.01, 0.01 * (2.0 + 2.5 * 7.0));
        let de = 7.0 * t;
        let d_edd = 2.0 * ds + 6.0 * de.sqrt() + 2.0 * de;
        assert!(close(st.command_step, d_edd + t * 7.0), "{st:?}");
        assert_eq!((st.velocity_error, st.torque_error), (0.0, 0.0));
        // The estimator (Theta_dd = 7 here): W = T Theta_dd (1/lambda - 1/2) + 2 lambda q/T,
        // dW = 2 T Theta_dd + 2 lambda (1 + lambda) q/T, G_W = 1 + 1.5 (1 + W)^0.5,
        // W_s = 2q + G_W W, dU_cmd = (2 W_s + 4 * 1.5 W^0.5 + 2 W) + W, and the measuring rate
        // (2 alpha q + G_W dW + chi gamma (dE + dW)^0.5 W)/T.
        a.estimator_gain = 0.5;
        a.encoder_quantum = 0.001;
        let st = state_bounds(&g, &law, &a, 1.0, 0.0, 0.0);
        let w = t * 7.0 * (1.0 / 0.5 - 0.5) + 2.0 * 0.5 * 0.001 / t;
        let dw = 2.0 * t * 7.0 + 2.0 * 0.5 * 1.5 * 0.001 / t;
        let g_w = 1.0 + 1.5 * (1.0 + w).sqrt();
        let w_s = 2.0 * 0.001 + g_w * w;
        let d_cmd = 2.0 * w_s + 6.0 * w.sqrt() + 2.0 * w + w;
        assert!(
            close(st.velocity_error, w) && close(st.surface_error, w_s),
            "{st:?}"
        );
        assert!(close(st.torque_error, d_cmd), "{st:?}");
        assert!(close(st.command_step, d_edd + t * 7.0 + 2.0 * d_cmd));
        assert!(close(
            st.measurement_rate,
            (2.0 * 2.0 * 0.001 + g_w * dw + 1.5 * (de + dw).sqrt() * w) / t
        ));
        // With a lag only the true command's steps accumulate; the noise adds dU_cmd once.
        a.torque_lag = 0.02;
        let st = state_bounds(&g, &law, &a, 1.0, 0.0, 0.0);
        let ql = (-0.5f64).exp();
        assert!(
            close(st.torque_error, (d_edd + t * 7.0) / (1.0 - ql) + d_cmd),
            "{st:?}"
        );
    }

    /// The estimator bounds hold on the estimator itself: the real
    /// `nsa_control::estimator` on a quantised (floor, plus a bounded dither) reading of a
    /// motion with |θ̈| ≤ Θ̈, starting at rest, never errs by more than W nor changes its error
    /// by more than ΔW per sample, and W is not loose by more than 5× (measured/bound: 0.25 for
    /// quantisation alone with this dither, 0.68 / 0.94 / 0.98 with the motions; the former
    /// 2q/T would give 0.04 for quantisation alone and fail here).
    #[test]
    fn estimator_bound_holds_on_the_real_filter() {
        use nsa_control::estimator::{smoothing, VelocityEstimator};
        let (t, res) = (1e-3, std::f64::consts::TAU / 131072.0);
        let q = 2.0 * res;
        let lam = smoothing(25.0, t);
        for (acc, w) in [(0.0, 0.0), (5.0, 3.0), (50.0, 1.0), (200.0, 7.0)] {
            let a = AprioriBounds {
                ts: t,
                inertia_nominal: 1.0,
                inertia_rel_error: 0.0,
                damping_abs_error: 0.0,
                damping_max: 0.0,
                disturbance_max: 0.0,
                ref_vel_max: 0.0,
                ref_acc_max: 0.0,
                ref_jerk_max: 0.0,
                torque_lag: 0.0,
                torque_error_floor: 0.0,
                torque_rel_error: 0.0,
                encoder_quantum: q,
                estimator_gain: lam,
            };
            let g = SurfaceGains {
                alpha: 1.0,
                beta: 1.0,
                chi: 0.0,
                gamma: 1.5,
            };
            let law = ReachingShape::Saturated {
                a: 0.0,
                b: 0.0,
                delta: 1.0,
            };
            // State bounds whose Theta_dd is `acc`: the disturbance alone drives it.
            let a = AprioriBounds {
                disturbance_max: acc,
                ..a
            };
            let st = state_bounds(&g, &law, &a, 0.0, 0.0, 0.0);
            assert!((st.link_acceleration - acc).abs() < 1e-12, "{st:?}");
            // θ(t) = (acc/w²)(1 − cos wt): at rest at 0, |θ̈| ≤ acc; worst-case quantisation:
            // floor plus a dither alternating between 0 and +1 count (|ε| ≤ 2 counts = q).
            let theta = |x: f64| {
                if w > 0.0 {
                    acc / (w * w) * (1.0 - (w * x).cos())
                } else {
                    0.0
                }
            };
            let theta_dot = |x: f64| {
                if w > 0.0 {
                    acc / w * (w * x).sin()
                } else {
                    0.0
                }
            };
            let (mut est, mut worst, mut worst_step, mut prev) =
                (VelocityEstimator::default(), 0.0f64, 0.0f64, 0.0f64);
            for k in 0..20_000 {
                let x = k as f64 * t;
                let dither = if (k / 3) % 2 == 0 { 0.0 } else { 1.0 };
                let read = res * (theta(x) / res + dither).floor();
                est = est.update(read, t, lam);
                let err = est.vel - theta_dot(x);
                worst = worst.max(err.abs());
                if k > 0 {
                    worst_step = worst_step.max((err - prev).abs());
                }
                prev = err;
            }
            assert!(
                worst <= st.velocity_error,
                "{worst} > {}",
                st.velocity_error
            );
            assert!(worst_step <= 2.0 * t * acc + 2.0 * lam * (1.0 + lam) * q / t);
            assert!(
                worst >= 0.2 * st.velocity_error,
                "{worst} vs {}",
                st.velocity_error
            );
        }
    }

    fn gains() -> SurfaceGains {
        SurfaceGains {
            alpha: 10.0,
            beta: 1.0,
            chi: 0.2,
            gamma: 1.5,
        }
    }

    fn ap(mu: f64, dist: f64) -> AprioriBounds {
        AprioriBounds {
            ts: 1e-3,
            inertia_nominal: 0.05,
            inertia_rel_error: mu,
            damping_abs_error: 0.0,
            damping_max: 0.02,
            disturbance_max: dist,
            ref_vel_max: 0.0,
            ref_acc_max: 0.0,
            ref_jerk_max: 0.0,
            torque_lag: 0.0,
            torque_error_floor: 0.0,
            torque_rel_error: 0.0,
            encoder_quantum: 0.0,
            estimator_gain: 0.0,
        }
    }

    #[test]
    fn nominal_plant_without_disturbance_leaves_only_sampling_terms() {
        let m = StateBounds {
            e_dot: 1.0,
            e_ddot: 10.0,
            ..Default::default()
        };
        let b = bound(&gains(), &ap(0.0, 0.0), &m).unwrap();
        assert_eq!((b.k_min, b.k_max), (1.0, 1.0));
        // Only αTË survives: 10 · 1e-3 · 10.
        assert!((b.d_max - 0.1).abs() < 1e-12, "{:?}", b.terms);
    }

    #[test]
    fn bound_grows_with_every_a_priori_error() {
        let m = StateBounds {
            e_dot: 0.5,
            e_ddot: 5.0,
            link_velocity: 1.0,
            link_acceleration: 5.0,
            required_error_acc: 5.0,
            ..Default::default()
        };
        let base = bound(&gains(), &ap(0.1, 0.01), &m).unwrap().d_max;
        assert!(bound(&gains(), &ap(0.2, 0.01), &m).unwrap().d_max > base);
        assert!(bound(&gains(), &ap(0.1, 0.02), &m).unwrap().d_max > base);
        let mut m2 = m;
        m2.torque_error = 0.01;
        assert!(bound(&gains(), &ap(0.1, 0.01), &m2).unwrap().d_max > base);
        // The disturbance term is exactly G_max τ̄_d / J_min.
        let g_max = 1.0 + 0.2 * 1.5 * 0.5f64.sqrt();
        let diff = bound(&gains(), &ap(0.1, 0.02), &m).unwrap().d_max - base;
        assert!((diff - g_max * 0.01 / (0.05 * 0.9)).abs() < 1e-12);
    }

    /// The state bounds follow from |s| ≤ S alone: |e| ≤ max(|e0|, S/α), and Ė solves
    /// βx + χx^γ = S + αE; a lag raises the torque-error bound, the declared floor adds to it.
    #[test]
    fn state_bounds_follow_from_the_surface_bound() {
        let law = ReachingShape::Saturated {
            a: 5.0,
            b: 1.0,
            delta: 0.02,
        };
        let a = ap(0.0, 0.0);
        let sb = state_bounds(&gains(), &law, &a, 1.0, 0.05, 0.0);
        assert_eq!(sb.e, 0.1);
        let lhs = 1.0 * sb.e_dot + 0.2 * sb.e_dot.powf(1.5);
        assert!((lhs - 2.0).abs() < 1e-9, "{lhs}");
        assert_eq!(sb.torque_error, 0.0);
        assert!((sb.required_error_acc - (5.0 + 1.0 + 10.0 * sb.e_dot)).abs() < 1e-12);
        let lagged = state_bounds(
            &gains(),
            &law,
            &AprioriBounds {
                torque_lag: 5e-4,
                torque_error_floor: 0.01,
                ..a
            },
            1.0,
            0.05,
            0.0,
        );
        let q = (-1e-3f64 / 5e-4).exp();
        assert!((lagged.torque_error - (sb.command_step / (1.0 - q) + 0.01)).abs() < 1e-12);
    }

    #[test]
    fn invalid_bounds_are_refused() {
        let m = StateBounds::default();
        assert!(bound(&gains(), &ap(1.0, 0.0), &m).is_err());
        assert!(bound(&gains(), &ap(0.1, f64::NAN), &m).is_err());
        let mut m2 = m;
        m2.e_dot = -1.0;
        assert!(bound(&gains(), &ap(0.1, 0.0), &m2).is_err());
    }

    /// Every term of `bound` (Eq. (34) re-derived, module docs) at a point computed by hand, with
    /// no factor equal to 1 (μ = 0.2: k_max = 1.25, ε̄ = 0.25, J_min = 3.2; G_max = 1 + 2·1.5·√4
    /// = 7; TË = 0.25), and the refusal of a zero sample period or inertia.
    #[test]
    fn bound_terms_match_hand_values() {
        let g = SurfaceGains {
            alpha: 2.0,
            beta: 1.0,
            chi: 2.0,
            gamma: 1.5,
        };
        let a = AprioriBounds {
            ts: 0.01,
            inertia_nominal: 4.0,
            inertia_rel_error: 0.2,
            damping_abs_error: 0.5,
            damping_max: 3.0,
            disturbance_max: 4.0,
            ref_vel_max: 1.0,
            ref_acc_max: 5.0,
            ref_jerk_max: 6.0,
            torque_lag: 0.0,
            torque_error_floor: 0.0,
            torque_rel_error: 0.0,
            encoder_quantum: 0.0,
            estimator_gain: 0.0,
        };
        let m = StateBounds {
            e_dot: 4.0,
            e_ddot: 25.0,
            link_velocity: 7.0,
            link_acceleration: 100.0,
            required_error_acc: 8.0,
            torque_error: 9.0,
            measurement_rate: 11.0,
            ..Default::default()
        };
        let b = bound(&g, &a, &m).unwrap();
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1.0);
        assert!(close(b.k_min, 1.0 / 1.2) && close(b.k_max, 1.25), "{b:?}");
        // αTË, ε̄αĖ, k_max χγ (TË)^(γ−1) |ë*|, G T jerk, G ε̄ Ä, G |Δb| Θ̇/J, G b T Θ̈/J, G τ̄/J,
        // G ē_τ/J, measurement rate.
        let want = [
            0.5, 2.0, 15.0, 0.42, 8.75, 7.65625, 6.5625, 8.75, 19.6875, 11.0,
        ];
        assert_eq!(b.terms.len(), want.len());
        for ((name, v), w) in b.terms.iter().zip(want) {
            assert!(close(*v, w), "{name}: {v} vs {w}");
        }
        assert!(close(b.d_max, 80.32625), "{}", b.d_max);
        assert_eq!(b.states, m);
        for (what, bad) in [
            ("sample period", AprioriBounds { ts: 0.0, ..a }),
            (
                "nominal inertia",
                AprioriBounds {
                    inertia_nominal: 0.0,
                    ..a
                },
            ),
        ] {
            assert!(
                matches!(
                    bound(&g, &bad, &m),
                    Err(PredictionError::NotPositive { name, .. }) if name == what
                ),
                "{what}"
            );
        }
        assert!(bound(
            &g,
            &AprioriBounds {
                inertia_rel_error: -0.1,
                ..a
            },
            &m
        )
        .is_err());
        // A zero entry is allowed, a negative one named.
        assert!(bound(
            &g,
            &AprioriBounds {
                damping_abs_error: 0.0,
                ..a
            },
            &m
        )
        .is_ok());
        assert!(matches!(
            bound(
                &g,
                &AprioriBounds {
                    ref_jerk_max: -1.0,
                    ..a
                },
                &m
            ),
            Err(PredictionError::OutOfRange {
                name: "reference jerk max",
                ..
            })
        ));
    }

    /// The reaching-law shapes' sup and increment against hand values, the maxima's merge, and
    /// `state_bounds` with every a priori input non-zero (reference bounds, damping error,
    /// inertia error, torque-error input and relative error) computed step by step by hand.
    #[test]
    fn shapes_merge_and_full_state_bounds_match_hand_values() {
        let sat = ReachingShape::Saturated {
            a: 2.0,
            b: 3.0,
            delta: 0.5,
        };
        assert_eq!(sat.sup(0.25), 0.5 + 1.5);
        assert_eq!(sat.sup(1.0), 2.0 + 3.0);
        assert_eq!(sat.increment(0.125), (2.0 + 6.0) * 0.125);
        let pow = ReachingShape::Power {
            a: 2.0,
            b: 3.0,
            rho: 0.5,
        };
        assert_eq!(pow.sup(4.0), 8.0 + 6.0);
        assert!((pow.increment(4.0) - (8.0 + 6.0 * 2f64.sqrt())).abs() < 1e-14);

        let mut mm = MeasuredMaxima {
            e_dot: 1.0,
            e_ddot: 5.0,
            link_velocity: 1.0,
            link_acceleration: 5.0,
            required_error_acc: 1.0,
            torque_error: 5.0,
        };
        mm.merge(&MeasuredMaxima {
            e_dot: 2.0,
            e_ddot: 3.0,
            link_velocity: 2.0,
            link_acceleration: 3.0,
            required_error_acc: 2.0,
            torque_error: 3.0,
        });
        assert_eq!(
            mm,
            MeasuredMaxima {
                e_dot: 2.0,
                e_ddot: 5.0,
                link_velocity: 2.0,
                link_acceleration: 5.0,
                required_error_acc: 2.0,
                torque_error: 5.0,
            }
        );

        let g = SurfaceGains {
            alpha: 2.0,
            beta: 1.0,
            chi: 1.0,
            gamma: 1.5,
        };
        let law = ReachingShape::Saturated {
            a: 1.0,
            b: 1.0,
            delta: 1.0,
        };
        let a = AprioriBounds {
            ts: 0.01,
            inertia_nominal: 1.0,
            inertia_rel_error: 0.5,
            damping_abs_error: 0.5,
            damping_max: 1.0,
            disturbance_max: 1.0,
            ref_vel_max: 0.5,
            ref_acc_max: 1.0,
            ref_jerk_max: 2.0,
            torque_lag: 0.0,
            torque_error_floor: 0.0,
            torque_rel_error: 0.1,
            encoder_quantum: 0.0,
            estimator_gain: 0.0,
        };
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1.0);
        // S = 1, e0 = 0.3 < S/α: E = 0.5, Ė = 1 (x + x^1.5 = 2), sup R = 2, ë* = 4;
        // Θ̇ = 1 + 0.5; b̂ = 1 − 0.5; U = 1·(1 + 4) + 0.5·1.5 = 5.75; J_min = 0.5;
        // Θ̈ = (5.75 + 1·1.5 + 1 + ē_τ = 1)/0.5 = 18.5; Ë = 1 + 18.5; G_max = 2.5;
        // ΔS = T(2 + 2.5·19.5), ΔE = 19.5 T, Δë* = 2ΔS + 4·1.5·ΔE^0.5 + 2ΔE,
        // ΔU = T·2 + Δë* + 0.5·T·18.5; torque error = 0.1·U.
        let st = state_bounds(&g, &law, &a, 1.0, 0.3, 1.0);
        let t: f64 = 0.01;
        let (ds, de) = (t * (2.0 + 2.5 * 19.5), t * 19.5);
        let d_edd = 2.0 * ds + 6.0 * de.sqrt() + 2.0 * de;
        assert!(close(st.e, 0.5) && close(st.e_dot, 1.0), "{st:?}");
        assert!(close(st.required_error_acc, 4.0), "{st:?}");
        assert!(close(st.link_velocity, 1.5) && close(st.link_acceleration, 18.5));
        assert!(close(st.e_ddot, 19.5), "{st:?}");
        assert!(
            close(st.command_step, t * 2.0 + d_edd + 0.5 * t * 18.5),
            "{st:?}"
        );
        assert!(close(st.torque_error, 0.575), "{st:?}");
        assert_eq!(st.s, 1.0);
        // |e(0)| above S/α: E = |e(0)|.
        assert_eq!(state_bounds(&g, &law, &a, 1.0, -0.7, 1.0).e, 0.7);
        // β < 1: the root of 0.5x + x^1.5 = S + αE = 0.75 + 0.75 is 1, inside [0, rhs/β] = [0, 3]
        // (a bracket rhs·β = 0.75 would miss it).
        let g = SurfaceGains {
            alpha: 1.0,
            beta: 0.5,
            chi: 1.0,
            gamma: 1.5,
        };
        let st = state_bounds(&g, &law, &a, 0.75, 0.0, 1.0);
        assert!(close(st.e_dot, 1.0), "{st:?}");
        // With the estimator (β = 0.5, so no division by β is hidden): sup R = 1.5,
        // ë* = (1.5 + 1)/0.5 = 5, U = 6 + 0.75, Θ̈ = (6.75 + 1.5 + 1 + 1)/0.5 = 20.5, Ë = 21.5;
        // W = TΘ̈(1/λ − 1/2) + 2λq/T (module docs, "The velocity estimator"),
        // G_W = β + χγ(Ė + W)^0.5, W_s = αq + G_W W,
        // δë* = 2 W_s/β + (sup R + αĖ) χγ W^0.5/β² + αW/β, δU = Ĵ δë* + b̂ W.
        let a = AprioriBounds {
            estimator_gain: 0.5,
            encoder_quantum: 0.001,
            ..a
        };
        let st = state_bounds(&g, &law, &a, 0.75, 0.0, 1.0);
        let w = t * 20.5 * (1.0 / 0.5 - 0.5) + 2.0 * 0.5 * 0.001 / t;
        let g_w = 0.5 + 1.5 * (1.0 + w).sqrt();
        let w_s = 0.001 + g_w * w;
        let de_star = 2.0 * w_s / 0.5 + 2.5 * 1.5 * w.sqrt() / 0.25 + w / 0.5;
        let d_cmd = de_star + 0.5 * w;
        assert!(
            close(st.velocity_error, w) && close(st.surface_error, w_s),
            "{st:?}"
        );
        assert!(close(st.torque_error, 0.1 * 6.75 + d_cmd), "{st:?}");
    }
}
