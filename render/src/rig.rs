//! Camera rigs: the presets of the thesis and rigs written in a scenario.

use crate::camera::{Camera, ColorMode, Intrinsics};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The rigs of the thesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Thesis 7.1.3: five 752×480 cameras 47.5° apart, the 5.2.1 camera each
    /// (62.77°×42.74° from its calibration: a 253°×43° joint field of view;
    /// the thesis quotes ~265°, which its 47.5° spacing and ~63° cameras do not add up to).
    #[default]
    Orca,
    /// Thesis 5.2.1: one calibrated 752×480 camera, ~63°×~43°.
    Cam752,
    /// Chapter 4: 1920×1080, 50° horizontal FOV, square pixels.
    Hd1080,
    /// Fig 3.8 and 3.13: 2200×1100, 60° horizontal FOV (FlightGear sets the larger side's FOV).
    Fg2200,
}

/// The 5.2.1 camera's field of view (its calibration matrix gives f ≈ 613 px).
pub const CAM752_FOV_DEG: (f64, f64) = (62.77, 42.74);

impl Preset {
    pub fn cameras(self, color: ColorMode) -> Vec<Camera> {
        let cam = |name: &str, w: u32, h: u32, k: Intrinsics, yaw_deg: f64| Camera {
            name: name.into(),
            width: w,
            height: h,
            intrinsics: k,
            mount_ypr_rad: [yaw_deg.to_radians(), 0.0, 0.0],
            offset_body_m: Vector3::zeros(),
            color,
        };
        let k752 = Intrinsics::from_fov(752, 480, CAM752_FOV_DEG.0.to_radians(), CAM752_FOV_DEG.1.to_radians());
        match self {
            Self::Orca => {
                [("left-95", -95.0), ("left-47", -47.5), ("front", 0.0), ("right-47", 47.5), ("right-95", 95.0)]
                    .iter()
                    .map(|&(n, yaw)| cam(n, 752, 480, k752, yaw))
                    .collect()
            }
            Self::Cam752 => vec![cam("front", 752, 480, k752, 0.0)],
            Self::Hd1080 => vec![cam("front", 1920, 1080, Intrinsics::from_hfov(1920, 1080, 50f64.to_radians()), 0.0)],
            Self::Fg2200 => vec![cam("front", 2200, 1100, Intrinsics::from_hfov(2200, 1100, 60f64.to_radians()), 0.0)],
        }
    }
}

/// One camera written in a scenario: intrinsics directly (`fx`, `fy`, `cx`,
/// `cy`) or from the field of view (`hfov_deg`, optional `vfov_deg`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    pub name: String,
    pub width: u32,
    pub height: u32,
    #[serde(default)]
    pub hfov_deg: Option<f64>,
    #[serde(default)]
    pub vfov_deg: Option<f64>,
    #[serde(default)]
    pub fx: Option<f64>,
    #[serde(default)]
    pub fy: Option<f64>,
    #[serde(default)]
    pub cx: Option<f64>,
    #[serde(default)]
    pub cy: Option<f64>,
    #[serde(default)]
    pub yaw_deg: f64,
    #[serde(default)]
    pub pitch_deg: f64,
    #[serde(default)]
    pub roll_deg: f64,
    #[serde(default)]
    pub offset_body_m: [f64; 3],
}

/// The `[camera]` table of a scenario.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// A preset rig (default `orca`), unless cameras are listed.
    #[serde(default)]
    pub preset: Option<Preset>,
    #[serde(default)]
    pub color: ColorMode,
    #[serde(default, rename = "custom")]
    pub cameras: Vec<CameraConfig>,
}

impl RigConfig {
    /// The cameras; the error names the field.
    pub fn cameras(&self) -> Result<Vec<Camera>, String> {
        if self.cameras.is_empty() {
            return Ok(self.preset.unwrap_or_default().cameras(self.color));
        }
        if self.preset.is_some() {
            return Err("preset: give a preset or custom cameras, not both".into());
        }
        self.cameras
            .iter()
            .enumerate()
            .map(|(i, c)| c.camera(self.color).map_err(|m| format!("custom[{i}].{m}")))
            .collect()
    }
}

impl CameraConfig {
    fn camera(&self, color: ColorMode) -> Result<Camera, String> {
        if self.width == 0 || self.height == 0 || self.width > 8192 || self.height > 8192 {
            return Err(format!("width: {}×{} is outside 1..8192", self.width, self.height));
        }
        let fov = |name: &str, v: f64| {
            if v > 0.0 && v < 179.0 { Ok(v.to_radians()) } else { Err(format!("{name}: {v} is outside 0..179")) }
        };
        let mut k = match (self.hfov_deg, self.fx) {
            (Some(h), None) => {
                let h = fov("hfov_deg", h)?;
                match self.vfov_deg {
                    Some(v) => Intrinsics::from_fov(self.width, self.height, h, fov("vfov_deg", v)?),
                    None => Intrinsics::from_hfov(self.width, self.height, h),
                }
            }
            (None, Some(fx)) => {
                let fy = self.fy.unwrap_or(fx);
                if !(fx > 0.0 && fy > 0.0) {
                    return Err(format!("fx: focal lengths must be positive (fx {fx}, fy {fy})"));
                }
                Intrinsics { fx, fy, cx: (f64::from(self.width) - 1.0) / 2.0, cy: (f64::from(self.height) - 1.0) / 2.0 }
            }
            (Some(_), Some(_)) => return Err("fx: give hfov_deg or fx, not both".into()),
            (None, None) => return Err("hfov_deg: give hfov_deg (and vfov_deg) or fx (and fy)".into()),
        };
        if let Some(cx) = self.cx {
            k.cx = cx;
        }
        if let Some(cy) = self.cy {
            k.cy = cy;
        }
        Ok(Camera {
            name: self.name.clone(),
            width: self.width,
            height: self.height,
            intrinsics: k,
            mount_ypr_rad: [self.yaw_deg.to_radians(), self.pitch_deg.to_radians(), self.roll_deg.to_radians()],
            offset_body_m: Vector3::from(self.offset_body_m),
            color,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orca_rig_spans_the_thesis_field_of_view() {
        let cams = Preset::Orca.cameras(ColorMode::Gray);
        assert_eq!(cams.len(), 5);
        let (h, v) = cams[0].fov_rad();
        let joint = 2.0 * 95.0 + h.to_degrees();
        assert!((joint - 252.77).abs() < 0.01, "{joint}");
        assert!((v.to_degrees() - 42.74).abs() < 1e-9);
    }

    #[test]
    fn custom_cameras_validate_with_field_names() {
        let mut c = CameraConfig {
            name: "a".into(),
            width: 640,
            height: 480,
            hfov_deg: None,
            vfov_deg: None,
            fx: None,
            fy: None,
            cx: None,
            cy: None,
            yaw_deg: 0.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
            offset_body_m: [0.0; 3],
        };
        let rig = RigConfig { preset: None, color: ColorMode::Gray, cameras: vec![c.clone()] };
        assert!(rig.cameras().unwrap_err().starts_with("custom[0].hfov_deg"));
        c.fx = Some(500.0);
        c.fy = Some(520.0);
        let rig = RigConfig { cameras: vec![c], ..rig };
        let cam = &rig.cameras().unwrap()[0];
        assert_eq!(cam.intrinsics.fy, 520.0);
    }
}
