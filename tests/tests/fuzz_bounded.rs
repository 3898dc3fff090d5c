//! The bounded run of the fuzzing harness (`qimpc_integration::fuzz`) in
//! the test suite, all eight targets: a fixed seed and a fixed number of
//! cases per target (not a time), each case a `qimpc-cosim` process under a timeout. Fails on any
//! panic, signal, timeout, write outside the case folder or peak RSS over
//! 1 GiB. `cargo xtask fuzz --minutes N [--seed S]` runs longer, with huge
//! size settings as well.

mod e2e_support;

use std::time::Duration;

use qimpc_integration::fuzz::{Budget, Options, Report, Target, run};

/// Cases per target: about 30 s in all on two cores (debug binary).
const CASES: usize = 40;
/// Cases per later target (controller FMUs, SSP archives, policy files,
/// FMI 3.0 descriptions): their corpus is made first (a training, three
/// exports) and a receding controller's case optimises.
const MORE_CASES: usize = 16;
const SEED: u64 = 20_261_215;

fn options(targets: Vec<Target>, cases: usize, scratch: &tempfile::TempDir) -> Options {
    let root = qimpc_integration::workspace_root();
    Options {
        seed: SEED,
        budget: Budget::Cases(cases),
        targets,
        cosim: e2e_support::cosim(),
        timeout: Duration::from_secs(60),
        extreme_sizes: false,
        jobs: 2,
        failures: root.join("target/fuzz-failures"),
        scratch: scratch.path().to_path_buf(),
        verbose: false,
    }
}

fn check(report: &Report, cases: usize) {
    println!("{}", report.table());
    let failing: Vec<_> = report.bad.iter().collect();
    assert!(
        failing.is_empty(),
        "{} bad cases (see the table above; inputs kept under target/fuzz-failures/)",
        failing.len()
    );
    for (t, c) in &report.counts {
        assert_eq!(c.cases, cases, "{}", t.name());
        assert!(c.clean_errors + c.accepted + c.panics > 0, "{}", t.name());
    }
}

#[test]
fn fuzz_archives_and_descriptions() {
    let scratch = tempfile::tempdir().unwrap();
    let report = run(&options(
        vec![Target::Archive, Target::Description],
        CASES,
        &scratch,
    ));
    check(&report, CASES);
    // The mutations reach past the archive checks: some cases run.
    assert!(report.counts.iter().all(|(_, c)| c.accepted > 0));
}

#[test]
fn fuzz_configs_and_flags() {
    let scratch = tempfile::tempdir().unwrap();
    let report = run(&options(
        vec![Target::Config, Target::Flags],
        CASES,
        &scratch,
    ));
    check(&report, CASES);
}

#[test]
fn fuzz_controllers_ssp_archives_policies_and_fmi3_descriptions() {
    let scratch = tempfile::tempdir().unwrap();
    let report = run(&options(
        vec![
            Target::Controller,
            Target::Ssp,
            Target::Policy,
            Target::Fmi3,
        ],
        MORE_CASES,
        &scratch,
    ));
    check(&report, MORE_CASES);
}
