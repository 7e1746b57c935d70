//! Stopping a run early, passed in as an argument: no process-wide state.

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A request to stop a grasp episode or a benchmark at its next control period, so that its
/// recording is finished properly. Clones share the request: the command line hands one clone to
/// its Ctrl-C handler and one to the run; a sweep hands one to every worker.
///
/// A token can also *poll* an outside source each time it is checked ([`Cancel::with_poll`]):
/// the Python module polls the interpreter's pending signals, so Ctrl-C stops a long call.
///
/// ```
/// use tg_app::Cancel;
/// let cancel = Cancel::new();
/// let handler = cancel.clone();
/// assert!(!cancel.is_cancelled());
/// handler.cancel(); // e.g. from a signal handler or another thread
/// assert!(cancel.is_cancelled());
/// // A new token for the next run: requests never leak from one run into another.
/// assert!(!Cancel::new().is_cancelled());
/// ```
#[derive(Clone, Default)]
pub struct Cancel {
    requested: Arc<AtomicBool>,
    poll: Option<Arc<dyn Fn() -> bool + Send + Sync>>,
}

impl Cancel {
    /// A token nobody has cancelled yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// A token that also calls `poll` whenever it is checked and counts as cancelled once `poll`
    /// returns `true`. `poll` runs on the thread that checks (every control period of an
    /// episode), so it must be cheap or rate-limit itself.
    pub fn with_poll(poll: impl Fn() -> bool + Send + Sync + 'static) -> Self {
        Self {
            requested: Arc::default(),
            poll: Some(Arc::new(poll)),
        }
    }

    /// Asks every run holding a clone of this token to stop.
    pub fn cancel(&self) {
        self.requested.store(true, Ordering::SeqCst);
    }

    /// Whether a stop was asked for (by [`Cancel::cancel`] or by the poll).
    pub fn is_cancelled(&self) -> bool {
        if self.requested.load(Ordering::Relaxed) {
            return true;
        }
        match &self.poll {
            Some(poll) if poll() => {
                self.cancel();
                true
            }
            _ => false,
        }
    }
}

impl fmt::Debug for Cancel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Cancel")
            .field("cancelled", &self.requested.load(Ordering::Relaxed))
            .field("polls", &self.poll.is_some())
            .finish()
    }
}
