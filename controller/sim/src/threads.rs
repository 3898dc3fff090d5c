//! How many threads the simulator's kernels split a state across.
//!
//! A kernel over a state of at least [`PAR_MIN_QUBITS`] qubits splits its
//! amplitude range into tasks run on rayon's global pool, by [`threads`]
//! threads at most; below that size, and on a thread inside
//! [`single_threaded`] (a seed worker while seeds run in parallel), it runs
//! on the calling thread as before. The thread count is `--threads`
//! ([`set_threads`]), else `QIMPC_THREADS` ([`from_env`]), else every core.
//!
//! The split never changes a result: a gate pass computes every amplitude
//! the same way whoever runs it, and a reduction sums the same fixed blocks
//! in the same order whatever the thread count, so 1 and 2 threads give
//! bit-identical states, readouts and gradients.

use std::cell::Cell;
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};

use num_complex::Complex64;
use rayon::prelude::*;

/// States of fewer qubits than this run on one thread (a pass over 2^17
/// amplitudes takes well under a millisecond: splitting does not pay).
pub const PAR_MIN_QUBITS: usize = 18;

/// The environment variable of the default thread count.
pub const ENV: &str = "QIMPC_THREADS";

/// 0: not set.
static THREADS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static SINGLE: Cell<bool> = const { Cell::new(false) };
}

/// The thread count the kernels use on large states.
pub fn threads() -> usize {
    match THREADS.load(Ordering::Relaxed) {
        0 => from_env()
            .ok()
            .flatten()
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        t => t,
    }
}

/// Sets the thread count (at least 1). A binary sizes rayon's global pool
/// to the same count, so that no more threads than this ever run.
pub fn set_threads(t: usize) {
    THREADS.store(t.max(1), Ordering::Relaxed);
}

/// `QIMPC_THREADS`: None when unset or empty, an error naming the variable
/// when it is not a whole number >= 1.
pub fn from_env() -> Result<Option<usize>, String> {
    match std::env::var(ENV) {
        Err(_) => Ok(None),
        Ok(v) if v.trim().is_empty() => Ok(None),
        Ok(v) => match v.trim().parse::<usize>() {
            Ok(t) if t >= 1 => Ok(Some(t)),
            _ => Err(format!("{ENV}={v:?} is not a whole number >= 1")),
        },
    }
}

/// Runs `f` with the kernels of this thread on this thread alone (the
/// worker of one seed while several seeds run in parallel: one thread per
/// seed, no oversubscription).
pub fn single_threaded<R>(f: impl FnOnce() -> R) -> R {
    let before = SINGLE.with(|s| s.replace(true));
    let out = f();
    SINGLE.with(|s| s.set(before));
    out
}

/// How many threads a kernel over `n` qubits may use from this thread.
pub(crate) fn split(n: usize) -> usize {
    if n < PAR_MIN_QUBITS || SINGLE.with(Cell::get) {
        1
    } else {
        threads()
    }
}

/// Calls `f` on contiguous ranges covering `0..units`, in parallel when
/// `par > 1` (four ranges per thread, so a busy core is balanced by
/// stealing). The ranges are disjoint; what `f` computes for a unit must
/// not depend on the range it comes in.
pub(crate) fn for_ranges(units: usize, par: usize, f: impl Fn(Range<usize>) + Sync) {
    if par <= 1 || units <= 1 {
        return f(0..units);
    }
    let tasks = (4 * par).min(units);
    (0..tasks).into_par_iter().for_each(|t| {
        f(t * units / tasks..(t + 1) * units / tasks);
    });
}

/// Calls `f(index, chunk)` on every `len`-sized chunk of `state`, in
/// parallel when `par > 1`.
pub(crate) fn for_chunks(
    state: &mut [Complex64],
    len: usize,
    par: usize,
    f: impl Fn(usize, &mut [Complex64]) + Sync,
) {
    if par <= 1 {
        state
            .chunks_exact_mut(len)
            .enumerate()
            .for_each(|(i, c)| f(i, c));
    } else {
        let per = (state.len() / len).div_ceil(4 * par).max(1);
        state
            .par_chunks_mut(len * per)
            .enumerate()
            .for_each(|(t, big)| {
                for (i, c) in big.chunks_exact_mut(len).enumerate() {
                    f(t * per + i, c)
                }
            });
    }
}

/// `f(i)` for every `i` in `0..units`, collected in order, in parallel when
/// `par > 1` (a reduction then sums the results in this fixed order).
pub(crate) fn map_units<T: Send>(
    units: usize,
    par: usize,
    f: impl Fn(usize) -> T + Sync,
) -> Vec<T> {
    if par <= 1 {
        (0..units).map(f).collect()
    } else {
        (0..units).into_par_iter().map(&f).collect()
    }
}

/// A state slice shared by tasks that write disjoint index sets of it.
#[derive(Clone, Copy)]
pub(crate) struct Shared {
    ptr: *mut Complex64,
    len: usize,
}

// SAFETY: `Shared` is only handed to tasks that touch disjoint index sets
// (every user states why), while the slice it came from is borrowed
// mutably for the tasks' whole lifetime.
unsafe impl Send for Shared {}
// SAFETY: as for Send.
unsafe impl Sync for Shared {}

impl Shared {
    pub(crate) fn new(state: &mut [Complex64]) -> Self {
        Self {
            ptr: state.as_mut_ptr(),
            len: state.len(),
        }
    }

    /// The sub-slice `off..off + len`.
    ///
    /// # Safety
    /// No other live reference may overlap it (the caller's tasks use
    /// disjoint index sets), and the source slice must outlive it.
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn slice(&self, off: usize, len: usize) -> &mut [Complex64] {
        assert!(off + len <= self.len, "sub-slice out of the state");
        // SAFETY: in bounds (asserted); exclusivity is the caller's promise.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(off), len) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_cover_every_unit_once() {
        for par in [1, 2, 3] {
            for units in [0, 1, 5, 64, 1000] {
                let seen: Vec<AtomicUsize> = (0..units).map(|_| AtomicUsize::new(0)).collect();
                for_ranges(units, par, |r| {
                    r.for_each(|i| {
                        seen[i].fetch_add(1, Ordering::Relaxed);
                    })
                });
                assert!(seen.iter().all(|s| s.load(Ordering::Relaxed) == 1));
            }
        }
    }

    #[test]
    fn single_threaded_is_scoped_to_the_call() {
        assert_eq!(split(PAR_MIN_QUBITS - 1), 1);
        single_threaded(|| assert_eq!(split(30), 1));
        assert!(!SINGLE.with(Cell::get));
    }
}
