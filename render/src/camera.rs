//! The projective camera of thesis 3.2 / 5.1.2: `P = K [R | t]`, mounted in
//! the body frame.
//!
//! Frames: body (x forward, y right, z down), NED, and the camera frame of
//! the computer-vision convention — x right, y down, z along the optical
//! axis — reached from the body frame by the axis permutation
//! `C_B = [[0,1,0],[0,0,1],[1,0,0]]` of eq 5.17 after the mounting rotation.
//! (Eq 3.6 writes the same permutation for an x-forward camera frame; we keep
//! z as the optical axis so `K` has its usual form.)
//!
//! Pixel coordinates follow OpenCV: the centre of pixel (i, j) is at
//! (u, v) = (i, j), the image spans [-0.5, W-0.5] × [-0.5, H-0.5].

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Square pixels, centred principal point, horizontal field of view.
    pub fn from_hfov(width: u32, height: u32, hfov_rad: f64) -> Self {
        let f = f64::from(width) / 2.0 / (hfov_rad / 2.0).tan();
        Self::centred(width, height, f, f)
    }

    /// Horizontal and vertical fields of view (non-square pixels when they
    /// disagree with the aspect ratio).
    pub fn from_fov(width: u32, height: u32, hfov_rad: f64, vfov_rad: f64) -> Self {
        let fx = f64::from(width) / 2.0 / (hfov_rad / 2.0).tan();
        let fy = f64::from(height) / 2.0 / (vfov_rad / 2.0).tan();
        Self::centred(width, height, fx, fy)
    }

    fn centred(width: u32, height: u32, fx: f64, fy: f64) -> Self {
        Self { fx, fy, cx: (f64::from(width) - 1.0) / 2.0, cy: (f64::from(height) - 1.0) / 2.0 }
    }

    /// `K` of eq 3.3.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }
}

/// Grayscale (the thesis's cameras) or RGB output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ColorMode {
    #[default]
    Gray,
    Rgb,
}

impl ColorMode {
    pub fn channels(self) -> usize {
        match self {
            Self::Gray => 1,
            Self::Rgb => 3,
        }
    }
}

/// One camera of a rig.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub intrinsics: Intrinsics,
    /// Mounting yaw (+ right), pitch (+ up), roll (about the optical axis), rad,
    /// of the camera's forward axis relative to the body x axis.
    pub mount_ypr_rad: [f64; 3],
    /// Optical centre in the body frame, m.
    pub offset_body_m: Vector3<f64>,
    pub color: ColorMode,
}

/// The eq 5.17 permutation: body (x fwd, y right, z down) → camera (x right, y down, z fwd).
pub fn cb_matrix() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0)
}

impl Camera {
    /// Rotation taking body-frame vectors into this camera's frame.
    pub fn cam_from_body(&self) -> Matrix3<f64> {
        let [yaw, pitch, roll] = self.mount_ypr_rad;
        // Mount frame relative to the body: yaw about z, then pitch up about y, roll about x.
        let body_from_mount = Rotation3::from_euler_angles(roll, pitch, yaw);
        cb_matrix() * body_from_mount.matrix().transpose()
    }

    /// The camera's pose for an own-aircraft pose.
    pub fn pose(&self, own: &BodyPose) -> CameraPose {
        let ned_from_body = own.attitude.to_rotation_matrix().into_inner();
        let cam_from_ned = self.cam_from_body() * ned_from_body.transpose();
        CameraPose { position_ned_m: own.position_ned_m + ned_from_body * self.offset_body_m, cam_from_ned }
    }

    /// Projects a camera-frame point; `None` behind the camera.
    pub fn project(&self, p_cam: &Vector3<f64>) -> Option<Vector2<f64>> {
        (p_cam.z > 1e-9).then(|| {
            let k = &self.intrinsics;
            Vector2::new(k.fx * p_cam.x / p_cam.z + k.cx, k.fy * p_cam.y / p_cam.z + k.cy)
        })
    }

    /// The unit ray through image point (u, v), camera frame.
    pub fn ray_cam(&self, u: f64, v: f64) -> Vector3<f64> {
        let k = &self.intrinsics;
        Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0).normalize()
    }

    /// Whether (u, v) lies on the image.
    pub fn contains(&self, p: &Vector2<f64>) -> bool {
        p.x >= -0.5 && p.y >= -0.5 && p.x <= f64::from(self.width) - 0.5 && p.y <= f64::from(self.height) - 0.5
    }

    /// Horizontal and vertical field of view, rad (centred principal point).
    pub fn fov_rad(&self) -> (f64, f64) {
        let k = &self.intrinsics;
        (2.0 * (f64::from(self.width) / 2.0 / k.fx).atan(), 2.0 * (f64::from(self.height) / 2.0 / k.fy).atan())
    }
}

/// The own aircraft's pose: body origin in NED and body→NED attitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    pub position_ned_m: Vector3<f64>,
    pub attitude: UnitQuaternion<f64>,
}

impl BodyPose {
    /// From roll, pitch, yaw (ZYX Euler angles), rad.
    pub fn from_euler(position_ned_m: Vector3<f64>, euler_rad: [f64; 3]) -> Self {
        Self { position_ned_m, attitude: UnitQuaternion::from_euler_angles(euler_rad[0], euler_rad[1], euler_rad[2]) }
    }
}

/// A camera's extrinsics: `x_cam = cam_from_ned · (x_ned − position_ned_m)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    pub position_ned_m: Vector3<f64>,
    pub cam_from_ned: Matrix3<f64>,
}

impl CameraPose {
    pub fn to_cam(&self, p_ned: &Vector3<f64>) -> Vector3<f64> {
        self.cam_from_ned * (p_ned - self.position_ned_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(yaw_deg: f64) -> Camera {
        Camera {
            name: "t".into(),
            width: 752,
            height: 480,
            intrinsics: Intrinsics::from_hfov(752, 480, 60f64.to_radians()),
            mount_ypr_rad: [yaw_deg.to_radians(), 0.0, 0.0],
            offset_body_m: Vector3::zeros(),
            color: ColorMode::Gray,
        }
    }

    #[test]
    fn forward_point_projects_to_the_principal_point() {
        let c = cam(0.0);
        let pose = c.pose(&BodyPose::from_euler(Vector3::zeros(), [0.0, 0.0, 0.0]));
        let p = c.project(&pose.to_cam(&Vector3::new(100.0, 0.0, 0.0))).unwrap();
        assert!((p.x - 375.5).abs() < 1e-9 && (p.y - 239.5).abs() < 1e-9);
        // Right of the nose is +u, below is +v.
        let r = c.project(&pose.to_cam(&Vector3::new(100.0, 10.0, 5.0))).unwrap();
        assert!(r.x > 375.5 && r.y > 239.5);
    }

    #[test]
    fn yawed_mount_and_yawed_aircraft_compose() {
        // A camera mounted 90° right on an aircraft heading north looks east.
        let c = cam(90.0);
        let pose = c.pose(&BodyPose::from_euler(Vector3::zeros(), [0.0, 0.0, 0.0]));
        let p = c.project(&pose.to_cam(&Vector3::new(0.0, 100.0, 0.0))).unwrap();
        assert!((p.x - 375.5).abs() < 1e-9);
        // The same camera forward on an aircraft heading east.
        let c0 = cam(0.0);
        let pose = c0.pose(&BodyPose::from_euler(Vector3::zeros(), [0.0, 0.0, 90f64.to_radians()]));
        let q = c0.project(&pose.to_cam(&Vector3::new(0.0, 100.0, 0.0))).unwrap();
        assert!((q.x - 375.5).abs() < 1e-9);
        // Rolling right moves a point straight ahead-right upward in the image... and a point above
        // the horizon appears at negative v.
        let up = c0.project(&pose.to_cam(&Vector3::new(0.0, 100.0, -10.0))).unwrap();
        assert!(up.y < 239.5);
    }

    #[test]
    fn fov_roundtrips() {
        let c = cam(0.0);
        assert!((c.fov_rad().0 - 60f64.to_radians()).abs() < 1e-12);
        let k = Intrinsics::from_fov(752, 480, 62.77f64.to_radians(), 42.74f64.to_radians());
        assert!(k.fx != k.fy);
    }
}
