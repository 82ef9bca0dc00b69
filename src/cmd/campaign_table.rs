//! The per-case table of `campaign --shard K/N --parquet` (one row per case and controller, in
//! case order, the controllers in the spec's order; the file format is [`super::table`]) and
//! the streaming merge of such partials ([`nsa_campaign::fold::streamed`] and
//! [`nsa_campaign::findings::tally`]): the summary, wins, influence and findings of the JSON
//! merge, bit for bit, from a few thousand rows per shard at a time.
//!
//! Columns: the inputs (`case`, `seed`, `controller`, `corner`, every factor of
//! [`nsa_campaign::spec::FACTORS`] with its unit, flags as booleans), per joint j = 1..n the
//! metrics `max_abs_error_j`, `rms_error_j`, `saturation_fraction_j`, `torque_hf_rms_j`,
//! `limit_cycle_j`, `limit_cycle_amplitude_j`, `limit_cycle_frequency_hz_j`, `max_abs_s_j`
//! (null for a PD) and the a-priori prediction `predicted_s_bound_j` (null where none), then
//! `cartesian_rmse_mm` (null on the rig), the verdict flags `diverged`, `limit_cycle`,
//! `s_bound_exceeded`, and `diverged_at`, `failure` (null for a run that finished).

use std::sync::Arc;

use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array,
};
use arrow_schema::DataType::{Boolean, Float64, UInt64, Utf8};
use nsa_campaign::spec::{FactorKind, FACTORS};
use nsa_campaign::{Campaign, CaseMetrics, CaseResult};

use super::table::{col, Cols, Column};

/// Per-joint float columns: (prefix, unit for a revolute joint, unit for a prismatic one).
const JOINT_FLOATS: [(&str, &str, &str); 8] = [
    ("max_abs_error", "rad", "m"),
    ("rms_error", "rad", "m"),
    ("saturation_fraction", "1", "1"),
    ("torque_hf_rms", "N.m", "N"),
    ("limit_cycle_amplitude", "rad", "m"),
    ("limit_cycle_frequency_hz", "Hz", "Hz"),
    ("max_abs_s", "rad/s", "m/s"),
    ("predicted_s_bound", "rad/s", "m/s"),
];

/// The joints' units are those of a prismatic joint 3 on the robot.
fn unit(c: &Campaign, j: usize, revolute: &'static str, prismatic: &'static str) -> &'static str {
    if c.base.n_joints() == 3 && j == 2 {
        prismatic
    } else {
        revolute
    }
}

/// The table's columns for campaign `c`.
pub fn columns(c: &Campaign) -> Vec<Column> {
    let n = c.base.n_joints();
    let mut v = vec![
        col("case", UInt64, false, "1"),
        col("seed", UInt64, false, ""),
        col("controller", Utf8, false, ""),
        col("corner", Boolean, false, ""),
    ];
    for f in FACTORS {
        let ty = if f.kind == FactorKind::Flag {
            Boolean
        } else {
            Float64
        };
        v.push(col(f.name, ty, false, f.unit));
    }
    for j in 0..n {
        for (p, r, pr) in JOINT_FLOATS {
            let nullable = p == "max_abs_s" || p == "predicted_s_bound";
            v.push(col(
                &format!("{p}_{}", j + 1),
                Float64,
                nullable,
                unit(c, j, r, pr),
            ));
        }
        v.push(col(&format!("limit_cycle_{}", j + 1), Boolean, false, ""));
    }
    v.push(col("cartesian_rmse_mm", Float64, true, "mm"));
    v.push(col("diverged", Boolean, false, ""));
    v.push(col("limit_cycle", Boolean, false, ""));
    v.push(col("s_bound_exceeded", Boolean, false, ""));
    v.push(col("diverged_at", Float64, true, "s"));
    v.push(col("failure", Utf8, true, ""));
    v
}

/// The per-joint floats of a result, in [`JOINT_FLOATS`] order (None: absent); an error if a
/// list does not have one value per joint.
fn joint_floats(r: &CaseResult, n: usize) -> anyhow::Result<[Option<&[f64]>; 8]> {
    let m = &r.metrics;
    let v = [
        Some(m.max_abs_error.as_slice()),
        Some(m.rms_error.as_slice()),
        Some(m.saturation_fraction.as_slice()),
        Some(m.torque_hf_rms.as_slice()),
        Some(m.limit_cycle_amplitude.as_slice()),
        Some(m.limit_cycle_frequency_hz.as_slice()),
        m.max_abs_s.as_deref(),
        r.predicted_s_bound.as_deref(),
    ];
    for (x, (p, _, _)) in v.iter().zip(JOINT_FLOATS) {
        if x.is_some_and(|x| x.len() != n) {
            anyhow::bail!(
                "case {} ({}): {p} has {} values for {n} joints",
                r.case,
                r.controller,
                x.map_or(0, <[f64]>::len)
            );
        }
    }
    if m.limit_cycle_joints.len() != n {
        anyhow::bail!(
            "case {} ({}): limit_cycle_joints is not one flag per joint",
            r.case,
            r.controller
        );
    }
    Ok(v)
}

/// The results of a shard (case then controller order) as one batch of [`columns`].
pub fn batch(c: &Campaign, results: &[CaseResult]) -> anyhow::Result<RecordBatch> {
    let n = c.base.n_joints();
    let floats = results
        .iter()
        .map(|r| joint_floats(r, n))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let f64s = |f: &dyn Fn(usize) -> Option<f64>| -> ArrayRef {
        Arc::new(Float64Array::from(
            (0..results.len()).map(f).collect::<Vec<_>>(),
        ))
    };
    let flags = |f: &dyn Fn(&CaseResult) -> bool| -> ArrayRef {
        Arc::new(BooleanArray::from(
            results.iter().map(f).collect::<Vec<_>>(),
        ))
    };
    let mut a: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from_iter_values(
            results.iter().map(|r| r.case as u64),
        )),
        Arc::new(UInt64Array::from_iter_values(
            results.iter().map(|_| c.spec.seed),
        )),
        Arc::new(StringArray::from_iter_values(
            results.iter().map(|r| r.controller.as_str()),
        )),
        flags(&|r| r.corner),
    ];
    for (k, f) in FACTORS.iter().enumerate() {
        if f.kind == FactorKind::Flag {
            a.push(flags(&|r| c.cases[r.case].values[k] != 0.0));
        } else {
            a.push(f64s(&|i| Some(c.cases[results[i].case].values[k])));
        }
    }
    for j in 0..n {
        for (p, _) in JOINT_FLOATS.iter().enumerate() {
            a.push(f64s(&|i| floats[i][p].map(|v| v[j])));
        }
        a.push(flags(&|r| r.metrics.limit_cycle_joints[j]));
    }
    a.push(f64s(&|i| results[i].metrics.cartesian_rmse_mm));
    a.push(flags(&|r| r.metrics.diverged));
    a.push(flags(&|r| r.metrics.limit_cycle));
    a.push(flags(&nsa_campaign::summary::exceeded));
    a.push(f64s(&|i| results[i].metrics.diverged_at));
    a.push(Arc::new(StringArray::from(
        results
            .iter()
            .map(|r| r.metrics.failure.as_deref())
            .collect::<Vec<_>>(),
    )));
    Ok(RecordBatch::try_new(super::table::schema(&columns(c)), a)?)
}

/// One row: the factor values and the result (its `factors` object left null: the values
/// travel beside it).
pub type Row = ([f64; FACTORS.len()], CaseResult);

fn opt(a: &Float64Array, r: usize) -> Option<f64> {
    (!a.is_null(r)).then(|| a.value(r))
}

/// The rows of a batch of [`columns`] (the inverse of [`batch`]); `at(row)` names a row.
pub fn decode(
    c: &Campaign,
    b: &RecordBatch,
    at: &dyn Fn(usize) -> String,
) -> Result<Vec<Row>, String> {
    let n = c.base.n_joints();
    let k = Cols { batch: b };
    let (case, ctrl, corner) = (k.u64("case")?, k.str("controller")?, k.bool("corner")?);
    let factor: Vec<(Option<&BooleanArray>, Option<&Float64Array>)> = FACTORS
        .iter()
        .map(|f| {
            Ok(if f.kind == FactorKind::Flag {
                (Some(k.bool(f.name)?), None)
            } else {
                (None, Some(k.f64(f.name)?))
            })
        })
        .collect::<Result<_, String>>()?;
    let jf: Vec<Vec<&Float64Array>> = (0..n)
        .map(|j| {
            JOINT_FLOATS
                .iter()
                .map(|(p, _, _)| k.f64(&format!("{p}_{}", j + 1)))
                .collect::<Result<Vec<_>, _>>()
        })
        .collect::<Result<_, _>>()?;
    let lcj: Vec<&BooleanArray> = (0..n)
        .map(|j| k.bool(&format!("limit_cycle_{}", j + 1)))
        .collect::<Result<_, _>>()?;
    let (cart, div, lc) = (
        k.f64("cartesian_rmse_mm")?,
        k.bool("diverged")?,
        k.bool("limit_cycle")?,
    );
    let (div_at, failure) = (k.f64("diverged_at")?, k.str("failure")?);
    (0..b.num_rows())
        .map(|r| {
            let values: [f64; FACTORS.len()] = std::array::from_fn(|f| match factor[f] {
                (Some(a), _) => a.value(r) as u8 as f64,
                (_, Some(a)) => a.value(r),
                _ => f64::NAN,
            });
            let joint = |p: usize| -> Vec<f64> { (0..n).map(|j| jf[j][p].value(r)).collect() };
            let opt_joint = |p: usize| -> Result<Option<Vec<f64>>, String> {
                let v: Vec<Option<f64>> = (0..n).map(|j| opt(jf[j][p], r)).collect();
                if v.iter().all(Option::is_none) {
                    Ok(None)
                } else {
                    v.into_iter()
                        .collect::<Option<Vec<f64>>>()
                        .map(Some)
                        .ok_or_else(|| {
                            format!(
                                "{}: {} is null for some joints only",
                                at(r),
                                JOINT_FLOATS[p].0
                            )
                        })
                }
            };
            let controller = ctrl.value(r).to_string();
            if !c.laws.iter().any(|(name, _)| *name == controller) {
                return Err(format!(
                    "{}: controller \"{controller}\" is not one of the spec's",
                    at(r)
                ));
            }
            Ok((
                values,
                CaseResult {
                    case: case.value(r) as usize,
                    controller,
                    corner: corner.value(r),
                    factors: serde_json::Value::Null,
                    metrics: CaseMetrics {
                        max_abs_error: joint(0),
                        rms_error: joint(1),
                        cartesian_rmse_mm: opt(cart, r),
                        saturation_fraction: joint(2),
                        torque_hf_rms: joint(3),
                        diverged: div.value(r),
                        diverged_at: opt(div_at, r),
                        limit_cycle: lc.value(r),
                        limit_cycle_joints: (0..n).map(|j| lcj[j].value(r)).collect(),
                        limit_cycle_amplitude: joint(4),
                        limit_cycle_frequency_hz: joint(5),
                        max_abs_s: opt_joint(6)?,
                        failure: (!failure.is_null(r)).then(|| failure.value(r).to_string()),
                    },
                    predicted_s_bound: opt_joint(7)?,
                },
            ))
        })
        .collect()
}

/// The summary, wins and influence of campaign `c` from its Parquet partials `parts`
/// (checked, sorted by K), streamed, and the counts behind its findings.
pub fn summarize(
    c: &Campaign,
    parts: &[super::shard::Partial],
) -> anyhow::Result<(nsa_campaign::fold::Streamed, nsa_campaign::findings::Tally)> {
    let cols = columns(c);
    let nc = c.laws.len();
    let dec = |b: &RecordBatch, at: &dyn Fn(usize) -> String| decode(c, b, at);
    let case_of = |r: &Row| r.1.case as u64;
    let mut pass = |visit: nsa_campaign::fold::Visit<'_>| -> Result<(), String> {
        let mut runs: Vec<CaseResult> = Vec::with_capacity(nc);
        let mut values = [0.0; FACTORS.len()];
        super::table::CaseOrder::new(parts, &cols, &dec, &case_of, nc)
            .and_then(|o| {
                o.for_each(|(v, r)| {
                    let want = &c.laws[runs.len()].0;
                    if &r.controller != want {
                        anyhow::bail!(
                            "case {}: the row of controller {} stands where {want} belongs (the \
                             controllers of a case are in the spec's order)",
                            r.case,
                            r.controller
                        );
                    }
                    values = v;
                    runs.push(r);
                    if runs.len() == nc {
                        visit(&values, &runs);
                        runs.clear();
                    }
                    Ok(())
                })
            })
            .map_err(|e| format!("{e:#}"))
    };
    let streamed = nsa_campaign::fold::streamed(c, &mut pass).map_err(|e| anyhow::anyhow!(e))?;
    let tally = nsa_campaign::findings::tally(c, &mut pass).map_err(|e| anyhow::anyhow!(e))?;
    Ok((streamed, tally))
}
