//! DroneCAN against pydronecan on SLCAN over a pty: our sensor nodes'
//! messages decode with the right values, and its ArrayCommand / RawCommand
//! move our surfaces and throttle.
#![allow(clippy::disallowed_methods)] // the tests bound wall-clock waits for child processes

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};

mod common;
use common::{python, repo};

#[test]
fn pydronecan_reads_our_sensor_nodes_and_its_commands_move_our_surfaces() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let commands = tmp.path().join("commands.json");
    let mut peer = Command::new(py)
        .arg(repo().join("tests/python/dronecan_peer.py"))
        .arg(&commands)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(peer.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let pty = line.split_whitespace().nth(1).unwrap().to_owned();

    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml"))
        .unwrap()
        .replace("duration_s = 60.0", "duration_s = 6.0");
    let scenario = tmp.path().join("d.toml");
    std::fs::write(&scenario, text).unwrap();
    let run_dir = tmp.path().join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args([
            "run",
            scenario.to_str().unwrap(),
            "--fc",
            &format!("slcan:{pty},dronecan"),
            "--out",
            run_dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut rest = String::new();
    out.read_to_string(&mut rest).unwrap();
    let status = peer.wait().unwrap();
    let mut err = String::new();
    peer.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(status.success(), "pydronecan peer: {err}");
    let report: serde_json::Value = serde_json::from_str(rest.lines().last().unwrap()).unwrap();

    // What pydronecan received: every kind, from the configured nodes, with physical values.
    assert!(report["bad"].as_array().unwrap().is_empty(), "{report}");
    let seen = &report["seen"];
    assert!(seen["imu"].as_u64().unwrap() >= 700, "{report}");
    for k in ["mag", "pressure", "temperature", "airdata"] {
        assert!(seen[k].as_u64().unwrap() >= 230, "{k}: {report}");
    }
    assert!(seen["fix"].as_u64().unwrap() >= 29 && seen["status"].as_u64().unwrap() >= 20, "{report}");
    assert_eq!(report["nodes"], serde_json::json!({"imu": 20, "mag": 21, "air": 22, "gps": 23}));
    let az = report["accel_z_level_mean"].as_f64().unwrap();
    assert!((-10.2..-9.4).contains(&az), "level accel z {az}");

    // What it sent moved our actuators: each command shows up, f16-exact, on /fc/actuators at its IMU's time.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("summary.json")).unwrap()).unwrap();
    assert!(summary["link"]["timeouts"].as_u64().unwrap() == 0, "{}", summary["link"]);
    // The three malformed transfers were counted and dropped; the LogMessage was not an error.
    assert_eq!(report["injected"], 3, "{report}");
    assert_eq!(summary["link"]["counters"]["rx_bad"], 3, "{}", summary["link"]);
    let exchanged: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&commands).unwrap()).unwrap();
    let sent: Vec<(u64, f64, f64, f64, i64)> = serde_json::from_value(exchanged["sent"].clone()).unwrap();
    let log = sim_server::telemetry::read_log(&run_dir.join("telemetry.mcap")).unwrap();
    values_match_the_logged_sensors(&log, &exchanged["got"]);
    let applied: std::collections::HashMap<u64, serde_json::Value> = log
        .topic::<serde_json::Value>("/fc/actuators")
        .map(|m| m.unwrap())
        .map(|(t, v)| ((t + 500) / 1000, v))
        .collect();
    let mut matched = 0;
    for (t_us, aileron, elevator, _rudder, raw) in &sent {
        let Some(a) = applied.get(t_us) else { continue };
        let close = |x: &serde_json::Value, want: f64| (x.as_f64().unwrap() - want).abs() < 2e-3;
        if close(&a["aileron"], *aileron)
            && close(&a["elevator"], *elevator)
            && close(&a["throttle"], *raw as f64 / 8191.0)
        {
            matched += 1;
        }
    }
    // The malformed transfers carried rudder 1.0; the peer only ever sends 0
    // (before its first command the surfaces sit at trim, ≈ 0).
    let bad: Vec<_> = applied.iter().filter(|(_, a)| a["rudder"].as_f64().unwrap().abs() > 0.01).take(5).collect();
    assert!(bad.is_empty(), "a malformed command was applied: {bad:?}");
    assert!(matched as f64 >= 0.95 * sent.len() as f64, "{matched} of {} commands applied as sent", sent.len());
    // The aileron pulse (0.2 from 5.0 to 5.5 s) rolled the aircraft right.
    let truths: Vec<serde_json::Value> = log.topic::<serde_json::Value>("/own/truth").map(|m| m.unwrap().1).collect();
    let p_at = |t: f64| truths[(t * 120.0) as usize]["rates_body_radps"][0].as_f64().unwrap();
    assert!(p_at(5.4) > p_at(4.9) + 0.05, "roll rate {} → {}", p_at(4.9), p_at(5.4));
}

/// Every value pydronecan decoded is the sample we logged, to the precision of
/// its DSDL field (float16: 2⁻¹¹ relative; float32; integer 1e-8 deg / mm).
fn values_match_the_logged_sensors(log: &sim_server::telemetry::LogContents, got: &serde_json::Value) {
    use saa_types::{BaroSample, GpsFix, ImuSample, MagSample, PitotSample};
    let f16_close = |a: f64, b: f64| (a - b).abs() <= 1e-3 * b.abs() + 1e-7;
    let list = |k: &str| got[k].as_array().unwrap().clone();
    let nums =
        |v: &serde_json::Value| -> Vec<f64> { v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect() };

    let imu: std::collections::HashMap<u64, ImuSample> = log
        .topic::<ImuSample>("/sensors/imu")
        .map(|m| m.unwrap().1)
        .map(|s| ((s.t_s * 1e6).round() as u64, s))
        .collect();
    let rx = list("imu");
    assert!(rx.len() >= 700);
    for v in &rx {
        let v = nums(v);
        let s = imu.get(&(v[0] as u64)).unwrap_or_else(|| panic!("RawIMU at {} µs was never sampled", v[0]));
        for i in 0..3 {
            assert!(f16_close(v[1 + i], s.accel_body_mps2[i]), "accel[{i}] {} vs {:?}", v[1 + i], s);
            assert!(f16_close(v[4 + i], s.gyro_body_radps[i]), "gyro[{i}] {} vs {:?}", v[4 + i], s);
        }
    }

    // Messages without a timestamp arrive in the order sampled: the received
    // run is a contiguous stretch of the logged one.
    fn in_order<T>(what: &str, rx: &[Vec<f64>], logged: &[T], same: impl Fn(&[f64], &T) -> bool) {
        assert!(!rx.is_empty(), "no {what} received");
        let k = logged.iter().position(|s| same(&rx[0], s)).unwrap_or_else(|| panic!("first {what} never logged"));
        for (i, v) in rx.iter().enumerate() {
            let s = logged.get(k + i).unwrap_or_else(|| panic!("{what} #{i} beyond the log"));
            assert!(same(v, s), "{what} #{i}: received {v:?}, logged {}", i + k);
        }
    }
    let mags: Vec<MagSample> = log.topic::<MagSample>("/sensors/mag").map(|m| m.unwrap().1).collect();
    let rx: Vec<Vec<f64>> = list("mag").iter().map(nums).collect();
    in_order("MagneticFieldStrength2", &rx, &mags, |v, s| (0..3).all(|i| f16_close(v[i], s.field_body_ut[i] / 100.0)));
    let baros: Vec<BaroSample> = log.topic::<BaroSample>("/sensors/baro").map(|m| m.unwrap().1).collect();
    let rx: Vec<Vec<f64>> = list("pressure").iter().map(|v| vec![v.as_f64().unwrap()]).collect();
    in_order("StaticPressure", &rx, &baros, |v, s| (v[0] - s.static_pa).abs() <= 1e-6 * s.static_pa);
    let pitots: Vec<PitotSample> = log.topic::<PitotSample>("/sensors/pitot").map(|m| m.unwrap().1).collect();
    let rx: Vec<Vec<f64>> = list("airdata").iter().map(|v| vec![v.as_f64().unwrap()]).collect();
    in_order("RawAirData", &rx, &pitots, |v, s| {
        (v[0] - s.differential_pa).abs() <= 1e-6 * s.differential_pa.abs() + 1e-6
    });

    let fixes: std::collections::HashMap<u64, GpsFix> = log
        .topic::<GpsFix>("/sensors/gps")
        .map(|m| m.unwrap().1)
        .map(|f| ((f.t_delivered_s * 1e6).round() as u64, f))
        .collect();
    let rx = list("fix");
    assert!(rx.len() >= 29);
    for v in &rx {
        let v = nums(v);
        let f = fixes.get(&(v[0] as u64)).unwrap_or_else(|| panic!("Fix2 at {} µs was never logged", v[0]));
        assert_eq!(v[1] as u64, (f.t_valid_s * 1e6).round() as u64);
        assert!((v[2] * 1e-8 - f.lat_deg).abs() <= 1e-8 && (v[3] * 1e-8 - f.lon_deg).abs() <= 1e-8, "{v:?} {f:?}");
        assert!((v[4] * 1e-3 - f.alt_m).abs() <= 1e-3, "{v:?} {f:?}");
        for i in 0..3 {
            assert!((v[5 + i] - f.vel_ned_mps[i]).abs() <= 1e-6 * f.vel_ned_mps[i].abs() + 1e-6, "{v:?} {f:?}");
        }
        assert_eq!(v[8] as u8, f.satellites);
    }
}

#[test]
fn an_empty_bus_is_a_clear_error_not_a_run_on_failsafe() {
    let (_master, slave) = serialport::TTYPort::pair().unwrap();
    let pty = serialport::SerialPort::name(&slave).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml"))
        .unwrap()
        .replace("duration_s = 60.0", "duration_s = 2.0")
        + "\n[flight_controller.dronecan]\nwait_for_node_s = 1.0\n";
    let scenario = tmp.path().join("d.toml");
    std::fs::write(&scenario, text).unwrap();
    let started = std::time::Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", scenario.to_str().unwrap(), "--fc", &format!("slcan:{pty},dronecan")])
        .args(["--out", tmp.path().join("o").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no other node") && err.contains("NodeStatus"), "{err}");
    assert!(started.elapsed() < std::time::Duration::from_secs(8));
}
