//! Helpers shared by the end-to-end tests.
#![allow(dead_code)] // each test binary uses its own subset

use std::path::{Path, PathBuf};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The Python with the reference packages (`scripts/setup-python`); None
/// when `SAA_SKIP_PYTHON=1`.
pub fn python() -> Option<PathBuf> {
    if std::env::var("SAA_SKIP_PYTHON").is_ok_and(|v| v == "1") {
        return None;
    }
    let p = std::env::var_os("SAA_PYTHON").map(PathBuf::from).unwrap_or_else(|| repo().join(".venv/bin/python"));
    assert!(p.exists(), "{} not found: run scripts/setup-python (or SAA_SKIP_PYTHON=1)", p.display());
    Some(p)
}
