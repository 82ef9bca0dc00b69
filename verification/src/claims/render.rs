//! The renderers of the claims table: markdown (`claims.md`), JSON (`claims.json`, `verify
//! --json`), JUnit XML (`verify --junit`) and the files `verify` writes ([`write()`]); and those
//! of the interval certificates (`certificates.json`, the human summary of `verify --certify`).

use std::path::{Path, PathBuf};

use nsa_fmi2::escape_xml;

use super::model::{Check, ClaimsReport, Verdict};
use super::text::{count, num};
use crate::certify::{Certificate, Timed};
use crate::error::VerifyError;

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

/// JUnit XML: one testcase per check (classname = its basis). A check that failed its
/// expectation is a `<failure>`; with `strict`, so is any own prediction that does not hold;
/// an undecided row is `<skipped>`.
pub fn junit(r: &ClaimsReport, strict: bool) -> String {
    use std::fmt::Write;
    let fails = |c: &Check| c.failed || (strict && r.strict_failures.contains(&c.id));
    let failures = r.checks.iter().filter(|c| fails(c)).count();
    let skipped = r
        .checks
        .iter()
        .filter(|c| !fails(c) && c.verdict == Verdict::Undecided)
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
            escape_xml(&c.id)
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
                escape_xml(&summary),
                escape_xml(&c.detail)
            );
        } else if c.verdict == Verdict::Undecided {
            let _ = write!(o, "<skipped message=\"{}\"/>", escape_xml(&summary));
        }
        let _ = writeln!(
            o,
            "<system-out>{}</system-out></testcase>",
            escape_xml(&format!("{}: {}; {summary}", c.claim, c.computed))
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
/// The deterministic JSON of the certificates (`"certificates"`), and the times apart
/// (`"timing"`, seconds per certificate).
pub fn certificates_json(certs: &[Timed]) -> serde_json::Value {
    let c: Vec<&Certificate> = certs.iter().map(|t| &t.certificate).collect();
    let timing: Vec<serde_json::Value> = certs
        .iter()
        .map(|t| {
            serde_json::json!({
                "name": t.certificate.spec.name,
                "seconds": t.time.as_secs_f64(),
            })
        })
        .collect();
    serde_json::json!({
        "certificates": serde_json::to_value(c).unwrap_or_else(|e| serde_json::json!({"error": e.to_string()})),
        "timing": timing,
    })
}

/// One line per certificate for the human output.
pub fn certificates_markdown(certs: &[Timed]) -> String {
    use std::fmt::Write;
    let mut o = String::from("\n## Certificates (interval arithmetic, reduced sampled loop)\n\n");
    let _ = writeln!(
        o,
        "| box | verdict | sub-boxes | N_low | N_slow | N_cert | N_pred | band [rad/s] | refuted at band x | time [s] |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|");
    for t in certs {
        let c = &t.certificate;
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | {:.4e} | {} | {:.2} |",
            c.spec.name,
            c.verdict.text(),
            c.sub_boxes,
            count(c.samples_lower),
            count(c.samples_slowest),
            count(c.samples_certified),
            count(c.prediction.samples_predicted),
            c.prediction.target,
            c.tightness
                .map_or("-".to_string(), |t| format!("{:.3}", t.refuted)),
            t.time.as_secs_f64()
        );
    }
    for t in certs {
        let _ = writeln!(
            o,
            "\n- **{}**: {}",
            t.certificate.spec.name, t.certificate.note
        );
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::claims::model::tests::row;
    use crate::traces::TraceSource;

    /// JUnit: one testcase per check, escaped; `strict` turns an own prediction that does not
    /// hold into a failure, and an undecided row is skipped.
    #[test]
    fn junit_has_one_testcase_per_check_and_strict_fails_own_predictions() {
        let checks = vec![
            row("own-fails", Verdict::DoesNotHold, None, true),
            row("paper-number", Verdict::DoesNotHold, None, false),
            row("not-predicted", Verdict::Undecided, None, true),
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
}
