//! Ctrl-C during a long call: the interpreter's pending signals polled from the Rust loop.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pyo3::prelude::*;
use tg_app::Cancel;

/// How often a running call re-takes the GIL to look for a signal: prompt for a person at the
/// keyboard, negligible against a 1 kHz episode (one check per 50 control periods of wall time).
const POLL_INTERVAL: Duration = Duration::from_millis(50);

/// A cancellation token for a call that runs with the GIL released: every [`POLL_INTERVAL`] it
/// runs the interpreter's signal handlers (`PyErr_CheckSignals`, which only acts on the main
/// thread, where Ctrl-C arrives); when one raises (`KeyboardInterrupt`), the token is cancelled
/// and the exception kept in the returned slot, for the call to raise once the run has ended.
pub(crate) fn signal_cancel() -> (Cancel, Arc<Mutex<Option<PyErr>>>) {
    let raised: Arc<Mutex<Option<PyErr>>> = Arc::default();
    let slot = raised.clone();
    let last = Mutex::new(Instant::now());
    let cancel = Cancel::with_poll(move || {
        let Ok(mut last) = last.lock() else {
            return false;
        };
        if last.elapsed() < POLL_INTERVAL {
            return false;
        }
        *last = Instant::now();
        match Python::attach(|py| py.check_signals()) {
            Ok(()) => false,
            Err(e) => {
                if let Ok(mut slot) = slot.lock() {
                    slot.get_or_insert(e);
                }
                true
            }
        }
    });
    (cancel, raised)
}

/// The exception a signal handler raised during the call, if any.
pub(crate) fn take_raised(raised: &Mutex<Option<PyErr>>) -> Option<PyErr> {
    raised.lock().ok().and_then(|mut slot| slot.take())
}
