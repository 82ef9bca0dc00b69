//! The rows of the interval certificates ([`crate::certify`], `verify --certify`):
//! `cert-<name>`, one per box.

use crate::certify::{CertVerdict, Certificate};
use crate::claims::catalogue;
use crate::claims::model::{Basis, Check, Verdict};
use crate::claims::text::count;

/// The claims-table rows of the certificates: `cert-<name>`, expected "holds" for boxes with
/// `expect_certified` (the others are informational).
pub fn rows(certs: &[Certificate]) -> Vec<Check> {
    certs
        .iter()
        .map(|c| {
            let informational = !c.spec.expect_certified;
            let verdict = if c.verdict == CertVerdict::Certified {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            };
            let expected = (!informational).then_some(Verdict::Holds);
            let claim = catalogue::certificate(&c.spec);
            Check {
                id: claim.id.into_owned(),
                claim: claim.claim.into_owned(),
                paper: claim.paper.into_owned(),
                computed: format!(
                    "{}a priori d'_max = {:.4e} rad/s^2, band {:.4e} rad/s, target {:.4e} rad/s, \
                     N_pred = {} samples; {}: {} sub-boxes",
                    c.spec.predicted_for.map_or(String::new(), |pb| format!(
                        "prediction made for the smaller box |J/J^-1| <= {}, |b/b^-1| <= {}, \
                         |tau_d| <= {} N m: ",
                        pb.inertia_rel_error, pb.damping_rel_error, pb.disturbance_max
                    )),
                    c.prediction.d_max,
                    c.prediction.band,
                    c.prediction.target,
                    count(c.prediction.samples_predicted),
                    c.verdict.text(),
                    c.sub_boxes
                ),
                predicted: c
                    .prediction
                    .samples_predicted
                    .map_or(f64::NAN, |n| n as f64),
                measured: c.samples_certified.map_or(f64::NAN, |n| n as f64),
                source: "interval arithmetic over the reduced sampled loop (predicted: N_pred, \
                         measured: N_cert samples)"
                    .into(),
                verdict,
                failed: expected.is_some_and(|e| e != verdict),
                expected,
                detail: match c.tightness {
                    Some(t) => format!(
                        "{}; tightness: the band x {:.3} has a confirmed counterexample, x {:.3} \
                         none ({} probes), so the prediction is loose by at most {:.2}x",
                        c.note,
                        t.refuted,
                        t.not_refuted,
                        t.probes,
                        1.0 / t.refuted
                    ),
                    None => c.note.clone(),
                },
                // A proof over the whole box of a prediction made before it: a priori. The
                // reaching count is two-sided by construction (N_cert ≤ N_pred is what is
                // proved); its tightness is N_cert / N_pred.
                basis: if informational {
                    Basis::Informational
                } else {
                    Basis::APriori
                },
                tightness: match (c.samples_certified, c.prediction.samples_predicted) {
                    (Some(m), Some(p)) if p > 0 => m as f64 / p as f64,
                    _ => f64::NAN,
                },
                units: "samples".into(),
                min_tightness: None,
                own_prediction: true,
            }
        })
        .collect()
}
