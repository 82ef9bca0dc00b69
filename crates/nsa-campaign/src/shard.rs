//! Shards of a campaign: shard K of N runs the cases whose index i has i mod N = K
//! ([`indices`], with [`crate::Campaign::run_cases`]); its results travel bit-exactly as JSON
//! ([`results_json`], [`results_from_json`]: every f64 of the metrics and the prediction as the
//! integer of its IEEE-754 bits, so NaN, ±∞ and −0 survive and no decimal round trip is
//! involved; the helpers are those of every sharded command, `nsa_verification::shard`). A case's values depend on the seed and its index only (see [`crate::cases`]), and
//! each run starts from the case's own initial state, so the merged results are the unsharded
//! results bit for bit. The case's factors and corner flag are not carried: the merge takes
//! them from its own [`crate::Campaign`], which draws the same cases.

use serde_json::{json, Value};

use crate::{Campaign, CaseMetrics, CaseResult};

pub use nsa_verification::shard::indices;
use nsa_verification::shard::{bits_list as bits, opt_bits_list, Fields};

/// An optional f64 as a list of none or one float's bits (the encoding of the partial-result
/// format for the metrics' optional numbers).
fn opt_one(x: Option<f64>) -> Value {
    opt_bits_list(x.as_ref().map(std::slice::from_ref))
}

/// The results as a JSON array (one object per result; floats as their bits).
pub fn results_json(results: &[CaseResult]) -> Value {
    Value::Array(
        results
            .iter()
            .map(|r| {
                let CaseMetrics {
                    max_abs_error,
                    rms_error,
                    cartesian_rmse_mm,
                    saturation_fraction,
                    torque_hf_rms,
                    diverged,
                    diverged_at,
                    limit_cycle,
                    limit_cycle_joints,
                    limit_cycle_amplitude,
                    limit_cycle_frequency_hz,
                    max_abs_s,
                    failure,
                } = &r.metrics;
                json!({
                    "case": r.case,
                    "controller": r.controller,
                    "max_abs_error": bits(max_abs_error),
                    "rms_error": bits(rms_error),
                    "cartesian_rmse_mm": opt_one(*cartesian_rmse_mm),
                    "saturation_fraction": bits(saturation_fraction),
                    "torque_hf_rms": bits(torque_hf_rms),
                    "diverged": diverged,
                    "diverged_at": opt_one(*diverged_at),
                    "limit_cycle": limit_cycle,
                    "limit_cycle_joints": limit_cycle_joints,
                    "limit_cycle_amplitude": bits(limit_cycle_amplitude),
                    "limit_cycle_frequency_hz": bits(limit_cycle_frequency_hz),
                    "max_abs_s": opt_bits_list(max_abs_s.as_deref()),
                    "failure": failure,
                    "predicted_s_bound": opt_bits_list(r.predicted_s_bound.as_deref()),
                })
            })
            .collect(),
    )
}

/// An optional f64 written by [`opt_one`].
fn opt_one_back(e: &Fields, key: &str) -> Result<Option<f64>, String> {
    match e.opt_floats(key)? {
        None => Ok(None),
        Some(v) if v.len() == 1 => Ok(Some(v[0])),
        Some(_) => Err(format!("{}: \"{key}\" is not one float", e.at)),
    }
}

/// The results back from [`results_json`], with the case's corner flag and factors from
/// `campaign`; an error names the entry and the key (a case or controller the campaign does not
/// have included).
pub fn results_from_json(campaign: &Campaign, v: &Value) -> Result<Vec<CaseResult>, String> {
    let arr = v
        .as_array()
        .ok_or("the results are not a JSON array".to_string())?;
    arr.iter()
        .enumerate()
        .map(|(n, v)| {
            let e = Fields {
                v,
                at: format!("result {n}"),
            };
            let case = e
                .get("case")?
                .as_u64()
                .map(|c| c as usize)
                .filter(|c| *c < campaign.cases.len())
                .ok_or_else(|| {
                    format!(
                        "{}: \"case\" is not a case of the campaign (0 to {})",
                        e.at,
                        campaign.cases.len().saturating_sub(1)
                    )
                })?;
            let controller = e
                .get("controller")?
                .as_str()
                .filter(|c| campaign.laws.iter().any(|(n, _)| n == c))
                .ok_or_else(|| format!("{}: \"controller\" is not one of the spec's", e.at))?
                .to_string();
            let e = Fields {
                v,
                at: format!("result {n} (case {case}, {controller})"),
            };
            let failure = match e.get("failure")? {
                Value::Null => None,
                Value::String(s) => Some(s.clone()),
                _ => return Err(format!("{}: \"failure\" is not a string or null", e.at)),
            };
            let limit_cycle_joints = e
                .get("limit_cycle_joints")?
                .as_array()
                .and_then(|a| a.iter().map(Value::as_bool).collect::<Option<Vec<_>>>())
                .ok_or_else(|| {
                    format!("{}: \"limit_cycle_joints\" is not a list of flags", e.at)
                })?;
            let metrics = CaseMetrics {
                max_abs_error: e.floats("max_abs_error")?,
                rms_error: e.floats("rms_error")?,
                cartesian_rmse_mm: opt_one_back(&e, "cartesian_rmse_mm")?,
                saturation_fraction: e.floats("saturation_fraction")?,
                torque_hf_rms: e.floats("torque_hf_rms")?,
                diverged: e.flag("diverged")?,
                diverged_at: opt_one_back(&e, "diverged_at")?,
                limit_cycle: e.flag("limit_cycle")?,
                limit_cycle_joints,
                limit_cycle_amplitude: e.floats("limit_cycle_amplitude")?,
                limit_cycle_frequency_hz: e.floats("limit_cycle_frequency_hz")?,
                max_abs_s: e.opt_floats("max_abs_s")?,
                failure,
            };
            Ok(CaseResult {
                case,
                controller,
                corner: campaign.cases[case].corner,
                factors: campaign.cases[case].factors_json(),
                metrics,
                predicted_s_bound: e.opt_floats("predicted_s_bound")?,
            })
        })
        .collect()
}
