//! The deployed loop, proved or refuted a priori: rigorous affine-arithmetic reachability of
//! the exact sampled map of the controller and the plant as shipped (single joint, experiment 1).
//!
//! * [`affine`]: the affine arithmetic (outward rounded, on [`crate::certify::interval::Num`]).
//! * [`plant`], [`controller`]: the plant's and the controller's arithmetic over `Num`,
//!   operation for operation.
//! * [`single_joint`]: the experiment-1 loop's sample as one generic step; at f64 it is
//!   `Plant` + `Controller` (and `Experiment::run`) bit for bit over 12 s (tested).
//! * [`reduce`], [`reach`]: the reachability over the horizon (order reduction, bookkeeping of
//!   which element makes an enclosure wide, the limits met).
//! * [`refute`]: the real plant over a box, and violations proved by point runs.
//! * [`wave`]: the held disturbance sequences of point runs and simulations.
//! * [`gain`]: the controller's torque change per encoder count, proved at a state.
//! * [`robot_joints`]: the robot rows' evidence (the reduced per-joint prediction, the real
//!   robot over the box, from the attraction offsets and with the first-sample fault).
//! * [`robot_step`]: the 3-DOF robot's deployed step over [`robot_step::Trig`] (bitwise the
//!   real loop at f64, tested); [`robot_proof`]: a counterexample of the full robot proved
//!   with point enclosures and replayed through the real plant; [`robot_reach`]: the robot
//!   step's box reachability from rest (where it stops); [`robot_layer`]: the law's boundary
//!   layer checked on the deployed robot from rest (an exit proved with point enclosures and
//!   replayed).
//! * [`theory`]: the reduced-loop certificate's band for the row's gains checked on the
//!   deployed single joint (an exit from it proved with point enclosures and replayed).
//! * [`rows`]: the rows `deployed-single-joint-tsm` and `-tsm-optimised`: declared box,
//!   verdict, two-sided comparison. Library entry [`rows::analyse`]; `cargo run --release -p
//!   nsa-verification --example deployed` prints both.
//!
//! # What the analysis shows for the shipped single-joint laws
//! Neither row is certified; both are refuted against the theory's band ([`theory`]: the
//! deployed loop leaves the reduced-loop certificate's |s| ≤ S_t after entering it, at
//! t = 0.431 s for `tsm` and 0.607 s for `tsm-optimised`, proved and replayed). No band is
//! certified for one reason the analysis measures: one count of the 2^17 link encoder moves
//! the motor torque command by 0.18 N m
//! (`tsm`) and 0.20 N m (`tsm-optimised`), 61 % and 67 % of τ_max (proved with point
//! enclosures at the nominal run's state at t = 2 s): the count changes ė by λ_l Δ_l/T_s, the
//! TSM law's gain on ė inside the boundary layer ((α̃ + β̃/δ)β + α)/β ≈ 80 (109) turns it into
//! τ_k*, the inverse spring curve into φ*, the drive's 1/f = R1R2 = 200 into θ_r*, and K_p into
//! torque. Under any sound model of the encoder (reading = x + Δ[w − 1, w], |w| ≤ 8.572σ, and
//! even for w = 0, the quantisation alone), the reachable motor states therefore span the
//! torque limit and the inner loop's clamp within a few samples of any state, and no affine
//! enclosure of the saturated, clamped motor side stays bounded: from the experiment's start
//! the enclosure stops at t ≈ 0.03–0.09 s whatever the reduction (keep 60/200 symbols, axis or
//! principal-axes box); from the nominal state at t = 2 s taken as a point it stops after 2–17
//! samples, and even a point run with the experiment's own noise (rounding only) stops after
//! 150–200 samples, because the law's surface gain β + χγ|ė|^(γ−1) has an infinite slope at
//! ė = 0 (a width w of ė becomes ~χγ√w) and quantiser straddles then cascade. The real plant
//! over the box (its corners × seeds 1–3 × ±D constant and square waves, 73 cases) stays at
//! |e| ≤ 1.4 mrad (`tsm`) and 1.3 mrad (`tsm-optimised`) in the window and never diverges,
//! so there is no divergence; `tsm` meets the torque limit in the window in 33 of
//! the cases, `tsm-optimised` in all 73, with the inner clamp active in 60.
//!
//! # What it shows for the robot's joints
//! The three from-rest rows are refuted against the law's own promise ([`robot_layer`]: the
//! boundary layer |s_i| ≤ δ_i, in which s_i starts at rest, is left by every joint at a point
//! of the box with noise within the encoders' bound, proved and replayed). No band is certified (the reduced per-joint prediction has no fixed point for the shipped
//! gains on joints 2 and 3, and the robot step's reachability over the box, [`robot_reach`], stops in its first
//! sample at the motor friction: the readings' set spans a count, the torque command the
//! limit), so the certified region of attraction is empty. Joint 2's failure to recover from 20 mrad is
//! proved on the full robot ([`robot_proof`]): |e₂(0.5 s)| ∈ [9.904, 9.907] mrad > 5 mrad for
//! a noise sequence within the encoders' bound, confirmed by the real plant (a 60 mrad cycle).

pub mod affine;
pub mod controller;
pub mod gain;
pub mod plant;
pub mod reach;
pub mod reduce;
pub mod refute;
pub mod robot_joints;
pub mod robot_layer;
pub mod robot_proof;
pub mod robot_reach;
pub mod robot_step;
pub mod rows;
pub mod single_joint;
pub mod theory;
pub mod wave;

/// `f` over `items` on up to `threads` threads (each takes the next item; scoped threads, no
/// pool), results in the items' order: the same whatever the thread count. The workers run
/// under the caller's mutant ([`crate::mutation`]).
pub fn parallel_map<T: Sync, R: Send, E: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> Result<R, E> + Sync,
) -> Result<Vec<R>, E> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let next = AtomicUsize::new(0);
    let mutant = crate::mutation::current();
    let out: Mutex<Vec<Option<Result<R, E>>>> =
        Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, items.len().max(1)) {
            s.spawn(|| loop {
                crate::mutation::set(mutant);
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= items.len() {
                    break;
                }
                let r = f(&items[i]);
                out.lock().unwrap_or_else(|p| p.into_inner())[i] = Some(r);
            });
        }
    });
    out.into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .map(|r| r.expect("every item is mapped"))
        .collect()
}
