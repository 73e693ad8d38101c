//! JSBSim runtime data: the stock `aircraft/`, `engine/` and `systems/` folders of
//! the 1.3.3 source archive with this project's aircraft laid over them, embedded
//! in the binary and unpacked once into a per-user cache.
//!
//! Lookup order of [`default_root`]:
//! 1. `SAA_JSBSIM_ROOT`, a folder with `aircraft/`, `engine/`, `systems/`.
//! 2. `$XDG_CACHE_HOME/saa-hil/jsbsim-data/<version>-<content hash>`
//!    (or `~/.cache/…`, or the system temp dir), unpacked from the embedded archive
//!    on first use. The hash changes whenever the data does, so stale copies are
//!    never read.

use crate::{Error, Result};
use std::fs;
use std::path::{Path, PathBuf};

static ARCHIVE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/jsbsim-data.tar.gz"));
/// `<jsbsim version>-<first 8 bytes of the content hash>`.
pub const DATA_KEY: &str = env!("SAA_JSBSIM_DATA_KEY");

const MARKER: &str = ".complete";

/// The data root to give [`crate::Fdm::new`].
pub fn default_root() -> Result<PathBuf> {
    if let Some(dir) = std::env::var_os("SAA_JSBSIM_ROOT") {
        let dir = PathBuf::from(dir);
        if !dir.join("aircraft").is_dir() {
            return Err(Error::Data { path: dir, reason: "SAA_JSBSIM_ROOT has no aircraft/ folder".into() });
        }
        return Ok(dir);
    }
    let dest = cache_base().join("saa-hil").join("jsbsim-data").join(DATA_KEY);
    unpack_into(&dest)?;
    Ok(dest)
}

/// The aircraft models under `root` (folders `aircraft/<m>/` holding `<m>.xml`), sorted.
pub fn aircraft_models(root: &Path) -> Vec<String> {
    let mut models: Vec<String> = fs::read_dir(root.join("aircraft"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            e.path().join(format!("{name}.xml")).is_file().then_some(name)
        })
        .collect();
    models.sort();
    models
}

fn cache_base() -> PathBuf {
    if let Some(dir) = std::env::var_os("XDG_CACHE_HOME").filter(|d| !d.is_empty()) {
        return PathBuf::from(dir);
    }
    if let Some(home) = std::env::var_os("HOME").filter(|d| !d.is_empty()) {
        return PathBuf::from(home).join(".cache");
    }
    std::env::temp_dir()
}

/// Unpacks the embedded archive into `dest` unless a complete copy is there.
/// Safe against concurrent callers: each unpacks into its own folder and renames.
pub fn unpack_into(dest: &Path) -> Result<()> {
    if dest.join(MARKER).is_file() {
        return Ok(());
    }
    let err = |reason: String| Error::Data { path: dest.to_owned(), reason };
    let parent = dest.parent().ok_or_else(|| err("no parent folder".into()))?;
    fs::create_dir_all(parent).map_err(|e| err(format!("cannot create: {e}")))?;
    let tmp = parent.join(format!(".unpack-{}-{:?}", std::process::id(), std::thread::current().id()));
    let _ = fs::remove_dir_all(&tmp);
    tar::Archive::new(flate2::read::GzDecoder::new(ARCHIVE))
        .unpack(&tmp)
        .map_err(|e| err(format!("cannot unpack the embedded JSBSim data: {e}")))?;
    fs::write(tmp.join(MARKER), DATA_KEY).map_err(|e| err(e.to_string()))?;
    match fs::rename(&tmp, dest) {
        Ok(()) => Ok(()),
        Err(_) if dest.join(MARKER).is_file() => {
            let _ = fs::remove_dir_all(&tmp);
            Ok(())
        }
        Err(e) => {
            // A half-written folder from a crashed run: replace it.
            let _ = fs::remove_dir_all(dest);
            fs::rename(&tmp, dest).map_err(|e2| err(format!("cannot move into place: {e}; {e2}")))
        }
    }
}
