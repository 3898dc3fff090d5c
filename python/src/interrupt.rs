//! Long calls that Ctrl-C stops: the work runs on a thread of its own with
//! the GIL released while the calling thread polls for signals (and calls
//! back into Python between polls). A SIGINT sets the work's stop flag; the
//! work ends at its next check and the `KeyboardInterrupt` is raised after
//! it returned, with whatever it kept.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use pyo3::prelude::*;

/// How often the calling thread looks for signals.
const POLL: Duration = Duration::from_millis(10);
/// Polls between two calls of `tick`.
const POLLS_PER_TICK: usize = 10;

/// What [`interruptible`] returns: the work's result and the error that
/// stopped it (Ctrl-C's `KeyboardInterrupt`, or one `tick` raised).
pub struct Interrupted<T> {
    /// The work's own result.
    pub result: T,
    /// Raise this after handling `result` (it stopped the work).
    pub raised: Option<PyErr>,
}

/// Runs `work(stop)` with the GIL released; `tick(finished)` is called with
/// the GIL about every 100 ms and once more when the work has ended. A
/// SIGINT (or an error from `tick`) sets `stop`; every signal the
/// interpreter receives while the work runs is looked at, whenever it
/// arrives (a signal that came before is pending and seen at the first
/// poll). A panic of the work is a `RuntimeError`.
pub fn interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(Arc<AtomicBool>) -> T + Send,
    mut tick: impl FnMut(bool) -> PyResult<()>,
) -> PyResult<Interrupted<T>> {
    let stop = Arc::new(AtomicBool::new(false));
    let mut raised: Option<PyErr> = None;
    let joined = std::thread::scope(|scope| {
        let flag = stop.clone();
        let worker = scope.spawn(move || work(flag));
        loop {
            let finished = py.detach(|| {
                for _ in 0..POLLS_PER_TICK {
                    if worker.is_finished() {
                        return true;
                    }
                    std::thread::sleep(POLL);
                }
                worker.is_finished()
            });
            // Looked at on every round, also after a first error: a
            // signal is never left pending for the caller's next line.
            if let Err(e) = py.check_signals() {
                stop.store(true, Ordering::SeqCst);
                raised.get_or_insert(e);
            }
            if let Err(e) = tick(finished) {
                stop.store(true, Ordering::SeqCst);
                raised.get_or_insert(e);
            }
            if finished {
                break;
            }
        }
        py.detach(|| worker.join())
    });
    match joined {
        Ok(result) => Ok(Interrupted { result, raised }),
        Err(_) => Err(pyo3::exceptions::PyRuntimeError::new_err(
            "the call panicked (a bug: please report it)",
        )),
    }
}
