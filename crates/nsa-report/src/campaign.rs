//! The outputs of a robustness campaign: the readable table, the findings in words,
//! `results.csv` and the plots (used by `nsa-cosim campaign` and by `reproduce`).

// Per-joint loops index several parallel lists by joint number.
#![allow(clippy::needless_range_loop)]

use std::fmt::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use nsa_campaign::spec::{Factor, FactorKind, FACTORS};
use nsa_campaign::summary::{score, score_name};
use nsa_campaign::{Campaign, CaseResult};
use plotters::style::RGBColor;
use serde_json::Value;

use super::plots::{palette, render, Figure, LegendPos, Marker, Panel, Series};

use nsa_campaign::findings::{ControllerTally, Tally};
pub use nsa_campaign::findings::{CHATTER_FINDING, SATURATION_FINDING};

fn colour(k: usize, name: &str) -> RGBColor {
    if name.starts_with("tsm") && k == 0 {
        return palette::TSM;
    }
    const C: [RGBColor; 6] = [
        palette::TSM,
        palette::PD,
        palette::PAPER,
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        palette::GREY,
    ];
    C[k % C.len()]
}

fn f(v: &Value) -> String {
    match v {
        Value::Number(n) => format!("{:.3e}", n.as_f64().unwrap_or(f64::NAN)),
        Value::Array(a) => a.iter().map(f).collect::<Vec<_>>().join(" / "),
        Value::Null => "-".into(),
        other => other.to_string(),
    }
}

/// The readable table: per controller and metric p50, p95 and max (per joint, "/"-separated).
pub fn table(c: &Campaign, doc: &Value) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "campaign {} on {}: {} cases x {} controllers",
        c.spec.path.display(),
        c.base.file.name,
        c.cases.len(),
        c.laws.len()
    );
    for (name, _) in &c.laws {
        let s = &doc["summary"][name];
        let _ = writeln!(
            o,
            "\n  {name}: diverged {}, limit cycles {}, max|s| above its a-priori bound {}",
            s["diverged"], s["limit_cycles"], s["s_bound_exceeded"]
        );
        let _ = writeln!(
            o,
            "    {:<22}{:>30}{:>30}{:>30}",
            "metric", "p50", "p95", "max"
        );
        if let Value::Object(m) = s {
            for (k, v) in m {
                if v.is_object() {
                    let _ = writeln!(
                        o,
                        "    {:<22}{:>30}{:>30}{:>30}",
                        k,
                        f(&v["p50"]),
                        f(&v["p95"]),
                        f(&v["max"])
                    );
                }
            }
        }
    }
    let _ = writeln!(
        o,
        "\n  wins ({}, lower is better): {}",
        doc["wins"]["score"], doc["wins"]["counts"]
    );
    o
}

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

/// The findings in words of results in memory (case-major, as `Campaign::run` and the JSON
/// merge give them): [`findings_from`] of their [`nsa_campaign::findings::tally`].
pub fn findings(c: &Campaign, results: &[CaseResult], doc: &Value) -> Vec<String> {
    let t = nsa_campaign::findings::tally_results(c, results)
        .expect("a tally of results in memory reads nothing that can fail");
    findings_from(c, &t, doc, &nsa_campaign::summary::influence(c, results))
}

/// The findings in words: per controller the quantiles of the score (from `doc`'s summary),
/// divergence, limit cycles, saturation, chattering, the a-priori bound; then who wins where,
/// the factors that move the score most (`influence`) and the listed factors' values.
pub fn findings_from(
    c: &Campaign,
    t: &Tally,
    doc: &Value,
    influence: &[(&'static str, f64)],
) -> Vec<String> {
    let mut out = Vec::new();
    for ((name, _), ct) in c.laws.iter().zip(&t.controllers) {
        out.extend(controller_findings(c, ct, doc, name));
    }
    out.extend(win_findings(c, t));
    let sname = score_name(c);
    if !influence.is_empty() {
        out.push(format!(
            "The factors that move the worse of the controllers' {sname} most (abs. correlation with its log over the cases): {}.",
            influence.iter()
                .take(4)
                .map(|(f, r)| format!("{f} {r:.2}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    out.extend(listed_factor_findings(c, t));
    out
}

/// The findings on one controller: its score quantiles, divergences, limit cycles, saturation,
/// chattering and the a-priori bound on abs(s).
fn controller_findings(
    c: &Campaign,
    t: &ControllerTally,
    doc: &Value,
    name: &String,
) -> Vec<String> {
    let mut out = Vec::new();
    let n = c.base.n_joints();
    let units = c.base.error_units();
    let limits = nsa_campaign::findings::torque_limits(c);
    let sname = score_name(c);
    let total = t.runs;
    let s = &doc["summary"][name];
    let key = if n == 3 {
        "cartesian_rmse_mm"
    } else {
        "rms_error"
    };
    out.push(format!(
        "{name}: {sname} p50 {}, p95 {}, max {} ({}) over {total} cases.",
        f(&s[key]["p50"]),
        f(&s[key]["p95"]),
        f(&s[key]["max"]),
        if n == 3 { "mm" } else { units[0] },
    ));
    if let Some((case, at, failure)) = &t.first_divergence {
        out.push(format!(
            "{name} diverged in {} of {total} cases (first: case {case}, at t = {:.3} s: {}).",
            t.diverged,
            at.unwrap_or(f64::NAN),
            failure.clone().unwrap_or_default()
        ));
    }
    if let Some(first) = t.first_limit_cycle {
        let per_joint: Vec<String> = t
            .cycle_joints
            .iter()
            .enumerate()
            .filter(|(_, cj)| cj.cases > 0)
            .map(|(j, cj)| {
                format!(
                    "joint {} in {} (median {:.1} Hz, its motor saturated {} of the window on average)",
                    j + 1,
                    cj.cases,
                    cj.median_frequency_hz,
                    pct(cj.saturation_sum / cj.cases as f64)
                )
            })
            .collect();
        out.push(format!(
            "{name}: limit cycle (sustained periodic error above {} over the last {} s) in {} of {total} cases, {} of them with the first-sample fault; {}; largest peak abs(e) {:.3e}; first: case {first}.",
            c.spec.limit_cycle_threshold,
            c.spec.limit_cycle_window_s,
            t.limit_cycles,
            t.limit_cycles_with_fault,
            per_joint.join(", "),
            t.largest_amplitude,
        ));
    } else {
        out.push(format!(
            "{name}: no limit cycle (sustained periodic error above {} over the last {} s) in any case.",
            c.spec.limit_cycle_threshold, c.spec.limit_cycle_window_s
        ));
    }
    for j in 0..n {
        let (over, max) = t.saturated[j];
        if over > 0 {
            out.push(format!(
                "{name} saturates the motor of joint {} more than {} of the window in {over} of {total} cases (worst {}).",
                j + 1,
                pct(SATURATION_FINDING),
                pct(max)
            ));
        }
        let (chat, hmax) = t.chattering[j];
        if chat > 0 {
            out.push(format!(
                "{name} chatters on joint {}: torque above the cut-off has an RMS over {} of the torque limit in {chat} of {total} cases (worst {hmax:.3e} N.m against a limit of {} N.m).",
                j + 1,
                pct(CHATTER_FINDING),
                limits[j]
            ));
        }
    }
    if t.with_bound > 0 {
        out.push(format!(
            "{name}: max|s| after the transient exceeded its a-priori bound in {} of {} cases (the bound leaves out the error's own terms, estimation noise and, on the robot, coupling and the gravity-model error).",
            t.bound_exceeded, t.with_bound
        ));
    }
    out
}

/// Per controller: in how many cases it has the lowest score, and the factor its wins depend on
/// most.
fn win_findings(c: &Campaign, t: &Tally) -> Vec<String> {
    let sname = score_name(c);
    c.laws
        .iter()
        .zip(t.wins.iter().zip(&t.wins_depend_most_on))
        .map(|((name, _), (won, most))| {
            let mut line = format!("{name} has the lowest {sname} in {won} of {} cases", t.cases);
            if let Some((fname, wl, nl, wh, nh)) = most {
                let _ = write!(
                    line,
                    "; it depends most on {fname}: {wl} of {nl} with {fname} in the lower half of its values, {wh} of {nh} in the upper half"
                );
            }
            line.push('.');
            line
        })
        .collect()
}

/// Every factor drawn from a list: limit cycles and divergences per value, per controller.
fn listed_factor_findings(c: &Campaign, t: &Tally) -> Vec<String> {
    let mut out = Vec::new();
    for (fname, kind, per_controller) in &t.listed {
        for ((name, _), values) in c.laws.iter().zip(per_controller) {
            let parts: Vec<String> = values
                .iter()
                .map(|(v, bad, runs)| {
                    let shown = match kind {
                        FactorKind::Flag => (*v != 0.0).to_string(),
                        _ => format!("{v}"),
                    };
                    format!("{bad} of {runs} with {fname} = {shown}")
                })
                .collect();
            out.push(format!(
                "{name}, limit cycle or divergence by {fname}: {}.",
                parts.join("; ")
            ));
        }
    }
    out
}

/// `results.csv`: one row per case and controller.
pub fn csv(c: &Campaign, results: &[CaseResult]) -> String {
    let n = c.base.n_joints();
    let mut o = String::from("case,controller,corner");
    for fi in FACTORS {
        let _ = write!(o, ",{}", fi.name);
    }
    o.push_str(",diverged,diverged_at,limit_cycle,cartesian_rmse_mm");
    for j in 1..=n {
        for m in [
            "max_abs_error",
            "rms_error",
            "saturation_fraction",
            "torque_hf_rms",
            "max_abs_s",
            "predicted_s_bound",
            "limit_cycle_amplitude",
        ] {
            let _ = write!(o, ",{m}_{j}");
        }
    }
    o.push('\n');
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:e}"));
    for r in results {
        let _ = write!(o, "{},{},{}", r.case, r.controller, r.corner);
        for (fi, v) in FACTORS.iter().zip(c.cases[r.case].values) {
            match fi.kind {
                FactorKind::Flag => {
                    let _ = write!(o, ",{}", v != 0.0);
                }
                _ => {
                    let _ = write!(o, ",{v:e}");
                }
            }
        }
        let m = &r.metrics;
        let _ = write!(
            o,
            ",{},{},{},{}",
            m.diverged,
            opt(m.diverged_at),
            m.limit_cycle,
            opt(m.cartesian_rmse_mm)
        );
        for j in 0..n {
            let _ = write!(
                o,
                ",{:e},{:e},{:e},{:e},{},{},{:e}",
                m.max_abs_error[j],
                m.rms_error[j],
                m.saturation_fraction[j],
                m.torque_hf_rms[j],
                opt(m.max_abs_s.as_ref().map(|s| s[j])),
                opt(r.predicted_s_bound.as_ref().map(|s| s[j])),
                m.limit_cycle_amplitude[j]
            );
        }
        o.push('\n');
    }
    o
}

fn log10(x: f64) -> f64 {
    if x > 0.0 {
        x.log10()
    } else {
        f64::NAN
    }
}

/// Runs the campaign with a progress line on stderr every 50 runs (if `progress`).
pub fn run_campaign(
    campaign: &Campaign,
    through: nsa_campaign::Through,
    threads: usize,
    fmus: Option<nsa_campaign::FmuPaths>,
    progress: bool,
) -> anyhow::Result<Vec<CaseResult>> {
    let opts = nsa_campaign::RunOptions {
        threads,
        through,
        fmus,
    };
    let show = |done: usize, total: usize| {
        if progress && (done.is_multiple_of(50) || done == total) {
            eprintln!("campaign: {done}/{total} runs");
        }
    };
    Ok(campaign.run(&opts, &show)?)
}

/// `results.csv`, `summary.json` (spec, controllers, cases, quantiles, wins, factor influence,
/// findings) and the plots of a finished campaign in `out`.
pub fn write_outputs(
    campaign: &Campaign,
    through: nsa_campaign::Through,
    results: &[CaseResult],
    doc: &Value,
    out: &Path,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let csv_path = out.join("results.csv");
    std::fs::write(&csv_path, csv(campaign, results))
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let summary = serde_json::json!({
        "spec": doc["spec"],
        "through": through,
        "controllers": doc["controllers"],
        "cases": doc["cases"],
        "summary": doc["summary"],
        "wins": doc["wins"],
        "influence": nsa_campaign::summary::influence(campaign, results)
            .into_iter()
            .map(|(f, r)| serde_json::json!({"factor": f, "abs_correlation": r}))
            .collect::<Vec<_>>(),
        "findings": findings(campaign, results, doc),
    });
    let sj = out.join("summary.json");
    std::fs::write(&sj, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", sj.display()))?;
    plots(campaign, results, &out.join("plots"))?;
    Ok(())
}

/// The plots of a campaign in `dir`: the CDF of max |e| per joint and controller, the
/// robustness map over the two most influential factors, the worst cases' error traces, and
/// max |s| against its a-priori bound. Returns the files written.
pub fn plots(
    c: &Campaign,
    results: &[CaseResult],
    dir: &Path,
) -> anyhow::Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = vec![cdf_plot(c, results, dir)?];
    written.extend(robustness_map(c, results, dir)?);
    written.push(worst_cases_plot(c, results, dir)?);
    written.extend(s_vs_bound_plot(c, results, dir)?);
    Ok(written)
}

/// The CDF of max abs(e) per joint, one line per controller: `cdf_max_abs_error.png`.
fn cdf_plot(c: &Campaign, results: &[CaseResult], dir: &Path) -> anyhow::Result<PathBuf> {
    let n = c.base.n_joints();
    let units = c.base.error_units();
    let mut panels = Vec::new();
    for j in 0..n {
        let mut p = Panel {
            title: format!("joint {}: CDF of max |e| over the cases", j + 1),
            x_label: format!("log10 max |e| [{}]", units[j]),
            y_label: "fraction of cases".into(),
            legend: LegendPos::LowerRight,
            y_range: Some((0.0, 1.0)),
            ..Default::default()
        };
        for (k, (name, _)) in c.laws.iter().enumerate() {
            let mut v: Vec<f64> = results
                .iter()
                .filter(|r| &r.controller == name)
                .map(|r| log10(r.metrics.max_abs_error[j]))
                .filter(|x| x.is_finite())
                .collect();
            v.sort_by(|a, b| a.total_cmp(b));
            let m = v.len().max(1) as f64;
            let pts: Vec<(f64, f64)> = v
                .iter()
                .enumerate()
                .flat_map(|(i, x)| [(*x, i as f64 / m), (*x, (i + 1) as f64 / m)])
                .collect();
            p.series
                .push(Series::line(name.clone(), colour(k, name), pts));
        }
        panels.push(p);
    }
    let path = dir.join("cdf_max_abs_error.png");
    render(
        &Figure {
            title: format!("{}: max |e| over {} cases", c.base.file.name, c.cases.len()),
            width: 900 * n as u32,
            height: 600,
            rows: 1,
            cols: n,
            panels,
        },
        &path,
    )?;
    Ok(path)
}

/// Colours of the robustness map's shared scale.
const SCALE_BINS: usize = 12;

/// A sequential colour scale (dark blue → green → yellow), u in [0, 1].
fn scale_colour(u: f64) -> RGBColor {
    const STOPS: [(f64, (f64, f64, f64)); 5] = [
        (0.0, (40.0, 30.0, 120.0)),
        (0.25, (40.0, 110.0, 170.0)),
        (0.5, (30.0, 160.0, 130.0)),
        (0.75, (140.0, 200.0, 60.0)),
        (1.0, (250.0, 220.0, 30.0)),
    ];
    let u = u.clamp(0.0, 1.0);
    let k = STOPS.iter().position(|s| s.0 >= u).unwrap_or(4).max(1);
    let (a, b) = (STOPS[k - 1], STOPS[k]);
    let w = (u - a.0) / (b.0 - a.0);
    let mix = |x: f64, y: f64| (x + w * (y - x)).round() as u8;
    RGBColor(
        mix(a.1 .0, b.1 .0),
        mix(a.1 .1, b.1 .1),
        mix(a.1 .2, b.1 .2),
    )
}

/// The robustness map over the two most influential range factors: `robustness_map.png`
/// (none when fewer than two range factors vary).
fn robustness_map(
    c: &Campaign,
    results: &[CaseResult],
    dir: &Path,
) -> anyhow::Result<Option<PathBuf>> {
    // The map's axes: the two most influential *range* factors (a list factor has only a few
    // values to draw; summary.json's `influence` ranks every varied factor).
    let infl: Vec<(&str, f64)> = nsa_campaign::summary::influence(c, results)
        .into_iter()
        .filter(|(f, _)| matches!(c.spec.factors.get(*f), Some(Factor::Range(_))))
        .collect();
    if infl.len() >= 2 {
        let (fx, fy) = (infl[0].0, infl[1].0);
        let (ix, iy) = (
            nsa_campaign::spec::factor_index(fx).expect("a factor"),
            nsa_campaign::spec::factor_index(fy).expect("a factor"),
        );
        // One absolute colour scale for every controller: log10 of the score in its display
        // unit (mm for the robot's Cartesian RMSE, mrad for the rig's RMS error), from the
        // lowest to the highest finite score of the whole campaign, in SCALE_BINS colours.
        let (unit, factor) = if c.base.n_joints() == 3 {
            ("mm", 1.0)
        } else {
            ("mrad", 1e3)
        };
        let logs: Vec<f64> = results
            .iter()
            .map(|r| (factor * score(r)).log10())
            .filter(|x| x.is_finite())
            .collect();
        let lo = logs.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() && hi > lo {
            (lo.floor(), hi.ceil())
        } else {
            (0.0, 1.0)
        };
        let bin = |x: f64| -> usize {
            (((x - lo) / (hi - lo) * SCALE_BINS as f64) as usize).min(SCALE_BINS - 1)
        };
        let mut panels = Vec::new();
        for (name, _) in &c.laws {
            let rs: Vec<&CaseResult> = results.iter().filter(|r| &r.controller == name).collect();
            let mut pts: Vec<Vec<(f64, f64)>> = vec![Vec::new(); SCALE_BINS + 1];
            for r in &rs {
                let x = (factor * score(r)).log10();
                let b = if x.is_finite() { bin(x) } else { SCALE_BINS };
                let v = &c.cases[r.case].values;
                pts[b].push((v[ix], v[iy]));
            }
            let mut p = Panel {
                title: format!("{name}: {} [{unit}], shared scale", score_name(c)),
                x_label: fx.into(),
                y_label: fy.into(),
                ..Default::default()
            };
            for (b, pts) in pts.into_iter().enumerate() {
                if pts.is_empty() {
                    continue;
                }
                let (label, col) = if b == SCALE_BINS {
                    ("diverged".to_string(), RGBColor(0, 0, 0))
                } else {
                    (
                        String::new(),
                        scale_colour((b as f64 + 0.5) / SCALE_BINS as f64),
                    )
                };
                p.series.push(Series::dots(label, col, pts));
            }
            panels.push(p);
        }
        // The colour bar: one thick bar per colour at its log10 value, ticks in the unit.
        let mut bar = Panel {
            title: format!("colour scale: {} [{unit}]", score_name(c)),
            x_label: String::new(),
            y_label: format!("log10 {} [{unit}]", score_name(c)),
            x_range: Some((0.0, 1.0)),
            y_range: Some((lo, hi)),
            ..Default::default()
        };
        for b in 0..SCALE_BINS {
            let y = lo + (hi - lo) * (b as f64 + 0.5) / SCALE_BINS as f64;
            let mut s = Series::line(
                "",
                scale_colour((b as f64 + 0.5) / SCALE_BINS as f64),
                vec![(0.3, y), (0.7, y)],
            );
            s.width = 40;
            bar.series.push(s);
        }
        let mut decade = lo;
        while decade <= hi + 1e-9 {
            bar.markers.push(Marker::HLine {
                y: decade,
                label: format!("{} {unit}", 10f64.powf(decade)),
                color: palette::GREY,
            });
            decade += 1.0;
        }
        bar.legend = LegendPos::UpperRight;
        panels.push(bar);
        let cols = c.laws.len() + 1;
        let path = dir.join("robustness_map.png");
        render(
            &Figure {
                title: format!(
                    "{}: robustness map over the two most influential range factors ({fx}, {fy})",
                    c.base.file.name
                ),
                width: 800 * cols as u32,
                height: 650,
                rows: 1,
                cols,
                panels,
            },
            &path,
        )?;
        return Ok(Some(path));
    }
    Ok(None)
}

/// The worst case of each controller, re-run monolithically for its trace: `worst_cases.png`.
fn worst_cases_plot(c: &Campaign, results: &[CaseResult], dir: &Path) -> anyhow::Result<PathBuf> {
    let n = c.base.n_joints();
    let units = c.base.error_units();
    let mut panels = Vec::new();
    for (k, (name, _)) in c.laws.iter().enumerate() {
        let Some(worst) = results
            .iter()
            .filter(|r| &r.controller == name)
            .max_by(|a, b| score(a).total_cmp(&score(b)))
        else {
            continue;
        };
        let (tr, _) = c.trace_monolithic(worst.case, k)?;
        for j in 0..n {
            let e: Vec<(f64, f64)> = tr.t.iter().zip(&tr.e).map(|(t, e)| (*t, e[j])).collect();
            panels.push(Panel {
                title: format!(
                    "{name}, worst case {} ({}): joint {}",
                    worst.case,
                    if worst.metrics.diverged {
                        "diverged"
                    } else {
                        "finished"
                    },
                    j + 1
                ),
                x_label: "t [s]".into(),
                y_label: format!("e [{}]", units[j]),
                series: vec![Series::line("e = q_exp - q", colour(k, name), e)],
                ..Default::default()
            });
        }
    }
    let path = dir.join("worst_cases.png");
    render(
        &Figure {
            title: format!("{}: the worst case of each controller", c.base.file.name),
            width: 700 * n as u32,
            height: 380 * c.laws.len() as u32,
            rows: c.laws.len(),
            cols: n,
            panels,
        },
        &path,
    )?;
    Ok(path)
}

/// max abs(s) after the transient against its a-priori bound, every case and joint:
/// `s_vs_bound.png` (none when no case has a bound).
fn s_vs_bound_plot(
    c: &Campaign,
    results: &[CaseResult],
    dir: &Path,
) -> anyhow::Result<Option<PathBuf>> {
    let n = c.base.n_joints();
    let mut p = Panel {
        title: "max |s| after the transient against its a-priori bound".into(),
        x_label: "log10 predicted bound".into(),
        y_label: "log10 max |s|".into(),
        legend: LegendPos::UpperLeft,
        ..Default::default()
    };
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for (k, (name, _)) in c.laws.iter().enumerate() {
        let mut pts = Vec::new();
        for r in results.iter().filter(|r| &r.controller == name) {
            if let (Some(s), Some(b)) = (&r.metrics.max_abs_s, &r.predicted_s_bound) {
                for j in 0..n {
                    let (x, y) = (log10(b[j]), log10(s[j]));
                    if x.is_finite() && y.is_finite() {
                        lo = lo.min(x.min(y));
                        hi = hi.max(x.max(y));
                        pts.push((x, y));
                    }
                }
            }
        }
        if !pts.is_empty() {
            p.series
                .push(Series::dots(name.clone(), colour(k, name), pts));
        }
    }
    if !p.series.is_empty() {
        p.series.push(Series::dashed(
            "max |s| = bound",
            palette::BOUND,
            vec![(lo, lo), (hi, hi)],
        ));
        p.markers.push(Marker::HLine {
            y: lo,
            label: String::new(),
            color: palette::GREY,
        });
        let path = dir.join("s_vs_bound.png");
        render(
            &Figure {
                title: format!(
                    "{}: max |s| against the a-priori bound, every case and joint",
                    c.base.file.name
                ),
                width: 900,
                height: 750,
                rows: 1,
                cols: 1,
                panels: vec![p],
            },
            &path,
        )?;
        return Ok(Some(path));
    }
    Ok(None)
}

/// One campaign as `reproduce` ran it, for report.md and summary.json.
#[derive(Debug, Clone)]
pub struct Robustness {
    /// The spec file (relative to the workspace).
    pub spec: String,
    /// Experiment name.
    pub experiment: String,
    /// FMUs or monolithic.
    pub through: nsa_campaign::Through,
    /// Cases run.
    pub cases: usize,
    /// Controllers.
    pub controllers: Vec<String>,
    /// `summary` of the document.
    pub summary: Value,
    /// `wins` of the document.
    pub wins: Value,
    /// The findings in words.
    pub findings: Vec<String>,
    /// Files written (relative to the output directory).
    pub files: Vec<std::path::PathBuf>,
    /// Wall time of the runs.
    pub wall_s: f64,
    /// Threads used.
    pub threads: usize,
}

impl Robustness {
    /// The summary.json entry.
    pub fn json(&self) -> Value {
        serde_json::json!({
            "spec": self.spec,
            "experiment": self.experiment,
            "through": self.through,
            "cases": self.cases,
            "controllers": self.controllers,
            "summary": self.summary,
            "wins": self.wins,
            "findings": self.findings,
            "files": self.files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "wall_s": self.wall_s,
            "threads": self.threads,
        })
    }
}

/// The "Robustness" section of report.md.
pub fn markdown(sections: &[Robustness], quick: bool) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "## Robustness: the shipped campaigns\n");
    let _ = writeln!(
        o,
        "Each campaign draws cases of plant errors the controllers do not know about \
         (multipliers on the real plant's inertias, damping, spring curve, friction, hysteresis, \
         encoder noise, payload), a link disturbance, an initial offset and a fault of the \
         first encoder sample, and runs every controller on every case \
         (`nsa-cosim campaign`, spec format in the README). Metrics over the steady-state \
         window; `torque_hf_rms` is the RMS of the motor torque minus its centred 50 ms moving \
         average (the content above ~20 Hz: the chattering index); a limit cycle is a sustained \
         periodic error above the spec's threshold over the last seconds, at a frequency that is \
         neither a low harmonic of the reference nor the disturbance's. The ranges are not \
         tuned toward any result.{}\n",
        if quick {
            " **Quick run: a few cases only, no corners; the numbers below are not the shipped \
             campaigns' and say little.**"
        } else {
            ""
        }
    );
    for s in sections {
        let _ = writeln!(
            o,
            "### {} (`{}`, {} cases through {}, {:.1} s on {} threads)\n",
            s.experiment,
            s.spec,
            s.cases,
            match s.through {
                nsa_campaign::Through::Fmu => "the FMUs",
                nsa_campaign::Through::Monolithic => "the monolithic loop",
            },
            s.wall_s,
            s.threads
        );
        let _ = writeln!(
            o,
            "| controller | metric | p50 | p95 | max |\n|---|---|---|---|---|"
        );
        for c in &s.controllers {
            if let Value::Object(m) = &s.summary[c] {
                for (k, v) in m {
                    if v.is_object() {
                        let _ = writeln!(
                            o,
                            "| {c} | {k} | {} | {} | {} |",
                            f(&v["p50"]),
                            f(&v["p95"]),
                            f(&v["max"])
                        );
                    }
                }
                let _ = writeln!(
                    o,
                    "| {c} | diverged / limit cycles / max abs(s) above bound | {} / {} / {} | | |",
                    m.get("diverged").unwrap_or(&Value::Null),
                    m.get("limit_cycles").unwrap_or(&Value::Null),
                    m.get("s_bound_exceeded").unwrap_or(&Value::Null)
                );
            }
        }
        let _ = writeln!(o, "\nFindings:\n");
        for line in &s.findings {
            let _ = writeln!(o, "- {line}");
        }
        let _ = writeln!(o);
        for p in &s.files {
            if p.extension().is_some_and(|e| e == "png") {
                let _ = writeln!(o, "![{}]({})\n", p.display(), p.display());
            } else {
                let _ = writeln!(o, "- `{}`", p.display());
            }
        }
        let _ = writeln!(o);
    }
    o
}
