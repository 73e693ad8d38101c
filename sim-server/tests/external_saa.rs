//! An external SAA computer over docs/saa-protocol.md (`--saa external:…`):
//! the Python client's threshold detector flies the default head-on through
//! our trackers, filters and avoidance; computers that send garbage, stall,
//! disconnect, lose the framing or speak another version get a clear error
//! or an aborted run with its files kept, never a hang.
//! Needs a graphics adapter and the Python environment (scripts/test).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

mod common;
use common::{python, repo};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("saa-external-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A Python external computer (`script` with `args`), once it listens: the process and its address.
fn start(python: &Path, script: &Path, args: &[&str]) -> (Child, String) {
    let mut cmd = Command::new(python);
    cmd.arg(script).args(args).env("PYTHONPATH", repo().join("clients/python"));
    listening(cmd)
}

/// Starts an external computer and reads its `listening on ADDR` line.
fn listening(mut cmd: Command) -> (Child, String) {
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().expect("the computer starts");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let addr = line.trim().strip_prefix("listening on ").unwrap_or_else(|| panic!("no address: {line:?}")).to_owned();
    (child, addr)
}

/// `saa-sim run` with the vision on and the external computer at `addr`.
fn run(scenario: &Path, out: &Path, addr: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--json"])
        .args(["--saa", &format!("external:{addr}")])
        .env_remove("SAA_SIM_NO_VISION")
        .output()
        .unwrap()
}

/// The default head-on cut to `duration_s`, with `extra` TOML appended.
fn head_on(dir: &Path, duration_s: f64, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml"))
        .unwrap()
        .replace("duration_s = 60.0", &format!("duration_s = {duration_s:.1}"));
    let path = dir.join(format!("head-on-{duration_s:.0}.toml"));
    std::fs::write(&path, format!("{text}\n{extra}")).unwrap();
    path
}

/// Flies `scenario` against the Python computer `script` with `args`; its summary
/// (the run may fail its verdict: exit 3).
fn fly_python(py: &Path, script: &Path, args: &[&str], scenario: &Path, out: &Path) -> serde_json::Value {
    let (mut child, addr) = start(py, script, args);
    let o = run(scenario, out, &addr);
    child.wait().unwrap();
    assert!(o.status.success() || o.status.code() == Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    summary(out)
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary.json is written")).unwrap()
}

#[test]
fn the_python_threshold_detector_flies_the_head_on() {
    let Some(py) = python() else { return };
    let script = repo().join("clients/python/examples/threshold_detector.py");
    let (mut child, addr) = start(&py, &script, &["--listen", "127.0.0.1:0"]);
    let out = scratch("detector");
    let o = run(&repo().join("scenarios/head-on.toml"), &out, &addr);
    child.wait().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    let c = &s["saa_computer"];
    assert_eq!(c["spec"], format!("external:{addr}"));
    assert_eq!(c["name"], "threshold-detector");
    assert!(c["captures_sent"].as_u64() > Some(500) && c["answers"] == c["captures_sent"], "{c}");
    assert_eq!(c["malformed"], 0);
    // Detected and confirmed by our tracker, estimated, avoided.
    let intruder = &s["vision"]["intruders"][0];
    assert!(intruder["first_confirmed_range_m"].as_f64() > Some(800.0), "{intruder}");
    assert!(s["saa"]["first_avoid_t_s"].is_number(), "{}", s["saa"]);
    assert_eq!(s["nmac"], false);
    assert_eq!(s["pass"]["passed"], true, "{}", s["pass"]);
}

/// The built-in vision run through the protocol by the Rust client
/// (`saa-sim saa-computer`, another process, a Unix socket) flies the same
/// run as in-process: the same telemetry, hash for hash and message for
/// message, lockstep. 35 s of the head-on: past the first confirmed track and
/// the avoidance decision (both 23.9 s).
#[test]
fn the_builtin_vision_through_the_protocol_gives_the_builtin_telemetry() {
    let dir = scratch("rust-client");
    let scenario = head_on(&dir, 35.0, "");
    let sock = dir.join("vision.sock");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_saa-sim"));
    cmd.args(["saa-computer", scenario.to_str().unwrap(), "--sessions", "1"])
        .args(["--listen", &format!("unix:{}", sock.display())]);
    let (mut child, addr) = listening(cmd);
    let external = run(&scenario, &dir.join("external"), &addr);
    child.wait().unwrap();
    assert!(external.status.success(), "{}", String::from_utf8_lossy(&external.stderr));
    let builtin = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", scenario.to_str().unwrap(), "--out", dir.join("builtin").to_str().unwrap(), "--json"])
        .env_remove("SAA_SIM_NO_VISION")
        .output()
        .unwrap();
    assert!(builtin.status.success(), "{}", String::from_utf8_lossy(&builtin.stderr));
    let (e, b) = (summary(&dir.join("external")), summary(&dir.join("builtin")));
    assert_eq!(e["saa_computer"]["name"], "saa-sim builtin vision");
    assert_eq!(e["saa_computer"]["malformed"], 0);
    assert!(e["saa_computer"]["detections"].as_u64() > Some(1000), "{}", e["saa_computer"]);
    // The avoidance flew inside the window, so the hash covers a loop the vision steered.
    assert!(b["saa"]["first_avoid_t_s"].as_f64() < Some(35.0), "{}", b["saa"]);
    assert_eq!(e["telemetry"]["sha256"], b["telemetry"]["sha256"]);
    // And every message, the unhashed vision records and estimates too.
    let read = |d: &str| sim_server::telemetry::read_log(&dir.join(d).join("telemetry.mcap")).unwrap().messages;
    let (em, bm) = (read("external"), read("builtin"));
    assert_eq!(em.len(), bm.len());
    assert!(bm.iter().any(|m| m.topic == "/saa/estimates"));
    for (x, y) in em.iter().zip(&bm) {
        assert!(
            x.topic == y.topic && x.log_time_ns == y.log_time_ns && x.data == y.data,
            "{} at {} ns differs",
            y.topic,
            y.log_time_ns
        );
    }
}

/// The head-on, 4 s, one camera, a 1 s answer time-out.
fn short_scenario(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml"))
        .unwrap()
        .replace("duration_s = 60.0", "duration_s = 4.0");
    let path = dir.join("s.toml");
    std::fs::write(&path, format!("{text}\n[camera]\npreset = \"cam752\"\n\n[saa]\ntimeout_s = 1.0\n")).unwrap();
    path
}

#[test]
fn garbage_is_refused_and_counted_and_the_run_goes_on() {
    let Some(py) = python() else { return };
    let dir = scratch("garbage");
    let (mut child, addr) = start(&py, &repo().join("tests/python/saa_misbehaving.py"), &["garbage"]);
    let o = run(&short_scenario(&dir), &dir.join("out"), &addr);
    child.wait().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = &summary(&dir.join("out"))["saa_computer"];
    let answers = c["answers"].as_u64().unwrap();
    assert!(answers >= 40, "{c}");
    // Three refused per answer: not JSON, another capture's, a detection off the frame.
    assert_eq!(c["malformed"].as_u64(), Some(3 * answers), "{c}");
    assert!(c["lost"].is_null());
}

#[test]
fn a_computer_that_stalls_disconnects_or_loses_the_framing_aborts_the_run_and_keeps_its_files() {
    let Some(py) = python() else { return };
    for (mode, why) in
        [("stall", "did not answer capture 5"), ("disconnect", "went away at capture 5"), ("huge", "out of step")]
    {
        let dir = scratch(mode);
        let (mut child, addr) = start(&py, &repo().join("tests/python/saa_misbehaving.py"), &[mode]);
        #[allow(clippy::disallowed_methods)] // wall time: the run must not hang
        let started = std::time::Instant::now();
        let o = run(&short_scenario(&dir), &dir.join("out"), &addr);
        child.kill().ok();
        child.wait().unwrap();
        assert!(started.elapsed().as_secs() < 30, "{mode}: the run took {:?}", started.elapsed());
        assert_eq!(o.status.code(), Some(5), "{mode}: {}", String::from_utf8_lossy(&o.stderr));
        let s = summary(&dir.join("out"));
        let aborted = s["aborted"].as_str().unwrap_or_default();
        assert!(aborted.contains(why), "{mode}: {aborted}");
        assert_eq!(s["pass"]["passed"], false);
        assert!(s["saa_computer"]["lost"].as_str().is_some_and(|l| l.contains(why)), "{mode}: {}", s["saa_computer"]);
        // What was flown until then is kept and readable.
        assert!(s["simulated_s"].as_f64() > Some(0.4), "{mode}: {}", s["simulated_s"]);
        assert!(std::fs::metadata(dir.join("out/telemetry.mcap")).unwrap().len() > 10_000);
    }
}

#[test]
fn a_suite_flies_every_run_with_the_external_computer_jobs_at_a_time() {
    let Some(py) = python() else { return };
    let dir = scratch("suite");
    short_scenario(&dir);
    let suite = dir.join("suite.toml");
    std::fs::write(
        &suite,
        "[suite]\nname = \"external\"\nscenarios = [\"s.toml\"]\nseeds = [1, 2]\nfidelity = \"rendered\"\n",
    )
    .unwrap();
    let script = repo().join("clients/python/examples/threshold_detector.py");
    let (mut child, addr) = start(&py, &script, &["--listen", "127.0.0.1:0", "--sessions", "2"]);
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["suite", suite.to_str().unwrap(), "--jobs", "2", "--json", "--out", out.to_str().unwrap()])
        .args(["--saa", &format!("external:{addr}")])
        .env_remove("SAA_SIM_NO_VISION")
        .output()
        .unwrap();
    child.wait().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut runs = 0;
    for entry in std::fs::read_dir(out.join("runs")).unwrap() {
        let run = entry.unwrap().path();
        let c = &summary(&run)["saa_computer"];
        assert_eq!(c["name"], "threshold-detector", "{}: {c}", run.display());
        assert!(c["answers"].as_u64() >= Some(40) && c["answers"] == c["captures_sent"], "{c}");
        runs += 1;
    }
    assert_eq!(runs, 2);
    let bad = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["suite", suite.to_str().unwrap(), "--saa", "external:nowhere"])
        .output()
        .unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("--saa"));
}

#[test]
fn a_unix_socket_carries_the_same() {
    let Some(py) = python() else { return };
    let dir = scratch("unix");
    let sock = dir.join("saa.sock");
    let _ = std::fs::remove_file(&sock);
    let (mut child, addr) =
        start(&py, &repo().join("tests/python/saa_misbehaving.py"), &["unix", sock.to_str().unwrap()]);
    assert_eq!(addr, format!("unix:{}", sock.display()));
    let o = run(&short_scenario(&dir), &dir.join("out"), &addr);
    child.wait().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = &summary(&dir.join("out"))["saa_computer"];
    assert!(c["answers"].as_u64() >= Some(40) && c["answers"] == c["captures_sent"] && c["malformed"] == 0, "{c}");
}

#[test]
fn another_protocol_version_is_a_clear_error() {
    let Some(py) = python() else { return };
    let dir = scratch("old");
    let (mut child, addr) = start(&py, &repo().join("tests/python/saa_misbehaving.py"), &["old"]);
    let o = run(&short_scenario(&dir), &dir.join("out"), &addr);
    child.wait().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("protocol version 99") && err.contains("speaks 1"), "{err}");
}

#[test]
fn nobody_listening_is_a_clear_error() {
    let dir = scratch("nobody");
    // A port just released: nothing listens there.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let o = run(&short_scenario(&dir), &dir.join("out"), &format!("127.0.0.1:{port}"));
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("cannot connect to the external SAA computer"), "{err}");
    let bad = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", "scenarios/head-on.toml", "--saa", "external:nowhere"])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&bad.stderr).contains("external:HOST:PORT"));
}

/// Frames through the simulator's shared memory are the frames sent inline:
/// the built-in vision answers the same, message for message, and the Python
/// detector (NumPy views of the mapping) finds the same.
#[test]
fn shared_memory_carries_the_same_frames() {
    let dir = scratch("shm");
    let scenario = short_scenario(&dir);
    let mut tried = Vec::new();
    for (name, shm) in [("inline", false), ("shm", true)] {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_saa-sim"));
        cmd.args(["saa-computer", scenario.to_str().unwrap(), "--sessions", "1", "--listen", "127.0.0.1:0"]);
        if shm {
            cmd.arg("--shm");
        }
        let (mut child, addr) = listening(cmd);
        let o = run(&scenario, &dir.join(name), &addr);
        child.wait().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(summary(&dir.join(name))["saa_computer"]["frames"], name);
        tried.push(sim_server::telemetry::read_log(&dir.join(name).join("telemetry.mcap")).unwrap().messages);
    }
    let vision = |m: &[sim_server::telemetry::LoggedMessage]| -> Vec<Vec<u8>> {
        m.iter().filter(|m| m.topic.starts_with("/vision/")).map(|m| m.data.clone()).collect()
    };
    assert!(!vision(&tried[0]).is_empty());
    assert_eq!(vision(&tried[0]), vision(&tried[1]));
    let Some(py) = python() else { return };
    let script = repo().join("clients/python/examples/threshold_detector.py");
    let mut found = Vec::new();
    for frames in ["inline", "shm"] {
        let (mut child, addr) = start(&py, &script, &["--listen", "127.0.0.1:0", "--frames", frames]);
        let out = dir.join(format!("py-{frames}"));
        let o = run(&scenario, &out, &addr);
        child.wait().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let c = summary(&out)["saa_computer"].clone();
        assert_eq!(c["frames"], frames);
        found.push((c["answers"].clone(), c["detections"].clone()));
    }
    assert_eq!(found[0], found[1]);
}

/// The Python avoider (`returns: guidance`) decides from our estimates and
/// its guidance flies: the default head-on, 40 s (past the encounter's
/// alert), avoided by its climbing right turn, the summary saying whose
/// guidance flew.
#[test]
fn the_python_avoider_flies_its_guidance_from_our_estimates() {
    let Some(py) = python() else { return };
    let dir = scratch("avoider");
    let scenario = head_on(&dir, 40.0, "");
    let script = repo().join("clients/python/examples/estimate_avoider.py");
    let out = dir.join("out");
    let s = fly_python(&py, &script, &["--listen", "127.0.0.1:0"], &scenario, &out);
    let c = &s["saa_computer"];
    assert_eq!((c["name"].as_str(), c["returns"].as_str()), (Some("estimate-avoider"), Some("guidance")), "{c}");
    assert!(c["answers"] == c["captures_sent"] && c["malformed"] == 0, "{c}");
    let saa = &s["saa"];
    assert_eq!(saa["guidance_by"], "external", "{saa}");
    let avoid_t = saa["first_avoid_t_s"].as_f64().unwrap_or_else(|| panic!("it avoided: {saa}"));
    assert!(avoid_t > s["vision"]["intruders"][0]["first_confirmed_t_s"].as_f64().unwrap(), "{saa}");
    // Its climb flew: 150 m above the cruise at the end.
    let log = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
    let guidance: Vec<serde_json::Value> = log.topic::<serde_json::Value>("/guidance").map(|r| r.unwrap().1).collect();
    assert!(guidance.iter().any(|g| g.to_string().contains("altitude_m")), "{guidance:?}");
    assert_eq!(s["nmac"], false);
}

/// Paced to the wall clock, an external computer slower than its latency
/// budget makes late outputs and dropped captures, counted, and the loop
/// keeps its pace: the run completes.
#[test]
fn in_realtime_a_slow_external_computer_is_late_and_dropped_and_the_run_goes_on() {
    let Some(py) = python() else { return };
    let dir = scratch("realtime");
    let (mut child, addr) = start(&py, &repo().join("tests/python/saa_misbehaving.py"), &["slow"]);
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", short_scenario(&dir).to_str().unwrap(), "--out", out.to_str().unwrap(), "--json"])
        .args(["--realtime", "--saa", &format!("external:{addr}")])
        .env_remove("SAA_SIM_NO_VISION")
        .output()
        .unwrap();
    child.kill().ok();
    child.wait().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    let p = &s["saa_pipeline"];
    // 4 s at 10 Hz, answers every ≥ 0.25 s: at most ~16 answered, the rest dropped.
    assert!(p["late"].as_u64() > Some(0) && p["dropped"].as_u64() > Some(10), "{p}");
    let c = &s["saa_computer"];
    assert!(c["answers"].as_u64() < Some(20) && c["malformed"] == 0 && c["lost"].is_null(), "{c}");
    assert!(s["real_time_factor"].as_f64().is_some_and(|r| (0.8..1.2).contains(&r)), "{}", s["real_time_factor"]);
}

/// A computer that returns intruder estimates (`returns: estimates`): our
/// risk and avoidance decide on them — a made-up intruder closing head-on
/// is avoided — our trackers and filters do not run, estimates with a bad
/// covariance are refused and counted, and the scoring compares what came
/// with the truth.
#[test]
fn estimates_from_an_external_computer_go_through_our_decision() {
    let Some(py) = python() else { return };
    let dir = scratch("estimates");
    let scenario = head_on(&dir, 12.0, "[camera]\npreset = \"cam752\"\n");
    let out = dir.join("out");
    let s = fly_python(&py, &repo().join("tests/python/saa_misbehaving.py"), &["estimates"], &scenario, &out);
    let c = &s["saa_computer"];
    assert_eq!(c["returns"], "estimates", "{c}");
    assert!(c["answers"] == c["captures_sent"] && c["malformed"].as_u64() > Some(50), "{c}");
    assert_eq!(s["vision"]["detections"], 0, "our detector did not run");
    let saa = &s["saa"];
    assert_eq!((saa["guidance_by"].as_str(), saa["filters_started"].as_u64()), (Some("builtin"), Some(1)), "{saa}");
    assert!(saa["first_avoid_t_s"].as_f64().is_some_and(|t| t >= 2.0), "our avoider acted on them: {saa}");
    let log = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
    let est: Vec<serde_json::Value> = log.topic::<serde_json::Value>("/saa/estimates").map(|r| r.unwrap().1).collect();
    let with = est.iter().find(|e| e["estimates"].as_array().is_some_and(|a| !a.is_empty())).expect("estimates logged");
    assert_eq!(with["estimates"][0]["id"], 7);
    assert!(with["estimates"][0]["wingspan_m"].is_null(), "{with}");
}

/// Colour frames from a colour camera (`pixel_format: rgb8`) and JPEG frames
/// (`compression: jpeg`) reach the computer as it asked: every capture
/// answered and none refused (the computer answers wrongly when a frame is
/// not what it asked for); the summary's vision is ours on the luma either way.
#[test]
fn colour_and_jpeg_frames_arrive_as_asked() {
    let Some(py) = python() else { return };
    let dir = scratch("encodings");
    let text = std::fs::read_to_string(short_scenario(&dir)).unwrap();
    let colour = dir.join("colour.toml");
    std::fs::write(&colour, text.replace("preset = \"cam752\"", "preset = \"cam752\"\ncolor = \"rgb\"")).unwrap();
    for (mode, scenario) in [("rgb", &colour), ("jpeg", &dir.join("s.toml"))] {
        let (mut child, addr) = start(&py, &repo().join("tests/python/saa_misbehaving.py"), &[mode]);
        let out = dir.join(mode);
        let o = run(scenario, &out, &addr);
        child.wait().unwrap();
        assert!(o.status.success(), "{mode}: {}", String::from_utf8_lossy(&o.stderr));
        let c = &summary(&out)["saa_computer"];
        assert!(c["answers"].as_u64() >= Some(40) && c["answers"] == c["captures_sent"], "{mode}: {c}");
        assert_eq!(c["malformed"], 0, "{mode}: the frames were not as asked: {c}");
    }
}
