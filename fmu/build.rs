//! Compiles the C shim of the host's FMI logger (only with feature `host`).

fn main() {
    println!("cargo:rerun-if-changed=csrc/logger.c");
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "host")]
    if std::env::var_os("CARGO_FEATURE_HOST").is_some() {
        cc::Build::new()
            .file("csrc/logger.c")
            .warnings(true)
            .compile("qimpc_fmu_logger");
    }
}
