//! Amplitude encoding of K values on log2 K + 1 qubits (the paper's
//! Lemma 6), a layered ansatz, and projector readouts written as sums of
//! Pauli Z words: the `amplitude` policy design.
//!
//! - Qubits: n = ceil(log2 max(K, m)) + 1, an *index* register (qubits
//!   0..n-2) and a *value* qubit n-1 (the least significant bit).
//! - Encoding (a state preparation, `qml.StatePrep`):
//!   |psi_0> = K^{-1/2} sum_i |i> (cos phi_i |0> + sin phi_i |1>),
//!   phi_i = pi/4 (xh_i + 1), amplitude 0 past zone K. Each value keeps its
//!   own unit-norm pair, so nothing is lost to the normalisation (a plain
//!   amplitude vector proportional to xh would forget its common mode).
//! - Ansatz: L layers of Rot(phi, theta, omega) on every qubit, then the
//!   entangler (`ring`, `chain`, `none`, as section 1 of algorithm.md);
//!   parameters j = 3 (l n + q) + k, 3 n L in all.
//! - Readouts: the value qubit's Z given index c,
//!   z_c = <Pi_c (x) Z_v> / <Pi_c>, Pi_c = |c><c| on the index register,
//!   c = 0..m-1, always in [-1, 1]. Numerator and denominator are sums of
//!   Pauli Z words, 2^{-(n-1)} sum_S (-1)^{|S & c|} <Z^S (x) Z_v> and the
//!   same without Z_v, over the Z words S of the index register: all of
//!   them commute, so one measurement setting serves every control. With
//!   the ansatz at the identity, z_c = cos 2 phi_c = -sin(pi xh_c / 2): a
//!   proportional controller per zone to start from. (z_c = 0 when index c
//!   holds no probability at all.)
//!
//! Gradients: the adjoint sweep of the diagonal observable
//! O = sum_c cot_c (Pi_c (x) (Z_v - z_c)) / <Pi_c> (the derivative of the
//! quotient, fixed at the forward pass) gives d/dtheta, and its state at
//! the start, lambda_0 = V^dagger O V psi_0, gives d/dxh through the real
//! amplitudes of psi_0 (`df/da_b = 2 Re lambda_0[b]`).

use std::f64::consts::PI;

use num_complex::Complex64;

use super::{Circuit, CircuitError, CircuitSpec, Encoding, Entangler, check_finite, check_len};
use crate::kernels;

/// A gate of the ansatz.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Gate {
    /// RY (`y = true`) or RZ on qubit `q` with angle params[j].
    R {
        y: bool,
        q: usize,
        j: usize,
    },
    Cnot(usize, usize),
}

/// The number of qubits the design needs for `values` encoded values and
/// `readouts` controls: ceil(log2 max) + 1.
pub fn qubits_for(values: usize, readouts: usize) -> usize {
    let k = values.max(readouts).max(1);
    (usize::BITS - (k - 1).leading_zeros()) as usize + 1
}

/// A compiled amplitude-encoded circuit with its buffers.
#[derive(Debug, Clone)]
pub struct AmplitudeCircuit {
    n: usize,
    values: usize,
    readouts: usize,
    layers: usize,
    entangler: Entangler,
    gates: Vec<Gate>,
    psi: Vec<Complex64>,
    lam: Vec<Complex64>,
    tmp: Vec<Complex64>,
}

impl AmplitudeCircuit {
    /// `values` encoded values (K), `readouts` controls (m), `layers` L.
    pub fn new(
        values: usize,
        readouts: usize,
        layers: usize,
        entangler: Entangler,
    ) -> Result<Self, CircuitError> {
        let invalid = |field, reason: String| CircuitError::Invalid { field, reason };
        if values == 0 {
            return Err(invalid(
                "n_inputs",
                "amplitude encoding needs at least one value".into(),
            ));
        }
        if readouts == 0 {
            return Err(invalid(
                "readout_qubits",
                "at least one readout is needed".into(),
            ));
        }
        if layers == 0 {
            return Err(invalid("layers", "must be at least 1".into()));
        }
        let n = qubits_for(values, readouts);
        if n > crate::MAX_QUBITS {
            return Err(invalid(
                "n_inputs",
                format!("{values} values need {n} qubits"),
            ));
        }
        if (3 * n).checked_mul(layers).is_none_or(|p| p > 1 << 24) {
            return Err(invalid(
                "layers",
                format!("{layers} layers are more than 2^24 parameters"),
            ));
        }
        crate::check_fits(n, 3)?;
        let mut gates = Vec::new();
        for l in 0..layers {
            for q in 0..n {
                let j = 3 * (l * n + q);
                gates.push(Gate::R { y: false, q, j });
                gates.push(Gate::R {
                    y: true,
                    q,
                    j: j + 1,
                });
                gates.push(Gate::R {
                    y: false,
                    q,
                    j: j + 2,
                });
            }
            if n > 1 && entangler != Entangler::None {
                for q in 0..n - 1 {
                    gates.push(Gate::Cnot(q, q + 1));
                }
                if entangler == Entangler::Ring && n > 2 {
                    gates.push(Gate::Cnot(n - 1, 0));
                }
            }
        }
        let zeros = || vec![Complex64::new(0.0, 0.0); 1 << n];
        Ok(Self {
            n,
            values,
            readouts,
            layers,
            entangler,
            gates,
            psi: zeros(),
            lam: zeros(),
            tmp: zeros(),
        })
    }

    /// Number of qubits n.
    pub fn n_qubits(&self) -> usize {
        self.n
    }

    /// Number of parameters, 3 n L.
    pub fn n_params(&self) -> usize {
        3 * self.n * self.layers
    }

    /// Number of encoded values K.
    pub fn n_inputs(&self) -> usize {
        self.values
    }

    /// Number of readouts m.
    pub fn n_readouts(&self) -> usize {
        self.readouts
    }

    /// The ansatz as a circuit of the `qubit-per-state` kind without
    /// inputs (for its drawing and its description).
    pub fn ansatz_spec(&self) -> CircuitSpec {
        CircuitSpec {
            n_qubits: self.n,
            layers: self.layers,
            encoding: Encoding::Ry,
            entangler: self.entangler,
            reupload: false,
            n_inputs: 0,
            readout_qubits: vec![self.n - 1],
        }
    }

    fn forward(&mut self, x: &[f64], params: &[f64]) -> Result<(), CircuitError> {
        check_len("x", self.values, x.len())?;
        check_len("params", self.n_params(), params.len())?;
        check_finite("x", x)?;
        check_finite("params", params)?;
        let norm = 1.0 / (self.values as f64).sqrt();
        self.psi.fill(Complex64::new(0.0, 0.0));
        for (i, &v) in x.iter().enumerate() {
            let (s, c) = (PI / 4.0 * (v + 1.0)).sin_cos();
            self.psi[2 * i] = Complex64::new(c * norm, 0.0);
            self.psi[2 * i + 1] = Complex64::new(s * norm, 0.0);
        }
        for &g in &self.gates {
            apply(&mut self.psi, self.n, g, params, 1.0);
        }
        Ok(())
    }

    /// The probabilities of index c with the value qubit at 0 and at 1.
    fn pair(&self, c: usize) -> (f64, f64) {
        (self.psi[2 * c].norm_sqr(), self.psi[2 * c + 1].norm_sqr())
    }

    fn read(&self, z: &mut [f64]) {
        for (c, zc) in z.iter_mut().enumerate() {
            let (p0, p1) = self.pair(c);
            *zc = if p0 + p1 > 0.0 {
                (p0 - p1) / (p0 + p1)
            } else {
                0.0
            };
        }
    }

    /// The readouts z_c = <Pi_c (x) Z_v> / <Pi_c> at inputs x and parameters.
    pub fn expvals(
        &mut self,
        x: &[f64],
        params: &[f64],
        z: &mut [f64],
    ) -> Result<(), CircuitError> {
        check_len("out", self.readouts, z.len())?;
        self.forward(x, params)?;
        self.read(z);
        Ok(())
    }

    /// The adjoint VJP: the readouts into `z`, then `cot_of(c, z_c)` gives
    /// the cotangent of readout c, and the gradients of sum_c cot_c z_c go
    /// into `d_params` and `d_x`.
    pub fn vjp(
        &mut self,
        x: &[f64],
        params: &[f64],
        z: &mut [f64],
        mut cot_of: impl FnMut(usize, f64) -> f64,
        d_params: &mut [f64],
        d_x: &mut [f64],
    ) -> Result<(), CircuitError> {
        check_len("readouts out", self.readouts, z.len())?;
        check_len("d_params", self.n_params(), d_params.len())?;
        check_len("d_x", self.values, d_x.len())?;
        self.forward(x, params)?;
        self.read(z);
        let k = self.values as f64;
        self.lam.fill(Complex64::new(0.0, 0.0));
        for (c, &zc) in z.iter().enumerate() {
            let (p0, p1) = self.pair(c);
            let w = cot_of(c, zc);
            if p0 + p1 > 0.0 {
                let w = w / (p0 + p1);
                self.lam[2 * c] = self.psi[2 * c] * (w * (1.0 - zc));
                self.lam[2 * c + 1] = self.psi[2 * c + 1] * (-w * (1.0 + zc));
            }
        }
        d_params.fill(0.0);
        let n = self.n;
        for &g in self.gates.iter().rev() {
            if let Gate::R { y, q, j } = g {
                // d/da <psi|O|psi> = Im <lam| P |psi> for exp(-i a P / 2)
                self.tmp.copy_from_slice(&self.psi);
                if y {
                    kernels::apply_mat2(&mut self.tmp, n, q, &PAULI_Y);
                } else {
                    let one = Complex64::new(1.0, 0.0);
                    kernels::apply_diag(&mut self.tmp, n, q, one, -one);
                }
                let dot: Complex64 = self
                    .lam
                    .iter()
                    .zip(&self.tmp)
                    .map(|(l, t)| l.conj() * t)
                    .sum();
                d_params[j] += dot.im;
            }
            apply(&mut self.psi, n, g, params, -1.0);
            apply(&mut self.lam, n, g, params, -1.0);
        }
        // psi is psi_0 again; lam = V^dagger O V psi_0
        let norm = 1.0 / k.sqrt();
        for (i, (d, &v)) in d_x.iter_mut().zip(x).enumerate() {
            let (s, c) = (PI / 4.0 * (v + 1.0)).sin_cos();
            let da0 = -s * PI / 4.0 * norm;
            let da1 = c * PI / 4.0 * norm;
            *d = 2.0 * (self.lam[2 * i].re * da0 + self.lam[2 * i + 1].re * da1);
        }
        Ok(())
    }

    /// The circuit as text: the state preparation |Psi(x)> on every wire,
    /// then the ansatz in `qml.draw`'s layout (`<Z>` marks the value qubit
    /// the projector readouts end on).
    pub fn draw(
        &self,
        x: &[f64],
        params: &[f64],
        decimals: Option<usize>,
    ) -> Result<String, CircuitError> {
        check_len("x", self.values, x.len())?;
        let ansatz = Circuit::new(&self.ansatz_spec())?;
        let body = ansatz.draw(&[], params, decimals)?;
        let mut out = String::new();
        for (i, line) in body.lines().enumerate() {
            let label = format!("{i}: ");
            match line.strip_prefix(&label).filter(|_| i < self.n) {
                Some(rest) => {
                    let corner = match i {
                        0 if self.n == 1 => "─|Ψ⟩",
                        0 => "╭|Ψ⟩",
                        i if i + 1 == self.n => "╰|Ψ⟩",
                        _ => "├|Ψ⟩",
                    };
                    out.push_str(&format!("{label}─{corner}{rest}\n"));
                }
                None => {
                    out.push_str(line);
                    out.push('\n');
                }
            }
        }
        Ok(out)
    }

    /// What the drawing shows, for `circuit.txt`.
    pub fn caption(&self, seed: u64, trained: bool) -> String {
        format!(
            "# The amplitude-encoded policy circuit of seed {seed}:\n\
             # {k} values on {n} qubits (index register 0..{last}, value qubit {v}): \
             |Psi> = K^-1/2 sum_i |i>(cos phi_i |0> + sin phi_i |1>), phi_i = pi/4 (xh_i + 1);\n\
             # {l} layers of Rot + {ent}; control c reads z_c = <Pi_c (x) Z_{v}> / <Pi_c> \
             (sums of 2^{idx} Pauli Z words). Rot angles: {what}.\n\n",
            k = self.values,
            n = self.n,
            last = self.n.saturating_sub(2),
            v = self.n - 1,
            idx = self.n - 1,
            l = self.layers,
            ent = match self.entangler {
                Entangler::Ring => "ring",
                Entangler::Chain => "chain",
                Entangler::None => "no entangler",
            },
            what = if trained {
                "the parameters after training"
            } else {
                "the initial parameters (the run did not train)"
            },
        )
    }
}

const PAULI_Y: kernels::Mat2 = [
    [Complex64::new(0.0, 0.0), Complex64::new(0.0, -1.0)],
    [Complex64::new(0.0, 1.0), Complex64::new(0.0, 0.0)],
];

/// Applies gate `g` (its angle times `sign`: -1 undoes a rotation; a CNOT
/// is its own inverse).
fn apply(state: &mut [Complex64], n: usize, g: Gate, params: &[f64], sign: f64) {
    match g {
        Gate::R { y: true, q, j } => kernels::apply_ry(state, n, q, sign * params[j]),
        Gate::R { y: false, q, j } => kernels::apply_rz(state, n, q, sign * params[j]),
        Gate::Cnot(c, t) => kernels::apply_cnot(state, n, c, t),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qubits_are_log2_of_the_values_plus_one() {
        let got: Vec<usize> = [1, 2, 3, 4, 5, 8, 9, 16, 24, 32, 33]
            .iter()
            .map(|&k| qubits_for(k, k))
            .collect();
        assert_eq!(got, [1, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7]);
    }

    #[test]
    fn at_the_identity_each_readout_is_minus_sin_of_its_own_value() {
        let mut c = AmplitudeCircuit::new(5, 5, 1, Entangler::None).unwrap();
        let x = [0.3, -0.7, 0.0, 1.0, -0.2];
        let mut z = [0.0; 5];
        c.expvals(&x, &vec![0.0; c.n_params()], &mut z).unwrap();
        for (zc, xc) in z.iter().zip(&x) {
            assert!((zc + (PI * xc / 2.0).sin()).abs() < 1e-14, "{z:?}");
        }
    }

    #[test]
    fn the_projector_readout_is_the_sum_of_its_pauli_words() {
        let mut c = AmplitudeCircuit::new(6, 6, 2, Entangler::Ring).unwrap();
        let x = [0.3, -0.7, 0.1, 0.9, -0.2, 0.5];
        let p: Vec<f64> = (0..c.n_params()).map(|j| 0.37 * j as f64 - 1.1).collect();
        let mut z = [0.0; 6];
        c.expvals(&x, &p, &mut z).unwrap();
        let n = c.n_qubits();
        let words = 1usize << (n - 1);
        for (cz, &zc) in z.iter().enumerate() {
            let mut sum = 0.0;
            for s in 0..words {
                // <Z^S (x) Z_v>: the parity of basis index b over S and v
                let mask = (s << 1) | 1;
                let w: f64 = c
                    .psi
                    .iter()
                    .enumerate()
                    .map(|(b, a)| {
                        a.norm_sqr()
                            * if (b & mask).count_ones() % 2 == 0 {
                                1.0
                            } else {
                                -1.0
                            }
                    })
                    .sum();
                sum += if (s & cz).count_ones() % 2 == 0 {
                    w
                } else {
                    -w
                };
            }
            let mut den = 0.0;
            for s in 0..words {
                let mask = s << 1;
                let w: f64 = c
                    .psi
                    .iter()
                    .enumerate()
                    .map(|(b, a)| {
                        a.norm_sqr()
                            * if (b & mask).count_ones() % 2 == 0 {
                                1.0
                            } else {
                                -1.0
                            }
                    })
                    .sum();
                den += if (s & cz).count_ones() % 2 == 0 {
                    w
                } else {
                    -w
                };
            }
            let want = sum / den;
            assert!(
                (want - zc).abs() < 1e-12,
                "readout {cz}: {zc} vs words {want}"
            );
        }
    }

    #[test]
    fn the_adjoint_vjp_equals_central_differences() {
        let mut c = AmplitudeCircuit::new(3, 3, 2, Entangler::Ring).unwrap();
        let x = vec![0.3, -0.7, 0.4];
        let p: Vec<f64> = (0..c.n_params()).map(|j| 0.29 * j as f64 - 0.8).collect();
        let cot = [0.7, -1.3, 0.4];
        let f = |c: &mut AmplitudeCircuit, x: &[f64], p: &[f64]| {
            let mut z = [0.0; 3];
            c.expvals(x, p, &mut z).unwrap();
            z.iter().zip(&cot).map(|(a, b)| a * b).sum::<f64>()
        };
        let (mut z, mut dp, mut dx) = ([0.0; 3], vec![0.0; c.n_params()], vec![0.0; 3]);
        c.vjp(&x, &p, &mut z, |i, _| cot[i], &mut dp, &mut dx)
            .unwrap();
        let h = 1e-6;
        for j in 0..p.len() {
            let (mut a, mut b) = (p.clone(), p.clone());
            a[j] += h;
            b[j] -= h;
            let fd = (f(&mut c, &x, &a) - f(&mut c, &x, &b)) / (2.0 * h);
            assert!((fd - dp[j]).abs() < 1e-8, "param {j}: {} vs {fd}", dp[j]);
        }
        for i in 0..3 {
            let (mut a, mut b) = (x.clone(), x.clone());
            a[i] += h;
            b[i] -= h;
            let fd = (f(&mut c, &a, &p) - f(&mut c, &b, &p)) / (2.0 * h);
            assert!((fd - dx[i]).abs() < 1e-8, "x {i}: {} vs {fd}", dx[i]);
        }
    }
}
