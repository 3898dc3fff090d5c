//! What the host is calling: an FMU that ends the process with `exit()`
//! inside one of its functions (some vendor FMUs do on a licence or solver
//! failure) would otherwise end the host with the FMU's status (often 0)
//! and no message. When `exit()` is called on a thread that is inside an
//! FMU call, an `atexit` handler names the FMU and the call on standard
//! error and ends the process with status 1 (`_exit`, so nothing else
//! runs). Covered: every FMI 2.0 call of [`super::Instance`] (Co-Simulation
//! and Model Exchange), instantiation and freeing included.
//!
//! A program opts in with [`report_exit_inside_fmu_calls`] (`qimpc-cosim`
//! does, first thing): the handler must live in code that is never
//! unloaded, and this crate also runs inside shared libraries (the
//! controller FMU's prediction model) that importers unload, after which a
//! handler registered from them would point at unmapped code at exit.

use std::cell::Cell;

/// The exit status of a process an FMU ended with `exit()` (1: the run
/// failed).
pub const EXIT_STATUS: i32 = 1;

thread_local! {
    /// The FMU (its label, owned by the `Fmu` the call holds alive) and the
    /// function this thread is inside, if any.
    static CURRENT: Cell<Option<(*const str, &'static str)>> = const { Cell::new(None) };
}

/// The marker of one FMU call; dropping it ends the call.
#[must_use]
pub(crate) struct InCall {
    prev: Option<(*const str, &'static str)>,
}

/// Marks this thread as inside `function` of the FMU labelled `fmu` until
/// the returned marker is dropped. `fmu` must outlive the marker.
pub(crate) fn enter(fmu: &str, function: &'static str) -> InCall {
    let prev = CURRENT.with(|c| c.replace(Some((fmu as *const str, function))));
    InCall { prev }
}

impl Drop for InCall {
    fn drop(&mut self) {
        CURRENT.with(|c| c.set(self.prev));
    }
}

/// Registers the handler (once per process; later calls do nothing). Call
/// it from the executable, never from a library that may be unloaded.
pub fn report_exit_inside_fmu_calls() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        #[cfg(unix)]
        // SAFETY: registers a handler of the C signature atexit expects.
        unsafe {
            libc::atexit(at_exit);
        }
    });
}

/// The message for an `exit()` inside `function` of `fmu`.
pub(crate) fn message(fmu: &str, function: &str) -> String {
    format!("error: {fmu} called exit() inside {function}\n")
}

#[cfg(unix)]
extern "C" fn at_exit() {
    // try_with: no panic if this thread's locals are already gone.
    let current = CURRENT.try_with(Cell::get).ok().flatten();
    let text = match current {
        // SAFETY: the label is owned by the Fmu the call holds alive, and
        // the call has not returned (the process ends inside it).
        Some((fmu, function)) => message(unsafe { &*fmu }, function),
        // An exit() on another thread (the host's own, or one the FMU
        // started) is not attributed.
        None => return,
    };
    // SAFETY: writes a valid buffer to standard error, then ends the
    // process at once (no further atexit handlers, no destructors).
    unsafe {
        libc::write(2, text.as_ptr().cast(), text.len());
        libc::_exit(EXIT_STATUS);
    }
}
