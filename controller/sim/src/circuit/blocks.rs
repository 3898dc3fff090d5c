//! The block-local ansatz: zones in blocks of k, one small circuit per block
//! (the section 1 circuit of algorithm.md on k + 2h qubits), coupled to the
//! neighbouring blocks through a halo: the `blocks` policy design.
//!
//! Block b owns zones b k .. b k + k - 1 (the last block fewer when k does
//! not divide K). Its circuit encodes the zones b k - h .. b k + k + h - 1
//! on qubits 0..k+2h-1 (a zone past either end of the row is encoded as
//! xh = 0, the target) and reads out `<Z>` on the qubits h.. of the zones it
//! owns: each control sees its own block and h neighbours on either side.
//! Parameters are per block (`shared = false`: 3 (k + 2h) L per block,
//! concatenated in block order) or one set for every block (`shared =
//! true`: 3 (k + 2h) L in all, a translation-invariant policy whose size
//! does not grow with K).
//!
//! Gradients are each block circuit's own ([`Circuit::vjp_from_readouts`],
//! any [`GradientMethod`]); d/dxh of a halo zone adds into that zone.

use std::fmt::Write as _;

use super::{
    Circuit, CircuitError, CircuitSpec, Encoding, Entangler, GradientMethod, SpsaSettings,
    Workspace, check_len,
};
use crate::sample::ShotRng;

/// The description of a block-local ansatz.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockSpec {
    /// Number of zones K (encoded values = controls).
    pub zones: usize,
    /// Zones per block k.
    pub block: usize,
    /// Neighbour zones encoded on either side h.
    pub halo: usize,
    /// One parameter set for every block.
    pub shared: bool,
    /// Layers L of each block circuit.
    pub layers: usize,
    /// Encoding of each block circuit.
    pub encoding: Encoding,
    /// Entangler of each block circuit.
    pub entangler: Entangler,
    /// Re-encode before every layer.
    pub reupload: bool,
}

impl BlockSpec {
    /// Qubits of one block circuit, k + 2h.
    pub fn block_qubits(&self) -> usize {
        self.block + 2 * self.halo
    }

    /// Number of blocks, ceil(K / k).
    pub fn n_blocks(&self) -> usize {
        self.zones.div_ceil(self.block.max(1))
    }

    /// The circuit of a block owning `owned` zones.
    pub fn block_spec(&self, owned: usize) -> CircuitSpec {
        let n = self.block_qubits();
        CircuitSpec {
            n_qubits: n,
            layers: self.layers,
            encoding: self.encoding,
            entangler: self.entangler,
            reupload: self.reupload,
            n_inputs: n,
            readout_qubits: (self.halo..self.halo + owned).collect(),
        }
    }

    /// Parameters of one block, 3 (k + 2h) L.
    pub fn block_params(&self) -> usize {
        3 * self.block_qubits() * self.layers
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        if self.shared {
            self.block_params()
        } else {
            self.block_params() * self.n_blocks()
        }
    }

    /// Checks the description, naming the field at fault.
    pub fn validate(&self) -> Result<(), CircuitError> {
        let invalid = |field, reason: String| Err(CircuitError::Invalid { field, reason });
        if self.zones == 0 {
            return invalid(
                "n_inputs",
                "the blocks design needs at least one zone".into(),
            );
        }
        if self.block == 0 {
            return invalid("block", "must be at least 1".into());
        }
        if self.halo > 64 {
            return invalid("halo", format!("{} is more than 64 zones", self.halo));
        }
        self.block_spec(self.block.min(self.zones)).validate()?;
        if self.n_params() > 1 << 24 {
            return invalid("layers", "more than 2^24 parameters".into());
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
struct Part {
    circuit: Circuit,
    ws: Workspace,
    /// the first zone it owns, and how many
    first: usize,
    owned: usize,
    xh: Vec<f64>,
    z: Vec<f64>,
    dp: Vec<f64>,
    dx: Vec<f64>,
}

/// A compiled block-local ansatz with the workspaces of its blocks.
#[derive(Debug, Clone)]
pub struct BlockCircuit {
    spec: BlockSpec,
    parts: Vec<Part>,
}

impl BlockCircuit {
    /// Validates and compiles `spec`.
    pub fn new(spec: &BlockSpec) -> Result<Self, CircuitError> {
        spec.validate()?;
        let mut parts = Vec::new();
        for b in 0..spec.n_blocks() {
            let first = b * spec.block;
            let owned = spec.block.min(spec.zones - first);
            let circuit = Circuit::new(&spec.block_spec(owned))?;
            let ws = circuit.workspace()?;
            let n = spec.block_qubits();
            parts.push(Part {
                xh: vec![0.0; n],
                z: vec![0.0; owned],
                dp: vec![0.0; circuit.n_params()],
                dx: vec![0.0; n],
                circuit,
                ws,
                first,
                owned,
            });
        }
        Ok(Self {
            spec: spec.clone(),
            parts,
        })
    }

    /// The description.
    pub fn spec(&self) -> &BlockSpec {
        &self.spec
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.spec.n_params()
    }

    /// Number of block circuits.
    pub fn n_blocks(&self) -> usize {
        self.parts.len()
    }

    /// The circuit of the first block.
    pub fn first_circuit(&self) -> &Circuit {
        &self.parts[0].circuit
    }

    /// Sets the SPSA settings of every block.
    pub fn set_spsa(&mut self, spsa: &SpsaSettings) -> Result<(), CircuitError> {
        self.parts
            .iter_mut()
            .try_for_each(|p| p.ws.set_spsa(spsa.clone()))
    }

    /// Sets the SPSA optimiser step of every block.
    pub fn set_spsa_step(&mut self, k: u64) {
        self.parts.iter_mut().for_each(|p| p.ws.set_spsa_step(k));
    }

    /// Circuit executions of one gradient by `method` (every block's).
    pub fn executions(&self, method: GradientMethod, spsa: &SpsaSettings) -> u64 {
        self.parts
            .iter()
            .map(|p| method.executions_with(&p.circuit, spsa))
            .sum()
    }

    fn range(&self, b: usize) -> std::ops::Range<usize> {
        let p = self.spec.block_params();
        if self.spec.shared {
            0..p
        } else {
            b * p..(b + 1) * p
        }
    }

    fn load(spec: &BlockSpec, part: &mut Part, x: &[f64]) {
        Self::load_into(spec, part.first, x, &mut part.xh);
    }

    /// The inputs of the block whose first zone is `first`.
    fn load_into(spec: &BlockSpec, first: usize, x: &[f64], xh: &mut [f64]) {
        let h = spec.halo as isize;
        for (q, v) in xh.iter_mut().enumerate() {
            let zone = first as isize - h + q as isize;
            *v = if zone >= 0 && (zone as usize) < spec.zones {
                x[zone as usize]
            } else {
                0.0
            };
        }
    }

    fn check(&self, x: &[f64], params: &[f64]) -> Result<(), CircuitError> {
        check_len("x", self.spec.zones, x.len())?;
        check_len("params", self.n_params(), params.len())
    }

    /// Readouts (sampled with `shots > 0`), one per zone, into `z`.
    pub fn expvals(
        &mut self,
        x: &[f64],
        params: &[f64],
        shots: u64,
        rng: &mut ShotRng,
        z: &mut [f64],
    ) -> Result<(), CircuitError> {
        self.check(x, params)?;
        check_len("out", self.spec.zones, z.len())?;
        for b in 0..self.parts.len() {
            let r = self.range(b);
            let part = &mut self.parts[b];
            Self::load(&self.spec, part, x);
            part.circuit.expvals_sampled(
                &mut part.ws,
                &part.xh,
                &params[r],
                shots,
                rng,
                &mut part.z,
            )?;
            z[part.first..part.first + part.owned].copy_from_slice(&part.z);
        }
        Ok(())
    }

    /// The VJP by `method`: the readouts into `z`; `cot_of(c, z_c)` gives
    /// the cotangent of zone c's readout; the gradients of sum_c cot_c z_c
    /// go into `d_params` and `d_x`.
    #[allow(clippy::too_many_arguments)]
    pub fn vjp(
        &mut self,
        method: GradientMethod,
        x: &[f64],
        params: &[f64],
        shots: u64,
        rng: &mut ShotRng,
        z: &mut [f64],
        mut cot_of: impl FnMut(usize, f64) -> f64,
        d_params: &mut [f64],
        d_x: &mut [f64],
    ) -> Result<(), CircuitError> {
        self.check(x, params)?;
        check_len("readouts out", self.spec.zones, z.len())?;
        check_len("d_params", self.n_params(), d_params.len())?;
        check_len("d_x", self.spec.zones, d_x.len())?;
        d_params.fill(0.0);
        d_x.fill(0.0);
        let h = self.spec.halo as isize;
        for b in 0..self.parts.len() {
            let r = self.range(b);
            let part = &mut self.parts[b];
            Self::load(&self.spec, part, x);
            let first = part.first;
            part.circuit.vjp_from_readouts(
                &mut part.ws,
                method,
                &part.xh,
                &params[r.clone()],
                shots,
                rng,
                &mut part.z,
                |zb, cot| {
                    for (i, (c, &zi)) in cot.iter_mut().zip(zb).enumerate() {
                        *c = cot_of(first + i, zi);
                    }
                },
                &mut part.dp,
                &mut part.dx,
            )?;
            z[first..first + part.owned].copy_from_slice(&part.z);
            for (d, g) in d_params[r].iter_mut().zip(&part.dp) {
                *d += g;
            }
            for (q, g) in part.dx.iter().enumerate() {
                let zone = first as isize - h + q as isize;
                if zone >= 0 && (zone as usize) < self.spec.zones {
                    d_x[zone as usize] += g;
                }
            }
        }
        Ok(())
    }

    /// Every block's circuit drawn in `qml.draw`'s layout, each under a
    /// line naming the zones its qubits encode and read out.
    pub fn draw(
        &self,
        x: &[f64],
        params: &[f64],
        decimals: Option<usize>,
    ) -> Result<String, CircuitError> {
        self.check(x, params)?;
        let mut out = String::new();
        for (b, part) in self.parts.iter().enumerate() {
            let mut xh = vec![0.0; self.spec.block_qubits()];
            Self::load_into(&self.spec, part.first, x, &mut xh);
            let h = self.spec.halo;
            let _ = writeln!(
                out,
                "block {b}: qubit q encodes zone {} + q (xh = 0 past the ends), reads out zones {}..{}",
                part.first as isize - h as isize + 1,
                part.first + 1,
                part.first + part.owned,
            );
            out.push_str(&part.circuit.draw(&xh, &params[self.range(b)], decimals)?);
        }
        Ok(out)
    }

    /// What the drawing shows, for `circuit.txt`.
    pub fn caption(&self, seed: u64, trained: bool) -> String {
        let s = &self.spec;
        format!(
            "# The block-local policy circuits of seed {seed}: {k} zones in {b} blocks of {blk}, \
             each a {q}-qubit circuit with a halo of {h} zone(s) per side;\n\
             # {l} layers, {params} parameters ({shared}). Rot angles: {what}.\n\n",
            k = s.zones,
            b = self.parts.len(),
            blk = s.block,
            q = s.block_qubits(),
            h = s.halo,
            l = s.layers,
            params = s.n_params(),
            shared = if s.shared {
                "one set shared by every block"
            } else {
                "one set per block"
            },
            what = if trained {
                "the parameters after training"
            } else {
                "the initial parameters (the run did not train)"
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn spec(zones: usize, block: usize, halo: usize, shared: bool) -> BlockSpec {
        BlockSpec {
            zones,
            block,
            halo,
            shared,
            layers: 2,
            encoding: Encoding::Rxyz,
            entangler: Entangler::Ring,
            reupload: false,
        }
    }

    #[test]
    fn each_block_equals_its_own_circuit_on_its_halo_of_zones() {
        let s = spec(7, 3, 1, false);
        let mut bc = BlockCircuit::new(&s).unwrap();
        assert_eq!((bc.n_blocks(), bc.n_params()), (3, 3 * 5 * 2 * 3));
        let x: Vec<f64> = (0..7).map(|i| 0.1 * i as f64 - 0.3).collect();
        let p: Vec<f64> = (0..bc.n_params()).map(|j| (j as f64 * 0.7).sin()).collect();
        let mut rng = ShotRng::seed_from_u64(0);
        let mut z = vec![0.0; 7];
        bc.expvals(&x, &p, 0, &mut rng, &mut z).unwrap();
        // block 2 owns zone 6 only; it encodes zones 5, 6, 7, 8, 9 (7.. past the end)
        let last = Circuit::new(&s.block_spec(1)).unwrap();
        let mut ws = last.workspace().unwrap();
        let mut want = [0.0];
        last.expvals(&mut ws, &[x[5], x[6], 0.0, 0.0, 0.0], &p[60..90], &mut want)
            .unwrap();
        assert!((want[0] - z[6]).abs() < 1e-14);
    }

    #[test]
    fn the_vjp_equals_central_differences_shared_or_not() {
        for shared in [false, true] {
            let s = spec(5, 2, 1, shared);
            let mut bc = BlockCircuit::new(&s).unwrap();
            let x: Vec<f64> = (0..5).map(|i| 0.2 * i as f64 - 0.4).collect();
            let p: Vec<f64> = (0..bc.n_params()).map(|j| (j as f64 * 1.3).cos()).collect();
            let cot: Vec<f64> = (0..5).map(|i| 1.0 - 0.3 * i as f64).collect();
            let mut rng = ShotRng::seed_from_u64(0);
            let mut f = |bc: &mut BlockCircuit, x: &[f64], p: &[f64]| {
                let mut z = vec![0.0; 5];
                bc.expvals(x, p, 0, &mut rng, &mut z).unwrap();
                z.iter().zip(&cot).map(|(a, b)| a * b).sum::<f64>()
            };
            let (mut z, mut dp, mut dx) = (vec![0.0; 5], vec![0.0; bc.n_params()], vec![0.0; 5]);
            let mut r2 = ShotRng::seed_from_u64(0);
            bc.vjp(
                GradientMethod::Adjoint,
                &x,
                &p,
                0,
                &mut r2,
                &mut z,
                |c, _| cot[c],
                &mut dp,
                &mut dx,
            )
            .unwrap();
            let h = 1e-6;
            for j in 0..p.len() {
                let (mut a, mut b) = (p.clone(), p.clone());
                a[j] += h;
                b[j] -= h;
                let fd = (f(&mut bc, &x, &a) - f(&mut bc, &x, &b)) / (2.0 * h);
                assert!(
                    (fd - dp[j]).abs() < 1e-8,
                    "shared {shared} param {j}: {} vs {fd}",
                    dp[j]
                );
            }
            for i in 0..5 {
                let (mut a, mut b) = (x.clone(), x.clone());
                a[i] += h;
                b[i] -= h;
                let fd = (f(&mut bc, &a, &p) - f(&mut bc, &b, &p)) / (2.0 * h);
                assert!(
                    (fd - dx[i]).abs() < 1e-8,
                    "shared {shared} x {i}: {} vs {fd}",
                    dx[i]
                );
            }
        }
    }
}
