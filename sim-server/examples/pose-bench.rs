//! µs per rotation estimate for the four estimators at 100 and 350
//! correspondences (issue 7), on synthetic forward-flight scenes with
//! 0.5 px noise (40 ms at 30 m/s, 100 m up). Writes the correspondences to
//! DIR/cases.json so `scripts/bench-pose` times OpenCV on the same ones, and
//! our medians to DIR/ours.json.
//!
//! `cargo run --release -p sim-server --example pose-bench -- [DIR] [REPEATS]`

#![allow(clippy::disallowed_methods)] // a benchmark measures wall time

use serde_json::json;
use std::time::Instant;
use vision::pose::scene::{SceneSpec, forward_flight};
use vision::pose::{Algorithm, RobustConfig, calibration, estimate_rotation};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(args.get(1).map_or("out/bench-pose", String::as_str));
    let repeats: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    std::fs::create_dir_all(&dir)?;
    let mut cases = Vec::new();
    let mut ours = serde_json::Map::new();
    let cfg = RobustConfig::default();
    for n in [100usize, 350] {
        let spec =
            SceneSpec { points: n, d_euler_rad: [0.004, -0.002, 0.003], forward_m: 1.2, noise_px: 0.5, seed: 11 };
        let (cam, pts, _) = forward_flight(&spec);
        let name = format!("n{n}");
        let k = calibration(&cam);
        cases.push(json!({
            "name": name,
            "K": (0..3).map(|i| (0..3).map(|j| k[(i, j)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
            "first": pts.iter().map(|c| c.first_px).collect::<Vec<_>>(),
            "second": pts.iter().map(|c| c.second_px).collect::<Vec<_>>(),
        }));
        for alg in Algorithm::ALL {
            estimate_rotation(alg, &cam, &pts, &cfg)?;
            let times: Vec<f64> = (0..repeats)
                .map(|_| {
                    let t0 = Instant::now();
                    let r = estimate_rotation(alg, &cam, &pts, &cfg);
                    let dt = t0.elapsed().as_secs_f64() * 1e6;
                    std::hint::black_box(r).ok();
                    dt
                })
                .collect();
            let us = median(times);
            println!("ours    {:<12} n = {n:<4} {us:>9.1} µs", alg.name());
            ours.insert(format!("{}@{name}", alg.name()), json!(us));
        }
    }
    std::fs::write(dir.join("cases.json"), serde_json::to_string(&cases)?)?;
    std::fs::write(dir.join("ours.json"), serde_json::to_string(&ours)?)?;
    Ok(())
}
