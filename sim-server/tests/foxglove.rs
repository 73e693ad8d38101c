//! The telemetry opens in Foxglove, and a run can be watched live: the
//! official SDK's message types in the file, read back and decoded by
//! independent readers (Python `mcap` + `mcap-protobuf-support`), and the
//! SDK's WebSocket server checked with a Python WebSocket client speaking
//! the Foxglove protocol.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

mod common;
use common::{python, repo};

fn head_on(duration_s: f64, time_to_cpa_s: f64) -> String {
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml")).unwrap();
    text.replace("duration_s = 60.0", &format!("duration_s = {duration_s:.1}"))
        .replace("time_to_cpa_s = 40.0", &format!("time_to_cpa_s = {time_to_cpa_s:.1}"))
}

fn check(py: &Path, args: &[&str]) -> String {
    common::foxglove_check(py, args)
}

#[test]
fn runs_carry_the_foxglove_scene_transforms_and_every_aircrafts_fix() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    // 12 s: two copies of the models (every 10 s) and a loss of well clear
    // would need more; the colour check runs on every scene update anyway.
    let scenario = tmp.path().join("short.toml");
    std::fs::write(&scenario, head_on(12.0, 40.0)).unwrap();
    let out = tmp.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", scenario.to_str().unwrap(), "--no-vision", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    check(&py, &["mcap", out.join("telemetry.mcap").to_str().unwrap()]);
}

#[test]
fn the_well_clear_volume_is_red_exactly_while_well_clear_is_lost() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    // CPA at 3 s, unequipped: well clear is lost around it, kept before and after.
    let scenario = tmp.path().join("cpa.toml");
    std::fs::write(&scenario, head_on(12.0, 3.0)).unwrap();
    let out = tmp.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", scenario.to_str().unwrap(), "--no-vision", "--allow-fail", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed = check(&py, &["mcap", out.join("telemetry.mcap").to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_str(printed.lines().last().unwrap()).unwrap();
    let lost = v["well_clear_lost_updates"].as_u64().unwrap();
    assert!((1..12).contains(&lost), "{printed}");
}

#[test]
fn rendered_runs_annotate_the_camera_images_with_detections_tracks_and_truth() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    // CPA at 16 s: the intruder starts ~1.6 km away, where the chain finds it.
    let scenario = tmp.path().join("near.toml");
    std::fs::write(&scenario, head_on(4.0, 16.0)).unwrap();
    let out = tmp.path().join("out");
    let o = common::saa_sim(&[
        "run",
        scenario.to_str().unwrap(),
        "--frames-to",
        "mcap",
        "--frames-hz",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    check(&py, &["mcap", out.join("telemetry.mcap").to_str().unwrap(), "--annotations"]);
    let log = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
    let image = log.messages.iter().find(|m| m.topic.ends_with("/image")).expect("an image");
    let msg = <foxglove::messages::CompressedImage as foxglove::Decode>::decode(image.data.as_slice()).unwrap();
    assert_eq!(msg.format, "png");
    assert_eq!(&msg.data[..8], b"\x89PNG\r\n\x1a\n");
}

/// `saa-sim run --live 127.0.0.1:0`: the address it prints, and the process.
fn start_live_run(scenario: &Path, out: &Path) -> (String, std::process::Child) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", scenario.to_str().unwrap(), "--no-vision", "--live", "127.0.0.1:0", "--out"])
        .arg(out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(rest) = line.strip_prefix("live view    ") {
                let _ = tx.send(rest.split_whitespace().next().unwrap_or_default().to_owned());
            }
        }
    });
    let url = rx.recv_timeout(Duration::from_secs(60)).expect("the run prints its live view's address");
    (url, child)
}

#[test]
fn a_live_run_streams_what_its_file_gets_to_a_foxglove_websocket_client() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let scenario = tmp.path().join("live.toml");
    // 12 s in real time (--live paces it): the second copy of the models comes at 10 s.
    std::fs::write(&scenario, head_on(12.0, 40.0)).unwrap();
    let out = tmp.path().join("out");
    let (url, mut child) = start_live_run(&scenario, &out);
    let received = tmp.path().join("live.json");
    let printed = check(&py, &["live", &url, received.to_str().unwrap(), "30"]);
    let status = child.wait().unwrap();
    assert!(status.success(), "the run failed; client saw {printed}");
    common::assert_live_matches_file(&received, &out.join("telemetry.mcap"), true);
    let live: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&received).unwrap()).unwrap();
    let advertised: Vec<&str> = live["advertised"].as_array().unwrap().iter().filter_map(|t| t.as_str()).collect();
    for t in ["/foxglove/intruders/C172/location", "/foxglove/own/location", "/separation", "/fc/status"] {
        assert!(advertised.contains(&t), "{t} not advertised: {advertised:?}");
    }
}

#[test]
fn a_bad_live_address_is_refused_before_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/head-on.toml");
    for (addr, says) in [("nowhere", "HOST:PORT"), ("127.0.0.1:99999", "port"), ("192.0.2.1:0", "cannot listen")] {
        let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
            .args(["run", scenario.to_str().unwrap(), "--no-vision", "--live", addr, "--out"])
            .arg(tmp.path().join("out"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{addr}: {err}");
        assert!(err.contains(says), "{addr}: {err}");
        assert!(!tmp.path().join("out/telemetry.mcap").exists());
    }
}
