//! Every case of tests/data/golden/circuits.json (PennyLane default.qubit)
//! reproduced: readouts to 1e-10, Jacobians to 1e-9, by adjoint and by
//! parameter-shift. New cases in the file are picked up automatically.

mod common;

use common::{golden_dir, max_diff};
use qimpc_sim::circuit::{Circuit, CircuitSpec, Encoding, Entangler, GradientMethod};
use qimpc_sim::sample::ShotRng;
use rand::SeedableRng;
use serde::Deserialize;

#[derive(Deserialize)]
struct Case {
    id: String,
    n_qubits: usize,
    layers: usize,
    encoding: Encoding,
    entangler: Entangler,
    reupload: bool,
    x: Vec<f64>,
    readout_qubits: Vec<usize>,
    params: Vec<f64>,
    expvals: Vec<f64>,
    jacobian_params: Vec<Vec<f64>>,
    jacobian_x: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
struct File {
    cases: Vec<Case>,
}

#[test]
fn golden_circuits_adjoint_and_parameter_shift() {
    let path = golden_dir().join("circuits.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let file: File = serde_json::from_str(&text).expect("circuits.json parses");
    assert!(!file.cases.is_empty(), "no golden cases");
    for case in &file.cases {
        let spec = CircuitSpec {
            n_qubits: case.n_qubits,
            layers: case.layers,
            encoding: case.encoding,
            entangler: case.entangler,
            reupload: case.reupload,
            n_inputs: case.x.len(),
            readout_qubits: case.readout_qubits.clone(),
        };
        let circuit = Circuit::new(&spec).unwrap_or_else(|e| panic!("{}: {e}", case.id));
        let mut ws = circuit.workspace().unwrap();
        let mut z = vec![0.0; case.readout_qubits.len()];
        circuit
            .expvals(&mut ws, &case.x, &case.params, &mut z)
            .unwrap();
        for (a, b) in z.iter().zip(&case.expvals) {
            assert!((a - b).abs() < 1e-10, "{}: readout {a} vs {b}", case.id);
        }
        let mut rng = ShotRng::seed_from_u64(0);
        let mut low = circuit.workspace().unwrap();
        low.force_low_memory();
        for (method, low_memory) in [
            (GradientMethod::Adjoint, false),
            (GradientMethod::Adjoint, true),
            (GradientMethod::ParameterShift, false),
        ] {
            let w = if low_memory { &mut low } else { &mut ws };
            let jac = circuit
                .jacobian(w, method, &case.x, &case.params, 0, &mut rng)
                .unwrap();
            for (a, b) in jac.expvals.iter().zip(&case.expvals) {
                assert!((a - b).abs() < 1e-10, "{} {method:?}: readout", case.id);
            }
            let dp = max_diff(&jac.d_params, &case.jacobian_params);
            let dx = max_diff(&jac.d_x, &case.jacobian_x);
            assert!(dp < 1e-9, "{} {method:?}: d/dparams off by {dp}", case.id);
            assert!(dx < 1e-9, "{} {method:?}: d/dx off by {dx}", case.id);
        }
        // The VJP is the cotangent-weighted sum of the Jacobian rows.
        let cot: Vec<f64> = (0..z.len()).map(|w| 0.5 - w as f64).collect();
        let (mut dp, mut dx) = (vec![0.0; circuit.n_params()], vec![0.0; case.x.len()]);
        circuit
            .vjp(
                &mut ws,
                &case.x,
                &case.params,
                &cot,
                &mut z,
                &mut dp,
                &mut dx,
            )
            .unwrap();
        for (j, d) in dp.iter().enumerate() {
            let e: f64 = cot
                .iter()
                .zip(&case.jacobian_params)
                .map(|(c, r)| c * r[j])
                .sum();
            assert!((d - e).abs() < 1e-9, "{}: vjp d/dparams[{j}]", case.id);
        }
        for (i, d) in dx.iter().enumerate() {
            let e: f64 = cot
                .iter()
                .zip(&case.jacobian_x)
                .map(|(c, r)| c * r[i])
                .sum();
            assert!((d - e).abs() < 1e-9, "{}: vjp d/dx[{i}]", case.id);
        }
    }
}
