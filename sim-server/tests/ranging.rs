//! The ranging doublet in the closed loop (thesis 4.1, `[avoidance.ranging]`):
//! a crossing intruder that is traffic for a while before it is urgent gets
//! one altitude doublet — out 25 m away from its side for 8 s, back for 8 s,
//! sent as guidance with `saa_status` 1 — the own aircraft flies it and
//! returns to its altitude, and the filter's range σ shrinks. Measurement
//! fidelity (no rendering): the same tracker, estimators and avoider.

fn scenario(dir: &std::path::Path) -> std::path::PathBuf {
    // 90° crossing, 40 m/s, 1.5 km miss, CPA at 60 s: first confirmed ~10 s
    // in, traffic long before any avoidance.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../bench/encounters/crossing-45.toml"))
        .unwrap()
        .replace("duration_s = 60.0", "duration_s = 40.0")
        .replace("time_to_cpa_s = 40.0", "time_to_cpa_s = 60.0")
        .replace("horizontal_miss_m = 0.0", "horizontal_miss_m = 1500.0")
        .replace("speed_mps = 60.0", "speed_mps = 40.0")
        .replace("relative_track_deg = 45.0", "relative_track_deg = 90.0");
    let path = dir.join("ranging.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_traffic_intruder_gets_one_doublet_flown_and_the_range_sigma_shrinks() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", scenario(tmp.path()).to_str().unwrap(), "--fidelity", "measurement", "--json"])
        .args(["--out", out.to_str().unwrap()])
        .env_remove("SAA_SIM_NO_VISION")
        .output()
        .unwrap();
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).expect("summary JSON");
    let saa = &s["saa"];
    println!("{}", serde_json::to_string_pretty(&saa["ranging"]).unwrap());
    let r = &saa["ranging"][0];
    let (start, end) = (r["start_t_s"].as_f64().expect("a doublet"), r["end_t_s"].as_f64().expect("it ended"));
    assert_eq!(r["gave_way"], false, "{r}");
    assert!((end - start - 16.0).abs() < 0.25, "out 8 s and back 8 s: {start}…{end}");
    let dh = r["altitude_change_m"].as_f64().unwrap();
    assert_eq!(dh.abs(), 25.0);
    let (s0, s1) = (r["range_sigma_rel_start"].as_f64().unwrap(), r["range_sigma_rel_end"].as_f64().unwrap());
    assert!(s0 > 0.1 && s1 < 0.5 * s0, "range σ / range {s0} → {s1}");
    assert!(saa["manoeuvres"].as_array().unwrap().iter().all(|m| m["start_t_s"].as_f64().unwrap() >= end));

    let log = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
    let topic = |name: &str| -> Vec<(f64, serde_json::Value)> {
        log.topic::<serde_json::Value>(name).map(|r| r.unwrap()).map(|(t, v)| (t as f64 * 1e-9, v)).collect()
    };
    // The guidance: the SAA's, traffic status throughout, base + dh then base.
    let during: Vec<serde_json::Value> =
        topic("/guidance").into_iter().filter(|(t, _)| *t >= start - 1e-6 && *t < end - 1e-6).map(|(_, g)| g).collect();
    assert!(!during.is_empty());
    let alts: Vec<f64> = during.iter().map(|g| g["guidance"]["altitude_m"].as_f64().unwrap()).collect();
    let base = alts[0] - dh;
    for g in &during {
        assert!(g["source"] == "saa" && g["saa_status"] == 1 && g["active"] == true, "{g}");
        let a = g["guidance"]["altitude_m"].as_f64().unwrap();
        assert!((a - base - dh).abs() < 1e-6 || (a - base).abs() < 1e-6, "{g}");
    }
    assert!(alts.iter().any(|a| (a - base).abs() < 1e-6), "the second half returns to the base");
    // The aircraft flew it: most of the step away, then back to the base.
    let own: Vec<(f64, f64)> =
        topic("/own/truth").into_iter().map(|(t, o)| (t, o["alt_m"].as_f64().unwrap())).collect();
    let furthest = own
        .iter()
        .filter(|(t, _)| *t >= start && *t <= end)
        .map(|(_, a)| (a - base) * dh.signum())
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((15.0..=35.0).contains(&furthest), "flew {furthest} m of the {dh} m step");
    let back = own.iter().find(|(t, _)| *t >= end + 3.0).map(|(_, a)| a - base).expect("run goes on");
    assert!(back.abs() < 5.0, "{back} m off the base 3 s after the doublet");
}
