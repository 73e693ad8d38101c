#![allow(clippy::disallowed_methods)]
use std::time::Instant;
use vision::filter::{Polarity, ThresholdScratch, adaptive_threshold_runs, gaussian3};
use vision::{GrayImage, components::label_runs};
fn main() {
    let (w, h) = (2200, 1100);
    let mut s = 1u32;
    let data: Vec<u8> = (0..w * h)
        .map(|i| {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            (120 + (i / w) / 20) as u8 + ((s >> 29) as u8)
        })
        .collect();
    let img = GrayImage::from_vec(w, h, data).unwrap();
    let mut out = GrayImage::default();
    let mut sc = ThresholdScratch::default();
    let mut runs = Vec::new();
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
        println!("gauss {g:.2} ms  threshold {th:.2} ms  label {l:.3} ms ({} runs, {n} comps)", runs.len());
    }
}
