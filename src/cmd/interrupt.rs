//! SIGINT and SIGTERM: the first one asks the run to stop (the master checks the flag at every
//! communication point), so the FMUs' unpack directories are removed, the MCAP recording gets
//! its summary and footer, the CSV stays `NAME.csv.partial` (never `NAME.csv`), and the process
//! exits with 128 + the signal number (130, 143). A second signal of either kind terminates at
//! once (the default action), for a run stuck inside one FMU call.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

struct Handlers {
    /// Set by the first signal; handed to the master ([`nsa_master::RunOptions::interrupt`]).
    flag: Arc<AtomicBool>,
    /// The number of the first signal received (0: none).
    signal: Arc<AtomicUsize>,
}

static HANDLERS: OnceLock<Option<Handlers>> = OnceLock::new();

fn install() -> Option<&'static Handlers> {
    HANDLERS
        .get_or_init(|| {
            use signal_hook::consts::{SIGINT, SIGTERM};
            let flag = Arc::new(AtomicBool::new(false));
            let signal = Arc::new(AtomicUsize::new(0));
            for sig in [SIGINT, SIGTERM] {
                // Order matters: the conditional default is registered first, so it sees the
                // flag as it was before this signal (set only by an earlier one).
                signal_hook::flag::register_conditional_default(sig, flag.clone()).ok()?;
                // A later signal terminates the process (above), so the last one recorded
                // here is the first one.
                signal_hook::flag::register_usize(sig, signal.clone(), sig as usize).ok()?;
                signal_hook::flag::register(sig, flag.clone()).ok()?;
            }
            Some(Handlers { flag, signal })
        })
        .as_ref()
}

/// Installs the handlers (once) and returns the flag they set, for the master.
pub fn flag() -> Option<Arc<AtomicBool>> {
    install().map(|h| h.flag.clone())
}

/// The signal received, if any.
pub fn received() -> Option<i32> {
    let h = HANDLERS.get()?.as_ref()?;
    match h.signal.load(Ordering::SeqCst) {
        0 if h.flag.load(Ordering::SeqCst) => Some(signal_hook::consts::SIGINT),
        0 => None,
        s => Some(s as i32),
    }
}

/// The error a command returns when it stopped because of a signal; `main` turns it into
/// the exit status 128 + signal.
#[derive(Debug, thiserror::Error)]
#[error("interrupted by {}{}", signal_name(*.signal), .detail.as_ref().map(|d| format!(": {d}")).unwrap_or_default())]
pub struct Interrupted {
    pub signal: i32,
    pub detail: Option<String>,
}

fn signal_name(s: i32) -> &'static str {
    match s {
        signal_hook::consts::SIGINT => "SIGINT",
        signal_hook::consts::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

impl Interrupted {
    /// The exit status: 128 + the signal number.
    pub fn exit_code(&self) -> u8 {
        (128 + self.signal).clamp(0, 255) as u8
    }
}

/// `Err(Interrupted)` if a signal arrived (call between stages of a long command).
pub fn check(detail: impl FnOnce() -> String) -> Result<(), Interrupted> {
    match received() {
        Some(signal) => Err(Interrupted {
            signal,
            detail: Some(detail()),
        }),
        None => Ok(()),
    }
}
