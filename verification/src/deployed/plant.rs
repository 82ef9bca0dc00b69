//! The plant's right-hand side and integrator, transcribed over [`Num`] operation for
//! operation from `nsa_plant` (friction, NSA coupling, Bouc–Wen, Eq. (7), RK4, encoders), so
//! that at `f64` they are the plant's own arithmetic bit for bit (tested through the whole
//! closed loop) and at an enclosure they enclose it.
//!
//! The friction law is written without `Friction::force`'s two shortcuts (exp of
//! −r² < −746 is +0, tanh of |a| ≥ 22 is ±1): they are bitwise the plain formula (tested in
//! `nsa_plant`), and an enclosure needs no branch on them.

use nsa_plant::encoder::{gaussian, noise_index, Encoder};
use nsa_plant::friction::Friction;
use nsa_plant::hysteresis::BoucWen;
use nsa_plant::spring::NonlinearSpring;

use crate::certify::interval::Num;

/// Site names of the plant's non-linear elements (the affine arithmetic books its error
/// symbols under them).
pub mod site {
    pub const SPRING: &str = "spring cubic";
    pub const HYSTERESIS: &str = "Bouc-Wen hysteresis";
    pub const MOTOR_FRICTION: &str = "motor friction";
    pub const LINK_FRICTION: &str = "link friction";
    pub const LINK_DAMPING: &str = "link damping x velocity (parameter)";
    pub const LINK_INERTIA: &str = "division by the link inertia (parameter)";
    pub const MOTOR_SATURATION: &str = "plant torque saturation";
    pub const QUANTISER: &str = "encoder quantisation";
}

/// `Friction::force` as the plain formula: (F_c + (F_s − F_c) e^(−(v/v_s)²)) tanh(v/ε) + b_v v.
#[inline]
pub fn friction<T: Num>(f: &Friction, v: T) -> T {
    let r = v / T::c(f.stribeck_velocity);
    let e = -r * r;
    let stribeck = e.exp();
    let level = T::c(f.coulomb) + T::c(f.static_level - f.coulomb) * stribeck;
    let a = v / T::c(f.smoothing_velocity);
    let sign = a.tanh();
    level * sign + T::c(f.viscous) * v
}

/// `NonlinearSpring::torque`: k1 φ + k3 φ³ (as ((k3 φ) φ) φ).
#[inline]
pub fn spring_torque<T: Num>(s: &NonlinearSpring, phi: T) -> T {
    T::c(s.k1) * phi + T::c(s.k3) * phi * phi * phi
}

/// `Coupling::torque` of the NSA: τ_s(φ) + d φ̇ + k_h z.
#[inline]
pub fn coupling_torque<T: Num>(s: &NonlinearSpring, h: &BoucWen, phi: T, phi_dot: T, z: T) -> T {
    T::site(site::SPRING);
    let tau_s = spring_torque(s, phi);
    T::site(site::HYSTERESIS);
    tau_s + T::c(s.damping) * phi_dot + T::c(h.k_h) * z
}

/// `BoucWen::rate`: ż = A φ̇ − β|φ̇| z − γ φ̇ |z|.
#[inline]
pub fn hysteresis_rate<T: Num>(h: &BoucWen, z: T, phi_dot: T) -> T {
    T::site(site::HYSTERESIS);
    T::c(h.a) * phi_dot - T::c(h.beta) * phi_dot.abs() * z - T::c(h.gamma) * phi_dot * z.abs()
}

/// `nsa_plant::integrate::rk4` over the first `N` entries: n equal substeps of dt = h/n.
pub fn rk4<T: Num, const N: usize>(
    f: impl Fn(&[T; N]) -> [T; N],
    x: &mut [T; N],
    h: f64,
    n: usize,
) {
    let n = n.max(1);
    let dt = h / n as f64;
    let (half, sixth) = (0.5 * dt, dt / 6.0);
    for _ in 0..n {
        let k1 = f(x);
        let tmp: [T; N] = std::array::from_fn(|j| x[j] + T::c(half) * k1[j]);
        let k2 = f(&tmp);
        let tmp: [T; N] = std::array::from_fn(|j| x[j] + T::c(half) * k2[j]);
        let k3 = f(&tmp);
        let tmp: [T; N] = std::array::from_fn(|j| x[j] + T::c(dt) * k3[j]);
        let k4 = f(&tmp);
        for j in 0..N {
            x[j] = x[j] + T::c(sixth) * (k1[j] + T::c(2.0) * k2[j] + T::c(2.0) * k3[j] + k4[j]);
        }
    }
}

/// The encoder reading Δ⌊x/Δ + w⌋ (`Encoder::quantise`), w in counts.
#[inline]
pub fn quantise<T: Num>(x: T, res: f64, w: T) -> T {
    T::site(site::QUANTISER);
    T::c(res) * (x / T::c(res) + w).floor()
}

/// The noise w (counts) the plant adds to the reading of `channel` at plant time t: exactly
/// `Encoder::quantise`'s.
pub fn noise_counts(e: &Encoder, channel: u64, t: f64) -> f64 {
    if e.noise_counts > 0.0 {
        e.noise_counts * gaussian(e.seed, channel, noise_index(t, e.noise_period))
    } else {
        0.0
    }
}

/// The bound on |w| the noise generator can produce, in units of σ: Box–Muller with
/// u1 ≥ 2⁻⁵³ gives |g| ≤ √(−2 ln 2⁻⁵³) = √(106 ln 2) = 8.5717 (a property of the code,
/// `nsa_plant::encoder::gaussian`), rounded up.
pub const NOISE_SIGMAS: f64 = 8.572;
