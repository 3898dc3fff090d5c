//! Compiles the C shim of the host's FMI logger (only with feature `host`).
//!
//! Under cargo-zigbuild the C compiler is `zig cc -target
//! x86_64-linux-gnu.2.17`, and the cc crate's compiler detection (`cc
//! --version`) makes zig print "version '.2.17' in target triple ... is
//! invalid", which cc forwarded as a build warning although the build is
//! right. The compiler's messages go through [`Forward`] instead, which
//! prints them as cargo warnings except those of the `--version` probe.

#[cfg(feature = "host")]
mod forward {
    /// Forwards what the compiler says (its warnings on logger.c) to cargo,
    /// leaving out the stderr of the compiler's `--version` probe.
    pub struct Forward;

    impl cc::BuildMessageLogger for Forward {
        fn log(
            &self,
            kind: cc::BuildMessageKind,
            msg: cc::BuildMessage<'_>,
            extra: &dyn std::any::Any,
        ) {
            if kind != cc::BuildMessageKind::StderrForwarding {
                return;
            }
            let probe = extra
                .downcast_ref::<std::process::Command>()
                .is_some_and(|c| c.get_args().any(|a| a == "--version"));
            if !probe {
                println!("cargo:warning={msg}");
            }
        }
    }
}

fn main() {
    println!("cargo:rerun-if-changed=csrc/logger.c");
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "host")]
    if std::env::var_os("CARGO_FEATURE_HOST").is_some() {
        cc::Build::new()
            .file("csrc/logger.c")
            .warnings(true)
            .cargo_warnings(false)
            .message_logger(Some(std::sync::Arc::new(forward::Forward)))
            .compile("qimpc_fmu_logger");
    }
}
