//! The held external torque sequences |τ_ext| ≤ D of the reachability's point runs and of the
//! real-plant simulations over a box.

use serde::Serialize;

/// A held external torque sequence |τ_ext| ≤ D.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Wave {
    /// τ_ext = value.
    Constant { value: f64 },
    /// ±amplitude, the sign switching every `half_period` samples.
    Square { amplitude: f64, half_period: usize },
}

impl Wave {
    /// τ_ext at sample k.
    pub fn at(&self, k: usize) -> f64 {
        match *self {
            Wave::Constant { value } => value,
            Wave::Square {
                amplitude,
                half_period,
            } => {
                if (k / half_period.max(1)) & 1 == 0 {
                    amplitude
                } else {
                    -amplitude
                }
            }
        }
    }

    /// The largest |τ_ext| of the wave.
    pub fn bound(&self) -> f64 {
        match *self {
            Wave::Constant { value } => value.abs(),
            Wave::Square { amplitude, .. } => amplitude.abs(),
        }
    }
}
