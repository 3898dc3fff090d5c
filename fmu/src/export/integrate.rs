//! Fixed-step integration of a plant over one communication step.

use super::Plant;

/// The integration scheme (the `method` parameter).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// 0: explicit Euler, the paper's discretisation.
    Euler,
    /// 1: classical fourth-order Runge-Kutta.
    Rk4,
}

impl Method {
    /// The scheme for a `method` value; `None` outside {0, 1}.
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            0 => Some(Self::Euler),
            1 => Some(Self::Rk4),
            _ => None,
        }
    }

    /// The `method` value.
    pub fn code(self) -> i32 {
        match self {
            Self::Euler => 0,
            Self::Rk4 => 1,
        }
    }
}

/// The largest number of substeps one communication step may take (about
/// 10 ms of work for the plants here): a larger step is refused with
/// `fmi2Error` rather than keeping the caller waiting.
pub const MAX_SUBSTEPS: usize = 1_000_000;

/// `ceil(h / dt)`, forgiving the rounding of the division (0.3 / 0.1 is
/// 3 substeps, not 4), at least 1. `None` when `h` or `dt` is not positive
/// and finite or the count exceeds [`MAX_SUBSTEPS`].
pub fn substeps(h: f64, dt: f64) -> Option<usize> {
    if !(h.is_finite() && h > 0.0 && dt.is_finite() && dt > 0.0) {
        return None;
    }
    let r = h / dt;
    let near = r.round();
    let n = if (r - near).abs() <= 1e-9 * near.max(1.0) {
        near
    } else {
        r.ceil()
    };
    let n = n.max(1.0);
    (n <= MAX_SUBSTEPS as f64).then_some(n as usize)
}

/// Integrates `x` over a step of length `h` in [`substeps`]`(h, dt)` equal
/// substeps of `method`, with `u` and `p` held constant. On a non-finite
/// state, stops and returns `Err(i)` with the index of the first bad state
/// (`x` then holds the bad values). Panics if `h`/`dt` are invalid (callers
/// check with [`substeps`] first).
pub fn integrate<P: Plant>(
    method: Method,
    x: &mut [f64],
    u: &[f64],
    p: &[f64],
    h: f64,
    dt: f64,
) -> Result<(), usize> {
    let mut scratch = vec![0.0; 5 * x.len()];
    integrate_in::<P>(method, x, u, p, h, dt, &mut scratch)
}

/// [`integrate`] with caller-provided scratch space of `5 * x.len()`.
pub(crate) fn integrate_in<P: Plant>(
    method: Method,
    x: &mut [f64],
    u: &[f64],
    p: &[f64],
    h: f64,
    dt: f64,
    scratch: &mut [f64],
) -> Result<(), usize> {
    let n = substeps(h, dt).expect("step size and dt checked by the caller");
    let hs = h / n as f64;
    let nx = x.len();
    let (k1, rest) = scratch[..5 * nx].split_at_mut(nx);
    let (k2, rest) = rest.split_at_mut(nx);
    let (k3, rest) = rest.split_at_mut(nx);
    let (k4, tmp) = rest.split_at_mut(nx);
    for _ in 0..n {
        match method {
            Method::Euler => {
                P::derivatives(x, u, p, k1);
                for i in 0..nx {
                    x[i] += hs * k1[i];
                }
            }
            Method::Rk4 => {
                P::derivatives(x, u, p, k1);
                for i in 0..nx {
                    tmp[i] = x[i] + 0.5 * hs * k1[i];
                }
                P::derivatives(tmp, u, p, k2);
                for i in 0..nx {
                    tmp[i] = x[i] + 0.5 * hs * k2[i];
                }
                P::derivatives(tmp, u, p, k3);
                for i in 0..nx {
                    tmp[i] = x[i] + hs * k3[i];
                }
                P::derivatives(tmp, u, p, k4);
                for i in 0..nx {
                    x[i] += hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
        }
        if let Some(bad) = x.iter().position(|v| !v.is_finite()) {
            return Err(bad);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substeps_forgive_rounding() {
        assert_eq!(substeps(0.3, 0.1), Some(3));
        assert_eq!(substeps(0.7, 0.1), Some(7));
        assert_eq!(substeps(0.6, 0.2), Some(3));
        assert_eq!(substeps(1.0, 1.0), Some(1));
        assert_eq!(substeps(0.05, 0.1), Some(1));
        assert_eq!(substeps(0.25, 0.1), Some(3));
        assert_eq!(substeps(0.0, 0.1), None);
        assert_eq!(substeps(1e5, 0.1), Some(MAX_SUBSTEPS));
        assert_eq!(substeps(1e5 + 1.0, 0.1), None);
        assert_eq!(substeps(1.0, -0.1), None);
        assert_eq!(substeps(f64::NAN, 0.1), None);
        assert_eq!(substeps(1e300, 1e-300), None);
    }

    #[test]
    fn method_codes_round_trip() {
        for m in [Method::Euler, Method::Rk4] {
            assert_eq!(Method::from_code(m.code()), Some(m));
        }
        assert_eq!(Method::from_code(2), None);
    }
}
