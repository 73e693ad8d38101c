//! The loopback flight controller flies the own aircraft from sensor samples
//! alone: altitude, airspeed and course hold well enough that the encounter
//! geometry the scenario asked for is the one that happens.

use saa_e2e::{run_scenario, scenario_text};
use sim_server::telemetry::read_log;

#[test]
fn the_autopilot_holds_altitude_airspeed_and_track_through_an_encounter() {
    let tmp = std::env::temp_dir().join(format!("saa-e2e-loop-{}", std::process::id()));
    let summary = run_scenario(&scenario_text("head-on.toml", 60.0), &tmp);
    let log = read_log(&tmp.join("telemetry.mcap")).unwrap();
    let truths: Vec<serde_json::Value> = log.topic("/own/truth").map(|r| r.unwrap().1).collect();
    let (mut max_alt, mut max_speed, mut max_east) = (0.0f64, 0.0f64, 0.0f64);
    for t in &truths {
        max_alt = max_alt.max((t["alt_m"].as_f64().unwrap() - 1000.0).abs());
        max_speed = max_speed.max((t["tas_mps"].as_f64().unwrap() - 30.0).abs());
        // Track north: the cross-track (east) drift.
        max_east = max_east.max(t["pos_ned_m"][1].as_f64().unwrap().abs());
    }
    assert!(max_alt < 5.0, "altitude strayed {max_alt} m");
    assert!(max_speed < 1.5, "airspeed strayed {max_speed} m/s");
    assert!(max_east < 15.0, "track drifted {max_east} m across");
    // Zero miss distance asked for: the CPA happens near t = 40 s within a few metres.
    assert!(summary.min_separation_3d_m.unwrap() < 15.0, "{:?}", summary.min_separation_3d_m);
    assert!(summary.nmac);
    let _ = std::fs::remove_dir_all(&tmp);
}
