//! The claims table: each claim of the paper with what it says, what we computed, what the
//! co-simulation (or the reduced loop) measured, and a verdict.
//!
//! Verdicts: *holds*; *holds after correction* (true once the derivation error we name is
//! fixed); *does not hold*. A check is *expected* to end with a given verdict (e.g. the printed
//! Eq. (23) is expected not to hold); the run fails (non-zero exit of `verify`) when a check
//! whose expected verdict is holds / holds after correction ends as does not hold, or when a
//! claim we expect to refute is not refuted. The experiment comparisons against the paper's
//! numbers are informational (our plant parameters are assumptions, see models/*.toml): they
//! never fail the run. *No prediction*: the a-priori analysis does not cover the case.
//!
//! Every row has a basis ([`Basis`]: a-priori = our prediction from declared quantities only,
//! or informational), a tightness (measured/predicted) and units; a row with a stated factor
//! (`min_tightness`) also fails when its prediction is looser than that. `own_prediction`
//! rows that do not hold fail `verify --strict` ([`ClaimsReport::strict_failures`]), informational
//! ones included; [`junit`] writes one JUnit testcase per row.

use std::path::{Path, PathBuf};

use nsa_control::tsm::ReachingLaw;
use nsa_experiment::Experiment;
use serde::Serialize;

use crate::error::VerifyError;
use crate::predictions::{PowerLaw, SaturatedLaw};
use crate::property::{run_cases_with_progress, PropertySummary};
use crate::reduced::{OuterVariant, ReducedCase, ReducedLoop, TS};
use crate::traces::{
    check_trace, cosimulation, monolithic, FmuPaths, JointTrace, PredictionModel, RunSpec,
    TraceReport, TraceSource,
};

/// A verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Holds,
    HoldsAfterCorrection,
    DoesNotHold,
    /// No a-priori prediction exists for this case (the analysis does not cover it).
    NoPrediction,
}

impl Verdict {
    fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::HoldsAfterCorrection => "holds after correction",
            Verdict::DoesNotHold => "does not hold",
            Verdict::NoPrediction => "no prediction",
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
    /// A priori (our prediction, computed before the run) or informational.
    pub basis: Basis,
    /// measured/predicted (for a lower bound predicted/measured); NaN where no prediction.
    pub tightness: f64,
    /// Units of `predicted` and `measured`.
    pub units: String,
    /// The stated factor: the check also fails when `tightness` is below it.
    pub min_tightness: Option<f64>,
    /// True for rows whose `predicted` is our own prediction (not a refutation of the paper,
    /// not a comparison with its numbers): `verify --strict` fails on any does-not-hold of these.
    pub own_prediction: bool,
}

/// Where a check's prediction comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Basis {
    /// Computed before the run from declared quantities only.
    #[serde(rename = "a-priori")]
    APriori,
    /// A comparison or a measurement; never fails the run.
    Informational,
}

impl Basis {
    fn text(self) -> &'static str {
        match self {
            Basis::APriori => "a-priori",
            Basis::Informational => "informational",
        }
    }
}

impl Check {
    /// Our own a-priori prediction with its tightness, units and stated factor (the check then
    /// also fails when its prediction is looser than that).
    pub(crate) fn a_priori(mut self, tightness: f64, units: &str, min: Option<f64>) -> Check {
        self.basis = Basis::APriori;
        self.tightness = tightness;
        self.units = units.into();
        self.min_tightness = min;
        self.own_prediction = true;
        if let Some(f) = min {
            if (tightness.is_nan() || tightness < f) && self.verdict != Verdict::DoesNotHold {
                self.verdict = Verdict::DoesNotHold;
                self.detail = format!(
                    "prediction looser than the stated factor: tightness {} < {f}; {}",
                    num(tightness),
                    self.detail
                );
            }
        }
        self.failed = self.expected.is_some_and(|e| e != self.verdict);
        self
    }

    /// A refutation of a printed claim (a-priori: the printed formula, evaluated before the run).
    fn refutation(mut self, units: &str) -> Check {
        self.basis = Basis::APriori;
        self.tightness = self.measured / self.predicted;
        self.units = units.into();
        self
    }

    /// Mark an informational row as our own prediction (where one exists): `--strict` fails
    /// if it does not hold.
    fn own(mut self) -> Check {
        self.own_prediction = true;
        self
    }

    /// Informational: never fails the run.
    pub(crate) fn informational(mut self, units: &str) -> Check {
        self.basis = Basis::Informational;
        self.tightness = self.measured / self.predicted;
        self.units = units.into();
        self.expected = None;
        self.failed = false;
        self
    }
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
    /// Rows that are our own prediction and do not hold (what `verify --strict` fails on).
    pub strict_failures: Vec<String>,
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
    /// Run the 3-DOF robot rows: the experiment comparison (12 s of the robot, two
    /// controllers), the per-joint generated cases of [`crate::robot`] and the full-robot traces.
    pub robot: bool,
    /// Generated full-joint cases of `full-joint-generated` (`crate::full_joint`; at least 1,
    /// [`crate::full_joint::DEFAULT_CASES`] by default).
    pub full_joint_cases: usize,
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
        if crate::mutation::active(crate::mutation::Mutant::StiffSpring) {
            // Injected bug: the plant's spring twice as stiff as declared (monolithic only).
            let mut e = exp.clone();
            if let nsa_plant::PlantParams::SingleJoint(p) = &mut e.actual {
                p.joint.spring.k1 *= 2.0;
                p.joint.spring.k3 *= 2.0;
            }
            return monolithic(&e, spec);
        }
        match (&self.opts.fmus, self.source) {
            (Some(f), TraceSource::Cosimulation) => cosimulation(exp, spec, f, &self.opts.scratch),
            _ => monolithic(exp, spec),
        }
    }
}

// One positional argument per column of the table: a row reads like the table it fills.
#[allow(clippy::too_many_arguments)]
pub(crate) fn check(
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
        basis: Basis::Informational,
        tightness: f64::NAN,
        units: String::new(),
        min_tightness: None,
        own_prediction: false,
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
    let prop = run_cases_with_progress(opts.cases, opts.seed, opts.threads, &opts.progress)?;
    verify_with_cases(opts, prop)
}

/// [`verify`] with the generated cases' summary `prop` already computed (the merge of shards,
/// [`crate::shard`]); everything else runs as in [`verify`].
pub fn verify_with_cases(
    opts: &VerifyOptions,
    prop: PropertySummary,
) -> Result<ClaimsReport, VerifyError> {
    let mut notes = vec![
        "A-priori basis: every predicted number is computed before the run from declared \
         quantities only (gains, T, the parameter box, disturbance, friction and hysteresis \
         levels, encoder resolution, the estimator's and the inner loop's design); the state \
         magnitudes the perturbation bound needs are derived from the bound on |s| by a fixed \
         point (crate::reduced::predict), never measured. A full-plant trace prediction starts \
         from the measured state at the window start (its initial condition) and nothing else."
            .to_string(),
        "Informational rows compare with the paper's numbers or show measurements the \
         analysis cannot predict; they never fail the run. Tightness = measured/predicted \
         (for a lower bound: predicted/measured); a check that states a factor also fails when \
         its prediction is looser than that factor."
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
    let mut checks = Vec::new();
    let mut plots = Vec::new();

    // ---------------------------------------------------------------- reduced loop properties
    let lp = ReducedLoop::nominal()?;

    // ---------------------------------------------------------------- single joint traces
    let exp_path = opts.models.join("single-joint-sine.toml");
    let exp = Experiment::load(&exp_path).map_err(|e| VerifyError::Setup(format!("{e}")))?;
    let ctx = Ctx {
        opts,
        runner: Runner {
            opts,
            source,
            runs: std::cell::Cell::new(0),
        },
        source,
        src,
        prop,
        lp,
        exp,
    };
    let runs = single_joint_runs(&ctx, &mut notes, &mut plots)?;
    checks.extend(cosim_check(&ctx, &runs)?);
    eq15_checks(&ctx, &runs, &mut checks)?;
    reaching_checks(&ctx, &runs, &mut checks)?;
    eq23_cases_check(&ctx, &mut checks)?;
    boundary_layer_and_sliding_checks(&ctx, &runs, &mut checks)?;
    robustness_checks(&ctx, &mut checks)?;
    full_plant_trace_checks(&ctx, &runs, &mut checks);
    full_joint_checks(&ctx, &mut checks)?;
    let reports = vec![runs.rep_sat, runs.rep_pow, runs.rep_slide];
    exp1_checks(&ctx, &mut checks)?;
    if opts.robot {
        exp2_checks(&ctx, &mut checks)?;
        checks.extend(crate::robot::rows(
            &opts.models,
            opts.seed,
            opts.threads,
            crate::robot::CASES_PER_JOINT,
        )?);
        checks.extend(crate::robot::full_robot_rows(&opts.models)?);
    }
    let prop = ctx.prop;
    let failed = checks.iter().filter(|c| c.failed).count();
    let strict_failures = checks
        .iter()
        .filter(|c| c.own_prediction && c.verdict == Verdict::DoesNotHold)
        .map(|c| c.id.clone())
        .collect();
    Ok(ClaimsReport {
        strict_failures,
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

/// What the steps of [`verify`] share: the options, the trace runner, the generated
/// reduced-loop cases and the single-joint experiment `single-joint-sine.toml`.
struct Ctx<'a> {
    opts: &'a VerifyOptions,
    runner: Runner<'a>,
    source: TraceSource,
    /// The traces' source as the table's `source` column spells it.
    src: &'static str,
    prop: PropertySummary,
    lp: ReducedLoop,
    exp: Experiment,
}

/// The single-joint runs several checks read (TSM from a 0.1 rad offset, 3 s).
struct JointRuns {
    tsm_spec: RunSpec,
    /// Saturated law, its trace checks.
    tr_sat: JointTrace,
    rep_sat: TraceReport,
    /// Power law sig(s)^rho, its trace checks and actuator settle time \[s\].
    tr_pow: JointTrace,
    rep_pow: TraceReport,
    settle_pow: f64,
    /// Sliding-phase run (alpha = 10 beta), its trace checks.
    rep_slide: TraceReport,
    /// The printed Eq. (15) as a literal motor-torque law.
    tr_lit: JointTrace,
}

/// Step 1: the single-joint traces (saturated, power, sliding, printed Eq. (15)); their plots
/// and the actuator-transient note.
fn single_joint_runs(
    ctx: &Ctx,
    notes: &mut Vec<String>,
    plots: &mut Vec<PlotTrace>,
) -> Result<JointRuns, VerifyError> {
    let Ctx {
        runner,
        source,
        exp,
        ..
    } = ctx;
    let source = *source;
    let tsm_spec = RunSpec {
        law: "tsm".into(),
        reaching: None,
        offset: 0.1,
        duration: 3.0,
        tsm: None,
    };
    let tr_sat = runner.run(exp, &tsm_spec)?;
    let settle = crate::traces::actuator_settle_time(&tr_sat);
    let rep_sat = check_trace(exp, &tsm_spec, &tr_sat, source, settle)?;
    plots.push(plot("tsm-saturated-offset", &rep_sat, &tr_sat));
    let pow_spec = RunSpec {
        reaching: Some(ReachingLaw::Power),
        ..tsm_spec.clone()
    };
    let tr_pow = runner.run(exp, &pow_spec)?;
    let settle_pow = crate::traces::actuator_settle_time(&tr_pow);
    let rep_pow = check_trace(exp, &pow_spec, &tr_pow, source, settle_pow)?;
    notes.push(format!(
        "Trace checks start after the actuator transient (spring-torque error below 10 % of its peak for good): t_w = {settle:.3} s (saturated law), {settle_pow:.3} s (power law). Before it the inner loop cannot deliver the torque step the reaching law asks for (peak error {:.2} N·m), which the theorem does not cover.",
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
    // Sliding phase on the full plant (informational): a/b = 10 < 40.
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
    let tr_slide = runner.run(exp, &slide_spec)?;
    let settle_slide = crate::traces::actuator_settle_time(&tr_slide);
    let rep_slide = check_trace(exp, &slide_spec, &tr_slide, source, settle_slide)?;
    plots.push(plot(
        "tsm-sliding-alpha-over-beta-10",
        &rep_slide,
        &tr_slide,
    ));
    let tr_lit = runner.run(exp, &lit_spec)?;
    Ok(JointRuns {
        tsm_spec,
        tr_sat,
        rep_sat,
        tr_pow,
        rep_pow,
        settle_pow,
        rep_slide,
        tr_lit,
    })
}

/// Step 2: the co-simulation equals the monolithic loop (only with FMUs).
fn cosim_check(ctx: &Ctx, runs: &JointRuns) -> Result<Option<Check>, VerifyError> {
    let Ctx {
        source, src, exp, ..
    } = ctx;
    let source = *source;
    let src = *src;
    let JointRuns {
        tsm_spec, tr_sat, ..
    } = runs;
    // The co-simulation reproduces the monolithic loop (the traces below are the loop's).
    if source != TraceSource::Cosimulation {
        return Ok(None);
    }
    let mono = monolithic(exp, tsm_spec)?;
    let n = mono.q.len().min(tr_sat.q.len());
    let dq = (0..n).fold(0.0f64, |m, k| m.max((mono.q[k] - tr_sat.q[k]).abs()));
    let scale = mono.q.iter().fold(1e-6f64, |m, q| m.max(q.abs()));
    Ok(Some(
        check(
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
            "the system file couples the two FMUs with Jacobi steps, which is the monolithic loop's own order (controller samples the encoders of t_k, the plant advances with the torque of t_k); the co-simulation is expected to be bitwise equal".into(),
        )
        .a_priori(dq / (1e-9 * scale), "rad", None),
    ))
}

/// Step 3: Eq. (15) as printed (own sign convention; literal motor torque) and corrected.
fn eq15_checks(ctx: &Ctx, runs: &JointRuns, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let Ctx {
        src, prop, lp, exp, ..
    } = ctx;
    let src = *src;
    let JointRuns {
        rep_sat, tr_lit, ..
    } = runs;
    // Eq. (15) as printed, two separate questions.
    // (a) The printed bracket in its own sign convention, as an acceleration command through
    //     the lagged spring torque (the inner loop's first-order equivalent 2ζ/ω_n).
    let inner_lag = 2.0 * exp.file.inner.damping_ratio / exp.file.inner.bandwidth;
    let printed_case = ReducedCase {
        reaching: ReachingLaw::Power,
        lag: inner_lag,
        ..ReducedCase::nominal()
    };
    let printed = lp.simulate_with(
        &printed_case,
        4.0,
        OuterVariant::PrintedOwnSign,
        &|_, _, _| 0.0,
    );
    let (printed_end, printed_ok) = match &printed {
        Ok(tr) => {
            let tail = tr.e.len() - tr.e.len() / 8;
            let m = tr.e[tail..].iter().fold(0.0f64, |m, e| m.max(e.abs()));
            (m, m.is_finite())
        }
        Err(_) => (f64::INFINITY, false),
    };
    let printed_limit = 0.01 * printed_case.e0.abs();
    checks.push(
        check(
            "eq15-printed",
            "Eq. (15) as printed, read in its own sign convention (e' = theta_l - theta_exp) and realised through the inner loop, makes the joint track",
            "a = -a~s - b~sig(s)^rho + qdd_exp - a e_dot/(b + x g|e_dot|^(g-1)) (the bracket of Eq. (15))",
            format!(
                "in its own convention the bracket gives s_dot' = G R(s') with G = b + x g|e_dot|^(g-1) >= b > 0: the reaching law with gains scaled by G, so it converges (reduced loop, power law, spring-torque lag {:.1} ms = 2 zeta/omega_n of the inner loop); predicted: |e| over the last 0.5 s below 1 % of e0",
                1e3 * inner_lag
            ),
            printed_limit,
            printed_end,
            "reduced loop (exact state, lagged spring torque)",
            if printed_ok && printed_end <= printed_limit {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            Some(Verdict::Holds),
            match &printed {
                Ok(_) => format!("max |e| over the last 0.5 s: {printed_end:.3e} rad (e0 = {} rad): the printed law's only defect in its own convention is the missing division of R(s) by G, which rescales the reaching gains", printed_case.e0),
                Err(e) => format!("run failed: {e}"),
            },
        )
        .a_priori(printed_end / printed_limit, "rad", None),
    );
    // (b) The printed law as the motor-torque formula it is written as.
    let lit_max = tr_lit.e_true.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let lit_diverged = tr_lit.failure.is_some() || !lit_max.is_finite();
    checks.push(
        check(
            "eq15-printed-motor-torque",
            "The control law Eq. (15) as printed, as a literal motor-torque law, makes the joint track (TSM, Eq. (13)-(16))",
            "tau_m = (1/R1R2)(J_e(-a~s - b~sig(s)^rho + qdd_exp - a e_dot/(b + x g|e_dot|^(g-1))) + b_e q_dot) + J_eq qdd_r + b_eq qd_r",
            format!(
                "as a motor torque with e = theta_exp - theta_l: R1R2(tau_m - J_eq qdd_r - b_eq qd_r) is the spring torque (Eq. (7)), so tau_m cancels from Eq. (9) and the feedback acts with the opposite sign: expected to diverge (|e| > abort_error = {} rad)",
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
        )
        .refutation("rad"),
    );
    let covered = prop.cases - prop.uncovered;
    checks.push(
        check(
            "eq15-corrected",
            "The law realises s_dot = -a~ s - b~ psi(s) + d with |d| <= d_max (Eq. (24)-(28))",
            "s_dot = -a~s - b~sig(s)^rho - R1R2 D (b + x g|e_dot|^(g-1))/J_e (Eq. (28))",
            "corrected law: commanded spring torque J^ a + b^ q_dot, a = qdd_exp - (R(s) - a e_dot)/G; the inertia error scales R by k = J^/J in [1/(1+mu), 1/(1-mu)]; residual |d'| <= d'_max of crate::perturbation from a-priori state bounds; stated factor: the bound must be approached within 4x by the tightest covered case".into(),
            1.0,
            prop.worst_d_ratio,
            "reduced loop (generated cases): max measured |d_bar|/d'_max",
            if prop.worst_d_ratio <= 1.0 + 1e-9 && prop.violations == 0 && covered > 0 {
                Verdict::HoldsAfterCorrection
            } else {
                Verdict::DoesNotHold
            },
            Some(Verdict::HoldsAfterCorrection),
            format!(
                "{covered} of {} cases covered a priori; full plant: {}",
                prop.cases,
                trace_model_text(rep_sat)
            ),
        )
        .a_priori(prop.worst_d_ratio, "rad/s^2 (ratio of s-accelerations)", Some(0.25)),
    );
    Ok(())
}

/// Step 4: Eq. (17)-(22) reaching time and the printed Eq. (23) on the nominal case.
fn reaching_checks(
    ctx: &Ctx,
    runs: &JointRuns,
    checks: &mut Vec<Check>,
) -> Result<(), VerifyError> {
    let Ctx { lp, .. } = ctx;
    let JointRuns {
        tr_pow,
        rep_pow,
        settle_pow,
        ..
    } = runs;
    let settle_pow = *settle_pow;
    // Eq. (17)–(22): finite-time reaching with the corrected lemma constant.
    let nom = ReducedCase {
        reaching: ReachingLaw::Power,
        ..ReducedCase::nominal()
    };
    let law = PowerLaw::new(nom.tsm.alpha_t, nom.tsm.beta_t, nom.tsm.rho)?;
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
    checks.push(
        check(
            "eq20-22-reaching",
            "s reaches 0 in finite time; Lemma 1 with V = s^2/2 bounds the time (Eq. (17)-(22))",
            "V_dot = -2a~V - 2b~V^((1+rho)/2) (Eq. (21))",
            format!(
                "constant is 2^((1+rho)/2) b~, not 2b~; then the lemma gives exactly t_r = ln(1 + a~|s0|^(1-rho)/b~)/(a~(1-rho)) = {exact:.4} s (lemma {lemma:.4} s) for a~={}, b~={}, rho={}, s0={s0:.3} rad/s; time to the sampled band {qband:.1e} rad/s: {to_band:.4} s; two-sided: measured within 3 % + 2T of it",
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
        )
        .a_priori(t_meas / to_band, "s", Some(0.9)),
    );

    // Eq. (23) as printed: refuted only where the exact time holds (reduced loop, exact model).
    let p23 = nom.tsm;
    let small = 0.01 * s0.abs();
    let printed23 = law.paper_eq23_time(s0)?;
    let t_small =
        tr.s.iter()
            .position(|s| s.abs() <= small)
            .map_or(f64::INFINITY, |k| tr.t[k]);
    let exact_holds = t_small <= exact + TS;
    let t_full = full_plant_time_to(tr_pow, settle_pow, 0.02);
    let plaw = PowerLaw::new(rep_pow.tsm.alpha_t, rep_pow.tsm.beta_t, rep_pow.tsm.rho)?;
    let (printed_full, exact_full) = (
        plaw.paper_eq23_time(rep_pow.checks.s0)?,
        plaw.reaching_time(rep_pow.checks.s0)?,
    );
    checks.push(
        check(
            "eq23-printed",
            "Reaching time bound Eq. (23) as printed",
            "T <= ln((2b~V0^(1-(1+rho)/2) + 2a~)/(2a~)) / (2b~(1-(1+rho)/2))",
            format!(
                "alpha~ and beta~ swapped: for a~={} > b~={} the printed value {printed23:.4} s is below the exact {exact:.4} s (s0 = {s0:.3} rad/s); refuted only if the loop reaches |s| <= 1% |s0| within the exact time + T (so the corrected time holds) but after the printed time + T",
                p23.alpha_t, p23.beta_t
            ),
            printed23,
            t_small,
            "reduced loop, exact model, power law, no disturbance",
            if t_small > printed23 + TS && exact_holds {
                Verdict::DoesNotHold
            } else {
                Verdict::Holds
            },
            Some(Verdict::DoesNotHold),
            format!(
                "measured first time |s| <= {small:.3e} rad/s: {t_small:.4} s; the corrected time {exact:.4} s {}. Full plant (power law, from t_w, s0 = {:.3} rad/s): time to |s| <= 2 % |s0| {} s against printed {} s and exact {} s{}",
                if exact_holds { "holds" } else { "is exceeded: no fair refutation" },
                rep_pow.checks.s0,
                num(t_full),
                num(printed_full),
                num(exact_full),
                if t_full > exact_full + TS {
                    ": the exact time is exceeded too, so the full plant cannot refute Eq. (23) fairly"
                } else {
                    ""
                }
            ),
        )
        .refutation("s"),
    );
    Ok(())
}

/// Step 5: the printed Eq. (23) over generated gains.
fn eq23_cases_check(ctx: &Ctx, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let Ctx { opts, .. } = ctx;
    let eq23 = crate::property::eq23_cases(opts.cases.clamp(1, 500), opts.seed)?;
    checks.push(
        check(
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
        )
        .refutation("cases"),
    );
    Ok(())
}

/// Step 6: Eq. (16) boundary layer and the sliding phase (reduced loop, nominal case).
fn boundary_layer_and_sliding_checks(
    ctx: &Ctx,
    runs: &JointRuns,
    checks: &mut Vec<Check>,
) -> Result<(), VerifyError> {
    let Ctx { src, prop, lp, .. } = ctx;
    let src = *src;
    let JointRuns {
        rep_sat, rep_slide, ..
    } = runs;
    // Eq. (16): boundary layer, on the reduced loop's nominal case (exact model).
    let sat_case = ReducedCase::nominal();
    let sat_rep = lp.check(&sat_case)?;
    let sc = &sat_rep.checks;
    let sl = SaturatedLaw::new(
        sat_case.tsm.alpha_t,
        sat_case.tsm.beta_t,
        sat_case.tsm.delta,
    )?;
    let sat_meas = sc.reach_measured.unwrap_or(f64::INFINITY);
    checks.push(
        check(
            "eq16-boundary-layer",
            "The saturation sat(s/delta) removes chattering while keeping finite-time convergence (Eq. (16))",
            "replace sgn(s)^rho by sat(s/delta)",
            format!(
                "outside the layer |s| = (|s0| + b~/a~)e^(-a~t) - b~/a~: enters |s| <= delta at {:.4} s (no disturbance); inside s_dot = -(a~ + b~/delta)s = -{:.1} s: exponential, NOT finite time; with the a-priori d'_max = {:.3} rad/s^2: reaches |s| <= {:.3e} rad/s between {:.4} s and {:.4} s (exact bounds of the sampled map)",
                sl.time_to_layer(sc.s0)?,
                sl.layer_decay_rate(),
                sc.bound.d_max,
                sc.band.target,
                sc.reach_lower,
                sc.reach_predicted
            ),
            sc.reach_predicted,
            sat_meas,
            "reduced loop, nominal case (exact model)",
            if sc.violations.is_empty() && sc.reach_measured.is_some() {
                Verdict::HoldsAfterCorrection
            } else {
                Verdict::DoesNotHold
            },
            Some(Verdict::HoldsAfterCorrection),
            format!(
                "lower bound {:.4} s, measured {:.4} s, upper bound {:.4} s; violations: {}; full plant: {}",
                sc.reach_lower,
                sat_meas,
                sc.reach_predicted,
                violations_of(&sc.violations),
                trace_model_text(rep_sat)
            ),
        )
        .a_priori(sat_meas / sc.reach_predicted, "s", Some(0.25)),
    );

    // Sliding phase on the reduced loop's nominal case (a/b = 10), two-sided.
    let nominal_rate = sat_rep.checks.rate;
    let (rate_pred, rate_meas, rate_detail, rate_ok) = match nominal_rate {
        Some(r) => (
            r.predicted,
            r.rate,
            format!(
                "window [{:.3}, {:.3}] s, allowed [{:.3}, {:.3}] 1/s",
                r.window[0], r.window[1], r.lo, r.hi
            ),
            r.rate >= r.lo * (1.0 - 1e-6) && r.rate <= r.hi * (1.0 + 1e-6),
        ),
        None => (f64::NAN, f64::NAN, "no sliding window".into(), false),
    };
    let slide_verdict = if rate_ok
        && prop.rate_windows > 0
        && !prop
            .by_check
            .iter()
            .any(|(k, _)| *k == crate::reduced::CheckKind::SlidingRate)
    {
        Verdict::HoldsAfterCorrection
    } else {
        Verdict::DoesNotHold
    };
    checks.push(
        check(
            "sliding-phase",
            "On s = 0 the error converges (the paper calls the whole scheme finite-time)",
            "s = a e + b e_dot + x sig(e_dot)^g with 1 < g < 2 (Eq. (13)); finite-time stability claimed",
            "on s = 0: e_dot ~ -(a/b) e (the x term is higher order): exponential with rate a/b, never finite time; the finite-time claim covers only the reaching phase; two-sided: the fitted rate lies in [(1-sigma)a/((1+c)b), (1+sigma)a/b]".into(),
            rate_pred,
            rate_meas,
            "reduced loop, nominal case (a/b = 10)",
            slide_verdict,
            Some(Verdict::HoldsAfterCorrection),
            format!(
                "{rate_detail}; reduced loop: {} of {} cases had a window, measured/predicted in [{:.3}, {:.3}]; full plant ({src}, a/b = 10): {}",
                prop.rate_windows,
                prop.cases,
                prop.rate_ratio_range[0],
                prop.rate_ratio_range[1],
                match rep_slide.checks.rate {
                    Some(r) => format!("rate {:.3} 1/s on [{:.3}, {:.3}] s", r.rate, r.window[0], r.window[1]),
                    None => format!("no sliding window, min |s|/(a|e|) = {:.3}: the lumped perturbation keeps the loop in its band around s = 0, never on it", rep_slide.sliding_ratio_min),
                }
            ),
        )
        .a_priori(rate_meas / rate_pred, "1/s", Some(0.9)),
    );
    Ok(())
}

/// Step 7: Eq. (24)-(34) over the generated cases, the equilibria under a constant
/// disturbance, and the controller's validation.
fn robustness_checks(ctx: &Ctx, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let Ctx { prop, lp, .. } = ctx;
    let covered = ctx.prop.cases - ctx.prop.uncovered;
    // Eq. (24)–(34): robustness over the generated cases.
    let cover_ok = covered > 0 && prop.reaching_nontrivial > 0;
    let factors_ok = prop.worst_reach_ratio >= 0.25
        && prop.worst_lower_ratio >= 0.25
        && prop.worst_d_ratio >= 0.25;
    checks.push(
        check(
            "eq24-34-property",
            "Under bounded parameter error and disturbance the state still converges in finite time (Eq. (24)-(34))",
            "s_dot = -a~' s - b~' sig(s)^rho with a~' = a~ + R1R2 D G/(J_e s) (Eq. (30)-(31)), finite time (Eq. (34))",
            "a~' is unbounded as s -> 0 (D/s): no finite-time convergence to 0 follows. Correct statement: |s| enters the band max(s*, quasi-sliding band) between the exact earliest and latest sample times of the comparison maps and stays; |e| -> S_c/alpha. Stated factor: measured/latest and earliest/measured must each reach 0.25 in some covered non-trivial case".into(),
            0.0,
            prop.violations as f64,
            "reduced loop: covered generated cases violating any of the 5 checks",
            if prop.violations == 0 && cover_ok && factors_ok {
                Verdict::HoldsAfterCorrection
            } else {
                Verdict::DoesNotHold
            },
            Some(Verdict::HoldsAfterCorrection),
            format!(
                "{} cases: {covered} covered a priori ({} uncovered: the state bounds have no fixed point), {} non-trivial reaching tests (starting outside the band), {} conclusive; covered with inner-loop lag {}, with disturbance > 0.1 N·m {}, with alpha >= 40 {}; worst measured/latest reaching time {:.3}, worst earliest/measured {:.3}, worst max|s| after / band {:.3}{}",
                prop.cases,
                prop.uncovered,
                prop.reaching_nontrivial,
                prop.reaching_conclusive,
                prop.covered_with_lag,
                prop.covered_with_large_disturbance,
                prop.covered_with_alpha_ge_40,
                prop.worst_reach_ratio,
                prop.worst_lower_ratio,
                prop.worst_band_ratio,
                prop.counterexample
                    .as_ref()
                    .map(|c| format!("; minimal counterexample (case {}): {:?} -> {}", c.index, c.case, c.failure))
                    .unwrap_or_default()
            ),
        )
        .a_priori(prop.worst_reach_ratio, "cases", None),
    );

    // Eq. (24)–(34): the ultimate bound against the equilibrium under a constant disturbance.
    for (id, psi, tau) in [
        ("eq24-34-equilibrium-sat", ReachingLaw::Saturated, 0.2),
        (
            "eq24-34-equilibrium-sat-layer",
            ReachingLaw::Saturated,
            0.01,
        ),
        ("eq24-34-equilibrium-power", ReachingLaw::Power, 0.2),
    ] {
        let (pred, meas) = equilibrium(lp, psi, tau)?;
        let ratio = meas / pred;
        checks.push(
            check(
                id,
                "The ultimate bound s* of the reaching law under |d| <= d_max is attained by a constant disturbance (Eq. (24)-(34))",
                "bounded D is rejected to a neighbourhood of s = 0 (Eq. (34))",
                format!(
                    "{} law, exact model, constant disturbance {tau} N·m: at the equilibrium e_dot = 0, G = b, d = b tau/J, so |s| -> s*(d), the root of a~x + b~psi(x) = d; two-sided: measured within 2 %",
                    match psi {
                        ReachingLaw::Saturated => "saturated",
                        ReachingLaw::Power => "power",
                    }
                ),
                pred,
                meas,
                "reduced loop: mean |s| over the last 0.5 s of 4 s",
                if (ratio - 1.0).abs() <= 0.02 {
                    Verdict::HoldsAfterCorrection
                } else {
                    Verdict::DoesNotHold
                },
                Some(Verdict::HoldsAfterCorrection),
                format!("measured/predicted {ratio:.4}"),
            )
            .a_priori(ratio, "rad/s", Some(0.98)),
        );
    }

    // The controller's validation keeps the gains inside the theorem's conditions.
    let (bad, refused, accepted) = validation_probe();
    checks.push(
        check(
            "tsm-validation",
            "Every prediction assumes 0 < rho < 1, 1 < gamma < 2 and positive gains; the controller refuses anything else",
            "rho > 0 (the paper asks no more)",
            format!("TsmParams::validate on {bad} parameter sets outside the conditions (rho in {{1, 1.1, 1.2, 0}}, gamma in {{1, 2}}, a non-positive gain each): all must be refused"),
            bad as f64,
            refused as f64,
            "nsa_control::tsm::TsmParams::validate",
            if refused == bad {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            Some(Verdict::Holds),
            if accepted.is_empty() {
                "all refused".into()
            } else {
                format!("accepted: {}", accepted.join("; "))
            },
        )
        .a_priori(refused as f64 / bad as f64, "parameter sets", Some(1.0)),
    );
    Ok(())
}

/// The generated full-joint cases of [`crate::full_joint`] (real plant, a-priori prediction
/// or "not covered"): one row, violations fail.
fn full_joint_checks(ctx: &Ctx, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let o = ctx.opts;
    if o.full_joint_cases == 0 {
        return Err(VerifyError::Setup(
            "0 full-joint cases would check nothing (a vacuous pass): give at least 1".into(),
        ));
    }
    let sum = crate::full_joint::run_cases(&ctx.exp, o.full_joint_cases, o.seed, o.threads)?;
    let q = |i: usize| {
        let h = &sum.histograms[i];
        format!(
            "median {} max {} (n = {})",
            num(h.quantiles[2]),
            num(h.quantiles[4]),
            h.n()
        )
    };
    let worst = sum.histograms[0].quantiles[4];
    let coverage = sum
        .coverage
        .iter()
        .map(|(c, n, k)| format!("{c}: {k}/{n}"))
        .collect::<Vec<_>>()
        .join(", ");
    checks.push(
        check(
            "full-joint-generated",
            "Under bounded parameter error, disturbance, friction, hysteresis, quantisation and estimation the full NSA joint's s obeys the perturbation mapping and stays in its band (Eq. (24)-(34), full plant)",
            "bounded D is rejected to a neighbourhood of s = 0 (Eq. (34))",
            format!(
                "{} generated cases of the real single joint (monolithic loop; seed {}): a-priori d'_max, band and reaching interval on the true s from declared quantities only (crate::full_joint), or not covered",
                sum.cases, sum.seed
            ),
            0.0,
            sum.violations as f64,
            "full joint (monolithic): covered cases violating a check",
            if sum.violations == 0 && sum.covered > 0 {
                Verdict::HoldsAfterCorrection
            } else {
                Verdict::DoesNotHold
            },
            Some(Verdict::HoldsAfterCorrection),
            format!(
                "{} of {} covered a priori (by gains: {coverage}); {} covered cases start outside their band (reaching tests); violations by check {:?}; tightness measured/predicted: mapping max|d_bar|/(d'_max + p_k) [rad/s^2] {}, band max|s|/allowed [rad/s] {}, reaching measured/latest {}, earliest/measured {}, inner-loop model |tau_k - tau*_true|/bound [N·m] {}, estimator |e_dot_ctrl - e_dot|/W [rad/s] {}{}{}",
                sum.covered,
                sum.cases,
                sum.reaching_tests,
                sum.by_check,
                q(0),
                q(3),
                q(1),
                q(2),
                q(4),
                q(5),
                sum.first_not_covered
                    .as_ref()
                    .map(|(i, r)| format!("; e.g. case {i} not covered: {r}"))
                    .unwrap_or_default(),
                sum.first_violation
                    .as_ref()
                    .map(|(i, r)| format!("; first violation (case {i}): {r}"))
                    .unwrap_or_default()
            ),
        )
        .a_priori(worst, "cases", None),
    );
    Ok(())
}

/// Step 8: the full-plant trace rows (a priori where the analysis covers the joint) and the
/// perturbation mapping.
fn full_plant_trace_checks(ctx: &Ctx, runs: &JointRuns, checks: &mut Vec<Check>) {
    let Ctx { src, .. } = ctx;
    let src = *src;
    let JointRuns {
        rep_sat, rep_pow, ..
    } = runs;
    // Full-plant traces: predictions only where the a-priori analysis covers the joint.
    for (id, rep, kind, pred, meas, what, units) in [
        (
            "eq24-34-trace-band",
            &rep_sat,
            crate::reduced::CheckKind::BandAfterReaching,
            rep_sat.checks.band.target,
            rep_sat.checks.s_max_after.unwrap_or(f64::NAN),
            "max |s| after reaching <= band",
            "rad/s",
        ),
        (
            "eq24-34-trace-error",
            &rep_sat,
            crate::reduced::CheckKind::ErrorEnvelope,
            rep_sat.checks.e_bound,
            rep_sat.checks.e_end,
            "|e| within the envelope decaying to S_c/alpha (measured: |e| at the end)",
            "rad",
        ),
        (
            "eq24-34-trace-power",
            &rep_pow,
            crate::reduced::CheckKind::ReachingTime,
            rep_pow.checks.reach_predicted,
            rep_pow.checks.reach_measured.unwrap_or(f64::INFINITY),
            "power law sig(s)^rho: reaching time to the band within the exact bounds",
            "s",
        ),
    ] {
        let covered = matches!(rep.model, PredictionModel::FullPlant);
        let c = check(
            id,
            "Robustness on the full NSA joint (friction, hysteresis, inner loop, estimation, 10 % J and 50 % b mismatch)",
            "bounded D is rejected, convergence in finite time (Eq. (34))",
            format!("{what}; {}", trace_model_text(rep)),
            pred,
            meas,
            src,
            if covered {
                verdict_of(rep, &[kind])
            } else {
                Verdict::NoPrediction
            },
            covered.then_some(Verdict::HoldsAfterCorrection),
            if covered {
                violations_text(rep)
            } else {
                format!(
                    "no a-priori prediction, nothing to violate; measured: {} {units}",
                    num(meas)
                )
            },
        );
        checks.push(if covered {
            c.a_priori(meas / pred, units, None)
        } else {
            c.informational(units).own()
        });
    }
    checks.push(
        check(
            "eq24-34-trace-mapping",
            "The lumped perturbation D of the full plant is covered by the a-priori bound",
            "D: inertia/damping changes, elastic-element losses, external torque (Eq. (25))",
            format!(
                "crate::perturbation with the declared full-plant quantities; {}",
                trace_model_text(rep_sat)
            ),
            rep_sat.formula_d_max,
            rep_sat.checks.d_measured_max,
            src,
            match rep_sat.model {
                PredictionModel::FullPlant if rep_sat.checks.d_measured_max <= rep_sat.formula_d_max => Verdict::Holds,
                PredictionModel::FullPlant => Verdict::DoesNotHold,
                PredictionModel::NotCovered { .. } => Verdict::NoPrediction,
            },
            None,
            format!(
                "measured max |d_bar| on the controller's s = {:.3} rad/s^2; measured maxima (for comparison with the a-priori state bounds): |e_dot| {:.3} rad/s, |e_ddot| {:.3} rad/s^2, |tau_k - tau_k*| {:.3} N·m",
                rep_sat.checks.d_measured_max,
                rep_sat.measured.e_dot,
                rep_sat.measured.e_ddot,
                rep_sat.measured.torque_error
            ),
        )
        .informational("rad/s^2")
        .own(),
    );
}

/// The full-length run of `law` on the single-joint experiment.
fn full_run_spec(exp: &Experiment, law: &str) -> RunSpec {
    RunSpec {
        law: law.into(),
        reaching: None,
        offset: 0.0,
        duration: exp.file.duration,
        tsm: None,
    }
}

/// Step 9: experiment 1 (single joint, theta_exp = 0.5 sin(2t)) against our predictions and
/// the paper.
fn exp1_checks(ctx: &Ctx, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let Ctx { runner, exp, .. } = ctx;
    let full = |law: &str| full_run_spec(exp, law);
    let [a, b] = exp.file.steady_state_window;
    let tr_tsm = runner.run(exp, &full("tsm"))?;
    let tr_pd = runner.run(exp, &full("pd-cascade"))?;
    let (e_tsm, e_pd) = (window_max(&tr_tsm, a, b), window_max(&tr_pd, a, b));
    // A priori: the declared model of the joint (the reduced loop with the file's mismatch,
    // the inner loop's lag 2ζ/ω_n, the link friction and the spring-curve error), predicting
    // the steady-state error of the full joint: an estimate with a stated factor, not a bound.
    // The optimised TSM (alpha = 75, the deployed gains), where the file has it.
    let has_opt = exp
        .file
        .controllers
        .iter()
        .any(|c| c.name == "tsm-optimised");
    let tr_opt = if has_opt {
        Some(runner.run(exp, &full("tsm-optimised"))?)
    } else {
        None
    };
    let mut predicted_rows = vec![
        (
            "exp1-tsm-error-predicted",
            "tsm",
            e_tsm,
            tr_tsm.failure.clone(),
        ),
        (
            "exp1-pd-error-predicted",
            "pd-cascade",
            e_pd,
            tr_pd.failure.clone(),
        ),
    ];
    if let Some(t) = &tr_opt {
        predicted_rows.push((
            "exp1-tsm-optimised-error-predicted",
            "tsm-optimised",
            window_max(t, a, b),
            t.failure.clone(),
        ));
    }
    exp1_predicted_checks(ctx, predicted_rows, checks)?;
    exp1_variants_check(ctx, checks)?;
    exp1_paper_checks(ctx, &tr_tsm, &tr_pd, tr_opt.as_ref(), checks);
    Ok(())
}

/// Step 9a: each law's steady-state error against the declared model's prediction.
fn exp1_predicted_checks(
    ctx: &Ctx,
    rows: Vec<(&str, &str, f64, Option<String>)>,
    checks: &mut Vec<Check>,
) -> Result<(), VerifyError> {
    let Ctx { src, exp, .. } = ctx;
    let src = *src;
    let [a, b] = ctx.exp.file.steady_state_window;
    for (id, law, e_meas, fail) in rows {
        let fail = &fail;
        let (e_model, model_text) = crate::traces::declared_model_error(exp, law)?;
        let ratio = e_meas / e_model;
        checks.push(
            check(
                id,
                &format!("Single joint, theta_exp = 0.5 sin(2t): the steady-state error of '{law}' is what the declared model predicts"),
                "(not a paper claim: our prediction of the experiment before running it)",
                format!("max |e| over [{a}, {b}] s of the declared model ({model_text}); stated factor: measured within [1/3, 3] x predicted"),
                e_model,
                e_meas,
                src,
                if (1.0 / 3.0..=3.0).contains(&ratio) {
                    Verdict::Holds
                } else {
                    Verdict::DoesNotHold
                },
                Some(Verdict::Holds),
                format!(
                    "measured/predicted {ratio:.3}; the declared model omits hysteresis, encoder quantisation and velocity estimation; failure: {}",
                    failure_text(fail)
                ),
            )
            .a_priori(ratio, "rad", Some(1.0 / 3.0)),
        );
    }
    Ok(())
}

/// Step 9b: the full joint over gains and mismatch boxes, each predicted before it runs.
fn exp1_variants_check(ctx: &Ctx, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let Ctx {
        runner, src, exp, ..
    } = ctx;
    let src = *src;
    let full = |law: &str| full_run_spec(exp, law);
    let [a, b] = exp.file.steady_state_window;
    // The full joint for a subset of cases: the file's TSM with alpha in {20, 40, 75} and two
    // declared mismatch boxes, each predicted by the declared model before it runs.
    let p_file = match exp
        .law("tsm")
        .map_err(|e| VerifyError::Setup(format!("{e}")))?
    {
        nsa_control::OuterLaw::Tsm { params, .. } => params[0],
        _ => return Err(VerifyError::Setup("'tsm' is not a TSM law".into())),
    };
    let mut variant_rows = Vec::new();
    let mut worst = 0.0f64;
    let mut all_in = true;
    for alpha in [20.0, 40.0, 75.0] {
        for (jf, bf, kf) in [
            (
                exp.file.mismatch.link_inertia,
                exp.file.mismatch.link_damping,
                exp.file.mismatch.stiffness,
            ),
            (1.2, 0.8, 1.05),
        ] {
            let mut ev = exp.clone();
            ev.file.mismatch.link_inertia = jf;
            ev.file.mismatch.link_damping = bf;
            ev.file.mismatch.stiffness = kf;
            ev.actual = nsa_experiment::apply_mismatch(&ev.nominal, &ev.file.mismatch);
            let g = nsa_control::tsm::TsmParams { alpha, ..p_file };
            let (pred, _) = crate::traces::declared_model_error_with(&ev, "tsm", Some(g))?;
            let tv = runner.run(
                &ev,
                &RunSpec {
                    tsm: Some(g),
                    ..full("tsm")
                },
            )?;
            let meas = if tv.failure.is_some() {
                f64::INFINITY
            } else {
                window_max(&tv, a, b)
            };
            let q = meas / pred;
            worst = if q.is_nan() {
                f64::INFINITY
            } else {
                worst.max(q.max(1.0 / q))
            };
            all_in &= (1.0 / 3.0..=3.0).contains(&q);
            variant_rows.push(format!(
                "alpha {alpha}, J x{jf}, b x{bf}, spring x{kf}: measured {meas:.3e} rad / predicted {pred:.3e} rad = {q:.2}"
            ));
        }
    }
    checks.push(
        check(
            "exp1-variants-error-predicted",
            "The declared model predicts the full joint's steady-state error across gains and mismatch boxes (a subset of cases on the full NSA joint)",
            "(not a paper claim: our prediction of the full joint before running it)",
            "6 full-joint runs (TSM of the file with alpha in {20, 40, 75}, the file's mismatch and J x1.2, b x0.8, spring x1.05), each against the declared model's max |e| over the steady-state window; stated factor 3 either way".into(),
            3.0,
            worst,
            src,
            if all_in {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
            None,
            format!(
                "informational (verify --strict fails on it when it does not hold): worst factor {}; {}",
                num(worst),
                variant_rows.join("; ")
            ),
        )
        .informational("factor (max of ratio, 1/ratio)")
        .own(),
    );
    Ok(())
}

/// Step 9c: the paper's numbers for experiment 1 (informational).
fn exp1_paper_checks(
    ctx: &Ctx,
    tr_tsm: &JointTrace,
    tr_pd: &JointTrace,
    tr_opt: Option<&JointTrace>,
    checks: &mut Vec<Check>,
) {
    let Ctx { src, exp, .. } = ctx;
    let src = *src;
    let [a, b] = exp.file.steady_state_window;
    let (e_tsm, e_pd) = (window_max(tr_tsm, a, b), window_max(tr_pd, a, b));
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
        format!("informational (plant parameters assumed); failure: {}", failure_text(&tr_tsm.failure)),
    ).informational("rad"));
    checks.push(
        check(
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
            format!("informational; failure: {}", failure_text(&tr_pd.failure)),
        )
        .informational("rad"),
    );
    checks.push(
        check(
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
        )
        .informational("ratio"),
    );

    if let Some(tr_opt) = &tr_opt {
        let e_opt = window_max(tr_opt, a, b);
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
                "informational: TSM-optimised {e_opt:.3e} rad, PD {e_pd:.3e} rad; failure: {}",
                failure_text(&tr_opt.failure)
            ),
        ).informational("ratio"));
    }
}

/// Step 10: experiment 2 (3-DOF circle) against the paper (informational).
fn exp2_checks(ctx: &Ctx, checks: &mut Vec<Check>) -> Result<(), VerifyError> {
    let Ctx {
        opts, source, src, ..
    } = ctx;
    let source = *source;
    let src = *src;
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
            "informational; failures: tsm {}, pd {}",
            failure_text(&mt.failure),
            failure_text(&mp.failure)
        ),
    ).informational("ratio"));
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
            format!("informational; failure: {}", failure_text(&mo.failure)),
        ).informational("ratio"));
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
    ).informational("joints"));
    Ok(())
}
/// measured from `from` \[s\] (infinite if never).
fn full_plant_time_to(tr: &JointTrace, from: f64, frac: f64) -> f64 {
    let Some(&t0) = tr.t.first() else {
        return f64::INFINITY;
    };
    let Some(k0) = tr.t.iter().position(|t| *t - t0 >= from - 1e-12) else {
        return f64::INFINITY;
    };
    let lim = frac * tr.s[k0].abs();
    tr.s[k0..]
        .iter()
        .position(|s| s.abs() <= lim)
        .map_or(f64::INFINITY, |k| tr.t[k0 + k] - tr.t[k0])
}

fn failure_text(f: &Option<String>) -> String {
    f.clone().unwrap_or_else(|| "none".into())
}

fn violations_of(v: &[crate::reduced::Violation]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.iter()
            .map(|v| format!("{:?}: {}", v.check, v.detail))
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// In words: which prediction a trace report has.
fn trace_model_text(r: &TraceReport) -> String {
    match &r.model {
        PredictionModel::FullPlant => format!(
            "a-priori d'_max = {:.3} rad/s^2 for the declared full plant (terms: {})",
            r.checks.bound.d_max,
            r.checks
                .bound
                .terms
                .iter()
                .filter(|(_, v)| *v > 0.0)
                .map(|(n, v)| format!("{n} {v:.3}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        PredictionModel::NotCovered { reason } => format!(
            "no a-priori prediction for the full NSA joint: {reason}; measured max |d_bar| = {:.3} rad/s^2 (not a bound, nothing is predicted from it)",
            r.checks.d_measured_max
        ),
    }
}

/// Mean |s| over the last 0.5 s of a 4 s reduced-loop run with a constant disturbance `tau`
/// \[N·m\] (exact model, no reference), and the predicted equilibrium s*(β τ/J): at rest ė = 0,
/// so G = β and d' = −β τ/J exactly (module docs of `crate::perturbation`).
fn equilibrium(lp: &ReducedLoop, psi: ReachingLaw, tau: f64) -> Result<(f64, f64), VerifyError> {
    let c = ReducedCase {
        reaching: psi,
        e0: 0.0,
        dist_amplitude: tau,
        dist_freq_hz: 0.0,
        dist_phase: std::f64::consts::FRAC_PI_2,
        ..ReducedCase::nominal()
    };
    let p = c.tsm;
    let d = p.beta * tau / lp.inertia_nominal();
    let pred = match psi {
        ReachingLaw::Saturated => {
            SaturatedLaw::new(p.alpha_t, p.beta_t, p.delta)?.ultimate_bound(d)?
        }
        ReachingLaw::Power => PowerLaw::new(p.alpha_t, p.beta_t, p.rho)?.ultimate_bound(d)?,
    };
    let tr = lp.simulate(&c, 4.0)?;
    let tail = &tr.s[tr.s.len() - 500..];
    let meas = tail.iter().map(|s| s.abs()).sum::<f64>() / tail.len() as f64;
    Ok((pred, meas))
}

/// The controller's validation on parameter sets outside the theorem's conditions: (number
/// probed, number refused, the accepted ones).
fn validation_probe() -> (usize, usize, Vec<String>) {
    let base = ReducedCase::nominal().tsm;
    let mut bad = Vec::new();
    for rho in [1.0, 1.1, 1.2, 0.0] {
        bad.push((
            format!("rho = {rho}"),
            nsa_control::tsm::TsmParams { rho, ..base },
        ));
    }
    for gamma in [1.0, 2.0] {
        bad.push((
            format!("gamma = {gamma}"),
            nsa_control::tsm::TsmParams { gamma, ..base },
        ));
    }
    bad.push((
        "alpha = 0".into(),
        nsa_control::tsm::TsmParams { alpha: 0.0, ..base },
    ));
    bad.push((
        "beta = 0".into(),
        nsa_control::tsm::TsmParams { beta: 0.0, ..base },
    ));
    bad.push((
        "chi = 0".into(),
        nsa_control::tsm::TsmParams { chi: 0.0, ..base },
    ));
    bad.push((
        "alpha~ = -1".into(),
        nsa_control::tsm::TsmParams {
            alpha_t: -1.0,
            ..base
        },
    ));
    bad.push((
        "beta~ = 0".into(),
        nsa_control::tsm::TsmParams {
            beta_t: 0.0,
            ..base
        },
    ));
    bad.push((
        "delta = 0".into(),
        nsa_control::tsm::TsmParams { delta: 0.0, ..base },
    ));
    let accepts = |p: &nsa_control::tsm::TsmParams| {
        if crate::mutation::active(crate::mutation::Mutant::RhoUpTo1_2) {
            // Injected bug: the validation with rho allowed up to 1.2.
            let q = nsa_control::tsm::TsmParams {
                rho: if p.rho > 0.0 && p.rho <= 1.2 {
                    0.5
                } else {
                    p.rho
                },
                ..*p
            };
            return q.validate("probe").is_ok();
        }
        p.validate("probe").is_ok()
    };
    let accepted: Vec<String> = bad
        .iter()
        .filter(|(_, p)| accepts(p))
        .map(|(n, _)| n.clone())
        .collect();
    (bad.len(), bad.len() - accepted.len(), accepted)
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

/// A number in the claims tables (claims.md and the reproduce report, which calls this one):
/// 4 decimals from 1e-3 to 1e4 (and 0), else 4 significant digits in exponent form, "never"
/// for an infinite time, "–" for no value.
///
/// ```
/// use nsa_verification::claims::num;
/// assert_eq!(num(f64::NAN), "–");
/// assert_eq!(num(f64::INFINITY), "never");
/// assert_eq!(num(0.5), "0.5000");
/// assert_eq!(num(2.5e-5), "2.500e-5");
/// ```
pub fn num(x: f64) -> String {
    if x.is_nan() {
        "–".into()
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
        "Reduced-loop cases: {} ({} covered by the a-priori analysis, {} with a violation). Checks failing their expectation: {}.\n",
        r.cases,
        r.cases - r.property.uncovered,
        r.violations,
        r.failed_checks
    );
    let _ = writeln!(
        o,
        "| id | claim | paper says | we computed | predicted | measured | units | basis | tightness | source | verdict | expected |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for c in &r.checks {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {}{} | {} | **{}**{} | {} |",
            c.id,
            esc(&c.claim),
            esc(&c.paper),
            esc(&c.computed),
            num(c.predicted),
            num(c.measured),
            esc(&c.units),
            c.basis.text(),
            num(c.tightness),
            c.min_tightness
                .map_or(String::new(), |f| format!(" (>= {})", num(f))),
            esc(&c.source),
            c.verdict.text(),
            if c.failed { " (UNEXPECTED)" } else { "" },
            c.expected.map_or("informational", |e| e.text()),
        );
    }
    let _ = writeln!(o, "\n## Measured/predicted over the generated cases\n");
    let _ = writeln!(
        o,
        "Counts per bin of the ratio (last bin: above 1, a violation); quantiles min / p10 / p50 / p90 / max.\n"
    );
    let _ = writeln!(
        o,
        "| ratio | [0,.1) | [.1,.2) | [.2,.3) | [.3,.4) | [.4,.5) | [.5,.6) | [.6,.7) | [.7,.8) | [.8,.9) | [.9,1] | >1 | quantiles |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for h in &r.property.histograms {
        let _ = writeln!(
            o,
            "| {} | {} | {} |",
            esc(&h.name),
            h.counts
                .iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(" | "),
            h.quantiles.map(num).join(" / ")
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

fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// JUnit XML: one testcase per check (classname = its basis). A check that failed its
/// expectation is a `<failure>`; with `strict`, so is any own prediction that does not hold;
/// a row without a prediction is `<skipped>`.
pub fn junit(r: &ClaimsReport, strict: bool) -> String {
    use std::fmt::Write;
    let fails = |c: &Check| c.failed || (strict && r.strict_failures.contains(&c.id));
    let failures = r.checks.iter().filter(|c| fails(c)).count();
    let skipped = r
        .checks
        .iter()
        .filter(|c| !fails(c) && c.verdict == Verdict::NoPrediction)
        .count();
    let mut o = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        o,
        "<testsuites><testsuite name=\"nsa-cosim verify\" tests=\"{}\" failures=\"{failures}\" errors=\"0\" skipped=\"{skipped}\">",
        r.checks.len()
    );
    for c in &r.checks {
        let _ = write!(
            o,
            "  <testcase classname=\"claims.{}\" name=\"{}\">",
            c.basis.text(),
            xml(&c.id)
        );
        let summary = format!(
            "verdict {}, expected {}; predicted {} {u}, measured {} {u}, tightness {}",
            c.verdict.text(),
            c.expected.map_or("informational", |e| e.text()),
            num(c.predicted),
            num(c.measured),
            num(c.tightness),
            u = c.units
        );
        if fails(c) {
            let _ = write!(
                o,
                "<failure message=\"{}\">{}</failure>",
                xml(&summary),
                xml(&c.detail)
            );
        } else if c.verdict == Verdict::NoPrediction {
            let _ = write!(o, "<skipped message=\"{}\"/>", xml(&summary));
        }
        let _ = writeln!(
            o,
            "<system-out>{}</system-out></testcase>",
            xml(&format!("{}: {}; {summary}", c.claim, c.computed))
        );
    }
    o.push_str("</testsuite></testsuites>\n");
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mutation::{self, Mutant};

    fn run(m: Mutant) -> ClaimsReport {
        let dir =
            std::env::temp_dir().join(format!("nsa-verify-mutant-{m:?}-{}", std::process::id()));
        let opts = VerifyOptions {
            cases: 40,
            seed: 5,
            threads: 2,
            models: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models"),
            fmus: None,
            scratch: dir.join("scratch"),
            robot: false,
            full_joint_cases: crate::full_joint::DEFAULT_CASES,
            progress: Default::default(),
        };
        mutation::set(m);
        let r = verify(&opts);
        mutation::set(Mutant::None);
        r.unwrap_or_else(|e| panic!("verify with {m:?}: {e}"))
    }

    fn failed(r: &ClaimsReport) -> Vec<&str> {
        r.checks
            .iter()
            .filter(|c| c.failed)
            .map(|c| c.id.as_str())
            .collect()
    }

    /// Without a mutant nothing fails; each injected bug of issue 10's list makes `verify`
    /// report the named failing checks (so `verify` would exit 1).
    #[test]
    fn the_unmutated_code_passes() {
        let r = run(Mutant::None);
        assert_eq!(failed(&r), Vec::<&str>::new(), "{}", markdown(&r));
    }

    fn caught(m: Mutant, ids: &[&str]) {
        let r = run(m);
        let f = failed(&r);
        assert!(r.failed_checks > 0, "{m:?} not caught");
        for id in ids {
            assert!(f.contains(id), "{m:?}: {id} did not fail; failing: {f:?}");
        }
    }

    fn row(id: &str, verdict: Verdict, expected: Option<Verdict>, own: bool) -> Check {
        let c = check(
            id,
            "a <claim> & more",
            "paper",
            "computed".into(),
            1.0,
            2.0,
            "src",
            verdict,
            expected,
            "detail".into(),
        );
        if own {
            c.informational("rad").own()
        } else {
            c.informational("rad")
        }
    }

    /// JUnit: one testcase per check, escaped; `strict` turns an own prediction that does not
    /// hold into a failure, and a row without a prediction is skipped.
    #[test]
    fn junit_has_one_testcase_per_check_and_strict_fails_own_predictions() {
        let checks = vec![
            row("own-fails", Verdict::DoesNotHold, None, true),
            row("paper-number", Verdict::DoesNotHold, None, false),
            row("not-predicted", Verdict::NoPrediction, None, true),
            row("holds", Verdict::Holds, Some(Verdict::Holds), false).a_priori(0.5, "s", None),
        ];
        let strict_failures = vec!["own-fails".to_string()];
        let r = ClaimsReport {
            checks,
            cases: 0,
            violations: 0,
            failed_checks: 0,
            strict_failures,
            property: Default::default(),
            trace_source: TraceSource::Monolithic,
            trace_reports: Vec::new(),
            notes: Vec::new(),
            traces: Vec::new(),
        };
        let plain = junit(&r, false);
        assert_eq!(plain.matches("<testcase ").count(), 4, "{plain}");
        assert_eq!(plain.matches("<failure ").count(), 0, "{plain}");
        assert_eq!(plain.matches("<skipped ").count(), 1, "{plain}");
        assert!(plain.contains("a &lt;claim&gt; &amp; more"), "{plain}");
        assert!(
            plain.contains("classname=\"claims.a-priori\" name=\"holds\""),
            "{plain}"
        );
        let strict = junit(&r, true);
        assert_eq!(strict.matches("<failure ").count(), 1, "{strict}");
        assert!(strict.contains("failures=\"1\""), "{strict}");
    }

    /// A stated factor makes a loose prediction fail even when it is not violated.
    #[test]
    fn a_prediction_looser_than_its_stated_factor_does_not_hold() {
        let c = row("t", Verdict::Holds, Some(Verdict::Holds), false);
        let c = Check {
            expected: Some(Verdict::Holds),
            ..c
        }
        .a_priori(0.5, "s", Some(0.9));
        assert_eq!(c.verdict, Verdict::DoesNotHold);
        assert!(c.failed);
        assert!(c.detail.contains("stated factor"), "{}", c.detail);
        let ok = row("t", Verdict::Holds, None, false);
        let ok = Check {
            expected: Some(Verdict::Holds),
            ..ok
        }
        .a_priori(0.95, "s", Some(0.9));
        assert_eq!(ok.verdict, Verdict::Holds);
        assert!(!ok.failed);
    }

    #[test]
    fn ultimate_bound_without_beta_is_caught() {
        caught(
            Mutant::UltimateBoundWithoutBeta,
            &["eq24-34-equilibrium-power"],
        );
    }

    #[test]
    fn saturated_bound_over_alpha_is_caught() {
        caught(
            Mutant::SaturatedBoundOverAlpha,
            &["eq24-34-equilibrium-sat", "eq24-34-equilibrium-sat-layer"],
        );
    }

    /// The declared box says the spring is 5 % soft; the plant's is twice as stiff. TSM's
    /// steady-state error barely moves on the single joint (1.05e-3 -> 1.39e-3 rad, within
    /// the factor 3 of its prediction); the PD's grows 50-fold, far outside its prediction.
    #[test]
    fn stiff_spring_is_caught() {
        caught(Mutant::StiffSpring, &["exp1-pd-error-predicted"]);
    }

    #[test]
    fn validation_allowing_rho_up_to_1_2_is_caught() {
        caught(Mutant::RhoUpTo1_2, &["tsm-validation"]);
    }

    #[test]
    fn flipped_alpha_s_is_caught() {
        caught(
            Mutant::FlippedAlphaS,
            &["eq15-corrected", "eq24-34-property"],
        );
    }

    #[test]
    fn reaching_time_five_percent_short_is_caught() {
        caught(Mutant::ReachingTimeShort, &["eq20-22-reaching"]);
    }
}
