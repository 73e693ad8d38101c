//! Render benchmark: frames/s (render + readback) per preset on the adapter
//! it finds, with one intruder in view and for the background alone — the two
//! interleaved frame by frame, so a shared machine's drifting load hits both
//! alike. Medians of per-frame times. `scripts/bench-render` runs it.
#![allow(clippy::disallowed_methods)] // wall time is what a benchmark measures

use nalgebra::Vector3;
use render::*;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let frames: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(60);
    let scene = SceneConfig {
        clouds: CloudConfig { contrast: CloudContrast::Medium, ..Default::default() },
        ..Default::default()
    };
    let mut r = Renderer::new(&scene, 1, Mesh::cessna172(11.0, 8.25), 1000.0)?;
    println!("adapter: {}", r.adapter_name());
    println!(
        "scene: sky + medium clouds + terrain, moving camera; one C172 closing from 800 to 300 m; {frames} frames each"
    );
    let cases: [(&str, Preset, ColorMode, f64); 6] = [
        ("752x480 gray (cam752)", Preset::Cam752, ColorMode::Gray, 150.0),
        ("752x480 rgb (cam752)", Preset::Cam752, ColorMode::Rgb, 0.0),
        ("1920x1080 gray (hd1080)", Preset::Hd1080, ColorMode::Gray, 30.0),
        ("1920x1080 rgb (hd1080)", Preset::Hd1080, ColorMode::Rgb, 30.0),
        ("2200x1100 gray (fg2200)", Preset::Fg2200, ColorMode::Gray, 0.0),
        ("5x 752x480 gray (orca rig)", Preset::Orca, ColorMode::Gray, 0.0),
    ];
    println!("{:<28} {:>10} {:>10} {:>14} {:>10}", "case", "median ms", "fps", "fps, no target", "target");
    for (name, preset, color, target) in cases {
        let cams = preset.cameras(color);
        let (mut with, mut without) = (Vec::with_capacity(frames), Vec::with_capacity(frames));
        for i in 0..frames + 3 {
            // The camera flies north at 30 m/s with a gentle roll oscillation: new texels every frame.
            let t = i as f64 / 30.0;
            let own = BodyPose::from_euler(Vector3::new(30.0 * t, 0.0, 0.0), [0.1 * (t * 2.0).sin(), 0.03, 0.0]);
            let range = 800.0 - 500.0 * i as f64 / frames as f64;
            let intr = IntruderPose {
                name: "C172".into(),
                position_ned_m: Vector3::new(30.0 * t + range, 40.0, -20.0),
                euler_rad: [0.0, 0.0, std::f64::consts::PI],
                wingspan_m: 11.0,
            };
            for (intruders, times) in [(vec![intr], &mut with), (vec![], &mut without)] {
                let start = Instant::now();
                let out = r.render(&cams, &own, &intruders, t)?;
                let dt = start.elapsed().as_secs_f64();
                std::hint::black_box(out);
                if i >= 3 {
                    times.push(dt);
                }
            }
        }
        let (m, m0) = (median(with), median(without));
        let tgt = if target > 0.0 { format!(">= {target}") } else { "-".into() };
        println!("{:<28} {:>10.2} {:>10.1} {:>14.1} {:>10}", name, m * 1e3, 1.0 / m, 1.0 / m0, tgt);
    }
    Ok(())
}
