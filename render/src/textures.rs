//! Procedural, seeded textures: the terrain (fields, roads, buildings, woods)
//! and the cloud-noise field. Built on the CPU once per scene so that the
//! shaders only sample (fragment cost dominates on a software rasteriser).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Terrain texture side, texels (one texel per `texel_m`).
pub const TERRAIN_SIZE: usize = 2048;
/// Cloud noise side, texels.
pub const CLOUD_SIZE: usize = 512;

/// An RGBA8 (terrain) or R8 (clouds) image with its mip chain, level 0 first.
#[derive(Debug, Clone)]
pub struct MipChain {
    pub size: usize,
    pub channels: usize,
    pub levels: Vec<Vec<u8>>,
}

impl MipChain {
    fn new(size: usize, channels: usize, base: Vec<u8>) -> Self {
        let mut levels = vec![base];
        let mut s = size;
        while s > 1 {
            let prev = levels.last().map(Vec::as_slice).unwrap_or_default();
            let n = s / 2;
            let mut next = vec![0u8; n * n * channels];
            for y in 0..n {
                for x in 0..n {
                    for c in 0..channels {
                        let at = |xx: usize, yy: usize| u32::from(prev[(yy * s + xx) * channels + c]);
                        let sum =
                            at(2 * x, 2 * y) + at(2 * x + 1, 2 * y) + at(2 * x, 2 * y + 1) + at(2 * x + 1, 2 * y + 1);
                        next[(y * n + x) * channels + c] = ((sum + 2) / 4) as u8;
                    }
                }
            }
            levels.push(next);
            s = n;
        }
        Self { size, channels, levels }
    }
}

impl MipChain {
    /// The luminance (Rec. 601) of an RGBA chain, one channel, mips rebuilt.
    pub fn luminance(&self) -> MipChain {
        let base = self.levels[0]
            .chunks_exact(self.channels)
            .map(|p| {
                let l = 0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2]);
                (l + 0.5).min(255.0) as u8
            })
            .collect();
        MipChain::new(self.size, 1, base)
    }
}

/// Cheap integer hash → [0, 1): per-texel grain without an RNG stream.
fn hash01(x: u32, y: u32, seed: u32) -> f32 {
    let mut h = x.wrapping_mul(0x8da6_b343) ^ y.wrapping_mul(0xd816_3841) ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h & 0xff_ffff) as f32 / 16_777_216.0
}

/// Periodic value noise with `cells` lattice cells across a `size` image.
fn value_noise(x: f32, y: f32, cells: u32, seed: u32) -> f32 {
    let (xi, yi) = (x.floor(), y.floor());
    let (fx, fy) = (x - xi, y - yi);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let wrap = |v: f32| (v as i64).rem_euclid(i64::from(cells)) as u32;
    let (x0, y0, x1, y1) = (wrap(xi), wrap(yi), wrap(xi + 1.0), wrap(yi + 1.0));
    let a = hash01(x0, y0, seed) + (hash01(x1, y0, seed) - hash01(x0, y0, seed)) * sx;
    let b = hash01(x0, y1, seed) + (hash01(x1, y1, seed) - hash01(x0, y1, seed)) * sx;
    a + (b - a) * sy
}

/// Fractal noise that tiles over `size` texels.
fn fbm(px: usize, py: usize, size: usize, base_cells: u32, octaves: u32, seed: u32) -> f32 {
    let (mut sum, mut amp, mut norm) = (0.0, 1.0, 0.0);
    for o in 0..octaves {
        let cells = base_cells << o;
        let scale = cells as f32 / size as f32;
        sum += amp * value_noise(px as f32 * scale, py as f32 * scale, cells, seed.wrapping_add(o * 7919));
        norm += amp;
        amp *= 0.5;
    }
    sum / norm
}

#[derive(Clone, Copy)]
struct Rect {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

#[derive(Clone, Copy, PartialEq)]
enum Land {
    Crop { stripe_m: f32, along_x: bool },
    Meadow,
    Ploughed,
    Forest,
    Village,
}

/// Splits the tile into parcels (recursive, like field systems), marking a
/// few long split lines as roads.
fn subdivide(r: Rect, depth: u32, rng: &mut ChaCha8Rng, parcels: &mut Vec<Rect>, roads: &mut Vec<Rect>) {
    let (w, h) = (r.x1 - r.x0, r.y1 - r.y0);
    let big = w.max(h);
    if big < 60 || (big < 320 && depth > 2 && rng.random::<f32>() < 0.35) {
        parcels.push(r);
        return;
    }
    let split_x = if w == h { rng.random::<bool>() } else { w > h };
    let frac = rng.random_range(0.3..0.7);
    let road = depth <= 2 && rng.random::<f32>() < 0.75;
    let half = if road { 3 } else { 0 };
    if split_x {
        let s = r.x0 + (w as f32 * frac) as usize;
        if road {
            roads.push(Rect { x0: s - half, x1: s + half, y0: r.y0, y1: r.y1 });
        }
        subdivide(Rect { x1: s, ..r }, depth + 1, rng, parcels, roads);
        subdivide(Rect { x0: s, ..r }, depth + 1, rng, parcels, roads);
    } else {
        let s = r.y0 + (h as f32 * frac) as usize;
        if road {
            roads.push(Rect { y0: s - half, y1: s + half, x0: r.x0, x1: r.x1 });
        }
        subdivide(Rect { y1: s, ..r }, depth + 1, rng, parcels, roads);
        subdivide(Rect { y0: s, ..r }, depth + 1, rng, parcels, roads);
    }
}

/// The terrain texture: RGBA8, `TERRAIN_SIZE`², texture u = east, v = north.
pub fn terrain(seed: u64) -> MipChain {
    let n = TERRAIN_SIZE;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7465_7272_6169_6e00);
    let s32 = (seed as u32) ^ 0x51ed;
    let mut parcels = Vec::new();
    let mut roads = Vec::new();
    subdivide(Rect { x0: 0, y0: 0, x1: n, y1: n }, 0, &mut rng, &mut parcels, &mut roads);
    let mut rgb = vec![[0f32; 3]; n * n];
    let mut buildings = Vec::new();
    for p in &parcels {
        let land = match rng.random_range(0..100) {
            0..45 => Land::Crop { stripe_m: rng.random_range(2.5..7.0), along_x: rng.random() },
            45..65 => Land::Meadow,
            65..80 => Land::Ploughed,
            80..93 => Land::Forest,
            _ => Land::Village,
        };
        let base: [f32; 3] = match land {
            Land::Crop { .. } => {
                [[0.36, 0.45, 0.20], [0.62, 0.57, 0.32], [0.45, 0.50, 0.24], [0.70, 0.64, 0.40]][rng.random_range(0..4)]
            }
            Land::Meadow => [0.30, 0.42, 0.21],
            Land::Ploughed => [0.40, 0.31, 0.22],
            Land::Forest => [0.14, 0.24, 0.12],
            Land::Village => [0.42, 0.44, 0.36],
        };
        let tint = rng.random_range(0.85..1.12);
        let hedge = rng.random::<f32>() < 0.4;
        for y in p.y0..p.y1 {
            for x in p.x0..p.x1 {
                let grain = hash01(x as u32, y as u32, s32) - 0.5;
                let mut k = tint + 0.08 * grain;
                match land {
                    Land::Crop { stripe_m, along_x } => {
                        let c = if along_x { y } else { x } as f32;
                        k += 0.07 * (c * std::f32::consts::TAU / stripe_m).sin();
                    }
                    Land::Forest => {
                        // Crowns: blobby dark/bright texture, strong corners.
                        let v = value_noise(x as f32 / 3.0, y as f32 / 3.0, (n / 3) as u32, s32 ^ 0xf0);
                        k *= 0.65 + 0.8 * v;
                    }
                    Land::Meadow | Land::Ploughed => {
                        k += 0.12 * (fbm(x, y, n, 64, 3, s32 ^ 0xabc) - 0.5);
                    }
                    Land::Village => {}
                }
                // Field margins and hedges: a darker rim.
                let edge = (x - p.x0).min(p.x1 - 1 - x).min(y - p.y0).min(p.y1 - 1 - y);
                if edge < 1 || (hedge && edge < 3) {
                    k *= if hedge { 0.45 } else { 0.8 };
                }
                rgb[y * n + x] = [base[0] * k, base[1] * k, base[2] * k];
            }
        }
        let houses = match land {
            Land::Village => ((p.x1 - p.x0) * (p.y1 - p.y0) / 900).max(3),
            Land::Forest => 0,
            _ => usize::from(rng.random::<f32>() < 0.3) * rng.random_range(1..4),
        };
        for _ in 0..houses {
            let (bw, bh) = (rng.random_range(7..22), rng.random_range(7..16));
            if p.x1 - p.x0 <= bw + 8 || p.y1 - p.y0 <= bh + 8 {
                continue;
            }
            let bx = rng.random_range(p.x0 + 4..p.x1 - bw - 4);
            let by = rng.random_range(p.y0 + 4..p.y1 - bh - 4);
            let roof: [f32; 3] = [[0.55, 0.26, 0.20], [0.62, 0.62, 0.60], [0.82, 0.80, 0.76], [0.30, 0.30, 0.32]]
                [rng.random_range(0..4)];
            buildings.push((Rect { x0: bx, y0: by, x1: bx + bw, y1: by + bh }, roof));
        }
    }
    for r in &roads {
        for y in r.y0..r.y1.min(n) {
            for x in r.x0..r.x1.min(n) {
                let grain = hash01(x as u32, y as u32, s32 ^ 0x0ad) - 0.5;
                let k = 0.46 + 0.05 * grain;
                rgb[y * n + x] = [k, k, k * 0.97];
            }
        }
    }
    for (b, roof) in &buildings {
        // Shadow toward +x/−y (a fixed sun for the baked shadows), then the roof
        // with a ridge line: two roof halves of different brightness.
        for y in b.y0.saturating_sub(3)..b.y1.saturating_sub(3) {
            for x in (b.x0 + 3)..(b.x1 + 3).min(n) {
                let px = &mut rgb[y * n + x];
                *px = [px[0] * 0.45, px[1] * 0.45, px[2] * 0.45];
            }
        }
        let ridge_x = b.x1 - b.x0 > b.y1 - b.y0;
        for y in b.y0..b.y1 {
            for x in b.x0..b.x1 {
                let first_half = if ridge_x { y < (b.y0 + b.y1) / 2 } else { x < (b.x0 + b.x1) / 2 };
                let k = if first_half { 1.0 } else { 0.78 };
                rgb[y * n + x] = [roof[0] * k, roof[1] * k, roof[2] * k];
            }
        }
    }
    let mut base = vec![255u8; n * n * 4];
    for (i, c) in rgb.iter().enumerate() {
        for ch in 0..3 {
            base[i * 4 + ch] = (c[ch].clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
        }
    }
    MipChain::new(n, 4, base)
}

/// Cloud noise: R8, `CLOUD_SIZE`², each texel the percentile rank of a
/// tiling fractal noise, so that thresholding at `1 − coverage` covers
/// exactly that fraction of the sky.
pub fn clouds(seed: u64) -> MipChain {
    let n = CLOUD_SIZE;
    let s32 = (seed as u32) ^ 0xc10d;
    let raw: Vec<f32> = (0..n * n).map(|i| fbm(i % n, i / n, n, 4, 6, s32)).collect();
    let mut order: Vec<u32> = (0..(n * n) as u32).collect();
    order.sort_by(|&a, &b| raw[a as usize].total_cmp(&raw[b as usize]).then(a.cmp(&b)));
    let mut base = vec![0u8; n * n];
    for (rank, &i) in order.iter().enumerate() {
        base[i as usize] = (rank * 256 / (n * n)) as u8;
    }
    MipChain::new(n, 1, base)
}

/// Bilinear sample of a single-channel level-0 texture with wrap-around, [0, 1].
pub fn sample_wrapped(tex: &MipChain, u: f64, v: f64) -> f64 {
    let n = tex.size as f64;
    let (x, y) = (u * n - 0.5, v * n - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let at = |xx: f64, yy: f64| {
        let xi = (xx as i64).rem_euclid(tex.size as i64) as usize;
        let yi = (yy as i64).rem_euclid(tex.size as i64) as usize;
        f64::from(tex.levels[0][(yi * tex.size + xi) * tex.channels]) / 255.0
    };
    let a = at(x0, y0) * (1.0 - fx) + at(x0 + 1.0, y0) * fx;
    let b = at(x0, y0 + 1.0) * (1.0 - fx) + at(x0 + 1.0, y0 + 1.0) * fx;
    a * (1.0 - fy) + b * fy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textures_are_seeded_and_deterministic() {
        let a = clouds(3);
        assert_eq!(a.levels[0], clouds(3).levels[0]);
        assert_ne!(a.levels[0], clouds(4).levels[0]);
        assert_eq!(a.levels.len(), 10);
        // Percentile ranks: a threshold at 1 − c covers c of the texels.
        let covered = a.levels[0].iter().filter(|&&v| f64::from(v) / 255.0 > 0.7).count();
        let frac = covered as f64 / (CLOUD_SIZE * CLOUD_SIZE) as f64;
        assert!((frac - 0.3).abs() < 0.01, "{frac}");
    }
}
