//! `cargo xtask example-fmu`: compiles the hand-written C FMU of
//! `examples/tank/` with `zig cc` for glibc 2.17, as the plant FMUs are
//! linked ([`crate::fmus::portable`]), and packages it with its
//! `modelDescription.xml` as `models/tank.fmu`, a foreign FMU (not built by
//! this project's export layer) to try `qimpc-cosim` on without a config.
//!
//! `tests/tests/example_tank.rs` includes this file (beside `fmus.rs`) to
//! build the same FMU.

use std::path::{Path, PathBuf};

use crate::fmus::portable::Toolchain;

/// Any error of this task.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// The example's folder.
pub fn source_dir(root: &Path) -> PathBuf {
    root.join("examples").join("tank")
}

/// Compiles `examples/tank/tank.c` into `build_dir/tank.so` (for glibc
/// 2.17) and packages it as `out_dir/tank.fmu`; returns the archive's path.
pub fn build(root: &Path, build_dir: &Path, out_dir: &Path) -> Result<PathBuf, Error> {
    let src = source_dir(root);
    let c = src.join("tank.c");
    let xml_path = src.join("modelDescription.xml");
    let xml = std::fs::read_to_string(&xml_path)
        .map_err(|e| format!("cannot read {}: {e}", xml_path.display()))?;
    std::fs::create_dir_all(build_dir)
        .map_err(|e| format!("cannot create {}: {e}", build_dir.display()))?;
    let library = build_dir.join("tank.so");
    let mut cmd = Toolchain::find(root)?.cc();
    cmd.args(["-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-Werror"])
        .arg("-fvisibility=hidden")
        .arg("-o")
        .arg(&library)
        .arg(&c)
        .arg("-lm");
    let status = cmd
        .status()
        .map_err(|e| format!("cannot run the C compiler {cmd:?}: {e}"))?;
    if !status.success() {
        return Err(format!("{cmd:?} failed with {status}").into());
    }
    Ok(fmu::pack::package_foreign(&library, &xml, out_dir)?)
}

/// The task: writes `models/tank.fmu` and says how to use it.
pub fn task(root: &Path) -> Result<(), Error> {
    let fmu = build(
        root,
        &root.join("target").join("examples"),
        &root.join("models"),
    )?;
    println!("{}", fmu.display());
    eprintln!(
        "try: qimpc-cosim --fmu models/tank.fmu --states x --controls u --target x=2 --mode online"
    );
    Ok(())
}
