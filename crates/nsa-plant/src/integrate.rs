//! Time integrators for ẋ = f(t, x) on fixed-size arrays (no allocation).
//!
//! * [`rk4`]: classical 4th-order Runge–Kutta over [t, t+h] with n = ⌈h / max_substep⌉ equal
//!   substeps (so any h > 0 is integrated exactly the same way, whatever the caller's step).
//! * [`dopri5`]: Dormand–Prince 5(4) with embedded error estimate, PI-free standard step-size
//!   control, ending exactly at t + h (the last step is clipped).

use serde::{Deserialize, Serialize};

/// Which integrator the plant uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Integrator {
    /// Fixed-step RK4 with n = ⌈h / max_substep⌉ equal substeps.
    Rk4 {
        /// Largest allowed substep \[s\].
        max_substep: f64,
    },
    /// Adaptive Dormand–Prince 5(4).
    Dopri5 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
        /// Largest allowed internal step \[s\].
        max_step: f64,
    },
}

impl Default for Integrator {
    fn default() -> Self {
        Integrator::Rk4 {
            max_substep: 2.5e-4,
        }
    }
}

/// Failure of the adaptive integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IntegratorFailure {
    /// Step size fell below the minimum.
    StepTooSmall,
    /// Too many steps for one call.
    TooManySteps,
    /// The right-hand side returned a non-finite value.
    NonFinite,
}

/// `x` (a time or a step, in s) rounded to the nearest whole nanosecond when it lies within
/// 10 ps of one, else `x` unchanged.
///
/// Masters compute communication points differently: t_k = t0 + k·h, an accumulated
/// t_{k+1} = t_k + h (11.999999999998789 after 12 000 steps of 1 ms), or a step passed as
/// the difference t_{k+1} − t_k of grid times (h = 0.0010000000000001119). All of these
/// differ from the intended value only in the last bits, and a plant that integrated with
/// them would drift apart bit by bit and, through the encoders' quantisation, by whole
/// counts. Snapping makes the plant's step and clock the same for all of them. A step that is
/// not a whole number of nanoseconds to 10 ps (h = 1/3 ms, say) is used as given.
#[inline]
pub fn snap_time(x: f64) -> f64 {
    let ns = x * 1e9;
    let n = ns.round();
    if (ns - n).abs() <= 1e-2 {
        n / 1e9
    } else {
        x
    }
}

/// Number of RK4 substeps for a step h: n = ⌈h / max_substep⌉ (at least 1).
#[inline]
pub fn rk4_substeps(h: f64, max_substep: f64) -> usize {
    let n = (h / max_substep).ceil();
    if n.is_finite() && n >= 1.0 {
        n as usize
    } else {
        1
    }
}

/// Classical RK4 over [t0, t0 + h] with `n` equal substeps, in place.
pub fn rk4<const N: usize, F>(mut f: F, t0: f64, x: &mut [f64; N], h: f64, n: usize)
where
    F: FnMut(f64, &[f64; N], &mut [f64; N]),
{
    let n = n.max(1);
    let dt = h / n as f64;
    let mut k1 = [0.0; N];
    let mut k2 = [0.0; N];
    let mut k3 = [0.0; N];
    let mut k4 = [0.0; N];
    let mut tmp = [0.0; N];
    for i in 0..n {
        let t = t0 + dt * i as f64;
        f(t, x, &mut k1);
        for j in 0..N {
            tmp[j] = x[j] + 0.5 * dt * k1[j];
        }
        f(t + 0.5 * dt, &tmp, &mut k2);
        for j in 0..N {
            tmp[j] = x[j] + 0.5 * dt * k2[j];
        }
        f(t + 0.5 * dt, &tmp, &mut k3);
        for j in 0..N {
            tmp[j] = x[j] + dt * k3[j];
        }
        f(t + dt, &tmp, &mut k4);
        for j in 0..N {
            x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
}

// Dormand–Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Error coefficients b − b* (5th minus 4th order weights).
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// Statistics of one adaptive integration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AdaptiveStats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
}

/// Adaptive Dormand–Prince 5(4) from t0 to t0 + h, in place. The local error of every accepted
/// step satisfies ‖err_i / (atol + rtol·max(|x_i|, |x_new,i|))‖_RMS ≤ 1.
#[allow(clippy::too_many_arguments)]
pub fn dopri5<const N: usize, F>(
    mut f: F,
    t0: f64,
    x: &mut [f64; N],
    h: f64,
    rtol: f64,
    atol: f64,
    max_step: f64,
    h_init: Option<f64>,
) -> Result<AdaptiveStats, IntegratorFailure>
where
    F: FnMut(f64, &[f64; N], &mut [f64; N]),
{
    let t_end = t0 + h;
    let mut t = t0;
    let mut dt = h_init.unwrap_or(h).min(h).min(max_step);
    let mut k = [[0.0; N]; 7];
    let mut tmp = [0.0; N];
    let mut xn = [0.0; N];
    let mut stats = AdaptiveStats::default();
    let h_min = 1e-14 * (1.0 + t0.abs());
    f(t, x, &mut k[0]);
    let mut steps = 0usize;
    while t < t_end {
        steps += 1;
        if steps > 1_000_000 {
            return Err(IntegratorFailure::TooManySteps);
        }
        let last = t + dt >= t_end - 1e-15 * (1.0 + t_end.abs());
        if last {
            dt = t_end - t;
        }
        for j in 0..N {
            tmp[j] = x[j] + dt * A21 * k[0][j];
        }
        f(t + C2 * dt, &tmp, &mut k[1]);
        for j in 0..N {
            tmp[j] = x[j] + dt * (A31 * k[0][j] + A32 * k[1][j]);
        }
        f(t + C3 * dt, &tmp, &mut k[2]);
        for j in 0..N {
            tmp[j] = x[j] + dt * (A41 * k[0][j] + A42 * k[1][j] + A43 * k[2][j]);
        }
        f(t + C4 * dt, &tmp, &mut k[3]);
        for j in 0..N {
            tmp[j] = x[j] + dt * (A51 * k[0][j] + A52 * k[1][j] + A53 * k[2][j] + A54 * k[3][j]);
        }
        f(t + C5 * dt, &tmp, &mut k[4]);
        for j in 0..N {
            tmp[j] = x[j]
                + dt * (A61 * k[0][j]
                    + A62 * k[1][j]
                    + A63 * k[2][j]
                    + A64 * k[3][j]
                    + A65 * k[4][j]);
        }
        f(t + dt, &tmp, &mut k[5]);
        for j in 0..N {
            xn[j] = x[j]
                + dt * (B1 * k[0][j] + B3 * k[2][j] + B4 * k[3][j] + B5 * k[4][j] + B6 * k[5][j]);
        }
        f(t + dt, &xn, &mut k[6]);
        let mut err2 = 0.0;
        for j in 0..N {
            let e = dt
                * (E1 * k[0][j]
                    + E3 * k[2][j]
                    + E4 * k[3][j]
                    + E5 * k[4][j]
                    + E6 * k[5][j]
                    + E7 * k[6][j]);
            let sc = atol + rtol * x[j].abs().max(xn[j].abs());
            err2 += (e / sc) * (e / sc);
        }
        let err = (err2 / N as f64).sqrt();
        if !err.is_finite() {
            if dt <= h_min {
                return Err(IntegratorFailure::NonFinite);
            }
            dt *= 0.25;
            stats.rejected += 1;
            continue;
        }
        if err <= 1.0 {
            t = if last { t_end } else { t + dt };
            *x = xn;
            k[0] = k[6];
            stats.accepted += 1;
            let fac = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            dt = (dt * fac).min(max_step);
        } else {
            stats.rejected += 1;
            dt *= (0.9 * err.powf(-0.2)).clamp(0.2, 1.0);
            if dt < h_min {
                return Err(IntegratorFailure::StepTooSmall);
            }
        }
    }
    Ok(stats)
}
