//! Closed-form predictions of the paper's Lyapunov analysis (§4, Eq. (17)–(34)), derived again
//! here, with the conditions each one needs checked before it is used.
//!
//! Notation: `a` = α̃, `b` = β̃, `rho` = ρ of the reaching law Eq. (14),
//! ṡ = −α̃ s − β̃ sig(s)^ρ with sig(s)^ρ = |s|^ρ sgn(s).
//!
//! # Where the paper is wrong, and what we use instead
//! * Eq. (14) reaches s = 0 in finite time only for 0 < ρ < 1 (the paper only asks ρ > 0; for
//!   ρ ≥ 1 the solution decays exponentially and never reaches 0).
//! * Eq. (21): sig(s)^ρ·s = |s|^(1+ρ) = (2V)^((1+ρ)/2), so the constant on V^((1+ρ)/2) is
//!   2^((1+ρ)/2) β̃, not 2β̃. With the correct constant the lemma (Eq. (17)–(18)) gives exactly
//!   the reaching time of [`PowerLaw::reaching_time`].
//! * Eq. (23) swaps α̃ and β̃ (the lemma's α1 multiplies V, α2 multiplies V^((1+ρ)/2)).
//!   [`PowerLaw::paper_eq23_time`] evaluates the formula as printed so the verification can show, on
//!   simulation, that it is violated.
//! * On s = 0 (Eq. (13) with s = 0) the error obeys αe + βė + χ sig(ė)^γ = 0; for 1 < γ < 2
//!   the χ term is of higher order near ė = 0, so ė ≈ −(α/β) e: exponential convergence with
//!   rate α/β, not finite time. The finite-time claim covers only the reaching phase.

use thiserror::Error;

/// A prediction asked for outside the conditions under which it holds.
#[derive(Debug, Error, PartialEq)]
pub enum PredictionError {
    #[error("{name} must be > 0 (got {value})")]
    NotPositive { name: &'static str, value: f64 },
    #[error("rho must lie in (0, 1) for finite-time reaching (got {0})")]
    RhoOutOfRange(f64),
    #[error("gamma must lie in (1, 2) (got {0})")]
    GammaOutOfRange(f64),
    #[error("{name} must be finite (got {value})")]
    NotFinite { name: &'static str, value: f64 },
    #[error("{name} must lie in {range} (got {value})")]
    OutOfRange {
        name: &'static str,
        value: f64,
        range: &'static str,
    },
    #[error("target band {target} must exceed the ultimate bound {bound}")]
    TargetBelowBound { target: f64, bound: f64 },
    #[error(
        "sampled map s -> s + T k psi(s) is not monotone: T * rate = {product} > 1 \
         (sample period {ts}, Lipschitz rate {rate})"
    )]
    SampledMapNotMonotone { ts: f64, rate: f64, product: f64 },
}

fn positive(name: &'static str, value: f64) -> Result<f64, PredictionError> {
    if !value.is_finite() {
        return Err(PredictionError::NotFinite { name, value });
    }
    if value <= 0.0 {
        return Err(PredictionError::NotPositive { name, value });
    }
    Ok(value)
}

fn finite(name: &'static str, value: f64) -> Result<f64, PredictionError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PredictionError::NotFinite { name, value })
    }
}

/// The power reaching law of Eq. (14), ψ(s) = sig(s)^ρ (the saturated one of Eq. (16) is
/// [`SaturatedLaw`]; the controller's choice between them is `nsa_control::tsm::ReachingLaw`):
/// its parameters, checked: α̃ > 0, β̃ > 0, 0 < ρ < 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerLaw {
    pub a: f64,
    pub b: f64,
    pub rho: f64,
}

impl PowerLaw {
    pub fn new(alpha_t: f64, beta_t: f64, rho: f64) -> Result<Self, PredictionError> {
        let a = positive("alpha_tilde", alpha_t)?;
        let b = positive("beta_tilde", beta_t)?;
        if !(rho > 0.0 && rho < 1.0) {
            return Err(PredictionError::RhoOutOfRange(rho));
        }
        Ok(Self { a, b, rho })
    }

    /// The right side of Eq. (14) at `s`.
    pub fn rate(&self, s: f64) -> f64 {
        -self.a * s - self.b * s.abs().powf(self.rho) * s.signum()
    }

    /// Exact reaching time from s(0) = s0 of Eq. (14).
    ///
    /// Derivation: for s > 0 let z = s^(1−ρ); then ż = (1−ρ)(−α̃ z − β̃), a linear ODE, so
    /// z(t) = (z0 + β̃/α̃) e^(−α̃(1−ρ)t) − β̃/α̃, which is 0 at
    /// t_r = ln(1 + α̃|s0|^(1−ρ)/β̃) / (α̃(1−ρ)). By symmetry the same holds for s0 < 0.
    pub fn reaching_time(&self, s0: f64) -> Result<f64, PredictionError> {
        let s0 = finite("s0", s0)?;
        let Self { a, b, rho } = *self;
        Ok((a * s0.abs().powf(1.0 - rho) / b).ln_1p() / (a * (1.0 - rho)))
    }

    /// The exact solution s(t) of Eq. (14) from s0 (0 after the reaching time).
    pub fn solution(&self, s0: f64, t: f64) -> f64 {
        let Self { a, b, rho } = *self;
        let z0 = s0.abs().powf(1.0 - rho);
        let z = (z0 + b / a) * (-a * (1.0 - rho) * t).exp() - b / a;
        if z <= 0.0 {
            0.0
        } else {
            s0.signum() * z.powf(1.0 / (1.0 - rho))
        }
    }

    /// The bound of Lemma 1, Eq. (18), applied to V = s²/2 with the corrected constants:
    /// V̇ = −2α̃ V − 2^((1+ρ)/2) β̃ V^((1+ρ)/2), so α1 = 2α̃, α2 = 2^((1+ρ)/2) β̃,
    /// exponent η = (1+ρ)/2, and
    /// T ≤ ln((α1 V0^(1−η) + α2)/α2) / (α1 (1−η)).
    /// Substituting V0 = s0²/2 shows T equals [`Self::reaching_time`]: the lemma is tight here.
    pub fn lemma_time(&self, s0: f64) -> Result<f64, PredictionError> {
        let s0 = finite("s0", s0)?;
        let Self { a, b, rho } = *self;
        let v0 = 0.5 * s0 * s0;
        let eta = 0.5 * (1.0 + rho);
        let a1 = 2.0 * a;
        let a2 = 2f64.powf(eta) * b;
        Ok(((a1 * v0.powf(1.0 - eta) + a2) / a2).ln() / (a1 * (1.0 - eta)))
    }

    /// Eq. (23) exactly as printed (α̃ and β̃ swapped, constant 2β̃):
    /// T = ln((2β̃ V0^(1−(1+ρ)/2) + 2α̃)/(2α̃)) / (2β̃ (1 − (1+ρ)/2)).
    pub fn paper_eq23_time(&self, s0: f64) -> Result<f64, PredictionError> {
        let s0 = finite("s0", s0)?;
        let Self { a, b, rho } = *self;
        let v0 = 0.5 * s0 * s0;
        let e = 1.0 - 0.5 * (1.0 + rho);
        Ok(((2.0 * b * v0.powf(e) + 2.0 * a) / (2.0 * a)).ln() / (2.0 * b * e))
    }

    /// Ultimate bound under a bounded perturbation, Eq. (24)–(34) done right:
    /// for ṡ = −α̃ s − β̃ sig(s)^ρ + d with |d| ≤ d_max, V̇ = sṡ ≤ −|s|(α̃|s| + β̃|s|^ρ − d_max),
    /// negative whenever |s| > s*, the positive root of α̃ x + β̃ x^ρ = d_max. Every solution
    /// enters |s| ≤ s* asymptotically (and any band larger than s* in finite time) and stays.
    /// (The paper's Eq. (30)–(31) instead divide D by s and call the result a "parameter",
    /// which is unbounded as s → 0; no finite-time convergence to 0 follows.)
    pub fn ultimate_bound(&self, d_max: f64) -> Result<f64, PredictionError> {
        let d_max = finite("d_max", d_max)?;
        if d_max <= 0.0 {
            return Ok(0.0);
        }
        if crate::mutation::active(crate::mutation::Mutant::UltimateBoundWithoutBeta) {
            return Ok(d_max / self.a);
        }
        let f = |x: f64| self.a * x + self.b * x.powf(self.rho) - d_max;
        Ok(bisect_increasing(f, d_max / self.a))
    }

    /// Time to enter the band |s| ≤ target (> s*) from s0 under the worst perturbation:
    /// t ≤ ∫_target^|s0| dx / (α̃ x + β̃ x^ρ − d_max), by comparison with the worst case
    /// d = d_max·sgn(s). Zero if |s0| ≤ target. Evaluated by composite Gauss–Legendre
    /// quadrature on a log-spaced grid (the integrand is smooth on [target, |s0|]).
    pub fn time_to_band(&self, s0: f64, d_max: f64, target: f64) -> Result<f64, PredictionError> {
        let s0 = finite("s0", s0)?.abs();
        let d_max = finite("d_max", d_max)?.max(0.0);
        let target = positive("target", target)?;
        let bound = self.ultimate_bound(d_max)?;
        if target <= bound {
            return Err(PredictionError::TargetBelowBound { target, bound });
        }
        if s0 <= target {
            return Ok(0.0);
        }
        let g = |x: f64| 1.0 / (self.a * x + self.b * x.powf(self.rho) - d_max);
        let t = integrate_log(g, target, s0);
        if crate::mutation::active(crate::mutation::Mutant::ReachingTimeShort) {
            return Ok(0.95 * t);
        }
        Ok(t)
    }

    /// The invariant quasi-sliding band of the law sampled with period `ts` and held (ZOH),
    /// with a perturbation |d| ≤ d_max acting over the sample.
    ///
    /// Derivation: the explicit map s⁺ = (1 − α̃T)s − β̃T sig(s)^ρ + T d. For 0 ≤ s ≤ S (and
    /// α̃T < 1) the largest |s⁺| on the far side is β̃T s^ρ + T d_max ≤ β̃T S^ρ + T d_max, and on
    /// the near side (1−α̃T)s − β̃T s^ρ + T d_max ≤ S as soon as S ≥ s*. So |s| ≤ S is invariant
    /// for S = max(s*, S_q), S_q the positive root of S = β̃T S^ρ + T d_max. Without
    /// perturbation S_q = (β̃T)^(1/(1−ρ)). The sampled loop therefore cannot slide on s = 0:
    /// it chatters inside this band, whose width is of order T^(1/(1−ρ)) + T d_max.
    pub fn quasi_sliding_band(&self, ts: f64, d_max: f64) -> Result<f64, PredictionError> {
        let ts = positive("sample period", ts)?;
        let d_max = finite("d_max", d_max)?.max(0.0);
        let bt = self.b * ts;
        let f = |x: f64| x - bt * x.powf(self.rho) - ts * d_max;
        // f(0) ≤ 0 and f grows like x for large x: the root lies below (bt)^(1/(1-rho)) + 2 T d.
        let hi = bt.powf(1.0 / (1.0 - self.rho)) * 2.0 + 2.0 * ts * d_max + f64::MIN_POSITIVE;
        let sq = bisect_increasing_from(f, 0.0, hi);
        Ok(sq.max(self.ultimate_bound(d_max)?))
    }
}

impl PowerLaw {
    /// The law with both gains multiplied by `k` > 0 (a relative inertia error multiplies the
    /// whole commanded reaching law, see `crate::perturbation`).
    pub fn scaled(&self, k: f64) -> Result<Self, PredictionError> {
        Self::new(self.a * positive("scale k", k)?, self.b * k, self.rho)
    }

    /// Below this |s| the explicit sampled map x ↦ x − T(α̃x + β̃x^ρ) stops being monotone
    /// (its slope 1 − T(α̃ + ρβ̃x^(ρ−1)) turns negative): x_m = (ρβ̃T/(1 − α̃T))^(1/(1−ρ)).
    /// The sampled reaching-time comparison (see `crate::reduced`) holds for bands above x_m.
    /// Infinite if α̃T ≥ 1 (never monotone).
    pub fn monotone_threshold(&self, ts: f64) -> Result<f64, PredictionError> {
        let ts = positive("sample period", ts)?;
        if self.a * ts >= 1.0 {
            return Ok(f64::INFINITY);
        }
        Ok((self.rho * self.b * ts / (1.0 - self.a * ts)).powf(1.0 / (1.0 - self.rho)))
    }
}

/// The saturated reaching law of Eq. (16) as we implement it: ṡ = −α̃ s − β̃ sat(s/δ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SaturatedLaw {
    pub a: f64,
    pub b: f64,
    pub delta: f64,
}

impl SaturatedLaw {
    pub fn new(alpha_t: f64, beta_t: f64, delta: f64) -> Result<Self, PredictionError> {
        Ok(Self {
            a: positive("alpha_tilde", alpha_t)?,
            b: positive("beta_tilde", beta_t)?,
            delta: positive("delta", delta)?,
        })
    }

    /// Time to enter the boundary layer |s| ≤ δ from s0: outside it ṡ = −α̃s − β̃ sgn(s), so
    /// |s|(t) = (|s0| + β̃/α̃) e^(−α̃t) − β̃/α̃ and t_δ = ln((α̃|s0| + β̃)/(α̃δ + β̃)) / α̃.
    pub fn time_to_layer(&self, s0: f64) -> Result<f64, PredictionError> {
        let s0 = finite("s0", s0)?.abs();
        if s0 <= self.delta {
            return Ok(0.0);
        }
        Ok(((self.a * s0 + self.b) / (self.a * self.delta + self.b)).ln() / self.a)
    }

    /// Inside the layer ṡ = −(α̃ + β̃/δ) s: exponential decay with this rate, no finite time.
    pub fn layer_decay_rate(&self) -> f64 {
        self.a + self.b / self.delta
    }

    /// The law with both gains multiplied by `k` > 0 (δ unchanged).
    pub fn scaled(&self, k: f64) -> Result<Self, PredictionError> {
        Self::new(self.a * positive("scale k", k)?, self.b * k, self.delta)
    }

    /// Time to enter |s| ≤ target (> s*) from s0 under a perturbation |d| ≤ d_max, by
    /// comparison with the worst case ṡ = −α̃s − β̃ sat(s/δ) + d_max sgn(s):
    /// t ≤ ∫_target^|s0| dx / (α̃x + β̃ sat(x/δ) − d_max), in closed form piecewise:
    /// above the layer (x ≥ δ) the integrand is 1/(α̃x + β̃ − d), giving
    /// ln((α̃x₁ + β̃ − d)/(α̃x₀ + β̃ − d))/α̃; inside (x < δ) it is 1/(λx − d) with
    /// λ = α̃ + β̃/δ, giving ln((λx₁ − d)/(λx₀ − d))/λ. Both denominators are positive on the
    /// range because target > s*. With d_max = 0 and target = δ this is [`Self::time_to_layer`].
    pub fn time_to_band(&self, s0: f64, d_max: f64, target: f64) -> Result<f64, PredictionError> {
        let s0 = finite("s0", s0)?.abs();
        let d = finite("d_max", d_max)?.max(0.0);
        let target = positive("target", target)?;
        let bound = self.ultimate_bound(d)?;
        if target <= bound {
            return Err(PredictionError::TargetBelowBound { target, bound });
        }
        if s0 <= target {
            return Ok(0.0);
        }
        let (a, b, delta) = (self.a, self.b, self.delta);
        let lambda = self.layer_decay_rate();
        let mut t = 0.0;
        if s0 > delta {
            let lo = target.max(delta);
            t += ((a * s0 + b - d) / (a * lo + b - d)).ln() / a;
        }
        if target < delta {
            let hi = s0.min(delta);
            t += ((lambda * hi - d) / (lambda * target - d)).ln() / lambda;
        }
        Ok(t)
    }

    /// Invariant band of the sampled (period `ts`, ZOH) law with gain factor k ∈ [k_min, k_max]
    /// and a perturbation |d| ≤ d_max over each sample: s⁺ = s − T k (α̃s + β̃ sat(s/δ)) + T d.
    ///
    /// Derivation: let ψ̃(s) = α̃s + β̃ sat(s/δ) and g_k(s) = s − T k ψ̃(s); its slope is
    /// ≥ 1 − T k_max λ, λ = α̃ + β̃/δ. If T k_max λ ≤ 1, g_k
    /// is nondecreasing and odd, so for |s| ≤ S: |s⁺| ≤ g_k(S) + T d_max ≤ S exactly when
    /// k ψ̃(S) ≥ d_max, i.e. S ≥ s*(d_max / k_min). So the band is the continuous ultimate bound
    /// of the law scaled by k_min: the sampling adds nothing beyond what enters d (the
    /// intersample terms, see `crate::perturbation`). If T k_max λ > 1 the map overshoots
    /// through 0 and this derivation fails: an error, not a guess.
    pub fn sampled_band(
        &self,
        ts: f64,
        k_min: f64,
        k_max: f64,
        d_max: f64,
    ) -> Result<f64, PredictionError> {
        let ts = positive("sample period", ts)?;
        let k_min = positive("k_min", k_min)?;
        let k_max = positive("k_max", k_max)?.max(k_min);
        let rate = k_max * self.layer_decay_rate();
        if ts * rate > 1.0 {
            return Err(PredictionError::SampledMapNotMonotone {
                ts,
                rate,
                product: ts * rate,
            });
        }
        self.scaled(k_min)?.ultimate_bound(d_max)
    }

    /// Ultimate bound with a perturbation |d| ≤ d_max: the root of α̃x + β̃ sat(x/δ) = d_max.
    pub fn ultimate_bound(&self, d_max: f64) -> Result<f64, PredictionError> {
        let d = finite("d_max", d_max)?;
        if d <= 0.0 {
            return Ok(0.0);
        }
        if crate::mutation::active(crate::mutation::Mutant::SaturatedBoundOverAlpha) {
            return Ok(d / self.a);
        }
        let inside = d / (self.a + self.b / self.delta);
        if inside <= self.delta {
            Ok(inside)
        } else {
            Ok(((d - self.b) / self.a).max(self.delta))
        }
    }
}

/// The sliding surface Eq. (13), s = αe + βė + χ sig(ė)^γ, with α, β, χ > 0 and 1 < γ < 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    pub alpha: f64,
    pub beta: f64,
    pub chi: f64,
    pub gamma: f64,
}

impl Surface {
    pub fn new(alpha: f64, beta: f64, chi: f64, gamma: f64) -> Result<Self, PredictionError> {
        let alpha = positive("alpha", alpha)?;
        let beta = positive("beta", beta)?;
        let chi = positive("chi", chi)?;
        if !(gamma > 1.0 && gamma < 2.0) {
            return Err(PredictionError::GammaOutOfRange(gamma));
        }
        Ok(Self {
            alpha,
            beta,
            chi,
            gamma,
        })
    }

    /// Eq. (13).
    pub fn s(&self, e: f64, de: f64) -> f64 {
        self.alpha * e + self.beta * de + self.chi * de.abs().powf(self.gamma) * de.signum()
    }

    /// Local exponential rate of e on s = 0: α/β (the χ term is o(ė) since γ > 1).
    pub fn sliding_rate(&self) -> f64 {
        self.alpha / self.beta
    }

    /// On s = 0, |ė|(β + χ|ė|^(γ−1)) = α|e| gives |ė| ≤ (α/β)|e|, so
    /// |e(t)| ≥ |e(0)| e^(−(α/β)t): e never reaches 0 in finite time.
    pub fn sliding_lower_envelope(&self, e0: f64, t: f64) -> f64 {
        e0.abs() * (-self.sliding_rate() * t).exp()
    }

    /// The error velocity on the surface for a given e: the root ė of
    /// βė + χ sig(ė)^γ = σ − αe (monotone in ė, so unique), for |s| = |σ|.
    pub fn de_on_level(&self, e: f64, sigma: f64) -> f64 {
        let rhs = sigma - self.alpha * e;
        let mag = rhs.abs();
        let f = |x: f64| self.beta * x + self.chi * x.powf(self.gamma) - mag;
        rhs.signum() * bisect_increasing(f, mag / self.beta)
    }

    /// Tracking-error bound that follows from |s| ≤ s_bound: when |e| > s_bound/α the sign of
    /// ė is opposite to e, so |e| decreases; asymptotically |e| ≤ s_bound/α.
    pub fn error_bound(&self, s_bound: f64) -> f64 {
        s_bound / self.alpha
    }
}

/// Root of an increasing function on [0, hi] with f(0) ≤ 0 ≤ f(hi).
fn bisect_increasing(f: impl Fn(f64) -> f64, hi: f64) -> f64 {
    bisect_increasing_from(f, 0.0, hi)
}

fn bisect_increasing_from(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    // Widen hi until it brackets the root (it does for every caller; this is a guard).
    let mut guard = 0;
    while f(hi) < 0.0 && guard < 200 {
        hi *= 2.0;
        guard += 1;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// ∫_lo^hi g(x) dx by 5-point Gauss–Legendre on 400 log-spaced panels.
fn integrate_log(g: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    const X: [f64; 5] = [
        0.0,
        -0.538_469_310_105_683_1,
        0.538_469_310_105_683_1,
        -0.906_179_845_938_664,
        0.906_179_845_938_664,
    ];
    const W: [f64; 5] = [
        0.568_888_888_888_888_9,
        0.478_628_670_499_366_5,
        0.478_628_670_499_366_5,
        0.236_926_885_056_189_1,
        0.236_926_885_056_189_1,
    ];
    let n = 400;
    let (l0, l1) = (lo.ln(), hi.ln());
    let mut total = 0.0;
    for i in 0..n {
        let a = (l0 + (l1 - l0) * i as f64 / n as f64).exp();
        let b = (l0 + (l1 - l0) * (i + 1) as f64 / n as f64).exp();
        let (c, h) = (0.5 * (a + b), 0.5 * (b - a));
        total += h * X.iter().zip(W).map(|(x, w)| w * g(c + h * x)).sum::<f64>();
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand values (the mutation benchmark's missed mutants of `paper_eq23_time`,
    /// `ultimate_bound` and `quasi_sliding_band`).
    #[test]
    fn power_law_closed_forms_match_hand_values() {
        let l = PowerLaw::new(1.0, 1.0, 0.5).unwrap();
        // Eq. (23) as printed, s0 = 2: V0 = 2, exponent 1/4: ln((2 2^(1/4) + 2)/2)/(1/2).
        let want = 2.0 * (1.0 + 2f64.powf(0.25)).ln();
        assert!((l.paper_eq23_time(2.0).unwrap() - want).abs() < 1e-14);
        // s* of x + x^(1/2) = 6 is 4 (the bracket d/a = 6 must reach past it).
        assert!((l.ultimate_bound(6.0).unwrap() - 4.0).abs() < 1e-12);
        // Quasi-sliding band: x - bT x^(1/2) - T d = 0 with b = 1, T = 1/4, d = 3 at x = 1;
        // with a = 10 the ultimate bound (10x + x^(1/2) = 3) lies below it.
        let l = PowerLaw::new(10.0, 1.0, 0.5).unwrap();
        assert!(l.ultimate_bound(3.0).unwrap() < 0.3);
        assert!((l.quasi_sliding_band(0.25, 3.0).unwrap() - 1.0).abs() < 1e-12);
        // bT = 4 > 1: the root of x - 4 x^(1/2) = 0 is 16, inside the bracket 2 (bT)^(1/(1-rho)).
        let l = PowerLaw::new(1.0, 8.0, 0.5).unwrap();
        assert!((l.quasi_sliding_band(0.5, 0.0).unwrap() - 16.0).abs() < 1e-9);
    }

    fn law() -> PowerLaw {
        PowerLaw::new(5.0, 2.0, 0.5).unwrap()
    }

    /// Integrates ṡ = f(s) with small RK4 steps until |s| ≤ tol; returns the time.
    fn simulate_reaching(f: impl Fn(f64) -> f64, s0: f64, tol: f64) -> f64 {
        let (mut s, mut t, h) = (s0, 0.0, 1e-6);
        while s.abs() > tol && t < 100.0 {
            let k1 = f(s);
            let k2 = f(s + 0.5 * h * k1);
            let k3 = f(s + 0.5 * h * k2);
            let k4 = f(s + h * k3);
            s += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            t += h;
        }
        t
    }

    #[test]
    fn conditions_are_checked() {
        assert_eq!(
            PowerLaw::new(1.0, 1.0, 1.0),
            Err(PredictionError::RhoOutOfRange(1.0))
        );
        assert!(matches!(
            PowerLaw::new(0.0, 1.0, 0.5),
            Err(PredictionError::NotPositive { .. })
        ));
        assert!(matches!(
            PowerLaw::new(1.0, f64::NAN, 0.5),
            Err(PredictionError::NotFinite { .. })
        ));
        assert_eq!(
            Surface::new(1.0, 1.0, 1.0, 2.0),
            Err(PredictionError::GammaOutOfRange(2.0))
        );
    }

    #[test]
    fn reaching_time_matches_integration() {
        let l = law();
        for s0 in [0.01, 0.3, 1.0, -2.0, 10.0] {
            let predicted = l.reaching_time(s0).unwrap();
            let simulated = simulate_reaching(|s| l.rate(s), s0, 1e-12);
            assert!(
                (predicted - simulated).abs() < 1e-4,
                "s0={s0}: predicted {predicted}, simulated {simulated}"
            );
        }
    }

    #[test]
    fn lemma_with_corrected_constant_is_the_exact_time() {
        let l = law();
        for s0 in [0.1, 1.0, 7.0] {
            let exact = l.reaching_time(s0).unwrap();
            let lemma = l.lemma_time(s0).unwrap();
            assert!((exact - lemma).abs() < 1e-12 * exact.max(1.0));
        }
    }

    #[test]
    fn paper_eq23_differs_from_the_exact_time_when_gains_differ() {
        let l = PowerLaw::new(20.0, 2.0, 0.5).unwrap();
        let exact = l.reaching_time(1.0).unwrap();
        let printed = l.paper_eq23_time(1.0).unwrap();
        assert!(printed < 0.5 * exact, "printed {printed} exact {exact}");
    }

    #[test]
    fn solution_is_continuous_and_reaches_zero_at_reaching_time() {
        let l = law();
        let tr = l.reaching_time(1.5).unwrap();
        assert!(l.solution(1.5, tr * 0.999).abs() > 0.0);
        assert_eq!(l.solution(1.5, tr * 1.001), 0.0);
        assert!((l.solution(1.5, 0.0) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn ultimate_bound_is_the_equilibrium_of_the_worst_perturbation() {
        let l = law();
        let d = 3.0;
        let sb = l.ultimate_bound(d).unwrap();
        assert!((l.a * sb + l.b * sb.powf(l.rho) - d).abs() < 1e-10);
        // ṡ = rate(s) + d settles at s* from above and from below.
        let settle = |s0: f64| {
            let (mut s, h) = (s0, 1e-4);
            for _ in 0..200_000 {
                s += h * (l.rate(s) + d);
            }
            s
        };
        assert!((settle(5.0) - sb).abs() < 1e-6);
        assert!((settle(0.0) - sb).abs() < 1e-6);
    }

    #[test]
    fn time_to_band_reduces_to_reaching_time_without_perturbation() {
        let l = law();
        let t = l.time_to_band(2.0, 0.0, 1e-9).unwrap();
        let tr = l.reaching_time(2.0).unwrap();
        assert!((t - tr).abs() < 1e-3 * tr, "{t} vs {tr}");
    }

    #[test]
    fn quasi_sliding_band_is_invariant_for_the_sampled_map() {
        let l = PowerLaw::new(20.0, 30.0, 0.6).unwrap();
        let (ts, d) = (1e-3, 5.0);
        let band = l.quasi_sliding_band(ts, d).unwrap();
        let mut s: f64 = 0.8;
        let mut worst_after: f64 = 0.0;
        for k in 0..20_000 {
            // A bounded perturbation that switches sign to excite the band.
            let dk = if (k / 7) % 2 == 0 { d } else { -d };
            s = s + ts * (l.rate(s) + dk);
            if k > 5_000 {
                worst_after = worst_after.max(s.abs());
            }
        }
        assert!(worst_after <= band * (1.0 + 1e-9), "{worst_after} > {band}");
        // And the band is not vacuous: the chattering actually comes within a factor of it.
        assert!(worst_after > 0.05 * band);
    }

    #[test]
    fn saturated_law_layer_time_matches_integration() {
        let l = SaturatedLaw::new(4.0, 3.0, 0.05).unwrap();
        let f = |s: f64| -l.a * s - l.b * (s / l.delta).clamp(-1.0, 1.0);
        let t = simulate_reaching(f, 2.0, l.delta);
        assert!((t - l.time_to_layer(2.0).unwrap()).abs() < 1e-4);
        let sb = l.ultimate_bound(1.0).unwrap();
        assert!((l.a * sb + l.b * (sb / l.delta).min(1.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn sliding_phase_is_exponential_not_finite_time() {
        let surf = Surface::new(10.0, 1.0, 0.5, 1.5).unwrap();
        // Integrate e on s = 0: ė = de_on_level(e, 0).
        let (mut e, h) = (0.2, 1e-5);
        let mut t = 0.0;
        while t < 2.0 {
            e += h * surf.de_on_level(e, 0.0);
            t += h;
        }
        assert!(
            e > 0.0,
            "e reached zero: finite time would be claimed (e = {e})"
        );
        assert!(e >= surf.sliding_lower_envelope(0.2, t) * (1.0 - 1e-3));
        // Late local rate ≈ α/β.
        let rate = -surf.de_on_level(e, 0.0) / e;
        assert!((rate - surf.sliding_rate()).abs() < 1e-3 * surf.sliding_rate());
    }

    #[test]
    fn saturated_time_to_band_matches_worst_case_integration() {
        let l = SaturatedLaw::new(4.0, 3.0, 0.05).unwrap();
        for (s0, d, target) in [
            (2.0, 1.0, 0.1),
            (2.0, 1.0, 0.02),
            (0.04, 0.1, 0.01),
            (-3.0, 2.5, 0.2),
        ] {
            let bound = l.ultimate_bound(d).unwrap();
            assert!(target > bound, "test setup: {target} <= {bound}");
            let worst = |s: f64| -l.a * s - l.b * (s / l.delta).clamp(-1.0, 1.0) + d * s.signum();
            let simulated = simulate_reaching(worst, s0, target);
            let predicted = l.time_to_band(s0, d, target).unwrap();
            assert!(
                (predicted - simulated).abs() < 1e-4,
                "s0={s0} d={d} target={target}: predicted {predicted}, simulated {simulated}"
            );
        }
        // Without perturbation and target δ: the layer time.
        let t = l.time_to_band(2.0, 0.0, l.delta).unwrap();
        assert!((t - l.time_to_layer(2.0).unwrap()).abs() < 1e-12);
        assert!(matches!(
            l.time_to_band(2.0, 1.0, l.ultimate_bound(1.0).unwrap() * 0.5),
            Err(PredictionError::TargetBelowBound { .. })
        ));
    }

    #[test]
    fn saturated_sampled_band_is_invariant_and_refuses_overshooting_maps() {
        let l = SaturatedLaw::new(10.0, 2.0, 0.01).unwrap(); // λ = 210 1/s
        let (ts, d) = (1e-3, 0.8);
        let (k_min, k_max) = (0.8, 1.25);
        let band = l.sampled_band(ts, k_min, k_max, d).unwrap();
        for k in [k_min, 1.0, k_max] {
            let mut s: f64 = band;
            let mut worst: f64 = 0.0;
            for j in 0..5_000 {
                let dj = if (j / 3) % 2 == 0 { d } else { -d };
                s = s - ts * k * (l.a * s + l.b * (s / l.delta).clamp(-1.0, 1.0)) + ts * dj;
                worst = worst.max(s.abs());
            }
            assert!(worst <= band * (1.0 + 1e-12), "k={k}: {worst} > {band}");
        }
        // T k_max λ = 1e-3 · 1.25 · 2010 > 1: refused.
        let fast = SaturatedLaw::new(10.0, 20.0, 0.01).unwrap();
        assert!(matches!(
            fast.sampled_band(ts, k_min, k_max, d),
            Err(PredictionError::SampledMapNotMonotone { .. })
        ));
    }

    #[test]
    fn monotone_threshold_is_where_the_sampled_power_map_folds() {
        let l = PowerLaw::new(20.0, 30.0, 0.6).unwrap();
        let ts = 1e-3;
        let xm = l.monotone_threshold(ts).unwrap();
        let slope = |x: f64| 1.0 - ts * (l.a + l.rho * l.b * x.powf(l.rho - 1.0));
        assert!(slope(xm * 1.01) > 0.0 && slope(xm * 0.99) < 0.0);
        assert!(l.scaled(2.0).unwrap().monotone_threshold(ts).unwrap() > xm);
    }

    /// The power law's rate, exact reaching time and solution, its time to a band (closed form
    /// with y = √x: ∫ 2y dy/(a y² + b y − d) by partial fractions), `scaled` and the monotone
    /// threshold, against hand values.
    #[test]
    fn power_law_time_solution_and_band_match_hand_values() {
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1.0);
        let l = PowerLaw::new(2.0, 3.0, 0.5).unwrap();
        assert_eq!((l.rate(4.0), l.rate(-4.0), l.rate(0.0)), (-14.0, 14.0, 0.0));
        // t_r = ln(1 + a|s0|^(1−ρ)/b)/(a(1−ρ)) = ln(1 + 4/3) at s0 = 4.
        assert!(close(l.reaching_time(4.0).unwrap(), (7.0f64 / 3.0).ln()));
        assert!(close(l.reaching_time(-4.0).unwrap(), (7.0f64 / 3.0).ln()));
        // z = (2 + 3/2) e^(−t) − 3/2 = 3/2 at t = ln(7/6): s = z² = 2.25 with the sign of s0.
        let t = (7.0f64 / 6.0).ln();
        assert!(close(l.solution(4.0, t), 2.25), "{}", l.solution(4.0, t));
        assert!(close(l.solution(-4.0, t), -2.25));
        assert_eq!(l.solution(4.0, 2.0), 0.0);
        assert!(l.reaching_time(f64::NAN).is_err() && l.lemma_time(f64::INFINITY).is_err());
        assert!(l.paper_eq23_time(f64::NAN).is_err());
        // Unperturbed: ∫_1^4 dx/(2x + 3√x) = ∫_1^2 2 dy/(2y + 3) = ln(7/5).
        assert!(close(l.time_to_band(4.0, 0.0, 1.0).unwrap(), 1.4f64.ln()));
        assert_eq!(l.time_to_band(0.5, 0.0, 1.0).unwrap(), 0.0);
        assert_eq!(l.time_to_band(-1.0, 0.0, 1.0).unwrap(), 0.0);
        assert_eq!(l.ultimate_bound(0.0).unwrap(), 0.0);
        assert_eq!(l.ultimate_bound(-1.0).unwrap(), 0.0);
        // a = b = 1, d = 2: y² + y − 2 = (y + 2)(y − 1), s* = 1;
        // ∫_4^16 = (4/3) ln(6/4) + (2/3) ln(3/1).
        let u = PowerLaw::new(1.0, 1.0, 0.5).unwrap();
        assert!(close(u.ultimate_bound(2.0).unwrap(), 1.0));
        let want = 4.0 / 3.0 * 1.5f64.ln() + 2.0 / 3.0 * 3f64.ln();
        let got = u.time_to_band(16.0, 2.0, 4.0).unwrap();
        assert!((got - want).abs() < 1e-10, "{got} vs {want}");
        assert!(matches!(
            u.time_to_band(16.0, 2.0, 0.5),
            Err(PredictionError::TargetBelowBound { .. })
        ));
        let k = l.scaled(2.0).unwrap();
        assert_eq!((k.a, k.b, k.rho), (4.0, 6.0, 0.5));
        assert!(l.scaled(0.0).is_err());
        // ((ρ b T)/(1 − aT))^(1/(1−ρ)) = (0.015/0.98)² for a = 20, b = 30, T = 1 ms.
        let m = PowerLaw::new(20.0, 30.0, 0.5).unwrap();
        assert!(close(
            m.monotone_threshold(1e-3).unwrap(),
            (0.015f64 / 0.98).powi(2)
        ));
        assert_eq!(m.monotone_threshold(0.1).unwrap(), f64::INFINITY);
        assert!(PowerLaw::new(1.0, 1.0, 0.0).is_err());
    }

    /// The saturated law's layer time, decay rate, ultimate bound (both branches and their
    /// meeting point d = (a + b/δ)δ), time to a band across the layer and sampled band (the
    /// monotonicity limit T k λ = 1 itself allowed) against hand values.
    #[test]
    fn saturated_law_closed_forms_match_hand_values() {
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1.0);
        let l = SaturatedLaw::new(4.0, 3.0, 0.05).unwrap();
        assert!(close(l.layer_decay_rate(), 64.0));
        assert!(close(
            l.time_to_layer(2.0).unwrap(),
            (11.0f64 / 3.2).ln() / 4.0
        ));
        assert!(close(
            l.time_to_layer(-2.0).unwrap(),
            (11.0f64 / 3.2).ln() / 4.0
        ));
        assert_eq!(l.time_to_layer(0.05).unwrap(), 0.0);
        assert_eq!(l.ultimate_bound(0.0).unwrap(), 0.0);
        assert!(close(l.ultimate_bound(1.0).unwrap(), 1.0 / 64.0));
        assert!(close(l.ultimate_bound(10.0).unwrap(), 1.75));
        assert!(close(l.ultimate_bound(3.3).unwrap(), 0.075));
        assert!(close(l.ultimate_bound(3.2).unwrap(), 0.05));
        // s0 = 2 → δ: ln((8 + 3 − 1)/(0.2 + 3 − 1))/4; δ → 0.02 inside: ln((3.2 − 1)/(1.28 − 1))/64.
        let want = (10.0f64 / 2.2).ln() / 4.0 + (2.2f64 / 0.28).ln() / 64.0;
        assert!(close(l.time_to_band(2.0, 1.0, 0.02).unwrap(), want));
        // Starting inside the layer: only the exponential part, from |s0|.
        let want = (64.0f64 * 0.04 - 1.0).ln() / 64.0 - (64.0f64 * 0.02 - 1.0).ln() / 64.0;
        assert!(close(l.time_to_band(-0.04, 1.0, 0.02).unwrap(), want));
        // Target above the layer: only the linear part.
        let want = (10.0f64 / (0.4 + 2.0)).ln() / 4.0;
        assert!(close(l.time_to_band(2.0, 1.0, 0.1).unwrap(), want));
        assert_eq!(l.time_to_band(0.01, 1.0, 0.02).unwrap(), 0.0);
        let k = l.scaled(0.5).unwrap();
        assert_eq!((k.a, k.b, k.delta), (2.0, 1.5, 0.05));
        // a = b = δ = 1: λ = 2, k_max = 2, T = 1/4: T k λ = 1 exactly, allowed; the band is
        // the ultimate bound of the law scaled by k_min: d/(k a + k b/δ) = 0.5/(0.5 + 0.5).
        let u = SaturatedLaw::new(1.0, 1.0, 1.0).unwrap();
        assert!(close(u.sampled_band(0.25, 0.5, 2.0, 0.5).unwrap(), 0.5));
        // k_max below k_min counts as k_min.
        assert!(close(u.sampled_band(0.25, 2.0, 1.0, 0.5).unwrap(), 0.125));
        assert!(matches!(
            u.sampled_band(0.25, 0.5, 2.5, 0.5),
            Err(PredictionError::SampledMapNotMonotone { .. })
        ));
        assert!(SaturatedLaw::new(1.0, 1.0, 0.0).is_err());
    }

    /// The surface of Eq. (13), its sliding rate and envelope, the ė on a level set and the
    /// error bound against hand values.
    #[test]
    fn surface_formulas_match_hand_values() {
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1.0);
        let s = Surface::new(2.0, 1.0, 0.5, 1.5).unwrap();
        // s = αe + βė + χ sig(ė)^γ: 0.5 + 4 + 0.5·8 and 0.5 − 4 − 4.
        assert_eq!((s.s(0.25, 4.0), s.s(0.25, -4.0)), (8.5, -7.5));
        assert_eq!(s.sliding_rate(), 2.0);
        assert!(close(s.sliding_lower_envelope(-0.5, 0.5 * 2f64.ln()), 0.25));
        assert_eq!(s.error_bound(3.0), 1.5);
        // β ≠ 1: α/β = 0.5.
        assert_eq!(
            Surface::new(2.0, 4.0, 0.5, 1.5).unwrap().sliding_rate(),
            0.5
        );
        // χ = 1: βx + x^1.5 = |σ − αe| = 2 at x = 1, with the sign of σ − αe.
        let s = Surface::new(2.0, 1.0, 1.0, 1.5).unwrap();
        assert!(
            close(s.de_on_level(0.5, 3.0), 1.0),
            "{}",
            s.de_on_level(0.5, 3.0)
        );
        assert!(close(s.de_on_level(0.5, -1.0), -1.0));
        assert!(matches!(
            Surface::new(0.0, 1.0, 1.0, 1.5),
            Err(PredictionError::NotPositive { name: "alpha", .. })
        ));
        assert!(Surface::new(1.0, 0.0, 1.0, 1.5).is_err());
        assert!(Surface::new(1.0, 1.0, 0.0, 1.5).is_err());
        assert!(Surface::new(1.0, 1.0, 1.0, 1.0).is_err());
    }
}
