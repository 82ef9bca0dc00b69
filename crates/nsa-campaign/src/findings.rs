//! The counts behind a campaign's findings in words, folded case by case: divergences, limit
//! cycles (with the median frequency per joint), saturation, chattering and the a-priori bound
//! per controller, the wins per half of every factor, and the limit cycles and divergences per
//! value of every listed factor. The in-memory results and the streamed Parquet partials go
//! through the same fold ([`tally`]), so the findings of a JSON merge and of a streaming merge
//! are the same words; the renderer (`nsa_report::campaign::findings`) turns them into text.
//!
//! Memory: a fixed number of counters per controller, joint, factor and listed value, and one
//! exact selection ([`nsa_verification::select`]) for the median limit-cycle frequencies:
//! nothing grows with the number of cases.

// Per-joint loops index several parallel lists by joint number.
#![allow(clippy::needless_range_loop)]

use crate::fold::{winner, Visit};
use crate::spec::{factor_index, Factor, FactorKind, FACTORS};
use crate::summary::exceeded;
use crate::{Campaign, CaseResult};

/// Saturation above this fraction of the window is a finding (the tuner's own limit).
pub const SATURATION_FINDING: f64 = 0.02;
/// Torque above the cut-off with an RMS above this fraction of τ_max is chattering.
pub const CHATTER_FINDING: f64 = 0.1;

/// The first divergence of a controller: case, time, failure text.
pub type Divergence = (usize, Option<f64>, Option<String>);

/// One joint's limit cycles under one controller.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CycleJoint {
    /// Cases whose limit cycle includes this joint.
    pub cases: usize,
    /// The median (the element of rank ⌊cases/2⌋ in ascending order) of their frequencies, in Hz.
    pub median_frequency_hz: f64,
    /// The sum of this joint's motor-saturation fractions over those cases (in case order).
    pub saturation_sum: f64,
}

/// What the findings say of one controller.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ControllerTally {
    /// Runs of this controller.
    pub runs: usize,
    /// Diverged runs and the first of them.
    pub diverged: usize,
    /// The first diverged run.
    pub first_divergence: Option<Divergence>,
    /// Runs with a limit cycle, of them with the first-sample fault, and the first case.
    pub limit_cycles: usize,
    /// Limit cycles with the first-sample fault.
    pub limit_cycles_with_fault: usize,
    /// The first case with a limit cycle.
    pub first_limit_cycle: Option<usize>,
    /// The largest limit-cycle amplitude over the joints of the cycling runs.
    pub largest_amplitude: f64,
    /// Per joint, its limit cycles.
    pub cycle_joints: Vec<CycleJoint>,
    /// Per joint: runs saturating the motor above [`SATURATION_FINDING`], and the worst fraction.
    pub saturated: Vec<(usize, f64)>,
    /// Per joint: runs chattering above [`CHATTER_FINDING`]·τ_max, and the worst RMS (N·m, or N on a prismatic joint).
    pub chattering: Vec<(usize, f64)>,
    /// Runs with an a-priori bound on |s|, and of them those that exceeded it.
    pub with_bound: usize,
    /// Runs that exceeded their a-priori bound.
    pub bound_exceeded: usize,
}

/// Wins of one controller on one factor: (factor, wins and cases in the lower half of its
/// values, wins and cases in the upper half).
pub type HalfWins = (&'static str, usize, usize, usize, usize);

/// Limit cycles or divergences per value of a listed factor, per controller: (value, bad runs,
/// runs).
pub type ByValue = Vec<(f64, usize, usize)>;

/// The counts behind the findings of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Tally {
    /// Cases.
    pub cases: usize,
    /// Per controller, in the spec's order.
    pub controllers: Vec<ControllerTally>,
    /// Per controller: cases with its lowest score.
    pub wins: Vec<usize>,
    /// Per controller: the factor whose halves differ most in its share of wins.
    pub wins_depend_most_on: Vec<Option<HalfWins>>,
    /// Per listed factor (with at least two distinct values): its name, kind and per controller
    /// the counts per value.
    pub listed: Vec<(&'static str, FactorKind, Vec<ByValue>)>,
}

/// The factors whose halves the wins are split by: (name, index, midpoint) of every range factor
/// and every listed one with distinct values, in [`FACTORS`] order.
fn halves(c: &Campaign) -> Vec<(&'static str, usize, f64)> {
    FACTORS
        .iter()
        .enumerate()
        .filter_map(|(k, fi)| {
            let (lo, hi) = match c.spec.factors.get(fi.name) {
                Some(Factor::Range([lo, hi])) => (*lo, *hi),
                Some(Factor::Values(v)) => (
                    v.iter().copied().fold(f64::INFINITY, f64::min),
                    v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                ),
                _ => return None,
            };
            (lo < hi).then_some((fi.name, k, 0.5 * (lo + hi)))
        })
        .collect()
}

/// The listed factors with two or more distinct values: (name, index, kind, sorted values).
fn listed(c: &Campaign) -> Vec<(&'static str, usize, FactorKind, Vec<f64>)> {
    FACTORS
        .iter()
        .enumerate()
        .filter_map(|(k, fi)| {
            let Some(Factor::Values(vals)) = c.spec.factors.get(fi.name) else {
                return None;
            };
            let mut d = vals.clone();
            d.sort_by(|a, b| a.total_cmp(b));
            d.dedup();
            (d.len() >= 2).then_some((fi.name, k, fi.kind, d))
        })
        .collect()
}

/// The motors' torque limits of the campaign's plant, per joint.
pub fn torque_limits(c: &Campaign) -> Vec<f64> {
    match &c.base.nominal {
        nsa_plant::PlantParams::SingleJoint(s) => vec![s.joint.motor.torque_limit],
        nsa_plant::PlantParams::Robot3dof(r) => vec![
            r.joint1.motor.torque_limit,
            r.joint2.motor.torque_limit,
            r.joint3.motor.torque_limit,
        ],
    }
}

/// Adds one run of controller `k` to its tally (everything except the median frequencies).
fn add_run(t: &mut ControllerTally, r: &CaseResult, fault: bool, limits: &[f64]) {
    let m = &r.metrics;
    let n = limits.len();
    t.runs += 1;
    if m.diverged {
        t.diverged += 1;
        if t.first_divergence.is_none() {
            t.first_divergence = Some((r.case, m.diverged_at, m.failure.clone()));
        }
    }
    if m.limit_cycle {
        t.limit_cycles += 1;
        t.limit_cycles_with_fault += usize::from(fault);
        t.first_limit_cycle.get_or_insert(r.case);
        t.largest_amplitude = m
            .limit_cycle_amplitude
            .iter()
            .copied()
            .fold(t.largest_amplitude, f64::max);
        for j in 0..n {
            if m.limit_cycle_joints[j] {
                t.cycle_joints[j].cases += 1;
                t.cycle_joints[j].saturation_sum += m.saturation_fraction[j];
            }
        }
    }
    for j in 0..n {
        let sat = m.saturation_fraction[j];
        t.saturated[j].0 += usize::from(sat > SATURATION_FINDING);
        t.saturated[j].1 = t.saturated[j].1.max(sat);
        let hf = m.torque_hf_rms[j];
        t.chattering[j].0 += usize::from(hf > CHATTER_FINDING * limits[j]);
        t.chattering[j].1 = t.chattering[j].1.max(hf);
    }
    if r.predicted_s_bound.is_some() {
        t.with_bound += 1;
        t.bound_exceeded += usize::from(exceeded(r));
    }
}

/// The counts behind the findings of the campaign whose cases `pass(visit)` streams, every case
/// once per call, in case order, each with its runs in the spec's controller order (two calls:
/// the counts, then the median frequencies). An error of `pass` is returned as it is.
pub fn tally(
    c: &Campaign,
    pass: &mut dyn FnMut(Visit<'_>) -> Result<(), String>,
) -> Result<Tally, String> {
    let (nc, limits) = (c.laws.len(), torque_limits(c));
    let n = limits.len();
    let fault = factor_index("first_sample_fault").expect("a factor");
    let (hv, ls) = (halves(c), listed(c));
    let empty = ControllerTally {
        cycle_joints: vec![CycleJoint::default(); n],
        saturated: vec![(0, 0.0); n],
        chattering: vec![(0, 0.0); n],
        ..ControllerTally::default()
    };
    let mut ctl = vec![empty; nc];
    let mut wins = vec![0usize; nc];
    // Per controller and half-factor: (wins low, cases low, wins high, cases high).
    let mut half_wins = vec![vec![[0usize; 4]; hv.len()]; nc];
    let mut by_value: Vec<Vec<ByValue>> = ls
        .iter()
        .map(|(_, _, _, d)| vec![d.iter().map(|v| (*v, 0, 0)).collect(); nc])
        .collect();
    let mut cases = 0usize;
    pass(&mut |x, runs| {
        cases += 1;
        for (k, r) in runs.iter().enumerate() {
            add_run(&mut ctl[k], r, x[fault] != 0.0, &limits);
        }
        let w = winner(runs);
        if let Some(k) = w {
            wins[k] += 1;
        }
        for k in 0..nc {
            for (q, (_, f, mid)) in half_wins[k].iter_mut().zip(&hv) {
                let won = usize::from(w == Some(k));
                let i = if x[*f] < *mid { 0 } else { 2 };
                q[i] += won;
                q[i + 1] += 1;
            }
        }
        for (bv, (_, f, _, _)) in by_value.iter_mut().zip(&ls) {
            for (k, r) in runs.iter().enumerate() {
                let bad = r.metrics.limit_cycle || r.metrics.diverged;
                if let Some(e) = bv[k].iter_mut().find(|e| e.0 == x[*f]) {
                    e.1 += usize::from(bad);
                    e.2 += 1;
                }
            }
        }
    })?;
    median_frequencies(&mut ctl, n, pass)?;
    let wins_depend_most_on = (0..nc)
        .map(|k| {
            let mut best: Option<(f64, HalfWins)> = None;
            for ((name, _, _), [wl, nl, wh, nh]) in hv.iter().zip(&half_wins[k]) {
                if *nl == 0 || *nh == 0 {
                    continue;
                }
                let d = (*wh as f64 / *nh as f64 - *wl as f64 / *nl as f64).abs();
                if best.as_ref().is_none_or(|b| d > b.0) {
                    best = Some((d, (name, *wl, *nl, *wh, *nh)));
                }
            }
            best.map(|b| b.1)
        })
        .collect();
    Ok(Tally {
        cases,
        controllers: ctl,
        wins,
        wins_depend_most_on,
        listed: ls
            .iter()
            .zip(by_value)
            .map(|((name, _, kind, _), bv)| (*name, *kind, bv))
            .collect(),
    })
}

/// The median limit-cycle frequency of every (controller, joint) with cycles: the order
/// statistic of rank ⌊count/2⌋, selected exactly over one more pass per selection round.
fn median_frequencies(
    ctl: &mut [ControllerTally],
    n: usize,
    pass: &mut dyn FnMut(Visit<'_>) -> Result<(), String>,
) -> Result<(), String> {
    let counts: Vec<usize> = ctl
        .iter()
        .flat_map(|t| t.cycle_joints.iter().map(|j| j.cases))
        .collect();
    let ranks: Vec<Vec<usize>> = counts
        .iter()
        .map(|&len| if len == 0 { vec![] } else { vec![len / 2] })
        .collect();
    if counts.iter().all(|&c| c == 0) {
        return Ok(());
    }
    let stats = nsa_verification::select::order_statistics::<String>(&counts, &ranks, |feed| {
        pass(&mut |_, runs| {
            for (k, r) in runs.iter().enumerate() {
                let m = &r.metrics;
                if m.limit_cycle {
                    for j in 0..n {
                        if m.limit_cycle_joints[j] {
                            feed(k * n + j, m.limit_cycle_frequency_hz[j]);
                        }
                    }
                }
            }
        })
    })?;
    for (k, t) in ctl.iter_mut().enumerate() {
        for (j, cj) in t.cycle_joints.iter_mut().enumerate() {
            if let Some(v) = stats[k * n + j].first() {
                cj.median_frequency_hz = *v;
            }
        }
    }
    Ok(())
}

/// [`tally`] over results in memory (case-major, the controllers of a case in the spec's order,
/// as `Campaign::run` and the JSON merge give them).
pub fn tally_results(c: &Campaign, results: &[CaseResult]) -> Result<Tally, String> {
    let nc = c.laws.len();
    tally(c, &mut |visit| {
        for runs in results.chunks(nc) {
            visit(&c.cases[runs[0].case].values, runs);
        }
        Ok(())
    })
}
