//! Stock PX4 (SITL) in the loop, end to end: `--fc px4-sitl:DIR` starts PX4,
//! which arms on the ground, is catapult-launched, climbs out, flies the
//! encounter and takes the avoidance as DO_REPOSITION on its API link.
//!
//! PX4's build comes from `SAA_SIM_PX4_SITL` (`.ci/run` sets it); without
//! it these tests print that they are skipped.
#![allow(clippy::disallowed_methods)] // wall-clock waits for child processes

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

mod common;
use common::repo;

/// The PX4 build, or `None` (printed) when this machine has none.
fn px4_dir() -> Option<PathBuf> {
    match std::env::var_os("SAA_SIM_PX4_SITL") {
        Some(d) => {
            let d = PathBuf::from(d);
            assert!(d.join("bin/px4").is_file(), "SAA_SIM_PX4_SITL={} has no bin/px4", d.display());
            Some(d)
        }
        None => {
            eprintln!("SKIPPED: SAA_SIM_PX4_SITL is not set (a PX4 SITL build; .ci/run sets it)");
            None
        }
    }
}

fn run(args: &[&str]) -> Output {
    // The avoidance needs the camera chain (scripts/test turns it off for the others).
    Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(args)
        .current_dir(repo())
        .env_remove("SAA_SIM_NO_VISION")
        .output()
        .unwrap()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn scenario() -> String {
    repo().join("scenarios/px4-head-on.toml").display().to_string()
}

/// PX4's console log has none of the errors our HIL messages used to cause.
fn assert_clean_px4_log(out: &Path) {
    let log = std::fs::read_to_string(out.join("px4/px4.log")).unwrap();
    for bad in ["timestamp_sample: 0", "poll timeout", "frame invalid"] {
        assert!(!log.contains(bad), "PX4's log has '{bad}':\n{log}");
    }
}

#[test]
fn px4_launches_climbs_out_sees_the_intruder_and_flies_the_avoidance() {
    let Some(px4) = px4_dir() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("avoid");
    let fc = format!("px4-sitl:{}", px4.display());
    let o = run(&["run", &scenario(), "--fc", &fc, "--out", out.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    let launch = &s["launch"];
    for k in ["armed_t_s", "fired_t_s", "released_t_s", "encounter_start_t_s"] {
        assert!(launch[k].is_number(), "{launch}");
    }
    assert!(launch["release_speed_mps"].as_f64().unwrap() > 15.0, "{launch}");
    // The rendered vision chain saw it, the avoidance reached PX4, PX4 flew
    // it: no NMAC, and the course left the encounter's.
    assert!(s["first_detection_range_m"].as_f64().unwrap() > 500.0, "{}", s["vision"]);
    let p = &s["px4"];
    assert!(p["avoidance_repositions"].as_u64().unwrap() > 0, "{p}");
    let commanded = p["commanded_course_deg"].as_f64().unwrap() - p["course_at_avoidance_deg"].as_f64().unwrap();
    let commanded = (commanded + 540.0).rem_euclid(360.0) - 180.0;
    let flown = p["flown_course_change_deg"].as_f64().unwrap();
    assert!(flown.signum() == commanded.signum() && flown.abs() > 0.5 * commanded.abs(), "{p}");
    assert_eq!(s["nmac"], false, "{stdout}");
    assert!(s["min_separation_3d_m"].as_f64().unwrap() > 150.0, "{stdout}");
    assert!(s["ground_impact"].is_null());
    // PX4 was stopped at the end.
    let events = s["link"]["events"].to_string();
    assert!(events.contains("PX4 SITL stopped") || events.contains("PX4 SITL killed"), "{events}");
    assert_clean_px4_log(&out);
}

#[test]
fn without_avoidance_px4_flies_into_an_nmac() {
    let Some(px4) = px4_dir() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("blind");
    let fc = format!("px4-sitl:{}", px4.display());
    let o = run(&["run", &scenario(), "--fc", &fc, "--no-vision", "--out", out.to_str().unwrap()]);
    let said = format!("{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_eq!(o.status.code(), Some(3), "{said}");
    let s = summary(&out);
    assert!(s["nmac"] == true || s["well_clear_lost"] == true, "{}", String::from_utf8_lossy(&o.stdout));
    assert!(s["launch"]["encounter_start_t_s"].is_number(), "{}", s["launch"]);
    assert_clean_px4_log(&out);
}

#[test]
fn a_px4_killed_mid_flight_fails_the_run_and_keeps_the_telemetry() {
    let Some(px4) = px4_dir() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("killed");
    let fc = format!("px4-sitl:{}", px4.display());
    let child = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", &scenario(), "--fc", &fc, "--no-vision", "--out", out.to_str().unwrap()])
        .current_dir(repo())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Once PX4's log says it took off, kill it.
    let log = out.join("px4/px4.log");
    let deadline = Instant::now() + Duration::from_secs(120);
    while !std::fs::read_to_string(&log).unwrap_or_default().contains("Takeoff detected") {
        assert!(Instant::now() < deadline, "PX4 never took off");
        std::thread::sleep(Duration::from_millis(100));
    }
    let bin = out.join("px4/bin/px4");
    let killed = Command::new("pkill").args(["-KILL", "-f", bin.to_str().unwrap()]).status().unwrap();
    assert!(killed.success(), "no PX4 process to kill");
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(5), "{err}");
    let s = summary(&out);
    assert!(s["aborted"].as_str().unwrap().contains("closed"), "{}", s["aborted"]);
    assert_eq!(s["pass"]["passed"], false);
    let t = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
    // Killed after the launch: the truth is there at 250 Hz up to it and beyond.
    let fired_t_s = s["launch"]["fired_t_s"].as_f64().expect("the catapult fired before PX4 was killed");
    let truths = t.topic::<serde_json::Value>("/own/truth").count() as f64;
    assert!(truths > fired_t_s * 250.0, "{truths} truth records, the catapult fired at {fired_t_s} s");
}
