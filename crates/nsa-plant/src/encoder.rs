//! Encoders: quantised motor and link positions, optional deterministic noise.
//!
//! The controller sees only these readings (no velocity sensor), as on the paper's DSP that
//! "read\[s\] and process\[es\] the signal from the maxon motor encoder" (§5.1).
//!
//! A reading is q̃ = Δ · ⌊q/Δ + w⌋ with Δ = 2π/counts_per_rev (rad), or
//! Δ = 2π r_e / counts_per_rev (m) for the prismatic joint, whose link encoder reads an idler
//! pulley of radius r_e on the slider cable. w is optional Gaussian noise in counts (σ =
//! `noise_counts`, electrical jitter of the interpolation), drawn once per noise period
//! T_w (`noise_period`, 1 ms by default: the rate of the paper's DSP) and held in between.
//! The noise of period k = ⌊t/T_w + 10⁻⁶⌋ is a pure function (SplitMix64 hash, then Box–Muller)
//! of (seed, channel, k), so it carries no state of its own (saving and restoring the plant
//! state restores the noise stream bitwise) and it does not depend on the last bits of the
//! time: a master that accumulates its time (t = 11.999999999998789 after 12 000 steps of 1 ms)
//! and one that multiplies (t = 12) read the same counts. It once hashed the bits of t itself,
//! which made results depend on the importer's time arithmetic.

use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, PlantError};

/// Encoder parameters of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Encoder {
    /// Motor encoder counts per motor revolution (after quadrature).
    pub motor_counts_per_rev: f64,
    /// Link encoder counts per revolution.
    pub link_counts_per_rev: f64,
    /// Radius of the link encoder's idler pulley \[m\] (prismatic joint only; 0 for revolute).
    #[serde(default)]
    pub link_pulley_radius: f64,
    /// Standard deviation of the reading noise, in counts (0: no noise).
    #[serde(default)]
    pub noise_counts: f64,
    /// Seed of the noise.
    #[serde(default)]
    pub seed: u64,
    /// Period T_w \[s\] over which one noise sample is held (default 1 ms).
    #[serde(default = "default_noise_period")]
    pub noise_period: f64,
}

fn default_noise_period() -> f64 {
    1e-3
}

/// Index k of the noise period that contains t: ⌊t/T_w + 10⁻⁶⌋. The 10⁻⁶ (a millionth of a
/// period) absorbs the rounding of a time that is an integer number of periods computed in
/// another way (accumulated, or as a difference of grid times).
#[inline]
pub fn noise_index(t: f64, period: f64) -> i64 {
    (t / period + 1e-6).floor() as i64
}

/// The SplitMix64 mixing function (Steele, Lea, Flood 2014): one step of the generator
/// applied to `x`. The encoder noise hashes with it, and the verification's case generators
/// draw with it, so every random number of the project is a pure function of its seed.
#[inline]
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The 53 high bits of `bits` as a number in [0, 1): the one uniform draw of the project's
/// generators (the campaign's cases, the verification's generated cases, the encoder noise).
#[inline]
pub fn unit(bits: u64) -> f64 {
    (bits >> 11) as f64 / (1u64 << 53) as f64
}

/// `bits` as a uniform number in [lo, hi) ([`unit()`]).
#[inline]
pub fn uniform(bits: u64, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * unit(bits)
}

/// The SplitMix64 generator: each draw is [`splitmix64`] of the state, which then advances by
/// the golden gamma 0x9E3779B97F4A7C15 (the reference generator of Steele, Lea and Flood).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let x = splitmix64(self.0);
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        x
    }

    /// Uniform in [0, 1) ([`unit()`]).
    pub fn unit(&mut self) -> f64 {
        unit(self.next_u64())
    }

    /// Uniform in [lo, hi) ([`uniform`]).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        uniform(self.next_u64(), lo, hi)
    }
}

/// Standard normal sample, a pure function of (seed, channel, index of the noise period).
pub fn gaussian(seed: u64, channel: u64, k: i64) -> f64 {
    let h1 = splitmix64(seed ^ splitmix64(channel ^ splitmix64(k as u64)));
    let h2 = splitmix64(h1);
    // Uniforms in (0, 1].
    let u1 = ((h1 >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
    let u2 = unit(h2);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl Encoder {
    /// Validate the parameters.
    pub fn validate(&self, path: &str, prismatic: bool) -> Result<(), PlantError> {
        positive(
            &format!("{path}.motor_counts_per_rev"),
            self.motor_counts_per_rev,
        )?;
        positive(
            &format!("{path}.link_counts_per_rev"),
            self.link_counts_per_rev,
        )?;
        if prismatic {
            positive(
                &format!("{path}.link_pulley_radius"),
                self.link_pulley_radius,
            )?;
        }
        non_negative(&format!("{path}.noise_counts"), self.noise_counts)?;
        positive(&format!("{path}.noise_period"), self.noise_period)
    }

    /// Motor resolution Δ_m \[rad\].
    pub fn motor_resolution(&self) -> f64 {
        std::f64::consts::TAU / self.motor_counts_per_rev
    }

    /// Link resolution Δ_l \[rad\] or \[m\].
    pub fn link_resolution(&self, prismatic: bool) -> f64 {
        let per_rev = std::f64::consts::TAU / self.link_counts_per_rev;
        if prismatic {
            per_rev * self.link_pulley_radius
        } else {
            per_rev
        }
    }

    #[inline]
    fn quantise(&self, x: f64, res: f64, channel: u64, t: f64) -> f64 {
        let w = if self.noise_counts > 0.0 {
            self.noise_counts * gaussian(self.seed, channel, noise_index(t, self.noise_period))
        } else {
            0.0
        };
        res * (x / res + w).floor()
    }

    /// Motor reading at time t (channel distinguishes joints/encoders in the noise hash).
    pub fn read_motor(&self, theta_r: f64, t: f64, joint: usize) -> f64 {
        self.quantise(theta_r, self.motor_resolution(), 2 * joint as u64, t)
    }

    /// Link reading at time t.
    pub fn read_link(&self, q: f64, prismatic: bool, t: f64, joint: usize) -> f64 {
        self.quantise(q, self.link_resolution(prismatic), 2 * joint as u64 + 1, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference SplitMix64 stream of seed 0, and the draws in [0, 1) and [lo, hi).
    #[test]
    fn splitmix64_is_the_reference_generator() {
        let mut g = SplitMix64(0);
        assert_eq!(g.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(g.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(unit(0), 0.0);
        assert_eq!(unit(u64::MAX), 1.0 - 2f64.powi(-53));
        assert_eq!(uniform(1 << 63, -1.0, 3.0), 1.0);
    }
}
