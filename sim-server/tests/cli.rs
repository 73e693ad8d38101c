//! `saa-sim` as users and CI scripts run it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::repo;

fn saa_sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_saa-sim"))
}

fn run(args: &[&str]) -> Output {
    saa_sim().args(args).current_dir(repo()).output().expect("saa-sim runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The head-on scenario shortened to `seconds`, written into `dir`.
fn short_head_on(dir: &Path, seconds: f64, seed: u64) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml")).unwrap();
    let text = text
        .replace("duration_s = 60.0", &format!("duration_s = {seconds}"))
        .replace("seed = 1", &format!("seed = {seed}"));
    let path = dir.join(format!("short-{seed}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn head_on_runs_end_to_end_and_writes_the_contract_fields() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    // Without vision (the tests' default) this ends in an NMAC: verdict FAIL.
    let o = run(&["run", "scenarios/head-on.toml", "--allow-fail", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("head-on") && stdout.contains("NMAC") && stdout.contains("real time"), "{stdout}");
    assert!(stdout.contains(&format!("report       {}", out.join("report.html").display())), "{stdout}");
    assert!(
        !stdout.contains("JSBSim Flight Dynamics Model") && !stderr(&o).contains("JSBSim Flight Dynamics Model"),
        "JSBSim banner leaked"
    );

    let s = summary(&out);
    for field in [
        "scenario",
        "seed",
        "simulated_s",
        "wall_s",
        "real_time_factor",
        "min_separation_3d_m",
        "min_separation_3d_t_s",
        "min_separation_horizontal_m",
        "min_separation_horizontal_t_s",
        "min_separation_vertical_m",
        "min_separation_vertical_t_s",
        "nmac",
        "well_clear_lost",
        "first_detection_t_s",
        "first_detection_range_m",
        "avoidance_start_t_s",
        "estimator_range_error_m",
        "estimator_bearing_error_deg",
        "telemetry_sha256",
    ] {
        assert!(s.get(field).is_some(), "summary.json lacks {field}");
    }
    assert_eq!(s["scenario"], "head-on");
    assert_eq!(s["fdm"]["name"], "JSBSim");
    assert_eq!(s["fdm"]["version"], "1.3.3");
    assert_eq!(s["fdm"]["model"], "saa_uav");
    assert_eq!(s["simulated_s"], 60.0);
    assert_eq!(s["counts"]["fdm_steps"], 7200);
    assert_eq!(s["counts"]["gps_fixes"], 300);
    // No avoidance in the loop yet: the collision geometry ends in an NMAC near t = 40 s.
    assert_eq!(s["nmac"], true);
    assert!(s["min_separation_3d_m"].as_f64().unwrap() < 30.0);
    assert!((s["min_separation_3d_t_s"].as_f64().unwrap() - 40.0).abs() < 0.5);
    assert_eq!(s["pass"]["passed"], false);
    assert!(s["first_detection_t_s"].is_null());
    assert_eq!(s["telemetry_sha256"].as_str().unwrap().len(), 64);
    assert!(out.join("telemetry.mcap").is_file());
}

#[test]
fn same_seed_same_hash_other_seed_other_noise() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_head_on(tmp.path(), 8.0, 11);
    let hash = |out: &str, extra: &[&str]| {
        let out = tmp.path().join(out);
        let mut args = vec!["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        (summary(&out)["telemetry_sha256"].as_str().unwrap().to_owned(), out)
    };
    let (a, out_a) = hash("a", &[]);
    let (b, _) = hash("b", &[]);
    let (c, out_c) = hash("c", &["--seed", "12"]);
    assert_eq!(a, b, "same scenario + seed must give identical telemetry");
    assert_ne!(a, c, "another seed must change the telemetry");

    // …and what changes is the sensor noise: the first IMU samples differ.
    let first_imu = |out: &Path| {
        let log = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
        let (_, s): (u64, serde_json::Value) = log.topic("/sensors/imu").next().unwrap().unwrap();
        s
    };
    assert_ne!(first_imu(&out_a)["gyro_body_radps"], first_imu(&out_c)["gyro_body_radps"]);
    assert_eq!(summary(&out_c)["seed"], 12);
}

#[test]
fn the_log_replays_bit_for_bit_through_the_ffi() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_head_on(tmp.path(), 15.0, 3);
    let out = tmp.path().join("o");
    assert!(run(&["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()]).status.success());
    let o = run(&["replay", out.join("telemetry.mcap").to_str().unwrap()]);
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["bit_exact"], true);
    assert_eq!(report["steps"], 1800);
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn malformed_scenarios_fail_with_file_line_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let base = "name = \"x\"\nduration_s = 5\n[own]\nairspeed_mps = 30\n";
    let cases = [
        ("unknown.toml", format!("{base}wingspan = 3\n"), ":5:", "own.wingspan"),
        ("type.toml", base.replace("30", "\"thirty\""), ":4:", "own.airspeed_mps"),
        ("value.toml", base.replace("duration_s = 5", "duration_s = -5"), ":2:", "duration_s"),
        ("syntax.toml", format!("{base}[[intruder]\n"), ":5:", ""),
        (
            "intruder.toml",
            format!("{base}[[intruder]]\n[intruder.encounter]\ntime_to_cpa_s = 10\nspeed_mps = 50\n"),
            ":6:",
            "intruder[0].encounter.track_deg",
        ),
        ("avoid.toml", format!("{base}[avoidance]\navoid_probability = 1.5\n"), ":6:", "avoidance.avoid_probability"),
        (
            "est.toml",
            format!("{base}[estimator.attitude]\ncamera_sigma_deg = -1\n"),
            ":6:",
            "estimator.attitude.camera_sigma_deg",
        ),
        ("avoid-key.toml", format!("{base}[avoidance]\nalert_s = 20\n"), ":6:", "avoidance.alert_s"),
        ("dup-key.toml", format!("{base}airspeed_mps = 31\n"), ":5:", "own.airspeed_mps` is given twice"),
        (
            "dup-top.toml",
            base.replace("duration_s = 5", "duration_s = 5\nduration_s = 6"),
            ":3:",
            "`duration_s` is given twice",
        ),
        ("dup-table.toml", format!("{base}[own]\n"), ":5:", "`own` is given twice"),
        ("trim.toml", base.replace("30", "8"), ":4:", "own.airspeed_mps`: cannot trim"),
        // Half a geodetic position, named by its field.
        (
            "no-position.toml",
            format!("{base}[[intruder]]\n[intruder.initial]\nlat_deg = 47.0\nvelocity_ned_mps = [0, 0, 0]\n"),
            ":6:",
            "intruder[0].initial.position_ned_m",
        ),
    ];
    for (name, text, line, field) in cases {
        let path = write(tmp.path(), name, &text);
        let o = run(&["run", path.to_str().unwrap(), "--out", tmp.path().join("o").to_str().unwrap()]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(&format!("{name}{line}")), "{name}: no file:line in {err}");
        assert!(err.contains(field), "{name}: field {field} not named in {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
}

#[test]
fn bad_aircraft_and_bad_controller_are_clean_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let path = write(tmp.path(), "plane.toml", "name = \"x\"\nduration_s = 5\n[own]\nmodel = \"no_such_plane\"\n");
    let o = run(&["run", path.to_str().unwrap(), "--out", tmp.path().join("o").to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("plane.toml:4:") && err.contains("own.model") && err.contains("no_such_plane"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    let scenario = short_head_on(tmp.path(), 1.0, 1);
    for (fc, says) in [
        ("serial:/dev/ttyUSB9@921600", "cannot open /dev/ttyUSB9"),
        ("can:nosuchcan0", "nosuchcan0"),
        ("carrier-pigeon:1", "expected loopback"),
    ] {
        let o = run(&["run", scenario.to_str().unwrap(), "--fc", fc, "--out", tmp.path().join("p").to_str().unwrap()]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{fc}: {err}");
        assert!(err.contains(says) && !err.contains("panicked"), "{fc}: {err}");
    }
}

#[test]
fn a_failed_verdict_exits_3_unless_allowed() {
    let tmp = tempfile::tempdir().unwrap();
    // Without vision the head-on ends in an NMAC: `no_nmac` fails.
    let o = run(&["run", "scenarios/head-on.toml", "--no-vision", "--out", tmp.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("verdict is FAIL") && stderr(&o).contains("--allow-fail"), "{}", stderr(&o));
    assert!(tmp.path().join("summary.json").is_file(), "the summary is written all the same");
    let o =
        run(&["run", "scenarios/head-on.toml", "--no-vision", "--allow-fail", "--out", tmp.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn check_accepts_every_shipped_scenario() {
    let mut args = vec!["check".to_owned()];
    for entry in std::fs::read_dir(repo().join("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        // scenarios/px4/ holds the PX4 parameter file a scenario names.
        if path.extension().is_some_and(|e| e == "toml") {
            args.push(path.to_string_lossy().into_owned());
        }
    }
    let o = saa_sim().args(&args).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn realtime_runs_are_paced_to_the_wall_clock() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_head_on(tmp.path(), 1.5, 1);
    let out = tmp.path().join("rt");
    let o = run(&["run", scenario.to_str().unwrap(), "--realtime", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    let wall = s["wall_s"].as_f64().unwrap();
    assert!((1.45..3.0).contains(&wall), "1.5 s paced run took {wall} s");
    assert!(s["real_time_factor"].as_f64().unwrap() <= 1.05);
    assert!(s["deadline_misses"].is_u64(), "{}", s["deadline_misses"]);
}

#[test]
fn an_interrupted_run_still_writes_its_telemetry_and_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("int");
    let child = saa_sim()
        .args(["run", "scenarios/head-on.toml", "--realtime", "--out", out.to_str().unwrap()])
        .current_dir(repo())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // SIGINT, as Ctrl-C sends it.
    let pid = child.id().to_string();
    assert!(Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["interrupted"], true);
    let t = s["simulated_s"].as_f64().unwrap();
    assert!(t > 0.5 && t < 10.0, "stopped at {t} s");
    let log = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
    assert!(log.topic::<serde_json::Value>("/own/truth").count() > 60, "telemetry closed properly");
}

/// What the reference Python reader gets out of a telemetry file (`stream`:
/// record by record up to the damage; `indexed`: through the summary).
fn python_mcap_span(file: &Path, mode: &str) -> Option<serde_json::Value> {
    let py = common::python()?;
    let o = Command::new(py)
        .arg(repo().join("tests/python/mcap_span.py"))
        .arg(file)
        .arg(mode)
        .output()
        .expect("python runs");
    assert!(o.status.success(), "{}", stderr(&o));
    Some(serde_json::from_slice(&o.stdout).unwrap())
}

fn span_s(v: &serde_json::Value) -> f64 {
    (v["last_ns"].as_u64().unwrap_or(0) - v["first_ns"].as_u64().unwrap_or(0)) as f64 * 1e-9
}

#[test]
fn a_paced_run_killed_hard_keeps_its_telemetry_and_recover_makes_it_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut child = saa_sim()
        .args(["run", "scenarios/head-on.toml", "--realtime", "--no-vision", "--out", out.to_str().unwrap()])
        .current_dir(repo())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let file = out.join("telemetry.mcap");
    for _ in 0..1200 {
        if file.exists() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert!(file.exists(), "the run made no telemetry file");
    std::thread::sleep(std::time::Duration::from_secs(10));
    child.kill().unwrap(); // SIGKILL: no handler runs, nothing is closed
    child.wait().unwrap();

    // Our reader refuses the file as it is (no summary), as indexed readers do.
    assert!(sim_server::telemetry::read_log(&file).is_err());
    if let Some(v) = python_mcap_span(&file, "stream") {
        assert!(v["error"].is_string(), "a killed run's file ends inside a record: {v}");
        assert!(span_s(&v) >= 8.0, "the Python reader salvages under 8 s: {v}");
    }
    let o = run(&["recover", file.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("ends inside a record"), "{stdout}");
    let fixed = out.join("telemetry.recovered.mcap");
    let log = sim_server::telemetry::read_log(&fixed).unwrap();
    assert_eq!(log.metadata["scenario_name"], "head-on");
    let truths = log.topic::<serde_json::Value>("/own/truth").count();
    assert!(truths >= 8 * 120, "{truths} truth records at 120 Hz kept");
    if let Some(v) = python_mcap_span(&fixed, "indexed") {
        assert!(v["error"].is_null(), "{v}");
        assert!(span_s(&v) >= 8.0, "{v}");
        assert_eq!(v["messages"].as_u64().unwrap() as usize, log.messages.len());
    }
    // The summary rebuilt from it: a FAIL that says why, and the separation
    // the run itself logged on /separation while it flew.
    assert!(stdout.contains("summary.recovered.json"), "{stdout}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.recovered.json")).unwrap()).unwrap();
    assert_eq!((s["recovered"].as_bool(), s["passed"].as_bool()), (Some(true), Some(false)), "{s}");
    assert!(s["failures"][0].as_str().unwrap().contains("did not finish"), "{s}");
    let simulated_s = s["simulated_s"].as_f64().unwrap();
    assert!((8.0..60.0).contains(&simulated_s), "{s}");
    let logged_min_h = log
        .topic::<serde_json::Value>("/separation")
        .map(|r| r.unwrap().1["intruders"][0]["horizontal_m"].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min);
    assert_eq!(s["min_separation_horizontal_m"].as_f64(), Some(logged_min_h), "{s}");
    assert!(!out.join("summary.json").exists(), "a killed run wrote no summary of its own");
}

#[test]
fn the_fc_help_and_a_wrong_spec_list_every_form() {
    let o = run(&["run", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    for form in [
        "serial:PATH",
        "udp:HOST:PORT",
        "slcan:PATH",
        "can:IFACE",
        "canfd:IFACE",
        "tcp-listen:",
        "px4-sitl:DIR",
        "mavlink",
        "dronecan",
        "--allow-fail",
    ] {
        assert!(help.contains(form), "run --help lacks {form}:\n{help}");
    }
    let o = run(&["run", "scenarios/head-on.toml", "--fc", "usb:/dev/x"]);
    assert_eq!(o.status.code(), Some(1));
    for form in ["px4-sitl:DIR", ",mavlink", ",dronecan", "canfd:IFACE"] {
        assert!(stderr(&o).contains(form), "{}", stderr(&o));
    }
}

#[test]
fn check_takes_folders_and_suites_and_knows_the_aircraft() {
    let o = run(&["check", "scenarios", "suites/ci.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("scenarios/head-on.toml (head-on)") && out.contains("suite ci,"), "{out}");
    let tmp = tempfile::tempdir().unwrap();
    let path = write(tmp.path(), "plane.toml", "name = \"x\"\nduration_s = 5\n[own]\nmodel = \"no_such_plane\"\n");
    let o = run(&["check", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("plane.toml:4:") && err.contains("no_such_plane") && err.contains("saa_uav, "), "{err}");
    // The run says the same, with the models too.
    let o = run(&["run", path.to_str().unwrap(), "--out", tmp.path().join("o").to_str().unwrap()]);
    assert!(stderr(&o).contains("the models there:") && stderr(&o).contains("c172p"), "{}", stderr(&o));
}

#[test]
fn an_error_says_its_cause_once() {
    let o = run(&["recover", "/nonexistent/telemetry.mcap"]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(stderr(&o).matches("No such file").count(), 1, "{}", stderr(&o));
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let o = run(&[
        "serve",
        "--listen",
        &taken.local_addr().unwrap().to_string(),
        "--data",
        tmp.path().to_str().unwrap(),
        "--token",
        "0123456789abcdef0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(stderr(&o).matches("in use").count(), 1, "{}", stderr(&o));
}
