//! The library's warnings (`log`) on stderr as `warning: ...` lines, as the
//! CLI prints them; a run with `quiet=True` keeps only errors.

use std::sync::atomic::{AtomicBool, Ordering};

static QUIET: AtomicBool = AtomicBool::new(false);

struct Stderr;

impl log::Log for Stderr {
    fn enabled(&self, m: &log::Metadata<'_>) -> bool {
        let max = if QUIET.load(Ordering::Relaxed) {
            log::Level::Error
        } else {
            log::Level::Warn
        };
        m.level() <= max
    }
    fn log(&self, r: &log::Record<'_>) {
        if self.enabled(r.metadata()) {
            let level = if r.level() == log::Level::Error {
                "error"
            } else {
                "warning"
            };
            eprintln!("{level}: {}", r.args());
        }
    }
    fn flush(&self) {}
}

/// Installs the logger (once per process; another one already set wins).
pub fn install() {
    static LOGGER: Stderr = Stderr;
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
}

/// Warnings off (`true`) or on.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}
