//! Tracking metrics over the steady-state window [a, b].
//!
//! Samples t_k with a ≤ t_k ≤ b are used. Per joint: max |e| and RMS e with e = θ_exp − θ_l,
//! computed from the *true* link position of the plant (not the encoder reading; the paper's
//! robot errors come from an external tracker). For the robot, the Cartesian
//! RMSE = sqrt((1/N) Σ_k ‖ξ_e(t_k) − ξ_exp(t_k)‖²) in mm (Eq. (35) with the square it is missing:
//! as printed it averages the norm, which is not an RMS). max |actuation| is the largest applied
//! (saturated) motor torque per joint in the window. `torque_hf_rms` is the actuator's
//! chattering index: the RMS over the window of τ_m minus its centred [`HF_WINDOW_S`] moving
//! average ([`torque_hf_rms`]), i.e. the torque content above ≈ 20 Hz (the moving average's
//! first null), where the reference and the link modes have none.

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
    /// Per joint max |τ_m| \[Nm\] in the window.
    pub max_abs_actuation: Vec<f64>,
    /// Per joint fraction of window samples with a saturated motor command.
    pub saturation_fraction: Vec<f64>,
    /// Per joint RMS of τ_m above the cut-off (the chattering index, N·m; see the module doc).
    pub torque_hf_rms: Vec<f64>,
    /// Number of samples the metrics are computed over (window, or the whole run if failed).
    pub window_samples: usize,
    /// Why the run stopped early (diverged, plant/controller error), or null.
    pub failure: Option<String>,
}

#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    count: usize,
    max_e: [f64; 3],
    sum_e2: [f64; 3],
    sum_c2: f64,
    max_u: [f64; 3],
    sat: [usize; 3],
}

impl Sums {
    fn add(&mut self, n: usize, e: &[f64; 3], cart_err2: f64, u: &[f64; 3], saturated: &[bool; 3]) {
        self.count += 1;
        for i in 0..n {
            self.max_e[i] = self.max_e[i].max(e[i].abs());
            self.sum_e2[i] += e[i] * e[i];
            self.max_u[i] = self.max_u[i].max(u[i].abs());
            self.sat[i] += usize::from(saturated[i]);
        }
        self.sum_c2 += cart_err2;
    }
}

/// Width of the centred moving average that [`torque_hf_rms`] removes \[s\].
pub const HF_WINDOW_S: f64 = 0.05;

/// RMS over the samples `idx` of τ_m − (its centred moving average over [`HF_WINDOW_S`],
/// truncated at the ends of the run) for joint `j` of `tau`, sampled at period `ts`.
pub fn torque_hf_rms(tau: &[[f64; 3]], idx: &[usize], j: usize, ts: f64) -> f64 {
    let len = tau.len();
    let half = ((HF_WINDOW_S / ts) / 2.0).round().max(1.0) as usize;
    let mut prefix = Vec::with_capacity(len + 1);
    prefix.push(0.0f64);
    for k in 0..len {
        prefix.push(prefix[k] + tau[k][j]);
    }
    let mut acc = 0.0;
    for &k in idx {
        let lo = k.saturating_sub(half);
        let hi = (k + half + 1).min(len);
        let mean = (prefix[hi] - prefix[lo]) / (hi - lo) as f64;
        let d = tau[k][j] - mean;
        acc += d * d;
    }
    (acc / idx.len().max(1) as f64).sqrt()
}

/// Streaming accumulator for [`RunMetrics`]. A failed run (diverged) reports its metrics over
/// all samples it ran (so max |e| shows the divergence), not over the window.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    n: usize,
    window: [f64; 2],
    in_window: Sums,
    all: Sums,
    cartesian: bool,
    /// Every sample's time and torque, for the chattering index (needs samples after t_k).
    t: Vec<f64>,
    tau: Vec<[f64; 3]>,
}

impl MetricsAccumulator {
    /// New accumulator for `n` joints.
    pub fn new(n: usize, window: [f64; 2], cartesian: bool) -> Self {
        MetricsAccumulator {
            n,
            window,
            in_window: Sums::default(),
            all: Sums::default(),
            cartesian,
            t: Vec::new(),
            tau: Vec::new(),
        }
    }

    /// Add sample k (counted in the window sums if t_k lies in the window).
    pub fn add(
        &mut self,
        t: f64,
        e: &[f64; 3],
        cart_err2: f64,
        u: &[f64; 3],
        saturated: &[bool; 3],
    ) {
        self.all.add(self.n, e, cart_err2, u, saturated);
        self.t.push(t);
        self.tau.push(*u);
        if t >= self.window[0] - 1e-12 && t <= self.window[1] + 1e-12 {
            self.in_window.add(self.n, e, cart_err2, u, saturated);
        }
    }

    /// Finish.
    pub fn finish(
        &self,
        controller: &str,
        units: Vec<&'static str>,
        failure: Option<String>,
    ) -> RunMetrics {
        let w = if failure.is_some() {
            &self.all
        } else {
            &self.in_window
        };
        let c = w.count.max(1) as f64;
        let n = self.n;
        let (a, b) = (self.window[0], self.window[1]);
        let idx: Vec<usize> = (0..self.t.len())
            .filter(|&k| failure.is_some() || (self.t[k] >= a - 1e-12 && self.t[k] <= b + 1e-12))
            .collect();
        let ts = match self.t.len() {
            0 | 1 => 1.0,
            m => (self.t[m - 1] - self.t[0]) / (m - 1) as f64,
        };
        RunMetrics {
            controller: controller.to_string(),
            steady_state_window_s: self.window,
            max_abs_error: w.max_e[..n].to_vec(),
            rms_error: (0..n).map(|i| (w.sum_e2[i] / c).sqrt()).collect(),
            error_units: units,
            cartesian_rmse_mm: self.cartesian.then(|| 1e3 * (w.sum_c2 / c).sqrt()),
            max_abs_actuation: w.max_u[..n].to_vec(),
            saturation_fraction: (0..n).map(|i| w.sat[i] as f64 / c).collect(),
            torque_hf_rms: (0..n)
                .map(|i| torque_hf_rms(&self.tau, &idx, i, ts))
                .collect(),
            window_samples: w.count,
            failure,
        }
    }
}
