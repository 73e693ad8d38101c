//! The closed loop over every HIL transport, lockstep determinism, faults,
//! time-outs and the failsafe, protocol version checks.
#![allow(clippy::disallowed_methods)] // the tests bound wall-clock waits for child processes

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{python, repo};

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_saa-sim")).args(args).current_dir(repo()).output().unwrap()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The head-on scenario, shortened, with extra TOML appended.
fn scenario(dir: &Path, name: &str, seconds: f64, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml")).unwrap();
    let text = text.replace("duration_s = 60.0", &format!("duration_s = {seconds}"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("{text}\n{extra}")).unwrap();
    path
}

/// Starts `saa-fc-emu` with `args`; returns it and the address line it prints.
fn emulator(args: &[&str]) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_saa-fc-emu"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let addr = line.split_whitespace().nth(1).expect("emulator prints its address").to_owned();
    (child, addr)
}

fn finish(mut child: Child) {
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if child.try_wait().unwrap().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    panic!("the emulator did not end its session on Bye");
}

fn run_with(dir: &Path, scenario: &Path, out: &str, fc: &str) -> serde_json::Value {
    let out = dir.join(out);
    let o = sim(&["run", scenario.to_str().unwrap(), "--fc", fc, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "--fc {fc}: {}", String::from_utf8_lossy(&o.stderr));
    summary(&out)
}

#[test]
fn every_transport_flies_the_same_trajectory_in_lockstep() {
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario(tmp.path(), "t", 12.0, "");
    let reference = run_with(tmp.path(), &s, "loopback", "loopback");
    let hash = reference["telemetry_sha256"].as_str().unwrap().to_owned();
    assert_eq!(reference["link"]["mode"], "lockstep");
    assert_eq!(reference["link"]["counters"]["rx_bad"], 0);

    let cases: [(&[&str], &str); 3] =
        [(&["--pty"], "serial"), (&["--udp", "127.0.0.1:0"], "udp"), (&["--pty", "--slcan"], "slcan")];
    for (args, scheme) in cases {
        let (child, addr) = emulator(args);
        let fc = format!("{scheme}:{addr}");
        let s2 = run_with(tmp.path(), &s, scheme, &fc);
        finish(child);
        assert_eq!(s2["telemetry_sha256"], hash.as_str(), "--fc {fc} flew another trajectory");
        assert_eq!(s2["link"]["counters"]["rx_bad"], 0, "{fc}");
        assert!(s2["link"]["rtt_median_us"].as_f64().unwrap() > 0.0);
        assert_eq!(s2["link"]["steps"], reference["link"]["steps"]);
    }
}

#[test]
fn twenty_percent_loss_and_50_ms_jitter_still_complete_with_the_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario(
        tmp.path(),
        "lossy",
        3.0,
        "[flight_controller]\nrate_hz = 40\nretry_ms = 120\ntimeout_ms = 2000\n[flight_controller.faults]\ndrop = 0.2\njitter_ms = 50.0\ncorrupt = 0.02\n",
    );
    let out = tmp.path().join("o");
    // A 2 s time-out may fire on this link (a failsafe spell fails the
    // verdict): the run completing with honest counts is what is tested.
    let o = sim(&["run", s.to_str().unwrap(), "--allow-fail", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sm = summary(&out);
    let c = &sm["link"]["counters"];
    assert!(c["fault_dropped"].as_u64().unwrap() > 50, "{c}");
    assert!(c["fault_delayed"].as_u64().unwrap() > 100, "{c}");
    assert!(c["fault_corrupted"].as_u64().unwrap() > 0, "{c}");
    assert!(sm["link"]["retries"].as_u64().unwrap() > 5, "{}", sm["link"]);
    // Corrupted units are caught by the CRC on one side or the other.
    let rejected = c["rx_bad"].as_u64().unwrap() + sm["emulator"]["link"]["rx_bad"].as_u64().unwrap();
    assert!(rejected > 0, "{sm}");
    assert_eq!(sm["simulated_s"], 3.0);
    assert_eq!(sm["link"]["steps"], 121);
}

#[test]
fn an_outage_longer_than_the_timeout_triggers_the_failsafe() {
    let tmp = tempfile::tempdir().unwrap();
    let link = "rate_hz = 40\nretry_ms = 30\ntimeout_ms = 300\n";
    let outage = "[flight_controller.faults]\noutages = [[2.0, 3.5]]\n";
    // The failsafe flies, but a lost controller fails the verdict, unless the
    // scenario says that is what it tests.
    let s = scenario(tmp.path(), "lost", 5.0, &format!("[flight_controller]\n{link}failsafe = \"hold\"\n{outage}"));
    let out = tmp.path().join("lost");
    let o = sim(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let failures = summary(&out)["pass"]["failures"].to_string();
    assert!(failures.contains("stopped answering 1 time(s)"), "{failures}");
    let s = scenario(tmp.path(), "hold", 5.0, &format!("[flight_controller]\n{link}failsafe = \"hold\"\n{outage}"));
    let text = std::fs::read_to_string(&s).unwrap().replace("[pass]\n", "[pass]\nallow_controller_loss = true\n");
    std::fs::write(&s, text).unwrap();
    let out = tmp.path().join("hold");
    let o = sim(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sm = summary(&out);
    assert_eq!(sm["link"]["timeouts"], 1, "{}", sm["link"]);
    let failsafe_steps = sm["link"]["failsafe_steps"].as_u64().unwrap();
    assert!((50..=70).contains(&failsafe_steps), "{failsafe_steps} steps on failsafe for a 1.5 s outage at 40 Hz");
    let events = sm["link"]["events"].to_string();
    assert!(events.contains("failsafe Hold") && events.contains("answering again"), "{events}");

    // failsafe = abort: a clear error, and the telemetry up to the loss is complete.
    let s = scenario(tmp.path(), "abort", 5.0, &format!("[flight_controller]\n{link}failsafe = \"abort\"\n{outage}"));
    let out = tmp.path().join("abort");
    let o = sim(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(5), "{err}");
    assert!(err.contains("stopped answering at t = 2.0"), "{err}");
    let sm = summary(&out);
    assert!(sm["aborted"].as_str().unwrap().contains("stopped answering"));
    let log = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
    let truths = log.topic::<serde_json::Value>("/own/truth").count();
    assert!((240..=250).contains(&truths), "{truths} truth records for 2 s at 120 Hz");
}

#[test]
fn a_controller_speaking_another_protocol_version_is_a_clear_error() {
    // A stand-in board that answers every Hello with a version-9 HelloAck.
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = sock.local_addr().unwrap();
    let board = std::thread::spawn(move || {
        sock.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut buf = [0u8; 256];
        if let Ok((_, from)) = sock.recv_from(&mut buf) {
            let mut ack = vec![0x02, 9, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];
            ack.extend_from_slice(&[9, 1, 0, 0, 0, 0, 0, 0]);
            let crc = crc32(&ack);
            ack.extend_from_slice(&crc.to_le_bytes());
            for _ in 0..3 {
                let _ = sock.send_to(&ack, from);
            }
        }
    });
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario(tmp.path(), "v", 1.0, "");
    let o = sim(&[
        "run",
        s.to_str().unwrap(),
        "--fc",
        &format!("udp:{addr}"),
        "--out",
        tmp.path().join("o").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("protocol version 9") && err.contains("speaks 1"), "{err}");
    board.join().unwrap();
}

#[test]
fn nobody_listening_is_a_time_out_not_a_hang() {
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap(); // bound, silent
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario(tmp.path(), "silent", 1.0, "[flight_controller]\ntimeout_ms = 500\n");
    let started = Instant::now();
    let o = sim(&[
        "run",
        s.to_str().unwrap(),
        "--fc",
        &format!("udp:{}", sock.local_addr().unwrap()),
        "--out",
        tmp.path().join("o").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no answer to the handshake"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(10));
}

/// CRC-32/ISO-HDLC, bit by bit (an independent implementation for the test).
fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

#[test]
fn python_can_talks_to_the_emulator_over_slcan_from_the_protocol_document_alone() {
    let Some(py) = python() else { return };
    let (child, pty) = emulator(&["--pty", "--slcan"]);
    let out = Command::new(py).arg(repo().join("tests/python/slcan_peer.py")).arg(&pty).output().unwrap();
    finish(child);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let r: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(r["hello_ack"]["protocol_version"], 1);
    assert_eq!(r["hello_ack"]["accepted"], 1);
    let steps = r["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 20);
    for s in steps {
        assert_eq!(s["ack_seq"], s["sync_seq"], "every Sync acknowledged: {s}");
        let throttle = s["throttle"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&throttle));
    }
}

#[test]
fn real_time_mode_with_a_free_running_board_over_a_pty() {
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario(tmp.path(), "rt", 2.0, "");
    let (child, pty) = emulator(&["--pty"]);
    let out = tmp.path().join("rt");
    let o = sim(&[
        "run",
        s.to_str().unwrap(),
        "--realtime",
        "--fc",
        &format!("serial:{pty}"),
        "--out",
        out.to_str().unwrap(),
    ]);
    finish(child);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sm = summary(&out);
    assert_eq!(sm["link"]["mode"], "realtime");
    assert_eq!(sm["link"]["timeouts"], 0, "{}", sm["link"]);
    assert!(sm["wall_s"].as_f64().unwrap() >= 1.9, "paced");
    // The board ran on its own clock and its commands arrived, with a measured latency.
    assert!(sm["link"]["counters"]["rx_packets"].as_u64().unwrap() > 200, "{}", sm["link"]);
    assert!(sm["link"]["rtt_median_us"].as_f64().unwrap() > 0.0);
    assert!(sm["deadline_misses"].is_u64());
}

#[test]
fn hitting_the_ground_ends_the_run_failed_with_a_clear_line() {
    // The scenario's own guidance sends the aircraft 100 m below the terrain.
    let tmp = tempfile::tempdir().unwrap();
    let extra = "[[guidance]]\nstart_s = 0.0\nend_s = 60.0\naltitude_m = 850.0\n";
    let s = scenario(tmp.path(), "dive", 60.0, extra);
    let text = std::fs::read_to_string(&s).unwrap().replace("[scene]\n", "[scene]\nground_alt_m = 950.0\n");
    std::fs::write(&s, text).unwrap();
    let out = tmp.path().join("dive");
    let o = sim(&["run", s.to_str().unwrap(), "--no-vision", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(5), "{err}");
    assert!(err.contains("hit the ground"), "{err}");
    let sm = summary(&out);
    let impact = &sm["ground_impact"];
    let t = impact["t_s"].as_f64().unwrap();
    assert!(t > 1.0 && t < 60.0, "{impact}");
    assert!(impact["descent_rate_mps"].as_f64().unwrap() > 0.0, "{impact}");
    assert_eq!(sm["pass"]["passed"], false);
    assert!(sm["simulated_s"].as_f64().unwrap() < 60.0, "the run ends at the impact");
}

#[test]
fn the_emulator_stops_on_sigterm_while_waiting_for_a_session() {
    // As PID 1 of a container it gets `docker stop`'s SIGTERM: it must end at once, not be
    // killed after the grace period.
    let (mut child, _addr) = emulator(&["--udp", "127.0.0.1:0", "--sessions", "0"]);
    let pid = child.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(status.success(), "{status}");
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    panic!("saa-fc-emu did not stop on SIGTERM");
}
