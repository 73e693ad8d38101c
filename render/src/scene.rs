//! What the cameras see besides the intruders: sun, sky, haze, cloud layer,
//! terrain. All procedural and seeded.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub use saa_types::geodesy::EARTH_RADIUS_M;

/// Cloud contrast levels of thesis 3.5: the detector is designed for clear
/// sky and low or medium cloud contrast; high contrast (sunrise, sunset,
/// storms) is where it is expected to fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CloudContrast {
    Clear,
    #[default]
    Low,
    Medium,
    High,
}

impl CloudContrast {
    /// (peak opacity, lit luminance, shadowed luminance) relative to white.
    pub fn shading(self) -> (f32, f32, f32) {
        match self {
            Self::Clear => (0.0, 1.0, 1.0),
            Self::Low => (0.30, 0.78, 0.72),
            Self::Medium => (0.85, 0.97, 0.62),
            Self::High => (1.0, 1.0, 0.20),
        }
    }
}

fn default_coverage() -> f64 {
    0.4
}
fn default_cloud_base() -> f64 {
    1800.0
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CloudConfig {
    #[serde(default)]
    pub contrast: CloudContrast,
    /// Fraction of the layer covered, 0..1.
    #[serde(default = "default_coverage")]
    pub coverage: f64,
    /// Height of the layer above the ground, m.
    #[serde(default = "default_cloud_base")]
    pub base_agl_m: f64,
}

impl Default for CloudConfig {
    fn default() -> Self {
        Self { contrast: CloudContrast::default(), coverage: default_coverage(), base_agl_m: default_cloud_base() }
    }
}

fn default_sun_az() -> f64 {
    135.0
}
fn default_sun_el() -> f64 {
    45.0
}
fn default_visibility() -> f64 {
    40_000.0
}
fn default_texel() -> f64 {
    1.0
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneConfig {
    /// Seed of the terrain and cloud textures; default: the scenario's seed.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Sun azimuth, degrees true, and elevation above the horizon, degrees.
    #[serde(default = "default_sun_az")]
    pub sun_azimuth_deg: f64,
    #[serde(default = "default_sun_el")]
    pub sun_elevation_deg: f64,
    /// Meteorological visibility (Koschmieder: 2 % contrast left), m.
    #[serde(default = "default_visibility")]
    pub visibility_m: f64,
    /// Ground height above the WGS-84 ellipsoid, m.
    #[serde(default)]
    pub ground_alt_m: f64,
    /// Terrain texture resolution, m per texel (the texture tiles every 2048 texels).
    #[serde(default = "default_texel")]
    pub terrain_texel_m: f64,
    #[serde(default)]
    pub clouds: CloudConfig,
}

impl Default for SceneConfig {
    fn default() -> Self {
        Self {
            seed: None,
            sun_azimuth_deg: default_sun_az(),
            sun_elevation_deg: default_sun_el(),
            visibility_m: default_visibility(),
            ground_alt_m: 0.0,
            terrain_texel_m: default_texel(),
            clouds: CloudConfig::default(),
        }
    }
}

impl SceneConfig {
    /// Checks the values; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let c = &self.clouds;
        if !(0.0..=1.0).contains(&c.coverage) {
            return Err(format!("clouds.coverage: {} is outside 0..1", c.coverage));
        }
        if c.base_agl_m.is_nan() || c.base_agl_m <= 0.0 {
            return Err(format!("clouds.base_agl_m: {} must be positive", c.base_agl_m));
        }
        if !(-10.0..=90.0).contains(&self.sun_elevation_deg) {
            return Err(format!("sun_elevation_deg: {} is outside -10..90", self.sun_elevation_deg));
        }
        if self.visibility_m.is_nan() || self.visibility_m < 100.0 {
            return Err(format!("visibility_m: {} must be at least 100", self.visibility_m));
        }
        if !(self.terrain_texel_m > 0.01 && self.terrain_texel_m <= 100.0) {
            return Err(format!("terrain_texel_m: {} is outside 0.01..100", self.terrain_texel_m));
        }
        Ok(())
    }

    /// Unit vector toward the sun, NED.
    pub fn sun_ned(&self) -> Vector3<f64> {
        let (az, el) = (self.sun_azimuth_deg.to_radians(), self.sun_elevation_deg.to_radians());
        Vector3::new(az.cos() * el.cos(), az.sin() * el.cos(), -el.sin())
    }

    /// Haze extinction coefficient, 1/m.
    pub fn extinction_per_m(&self) -> f64 {
        3.912 / self.visibility_m
    }

    /// Sky colours (zenith, horizon, sun) for the sun's elevation: a low sun
    /// reddens the horizon and darkens the zenith.
    pub fn sky_colors(&self) -> ([f32; 3], [f32; 3], [f32; 3]) {
        let k = (self.sun_elevation_deg.max(0.0) / 30.0).min(1.0) as f32;
        let mix =
            |a: [f32; 3], b: [f32; 3]| [a[0] + (b[0] - a[0]) * k, a[1] + (b[1] - a[1]) * k, a[2] + (b[2] - a[2]) * k];
        let zenith = mix([0.16, 0.22, 0.42], [0.26, 0.45, 0.82]);
        let horizon = mix([0.92, 0.66, 0.45], [0.74, 0.80, 0.90]);
        let sun = mix([1.0, 0.62, 0.32], [1.0, 0.96, 0.88]);
        (zenith, horizon, sun)
    }
}
