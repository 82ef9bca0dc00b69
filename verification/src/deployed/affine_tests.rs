//! The affine arithmetic against exact rationals and against the f64 program it encloses.
//!
//! The property: for forms over three shared symbols with dyadic coefficients (so that their
//! value at a dyadic sample of the symbols is an exact f64), every operation's result, at the
//! same sample of the shared symbols and with its own new symbols free, contains the value the
//! f64 program computes from the operands' values, and (for the rational operations) the exact
//! rational result. It must fail when the product's rest symbol or the rounding terms are
//! dropped (the two mutants of [`crate::mutation`]).

use num_rational::BigRational;
use quickcheck::{Arbitrary, Gen, QuickCheck, TestResult};

use super::*;
use crate::mutation::{self, Mutant};

fn q(x: f64) -> BigRational {
    BigRational::from_float(x).expect("finite")
}

fn abs(x: BigRational) -> BigRational {
    if x < q(0.0) {
        -x
    } else {
        x
    }
}

/// The set a form takes at a sample of symbols 0..3, the other symbols and the private radius
/// free: the centre there and the free radius (exact rationals).
fn slice(f: &Form, eps: &[f64; 3]) -> (BigRational, BigRational) {
    let mut centre = q(f.c);
    let mut free = q(f.err);
    for &(s, a) in &f.terms {
        if (s as usize) < 3 {
            centre += q(a) * q(eps[s as usize]);
        } else {
            free += abs(q(a));
        }
    }
    (centre, free)
}

fn holds(f: &Form, eps: &[f64; 3], v: &BigRational) -> bool {
    let (c, r) = slice(f, eps);
    abs(v - c) <= r
}

/// One operand: c = m0 2^E, aᵢ = mᵢ 2^(E − kᵢ) on symbols 0..3 (12-bit mantissas).
#[derive(Debug, Clone)]
struct Operand {
    c: (i16, i8),
    terms: Vec<(u8, i16, u8)>,
}

impl Operand {
    fn form(&self) -> Form {
        let e = self.c.1 as i32;
        let mut terms: Vec<(u32, f64)> = self
            .terms
            .iter()
            .filter(|t| t.1 != 0)
            .map(|&(s, m, k)| (s as u32, m as f64 * 2f64.powi(e - k as i32)))
            .collect();
        terms.sort_by_key(|t| t.0);
        terms.dedup_by_key(|t| t.0);
        Form {
            c: self.c.0 as f64 * 2f64.powi(e),
            err: 0.0,
            terms,
        }
    }
}

impl Arbitrary for Operand {
    fn arbitrary(g: &mut Gen) -> Self {
        let m = |g: &mut Gen| i16::arbitrary(g) % 4096;
        let e = (u8::arbitrary(g) % 15) as i8 - 8;
        let mut terms = Vec::new();
        for s in 0..3u8 {
            if u8::arbitrary(g) % 10 < 7 {
                terms.push((s, m(g), u8::arbitrary(g) % 17));
            }
        }
        Operand {
            c: (m(g), e),
            terms,
        }
    }
    fn shrink(&self) -> Box<dyn Iterator<Item = Self>> {
        let me = self.clone();
        Box::new((0..self.terms.len()).map(move |i| {
            let mut o = me.clone();
            o.terms.remove(i);
            o
        }))
    }
}

const OPS: u8 = 22;

#[derive(Debug, Clone)]
struct Case {
    x: Operand,
    y: Operand,
    op: u8,
    eps: Vec<[i8; 3]>,
}

impl Arbitrary for Case {
    fn arbitrary(g: &mut Gen) -> Self {
        let mut eps: Vec<[i8; 3]> = (0..6)
            .map(|_| std::array::from_fn(|_| i8::arbitrary(g) % 17))
            .collect();
        // The corners, where a dropped rest shows first.
        eps.push([16, 16, 16]);
        eps.push([-16, 16, -16]);
        Case {
            x: Operand::arbitrary(g),
            y: Operand::arbitrary(g),
            op: u8::arbitrary(g) % OPS,
            eps,
        }
    }
    fn shrink(&self) -> Box<dyn Iterator<Item = Self>> {
        let me = self.clone();
        Box::new(self.x.shrink().map(move |x| Case { x, ..me.clone() }))
    }
}

/// The operations, written once over [`Num`] (so the f64 program and the enclosure run the
/// same code); `None` where the operation's domain excludes the operands' ranges.
fn apply<T: Num>(op: u8, x: T, y: T, scale: f64) -> T {
    match op {
        0 => x + y,
        1 => x - y,
        2 => x * y,
        3 => x / y,
        4 => -x,
        5 => x.abs(),
        6 => x.abs().powf(0.5),
        7 => x.sig(1.5),
        8 => (x / T::c(scale)).sat(),
        9 => x.clamp(-0.25 * scale, 0.5 * scale),
        10 => (x / T::c(scale)).exp(),
        11 => (x / T::c(scale)).tanh(),
        12 => x.sqrt(),
        13 => x.cbrt(),
        14 => (x / T::c(scale * 0.01)).floor(),
        15 => x * x,
        16 => x * -x,
        17 => x.abs().powf(1.5),
        // The plant's and the controller's shapes: Stribeck, friction sign, hysteresis,
        // surface, spring.
        18 => (-(x / T::c(scale)) * (x / T::c(scale))).exp(),
        19 => x.abs() * y - T::c(3.0) * x * y.abs(),
        20 => T::c(40.0) * x + y + T::c(0.2) * y.sig(1.5),
        _ => T::c(30.0) * x + T::c(5481.0) * x * x * x,
    }
}

/// Whether op is exact-rational (its exact result is checked too).
fn rational(op: u8) -> bool {
    matches!(op, 0..=5 | 8 | 9 | 14..=16 | 21)
}

fn exact(op: u8, x: &BigRational, y: &BigRational, scale: f64) -> BigRational {
    let s = q(scale);
    let clamp = |v: BigRational, lo: BigRational, hi: BigRational| {
        if v < lo {
            lo
        } else if v > hi {
            hi
        } else {
            v
        }
    };
    match op {
        0 => x + y,
        1 => x - y,
        2 => x * y,
        3 => x / y,
        4 => -x.clone(),
        5 => abs(x.clone()),
        8 => clamp(x / &s, q(-1.0), q(1.0)),
        9 => clamp(x.clone(), q(-0.25 * scale), q(0.5 * scale)),
        14 => (x / q(scale * 0.01)).floor(),
        15 => x * x,
        16 => -(x * x),
        _ => q(30.0) * x + q(5481.0) * x * x * x,
    }
}

fn domain_ok(op: u8, xr: Interval, yr: Interval) -> bool {
    match op {
        3 => yr.lo > 0.0 || yr.hi < 0.0,
        12 => xr.lo >= 0.0,
        _ => true,
    }
}

fn property(c: Case) -> TestResult {
    let scale = 2f64.powi(c.x.c.1 as i32 + 11);
    let _s = Scope::open(Limits::default()).unwrap();
    for _ in 0..3 {
        _s.new_symbol("test").unwrap();
    }
    let (fx, fy) = (c.x.form(), c.y.form());
    let (x, y) = (Affine::from_form(&fx), Affine::from_form(&fy));
    if !domain_ok(c.op, x.range(), y.range()) {
        return TestResult::discard();
    }
    let z = apply(c.op, x, y, scale);
    if _s.failure().is_some() {
        return TestResult::discard();
    }
    let fz = z.form();
    for e in &c.eps {
        let eps = e.map(|j| j as f64 / 16.0);
        // The operands' values at the sample: exact in f64 by construction.
        let (vx, vy) = (slice(&fx, &eps).0, slice(&fy, &eps).0);
        let (px, py) = (
            fx.c + fx
                .terms
                .iter()
                .map(|t| t.1 * eps[t.0 as usize])
                .sum::<f64>(),
            fy.c + fy
                .terms
                .iter()
                .map(|t| t.1 * eps[t.0 as usize])
                .sum::<f64>(),
        );
        assert!(q(px) == vx && q(py) == vy, "operand values not exact");
        let program: f64 = apply(c.op, px, py, scale);
        if !program.is_finite() {
            continue;
        }
        if !holds(&fz, &eps, &q(program)) {
            return TestResult::error(format!(
                "op {} at {eps:?}: program value {program:e} outside {fz:?}",
                c.op
            ));
        }
        if rational(c.op) && !holds(&fz, &eps, &exact(c.op, &vx, &vy, scale)) {
            return TestResult::error(format!(
                "op {} at {eps:?}: exact value outside {fz:?}",
                c.op
            ));
        }
    }
    TestResult::passed()
}

fn check(tests: u64, seed: u64) -> Result<u64, TestResult> {
    QuickCheck::new()
        .tests(tests)
        .max_tests(20 * tests)
        .rng(Gen::from_size_and_seed(100, seed))
        .quicktest(property as fn(Case) -> TestResult)
}

#[test]
fn every_operation_encloses_the_program_and_the_exact_result() {
    mutation::set(Mutant::None);
    if let Err(e) = check(3000, 21) {
        panic!("{e:?}");
    }
}

#[test]
fn the_property_catches_a_product_without_its_rest_symbol() {
    mutation::set(Mutant::AffineProductWithoutRest);
    let r = check(3000, 21);
    mutation::set(Mutant::None);
    assert!(r.is_err(), "the dropped quadratic rest went unnoticed");
}

/// Crafted inputs whose exact results are not f64 values: the enclosure holds them only
/// through its rounding terms (a centre-only enclosure misses them), and the program's value.
fn crafted() -> Vec<(String, Form, BigRational, f64)> {
    let _s = Scope::open(Limits::default()).unwrap();
    let s0 = _s.new_symbol("test").unwrap();
    let mut out = Vec::new();
    let mut case = |name: &str, z: Affine, exact: BigRational, program: f64| {
        out.push((name.to_string(), z.form(), exact, program));
    };
    let (a, b) = (0.1, 0.2);
    case("0.1 + 0.2", Affine::c(a) + Affine::c(b), q(a) + q(b), a + b);
    case("0.1 × 0.2", Affine::c(a) * Affine::c(b), q(a) * q(b), a * b);
    case(
        "1 / 3",
        Affine::c(1.0) / Affine::c(3.0),
        q(1.0) / q(3.0),
        1.0 / 3.0,
    );
    // With a shared symbol: x = 0.1 + 2⁻⁴⁰ ε; at ε = 0 the sum is 0.1 + 0.2 again.
    let x = Affine::from_form(&Form {
        c: a,
        err: 0.0,
        terms: vec![(s0, 2f64.powi(-40))],
    });
    case("(0.1 + ε) + 0.2", x + Affine::c(b), q(a) + q(b), a + b);
    case("(0.1 + ε) / 3", x / Affine::c(3.0), q(a) / q(3.0), a / 3.0);
    out
}

#[test]
fn rounding_is_outward_on_crafted_inputs() {
    mutation::set(Mutant::None);
    for (name, f, exact, program) in crafted() {
        let eps = [0.0; 3];
        assert!(holds(&f, &eps, &exact), "{name}: exact value outside {f:?}");
        assert!(
            holds(&f, &eps, &q(program)),
            "{name}: program value outside"
        );
        // The exact result is not the centre: without the rounding terms it would be missed.
        let (c, _) = slice(&f, &eps);
        assert!(c != exact, "{name}: not a crafted case (exact = centre)");
    }
    mutation::set(Mutant::AffineWithoutRounding);
    let missed = crafted()
        .into_iter()
        .filter(|(_, f, exact, _)| !holds(f, &[0.0; 3], exact))
        .count();
    mutation::set(Mutant::None);
    assert_eq!(
        missed, 5,
        "without rounding terms every crafted result is missed"
    );
}

#[test]
fn shared_symbols_cancel_and_squares_are_centred() {
    let _s = Scope::open(Limits::default()).unwrap();
    let x = Affine::uncertain(Interval { lo: 1.0, hi: 3.0 }, "x");
    assert!((x - x).radius() < 1e-15);
    let r = (x * x).range();
    // [1, 3]² = [1, 9]; the centred square: c² ± (2|c|r + r²/2) + r²/2 = [0, 9] at c = 2, r = 1.
    assert!(r.lo <= 1.0 && r.hi >= 9.0 && r.hi < 9.0 + 1e-12, "{r:?}");
    // x·(−x): the negated square, not a symmetric ±r² rest.
    let n = (x * -x).range();
    assert!(n.hi >= -1.0 && n.lo <= -9.0 && n.lo > -9.0 - 1e-12, "{n:?}");
}

#[test]
fn scopes_do_not_nest_and_limits_are_refused_not_exceeded() {
    let s = Scope::open(Limits {
        max_symbols: 4,
        max_entries: 1000,
    })
    .unwrap();
    assert!(Scope::open(Limits::default()).is_err());
    let mut x = Affine::uncertain(Interval { lo: 0.0, hi: 1.0 }, "x");
    for _ in 0..10 {
        x = x * x + Affine::uncertain(Interval { lo: 0.0, hi: 1.0 }, "y");
    }
    assert!(s.symbols() <= 4);
    assert!(
        s.failure().unwrap().contains("limit of 4"),
        "{:?}",
        s.failure()
    );
    assert!(!x.finite());
}

#[test]
#[should_panic(expected = "after its tape was reset")]
fn a_handle_from_before_a_reset_is_refused() {
    let s = Scope::open(Limits::default()).unwrap();
    let x = Affine::c(1.0);
    s.reset();
    let _ = x + x;
}

/// The interval extensions the trait gained (exp, tanh, √, ∛, ⌊⌋, clamp) hold the program's
/// value at points and over ranges (√ and ∛ checked exactly: y² ≶ x, y³ ≶ x in rationals).
#[test]
fn interval_library_functions_enclose_the_program_values() {
    let mut x = 0.3f64;
    for i in 0..4000 {
        x = (x * 7.31 + 0.17).fract() * 40.0 - 20.0;
        let p = Interval::point(x);
        for (f, v) in [
            (p.exp(), x.exp()),
            (p.tanh(), x.tanh()),
            (p.cbrt(), x.cbrt()),
            (p.floor(), x.floor()),
            (p.clamp(-3.0, 2.0), x.clamp(-3.0, 2.0)),
        ] {
            assert!(f.contains(v), "{i}: {f:?} does not hold {v}");
        }
        let c = p.cbrt();
        let cube = |y: f64| q(y) * q(y) * q(y);
        assert!(cube(c.lo) <= q(x) && q(x) <= cube(c.hi), "cbrt({x})");
        let a = x.abs();
        let s = Interval::point(a).sqrt();
        assert!(
            q(s.lo) * q(s.lo) <= q(a) && q(a) <= q(s.hi) * q(s.hi),
            "sqrt({a})"
        );
        let r = Interval { lo: x, hi: x + 1.5 };
        for t in [x, x + 0.7, x + 1.5] {
            assert!(r.exp().contains(t.exp()) && r.tanh().contains(t.tanh()));
            assert!(r.cbrt().contains(t.cbrt()) && r.floor().contains(t.floor()));
        }
    }
    assert_eq!(Interval { lo: -1.0, hi: 1.0 }.sqrt(), Interval::entire());
    assert_eq!(Interval { lo: 0.2, hi: 0.9 }.decide_gt(0.1), Some(true));
    assert_eq!(Interval { lo: 0.2, hi: 0.9 }.decide_gt(0.9), Some(false));
    assert_eq!(Interval { lo: 0.2, hi: 0.9 }.decide_gt(0.5), None);
}
