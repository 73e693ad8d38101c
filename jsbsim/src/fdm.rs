use crate::{Error, Result, log};
use jsbsim_sys as sys;
use std::collections::HashMap;
use std::ffi::{CStr, CString, c_char, c_int};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU64, Ordering};

static NEXT_FDM_ID: AtomicU64 = AtomicU64::new(1);

/// A resolved JSBSim property of one [`Fdm`]: reading it costs no name lookup.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Property {
    fdm_id: u64,
    index: usize,
}

/// JSBSim's trim modes (`FGTrim::TrimMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrimMode {
    /// Longitudinal (pitch, vertical and forward accelerations).
    Longitudinal = 0,
    /// Full: longitudinal plus roll, yaw and lateral accelerations.
    Full = 1,
    /// On the ground.
    Ground = 2,
}

/// One JSBSim flight dynamics model with one aircraft loaded.
///
/// Not `Send`/`Sync` (the raw pointer field sees to that): JSBSim is not
/// thread-safe, and its logger is per thread.
#[derive(Debug)]
pub struct Fdm {
    raw: NonNull<sys::saa_jsb_fdm>,
    id: u64,
    root: PathBuf,
    model: Option<String>,
    by_name: HashMap<String, Property>,
    _not_send: PhantomData<*mut ()>,
}

/// Turns a shim status plus error string into a `Result`.
fn check(status: c_int, err: *mut c_char) -> std::result::Result<(), String> {
    if status == 0 {
        return Ok(());
    }
    if err.is_null() {
        return Err("JSBSim call failed without a message".into());
    }
    // SAFETY: on failure the shim sets `err` to a NUL-terminated string it
    // allocated with malloc; we copy it and hand it back to the shim's free.
    let msg = unsafe { CStr::from_ptr(err) }.to_string_lossy().into_owned();
    // SAFETY: `err` came from the shim's allocator and is freed exactly once.
    unsafe { sys::saa_jsb_free_string(err) };
    Err(msg)
}

fn cstring(s: &str) -> Result<CString> {
    CString::new(s).map_err(|_| Error::Nul(s.to_owned()))
}

impl Fdm {
    /// Creates an empty FDM whose aircraft/, engine/ and systems/ live under `root`.
    pub fn new(root: &Path) -> Result<Self> {
        log::install();
        if !root.join("aircraft").is_dir() {
            return Err(Error::Data { path: root.to_owned(), reason: "no aircraft/ directory".into() });
        }
        let c_root = cstring(&root.to_string_lossy())?;
        let mut raw = std::ptr::null_mut();
        let mut err = std::ptr::null_mut();
        // SAFETY: c_root is a valid C string; `raw` and `err` are valid out-pointers.
        let status = unsafe { sys::saa_jsb_new(c_root.as_ptr(), &mut raw, &mut err) };
        check(status, err).map_err(Error::Jsbsim)?;
        let raw = NonNull::new(raw).ok_or_else(|| Error::Jsbsim("FGFDMExec allocation returned null".into()))?;
        Ok(Self {
            raw,
            id: NEXT_FDM_ID.fetch_add(1, Ordering::Relaxed),
            root: root.to_owned(),
            model: None,
            by_name: HashMap::new(),
            _not_send: PhantomData,
        })
    }

    /// Creates an FDM and loads `model` (a directory name under `root/aircraft`).
    pub fn with_model(root: &Path, model: &str) -> Result<Self> {
        let mut fdm = Self::new(root)?;
        fdm.load_model(model)?;
        Ok(fdm)
    }

    /// Loads the aircraft. One FDM holds one model: a second call is an error.
    pub fn load_model(&mut self, model: &str) -> Result<()> {
        let fail = |reason: String| Error::ModelLoad { model: model.to_owned(), root: self.root.clone(), reason };
        if let Some(existing) = &self.model {
            return Err(fail(format!("this FDM already holds '{existing}'; make a new one")));
        }
        if model.is_empty() || model.contains(['/', '\\']) || model.starts_with('.') {
            return Err(fail("a model name is a directory name under aircraft/".into()));
        }
        if !self.root.join("aircraft").join(model).join(format!("{model}.xml")).is_file() {
            let models = crate::data::aircraft_models(&self.root).join(", ");
            return Err(fail(format!("there is no aircraft/{model}/{model}.xml (the models there: {models})")));
        }
        let c_model = cstring(model)?;
        let mut err = std::ptr::null_mut();
        // SAFETY: self.raw is a live FDM; c_model is a valid C string.
        let status = unsafe { sys::saa_jsb_load_model(self.raw.as_ptr(), c_model.as_ptr(), &mut err) };
        check(status, err).map_err(fail)?;
        self.model = Some(model.to_owned());
        Ok(())
    }

    /// The loaded model's name, if any.
    pub fn model(&self) -> Option<&str> {
        self.model.as_deref()
    }

    /// The data root this FDM reads aircraft, engines and systems from.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Whether `name` exists in the property tree.
    pub fn has_property(&self, name: &str) -> Result<bool> {
        let c_name = cstring(name)?;
        let mut out: c_int = 0;
        let mut err = std::ptr::null_mut();
        // SAFETY: live FDM, valid C string, valid out-pointers.
        let status = unsafe { sys::saa_jsb_has_property(self.raw.as_ptr(), c_name.as_ptr(), &mut out, &mut err) };
        check(status, err).map_err(Error::Jsbsim)?;
        Ok(out != 0)
    }

    /// Resolves a property once; fails if JSBSim has no property of that name.
    pub fn property(&mut self, name: &str) -> Result<Property> {
        if let Some(p) = self.by_name.get(name) {
            return Ok(*p);
        }
        if !self.has_property(name)? {
            return Err(Error::UnknownProperty(name.to_owned()));
        }
        let c_name = cstring(name)?;
        let mut index = 0usize;
        let mut err = std::ptr::null_mut();
        // SAFETY: live FDM, valid C string, valid out-pointers.
        let status = unsafe { sys::saa_jsb_property_handle(self.raw.as_ptr(), c_name.as_ptr(), &mut index, &mut err) };
        check(status, err).map_err(|_| Error::UnknownProperty(name.to_owned()))?;
        let p = Property { fdm_id: self.id, index };
        self.by_name.insert(name.to_owned(), p);
        Ok(p)
    }

    fn own(&self, p: Property) -> Result<usize> {
        if p.fdm_id == self.id { Ok(p.index) } else { Err(Error::ForeignHandle) }
    }

    /// Reads a resolved property.
    pub fn get(&self, p: Property) -> Result<f64> {
        let index = self.own(p)?;
        let mut out = 0.0;
        let mut err = std::ptr::null_mut();
        // SAFETY: live FDM; index came from this FDM's handle table.
        let status = unsafe { sys::saa_jsb_get(self.raw.as_ptr(), index, &mut out, &mut err) };
        check(status, err).map_err(Error::Jsbsim)?;
        Ok(out)
    }

    /// Reads several resolved properties in one FFI crossing.
    pub fn get_many(&self, props: &[Property], out: &mut [f64]) -> Result<()> {
        assert_eq!(props.len(), out.len(), "get_many: one output slot per property");
        let mut indices = [0usize; 64];
        for chunk_start in (0..props.len()).step_by(indices.len()) {
            let chunk = &props[chunk_start..(chunk_start + indices.len()).min(props.len())];
            for (slot, p) in indices.iter_mut().zip(chunk) {
                *slot = self.own(*p)?;
            }
            let out_chunk = &mut out[chunk_start..chunk_start + chunk.len()];
            let mut err = std::ptr::null_mut();
            // SAFETY: live FDM; `indices` holds chunk.len() valid handles and
            // `out_chunk` has room for exactly that many doubles.
            let status = unsafe {
                sys::saa_jsb_get_many(
                    self.raw.as_ptr(),
                    indices.as_ptr(),
                    chunk.len(),
                    out_chunk.as_mut_ptr(),
                    &mut err,
                )
            };
            check(status, err).map_err(Error::Jsbsim)?;
        }
        Ok(())
    }

    /// Writes a resolved property; read-only properties are an error.
    pub fn set(&mut self, p: Property, value: f64) -> Result<()> {
        let index = self.own(p)?;
        let mut err = std::ptr::null_mut();
        // SAFETY: live FDM; index came from this FDM's handle table.
        let status = unsafe { sys::saa_jsb_set(self.raw.as_ptr(), index, value, &mut err) };
        check(status, err).map_err(Error::Jsbsim)
    }

    /// Reads a property by name (resolved and cached on first use).
    pub fn get_by_name(&mut self, name: &str) -> Result<f64> {
        let p = self.property(name)?;
        self.get(p)
    }

    /// Writes a property by name (resolved and cached on first use).
    pub fn set_by_name(&mut self, name: &str, value: f64) -> Result<()> {
        let p = self.property(name)?;
        self.set(p, value)
    }

    /// Sets the integration step.
    pub fn set_dt(&mut self, dt_s: f64) -> Result<()> {
        let mut err = std::ptr::null_mut();
        // SAFETY: live FDM, valid out-pointer.
        let status = unsafe { sys::saa_jsb_set_dt(self.raw.as_ptr(), dt_s, &mut err) };
        check(status, err).map_err(Error::Jsbsim)
    }

    /// The integration step.
    pub fn dt_s(&self) -> Result<f64> {
        let mut out = 0.0;
        let mut err = std::ptr::null_mut();
        // SAFETY: live FDM, valid out-pointers.
        let status = unsafe { sys::saa_jsb_get_dt(self.raw.as_ptr(), &mut out, &mut err) };
        check(status, err).map_err(Error::Jsbsim)?;
        Ok(out)
    }

    /// JSBSim's simulation time.
    pub fn sim_time_s(&self) -> Result<f64> {
        let mut out = 0.0;
        let mut err = std::ptr::null_mut();
        // SAFETY: live FDM, valid out-pointers.
        let status = unsafe { sys::saa_jsb_sim_time(self.raw.as_ptr(), &mut out, &mut err) };
        check(status, err).map_err(Error::Jsbsim)?;
        Ok(out)
    }

    /// Applies the `ic/*` properties (`FGFDMExec::RunIC`).
    pub fn run_ic(&mut self) -> Result<()> {
        let mut ok: c_int = 0;
        let mut err = std::ptr::null_mut();
        // SAFETY: live FDM, valid out-pointers.
        let status = unsafe { sys::saa_jsb_run_ic(self.raw.as_ptr(), &mut ok, &mut err) };
        check(status, err).map_err(Error::Jsbsim)?;
        if ok == 0 { Err(Error::InitialConditions) } else { Ok(()) }
    }

    /// Advances one integration step. `Ok(false)` means JSBSim asked to stop
    /// (e.g. `simulation/terminate` was set).
    pub fn run(&mut self) -> Result<bool> {
        let mut ok: c_int = 0;
        let mut err = std::ptr::null_mut();
        // SAFETY: live FDM, valid out-pointers.
        let status = unsafe { sys::saa_jsb_run(self.raw.as_ptr(), &mut ok, &mut err) };
        check(status, err).map_err(Error::Jsbsim)?;
        Ok(ok != 0)
    }

    /// Trims the aircraft (`FGFDMExec::DoTrim`).
    pub fn trim(&mut self, mode: TrimMode) -> Result<()> {
        let mut err = std::ptr::null_mut();
        // SAFETY: live FDM, valid out-pointer.
        let status = unsafe { sys::saa_jsb_trim(self.raw.as_ptr(), mode as c_int, &mut err) };
        check(status, err).map_err(|reason| Error::TrimFailed { mode: mode as i32, reason })
    }
}

impl Drop for Fdm {
    fn drop(&mut self) {
        // SAFETY: self.raw was created by saa_jsb_new and is deleted exactly once.
        unsafe { sys::saa_jsb_delete(self.raw.as_ptr()) };
    }
}
