//! Shot counts from Hoeffding's inequality (algorithm.md section 2).
//!
//! For M independent +-1 outcomes (range 2), the sample mean is within eps
//! of its expectation with probability at least 1 - delta once
//! M >= 2 ln(2/delta) / eps^2.

/// Errors of [`hoeffding_shots`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShotsError {
    /// `epsilon` outside (0, 2].
    #[error("`epsilon` must be in (0, 2], got {0}")]
    Epsilon(f64),
    /// `delta` outside (0, 1).
    #[error("`delta` must be in (0, 1), got {0}")]
    Delta(f64),
    /// The bound exceeds u64.
    #[error("epsilon {0} and delta {1} need more than 2^64 shots")]
    TooMany(f64, f64),
}

/// The smallest M with M >= 2 ln(2/delta) / eps^2.
///
/// ```
/// // eps = 0.1, delta = 0.05: 2 ln 40 / 0.01 = 737.8 -> 738 shots
/// assert_eq!(qimpc_sim::shots::hoeffding_shots(0.1, 0.05).unwrap(), 738);
/// ```
pub fn hoeffding_shots(epsilon: f64, delta: f64) -> Result<u64, ShotsError> {
    if !(epsilon > 0.0 && epsilon <= 2.0) {
        return Err(ShotsError::Epsilon(epsilon));
    }
    if !(delta > 0.0 && delta < 1.0) {
        return Err(ShotsError::Delta(delta));
    }
    let m = (2.0 * (2.0 / delta).ln() / (epsilon * epsilon)).ceil();
    if m >= u64::MAX as f64 {
        return Err(ShotsError::TooMany(epsilon, delta));
    }
    Ok((m as u64).max(1))
}

/// The eps that M shots guarantee at confidence 1 - delta:
/// eps = sqrt(2 ln(2/delta) / M).
pub fn hoeffding_epsilon(shots: u64, delta: f64) -> f64 {
    (2.0 * (2.0 / delta).ln() / shots as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bound_and_its_inverse() {
        for (eps, delta) in [(0.1, 0.05), (0.01, 0.01), (0.5, 0.2)] {
            let m = hoeffding_shots(eps, delta).unwrap();
            assert!(hoeffding_epsilon(m, delta) <= eps);
            assert!(hoeffding_epsilon(m - 1, delta) > eps || m == 1);
        }
        assert!(matches!(
            hoeffding_shots(0.0, 0.1),
            Err(ShotsError::Epsilon(_))
        ));
        assert!(matches!(
            hoeffding_shots(0.1, 1.0),
            Err(ShotsError::Delta(_))
        ));
        assert!(matches!(
            hoeffding_shots(f64::NAN, 0.1),
            Err(ShotsError::Epsilon(_))
        ));
    }
}
