//! One co-simulation round trip on the room FMU: set the three heating
//! powers, `fmi2DoStep(t, 0.1)`, read the three temperatures, through the
//! safe host API with pre-resolved handles. `bench/fmpy_roundtrip.py` times
//! the same loop in fmpy.
//!
//! Needs `models/room.fmu` (`cargo xtask fmus`), or `QIMPC_ROOM_FMU`.

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use fmu::host::Fmu;

fn room_fmu() -> PathBuf {
    if let Some(p) = std::env::var_os("QIMPC_ROOM_FMU") {
        return PathBuf::from(p);
    }
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/room.fmu");
    assert!(
        p.is_file(),
        "{} is missing: run `cargo xtask fmus` first (or set QIMPC_ROOM_FMU)",
        p.display()
    );
    p
}

fn roundtrip(c: &mut Criterion) {
    let fmu = Fmu::open(room_fmu()).expect("opening the room FMU");
    let p = fmu.real_refs(&["P1", "P2", "P3"]).unwrap();
    let temps = fmu.real_refs(&["T1", "T2", "T3"]).unwrap();
    let mut inst = fmu.instantiate("bench").unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let (h, mut t) = (0.1, 0.0);
    let u = [6.0, 6.0, 6.0];
    let mut x = [0.0; 3];
    c.bench_function("room set+doStep+get", |b| {
        b.iter(|| {
            inst.set_real(&p, std::hint::black_box(&u)).unwrap();
            inst.do_step(t, h).unwrap();
            inst.get_real(&temps, &mut x).unwrap();
            t += h;
            std::hint::black_box(&x);
        })
    });
}

criterion_group!(benches, roundtrip);
criterion_main!(benches);
