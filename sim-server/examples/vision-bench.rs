//! Per-frame time of the detection chain (issue 6): full frame at 752×480,
//! 1920×1080 and 2200×1100, and the foveal/ROI mode around a tracked
//! intruder. Renders one frame per camera (intruder 2 km ahead, low clouds,
//! terrain below the horizon), writes it as PNG with the search windows to
//! DIR/, and prints medians. `scripts/bench-vision` runs this and the same
//! chain built from OpenCV on the same PNGs.
//!
//! `cargo run --release -p sim-server --example vision-bench -- [DIR] [REPEATS]`

#![allow(clippy::disallowed_methods)] // a benchmark measures wall time

use nalgebra::Vector3;
use render::{BodyPose, CloudConfig, CloudContrast, ColorMode, IntruderPose, Mesh, Preset, Renderer, SceneConfig};
use std::time::Instant;
use vision::{Detector, GrayImage, Rect, SearchPlan};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(args.get(1).map_or("out/bench-vision-chain", String::as_str));
    let repeats: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(40);
    std::fs::create_dir_all(&dir)?;
    let scene = SceneConfig {
        clouds: CloudConfig { contrast: CloudContrast::Low, coverage: 0.35, ..CloudConfig::default() },
        ..SceneConfig::default()
    };
    let mut renderer = Renderer::new(&scene, 6, Mesh::cessna172(11.0, 8.25), 1000.0)?;
    let own = BodyPose::from_euler(Vector3::new(0.0, 0.0, -1000.0), [0.0, 0.0, 0.0]);
    // Slightly above and right of the axis, flying towards us.
    let intruder = IntruderPose {
        name: "C172".into(),
        position_ned_m: Vector3::new(2000.0, 150.0, -1040.0),
        euler_rad: [0.0, 0.0, std::f64::consts::PI],
        wingspan_m: 11.0,
    };
    let cameras = [("752x480", Preset::Cam752), ("1920x1080", Preset::Hd1080), ("2200x1100", Preset::Fg2200)];
    let mut manifest = Vec::new();
    println!("{:<10} {:>14} {:>14} {:>10} {:>12}", "image", "full frame ms", "roi ms", "objects", "detected px");
    for (name, preset) in cameras {
        let cams = preset.cameras(ColorMode::Gray);
        let frame = renderer.render(&cams[..1], &own, std::slice::from_ref(&intruder), 0.0)?.remove(0);
        let path = dir.join(format!("{name}.png"));
        frame.save_png(&path)?;
        let img = GrayImage::from_vec(frame.width as usize, frame.height as usize, frame.pixels.clone())
            .ok_or_else(|| anyhow::anyhow!("frame size"))?;
        let truth = &frame.truth.intruders[0];
        let c = truth.centroid_px.ok_or_else(|| anyhow::anyhow!("intruder not in view"))?;
        // The horizon filter both chains apply: objects above the horizon's highest image row.
        let horizon_row = frame.truth.horizon.points_px.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        let keep = |p: [f64; 2]| p[1] < horizon_row;
        let mut det = Detector::default();
        let mut full = Vec::new();
        let mut found = Vec::new();
        for _ in 0..repeats {
            let t = Instant::now();
            found = det.detect(&img, &SearchPlan::default(), keep);
            full.push(t.elapsed().as_secs_f64() * 1e3);
        }
        // Foveal: the pipeline's window around a track's prediction (span + ROI margin + slack).
        let span = truth.bbox_px.map_or(5.0, |b| b[2] - b[0]);
        let half = span / 2.0 + 20.0 + 10.0;
        let window = Rect::around(c[0], c[1], half, half, img.width, img.height);
        let plan = SearchPlan { areas: vec![window], span_hints: vec![(c, span)] };
        let mut roi = Vec::new();
        let mut found_roi = Vec::new();
        for _ in 0..repeats * 10 {
            let t = Instant::now();
            found_roi = det.detect(&img, &plan, keep);
            roi.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let on = |d: &vision::Detection| (d.centroid_px[0] - c[0]).hypot(d.centroid_px[1] - c[1]) < 3.0;
        let hit = found.iter().find(|d| on(d)).map_or("missed".to_owned(), |d| format!("{}", d.pixels));
        if !found_roi.iter().any(on) {
            eprintln!(
                "{name}: the ROI mode lost the intruder at {c:?}: {:?}",
                found_roi.iter().map(|d| d.centroid_px).collect::<Vec<_>>()
            );
        }
        let (full_ms, roi_ms) = (median(full), median(roi));
        println!("{name:<10} {full_ms:>14.3} {roi_ms:>14.4} {:>10} {hit:>12}", found.len());
        manifest.push(serde_json::json!({
            "image": path.file_name().map(|f| f.to_string_lossy().into_owned()),
            "horizon_row": horizon_row,
            "window": [window.x0, window.y0, window.x1, window.y1],
            "full_ms": full_ms,
            "roi_ms": roi_ms,
            "objects": found.len(),
        }));
    }
    std::fs::write(dir.join("manifest.json"), serde_json::to_string_pretty(&manifest)?)?;
    println!("adapter {}; images and manifest in {}", renderer.adapter_name(), dir.display());
    Ok(())
}
