//! Verification of the closed loop against the Lyapunov predictions of the paper (§4).
//!
//! * [`certify`]: interval-arithmetic certificates of the reduced sampled loop (band
//!   invariance and reaching time over a parameter box), `nsa-cosim verify --certify`.
//! * [`deployed`]: the deployed loop (full joint with its inner loop, estimators, quantised
//!   encoders and torque limit) over a parameter box, by affine-arithmetic reachability.
//! * [`claims`]: the claims table (`nsa-cosim verify`), [`claims::verify`] is the library entry.
//! * [`predictions`]: the closed forms (reaching time, lemma bound, the printed Eq. (23),
//!   boundary layer, ultimate bound, sliding-phase rate, quasi-sliding band), each with the
//!   conditions under which it holds.
//! * [`perturbation`]: the mapping of Eq. (24)–(34) from model errors to the bound d'_max.
//! * [`reduced`]: the reduced sampled closed loop the theorem speaks of, driven by the real
//!   outer TSM law of `nsa_control`, and the five checks of one case.
//! * [`property`]: generated cases (quickcheck `Arbitrary` with shrinking) and the parallel
//!   runner that reports a minimal counterexample.
//! * [`robot`]: each joint of the 3-DOF robot as a reduced loop (inertia factor box and
//!   coupling bound from the model files), generated cases per joint.
//! * [`progress`]: the progress hook of the long stages.
//! * [`shard`]: shard K of N of the generated cases and their bit-exact partial results.
//! * [`mutation`]: the injected bugs the unit tests prove `verify` catches (inert otherwise).
//! * [`full_joint`]: generated cases of the full NSA single joint (real plant), each with an
//!   a-priori prediction on the true s or "not covered" with the reason; `full-joint-generated`.
//! * [`traces`]: the same checks on traces of the full NSA joint (FMU co-simulation through
//!   nsa-master, or the monolithic loop).

#![forbid(unsafe_code)]

pub mod certify;
pub mod claims;
pub mod deployed;
pub mod error;
pub mod full_joint;
pub mod mutation;
pub mod perturbation;
pub mod predictions;
pub mod progress;
pub mod property;
pub mod reduced;
pub mod robot;
pub mod shard;
pub mod traces;

pub use error::VerifyError;
pub use progress::Progress;
