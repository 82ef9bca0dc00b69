//! Tracking metrics over the steady-state window [a, b].
//!
//! Samples t_k with a ≤ t_k ≤ b are used. Per joint: max |e| and RMS e with e = θ_exp − θ_l,
//! computed from the *true* link position of the plant (not the encoder reading; the paper's
//! robot errors come from an external tracker). For the robot, the Cartesian
//! RMSE = sqrt((1/N) Σ_k ‖ξ_e(t_k) − ξ_exp(t_k)‖²) in mm (Eq. (35) with the square it is missing:
//! as printed it averages the norm, which is not an RMS). max |actuation| is the largest applied
//! (saturated) motor torque per joint in the window.

use serde::Serialize;

/// Metrics of one run (the JSON object of one entry of "runs").
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetrics {
    /// Controller label.
    pub controller: String,
    /// [a, b] in seconds.
    pub steady_state_window_s: [f64; 2],
    /// Per joint max |e|.
    pub max_abs_error: Vec<f64>,
    /// Per joint RMS e.
    pub rms_error: Vec<f64>,
    /// "rad" or "m" per joint.
    pub error_units: Vec<&'static str>,
    /// Cartesian RMSE in mm (robot), null for the single joint.
    pub cartesian_rmse_mm: Option<f64>,
    /// Per joint max |τ_m| [Nm] in the window.
    pub max_abs_actuation: Vec<f64>,
    /// Per joint fraction of window samples with a saturated motor command.
    pub saturation_fraction: Vec<f64>,
    /// Number of samples in the window.
    pub window_samples: usize,
    /// Why the run stopped early (diverged, plant/controller error), or null.
    pub failure: Option<String>,
}

/// Streaming accumulator for [`RunMetrics`].
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    n: usize,
    window: [f64; 2],
    count: usize,
    max_e: [f64; 3],
    sum_e2: [f64; 3],
    sum_c2: f64,
    max_u: [f64; 3],
    sat: [usize; 3],
    cartesian: bool,
}

impl MetricsAccumulator {
    /// New accumulator for `n` joints.
    pub fn new(n: usize, window: [f64; 2], cartesian: bool) -> Self {
        MetricsAccumulator {
            n,
            window,
            count: 0,
            max_e: [0.0; 3],
            sum_e2: [0.0; 3],
            sum_c2: 0.0,
            max_u: [0.0; 3],
            sat: [0; 3],
            cartesian,
        }
    }

    /// Add sample k if its time lies in the window.
    pub fn add(
        &mut self,
        t: f64,
        e: &[f64; 3],
        cart_err2: f64,
        u: &[f64; 3],
        saturated: &[bool; 3],
    ) {
        if t < self.window[0] - 1e-12 || t > self.window[1] + 1e-12 {
            return;
        }
        self.count += 1;
        for i in 0..self.n {
            self.max_e[i] = self.max_e[i].max(e[i].abs());
            self.sum_e2[i] += e[i] * e[i];
            self.max_u[i] = self.max_u[i].max(u[i].abs());
            self.sat[i] += usize::from(saturated[i]);
        }
        self.sum_c2 += cart_err2;
    }

    /// Finish.
    pub fn finish(
        &self,
        controller: &str,
        units: Vec<&'static str>,
        failure: Option<String>,
    ) -> RunMetrics {
        let c = self.count.max(1) as f64;
        let n = self.n;
        RunMetrics {
            controller: controller.to_string(),
            steady_state_window_s: self.window,
            max_abs_error: self.max_e[..n].to_vec(),
            rms_error: (0..n).map(|i| (self.sum_e2[i] / c).sqrt()).collect(),
            error_units: units,
            cartesian_rmse_mm: self.cartesian.then(|| 1e3 * (self.sum_c2 / c).sqrt()),
            max_abs_actuation: self.max_u[..n].to_vec(),
            saturation_fraction: (0..n).map(|i| self.sat[i] as f64 / c).collect(),
            window_samples: self.count,
            failure,
        }
    }
}
