//! The outputs of `nsa-cosim mechanism`: the figure of one failing case
//! (`limit_cycle.png`) and the tables of [`nsa_experiment::mechanism::Study`] in Markdown.
//!
//! The figure, for the studied joint of the failing run (the instrumented twin, bitwise the
//! shipped loop): (a) the motor torque against its limit, with the unsaturated command;
//! (b) the spring torque τ_k against its command τ_k*; (c) s with the boundary layer ±δ;
//! (d) the inner loop's position error θ_r* − θ̃_r against the anti-windup range ±e_max;
//! (e) the phase portrait (e, ė) with s = 0 and s = ±δ of Eq. (13), (16); (f) the joint's error
//! from each initial offset.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nsa_experiment::mechanism::{Outcome, Study};
use nsa_experiment::probe::ProbeTrace;

use crate::figures::{surface_curve, window};
use crate::plots::{self, palette, Figure, LegendPos, Marker, Panel, PlotError, Series};

/// The figure's time window for the panels against time \[s\].
pub const ZOOM_S: [f64; 2] = [0.0, 2.0];

fn col(tr: &ProbeTrace, f: impl Fn(&nsa_experiment::probe::ProbeSample) -> f64) -> Vec<f64> {
    tr.samples.iter().map(f).collect()
}

/// Draw `limit_cycle.png` into `dir`; `params` are the studied joint's TSM gains.
pub fn figure(
    study: &Study,
    params: &nsa_control::TsmParams,
    dir: &Path,
) -> Result<PathBuf, PlotError> {
    let path = dir.join("limit_cycle.png");
    let tr = &study.failing;
    let j = study.joint;
    let [a, b] = ZOOM_S;
    let t = &tr.t;
    let lim = tr.torque_limit[j];
    let e_max = tr.anti_windup_range[j];
    let off_mrad = 1e3 * study.offset;
    let hline = |y: f64, label: &str| Marker::HLine {
        y,
        label: label.into(),
        color: palette::BOUND,
    };
    let mut panels = vec![
        Panel {
            title: format!("(a) joint {}: motor torque against its limit", j + 1),
            x_label: "time t [s]".into(),
            y_label: "motor torque [N·m]".into(),
            series: vec![
                Series::dashed(
                    "command before the limit",
                    palette::GREY,
                    window(t, &col(tr, |s| s.tau_m_unsat[j]), a, b),
                ),
                Series::line(
                    "applied τ_m",
                    palette::TSM,
                    window(t, &col(tr, |s| s.tau_m[j]), a, b),
                ),
            ],
            markers: vec![hline(lim, "±τ_max"), hline(-lim, "")],
            x_range: Some((a, b)),
            y_range: Some((-3.0 * lim, 3.0 * lim)),
            ..Default::default()
        },
        Panel {
            title: format!("(b) joint {}: spring torque against its command", j + 1),
            x_label: "time t [s]".into(),
            y_label: "torque [N·m]".into(),
            series: vec![
                Series::dashed(
                    "command τ_k*",
                    palette::REFERENCE,
                    window(t, &col(tr, |s| s.tau_k_star[j]), a, b),
                ),
                Series::line(
                    "spring τ_k",
                    palette::TSM,
                    window(t, &col(tr, |s| s.tau_k[j]), a, b),
                ),
            ],
            x_range: Some((a, b)),
            ..Default::default()
        },
        Panel {
            title: format!("(c) joint {}: s and its boundary layer", j + 1),
            x_label: "time t [s]".into(),
            y_label: "s [rad/s]".into(),
            series: vec![Series::line(
                "s",
                palette::TSM,
                window(t, &col(tr, |s| s.s[j]), a, b),
            )],
            markers: vec![hline(params.delta, "±δ"), hline(-params.delta, "")],
            x_range: Some((a, b)),
            ..Default::default()
        },
        Panel {
            title: format!(
                "(d) joint {}: inner loop's position error, anti-windup range",
                j + 1
            ),
            x_label: "time t [s]".into(),
            y_label: "θ_r* − θ̃_r [motor rad]".into(),
            series: vec![Series::line(
                "θ_r* − θ̃_r",
                palette::TSM,
                window(t, &col(tr, |s| s.pos_err[j]), a, b),
            )],
            markers: vec![hline(e_max, "±e_max = τ_max/K_p"), hline(-e_max, "")],
            x_range: Some((a, b)),
            ..Default::default()
        },
    ];
    let pts: Vec<(f64, f64)> = tr
        .samples
        .iter()
        .step_by(4)
        .map(|s| (s.e[j], s.e_dot[j]))
        .collect();
    let edmax = pts.iter().fold(0.0f64, |m, p| m.max(p.1.abs())).max(1e-9) * 1.1;
    let emax = pts.iter().fold(0.0f64, |m, p| m.max(p.0.abs())).max(1e-9) * 1.1;
    panels.push(Panel {
        title: format!(
            "(e) joint {}: phase portrait from {off_mrad:.0} mrad, 0–12 s",
            j + 1
        ),
        x_label: "e [rad]".into(),
        y_label: "ė [rad/s]".into(),
        series: vec![
            Series::dots("(e, ė), every 4th sample", palette::TSM, pts),
            Series::line(
                "s = 0",
                palette::REFERENCE,
                surface_curve(params, 0.0, edmax),
            ),
            Series::dashed(
                "s = ±δ",
                palette::BOUND,
                surface_curve(params, params.delta, edmax),
            ),
            Series::dashed(
                "",
                palette::BOUND,
                surface_curve(params, -params.delta, edmax),
            ),
        ],
        x_range: Some((-emax, emax)),
        y_range: Some((-edmax, edmax)),
        ..Default::default()
    });
    panels.push(offsets_panel(study));
    let fig = Figure {
        title: format!(
            "{}, {}: joint {} from a {off_mrad:.0} mrad initial offset (panels a–d: {a}–{b} s)",
            study.experiment,
            study.controller,
            j + 1
        ),
        width: 1950,
        height: 1050,
        rows: 2,
        cols: 3,
        panels,
    };
    plots::render(&fig, &path)?;
    Ok(path)
}

fn mrad(x: f64) -> String {
    format!("{:.1}", 1e3 * x)
}

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

fn verdict(o: &Outcome, j: usize) -> String {
    if let Some(f) = &o.failure {
        return format!("stopped: {f}");
    }
    if o.oscillates(j) {
        format!(
            "cycle, ±{} mrad at {:.1} Hz, τ_m at limit {}",
            mrad(o.half_swing[j]),
            o.frequency_hz[j],
            pct(o.saturated[j])
        )
    } else {
        format!("settles (±{} mrad)", mrad(o.half_swing[j]))
    }
}

/// Panel (f): the studied joint's true error from each initial offset of the study.
fn offsets_panel(study: &Study) -> Panel {
    let j = study.joint;
    let colours = [palette::PAPER, palette::PD, palette::TSM, palette::GREY];
    let mut offsets = Panel {
        title: format!("(f) joint {}: true error from each initial offset", j + 1),
        x_label: "time t [s]".into(),
        y_label: "e [mrad]".into(),
        legend: LegendPos::UpperRight,
        ..Default::default()
    };
    for (k, (off, run)) in study.others.iter().enumerate() {
        offsets.series.push(Series::line(
            format!("{:.0} mrad", 1e3 * off),
            colours[k % colours.len()],
            Series::xy(&run.t, &col(run, |s| 1e3 * (s.q_ref[j] - s.q[j]))),
        ));
    }
    offsets
}

/// The study's tables.
pub fn markdown(study: &Study) -> String {
    let j = study.joint;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "### {}, `{}`, joint {}: the shipped loop from each initial offset\n",
        study.experiment,
        study.controller,
        j + 1
    );
    let _ = writeln!(
        o,
        "| offset [mrad] | joint {} over the last 3 s | peak abs(e) [mrad] | joint 1 motor at limit | Cartesian RMSE [mm] |",
        j + 1
    );
    let _ = writeln!(o, "|---|---|---|---|---|");
    for (off, r) in &study.offsets {
        let _ = writeln!(
            o,
            "| {:.0} | {} | {} | {} | {} |",
            1e3 * off,
            verdict(r, j),
            mrad(r.peak[j]),
            pct(r.saturated[0]),
            r.cartesian_rmse_mm
                .map_or("–".into(), |c| format!("{c:.2}"))
        );
    }
    let _ = writeln!(
        o,
        "\n### One mechanism at a time, from {:.0} mrad\n\n\"From the start\": the knob is on for the whole run (does the run still enter the cycle?). \"From {} s\": the knob is switched on inside the established cycle (does the cycle need it to go on?).\n",
        1e3 * study.offset,
        study.switch_at
    );
    let _ = writeln!(
        o,
        "| ablation | what it changes | from the start | from {} s |",
        study.switch_at
    );
    let _ = writeln!(o, "|---|---|---|---|");
    for r in &study.ablations {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} |",
            r.name,
            r.what,
            verdict(&r.from_start, j),
            verdict(&r.from_switch, j)
        );
    }
    let _ = writeln!(
        o,
        "\n### Harmonic balance against the run\n\nThe prediction uses the model files only (`nsa_experiment::describing`); the run's first harmonics are measured over a window at the same configuration of the circle.\n"
    );
    let _ = writeln!(
        o,
        "| configuration | M_ii [kg·m²] | k [N·m/rad] | cycle | f [Hz] | e₁ [mrad] | ė₁ [rad/s] | (θ_r* − θ̃_r)₁ [rad] | τ_k*₁ [N·m] | command₁ [N·m] |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|");
    for p in &study.phases {
        let l = &p.prediction.linearisation;
        for s in &p.prediction.solutions {
            let _ = writeln!(
                o,
                "| q_exp({} s) | {:.4} | {:.0} | predicted, {} | {:.2} | {} | {:.2} | {:.1} | {:.2} | {:.3} |",
                p.phase,
                l.inertia,
                l.stiffness,
                if s.stable { "stable" } else { "unstable" },
                s.frequency_hz,
                mrad(s.error_amplitude),
                s.error_rate_amplitude,
                s.pos_err_amplitude,
                s.command_torque_amplitude,
                s.command_amplitude
            );
        }
        if p.prediction.solutions.is_empty() {
            let _ = writeln!(
                o,
                "| q_exp({} s) | {:.4} | {:.0} | predicted: none in 0.5–60 Hz | | | | | | |",
                p.phase, l.inertia, l.stiffness
            );
        }
        let m = &p.measured;
        let _ = writeln!(
            o,
            "| run, [{}, {}] s | | | measured (mean e {} mrad) | {:.2} | {} | {:.2} | {:.1} | {:.2} | {:.3} |",
            p.window[0],
            p.window[1],
            mrad(m.error_mean),
            m.frequency_hz,
            mrad(m.error),
            m.error_rate,
            m.pos_err,
            m.tau_k_star,
            m.command
        );
    }
    if let Some(p) = study.phases.first() {
        let _ = writeln!(
            o,
            "\nSmall-signal loop at q_exp({} s): spectral radius {:.4} (stable). Its dominant mode when the clamp's gain N1 falls (torque limit not reached), for the spring inverse's gain at its tangent and above it (the cycle reaching the soft, low-torque end of the NSA curve):\n",
            p.phase, p.prediction.small_signal_spectral_radius
        );
        let _ = writeln!(o, "| inverse gain / tangent | N1 | abs(λ) | f [Hz] |");
        let _ = writeln!(o, "|---|---|---|---|");
        for m in &study.modes {
            let _ = writeln!(
                o,
                "| {} | {} | {:.4} | {:.1} |",
                m.gains[2], m.gains[0], m.radius, m.frequency_hz
            );
        }
    }
    let _ = writeln!(
        o,
        "\n### The reduced loop (10 linear states, the clamp, the torque limit and the NSA inverse exactly)\n"
    );
    let _ = writeln!(
        o,
        "| configuration | offset [mrad] | last 3 s | mean e [mrad] | τ_m at limit |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|");
    for r in &study.reduced {
        let what = if r.half_swing > nsa_experiment::mechanism::OSCILLATION_THRESHOLD {
            format!(
                "cycle, ±{} mrad at {:.1} Hz",
                mrad(r.half_swing),
                r.frequency_hz
            )
        } else {
            format!("settles (±{} mrad)", mrad(r.half_swing))
        };
        let _ = writeln!(
            o,
            "| q_exp({} s) | {:.0} | {} | {} | {} |",
            r.phase,
            1e3 * r.offset,
            what,
            mrad(r.mean),
            pct(r.saturated)
        );
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use nsa_experiment::mechanism::{outcome, AblationRow};
    use nsa_experiment::probe::ProbeSample;

    /// A synthetic trace: joint 2 oscillates at 7 Hz with ±30 mrad about 20 mrad and its motor
    /// sits at the limit when the oscillation peaks.
    fn trace(swing: f64) -> ProbeTrace {
        let mut tr = ProbeTrace {
            n: 3,
            torque_limit: [0.3; 3],
            anti_windup_range: [0.4; 3],
            ..Default::default()
        };
        for k in 0..=12_000 {
            let t = k as f64 * 1e-3;
            let e = 0.02 + swing * (std::f64::consts::TAU * 7.0 * t).sin();
            let mut s = ProbeSample::default();
            s.q = [0.0, -e, 0.0];
            s.e = [0.0, e, 0.0];
            s.e_dot = [
                0.0,
                swing * 44.0 * (std::f64::consts::TAU * 7.0 * t).cos(),
                0.0,
            ];
            s.s = [0.0, 60.0 * e, 0.0];
            s.tau_m_unsat = [0.0, 0.5 * (e - 0.02) / swing.max(1e-9), 0.0];
            s.tau_m = [0.0, s.tau_m_unsat[1].clamp(-0.3, 0.3), 0.0];
            s.saturated = [false, s.tau_m_unsat[1].abs() > 0.3, false];
            s.tau_k_star = [0.0, 3.0 + 100.0 * e, 0.0];
            s.tau_k = [0.0, 3.0 + 80.0 * e, 0.0];
            s.pos_err = [0.0, 400.0 * (e - 0.02), 0.0];
            tr.t.push(t);
            tr.samples.push(s);
        }
        tr
    }

    fn study(tr: ProbeTrace) -> Study {
        let o = outcome(&tr, [4.0, 12.0], true);
        Study {
            experiment: "synthetic".into(),
            controller: "tsm".into(),
            joint: 1,
            offset: 0.02,
            switch_at: 6.0,
            offsets: vec![(0.02, o.clone())],
            ablations: vec![AblationRow {
                name: "shipped",
                what: "nothing changed",
                from_start: o.clone(),
                from_switch: o,
            }],
            phases: vec![],
            modes: vec![],
            reduced: vec![],
            others: vec![(0.02, tr.clone())],
            failing: tr,
        }
    }

    /// Fails when a panel loses its data (an empty panel is an error of the renderer) or the
    /// figure's layout changes size.
    #[test]
    fn the_figure_has_six_panels_of_data() {
        let dir = std::env::temp_dir().join(format!("nsa-mech-fig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = nsa_control::TsmParams {
            alpha: 60.0,
            beta: 1.0,
            chi: 0.2,
            gamma: 1.5,
            alpha_t: 30.0,
            beta_t: 1.0,
            rho: 0.5,
            delta: 0.05,
        };
        let path = figure(&study(trace(0.03)), &p, &dir).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(u32::from_be_bytes(bytes[16..20].try_into().unwrap()), 1950);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The verdicts read the oscillation about its own extremes, not the offset: a 30 mrad
    /// swing about 20 mrad is a cycle at 7 Hz, a 2 mrad swing about the same 20 mrad (a gravity
    /// sag with a ripple) settles. Fails with the verdict taken from the peak |e| instead.
    #[test]
    fn the_tables_tell_a_cycle_from_a_sag() {
        let md = markdown(&study(trace(0.03)));
        assert!(md.contains("cycle, ±30.0 mrad at 7.0 Hz"), "{md}");
        let md = markdown(&study(trace(0.002)));
        assert!(md.contains("settles (±2.0 mrad)"), "{md}");
    }
}
