//! Pre-filter (eq 3.10) and the space-variant adaptive threshold (thesis 3.5,
//! 3.6.1), in fixed point so that one 2200×1100 frame takes a few ms on one core.

use crate::image::{GrayImage, Rect};

/// The normalised 3-tap Gaussian of eq 3.10 (the 3×3 kernel is its outer
/// product) in 1/256 units: `[a, b, a]` with `2a + b = 256`.
pub fn gaussian_taps(sigma: f64) -> [u32; 3] {
    let s = sigma.max(1e-3);
    let e = (-1.0 / (2.0 * s * s)).exp();
    let a = (256.0 * e / (1.0 + 2.0 * e)).round() as u32;
    [a, 256 - 2 * a, a]
}

/// 3×3 Gaussian low-pass (eq 3.10) with σ, borders reflected (OpenCV's
/// BORDER_REFLECT_101, so the output matches `cv2.GaussianBlur` within one level).
pub fn gaussian3(src: &GrayImage, sigma: f64, dst: &mut GrayImage) {
    let (w, h) = (src.width, src.height);
    if dst.width != w || dst.height != h {
        *dst = GrayImage::new(w, h);
    }
    if w == 0 || h == 0 {
        return;
    }
    let [a, b, _] = gaussian_taps(sigma);
    let mut vert = vec![0u32; w + 2];
    for y in 0..h {
        let up = if y == 0 { (h > 1) as usize } else { y - 1 };
        let down = if y + 1 == h { y.saturating_sub(1) } else { y + 1 };
        let (ru, rc, rd) = (src.row(up), src.row(y), src.row(down));
        for x in 0..w {
            vert[x + 1] = a * (u32::from(ru[x]) + u32::from(rd[x])) + b * u32::from(rc[x]);
        }
        vert[0] = vert[if w > 1 { 2 } else { 1 }];
        vert[w + 1] = vert[if w > 1 { w - 1 } else { 1 }];
        let out = &mut dst.data[y * w..(y + 1) * w];
        for (x, o) in out.iter_mut().enumerate() {
            let v = a * (vert[x] + vert[x + 2]) + b * vert[x + 1];
            *o = ((v + (1 << 15)) >> 16) as u8;
        }
    }
}

/// Which side of the local mean counts as an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Polarity {
    /// Darker than the local mean by more than the offset.
    Dark,
    /// Brighter than the local mean by more than the offset.
    Bright,
    /// Either.
    Both,
}

/// One horizontal run of set pixels `[x0, x1)` on row `y`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Run {
    pub y: u32,
    pub x0: u32,
    pub x1: u32,
}

/// Reusable buffers of the adaptive threshold.
#[derive(Debug, Default, Clone)]
pub struct ThresholdScratch {
    colsum: Vec<u32>,
    padded: Vec<u32>,
    sums: Vec<u32>,
    mask: Vec<u8>,
}

/// Space-variant adaptive threshold: a pixel is set when it differs from the
/// mean of the `window × window` box around it, rounded to a grey level, by
/// at least `offset` on the `polarity` side — OpenCV's `adaptiveThreshold`
/// (MEAN_C, BINARY_INV; borders replicated) for the dark side, and the same
/// on the inverted image for the bright side.
/// Only `area` is scanned; the box still sees the pixels around it. The set
/// pixels come out as runs, row by row, appended to `runs`.
pub fn adaptive_threshold_runs(
    img: &GrayImage,
    area: Rect,
    window: usize,
    offset: u8,
    polarity: Polarity,
    scratch: &mut ThresholdScratch,
    runs: &mut Vec<Run>,
) {
    let area = area.clip(img.width, img.height);
    if area.is_empty() {
        return;
    }
    let (w, h) = (img.width, img.height);
    let r = window.max(1) / 2;
    let k = 2 * r + 1;
    let box_area = (k * k) as u32;
    // With t = 2·sum + A and v = 2A·p, "p ≤ round(mean) − c" is t ≥ v + 2Ac
    // and "p ≥ round(mean) + c" is t + 2Ac < v + 2A (round half up): integers only.
    let two_a = 2 * box_area;
    let two_ac = two_a * u32::from(offset);
    // Columns the horizontal box reads: the area plus r each side (replicated).
    let cx0 = area.x0.saturating_sub(r);
    let cx1 = (area.x1 + r).min(w);
    let ncols = cx1 - cx0;
    scratch.colsum.clear();
    scratch.colsum.resize(ncols, 0);
    let aw = area.width();
    scratch.padded.resize(aw + 2 * r, 0);
    scratch.sums.resize(aw, 0);
    scratch.mask.resize(aw, 0);
    let clamp_row = |y: isize| y.clamp(0, h as isize - 1) as usize;
    // Column sums over rows y0 - r ..= y0 + r (replicated at the edges).
    for dy in -(r as isize)..=(r as isize) {
        let row = &img.row(clamp_row(area.y0 as isize + dy))[cx0..cx1];
        for (s, &p) in scratch.colsum.iter_mut().zip(row) {
            *s += u32::from(p);
        }
    }
    for y in area.y0..area.y1 {
        if y > area.y0 {
            let leave = &img.row(clamp_row(y as isize - r as isize - 1))[cx0..cx1];
            let enter = &img.row(clamp_row(y as isize + r as isize))[cx0..cx1];
            for ((s, &l), &e) in scratch.colsum.iter_mut().zip(leave).zip(enter) {
                *s = *s + u32::from(e) - u32::from(l);
            }
        }
        // Horizontal box over the column sums, replicated past the image edge:
        // padded[i] is the column sum at x = area.x0 - r + i, clamped to the image.
        let padded = &mut scratch.padded;
        let left = r.saturating_sub(area.x0); // padded slots left of column 0
        let right = (area.x1 + r).saturating_sub(w); // slots right of the last column
        let inner = padded.len() - left - right;
        let first = area.x0 + left - r; // image column of padded[left]
        padded[left..left + inner].copy_from_slice(&scratch.colsum[first - cx0..first - cx0 + inner]);
        let (lo, hi) = (scratch.colsum[0], scratch.colsum[ncols - 1]);
        padded[..left].fill(lo);
        let len = padded.len();
        padded[len - right..].fill(hi);
        let mut s: u32 = padded[..k].iter().sum();
        scratch.sums[0] = s;
        for (out, (add, sub)) in scratch.sums[1..].iter_mut().zip(padded[k..].iter().zip(&padded[..aw - 1])) {
            s = s + add - sub;
            *out = s;
        }
        let px = &img.row(y)[area.x0..area.x1];
        let sums = &scratch.sums;
        let mask = &mut scratch.mask;
        match polarity {
            Polarity::Dark => {
                for ((m, &p), &s) in mask.iter_mut().zip(px).zip(sums) {
                    *m = u8::from(2 * s + box_area >= two_a * u32::from(p) + two_ac);
                }
            }
            Polarity::Bright => {
                for ((m, &p), &s) in mask.iter_mut().zip(px).zip(sums) {
                    *m = u8::from(2 * s + box_area + two_ac < two_a * u32::from(p) + two_a);
                }
            }
            Polarity::Both => {
                for ((m, &p), &s) in mask.iter_mut().zip(px).zip(sums) {
                    let (t, v) = (2 * s + box_area, two_a * u32::from(p));
                    *m = u8::from(t >= v + two_ac) | u8::from(t + two_ac < v + two_a);
                }
            }
        }
        push_runs(mask, y as u32, area.x0 as u32, runs);
    }
}

/// Appends the runs of non-zero bytes of one mask row (skipping empty stretches 8 bytes at a time).
fn push_runs(mask: &[u8], y: u32, x_offset: u32, runs: &mut Vec<Run>) {
    let n = mask.len();
    let mut x = 0;
    while x < n {
        if x + 8 <= n {
            let word = u64::from_ne_bytes(mask[x..x + 8].try_into().unwrap_or([0; 8]));
            if word == 0 {
                x += 8;
                continue;
            }
        }
        if mask[x] == 0 {
            x += 1;
            continue;
        }
        let start = x;
        while x < n && mask[x] != 0 {
            x += 1;
        }
        runs.push(Run { y, x0: start as u32 + x_offset, x1: x as u32 + x_offset });
    }
}

/// Box mean of a small image (borders replicated), for the ROI thresholds.
pub fn box_mean(img: &GrayImage, window: usize) -> Vec<f32> {
    let (w, h) = (img.width, img.height);
    let r = (window.max(1) / 2) as isize;
    let k = (2 * r + 1) as f32;
    // Row box sums, then column box sums, with replicated borders.
    let mut tmp = vec![0u32; w * h];
    for y in 0..h {
        let row = img.row(y);
        let at = |x: isize| u32::from(row[x.clamp(0, w as isize - 1) as usize]);
        let mut s: u32 = (-r..=r).map(at).sum();
        for x in 0..w as isize {
            tmp[y * w + x as usize] = s;
            s = s + at(x + r + 1) - at(x - r);
        }
    }
    let mut out = vec![0f32; w * h];
    for x in 0..w {
        let at = |y: isize| tmp[y.clamp(0, h as isize - 1) as usize * w + x];
        let mut s: u32 = (-r..=r).map(at).sum();
        for y in 0..h as isize {
            out[y as usize * w + x] = s as f32 / (k * k);
            s = s + at(y + r + 1) - at(y - r);
        }
    }
    out
}

/// Box mean over the pixels not in `exclude` (borders replicated); where a
/// box holds only excluded pixels, the plain mean. The ROI thresholds compare
/// against it so that the aircraft's own pixels do not drag the local mean
/// and light up a halo of sky around it.
pub fn box_mean_excluding(img: &GrayImage, exclude: &[bool], window: usize) -> Vec<f32> {
    let (w, h) = (img.width, img.height);
    let vals: Vec<f32> = img.data.iter().zip(exclude).map(|(&v, &e)| if e { 0.0 } else { f32::from(v) }).collect();
    let keep: Vec<f32> = exclude.iter().map(|&e| if e { 0.0 } else { 1.0 }).collect();
    let sums = box_sum(&vals, w, h, window);
    let counts = box_sum(&keep, w, h, window);
    if counts.iter().all(|&c| c > 0.5) {
        return sums.iter().zip(&counts).map(|(s, c)| s / c).collect();
    }
    let plain = box_mean(img, window);
    sums.iter().zip(&counts).zip(&plain).map(|((s, c), p)| if *c > 0.5 { s / c } else { *p }).collect()
}

/// Box sums of a small f32 image, borders replicated: rows, then columns.
fn box_sum(v: &[f32], w: usize, h: usize, window: usize) -> Vec<f32> {
    let r = (window.max(1) / 2) as isize;
    let clamp = |i: isize, n: usize| i.clamp(0, n as isize - 1) as usize;
    let mut tmp = vec![0f32; w * h];
    for y in 0..h {
        let row = &v[y * w..(y + 1) * w];
        let mut s: f32 = (-r..=r).map(|x| row[clamp(x, w)]).sum();
        for x in 0..w as isize {
            tmp[y * w + x as usize] = s;
            s += row[clamp(x + r + 1, w)] - row[clamp(x - r, w)];
        }
    }
    let mut out = vec![0f32; w * h];
    for x in 0..w {
        let mut s: f32 = (-r..=r).map(|y| tmp[clamp(y, h) * w + x]).sum();
        for y in 0..h as isize {
            out[y as usize * w + x] = s;
            s += tmp[clamp(y + r + 1, h) * w + x] - tmp[clamp(y - r, h) * w + x];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive_mean(img: &GrayImage, x: usize, y: usize, r: isize) -> f64 {
        let mut s = 0.0;
        for dy in -r..=r {
            for dx in -r..=r {
                let xx = (x as isize + dx).clamp(0, img.width as isize - 1) as usize;
                let yy = (y as isize + dy).clamp(0, img.height as isize - 1) as usize;
                s += f64::from(img.get(xx, yy));
            }
        }
        s / ((2 * r + 1) * (2 * r + 1)) as f64
    }

    fn noise_image(w: usize, h: usize, seed: u32) -> GrayImage {
        let mut s = seed;
        let data = (0..w * h)
            .map(|_| {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (s >> 24) as u8
            })
            .collect();
        GrayImage::from_vec(w, h, data).unwrap_or_else(|| GrayImage::new(w, h))
    }

    #[test]
    fn box_mean_matches_the_naive_mean() {
        let img = noise_image(19, 12, 5);
        let m = box_mean(&img, 7);
        for y in 0..12 {
            for x in 0..19 {
                assert!((f64::from(m[y * 19 + x]) - naive_mean(&img, x, y, 3)).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn taps_follow_eq_3_10() {
        let [a, b, c] = gaussian_taps(0.8);
        assert_eq!(a, c);
        assert_eq!(a * 2 + b, 256);
        let e = (-1.0f64 / (2.0 * 0.64)).exp();
        assert!((f64::from(a) / 256.0 - e / (1.0 + 2.0 * e)).abs() < 0.5 / 256.0);
    }

    #[test]
    fn gaussian_keeps_flat_images_and_matches_the_direct_sum() {
        let img = noise_image(37, 23, 7);
        let mut out = GrayImage::new(0, 0);
        gaussian3(&img, 1.0, &mut out);
        let [a, b, _] = gaussian_taps(1.0);
        let t = [a, b, a];
        let refl = |i: isize, n: usize| -> usize {
            if i < 0 {
                1
            } else if i as usize >= n {
                n - 2
            } else {
                i as usize
            }
        };
        for y in 0..23 {
            for x in 0..37 {
                let mut s = 0u32;
                for dy in 0..3 {
                    for dx in 0..3 {
                        let xx = refl(x as isize + dx as isize - 1, 37);
                        let yy = refl(y as isize + dy as isize - 1, 23);
                        s += t[dx] * t[dy] * u32::from(img.get(xx, yy));
                    }
                }
                assert_eq!(out.get(x, y), ((s + (1 << 15)) >> 16) as u8, "at {x},{y}");
            }
        }
        let flat = GrayImage::from_vec(5, 4, vec![77; 20]).unwrap_or_else(|| GrayImage::new(5, 4));
        gaussian3(&flat, 0.8, &mut out);
        assert!(out.data.iter().all(|&v| v == 77));
    }

    #[test]
    fn threshold_runs_match_a_naive_box_mean_inside_any_area() {
        let img = noise_image(50, 31, 3);
        for (area, window, offset, pol) in [
            (img.rect(), 7, 20u8, Polarity::Dark),
            (Rect { x0: 5, y0: 3, x1: 40, y1: 29 }, 5, 10, Polarity::Bright),
            (Rect { x0: 0, y0: 10, x1: 13, y1: 31 }, 15, 30, Polarity::Both),
        ] {
            let mut runs = Vec::new();
            adaptive_threshold_runs(&img, area, window, offset, pol, &mut ThresholdScratch::default(), &mut runs);
            let mut set = vec![false; 50 * 31];
            for r in &runs {
                for x in r.x0..r.x1 {
                    set[r.y as usize * 50 + x as usize] = true;
                }
            }
            for y in 0..31 {
                for x in 0..50 {
                    let m = (naive_mean(&img, x, y, (window / 2) as isize) + 0.5).floor();
                    let p = f64::from(img.get(x, y));
                    let o = f64::from(offset);
                    let want = area.contains(x, y)
                        && match pol {
                            Polarity::Dark => p <= m - o,
                            Polarity::Bright => p >= m + o,
                            Polarity::Both => p <= m - o || p >= m + o,
                        };
                    assert_eq!(set[y * 50 + x], want, "{x},{y} window {window}");
                }
            }
        }
    }
}
