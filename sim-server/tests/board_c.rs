//! The C board library (`boards/c`): its unit tests against the Rust
//! encoders' golden packets, then the same and the decoder fuzz harness
//! under AddressSanitizer + UBSan, built with the system's `cc` by its
//! Makefile (into target/, not the source tree); and its example board
//! flying the default head-on against `saa-sim run` over a pty and over
//! SLCAN, lockstep.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn make(target: &str) -> std::process::Output {
    let root = root();
    let out = root.join("target/boards-c");
    Command::new("make")
        .args(["-C", "boards/c", target, &format!("OUT={}", out.display())])
        .current_dir(&root)
        .output()
        .expect("make runs (build-essential: scripts/test installs it)")
}

#[test]
fn the_c_library_agrees_with_the_rust_encoders() {
    let o = make("test");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("14 packet types agree"), "{text}");
}

#[test]
fn the_c_tests_and_the_decoder_fuzz_pass_under_sanitizers() {
    let o = make("sanitize");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("fuzz_decoders: 200000 iterations"), "{text}");
}

/// The example board on a new pty (with `--slcan` as a USB-CAN adapter),
/// `saa-sim run` against it; the board's exit line and the summary.
fn fly(slcan: bool) -> (String, serde_json::Value) {
    let built = make("board");
    assert!(built.status.success(), "{}", String::from_utf8_lossy(&built.stderr));
    let mut board = Command::new(root().join("target/boards-c/saa-board-c"));
    board.arg("--pty");
    if slcan {
        board.arg("--slcan");
    }
    let mut board = board.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("the board starts");
    let mut line = String::new();
    BufReader::new(board.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let pty = line.trim().strip_prefix("pty ").unwrap_or_else(|| panic!("no pty: {line:?}")).to_owned();
    let out = std::env::temp_dir().join(format!("saa-board-c-{slcan}-{}", std::process::id()));
    let spec = if slcan { format!("slcan:{pty}") } else { format!("serial:{pty}") };
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", "scenarios/head-on.toml", "--fc", &spec, "--no-vision", "--allow-fail", "--json"])
        .args(["--out", out.to_str().unwrap()])
        .current_dir(root())
        .output()
        .unwrap();
    let done = board.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(done.status.success(), "the board: {}", String::from_utf8_lossy(&done.stderr));
    (String::from_utf8_lossy(&done.stderr).into_owned(), serde_json::from_slice(&o.stdout).unwrap())
}

#[test]
fn the_c_example_board_flies_the_head_on_over_a_pty_and_over_slcan() {
    let mut hashes = Vec::new();
    for slcan in [false, true] {
        let (board, s) = fly(slcan);
        let link = &s["link"];
        assert_eq!(link["mode"], "lockstep", "{link}");
        assert_eq!(link["counters"]["rx_bad"], 0, "{link}");
        assert_eq!(link["timeouts"], 0, "{link}");
        assert!(s["simulated_s"].as_f64() >= Some(59.9) && s["aborted"].is_null(), "{}", s["simulated_s"]);
        // Every controller step answered, nothing the board received was bad.
        assert!(board.contains("session ended, 7201 steps") && board.contains("0 bad frames"), "{board}");
        // It flew the aircraft: altitude within 5 m and airspeed within 2 m/s of the trim all the way.
        let log =
            sim_server::telemetry::read_log(std::path::Path::new(s["telemetry"]["path"].as_str().unwrap())).unwrap();
        let truth: Vec<serde_json::Value> = log.topic("/own/truth").map(|r| r.unwrap().1).collect();
        let worst = |f: &dyn Fn(&serde_json::Value) -> f64| truth.iter().map(f).fold(0.0f64, f64::max);
        let alt = worst(&|t| (t["alt_m"].as_f64().unwrap() - 1000.0).abs());
        let speed = worst(&|t| (t["tas_mps"].as_f64().unwrap() - 30.0).abs());
        assert!(truth.len() > 7000 && alt < 5.0 && speed < 2.0, "altitude off by {alt} m, airspeed by {speed} m/s");
        hashes.push(s["telemetry"]["sha256"].clone());
    }
    assert_eq!(hashes[0], hashes[1], "lockstep: the same flight whatever the medium");
}
