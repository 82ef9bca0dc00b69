//! Property tests of the reduced sampled loop (the real outer TSM law of nsa-control on the link
//! dynamics of Eq. (26)) against the predictions: a few hundred generated cases here,
//! `nsa-cosim verify --cases N` for more.

use nsa_control::tsm::ReachingLaw as Psi;
use nsa_verification::predictions::ReachingLaw;
use nsa_verification::property::{case_at, check_case, run_cases, shrink_failure, NOT_COVERED};
use nsa_verification::reduced::{ReducedCase, ReducedLoop, TS};
use quickcheck::{QuickCheck, TestResult};

/// Every generated case the a-priori analysis covers satisfies the five checks (quickcheck's
/// own runner and shrinker); an uncovered case is discarded, not passed.
#[test]
fn quickcheck_every_case_satisfies_the_predictions() {
    fn prop(case: ReducedCase) -> TestResult {
        let lp = match ReducedLoop::nominal() {
            Ok(lp) => lp,
            Err(e) => return TestResult::error(e.to_string()),
        };
        match check_case(&lp, &case) {
            Ok(_) => TestResult::passed(),
            Err(msg) if msg.starts_with(NOT_COVERED) => TestResult::discard(),
            Err(msg) => TestResult::error(msg),
        }
    }
    QuickCheck::new()
        .tests(150)
        .quickcheck(prop as fn(ReducedCase) -> TestResult);
}

/// The parallel runner on a fixed seed: no violation, and the checks are not vacuous.
#[test]
fn parallel_runner_finds_no_violation_and_the_checks_bite() {
    let n = 300;
    let s = run_cases(n, 2026, 0).unwrap();
    assert_eq!(s.cases, n);
    assert_eq!(s.violations, 0, "{:?}", s.counterexample);
    assert!(s.counterexample.is_none());
    // The bounds are a priori, and a case they do not cover is counted as such. On
    // this seed about half the cases are covered (the global state bounds have no fixed point
    // for large initial |s|, large disturbances or a slow inner loop); among the covered ones
    // every reaching check is decided and most start outside their band (non-trivial).
    let covered = n - s.uncovered;
    assert!(covered * 10 >= n * 4, "{s:?}");
    assert!(s.reaching_conclusive * 10 >= covered * 9, "{s:?}");
    assert!(s.reaching_nontrivial * 10 >= covered * 5, "{s:?}");
    assert!(s.rate_windows >= 10, "{s:?}");
    // The deployed regimes are among the covered cases, if thinly.
    assert!(
        s.covered_with_lag > 0 && s.covered_with_alpha_ge_40 > 0,
        "{s:?}"
    );
    assert!(s.covered_with_large_disturbance > 0, "{s:?}");
    // And the bounds are not absurdly loose: the measured perturbation comes within a factor
    // of 3 of the derived bound somewhere.
    assert!(s.worst_d_ratio > 0.33 && s.worst_d_ratio <= 1.0, "{s:?}");
    assert!(
        s.rate_ratio_range[0] > 0.9 && s.rate_ratio_range[1] < 1.05,
        "{s:?}"
    );
}

/// A false prediction is caught and shrunk: the printed Eq. (23) as a bound on the reaching
/// time of the unperturbed sampled power law fails, and shrinking ends on a case that still
/// fails with every perturbation removed.
#[test]
fn printed_eq23_is_refuted_and_shrunk_to_a_minimal_counterexample() {
    let lp = ReducedLoop::nominal().unwrap();
    // Holds iff the measured time to |s| <= 1e-3 is below the printed Eq. (23) value + T.
    let eq23_holds = |c: &ReducedCase| -> bool {
        let mut c = *c;
        c.reaching = Psi::Power;
        let p = c.tsm;
        let Ok(law) = ReachingLaw::new(p.alpha_t, p.beta_t, p.rho) else {
            return true;
        };
        let Ok(printed) = law.paper_eq23_time(c.s0()) else {
            return true;
        };
        let Ok(tr) = lp.simulate(&c, c.duration().max(3.0 * printed)) else {
            return true;
        };
        match tr.s.iter().position(|s| s.abs() <= 1e-3) {
            Some(k) => tr.t[k] <= printed + TS,
            None => false,
        }
    };
    let failing = (0..200)
        .map(|i| case_at(99, i))
        .find(|c| !eq23_holds(c))
        .expect("some generated case refutes the printed Eq. (23)");
    let (min, steps) = shrink_failure(failing, eq23_holds);
    assert!(!eq23_holds(&min), "the shrunk case must still fail");
    assert!(steps > 0);
    assert_eq!(min.dist_amplitude, 0.0);
    assert_eq!(min.inertia_factor, 1.0);
    assert_eq!(min.lag, 0.0);
    // It fails where the analysis says: α̃ > β̃ makes the printed value too small.
    assert!(min.tsm.alpha_t > min.tsm.beta_t, "{min:?}");
}

/// The sampled loop with the exact model and no disturbance follows the closed-form reaching
/// time of Eq. (14) (power law) to within a few samples, and the corrected lemma equals it.
#[test]
fn unperturbed_power_law_reaches_at_the_closed_form_time() {
    let lp = ReducedLoop::nominal().unwrap();
    let mut c = ReducedCase::nominal();
    c.reaching = Psi::Power;
    c.tsm.alpha_t = 8.0;
    c.tsm.beta_t = 2.0;
    let law = ReachingLaw::new(8.0, 2.0, c.tsm.rho).unwrap();
    let exact = law.reaching_time(c.s0()).unwrap();
    let tr = lp.simulate(&c, 2.0).unwrap();
    let band = law.quasi_sliding_band(TS, 0.0).unwrap().max(1e-3);
    let k = tr.s.iter().position(|s| s.abs() <= band).unwrap();
    // Close to the continuous time to the band: the only differences are the Euler step
    // (ahead) and the intersample residual d' of the ZOH (behind), both O(T). The rigorous
    // version, with d' bounded, is the property test above.
    let to_band = law.time_to_band(c.s0(), 0.0, band).unwrap();
    assert!(
        (tr.t[k] - to_band).abs() <= 0.03 * to_band + 2.0 * TS,
        "{} vs {to_band}",
        tr.t[k]
    );
    assert!(to_band < exact);
    assert!((law.lemma_time(c.s0()).unwrap() - exact).abs() < 1e-12);
}

/// The bound is a priori. Two cases with the same declared quantities (gains, box,
/// disturbance amplitude, initial state) but a different disturbance phase and frequency run
/// differently (different measured maxima and |d_bar|) yet get the identical d'_max, band and
/// reaching-time bounds: nothing of either run enters its prediction (a d'_max built from
/// each run's own maxima would differ).
#[test]
fn the_prediction_depends_on_declared_quantities_only() {
    let lp = ReducedLoop::nominal().unwrap();
    let a = ReducedCase {
        dist_amplitude: 0.01,
        dist_freq_hz: 2.0,
        dist_phase: 0.0,
        inertia_factor: 1.1,
        ref_amplitude: 0.2,
        ..ReducedCase::nominal()
    };
    let b = ReducedCase {
        dist_freq_hz: 7.0,
        dist_phase: 1.3,
        ..a
    };
    let (ra, rb) = (lp.check(&a).unwrap(), lp.check(&b).unwrap());
    let (ta, tb) = (lp.simulate(&a, 1.0).unwrap(), lp.simulate(&b, 1.0).unwrap());
    assert_ne!(ta.maxima, tb.maxima);
    assert_ne!(ra.checks.d_measured_max, rb.checks.d_measured_max);
    assert_eq!(ra.checks.bound, rb.checks.bound);
    assert_eq!(ra.checks.band, rb.checks.band);
    assert_eq!(ra.checks.reach_predicted, rb.checks.reach_predicted);
    assert_eq!(ra.checks.reach_lower, rb.checks.reach_lower);
    // And the same bound comes out of `predict` without any run at all.
    let p = nsa_verification::reduced::predict(&a.tsm, a.reaching, &lp.apriori(&a), a.s0(), a.e0)
        .unwrap();
    assert_eq!(p.bound, ra.checks.bound);
    assert!(ra.checks.violations.is_empty() && rb.checks.violations.is_empty());
}
