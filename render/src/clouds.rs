//! The cloud layer on the CPU: the same noise, offsets and formula as the
//! background shader, so that a line of sight's transmittance through the
//! layer is known without rendering (the frames' ground truth, and the
//! measurement-fidelity runs that never render).

use crate::scene::SceneConfig;
use crate::textures::{self, CLOUD_SIZE, MipChain, TERRAIN_SIZE};
use nalgebra::Vector3;

/// Cloud noise texel, m: the layer repeats every 8.2 km.
pub const CLOUD_TEXEL_M: f64 = 16.0;

/// Texture offset (north, east), m, from the scene seed: keeps the tiles'
/// seams away from the scenario origin.
pub fn texture_offset_m(scene: &SceneConfig, seed: u64) -> [f64; 2] {
    let seed = scene.seed.unwrap_or(seed);
    let period = scene.terrain_texel_m * TERRAIN_SIZE as f64;
    let unit = |k: u64| {
        // splitmix64: two well-mixed fractions of the seed.
        let mut z = seed.wrapping_add(0x9e37_79b9_7f4a_7c15u64.wrapping_mul(k));
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    [(0.2 + 0.6 * unit(1)) * period, (0.2 + 0.6 * unit(2)) * period]
}

/// One scene's cloud layer.
#[derive(Clone)]
pub struct CloudLayer {
    scene: SceneConfig,
    pub(crate) noise: MipChain,
    offset_m: [f64; 2],
}

impl std::fmt::Debug for CloudLayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CloudLayer").field("clouds", &self.scene.clouds).field("offset_m", &self.offset_m).finish()
    }
}

impl CloudLayer {
    /// `seed`: the scenario's (the scene's own seed wins when given).
    pub fn new(scene: &SceneConfig, seed: u64) -> Self {
        let noise = textures::clouds(scene.seed.unwrap_or(seed));
        Self { scene: scene.clone(), noise, offset_m: texture_offset_m(scene, seed) }
    }

    pub fn offset_m(&self) -> [f64; 2] {
        self.offset_m
    }

    /// Cloud opacity on the layer at a horizontal NED point (full-resolution
    /// noise; the shader's formula).
    pub fn alpha(&self, north_m: f64, east_m: f64, dist_m: f64) -> f64 {
        let c = &self.scene.clouds;
        let (a_max, _, _) = c.contrast.shading();
        if a_max == 0.0 {
            return 0.0;
        }
        let period = CLOUD_TEXEL_M * CLOUD_SIZE as f64;
        let (u, v) = ((east_m + self.offset_m[1]) / period, (north_m + self.offset_m[0]) / period);
        let n0 = textures::sample_wrapped(&self.noise, u, v);
        let n1 = textures::sample_wrapped(&self.noise, u * 5.3, v * 5.3);
        let n = n0 + 0.10 * (n1 - 0.5);
        let thr = 1.0 - c.coverage;
        let x = ((n - thr) / 0.12).clamp(0.0, 1.0);
        f64::from(a_max) * x * x * (3.0 - 2.0 * x) * (-dist_m * self.fade_per_m()).exp()
    }

    /// How fast clouds fade into the haze with distance, 1/m.
    pub fn fade_per_m(&self) -> f64 {
        1.0 / (0.35 * self.scene.visibility_m)
    }

    /// Light passing the cloud layer between the camera and a point; `h_agl_m`: the camera's height.
    pub fn transmittance(&self, cam_ned: &Vector3<f64>, target_ned: &Vector3<f64>, h_agl_m: f64) -> f64 {
        let hc = self.scene.clouds.base_agl_m - h_agl_m;
        let rise = cam_ned.z - target_ned.z; // + when the target is higher
        if hc == 0.0 || rise == 0.0 || !(hc / rise > 0.0 && hc / rise < 1.0) {
            return 1.0;
        }
        let f = hc / rise;
        let p = cam_ned + (target_ned - cam_ned) * f;
        1.0 - self.alpha(p.x, p.y, (p - cam_ned).norm())
    }
}
