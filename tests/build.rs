//! Compiles the tests' FMI logger (a C variadic function).

fn main() {
    println!("cargo::rerun-if-changed=c/test_logger.c");
    cc::Build::new()
        .file("c/test_logger.c")
        .warnings(true)
        .compile("qimpc_test_logger");
}
