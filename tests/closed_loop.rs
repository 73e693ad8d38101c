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

#[test]
fn the_emulator_flies_its_route_executes_guidance_then_resumes() {
    let tmp = std::env::temp_dir().join(format!("saa-e2e-route-{}", std::process::id()));
    let summary = run_scenario(&scenario_text("avoid-and-resume.toml", 80.0), &tmp);
    assert!(!summary.nmac, "the scripted avoidance clears the head-on threat");
    let log = read_log(&tmp.join("telemetry.mcap")).unwrap();
    let truths: Vec<serde_json::Value> = log.topic("/own/truth").map(|r| r.unwrap().1).collect();
    let at = |t: f64| &truths[(t * 120.0) as usize];
    let course_deg = |v: &serde_json::Value| {
        let vel = &v["vel_ned_mps"];
        vel[1].as_f64().unwrap().atan2(vel[0].as_f64().unwrap()).to_degrees()
    };
    assert!(course_deg(at(15.0)).abs() < 3.0, "on the first leg (north) before the guidance");
    assert!((course_deg(at(33.0)) - 60.0).abs() < 8.0, "turned to the commanded 060°: {}", course_deg(at(33.0)));
    assert!(at(34.0)["alt_m"].as_f64().unwrap() > 1020.0, "climbed towards the commanded 1030 m");
    // Resumed: heading back to waypoint 1 (due north of the start), from east of the track.
    let p = &at(70.0)["pos_ned_m"];
    let (n, e) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
    let wp1_n = (47.5004f64 - 47.4734).to_radians() * 6_371_000.0;
    let bearing = (-e).atan2(wp1_n - n).to_degrees();
    assert!(
        (course_deg(at(70.0)) - bearing).abs() < 5.0,
        "course {} vs bearing to WP1 {bearing}",
        course_deg(at(70.0))
    );
    // The board reported route → avoiding → route.
    let modes: Vec<u64> =
        log.topic::<serde_json::Value>("/fc/status").map(|r| r.unwrap().1["mode"].as_u64().unwrap()).collect();
    let mode_at = |t: f64| modes[(t * 120.0) as usize];
    assert_eq!((mode_at(10.0), mode_at(25.0), mode_at(50.0)), (2, 3, 2));
    let _ = std::fs::remove_dir_all(&tmp);
}
