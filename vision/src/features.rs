//! Feature points for the camera-rotation estimators (thesis 5.1.3): Harris
//! corners with a minimum spacing on the ground region of a frame, and their
//! matches in the next frame by pyramidal Lucas–Kanade (Bouguet's KLT) with
//! a forward–backward check, the standard proven tracker for small
//! inter-frame motion (OpenCV's calcOpticalFlowPyrLK is the same method).

use crate::image::GrayImage;
use serde::{Deserialize, Serialize};

/// Corner detection and tracking parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureConfig {
    pub max_corners: usize,
    /// Corners closer than this to a stronger one are dropped, px (constraint 1 of 5.1.3).
    pub min_distance_px: f64,
    /// Harris k in det − k·trace².
    pub harris_k: f64,
    /// Keep corners whose response is at least this fraction of the strongest.
    pub quality: f64,
    /// KLT window half-size, px (window = 2·h + 1).
    pub klt_half_window_px: usize,
    /// Pyramid levels above the full resolution.
    pub klt_levels: usize,
    pub klt_iterations: usize,
    /// A track is kept when tracking it back lands within this of its start, px.
    pub max_forward_backward_px: f64,
}

impl Default for FeatureConfig {
    fn default() -> Self {
        Self {
            max_corners: 100,
            min_distance_px: 12.0,
            harris_k: 0.04,
            quality: 0.01,
            klt_half_window_px: 7,
            klt_levels: 2,
            klt_iterations: 10,
            max_forward_backward_px: 0.5,
        }
    }
}

/// A float image (intensities 0…255).
#[derive(Debug, Clone)]
struct FImage {
    w: usize,
    h: usize,
    d: Vec<f32>,
}

impl FImage {
    fn from_gray(g: &GrayImage) -> Self {
        Self { w: g.width, h: g.height, d: g.data.iter().map(|&v| f32::from(v)).collect() }
    }

    #[inline]
    fn at(&self, x: usize, y: usize) -> f32 {
        self.d[y * self.w + x]
    }

    /// Half resolution with a [1 2 1]/4 blur (the Gaussian pyramid's step).
    fn down(&self) -> Self {
        let (w, h) = (self.w / 2, self.h / 2);
        let mut d = vec![0.0; w * h];
        for y in 0..h {
            for x in 0..w {
                let (sx, sy) = (2 * x, 2 * y);
                let mut acc = 0.0;
                for (dy, wy) in [(-1i64, 1.0), (0, 2.0), (1, 1.0)] {
                    for (dx, wx) in [(-1i64, 1.0), (0, 2.0), (1, 1.0)] {
                        let xx = (sx as i64 + dx).clamp(0, self.w as i64 - 1) as usize;
                        let yy = (sy as i64 + dy).clamp(0, self.h as i64 - 1) as usize;
                        acc += wx * wy * self.at(xx, yy);
                    }
                }
                d[y * w + x] = acc / 16.0;
            }
        }
        Self { w, h, d }
    }
}

/// Harris corners, strongest first, at least `min_distance_px` apart, only
/// where `region(x, y)` holds (the ground below the horizon).
pub fn harris_corners(img: &GrayImage, cfg: &FeatureConfig, region: impl Fn(usize, usize) -> bool) -> Vec<[f64; 2]> {
    let (w, h) = (img.width, img.height);
    if w < 8 || h < 8 {
        return Vec::new();
    }
    // The region is the ground below a (straight) horizon: its top row is at
    // the image's left or right edge or in the middle; nothing above it
    // needs gradients.
    let first_row = |x: usize| (0..h).find(|&y| region(x, y)).unwrap_or(h);
    let y_top = first_row(0).min(first_row(w / 2)).min(first_row(w - 1));
    if y_top >= h {
        return Vec::new();
    }
    let y_start = y_top.saturating_sub(4).max(1);
    // Sobel gradients and the structure tensor's products.
    let mut ixx = vec![0.0f32; w * h];
    let mut iyy = vec![0.0f32; w * h];
    let mut ixy = vec![0.0f32; w * h];
    for y in y_start..h - 1 {
        let (up, mid, dn) = (img.row(y - 1), img.row(y), img.row(y + 1));
        for x in 1..w - 1 {
            let q = |r: &[u8], i: usize| i32::from(r[i]);
            let gx =
                (q(up, x + 1) + 2 * q(mid, x + 1) + q(dn, x + 1)) - (q(up, x - 1) + 2 * q(mid, x - 1) + q(dn, x - 1));
            let gy = (q(dn, x - 1) + 2 * q(dn, x) + q(dn, x + 1)) - (q(up, x - 1) + 2 * q(up, x) + q(up, x + 1));
            let (gx, gy) = (gx as f32, gy as f32);
            let i = y * w + x;
            ixx[i] = gx * gx;
            iyy[i] = gy * gy;
            ixy[i] = gx * gy;
        }
    }
    // 5×5 box sums of the products, then the response.
    let box5 = |src: &[f32]| -> Vec<f32> {
        let mut tmp = vec![0.0f32; w * h];
        for y in y_start..h {
            let row = &src[y * w..(y + 1) * w];
            for x in 2..w - 2 {
                tmp[y * w + x] = row[x - 2] + row[x - 1] + row[x] + row[x + 1] + row[x + 2];
            }
        }
        let mut out = vec![0.0f32; w * h];
        for y in (y_start + 2).max(2)..h - 2 {
            // Five whole rows added: contiguous, so it vectorises.
            let o = &mut out[y * w..(y + 1) * w];
            for k in 0..5 {
                let r = &tmp[(y + k - 2) * w..(y + k - 1) * w];
                for (a, b) in o.iter_mut().zip(r) {
                    *a += *b;
                }
            }
        }
        out
    };
    let (sxx, syy, sxy) = (box5(&ixx), box5(&iyy), box5(&ixy));
    let k = cfg.harris_k as f32;
    let resp: Vec<f32> =
        (0..w * h).map(|i| sxx[i] * syy[i] - sxy[i] * sxy[i] - k * (sxx[i] + syy[i]) * (sxx[i] + syy[i])).collect();
    let margin = 4 + cfg.klt_half_window_px;
    let mut cands = Vec::new();
    let mut max_r = 0.0f32;
    for y in margin.max(y_top)..h.saturating_sub(margin) {
        for x in margin..w.saturating_sub(margin) {
            let r = resp[y * w + x];
            if r <= 0.0 {
                continue;
            }
            // 3×3 non-maximum suppression.
            let is_max = (-1i64..=1).all(|dy| {
                (-1i64..=1)
                    .all(|dx| (dx == 0 && dy == 0) || resp[(y as i64 + dy) as usize * w + (x as i64 + dx) as usize] < r)
            });
            // The region test (a ray per pixel) only for the local maxima.
            if is_max && region(x, y) {
                cands.push((r, x, y));
                max_r = max_r.max(r);
            }
        }
    }
    let floor = max_r * cfg.quality as f32;
    cands.retain(|c| c.0 >= floor);
    // Strongest first; ties by position so the order is deterministic.
    cands.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.2.cmp(&b.2)).then(a.1.cmp(&b.1)));
    // Minimum spacing on a grid of cells of that size.
    let cell = cfg.min_distance_px.max(1.0);
    let (gw, gh) = ((w as f64 / cell).ceil() as usize + 1, (h as f64 / cell).ceil() as usize + 1);
    let mut grid: Vec<Vec<[f64; 2]>> = vec![Vec::new(); gw * gh];
    let mut out = Vec::new();
    for (_, x, y) in cands {
        if out.len() >= cfg.max_corners {
            break;
        }
        let p = [x as f64, y as f64];
        let (cx, cy) = ((p[0] / cell) as usize, (p[1] / cell) as usize);
        let near = (cy.saturating_sub(1)..=(cy + 1).min(gh - 1)).any(|gy| {
            (cx.saturating_sub(1)..=(cx + 1).min(gw - 1))
                .any(|gx| grid[gy * gw + gx].iter().any(|q| (q[0] - p[0]).hypot(q[1] - p[1]) < cfg.min_distance_px))
        });
        if !near {
            grid[cy * gw + cx].push(p);
            out.push(p);
        }
    }
    out
}

/// An image pyramid for the tracker.
#[derive(Debug, Clone)]
pub struct Pyramid {
    levels: Vec<FImage>,
}

impl Pyramid {
    pub fn new(img: &GrayImage, levels: usize) -> Self {
        let mut v = vec![FImage::from_gray(img)];
        for _ in 0..levels {
            let last = v.last().expect("level 0 exists");
            if last.w < 32 || last.h < 32 {
                break;
            }
            let next = last.down();
            v.push(next);
        }
        Self { levels: v }
    }
}

/// One point's pyramidal Lucas–Kanade: where `p` of `a` went in `b`.
fn track_point(a: &Pyramid, b: &Pyramid, p: [f64; 2], cfg: &FeatureConfig) -> Option<[f64; 2]> {
    let hw = cfg.klt_half_window_px as i64;
    let top = a.levels.len().min(b.levels.len()) - 1;
    let mut g = [0.0f32; 2]; // flow guess at the current level
    for lvl in (0..=top).rev() {
        let s = 1.0 / (1u32 << lvl) as f32;
        let (px, py) = (p[0] as f32 * s, p[1] as f32 * s);
        match level_flow(&a.levels[lvl], &b.levels[lvl], px, py, g, hw, cfg) {
            Some(v) => g = [g[0] + v[0], g[1] + v[1]],
            // A coarse level too small for the window near this point: skip it.
            None if lvl > 0 => {}
            None => return None,
        }
        if lvl > 0 {
            g = [2.0 * g[0], 2.0 * g[1]];
        }
    }
    let q = [p[0] + f64::from(g[0]), p[1] + f64::from(g[1])];
    q.iter().all(|c| c.is_finite()).then_some(q)
}

/// Lucas–Kanade iterations at one level from the guess `g`: the increment.
fn level_flow(
    ia: &FImage,
    ib: &FImage,
    px: f32,
    py: f32,
    g: [f32; 2],
    hw: i64,
    cfg: &FeatureConfig,
) -> Option<[f32; 2]> {
    // Template with a one-pixel border for its central-difference gradients.
    let side = (2 * hw + 1) as usize;
    let mut big = Vec::with_capacity((side + 2) * (side + 2));
    if !patch(ia, px, py, hw + 1, &mut big) {
        return None;
    }
    let n = side * side;
    let (mut t, mut gx, mut gy) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut gxx, mut gyy, mut gxy) = (0.0f32, 0.0f32, 0.0f32);
    let bw = side + 2;
    for j in 1..=side {
        for i in 1..=side {
            let k = j * bw + i;
            let ddx = (big[k + 1] - big[k - 1]) * 0.5;
            let ddy = (big[k + bw] - big[k - bw]) * 0.5;
            t.push(big[k]);
            gx.push(ddx);
            gy.push(ddy);
            gxx += ddx * ddx;
            gyy += ddy * ddy;
            gxy += ddx * ddy;
        }
    }
    let det = gxx * gyy - gxy * gxy;
    let min_eig = 0.5 * (gxx + gyy - ((gxx - gyy).powi(2) + 4.0 * gxy * gxy).sqrt());
    if det.abs() < 1e-6 || min_eig / (n as f32) < 1e-2 {
        return None; // a flat or edge-only window: the flow is undetermined
    }
    let mut v = [0.0f32; 2];
    let mut cur = Vec::with_capacity(n);
    for _ in 0..cfg.klt_iterations {
        if !patch(ib, px + g[0] + v[0], py + g[1] + v[1], hw, &mut cur) {
            return None;
        }
        let (mut bx, mut by) = (0.0f32, 0.0f32);
        for k in 0..n {
            let diff = t[k] - cur[k];
            bx += diff * gx[k];
            by += diff * gy[k];
        }
        let step = [(gyy * bx - gxy * by) / det, (gxx * by - gxy * bx) / det];
        v[0] += step[0];
        v[1] += step[1];
        if step[0].abs() < 0.01 && step[1].abs() < 0.01 {
            break;
        }
    }
    Some(v)
}

/// The (2r+1)² bilinear samples around (cx, cy) into `out`; false when the
/// window leaves the image. One sub-pixel offset for the whole window, so
/// one set of bilinear weights (Bouguet's implementation trick).
fn patch(img: &FImage, cx: f32, cy: f32, r: i64, out: &mut Vec<f32>) -> bool {
    let (x0, y0) = (cx - r as f32, cy - r as f32);
    if !(x0 >= 0.0 && y0 >= 0.0 && x0.is_finite() && y0.is_finite()) {
        return false;
    }
    let (ix, iy) = (x0 as usize, y0 as usize);
    let side = (2 * r + 1) as usize;
    if ix + side >= img.w || iy + side >= img.h {
        return false;
    }
    let (fx, fy) = (x0 - ix as f32, y0 - iy as f32);
    let (w00, w01, w10, w11) = ((1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy);
    out.clear();
    let w = img.w;
    for j in 0..side {
        let row0 = &img.d[(iy + j) * w + ix..(iy + j) * w + ix + side + 1];
        let row1 = &img.d[(iy + j + 1) * w + ix..(iy + j + 1) * w + ix + side + 1];
        for i in 0..side {
            out.push(w00 * row0[i] + w01 * row0[i + 1] + w10 * row1[i] + w11 * row1[i + 1]);
        }
    }
    true
}

/// Tracks `points` of `a` into `b`; each match kept when the backward track
/// returns within `max_forward_backward_px`. Returns (from, to) pairs.
pub fn track(a: &Pyramid, b: &Pyramid, points: &[[f64; 2]], cfg: &FeatureConfig) -> Vec<([f64; 2], [f64; 2])> {
    points
        .iter()
        .filter_map(|&p| {
            let q = track_point(a, b, p, cfg)?;
            let back = track_point(b, a, q, cfg)?;
            ((back[0] - p[0]).hypot(back[1] - p[1]) <= cfg.max_forward_backward_px).then_some((p, q))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth textured image, shifted by (dx, dy).
    fn texture(w: usize, h: usize, dx: f64, dy: f64) -> GrayImage {
        let mut g = GrayImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let (u, v) = (x as f64 - dx, y as f64 - dy);
                let val = 128.0 + 50.0 * (u / 7.0).sin() * (v / 9.0).cos() + 30.0 * ((u + 2.0 * v) / 13.0).sin();
                g.data[y * w + x] = val.round().clamp(0.0, 255.0) as u8;
            }
        }
        g
    }

    #[test]
    fn corners_respect_spacing_region_and_count() {
        let img = texture(200, 150, 0.0, 0.0);
        let cfg = FeatureConfig { max_corners: 40, ..FeatureConfig::default() };
        let c = harris_corners(&img, &cfg, |_, y| y > 60);
        assert!(c.len() >= 10 && c.len() <= 40, "{}", c.len());
        for (i, a) in c.iter().enumerate() {
            assert!(a[1] > 60.0);
            for b in &c[i + 1..] {
                assert!((a[0] - b[0]).hypot(a[1] - b[1]) >= cfg.min_distance_px);
            }
        }
    }

    #[test]
    fn klt_recovers_a_subpixel_shift() {
        let a = texture(200, 150, 0.0, 0.0);
        let b = texture(200, 150, 3.4, -1.7);
        let cfg = FeatureConfig::default();
        let pts = harris_corners(&a, &cfg, |_, _| true);
        let (pa, pb) = (Pyramid::new(&a, cfg.klt_levels), Pyramid::new(&b, cfg.klt_levels));
        let m = track(&pa, &pb, &pts, &cfg);
        assert!(m.len() * 2 > pts.len(), "{} of {}", m.len(), pts.len());
        let mut errs: Vec<f64> = m.iter().map(|(p, q)| (q[0] - p[0] - 3.4).hypot(q[1] - p[1] + 1.7)).collect();
        errs.sort_by(f64::total_cmp);
        assert!(errs[errs.len() / 2] < 0.1, "median {}", errs[errs.len() / 2]);
    }
}
