//! MAVLink HIL against an independent flight controller written with
//! pymavlink: lockstep (a HIL_ACTUATOR_CONTROLS for every HIL_SENSOR) over UDP,
//! a pty and PX4-SITL-style TCP; every field decoded and checked by pymavlink.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

mod common;
use common::{python, repo};

fn fc(py: &Path, args: &[&str]) -> Child {
    Command::new(py)
        .arg(repo().join("tests/python/mavlink_fc.py"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn first_line(child: &mut Child) -> (String, BufReader<std::process::ChildStdout>) {
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    (line.split_whitespace().nth(1).unwrap_or_default().to_owned(), out)
}

fn report(mut child: Child, mut out: BufReader<std::process::ChildStdout>) -> serde_json::Value {
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut out, &mut rest).unwrap();
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "pymavlink FC failed: {err}");
    serde_json::from_str(rest.lines().last().unwrap_or("{}")).unwrap()
}

fn scenario(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml"))
        .unwrap()
        .replace("duration_s = 60.0", "duration_s = 15.0");
    let p = dir.join("m.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn run(s: &Path, fc: &str, out: &Path) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", s.to_str().unwrap(), "--fc", fc, "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "--fc {fc}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn check(fc_report: &serde_json::Value, summary: &serde_json::Value, what: &str) {
    let sensors = fc_report["hil_sensor"].as_u64().unwrap();
    assert_eq!(sensors, 1801, "{what}: one HIL_SENSOR per IMU sample (120 Hz × 15 s + the first): {fc_report}");
    assert_eq!(fc_report["answered"], sensors, "{what}");
    assert_eq!(fc_report["receive_errors"], 0, "{what}: pymavlink saw CRC/framing errors: {fc_report}");
    assert!(fc_report["bad"].as_array().unwrap().is_empty(), "{what}: {fc_report}");
    assert_eq!(fc_report["hil_gps"], 75, "{what}: 5 Hz GPS");
    assert!(fc_report["hil_state"].as_u64().unwrap() >= 700, "{what}: 50 Hz HIL_STATE_QUATERNION");
    let az = fc_report["accel_z_level_mean"].as_f64().unwrap();
    assert!((-10.1..-9.5).contains(&az), "{what}: level-flight accel z {az}");
    assert!(fc_report["pressure_alt_error_m"].as_f64().unwrap() < 0.5, "{what}: pressure altitude vs ISA");
    assert!(fc_report["max_time_step_us"].as_u64().unwrap() <= 8_334, "{what}");
    // Lockstep, no time-outs, nothing rejected on our side, and the aircraft flew.
    assert_eq!(summary["link"]["mode"], "lockstep", "{what}");
    assert_eq!(summary["link"]["timeouts"], 0, "{what}");
    assert_eq!(summary["link"]["counters"]["rx_bad"], 0, "{what}");
    assert_eq!(summary["simulated_s"], 15.0);
}

#[test]
fn a_pymavlink_flight_controller_flies_the_loop_over_udp_a_pty_and_tcp() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario(tmp.path());

    for kind in ["udp", "pty"] {
        let mut child = fc(&py, &[kind]);
        let (addr, out) = first_line(&mut child);
        let fc_spec = if kind == "udp" { format!("udp:{addr},mavlink") } else { format!("serial:{addr},mavlink") };
        let summary = run(&s, &fc_spec, &tmp.path().join(kind));
        let r = report(child, out);
        check(&r, &summary, kind);
        let log = sim_server::telemetry::read_log(&tmp.path().join(kind).join("telemetry.mcap")).unwrap();
        let alts: Vec<f64> =
            log.topic::<serde_json::Value>("/own/truth").map(|m| m.unwrap().1["alt_m"].as_f64().unwrap()).collect();
        let worst = alts.iter().map(|a| (a - 1000.0).abs()).fold(0.0, f64::max);
        assert!(worst < 15.0, "{kind}: the pymavlink FC let the altitude stray by {worst} m");
    }

    // PX4 SITL's way round: we listen on TCP, the autopilot connects.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let addr = format!("127.0.0.1:{port}");
    let sim = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args([
            "run",
            s.to_str().unwrap(),
            "--fc",
            &format!("tcp-listen:{addr},mavlink"),
            "--out",
            tmp.path().join("tcp").to_str().unwrap(),
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut child = fc(&py, &["tcp", &addr]);
    let (_, out) = first_line(&mut child);
    let o = sim.wait_with_output().unwrap();
    assert!(o.status.success(), "tcp: {}", String::from_utf8_lossy(&o.stderr));
    let r = report(child, out);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("tcp/summary.json")).unwrap()).unwrap();
    check(&r, &summary, "tcp");
}

#[test]
fn no_autopilot_heartbeat_is_a_clear_error() {
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario(tmp.path());
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args([
            "run",
            s.to_str().unwrap(),
            "--fc",
            &format!("udp:{},mavlink", sock.local_addr().unwrap()),
            "--out",
            tmp.path().join("o").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no HEARTBEAT"), "{err}");
}

#[test]
fn a_board_that_only_sends_heartbeats_is_not_called_lockstep_or_realtime() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario(tmp.path());
    let mut child = fc(&py, &["udp", "--heartbeat-only"]);
    let (addr, out) = first_line(&mut child);
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", s.to_str().unwrap(), "--fc", &format!("udp:{addr},mavlink"), "--out"])
        .arg(tmp.path().join("o"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    let r = report(child, out);
    assert_eq!(r["answered"], 0, "{r}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("o/summary.json")).unwrap()).unwrap();
    // Unpaced and never answered in lockstep: neither lockstep nor realtime.
    assert_eq!(summary["link"]["mode"], "unpaced", "{}", summary["link"]);
    assert_eq!(summary["pass"]["passed"], false, "a silent board fails the verdict: {err}");
    assert!(matches!(o.status.code(), Some(3 | 5)), "{:?}: {err}", o.status.code());
}
