//! The claims table: each claim of the paper with what it says, what we computed, what the
//! co-simulation (or the reduced loop) measured, and a verdict.
//!
//! Verdicts: *holds*; *holds after correction* (true once the derivation error we name is
//! fixed); *does not hold*. A check is *expected* to end with a given verdict (e.g. the printed
//! Eq. (23) is expected not to hold); the run fails (non-zero exit of `verify`) when a check
//! whose expected verdict is holds / holds after correction ends as does not hold, or when a
//! claim we expect to refute is not refuted. The experiment comparisons against the paper's
//! numbers are informational (our plant parameters are assumptions, see models/*.toml): they
//! never fail the run. *Undecided*: the analysis neither proves nor refutes the claim; the row
//! says why, and names the `verify --certify` row that decides the deployed loop where one does.
//!
//! Every row has a basis ([`Basis`]: a-priori = our prediction from declared quantities only,
//! or informational), a tightness (measured/predicted) and units; a row with a stated factor
//! (`min_tightness`) also fails when its prediction is looser than that. `own_prediction`
//! rows that do not hold fail `verify --strict` ([`ClaimsReport::strict_failures`]), informational
//! ones included; [`render::junit`] writes one JUnit testcase per row.
//!
//! The module by role:
//! * [`model`]: the rows ([`Check`], [`Verdict`], [`Basis`]) and the report ([`ClaimsReport`]);
//! * [`catalogue`]: the claim texts (id, claim, what the paper says) and the notes;
//! * [`text`]: the number formatter of the tables ([`text::num`]) and the shared phrases;
//! * [`render`]: markdown, JSON, JUnit and the files `verify` writes, and the certificates'
//!   JSON and summary;
//! * `run` ([`verify`], [`verify_with_cases`], [`add_certificates`]) and `context` (the
//!   options, the trace runner, the single-joint runs the sections share);
//! * `sections`: the builders of each section of the table, one file each, which turn the
//!   results of the analyses (`crate::reduced`, `crate::traces`, `crate::robot`, …) into rows.
//!
//! The analyses know nothing of rows; no module here is imported by one it imports
//! (`tests/layout.rs` checks the whole crate).

pub mod catalogue;
mod context;
pub mod model;
pub mod render;
mod run;
mod sections;
pub mod text;

pub use context::VerifyOptions;
pub use model::{Basis, Check, ClaimsReport, PlotTrace, Verdict};
pub use run::{add_certificates, verify, verify_with_cases};
pub use sections::certificates::rows as certificate_rows;
pub use sections::deployed::{add_deployed, DeployedCost};
