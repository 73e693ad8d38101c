//! Sensor effects applied to the read-back frame, each optional and seeded:
//! optics blur, vignetting, exposure, photon (shot) and read noise, and
//! JPEG compression artefacts (the thesis's recorded video had them).
//! Order: optics (blur, vignetting) → exposure → noise → quantisation → JPEG.

use crate::camera::ColorMode;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorEffects {
    /// Gaussian optics blur, sigma in pixels (0: off).
    #[serde(default)]
    pub blur_sigma_px: f64,
    /// Relative brightness loss at the image corners, 0..1 (cos⁴-like falloff; 0: off).
    #[serde(default)]
    pub vignetting: f64,
    /// Exposure offset, EV (0: as rendered).
    #[serde(default)]
    pub exposure_ev: f64,
    /// Full-well capacity, electrons, for shot noise (0: off).
    #[serde(default)]
    pub full_well_e: f64,
    /// Read noise, electrons RMS (needs `full_well_e`).
    #[serde(default)]
    pub read_noise_e: f64,
    /// JPEG quality 1..100 (0: off).
    #[serde(default)]
    pub jpeg_quality: u8,
}

impl SensorEffects {
    pub fn is_off(&self) -> bool {
        *self == Self::default()
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(0.0..=20.0).contains(&self.blur_sigma_px) {
            return Err(format!("blur_sigma_px: {} is outside 0..20", self.blur_sigma_px));
        }
        if !(0.0..=1.0).contains(&self.vignetting) {
            return Err(format!("vignetting: {} is outside 0..1", self.vignetting));
        }
        if !(-8.0..=8.0).contains(&self.exposure_ev) {
            return Err(format!("exposure_ev: {} is outside -8..8", self.exposure_ev));
        }
        if self.full_well_e < 0.0 || self.read_noise_e < 0.0 {
            return Err("full_well_e: noise parameters must not be negative".into());
        }
        if self.read_noise_e > 0.0 && self.full_well_e == 0.0 {
            return Err("read_noise_e: needs full_well_e".into());
        }
        if self.jpeg_quality > 100 {
            return Err(format!("jpeg_quality: {} is outside 0..100", self.jpeg_quality));
        }
        Ok(())
    }

    /// Applies the effects in place. `stream` selects the noise stream (e.g.
    /// camera index and frame number mixed with the seed).
    pub fn apply(&self, pixels: &mut [u8], width: u32, height: u32, color: ColorMode, seed: u64, stream: u64) {
        if self.is_off() {
            return;
        }
        let (w, h, ch) = (width as usize, height as usize, color.channels());
        let mut img: Vec<f32> = pixels.iter().map(|&p| f32::from(p) / 255.0).collect();
        if self.blur_sigma_px > 0.0 {
            blur(&mut img, w, h, ch, self.blur_sigma_px as f32);
        }
        let gain = 2f32.powf(self.exposure_ev as f32);
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let r_max2 = cx * cx + cy * cy;
        let v = self.vignetting as f32;
        for y in 0..h {
            for x in 0..w {
                let r2 = ((x as f32 - cx).powi(2) + (y as f32 - cy).powi(2)) / r_max2.max(1.0);
                // 1 at the centre, 1 − v at the corners, smooth cos⁴-like in between.
                let fall = 1.0 - v * (1.0 - (1.0 - r2).max(0.0).powi(2));
                for c in 0..ch {
                    img[(y * w + x) * ch + c] *= fall * gain;
                }
            }
        }
        if self.full_well_e > 0.0 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ stream.wrapping_mul(0x9e37_79b9_7f4a_7c15));
            let well = self.full_well_e as f32;
            let read = Normal::new(0.0f32, self.read_noise_e as f32)
                .unwrap_or_else(|_| Normal::new(0.0, 0.0).unwrap_or_else(|_| unreachable!()));
            let unit = Normal::new(0.0f32, 1.0).unwrap_or_else(|_| unreachable!());
            for p in &mut img {
                let e = p.clamp(0.0, 1.0) * well;
                let noisy = e + e.sqrt() * unit.sample(&mut rng) + read.sample(&mut rng);
                *p = noisy / well;
            }
        }
        for (dst, src) in pixels.iter_mut().zip(&img) {
            *dst = (src.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
        }
        if self.jpeg_quality > 0 {
            jpeg_roundtrip(pixels, width, height, color, self.jpeg_quality);
        }
    }
}

fn blur(img: &mut [f32], w: usize, h: usize, ch: usize, sigma: f32) {
    let r = (3.0 * sigma).ceil() as i64;
    let mut k: Vec<f32> = (-r..=r).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let sum: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= sum);
    let mut tmp = vec![0f32; img.len()];
    // Separable: along rows (stride ch), then along columns (stride w·ch), edges clamped.
    convolve(img, &mut tmp, w, h, ch, &k, true);
    convolve(&tmp, img, w, h, ch, &k, false);
}

fn convolve(src: &[f32], dst: &mut [f32], w: usize, h: usize, ch: usize, k: &[f32], along_x: bool) {
    let r = (k.len() / 2) as i64;
    let (n, step) = if along_x { (w, ch) } else { (h, w * ch) };
    for y in 0..h {
        for x in 0..w {
            let at = if along_x { x } else { y } as i64;
            for c in 0..ch {
                let base = (y * w + x) * ch + c - at as usize * step;
                dst[(y * w + x) * ch + c] = k
                    .iter()
                    .enumerate()
                    .map(|(i, kv)| kv * src[base + (at + i as i64 - r).clamp(0, n as i64 - 1) as usize * step])
                    .sum();
            }
        }
    }
}

fn jpeg_roundtrip(pixels: &mut [u8], width: u32, height: u32, color: ColorMode, quality: u8) {
    let kind = match color {
        ColorMode::Gray => image::ExtendedColorType::L8,
        ColorMode::Rgb => image::ExtendedColorType::Rgb8,
    };
    let mut buf = Vec::new();
    let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, quality.max(1));
    if enc.encode(pixels, width, height, kind).is_err() {
        tracing::warn!("jpeg encode failed; frame left uncompressed");
        return;
    }
    match image::load_from_memory_with_format(&buf, image::ImageFormat::Jpeg) {
        Ok(img) => {
            let raw = match color {
                ColorMode::Gray => img.into_luma8().into_raw(),
                ColorMode::Rgb => img.into_rgb8().into_raw(),
            };
            if raw.len() == pixels.len() {
                pixels.copy_from_slice(&raw);
            }
        }
        Err(e) => tracing::warn!("jpeg decode failed ({e}); frame left uncompressed"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_spreads_a_point_symmetrically_and_keeps_its_energy() {
        let (w, h) = (21, 15);
        let mut img = vec![0f32; w * h];
        img[7 * w + 10] = 1.0;
        blur(&mut img, w, h, 1, 1.0);
        let sum: f32 = img.iter().sum();
        assert!((sum - 1.0).abs() < 1e-5, "{sum}");
        assert!((img[7 * w + 9] - img[7 * w + 11]).abs() < 1e-7);
        assert!((img[6 * w + 10] - img[8 * w + 10]).abs() < 1e-7);
        assert!((img[6 * w + 10] - img[7 * w + 9]).abs() < 1e-7, "rows and columns blur alike");
        // 1-D Gaussian weights: centre e^0, neighbour e^-1/2 (relative).
        assert!((img[7 * w + 11] / img[7 * w + 10] - (-0.5f32).exp()).abs() < 1e-5);
    }

    #[test]
    fn effects_are_seeded_and_change_the_image() {
        let fx = SensorEffects {
            full_well_e: 5000.0,
            read_noise_e: 5.0,
            blur_sigma_px: 1.0,
            vignetting: 0.3,
            jpeg_quality: 80,
            ..Default::default()
        };
        fx.validate().unwrap();
        let base: Vec<u8> = (0..64 * 48).map(|i| ((i % 64) * 3) as u8).collect();
        let mut a = base.clone();
        let mut b = base.clone();
        let mut c = base.clone();
        fx.apply(&mut a, 64, 48, ColorMode::Gray, 7, 1);
        fx.apply(&mut b, 64, 48, ColorMode::Gray, 7, 1);
        fx.apply(&mut c, 64, 48, ColorMode::Gray, 7, 2);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, base);
        // Vignetting darkens the corners relative to the centre column.
        let mut v = vec![128u8; 64 * 48];
        SensorEffects { vignetting: 0.5, ..Default::default() }.apply(&mut v, 64, 48, ColorMode::Gray, 0, 0);
        assert!(v[0] < 70 && v[24 * 64 + 32] > 125, "{} {}", v[0], v[24 * 64 + 32]);
        assert!(SensorEffects { read_noise_e: 1.0, ..Default::default() }.validate().is_err());
    }
}
