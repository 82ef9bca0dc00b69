//! The parts of the actuator-aware TSM (`tsm-aware`, [`crate::TsmMode::ActuatorAware`]) that
//! `tsm` does not have, and the design criterion they answer: the encoder count gain.
//!
//! # The count gain
//! One count Δ of a link encoder moves the motor-torque command of the same joint, at a
//! sample where the loop sits on the surface (e = ė = 0, s = 0, inside the boundary layer),
//! by ([`link_count_gain`], exact for the law; the spring step linearised):
//!
//! * the velocity estimate the law reads moves by λ Δ/T_s (`tsm`: the link filter of
//!   [`crate::estimator`], λ = λ_l; `tsm-aware`: that filter followed by a second stage at
//!   the same cut-off, λ = λ_l²), so ė moves by −λΔ/T_s and e by −Δ;
//! * Eq. (13) and the corrected Eq. (15) turn them into Δa = −Δë*, ë* = (−α̃s − β̃ψ(s) −
//!   αė)/(β + χγ|ė|^(γ−1)) (inside the layer ψ(s) = s/δ, so about ((α̃ + β̃/δ)β + α)/β per
//!   unit of ė: 80 on the robot's joint 1);
//! * τ_k* = M̂_ii a + b̂_l q̇ moves by M̂_ii Δa + b̂_l λΔ/T_s (the gravity and Coriolis terms'
//!   change over one count is below 1 % and left out), the inverse spring curve turns it into
//!   Δφ* = Δτ_k*/k_s(φ_op), and the inner loop of [`crate::inner`] (step 3) into
//!   Δτ_m = f Δτ_k* + K_p clamp((Δ + Δφ*)/f, ±τ_max/K_p) + (K_d + b_eq)(λΔ/T_s + λ_φ Δφ*/T_s)/f
//!   (from a position error of 0; the clamp is step 3's anti-windup).
//!
//! The factor 1/f = R1R2/ℓ (200 on the NSA joints) and K_p multiply the deflection step, so
//! with the robot's 2^17 link encoder one count moves joint 1's command by about half of
//! τ_max under `tsm` (tested against the controller itself), and the encoder's noise
//! (0.2–1 count) makes the motor chatter and saturate. The count gain is the design
//! criterion of the law's velocity estimate below.
//!
//! # Departures of `tsm-aware` from `tsm` (the paper's Eq. (13)–(16), corrected)
//! 1. **The velocity the law reads** passes the link filter of [`crate::estimator`] twice
//!    (a second first-order stage at the same cut-off): θ̂̇_l,2 ← θ̂̇_l,2 + λ_l (θ̂̇_l − θ̂̇_l,2).
//!    The law, the model torque and the inner loop's θ̇_r* read it. One count moves it by
//!    λ_l² Δ/T_s instead of λ_l Δ/T_s (λ_l = 0.145 at 25 Hz and 1 kHz: 6.9 × less), and the
//!    estimate's noise above the cut-off falls with the second order instead of staying
//!    flat; the price is a second lag of the same size (13° at 6 Hz, the loop's crossover).
//! 2. **Integral action** on the surface: τ_k* gains a torque τ_I, τ̇_I = κ_I M̂_ii(q) s with
//!    κ_I = k²/16, k = α̃ + β̃/δ (the decay rate of s inside the layer, Eq. (16)). Inside the
//!    layer and against a constant unmodelled torque w (a payload's weight, Coulomb
//!    friction), ṡ = −k s − β(τ_I − w)/M̂_ii, so s̈ + k ṡ + βκ_I s = 0 (β = 1 on the shipped
//!    joints): poles at k(−1 ± √(1 − 4βκ_I/k²))/2 = −0.067 k and −0.93 k, the reaching
//!    law's own pole nearly kept and a slow pole (0.3 s on joint 2) that removes the steady
//!    error of an unmodelled load, which the proportional TSM leaves (the error of `tsm`
//!    grows with the payload). The integral runs on the operating point of the scheduled
//!    deflection ([`crate::inner::scheduled_deflection`]) too: the spring's tangent is taken
//!    where the spring works under the true load.
//! 3. **Anti-windup by conditional integration**: τ_I holds while the motor command, or
//!    the inner loop's position term K_p (θ_r* − θ̃_r) before its clamp to ±τ_max, is
//!    beyond τ_max in the direction the integration pushes (τ_I, τ_k*, φ*, θ_r* and τ_m all
//!    grow with s on the joint's own channel, since M̂ is diagonal and positive, k_s > 0 and
//!    K_p/f > 0), and |τ_I| never exceeds τ_max/f, the static link torque the drive can
//!    hold at its torque limit (Eq. (7) at rest: τ_k = R1R2 τ_m/ℓ). The clamp of the
//!    position term is the actuator's first saturation: on a light arm at raised encoder
//!    noise it binds for most of the window while the motor command is beyond τ_max for a
//!    small part of it, and an integral held by the motor's limit alone winds up under the
//!    clamp and moves the scheduled deflection's operating point toward the soft end of the
//!    spring (docs/src/paper/aware-law.md).

use crate::inner::InnerGains;
use crate::model::DriveModel;
use crate::tsm::{ReachingLaw, TsmParams};

/// κ_I/k² of departure 2: the slow pole at 0.032 k, the fast one at 0.97 k.
pub const INTEGRAL_RATIO: f64 = 1.0 / 32.0;

/// The second velocity stage's cut-off over the link filter's (departure 1).
pub const SECOND_STAGE_RATIO: f64 = 2.0;

/// k = α̃ + β̃/δ: the rate at which s decays inside the boundary layer (Eq. (16)).
#[inline]
pub fn layer_rate(p: &TsmParams) -> f64 {
    p.alpha_t + p.beta_t / p.delta
}

/// κ_I = k²/16 (departure 2), in 1/s².
#[inline]
pub fn integral_gain(p: &TsmParams) -> f64 {
    let k = layer_rate(p);
    INTEGRAL_RATIO * k * k
}

/// The bound of τ_I: τ_max/f, the static link torque the drive holds at its torque limit.
#[inline]
pub fn integral_limit(drive: &DriveModel) -> f64 {
    drive.torque_limit / drive.drive_factor
}

/// The second stage of the law's velocity estimate (departure 1): v₂ ← v₂ + λ (v − v₂).
#[inline]
pub fn second_stage(v2: f64, v: f64, lambda: f64) -> f64 {
    v2 + lambda * (v - v2)
}

/// The next τ_I (departures 2 and 3): τ_I + T_s κ_I m s, held when the command `tau_m`
/// (before the limit) is beyond τ_max in the direction s pushes, or when the inner loop's
/// position term `pos_term` = K_p (θ_r* − θ̃_r) (before its clamp) is beyond its clamp
/// τ_max in that direction, and clipped to ±[`integral_limit`].
#[inline]
pub fn integrate(
    p: &TsmParams,
    drive: &DriveModel,
    tau_i: f64,
    (s, inertia, ts): (f64, f64, f64),
    (tau_m, pos_term): (f64, f64),
) -> f64 {
    let beyond = |u: f64| u.abs() > drive.torque_limit && s * u > 0.0;
    if beyond(tau_m) || beyond(pos_term) {
        return tau_i;
    }
    let limit = integral_limit(drive);
    (tau_i + ts * integral_gain(p) * inertia * s).clamp(-limit, limit)
}

/// What [`link_count_gain`] needs of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountGainInputs<'a> {
    /// The joint's TSM parameters.
    pub law: &'a TsmParams,
    /// The reaching law.
    pub reaching: ReachingLaw,
    /// The joint's drive (controller's model).
    pub drive: &'a DriveModel,
    /// The inner loop.
    pub inner: &'a InnerGains,
    /// M̂_ii at the pose (single joint: Ĵ_l).
    pub inertia: f64,
    /// The spring's operating deflection φ_op (its tangent k_s(φ_op) turns Δτ_k* into Δφ*).
    pub phi_op: f64,
    /// How far one sample's velocity estimate moves per unit of (Δx/T_s): λ_l (`tsm`),
    /// λ_l² (`tsm-aware`).
    pub lambda_law: f64,
    /// The φ* rate filter's λ_φ.
    pub lambda_phi: f64,
    /// T_s \[s\].
    pub ts: f64,
    /// One count of the link encoder Δ \[rad or m\].
    pub count: f64,
}

/// The deflection step of one count against the inner loop's clamp: |Δθ_r*| K_p/τ_max for
/// `c` (≥ 1: one count drives the position term of step 3 into its clamp, where it acts as a
/// relay).
pub fn clamp_ratio(c: &CountGainInputs<'_>) -> f64 {
    let (_, _, _, dtheta, kp) = deflection_step(c);
    (dtheta * kp / c.drive.torque_limit).abs()
}

/// The weight w of the second velocity stage (departure 1): 0 where one count moves the
/// position term by at most 3/4 of its clamp through the one-stage estimate, 1 where it
/// reaches the clamp, linear between: v_law = v₁ + w (v₂ − v₁).
pub fn second_stage_weight(one_stage: &CountGainInputs<'_>) -> f64 {
    (4.0 * clamp_ratio(one_stage) - 3.0).clamp(0.0, 1.0)
}

/// One count's steps: (Δq̇ of the estimate, Δτ_k*, Δφ*, Δθ_r* unclamped, K_p).
fn deflection_step(c: &CountGainInputs<'_>) -> (f64, f64, f64, f64, f64) {
    let p = c.law;
    let dr = c.drive;
    let dq = c.count;
    let dqd = c.lambda_law * dq / c.ts;
    // e = θ_exp − θ̃_l and ė = θ̇_exp − θ̂̇_l fall by one count and by λΔ/T_s.
    let da = -p.required_error_acceleration(-dq, -dqd, c.reaching);
    let dtau_k = c.inertia * da + dr.link_damping * dqd;
    let dphi = dtau_k / dr.coupling.stiffness(c.phi_op);
    let kp = dr.j_eq * c.inner.bandwidth * c.inner.bandwidth;
    (dqd, dtau_k, dphi, (dq + dphi) / dr.drive_factor, kp)
}

/// Δτ_m for one link-encoder count more, at a sample on the surface (e = ė = 0) with the
/// motor state unchanged (see the module docs; signed: a count up lowers the command where
/// the deflection term dominates).
pub fn link_count_gain(c: &CountGainInputs<'_>) -> f64 {
    let dr = c.drive;
    let (dqd, dtau_k, dphi, dtheta, kp) = deflection_step(c);
    let kd = 2.0 * c.inner.damping_ratio * c.inner.bandwidth * dr.j_eq;
    let domega = (dqd + c.lambda_phi * dphi / c.ts) / dr.drive_factor;
    // The position error starts at 0 and is clamped to ±τ_max/K_p (step 3's anti-windup).
    let e_max = dr.torque_limit / kp;
    dr.drive_factor * dtau_k + kp * dtheta.clamp(-e_max, e_max) + (kd + dr.b_eq) * domega
}
