//! Reference trajectories with analytic derivatives.
//!
//! * Joint sine: θ_i(t) = A_i sin(ω_i t + φ_i) + o_i, θ̇ and θ̈ analytic. Experiment 1 uses
//!   θ_exp = 0.5 sin(2t) literally (paper §5.2), so the reference starts at 0 with 1 rad/s while
//!   the joint is at rest: the initial transient is excluded by the steady-state window.
//! * Cartesian circle: p(t) = c + R (cos ϕ(t) u + sin ϕ(t) v) with orthonormal u, v spanning the
//!   plane. Smooth start: the phase speed ramps up with a smoothstep over T_r,
//!   ϕ̇(t) = Ω σ(t/T_r), σ(x) = 3x² − 2x³ (x ≤ 1), so ϕ(t) = ϕ0 + Ω T_r (x³ − x⁴/2) during the ramp
//!   and ϕ0 + Ω (T_r/2 + t − T_r) after it, ϕ̈ = Ω 6x(1−x)/T_r. The robot starts at rest at p(0)
//!   (springs in static equilibrium), so the reference is continuous in position, velocity and
//!   acceleration at t = 0. Joint values by closed-form IK, q̇ = J⁻¹ṗ, q̈ = J⁻¹(p̈ − J̇q̇).

use nsa_plant::kinematics::Kinematics;
use serde::{Deserialize, Serialize};

use crate::error::{check, ControlError};

/// Reference specification (from the experiment file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ReferenceSpec {
    /// Per-joint sines.
    JointSine {
        /// Amplitudes A_i [rad or m].
        amplitude: Vec<f64>,
        /// Angular frequencies ω_i [rad/s].
        omega: Vec<f64>,
        /// Phases φ_i \[rad\] (default 0).
        #[serde(default)]
        phase: Vec<f64>,
        /// Offsets o_i (default 0).
        #[serde(default)]
        offset: Vec<f64>,
    },
    /// Cartesian circle.
    CartesianCircle {
        /// Centre c \[m\].
        centre: [f64; 3],
        /// Radius R \[m\].
        radius: f64,
        /// Period 2π/Ω \[s\].
        period: f64,
        /// First in-plane unit vector u.
        u: [f64; 3],
        /// Second in-plane unit vector v (orthogonal to u).
        v: [f64; 3],
        /// Phase at t = 0, ϕ0 \[rad\].
        #[serde(default)]
        start_angle: f64,
        /// Ramp time T_r \[s\] of the smooth start (0: none).
        #[serde(default)]
        ramp_time: f64,
    },
}

/// A reference sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RefSample {
    /// Joint positions.
    pub q: [f64; 3],
    /// Joint velocities.
    pub qd: [f64; 3],
    /// Joint accelerations.
    pub qdd: [f64; 3],
    /// Cartesian position (circle only).
    pub p: Option<[f64; 3]>,
}

/// A validated reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reference {
    /// Sines.
    Sine {
        /// Number of joints.
        n: usize,
        /// Amplitudes.
        amplitude: [f64; 3],
        /// Frequencies.
        omega: [f64; 3],
        /// Phases.
        phase: [f64; 3],
        /// Offsets.
        offset: [f64; 3],
    },
    /// Circle.
    Circle {
        /// Kinematics.
        kin: Kinematics,
        /// Centre.
        centre: [f64; 3],
        /// Radius.
        radius: f64,
        /// Ω = 2π/period.
        omega: f64,
        /// u.
        u: [f64; 3],
        /// v.
        v: [f64; 3],
        /// ϕ0.
        start_angle: f64,
        /// T_r.
        ramp_time: f64,
    },
}

fn fill(name: &str, v: &[f64], n: usize, default: f64) -> Result<[f64; 3], ControlError> {
    if !(v.is_empty() || v.len() == n) {
        return Err(ControlError::JointCount {
            what: "reference vector",
            got: v.len(),
            expected: n,
        });
    }
    let mut out = [0.0; 3];
    for i in 0..n {
        out[i] = if v.is_empty() { default } else { v[i] };
        check(
            format!("reference.{name}[{i}]"),
            out[i],
            true,
            "must be finite",
        )?;
    }
    Ok(out)
}

impl Reference {
    /// Validate a spec for a plant with `n` joints (`kin` required for the circle).
    pub fn new(
        spec: &ReferenceSpec,
        n: usize,
        kin: Option<&Kinematics>,
    ) -> Result<Self, ControlError> {
        match spec {
            ReferenceSpec::JointSine {
                amplitude,
                omega,
                phase,
                offset,
            } => {
                if amplitude.len() != n {
                    return Err(ControlError::JointCount {
                        what: "reference.amplitude",
                        got: amplitude.len(),
                        expected: n,
                    });
                }
                Ok(Reference::Sine {
                    n,
                    amplitude: fill("amplitude", amplitude, n, 0.0)?,
                    omega: fill("omega", omega, n, 0.0)?,
                    phase: fill("phase", phase, n, 0.0)?,
                    offset: fill("offset", offset, n, 0.0)?,
                })
            }
            ReferenceSpec::CartesianCircle {
                centre,
                radius,
                period,
                u,
                v,
                start_angle,
                ramp_time,
            } => {
                let kin = *kin.ok_or(ControlError::JointCount {
                    what: "Cartesian circle reference (needs the 3-DOF robot)",
                    got: n,
                    expected: 3,
                })?;
                check(
                    "reference.radius".into(),
                    *radius,
                    *radius > 0.0,
                    "must be > 0",
                )?;
                check(
                    "reference.period".into(),
                    *period,
                    *period > 0.0,
                    "must be > 0",
                )?;
                check(
                    "reference.ramp_time".into(),
                    *ramp_time,
                    *ramp_time >= 0.0,
                    "must be >= 0",
                )?;
                let nu = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
                let nv = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                let dot = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
                check(
                    "reference.u".into(),
                    nu,
                    (nu - 1.0).abs() < 1e-9,
                    "must be a unit vector",
                )?;
                check(
                    "reference.v".into(),
                    nv,
                    (nv - 1.0).abs() < 1e-9,
                    "must be a unit vector",
                )?;
                check(
                    "reference.u.v".into(),
                    dot,
                    dot.abs() < 1e-9,
                    "u and v must be orthogonal",
                )?;
                let r = Reference::Circle {
                    kin,
                    centre: *centre,
                    radius: *radius,
                    omega: std::f64::consts::TAU / period,
                    u: *u,
                    v: *v,
                    start_angle: *start_angle,
                    ramp_time: *ramp_time,
                };
                // The whole circle must be reachable: check 360 points.
                for k in 0..360 {
                    let ph = k as f64 * std::f64::consts::TAU / 360.0;
                    let (c, s) = (ph.cos(), ph.sin());
                    let p: [f64; 3] =
                        std::array::from_fn(|i| centre[i] + radius * (c * u[i] + s * v[i]));
                    kin.inverse(&p).map_err(|e| ControlError::Reference {
                        t: f64::NAN,
                        source: e,
                    })?;
                }
                Ok(r)
            }
        }
    }

    /// Phase ϕ, ϕ̇, ϕ̈ of the circle with the smoothstep ramp.
    fn phase(t: f64, omega: f64, ramp: f64, start: f64) -> (f64, f64, f64) {
        if t <= 0.0 {
            return (start, if ramp > 0.0 { 0.0 } else { omega }, 0.0);
        }
        if ramp > 0.0 && t < ramp {
            let x = t / ramp;
            (
                start + omega * ramp * (x * x * x - 0.5 * x * x * x * x),
                omega * (3.0 * x * x - 2.0 * x * x * x),
                omega * 6.0 * x * (1.0 - x) / ramp,
            )
        } else {
            (start + omega * (0.5 * ramp + t - ramp), omega, 0.0)
        }
    }

    /// Evaluate at time t.
    pub fn sample(&self, t: f64) -> Result<RefSample, ControlError> {
        match self {
            Reference::Sine {
                n,
                amplitude,
                omega,
                phase,
                offset,
            } => {
                let mut r = RefSample::default();
                for i in 0..*n {
                    let (s, c) = (omega[i] * t + phase[i]).sin_cos();
                    r.q[i] = amplitude[i] * s + offset[i];
                    r.qd[i] = amplitude[i] * omega[i] * c;
                    r.qdd[i] = -amplitude[i] * omega[i] * omega[i] * s;
                }
                Ok(r)
            }
            Reference::Circle {
                kin,
                centre,
                radius,
                omega,
                u,
                v,
                start_angle,
                ramp_time,
            } => {
                let (ph, phd, phdd) = Self::phase(t, *omega, *ramp_time, *start_angle);
                let (s, c) = ph.sin_cos();
                let p: [f64; 3] =
                    std::array::from_fn(|i| centre[i] + radius * (c * u[i] + s * v[i]));
                // ṗ = R ϕ̇ (−s u + c v); p̈ = R ϕ̈ (−s u + c v) − R ϕ̇² (c u + s v).
                let pd: [f64; 3] = std::array::from_fn(|i| radius * phd * (-s * u[i] + c * v[i]));
                let pdd: [f64; 3] = std::array::from_fn(|i| {
                    radius * phdd * (-s * u[i] + c * v[i])
                        - radius * phd * phd * (c * u[i] + s * v[i])
                });
                let (q, qd, qdd) = kin
                    .inverse_motion(&p, &pd, &pdd)
                    .map_err(|e| ControlError::Reference { t, source: e })?;
                Ok(RefSample {
                    q,
                    qd,
                    qdd,
                    p: Some(p),
                })
            }
        }
    }
}
