//! Compiles the C parts of the integration tests:
//! - the tests' FMI logger (a C variadic function, `c/test_logger.c`);
//! - the foreign FMU of `fixtures/foreign_fmu/` as shared libraries in
//!   OUT_DIR, for the host tests:
//!   - `FOREIGN_TANK_SO`: the complete FMU,
//!   - `FOREIGN_TANK_NO_CANCEL_SO`: the same without `fmi2CancelStep`,
//!   - `FOREIGN_TANK_BAD_PLATFORM_SO`: one whose `fmi2GetTypesPlatform` is wrong;
//! - the Model Exchange bouncing ball of `fixtures/me_fmu/`:
//!   - `BOUNCING_BALL_SO`: the FMU,
//!   - `BOUNCING_BALL_FOREVER_SO`: one whose event iteration never settles;
//! - the FMI 3.0 fixture of `fixtures/fmi3_cs/` as `ARRAY_TANK3_SO`.

use std::path::PathBuf;
use std::process::Command;

fn main() {
    println!("cargo::rerun-if-changed=c/test_logger.c");
    cc::Build::new()
        .file("c/test_logger.c")
        .warnings(true)
        .compile("qimpc_test_logger");

    let src = "fixtures/foreign_fmu/foreign_tank.c";
    println!("cargo::rerun-if-changed={src}");
    println!("cargo::rerun-if-changed=build.rs");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let compiler = cc::Build::new().get_compiler();
    for (env, file, defines) in [
        ("FOREIGN_TANK_SO", "foreign_tank.so", &[][..]),
        (
            "FOREIGN_TANK_NO_CANCEL_SO",
            "foreign_tank_no_cancel.so",
            &["-DOMIT_CANCEL_STEP"][..],
        ),
        (
            "FOREIGN_TANK_BAD_PLATFORM_SO",
            "foreign_tank_bad_platform.so",
            &["-DBAD_PLATFORM"][..],
        ),
    ] {
        let lib = out.join(file);
        let status = Command::new(compiler.path())
            .args(["-shared", "-fPIC", "-O2", "-Wall", "-fvisibility=hidden"])
            .args(defines)
            .arg("-o")
            .arg(&lib)
            .arg(src)
            .arg("-lm")
            .status()
            .expect("a C compiler (cc) is needed to build the foreign FMU fixture");
        assert!(status.success(), "compiling {src} failed");
        println!("cargo::rustc-env={env}={}", lib.display());
    }

    let src = "fixtures/me_fmu/bouncing_ball.c";
    println!("cargo::rerun-if-changed={src}");
    for (env, file, defines) in [
        ("BOUNCING_BALL_SO", "bouncing_ball.so", &[][..]),
        (
            "BOUNCING_BALL_FOREVER_SO",
            "bouncing_ball_forever.so",
            &["-DEVENTS_FOREVER"][..],
        ),
    ] {
        let lib = out.join(file);
        let status = Command::new(compiler.path())
            .args(["-shared", "-fPIC", "-O2", "-Wall", "-fvisibility=hidden"])
            .args(defines)
            .arg("-o")
            .arg(&lib)
            .arg(src)
            .arg("-lm")
            .status()
            .expect("a C compiler (cc) is needed to build the Model Exchange fixture");
        assert!(status.success(), "compiling {src} failed");
        println!("cargo::rustc-env={env}={}", lib.display());
    }
    fmi3_fixture(&compiler, &out);
}

/// The FMI 3.0 Co-Simulation fixture (`fixtures/fmi3_cs/`, arrays and an
/// early return) as `ARRAY_TANK3_SO`.
fn fmi3_fixture(compiler: &cc::Tool, out: &std::path::Path) {
    let src = "fixtures/fmi3_cs/array_tank3.c";
    println!("cargo::rerun-if-changed={src}");
    let lib = out.join("array_tank3.so");
    let status = Command::new(compiler.path())
        .args([
            "-shared",
            "-fPIC",
            "-O2",
            "-Wall",
            "-fvisibility=hidden",
            "-o",
        ])
        .arg(&lib)
        .arg(src)
        .arg("-lm")
        .status()
        .expect("a C compiler (cc) is needed to build the FMI 3.0 fixture");
    assert!(status.success(), "compiling {src} failed");
    println!("cargo::rustc-env=ARRAY_TANK3_SO={}", lib.display());
}
