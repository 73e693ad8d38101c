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

/// `tests/python/foxglove_check.py ARGS`: its stdout, the test failing with its stderr.
pub fn foxglove_check(py: &Path, args: &[&str]) -> String {
    let script = repo().join("tests/python/foxglove_check.py");
    let o = std::process::Command::new(py).arg(script).args(args).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{out}{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// What the live client received must be what the file has, byte for byte.
pub fn assert_live_matches_file(received: &Path, mcap: &Path, want_models: bool) {
    let live: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(received).unwrap()).unwrap();
    let log = sim_server::telemetry::read_log(mcap).unwrap();
    for topic in ["/foxglove/tf", "/foxglove/scene", "/own/truth"] {
        let got = live["topics"][topic].as_array().unwrap();
        assert!(got.len() >= 3, "{topic}: {} messages live", got.len());
        for m in got {
            let t = m[0].as_u64().unwrap();
            let bytes: Vec<u8> = (0..m[1].as_str().unwrap().len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&m[1].as_str().unwrap()[i..i + 2], 16).unwrap())
                .collect();
            assert!(
                log.messages.iter().any(|f| f.topic == topic && f.log_time_ns == t && f.data == bytes),
                "{topic} at {t} ns is not the file's"
            );
        }
    }
    if want_models {
        assert!(!live["topics"]["/foxglove/scene/models"].as_array().unwrap().is_empty(), "no models live");
    }
    // The server's clock is the simulation's: increasing, within the run.
    let times: Vec<u64> = live["times"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap()).collect();
    assert!(times.len() >= 10 && times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
    assert!(*times.last().unwrap() <= 13_000_000_000);
}
