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

/// `saa-sim ARGS` in the repository, with the camera chain on:
/// `scripts/test` turns it off for the loop tests (`SAA_SIM_NO_VISION`),
/// and these runs need it (at measurement fidelity it renders nothing).
pub fn saa_sim(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(args)
        .env_remove("SAA_SIM_NO_VISION")
        .current_dir(repo())
        .output()
        .expect("saa-sim runs")
}
