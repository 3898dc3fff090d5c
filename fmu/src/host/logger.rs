//! The logger the host hands to `fmi2Instantiate`.
//!
//! `fmi2CallbackLogger` is C-variadic; `csrc/logger.c` formats the message
//! and calls [`log_sink`] with the text. The component environment is a
//! [`LogEnv`], whose first field is the sink.

use std::collections::VecDeque;
use std::ffi::{CStr, c_char, c_int, c_void};
use std::sync::Mutex;

use crate::abi::{fmi2ComponentEnvironment, fmi2Status, fmi2String};

/// How many log lines an instance keeps for its error messages.
const KEPT_LINES: usize = 8;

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
}

impl LogEnv {
    pub(crate) fn new(instance: &str) -> Box<Self> {
        Box::new(Self {
            sink: log_sink,
            instance: instance.to_string(),
            lines: Mutex::new(VecDeque::with_capacity(KEPT_LINES)),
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
        log::log!(target: "fmu", level, "{} [{}] {}: {}", self.instance, category, status_name, message);
        let mut lines = self.lines.lock().unwrap_or_else(|e| e.into_inner());
        if lines.len() == KEPT_LINES {
            lines.pop_front();
        }
        lines.push_back(format!("[{category}] {status_name}: {message}"));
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
