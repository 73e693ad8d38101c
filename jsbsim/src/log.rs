//! Routes JSBSim's log records into `tracing` (target `jsbsim`).

use std::ffi::{c_char, c_int};
use std::sync::Once;

static INSTALL: Once = Once::new();

pub(crate) fn install() {
    INSTALL.call_once(|| {
        // SAFETY: `forward` is a plain extern "C" fn with the shim's callback
        // signature and lives for the whole program.
        unsafe { jsbsim_sys::saa_jsb_set_log_callback(Some(forward)) };
    });
}

extern "C" fn forward(level: c_int, message: *const c_char, len: usize) {
    if message.is_null() {
        return;
    }
    // SAFETY: the shim passes a pointer to `len` initialised bytes that stay
    // valid for the duration of this call.
    let bytes = unsafe { std::slice::from_raw_parts(message.cast::<u8>(), len) };
    let text = String::from_utf8_lossy(bytes);
    // JSBSim levels: 0 bulk, 1 debug, 2 info, 3 warn, 4 error, 5 fatal, 6 stdout.
    // Console chatter (info/stdout) is debug for us: it must not reach the terminal.
    match level {
        0 => tracing::trace!(target: "jsbsim", "{text}"),
        1 | 2 | 6 => tracing::debug!(target: "jsbsim", "{text}"),
        3 => tracing::warn!(target: "jsbsim", "{text}"),
        _ => tracing::error!(target: "jsbsim", "{text}"),
    }
}
