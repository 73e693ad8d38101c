//! Headless camera rendering (wgpu): camera rig, sky and clouds, terrain,
//! intruder aircraft, sensor effects and per-frame ground truth.
//!
//! One `Renderer` per run: it opens an adapter (a GPU, or Mesa's lavapipe /
//! llvmpipe on a machine without one), builds the seeded textures and the
//! intruder mesh, and renders all cameras of a rig for one own pose in one
//! submission. The background (sky, haze, clouds, terrain, spherical-earth
//! horizon) is one analytic full-screen pass; each intruder is drawn into its
//! own supersampled tile (up to 64×64 samples per pixel on a rotated grid, within a fixed texel budget) and resolved with a box
//! filter, so a 1–3 px aircraft has its exact partial coverage and does not
//! flicker.

pub mod camera;
pub mod clouds;
pub mod effects;
mod gpu;
pub mod mesh;
pub mod rig;
pub mod scene;
pub mod textures;
pub mod truth;

pub use camera::{BodyPose, Camera, CameraPose, ColorMode, Intrinsics};
pub use clouds::CloudLayer;
pub use effects::SensorEffects;
pub use gpu::{MAX_SUPERSAMPLE, Renderer};
pub use mesh::{Mesh, ModelAxes};
pub use rig::{CameraConfig, Preset, RigConfig};
pub use scene::{CloudConfig, CloudContrast, SceneConfig};
pub use truth::{FrameTruth, IntruderPose};

use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no graphics adapter: {0}")]
    NoAdapter(String),
    #[error("graphics device: {0}")]
    Device(String),
    #[error("frame readback: {0}")]
    Readback(String),
    #[error("{0}")]
    Config(String),
    #[error(transparent)]
    Mesh(#[from] mesh::MeshError),
    #[error("{path}: {message}")]
    Write { path: String, message: String },
}

/// One rendered image and its ground truth.
#[derive(Debug, Clone)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub color: ColorMode,
    /// Row-major, top row first; 1 (gray) or 3 (RGB) bytes per pixel.
    pub pixels: Vec<u8>,
    pub truth: FrameTruth,
}

impl Frame {
    /// The image as PNG bytes (fast compression: frame sequences are written
    /// at simulation rates).
    pub fn png_bytes(&self) -> Result<Vec<u8>, RenderError> {
        use image::ImageEncoder;
        let kind = match self.color {
            ColorMode::Gray => image::ExtendedColorType::L8,
            ColorMode::Rgb => image::ExtendedColorType::Rgb8,
        };
        let mut out = Vec::with_capacity(self.pixels.len() / 2);
        image::codecs::png::PngEncoder::new_with_quality(
            &mut out,
            image::codecs::png::CompressionType::Fast,
            image::codecs::png::FilterType::Adaptive,
        )
        .write_image(&self.pixels, self.width, self.height, kind)
        .map_err(|e| RenderError::Write { path: "PNG".into(), message: e.to_string() })?;
        Ok(out)
    }

    /// Writes the image as PNG.
    pub fn save_png(&self, path: &Path) -> Result<(), RenderError> {
        let bytes = self.png_bytes()?;
        std::fs::write(path, bytes)
            .map_err(|e| RenderError::Write { path: path.display().to_string(), message: e.to_string() })
    }

    /// Luminance at a pixel, 0..1.
    pub fn luma(&self, x: u32, y: u32) -> f64 {
        let i = (y * self.width + x) as usize * self.color.channels();
        match self.color {
            ColorMode::Gray => f64::from(self.pixels[i]) / 255.0,
            ColorMode::Rgb => {
                let p = &self.pixels[i..i + 3];
                (0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2])) / 255.0
            }
        }
    }
}
