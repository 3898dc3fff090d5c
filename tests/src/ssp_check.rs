//! The controller loop tests' shared checks: `cosim` CSVs read back, and
//! fmpy's SSP simulator run on the same archive for comparison.

use std::path::Path;

/// A CSV of `cosim` (or of [`fmpy_simulate_ssp`]): header and rows of f64.
pub fn read_csv(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(|h| h.trim_matches('"').to_string())
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect())
        .collect();
    (header, rows)
}

/// The index of column `name` in `header`.
pub fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// `DefaultExperiment` stepSize of the FMU `fmu`.
pub fn step_size(fmu: &Path) -> f64 {
    let md = fmu::desc::ModelDescription::read(fmu).unwrap();
    md.default_experiment.and_then(|e| e.step_size).unwrap()
}

const FMPY_SSP: &str = r#"
import sys
from fmpy.ssp.simulation import simulate_ssp
r = simulate_ssp(sys.argv[1], stop_time=float(sys.argv[2]), step_size=float(sys.argv[3]))
print(",".join(r.dtype.names))
for row in r:
    print(",".join(repr(float(v)) for v in row))
"#;

/// fmpy's `simulate_ssp` on `ssp` (stop time and step size as the texts
/// given to `cosim`): its header and rows.
pub fn fmpy_simulate_ssp(ssp: &str, stop: &str, h: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    read_csv(&crate::python(FMPY_SSP, &[ssp, stop, h]))
}

/// Asserts our Jacobi CSV (`ours`) equals fmpy's on the same archive to
/// `tol` in every column and row; returns the largest difference.
pub fn assert_equals_fmpy(
    id: &str,
    ours: &(Vec<String>, Vec<Vec<f64>>),
    theirs: &(Vec<String>, Vec<Vec<f64>>),
    tol: f64,
) -> f64 {
    let ((ours_h, ours), (theirs_h, theirs)) = (ours, theirs);
    assert_eq!(ours_h, theirs_h, "{id}: columns");
    assert_eq!(ours.len(), theirs.len(), "{id}: rows");
    let mut worst = 0.0f64;
    for (k, (a, b)) in ours.iter().zip(theirs).enumerate() {
        for (j, (x, y)) in a.iter().zip(b).enumerate() {
            let diff = (x - y).abs();
            worst = worst.max(diff);
            assert!(
                diff <= tol,
                "{id}: {} at row {k}: ours {x} fmpy {y}",
                ours_h[j]
            );
        }
    }
    eprintln!("{id}: cosim --scheme jacobi vs fmpy simulate_ssp: max |diff| = {worst:e}");
    worst
}
