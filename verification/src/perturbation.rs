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
//! **A priori** (known before the run): T, the inertia error |J − Ĵ| ≤ μĴ (so
//! k ∈ [1/(1+μ), 1/(1−μ)], ε̄ = μ/(1−μ), J_min = Ĵ(1−μ)), the damping error |b − b̂|, b_max,
//! the disturbance amplitude τ̄_d (plus the link friction level for the full plant) and the
//! reference bounds Ä_ref = max|θ̈_exp|, jerk = max|θ⃛_exp|.
//! **Measured from the trace**: Ė = max|ė|, Ë = max|ë|, Θ̇ = max|θ̇_l|, Θ̈ = max|θ̈_l|,
//! |ë*|max and, for the full plant, ē_τ = max|τ_k − τ*_k| (inner-loop torque error). These
//! state magnitudes are not known a priori (they depend on the initial error and on the run),
//! so the resulting d_max is an a-posteriori bound; the check that follows is still one that can
//! fail (the measured |s| must obey the comparison system driven by this bound).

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
    /// max |θ̈_exp|.
    pub ref_acc_max: f64,
    /// max |θ⃛_exp|.
    pub ref_jerk_max: f64,
}

/// Maxima measured from a trace.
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
}

/// The bound of the module docs.
pub fn bound(
    g: &SurfaceGains,
    ap: &AprioriBounds,
    m: &MeasuredMaxima,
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
        ("reference acceleration max", ap.ref_acc_max),
        ("reference jerk max", ap.ref_jerk_max),
        ("measured max |e_dot|", m.e_dot),
        ("measured max |e_ddot|", m.e_ddot),
        ("measured max |link velocity|", m.link_velocity),
        ("measured max |link acceleration|", m.link_acceleration),
        (
            "measured max |required error acceleration|",
            m.required_error_acc,
        ),
        ("measured max |torque error|", m.torque_error),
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
            "spring-torque tracking error (measured)",
            g_max * m.torque_error / j_min,
        ),
    ];
    let d_max = terms.iter().map(|(_, v)| v).sum();
    Ok(PerturbationBound {
        k_min,
        k_max,
        d_max,
        terms,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
            ref_acc_max: 0.0,
            ref_jerk_max: 0.0,
        }
    }

    #[test]
    fn nominal_plant_without_disturbance_leaves_only_sampling_terms() {
        let m = MeasuredMaxima {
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
        let m = MeasuredMaxima {
            e_dot: 0.5,
            e_ddot: 5.0,
            link_velocity: 1.0,
            link_acceleration: 5.0,
            required_error_acc: 5.0,
            torque_error: 0.0,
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

    #[test]
    fn invalid_bounds_are_refused() {
        let m = MeasuredMaxima::default();
        assert!(bound(&gains(), &ap(1.0, 0.0), &m).is_err());
        assert!(bound(&gains(), &ap(0.1, f64::NAN), &m).is_err());
        let mut m2 = m;
        m2.e_dot = -1.0;
        assert!(bound(&gains(), &ap(0.1, 0.0), &m2).is_err());
    }
}
