//! Progress of the long stages of a verification run (the generated cases, the trace runs),
//! reported to whoever asks: the CLI draws a bar on stderr, a library caller may log it or
//! ignore it. The hook never changes a result: cases are counted as they finish, and the
//! order of the results is fixed by their index, not by when they finished.

use std::fmt;
use std::sync::Arc;

type Hook = dyn Fn(&str, usize, usize) + Send + Sync;

/// A progress hook `(stage, done, total)`; [`Progress::default`] reports nothing.
#[derive(Clone, Default)]
pub struct Progress(Option<Arc<Hook>>);

impl Progress {
    /// A hook that receives `(stage, done, total)` after each unit of work of a stage.
    pub fn new(f: impl Fn(&str, usize, usize) + Send + Sync + 'static) -> Progress {
        Progress(Some(Arc::new(f)))
    }

    /// Reports `done` of `total` units of `stage`.
    pub fn report(&self, stage: &str, done: usize, total: usize) {
        if let Some(f) = &self.0 {
            f(stage, done, total);
        }
    }
}

impl fmt::Debug for Progress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if self.0.is_some() {
            "Progress(hook)"
        } else {
            "Progress(none)"
        })
    }
}

/// Progress hooks are not part of what a run computes: two options that differ only in
/// their hook describe the same run.
impl PartialEq for Progress {
    fn eq(&self, _: &Progress) -> bool {
        true
    }
}
