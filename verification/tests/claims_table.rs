//! The claims table end to end on the monolithic traces (the co-simulation path is exercised by
//! the CLI test tests/verify_cli.rs at the workspace root): the refuted claims are refuted, the
//! corrected ones hold, the JSON has the documented shape.

use std::path::PathBuf;

use nsa_experiment::Experiment;
use nsa_verification::claims::{self, Verdict, VerifyOptions};
use nsa_verification::traces::{
    actuator_settle_time, check_trace, monolithic, PredictionModel, RunSpec, TraceSource,
};

fn models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models")
}

#[test]
fn claims_table_refutes_the_printed_law_and_eq23_and_keeps_the_corrected_claims() {
    let dir = tempfile::tempdir().unwrap();
    let opts = VerifyOptions {
        cases: 40,
        seed: 5,
        threads: 0,
        models: models(),
        fmus: None,
        scratch: dir.path().join("scratch"),
        robot: false,
        full_joint_cases: nsa_verification::full_joint::DEFAULT_CASES,
        progress: Default::default(),
    };
    let r = claims::verify(&opts).unwrap();
    let by = |id: &str| {
        r.checks
            .iter()
            .find(|c| c.id == id)
            .unwrap_or_else(|| panic!("no check {id}"))
    };
    // Two rows for the two defects of the printed Eq. (15): read in its own sign
    // convention through the inner loop it tracks (its reaching gains are only rescaled by G);
    // as the literal motor-torque law it diverges.
    assert_eq!(by("eq15-printed").verdict, Verdict::Holds);
    assert_eq!(
        by("eq15-printed-motor-torque").verdict,
        Verdict::DoesNotHold
    );
    assert_eq!(by("eq23-printed").verdict, Verdict::DoesNotHold);
    // The printed Eq. (23) value is below what the loop needs even to get near s = 0.
    assert!(by("eq23-printed").measured > by("eq23-printed").predicted);
    for id in [
        "eq15-corrected",
        "eq20-22-reaching",
        "eq16-boundary-layer",
        "sliding-phase",
        "eq24-34-property",
        "eq24-34-equilibrium-sat",
        "eq24-34-equilibrium-sat-layer",
        "eq24-34-equilibrium-power",
    ] {
        assert_eq!(
            by(id).verdict,
            Verdict::HoldsAfterCorrection,
            "{id}: {:?}",
            by(id)
        );
    }
    // The full-joint rows fit no bound to the run they check; the a-priori perturbation bound
    // has no fixed point for the full joint, so they are undecided, naming the deployed row.
    for id in [
        "eq24-34-trace-band",
        "eq24-34-trace-error",
        "eq24-34-trace-power",
        "eq24-34-trace-mapping",
    ] {
        assert_eq!(by(id).verdict, Verdict::Undecided, "{id}: {:?}", by(id));
        assert!(
            by(id).detail.contains("deployed-single-joint-tsm"),
            "{id}: {:?}",
            by(id)
        );
        assert!(by(id).predicted.is_nan() || by(id).predicted.is_infinite());
        assert_eq!(by(id).expected, None);
    }
    // Generated cases of the full joint, checked a priori where covered.
    let fj = by("full-joint-generated");
    assert_eq!(fj.verdict, Verdict::HoldsAfterCorrection, "{fj:?}");
    assert_eq!(fj.basis, claims::Basis::APriori);
    assert_eq!(fj.measured, 0.0, "{fj:?}");
    assert!(fj.tightness > 0.0 && fj.tightness <= 1.0, "{fj:?}");
    // Every a-priori row reports its tightness and units; the tight ones are tight.
    for c in r
        .checks
        .iter()
        .filter(|c| c.basis == claims::Basis::APriori)
    {
        assert!(!c.units.is_empty(), "{}: no units", c.id);
        assert!(!c.tightness.is_nan(), "{}: no tightness", c.id);
    }
    // Two-sided: every row that is our own a-priori prediction and can fail the run states
    // the factor its tightness must reach (a one-sided row would pass a prediction loose by
    // any amount); population rows apply it to the median covered case.
    for c in r
        .checks
        .iter()
        .filter(|c| c.basis == claims::Basis::APriori && c.own_prediction && c.expected.is_some())
    {
        let f = c
            .min_tightness
            .unwrap_or_else(|| panic!("{}: no stated factor", c.id));
        assert!(
            c.tightness >= f,
            "{}: tightness {} < {f}",
            c.id,
            c.tightness
        );
    }
    assert!(by("full-joint-generated").min_tightness.is_some());
    assert!(by("eq24-34-property").min_tightness.is_some());
    assert!(by("eq15-printed").min_tightness.is_some());
    for id in [
        "eq20-22-reaching",
        "sliding-phase",
        "eq24-34-equilibrium-sat",
        "eq24-34-equilibrium-power",
    ] {
        let t = by(id).tightness;
        assert!((0.9..=1.1).contains(&t), "{id}: tightness {t}");
    }
    // The full-plant traces' window starts a priori (declared inner loop), the same for every
    // run, not where a run's own torque error settled.
    let exp = Experiment::load(&models().join("single-joint-sine.toml")).unwrap();
    let tw = nsa_verification::traces::apriori_settle_time(&exp);
    assert!(tw > 0.0 && tw < 0.5, "{tw}");
    assert_eq!(r.trace_reports.len(), 3);
    for rep in &r.trace_reports {
        assert_eq!(rep.window_start, tw, "{}", rep.law);
    }
    assert_eq!(r.failed_checks, 0, "{}", claims::render::markdown(&r));
    assert_eq!(r.cases, 40);
    assert_eq!(r.violations, 0);
    // JSON shape of the issue.
    let j = claims::render::json(&r);
    assert_eq!(j["cases"], 40);
    assert_eq!(j["violations"], 0);
    let first = &j["checks"][0];
    for key in ["id", "claim", "predicted", "measured", "verdict"] {
        assert!(first.get(key).is_some(), "missing {key} in {first}");
    }
    // Files.
    let out = dir.path().join("out");
    let files = claims::render::write(&r, &out).unwrap();
    assert_eq!(files.len(), 3);
    let md = std::fs::read_to_string(out.join("claims.md")).unwrap();
    assert!(md.contains("| eq23-printed |") && md.contains("does not hold"));
    // Plot traces carry the marks where a prediction exists (none for the full joint: NaN).
    assert!(r
        .traces
        .iter()
        .all(|p| p.t.len() == p.s.len() && (p.band > 0.0 || p.band.is_nan())));
}

#[test]
fn full_joint_trace_with_initial_error_has_no_fitted_prediction() {
    let exp = Experiment::load(&models().join("single-joint-sine.toml")).unwrap();
    let spec = RunSpec {
        law: "tsm".into(),
        reaching: None,
        offset: 0.1,
        duration: 3.0,
        tsm: None,
    };
    let tr = monolithic(&exp, &spec).unwrap();
    assert!(tr.failure.is_none());
    let tw = actuator_settle_time(&tr);
    assert!(tw > 0.0 && tw < 1.0, "settle time {tw}");
    let r = check_trace(&exp, &spec, &tr, TraceSource::Monolithic, tw).unwrap();
    // No bound is fitted to the trace. The declared full plant (inner-loop lag,
    // estimation, quantisation, hysteresis, friction) has no a-priori fixed point, so there is
    // no prediction and nothing is claimed to hold.
    assert!(
        matches!(r.model, PredictionModel::NotCovered { .. }),
        "{:?}",
        r.model
    );
    assert!(r.checks.bound.d_max.is_nan());
    assert!(r.checks.violations.is_empty());
    assert!(r.checks.d_measured_max > 0.0);
    // The paper-literal law diverges on the same plant.
    let lit = RunSpec {
        law: "tsm-paper-literal".into(),
        ..spec
    };
    let tl = monolithic(&exp, &lit).unwrap();
    assert!(
        tl.failure.as_deref().unwrap_or("").contains("diverged"),
        "{:?}",
        tl.failure
    );
}
