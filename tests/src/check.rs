//! Checks shared by the per-plant tests (`tests/tests/plant_<id>.rs`):
//! the variable table against plants.md, the FMU against the plant's own
//! Rust integration (directly and through fmpy), convergence orders.
//!
//! Generic over the plant type so that each test binary links only its own
//! plant crate.

use fmu::abi::fmi2Status::fmi2OK;
use fmu::export::{Causality, Method, Plant, Role, description, integrate};

use crate::raw::{Fmi2, Log};

/// What plants.md says about one variable.
#[derive(Debug, Clone, Copy)]
pub enum Spec {
    /// A state: unit and default start value.
    State(&'static str, f64),
    /// An input: unit, min, max (start 0).
    Input(&'static str, f64, f64),
    /// A parameter: unit and default.
    Param(&'static str, f64),
}

/// Asserts that `P`'s variables are exactly `rows` (names, kinds, units,
/// defaults, bounds) plus the generated `<state>_start` and `method`, that
/// the XML says the same, and that `DefaultExperiment` is (stop, step).
pub fn assert_table<P: Plant>(rows: &[(&str, Spec)], stop: f64, step: f64) {
    let d = description::<P>();
    assert!(d.problems.is_empty(), "{:?}", d.problems);
    let mut expected = 0;
    for &(name, spec) in rows {
        let (_, v) = d
            .by_name(name)
            .unwrap_or_else(|| panic!("{}: no variable `{name}`", P::ID));
        let line = d
            .xml
            .lines()
            .find(|l| l.contains(&format!("<ScalarVariable name=\"{name}\"")))
            .unwrap();
        let xml_unit = fmu::pack::attribute(line, "Real", "unit");
        match spec {
            Spec::State(unit, start) => {
                assert_eq!(v.causality, Causality::Output, "{name}");
                assert_eq!(v.unit, unit, "{name}");
                let (_, s) = d.by_name(&format!("{name}_start")).unwrap();
                assert_eq!(s.start, Some(start), "{name}_start");
                assert_eq!(s.unit, unit);
                assert!(line.contains("initial=\"calculated\""), "{line}");
                expected += 2;
            }
            Spec::Input(unit, min, max) => {
                assert_eq!(v.causality, Causality::Input, "{name}");
                assert_eq!(v.unit, unit, "{name}");
                assert_eq!((v.min, v.max, v.start), (Some(min), Some(max), Some(0.0)));
                let real = |k| fmu::pack::attribute(line, "Real", k).unwrap();
                assert_eq!(real("min").parse::<f64>().unwrap(), min, "{line}");
                assert_eq!(real("max").parse::<f64>().unwrap(), max, "{line}");
                expected += 1;
            }
            Spec::Param(unit, start) => {
                assert_eq!(v.causality, Causality::Parameter, "{name}");
                assert_eq!(v.unit, unit, "{name}");
                assert_eq!(v.start, Some(start), "{name}");
                let xs = fmu::pack::attribute(line, "Real", "start").unwrap();
                assert_eq!(xs.parse::<f64>().unwrap(), start, "{line}");
                expected += 1;
            }
        }
        assert_eq!(
            xml_unit.as_deref(),
            Some(match spec {
                Spec::State(u, _) | Spec::Input(u, _, _) | Spec::Param(u, _) => u,
            })
        );
        assert!(
            d.xml
                .contains(&format!("<Unit name=\"{}\"", xml_unit.unwrap())),
            "{name}: unit listed in UnitDefinitions"
        );
    }
    assert_eq!(
        expected + 1,
        d.variables.len(),
        "{}: no other variables but `method`",
        P::ID
    );
    let de = |k| {
        fmu::pack::attribute(&d.xml, "DefaultExperiment", k)
            .unwrap()
            .parse::<f64>()
            .unwrap()
    };
    assert_eq!(
        (de("startTime"), de("stopTime"), de("stepSize")),
        (0.0, stop, step)
    );
}

/// The plant's default parameters, states and the index ranges.
pub fn defaults<P: Plant>() -> (Vec<f64>, Vec<f64>) {
    let d = description::<P>();
    let mut x = vec![0.0; d.nx];
    let mut p = vec![0.0; d.np];
    for v in &d.variables {
        match v.role {
            Role::Start(i) => x[i] = v.start.unwrap(),
            Role::Param(i) => p[i] = v.start.unwrap(),
            _ => {}
        }
    }
    (x, p)
}

/// The names of the states and inputs of `P`.
pub fn names<P: Plant>() -> (Vec<String>, Vec<String>) {
    let d = description::<P>();
    let of = |c| {
        d.variables
            .iter()
            .filter(|v| v.causality == c)
            .map(|v| v.name.clone())
            .collect()
    };
    (of(Causality::Output), of(Causality::Input))
}

/// `P`'s input bounds.
fn bounds<P: Plant>() -> Vec<(f64, f64)> {
    description::<P>()
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Input)
        .map(|v| (v.min.unwrap(), v.max.unwrap()))
        .collect()
}

/// The plant's own Rust integration: from the default start, one
/// communication step of `h` per row of `inputs` (saturated to the bounds),
/// default parameters and `dt`. Returns the states after each step,
/// starting with the initial one.
pub fn rust_run<P: Plant>(method: Method, h: f64, inputs: &[Vec<f64>]) -> Vec<Vec<f64>> {
    rust_run_steps::<P>(method, &vec![h; inputs.len()], inputs)
}

/// [`rust_run`] with its own step size per row.
pub fn rust_run_steps<P: Plant>(method: Method, h: &[f64], inputs: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let (mut x, p) = defaults::<P>();
    let b = bounds::<P>();
    let mut out = vec![x.clone()];
    for (u, &h) in inputs.iter().zip(h) {
        let u: Vec<f64> = u
            .iter()
            .zip(&b)
            .map(|(v, (lo, hi))| v.clamp(*lo, *hi))
            .collect();
        integrate::<P>(method, &mut x, &u, &p, h, P::DT).expect("finite");
        out.push(x.clone());
    }
    out
}

/// The same through the plant's shared library (C symbols), with `method`.
pub fn fmu_run<P: Plant>(method: Method, h: f64, inputs: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let f = Fmi2::plant(P::ID);
    let log = Log::new();
    let c = f.instantiate("run", &log);
    let (xs, us) = names::<P>();
    let xs: Vec<&str> = xs.iter().map(String::as_str).collect();
    let vr = f.vr("method");
    // SAFETY: a live instance, one value.
    unsafe {
        assert_eq!((f.set_integer)(c, &vr, 1, &method.code()), fmi2OK);
    }
    f.init(c);
    let mut out = vec![f.get(c, &xs)];
    for (k, u) in inputs.iter().enumerate() {
        for (name, v) in us.iter().zip(u) {
            assert_eq!(f.set(c, name, *v), fmi2OK);
        }
        f.step(c, k as f64 * h, h);
        out.push(f.get(c, &xs));
    }
    f.free(c);
    out
}

/// A deterministic input sequence: `steps` rows spanning each input's
/// range, some rows beyond the bounds (to exercise saturation).
pub fn inputs<P: Plant>(steps: usize) -> Vec<Vec<f64>> {
    let b = bounds::<P>();
    (0..steps)
        .map(|k| {
            b.iter()
                .enumerate()
                .map(|(j, (lo, hi))| {
                    let w = ((k * 5 + j * 3) % 13) as f64 / 10.0 - 0.1; // -0.1 ..= 1.1
                    lo + w * (hi - lo)
                })
                .collect()
        })
        .collect()
}

/// Runs the packaged FMU with `fmpy.simulate_fmu`: one step of `h` per row
/// of `inputs`, as a piecewise-constant input table; `method` set as a
/// start value. Returns the recorded rows (time, then the states).
pub fn fmpy_run<P: Plant>(method: Method, h: f64, inputs: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let (_, us) = names::<P>();
    let fmu = crate::fmu_file(P::ID);
    let table: Vec<String> = inputs
        .iter()
        .map(|row| {
            let v: Vec<String> = row.iter().map(|x| format!("{x:?}")).collect();
            format!("[{}]", v.join(","))
        })
        .collect();
    let script = r#"
import sys, json
import numpy as np
import fmpy
fmu, h, method, names, table = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), json.loads(sys.argv[4]), json.loads(sys.argv[5])
rows = []
for k, u in enumerate(table):
    # the same floating-point times fmpy steps to: start + n * h
    rows.append((0.0 + k * h, *u))
    rows.append((0.0 + (k + 1) * h, *u))
signals = np.array(rows, dtype=[('time', np.float64)] + [(n, np.float64) for n in names])
res = fmpy.simulate_fmu(fmu, start_time=0.0, stop_time=0.0 + len(table) * h, output_interval=h,
                        input=signals, start_values={'method': method}, validate=True)
for row in res:
    print('ROW ' + ' '.join(repr(float(v)) for v in row))
"#;
    let names = format!(
        "[{}]",
        us.iter()
            .map(|n| format!("\"{n}\""))
            .collect::<Vec<_>>()
            .join(",")
    );
    let out = crate::python(
        script,
        &[
            fmu.to_str().unwrap(),
            &format!("{h:?}"),
            &method.code().to_string(),
            &names,
            &format!("[{}]", table.join(",")),
        ],
    );
    // fmpy prints the FMU's log lines on stdout too: keep the marked rows.
    out.lines()
        .filter_map(|l| l.strip_prefix("ROW "))
        .map(|l| l.split(' ').map(|v| v.parse().unwrap()).collect())
        .collect()
}

/// Asserts that fmpy's simulation of the packaged FMU agrees with the
/// plant's Rust integration to 1e-12 at every communication point. The Rust
/// side takes fmpy's step sizes, `(k+1) h - k h` (not always `h` in floating
/// point), so the two usually agree to the bit.
pub fn assert_fmpy_agrees<P: Plant>(method: Method, steps: usize) {
    let h = P::STEP_SIZE;
    let u = inputs::<P>(steps);
    let hs: Vec<f64> = (0..steps)
        .map(|k| (0.0 + (k + 1) as f64 * h) - (0.0 + k as f64 * h))
        .collect();
    let rust = rust_run_steps::<P>(method, &hs, &u);
    let py = fmpy_run::<P>(method, h, &u);
    assert_eq!(
        py.len(),
        steps + 1,
        "{}: fmpy recorded {} rows",
        P::ID,
        py.len()
    );
    let mut worst = 0.0f64;
    for (k, (r, p)) in rust.iter().zip(&py).enumerate() {
        assert!(
            (p[0] - k as f64 * h).abs() < 1e-9,
            "time {} at row {k}",
            p[0]
        );
        assert_eq!(r.len() + 1, p.len());
        for (i, (a, b)) in r.iter().zip(&p[1..]).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * a.abs().max(1.0),
                "{}: step {k}, state {i}: Rust {a}, fmpy {b}",
                P::ID
            );
            worst = worst.max((a - b).abs());
        }
    }
    eprintln!("{} {method:?}: largest |fmpy - Rust| = {worst:e}", P::ID);
}

/// Integrates from the defaults over `t_end` with constant inputs `u`, in
/// one communication step through the shared library (so `dt` sets the
/// substeps), and returns the final state.
pub fn fmu_final<P: Plant>(method: Method, dt: f64, t_end: f64, u: &[f64]) -> Vec<f64> {
    let f = Fmi2::plant(P::ID);
    let log = Log::new();
    let c = f.instantiate("order", &log);
    let (xs, us) = names::<P>();
    let xs: Vec<&str> = xs.iter().map(String::as_str).collect();
    let vr = f.vr("method");
    // SAFETY: a live instance, one value.
    unsafe { assert_eq!((f.set_integer)(c, &vr, 1, &method.code()), fmi2OK) };
    assert_eq!(f.set(c, "dt", dt), fmi2OK);
    f.init(c);
    for (name, v) in us.iter().zip(u) {
        assert_eq!(f.set(c, name, *v), fmi2OK);
    }
    assert_eq!(f.step(c, 0.0, t_end), fmi2OK);
    let x = f.get(c, &xs);
    f.free(c);
    x
}

/// The observed order of `method` on `P`: the least-squares slope of
/// log2(error) against log2(dt) over dt, dt/2, dt/4, errors measured
/// against RK4 with dt/256.
pub fn observed_order<P: Plant>(method: Method, dt: f64, t_end: f64, u: &[f64]) -> f64 {
    let reference = fmu_final::<P>(Method::Rk4, dt / 256.0, t_end, u);
    let err = |dt: f64| {
        let x = fmu_final::<P>(method, dt, t_end, u);
        x.iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let e: Vec<f64> = [1.0, 0.5, 0.25]
        .iter()
        .map(|k| err(dt * k).log2())
        .collect();
    // x = log2(dt) = log2(dt0) + (0, -1, -2): slope = (e0 - e2) / 2 for
    // equally spaced points (least squares).
    (e[0] - e[2]) / 2.0
}

/// The observed order (see [`observed_order`]) RK4 must show on a smooth
/// plant.
pub const RK4_ORDER: std::ops::Range<f64> = 3.7..4.3;
/// The observed order explicit Euler must show.
pub const EULER_ORDER: std::ops::Range<f64> = 0.8..1.2;

/// Asserts that the observed orders of RK4 and explicit Euler on `P`
/// (step `dt` to `t_end` under the inputs `u`) lie in `rk4` and `euler`.
pub fn assert_orders<P: Plant>(
    dt: f64,
    t_end: f64,
    u: &[f64],
    rk4: std::ops::Range<f64>,
    euler: std::ops::Range<f64>,
) {
    let rk4_order = observed_order::<P>(Method::Rk4, dt, t_end, u);
    let euler_order = observed_order::<P>(Method::Euler, dt, t_end, u);
    assert!(rk4.contains(&rk4_order), "RK4 order {rk4_order}");
    assert!(euler.contains(&euler_order), "Euler order {euler_order}");
}

/// Asserts that the library's `fmi2DoStep` gives the states of the
/// plant's own Rust integration to the bit, with either method, over
/// `steps` steps of `h` under [`inputs`].
pub fn assert_library_runs_the_rust_integration<P: Plant>(h: f64, steps: usize) {
    for method in [Method::Euler, Method::Rk4] {
        let u = inputs::<P>(steps);
        assert_eq!(
            fmu_run::<P>(method, h, &u),
            rust_run::<P>(method, h, &u),
            "{method:?}"
        );
    }
}

/// Asserts that the XML inside the shared library is byte for byte the one
/// this process generates from the same table (so the GUID is a function of
/// the description alone).
pub fn assert_description_is_deterministic<P: Plant>() {
    let f = Fmi2::plant(P::ID);
    assert_eq!(f.xml, fmu::export::model_description::<P>());
    assert_eq!(f.guid, description::<P>().guid);
    let packaged = crate::fmu_file(P::ID);
    assert!(packaged.is_file());
}
