//! Helpers for the end-to-end tests: run a scenario through the library, find
//! the Python environment with the reference packages.

use sim_server::{RunOptions, Scenario};
use std::path::{Path, PathBuf};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs a scenario file's text (duration overridden) into `out`, returning the summary.
pub fn run_scenario(text: &str, out: &Path) -> sim_server::summary::Summary {
    let path = out.join("scenario.toml");
    std::fs::create_dir_all(out).unwrap();
    std::fs::write(&path, text).unwrap();
    let scenario = Scenario::parse(text, &path).unwrap();
    // The control loop is under test here, not the vision chain (its own tests).
    let opts = RunOptions { out_dir: out.to_owned(), no_vision: true, ..RunOptions::default() };
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(sim_server::run(&path, text, &scenario, &opts)).unwrap()
}

/// A shipped scenario's text with its duration replaced.
pub fn scenario_text(name: &str, duration_s: f64) -> String {
    let text = std::fs::read_to_string(repo().join("scenarios").join(name)).unwrap();
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with("duration_s") {
            out += &format!("duration_s = {duration_s}\n");
        } else {
            out += line;
            out += "\n";
        }
    }
    out
}

/// The Python with the reference packages (`scripts/setup-python` makes it):
/// `SAA_PYTHON`, else `<repo>/.venv/bin/python`. `None` only when the user
/// opted out with `SAA_SKIP_PYTHON=1`; a missing environment is a failure.
pub fn python() -> Option<PathBuf> {
    if std::env::var("SAA_SKIP_PYTHON").is_ok_and(|v| v == "1") {
        eprintln!("SAA_SKIP_PYTHON=1: skipping the comparison against the Python reference");
        return None;
    }
    let python = std::env::var_os("SAA_PYTHON").map(PathBuf::from).unwrap_or_else(|| repo().join(".venv/bin/python"));
    assert!(
        python.exists(),
        "{} not found: run scripts/setup-python (or set SAA_PYTHON, or SAA_SKIP_PYTHON=1 to skip reference checks)",
        python.display()
    );
    Some(python)
}
