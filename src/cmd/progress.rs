//! Progress of the CLI's long stages on stderr: a bar on a terminal, and one line per tenth of
//! the work otherwise (CI logs, pipes), so that a long verification or tuning never looks hung.

use std::io::IsTerminal;
use std::sync::{Arc, Mutex};

/// The state of the stage being shown.
struct Shown {
    stage: String,
    bar: Option<indicatif::ProgressBar>,
    last_tenth: usize,
}

/// A `(stage, done, total)` sink printing to stderr; `total` 0 means "unknown" (a counter).
#[derive(Clone)]
pub struct StageProgress {
    prefix: &'static str,
    shown: Arc<Mutex<Option<Shown>>>,
    terminal: bool,
}

impl StageProgress {
    pub fn new(prefix: &'static str) -> StageProgress {
        StageProgress {
            prefix,
            shown: Arc::new(Mutex::new(None)),
            terminal: std::io::stderr().is_terminal(),
        }
    }

    pub fn report(&self, stage: &str, done: usize, total: usize) {
        let mut guard = self.shown.lock().unwrap_or_else(|p| p.into_inner());
        if guard.as_ref().is_none_or(|s| s.stage != stage) {
            if let Some(bar) = guard.take().and_then(|s| s.bar) {
                bar.finish_and_clear();
            }
            let bar = self.terminal.then(|| {
                let bar = if total > 0 {
                    indicatif::ProgressBar::new(total as u64)
                } else {
                    indicatif::ProgressBar::new_spinner()
                };
                let style = if total > 0 {
                    "{prefix} {msg} {bar:30} {pos}/{len} {elapsed} (eta {eta})"
                } else {
                    "{prefix} {msg} {pos} {elapsed}"
                };
                bar.set_style(
                    indicatif::ProgressStyle::with_template(style)
                        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                bar.set_prefix(format!("{}:", self.prefix));
                bar.set_message(stage.to_string());
                bar
            });
            if !self.terminal {
                let of = if total > 0 {
                    format!(" ({total})")
                } else {
                    String::new()
                };
                eprintln!("{}: {stage}{of} ...", self.prefix);
            }
            *guard = Some(Shown {
                stage: stage.to_string(),
                bar,
                last_tenth: 0,
            });
        }
        let Some(s) = guard.as_mut() else { return };
        match &s.bar {
            Some(bar) => {
                bar.set_position(done as u64);
                if total > 0 && done >= total {
                    bar.finish_and_clear();
                    eprintln!("{}: {stage}: {done}/{total} done", self.prefix);
                }
            }
            None if total > 0 => {
                let tenth = done * 10 / total;
                if tenth > s.last_tenth {
                    s.last_tenth = tenth;
                    eprintln!("{}: {stage}: {done}/{total}", self.prefix);
                }
            }
            None => {}
        }
    }

    /// The same sink as the verification crate's hook.
    pub fn verification_hook(&self) -> nsa_verification::Progress {
        let me = self.clone();
        nsa_verification::Progress::new(move |stage, done, total| me.report(stage, done, total))
    }
}
