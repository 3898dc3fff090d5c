//! Compiles the C parts of the integration tests:
//! - the tests' FMI logger (a C variadic function, `c/test_logger.c`);
//! - the foreign FMU of `fixtures/foreign_fmu/` as shared libraries in
//!   OUT_DIR, for the host tests:
//!   - `FOREIGN_TANK_SO`: the complete FMU,
//!   - `FOREIGN_TANK_NO_CANCEL_SO`: the same without `fmi2CancelStep`,
//!   - `FOREIGN_TANK_BAD_PLATFORM_SO`: one whose `fmi2GetTypesPlatform` is wrong;
//! - the Model Exchange bouncing ball of `fixtures/me_fmu/`:
//!   - `BOUNCING_BALL_SO`: the FMU,
//!   - `BOUNCING_BALL_FOREVER_SO`: one whose event iteration never settles,
//!   - `BOUNCING_BALL_NAN_SO`: one whose derivative turns NaN at t = 0.25,
//!   - `BOUNCING_BALL_CHATTER_SO`: one whose bounces never stop (Zeno);
//! - the FMI 3.0 fixture of `fixtures/fmi3_cs/` as `ARRAY_TANK3_SO`.

use std::path::PathBuf;
use std::process::Command;

fn main() {
    println!("cargo::rerun-if-changed=c/test_logger.c");
    cc::Build::new()
        .file("c/test_logger.c")
        .warnings(true)
        .compile("qimpc_test_logger");

    println!("cargo::rerun-if-changed=build.rs");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let compiler = cc::Build::new().get_compiler();
    let build = |src: &str, what: &str, variants: &[(&str, &str, &[&str])]| {
        fixture(&compiler, &out, src, what, variants)
    };
    build(
        "fixtures/foreign_fmu/foreign_tank.c",
        "the foreign FMU fixture",
        &[
            ("FOREIGN_TANK_SO", "foreign_tank.so", &[]),
            (
                "FOREIGN_TANK_NO_CANCEL_SO",
                "foreign_tank_no_cancel.so",
                &["-DOMIT_CANCEL_STEP"],
            ),
            (
                "FOREIGN_TANK_BAD_PLATFORM_SO",
                "foreign_tank_bad_platform.so",
                &["-DBAD_PLATFORM"],
            ),
        ],
    );
    build(
        "fixtures/me_fmu/bouncing_ball.c",
        "the Model Exchange fixture",
        &[
            ("BOUNCING_BALL_SO", "bouncing_ball.so", &[]),
            (
                "BOUNCING_BALL_FOREVER_SO",
                "bouncing_ball_forever.so",
                &["-DEVENTS_FOREVER"],
            ),
            (
                "BOUNCING_BALL_NAN_SO",
                "bouncing_ball_nan.so",
                &["-DNAN_DERIVATIVE"],
            ),
            (
                "BOUNCING_BALL_CHATTER_SO",
                "bouncing_ball_chatter.so",
                &["-DCHATTER"],
            ),
        ],
    );
    // The FMI 3.0 Co-Simulation fixture (arrays and an early return).
    build(
        "fixtures/fmi3_cs/array_tank3.c",
        "the FMI 3.0 fixture",
        &[("ARRAY_TANK3_SO", "array_tank3.so", &[])],
    );
}

/// Compiles the C file `src` once per variant `(env, file, defines)` into
/// the shared library `out/file`, whose path the tests read from `env`;
/// `what` names the fixture in the error when there is no C compiler.
fn fixture(
    compiler: &cc::Tool,
    out: &std::path::Path,
    src: &str,
    what: &str,
    variants: &[(&str, &str, &[&str])],
) {
    println!("cargo::rerun-if-changed={src}");
    for (env, file, defines) in variants {
        let lib = out.join(file);
        let status = Command::new(compiler.path())
            .args(["-shared", "-fPIC", "-O2", "-Wall", "-fvisibility=hidden"])
            .args(*defines)
            .arg("-o")
            .arg(&lib)
            .arg(src)
            .arg("-lm")
            .status()
            .unwrap_or_else(|e| panic!("a C compiler (cc) is needed to build {what}: {e}"));
        assert!(status.success(), "compiling {src} failed");
        println!("cargo::rustc-env={env}={}", lib.display());
    }
}
