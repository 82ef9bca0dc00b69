//! Time integrators for ẋ = f(t, x) on fixed-size arrays (no allocation).
//!
//! * [`rk4`]: classical 4th-order Runge–Kutta over [t, t+h] with n = ⌈h / max_substep⌉ equal
//!   substeps (so any h > 0 is integrated exactly the same way, whatever the caller's step).
//! * [`dopri5`]: Dormand–Prince 5(4) with embedded error estimate, PI-free standard step-size
//!   control, ending exactly at t + h (the last step is clipped).
//! * [`rk4_events`]: RK4 that stops at the sign changes of switching functions g(x) (the
//!   instants where f is not smooth) and restarts there, so that each step between two events
//!   integrates a smooth right-hand side and keeps RK4's order.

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
    /// RK4 with the non-smooth instants located as events ([`rk4_events`]): each macro step
    /// is split into n = ⌈h / max_step⌉ equal segments, each integrated by one RK4 step that
    /// is cut at the first sign change of a switching function and restarted there.
    Rk4Events {
        /// Largest segment between two restarts \[s\].
        max_step: f64,
        /// Most events one segment locates; after that its rest is integrated by
        /// `fallback_substeps` equal RK4 substeps per segment length, without events.
        max_events: usize,
        /// RK4 substeps per segment length of the fallback.
        fallback_substeps: usize,
        /// Half-width of the band about zero motor velocity, in multiples of the motor
        /// friction's smoothing velocity ε, in which its smoothed sgn is steep: its edges are
        /// events, and inside it the steps are at most a `band_substeps`-th of a segment
        /// (0: no band, zero motor velocity is the event).
        band: f64,
        /// Steps per segment length inside the band.
        band_substeps: usize,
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

impl Integrator {
    /// The event-locating RK4 ([`rk4_events`]) with one RK4 step per 1 ms between events, at
    /// most [`MAX_EVENTS_PER_SEGMENT`] events per segment, and the fallback of today's
    /// 4 substeps.
    pub const RK4_EVENTS: Integrator = Integrator::Rk4Events {
        max_step: 1e-3,
        max_events: MAX_EVENTS_PER_SEGMENT,
        fallback_substeps: 4,
        band: 1.0,
        band_substeps: 2,
    };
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

/// Events one segment of [`rk4_events`] locates at most (the [`Integrator::RK4_EVENTS`]
/// setting); more switching in one segment (a velocity chattering about zero) falls back to
/// substepped RK4.
pub const MAX_EVENTS_PER_SEGMENT: usize = 8;
/// The largest `max_events` an integrator setting may ask for.
pub const MAX_EVENTS_LIMIT: usize = 64;
/// Illinois iterations per located event (each one evaluation of the dense output, no
/// right-hand side); the bracket is then narrower than [`EVENT_TOLERANCE`] in all cases met.
pub const MAX_ROOT_ITERATIONS: usize = 60;
/// Newton corrections of a located event along the trajectory (each one evaluation).
pub const NEWTON_CORRECTIONS: usize = 2;
/// Width of the bracket, as a fraction of the segment, at which the Illinois iteration stops.
pub const EVENT_TOLERANCE: f64 = 1e-12;

/// Why a segment of [`rk4_events`] was finished by substepped RK4 instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fallback {
    /// More sign changes than `max_events` in one segment.
    TooManyEvents,
    /// More trial steps in one segment than its events and band steps can need.
    TooManyTrials,
}

/// What one call of [`rk4_events`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EventStats {
    /// Right-hand-side evaluations.
    pub evaluations: usize,
    /// Events located (and restarted at).
    pub events: usize,
    /// Segments finished by the substepped fallback, and why (the last reason).
    pub fallbacks: usize,
    /// The reason of the last fallback.
    pub fallback: Option<Fallback>,
    /// Time of the first event located, if any.
    pub first_event: Option<f64>,
}

#[inline]
fn sign(v: f64) -> i8 {
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}

/// RK4's continuous extension of order 3 at θ ∈ [0, 1] of a step of length dt from x0 with
/// stages k (no extra evaluation): x0 + dt (b1 k1 + b2 k2 + b3 k3 + b4 k4) with
/// b1 = θ − 3θ²/2 + 2θ³/3, b2 = b3 = θ² − 2θ³/3, b4 = −θ²/2 + 2θ³/3 (Hairer, Nørsett and
/// Wanner, Solving ODEs I, §II.6). At θ = 1 it is the RK4 step.
#[inline]
pub fn rk4_dense<const N: usize>(
    x0: &[f64; N],
    k: &[[f64; N]; 4],
    dt: f64,
    theta: f64,
) -> [f64; N] {
    let t2 = theta * theta;
    let t3 = t2 * theta;
    let b1 = theta - 1.5 * t2 + 2.0 / 3.0 * t3;
    let b23 = t2 - 2.0 / 3.0 * t3;
    let b4 = -0.5 * t2 + 2.0 / 3.0 * t3;
    std::array::from_fn(|j| x0[j] + dt * (b1 * k[0][j] + b23 * (k[1][j] + k[2][j]) + b4 * k[3][j]))
}

/// The root of φ on [a, b] with φ(a) = fa and φ(b) = fb of opposite signs, by the Illinois
/// variant of regula falsi, at most `max_iter` evaluations of φ. Returns the end of the final
/// bracket on b's side (the first point found past the root), so a restart there is past the
/// switching instant.
pub fn illinois(
    mut phi: impl FnMut(f64) -> f64,
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
    tol: f64,
    max_iter: usize,
) -> f64 {
    let mut last = 0i8;
    for _ in 0..max_iter {
        if (b - a).abs() <= tol {
            break;
        }
        let mut c = (a * fb - b * fa) / (fb - fa);
        if !(c > a.min(b) && c < a.max(b)) {
            c = 0.5 * (a + b);
        }
        let fc = phi(c);
        if fc == 0.0 {
            return c;
        }
        if sign(fc) == sign(fb) {
            b = c;
            fb = fc;
            if last == -1 {
                fa *= 0.5;
            }
            last = -1;
        } else {
            a = c;
            fa = fc;
            if last == 1 {
                fb *= 0.5;
            }
            last = 1;
        }
    }
    b
}

/// One classical RK4 step of length dt from (t, x) whose first stage k\[0\] = f(t, x) is
/// given: fills k\[1..4\] and returns the new state.
#[inline]
fn rk4_stages<const N: usize, F>(
    f: &mut F,
    t: f64,
    x: &[f64; N],
    dt: f64,
    k: &mut [[f64; N]; 4],
) -> [f64; N]
where
    F: FnMut(f64, &[f64; N], &mut [f64; N]),
{
    let mut tmp = [0.0; N];
    for j in 0..N {
        tmp[j] = x[j] + 0.5 * dt * k[0][j];
    }
    f(t + 0.5 * dt, &tmp, &mut k[1]);
    for j in 0..N {
        tmp[j] = x[j] + 0.5 * dt * k[1][j];
    }
    f(t + 0.5 * dt, &tmp, &mut k[2]);
    for j in 0..N {
        tmp[j] = x[j] + dt * k[2][j];
    }
    f(t + dt, &tmp, &mut k[3]);
    std::array::from_fn(|j| x[j] + dt / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]))
}

/// The settings of one [`rk4_events`] call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventSettings {
    /// Equal segments the step is cut into (at least 1).
    pub segments: usize,
    /// Most events one segment locates.
    pub max_events: usize,
    /// RK4 substeps per segment length of the fallback.
    pub fallback_substeps: usize,
    /// Steps per segment length while `fine(x)` holds.
    pub fine_substeps: usize,
}

/// The most right-hand-side evaluations one segment of [`rk4_events`] takes with settings
/// `set`: 1 + (7 + [`NEWTON_CORRECTIONS`]) T + 4 fallback_substeps,
/// T = 2 (max_events + fine_substeps + 2).
pub fn max_evaluations(set: &EventSettings) -> usize {
    let trials = 2 * (set.max_events + set.fine_substeps.max(1) + 2);
    1 + (7 + NEWTON_CORRECTIONS) * trials + 4 * set.fallback_substeps.max(1)
}

/// The rest of a segment by ⌈substeps · rest / seg⌉ equal RK4 substeps; returns the
/// evaluations.
fn fallback<const N: usize, F>(
    f: &mut F,
    t: f64,
    x: &mut [f64; N],
    rest: f64,
    seg: f64,
    substeps: usize,
) -> usize
where
    F: FnMut(f64, &[f64; N], &mut [f64; N]),
{
    let n = ((substeps.max(1) as f64 * rest / seg).ceil() as usize).clamp(1, substeps.max(1));
    rk4(f, t, x, rest, n);
    4 * n
}

/// RK4 over [t0, t0 + h] in `segments` equal segments, each integrated by RK4 steps that stop
/// at the non-smooth instants of f and restart there, in place.
///
/// `g(x)` returns the switching functions: f is smooth wherever no g_j(x) changes sign (a
/// kink of f at g_j = 0, such as |v|, or the edge of a band where f is steep). A step from t to
/// the segment's end t_e (or, while `fine(x)` holds at its start, of at most a
/// `fine_substeps`-th of the segment) is tried with one RK4 step; if some g_j has strictly
/// opposite signs at its two ends, the first such instant is located on RK4's continuous
/// extension of order 3 (no extra evaluation) by at most [`MAX_ROOT_ITERATIONS`] Illinois
/// steps, the step is redone from t to that instant (reusing f(t, x)), the instant of a
/// kink (`kinks[j]`) is refined by at most [`NEWTON_CORRECTIONS`] Newton steps on g_j along
/// the trajectory (the extension's stages straddle the kink, so it is only O(dt²) accurate
/// there), and the integration restarts there. A function that is not a kink (the edge of a
/// band where f is steep but smooth, after which only the step length changes) is not
/// refined: there the extension is accurate to its order, and an Euler move along a stiff
/// mode would not be. The function that has just switched is not watched on the next step (so
/// a restart that rounding puts on the old side cannot trigger it again). A sign change that
/// goes and comes back within one step (a graze) is integrated through, as fixed-step RK4 does.
///
/// Every call is bounded: after `max_events` events in one segment
/// ([`Fallback::TooManyEvents`]), or after T = 2 (max_events + fine_substeps + 2) trial steps
/// ([`Fallback::TooManyTrials`]; events and band steps need fewer), the segment's rest is
/// integrated by ⌈fallback_substeps · rest / segment⌉ equal RK4 substeps without events. A
/// segment so costs at most 1 + (7 + [`NEWTON_CORRECTIONS`]) T + 4 fallback_substeps
/// evaluations ([`max_evaluations`]).
#[allow(clippy::too_many_arguments)]
pub fn rk4_events<const N: usize, const S: usize, F, G, B>(
    mut f: F,
    g: G,
    kinks: [bool; S],
    fine: B,
    t0: f64,
    x: &mut [f64; N],
    h: f64,
    set: EventSettings,
) -> EventStats
where
    F: FnMut(f64, &[f64; N], &mut [f64; N]),
    G: Fn(&[f64; N]) -> [f64; S],
    B: Fn(&[f64; N]) -> bool,
{
    let segments = set.segments.max(1);
    let seg = h / segments as f64;
    let fine_dt = seg / set.fine_substeps.max(1) as f64;
    let max_trials = 2 * (set.max_events + set.fine_substeps.max(1) + 2);
    let mut stats = EventStats::default();
    let mut k = [[0.0; N]; 4];
    for i in 0..segments {
        let mut t = t0 + seg * i as f64;
        let t_end = t0 + seg * (i + 1) as f64;
        let mut events = 0usize;
        let mut muted: Option<usize> = None;
        f(t, x, &mut k[0]);
        stats.evaluations += 1;
        for trial in 0.. {
            let rest = t_end - t;
            if trial >= max_trials {
                stats.evaluations += fallback(&mut f, t, x, rest, seg, set.fallback_substeps);
                stats.fallbacks += 1;
                stats.fallback = Some(Fallback::TooManyTrials);
                break;
            }
            let (dt, last) = if fine(x) && fine_dt < rest - 1e-9 * seg {
                (fine_dt, false)
            } else {
                (rest, true)
            };
            let x1 = rk4_stages(&mut f, t, x, dt, &mut k);
            stats.evaluations += 3;
            let g0 = g(x);
            let g1 = g(&x1);
            // The earliest sign change (θ in (0, 1]) over the watched functions; NaN: one
            // more than the segment may locate.
            let mut first: Option<(f64, usize)> = None;
            for j in 0..S {
                if Some(j) == muted || sign(g0[j]) * sign(g1[j]) >= 0 {
                    continue;
                }
                if events == set.max_events {
                    first = Some((f64::NAN, j));
                    break;
                }
                let theta = illinois(
                    |th| g(&rk4_dense(x, &k, dt, th))[j],
                    0.0,
                    g0[j],
                    1.0,
                    g1[j],
                    EVENT_TOLERANCE,
                    MAX_ROOT_ITERATIONS,
                );
                if first.is_none_or(|(f, _)| theta < f) {
                    first = Some((theta, j));
                }
            }
            match first {
                Some((theta, _)) if theta.is_nan() => {
                    let n =
                        ((set.fallback_substeps.max(1) as f64 * rest / seg).ceil() as usize).max(1);
                    rk4(&mut f, t, x, rest, n);
                    stats.evaluations += 4 * n;
                    stats.fallbacks += 1;
                    stats.fallback = Some(Fallback::TooManyEvents);
                    break;
                }
                Some((theta, j)) if theta < 1.0 => {
                    let t_start = t;
                    let de = theta * dt;
                    *x = rk4_stages(&mut f, t, x, de, &mut k);
                    t += de;
                    stats.evaluations += 3;
                    f(t, x, &mut k[0]);
                    stats.evaluations += 1;
                    // The continuous extension of a step across the kink is only O(dt²)
                    // accurate there: Newton on g_j along the trajectory, ġ_j = ∇g_j · f from
                    // the f(t, x) the next step needs anyway, each correction an Euler move
                    // of δ = −g_j/ġ_j (error O(δ²)).
                    let corrections = if kinks[j] { NEWTON_CORRECTIONS } else { 0 };
                    for _ in 0..corrections {
                        let gj = g(x)[j];
                        let tau = 1e-3 * dt;
                        let probe: [f64; N] = std::array::from_fn(|m| x[m] + tau * k[0][m]);
                        let slope = (g(&probe)[j] - gj) / tau;
                        let delta = -gj / slope;
                        if !(delta.is_finite()
                            && delta.abs() > EVENT_TOLERANCE * dt
                            && t + delta > t_start
                            && t + delta < t_end)
                        {
                            break;
                        }
                        for m in 0..N {
                            x[m] += delta * k[0][m];
                        }
                        t += delta;
                        f(t, x, &mut k[0]);
                        stats.evaluations += 1;
                    }
                    events += 1;
                    stats.events += 1;
                    stats.first_event.get_or_insert(t);
                    muted = Some(j);
                    continue;
                }
                _ => {
                    *x = x1;
                    if last {
                        break;
                    }
                    t += dt;
                    muted = None;
                }
            }
            f(t, x, &mut k[0]);
            stats.evaluations += 1;
        }
    }
    stats
}
