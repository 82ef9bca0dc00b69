//! Per-case metrics, computed from the run's samples the same way whether the run went
//! through the FMUs or not.
//!
//! Over the experiment's steady-state window [a, b] (over every sample the run had if it
//! diverged, as `nsa_experiment::metrics` does), per joint:
//! * `max_abs_error`, `rms_error`: e = q_exp − q with q the **true** link position;
//! * `cartesian_rmse_mm` (robot): RMS of ‖p − p_exp‖ in mm;
//! * `saturation_fraction`: the fraction of samples whose motor command sits at the torque
//!   limit, |τ_m| = τ_max (the controller clamps to exactly ±τ_max);
//! * `torque_hf_rms` (`nsa_experiment::metrics::torque_hf_rms`, the same definition as the
//!   experiments' tables): the RMS of τ_m minus its centred 50 ms moving average, i.e. the torque
//!   content above the stated cut-off of [`HF_WINDOW_S`] (the moving average's first null is at
//!   1/0.05 s = 20 Hz; the reference and the plant's link modes are below 6 Hz): the chattering
//!   index, in N·m at the rotor;
//! * `max_abs_s`: max |s| (TSM laws; null for a PD, which has no s);
//! * `limit_cycle`: over the last `limit_cycle_window_s` of a run that did not diverge, some
//!   joint's error is *sustained* (the peak |e| of each half of that window is above
//!   `limit_cycle_threshold`, and the second half's peak is at least half the first's: not a
//!   decaying transient) and *periodic* (e − mean(e) changes sign at least 4 times, two
//!   periods), and it is *not a forced response*: its frequency, estimated from those sign
//!   changes as f = crossings / (2 · window), is above [`LC_MIN_HARMONIC`] × the reference's
//!   fundamental (the error a sine or circle leaves is periodic at the reference's low
//!   harmonics) and more than 25 % away from the disturbance frequency of the case. The
//!   definition of the campaign's limit-cycle finding, with the threshold stated in the spec;
//!   `limit_cycle_frequency_hz` reports f.

use serde::Serialize;

/// Width of the centred moving average that `torque_hf_rms` removes \[s\] (the definition
/// shared with the experiments' metrics).
pub use nsa_experiment::metrics::HF_WINDOW_S;
/// A limit cycle oscillates faster than this multiple of the reference's fundamental.
pub const LC_MIN_HARMONIC: f64 = 3.5;

/// The samples of one run that the metrics need (values at t_k before the step).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CaseTrace {
    /// t_k.
    pub t: Vec<f64>,
    /// True tracking error q_exp − q per joint.
    pub e: Vec<[f64; 3]>,
    /// The controller's ė (from the encoders).
    pub e_dot: Vec<[f64; 3]>,
    /// Sliding variable s.
    pub s: Vec<[f64; 3]>,
    /// Applied motor torque.
    pub tau_m: Vec<[f64; 3]>,
    /// Commanded spring torque τ_k*.
    pub tau_k_star: Vec<[f64; 3]>,
    /// Actual spring torque τ_k.
    pub tau_k: Vec<[f64; 3]>,
    /// Squared Cartesian error ‖p − p_exp‖² \[m²\] (robot; 0 for the single joint).
    pub cart_err2: Vec<f64>,
}

/// The metrics of one case and controller (the JSON keys of one entry of `results`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseMetrics {
    /// Per joint max |e| (rad, m for the robot's joint 3).
    pub max_abs_error: Vec<f64>,
    /// Per joint RMS e.
    pub rms_error: Vec<f64>,
    /// Robot: Cartesian RMSE in mm; null for the single joint.
    pub cartesian_rmse_mm: Option<f64>,
    /// Per joint fraction of samples at the torque limit.
    pub saturation_fraction: Vec<f64>,
    /// Per joint RMS of τ_m above the cut-off (N·m).
    pub torque_hf_rms: Vec<f64>,
    /// The run stopped early (|e| above `abort_error`, or a plant/controller/FMU error).
    pub diverged: bool,
    /// Time of the last sample of a run that stopped early.
    pub diverged_at: Option<f64>,
    /// A sustained periodic error above the threshold over the last seconds.
    pub limit_cycle: bool,
    /// Per joint: that joint's error is such a limit cycle.
    pub limit_cycle_joints: Vec<bool>,
    /// Per joint peak |e| over the limit-cycle window (the detector's amplitude).
    pub limit_cycle_amplitude: Vec<f64>,
    /// Per joint oscillation frequency of e over that window (mean crossings / 2T) \[Hz\].
    pub limit_cycle_frequency_hz: Vec<f64>,
    /// Per joint max |s| over the window (TSM), null for a PD.
    pub max_abs_s: Option<Vec<f64>>,
    /// Why the run stopped early, or null.
    pub failure: Option<String>,
}

/// Settings of the metrics.
#[derive(Debug, Clone, Copy)]
pub struct MetricSettings {
    /// Joints.
    pub n: usize,
    /// Steady-state window [a, b].
    pub window: [f64; 2],
    /// Sample period.
    pub ts: f64,
    /// Nominal torque limits per joint.
    pub torque_limit: [f64; 3],
    /// Robot (Cartesian error).
    pub robot: bool,
    /// Limit-cycle amplitude threshold.
    pub lc_threshold: f64,
    /// Limit-cycle window length \[s\].
    pub lc_window: f64,
    /// The law has a sliding variable.
    pub has_s: bool,
    /// The reference's fundamental frequency \[Hz\].
    pub reference_hz: f64,
    /// The disturbance's frequency \[Hz\], 0 without a disturbance.
    pub disturbance_hz: f64,
}

/// The metrics of a run (see the module doc).
pub fn compute(tr: &CaseTrace, failure: Option<String>, st: &MetricSettings) -> CaseMetrics {
    let n = st.n;
    let diverged = failure.is_some();
    let in_window = |t: f64| t >= st.window[0] - 1e-12 && t <= st.window[1] + 1e-12;
    let idx: Vec<usize> = (0..tr.t.len())
        .filter(|&k| diverged || in_window(tr.t[k]))
        .collect();
    let c = idx.len().max(1) as f64;
    let mut max_e = vec![0.0f64; n];
    let mut sum_e2 = vec![0.0f64; n];
    let mut sat = vec![0usize; n];
    let mut max_s = vec![0.0f64; n];
    let mut sum_c2 = 0.0;
    for &k in &idx {
        for i in 0..n {
            let e = tr.e[k][i];
            max_e[i] = max_e[i].max(e.abs());
            sum_e2[i] += e * e;
            sat[i] += usize::from(tr.tau_m[k][i].abs() >= st.torque_limit[i]);
            max_s[i] = max_s[i].max(tr.s[k][i].abs());
        }
        sum_c2 += tr.cart_err2[k];
    }
    let hf: Vec<f64> = (0..n)
        .map(|i| nsa_experiment::metrics::torque_hf_rms(&tr.tau_m, &idx, i, st.ts))
        .collect();
    let (lc_joints, amp, freq) = if diverged || tr.t.is_empty() {
        (vec![false; n], vec![0.0; n], vec![0.0; n])
    } else {
        limit_cycle(tr, st)
    };
    CaseMetrics {
        max_abs_error: max_e,
        rms_error: sum_e2.iter().map(|s| (s / c).sqrt()).collect(),
        cartesian_rmse_mm: st.robot.then(|| 1e3 * (sum_c2 / c).sqrt()),
        saturation_fraction: sat.iter().map(|&s| s as f64 / c).collect(),
        torque_hf_rms: hf,
        diverged,
        diverged_at: if diverged { tr.t.last().copied() } else { None },
        limit_cycle: lc_joints.iter().any(|x| *x),
        limit_cycle_joints: lc_joints,
        limit_cycle_amplitude: amp,
        limit_cycle_frequency_hz: freq,
        max_abs_s: st.has_s.then_some(max_s),
        failure,
    }
}

fn limit_cycle(tr: &CaseTrace, st: &MetricSettings) -> (Vec<bool>, Vec<f64>, Vec<f64>) {
    let t_end = *tr.t.last().unwrap_or(&0.0);
    let start = tr.t.partition_point(|&t| t < t_end - st.lc_window);
    let w = &tr.e[start..];
    let mid = w.len() / 2;
    let mut found = vec![false; st.n];
    let mut amps = vec![0.0; st.n];
    let mut freqs = vec![0.0; st.n];
    let span = (t_end - tr.t[start]).max(st.ts);
    for i in 0..st.n {
        let peak = |s: &[[f64; 3]]| s.iter().fold(0.0f64, |a, e| a.max(e[i].abs()));
        let (a1, a2) = (peak(&w[..mid]), peak(&w[mid..]));
        amps[i] = a1.max(a2);
        let mean = w.iter().map(|e| e[i]).sum::<f64>() / w.len().max(1) as f64;
        let crossings = w
            .windows(2)
            .filter(|p| (p[0][i] - mean).signum() != (p[1][i] - mean).signum())
            .count();
        let f = crossings as f64 / (2.0 * span);
        freqs[i] = f;
        let forced = f <= LC_MIN_HARMONIC * st.reference_hz
            || (st.disturbance_hz > 0.0 && (f / st.disturbance_hz - 1.0).abs() <= 0.25);
        if a1 > st.lc_threshold
            && a2 > st.lc_threshold
            && a2 >= 0.5 * a1
            && crossings >= 4
            && !forced
        {
            found[i] = true;
        }
    }
    (found, amps, freqs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> MetricSettings {
        MetricSettings {
            n: 1,
            window: [0.0, 10.0],
            ts: 1e-3,
            torque_limit: [0.3; 3],
            robot: false,
            lc_threshold: 1e-2,
            lc_window: 3.0,
            has_s: true,
            reference_hz: 0.3,
            disturbance_hz: 0.0,
        }
    }

    fn trace(f: impl Fn(f64) -> (f64, f64)) -> CaseTrace {
        let mut tr = CaseTrace::default();
        for k in 0..=10_000 {
            let t = k as f64 * 1e-3;
            let (e, tau) = f(t);
            tr.t.push(t);
            tr.e.push([e, 0.0, 0.0]);
            tr.e_dot.push([0.0; 3]);
            tr.s.push([e, 0.0, 0.0]);
            tr.tau_m.push([tau, 0.0, 0.0]);
            tr.tau_k_star.push([0.0; 3]);
            tr.tau_k.push([0.0; 3]);
            tr.cart_err2.push(0.0);
        }
        tr
    }

    #[test]
    fn sustained_oscillation_is_a_limit_cycle_and_a_decaying_one_is_not() {
        let st = settings();
        let lc = compute(&trace(|t| (0.05 * (10.0 * t).sin(), 0.0)), None, &st);
        assert!(lc.limit_cycle, "{lc:?}");
        assert_eq!(lc.limit_cycle_joints, vec![true]);
        let decaying = compute(
            &trace(|t| {
                (
                    0.05 * (-(t - 7.0).max(0.0) * 2.0).exp() * (10.0 * t).sin(),
                    0.0,
                )
            }),
            None,
            &st,
        );
        assert!(!decaying.limit_cycle, "{decaying:?}");
        let small = compute(&trace(|t| (0.005 * (10.0 * t).sin(), 0.0)), None, &st);
        assert!(!small.limit_cycle);
        let offset = compute(&trace(|_| (0.05, 0.0)), None, &st);
        assert!(!offset.limit_cycle, "a constant error is not periodic");
        // 10 rad/s = 1.59 Hz: a limit cycle at 0.3 Hz reference, a forced response when the
        // reference (or a disturbance) is at that frequency.
        let f = lc.limit_cycle_frequency_hz[0];
        // Resolution of the estimate: one crossing in 2T = 6 s.
        assert!((f - 10.0 / std::f64::consts::TAU).abs() <= 1.0 / 6.0, "{f}");
        let at_reference = MetricSettings {
            reference_hz: 10.0 / std::f64::consts::TAU,
            ..st
        };
        let forced = compute(
            &trace(|t| (0.05 * (10.0 * t).sin(), 0.0)),
            None,
            &at_reference,
        );
        assert!(!forced.limit_cycle);
        let disturbed = MetricSettings {
            disturbance_hz: 1.6,
            ..st
        };
        let forced = compute(&trace(|t| (0.05 * (10.0 * t).sin(), 0.0)), None, &disturbed);
        assert!(!forced.limit_cycle);
    }

    #[test]
    fn torque_hf_rms_sees_sample_rate_chatter_not_the_slow_torque() {
        let st = settings();
        let slow = compute(&trace(|t| (0.0, 0.2 * (2.0 * t).sin())), None, &st);
        assert!(slow.torque_hf_rms[0] < 1e-3, "{:?}", slow.torque_hf_rms);
        // ±0.01 N·m alternating every sample: RMS 0.01 above the cut-off.
        let chatter = compute(
            &trace(|t| {
                let k = (t * 1e3).round() as i64;
                (
                    0.0,
                    0.2 * (2.0 * t).sin() + if k % 2 == 0 { 0.01 } else { -0.01 },
                )
            }),
            None,
            &st,
        );
        assert!(
            (chatter.torque_hf_rms[0] - 0.01).abs() < 1e-3,
            "{:?}",
            chatter.torque_hf_rms
        );
    }

    #[test]
    fn saturation_counts_samples_at_the_limit_and_divergence_uses_all_samples() {
        let st = MetricSettings {
            window: [5.0, 10.0],
            ..settings()
        };
        let m = compute(&trace(|t| (t, if t < 7.5 { 0.3 } else { 0.1 })), None, &st);
        assert!((m.saturation_fraction[0] - 0.5).abs() < 1e-3);
        assert_eq!(m.max_abs_error[0], 10.0);
        let d = compute(&trace(|t| (t, 0.0)), Some("diverged".into()), &st);
        assert!(d.diverged && d.diverged_at == Some(10.0) && !d.limit_cycle);
    }
}
