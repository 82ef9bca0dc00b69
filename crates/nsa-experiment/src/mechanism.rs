//! Which constraint makes a joint limit-cycle: one knob of the instrumented twin
//! ([`crate::probe`]) at a time, switched on from the start (does the run still enter the
//! cycle?) and in the middle of the established cycle (does the mechanism *sustain* it?).
//!
//! The outcome of a run is read on the true link error over the last [`TAIL_S`] seconds: a
//! joint oscillates when half its peak-to-peak error there exceeds
//! [`OSCILLATION_THRESHOLD`] (the campaigns' limit-cycle threshold, 10 mrad), measured about
//! the window's extremes, so a steady offset (a gravity sag) is not an oscillation.

use serde::Serialize;

use crate::probe::{self, Knobs, ProbeTrace};
use crate::{Experiment, ExperimentError};
use nsa_control::OuterLaw;

/// Length of the final window the outcome is read on \[s\].
pub const TAIL_S: f64 = 3.0;
/// Half peak-to-peak error above which a joint oscillates \[rad or m\].
pub const OSCILLATION_THRESHOLD: f64 = 0.01;

/// What one run did, per joint (the robot's three or the rig's one).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// Half the peak-to-peak true link error over the last [`TAIL_S`] s.
    pub half_swing: Vec<f64>,
    /// Peak |e| over the same window.
    pub peak: Vec<f64>,
    /// Frequency of e − mean(e) from its sign changes over that window \[Hz\].
    pub frequency_hz: Vec<f64>,
    /// Fraction of the steady-state window's samples with the motor command at its limit.
    pub saturated: Vec<f64>,
    /// Fraction with the inner loop's position error clamped (anti-windup active).
    pub clamped: Vec<f64>,
    /// Mean τ_k* − τ_k over the steady-state window \[N·m\].
    pub spring_torque_deficit: Vec<f64>,
    /// Cartesian RMSE over the steady-state window \[mm\] (robot).
    pub cartesian_rmse_mm: Option<f64>,
    /// Why the run stopped early, if it did.
    pub failure: Option<String>,
}

impl Outcome {
    /// Whether joint `i` oscillates (or the run failed).
    pub fn oscillates(&self, i: usize) -> bool {
        self.failure.is_some() || self.half_swing[i] > OSCILLATION_THRESHOLD
    }

    /// Whether any joint oscillates (or the run failed).
    pub fn any_oscillates(&self) -> bool {
        (0..self.half_swing.len()).any(|i| self.oscillates(i))
    }
}

/// The outcome of a probe trace (`window` = the experiment's steady-state window).
pub fn outcome(tr: &ProbeTrace, window: [f64; 2], robot: bool) -> Outcome {
    let n = tr.n;
    let end = tr.t.last().copied().unwrap_or(0.0);
    let tail = tr.window(end - TAIL_S, end);
    let w = tr.window(window[0], window[1]);
    let count = |r: &std::ops::Range<usize>| r.len().max(1) as f64;
    let mut o = Outcome {
        half_swing: vec![0.0; n],
        peak: vec![0.0; n],
        frequency_hz: vec![0.0; n],
        saturated: vec![0.0; n],
        clamped: vec![0.0; n],
        spring_torque_deficit: vec![0.0; n],
        cartesian_rmse_mm: None,
        failure: tr.failure.clone(),
    };
    for i in 0..n {
        let e: Vec<f64> = tr.samples[tail.clone()]
            .iter()
            .map(|s| s.q_ref[i] - s.q[i])
            .collect();
        let (lo, hi) = e
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(*x), b.max(*x))
            });
        o.half_swing[i] = if e.is_empty() { 0.0 } else { 0.5 * (hi - lo) };
        o.peak[i] = e.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let mean = e.iter().sum::<f64>() / e.len().max(1) as f64;
        let crossings = e
            .windows(2)
            .filter(|p| (p[0] - mean).signum() != (p[1] - mean).signum())
            .count();
        o.frequency_hz[i] = crossings as f64 / (2.0 * TAIL_S);
        let s = &tr.samples[w.clone()];
        o.saturated[i] = s.iter().filter(|x| x.saturated[i]).count() as f64 / count(&w);
        o.clamped[i] = s.iter().filter(|x| x.clamped[i]).count() as f64 / count(&w);
        o.spring_torque_deficit[i] =
            s.iter().map(|x| x.tau_k_star[i] - x.tau_k[i]).sum::<f64>() / count(&w);
    }
    if robot {
        let s = &tr.samples[w.clone()];
        o.cartesian_rmse_mm =
            Some(1e3 * (s.iter().map(|x| x.cart_err2).sum::<f64>() / count(&w)).sqrt());
    }
    o
}

/// One ablation: a name, what it changes, and the knobs.
#[derive(Debug, Clone, Copy)]
pub struct Ablation {
    /// Short name (a table row).
    pub name: &'static str,
    /// The mechanism it removes or the limit it widens.
    pub what: &'static str,
    /// The knobs (with `from_t` 0; the caller sets the switch time).
    pub knobs: Knobs,
}

/// The standard list: each removes one mechanism or widens one limit.
pub fn standard_ablations() -> Vec<Ablation> {
    let k = Knobs::default();
    let mut v = limit_and_filter_ablations(k);
    v.extend(model_ablations(k));
    v
}

/// The first half of [`standard_ablations`]: the shipped loop, the torque limit, the inner loop
/// and the filters.
fn limit_and_filter_ablations(k: Knobs) -> Vec<Ablation> {
    let a = |name, what, knobs| Ablation { name, what, knobs };
    vec![
        a("shipped", "nothing changed", k),
        a(
            "torque limit x1.2",
            "motor torque limit 20 % higher (anti-windup range kept)",
            Knobs {
                torque_limit: 1.2,
                ..k
            },
        ),
        a(
            "torque limit x2",
            "motor torque limit doubled (anti-windup range kept)",
            Knobs {
                torque_limit: 2.0,
                ..k
            },
        ),
        a(
            "anti-windup x0.5",
            "inner loop's anti-windup range halved",
            Knobs {
                anti_windup: 0.5,
                ..k
            },
        ),
        a(
            "anti-windup x2",
            "inner loop's anti-windup range doubled",
            Knobs {
                anti_windup: 2.0,
                ..k
            },
        ),
        a(
            "no anti-windup",
            "inner loop's position error not clamped",
            Knobs {
                anti_windup: f64::INFINITY,
                ..k
            },
        ),
        a(
            "no |ė|^(γ−1) term",
            "TSM divisor β + χγ|ė|^(γ−1) replaced by β",
            Knobs {
                no_gamma_gain: true,
                ..k
            },
        ),
        a(
            "exact link velocity",
            "controller gets the true link velocity (no estimator lag, no noise)",
            Knobs {
                exact_link_velocity: true,
                ..k
            },
        ),
        a(
            "exact motor velocity",
            "controller gets the true motor velocity",
            Knobs {
                exact_motor_velocity: true,
                ..k
            },
        ),
        a(
            "link filter 50 Hz",
            "link velocity filter cut-off 25 → 50 Hz",
            Knobs {
                link_cutoff_hz: Some(50.0),
                ..k
            },
        ),
        a(
            "link filter 12.5 Hz",
            "link velocity filter cut-off 25 → 12.5 Hz",
            Knobs {
                link_cutoff_hz: Some(12.5),
                ..k
            },
        ),
        a(
            "φ* filter 10 Hz",
            "deflection-rate filter cut-off 5 → 10 Hz",
            Knobs {
                deflection_rate_cutoff_hz: Some(10.0),
                ..k
            },
        ),
        a(
            "φ* filter 2.5 Hz",
            "deflection-rate filter cut-off 5 → 2.5 Hz",
            Knobs {
                deflection_rate_cutoff_hz: Some(2.5),
                ..k
            },
        ),
    ]
}

/// The second half of [`standard_ablations`]: the models, the hysteresis, the friction and
/// the encoders, each alone and all at once.
fn model_ablations(k: Knobs) -> Vec<Ablation> {
    let a = |name, what, knobs| Ablation { name, what, knobs };
    vec![
        a(
            "exact encoders",
            "controller reads true positions (no quantisation, no noise)",
            Knobs {
                exact_positions: true,
                ..k
            },
        ),
        a(
            "exact gravity model",
            "controller's ĝ(q) is the real g(q) (no 10 % payload error)",
            Knobs {
                exact_gravity: true,
                ..k
            },
        ),
        a(
            "exact rigid-body model",
            "controller's M̂, Ĉ, ĝ are the real ones",
            Knobs {
                exact_rigid_body: true,
                ..k
            },
        ),
        a(
            "exact spring model",
            "controller's spring curve is the real one (no 5 % stiffness error)",
            Knobs {
                exact_spring: true,
                ..k
            },
        ),
        a(
            "linear springs",
            "plant's and controller's NSA curves replaced by their tangents at the gravity load",
            Knobs {
                linear_spring_plant: true,
                linear_spring_model: true,
                ..k
            },
        ),
        a(
            "linear plant spring",
            "plant's NSA curve linear, the controller's inverse still the NSA's",
            Knobs {
                linear_spring_plant: true,
                ..k
            },
        ),
        a(
            "linear model spring",
            "controller's NSA curve (its inverse φ*) linear, the plant's still the NSA's",
            Knobs {
                linear_spring_model: true,
                ..k
            },
        ),
        a(
            "no hysteresis",
            "plant's Bouc–Wen hysteresis off",
            Knobs {
                plant_no_hysteresis: true,
                ..k
            },
        ),
        a(
            "no friction",
            "plant's Coulomb, Stribeck and viscous friction off",
            Knobs {
                plant_no_friction: true,
                ..k
            },
        ),
        a(
            "only the core",
            "every item above that is not needed off at once: exact encoders, models, no hysteresis, no friction",
            Knobs {
                exact_positions: true,
                exact_gravity: true,
                exact_rigid_body: true,
                exact_spring: true,
                plant_no_hysteresis: true,
                plant_no_friction: true,
                ..k
            },
        ),
    ]
}

/// One row of the ablation table: the outcome with the knob on from the start, and with it
/// switched on at `switch_at` inside the cycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AblationRow {
    /// Name.
    pub name: &'static str,
    /// What it changes.
    pub what: &'static str,
    /// Knob on from t0.
    pub from_start: Outcome,
    /// Knob on from `switch_at`.
    pub from_switch: Outcome,
}

/// Run every ablation of `list` on the experiment (its initial offset and fault included).
pub fn ablation_table(
    exp: &Experiment,
    law: &OuterLaw,
    list: &[Ablation],
    switch_at: f64,
) -> Result<Vec<AblationRow>, ExperimentError> {
    let robot = exp.n_joints() == 3;
    let window = exp.file.steady_state_window;
    list.iter()
        .map(|a| {
            let start = probe::run(exp, law, &a.knobs)?;
            let switched = probe::run(
                exp,
                law,
                &Knobs {
                    from_t: switch_at,
                    ..a.knobs
                },
            )?;
            Ok(AblationRow {
                name: a.name,
                what: a.what,
                from_start: outcome(&start, window, robot),
                from_switch: outcome(&switched, window, robot),
            })
        })
        .collect()
}

/// The first harmonics of a joint's cycle in a run, for the comparison with the
/// describing-function prediction: the dominant frequency of e − mean(e) over [a, b]
/// (the peak of its discrete-time Fourier transform between 2 and 20 Hz, 0.01 Hz steps) and
/// the amplitudes at that frequency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CycleMeasurement {
    /// Dominant frequency \[Hz\].
    pub frequency_hz: f64,
    /// First-harmonic amplitude of the true link error \[rad\].
    pub error: f64,
    /// Of the controller's ė \[rad/s\].
    pub error_rate: f64,
    /// Of the inner loop's position error θ_r* − θ̃_r \[motor rad\].
    pub pos_err: f64,
    /// Of the unsaturated motor command \[N·m\].
    pub command: f64,
    /// Of the applied motor torque \[N·m\].
    pub tau_m: f64,
    /// Of τ_k* \[N·m\].
    pub tau_k_star: f64,
    /// Mean link error over the window \[rad\].
    pub error_mean: f64,
}

/// Measure joint `i`'s cycle over [a, b].
pub fn measure_cycle(tr: &ProbeTrace, i: usize, a: f64, b: f64) -> CycleMeasurement {
    let r = tr.window(a, b);
    let s = &tr.samples[r.clone()];
    let t = &tr.t[r];
    let series = |f: &dyn Fn(&probe::ProbeSample) -> f64| -> Vec<f64> {
        let v: Vec<f64> = s.iter().map(f).collect();
        let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
        v.into_iter().map(|x| x - m).collect()
    };
    let amplitude = |v: &[f64], f: f64| -> f64 {
        let (mut re, mut im) = (0.0, 0.0);
        for (x, tk) in v.iter().zip(t) {
            let ph = std::f64::consts::TAU * f * tk;
            re += x * ph.cos();
            im += x * ph.sin();
        }
        2.0 * (re * re + im * im).sqrt() / v.len().max(1) as f64
    };
    let e = series(&|x| x.q_ref[i] - x.q[i]);
    let mut best = (0.0, 0.0);
    for k in 0..=1800 {
        let f = 2.0 + 0.01 * k as f64;
        let a = amplitude(&e, f);
        if a > best.1 {
            best = (f, a);
        }
    }
    let f = best.0;
    let error_mean = s.iter().map(|x| x.q_ref[i] - x.q[i]).sum::<f64>() / s.len().max(1) as f64;
    CycleMeasurement {
        frequency_hz: f,
        error: best.1,
        error_rate: amplitude(&series(&|x| x.e_dot[i]), f),
        pos_err: amplitude(&series(&|x| x.pos_err[i]), f),
        command: amplitude(&series(&|x| x.tau_m_unsat[i]), f),
        tau_m: amplitude(&series(&|x| x.tau_m[i]), f),
        tau_k_star: amplitude(&series(&|x| x.tau_k_star[i]), f),
        error_mean,
    }
}

/// What [`study`] looks at.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyOptions {
    /// The controller (a name of the experiment's `[[controllers]]`).
    pub controller: String,
    /// The joint studied (0-based).
    pub joint: usize,
    /// The failing case's initial offset on the revolute joints \[rad\].
    pub offset: f64,
    /// The other offsets run with the shipped loop \[rad\].
    pub offsets: Vec<f64>,
    /// When the ablations of the "sustains" column are switched on \[s\].
    pub switch_at: f64,
    /// Reference times whose configuration q_exp(t) the prediction linearises about \[s\].
    pub phases: Vec<f64>,
    /// Windows of the failing run whose cycle is measured, one per phase \[s\].
    pub windows: Vec<[f64; 2]>,
}

impl Default for StudyOptions {
    /// The robot circle's TSM, joint 2, from 20 mrad; the circle's heavy (t = 4 s) and light
    /// (t = 6 s) configurations.
    fn default() -> Self {
        StudyOptions {
            controller: "tsm".into(),
            joint: 1,
            offset: 0.02,
            offsets: vec![0.005, 0.01, 0.02, 0.04],
            switch_at: 6.0,
            phases: vec![4.0, 6.0],
            windows: vec![[7.5, 8.5], [9.5, 10.5]],
        }
    }
}

/// The reduced loop of [`crate::describing::reduced_run`] from one offset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReducedOutcome {
    /// Reference time of the configuration \[s\].
    pub phase: f64,
    /// Initial offset \[rad\].
    pub offset: f64,
    /// Half peak-to-peak e over the last [`TAIL_S`] s of 12 s.
    pub half_swing: f64,
    /// Mean e there.
    pub mean: f64,
    /// Frequency of e − mean from its sign changes \[Hz\].
    pub frequency_hz: f64,
    /// Fraction of those samples with the motor torque at its limit.
    pub saturated: f64,
}

/// One phase's prediction beside the run's measurement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PhaseComparison {
    /// Reference time of the configuration \[s\].
    pub phase: f64,
    /// The harmonic balance at q_exp(phase).
    pub prediction: crate::describing::DfPrediction,
    /// The failing run's cycle over a window at the same configuration.
    pub window: [f64; 2],
    /// Its measurement.
    pub measured: CycleMeasurement,
}

/// Everything the mechanism page shows, for one experiment, controller and joint.
#[derive(Debug, Clone, Serialize)]
pub struct Study {
    /// The experiment's name.
    pub experiment: String,
    /// The controller.
    pub controller: String,
    /// Joint (0-based).
    pub joint: usize,
    /// The failing case's offset \[rad\].
    pub offset: f64,
    /// The ablations' switch time \[s\].
    pub switch_at: f64,
    /// The shipped loop from each offset.
    pub offsets: Vec<(f64, Outcome)>,
    /// The ablation table (failing case).
    pub ablations: Vec<AblationRow>,
    /// Prediction against measurement per configuration.
    pub phases: Vec<PhaseComparison>,
    /// The quasi-linear modes at the first configuration: the clamp's gain N1 against the
    /// spring inverse's gain (over its tangent), torque limit not reached.
    pub modes: Vec<crate::describing::Mode>,
    /// The reduced loop from each offset at each configuration.
    pub reduced: Vec<ReducedOutcome>,
    /// The failing run itself (for the figure).
    #[serde(skip)]
    pub failing: ProbeTrace,
    /// The shipped runs from the other offsets (for the figure).
    #[serde(skip)]
    pub others: Vec<(f64, ProbeTrace)>,
}

/// Run the whole study (about 50 closed-loop runs of the twin and the predictions).
pub fn study(exp: &Experiment, opts: &StudyOptions) -> Result<Study, ExperimentError> {
    let law = exp.law(&opts.controller)?;
    let n = exp.n_joints();
    let robot = n == 3;
    let revolute = |off: f64| -> [f64; 3] {
        std::array::from_fn(|i| {
            if i < n && !(robot && i == 2) {
                off
            } else {
                0.0
            }
        })
    };
    let at = |off: f64| -> Experiment {
        let mut e = exp.clone();
        e.initial_offset = revolute(off);
        e
    };
    let window = exp.file.steady_state_window;
    let mut offsets = Vec::new();
    let mut others = Vec::new();
    for &off in &opts.offsets {
        let tr = probe::run(&at(off), &law, &Knobs::default())?;
        offsets.push((off, outcome(&tr, window, robot)));
        others.push((off, tr));
    }
    let failing_exp = at(opts.offset);
    let failing = probe::run(&failing_exp, &law, &Knobs::default())?;
    let ablations = ablation_table(&failing_exp, &law, &standard_ablations(), opts.switch_at)?;
    let df = crate::describing::DfOptions::default();
    let mut phases = Vec::new();
    let mut reduced = Vec::new();
    for (k, &t) in opts.phases.iter().enumerate() {
        let q0 = exp.reference.sample(t)?.q;
        let prediction = crate::describing::predict(exp, &law, opts.joint, q0, &df)?;
        let w = opts.windows.get(k).copied().unwrap_or(window);
        phases.push(PhaseComparison {
            phase: t,
            prediction,
            window: w,
            measured: measure_cycle(&failing, opts.joint, w[0], w[1]),
        });
        for &off in &opts.offsets {
            let r = crate::describing::reduced_run(exp, &law, opts.joint, q0, off, 12.0, &df)?;
            let tail_len = ((TAIL_S / exp.file.ts).round() as usize).min(r.len());
            let tail = &r[r.len() - tail_len..];
            let (lo, hi) = tail
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(x[0]), b.max(x[0]))
                });
            let mean = tail.iter().map(|x| x[0]).sum::<f64>() / tail.len().max(1) as f64;
            let crossings = tail
                .windows(2)
                .filter(|p| (p[0][0] - mean).signum() != (p[1][0] - mean).signum())
                .count();
            let lim = exp.nominal_torque_limit(opts.joint)?;
            reduced.push(ReducedOutcome {
                phase: t,
                offset: off,
                half_swing: 0.5 * (hi - lo),
                mean,
                frequency_hz: crossings as f64 / (2.0 * TAIL_S),
                saturated: tail
                    .iter()
                    .filter(|x| x[1].abs() >= lim * (1.0 - 1e-12))
                    .count() as f64
                    / tail.len().max(1) as f64,
            });
        }
    }
    let q0 = exp
        .reference
        .sample(opts.phases.first().copied().unwrap_or(exp.file.t0))?
        .q;
    let mut grid = Vec::new();
    for inverse in [1.0, 2.0, 3.6] {
        for n1 in [1.0, 0.5, 0.2, 0.1, 0.05, 0.02, 0.0] {
            grid.push([n1, 1.0, inverse]);
        }
    }
    let modes = crate::describing::modes(exp, &law, opts.joint, q0, &grid, &df)?;
    Ok(Study {
        experiment: exp.file.name.clone(),
        controller: opts.controller.clone(),
        joint: opts.joint,
        offset: opts.offset,
        switch_at: opts.switch_at,
        offsets,
        ablations,
        phases,
        modes,
        reduced,
        failing,
        others,
    })
}
