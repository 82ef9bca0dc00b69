//! The deployed loop, proved or refuted a priori: rigorous affine-arithmetic reachability of
//! the exact sampled map of the controller and the plant as shipped.
//!
//! * [`affine`]: the affine arithmetic (outward rounded, on [`crate::certify::interval::Num`]).
//! * [`plant`], [`controller`]: the plant's and the controller's arithmetic over `Num`,
//!   operation for operation.
//! * [`single_joint`]: the experiment-1 loop's sample as one generic step.

pub mod affine;
pub mod controller;
pub mod gain;
pub mod plant;
pub mod reach;
pub mod reduce;
pub mod refute;
pub mod rows;
pub mod single_joint;

/// `f` over `items` on up to `threads` threads (each takes the next item; scoped threads, no
/// pool), results in the items' order: the same whatever the thread count.
pub fn parallel_map<T: Sync, R: Send, E: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> Result<R, E> + Sync,
) -> Result<Vec<R>, E> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<Result<R, E>>>> =
        Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, items.len().max(1)) {
            s.spawn(|| loop {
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
