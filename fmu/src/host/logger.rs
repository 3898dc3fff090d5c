//! The logger the host hands to `fmi2Instantiate`.
//!
//! `fmi2CallbackLogger` is C-variadic; `csrc/logger.c` formats the message
//! and calls [`log_sink`] with the text. The component environment is a
//! [`LogEnv`], whose first field is the sink.
//!
//! An instance's identical repeated messages (same status, category and
//! text) are forwarded once; the repeats are counted and summarised when the
//! instance is freed: `... and 41 more like it: <message>`.

use std::collections::{HashMap, VecDeque};
use std::ffi::{CStr, c_char, c_int, c_void};
use std::sync::Mutex;

use crate::abi::{fmi2ComponentEnvironment, fmi2Status, fmi2String};

/// How many log lines an instance keeps for its error messages.
const KEPT_LINES: usize = 8;
/// How many distinct messages an instance counts repeats of; messages
/// beyond that are forwarded every time.
const COUNTED_MESSAGES: usize = 1024;

unsafe extern "C" {
    /// The variadic logger of `csrc/logger.c`.
    pub(crate) fn qimpc_fmu_logger(
        env: fmi2ComponentEnvironment,
        instance_name: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    );
}

type Sink = unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// The component environment of one instance.
#[repr(C)]
pub(crate) struct LogEnv {
    /// Must stay first: the C shim reads it through the environment pointer.
    sink: Sink,
    instance: String,
    lines: Mutex<VecDeque<String>>,
    repeats: Mutex<Repeats>,
}

/// The messages an instance has forwarded and how often each came again.
#[derive(Debug, Default)]
pub(crate) struct Repeats {
    index: HashMap<String, usize>,
    /// (level, the forwarded text, repeats not forwarded), first seen first.
    seen: Vec<(log::Level, String, u64)>,
}

impl Repeats {
    /// Notes `text`; true when it is to be forwarded (its first time, or
    /// too many distinct messages to count).
    pub(crate) fn note(&mut self, level: log::Level, text: &str) -> bool {
        if let Some(&i) = self.index.get(text) {
            self.seen[i].2 += 1;
            return false;
        }
        if self.seen.len() < COUNTED_MESSAGES {
            self.index.insert(text.to_string(), self.seen.len());
            self.seen.push((level, text.to_string(), 0));
        }
        true
    }

    /// One line per message that came again: `... and N more like it: text`.
    pub(crate) fn summaries(&self) -> Vec<(log::Level, String)> {
        self.seen
            .iter()
            .filter(|(_, _, n)| *n > 0)
            .map(|(level, text, n)| (*level, format!("... and {n} more like it: {text}")))
            .collect()
    }
}

impl LogEnv {
    pub(crate) fn new(instance: &str) -> Box<Self> {
        Box::new(Self {
            sink: log_sink,
            instance: instance.to_string(),
            lines: Mutex::new(VecDeque::with_capacity(KEPT_LINES)),
            repeats: Mutex::new(Repeats::default()),
        })
    }

    /// The last lines the FMU logged, oldest first.
    pub(crate) fn last_lines(&self) -> Vec<String> {
        let lines = self.lines.lock().unwrap_or_else(|e| e.into_inner());
        lines.iter().cloned().collect()
    }

    fn record(&self, status: c_int, category: &str, message: &str) {
        let status = fmi2Status::from_raw(status);
        let level = match status {
            Some(fmi2Status::fmi2OK) => log::Level::Info,
            Some(fmi2Status::fmi2Warning | fmi2Status::fmi2Discard | fmi2Status::fmi2Pending) => {
                log::Level::Warn
            }
            _ => log::Level::Error,
        };
        let status_name = status.map_or("fmi2Status?", fmi2Status::name);
        self.record_as(level, status_name, category, message);
    }

    /// Records one message with the level and status name already chosen
    /// (the FMI 3.0 logger's entry, whose status names differ).
    pub(crate) fn record_as(
        &self,
        level: log::Level,
        status_name: &str,
        category: &str,
        message: &str,
    ) {
        let text = format!("[{category}] {status_name}: {message}");
        let mut repeats = self.repeats.lock().unwrap_or_else(|e| e.into_inner());
        if repeats.note(level, &text) {
            log::log!(target: "fmu", level, "{} {text}", self.instance);
        }
        drop(repeats);
        let mut lines = self.lines.lock().unwrap_or_else(|e| e.into_inner());
        if lines.len() == KEPT_LINES {
            lines.pop_front();
        }
        lines.push_back(text);
    }
}

impl Drop for LogEnv {
    /// Summarises the repeats (the instance has been freed: it logs no more).
    fn drop(&mut self) {
        let repeats = self.repeats.get_mut().unwrap_or_else(|e| e.into_inner());
        for (level, line) in repeats.summaries() {
            log::log!(target: "fmu", level, "{} {line}", self.instance);
        }
    }
}

/// Reads a C string that may be NULL or not UTF-8.
///
/// # Safety
/// `p` is NULL or points to a NUL-terminated string.
unsafe fn text(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: not NULL, and NUL-terminated by the caller's contract.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Called by the C shim with the formatted message.
unsafe extern "C" fn log_sink(
    env: *mut c_void,
    _instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    // Nothing may unwind into the FMU.
    let _ = std::panic::catch_unwind(|| {
        if env.is_null() {
            return;
        }
        // SAFETY: the environment the host passed to fmi2Instantiate is a
        // LogEnv that lives until after fmi2FreeInstance; the strings come
        // from the FMU, which passes NUL-terminated strings or NULL.
        let (env, category, message) =
            unsafe { (&*(env as *const LogEnv), text(category), text(message)) };
        env.record(status, &category, &message);
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeats_are_counted_and_summarised_once_each() {
        let mut r = Repeats::default();
        let w = log::Level::Warn;
        assert!(r.note(w, "[logStatusWarning] fmi2Warning: a"));
        for _ in 0..41 {
            assert!(!r.note(w, "[logStatusWarning] fmi2Warning: a"));
        }
        assert!(r.note(w, "[logStatusWarning] fmi2Warning: b"));
        assert!(r.note(log::Level::Error, "[logStatusError] fmi2Error: c"));
        assert!(!r.note(log::Level::Error, "[logStatusError] fmi2Error: c"));
        assert_eq!(
            r.summaries(),
            [
                (
                    w,
                    "... and 41 more like it: [logStatusWarning] fmi2Warning: a".to_string()
                ),
                (
                    log::Level::Error,
                    "... and 1 more like it: [logStatusError] fmi2Error: c".to_string()
                ),
            ]
        );
    }

    #[test]
    fn beyond_the_counted_messages_everything_is_forwarded() {
        let mut r = Repeats::default();
        for i in 0..COUNTED_MESSAGES {
            assert!(r.note(log::Level::Warn, &i.to_string()));
        }
        assert!(r.note(log::Level::Warn, "new"));
        assert!(
            r.note(log::Level::Warn, "new"),
            "not counted: forwarded again"
        );
        assert!(!r.note(log::Level::Warn, "0"));
    }
}
