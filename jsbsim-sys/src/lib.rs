//! Raw declarations of the C shim over JSBSim 1.3.3 (`shim/jsbsim_shim.cpp`).
//!
//! Use the safe `jsbsim` crate instead. Every function returns 0 on success and
//! non-zero on failure, in which case `*err` holds a message allocated by the
//! shim that must be released with [`saa_jsb_free_string`].
//!
//! JSBSim is LGPL-2.1; this crate builds it as a separate static library from
//! its unmodified source archive (see `build.rs`).

#![allow(unsafe_code)] // this crate is nothing but the FFI boundary
#![allow(non_camel_case_types)]

use std::ffi::{c_char, c_int};

/// Opaque FDM handle owned by the shim.
#[repr(C)]
#[derive(Debug)]
pub struct saa_jsb_fdm {
    _private: [u8; 0],
}

/// Receives one JSBSim log record: level (0 bulk … 5 fatal, 6 stdout) and UTF-8-ish bytes.
pub type saa_jsb_log_fn = extern "C" fn(level: c_int, message: *const c_char, len: usize);

unsafe extern "C" {
    pub fn saa_jsb_set_log_callback(cb: Option<saa_jsb_log_fn>);
    pub fn saa_jsb_free_string(s: *mut c_char);
    pub fn saa_jsb_version() -> *const c_char;
    pub fn saa_jsb_new(root_dir: *const c_char, out: *mut *mut saa_jsb_fdm, err: *mut *mut c_char) -> c_int;
    pub fn saa_jsb_delete(fdm: *mut saa_jsb_fdm);
    pub fn saa_jsb_load_model(fdm: *mut saa_jsb_fdm, model: *const c_char, err: *mut *mut c_char) -> c_int;
    pub fn saa_jsb_has_property(
        fdm: *mut saa_jsb_fdm,
        name: *const c_char,
        out: *mut c_int,
        err: *mut *mut c_char,
    ) -> c_int;
    pub fn saa_jsb_property_handle(
        fdm: *mut saa_jsb_fdm,
        name: *const c_char,
        out: *mut usize,
        err: *mut *mut c_char,
    ) -> c_int;
    pub fn saa_jsb_get(fdm: *mut saa_jsb_fdm, handle: usize, out: *mut f64, err: *mut *mut c_char) -> c_int;
    pub fn saa_jsb_set(fdm: *mut saa_jsb_fdm, handle: usize, value: f64, err: *mut *mut c_char) -> c_int;
    pub fn saa_jsb_get_many(
        fdm: *mut saa_jsb_fdm,
        handles: *const usize,
        count: usize,
        out: *mut f64,
        err: *mut *mut c_char,
    ) -> c_int;
    pub fn saa_jsb_set_dt(fdm: *mut saa_jsb_fdm, dt_s: f64, err: *mut *mut c_char) -> c_int;
    pub fn saa_jsb_get_dt(fdm: *mut saa_jsb_fdm, out: *mut f64, err: *mut *mut c_char) -> c_int;
    pub fn saa_jsb_sim_time(fdm: *mut saa_jsb_fdm, out: *mut f64, err: *mut *mut c_char) -> c_int;
    pub fn saa_jsb_run_ic(fdm: *mut saa_jsb_fdm, ok: *mut c_int, err: *mut *mut c_char) -> c_int;
    pub fn saa_jsb_run(fdm: *mut saa_jsb_fdm, ok: *mut c_int, err: *mut *mut c_char) -> c_int;
    pub fn saa_jsb_trim(fdm: *mut saa_jsb_fdm, mode: c_int, err: *mut *mut c_char) -> c_int;
}
