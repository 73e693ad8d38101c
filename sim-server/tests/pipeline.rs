//! The camera and vision stage off the loop's thread (`camera_stage`):
//! deterministic whatever the threads, the modelled latency where guidance
//! takes effect, and a `--realtime` run whose SAA computer is too slow drops
//! and counts frames instead of stalling the loop.
//! Needs a graphics adapter (scripts/test installs lavapipe where there is none).

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::repo;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("saa-pipeline-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The head-on scenario, shortened, with `extra` appended (TOML).
fn scenario(dir: &Path, duration_s: f64, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml"))
        .unwrap()
        .replace("duration_s = 60.0", &format!("duration_s = {duration_s}"));
    let path = dir.join("s.toml");
    std::fs::write(&path, format!("{text}\n{extra}\n")).unwrap();
    path
}

/// `saa-sim run` with the vision on (whatever SAA_SIM_NO_VISION says), its summary.
fn run(scenario: &Path, out: &Path, args: &[&str]) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--json"])
        .args(args)
        .env_remove("SAA_SIM_NO_VISION")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn the_telemetry_does_not_depend_on_the_vision_threads() {
    let dir = scratch("threads");
    // 5 s of the five-camera rig: the first confirmed track comes at ~3 s.
    let s = scenario(&dir, 5.0, "");
    let one = run(&s, &dir.join("one"), &["--vision-threads", "1"]);
    let three = run(&s, &dir.join("three"), &["--vision-threads", "3"]);
    assert_eq!(one["saa_pipeline"]["vision_threads"], 1);
    assert_eq!(three["saa_pipeline"]["vision_threads"], 3);
    assert!(one["vision"]["detections"].as_u64().unwrap() > 0, "{}", one["vision"]);
    assert_eq!(one["telemetry_sha256"], three["telemetry_sha256"]);
    // Captures every 0.1 s, the default latency one period, none late or dropped unpaced.
    let p = &one["saa_pipeline"];
    assert_eq!(p["captures"], 51, "{p}");
    assert_eq!(p["latency_s"], 0.1);
    assert_eq!((p["late"].as_u64(), p["dropped"].as_u64()), (Some(0), Some(0)), "{p}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Times of the `/guidance` messages the avoidance decision sent.
fn saa_guidance_times_s(out: &Path) -> Vec<f64> {
    let log = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
    log.messages
        .iter()
        .filter(|m| m.topic == "/guidance")
        .filter(|m| serde_json::from_slice::<serde_json::Value>(&m.data).unwrap()["source"] == "saa")
        .map(|m| m.log_time_ns as f64 / 1e9)
        .collect()
}

#[test]
fn the_avoidance_decision_takes_effect_a_latency_after_the_capture() {
    let dir = scratch("latency");
    // Measurement fidelity: the same stage and latency, no rendering.
    let s = scenario(&dir, 30.0, "");
    let at = |latency: &str, name: &str| {
        let out = dir.join(name);
        let summary = run(&s, &out, &["--fidelity", "measurement", "--latency-s", latency]);
        (summary, saa_guidance_times_s(&out))
    };
    let (instant, g0) = at("0", "instant");
    let (late, g5) = at("0.5", "late");
    assert!(!g0.is_empty(), "no avoidance guidance at all: {}", instant["saa"]);
    // Until the first guidance the two runs fly alike; the decision is the
    // same one, reached on the same capture, and reaches the controller 0.5 s later.
    assert_eq!(instant["saa"]["first_traffic_t_s"], late["saa"]["first_traffic_t_s"]);
    let shift = g5[0] - g0[0];
    assert!((shift - 0.5).abs() < 0.021, "guidance at {} s with no latency, at {} s with 0.5 s", g0[0], g5[0]);
    assert_eq!(late["saa_pipeline"]["latency_s"], 0.5);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_slow_saa_computer_in_realtime_drops_frames_and_the_loop_goes_on() {
    let dir = scratch("slow");
    // One 752×480 camera at 10 Hz whose processing takes ≥ 350 ms: the
    // pipeline (latency 0.1 s, two captures in flight) must drop frames.
    let s = scenario(&dir, 4.0, "[camera]\npreset = \"cam752\"\n\n[vision]\nextra_compute_ms = 350.0\n");
    #[allow(clippy::disallowed_methods)] // wall time: the run must end, not catch up
    let started = std::time::Instant::now();
    let summary = run(&s, &dir.join("slow"), &["--realtime"]);
    let wall_s = started.elapsed().as_secs_f64();
    let p = &summary["saa_pipeline"];
    assert!(p["dropped"].as_u64().unwrap() > 0, "{p}");
    assert!(p["late"].as_u64().unwrap() > 0, "{p}");
    assert_eq!(p["captures"].as_u64().unwrap() + p["dropped"].as_u64().unwrap(), 41, "{p}");
    // The loop kept pace and its end did not wait for the slow computer to
    // catch up with 41 frames (≥ 14 s): at most latency + 1 s past the 4 s.
    let loop_wall_s = summary["wall_s"].as_f64().unwrap();
    assert!(loop_wall_s < 7.0, "the loop took {loop_wall_s} s wall for 4 s simulated ({wall_s} s with setup)");
    assert_eq!(summary["simulated_s"], 4.0);
    let _ = std::fs::remove_dir_all(&dir);
}
