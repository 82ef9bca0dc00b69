//! Verification of the closed loop against the Lyapunov predictions of the paper (§4).
//!
//! * [`predictions`]: the closed forms (reaching time, lemma bound, the printed Eq. (23),
//!   boundary layer, ultimate bound, sliding-phase rate, quasi-sliding band), each with the
//!   conditions under which it holds.

pub mod predictions;
