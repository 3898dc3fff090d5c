//! The scalable policy designs against PennyLane
//! (tests/data/golden/scalable.json, from bench/golden_scalable.py):
//! readouts to 1e-10, Jacobians in the parameters and the inputs to 1e-9,
//! at the circuit level (adjoint; the blocks also by parameter shift) and
//! through the VQC policy (the design chosen in its config, the Jacobians
//! by one VJP per control).

mod common;

use common::{golden_dir, max_diff};
use qimpc::circuit::amplitude::AmplitudeCircuit;
use qimpc::circuit::blocks::{BlockCircuit, BlockSpec};
use qimpc::circuit::{Encoding, Entangler, GradientMethod};
use qimpc::sim::sample::ShotRng;
use qimpc::vqc::{Design, VqcConfig, VqcPolicy};
use rand::SeedableRng;
use serde::Deserialize;

#[derive(Deserialize)]
struct Case {
    id: String,
    design: String,
    #[serde(default)]
    values: usize,
    #[serde(default)]
    zones: usize,
    #[serde(default)]
    block: usize,
    #[serde(default)]
    halo: usize,
    #[serde(default)]
    shared: bool,
    layers: usize,
    #[serde(default)]
    encoding: Option<Encoding>,
    entangler: Entangler,
    x: Vec<f64>,
    params: Vec<f64>,
    expvals: Vec<f64>,
    jacobian_params: Vec<Vec<f64>>,
    jacobian_x: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
struct File {
    cases: Vec<Case>,
}

fn cases() -> Vec<Case> {
    let path = golden_dir().join("scalable.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let file: File = serde_json::from_str(&text).expect("scalable.json parses");
    assert!(
        file.cases.len() >= 8,
        "the golden file has {} cases",
        file.cases.len()
    );
    file.cases
}

fn block_spec(c: &Case) -> BlockSpec {
    BlockSpec {
        zones: c.zones,
        block: c.block,
        halo: c.halo,
        shared: c.shared,
        layers: c.layers,
        encoding: c.encoding.expect("a blocks case names its encoding"),
        entangler: c.entangler,
        reupload: false,
    }
}

fn check(id: &str, what: &str, c: &Case, z: &[f64], jp: &[Vec<f64>], jx: &[Vec<f64>]) {
    let dz = z
        .iter()
        .zip(&c.expvals)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dz < 1e-10, "{id} {what}: readouts differ by {dz:e}");
    let dp = max_diff(jp, &c.jacobian_params);
    assert!(dp < 1e-9, "{id} {what}: d/dparams differs by {dp:e}");
    let dx = max_diff(jx, &c.jacobian_x);
    assert!(dx < 1e-9, "{id} {what}: d/dx differs by {dx:e}");
}

/// Jacobian rows by one VJP per readout with a unit cotangent.
fn rows(
    m: usize,
    p: usize,
    k: usize,
    mut vjp: impl FnMut(usize, &mut [f64], &mut [f64], &mut [f64]),
) -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let (mut z, mut jp, mut jx) = (vec![0.0; m], Vec::new(), Vec::new());
    for c in 0..m {
        let (mut dp, mut dx) = (vec![0.0; p], vec![0.0; k]);
        vjp(c, &mut z, &mut dp, &mut dx);
        jp.push(dp);
        jx.push(dx);
    }
    (z, jp, jx)
}

#[test]
fn amplitude_and_block_circuits_reproduce_pennylane() {
    let (mut amp, mut blk) = (0, 0);
    for c in cases() {
        match c.design.as_str() {
            "amplitude" => {
                amp += 1;
                let mut a =
                    AmplitudeCircuit::new(c.values, c.values, c.layers, c.entangler).unwrap();
                assert_eq!(a.n_params(), c.params.len(), "{}", c.id);
                let (z, jp, jx) = rows(c.values, c.params.len(), c.values, |w, z, dp, dx| {
                    a.vjp(&c.x, &c.params, z, |i, _| f64::from(i == w), dp, dx)
                        .unwrap()
                });
                check(&c.id, "adjoint", &c, &z, &jp, &jx);
            }
            "blocks" => {
                blk += 1;
                let mut b = BlockCircuit::new(&block_spec(&c)).unwrap();
                assert_eq!(b.n_params(), c.params.len(), "{}", c.id);
                for method in [GradientMethod::Adjoint, GradientMethod::ParameterShift] {
                    let mut rng = ShotRng::seed_from_u64(0);
                    let (z, jp, jx) = rows(c.zones, c.params.len(), c.zones, |w, z, dp, dx| {
                        b.vjp(
                            method,
                            &c.x,
                            &c.params,
                            0,
                            &mut rng,
                            z,
                            |i, _| f64::from(i == w),
                            dp,
                            dx,
                        )
                        .unwrap()
                    });
                    check(&c.id, &format!("{method:?}"), &c, &z, &jp, &jx);
                }
            }
            other => panic!("{}: unknown design {other}", c.id),
        }
    }
    assert!(
        amp >= 4 && blk >= 4,
        "{amp} amplitude and {blk} blocks cases"
    );
}

#[test]
fn the_policy_with_each_design_has_the_golden_jacobians_times_the_action_map() {
    for c in cases() {
        let k = c.x.len();
        // u = -100 + (z + 1)/2 * 200 = 100 z: du/dz = 100
        let mut cfg = VqcConfig::new(1, (0..k).collect(), vec![-100.0; k], vec![100.0; k]);
        cfg.layers = c.layers;
        cfg.entangler = c.entangler;
        // the state is x + 1 so that the normalisation (x - 1) / 1 is checked too
        cfg.offset = vec![1.0; k];
        match c.design.as_str() {
            "amplitude" => cfg.design = Design::Amplitude,
            _ => {
                cfg.design = Design::Blocks;
                cfg.block = c.block;
                cfg.halo = c.halo;
                cfg.shared = c.shared;
                cfg.encoding = c.encoding.unwrap();
            }
        }
        let mut pi = VqcPolicy::new(cfg).unwrap_or_else(|e| panic!("{}: {e}", c.id));
        let x: Vec<f64> = c.x.iter().map(|v| v + 1.0).collect();
        let jac = pi.try_jacobian(&x, &c.params).unwrap();
        let z: Vec<f64> = jac.u.iter().map(|u| u / 100.0).collect();
        let scale = |m: &[Vec<f64>]| -> Vec<Vec<f64>> {
            m.iter()
                .map(|r| r.iter().map(|v| v / 100.0).collect())
                .collect()
        };
        check(
            &c.id,
            "policy",
            &c,
            &z,
            &scale(&jac.du_dtheta),
            &scale(&jac.du_dx),
        );
        let drawing = pi.draw(&x, &c.params, Some(2)).unwrap();
        assert!(drawing.contains("Rot("), "{}: {drawing}", c.id);
    }
}
