//! The closed loop of thesis Fig 3.1 on rendered frames: the Orca rig sees a
//! head-on intruder at 100 m/s closing, the vision confirms a track, the
//! intruder EKF estimates it, the risk assessment decides, and the avoidance
//! guidance flies the own aircraft clear — no NMAC, where the same encounter
//! without the SAA pipeline ends in one (`cli.rs`: the head-on without vision exits 3).

#[test]
fn a_head_on_intruder_is_detected_estimated_and_avoided() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = tmp.path().join("head-on.toml");
    // CPA at 30 s (detection comes ~16 s before it), 36 s in all.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/head-on.toml"))
        .unwrap()
        .replace("duration_s = 60.0", "duration_s = 36.0")
        .replace("time_to_cpa_s = 40.0", "time_to_cpa_s = 30.0");
    std::fs::write(&scenario, text).unwrap();
    let out = tmp.path().join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--json"])
        .env_remove("SAA_SIM_NO_VISION")
        .env("NODEVICE_SELECT", "1")
        .output()
        .unwrap();
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).expect("summary JSON");
    let saa = &s["saa"];
    println!("{}", serde_json::to_string_pretty(saa).unwrap());
    assert!(o.status.success(), "run failed its criteria: {}\n{}", s["pass"], String::from_utf8_lossy(&o.stderr));
    assert_eq!(s["nmac"], false);
    let first = s["first_detection_t_s"].as_f64().expect("a confirmed track");
    let avoid = s["avoidance_start_t_s"].as_f64().expect("avoidance started");
    assert!(avoid >= first && avoid - first < 3.0, "decision {avoid} s after the first confirmed track at {first} s");
    assert!(s["min_separation_3d_m"].as_f64().unwrap() > 152.4);
    let iv = &saa["intruders"][0];
    assert_eq!(iv["filters"], 1, "one intruder, one filter");
    let nees = iv["nees_mean"].as_f64().unwrap();
    assert!(nees.is_finite(), "{nees}");
    // The range 5 s after the first estimate: within a factor of two. Over
    // the default head-on's seeds 1–20 (CPA at 40 s) that error has a median
    // of 0.21 and exceeds 0.5 in 3 of 20, with the speck channel as without
    // it (max 0.79 and 0.67); this variant's seed 1 gives 0.67 with it, 0.48
    // without (its first estimate now comes at 1.7 km instead of 1.57 km).
    let rel5 = iv["range_rel_error_at_s"]["5"].as_f64().expect("estimated for 5 s");
    assert!(rel5 < 1.0, "range error {rel5} at 5 s");
    let bearing = iv["bearing_error_deg"]["rms"].as_f64().unwrap();
    // Seed 1 gives 2.3° with an instantaneous SAA computer and 3.1° with the
    // default 0.1 s latency (the manoeuvre starts 0.1 s later and the worst
    // errors come as the intruder passes close by). Across seeds the figure
    // spreads widely (seed 2: 0.6°, seed 3: 7.3–7.8° at either latency): a
    // check of this seed's run, not a statistic (issue 21).
    assert!(bearing < 4.0, "bearing error RMS {bearing}°");
    assert!(!saa["manoeuvres"].as_array().unwrap().is_empty());
    // A ranging doublet (if the first estimates were traffic, not yet urgent)
    // never outlasts the avoidance decision: it gives way to it.
    for r in saa["ranging"].as_array().unwrap() {
        assert!(r["gave_way"] == true && r["end_t_s"].as_f64() == Some(avoid), "{r}");
    }

    // The report captions the first-detection crops with the camera, the
    // nearest intruder's true range and the track's size.
    let report = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        report.contains("first confirmed: front, t = ") && report.contains("C172 at ") && report.contains(" px"),
        "crop captions"
    );

    // The guidance went to the flight controller, marked as the SAA's, and the
    // attitude EKF and the estimates are in the log.
    let log = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
    let guidance: Vec<serde_json::Value> = log
        .messages
        .iter()
        .filter(|m| m.topic == "/guidance")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    assert!(
        guidance.iter().any(|g| g["source"] == "saa" && g["saa_status"] == 2 && g["active"] == true),
        "{guidance:?}"
    );
    assert!(log.messages.iter().any(|m| m.topic == "/saa/estimates"));
    let own: Vec<serde_json::Value> = log
        .messages
        .iter()
        .filter(|m| m.topic == "/saa/own")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    assert!(own.iter().any(|o| o["mode"] == "gps_and_camera"), "the attitude EKF took GPS and camera data");
}
