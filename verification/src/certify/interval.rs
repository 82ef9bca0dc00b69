//! Outward-rounded interval arithmetic, and the outer TSM law written once for `f64` and for
//! intervals.
//!
//! # Why our own
//! `inari` (the maintained IEEE 1788 crate) does not fit this workspace: with its default
//! features it builds GMP/MPFR from C sources (needs `m4` and a C toolchain), and without them
//! it does not compile on stable unless the whole build uses `-C target-cpu=haswell`. The few
//! operations the certificate needs are written here instead.
//!
//! # Rounding model
//! IEEE 754 `+ − × ÷` and `sqrt` are correctly rounded (round to nearest), so the exact result
//! lies within one ulp of the computed one: every endpoint is moved outward by one ulp
//! ([`next_down`], [`next_up`]) after each operation. `powf` is not correctly rounded; glibc's
//! `pow` (the platform's on Linux) documents an error below 1 ulp, so powers are moved outward
//! by [`POW_ULPS`] = 2 ulps. That is the one assumption on the platform's libm; the tests check
//! every operation against exact rational arithmetic on the dyadic values of f64 (powers with
//! exponents 1/2 and 3/2 by exact comparison y² ≶ x³).
//!
//! # One formula for both
//! [`Num`] is implemented by `f64`, by [`Interval`] and by the affine forms of
//! [`crate::deployed::affine`]; [`required_error_acceleration`],
//! [`surface`] and the plant map of `certify` are written once over `Num`. At `f64` they are
//! the formulas of `nsa_control::tsm` operation for operation (the tests compare them bit for
//! bit); at [`Interval`] they are their natural interval extensions, which enclose the range of
//! the formula over the argument box (each operation encloses its exact result).

use std::ops::{Add, Div, Mul, Neg, Sub};

use nsa_control::tsm::{ReachingLaw, TsmParams};
use serde::Serialize;

/// Ulps by which a `powf` result is moved outward (the platform's pow: error below 1 ulp).
pub const POW_ULPS: u32 = 2;

/// Ulps by which a `sin` or `cos` result is moved outward (the platform's sin/cos: error below
/// 1 ulp).
pub const TRIG_ULPS: u32 = 2;

/// Ulps by which an `exp`, `tanh` or `cbrt` result is moved outward. glibc's tables of
/// measured maximal errors on x86_64 list at most 4 ulps for these three in double precision
/// (`cbrt` the largest); that bound, like [`POW_ULPS`], is the one assumption on the platform's
/// libm (`sqrt` is correctly rounded by IEEE 754).
pub const LIBM_ULPS: u32 = 4;

/// The next f64 above `x` (`f64::next_up`, which needs Rust 1.86; the workspace's MSRV is 1.85).
pub fn next_up(x: f64) -> f64 {
    if x.is_nan() || x == f64::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f64::from_bits(1);
    }
    let b = x.to_bits();
    if x > 0.0 {
        f64::from_bits(b + 1)
    } else {
        f64::from_bits(b - 1)
    }
}

/// The next f64 below `x`.
pub fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

/// A closed interval \[lo, hi\] of reals (lo ≤ hi; infinite ends allowed for "anything").
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    /// The interval \[lo, hi\]; `None` unless lo ≤ hi (NaN ends are refused).
    pub fn new(lo: f64, hi: f64) -> Option<Self> {
        (lo <= hi).then_some(Interval { lo, hi })
    }

    /// \[x, x\].
    pub fn point(x: f64) -> Self {
        Interval { lo: x, hi: x }
    }

    /// \[−∞, ∞\]: what an operation returns when it cannot enclose its result (÷ by an interval
    /// containing 0, or a NaN).
    pub fn entire() -> Self {
        Interval {
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
        }
    }

    /// \[−r, r\].
    pub fn symmetric(r: f64) -> Self {
        Interval { lo: -r, hi: r }
    }

    fn outward(lo: f64, hi: f64) -> Self {
        if lo.is_nan() || hi.is_nan() {
            return Self::entire();
        }
        Interval {
            lo: next_down(lo),
            hi: next_up(hi),
        }
    }

    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }

    pub fn mid(&self) -> f64 {
        0.5 * self.lo + 0.5 * self.hi
    }

    /// max |x| over the interval.
    pub fn mag(&self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// True if `self` ⊆ `o`.
    pub fn subset(&self, o: &Interval) -> bool {
        o.lo <= self.lo && self.hi <= o.hi
    }

    pub fn intersect(&self, o: &Interval) -> Option<Interval> {
        Interval::new(self.lo.max(o.lo), self.hi.min(o.hi))
    }

    pub fn hull(&self, o: &Interval) -> Interval {
        Interval {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// sin over the interval: the endpoints' values, and ±1 where the interval holds an
    /// extremum π/2 + 2kπ or −π/2 + 2kπ, moved outward by [`TRIG_ULPS`] (the platform's
    /// `sin` is not correctly rounded; glibc documents an error below 1 ulp) and kept in
    /// \[−1, 1\]. (An extremum within rounding of an endpoint may be missed; sin is flat
    /// there, so the error is of the order of the square of that rounding, far below one ulp.)
    pub fn sin(self) -> Interval {
        use std::f64::consts::FRAC_PI_2;
        self.periodic(f64::sin, -FRAC_PI_2, FRAC_PI_2)
    }

    /// cos over the interval: the endpoints' values, and ±1 where it holds an extremum π + 2kπ
    /// or 2kπ, moved outward as [`Interval::sin`].
    pub fn cos(self) -> Interval {
        self.periodic(f64::cos, std::f64::consts::PI, 0.0)
    }

    /// The range of a 2π-periodic `f` with values in \[−1, 1\], minimum −1 at `min_at` + 2kπ and
    /// maximum 1 at `max_at` + 2kπ, monotone between them.
    fn periodic(self, f: fn(f64) -> f64, min_at: f64, max_at: f64) -> Interval {
        use std::f64::consts::TAU;
        if self.lo.is_nan() || self.hi.is_nan() || self.hi - self.lo >= TAU {
            return Interval { lo: -1.0, hi: 1.0 };
        }
        let (a, b) = (f(self.lo), f(self.hi));
        let hits = |c: f64| ((self.lo - c) / TAU).ceil() * TAU + c <= self.hi;
        let (mut lo, mut hi) = (a.min(b), a.max(b));
        for _ in 0..TRIG_ULPS {
            lo = next_down(lo);
            hi = next_up(hi);
        }
        Interval {
            lo: if hits(min_at) { -1.0 } else { lo.max(-1.0) },
            hi: if hits(max_at) { 1.0 } else { hi.min(1.0) },
        }
    }

    /// The two halves at the midpoint.
    pub fn bisect(&self) -> (Interval, Interval) {
        let m = self.mid();
        (
            Interval { lo: self.lo, hi: m },
            Interval { lo: m, hi: self.hi },
        )
    }
}

impl Add for Interval {
    type Output = Interval;
    fn add(self, o: Interval) -> Interval {
        Interval::outward(self.lo + o.lo, self.hi + o.hi)
    }
}

impl Sub for Interval {
    type Output = Interval;
    fn sub(self, o: Interval) -> Interval {
        Interval::outward(self.lo - o.hi, self.hi - o.lo)
    }
}

impl Neg for Interval {
    type Output = Interval;
    fn neg(self) -> Interval {
        Interval {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
}

impl Mul for Interval {
    type Output = Interval;
    fn mul(self, o: Interval) -> Interval {
        let p = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        if p.iter().any(|x| x.is_nan()) {
            // 0 × ∞: give up on this product rather than guess.
            return Interval::entire();
        }
        let lo = p.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Interval::outward(lo, hi)
    }
}

impl Div for Interval {
    type Output = Interval;
    fn div(self, o: Interval) -> Interval {
        if o.lo <= 0.0 && o.hi >= 0.0 {
            return Interval::entire();
        }
        let q = [
            self.lo / o.lo,
            self.lo / o.hi,
            self.hi / o.lo,
            self.hi / o.hi,
        ];
        if q.iter().any(|x| x.is_nan()) {
            return Interval::entire();
        }
        let lo = q.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Interval::outward(lo, hi)
    }
}

/// The arithmetic the law and the plant map are written in (f64, or [`Interval`]).
pub trait Num:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A constant.
    fn c(x: f64) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// x^p for x ≥ 0, p > 0 (`f64::powf`).
    fn powf(self, p: f64) -> Self;
    /// x clipped to \[−1, 1\] (`f64::clamp`).
    fn sat(self) -> Self;
    /// sig(x)^p = |x|^p sgn(x), exactly as `nsa_control::tsm::sig`: `x.abs().powf(p).copysign(x)`.
    fn sig(self, p: f64) -> Self;
    /// e^x (`f64::exp`).
    fn exp(self) -> Self;
    /// tanh x (`f64::tanh`).
    fn tanh(self) -> Self;
    /// √x for x ≥ 0 (`f64::sqrt`; an enclosure reaching below 0 gives "anything").
    fn sqrt(self) -> Self;
    /// ∛x (`f64::cbrt`).
    fn cbrt(self) -> Self;
    /// ⌊x⌋ (`f64::floor`).
    fn floor(self) -> Self;
    /// x clipped to \[lo, hi\] (`f64::clamp`; constant bounds lo ≤ hi).
    fn clamp(self, lo: f64, hi: f64) -> Self;
    /// Whether x > c where the arithmetic decides it: always for f64; for an enclosure, when it
    /// lies wholly above c (true) or wholly at or below it (false), else `None`.
    fn decide_gt(self, c: f64) -> Option<bool>;
    /// Whether the value is finite (for an enclosure: both ends).
    fn finite(self) -> bool;
    /// The interval the value lies in (a point for f64).
    fn enclosure(self) -> Interval;
    /// Names the element of the model the operations that follow belong to (the affine
    /// arithmetic books the error symbols it creates under that name); no effect otherwise.
    fn site(_name: &'static str) {}
}

impl Num for f64 {
    fn c(x: f64) -> Self {
        x
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
    fn powf(self, p: f64) -> Self {
        f64::powf(self, p)
    }
    fn sat(self) -> Self {
        self.clamp(-1.0, 1.0)
    }
    fn sig(self, p: f64) -> Self {
        nsa_control::tsm::sig(self, p)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn cbrt(self) -> Self {
        f64::cbrt(self)
    }
    fn floor(self) -> Self {
        f64::floor(self)
    }
    fn clamp(self, lo: f64, hi: f64) -> Self {
        f64::clamp(self, lo, hi)
    }
    fn decide_gt(self, c: f64) -> Option<bool> {
        Some(self > c)
    }
    fn finite(self) -> bool {
        self.is_finite()
    }
    fn enclosure(self) -> Interval {
        Interval::point(self)
    }
}

/// `x` moved `n` ulps down.
pub fn down_ulps(mut x: f64, n: u32) -> f64 {
    for _ in 0..n {
        x = next_down(x);
    }
    x
}

/// `x` moved `n` ulps up.
pub fn up_ulps(mut x: f64, n: u32) -> f64 {
    for _ in 0..n {
        x = next_up(x);
    }
    x
}

/// The enclosure of an increasing library function `f` over \[lo, hi\]: its values at the ends
/// moved outward by `ulps`, kept in \[floor, ceil\] (the function's range).
fn increasing(x: Interval, f: fn(f64) -> f64, ulps: u32, floor: f64, ceil: f64) -> Interval {
    if x.lo.is_nan() || x.hi.is_nan() {
        return Interval::entire();
    }
    Interval {
        lo: down_ulps(f(x.lo), ulps).max(floor),
        hi: up_ulps(f(x.hi), ulps).min(ceil),
    }
}

fn pow_down(x: f64, p: f64) -> f64 {
    let mut y = x.powf(p);
    for _ in 0..POW_ULPS {
        y = next_down(y);
    }
    y.max(0.0)
}

fn pow_up(x: f64, p: f64) -> f64 {
    let mut y = x.powf(p);
    for _ in 0..POW_ULPS {
        y = next_up(y);
    }
    y
}

impl Num for Interval {
    fn c(x: f64) -> Self {
        Interval::point(x)
    }
    fn abs(self) -> Self {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            -self
        } else {
            Interval {
                lo: 0.0,
                hi: self.mag(),
            }
        }
    }
    /// x ↦ x^p is increasing on x ≥ 0 for p > 0; negative parts are refused (entire).
    fn powf(self, p: f64) -> Self {
        if p.is_nan() || p <= 0.0 || self.lo < 0.0 || self.lo.is_nan() || self.hi.is_nan() {
            return Interval::entire();
        }
        Interval {
            lo: pow_down(self.lo, p),
            hi: pow_up(self.hi, p),
        }
    }
    /// Monotone, and exact on f64 ends.
    fn sat(self) -> Self {
        Interval {
            lo: self.lo.clamp(-1.0, 1.0),
            hi: self.hi.clamp(-1.0, 1.0),
        }
    }
    /// sig(x)^p is odd and increasing for p > 0.
    fn sig(self, p: f64) -> Self {
        if p.is_nan() || p <= 0.0 || self.lo.is_nan() || self.hi.is_nan() {
            return Interval::entire();
        }
        let lo = if self.lo >= 0.0 {
            pow_down(self.lo, p)
        } else {
            -pow_up(-self.lo, p)
        };
        let hi = if self.hi >= 0.0 {
            pow_up(self.hi, p)
        } else {
            -pow_down(-self.hi, p)
        };
        Interval { lo, hi }
    }
    fn exp(self) -> Self {
        increasing(self, f64::exp, LIBM_ULPS, 0.0, f64::INFINITY)
    }
    fn tanh(self) -> Self {
        increasing(self, f64::tanh, LIBM_ULPS, -1.0, 1.0)
    }
    fn sqrt(self) -> Self {
        if self.lo < 0.0 || self.lo.is_nan() {
            return Interval::entire();
        }
        increasing(self, f64::sqrt, 1, 0.0, f64::INFINITY)
    }
    fn cbrt(self) -> Self {
        let inf = f64::INFINITY;
        increasing(self, f64::cbrt, LIBM_ULPS, -inf, inf)
    }
    /// Exact: floor of an f64 is an f64.
    fn floor(self) -> Self {
        if self.lo.is_nan() || self.hi.is_nan() {
            return Interval::entire();
        }
        Interval {
            lo: self.lo.floor(),
            hi: self.hi.floor(),
        }
    }
    /// Monotone, and exact on f64 ends.
    fn clamp(self, lo: f64, hi: f64) -> Self {
        if self.lo.is_nan() || self.hi.is_nan() {
            return Interval { lo, hi };
        }
        Interval {
            lo: self.lo.clamp(lo, hi),
            hi: self.hi.clamp(lo, hi),
        }
    }
    fn decide_gt(self, c: f64) -> Option<bool> {
        if self.lo > c {
            Some(true)
        } else if self.hi <= c {
            Some(false)
        } else {
            None
        }
    }
    fn finite(self) -> bool {
        self.lo.is_finite() && self.hi.is_finite()
    }
    fn enclosure(self) -> Interval {
        self
    }
}

/// Eq. (13), `TsmParams::surface`: s = αe + βė + χ sig(ė)^γ (same operations, same order).
pub fn surface<T: Num>(p: &TsmParams, e: T, e_dot: T) -> T {
    T::c(p.alpha) * e + T::c(p.beta) * e_dot + T::c(p.chi) * e_dot.sig(p.gamma)
}

/// `TsmParams::surface_gain`: ∂s/∂ė = β + χγ|ė|^(γ−1).
pub fn surface_gain<T: Num>(p: &TsmParams, e_dot: T) -> T {
    T::c(p.beta) + T::c(p.chi) * T::c(p.gamma) * e_dot.abs().powf(p.gamma - 1.0)
}

/// `TsmParams::psi`: sat(s/δ) or sig(s)^ρ.
pub fn psi<T: Num>(p: &TsmParams, s: T, law: ReachingLaw) -> T {
    match law {
        ReachingLaw::Saturated => (s / T::c(p.delta)).sat(),
        ReachingLaw::Power => s.sig(p.rho),
    }
}

/// `TsmParams::reaching_rate`: −α̃s − β̃ψ(s) (Eq. (14)/(16)).
pub fn reaching_rate<T: Num>(p: &TsmParams, s: T, law: ReachingLaw) -> T {
    T::c(-p.alpha_t) * s - T::c(p.beta_t) * psi(p, s, law)
}

/// `TsmParams::required_error_acceleration`: ë* = (−α̃s − β̃ψ(s) − αė)/(β + χγ|ė|^(γ−1)).
pub fn required_error_acceleration<T: Num>(p: &TsmParams, e: T, e_dot: T, law: ReachingLaw) -> T {
    let s = surface(p, e, e_dot);
    (reaching_rate(p, s, law) - T::c(p.alpha) * e_dot) / surface_gain(p, e_dot)
}
