//! The host's logger callback: the FMU's printf-style message is formatted
//! (by the C shim) and forwarded to `log` with the instance name and the
//! category; an instance's repeated messages are summarised; instances and
//! models can move between threads.

mod host_support;

use std::sync::Mutex;

use fmu::desc::Value;
use fmu::host::Fmu;
use host_support::*;

static RECORDS: Mutex<Vec<(log::Level, String, String)>> = Mutex::new(Vec::new());

struct Capture;

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata<'_>) -> bool {
        true
    }
    fn log(&self, r: &log::Record<'_>) {
        RECORDS
            .lock()
            .unwrap()
            .push((r.level(), r.target().to_string(), r.args().to_string()));
    }
    fn flush(&self) {}
}

/// Installs [`Capture`] (once per test binary).
fn capture() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        log::set_logger(&Capture).unwrap();
        log::set_max_level(log::LevelFilter::Trace);
    });
}

/// The captured texts of one instance.
fn texts_of(instance: &str) -> Vec<(log::Level, String)> {
    let prefix = format!("{instance} ");
    let records = RECORDS.lock().unwrap();
    records
        .iter()
        .filter(|(_, _, t)| t.starts_with(&prefix))
        .map(|(l, _, t)| (*l, t.clone()))
        .collect()
}

#[test]
fn fmu_messages_reach_log_formatted_with_instance_and_category() {
    capture();
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let mut inst = fmu.instantiate("tank-7").unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.set_value("fail_mode", &Value::Integer(1)).unwrap();
    inst.set_value("fail_time", &Value::Real(0.0)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.do_step(0.0, 0.5).unwrap_err();
    let records = RECORDS.lock().unwrap();
    let (level, target, text) = records
        .iter()
        .rfind(|r| r.2.starts_with("tank-7 "))
        .expect("one record");
    assert_eq!(*level, log::Level::Error);
    assert_eq!(target, "fmu");
    assert_eq!(
        text,
        "tank-7 [logStatusError] fmi2Error: fmi2DoStep: injected error at t=0 (fail_mode=1)"
    );
}

#[test]
fn repeated_messages_are_counted_and_summarised_when_the_instance_goes() {
    capture();
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let mut inst = fmu.instantiate("rep-3").unwrap();
    // The same failure 42 times: each time reset, set up and failed again.
    for _ in 0..42 {
        inst.reset().unwrap();
        inst.setup_experiment(None, 0.0, None).unwrap();
        inst.set_value("fail_mode", &Value::Integer(1)).unwrap();
        inst.set_value("fail_time", &Value::Real(0.0)).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        inst.do_step(0.0, 0.5).unwrap_err();
    }
    let line = "rep-3 [logStatusError] fmi2Error: fmi2DoStep: injected error at t=0 (fail_mode=1)";
    assert_eq!(texts_of("rep-3"), [(log::Level::Error, line.to_string())]);
    drop(inst);
    let texts = texts_of("rep-3");
    assert_eq!(texts.len(), 2, "{texts:#?}");
    assert_eq!(
        texts[1],
        (
            log::Level::Error,
            "rep-3 ... and 41 more like it: [logStatusError] fmi2Error: fmi2DoStep: injected error at t=0 (fail_mode=1)"
                .to_string()
        )
    );
}

#[test]
fn instances_and_models_are_send() {
    fn send<T: Send>() {}
    send::<fmu::host::Instance>();
    send::<fmu::host::FmuState>();
    send::<std::sync::Arc<Fmu>>();
    send::<qimpc::fmu_model::FmuModel>();
    send::<qimpc::fmu_model::FmuSnapshot>();

    // And one really runs on another thread.
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let x = fmu.real_refs(&["x"]).unwrap();
    let mut inst = fmu.instantiate("moved").unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let out = std::thread::spawn(move || {
        inst.do_step(0.0, 0.1).unwrap();
        let mut v = [0.0];
        inst.get_real(&x, &mut v).unwrap();
        v[0]
    })
    .join()
    .unwrap();
    assert_eq!(out, 1.0 + 0.1 * (-0.5 * 1.0));
}
