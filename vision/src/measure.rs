//! Measurements per detection (thesis 3.3): the direction unit vector u(t)
//! in the camera frame and in NED, the subtended angle φ(t) (eq 3.8 / 4.1),
//! and α in the levelled camera frame (chapter 4).

use crate::alpha::{Unobservable, relative_direction_angle};
use crate::segment::Detection;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics, OpenCV conventions (pixel centres at integers; camera
/// frame x right, y down, z along the optical axis).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PinholeCamera {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl PinholeCamera {
    /// Square pixels, centred principal point, horizontal field of view.
    pub fn from_hfov(width: u32, height: u32, hfov_rad: f64) -> Self {
        let fx = f64::from(width) / 2.0 / (hfov_rad / 2.0).tan();
        Self { width, height, fx, fy: fx, cx: f64::from(width) / 2.0 - 0.5, cy: f64::from(height) / 2.0 - 0.5 }
    }

    /// The unit ray through pixel (u, v), camera frame.
    pub fn ray_cam(&self, p: [f64; 2]) -> Vector3<f64> {
        Vector3::new((p[0] - self.cx) / self.fx, (p[1] - self.cy) / self.fy, 1.0).normalize()
    }

    /// Projects a camera-frame direction; `None` behind the camera.
    pub fn project(&self, d: &Vector3<f64>) -> Option<[f64; 2]> {
        (d.z > 1e-9).then(|| [self.fx * d.x / d.z + self.cx, self.fy * d.y / d.z + self.cy])
    }
}

/// What one detection measures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Measurement {
    /// Direction of the intruder's centroid, camera frame (unit).
    pub u_cam: [f64; 3],
    /// The same in NED through the pipeline's attitude; `None` without one.
    pub u_ned: Option<[f64; 3]>,
    /// Angle between the rays through the two wingtips' outer edges, rad.
    pub subtended_angle_rad: f64,
    /// Relative direction angle, rad; `None` when unobservable.
    pub alpha_rad: Option<f64>,
    /// Why α is missing.
    pub alpha_unobservable: Option<Unobservable>,
}

/// The levelled frame of a camera (x its boresight's horizontal direction,
/// y right, z down) from its NED attitude; `None` for a camera looking
/// straight up or down. Without an attitude the camera is taken as level.
pub fn level_from_cam(ned_from_cam: Option<&Matrix3<f64>>) -> Option<Matrix3<f64>> {
    // Camera (x right, y down, z fwd) → level (x fwd, y right, z down) for a level camera.
    let perm = Matrix3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    let Some(r) = ned_from_cam else { return Some(perm) };
    let axis = r * Vector3::z();
    let horizontal = axis.x.hypot(axis.y);
    if horizontal < 1e-6 {
        return None;
    }
    let (s, c) = (axis.y / horizontal, axis.x / horizontal);
    let level_from_ned = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
    Some(level_from_ned * r)
}

/// α needs a wing that stands out: a silhouette thicker across the wingtip
/// chord than this share of its span is not trusted to show one (a C172
/// seen broadside: ~0.25 with the fin; the ±80° views of chapter 4's sweep
/// and its +40° view, where the tail is taken for a tip: 0.6 and more).
pub const MAX_THICKNESS_OVER_SPAN: f64 = 0.45;

/// Measures one detection. `min_height_px`: the smallest wingtip offset from
/// the camera's horizontal plane (image px) at which α is computed.
pub fn measure(
    det: &Detection,
    cam: &PinholeCamera,
    ned_from_cam: Option<&Matrix3<f64>>,
    min_height_px: f64,
) -> Measurement {
    let u = cam.ray_cam(det.centroid_px);
    let [a, b] = det.wingtips_px;
    let (ra, rb) = (cam.ray_cam(a), cam.ray_cam(b));
    let phi = ra.dot(&rb).clamp(-1.0, 1.0).acos();
    let mut alpha = Err(Unobservable::NoWing);
    if det.thickness_px > MAX_THICKNESS_OVER_SPAN * det.span_px {
        alpha = Err(Unobservable::WingNotDistinct);
    } else if let Some(l) = level_from_cam(ned_from_cam) {
        let (la, lb) = (l * ra, l * rb);
        if la.x > 1e-6 && lb.x > 1e-6 {
            let plane = |d: Vector3<f64>| [d.y / d.x, d.z / d.x];
            alpha = relative_direction_angle(plane(la), plane(lb), min_height_px / cam.fy);
        }
    }
    Measurement {
        u_cam: u.into(),
        u_ned: ned_from_cam.map(|r| (r * u).into()),
        subtended_angle_rad: phi,
        alpha_rad: alpha.ok(),
        alpha_unobservable: alpha.err(),
    }
}
