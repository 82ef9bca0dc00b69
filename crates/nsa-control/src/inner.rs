//! Inner spring-torque loop: makes the elastic element deliver the commanded τ_k*.
//!
//! Eq. (7) says R1R2(τ_m − J_eq θ̈_r − b_eq θ̇_r) = τ_k: the motor torque reaches the link only
//! through the spring. So the outer laws (TSM, PD) command a spring torque τ_k*, and this loop
//! turns it into a motor torque:
//!
//! 1. desired deflection φ* = τ_s⁻¹(τ_k*) by the inverse of the nominal static curve
//!    (hysteresis, spring damping and curve errors are left to the outer loop);
//! 2. desired motor angle θ_r* = (θ̃_l + φ*)/f with f = ℓ/(R1R2) (θ̃_l: link encoder reading),
//!    desired motor speed θ̇_r* = (θ̂̇_l + φ̂̇*)/f (φ̂̇*: filtered backward difference of φ*);
//! 3. τ_m = f τ_k* + J_eq θ̈_ff/f + b_eq θ̇_r* + K_p (θ_r* − θ̃_r) + K_d (θ̇_r* − θ̂̇_r), saturated at
//!    ±τ_max; the feed-forward is Eq. (7) solved for τ_m with θ̈_r ≈ θ̈_ff/f (θ̈_ff = reference link
//!    acceleration, the same for both outer laws).
//!
//! The position error θ_r* − θ̃_r is clamped to ±τ_max/K_p (anti-windup): when the motor
//! saturates, the loop keeps matching speed instead of winding up. Without this, the soft,
//! heavily geared NSA (reflected rotor inertia J_eq (R1R2)² ≈ 10 J_l) falls into a large
//! saturated limit cycle after a transient.
//!
//! Gains from a bandwidth ω_m and damping ζ on the motor inertia: K_p = J_eq ω_m², K_d = 2ζω_m J_eq.
//! At T_s = 1 ms, ω_m = 150–250 rad/s keeps ω_m T_s ≤ 0.25 (ZOH and filter phase lag tolerable).

use serde::{Deserialize, Serialize};

use crate::error::{check, ControlError};
use crate::model::DriveModel;

/// Inner-loop settings (common to all joints; the gains scale with each J_eq).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InnerGains {
    /// Motor position loop bandwidth ω_m [rad/s].
    pub bandwidth: f64,
    /// Damping ratio ζ.
    pub damping_ratio: f64,
    /// Cut-off of the φ* rate filter \[Hz\].
    pub deflection_rate_cutoff_hz: f64,
}

impl InnerGains {
    /// Validate.
    pub fn validate(&self) -> Result<(), ControlError> {
        check(
            "inner.bandwidth".into(),
            self.bandwidth,
            self.bandwidth > 0.0,
            "must be > 0",
        )?;
        check(
            "inner.damping_ratio".into(),
            self.damping_ratio,
            self.damping_ratio > 0.0,
            "must be > 0",
        )?;
        check(
            "inner.deflection_rate_cutoff_hz".into(),
            self.deflection_rate_cutoff_hz,
            self.deflection_rate_cutoff_hz > 0.0,
            "must be > 0",
        )
    }
}

/// Measured and estimated quantities of one joint at a sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointSignals {
    /// Link encoder reading θ̃_l.
    pub q: f64,
    /// Estimated link velocity θ̂̇_l.
    pub qd: f64,
    /// Motor encoder reading θ̃_r.
    pub theta_r: f64,
    /// Estimated motor velocity θ̂̇_r.
    pub omega_r: f64,
    /// Estimated motor acceleration θ̂̈_r.
    pub alpha_r: f64,
}

/// Result of the inner loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct InnerOutput {
    /// Motor torque before saturation.
    pub tau_m: f64,
    /// Desired deflection φ*.
    pub phi_star: f64,
    /// Desired motor angle θ_r*.
    pub theta_r_star: f64,
    /// The position term K_p (θ_r* − θ̃_r) before its clamp to ±τ_max.
    pub position_term: f64,
}

/// Desired deflection φ* = τ_s⁻¹(τ_k*).
#[inline]
pub fn desired_deflection(drive: &DriveModel, tau_k_star: f64) -> f64 {
    drive.coupling.deflection_for_torque(tau_k_star)
}

/// The desired deflection of the actuator-aware law (`tsm-aware`), departing from step 1:
/// the NSA curve inverted exactly at the operating point and linearly (its local stiffness)
/// for the feedback.
///
/// From a 20 mrad offset the corrected TSM's feedback swings τ_k* of joint 2 through the soft
/// end of the NSA curve, where the exact inverse φ* = τ_s⁻¹(τ_k*) moves far: its
/// describing-function gain is up to 3.6 × the tangent's, the demanded motor angle jumps
/// 45 × the anti-windup range e_max, the clamp of step 3 turns the position term into a relay
/// and the loop limit-cycles at 7 Hz (docs/src/paper/joint2-limit-cycle.md; with a linear
/// controller curve the cycle does not start). Here, with the operating point
/// τ_ff = M̂(q) θ̈_exp + Ĉ(q, q̇) q̇ + ĝ(q) + B̂ q̇ (the model torque of the reference's
/// acceleration, no feedback; `tau_ff`) and its deflection φ_ff = τ_s⁻¹(τ_ff),
///
/// φ* = φ_ff + Δφ, Δφ the smaller in magnitude of (τ_k* − τ_ff)/k_s(φ_ff) (k_s = dτ_s/dφ,
/// the local tangent stiffness) and τ_s⁻¹(τ_k*) − φ_ff (the exact inverse):
///
/// a gain schedule on the local stiffness, so the loop gain from the TSM's feedback to the
/// demanded deflection never exceeds 1/k_s at the operating point, whatever the feedback's
/// amplitude. On the hardening NSA curve the linear step is the smaller one when the
/// feedback moves toward the soft end (toward zero torque: where the exact inverse moves
/// far), the exact one when it moves toward the stiff end (where the linear step would ask
/// for more deflection than the spring needs: joint 1, which works at zero torque, keeps
/// the exact inverse of the corrected TSM).
/// The feed-forward of step 3 takes the spring torque of that deflection, τ_s(φ*) (τ_k* to
/// first order in the feedback), so the inner loop is fed the torque it is asked to deliver.
///
/// Returns (φ*, τ_s(φ*)).
pub fn scheduled_deflection(drive: &DriveModel, tau_k_star: f64, tau_ff: f64) -> (f64, f64) {
    let phi_ff = desired_deflection(drive, tau_ff);
    let linear = phi_ff + (tau_k_star - tau_ff) / drive.coupling.stiffness(phi_ff);
    let exact = desired_deflection(drive, tau_k_star);
    let phi = if (linear - phi_ff).abs() < (exact - phi_ff).abs() {
        linear
    } else {
        exact
    };
    (phi, drive.coupling.static_torque(phi))
}

/// The motor torque of step 3 (see the module docs).
#[inline]
pub fn motor_torque(
    drive: &DriveModel,
    gains: &InnerGains,
    y: &JointSignals,
    tau_k_star: f64,
    phi_star: f64,
    phi_star_rate: f64,
    qdd_ff: f64,
) -> InnerOutput {
    let f = drive.drive_factor;
    let kp = drive.j_eq * gains.bandwidth * gains.bandwidth;
    let kd = 2.0 * gains.damping_ratio * gains.bandwidth * drive.j_eq;
    let theta_r_star = (y.q + phi_star) / f;
    let omega_r_star = (y.qd + phi_star_rate) / f;
    // Clamp the position error so the proportional term alone cannot exceed the torque limit:
    // under saturation the loop then keeps matching speed (damping) instead of winding up.
    let e_max = drive.torque_limit / kp;
    let pos_err = (theta_r_star - y.theta_r).clamp(-e_max, e_max);
    let tau_m = f * tau_k_star
        + drive.j_eq * qdd_ff / f
        + drive.b_eq * omega_r_star
        + kp * pos_err
        + kd * (omega_r_star - y.omega_r);
    InnerOutput {
        tau_m,
        phi_star,
        theta_r_star,
        position_term: kp * (theta_r_star - y.theta_r),
    }
}
