//! The summary of a campaign streamed case by case, in memory that does not grow with the
//! cases: [`streamed`] gives [`crate::summary::summary`], [`crate::summary::wins`] and
//! [`crate::summary::influence`] bit for bit from passes over the results in case order (the merge of
//! Parquet partials streams them from the files, a few thousand rows at a time).
//!
//! Pass 1 counts (runs, divergences, limit cycles, bounds exceeded, wins per controller and per
//! half of each range factor), sums the factors and the worse-of log score for the influence
//! and counts the values of every quantile column; pass 2 adds the centred products of the
//! influence in the same order as [`crate::summary::influence`]; then the quantiles' order statistics
//! are selected exactly ([`nsa_verification::select`], typically three more passes), and each
//! quantile is interpolated from them as [`crate::summary::quantile`] does.

use serde_json::{json, Map, Value};

use crate::spec::{Factor, FACTORS};
use crate::summary::{exceeded, metric_row, quantiles_json, score, score_name, METRICS};
use crate::{Campaign, CaseResult};

/// One case as it streams: every factor's value and its runs (one per controller, in the
/// spec's order).
pub type Visit<'a> = &'a mut dyn FnMut(&[f64; FACTORS.len()], &[CaseResult]);

/// The summary, wins and influence of a streamed campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Streamed {
    /// [`crate::summary::summary`].
    pub summary: Value,
    /// [`crate::summary::wins`].
    pub wins: Value,
    /// [`crate::summary::influence`].
    pub influence: Vec<(&'static str, f64)>,
}

/// Win counts: per controller, then ties (or nobody finished).
type Counts = Vec<usize>;

/// The factors the influence ranks: (name, index) of each varied one, in [`FACTORS`] order.
fn varied(c: &Campaign) -> Vec<(&'static str, usize)> {
    FACTORS
        .iter()
        .enumerate()
        .filter(|(_, f)| match c.spec.factors.get(f.name) {
            Some(Factor::Range(_)) => true,
            Some(Factor::Values(v)) => v.iter().any(|x| *x != v[0]),
            _ => false,
        })
        .map(|(k, f)| (f.name, k))
        .collect()
}

/// The range factors: (name, index, midpoint).
fn ranges(c: &Campaign) -> Vec<(&'static str, usize, f64)> {
    FACTORS
        .iter()
        .enumerate()
        .filter_map(|(k, f)| match c.spec.factors.get(f.name) {
            Some(Factor::Range([lo, hi])) => Some((f.name, k, 0.5 * (lo + hi))),
            _ => None,
        })
        .collect()
}

/// The worse-of log score of a case (NaN when no finite positive score).
fn worst(runs: &[CaseResult]) -> f64 {
    let s = runs.iter().map(score).fold(f64::NEG_INFINITY, f64::max);
    if s.is_finite() && s > 0.0 {
        s.log10()
    } else {
        f64::NAN
    }
}

/// The winner of a case's runs (as [`crate::summary::winners`]): `None` for a tie or when no
/// run has a finite score.
pub(crate) fn winner(runs: &[CaseResult]) -> Option<usize> {
    let scores: Vec<f64> = runs.iter().map(score).collect();
    let best = scores.iter().copied().fold(f64::INFINITY, f64::min);
    let at_best: Vec<usize> = (0..runs.len()).filter(|&k| scores[k] == best).collect();
    (best.is_finite() && at_best.len() == 1).then(|| at_best[0])
}

/// The quantile column of (controller k, metric m, column j): `(k·|METRICS| + m)·3 + j`.
fn column(k: usize, m: usize, j: usize) -> usize {
    (k * METRICS.len() + m) * 3 + j
}

/// Every value of the quantile columns of a case's runs, as `feed(column, value)` (NaN skipped,
/// as [`crate::summary::quantile`] skips it).
fn quantile_values(n: usize, runs: &[CaseResult], feed: &mut dyn FnMut(usize, f64)) {
    for (k, r) in runs.iter().enumerate() {
        for (m, metric) in METRICS.iter().enumerate() {
            let cols = if *metric == "cartesian_rmse_mm" { 1 } else { n };
            if let Some(row) = metric_row(&r.metrics, metric) {
                for (j, v) in row.iter().enumerate().take(cols) {
                    if !v.is_nan() {
                        feed(column(k, m, j), *v);
                    }
                }
            }
        }
    }
}

/// Pass 1's counts.
struct Tally {
    runs: Vec<[usize; 4]>,
    wins: Counts,
    by_factor: Vec<(Counts, Counts)>,
    /// Per varied factor: (Σx, Σy, m) over the cases with a finite worse-of score.
    sums: Vec<(f64, f64, usize)>,
    counts: Vec<usize>,
}

/// [`crate::summary::summary`], [`crate::summary::wins`] and [`crate::summary::influence`] of the campaign whose
/// cases `pass(visit)` streams, every case once per call, in case order. An error of `pass`
/// (a file that cannot be read) is returned as it is.
pub fn streamed(
    c: &Campaign,
    pass: &mut dyn FnMut(Visit<'_>) -> Result<(), String>,
) -> Result<Streamed, String> {
    let (nc, n) = (c.laws.len(), c.base.n_joints());
    let (var, rng) = (varied(c), ranges(c));
    let empty_sum: f64 = [].iter().sum();
    let mut t = Tally {
        runs: vec![[0; 4]; nc],
        wins: vec![0; nc + 1],
        by_factor: vec![(vec![0; nc + 1], vec![0; nc + 1]); rng.len()],
        sums: vec![(empty_sum, empty_sum, 0); var.len()],
        counts: vec![0; column(nc, 0, 0)],
    };
    pass(&mut |x, runs| {
        for (k, r) in runs.iter().enumerate() {
            let m = &r.metrics;
            let flags = [true, m.diverged, m.limit_cycle, exceeded(r)];
            for (a, f) in t.runs[k].iter_mut().zip(flags) {
                *a += f as usize;
            }
        }
        let w = winner(runs).unwrap_or(nc);
        t.wins[w] += 1;
        for (q, (_, k, mid)) in t.by_factor.iter_mut().zip(&rng) {
            if x[*k] < *mid {
                q.0[w] += 1;
            } else {
                q.1[w] += 1;
            }
        }
        let y = worst(runs);
        if y.is_finite() {
            for (s, (_, k)) in t.sums.iter_mut().zip(&var) {
                *s = (s.0 + x[*k], s.1 + y, s.2 + 1);
            }
        }
        quantile_values(n, runs, &mut |col, _| t.counts[col] += 1);
    })?;
    let influence = influence(&var, &t.sums, pass)?;
    let q = quantiles(n, &t.counts, pass)?;
    Ok(Streamed {
        summary: summary_json(c, n, &t, &q),
        wins: wins_json(c, &t, &rng),
        influence,
    })
}

/// Pass 2: the influence from pass 1's sums (as [`crate::summary::influence`] computes it).
fn influence(
    var: &[(&'static str, usize)],
    sums: &[(f64, f64, usize)],
    pass: &mut dyn FnMut(Visit<'_>) -> Result<(), String>,
) -> Result<Vec<(&'static str, f64)>, String> {
    let means: Vec<(f64, f64)> = sums
        .iter()
        .map(|(sx, sy, m)| (sx / *m as f64, sy / *m as f64))
        .collect();
    let mut acc = vec![(0.0, 0.0, 0.0); var.len()];
    pass(&mut |x, runs| {
        let y = worst(runs);
        if y.is_finite() {
            for ((a, (_, k)), (mx, my)) in acc.iter_mut().zip(var).zip(&means) {
                a.0 += (x[*k] - mx) * (y - my);
                a.1 += (x[*k] - mx).powi(2);
                a.2 += (y - my).powi(2);
            }
        }
    })?;
    let mut out: Vec<(&'static str, f64)> = var
        .iter()
        .zip(sums)
        .zip(acc)
        .map(|(((name, _), (_, _, m)), (sxy, sxx, syy))| {
            let r = if (*m as f64) < 3.0 {
                0.0
            } else if sxx > 0.0 && syy > 0.0 {
                (sxy / (sxx * syy).sqrt()).abs()
            } else {
                0.0
            };
            (*name, r)
        })
        .collect();
    out.sort_by(|a, b| b.1.total_cmp(&a.1));
    Ok(out)
}

/// The quantiles of the summary: p50, p95, max.
const QUANTILES: [f64; 3] = [0.5, 0.95, 1.0];

/// The ranks behind p50, p95 and max of `len` values: floor and ceil of p·(len − 1) each.
fn ranks(len: usize) -> Vec<usize> {
    if len == 0 {
        return Vec::new();
    }
    QUANTILES
        .iter()
        .flat_map(|p: &f64| {
            let h = p * (len - 1) as f64;
            [h.floor() as usize, h.ceil() as usize]
        })
        .collect()
}

/// The order statistics of every quantile column at [`ranks`].
fn quantiles(
    n: usize,
    counts: &[usize],
    pass: &mut dyn FnMut(Visit<'_>) -> Result<(), String>,
) -> Result<Vec<Vec<f64>>, String> {
    let r: Vec<Vec<usize>> = counts.iter().map(|&len| ranks(len)).collect();
    nsa_verification::select::order_statistics::<String>(counts, &r, |feed| {
        pass(&mut |_, runs| quantile_values(n, runs, feed))
    })
}

/// Quantile p of a column from its order statistics at [`ranks`] (the formula of
/// [`crate::summary::quantile`]).
fn interpolate(len: usize, stats: &[f64], p: f64) -> f64 {
    if len == 0 {
        return f64::NAN;
    }
    // The order statistics of p50, p95 and max stand in this order, two each.
    let i = 2 * QUANTILES.iter().position(|q| *q == p).unwrap_or(2);
    let h = p.clamp(0.0, 1.0) * (len - 1) as f64;
    let (lo, hi) = (stats[i], stats[i + 1]);
    lo + (h - h.floor()) * (hi - lo)
}

fn summary_json(c: &Campaign, n: usize, t: &Tally, q: &[Vec<f64>]) -> Value {
    let mut out = Map::new();
    for (k, (name, _)) in c.laws.iter().enumerate() {
        let mut m = Map::new();
        for (mi, metric) in METRICS.iter().enumerate() {
            if *metric == "cartesian_rmse_mm" && n != 3 {
                continue;
            }
            let cols = if *metric == "cartesian_rmse_mm" { 1 } else { n };
            if (0..cols).all(|j| t.counts[column(k, mi, j)] == 0) {
                continue;
            }
            let at = |p: f64| -> Vec<Value> {
                (0..cols)
                    .map(|j| {
                        let col = column(k, mi, j);
                        json!(interpolate(t.counts[col], &q[col], p))
                    })
                    .collect()
            };
            m.insert(metric.to_string(), quantiles_json(metric, &at));
        }
        let [runs, diverged, lc, exc] = t.runs[k];
        m.insert("runs".into(), json!(runs));
        m.insert("diverged".into(), json!(diverged));
        m.insert("limit_cycles".into(), json!(lc));
        m.insert("s_bound_exceeded".into(), json!(exc));
        out.insert(name.clone(), Value::Object(m));
    }
    Value::Object(out)
}

fn wins_json(c: &Campaign, t: &Tally, rng: &[(&'static str, usize, f64)]) -> Value {
    let counts = |w: &Counts| -> Value {
        let mut m = Map::new();
        for (k, (name, _)) in c.laws.iter().enumerate() {
            m.insert(name.clone(), json!(w[k]));
        }
        m.insert("tie_or_none".into(), json!(w[c.laws.len()]));
        Value::Object(m)
    };
    let mut by = Map::new();
    for ((name, _, mid), (lo, hi)) in rng.iter().zip(&t.by_factor) {
        by.insert(
            name.to_string(),
            json!({"split": mid, "low": counts(lo), "high": counts(hi)}),
        );
    }
    json!({
        "score": score_name(c),
        "counts": counts(&t.wins),
        "by_factor": by,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_bracket_each_quantile() {
        assert_eq!(ranks(0), Vec::<usize>::new());
        assert_eq!(ranks(1), vec![0; 6]);
        assert_eq!(ranks(11), vec![5, 5, 9, 10, 10, 10]);
        let s = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_eq!(interpolate(11, &s, 0.95), 3.0 + 0.5 * (4.0 - 3.0));
    }
}
