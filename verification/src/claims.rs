//! The claims table: each claim of the paper with what it says, what we computed, what the
//! co-simulation (or the reduced loop) measured, and a verdict.
//!
//! Verdicts: *holds*; *holds after correction* (true once the derivation error we name is
//! fixed); *does not hold*. A check is *expected* to end with a given verdict (e.g. the printed
//! Eq. (23) is expected not to hold); the run fails (non-zero exit of `verify`) when a check
//! whose expected verdict is holds / holds after correction ends as does not hold, or when a
//! claim we expect to refute is not refuted. The experiment comparisons against the paper's
//! numbers are informational (our plant parameters are assumptions, see models/*.toml): they
//! never fail the run.

use std::path::{Path, PathBuf};

use nsa_control::tsm::ReachingLaw as Psi;
use nsa_experiment::Experiment;
use serde::Serialize;

use crate::error::VerifyError;
use crate::predictions::{ReachingLaw, SaturatedLaw};
use crate::property::{run_cases_with_progress, PropertySummary};
use crate::reduced::{ReducedCase, ReducedLoop, TS};
use crate::traces::{
    check_trace, cosimulation, monolithic, FmuPaths, JointTrace, RunSpec, TraceReport, TraceSource,
};

/// A verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Holds,
    HoldsAfterCorrection,
    DoesNotHold,
}

impl Verdict {
    fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::HoldsAfterCorrection => "holds after correction",
            Verdict::DoesNotHold => "does not hold",
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    pub id: String,
    pub claim: String,
    /// What the paper says.
    pub paper: String,
    /// What we computed (the prediction, in words).
    pub computed: String,
    /// The predicted number (NaN when the claim is qualitative).
    pub predicted: f64,
    /// The measured number.
    pub measured: f64,
    /// Where `measured` comes from.
    pub source: String,
    pub verdict: Verdict,
    /// The verdict we expect (None: informational, never fails the run).
    pub expected: Option<Verdict>,
    /// True if `expected` is set and the verdict differs from it.
    pub failed: bool,
    /// Extra detail (violations, units).
    pub detail: String,
}

/// A trace for the plots of s(t) with the predicted reaching time and bound marked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlotTrace {
    pub name: String,
    pub source: TraceSource,
    pub t: Vec<f64>,
    pub s: Vec<f64>,
    pub e: Vec<f64>,
    /// Start of the checked window (bounds measured from here on) \[s from `t[0]`\].
    pub window_start: f64,
    /// Predicted time (from `t[0]`) to enter |s| ≤ `band`, allowance included.
    pub predicted_reach_time: f64,
    /// The band |s| ≤ band entered at the predicted time and kept.
    pub band: f64,
    /// The ultimate bound s*.
    pub ultimate_bound: f64,
    /// Asymptotic |e| bound.
    pub e_bound: f64,
}

/// Everything `verify` produces.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClaimsReport {
    pub checks: Vec<Check>,
    /// Generated reduced-loop cases.
    pub cases: usize,
    /// Cases with a violation.
    pub violations: usize,
    /// Number of checks that failed their expectation.
    pub failed_checks: usize,
    pub property: PropertySummary,
    /// Where the trace checks' traces came from.
    pub trace_source: TraceSource,
    pub trace_reports: Vec<TraceReport>,
    /// Notes (fallbacks taken, what is measured vs a priori).
    pub notes: Vec<String>,
    #[serde(skip)]
    pub traces: Vec<PlotTrace>,
}

/// Options of [`verify`].
#[derive(Debug, Clone, PartialEq)]
pub struct VerifyOptions {
    /// Generated reduced-loop cases.
    pub cases: usize,
    /// Seed of the generated cases.
    pub seed: u64,
    /// Threads (0: all cores).
    pub threads: usize,
    /// The `models/` directory.
    pub models: PathBuf,
    /// Packaged FMUs; None: monolithic traces (noted in the report).
    pub fmus: Option<FmuPaths>,
    /// Scratch directory (system files, unpacked FMUs).
    pub scratch: PathBuf,
    /// Run the 3-DOF experiment comparison (12 s of the robot, two controllers).
    pub robot: bool,
    /// Progress of the long stages (nothing by default).
    pub progress: crate::Progress,
}

struct Runner<'a> {
    opts: &'a VerifyOptions,
    source: TraceSource,
    runs: std::cell::Cell<usize>,
}

impl Runner<'_> {
    fn run(&self, exp: &Experiment, spec: &RunSpec) -> Result<JointTrace, VerifyError> {
        self.runs.set(self.runs.get() + 1);
        // The number of trace runs depends on the outcomes (refutations rerun variants):
        // reported with total 0, "unknown".
        self.opts.progress.report("trace runs", self.runs.get(), 0);
        match (&self.opts.fmus, self.source) {
            (Some(f), TraceSource::Cosimulation) => cosimulation(exp, spec, f, &self.opts.scratch),
            _ => monolithic(exp, spec),
        }
    }
}

// One positional argument per column of the table: a row reads like the table it fills.
#[allow(clippy::too_many_arguments)]
fn check(
    id: &str,
    claim: &str,
    paper: &str,
    computed: String,
    predicted: f64,
    measured: f64,
    source: &str,
    verdict: Verdict,
    expected: Option<Verdict>,
    detail: String,
) -> Check {
    Check {
        id: id.into(),
        claim: claim.into(),
        paper: paper.into(),
        computed,
        predicted,
        measured,
        source: source.into(),
        verdict,
        expected,
        failed: expected.is_some_and(|e| e != verdict),
        detail,
    }
}

fn plot(name: &str, r: &TraceReport, tr: &JointTrace) -> PlotTrace {
    PlotTrace {
        name: name.into(),
        source: r.source,
        t: tr.t.clone(),
        s: tr.s.clone(),
        e: tr.e.clone(),
        window_start: r.window_start,
        predicted_reach_time: r.window_start + r.checks.reach_predicted + r.checks.allowance,
        band: r.checks.band.target,
        ultimate_bound: r.checks.band.ultimate,
        e_bound: r.checks.e_bound,
    }
}

/// Max |e_true| over samples with t in [a, b].
fn window_max(tr: &JointTrace, a: f64, b: f64) -> f64 {
    tr.t.iter()
        .zip(&tr.e_true)
        .filter(|(t, _)| **t >= a - 1e-12 && **t <= b + 1e-12)
        .fold(0.0f64, |m, (_, e)| m.max(e.abs()))
}

/// Run everything and build the table.
pub fn verify(opts: &VerifyOptions) -> Result<ClaimsReport, VerifyError> {
    let mut notes = vec![
        "Perturbation bounds: J, b mismatch, disturbance amplitude, link friction level, \
         reference bounds and T are a priori; max |e_dot|, |e_ddot|, |q_dot|, |q_ddot|, \
         |e_ddot*| and the inner loop's spring-torque error max |tau_k - tau_k*| are measured \
         from each trace (a-posteriori bound)."
            .to_string(),
    ];
    let source = if opts.fmus.is_some() {
        TraceSource::Cosimulation
    } else {
        notes.push(
            "No packaged FMUs given: traces come from nsa-experiment's monolithic loop \
             (the FMU tests show it equals the co-simulation to 1e-9)."
                .into(),
        );
        TraceSource::Monolithic
    };
    let src = match source {
        TraceSource::Cosimulation => "co-simulation (2 FMUs, nsa-master)",
        TraceSource::Monolithic => "monolithic (nsa-experiment)",
    };
    let runner = Runner {
        opts,
        source,
        runs: std::cell::Cell::new(0),
    };
    let mut checks = Vec::new();
    let mut plots = Vec::new();
    let mut reports = Vec::new();

    // ---------------------------------------------------------------- reduced loop properties
    let prop = run_cases_with_progress(opts.cases, opts.seed, opts.threads, &opts.progress)?;
    let lp = ReducedLoop::nominal()?;

    // ---------------------------------------------------------------- single joint traces
    let exp_path = opts.models.join("single-joint-sine.toml");
    let exp = Experiment::load(&exp_path).map_err(|e| VerifyError::Setup(format!("{e}")))?;
    let tsm_spec = RunSpec {
        law: "tsm".into(),
        reaching: None,
        offset: 0.1,
        duration: 3.0,
        tsm: None,
    };
    let tr_sat = runner.run(&exp, &tsm_spec)?;
    let settle = crate::traces::actuator_settle_time(&tr_sat);
    let rep_sat = check_trace(&exp, &tsm_spec, &tr_sat, source, settle)?;
    plots.push(plot("tsm-saturated-offset", &rep_sat, &tr_sat));
    let pow_spec = RunSpec {
        reaching: Some(Psi::Power),
        ..tsm_spec.clone()
    };
    let tr_pow = runner.run(&exp, &pow_spec)?;
    let settle_pow = crate::traces::actuator_settle_time(&tr_pow);
    let rep_pow = check_trace(&exp, &pow_spec, &tr_pow, source, settle_pow)?;
    notes.push(format!(
        "Trace checks start after the actuator transient (spring-torque error below 10 % of its peak for good): t_w = {settle:.3} s (saturated law), {settle_pow:.3} s (power law). Before it the inner loop cannot deliver the torque step the reaching law asks for (peak error {:.2} Nm), which the theorem does not cover.",
        tr_sat.tau_k.iter().zip(&tr_sat.tau_k_star).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
    ));
    plots.push(plot("tsm-power-offset", &rep_pow, &tr_pow));
    let lit_spec = RunSpec {
        law: "tsm-paper-literal".into(),
        reaching: None,
        offset: 0.1,
        duration: 3.0,
        tsm: None,
    };
    // Sliding phase: the file's gains put the layer rate a~ + b~/delta and a/b both at 40 1/s,
    // so s and e decay together and no sliding window exists; a run with a/b = 10 < 40 shows
    // the sliding phase.
    let slide_gains = exp
        .law("tsm")
        .ok()
        .and_then(|l| match l {
            nsa_control::OuterLaw::Tsm { params, .. } => Some(params[0]),
            _ => None,
        })
        .map(|mut p| {
            p.alpha = 10.0 * p.beta;
            p
        });
    let slide_spec = RunSpec {
        tsm: slide_gains,
        ..tsm_spec.clone()
    };
    let tr_slide = runner.run(&exp, &slide_spec)?;
    let settle_slide = crate::traces::actuator_settle_time(&tr_slide);
    let rep_slide = check_trace(&exp, &slide_spec, &tr_slide, source, settle_slide)?;
    plots.push(plot(
        "tsm-sliding-alpha-over-beta-10",
        &rep_slide,
        &tr_slide,
    ));
    let tr_lit = runner.run(&exp, &lit_spec)?;

    // The co-simulation reproduces the monolithic loop (the traces below are the loop's).
    if source == TraceSource::Cosimulation {
        let mono = monolithic(&exp, &tsm_spec)?;
        let n = mono.q.len().min(tr_sat.q.len());
        let dq = (0..n).fold(0.0f64, |m, k| m.max((mono.q[k] - tr_sat.q[k]).abs()));
        let scale = mono.q.iter().fold(1e-6f64, |m, q| m.max(q.abs()));
        checks.push(check(
            "cosim-equals-monolithic",
            "The FMU co-simulation (Jacobi, nsa-master) is the monolithic closed loop",
            "(not a paper claim: precondition of every trace check)",
            format!("max |q_cosim - q_mono| over {n} samples of the single-joint TSM run, tolerance 1e-9 x max |q|"),
            1e-9 * scale,
            dq,
            src,
            if dq <= 1e-9 * scale && n + 1 >= mono.q.len() {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            Some(Verdict::Holds),
            "observed: Gauss-Seidel through nsa-master diverges on this pair (TSM and PD alike; probably the stepping order against the controller's compute-at-get/commit-at-step semantics, not investigated here), so the traces use Jacobi".into(),
        ));
    }

    // Eq. (13)–(16): the law as printed vs corrected.
    let lit_max = tr_lit.e_true.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let lit_diverged = tr_lit.failure.is_some() || !lit_max.is_finite();
    checks.push(check(
        "eq15-printed",
        "The control law Eq. (15) as printed makes the joint track (TSM, Eq. (13)-(16))",
        "tau_m = (1/R1R2)(J_e(-a~s - b~sig(s)^rho + qdd_exp - a e_dot/(b + x g|e_dot|^(g-1))) + b_e q_dot) + J_eq qdd_r + b_eq qd_r",
        format!(
            "as printed: feedback sign reversed, not divided by the surface gain, and tau_m cancels from Eq. (9): expected to diverge (|e| > abort_error = {} rad)",
            exp.file.abort_error
        ),
        exp.file.abort_error,
        lit_max,
        src,
        if lit_diverged {
            Verdict::DoesNotHold
        } else {
            Verdict::Holds
        },
        Some(Verdict::DoesNotHold),
        tr_lit
            .failure
            .clone()
            .unwrap_or_else(|| "run did not fail".into()),
    ));
    let d_ratio = rep_sat.checks.d_measured_max / rep_sat.formula_d_max;
    checks.push(check(
        "eq15-corrected",
        "The law realises s_dot = -a~ s - b~ psi(s) + d with |d| <= d_max (Eq. (24)-(28))",
        "s_dot = -a~s - b~sig(s)^rho - R1R2 D (b + x g|e_dot|^(g-1))/J_e (Eq. (28))",
        format!(
            "corrected law: commanded spring torque J^ a + b^ q_dot, a = qdd_exp - (R(s) - a e_dot)/G; inertia error scales R by k = J^/J in [{:.3}, {:.3}], residual |d'| <= {:.3} (reduced loop: every case)",
            prop_k(&rep_sat).0,
            prop_k(&rep_sat).1,
            rep_sat.checks.bound.d_max
        ),
        1.0,
        prop.worst_d_ratio,
        "reduced loop (generated cases): max measured |d|/d_max",
        if prop.worst_d_ratio <= 1.0 + 1e-9 && prop.violations == 0 {
            Verdict::HoldsAfterCorrection
        } else {
            Verdict::DoesNotHold
        },
        Some(Verdict::HoldsAfterCorrection),
        format!(
            "full plant ({src}): measured max |d| = {:.3} vs formula d_max = {:.3} (ratio {:.3}); the formula omits velocity estimation and quantisation",
            rep_sat.checks.d_measured_max, rep_sat.formula_d_max, d_ratio
        ),
    ));

    // Eq. (17)–(22): finite-time reaching with the corrected lemma constant.
    let nom = ReducedCase {
        reaching: Psi::Power,
        ..ReducedCase::nominal()
    };
    let law = ReachingLaw::new(nom.tsm.alpha_t, nom.tsm.beta_t, nom.tsm.rho)?;
    let s0 = nom.s0();
    let exact = law.reaching_time(s0)?;
    let lemma = law.lemma_time(s0)?;
    let qband = law.quasi_sliding_band(TS, 0.0)?.max(1e-4);
    let to_band = law.time_to_band(s0, 0.0, qband)?;
    let tr = lp.simulate(&nom, 2.0 * exact + 0.5)?;
    let t_meas =
        tr.s.iter()
            .position(|s| s.abs() <= qband)
            .map_or(f64::INFINITY, |k| tr.t[k]);
    let close = (t_meas - to_band).abs() <= 0.03 * to_band + 2.0 * TS;
    checks.push(check(
        "eq20-22-reaching",
        "s reaches 0 in finite time; Lemma 1 with V = s^2/2 bounds the time (Eq. (17)-(22))",
        "V_dot = -2a~V - 2b~V^((1+rho)/2) (Eq. (21))",
        format!(
            "constant is 2^((1+rho)/2) b~, not 2b~; then the lemma gives exactly t_r = ln(1 + a~|s0|^(1-rho)/b~)/(a~(1-rho)) = {exact:.4} s (lemma {lemma:.4} s) for a~={}, b~={}, rho={}, s0={s0:.3}; time to the sampled band {qband:.1e}: {to_band:.4} s",
            law.a, law.b, law.rho
        ),
        to_band,
        t_meas,
        "reduced loop, exact model, no disturbance (time to the quasi-sliding band)",
        if close && (exact - lemma).abs() < 1e-9 * exact {
            Verdict::HoldsAfterCorrection
        } else {
            Verdict::DoesNotHold
        },
        Some(Verdict::HoldsAfterCorrection),
        "requires 0 < rho < 1 (the paper only asks rho > 0); sampled loop chatters in a band of order (b~T)^(1/(1-rho))".into(),
    ));

    // Eq. (23) as printed, on the co-simulation with the power law (α̃ > β̃).
    let p = rep_pow.tsm;
    let plaw = ReachingLaw::new(p.alpha_t, p.beta_t, p.rho)?;
    let s0p = rep_pow.checks.s0;
    let printed = plaw.paper_eq23_time(s0p)?;
    let exact_p = plaw.reaching_time(s0p)?;
    let small = 0.02 * s0p.abs();
    let t_small = tr_pow
        .s
        .iter()
        .position(|s| s.abs() <= small)
        .map_or(f64::INFINITY, |k| tr_pow.t[k] - tr_pow.t[0]);
    checks.push(check(
        "eq23-printed",
        "Reaching time bound Eq. (23) as printed",
        "T <= ln((2b~V0^(1-(1+rho)/2) + 2a~)/(2a~)) / (2b~(1-(1+rho)/2))",
        format!(
            "alpha~ and beta~ swapped: for a~={} > b~={} the printed value {printed:.4} s is below the exact {exact_p:.4} s (s0 = {s0p:.3}); reaching 0 needs at least the time to |s| <= 2% |s0|",
            p.alpha_t, p.beta_t
        ),
        printed,
        t_small,
        src,
        if t_small > printed + TS {
            Verdict::DoesNotHold
        } else {
            Verdict::Holds
        },
        Some(Verdict::DoesNotHold),
        format!("measured: first time |s| <= {small:.3e} (power law sig(s)^rho, single joint, 0.1 rad initial offset)"),
    ));

    let eq23 = crate::property::eq23_cases(opts.cases.clamp(1, 500), opts.seed)?;
    checks.push(check(
        "eq23-printed-cases",
        "Reaching time bound Eq. (23) as printed, over generated gains",
        "T <= ln((2b~V0^(1-(1+rho)/2) + 2a~)/(2a~)) / (2b~(1-(1+rho)/2))",
        format!(
            "{} generated gain sets (power law, exact model): printed value below the exact time in {}; the exact (corrected) time was exceeded in {} (expected 0)",
            eq23.cases, eq23.underestimating, eq23.exact_exceeded
        ),
        eq23.underestimating as f64,
        eq23.violated as f64,
        "reduced loop: cases needing longer than the printed T to reach |s| <= 1% |s0|",
        if eq23.violated > 0 && eq23.exact_exceeded == 0 {
            Verdict::DoesNotHold
        } else {
            Verdict::Holds
        },
        Some(Verdict::DoesNotHold),
        format!(
            "violated in {} cases ({} with a~ > b~); corrected time never exceeded: {}",
            eq23.violated,
            eq23.violated_alpha_gt_beta,
            eq23.exact_exceeded == 0
        ),
    ));

    // Eq. (16): boundary layer.
    let sp = rep_sat.tsm;
    let sl = SaturatedLaw::new(sp.alpha_t, sp.beta_t, sp.delta)?;
    checks.push(check(
        "eq16-boundary-layer",
        "The saturation sat(s/delta) removes chattering while keeping finite-time convergence (Eq. (16))",
        "replace sgn(s)^rho by sat(s/delta)",
        format!(
            "outside the layer |s| = (|s0| + b~/a~)e^(-a~t) - b~/a~: enters |s| <= delta at {:.4} s (no disturbance); inside s_dot = -(a~ + b~/delta)s = -{:.1} s: exponential, NOT finite time; with d: time to band {:.4} s + T",
            sl.time_to_layer(rep_sat.checks.s0)?,
            sl.layer_decay_rate(),
            rep_sat.checks.reach_predicted
        ),
        rep_sat.checks.reach_predicted + rep_sat.checks.allowance,
        rep_sat.checks.reach_measured.unwrap_or(f64::INFINITY),
        src,
        verdict_of(&rep_sat, &[crate::reduced::CheckKind::ReachingTime]),
        Some(Verdict::HoldsAfterCorrection),
        format!(
            "band {:.4e} (s* = {:.4e}); violations: {}",
            rep_sat.checks.band.target,
            rep_sat.checks.band.ultimate,
            violations_text(&rep_sat)
        ),
    ));

    // Sliding phase.
    // The reduced loop's nominal case (a/b = 10, layer rate 55 1/s) and, where it exists, the
    // sliding window of the full-plant trace with the same a/b.
    let nominal_rate = lp.check(&ReducedCase::nominal())?.checks.rate;
    let (rate_pred, rate_meas, rate_src, rate_detail) = match (rep_slide.checks.rate, nominal_rate) {
        (Some(r), _) => (
            r.predicted,
            r.rate,
            src.to_string(),
            format!(
                "full-plant window [{:.3}, {:.3}] s, allowed [{:.3}, {:.3}]",
                r.window[0], r.window[1], r.lo, r.hi
            ),
        ),
        (None, Some(r)) => (
            r.predicted,
            r.rate,
            "reduced loop, nominal case (a/b = 10)".to_string(),
            format!(
                "window [{:.3}, {:.3}] s, allowed [{:.3}, {:.3}]; full plant ({src}, a/b = 10): no sliding window, min |s|/(a|e|) = {:.3}: the lumped perturbation keeps the loop in its band around s = 0, never on it, so e decays with the band, not at a/b",
                r.window[0], r.window[1], r.lo, r.hi, rep_slide.sliding_ratio_min
            ),
        ),
        (None, None) => (f64::NAN, f64::NAN, src.to_string(), "no sliding window".into()),
    };
    let slide_verdict = if rate_meas.is_nan()
        || rep_slide
            .checks
            .violations
            .iter()
            .any(|v| v.check == crate::reduced::CheckKind::SlidingRate)
        || prop.rate_windows == 0
        || prop
            .by_check
            .iter()
            .any(|(k, _)| *k == crate::reduced::CheckKind::SlidingRate)
    {
        Verdict::DoesNotHold
    } else {
        Verdict::HoldsAfterCorrection
    };
    checks.push(check(
        "sliding-phase",
        "On s = 0 the error converges (the paper calls the whole scheme finite-time)",
        "s = a e + b e_dot + x sig(e_dot)^g with 1 < g < 2 (Eq. (13)); finite-time stability claimed",
        "on s = 0: e_dot ~ -(a/b) e (the x term is higher order): exponential with rate a/b, never finite time; the finite-time claim covers only the reaching phase".into(),
        rate_pred,
        rate_meas,
        &rate_src,
        slide_verdict,
        Some(Verdict::HoldsAfterCorrection),
        format!(
            "{rate_detail}; reduced loop: {} of {} cases had a window, measured/predicted in [{:.3}, {:.3}]",
            prop.rate_windows, prop.cases, prop.rate_ratio_range[0], prop.rate_ratio_range[1]
        ),
    ));

    // Eq. (24)–(34): robustness.
    checks.push(check(
        "eq24-34-property",
        "Under bounded parameter error and disturbance the state still converges in finite time (Eq. (24)-(34))",
        "s_dot = -a~' s - b~' sig(s)^rho with a~' = a~ + R1R2 D G/(J_e s) (Eq. (30)-(31)), finite time (Eq. (34))",
        "a~' is unbounded as s -> 0 (D/s): no finite-time convergence to 0 follows. Correct statement: |s| enters the band max(s*, quasi-sliding band) within time_to_band + T and stays; |e| -> S_c/alpha".into(),
        0.0,
        prop.violations as f64,
        "reduced loop: generated cases violating any of the 5 checks",
        if prop.violations == 0 {
            Verdict::HoldsAfterCorrection
        } else {
            Verdict::DoesNotHold
        },
        Some(Verdict::HoldsAfterCorrection),
        format!(
            "{} cases ({} non-trivial reaching, {} conclusive); worst measured/predicted reaching time {:.3}, worst max|s| after / band {:.3}{}",
            prop.cases,
            prop.reaching_nontrivial,
            prop.reaching_conclusive,
            prop.worst_reach_ratio,
            prop.worst_band_ratio,
            prop.counterexample
                .as_ref()
                .map(|c| format!("; minimal counterexample (case {}): {:?} -> {}", c.index, c.case, c.failure))
                .unwrap_or_default()
        ),
    ));
    for (id, rep, kind, pred, meas, what) in [
        (
            "eq24-34-trace-band",
            &rep_sat,
            crate::reduced::CheckKind::BandAfterReaching,
            rep_sat.checks.band.target,
            rep_sat.checks.s_max_after.unwrap_or(f64::NAN),
            "max |s| after reaching <= band",
        ),
        (
            "eq24-34-trace-error",
            &rep_sat,
            crate::reduced::CheckKind::ErrorEnvelope,
            rep_sat.checks.e_bound,
            rep_sat.checks.e_end,
            "|e| within the envelope decaying to S_c/alpha (measured: |e| at the end)",
        ),
        (
            "eq24-34-trace-power",
            &rep_pow,
            crate::reduced::CheckKind::ReachingTime,
            rep_pow.checks.reach_predicted + rep_pow.checks.allowance,
            rep_pow.checks.reach_measured.unwrap_or(f64::INFINITY),
            "power law sig(s)^rho: reaching time to the band <= predicted + T",
        ),
    ] {
        checks.push(check(
            id,
            "Robustness on the full NSA joint (friction, hysteresis, inner loop, estimation, 10 % J and 50 % b mismatch)",
            "bounded D is rejected, convergence in finite time (Eq. (34))",
            format!(
                "{what}; d_max = {:.3} (terms: {})",
                rep.checks.bound.d_max,
                rep.checks
                    .bound
                    .terms
                    .iter()
                    .filter(|(_, v)| *v > 0.0)
                    .map(|(n, v)| format!("{n} {v:.3}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            pred,
            meas,
            src,
            verdict_of(rep, &[kind]),
            Some(Verdict::HoldsAfterCorrection),
            violations_text(rep),
        ));
    }
    checks.push(check(
        "eq24-34-trace-mapping",
        "The lumped perturbation D of the full plant is covered by the a priori + measured bound",
        "D: inertia/damping changes, elastic-element losses, external torque (Eq. (25))",
        format!(
            "formula of crate::perturbation: d_max = {:.3} (a priori: J, b mismatch, friction level; measured: state maxima, spring-torque error {:.3} Nm)",
            rep_sat.formula_d_max, rep_sat.measured.torque_error
        ),
        rep_sat.formula_d_max,
        rep_sat.checks.d_measured_max,
        src,
        if rep_sat.checks.d_measured_max <= rep_sat.formula_d_max {
            Verdict::Holds
        } else {
            Verdict::DoesNotHold
        },
        None,
        "informational: the formula does not model velocity estimation and encoder quantisation; a measured d above it names that omission".into(),
    ));
    reports.push(rep_sat);
    reports.push(rep_pow);
    reports.push(rep_slide);

    // ---------------------------------------------------------------- experiment 1 vs paper
    let full = |law: &str| RunSpec {
        law: law.into(),
        reaching: None,
        offset: 0.0,
        duration: exp.file.duration,
        tsm: None,
    };
    let [a, b] = exp.file.steady_state_window;
    let tr_tsm = runner.run(&exp, &full("tsm"))?;
    let tr_pd = runner.run(&exp, &full("pd-cascade"))?;
    let (e_tsm, e_pd) = (window_max(&tr_tsm, a, b), window_max(&tr_pd, a, b));
    checks.push(check(
        "exp1-tsm-error",
        "Single joint, theta_exp = 0.5 sin(2t): TSM stabilised error about 0.001 rad (paper §5.2, Figure 6)",
        "about 0.001 rad",
        format!("max |e| over the steady-state window [{a}, {b}] s"),
        0.001,
        e_tsm,
        src,
        if e_tsm <= 0.0015 {
            Verdict::Holds
        } else {
            Verdict::DoesNotHold
        },
        None,
        format!("informational (plant parameters assumed); failure: {:?}", tr_tsm.failure),
    ));
    checks.push(check(
        "exp1-pd-error",
        "Single joint: optimised PD stabilised error below 0.002 rad (paper §5.2, Figure 5)",
        "< 0.002 rad",
        format!("max |e| over [{a}, {b}] s"),
        0.002,
        e_pd,
        src,
        if e_pd < 0.002 {
            Verdict::Holds
        } else {
            Verdict::DoesNotHold
        },
        None,
        format!("informational; failure: {:?}", tr_pd.failure),
    ));
    checks.push(check(
        "exp1-tsm-better",
        "Single joint: TSM tracks better than the optimised PD (paper §5.2)",
        "TSM error smaller than PD",
        "ratio max|e|_TSM / max|e|_PD < 1".into(),
        1.0,
        e_tsm / e_pd,
        src,
        if e_tsm < e_pd {
            Verdict::Holds
        } else {
            Verdict::DoesNotHold
        },
        None,
        format!("TSM {e_tsm:.3e} rad, PD {e_pd:.3e} rad"),
    ));

    if exp
        .file
        .controllers
        .iter()
        .any(|c| c.name == "tsm-optimised")
    {
        let tr_opt = runner.run(&exp, &full("tsm-optimised"))?;
        let e_opt = window_max(&tr_opt, a, b);
        checks.push(check(
            "exp1-tsm-optimised-better",
            "Single joint: TSM (gains optimised with the PD's cost and budget) tracks better than the optimised PD (paper §5.2)",
            "TSM error smaller than PD",
            "ratio max|e|_TSM-optimised / max|e|_PD < 1".into(),
            1.0,
            e_opt / e_pd,
            src,
            if e_opt < e_pd {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            None,
            format!(
                "informational: TSM-optimised {e_opt:.3e} rad, PD {e_pd:.3e} rad; failure: {:?}",
                tr_opt.failure
            ),
        ));
    }

    // ---------------------------------------------------------------- experiment 2 vs paper
    if opts.robot {
        let rp = opts.models.join("robot-circle.toml");
        let rexp = Experiment::load(&rp).map_err(|e| VerifyError::Setup(format!("{e}")))?;
        let run = |name: &str| -> Result<crate::traces::CosimMetrics, VerifyError> {
            if let (Some(f), TraceSource::Cosimulation) = (&opts.fmus, source) {
                return crate::traces::cosim_metrics(&rexp, name, f, &opts.scratch);
            }
            let law = rexp
                .law(name)
                .map_err(|e| VerifyError::Setup(format!("{e}")))?;
            let m = rexp
                .run(name, law, false)
                .map_err(|e| VerifyError::Run {
                    run: name.into(),
                    detail: e.to_string(),
                })?
                .metrics;
            Ok(crate::traces::CosimMetrics {
                rms_error: m.rms_error,
                max_abs_error: m.max_abs_error,
                cartesian_rmse_mm: m.cartesian_rmse_mm,
                failure: m.failure,
            })
        };
        let (mt, mp) = (run("tsm")?, run("pd-cascade")?);
        let (ct, cp) = (
            mt.cartesian_rmse_mm.unwrap_or(f64::NAN),
            mp.cartesian_rmse_mm.unwrap_or(f64::NAN),
        );
        checks.push(check(
            "exp2-rmse",
            "3-DOF circle: Cartesian RMSE TSM 1.23 mm vs PD 2.37 mm (paper §5.3, Figure 9)",
            "TSM 1.23 mm, PD 2.37 mm (ratio 0.52)",
            format!("RMSE (with the square Eq. (35) omits) over the window; TSM {ct:.3} mm, PD {cp:.3} mm"),
            1.23 / 2.37,
            ct / cp,
            src,
            if ct < cp {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            None,
            format!(
                "informational; failures: tsm {:?}, pd {:?}",
                mt.failure, mp.failure
            ),
        ));
        if rexp
            .file
            .controllers
            .iter()
            .any(|c| c.name == "tsm-optimised")
        {
            let mo = run("tsm-optimised")?;
            let co = mo.cartesian_rmse_mm.unwrap_or(f64::NAN);
            checks.push(check(
                "exp2-rmse-optimised",
                "3-DOF circle: TSM (optimised gains) RMSE below the optimised PD's (paper §5.3: 1.23 vs 2.37 mm)",
                "TSM 1.23 mm, PD 2.37 mm (ratio 0.52)",
                format!("TSM-optimised {co:.3} mm, PD {cp:.3} mm"),
                1.23 / 2.37,
                co / cp,
                src,
                if co < cp {
                    Verdict::Holds
                } else {
                    Verdict::DoesNotHold
                },
                None,
                format!("informational; failure: {:?}", mo.failure),
            ));
        }
        let better = (0..mt.rms_error.len().min(mp.rms_error.len()))
            .filter(|&i| mt.rms_error[i] < mp.rms_error[i])
            .count();
        checks.push(check(
            "exp2-joints",
            "3-DOF: TSM joint errors below PD's on every joint; joints 1-2 below 0.002 rad (paper §5.3, Figure 10)",
            "joints 1, 2 mean error < 0.002 rad; TSM < PD on all three",
            format!(
                "RMS joint errors TSM {:?}, PD {:?}",
                mt.rms_error
                    .iter()
                    .map(|x| format!("{x:.2e}"))
                    .collect::<Vec<_>>(),
                mp.rms_error
                    .iter()
                    .map(|x| format!("{x:.2e}"))
                    .collect::<Vec<_>>()
            ),
            3.0,
            better as f64,
            src,
            if better == 3 && mt.rms_error.iter().take(2).all(|e| *e < 0.002) {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            None,
            "informational: measured = number of joints where TSM beats PD".into(),
        ));
    }
    let failed = checks.iter().filter(|c| c.failed).count();
    Ok(ClaimsReport {
        cases: prop.cases,
        violations: prop.violations,
        failed_checks: failed,
        property: prop,
        checks,
        trace_source: source,
        trace_reports: reports,
        notes,
        traces: plots,
    })
}

fn prop_k(r: &TraceReport) -> (f64, f64) {
    (r.checks.bound.k_min, r.checks.bound.k_max)
}

fn verdict_of(r: &TraceReport, kinds: &[crate::reduced::CheckKind]) -> Verdict {
    if r.checks.violations.iter().any(|v| kinds.contains(&v.check)) {
        Verdict::DoesNotHold
    } else {
        Verdict::HoldsAfterCorrection
    }
}

fn violations_text(r: &TraceReport) -> String {
    if r.checks.violations.is_empty() {
        "none".into()
    } else {
        r.checks
            .violations
            .iter()
            .map(|v| format!("{:?}: {}", v.check, v.detail))
            .collect::<Vec<_>>()
            .join("; ")
    }
}

fn num(x: f64) -> String {
    if x.is_nan() {
        "-".into()
    } else if x.is_infinite() {
        "never".into()
    } else if x == 0.0 || (1e-3..1e4).contains(&x.abs()) {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

/// The markdown table.
pub fn markdown(r: &ClaimsReport) -> String {
    use std::fmt::Write;
    let esc = |s: &str| s.replace('|', "\\|").replace('\n', " ");
    let mut o = String::new();
    let _ = writeln!(o, "# Claims of the paper, checked\n");
    let _ = writeln!(
        o,
        "Reduced-loop cases: {} ({} with a violation). Checks failing their expectation: {}.\n",
        r.cases, r.violations, r.failed_checks
    );
    let _ = writeln!(
        o,
        "| id | claim | paper says | we computed | predicted | measured | source | verdict | expected |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|");
    for c in &r.checks {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | **{}**{} | {} |",
            c.id,
            esc(&c.claim),
            esc(&c.paper),
            esc(&c.computed),
            num(c.predicted),
            num(c.measured),
            esc(&c.source),
            c.verdict.text(),
            if c.failed { " (UNEXPECTED)" } else { "" },
            c.expected.map_or("informational", |e| e.text()),
        );
    }
    let _ = writeln!(o, "\n## Details\n");
    for c in &r.checks {
        let _ = writeln!(o, "- **{}**: {}", c.id, esc(&c.detail));
    }
    let _ = writeln!(o, "\n## Notes\n");
    for n in &r.notes {
        let _ = writeln!(o, "- {n}");
    }
    o
}

/// The JSON document (`{"checks": [...], "cases": n, "violations": k, ...}`).
pub fn json(r: &ClaimsReport) -> serde_json::Value {
    serde_json::to_value(r).unwrap_or_else(|e| serde_json::json!({ "error": e.to_string() }))
}

/// Write DIR/claims.md, DIR/claims.json and DIR/traces.json (the plot traces).
pub fn write(r: &ClaimsReport, dir: &Path) -> Result<Vec<PathBuf>, VerifyError> {
    let io = |p: &Path| {
        let path = p.display().to_string();
        move |e| VerifyError::Io { path, source: e }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let md = dir.join("claims.md");
    std::fs::write(&md, markdown(r)).map_err(io(&md))?;
    let js = dir.join("claims.json");
    let text =
        serde_json::to_string_pretty(&json(r)).map_err(|e| VerifyError::Setup(e.to_string()))?;
    std::fs::write(&js, text).map_err(io(&js))?;
    let tj = dir.join("traces.json");
    let text = serde_json::to_string(&r.traces).map_err(|e| VerifyError::Setup(e.to_string()))?;
    std::fs::write(&tj, text).map_err(io(&tj))?;
    Ok(vec![md, js, tj])
}
