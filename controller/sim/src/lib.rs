//! qimpc-sim: a state-vector simulator for n qubits and the variational
//! circuits qimpc trains, usable on its own (no FMI, no MPC).
//!
//! - the crate root: states of 2^n amplitudes and their checks;
//! - [`kernels`], [`layer`], [`permute`]: gate kernels and layers;
//! - [`sample`]: seeded shot sampling; [`shots`]: shot counts from
//!   Hoeffding's bound; [`threads`]: how a large state is split;
//! - [`circuit`]: the variational circuits, their gradients and drawing.
//!
//! The `qimpc` crate re-exports this crate as `qimpc::sim` (and its
//! [`circuit`] and [`shots`] as `qimpc::circuit`, `qimpc::shots`).
//!
//!
//! The state is a slice of 2^n [`Complex64`] amplitudes in PennyLane's wire
//! order: qubit 0 is the most significant bit of a basis-state index, so
//! qubit q is bit `n - 1 - q` and |q0 q1 ... q_{n-1}> has index
//! `q0 2^{n-1} + ... + q_{n-1}`.
//!
//! [`kernels`] holds stateless gate kernels over such a slice
//! (`apply_rx(state, n, target, theta)`), [`layer`] a layer of gates in few
//! sweeps, [`permute`] the entangling layers in place, [`sample`] the seeded
//! shot sampling, [`threads`] how many threads the kernels split a large
//! state across. [`alloc_state`] refuses a qubit count whose state would not
//! fit in memory with an error instead of aborting.
//!
//! ```
//! use qimpc_sim::{alloc_state, kernels};
//! let mut psi = alloc_state(2).unwrap(); // |00>
//! kernels::apply_h(&mut psi, 2, 0);
//! kernels::apply_cnot(&mut psi, 2, 0, 1); // Bell state
//! let mut z = [0.0; 2];
//! kernels::expval_z_many(&psi, 2, &[0, 1], &mut z);
//! assert!(z[0].abs() < 1e-15 && z[1].abs() < 1e-15);
//! ```

#![deny(missing_docs)]

pub mod circuit;
pub mod kernels;
pub mod layer;
pub mod permute;
pub mod sample;
pub mod shots;
#[cfg(target_arch = "x86_64")]
mod simd;
pub mod threads;

pub use num_complex::Complex64;

/// The largest qubit count accepted at all (2^40 amplitudes = 16 TiB).
pub const MAX_QUBITS: usize = 40;

/// Errors of the simulator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The state vector of `n_qubits` would not fit in memory.
    #[error(
        "{copies} state vector(s) of {n_qubits} qubits need {needed} bytes (2^{n_qubits} \
         amplitudes of 16 bytes each), more than the {available} bytes available"
    )]
    TooManyQubits {
        /// The requested qubit count.
        n_qubits: usize,
        /// How many state vectors were to be held at once.
        copies: usize,
        /// Bytes one state vector needs (saturating).
        needed: u128,
        /// Bytes the allocator or the system reported available.
        available: u128,
    },
    /// A circuit needs at least one qubit.
    #[error("the number of qubits must be at least 1")]
    NoQubits,
}

/// Bytes of one state vector of `n` qubits.
pub fn state_bytes(n: usize) -> u128 {
    if n >= 120 { u128::MAX } else { 16u128 << n }
}

/// Memory the system reports available (`MemAvailable` of /proc/meminfo),
/// if it can be read.
fn mem_available() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Checks that `copies` state vectors of `n` qubits fit in memory.
pub fn check_fits(n: usize, copies: usize) -> Result<(), SimError> {
    if n == 0 {
        return Err(SimError::NoQubits);
    }
    let needed = state_bytes(n).saturating_mul(copies.max(1) as u128);
    let available = if n > MAX_QUBITS {
        0
    } else {
        mem_available().unwrap_or(isize::MAX as u128)
    };
    if n > MAX_QUBITS || needed > available {
        return Err(SimError::TooManyQubits {
            n_qubits: n,
            copies: copies.max(1),
            needed,
            available,
        });
    }
    Ok(())
}

/// Allocates |0...0> on `n` qubits, or says why it cannot.
pub fn alloc_state(n: usize) -> Result<Vec<Complex64>, SimError> {
    let mut psi = alloc_zeroed(n)?;
    psi[0] = Complex64::new(1.0, 0.0);
    Ok(psi)
}

/// Allocates 2^n zero amplitudes, fallibly. The memory comes zeroed from
/// the allocator (calloc: fresh pages of a large state are mapped on first
/// write), so an allocation costs no pass over the state and adds nothing
/// to the resident set until it is used.
pub fn alloc_zeroed(n: usize) -> Result<Vec<Complex64>, SimError> {
    check_fits(n, 1)?;
    let len = 1usize << n;
    let refused = || SimError::TooManyQubits {
        n_qubits: n,
        copies: 1,
        needed: state_bytes(n),
        available: 0,
    };
    let layout = std::alloc::Layout::array::<Complex64>(len).map_err(|_| refused())?;
    // SAFETY: the layout has a non-zero size (n >= 1, checked above).
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) }.cast::<Complex64>();
    if ptr.is_null() {
        return Err(refused());
    }
    // SAFETY: `ptr` was allocated by the global allocator with the layout of
    // `len` Complex64 (the layout a Vec of capacity `len` uses), and all-zero
    // bytes are a valid Complex64 (two 0.0 f64), so all `len` are initialised.
    Ok(unsafe { Vec::from_raw_parts(ptr, len, len) })
}

/// The squared norm sum |a_i|^2.
pub fn norm_sqr(state: &[Complex64]) -> f64 {
    state.iter().map(|a| a.norm_sqr()).sum()
}

/// <a|b> = sum conj(a_i) b_i.
pub fn inner(a: &[Complex64], b: &[Complex64]) -> Complex64 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}
