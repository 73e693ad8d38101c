//! The telemetry log, replayed open-loop by the JSBSim Python wheel (an
//! independent build and binding of JSBSim 1.3.3), reproduces the own
//! aircraft's trajectory: the log is complete and our FFI is faithful.

use saa_e2e::{python, repo, run_scenario, scenario_text};
use std::process::Command;

#[test]
fn the_python_wheel_reproduces_the_logged_trajectory() {
    let Some(python) = python() else { return };
    let tmp = std::env::temp_dir().join(format!("saa-e2e-wheel-{}", std::process::id()));
    // The descending head-on: manoeuvring intruder, autopilot working the controls.
    let summary = run_scenario(&scenario_text("head-on-descending.toml", 30.0), &tmp);
    assert_eq!(summary.counts.fdm_steps, 3600);

    let root = jsbsim::data::default_root().unwrap();
    let out = Command::new(python)
        .arg(repo().join("tests/python/replay_with_wheel.py"))
        .arg(tmp.join("telemetry.mcap"))
        .arg(&root)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The wheel prints JSBSim's banner on stdout; the report is the last line.
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(report["steps"], 3600, "{report}");
    assert!(report["max_position_error_m"].as_f64().unwrap() < 1e-6, "{report}");
    assert_eq!(report["bit_exact"], true, "{report}");
    let _ = std::fs::remove_dir_all(&tmp);
}
