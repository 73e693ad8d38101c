//! Safe wrapper over JSBSim 1.3.3, the open-source flight dynamics model (LGPL-2.1).
//!
//! - [`Fdm`] owns one `FGFDMExec` with one aircraft model. It is neither `Send`
//!   nor `Sync`: JSBSim keeps per-thread state (its logger), so an FDM lives and
//!   dies on the thread that made it. Run FDMs in parallel by making one per thread.
//! - Property access is strict: [`Fdm::property`] fails on an unknown name
//!   instead of returning 0 the way JSBSim's own `GetPropertyValue` does.
//! - Every C++ exception comes back as an [`Error`]; JSBSim's console output is
//!   routed to `tracing` under the target `jsbsim`.
//! - [`data::default_root`] finds the runtime data (stock aircraft, engines,
//!   systems and this project's own aircraft) embedded in the binary.

#![allow(unsafe_code)] // the FFI boundary: every unsafe block states its SAFETY

pub mod data;
mod error;
mod fdm;
mod log;

pub use error::{Error, Result};
pub use fdm::{Fdm, Property, TrimMode};

/// The JSBSim version this crate was built against (`"1.3.3"`).
pub fn version() -> &'static str {
    // SAFETY: the shim returns a pointer to a static, NUL-terminated string literal.
    let raw = unsafe { std::ffi::CStr::from_ptr(jsbsim_sys::saa_jsb_version()) };
    raw.to_str().unwrap_or("unknown")
}
