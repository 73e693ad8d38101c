//! `saa-sim render` and frames during `run`, as users run them. Needs a
//! graphics adapter (scripts/test installs Mesa's lavapipe where there is no GPU).

use std::path::Path;
use std::process::{Command, Output};

mod common;
use common::repo;

fn saa_sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_saa-sim")).args(args).current_dir(repo()).output().expect("saa-sim runs")
}

fn ok(o: &Output) {
    assert!(o.status.success(), "saa-sim failed:\n{}", String::from_utf8_lossy(&o.stderr));
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn render_writes_every_camera_with_its_truth_identically_across_processes() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a/frame.png");
    let b = tmp.path().join("b/frame.png");
    for out in [&a, &b] {
        std::fs::create_dir_all(out.parent().unwrap()).unwrap();
        ok(&saa_sim(&["render", "scenarios/head-on.toml", "--time", "20", "--out", out.to_str().unwrap()]));
    }
    let cams = ["left-95", "left-47", "front", "right-47", "right-95"];
    for cam in cams {
        let png = |p: &Path| std::fs::read(p.with_file_name(format!("frame-{cam}.png"))).unwrap();
        assert_eq!(png(&a), png(&b), "{cam}: two processes rendered different bytes");
        let img = image::load_from_memory(&png(&a)).unwrap();
        assert_eq!((img.width(), img.height()), (752, 480));
    }
    // Head-on at 100 m/s closing with CPA at 40 s: at 20 s the intruder is 2 km dead ahead,
    // near the front camera's centre, 11 m subtending 5.5 mrad (eq 3.8), seen by no other camera.
    let front = json(&a.with_file_name("frame-front.json"));
    let intr = &front["intruders"][0];
    let range = intr["range_m"].as_f64().unwrap();
    assert!((range - 2000.0).abs() < 30.0, "range {range}");
    let c = intr["centroid_px"].as_array().unwrap();
    assert!((c[0].as_f64().unwrap() - 375.5).abs() < 10.0, "centroid {c:?}");
    assert!((intr["subtended_angle_rad"].as_f64().unwrap() - 11.0 / range).abs() < 1e-5);
    assert_eq!(intr["visible"], true);
    assert!(front["horizon"]["points_px"].as_array().unwrap().len() > 10);
    let side = json(&a.with_file_name("frame-right-95.json"));
    assert_eq!(side["intruders"][0]["in_view"], false);
    // The intruder is darker than the sky around it in the PNG itself.
    let img = image::open(a.with_file_name("frame-front.png")).unwrap().into_luma8();
    let (u, v) = (c[0].as_f64().unwrap().round() as u32, c[1].as_f64().unwrap().round() as u32);
    let darkest = (v - 2..=v + 2)
        .flat_map(|y| (u - 3..=u + 3).map(move |x| (x, y)))
        .map(|(x, y)| img.get_pixel(x, y).0[0])
        .min()
        .unwrap();
    // The sky beside it, on the same rows (the haze gradient runs vertically).
    let sky = img.get_pixel(u - 8, v).0[0].min(img.get_pixel(u + 8, v).0[0]);
    assert!(darkest + 6 < sky, "intruder {darkest} vs sky {sky}");
}

#[test]
fn frames_during_run_go_to_png_sequences_or_the_telemetry() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml"))
        .unwrap()
        .replace("duration_s = 60.0", "duration_s = 2.0")
        + "\n[camera]\npreset = \"cam752\"\n";
    let scenario = tmp.path().join("short.toml");
    std::fs::write(&scenario, text).unwrap();
    let out = tmp.path().join("png");
    let s = scenario.to_str().unwrap();
    ok(&saa_sim(&["run", s, "--out", out.to_str().unwrap(), "--frames-hz", "2"]));
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["frames"]["frames"], 5, "t = 0, 0.5, 1, 1.5, 2 s");
    let pngs = std::fs::read_dir(out.join("frames/front")).unwrap().count();
    assert_eq!(pngs, 5);
    let lines = std::fs::read_to_string(out.join("frames/truth.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 5);
    // Frames change nothing in the run: the telemetry hash differs only by the truth topic,
    // and the same run twice hashes the same.
    let out2 = tmp.path().join("png2");
    ok(&saa_sim(&["run", s, "--out", out2.to_str().unwrap(), "--frames-hz", "2"]));
    assert_eq!(summary["telemetry_sha256"], json(&out2.join("summary.json"))["telemetry_sha256"]);

    let mcap_out = tmp.path().join("mcap");
    ok(&saa_sim(&["run", s, "--out", mcap_out.to_str().unwrap(), "--frames-hz", "1", "--frames-to", "mcap"]));
    let log = sim_server::telemetry::read_log(&mcap_out.join("telemetry.mcap")).unwrap();
    let images: Vec<_> = log.messages.iter().filter(|m| m.topic == "/camera/front/image").collect();
    assert_eq!(images.len(), 3);
    let msg = <foxglove::messages::CompressedImage as foxglove::Decode>::decode(images[1].data.as_slice()).unwrap();
    assert_eq!(msg.format, "png");
    assert_eq!(msg.timestamp.map(|t| (t.sec(), t.nsec())), Some((1, 0)));
    assert_eq!(msg.frame_id, "front");
    assert!(log.messages.iter().filter(|m| m.topic == "/camera/truth").count() == 3);
}

#[test]
fn bad_camera_and_scene_settings_name_the_file_line_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(repo().join("scenarios/overtaking.toml")).unwrap();
    let base = base.split("\n# Clear sky.").next().unwrap();
    for (extra, field) in [
        ("\n[camera]\n[[camera.custom]]\nname = \"x\"\nwidth = 640\nheight = 480\n", "camera.custom[0].hfov_deg"),
        ("\n[scene.clouds]\ncoverage = 1.5\n", "scene.clouds.coverage"),
        ("\n[render.sensor]\njpeg_quality = 101\n", "render.sensor.jpeg_quality"),
        ("\n[camera]\npreset = \"gopro\"\n", "preset"),
        ("\n[render]\nmodel = \"no-such-plane.obj\"\n", "render.model"),
    ] {
        let p = tmp.path().join("bad.toml");
        std::fs::write(&p, format!("{base}{extra}")).unwrap();
        let o = saa_sim(&["render", p.to_str().unwrap(), "--out", tmp.path().join("x.png").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success());
        assert!(err.contains("bad.toml:") && err.contains(field), "{field}: {err}");
    }
}

/// `render --time T` flies the loop as `run` does (vision and avoidance): its
/// camera is where the run's aircraft is at T, after the avoidance began.
#[test]
fn render_flies_the_same_loop_as_run() {
    let tmp = tempfile::tempdir().unwrap();
    let t_s = 30.0; // the head-on avoids from ~24 s
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml")).unwrap();
    let scenario = tmp.path().join("h.toml");
    std::fs::write(&scenario, text.replace("duration_s = 60.0", "duration_s = 31.0")).unwrap();
    let vision = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
            .args(args)
            .env_remove("SAA_SIM_NO_VISION")
            .current_dir(repo())
            .output()
            .unwrap();
        assert!(matches!(o.status.code(), Some(0 | 3)), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let run_out = tmp.path().join("run");
    vision(&["run", scenario.to_str().unwrap(), "--out", run_out.to_str().unwrap()]);
    let s = json(&run_out.join("summary.json"));
    assert!(s["avoidance_start_t_s"].as_f64().is_some_and(|t| t < t_s), "{}", s["avoidance_start_t_s"]);
    let log = sim_server::telemetry::read_log(&run_out.join("telemetry.mcap")).unwrap();
    let at_t = log
        .topic::<serde_json::Value>("/own/truth")
        .map(Result::unwrap)
        .find(|(ns, _)| *ns == (t_s * 1e9) as u64)
        .expect("a truth sample at T")
        .1;
    let run_pos: Vec<f64> = at_t["pos_ned_m"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let front_at = |dir: &str, extra: &[&str]| {
        let out = tmp.path().join(dir).join("f.png");
        std::fs::create_dir_all(out.parent().unwrap()).unwrap();
        let mut args = vec!["render", scenario.to_str().unwrap(), "--time", "30", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        vision(&args);
        let truth = json(&out.with_file_name("f-front.json"));
        let p: Vec<f64> =
            truth["pose"]["position_ned_m"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        (0..3).map(|k| (p[k] - run_pos[k]).powi(2)).sum::<f64>().sqrt()
    };
    let same_loop_m = front_at("render", &[]);
    assert!(same_loop_m < 1.0, "render's camera {same_loop_m:.2} m from run's aircraft at T");
    let no_vision_m = front_at("render-nv", &["--no-vision"]);
    assert!(no_vision_m > 20.0, "without vision nothing is avoided: {no_vision_m:.1} m off");
}
