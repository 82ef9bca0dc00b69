//! The row model of the claims table: a [`Check`] (one row) with its [`Verdict`] and [`Basis`],
//! the traces for the s(t) plots ([`PlotTrace`]) and everything `verify` returns
//! ([`ClaimsReport`]). The texts of the claims are in [`super::catalogue`], the renderers in
//! [`super::render`].

use serde::Serialize;

use super::catalogue::Claim;
use super::text::num;
use crate::property::PropertySummary;
use crate::traces::{TraceReport, TraceSource};

/// A verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Holds,
    HoldsAfterCorrection,
    DoesNotHold,
    /// The analysis ran and neither proved nor refuted the claim (the row says why, and names
    /// the row that decides the deployed loop where one does).
    Undecided,
}

impl Verdict {
    /// The verdict in words, as the tables (claims.md, JUnit, the reproduce report) print it.
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::HoldsAfterCorrection => "holds after correction",
            Verdict::DoesNotHold => "does not hold",
            Verdict::Undecided => "undecided",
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
    /// The basis as the tables print it.
    pub fn text(self) -> &'static str {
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
    pub(crate) fn refutation(mut self, units: &str) -> Check {
        self.basis = Basis::APriori;
        self.tightness = self.measured / self.predicted;
        self.units = units.into();
        self
    }

    /// Mark an informational row as our own prediction (where one exists): `--strict` fails
    /// if it does not hold.
    pub(crate) fn own(mut self) -> Check {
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

    /// A row of `claim` with its computed text, numbers, source and verdicts; informational
    /// until [`Check::a_priori`], [`Check::refutation`] or [`Check::informational`] says more.
    // One positional argument per column of the table: a row reads like the table it fills.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        claim: Claim,
        computed: String,
        predicted: f64,
        measured: f64,
        source: &str,
        verdict: Verdict,
        expected: Option<Verdict>,
        detail: String,
    ) -> Check {
        Check {
            id: claim.id.into_owned(),
            claim: claim.claim.into_owned(),
            paper: claim.paper.into_owned(),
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
}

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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A row for the tests of the model and the renderers.
    pub(crate) fn row(id: &str, verdict: Verdict, expected: Option<Verdict>, own: bool) -> Check {
        let c = Check::new(
            Claim::owned(id.into(), "a <claim> & more".into(), "paper".into()),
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
}
