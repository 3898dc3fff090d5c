//! `qimpc-cosim --fmu` on FMI 3.0 FMUs: the controller runs `online` and
//! `receding` on the room plant exported as FMI 3.0 (Co-Simulation, and
//! Model Exchange with `--interface me`) and scores exactly as on the FMI
//! 2.0 Co-Simulation FMU of the same library; and on the hand-written FMI
//! 3.0 fixture, whose early returns the control step goes on after.

mod e2e_support;
mod host_support;

use e2e_support::*;
use host_support::{Entry, write_zip};
use qimpc_integration::fmus3;

fn j_cl(args: &[&str]) -> f64 {
    let out = tempdir();
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--out", s(out.path())]);
    run_ok(&all);
    let summary = read_summary(out.path());
    assert_eq!(summary["failed"], false, "{summary}");
    summary["per_seed"][0]["j_cl"]
        .as_f64()
        .expect("j_cl in summary.json")
}

#[test]
fn online_and_receding_score_on_fmi3_room_as_on_fmi2() {
    let fmi2 = plant("room");
    let fmi3 = fmus3().join("room.fmu");
    let (f2, f3) = (s(&fmi2).to_string(), s(&fmi3).to_string());
    for mode in ["online", "receding"] {
        let mut common = vec![
            "--mode", mode, "--steps", "20", "--seeds", "1", "--layers", "2", "--qubits", "4",
        ];
        if mode == "receding" {
            common.extend(["--horizon", "3", "--iterations", "2", "--warmup", "0"]);
        } else {
            common.extend(["--episodes", "2"]);
        }
        let run = |fmu: &str, extra: &[&str]| {
            let mut args = vec!["--fmu", fmu];
            args.extend(&common);
            args.extend(extra);
            j_cl(&args)
        };
        let a = run(&f2, &[]);
        let b = run(&f3, &[]);
        // Room's dt is its step (0.1 s): Euler with that step is the same
        // discretisation in Model Exchange.
        let c = run(
            &f3,
            &[
                "--interface",
                "me",
                "--solver",
                "euler",
                "--solver-step",
                "0.1",
            ],
        );
        eprintln!("room {mode}: J_cl FMI 2.0 CS {a}, FMI 3.0 CS {b}, FMI 3.0 ME (euler) {c}");
        assert_eq!(a, b, "{mode}: FMI 3.0 CS scores as FMI 2.0 CS");
        assert!(
            (a - c).abs() <= 1e-9 * a.abs().max(1.0),
            "{mode}: ME {c} vs CS {a}"
        );
    }
}

#[test]
fn the_prediction_model_steps_on_after_early_returns() {
    use fmu::host::fmi3::Instance3Options;
    use qimpc::fmu_model::{FmuModel, FmuModelOptions};
    use qimpc::model::Model;
    let dir = tempdir();
    let path = dir.path().join("array_tank3.fmu");
    write_zip(
        &path,
        &[
            (
                "modelDescription.xml",
                Entry::File(include_bytes!("../fixtures/fmi3_cs/modelDescription.xml").to_vec()),
            ),
            (
                "binaries/x86_64-linux/array_tank3.so",
                Entry::File(std::fs::read(env!("ARRAY_TANK3_SO")).unwrap()),
            ),
        ],
    );
    let fmu = fmu::host::Fmu::open(&path).unwrap();
    // States and controls may be array elements (one value each) ...
    let mut m = FmuModel::new(&fmu, &["x[1]", "y"], &["u[1]"], FmuModelOptions::default()).unwrap();
    assert_eq!(m.control_bounds(), [(-5.0, 5.0)]);
    // ... not whole arrays.
    let e = FmuModel::new(&fmu, &["x"], &["u[1]"], FmuModelOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"x\" is an array: name its elements"), "{e}");
    // The same inputs on an instance that may not return early: the early
    // returns (x[1] passes 1.5) split the step, the states agree.
    let mut plain = fmu
        .instantiate3("plain", &Instance3Options::default())
        .unwrap();
    plain.setup_experiment(None, 0.0, None).unwrap();
    plain.enter_initialization_mode().unwrap();
    plain.exit_initialization_mode().unwrap();
    let (x1, y) = (
        fmu.real_refs(&["x[1]", "y"]).unwrap(),
        fmu.real_refs(&["u[1]"]).unwrap(),
    );
    let mut t = 0.0;
    for _ in 0..10 {
        let x = m.step(&[2.0]).unwrap();
        plain.set_real(&y, &[2.0]).unwrap();
        plain.do_step(t, 0.1).unwrap();
        t += 0.1;
        let mut want = [0.0; 2];
        plain.get_real(&x1, &mut want).unwrap();
        for i in 0..2 {
            assert!(
                (x[i] - want[i]).abs() <= 1e-12 * want[i].abs(),
                "t = {t}: {x:?} vs {want:?}"
            );
        }
    }
    let events = m.instance_mut().get_value("events").unwrap();
    assert_eq!(
        events,
        fmu::desc::Value::Integer(1),
        "one crossing, one early return"
    );
}
