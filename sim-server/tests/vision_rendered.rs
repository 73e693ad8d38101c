//! The vision chain on rendered frames against the renderer's analytic truth
//! (issue 6 acceptance): centroid, subtended angle, wingtips and α.
//! Needs a graphics adapter (scripts/test installs lavapipe where there is no GPU).

use nalgebra::Vector3;
use render::{BodyPose, ColorMode, IntruderPose, Mesh, Preset, Renderer, SceneConfig};
use vision::{Detection, Detector, GrayImage, PinholeCamera, SearchPlan};

/// A variant of a scenario file (`edit` applied to its text) flown with the
/// vision on, its output under `dir/name`: the run's output and that folder.
fn rendered_run(
    dir: &std::path::Path,
    name: &str,
    scenario: &str,
    edit: impl Fn(String) -> String,
    args: &[&str],
) -> (std::process::Output, std::path::PathBuf) {
    let text = std::fs::read_to_string(format!("{}/../{scenario}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, edit(text)).unwrap();
    let out = dir.join(name);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", file.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(args)
        .env_remove("SAA_SIM_NO_VISION")
        .env("NODEVICE_SELECT", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (o, out)
}

fn pinhole(c: &render::Camera) -> PinholeCamera {
    let k = &c.intrinsics;
    PinholeCamera { width: c.width, height: c.height, fx: k.fx, fy: k.fy, cx: k.cx, cy: k.cy }
}

struct Shot {
    det: Option<Detection>,
    truth: render::truth::IntruderFrameTruth,
}

fn shoot(renderer: &mut Renderer, cam: &render::Camera, pos_cam_fwd_right_down: [f64; 3], yaw_rad: f64) -> Shot {
    let own = BodyPose::from_euler(Vector3::new(0.0, 0.0, -1000.0), [0.0, 0.0, 0.0]);
    let [x, y, z] = pos_cam_fwd_right_down;
    let intr = IntruderPose {
        name: "C172".into(),
        position_ned_m: Vector3::new(x, y, -1000.0 + z),
        euler_rad: [0.0, 0.0, yaw_rad],
        wingspan_m: 11.0,
    };
    let frame = renderer.render(std::slice::from_ref(cam), &own, &[intr], 0.0).unwrap().remove(0);
    if let Ok(dir) = std::env::var("SAA_VISION_DUMP") {
        frame.save_png(&std::path::Path::new(&dir).join(format!("{x:.0}-{yaw_rad:.3}.png"))).unwrap();
    }
    let img = GrayImage::from_vec(frame.width as usize, frame.height as usize, frame.pixels).unwrap();
    let truth = frame.truth.intruders[0].clone();
    let c = truth.centroid_px.unwrap();
    let det = Detector::default()
        .detect(&img, &SearchPlan::default(), |_| true)
        .into_iter()
        .min_by(|a, b| {
            let d = |d: &Detection| (d.centroid_px[0] - c[0]).hypot(d.centroid_px[1] - c[1]);
            d(a).total_cmp(&d(b))
        })
        .filter(|d| (d.centroid_px[0] - c[0]).hypot(d.centroid_px[1] - c[1]) < 5.0);
    Shot { det, truth }
}

/// Clear sky above a textured ground: the intruder above the horizon.
fn renderer() -> Renderer {
    let scene = SceneConfig::default();
    Renderer::new(&scene, 3, Mesh::cessna172(11.0, 8.25), 0.0).unwrap()
}

#[test]
fn centroid_and_subtended_angle_on_rendered_frames() {
    let mut r = renderer();
    let cam = Preset::Fg2200.cameras(ColorMode::Gray).remove(0);
    let pin = pinhole(&cam);
    println!("{:>8} {:>8} {:>10} {:>10} {:>10}", "range m", "size px", "centroid", "phi err %", "span px");
    let mut failures = Vec::new();
    for range in [3300.0, 2500.0, 2000.0, 1500.0, 1000.0, 700.0, 500.0] {
        // 3° above, 5° right of the axis, flying towards us.
        let pos = [range, range * 5f64.to_radians().tan(), -range * 3f64.to_radians().tan()];
        let s = shoot(&mut r, &cam, pos, std::f64::consts::PI);
        let Some(d) = s.det else {
            failures.push(format!("{range} m: not detected"));
            continue;
        };
        let c = s.truth.centroid_px.unwrap();
        let e = (d.centroid_px[0] - c[0]).hypot(d.centroid_px[1] - c[1]);
        let m = vision::measure(&d, &pin, None, 1.0);
        let phi_err = (m.subtended_angle_rad - s.truth.subtended_angle_rad).abs() / s.truth.subtended_angle_rad;
        let size = s.truth.subtended_angle_rad * pin.fx;
        println!("{range:>8} {size:>8.2} {e:>10.3} {:>10.1} {:>10.2}", phi_err * 100.0, d.span_px);
        // Against the projection of the aircraft's reference point: up to
        // 25 px the 0.5 px of the issue; on larger images the silhouette's
        // centre of mass lies off that point (high wing, tail) by ~3 % of the size.
        if (5.0..=25.0).contains(&size) && e > 0.5 || size > 25.0 && e > 0.03 * size {
            failures.push(format!("{range} m: centroid off by {e:.2} px"));
        }
        if size >= 5.0 && phi_err > 0.10 {
            failures.push(format!("{range} m: φ off by {:.1} %", phi_err * 100.0));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

#[test]
fn alpha_from_automatic_wingtips_on_rendered_frames() {
    // Chapter 4's set-up: 1920×1080, 50° HFOV, intruder at 24° azimuth and
    // 14° elevation, 500 m and 1 km along the axis; rotated by α in the
    // horizontal plane over the full ±90° sweep.
    let mut r = renderer();
    let cam = Preset::Hd1080.cameras(ColorMode::Gray).remove(0);
    let pin = pinhole(&cam);
    println!("{:>6} {:>8} {:>10} {:>10} {:>10}", "range", "alpha", "thick/span", "estimate", "error");
    let (mut worst_mid, mut worst_any): (f64, f64) = (0.0, 0.0);
    let mut unobservable = Vec::new();
    for d in [500.0, 700.0, 1000.0, 1400.0] {
        let pos = [d, d * 24f64.to_radians().tan(), -d * 14f64.to_radians().tan()];
        for step in -9..=9 {
            let deg = f64::from(step) * 10.0;
            // α is the wing's angle from the image horizontal towards depth;
            // an intruder heading ψ relative to our boresight shows α ≡ −ψ + 180°.
            let heading = std::f64::consts::PI - deg.to_radians();
            let s = shoot(&mut r, &cam, pos, heading);
            let det = s.det.expect("detected");
            let m = vision::measure(&det, &pin, None, 1.0);
            let ratio = det.thickness_px / det.span_px;
            let Some(est) = m.alpha_rad.map(f64::to_degrees) else {
                println!("{d:>6.0} {deg:>8.0} {ratio:>10.2} {:>10}", format!("{:?}", m.alpha_unobservable.unwrap()));
                unobservable.push((d, deg));
                continue;
            };
            let err = (est - deg + 90.0).rem_euclid(180.0) - 90.0;
            println!("{d:>6.0} {deg:>8.0} {ratio:>10.2} {est:>10.2} {err:>10.2}");
            worst_any = worst_any.max(err.abs());
            if deg.abs() <= 10.0 {
                worst_mid = worst_mid.max(err.abs());
            }
        }
    }
    // Thesis Fig 4.11: the automatic wingtips are close to the hand-picked
    // accuracy (±6° at 1 km, less at 500 m) except near ±80° (the tail).
    // Ours: where the wing no longer stands out (the tail taken for a tip,
    // the wing seen end-on) α is reported unobservable — never a confident
    // wrong angle, at any of the four ranges (the thickness limit was set on
    // the 500 m and 1 km sweeps; 700 m and 1.4 km are held out) — and every
    // |α| ≤ 10° is observable and within 8° up to 1 km (at 1.4 km the blur
    // thickens the 15 px silhouette and +10° is withheld).
    assert!(unobservable.iter().all(|(d, a)| a.abs() > 10.0 || *d > 1000.0), "{unobservable:?}");
    assert!(worst_mid < 8.0, "α error {worst_mid:.1}° for |α| ≤ 10°");
    assert!(worst_any < 15.0, "α error {worst_any:.1}° where α was given");
}

#[test]
fn a_run_confirms_a_head_on_intruder_beyond_3_3_km_with_the_fg2200_camera() {
    let tmp = tempfile::tempdir().unwrap();
    // Head-on at 100 m/s closing from 4.5 km; 14 s brings it to 3.1 km.
    let edit = |t: String| {
        t.replace("duration_s = 45.0", "duration_s = 14.0").replace("time_to_cpa_s = 60.0", "time_to_cpa_s = 45.0")
    };
    let (o, _) = rendered_run(tmp.path(), "range", "bench/vision/range-fg2200-low.toml", edit, &["--json"]);
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let v = &s["vision"];
    println!("{}", serde_json::to_string_pretty(v).unwrap());
    assert_eq!(v["false_confirmed_tracks"], 0);
    let range = v["intruders"][0]["first_confirmed_range_m"].as_f64().expect("confirmed");
    assert!(range >= 3300.0, "first confirmed at {range:.0} m");
    assert!(s["first_detection_range_m"].as_f64().is_some());
    // The camera as an attitude sensor: homography increments on the terrain's
    // corners, against the renderer's truth.
    let rot = &v["rotation"];
    let (pairs, estimates) = (rot["pairs"].as_u64().unwrap(), rot["estimates"].as_u64().unwrap());
    assert!(pairs >= 130 && estimates * 10 >= pairs * 9, "{rot}");
    let med: Vec<f64> = rot["error_deg_median"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(med.iter().all(|e| *e < 0.1), "median increment errors {med:?}°");
}

#[test]
fn the_default_head_on_confirms_the_intruder_beyond_2_km_with_the_orca_rig() {
    let tmp = tempfile::tempdir().unwrap();
    // The intruder is 2 km away at 20 s (100 m/s closing, CPA at 40 s): the
    // run ends there, so a confirmed track is one beyond 2 km.
    let edit = |t: String| t.replace("duration_s = 60.0", "duration_s = 20.0");
    let (o, _) = rendered_run(tmp.path(), "head-on", "scenarios/head-on.toml", edit, &["--seed", "3", "--json"]);
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let v = &s["vision"];
    assert_eq!(v["false_confirmed_tracks"], 0, "{v}");
    let range = v["intruders"][0]["first_confirmed_range_m"].as_f64().expect("confirmed within 20 s");
    assert!(range >= 2000.0, "first confirmed at {range:.0} m");
}

#[test]
fn vision_detect_prints_one_json_line_per_detection_and_names_unreadable_files() {
    let tmp = tempfile::tempdir().unwrap();
    let mut r = renderer();
    let cam = Preset::Fg2200.cameras(ColorMode::Gray).remove(0);
    let own = BodyPose::from_euler(Vector3::new(0.0, 0.0, -1000.0), [0.0, 0.0, 0.0]);
    let intr = IntruderPose {
        name: "C172".into(),
        position_ned_m: Vector3::new(1500.0, 100.0, -1080.0),
        euler_rad: [0.0, 0.0, std::f64::consts::PI],
        wingspan_m: 11.0,
    };
    let frame = r.render(std::slice::from_ref(&cam), &own, &[intr], 0.0).unwrap().remove(0);
    let png = tmp.path().join("frame.png");
    frame.save_png(&png).unwrap();
    let sky = tmp.path().join("sky.png");
    image::GrayImage::from_pixel(64, 48, image::Luma([180])).save(&sky).unwrap();
    let run = |args: &[&str]| std::process::Command::new(env!("CARGO_BIN_EXE_saa-sim")).args(args).output().unwrap();
    let o = run(&["vision", "detect", "--preset", "fg2200", png.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = frame.truth.intruders[0].centroid_px.unwrap();
    let lines: Vec<serde_json::Value> =
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let hit = lines
        .iter()
        .find(|l| {
            let p = &l["centroid_px"];
            (p[0].as_f64().unwrap() - c[0]).hypot(p[1].as_f64().unwrap() - c[1]) < 1.0
        })
        .expect("the intruder is among the detections");
    for key in ["file", "bbox_px", "pixels", "subtended_angle_rad", "wingtips_px", "alpha_deg", "score", "sharpness"] {
        assert!(hit.get(key).is_some(), "{key} missing in {hit}");
    }
    // Listed by default: aircraft-like, best first.
    assert!(hit["score"].as_f64().unwrap() >= 0.5, "{hit}");
    let scores: Vec<f64> = lines.iter().map(|l| l["score"].as_f64().unwrap()).collect();
    assert!(scores.windows(2).all(|p| p[0] >= p[1]) && scores.iter().all(|s| *s >= 0.5), "{scores:?}");
    let all = run(&["vision", "detect", "--preset", "fg2200", "--all", png.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&all.stdout).lines().count() >= lines.len());
    let bad_score = run(&["vision", "detect", "--min-score", "2", png.to_str().unwrap()]);
    assert!(!bad_score.status.success() && String::from_utf8_lossy(&bad_score.stderr).contains("--min-score"));
    // A plain sky: nothing printed for it.
    let o = run(&["vision", "detect", "--hfov-deg", "60", sky.to_str().unwrap()]);
    assert!(o.status.success());
    assert!(o.stdout.is_empty());
    // Not an image: a clear error naming the file, non-zero exit.
    let bad = tmp.path().join("notes.png");
    std::fs::write(&bad, b"not a png").unwrap();
    let o = run(&["vision", "detect", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("notes.png") && err.contains("cannot read"), "{err}");
}

#[test]
fn the_vision_results_of_a_run_are_the_same_in_two_processes() {
    let tmp = tempfile::tempdir().unwrap();
    let vision_messages = |name: &str| {
        let edit = |t: String| t.replace("duration_s = 60.0", "duration_s = 3.0");
        let (_, out) = rendered_run(tmp.path(), name, "scenarios/head-on.toml", edit, &[]);
        let log = sim_server::telemetry::read_log(&out.join("telemetry.mcap")).unwrap();
        log.messages
            .into_iter()
            .filter(|m| m.topic.starts_with("/vision/"))
            .map(|m| (m.topic, m.data))
            .collect::<Vec<_>>()
    };
    let (a, b) = (vision_messages("a"), vision_messages("b"));
    // 31 frames × 5 cameras, with the terrain's clutter below the horizon in
    // them, and the forward camera's rotation increments: 30 frames and 29
    // increments, since the last frame's outputs would take effect one
    // latency (0.1 s) after the run's end.
    assert_eq!(a.len(), 30 * 5 + 29);
    assert_eq!(a.iter().filter(|m| m.0 == "/vision/rotation").count(), 29);
    assert!(a == b, "the vision topics differ between two runs");
}
