//! The figures of the report, built from [`RunData`] and drawn with [`plots`].
//!
//! * `single_joint_tracking.png`: §5.2, Figures 5–6: θ_exp = 0.5 sin(2t) and the link angle for
//!   TSM and PD, the tracking error over the whole run and zoomed into the steady-state window
//!   with the paper's error levels marked, and the motor torque against its limit.
//! * `sliding_surface.png`: s(t) of Eq. (13) for the single-joint TSM run, with the predicted
//!   reaching time and the predicted ultimate bound of the verification marked.
//! * `circle_cartesian.png`: §5.3, Figures 7–9: the circle in its plane, desired vs achieved
//!   for TSM and PD, the Cartesian error norm ‖ξ_e − ξ_exp‖ and the error along the three axes.
//! * `circle_joint_errors.png`: §5.3, Figure 10: per-joint tracking errors, three panels.

use super::plots::{self, palette, Figure, LegendPos, Marker, Panel, PlotError, Series};
use super::{paper, RunData};
use nsa_control::Reference;
use plotters::style::RGBColor;
use std::path::{Path, PathBuf};

/// What the sliding-surface figure needs besides the run: the predictions of the verification.
#[derive(Debug, Clone)]
pub struct SlidingMarks {
    /// Sample times \[s\].
    pub t: Vec<f64>,
    /// s(t).
    pub s: Vec<f64>,
    /// Vertical marks (absolute time, label, colour), e.g. the predicted reaching time.
    pub vlines: Vec<(f64, String, RGBColor)>,
    /// Symmetric horizontal marks ±value (value, label, colour), e.g. the ultimate bound.
    pub bands: Vec<(f64, String, RGBColor)>,
    /// End of the reaching phase to show in panel 1 (e.g. the predicted reaching time).
    pub reach: Option<f64>,
    /// Where the trace comes from (goes into the title).
    pub source: String,
}

/// A number for a legend: 4 significant digits, scientific only below 0.01.
fn short(x: f64) -> String {
    if x.abs() >= 0.01 || x == 0.0 {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

fn scaled(v: &[f64], k: f64) -> Vec<f64> {
    v.iter().map(|x| x * k).collect()
}

/// Largest |y| of the samples with t in [a, b].
fn max_abs_in(t: &[f64], y: &[f64], a: f64, b: f64) -> f64 {
    t.iter()
        .zip(y)
        .filter(|(t, _)| **t >= a && **t <= b)
        .map(|(_, y)| y.abs())
        .filter(|y| y.is_finite())
        .fold(0.0, f64::max)
}

/// The curve s(e, ė) = level of Eq. (13) in the phase plane, e = (level − β ė − χ sig(ė)^γ)/α
/// for ė in [−ė_max, ė_max].
pub(crate) fn surface_curve(p: &nsa_control::TsmParams, level: f64, edmax: f64) -> Vec<(f64, f64)> {
    (0..=200)
        .map(|k| {
            let v = -edmax + 2.0 * edmax * k as f64 / 200.0;
            let sig = v.abs().powf(p.gamma) * v.signum();
            ((level - p.beta * v - p.chi * sig) / p.alpha, v)
        })
        .collect()
}

/// Points of a series restricted to t in [a, b].
pub(crate) fn window(t: &[f64], y: &[f64], a: f64, b: f64) -> Vec<(f64, f64)> {
    t.iter()
        .zip(y)
        .filter(|(t, _)| **t >= a && **t <= b)
        .map(|(t, y)| (*t, *y))
        .collect()
}

/// Single joint: tracking and error, TSM vs PD.
pub fn single_joint_tracking(
    tsm: &RunData,
    pd: &RunData,
    limit: Option<f64>,
    out: &Path,
) -> Result<PathBuf, PlotError> {
    let path = out.join("single_joint_tracking.png");
    let [a, b] = tsm.metrics.steady_state_window_s;
    let zoom = 1.25
        * max_abs_in(&tsm.t, &tsm.e[0], a, b)
            .max(max_abs_in(&pd.t, &pd.e[0], a, b))
            .max(paper::SINGLE_JOINT_PD_MAX_RAD);
    let fig = Figure {
        title: format!(
            "Single NSA joint, θ_exp = 0.5 sin(2t): TSM vs PD (co-simulation, {} s)",
            tsm.t.last().copied().unwrap_or(0.0).round()
        ),
        width: 1400,
        height: 1650,
        rows: 4,
        cols: 1,
        panels: vec![
            Panel {
                title: "Joint angle (paper Figures 5a, 6a)".into(),
                x_label: "time t [s]".into(),
                y_label: "link angle θ [rad]".into(),
                series: vec![
                    Series::dashed(
                        "reference θ_exp",
                        palette::REFERENCE,
                        Series::xy(&tsm.t, &tsm.q_ref[0]),
                    ),
                    Series::line("TSM", palette::TSM, Series::xy(&tsm.t, &tsm.q[0])),
                    Series::line("PD", palette::PD, Series::xy(&pd.t, &pd.q[0])),
                ],
                legend: LegendPos::UpperRight,
                ..Default::default()
            },
            Panel {
                title: "Tracking error e = θ_exp − θ, whole run (start transient included)".into(),
                x_label: "time t [s]".into(),
                y_label: "error e [rad]".into(),
                series: vec![
                    Series::line("PD", palette::PD, Series::xy(&pd.t, &pd.e[0])),
                    Series::line("TSM", palette::TSM, Series::xy(&tsm.t, &tsm.e[0])),
                ],
                markers: vec![Marker::VLine {
                    x: a,
                    label: format!("start of the metrics window ({a} s)"),
                    color: palette::GREY,
                }],
                ..Default::default()
            },
            Panel {
                title: format!(
                    "Tracking error in the steady-state window [{a}, {b}] s (paper Figures 5b, 6b)"
                ),
                x_label: "time t [s]".into(),
                y_label: "error e [rad]".into(),
                series: vec![
                    Series::line("PD", palette::PD, window(&pd.t, &pd.e[0], a, b)),
                    Series::line("TSM", palette::TSM, window(&tsm.t, &tsm.e[0], a, b)),
                ],
                markers: vec![
                    Marker::HLine {
                        y: paper::SINGLE_JOINT_PD_MAX_RAD,
                        label: "paper: PD < 0.002 rad".into(),
                        color: palette::PD,
                    },
                    Marker::HLine {
                        y: -paper::SINGLE_JOINT_PD_MAX_RAD,
                        label: String::new(),
                        color: palette::PD,
                    },
                    Marker::HLine {
                        y: paper::SINGLE_JOINT_TSM_MAX_RAD,
                        label: "paper: TSM ≈ 0.001 rad".into(),
                        color: palette::TSM,
                    },
                    Marker::HLine {
                        y: -paper::SINGLE_JOINT_TSM_MAX_RAD,
                        label: String::new(),
                        color: palette::TSM,
                    },
                ],
                x_range: Some((a, b)),
                // Headroom above for the legend.
                y_range: Some((-zoom, 1.6 * zoom)),
                ..Default::default()
            },
            Panel {
                title: "Motor torque command, first 0.5 s of the window (sampled at 1 kHz, \
                        saturated at the driver limit)"
                    .into(),
                x_label: "time t [s]".into(),
                y_label: "motor torque τ_m [N·m]".into(),
                // Width 1: the command switches sign sample to sample, and plotters' thick
                // polylines draw long miter spikes at such reversals.
                series: vec![
                    Series {
                        width: 1,
                        ..Series::line("PD", palette::PD, window(&pd.t, &pd.tau_m[0], a, a + 0.5))
                    },
                    Series {
                        width: 1,
                        ..Series::line(
                            "TSM",
                            palette::TSM,
                            window(&tsm.t, &tsm.tau_m[0], a, a + 0.5),
                        )
                    },
                ],
                x_range: Some((a, a + 0.5)),
                markers: limit.map_or_else(Vec::new, |l| {
                    vec![
                        Marker::HLine {
                            y: l,
                            label: format!("torque limit ±{l} N·m"),
                            color: palette::GREY,
                        },
                        Marker::HLine {
                            y: -l,
                            label: String::new(),
                            color: palette::GREY,
                        },
                    ]
                }),
                ..Default::default()
            },
        ],
    };
    plots::render(&fig, &path)?;
    Ok(path)
}

/// s(t) with the predicted reaching time and ultimate bound.
pub fn sliding_surface(marks: &SlidingMarks, out: &Path) -> Result<PathBuf, PlotError> {
    let path = out.join("sliding_surface.png");
    let t0 = marks.t.first().copied().unwrap_or(0.0);
    let t_end = marks.t.last().copied().unwrap_or(1.0);
    // Panel 1: the reaching phase, up to twice the reaching time.
    let horizon = marks
        .reach
        .map(|tr| t0 + 2.0 * (tr - t0).max(1e-3))
        .unwrap_or(t0 + 0.3 * (t_end - t0))
        .min(t_end);
    let mut markers = Vec::new();
    for (x, label, color) in &marks.vlines {
        markers.push(Marker::VLine {
            x: *x,
            label: label.clone(),
            color: *color,
        });
    }
    for (v, label, color) in &marks.bands {
        markers.push(Marker::HLine {
            y: *v,
            label: label.clone(),
            color: *color,
        });
        markers.push(Marker::HLine {
            y: -*v,
            label: String::new(),
            color: *color,
        });
    }
    // Panel 2: zoomed to the widest band and |s| after the reaching time.
    let after = marks.reach.unwrap_or(t0);
    let measured = max_abs_in(&marks.t, &marks.s, after, t_end);
    let widest = marks.bands.iter().map(|b| b.0).fold(0.0f64, f64::max);
    let zoom = (1.3 * widest.max(measured)).max(1e-9);
    let fig = Figure {
        title: format!("Sliding variable s(t), Eq. (13): {}", marks.source),
        width: 1400,
        height: 1000,
        rows: 2,
        cols: 1,
        panels: vec![
            Panel {
                title: "Reaching phase".into(),
                x_label: "time t [s]".into(),
                y_label: "sliding variable s [rad/s]".into(),
                series: vec![Series::line(
                    "s(t), TSM",
                    palette::TSM,
                    window(&marks.t, &marks.s, t0, horizon),
                )],
                markers: markers.clone(),
                x_range: Some((t0, horizon)),
                ..Default::default()
            },
            Panel {
                title: "Whole trace, zoomed to the predicted bounds".into(),
                x_label: "time t [s]".into(),
                y_label: "sliding variable s [rad/s]".into(),
                series: vec![Series::line(
                    "s(t), TSM",
                    palette::TSM,
                    Series::xy(&marks.t, &marks.s),
                )],
                markers: markers
                    .into_iter()
                    .map(|m| match m {
                        Marker::VLine { x, color, .. } => Marker::VLine {
                            x,
                            label: String::new(),
                            color,
                        },
                        other => other,
                    })
                    .collect(),
                y_range: Some((-zoom, 1.6 * zoom)),
                ..Default::default()
            },
        ],
    };
    plots::render(&fig, &path)?;
    Ok(path)
}

/// Magnification of the tracking error in the path plot (errors of ~1 mm on a circle of
/// tens of mm are invisible at true scale).
pub const PATH_ERROR_GAIN: f64 = 10.0;

/// p_ref + k (p − p_ref), per axis.
fn magnified(c: &super::Cartesian, k: f64) -> [Vec<f64>; 3] {
    std::array::from_fn(|j| {
        c.p_ref[j]
            .iter()
            .zip(&c.p[j])
            .map(|(r, p)| r + k * (p - r))
            .collect()
    })
}

/// Projects the end-effector positions on the circle's plane: (u·(p − c), v·(p − c)) in mm.
fn in_plane(reference: &Reference, p: &[Vec<f64>; 3]) -> Vec<(f64, f64)> {
    let (c, u, v) = match reference {
        Reference::Circle { centre, u, v, .. } => (*centre, *u, *v),
        // Not a circle: plot x-y.
        _ => ([0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    };
    (0..p[0].len())
        .map(|k| {
            let d = [p[0][k] - c[0], p[1][k] - c[1], p[2][k] - c[2]];
            let dot = |w: [f64; 3]| d[0] * w[0] + d[1] * w[1] + d[2] * w[2];
            (1e3 * dot(u), 1e3 * dot(v))
        })
        .collect()
}

fn cart_error(run: &RunData) -> Option<Vec<[f64; 3]>> {
    let c = run.cartesian.as_ref()?;
    Some(
        (0..run.t.len())
            .map(|k| std::array::from_fn(|j| 1e3 * (c.p[j][k] - c.p_ref[j][k])))
            .collect(),
    )
}

/// Robot circle: path, error norm, per-axis errors.
pub fn circle_cartesian(
    tsm: &RunData,
    pd: &RunData,
    reference: &Reference,
    out: &Path,
) -> Result<PathBuf, PlotError> {
    let path = out.join("circle_cartesian.png");
    let no_data = |run: &RunData| PlotError::NoData {
        file: path.clone(),
        panel: format!("Cartesian trace of {}/{}", run.experiment, run.controller),
    };
    let (ct, cp) = (
        tsm.cartesian.as_ref().ok_or_else(|| no_data(tsm))?,
        pd.cartesian.as_ref().ok_or_else(|| no_data(pd))?,
    );
    let (et, ep) = (
        cart_error(tsm).ok_or_else(|| no_data(tsm))?,
        cart_error(pd).ok_or_else(|| no_data(pd))?,
    );
    let [a, b] = tsm.metrics.steady_state_window_s;
    let norm = |e: &[[f64; 3]]| -> Vec<f64> {
        e.iter()
            .map(|x| (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt())
            .collect()
    };
    let axis_panel = |run: &RunData, e: &[[f64; 3]], name: &str| {
        let colors = [
            plotters::style::RGBColor(200, 40, 40),
            plotters::style::RGBColor(40, 140, 60),
            plotters::style::RGBColor(60, 60, 200),
        ];
        Panel {
            title: format!("{name}: error along the three axes (paper Figure 9)"),
            x_label: "time t [s]".into(),
            y_label: "ξ_e − ξ_exp [mm]".into(),
            series: ["x", "y", "z"]
                .iter()
                .enumerate()
                .map(|(j, ax)| {
                    let y: Vec<f64> = e.iter().map(|v| v[j]).collect();
                    Series::line(*ax, colors[j], Series::xy(&run.t, &y))
                })
                .collect(),
            markers: vec![Marker::VLine {
                x: a,
                label: format!("metrics window starts ({a} s)"),
                color: palette::GREY,
            }],
            ..Default::default()
        }
    };
    let rmse = |r: &RunData| r.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN);
    let fig = Figure {
        title: "3-DOF robot, Cartesian circle: TSM vs PD (co-simulation)".into(),
        width: 1500,
        height: 1200,
        rows: 2,
        cols: 2,
        panels: vec![
            Panel {
                title: "End-effector path in the circle's plane (paper Figures 7–8)".into(),
                x_label: "along u [mm]".into(),
                y_label: "along v [mm]".into(),
                series: vec![
                    Series::dashed(
                        "desired ξ_exp",
                        palette::REFERENCE,
                        in_plane(reference, &ct.p_ref),
                    ),
                    Series::line(
                        format!("TSM, error magnified ×{PATH_ERROR_GAIN}"),
                        palette::TSM,
                        in_plane(reference, &magnified(ct, PATH_ERROR_GAIN)),
                    ),
                    Series::line(
                        format!("PD, error magnified ×{PATH_ERROR_GAIN}"),
                        palette::PD,
                        in_plane(reference, &magnified(cp, PATH_ERROR_GAIN)),
                    ),
                ],
                equal_aspect: true,
                ..Default::default()
            },
            Panel {
                title: "Cartesian error norm ‖ξ_e − ξ_exp‖".into(),
                x_label: "time t [s]".into(),
                y_label: "error norm [mm]".into(),
                series: vec![
                    Series::line(
                        format!("PD (RMSE {:.2} mm in [{a}, {b}] s)", rmse(pd)),
                        palette::PD,
                        Series::xy(&pd.t, &norm(&ep)),
                    ),
                    Series::line(
                        format!("TSM (RMSE {:.2} mm)", rmse(tsm)),
                        palette::TSM,
                        Series::xy(&tsm.t, &norm(&et)),
                    ),
                ],
                markers: vec![
                    Marker::HLine {
                        y: paper::CIRCLE_PD_RMSE_MM,
                        label: "paper RMSE PD 2.37 mm".into(),
                        color: palette::PD,
                    },
                    Marker::HLine {
                        y: paper::CIRCLE_TSM_RMSE_MM,
                        label: "paper RMSE TSM 1.23 mm".into(),
                        color: palette::TSM,
                    },
                ],
                legend: LegendPos::UpperRight,
                ..Default::default()
            },
            axis_panel(tsm, &et, "TSM"),
            axis_panel(pd, &ep, "PD"),
        ],
    };
    plots::render(&fig, &path)?;
    Ok(path)
}

/// Robot circle: per-joint errors (Figure 10), joint 3 in mm.
pub fn circle_joint_errors(tsm: &RunData, pd: &RunData, out: &Path) -> Result<PathBuf, PlotError> {
    let path = out.join("circle_joint_errors.png");
    let [a, b] = tsm.metrics.steady_state_window_s;
    let names = [
        ("(a) joint 1 (yaw, revolute)", "error e₁ [rad]", 1.0),
        ("(b) joint 2 (pitch, revolute)", "error e₂ [rad]", 1.0),
        (
            "(c) joint 3 (prismatic, cable-pulley)",
            "error e₃ [mm]",
            1e3,
        ),
    ];
    let n = tsm.n_joints().min(pd.n_joints()).min(3);
    let panels = (0..n)
        .map(|i| {
            let (title, ylab, k) = names[i];
            let mut lim = 1.25
                * k
                * max_abs_in(&tsm.t, &tsm.e[i], a, b).max(max_abs_in(&pd.t, &pd.e[i], a, b));
            let mut markers = Vec::new();
            // The paper's level is drawn when it is within a factor 3 of our errors (else it
            // would squash the curves into a flat line); the table gives the numbers anyway.
            if i < 2 && paper::CIRCLE_ROTARY_MEAN_RAD <= 3.0 * lim {
                lim = lim.max(1.1 * paper::CIRCLE_ROTARY_MEAN_RAD);
                markers.push(Marker::HLine {
                    y: paper::CIRCLE_ROTARY_MEAN_RAD,
                    label: "paper: mean error < 0.002 rad".into(),
                    color: palette::PAPER,
                });
                markers.push(Marker::HLine {
                    y: -paper::CIRCLE_ROTARY_MEAN_RAD,
                    label: String::new(),
                    color: palette::PAPER,
                });
            }
            let fmt = |r: &RunData| {
                let u = if i == 2 { "mm" } else { "rad" };
                format!(
                    "RMS {} {u}",
                    short(k * r.metrics.rms_error.get(i).copied().unwrap_or(f64::NAN))
                )
            };
            Panel {
                title: format!("{title}, window [{a}, {b}] s (paper Figure 10)"),
                x_label: "time t [s]".into(),
                y_label: ylab.into(),
                series: vec![
                    Series::line(
                        format!("PD, {}", fmt(pd)),
                        palette::PD,
                        window(&pd.t, &scaled(&pd.e[i], k), a, b),
                    ),
                    Series::line(
                        format!("TSM, {}", fmt(tsm)),
                        palette::TSM,
                        window(&tsm.t, &scaled(&tsm.e[i], k), a, b),
                    ),
                ],
                markers,
                x_range: Some((a, b)),
                y_range: (lim > 0.0 && lim.is_finite()).then_some((-lim, 1.5 * lim)),
                ..Default::default()
            }
        })
        .collect();
    let fig = Figure {
        title: "3-DOF robot, circle: joint tracking errors, TSM vs PD (co-simulation)".into(),
        width: 1400,
        height: 1300,
        rows: n,
        cols: 1,
        panels,
    };
    plots::render(&fig, &path)?;
    Ok(path)
}

#[allow(clippy::needless_range_loop)] // joint i indexes the runs' per-joint lists and the limits
/// The actuator, where it saturates or chatters: the circle's motor torques τ_m of the three joints over
/// the whole run with the torque limit, TSM and PD side by side on shared axes.
pub fn circle_motor_torques(
    tsm: &RunData,
    pd: &RunData,
    limits: &[f64],
    out: &Path,
) -> Result<PathBuf, PlotError> {
    let path = out.join("circle_motor_torques.png");
    let n = tsm.n_joints().min(pd.n_joints()).min(limits.len());
    let mut panels = Vec::new();
    for i in 0..n {
        let lim = limits[i];
        for (r, colour, name) in [(tsm, palette::TSM, "TSM"), (pd, palette::PD, "PD")] {
            let sat = 100.0
                * r.metrics
                    .saturation_fraction
                    .get(i)
                    .copied()
                    .unwrap_or(f64::NAN);
            let hf = r.metrics.torque_hf_rms.get(i).copied().unwrap_or(f64::NAN);
            panels.push(Panel {
                title: format!(
                    "{name}, joint {}: saturated {sat:.1} % of the window, RMS above 20 Hz {} N·m",
                    i + 1,
                    short(hf)
                ),
                x_label: "time t [s]".into(),
                y_label: format!("τ_m,{} [N·m]", i + 1),
                series: vec![Series::line("τ_m", colour, Series::xy(&r.t, &r.tau_m[i]))],
                markers: vec![
                    Marker::HLine {
                        y: lim,
                        label: format!("limit ±{lim} N·m"),
                        color: palette::BOUND,
                    },
                    Marker::HLine {
                        y: -lim,
                        label: String::new(),
                        color: palette::BOUND,
                    },
                ],
                y_range: Some((-1.15 * lim, 1.35 * lim)),
                ..Default::default()
            });
        }
    }
    let fig = Figure {
        title: "3-DOF robot, circle: motor torques over the whole run, with the torque limit"
            .into(),
        width: 1600,
        height: 380 * n as u32,
        rows: n,
        cols: 2,
        panels,
    };
    plots::render(&fig, &path)?;
    Ok(path)
}

#[allow(clippy::needless_range_loop)] // joint i indexes the traces' columns and the gains
/// Whether the inner loop and the sliding variable of one TSM run behave as assumed (monolithic
/// traces, which are bitwise the co-simulation's): (a) the spring torque τ_k against its
/// command τ_k* over two seconds of the window, per joint; (b) the phase portrait (e, ė) with
/// the surface s = 0 of Eq. (13), e = −(β ė + χ sig(ė)^γ)/α, and the boundary layer s = ±δ of
/// Eq. (16); (c) log10 |s(t)| with log10 δ.
pub fn tsm_inner_loop_and_surface(
    title: &str,
    file: &str,
    tr: &nsa_experiment::Traces,
    params: &[nsa_control::TsmParams],
    window_s: [f64; 2],
    out: &Path,
) -> Result<PathBuf, PlotError> {
    let path = out.join(file);
    let n = params.len();
    let [a, b] = window_s;
    let col = |v: &[[f64; 3]], i: usize| -> Vec<f64> { v.iter().map(|x| x[i]).collect() };
    let mut panels = Vec::new();
    for i in 0..n {
        let p = params[i];
        let (ka, kb) = (a, (a + 2.0).min(b));
        panels.push(Panel {
            title: format!(
                "(a) joint {}: spring torque vs its command, [{ka}, {kb}] s",
                i + 1
            ),
            x_label: "time t [s]".into(),
            y_label: "torque [N·m or N]".into(),
            series: vec![
                Series::dashed(
                    "command τ_k*",
                    palette::REFERENCE,
                    window(&tr.t, &col(&tr.tau_k_star, i), ka, kb),
                ),
                Series::line(
                    "spring τ_k",
                    palette::TSM,
                    window(&tr.t, &col(&tr.tau_k, i), ka, kb),
                ),
            ],
            x_range: Some((ka, kb)),
            ..Default::default()
        });
        let (e, ed) = (col(&tr.e, i), col(&tr.e_dot, i));
        let pts: Vec<(f64, f64)> =
            tr.t.iter()
                .zip(e.iter().zip(&ed))
                .filter(|(t, _)| **t >= a && **t <= b)
                .map(|(_, (e, ed))| (*e, *ed))
                .collect();
        // Drawn as dots (the (e, ė) path is not monotonic in x), every k-th sample.
        let every = pts.len().div_ceil(3000).max(1);
        let pts: Vec<(f64, f64)> = pts.into_iter().step_by(every).collect();
        let edmax = pts.iter().fold(0.0f64, |m, p| m.max(p.1.abs())).max(1e-9) * 1.2;
        let curve = |level: f64| surface_curve(&p, level, edmax);
        let emax = pts.iter().fold(0.0f64, |m, q| m.max(q.0.abs())).max(1e-9) * 1.5;
        panels.push(Panel {
            title: format!("(b) joint {}: phase portrait over [{a}, {b}] s", i + 1),
            x_label: "e [rad or m]".into(),
            y_label: "ė [rad/s or m/s]".into(),
            series: vec![
                Series::dots("(e, ė) samples", palette::TSM, pts),
                Series::line("s = 0", palette::REFERENCE, curve(0.0)),
                Series::dashed("s = ±δ", palette::BOUND, curve(p.delta)),
                Series::dashed("", palette::BOUND, curve(-p.delta)),
            ],
            x_range: Some((-emax, emax)),
            y_range: Some((-edmax, edmax)),
            ..Default::default()
        });
        let logs: Vec<f64> = col(&tr.s, i)
            .iter()
            // Floored 6 decades below δ (an s that crosses 0 between samples reads tiny).
            .map(|s| s.abs().log10().max(p.delta.log10() - 6.0))
            .collect();
        panels.push(Panel {
            title: format!("(c) joint {}: log10 abs(s) over the whole run", i + 1),
            x_label: "time t [s]".into(),
            y_label: "log10 abs(s)".into(),
            series: vec![Series::line(
                "log10 abs(s)",
                palette::TSM,
                Series::xy(&tr.t, &logs),
            )],
            markers: vec![Marker::HLine {
                y: p.delta.log10(),
                label: "log10 δ".into(),
                color: palette::BOUND,
            }],
            ..Default::default()
        });
    }
    let fig = Figure {
        title: title.into(),
        width: 1800,
        height: 420 * n as u32,
        rows: n,
        cols: 3,
        panels,
    };
    plots::render(&fig, &path)?;
    Ok(path)
}

/// The NSA characteristic of the single joint, spring torque τ_k against
/// deflection φ as the co-simulation traced it (the Bouc–Wen hysteresis opens the loop around
/// the static curve), TSM and PD on shared axes, with the real plant's static curve
/// k1 φ + k3 φ³ (`NonlinearSpring::torque`, Eq. (9)).
pub fn nsa_characteristic(
    runs: &[(&str, RGBColor, &[f64], &[f64])],
    spring: &nsa_plant::spring::NonlinearSpring,
    out: &Path,
) -> Result<PathBuf, PlotError> {
    let path = out.join("single_joint_nsa_characteristic.png");
    let phimax = runs
        .iter()
        .flat_map(|r| r.2.iter())
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(1e-6)
        * 1.1;
    let curve: Vec<(f64, f64)> = (0..=200)
        .map(|k| {
            let phi = -phimax + 2.0 * phimax * k as f64 / 200.0;
            (phi, spring.torque(phi))
        })
        .collect();
    let mut series = vec![Series::dashed(
        "static curve k1 φ + k3 φ³ (real plant)",
        palette::REFERENCE,
        curve,
    )];
    for (name, colour, phi, tau) in runs {
        series.push(Series::line(
            format!("{name}: traced τ_k(φ)"),
            *colour,
            Series::xy(phi, tau),
        ));
    }
    let fig = Figure {
        title: "Single joint: NSA characteristic, spring torque against deflection (co-simulation, whole run)"
            .into(),
        width: 1200,
        height: 800,
        rows: 1,
        cols: 1,
        panels: vec![Panel {
            title: "τ_k against φ with the hysteresis loop the run traced".into(),
            x_label: "deflection φ [rad]".into(),
            y_label: "spring torque τ_k [N·m]".into(),
            series,
            legend: LegendPos::UpperLeft,
            x_range: Some((-phimax, phimax)),
            ..Default::default()
        }],
    };
    plots::render(&fig, &path)?;
    Ok(path)
}
