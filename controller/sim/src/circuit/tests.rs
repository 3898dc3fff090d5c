use super::*;

#[test]
fn block_matrix_equals_the_product_of_the_gate_matrices() {
    let angles = [0.3, -1.7, 2.9, 0.45, -0.05, 4.0];
    let gates = vec![
        Gate::H,
        Gate::R(Axis::Y, 0),
        Gate::R(Axis::X, 1),
        Gate::R(Axis::Z, 2),
        Gate::R(Axis::Z, 3),
        Gate::R(Axis::Y, 4),
        Gate::R(Axis::Z, 5),
    ];
    let block = Block { qubit: 0, gates };
    let mut want = kernels::mat_identity();
    for &g in &block.gates {
        want = kernels::mat_mul(&gate_matrix(g, &angles), &want);
    }
    let got = block_matrix(&block, &angles);
    for (a, b) in got.iter().flatten().zip(want.iter().flatten()) {
        assert!((a - b).norm() < 1e-15, "{got:?} vs {want:?}");
    }
}

/// The small-state gather is the in-place entangler, amplitude for
/// amplitude.
#[test]
fn gathered_entangler_equals_the_in_place_one() {
    for n in 1..=7 {
        for entangler in [Entangler::Ring, Entangler::Chain] {
            let spec = CircuitSpec {
                n_qubits: n,
                layers: 1,
                encoding: Encoding::Ry,
                entangler,
                reupload: false,
                n_inputs: 0,
                readout_qubits: vec![0],
            };
            let c = Circuit::new(&spec).unwrap();
            let Some(p) = c.final_entangler() else {
                continue;
            };
            let psi: Vec<Complex64> = (0..1 << n)
                .map(|i| Complex64::new(i as f64, -(i as f64) / 3.0))
                .collect();
            let (mut got, mut want, mut buf) = (psi.clone(), psi, Vec::new());
            c.entangle(&mut got, &mut buf, p);
            permute::apply_entangler_in_place(&mut want, n, p, false);
            assert_eq!(got, want, "n = {n}, {entangler:?}");
        }
    }
}

/// The memo gives block_matrix's bits whichever angles changed since
/// the last call (none, some, all, a sign of zero), on every block of
/// a reuploading circuit.
#[test]
fn memoised_blocks_equal_block_matrix_to_the_bit() {
    let spec = CircuitSpec {
        n_qubits: 3,
        layers: 3,
        encoding: Encoding::Rxyz,
        entangler: Entangler::Ring,
        reupload: true,
        n_inputs: 2,
        readout_qubits: vec![0],
    };
    let c = Circuit::new(&spec).unwrap();
    let mut memo = BlockMemo::new(c.slots.len(), c.blocks.len());
    let mut angles: Vec<f64> = (0..c.slots.len()).map(|j| 0.3 * j as f64 - 2.0).collect();
    for round in 0..6 {
        match round {
            1 => {}
            2 => angles[0] += 0.1,
            3 => angles.iter_mut().for_each(|a| *a *= -1.5),
            4 => angles[1] = -0.0,
            _ => angles[1] = 0.0,
        }
        for (k, b) in c.blocks.iter().enumerate() {
            let (got, want) = (memo.matrix(k, b, &angles), block_matrix(b, &angles));
            for (x, y) in got.iter().flatten().zip(want.iter().flatten()) {
                assert_eq!(x.re.to_bits(), y.re.to_bits(), "round {round} block {k}");
                assert_eq!(x.im.to_bits(), y.im.to_bits(), "round {round} block {k}");
            }
        }
    }
}
