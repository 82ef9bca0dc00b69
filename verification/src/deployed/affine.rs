//! Rigorous affine arithmetic (AA) on the crate's [`Num`] trait.
//!
//! # The number
//! An affine form x̂ = c + Σᵢ aᵢ εᵢ + r ε₀ stands for every real it takes as the noise symbols
//! εᵢ ∈ \[−1, 1\] vary: the symbols are shared between forms (that is the point: θ_r and θ_l
//! carry the same symbols, so the deflection f θ_r − θ_l keeps its small width), and r ≥ 0 is
//! the form's own radius of uncorrelated error (ε₀ is private to the form, never shared).
//!
//! # What an operation encloses
//! Every operation z = x ∘ y returns a form that contains, for every assignment of the symbols,
//! both the exact real result of ∘ on the values x̂, ŷ take and the value the f64 program
//! computes from them (round to nearest, or the library function), so that the f64 run of the
//! deployed code and its exact-real counterpart both stay inside the enclosures:
//! * **internal rounding**: each coefficient the arithmetic computes (fl(aᵢ + bᵢ), fl(k aᵢ), …)
//!   is within 2⁻⁵³|result| + 2⁻¹⁰⁷⁵ of the exact one; the arithmetic adds [`U`]·|result| +
//!   [`ETA`] (twice that) per coefficient to r;
//! * **the program's rounding**: +, −, ×, ÷ of the f64 program round their result, so r grows
//!   by [`U`]·max|z| + [`ETA`] as well (neg, abs, clamp and floor are exact and add nothing);
//! * **library functions** (exp, tanh, cbrt, powf, sqrt) are moved outward by
//!   [`LIBM_ULPS`]/[`POW_ULPS`]/1 ulp, as [`crate::certify::interval`] does.
//!
//! # Non-linear operations
//! x·y: c_x c_y + c_x ŷ' + c_y x̂' and the quadratic rest, bounded by rad(x)·rad(y) (x·x and
//! x·(−x): by \[0, rad²\], centred), carried by a **new symbol**. A unary f (exp, tanh, √, ∛,
//! |x|^p, sig(x)^p, 1/x, |x|, clamp, ⌊x⌋) is replaced over the form's range \[a, b\] by the
//! Chebyshev line αx + ζ (α the secant slope) and a new symbol of radius δ ≥ max|f − αx − ζ|,
//! δ bounded rigorously: on a piece where f is convex, f − αx is convex, its maximum is at an
//! end and its minimum is at least g(û) − |g'(û)| max(û − a, b − û) at any point û (the
//! tangent point, where g' ≈ 0); concave pieces mirror; odd functions are split at 0; piecewise
//! linear ones (|x|, clamp) are evaluated at the ends and kinks (a clamp takes the narrowest of
//! the secant, slope 0 and slope 1, so that a wide input does not leave the clamp's range by
//! much); ⌊x⌋ is exact when the range lies in one unit cell and x − 1/2 ± 1/2 otherwise. Exact
//! cases stay exact: x ± 0, 0·x, ±1·x, 0/k, x/1 add no rounding. Each new symbol is booked
//! under the current [`Num::site`], so an analysis can say which element made an enclosure wide.
//!
//! # Where the forms live
//! [`Num`] asks for `Copy` values with operator overloading and no context argument, so an
//! [`Affine`] is a handle into the current thread's tape (a flat arena of coefficients). A
//! [`Scope`] opens the tape with its [`Limits`]; [`Scope::reset`] empties it between time steps
//! (after the state was saved as owned [`Form`]s) and invalidates older handles (using one
//! panics: a programming error, not an input error). Symbol numbers and the tape are per
//! thread and start from 0 in each scope, so a computation is deterministic whatever else
//! runs on other threads. Exceeding a limit (symbols, tape entries, terms of one form) or
//! leaving an operation's domain (÷ by a range containing 0, √ of a negative range, a
//! non-finite range) does not panic: the operation returns "anything" (infinite radius) and
//! the scope records the first such failure ([`Scope::failure`]) for the analysis to report.

use std::cell::RefCell;
use std::marker::PhantomData;
use std::ops::{Add, Div, Mul, Neg, Sub};

use crate::certify::interval::{
    down_ulps, next_down, next_up, up_ulps, Interval, Num, LIBM_ULPS, POW_ULPS,
};
use crate::mutation::{self, Mutant};

/// Relative rounding bound per computed value: 2⁻⁵², twice the unit roundoff of round to nearest.
pub const U: f64 = f64::EPSILON;
/// Absolute rounding bound per computed value (subnormal range): twice 2⁻¹⁰⁷⁵.
pub const ETA: f64 = 2.0 * f64::from_bits(1);

/// Most terms one form may hold (beyond it the plain sum of |aᵢ| could lose its error bound).
pub const MAX_FORM_TERMS: usize = 1 << 20;

/// Bounds of one scope: the analysis refuses (through [`Scope::failure`]) instead of growing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Symbols a scope may create in all.
    pub max_symbols: u32,
    /// Coefficients the tape may hold between two resets.
    pub max_entries: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_symbols: 50_000_000,
            max_entries: 50_000_000,
        }
    }
}

/// An owned affine form: c + Σ coefᵢ ε_symᵢ + err ε₀ (terms sorted by symbol, no zeros).
#[derive(Debug, Clone, PartialEq)]
pub struct Form {
    pub c: f64,
    pub err: f64,
    pub terms: Vec<(u32, f64)>,
}

impl Form {
    /// The constant x.
    pub fn constant(x: f64) -> Self {
        Form {
            c: x,
            err: 0.0,
            terms: Vec::new(),
        }
    }

    /// Σ|coefᵢ| + err, rounded up.
    pub fn radius(&self) -> f64 {
        sum_up(self.terms.iter().map(|t| t.1.abs()), self.err)
    }

    /// The interval the form ranges over (outward rounded).
    pub fn range(&self) -> Interval {
        range_of(self.c, self.radius())
    }
}

/// Σ xᵢ + extra for non-negative terms, rounded up: the plain sum of n non-negative terms is
/// within (n − 1)·2⁻⁵³ (1 + small) of the exact one, so n·2⁻⁵² of it and one ulp cover it.
fn sum_up(xs: impl Iterator<Item = f64>, extra: f64) -> f64 {
    let (mut s, mut n) = (extra, 1.0);
    for x in xs {
        s += x;
        n += 1.0;
    }
    if s == 0.0 {
        // A sum of non-negative terms is 0 only if all are.
        return 0.0;
    }
    next_up(s + s * (n * U))
}

fn range_of(c: f64, r: f64) -> Interval {
    if !(c.is_finite() && r.is_finite()) {
        return Interval::entire();
    }
    if r == 0.0 {
        return Interval::point(c);
    }
    Interval {
        lo: next_down(c - r),
        hi: next_up(c + r),
    }
}

/// a + b rounded up (a, b ≥ 0).
fn add_up(a: f64, b: f64) -> f64 {
    next_up(a + b)
}

/// a·b rounded up (a, b ≥ 0).
fn mul_up(a: f64, b: f64) -> f64 {
    next_up(a * b)
}

/// The rounding bound U|x| + ETA of one computed value, rounded up.
fn rnd(x: f64) -> f64 {
    if mutation::active(Mutant::AffineWithoutRounding) {
        return 0.0;
    }
    next_up(U * x.abs() + ETA)
}

/// The rounding bound of `n` computed coefficients whose magnitudes sum to `sum`.
fn rnd_sum(sum: f64, n: f64) -> f64 {
    if mutation::active(Mutant::AffineWithoutRounding) {
        return 0.0;
    }
    next_up(U * sum * 1.000001 + n * ETA)
}

struct Tape {
    c: Vec<f64>,
    err: Vec<f64>,
    start: Vec<u32>,
    len: Vec<u32>,
    sym: Vec<u32>,
    coef: Vec<f64>,
    next_symbol: u32,
    generation: u32,
    limits: Limits,
    failure: Option<String>,
    site: u8,
    site_names: Vec<&'static str>,
    symbol_site: Vec<u8>,
}

thread_local! {
    static TAPE: RefCell<Option<Tape>> = const { RefCell::new(None) };
}

fn with<R>(f: impl FnOnce(&mut Tape) -> R) -> R {
    TAPE.with(|t| {
        let mut t = t.borrow_mut();
        let tape = t
            .as_mut()
            .expect("affine arithmetic used outside an open affine::Scope");
        f(tape)
    })
}

/// A handle to a form on the current thread's tape (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Affine {
    idx: u32,
    generation: u32,
}

/// The open tape of this thread; dropping it closes the tape.
#[derive(Debug)]
pub struct Scope {
    // Not Send: the tape is the thread's.
    _thread: PhantomData<*const ()>,
}

/// Site name of symbols created outside any named site.
pub const UNNAMED: &str = "unnamed";

impl Scope {
    /// Open this thread's tape. Refused when one is already open (scopes do not nest).
    pub fn open(limits: Limits) -> Result<Scope, String> {
        TAPE.with(|t| {
            let mut t = t.borrow_mut();
            if t.is_some() {
                return Err("an affine scope is already open on this thread".into());
            }
            *t = Some(Tape {
                c: Vec::new(),
                err: Vec::new(),
                start: Vec::new(),
                len: Vec::new(),
                sym: Vec::new(),
                coef: Vec::new(),
                next_symbol: 0,
                generation: 0,
                limits,
                failure: None,
                site: 0,
                site_names: vec![UNNAMED],
                symbol_site: Vec::new(),
            });
            Ok(Scope {
                _thread: PhantomData,
            })
        })
    }

    /// Empty the tape (symbols and their sites are kept); every earlier handle becomes invalid.
    pub fn reset(&self) {
        with(|t| {
            t.c.clear();
            t.err.clear();
            t.start.clear();
            t.len.clear();
            t.sym.clear();
            t.coef.clear();
            t.generation = t.generation.wrapping_add(1);
        })
    }

    /// The first limit or domain failure of this scope, if any.
    pub fn failure(&self) -> Option<String> {
        with(|t| t.failure.clone())
    }

    /// Symbols created so far.
    pub fn symbols(&self) -> u32 {
        with(|t| t.next_symbol)
    }

    /// The site a symbol was created under.
    pub fn site_of(&self, symbol: u32) -> &'static str {
        with(|t| {
            let s = t.symbol_site.get(symbol as usize).copied().unwrap_or(0);
            t.site_names[s as usize]
        })
    }

    /// A new symbol with the given coefficient (no form), booked under `site`.
    pub fn new_symbol(&self, site: &'static str) -> Option<u32> {
        with(|t| {
            let old = t.site;
            t.set_site(site);
            let s = t.new_symbol();
            t.site = old;
            s
        })
    }
}

impl Drop for Scope {
    fn drop(&mut self) {
        TAPE.with(|t| *t.borrow_mut() = None);
    }
}

impl Tape {
    fn fail(&mut self, why: impl FnOnce() -> String) {
        if self.failure.is_none() {
            let site = self.site_names[self.site as usize];
            self.failure = Some(format!("{} (at {site})", why()));
        }
    }

    fn set_site(&mut self, name: &'static str) {
        let i = match self
            .site_names
            .iter()
            .position(|&n| std::ptr::eq(n, name) || n == name)
        {
            Some(i) => i,
            None => {
                self.site_names.push(name);
                self.site_names.len() - 1
            }
        };
        self.site = u8::try_from(i).unwrap_or(0);
    }

    fn new_symbol(&mut self) -> Option<u32> {
        if self.next_symbol >= self.limits.max_symbols {
            let max = self.limits.max_symbols;
            self.fail(|| format!("the limit of {max} noise symbols is reached"));
            return None;
        }
        let s = self.next_symbol;
        self.next_symbol += 1;
        self.symbol_site.push(self.site);
        Some(s)
    }

    fn check(&self, a: Affine) -> usize {
        assert_eq!(
            a.generation, self.generation,
            "affine value used after its tape was reset"
        );
        a.idx as usize
    }

    fn span(&self, a: Affine) -> (usize, usize) {
        let i = self.check(a);
        let s = self.start[i] as usize;
        (s, s + self.len[i] as usize)
    }

    fn is_const(&self, a: Affine) -> bool {
        let i = self.check(a);
        self.len[i] == 0 && self.err[i] == 0.0
    }

    /// Whether a is the exact constant 0.
    fn is_zero(&self, a: Affine) -> bool {
        self.is_const(a) && self.c[self.check(a)] == 0.0
    }

    /// −a (exact: every coefficient changes sign).
    fn negate(&mut self, a: Affine) -> Affine {
        let ia = self.check(a);
        let (s, e) = self.span(a);
        let start = self.begin();
        for k in s..e {
            let (sym, c) = (self.sym[k], self.coef[k]);
            self.push(sym, -c);
        }
        let (c, err) = (-self.c[ia], self.err[ia]);
        self.finish(start, c, err)
    }

    /// Σ|aᵢ| + r of a form, rounded up.
    fn radius(&self, a: Affine) -> f64 {
        let (s, e) = self.span(a);
        sum_up(
            self.coef[s..e].iter().map(|c| c.abs()),
            self.err[self.check(a)],
        )
    }

    fn range(&self, a: Affine) -> Interval {
        range_of(self.c[self.check(a)], self.radius(a))
    }

    /// Begin a new form; its terms are pushed with [`Tape::push`], then [`Tape::finish`].
    fn begin(&self) -> usize {
        self.sym.len()
    }

    fn push(&mut self, s: u32, c: f64) {
        if c != 0.0 {
            self.sym.push(s);
            self.coef.push(c);
        }
    }

    fn finish(&mut self, start: usize, c: f64, err: f64) -> Affine {
        let len = self.sym.len() - start;
        let mut c = c;
        let mut err = err;
        if len > MAX_FORM_TERMS || self.sym.len() > self.limits.max_entries {
            let max = self.limits.max_entries;
            self.fail(|| {
                format!("a form exceeds {MAX_FORM_TERMS} terms or the tape {max} entries")
            });
            self.sym.truncate(start);
            self.coef.truncate(start);
            c = 0.0;
            err = f64::INFINITY;
        }
        if !(c.is_finite() && err.is_finite()) && self.failure.is_none() {
            self.fail(|| "a non-finite enclosure".to_string());
        }
        let len = self.sym.len() - start;
        self.c.push(c);
        self.err.push(err);
        self.start.push(start as u32);
        self.len.push(len as u32);
        Affine {
            idx: (self.c.len() - 1) as u32,
            generation: self.generation,
        }
    }

    fn constant(&mut self, x: f64) -> Affine {
        let s = self.begin();
        self.finish(s, x, 0.0)
    }

    fn entire(&mut self) -> Affine {
        let s = self.begin();
        self.finish(s, 0.0, f64::INFINITY)
    }

    fn intern(&mut self, f: &Form) -> Affine {
        let s = self.begin();
        for &(sym, c) in &f.terms {
            self.push(sym, c);
        }
        self.finish(s, f.c, f.err)
    }

    fn to_form(&self, a: Affine) -> Form {
        let i = self.check(a);
        let (s, e) = self.span(a);
        Form {
            c: self.c[i],
            err: self.err[i],
            terms: self.sym[s..e]
                .iter()
                .copied()
                .zip(self.coef[s..e].iter().copied())
                .collect(),
        }
    }

    /// sx·x + sy·y for signs sx, sy ∈ {1, −1} (exact sign changes), with the program's
    /// rounding of the sum.
    fn add_signed(&mut self, x: Affine, y: Affine, sy: f64) -> Affine {
        // x ± 0 and 0 + y are exact in IEEE arithmetic (up to the sign of a zero).
        if self.is_zero(y) {
            return x;
        }
        if self.is_zero(x) {
            return if sy > 0.0 { y } else { self.negate(y) };
        }
        let (ix, iy) = (self.check(x), self.check(y));
        let (mut i, xe) = self.span(x);
        let (mut j, ye) = self.span(y);
        let start = self.begin();
        let mut rounding = 0.0; // Σ |computed coefficient| of rounded ones
        while i < xe || j < ye {
            let (sa, sb) = (
                if i < xe { self.sym[i] } else { u32::MAX },
                if j < ye { self.sym[j] } else { u32::MAX },
            );
            if sa == sb {
                let v = self.coef[i] + sy * self.coef[j];
                rounding += v.abs();
                self.push(sa, v);
                i += 1;
                j += 1;
            } else if sa < sb {
                let v = self.coef[i];
                self.push(sa, v);
                i += 1;
            } else {
                let v = sy * self.coef[j];
                self.push(sb, v);
                j += 1;
            }
        }
        let c = self.c[ix] + sy * self.c[iy];
        let mut err = add_up(self.err[ix], self.err[iy]);
        let n = (self.sym.len() - start) as f64;
        let rad = sum_up(self.coef[start..].iter().map(|v| v.abs()), err);
        // internal rounding of the merged coefficients and the centre, the program's rounding
        err = add_up(err, rnd_sum(rounding, n));
        err = add_up(err, rnd(c));
        err = add_up(err, rnd(c.abs() + rad));
        self.finish(start, c, err)
    }

    /// k·x with the program's rounding of the product.
    fn scale(&mut self, x: Affine, k: f64) -> Affine {
        // 0·x, 1·x and −1·x are exact.
        if k == 0.0 || self.is_zero(x) {
            return self.constant(0.0);
        }
        if k == 1.0 {
            return x;
        }
        if k == -1.0 {
            return self.negate(x);
        }
        let ix = self.check(x);
        let (start, rounding) = self.map_terms(x, |v| k * v);
        let c = k * self.c[ix];
        let n = (self.sym.len() - start) as f64;
        let mut err = mul_up(k.abs(), self.err[ix]);
        err = add_up(err, rnd_sum(rounding, n));
        err = add_up(err, rnd(c));
        let rad = sum_up(self.coef[start..].iter().map(|v| v.abs()), err);
        err = add_up(err, rnd(c.abs() + rad));
        self.finish(start, c, err)
    }

    /// Begin a form whose terms are f of x's (each one rounded): its start and Σ|f(aᵢ)|.
    fn map_terms(&mut self, x: Affine, f: impl Fn(f64) -> f64) -> (usize, f64) {
        let (s, e) = self.span(x);
        let start = self.begin();
        let mut rounding = 0.0;
        for t in s..e {
            let v = f(self.coef[t]);
            rounding += v.abs();
            let sym = self.sym[t];
            self.push(sym, v);
        }
        (start, rounding)
    }

    /// x/k for a constant k ≠ 0, with the program's rounding.
    fn div_const(&mut self, x: Affine, k: f64) -> Affine {
        // 0/k and x/1 are exact.
        if self.is_zero(x) {
            return self.constant(0.0);
        }
        if k == 1.0 {
            return x;
        }
        let ix = self.check(x);
        let (start, rounding) = self.map_terms(x, |v| v / k);
        let c = self.c[ix] / k;
        let n = (self.sym.len() - start) as f64;
        // |err/k| rounded up: err/|k| computed, then one ulp.
        let mut err = next_up(self.err[ix] / k.abs());
        err = add_up(err, rnd_sum(rounding, n));
        err = add_up(err, rnd(c));
        let rad = sum_up(self.coef[start..].iter().map(|v| v.abs()), err);
        err = add_up(err, rnd(c.abs() + rad));
        self.finish(start, c, err)
    }

    /// α·x + ζ + δ ε_new (δ ≥ 0 already rigorous; the new symbol is booked at the current site).
    fn affine_map(&mut self, x: Affine, alpha: f64, zeta: f64, delta: f64) -> Affine {
        let ix = self.check(x);
        let (start, rounding) = self.map_terms(x, |v| alpha * v);
        let ax = alpha * self.c[ix];
        let c = ax + zeta;
        let n = (self.sym.len() - start) as f64;
        let mut err = mul_up(alpha.abs(), self.err[ix]);
        err = add_up(err, rnd_sum(rounding, n));
        err = add_up(err, add_up(rnd(ax), rnd(c)));
        self.add_error_symbol(start, c, err, delta)
    }

    /// Finish a form with a new symbol of coefficient `delta` (into the private radius when the
    /// form has no symbols, or when no symbol can be made).
    fn add_error_symbol(&mut self, start: usize, c: f64, mut err: f64, delta: f64) -> Affine {
        if delta > 0.0 {
            if self.sym.len() == start {
                err = add_up(err, delta);
            } else if let Some(s) = self.new_symbol() {
                self.sym.push(s);
                self.coef.push(delta);
            } else {
                err = f64::INFINITY;
            }
        } else if delta.is_nan() {
            err = f64::INFINITY;
        }
        self.finish(start, c, err)
    }

    /// x·y with both non-constant.
    fn mul(&mut self, x: Affine, y: Affine) -> Affine {
        if self.is_const(x) {
            let k = self.c[self.check(x)];
            return self.scale(y, k);
        }
        if self.is_const(y) {
            let k = self.c[self.check(y)];
            return self.scale(x, k);
        }
        match self.relation(x, y) {
            Relation::Same => return self.square(x, 1.0),
            Relation::Negated => return self.square(x, -1.0),
            Relation::Other => {}
        }
        let (ix, iy) = (self.check(x), self.check(y));
        let (cx, cy) = (self.c[ix], self.c[iy]);
        let (mut i, xe) = self.span(x);
        let (mut j, ye) = self.span(y);
        let start = self.begin();
        let mut rounding = 0.0;
        while i < xe || j < ye {
            let (sa, sb) = (
                if i < xe { self.sym[i] } else { u32::MAX },
                if j < ye { self.sym[j] } else { u32::MAX },
            );
            let (ax, ay, s) = if sa == sb {
                i += 1;
                j += 1;
                (self.coef[i - 1], self.coef[j - 1], sa)
            } else if sa < sb {
                i += 1;
                (self.coef[i - 1], 0.0, sa)
            } else {
                j += 1;
                (0.0, self.coef[j - 1], sb)
            };
            let (t1, t2) = (cx * ay, cy * ax);
            let v = t1 + t2;
            rounding += t1.abs() + t2.abs() + v.abs();
            self.push(s, v);
        }
        let c = cx * cy;
        let rx = self.radius(x);
        let ry = self.radius(y);
        let n = (self.sym.len() - start) as f64;
        // c_x r_y ε_y + c_y r_x ε_x: the private radii cross with the other centre.
        let mut err = add_up(
            mul_up(cx.abs(), self.err[iy]),
            mul_up(cy.abs(), self.err[ix]),
        );
        err = add_up(err, rnd_sum(rounding, 2.0 * n));
        err = add_up(err, rnd(c));
        let quad = if mutation::active(Mutant::AffineProductWithoutRest) {
            0.0
        } else {
            mul_up(rx, ry)
        };
        let lin = sum_up(self.coef[start..].iter().map(|v| v.abs()), err);
        err = add_up(err, rnd(c.abs() + add_up(lin, quad)));
        self.add_error_symbol(start, c, err, quad)
    }

    /// sign·x² = sign(c² + 2c x' + Q), Q = x'² ∈ \[0, r²\] centred: r²/2 ± r²/2.
    fn square(&mut self, x: Affine, sign: f64) -> Affine {
        let ix = self.check(x);
        let cx = self.c[ix];
        let (s, e) = self.span(x);
        let r = self.radius(x);
        let start = self.begin();
        let mut rounding = 0.0;
        let k = sign * 2.0 * cx;
        for t in s..e {
            let v = k * self.coef[t];
            rounding += v.abs();
            let sym = self.sym[t];
            self.push(sym, v);
        }
        let half = mul_up(0.5 * r, r); // r²/2 rounded up (0.5 r exact)
        let c2 = cx * cx;
        let c = sign * (c2 + 0.5 * r * r);
        let n = (self.sym.len() - start) as f64;
        let mut err = mul_up(2.0 * cx.abs(), self.err[ix]);
        err = add_up(err, rnd_sum(rounding, n));
        err = add_up(err, add_up(rnd(c2), add_up(rnd(0.5 * r * r), rnd(c))));
        // the computed centre's 0.5 r r may be below r²/2 by rounding: covered by the two rnd
        // terms above; `half` bounds the rest.
        let lin = sum_up(self.coef[start..].iter().map(|v| v.abs()), err);
        err = add_up(err, rnd(c.abs() + add_up(lin, half)));
        self.add_error_symbol(start, c, err, half)
    }

    fn relation(&self, x: Affine, y: Affine) -> Relation {
        if x == y {
            return Relation::Same;
        }
        let (ix, iy) = (self.check(x), self.check(y));
        let (xs, xe) = self.span(x);
        let (ys, ye) = self.span(y);
        if xe - xs != ye - ys || self.err[ix] != self.err[iy] {
            return Relation::Other;
        }
        let same_syms = self.sym[xs..xe] == self.sym[ys..ye];
        if !same_syms {
            return Relation::Other;
        }
        let (a, b) = (&self.coef[xs..xe], &self.coef[ys..ye]);
        if self.c[ix] == self.c[iy] && a == b {
            Relation::Same
        } else if self.c[ix] == -self.c[iy] && a.iter().zip(b).all(|(p, q)| *p == -*q) {
            Relation::Negated
        } else {
            Relation::Other
        }
    }

    /// f over the form's range by a line and an error symbol (see the module docs).
    fn unary(&mut self, x: Affine, f: &Fun) -> Affine {
        let ix = self.check(x);
        let r = self.range(x);
        let (lo, hi) = (r.lo, r.hi);
        if !(r.lo.is_finite() && r.hi.is_finite()) {
            self.fail(|| format!("{} of a non-finite enclosure", f.name));
            return self.entire();
        }
        if r.lo < f.domain.0 || r.hi > f.domain.1 {
            let (name, lo) = (f.name, r.lo);
            self.fail(|| format!("{name} of an enclosure reaching {lo:e}, below its domain"));
            return self.entire();
        }
        if self.len[ix] == 0 && self.err[ix] == 0.0 {
            // A constant: its value and the error bound, no symbol.
            let v = (f.eval)(self.c[ix]);
            let c = v.mid();
            let err = next_up((v.hi - c).max(c - v.lo));
            if !err.is_finite() {
                let (name, x) = (f.name, self.c[ix]);
                self.fail(|| format!("{name} of {x:e} is not finite"));
                return self.entire();
            }
            let s = self.begin();
            return self.finish(s, c, err);
        }
        match approximate(f, lo, hi) {
            Some((alpha, zeta, delta)) if delta.is_finite() => {
                self.affine_map(x, alpha, zeta, delta)
            }
            _ => {
                let name = f.name;
                self.fail(|| format!("{name} over [{lo:e}, {hi:e}] has no finite bound"));
                self.entire()
            }
        }
    }
}

enum Relation {
    Same,
    Negated,
    Other,
}

/// Shape of f on a piece of its domain.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Shape {
    Convex,
    Concave,
}

/// A unary function as the approximation needs it.
struct Fun {
    name: &'static str,
    /// Enclosure of the exact f(t) and of the program's f(t) at a point.
    eval: fn(f64) -> Interval,
    /// Enclosure of f'(t) at a point.
    deriv: fn(f64) -> Interval,
    /// The point where f' = α on the piece with the given sign of t (approximate; any value).
    tangent: fn(f64, f64) -> f64,
    /// Pieces: (split point, shape left of it, shape right of it); a single shape if no split.
    shape: (Option<f64>, Shape, Shape),
    /// Kinks of a piecewise linear f (evaluated instead of tangents), empty otherwise.
    kinks: &'static [f64],
    /// Where f is defined (an enclosure reaching outside it is refused).
    domain: (f64, f64),
}

/// (α, ζ, δ) with |f(t) − αt − ζ| ≤ δ on \[a, b\] (rigorous), or None.
fn approximate(f: &Fun, a: f64, b: f64) -> Option<(f64, f64, f64)> {
    let (fa, fb) = ((f.eval)(a), (f.eval)(b));
    let w = b - a;
    let alpha = if w > 1e-9 * a.abs().max(b.abs()) {
        (fb.mid() - fa.mid()) / w
    } else {
        (f.deriv)(0.5 * a + 0.5 * b).mid()
    };
    if !alpha.is_finite() {
        return None;
    }
    let g = if f.kinks.is_empty() {
        match f.shape.0 {
            Some(split) if a < split && split < b => {
                let left = g_bounds(f, a, split, alpha, f.shape.1);
                let right = g_bounds(f, split, b, alpha, f.shape.2);
                left.hull(&right)
            }
            Some(split) if b <= split => g_bounds(f, a, b, alpha, f.shape.1),
            _ => g_bounds(f, a, b, alpha, f.shape.2),
        }
    } else {
        let mut g = g_at(f, a, alpha).hull(&g_at(f, b, alpha));
        for &k in f.kinks {
            if a < k && k < b {
                g = g.hull(&g_at(f, k, alpha));
            }
        }
        g
    };
    if !(g.lo.is_finite() && g.hi.is_finite()) {
        return None;
    }
    let zeta = 0.5 * g.lo + 0.5 * g.hi;
    let delta = next_up((g.hi - zeta).max(zeta - g.lo));
    Some((alpha, zeta, delta))
}

/// Enclosure of g(t) = f(t) − αt at a point.
fn g_at(f: &Fun, t: f64, alpha: f64) -> Interval {
    (f.eval)(t) - Interval::point(alpha) * Interval::point(t)
}

/// Enclosure of g = f − αt over \[a, b\] where f has the given shape.
fn g_bounds(f: &Fun, a: f64, b: f64, alpha: f64, shape: Shape) -> Interval {
    let (ga, gb) = (g_at(f, a, alpha), g_at(f, b, alpha));
    let ends = ga.hull(&gb);
    let slope = |t: f64| (f.deriv)(t) - Interval::point(alpha);
    // The extremum at an end or inside: convex g has its maximum at an end and its minimum
    // where g' = 0 (if g' changes sign); concave mirrors.
    let (sa, sb) = (slope(a), slope(b));
    let inner = match shape {
        Shape::Convex if sa.lo >= 0.0 || sb.hi <= 0.0 => None,
        Shape::Concave if sa.hi <= 0.0 || sb.lo >= 0.0 => None,
        _ => Some(()),
    };
    if inner.is_none() {
        return ends;
    }
    let mut u = (f.tangent)(alpha, if b <= 0.0 { -1.0 } else { 1.0 });
    if !(u.is_finite() && a < u && u < b) {
        u = 0.5 * a + 0.5 * b;
    }
    let gu = g_at(f, u, alpha);
    let tilt = Interval::point(slope(u).mag()) * Interval::point(reach(a, u, b));
    tangent_point_bound(shape, gu, tilt, ends)
}

/// The error range of a secant over a convex (concave) piece: the ends' range, widened below
/// (above) to the tangent point's value g(u) ∓ tilt, the slope bound times the distance reach.
fn tangent_point_bound(shape: Shape, gu: Interval, tilt: Interval, ends: Interval) -> Interval {
    match shape {
        Shape::Convex => Interval {
            lo: (gu - tilt).lo.min(ends.lo),
            hi: ends.hi,
        },
        Shape::Concave => Interval {
            lo: ends.lo,
            hi: (gu + tilt).hi.max(ends.hi),
        },
    }
}

/// max(u − a, b − u), rounded up.
fn reach(a: f64, u: f64, b: f64) -> f64 {
    let p = |x: f64| Interval::point(x);
    (p(u) - p(a)).hi.max((p(b) - p(u)).hi)
}

fn libm(v: f64, ulps: u32) -> Interval {
    if v.is_nan() {
        return Interval::entire();
    }
    Interval {
        lo: down_ulps(v, ulps),
        hi: up_ulps(v, ulps),
    }
}

fn nan_tangent(_: f64, _: f64) -> f64 {
    f64::NAN
}

fn one(_: f64) -> Interval {
    Interval::point(1.0)
}

const EXP: Fun = Fun {
    name: "exp",
    eval: |t| libm(t.exp(), LIBM_ULPS),
    deriv: |t| libm(t.exp(), LIBM_ULPS),
    tangent: |alpha, _| alpha.ln(),
    shape: (None, Shape::Convex, Shape::Convex),
    kinks: &[],
    domain: (f64::NEG_INFINITY, f64::INFINITY),
};

fn tanh_deriv(t: f64) -> Interval {
    let th = libm(t.tanh(), LIBM_ULPS).intersect(&Interval { lo: -1.0, hi: 1.0 });
    let th = th.unwrap_or(Interval { lo: -1.0, hi: 1.0 });
    let sq = th.abs();
    Interval::point(1.0) - sq * sq
}

const TANH: Fun = Fun {
    name: "tanh",
    eval: |t| libm(t.tanh(), LIBM_ULPS),
    deriv: tanh_deriv,
    tangent: |alpha, sign| sign * (1.0 - alpha).sqrt().atanh(),
    shape: (Some(0.0), Shape::Convex, Shape::Concave),
    kinks: &[],
    domain: (f64::NEG_INFINITY, f64::INFINITY),
};

const SQRT: Fun = Fun {
    name: "sqrt",
    eval: |t| libm(t.sqrt(), 1),
    deriv: |t| Interval::point(0.5) / libm(t.sqrt(), 1),
    tangent: |alpha, _| 0.25 / (alpha * alpha),
    shape: (None, Shape::Concave, Shape::Concave),
    kinks: &[],
    domain: (0.0, f64::INFINITY),
};

fn cbrt_deriv(t: f64) -> Interval {
    let c = libm(t.cbrt(), LIBM_ULPS);
    Interval::point(1.0) / (Interval::point(3.0) * c.abs() * c.abs())
}

const CBRT: Fun = Fun {
    name: "cbrt",
    eval: |t| libm(t.cbrt(), LIBM_ULPS),
    deriv: cbrt_deriv,
    tangent: |alpha, sign| sign * (1.0 / (3.0 * alpha)).powf(1.5),
    shape: (Some(0.0), Shape::Convex, Shape::Concave),
    kinks: &[],
    domain: (f64::NEG_INFINITY, f64::INFINITY),
};

const RECIP_POS: Fun = Fun {
    name: "division",
    eval: |t| Interval::point(1.0) / Interval::point(t),
    deriv: |t| -(Interval::point(1.0) / (Interval::point(t) * Interval::point(t))),
    tangent: |alpha, sign| sign * (-1.0 / alpha).sqrt(),
    shape: (None, Shape::Convex, Shape::Convex),
    kinks: &[],
    domain: (f64::MIN_POSITIVE, f64::INFINITY),
};

const RECIP_NEG: Fun = Fun {
    shape: (None, Shape::Concave, Shape::Concave),
    domain: (f64::NEG_INFINITY, -f64::MIN_POSITIVE),
    ..RECIP_POS
};

const ABS: Fun = Fun {
    name: "abs",
    eval: |t| Interval::point(t.abs()),
    deriv: one,
    tangent: nan_tangent,
    shape: (None, Shape::Convex, Shape::Convex),
    kinks: &[0.0],
    domain: (f64::NEG_INFINITY, f64::INFINITY),
};

/// The power functions for one exponent p: |t|^p on t ≥ 0 (x^p of the trait's contract) and
/// sig(t)^p, with libm's pow moved outward by [`POW_ULPS`].
fn pow_fun(p: f64, odd: bool) -> PowFun {
    PowFun { p, odd }
}

struct PowFun {
    p: f64,
    odd: bool,
}

impl PowFun {
    fn eval(&self, t: f64) -> Interval {
        let v = libm(t.abs().powf(self.p), POW_ULPS);
        let v = Interval {
            lo: v.lo.max(0.0),
            hi: v.hi,
        };
        if self.odd && t < 0.0 {
            -v
        } else {
            v
        }
    }

    fn deriv(&self, t: f64) -> Interval {
        if t == 0.0 {
            return if self.p >= 1.0 {
                Interval::point(if self.p == 1.0 { 1.0 } else { 0.0 })
            } else {
                Interval::entire()
            };
        }
        let v = libm(t.abs().powf(self.p - 1.0), POW_ULPS);
        Interval::point(self.p) * v
    }

    fn tangent(&self, alpha: f64) -> f64 {
        (alpha / self.p).powf(1.0 / (self.p - 1.0))
    }

    /// (α, ζ, δ) over \[a, b\] (a ≥ 0 unless odd).
    fn approximate(&self, a: f64, b: f64) -> Option<(f64, f64, f64)> {
        let (fa, fb) = (self.eval(a), self.eval(b));
        let w = b - a;
        let alpha = if w > 1e-9 * a.abs().max(b.abs()) {
            (fb.mid() - fa.mid()) / w
        } else {
            self.deriv(0.5 * a + 0.5 * b).mid()
        };
        if !alpha.is_finite() {
            return None;
        }
        let right = if self.p >= 1.0 {
            Shape::Convex
        } else {
            Shape::Concave
        };
        let left = if right == Shape::Convex {
            Shape::Concave
        } else {
            Shape::Convex
        };
        let g = if a < 0.0 && b > 0.0 {
            self.g_bounds(a, 0.0, alpha, left)
                .hull(&self.g_bounds(0.0, b, alpha, right))
        } else if b <= 0.0 {
            self.g_bounds(a, b, alpha, left)
        } else {
            self.g_bounds(a, b, alpha, right)
        };
        if !(g.lo.is_finite() && g.hi.is_finite()) {
            return None;
        }
        let zeta = 0.5 * g.lo + 0.5 * g.hi;
        Some((alpha, zeta, next_up((g.hi - zeta).max(zeta - g.lo))))
    }

    fn g_at(&self, t: f64, alpha: f64) -> Interval {
        self.eval(t) - Interval::point(alpha) * Interval::point(t)
    }

    fn g_bounds(&self, a: f64, b: f64, alpha: f64, shape: Shape) -> Interval {
        let ends = self.g_at(a, alpha).hull(&self.g_at(b, alpha));
        if self.p == 1.0 {
            return ends;
        }
        let slope = |t: f64| self.deriv(t) - Interval::point(alpha);
        let (sa, sb) = (slope(a), slope(b));
        let monotone = match shape {
            Shape::Convex => sa.lo >= 0.0 || sb.hi <= 0.0,
            Shape::Concave => sa.hi <= 0.0 || sb.lo >= 0.0,
        };
        if monotone {
            return ends;
        }
        let mut u = self.tangent(alpha);
        if b <= 0.0 {
            u = -u;
        }
        if !(u.is_finite() && a < u && u < b) {
            u = 0.5 * a + 0.5 * b;
        }
        let gu = self.g_at(u, alpha);
        let tilt = Interval::point(slope(u).mag()) * Interval::point(reach(a, u, b));
        tangent_point_bound(shape, gu, tilt, ends)
    }
}

impl Affine {
    /// The constant x.
    pub fn constant(x: f64) -> Affine {
        with(|t| t.constant(x))
    }

    /// A form on the tape from an owned one.
    pub fn from_form(f: &Form) -> Affine {
        with(|t| t.intern(f))
    }

    /// The owned form.
    pub fn form(self) -> Form {
        with(|t| t.to_form(self))
    }

    /// The interval the form ranges over.
    pub fn range(self) -> Interval {
        with(|t| t.range(self))
    }

    /// Σ|aᵢ| + r, rounded up.
    pub fn radius(self) -> f64 {
        with(|t| t.radius(self))
    }

    /// A fresh symbol spanning the interval `x` (booked under `site`): mid + half-width·ε,
    /// rounded so that the form contains all of `x`.
    pub fn uncertain(x: Interval, site: &'static str) -> Affine {
        with(|t| {
            let old = t.site;
            t.set_site(site);
            let c = x.mid();
            let r = if x.lo == x.hi {
                0.0
            } else {
                next_up((x.hi - c).max(c - x.lo))
            };
            let s = t.begin();
            if r > 0.0 {
                match t.new_symbol() {
                    Some(sym) => t.push(sym, r),
                    None => return t.entire(),
                }
            }
            let a = t.finish(s, c, 0.0);
            t.site = old;
            a
        })
    }

    /// 1/x for a form whose range excludes 0 (exact reciprocal, no program rounding: used
    /// inside the division).
    fn recip(self) -> Affine {
        with(|t| {
            let r = t.range(self);
            if r.lo > 0.0 {
                t.unary(self, &RECIP_POS)
            } else if r.hi < 0.0 {
                t.unary(self, &RECIP_NEG)
            } else {
                t.fail(|| {
                    format!(
                        "division by an enclosure [{:e}, {:e}] holding 0",
                        r.lo, r.hi
                    )
                });
                t.entire()
            }
        })
    }

    fn pow_like(self, p: f64, odd: bool) -> Affine {
        with(|t| {
            let r = t.range(self);
            if !(r.lo.is_finite() && r.hi.is_finite()) || p.is_nan() || p <= 0.0 {
                t.fail(|| format!("power {p} of a non-finite enclosure"));
                return t.entire();
            }
            let f = pow_fun(p, odd);
            let ix = t.check(self);
            // x^p takes x ≥ 0 by contract (the program passes |x|): clip the range.
            let (lo, hi) = if odd {
                (r.lo, r.hi)
            } else {
                (r.lo.max(0.0), r.hi)
            };
            if !odd && r.hi < 0.0 {
                t.fail(|| "power of an enclosure below 0".to_string());
                return t.entire();
            }
            if t.len[ix] == 0 && t.err[ix] == 0.0 {
                let v = f.eval(t.c[ix]);
                let c = v.mid();
                let err = next_up((v.hi - c).max(c - v.lo));
                let s = t.begin();
                return t.finish(s, c, err);
            }
            match f.approximate(lo, hi) {
                Some((alpha, zeta, delta)) if delta.is_finite() => {
                    t.affine_map(self, alpha, zeta, delta)
                }
                _ => {
                    t.fail(|| format!("power {p} over [{lo:e}, {hi:e}] has no finite bound"));
                    t.entire()
                }
            }
        })
    }

    /// Where the form's value may lie relative to the kinks of a clamp.
    fn clamp_impl(self, lo: f64, hi: f64) -> Affine {
        with(|t| {
            let r = t.range(self);
            if !(r.lo.is_finite() && r.hi.is_finite()) {
                t.fail(|| "clamp of a non-finite enclosure".to_string());
                return t.entire();
            }
            if lo <= r.lo && r.hi <= hi {
                return self;
            }
            if r.hi <= lo {
                return t.constant(lo);
            }
            if r.lo >= hi {
                return t.constant(hi);
            }
            let (a, b) = (r.lo, r.hi);
            let (fa, fb) = (a.clamp(lo, hi), b.clamp(lo, hi));
            let rad = t.radius(self);
            // Candidate slopes: the secant (Chebyshev), 0 (the clamp's range as a box: the
            // result stays within [lo, hi]) and 1; the one giving the narrowest result is taken.
            let mut best: Option<(f64, f64, f64, f64)> = None;
            let secant = (fb - fa) / (b - a);
            for alpha in [secant, 0.0, 1.0] {
                let g = |x: f64| {
                    Interval::point(x.clamp(lo, hi)) - Interval::point(alpha) * Interval::point(x)
                };
                let mut gi = g(a).hull(&g(b));
                for k in [lo, hi] {
                    if a < k && k < b {
                        gi = gi.hull(&g(k));
                    }
                }
                let zeta = 0.5 * gi.lo + 0.5 * gi.hi;
                let delta = next_up((gi.hi - zeta).max(zeta - gi.lo));
                let width = alpha.abs() * rad + delta;
                if best.is_none_or(|b| width < b.3) {
                    best = Some((alpha, zeta, delta, width));
                }
            }
            let (alpha, zeta, delta, _) = best.unwrap_or((0.0, 0.0, f64::INFINITY, 0.0));
            t.affine_map(self, alpha, zeta, delta)
        })
    }

    fn simple(self, f: &'static Fun) -> Affine {
        with(|t| t.unary(self, f))
    }
}

impl Add for Affine {
    type Output = Affine;
    fn add(self, o: Affine) -> Affine {
        with(|t| t.add_signed(self, o, 1.0))
    }
}

impl Sub for Affine {
    type Output = Affine;
    fn sub(self, o: Affine) -> Affine {
        with(|t| t.add_signed(self, o, -1.0))
    }
}

impl Neg for Affine {
    type Output = Affine;
    fn neg(self) -> Affine {
        with(|t| t.negate(self))
    }
}

impl Mul for Affine {
    type Output = Affine;
    fn mul(self, o: Affine) -> Affine {
        with(|t| t.mul(self, o))
    }
}

impl Div for Affine {
    type Output = Affine;
    fn div(self, o: Affine) -> Affine {
        let konst = with(|t| t.is_const(o).then(|| t.c[t.check(o)]));
        match konst {
            Some(k) if k != 0.0 && k.is_finite() => with(|t| t.div_const(self, k)),
            _ => {
                let q = with(|t| {
                    let r = t.range(o);
                    (r.lo > 0.0 || r.hi < 0.0).then_some(())
                });
                if q.is_none() {
                    return o.recip();
                }
                let inv = o.recip();
                // x · (1/y) encloses x/y exactly; the program's ÷ rounds once more (z is
                // fresh, so its radius may grow in place).
                with(|t| {
                    let z = t.mul(self, inv);
                    let iz = t.check(z);
                    let r = t.radius(z);
                    t.err[iz] = add_up(t.err[iz], rnd(t.c[iz].abs() + r));
                    z
                })
            }
        }
    }
}

impl Num for Affine {
    fn c(x: f64) -> Self {
        Affine::constant(x)
    }
    fn abs(self) -> Self {
        let r = self.range();
        if r.lo >= 0.0 {
            self
        } else if r.hi <= 0.0 {
            -self
        } else {
            self.simple(&ABS)
        }
    }
    fn powf(self, p: f64) -> Self {
        self.pow_like(p, false)
    }
    fn sat(self) -> Self {
        self.clamp_impl(-1.0, 1.0)
    }
    fn sig(self, p: f64) -> Self {
        self.pow_like(p, true)
    }
    fn exp(self) -> Self {
        self.simple(&EXP)
    }
    fn tanh(self) -> Self {
        self.simple(&TANH)
    }
    fn sqrt(self) -> Self {
        self.simple(&SQRT)
    }
    fn cbrt(self) -> Self {
        self.simple(&CBRT)
    }
    /// ⌊x⌋: a constant when the range lies in one unit cell, else x − 1/2 ± 1/2.
    fn floor(self) -> Self {
        let r = self.range();
        if r.lo.is_finite() && r.hi.is_finite() && r.lo.floor() == r.hi.floor() {
            return Affine::constant(r.lo.floor());
        }
        with(|t| {
            if !(r.lo.is_finite() && r.hi.is_finite()) {
                t.fail(|| "floor of a non-finite enclosure".to_string());
                return t.entire();
            }
            // t − 1 < ⌊t⌋ ≤ t: α = 1, ζ = −1/2, δ = 1/2 (exact in f64).
            t.affine_map(self, 1.0, -0.5, 0.5)
        })
    }
    fn clamp(self, lo: f64, hi: f64) -> Self {
        self.clamp_impl(lo, hi)
    }
    fn decide_gt(self, c: f64) -> Option<bool> {
        self.range().decide_gt(c)
    }
    fn finite(self) -> bool {
        self.range().finite()
    }
    fn enclosure(self) -> Interval {
        self.range()
    }
    fn site(name: &'static str) {
        with(|t| t.set_site(name));
    }
}

#[cfg(test)]
#[path = "affine_tests.rs"]
mod tests;
