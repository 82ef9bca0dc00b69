//! `report.md`: results side by side with the paper, the claims table, the notes on where and
//! why we differ, and links to every file.
//!
//! Every number in the report is computed from the runs of this invocation; the explanatory
//! notes are either computed comparisons ("TSM is below PD: yes/no") or quote the comments of
//! the experiment files in `models/`, where each assumed value is justified.

use super::summary::{Deviation, VerificationSummary};
use super::{paper, RunData};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The claims table of the verification, as the report shows it (one row per check of
/// `nsa_verification::claims`).
#[derive(Debug, Clone)]
pub struct ClaimRow {
    pub id: String,
    pub claim: String,
    pub paper: String,
    pub computed: String,
    pub predicted: String,
    pub measured: String,
    pub source: String,
    pub verdict: String,
    pub expected: String,
}

/// Everything the report is written from.
pub struct ReportInputs<'a> {
    pub quick: bool,
    pub single: (&'a RunData, &'a RunData),
    pub circle: (&'a RunData, &'a RunData),
    /// The TSM tuned like the PD (single joint, circle), when the experiments have one.
    pub optimised: (Option<&'a RunData>, Option<&'a RunData>),
    /// The cascaded PD (through the TSM's inner loop), when the experiments have one.
    pub cascade: (Option<&'a RunData>, Option<&'a RunData>),
    pub monolithic: Vec<&'a RunData>,
    pub deviations: &'a [Deviation],
    pub claims: &'a [ClaimRow],
    pub verification: &'a VerificationSummary,
    /// Free-form lines from the verification (what was measured how, a priori vs measured).
    pub verification_notes: &'a [String],
    /// Files the verification wrote (claims.md, claims.json, traces.json; relative).
    pub verification_files: &'a [PathBuf],
    /// Plot files (relative to the output directory).
    pub plots: &'a [PathBuf],
    /// FMUs, system files, SSP exports (relative).
    pub fmus: &'a [PathBuf],
    pub systems: &'a [PathBuf],
    pub ssps: &'a [PathBuf],
    /// Experiment files used.
    pub experiment_files: &'a [PathBuf],
    /// The directory the experiment files are shown relative to (the workspace root).
    pub root: &'a Path,
    /// Master settings line, e.g. "Gauss–Seidel, h = 1 ms".
    pub master: String,
    pub timings_s: &'a [(String, f64)],
    /// Sliding-surface numbers (predicted reaching time, measured, bound) for the text.
    pub sliding_text: Vec<String>,
    /// The Robustness section (`report::campaign::markdown`), already rendered.
    pub robustness: String,
    /// Version, commit, date and machine of the run.
    pub provenance: &'a crate::provenance::Provenance,
}

fn fmt_num(x: f64) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    let a = x.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-2..1e4).contains(&a) {
        format!("{x:.3e}")
    } else if a >= 1.0 {
        format!("{x:.3}")
    } else {
        format!("{x:.4}")
    }
}

fn link(p: &Path) -> String {
    let s = p.display().to_string();
    format!("[`{s}`]({s})")
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

/// Comments of a TOML file: the leading block, and the block right above `[section]`.
fn comment_block(text: &str, section: Option<&str>) -> Vec<String> {
    let lines: Vec<&str> = text.lines().collect();
    let grab = |end: usize| -> Vec<String> {
        let mut out = Vec::new();
        let mut i = end;
        while i > 0 && lines[i - 1].trim_start().starts_with('#') {
            i -= 1;
        }
        for l in &lines[i..end] {
            out.push(l.trim_start().trim_start_matches('#').trim().to_string());
        }
        out
    };
    match section {
        None => {
            let end = lines
                .iter()
                .position(|l| !l.trim_start().starts_with('#'))
                .unwrap_or(lines.len());
            grab(end)
        }
        Some(s) => {
            let head = format!("[{s}]");
            match lines.iter().position(|l| l.trim() == head) {
                Some(i) => grab(i),
                None => Vec::new(),
            }
        }
    }
}

/// Every comment block directly above a section header (`[x]`, `[[x]]`), labelled with the
/// header and the section's `name = ...` if it has one (the leading block of the file is
/// [`comment_block`]'s).
fn section_comments(text: &str) -> Vec<(String, Vec<String>)> {
    let lines: Vec<&str> = text.lines().collect();
    let head_end = lines
        .iter()
        .position(|l| !l.trim_start().starts_with('#'))
        .unwrap_or(lines.len());
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let h = l.trim();
        if !h.starts_with('[') || i <= head_end {
            continue;
        }
        let mut j = i;
        while j > head_end && lines[j - 1].trim_start().starts_with('#') {
            j -= 1;
        }
        if j == i {
            continue;
        }
        let block = lines[j..i]
            .iter()
            .map(|l| l.trim_start().trim_start_matches('#').trim().to_string())
            .collect();
        let name = lines[i + 1..]
            .iter()
            .take_while(|l| !l.trim().starts_with('['))
            .find_map(|l| {
                let (k, v) = l.split_once('=')?;
                (k.trim() == "name").then(|| {
                    v.split('#')
                        .next()
                        .unwrap_or("")
                        .trim()
                        .trim_matches('"')
                        .to_string()
                })
            });
        let label = match name {
            Some(n) => format!("{h} {n}"),
            None => h.to_string(),
        };
        out.push((label, block));
    }
    out
}

/// (values, values whose comment cites the paper, the literature, or says "assumed") of a
/// TOML parameter file.
fn provenance(text: &str) -> (usize, usize, usize, usize) {
    let mut n = 0;
    let mut paper = 0;
    let mut literature = 0;
    let mut assumed = 0;
    for l in text.lines() {
        let t = l.trim_start();
        if t.starts_with('#') || t.starts_with('[') || !t.contains('=') {
            continue;
        }
        n += 1;
        if let Some((_, c)) = t.split_once('#') {
            let c = c.to_lowercase();
            if c.contains("paper") {
                paper += 1;
            } else if c.contains("literature") {
                literature += 1;
            } else if c.contains("assum") {
                assumed += 1;
            }
        }
    }
    (n, paper, literature, assumed)
}

/// The lines of a comment block joined into one paragraph, without the "Run: ..." usage lines.
fn paragraph(lines: &[String]) -> String {
    lines
        .iter()
        .map(|l| l.trim())
        .filter(|l| !l.is_empty() && !l.starts_with("Run:"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Inline comments (`key = value  # why`) of a TOML file, as "key = value: why".
fn inline_comments(text: &str, keys: &[&str]) -> Vec<String> {
    text.lines()
        .filter_map(|l| {
            let (code, why) = l.split_once('#')?;
            let key = code.split('=').next()?.trim();
            (keys.contains(&key) && !why.trim().is_empty())
                .then(|| format!("`{}`: {}", code.trim(), why.trim()))
        })
        .collect()
}

/// "overshoot % / ζ" per joint of the run's step probe (the tuner's damping measure), "–"
/// when it was not computed.
fn probe_cell(r: &RunData) -> String {
    match &r.probe {
        None => "–".into(),
        Some(p) if p.failure.is_some() => "probe failed".into(),
        Some(p) => p
            .overshoot
            .iter()
            .zip(&p.damping_ratio)
            .map(|(m, z)| format!("{:.1} % / {:.2}", 100.0 * m, z))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

/// The report text.
/// The report text: one section after the other, each written by its own step.
pub fn render(inp: &ReportInputs<'_>) -> String {
    let mut o = String::new();
    title(&mut o, inp);
    at_a_glance(&mut o, inp);
    single_joint(&mut o, inp);
    circle(&mut o, inp);
    sliding_variable(&mut o, inp);
    claims_table(&mut o, inp);
    cosim_vs_monolithic(&mut o, inp);
    o.push_str(&inp.robustness);
    let _ = writeln!(o, "## Where we differ from the paper, and why\n");
    notes(&mut o, inp);
    files(&mut o, inp);
    timings(&mut o, inp);
    provenance_section(&mut o, inp.provenance);
    o
}

/// The title, what computed the report, and its status.
fn title(o: &mut String, inp: &ReportInputs<'_>) {
    let _ = writeln!(
        o,
        "# Reproduction report: TSM control of a compliant robot with nonlinear stiffness actuators\n"
    );
    let _ = writeln!(
        o,
        "Paper: *Micromachines* 2022, 13, 409. Everything below was computed by `nsa-cosim \
         reproduce{}` in this run, through the two FMI 2.0 Co-Simulation FMUs coupled by the \
         `nsa-master` co-simulation master ({}). All stages completed.\n",
        if inp.quick { " --quick" } else { "" },
        inp.master
    );
    if !inp.verification.unexpected_failures.is_empty() {
        let _ = writeln!(
            o,
            "> **Status: verification checks expected to hold FAILED: {}** (see the claims \
             table; `reproduce` exited with status 1).\n",
            inp.verification.unexpected_failures.join(", ")
        );
    }
    if inp.quick {
        let _ = writeln!(
            o,
            "> `--quick`: the property-based verification ran only {} generated cases \
             (the full run uses more); the experiments are the full ones.\n",
            inp.verification.cases
        );
    }
}

/// The PD reading nearest the paper's PD figures: the one of `pd-paper` and (when the
/// experiments have it) `pd-cascade` with the smaller |ln(ours/paper)| summed over the single
/// joint's max |e| and the circle's RMSE. Returns (name, single-joint run, circle run).
fn nearest_pd<'a>(inp: &ReportInputs<'a>) -> (&'static str, &'a RunData, &'a RunData) {
    nearest_pd_of((inp.single.1, inp.circle.1), inp.cascade)
}

/// [`nearest_pd`] from the `pd-paper` runs (single joint, circle) and the `pd-cascade` ones if
/// any: the report's headline and the reproduce command's stdout table use the same choice.
pub(crate) fn nearest_pd_of<'a>(
    paper_runs: (&'a RunData, &'a RunData),
    cascade: (Option<&'a RunData>, Option<&'a RunData>),
) -> (&'static str, &'a RunData, &'a RunData) {
    let distance = |s: &RunData, c: &RunData| {
        (s.metrics.max_abs_error[0] / paper::SINGLE_JOINT_PD_MAX_RAD)
            .ln()
            .abs()
            + (c.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN) / paper::CIRCLE_PD_RMSE_MM)
                .ln()
                .abs()
    };
    let paper_pd = ("pd-paper", paper_runs.0, paper_runs.1);
    match cascade {
        (Some(s), Some(c)) if distance(s, c) < distance(paper_pd.1, paper_pd.2) => {
            ("pd-cascade", s, c)
        }
        _ => paper_pd,
    }
}

/// "Results at a glance": ours beside the paper's, against the PD reading nearest the paper's
/// PD figures; the paper's PD as we read it, the other baselines, the verification in one line.
fn at_a_glance(o: &mut String, inp: &ReportInputs<'_>) {
    let (st, sp) = inp.single;
    let (ct, cp) = inp.circle;
    let (pd_name, ps, pc) = nearest_pd(inp);
    let _ = writeln!(o, "## Results at a glance\n");
    let _ = writeln!(
        o,
        "| experiment | quantity | paper TSM | ours TSM | paper PD | ours PD (`{pd_name}`) | TSM better than PD |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|");
    let (jt, jp) = (st.metrics.max_abs_error[0], ps.metrics.max_abs_error[0]);
    let _ = writeln!(
        o,
        "| single joint, θ_exp = 0.5 sin(2t) | steady-state max abs(e) [rad] | ≈ {} | {} | < {} | {} | {} (paper: yes) |",
        paper::SINGLE_JOINT_TSM_MAX_RAD,
        fmt_num(jt),
        paper::SINGLE_JOINT_PD_MAX_RAD,
        fmt_num(jp),
        yes_no(jt < jp)
    );
    let (rt, rp) = (
        ct.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN),
        pc.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN),
    );
    let _ = writeln!(
        o,
        "| 3-DOF robot, Cartesian circle | RMSE, Eq. (35) [mm] | {} | {} | {} | {} | {} (paper: yes) |\n",
        paper::CIRCLE_TSM_RMSE_MM,
        fmt_num(rt),
        paper::CIRCLE_PD_RMSE_MM,
        fmt_num(rp),
        yes_no(rt < rp)
    );
    let (jpp, rpp) = (
        sp.metrics.max_abs_error[0],
        cp.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN),
    );
    let _ = writeln!(
        o,
        "\"ours PD\" is the PD reading nearest the paper's PD figures (the smaller sum of \
         |ln(ours/paper)| over the two quantities, among `pd-paper` and `pd-cascade`): \
         `{pd_name}`. `pd-cascade` is a PD on the link error plus gravity compensation commanding \
         the spring torque through the TSM's inner loop; `pd-paper`, our literal reading of the \
         paper's §5 \"sensor-based PD\" (the link-encoder error straight to the motor torque, no \
         inner loop, no gravity compensation), reaches max abs(e) {} rad on the single joint and \
         {} mm on the circle (TSM better: {} / {}). Every PD's gains come from the same optimiser \
         and cost as every law here (tracking RMS × saturation penalty × step-probe overshoot \
         penalty, see `crates/nsa-experiment/src/tune.rs`).\n",
        fmt_num(jpp),
        fmt_num(rpp),
        yes_no(jt < jpp),
        yes_no(rt < rpp)
    );
    if pd_name == "pd-cascade" {
        let _ = writeln!(
            o,
            "What this reproduces of the paper's comparison: TSM better than the PD on the \
             single joint: {}, on the circle: {} (paper: yes, yes), with a PD whose errors have \
             the order of the paper's PD figures, but one with an inner spring-torque loop and \
             gravity compensation, which the paper does not describe. What it does not: the PD \
             the paper describes; on our plant it (`pd-paper`) is {:.0} × and {:.0} × the \
             paper's PD figures.\n",
            yes_no(jt < jp),
            yes_no(rt < rp),
            jpp / paper::SINGLE_JOINT_PD_MAX_RAD,
            rpp / paper::CIRCLE_PD_RMSE_MM
        );
    }
    if let (Some(sc), Some(cc)) = inp.cascade {
        if pd_name != "pd-cascade" {
            let _ = writeln!(
                o,
                "The cascaded PD (`pd-cascade`): single joint max abs(e) {} rad, circle RMSE {} \
                 mm; TSM better than it: {} / {}.\n",
                fmt_num(sc.metrics.max_abs_error[0]),
                fmt_num(cc.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN)),
                yes_no(jt < sc.metrics.max_abs_error[0]),
                yes_no(rt < cc.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN))
            );
        }
    }
    if let (Some(so), Some(co)) = inp.optimised {
        let _ = writeln!(
            o,
            "The paper optimised only the PD gains and tuned the TSM by hand (our `tsm` rows do \
             the same). With the TSM gains tuned by the same optimiser as the PD \
             (`tsm-optimised` in the experiment files, not in the paper): single joint max \
             abs(e) {} rad, circle RMSE {} mm; better than `{pd_name}`: {} / {}.\n",
            fmt_num(so.metrics.max_abs_error[0]),
            fmt_num(co.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN)),
            yes_no(so.metrics.max_abs_error[0] < jp),
            yes_no(co.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN) < rp)
        );
    }
    let _ = writeln!(
        o,
        "Verification: {} checks, {} expected to hold failed{}; property cases: {} ({} covered by the a-priori analysis), violations: {}.\n",
        inp.verification.checks,
        inp.verification.unexpected_failures.len(),
        if inp.verification.unexpected_failures.is_empty() {
            String::new()
        } else {
            format!(" ({})", inp.verification.unexpected_failures.join(", "))
        },
        inp.verification.cases,
        inp.verification.cases - inp.verification.uncovered,
        inp.verification.violations
    );
}

/// The single joint (paper §5.2, Figures 5–6).
fn single_joint(o: &mut String, inp: &ReportInputs<'_>) {
    let (st, sp) = inp.single;
    let w = |r: &RunData| r.metrics.steady_state_window_s;
    let (jt, jp) = (st.metrics.max_abs_error[0], sp.metrics.max_abs_error[0]);
    let _ = writeln!(
        o,
        "## Single joint: sine tracking (paper §5.2, Figures 5–6)\n"
    );
    let [a, b] = w(st);
    let _ = writeln!(
        o,
        "One NSA joint drives a link inertia (no gravity), θ_exp = 0.5 sin(2t) rad, \
         T_s = 1 ms. Errors are e = θ_exp − θ of the true link angle over the steady-state \
         window [{a}, {b}] s (the run starts with the joint at rest while the reference is \
         already moving; that start transient is outside the window).\n"
    );
    let _ = writeln!(
        o,
        "| controller | max abs(e) [rad] | RMS e [rad] | max abs(τ_m) [N·m] | saturated [% of window] | τ_m RMS above 20 Hz [N·m] | step overshoot / ζ | paper |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|");
    let rows = [
        Some((st, format!("≈ {} rad", paper::SINGLE_JOINT_TSM_MAX_RAD))),
        Some((sp, format!("< {} rad", paper::SINGLE_JOINT_PD_MAX_RAD))),
        inp.optimised
            .0
            .map(|r| (r, "– (not in the paper)".to_string())),
        inp.cascade
            .0
            .map(|r| (r, "– (not in the paper)".to_string())),
    ];
    for (r, p) in rows.into_iter().flatten() {
        let m = &r.metrics;
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {:.2} | {} | {} | {} |",
            r.controller.to_uppercase(),
            fmt_num(m.max_abs_error[0]),
            fmt_num(m.rms_error[0]),
            fmt_num(m.max_abs_actuation[0]),
            100.0 * m.saturation_fraction.first().copied().unwrap_or(0.0),
            fmt_num(m.torque_hf_rms.first().copied().unwrap_or(f64::NAN)),
            probe_cell(r),
            p
        );
    }
    let _ = writeln!(o, "\n![single joint](plots/single_joint_tracking.png)\n");
    let _ = writeln!(
        o,
        "![NSA characteristic](plots/single_joint_nsa_characteristic.png)\n\n\
         ![TSM inner loop and surface](plots/single_joint_tsm_inner_loop_surface.png)\n"
    );
    let _ = writeln!(
        o,
        "The paper's levels: TSM \"about 0.001 rad\": ours is {:.2}× that; PD \"lower than \
         0.002 rad\": {} (ours is {:.2}× that).\n",
        jt / paper::SINGLE_JOINT_TSM_MAX_RAD,
        yes_no(jp < paper::SINGLE_JOINT_PD_MAX_RAD),
        jp / paper::SINGLE_JOINT_PD_MAX_RAD
    );
}

/// The 3-DOF robot on the Cartesian circle (paper §5.3, Figures 7–10, Eq. (35)).
fn circle(o: &mut String, inp: &ReportInputs<'_>) {
    let (ct, cp) = inp.circle;
    let w = |r: &RunData| r.metrics.steady_state_window_s;
    let _ = writeln!(
        o,
        "## 3-DOF robot: Cartesian circle (paper §5.3, Figures 7–10)\n"
    );
    let [a, b] = w(ct);
    let _ = writeln!(
        o,
        "Yaw–pitch–prismatic arm with two NSA revolute joints and a cable-pulley prismatic \
         joint; the end effector follows a circle (mapped to joint references by closed-form \
         IK). RMSE = sqrt((1/N) Σ ‖ξ_e − ξ_exp‖²) over [{a}, {b}] s (Eq. (35) with its missing \
         square restored).\n"
    );
    let _ = writeln!(
        o,
        "| controller | Cartesian RMSE [mm] | paper [mm] | joint 1 max / RMS [rad] | joint 2 max / RMS [rad] | joint 3 max / RMS [mm] | max abs(τ_m) [N·m] | saturated [% of window] | τ_m RMS above 20 Hz [N·m] | step overshoot / ζ |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|");
    let rows = [
        Some((ct, paper::CIRCLE_TSM_RMSE_MM.to_string())),
        Some((cp, paper::CIRCLE_PD_RMSE_MM.to_string())),
        inp.optimised
            .1
            .map(|r| (r, "– (not in the paper)".to_string())),
        inp.cascade
            .1
            .map(|r| (r, "– (not in the paper)".to_string())),
    ];
    for (r, p) in rows.into_iter().flatten() {
        let m = &r.metrics;
        let j = |i: usize, k: f64| {
            format!(
                "{} / {}",
                fmt_num(k * m.max_abs_error.get(i).copied().unwrap_or(f64::NAN)),
                fmt_num(k * m.rms_error.get(i).copied().unwrap_or(f64::NAN))
            )
        };
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.controller.to_uppercase(),
            fmt_num(m.cartesian_rmse_mm.unwrap_or(f64::NAN)),
            p,
            j(0, 1.0),
            j(1, 1.0),
            j(2, 1e3),
            m.max_abs_actuation
                .iter()
                .map(|x| fmt_num(*x))
                .collect::<Vec<_>>()
                .join(", "),
            m.saturation_fraction
                .iter()
                .map(|x| format!("{:.2}", 100.0 * x))
                .collect::<Vec<_>>()
                .join(", "),
            m.torque_hf_rms
                .iter()
                .map(|x| fmt_num(*x))
                .collect::<Vec<_>>()
                .join(", "),
            probe_cell(r)
        );
    }
    let _ = writeln!(o, "\n![circle](plots/circle_cartesian.png)\n");
    let _ = writeln!(o, "![joint errors](plots/circle_joint_errors.png)\n");
    let _ = writeln!(
        o,
        "The actuator: the motor torques of the whole run against the limit (the table gives \
         the saturated share of the window and the RMS of τ_m above 20 Hz, i.e. minus its 50 ms \
         moving average: sample-rate content from encoder quantisation through the inner \
         loop), then for the TSM the spring torque against its command, the phase portrait \
         with s = 0 and ±δ, and log abs(s) (`plots/single_joint_tsm_inner_loop_surface.png` \
         has the same for the single joint).\n"
    );
    let _ = writeln!(o, "![motor torques](plots/circle_motor_torques.png)\n");
    let _ = writeln!(
        o,
        "![TSM inner loop and surface](plots/circle_tsm_inner_loop_surface.png)\n"
    );
    let rot_ok = |r: &RunData| {
        r.metrics
            .rms_error
            .iter()
            .take(2)
            .all(|e| *e < paper::CIRCLE_ROTARY_MEAN_RAD)
    };
    let _ = writeln!(
        o,
        "Figure 10 of the paper: joints 1–2 mean error < 0.002 rad for both controllers \
         (ours, RMS: TSM {}, PD {}); TSM below PD on every joint (RMS): {}.\n",
        yes_no(rot_ok(ct)),
        yes_no(rot_ok(cp)),
        yes_no(
            ct.metrics
                .rms_error
                .iter()
                .zip(&cp.metrics.rms_error)
                .all(|(t, p)| t < p)
        )
    );
}

/// The sliding variable Eq. (13) against the Lyapunov predictions (§4, Eq. (13)–(34)).
fn sliding_variable(o: &mut String, inp: &ReportInputs<'_>) {
    let _ = writeln!(
        o,
        "## Sliding variable and the Lyapunov predictions (§4, Eq. (13)–(34))\n"
    );
    let _ = writeln!(o, "![sliding variable](plots/sliding_surface.png)\n");
    for l in &inp.sliding_text {
        let _ = writeln!(o, "- {l}");
    }
    let _ = writeln!(o);
}

/// The verification's claims table and its notes.
fn claims_table(o: &mut String, inp: &ReportInputs<'_>) {
    let _ = writeln!(o, "## Claims table (verification)\n");
    let _ = writeln!(
        o,
        "| id | claim | paper says | we computed | predicted | measured | source | verdict | expected |\n|---|---|---|---|---|---|---|---|---|"
    );
    for c in inp.claims {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            cell(&c.id),
            cell(&c.claim),
            cell(&c.paper),
            cell(&c.computed),
            cell(&c.predicted),
            cell(&c.measured),
            cell(&c.source),
            cell(&c.verdict),
            cell(&c.expected)
        );
    }
    let _ = writeln!(o);
    for l in inp.verification_notes {
        let _ = writeln!(o, "- {l}");
    }
    let _ = writeln!(o);
}

/// The co-simulation against the monolithic loop, run by run.
fn cosim_vs_monolithic(o: &mut String, inp: &ReportInputs<'_>) {
    let _ = writeln!(o, "## Co-simulation vs the monolithic loop\n");
    let _ = writeln!(
        o,
        "The same experiment files were also run in one process (`nsa-experiment`: controller \
         and plant called directly, the reference the co-simulation is built to reproduce). \
         Largest difference of the link positions over all shared samples, and the metrics of \
         both:\n"
    );
    let _ = writeln!(
        o,
        "| run | samples | max abs(q_cosim − q_mono) per joint | RMS e co-sim | RMS e monolithic | Cartesian RMSE co-sim / monolithic [mm] |\n|---|---|---|---|---|---|"
    );
    let join = |v: &[f64]| v.iter().map(|x| fmt_num(*x)).collect::<Vec<_>>().join(", ");
    for d in inp.deviations {
        let cos = super::runs_in_order(inp.single, inp.circle, inp.optimised, inp.cascade)
            .into_iter()
            .find(|r| format!("{}/{}", r.experiment, r.controller) == d.run);
        let mono = inp
            .monolithic
            .iter()
            .find(|r| format!("{}/{}", r.experiment, r.controller) == d.run);
        let rms = |r: Option<&RunData>| r.map_or("n/a".into(), |r| join(&r.metrics.rms_error));
        let cart = |r: Option<&RunData>| {
            r.and_then(|r| r.metrics.cartesian_rmse_mm)
                .map_or("–".to_string(), fmt_num)
        };
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} / {} |",
            d.run,
            d.samples,
            d.max_abs_dq
                .iter()
                .map(|x| format!("{x:.2e}"))
                .collect::<Vec<_>>()
                .join(", "),
            rms(cos),
            rms(mono.copied()),
            cart(cos),
            cart(mono.copied())
        );
    }
    let _ = writeln!(o);
    let worst = inp
        .deviations
        .iter()
        .flat_map(|d| d.max_abs_dq.iter().copied())
        .fold(0.0f64, f64::max);
    if inp.deviations.iter().all(|d| d.bitwise_identical) {
        let _ = writeln!(
            o,
            "Every link position of every sample of every run is bit for bit the monolithic \
             loop's: the two FMUs coupled by the master (Jacobi, h = T_s) compute exactly \
             `y_k = plant(t_k); u_k = C(y_k); plant.advance(T_s, u_k)`.\n"
        );
    } else {
        let _ = writeln!(
            o,
            "The runs are not bit for bit identical (largest link-position difference \
             {worst:.1e}). The quantised encoders amplify any last-bit difference between the \
             two loops (a different rounding of a step size, a different order of floating-point \
             operations) into a one-count difference of a reading, after which the two are \
             equally valid but different noisy runs; compare the metrics columns.\n"
        );
    }
}

/// Links to every file the run wrote, and the experiment files it read.
fn files(o: &mut String, inp: &ReportInputs<'_>) {
    let _ = writeln!(o, "## Files\n");
    let list = |o: &mut String, title: &str, v: &[PathBuf]| {
        let _ = writeln!(
            o,
            "- {title}: {}",
            v.iter().map(|p| link(p)).collect::<Vec<_>>().join(", ")
        );
    };
    list(o, "FMUs (FMI 2.0 Co-Simulation)", inp.fmus);
    list(
        o,
        "system files (run with `nsa-cosim cosim FILE`)",
        inp.systems,
    );
    list(o, "SSP exports (for OMSimulator or any SSP tool)", inp.ssps);
    for r in super::runs_in_order(inp.single, inp.circle, inp.optimised, inp.cascade).into_iter() {
        list(
            o,
            &format!(
                "recordings {}/{} (CSV and MCAP, every sample)",
                r.experiment, r.controller
            ),
            &r.recordings,
        );
    }
    list(o, "plots", inp.plots);
    list(
        o,
        "verification (claims table, JSON, s(t) traces)",
        inp.verification_files,
    );
    let _ = writeln!(
        o,
        "- machine-readable headline numbers: [`summary.json`](summary.json)"
    );
    let _ = writeln!(
        o,
        "- SHA-256 of the deterministic outputs (summary.json without provenance and wall \
         times, every run's CSV): [`{f}`]({f})",
        f = crate::digest::FILE
    );
    let _ = writeln!(
        o,
        "- experiment files: {}",
        inp.experiment_files
            .iter()
            .map(|p| {
                let short = p.strip_prefix(inp.root).unwrap_or(p);
                format!("`{}`", short.display())
            })
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(o);
}

/// The wall time of each stage.
fn timings(o: &mut String, inp: &ReportInputs<'_>) {
    let _ = writeln!(o, "## Timings\n");
    let _ = writeln!(o, "| stage | wall time [s] |\n|---|---|");
    for (k, v) in inp.timings_s {
        let _ = writeln!(o, "| {k} | {v:.2} |");
    }
}

/// Where this report comes from: version, commit, date, machine (also the `provenance` object
/// of summary.json and the MCAP metadata).
fn provenance_section(o: &mut String, p: &crate::provenance::Provenance) {
    let _ = writeln!(o, "\n## Provenance\n");
    let _ = writeln!(o, "| | |\n|---|---|");
    let _ = writeln!(o, "| nsa-cosim version | {} |", p.version);
    let _ = writeln!(o, "| git commit | `{}` |", p.commit);
    let _ = writeln!(o, "| date (UTC) | {} |", p.date);
    let _ = writeln!(
        o,
        "| machine | {} {}, {} CPUs |",
        p.machine.os, p.machine.arch, p.machine.cpus
    );
}

/// The note on one experiment file: its leading comment, the comments above its sections, the
/// inline comments of its timing keys, and how many values of its plant file are the paper's.
fn experiment_note(o: &mut String, path: &Path) {
    let Ok(text) = std::fs::read_to_string(path) else {
        let _ = writeln!(o, "- `{}`: could not be read for this note", path.display());
        return;
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let head = comment_block(&text, None);
    let inl = inline_comments(
        &text,
        &[
            "duration",
            "steady_state_window",
            "centre",
            "radius",
            "period",
            "ramp_time",
            "ts",
        ],
    );
    let _ = writeln!(o, "- `{name}`:");
    let para = paragraph(&head);
    if !para.is_empty() {
        let _ = writeln!(o, "  - {para}");
    }
    for (section, block) in section_comments(&text) {
        let para = paragraph(&block);
        if !para.is_empty() {
            let _ = writeln!(o, "  - `{section}`: {para}");
        }
    }
    for l in inl {
        let _ = writeln!(o, "  - {l}");
    }
    // The plant file it uses: how many values are the paper's and how many assumed.
    let plant = text.lines().find_map(|l| {
        let (k, v) = l.split_once('=')?;
        (k.trim() == "plant").then(|| {
            v.split('#')
                .next()
                .unwrap_or("")
                .trim()
                .trim_matches('"')
                .to_string()
        })
    });
    if let Some(pf) = plant {
        let pp = path.parent().unwrap_or(Path::new(".")).join(&pf);
        match std::fs::read_to_string(&pp) {
            Ok(pt) => {
                let (n, paper_n, lit, assumed) = provenance(&pt);
                let head = paragraph(&comment_block(&pt, None));
                let _ = writeln!(
                    o,
                    "  - plant file `{pf}`: of its {n} values, {paper_n} are marked as the \
                     paper's, {lit} as literature values and {assumed} as assumed (each value's \
                     comment says which). {head}"
                );
            }
            Err(e) => {
                let _ = writeln!(o, "  - plant file `{pf}`: could not be read ({e})");
            }
        }
    }
}

fn notes(o: &mut String, inp: &ReportInputs<'_>) {
    let (st, sp) = inp.single;
    let (ct, cp) = inp.circle;
    let _ = writeln!(
        o,
        "Equations of the paper we do not use as printed (the derivations are in the doc \
         comments of `crates/nsa-control/src/tsm.rs` and `verification/src/predictions.rs`):\n"
    );
    for l in [
        "**Eq. (15)/(28)**: with Eq. (7), R1R2(τ_m − J_eq θ̈_r − b_eq θ̇_r) = τ_k, so the motor \
         torque cancels out of the printed control law. We keep the sliding surface Eq. (13) and \
         the reaching law Eq. (14)/(16), solve ṡ = reaching law for the link acceleration, \
         command the *spring torque* τ_k* and let an inner loop on the motor track it. The \
         printed law is kept as the `tsm-paper-literal` controller and fails (see the claims \
         table).",
        "**Eq. (16)**: the reaching law used is the saturated form ṡ = −α̃s − β̃ sat(s/δ) (no \
         chattering); the predictions of the verification are for exactly this law.",
        "**Eq. (21)–(23)**: sig(s)^ρ·s = (2V)^((1+ρ)/2), so the lemma's constant is \
         2^((1+ρ)/2)β̃, not 2β̃, and Eq. (23) swaps α̃ and β̃. The corrected reaching time equals \
         the exact solution; the printed one underestimates it when α̃ > β̃.",
        "**Sliding phase**: on s = 0 the error decays exponentially with rate α/β (the χ term \
         is of higher order near ė = 0): finite time holds for the reaching phase only.",
        "**Eq. (35)**: the RMSE as printed averages the norm without squaring it; we use \
         sqrt((1/N) Σ ‖ξ_e − ξ_exp‖²).",
    ] {
        let _ = writeln!(o, "- {l}");
    }
    let _ = writeln!(o);

    let _ = writeln!(
        o,
        "What the paper does not publish, and what we assumed instead (quoted from the \
         comments of the experiment files):\n"
    );
    for path in inp.experiment_files {
        experiment_note(o, path);
    }
    let _ = writeln!(o);

    let _ = writeln!(o, "How our numbers compare, computed from this run:\n");
    let (jt, jp) = (st.metrics.max_abs_error[0], sp.metrics.max_abs_error[0]);
    let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
    let _ = writeln!(
        o,
        "- Single joint: TSM/PD ratio of max abs(e) = {:.2} (paper: about 0.5). TSM {} the \
         paper's 0.001 rad by a factor {:.2}; PD {} the paper's 0.002 rad by a factor {:.2}.",
        ratio(jt, jp),
        if jt <= paper::SINGLE_JOINT_TSM_MAX_RAD {
            "is within"
        } else {
            "exceeds"
        },
        ratio(jt, paper::SINGLE_JOINT_TSM_MAX_RAD),
        if jp < paper::SINGLE_JOINT_PD_MAX_RAD {
            "is within"
        } else {
            "exceeds"
        },
        ratio(jp, paper::SINGLE_JOINT_PD_MAX_RAD),
    );
    let (rt, rp) = (
        ct.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN),
        cp.metrics.cartesian_rmse_mm.unwrap_or(f64::NAN),
    );
    let _ = writeln!(
        o,
        "- Circle: TSM/PD ratio of the Cartesian RMSE = {:.2} (paper: 1.23/2.37 = {:.2}); ours \
         vs paper: TSM {:.2}×, PD {:.2}×. The circle's size, period and the robot's link \
         lengths and masses are assumptions (above), so absolute millimetres are not expected \
         to match; the ranking and the ratio are the comparable quantities.",
        ratio(rt, rp),
        paper::CIRCLE_TSM_RMSE_MM / paper::CIRCLE_PD_RMSE_MM,
        ratio(rt, paper::CIRCLE_TSM_RMSE_MM),
        ratio(rp, paper::CIRCLE_PD_RMSE_MM),
    );
    let _ = writeln!(
        o,
        "- The real plant differs from the controller's model by the mismatch factors above and \
         contains Coulomb/Stribeck friction and hysteresis that the controller's model lacks; \
         the controller sees only quantised encoder readings (no velocity sensor). The PD gains \
         are the stored tuned ones (see the experiment files for how they were obtained)."
    );
    let _ = writeln!(o);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comment_blocks() {
        let text = "# a\n# b\nname = 1\n\n# why\n# more\n[mismatch]\nx = 2  # because\n";
        assert_eq!(comment_block(text, None), vec!["a", "b"]);
        assert_eq!(comment_block(text, Some("mismatch")), vec!["why", "more"]);
        assert!(comment_block(text, Some("none")).is_empty());
        assert_eq!(inline_comments(text, &["x"]), vec!["`x = 2`: because"]);
        let text = "# head\nname = 1\n# tsm gains\n[[controllers]]\nname = \"tsm\"  # c\n[[controllers]]\nname = \"pd\"\n";
        assert_eq!(
            provenance("a = 1 # paper\nb = 2 # assumed\nc = 3\n# x = 4\n"),
            (3, 1, 0, 1)
        );
        let s = section_comments(text);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].0, "[[controllers]] tsm");
        assert_eq!(s[0].1, vec!["tsm gains"]);
    }

    #[test]
    fn the_provenance_section_names_version_commit_date_and_machine() {
        let p = crate::provenance::Provenance {
            version: "9.8.7".into(),
            commit: "0123456789abcdef0123456789abcdef01234567".into(),
            date: "2026-12-15T03:04:05Z".into(),
            machine: crate::provenance::Machine {
                os: "linux".into(),
                arch: "riscv64".into(),
                cpus: 12,
            },
        };
        let mut o = String::new();
        provenance_section(&mut o, &p);
        assert!(o.contains("\n## Provenance\n"), "{o}");
        for row in [
            "| nsa-cosim version | 9.8.7 |",
            "| git commit | `0123456789abcdef0123456789abcdef01234567` |",
            "| date (UTC) | 2026-12-15T03:04:05Z |",
            "| machine | linux riscv64, 12 CPUs |",
        ] {
            assert!(o.lines().any(|l| l == row), "no row {row:?} in\n{o}");
        }
    }

    #[test]
    fn numbers_are_formatted_readably() {
        assert_eq!(fmt_num(0.00123), "1.230e-3");
        assert_eq!(fmt_num(0.0123), "0.0123");
        assert_eq!(fmt_num(1.2345), "1.234");
        assert_eq!(fmt_num(f64::NAN), "n/a");
    }
}
