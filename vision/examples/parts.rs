//! Where the detection chain's time goes, on a synthetic 2200×1100 sky with
//! one speck: pre-filter, first threshold, labelling, and the foveal/ROI mode.
//! `cargo run --release -p vision --example parts`

#![allow(clippy::disallowed_methods)] // a benchmark measures wall time

use std::time::Instant;
use vision::filter::{Polarity, ThresholdScratch, adaptive_threshold_runs, gaussian3};
use vision::{Detector, GrayImage, Rect, SearchPlan, components::label_runs};

fn main() {
    let (w, h) = (2200, 1100);
    let mut s = 1u32;
    let mut data: Vec<u8> = (0..w * h)
        .map(|i| {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (120 + (i / w) / 20) as u8 + (s >> 30) as u8
        })
        .collect();
    for x in 1096..1105 {
        data[500 * w + x] = 60;
    }
    for x in 1099..1102 {
        data[501 * w + x] = 60;
    }
    let img = GrayImage::from_vec(w, h, data).unwrap_or_default();
    let mut out = GrayImage::default();
    let mut sc = ThresholdScratch::default();
    let mut runs = Vec::new();
    let mut det = Detector::default();
    let plan = SearchPlan { areas: vec![Rect::around(1100.0, 500.0, 35.0, 35.0, w, h)], span_hints: vec![] };
    for _ in 0..3 {
        let t = Instant::now();
        for _ in 0..20 {
            gaussian3(&img, 0.8, &mut out);
        }
        let g = t.elapsed().as_secs_f64() * 1e3 / 20.0;
        let t = Instant::now();
        for _ in 0..20 {
            runs.clear();
            adaptive_threshold_runs(&out, out.rect(), 15, 6, Polarity::Both, &mut sc, &mut runs);
        }
        let th = t.elapsed().as_secs_f64() * 1e3 / 20.0;
        let t = Instant::now();
        let n = label_runs(&runs).len();
        let l = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let mut found = 0;
        for _ in 0..200 {
            found = det.detect(&img, &plan, |_| true).len();
        }
        let roi = t.elapsed().as_secs_f64() * 1e3 / 200.0;
        println!(
            "gauss {g:.2} ms  threshold {th:.2} ms  label {l:.3} ms ({} runs, {n} objects)  foveal {roi:.3} ms ({found} found)",
            runs.len()
        );
    }
}
