//! The deployed single-joint rows: the declared box of each shipped TSM law, the analysis that
//! decides it (certified with the band it proves, refuted with a confirmed counterexample, or
//! undecided with the reason), and the two-sided comparison with the real plant.
//!
//! # The declared box (both rows)
//! * J_l: the experiment's (nominal × 1.10) ± 10 %; b_l: the experiment's (nominal × 1.5)
//!   ± 50 %; the experiment's stiffness (× 0.95), motor inertia (× 1.05), friction, hysteresis
//!   and encoders (resolution, noise σ) as they are;
//! * encoder noise: any sequence with |w| ≤ 8.572 σ per reading ([`crate::deployed::plant::NOISE_SIGMAS`],
//!   the bound of the plant's own generator), on top of the quantisation;
//! * D = 0.01 N m: any external torque held per sample with |τ_ext| ≤ D. The same D as the
//!   reduced-loop certificates (`certify::standard_boxes`), so the rows speak of the same
//!   disturbance; it is a third of the link bearing's breakaway friction (0.03 N m) and a tenth
//!   of the peak inertial torque of the reference, J_l A ω² = 0.11 N m (cable drag, a light
//!   touch on the link);
//! * start: the experiment's (at rest at θ_exp(0), controller fresh), horizon 12 s, the band
//!   claimed on the steady window [2, 12] s.

use std::time::Instant;

use serde::Serialize;

use nsa_experiment::Experiment;

use crate::certify::interval::Interval;
use crate::deployed::gain::{count_gain, nominal_state, CountGain};
use crate::deployed::parallel_map;
use crate::deployed::reach::{reach, BoxSpec, End, InputModel, LimitsMet, Options, Reach, Share};
use crate::deployed::reduce::Basis;
use crate::deployed::refute::{corner_cases, prove, simulate_all, Case, Outcome, Proof, Wave};
use crate::deployed::single_joint::SingleJoint;
use crate::deployed::theory::{self, BandExit, Promise};
use crate::error::VerifyError;

/// D of the single-joint rows \[N m\] (see the module docs).
pub const DISTURBANCE: f64 = 0.01;

/// Most sub-boxes one analysis may split its box into.
pub const MAX_SUB_BOXES: usize = 4096;

/// One row of the deployed loop.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// `deployed-single-joint-<law>`.
    pub name: String,
    /// The controller of models/single-joint-sine.toml.
    pub law: String,
    /// Relative half-widths of J_l and b_l around the experiment's values.
    pub inertia_rel: f64,
    pub damping_rel: f64,
    /// D \[N m\].
    pub disturbance: f64,
    /// The certified band may be at most this many times the simulated worst case (declared
    /// before the run).
    pub stated_factor: f64,
    /// Sub-boxes per axis (J_l, b_l).
    pub splits: [usize; 2],
}

/// The two single-joint rows.
pub fn single_joint_rows() -> Vec<Row> {
    ["tsm", "tsm-optimised"]
        .into_iter()
        .map(|law| Row {
            name: format!("deployed-single-joint-{law}"),
            law: law.to_string(),
            inertia_rel: 0.10,
            damping_rel: 0.50,
            disturbance: DISTURBANCE,
            stated_factor: 10.0,
            splits: [1, 1],
        })
        .collect()
}

/// How the analysis runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Settings {
    /// Worker threads (sub-boxes and simulations; results do not depend on it).
    pub threads: usize,
    /// The reachability settings tried in turn until one completes.
    pub attempts: Vec<Options>,
    /// Encoder noise seeds of the simulated sample.
    pub seeds: Vec<u64>,
    /// Half periods (samples) of the ±D square waves of the simulated sample (besides ±D
    /// constant).
    pub half_periods: Vec<usize>,
}

impl Default for Settings {
    fn default() -> Self {
        let o = Options::default();
        Settings {
            threads: 1,
            attempts: vec![
                Options { keep: 60, ..o },
                Options { keep: 200, ..o },
                Options {
                    keep: 60,
                    basis: Basis::Raw,
                    ..o
                },
                Options {
                    keep: 200,
                    basis: Basis::Raw,
                    ..o
                },
            ],
            seeds: vec![1, 2, 3],
            half_periods: vec![1, 5, 50, 500],
        }
    }
}

/// One reachability attempt over all sub-boxes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Attempt {
    pub options: Options,
    /// Completed if every sub-box did; else the first stop (by sub-box order).
    pub end: End,
    /// max over sub-boxes of the steady-window and transient bounds on |e| \[rad\] (over the
    /// samples enclosed).
    pub band: f64,
    pub transient: f64,
    /// Samples enclosed (the fewest of the sub-boxes).
    pub samples: usize,
    /// The limits, over all sub-boxes.
    pub limits: LimitsMet,
    /// The sites of the width of e where the first stopped sub-box stopped (or where the
    /// widest one is widest).
    pub widest: Vec<Share>,
    /// Symbols created in all, the most terms a state form held.
    pub symbols: u64,
    pub max_terms: usize,
    /// Wall time \[s\] (not part of the result proper).
    #[serde(skip)]
    pub seconds: f64,
}

/// What the real plant did over the box.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Simulated {
    pub cases: usize,
    /// The case with the largest |e| in the window.
    pub worst: Outcome,
    /// Cases that diverged or failed.
    pub failed: Vec<Outcome>,
    /// Cases with the torque limit, the inner clamp met in the window.
    pub saturated_cases: usize,
    pub clamped_cases: usize,
}

/// The row's verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "verdict")]
pub enum Verdict {
    /// |e(t_k)| ≤ band on the window for the whole box; factor = band / simulated worst.
    Certified {
        band: f64,
        transient: f64,
        factor: f64,
        within_stated_factor: bool,
    },
    /// A case of the box that diverges, confirmed by the real plant and proved by the point run.
    Refuted {
        case: Box<Outcome>,
        proof: Box<Proof>,
    },
    /// The theory's promise for the row's gains (the reduced-loop band, [`theory`]) broken
    /// by the deployed loop: an exit from the band proved with point enclosures at a point of
    /// the box and confirmed by the real plant.
    TheoryRefuted {
        promise: Box<Promise>,
        exit: Box<BandExit>,
    },
    /// Neither (the reason says what binds and what was tried).
    Undecided { reason: String },
}

/// The declared box, as numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Declared {
    pub inertia: Interval,
    pub damping: Interval,
    /// W \[counts\], σ \[counts\].
    pub noise_bound: f64,
    pub noise_sigma: f64,
    pub disturbance: f64,
    pub window: [f64; 2],
}

/// A diagnostic reachability run from the nominal run's state at the window's start, taken as
/// a point (not a claim about the box: it says whether the enclosure could hold in the steady
/// state at all, and with which inputs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Probe {
    /// The inputs and parameters of the probe.
    pub what: String,
    pub from_s: f64,
    pub end: End,
    /// Samples enclosed from `from_s`, and the largest |e| bound over them \[rad\].
    pub samples: usize,
    pub e_bound: f64,
    pub widest: Vec<Share>,
}

/// The result of one row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowResult {
    pub row: Row,
    pub declared: Declared,
    pub verdict: Verdict,
    pub attempts: Vec<Attempt>,
    /// Where the enclosure fails from the steady state (diagnostics).
    pub probes: Vec<Probe>,
    pub simulated: Simulated,
    /// The controller's torque change per encoder count at the nominal run's state at the
    /// window's start.
    pub count_gain: CountGain,
    /// Sub-boxes per attempt.
    pub sub_boxes: usize,
    #[serde(skip)]
    pub seconds: f64,
}

/// Decide one row on the experiment (models/single-joint-sine.toml).
pub fn analyse(exp: &Experiment, row: &Row, s: &Settings) -> Result<RowResult, VerifyError> {
    let started = Instant::now();
    let law = exp
        .law(&row.law)
        .map_err(|e| VerifyError::Setup(format!("{}: {e}", row.name)))?;
    let lp = SingleJoint::new(exp, &law)?;
    let rel = |x: f64, r: f64| {
        Interval::new(x * (1.0 - r), x * (1.0 + r))
            .ok_or_else(|| VerifyError::Case(format!("{}: bad relative width {r}", row.name)))
    };
    let valid = row.inertia_rel >= 0.0
        && row.inertia_rel < 1.0
        && row.damping_rel >= 0.0
        && row.disturbance >= 0.0
        && row.disturbance.is_finite();
    if !valid {
        return Err(VerifyError::Case(format!(
            "{}: the box needs 0 <= inertia_rel < 1, damping_rel >= 0, D >= 0",
            row.name
        )));
    }
    let declared = Declared {
        inertia: rel(lp.inertia, row.inertia_rel)?,
        damping: rel(lp.link_damping, row.damping_rel)?,
        noise_bound: lp.noise_bound(),
        noise_sigma: lp.joint.encoder.noise_counts,
        disturbance: row.disturbance,
        window: lp.window,
    };
    let boxes = sub_boxes(&declared, row)?;
    let mut attempts = Vec::new();
    let mut certified = None;
    for opt in &s.attempts {
        let t = Instant::now();
        let runs = parallel_map(&boxes, s.threads, |b| reach(&lp, b, opt))?;
        let a = merge(opt, &runs, t.elapsed().as_secs_f64());
        let done = a.end == End::Completed;
        if done {
            certified = Some((a.band, a.transient));
        }
        attempts.push(a);
        if done {
            break;
        }
    }
    let simulated = simulate_box(exp, &law, &declared, row, s)?;
    let k0 = lp.reference_index(lp.window[0]);
    let (st, w) = nominal_state(&lp, k0)?;
    let count_gain = count_gain(&lp, k0, &st, w)?;
    let probes = if certified.is_none() {
        probe(&lp, &declared, &s.attempts[0], k0, &st, s.threads)?
    } else {
        Vec::new()
    };
    let verdict = match certified {
        Some((band, transient)) => {
            if simulated.worst.band > band {
                return Err(VerifyError::Setup(format!(
                    "{}: unsound: the real plant reaches |e| = {:e} above the certified band {band:e}",
                    row.name, simulated.worst.band
                )));
            }
            let factor = band / simulated.worst.band;
            Verdict::Certified {
                band,
                transient,
                factor,
                within_stated_factor: factor <= row.stated_factor,
            }
        }
        None => match refutation(exp, &law, &simulated, &s.attempts[0])? {
            Some((case, proof)) => Verdict::Refuted {
                case: Box::new(case),
                proof: Box::new(proof),
            },
            None => {
                let promise = theory::promise(exp, &law)?;
                let exit = theory::band_exit(
                    exp,
                    &law,
                    &promise,
                    (declared.inertia, declared.damping, declared.disturbance),
                    theory::KEEP,
                )?;
                match exit {
                    Some(x) if x.proved => Verdict::TheoryRefuted {
                        promise: Box::new(promise),
                        exit: Box::new(x),
                    },
                    x => Verdict::Undecided {
                        reason: format!(
                            "{}; the theory's band |s| <= {:.4e} rad/s ({}): {}",
                            undecided_reason(&attempts, &probes, &simulated, &count_gain),
                            promise.band,
                            promise.certificate,
                            x.map_or("the boxes do not meet".to_string(), |x| {
                                x.stopped.unwrap_or_else(|| "no proved exit".into())
                            })
                        ),
                    },
                }
            }
        },
    };
    Ok(RowResult {
        row: row.clone(),
        declared,
        verdict,
        attempts,
        probes,
        simulated,
        count_gain,
        sub_boxes: boxes.len(),
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// Samples a probe runs at most (2 s at 1 kHz).
pub const PROBE_SAMPLES: usize = 2000;

fn probe(
    lp: &SingleJoint,
    d: &Declared,
    opt: &Options,
    k0: usize,
    st: &crate::deployed::single_joint::State<f64>,
    threads: usize,
) -> Result<Vec<Probe>, VerifyError> {
    let point = |x: f64| Interval::point(x);
    let base = BoxSpec {
        inertia: d.inertia,
        damping: d.damping,
        inputs: InputModel::Bounded {
            noise: d.noise_bound,
            disturbance: d.disturbance,
        },
        offset: point(0.0),
        fault: false,
    };
    let cases = [
        ("the declared box and inputs", base),
        (
            "the declared parameters, no noise, no disturbance (quantisation only)",
            BoxSpec {
                inputs: InputModel::Bounded {
                    noise: 0.0,
                    disturbance: 0.0,
                },
                ..base
            },
        ),
        (
            "a point: the experiment's parameters and its own noise (rounding only)",
            BoxSpec {
                inertia: point(lp.inertia),
                damping: point(lp.link_damping),
                inputs: InputModel::Point {
                    wave: Wave::Constant { value: 0.0 },
                },
                ..base
            },
        ),
    ];
    let opt = Options {
        max_samples: k0 + PROBE_SAMPLES,
        ..*opt
    };
    let (t0, _) = lp.reference_at(k0)?;
    parallel_map(&cases, threads, |(what, b)| {
        let r = crate::deployed::reach::reach_from(lp, b, &opt, Some((k0, st)))?;
        Ok(Probe {
            what: what.to_string(),
            from_s: t0,
            end: r.end,
            samples: r.samples,
            e_bound: r.e.iter().map(|i| i.mag()).fold(0.0, f64::max),
            widest: r.widest.into_iter().take(4).collect(),
        })
    })
}

/// The declared box split into splits[0] × splits[1] sub-boxes (J_l, b_l).
fn sub_boxes(d: &Declared, row: &Row) -> Result<Vec<BoxSpec>, VerifyError> {
    let [nj, nb] = row.splits;
    if nj == 0 || nb == 0 || nj.saturating_mul(nb) > MAX_SUB_BOXES {
        return Err(VerifyError::Case(format!(
            "{}: splits {nj} x {nb}: between 1 and {MAX_SUB_BOXES} sub-boxes",
            row.name
        )));
    }
    let part = |i: Interval, n: usize, k: usize| Interval {
        lo: if k == 0 {
            i.lo
        } else {
            i.lo + (i.hi - i.lo) * k as f64 / n as f64
        },
        hi: if k + 1 == n {
            i.hi
        } else {
            i.lo + (i.hi - i.lo) * (k + 1) as f64 / n as f64
        },
    };
    let mut v = Vec::with_capacity(nj * nb);
    for a in 0..nj {
        for b in 0..nb {
            v.push(BoxSpec {
                inertia: part(d.inertia, nj, a),
                damping: part(d.damping, nb, b),
                inputs: InputModel::Bounded {
                    noise: d.noise_bound,
                    disturbance: d.disturbance,
                },
                offset: Interval::point(0.0),
                fault: false,
            });
        }
    }
    // Adjacent sub-boxes share their edges exactly (the same f64 is computed for both), so
    // the union is the declared box.
    Ok(v)
}

fn merge(opt: &Options, runs: &[Reach], seconds: f64) -> Attempt {
    let mut a = Attempt {
        options: *opt,
        end: End::Completed,
        band: 0.0,
        transient: 0.0,
        samples: usize::MAX,
        limits: LimitsMet::default(),
        widest: Vec::new(),
        symbols: 0,
        max_terms: 0,
        seconds,
    };
    for r in runs {
        if a.end == End::Completed && r.end != End::Completed {
            a.end = r.end.clone();
            a.widest = r.widest.clone();
        }
        a.band = a.band.max(r.band);
        a.transient = a.transient.max(r.transient);
        a.samples = a.samples.min(r.samples);
        a.limits.merge(&r.limits);
        a.symbols += u64::from(r.symbols);
        a.max_terms = a.max_terms.max(r.max_terms);
    }
    if a.end == End::Completed {
        if let Some(r) = runs.iter().max_by(|x, y| x.band.total_cmp(&y.band)) {
            a.widest = r.widest.clone();
        }
    }
    if runs.is_empty() {
        a.samples = 0;
    }
    a
}

fn simulate_box(
    exp: &Experiment,
    law: &nsa_control::OuterLaw,
    d: &Declared,
    row: &Row,
    s: &Settings,
) -> Result<Simulated, VerifyError> {
    let dd = row.disturbance;
    let mut waves = vec![Wave::Constant { value: dd }, Wave::Constant { value: -dd }];
    waves.extend(s.half_periods.iter().map(|&h| Wave::Square {
        amplitude: dd,
        half_period: h,
    }));
    let mut cases = corner_cases(d.inertia, d.damping, &s.seeds, &waves, 0.0, false);
    cases.push(Case {
        inertia: d.inertia.mid(),
        damping: d.damping.mid(),
        seed: 1,
        disturbance: Wave::Constant { value: 0.0 },
        offset: 0.0,
        fault: false,
    });
    let out = simulate_all(exp, law, &cases, s.threads)?;
    let worst = out
        .iter()
        .max_by(|a, b| a.band.total_cmp(&b.band))
        .cloned()
        .ok_or_else(|| VerifyError::Case("no simulated case".into()))?;
    Ok(Simulated {
        cases: out.len(),
        saturated_cases: out.iter().filter(|o| o.saturated > 0).count(),
        clamped_cases: out.iter().filter(|o| o.clamped > 0).count(),
        failed: out
            .iter()
            .filter(|o| o.failure.is_some())
            .cloned()
            .collect(),
        worst,
    })
}

/// A failed simulated case whose violation the point run proves.
fn refutation(
    exp: &Experiment,
    law: &nsa_control::OuterLaw,
    sim: &Simulated,
    opt: &Options,
) -> Result<Option<(Outcome, Proof)>, VerifyError> {
    for o in &sim.failed {
        // The run stopped at k_last with |e| > abort_error (or a non-finite state): prove
        // |e(t_k)| > abort_error there.
        let p = prove(exp, law, &o.case, o.k_last, exp.file.abort_error, opt)?;
        if p.proved {
            return Ok(Some((o.clone(), p)));
        }
    }
    Ok(None)
}

fn undecided_reason(
    attempts: &[Attempt],
    probes: &[Probe],
    sim: &Simulated,
    g: &CountGain,
) -> String {
    let stops: Vec<String> = attempts
        .iter()
        .map(|a| {
            let at = match &a.end {
                End::Stopped { t, .. } => format!("{t:.3} s"),
                End::Completed => "the end".into(),
            };
            format!(
                "keep {} {:?}: stopped at {at}",
                a.options.keep, a.options.basis
            )
        })
        .collect();
    let first = attempts.first();
    let why = first
        .and_then(|a| match &a.end {
            End::Stopped { reason, .. } => Some(reason.clone()),
            End::Completed => None,
        })
        .unwrap_or_default();
    let limit = first
        .and_then(|a| a.limits.saturation_transient.first_s)
        .map(|t| format!("; the torque limit is reachable from t = {t:.3} s"))
        .unwrap_or_default();
    let clamp = first
        .and_then(|a| a.limits.clamp_transient.first_s)
        .map(|t| format!(", the inner clamp from t = {t:.3} s"))
        .unwrap_or_default();
    let sites: Vec<String> = first
        .map(|a| {
            a.widest
                .iter()
                .take(3)
                .map(|s| format!("{} {:.1e} rad", s.site, s.width))
                .collect()
        })
        .unwrap_or_default();
    let probed: Vec<String> = probes
        .iter()
        .map(|p| {
            let end = match &p.end {
                End::Stopped { t, .. } => format!("stops at {t:.3} s"),
                End::Completed => "holds".into(),
            };
            format!("{}: {end}", p.what)
        })
        .collect();
    format!(
        "no enclosure reached the window: {} (first: {why}{limit}{clamp}; the width of e \
         there: {}); from the nominal state at the window's start as a point, {}; one \
         link-encoder count moves tau_m by [{:.3}, {:.3}] N m ({:.0} % of tau_max) at t = {} s, \
         so reading errors within the declared bound shake the motor to its limits; the real \
         plant over {} cases of the box stays at |e| <= {:.3e} rad in the window ({} cases \
         saturate) and never diverges: no counterexample",
        stops.join(", "),
        sites.join(", "),
        probed.join("; "),
        g.link.lo,
        g.link.hi,
        100.0 * g.link.mag() / g.torque_limit,
        g.t,
        sim.cases,
        sim.worst.band,
        sim.saturated_cases,
    )
}
