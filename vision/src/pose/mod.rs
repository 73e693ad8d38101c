//! The camera's rotation between two frames from point correspondences
//! (thesis chapter 5): the homography by the inhomogeneous DLT (5.1.4), the
//! normalised eight-point (5.1.5), the five-point for calibrated cameras
//! (5.1.6) in a RANSAC loop, MLESAC (5.1.7), the essential matrix's four
//! (R, t) and chirality (5.1.8), and the aircraft attitude change (5.1.9).
//!
//! Convention everywhere: a point seen at `x1` (camera frame of the first
//! image) is seen at `x2 = R·x1 + t` in the second, so `R` rotates first-frame
//! coordinates into the second frame's; `t` is known up to scale only.

pub mod attitude;
pub mod bound;
pub mod essential;
pub mod five_point;
pub mod fundamental;
pub mod homography;
mod rng;
pub mod robust;
pub mod scene;

use crate::measure::PinholeCamera;
use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

pub use attitude::{attitude_change_body, camera_from_body, dcm_from_euler_rad, euler_321_rad, wrap_angle_rad};
pub use robust::RobustConfig;

/// One point seen in both frames, pixel coordinates (OpenCV convention).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Correspondence {
    pub first_px: [f64; 2],
    pub second_px: [f64; 2],
}

/// The four estimators the thesis compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// Inhomogeneous DLT homography, rotation by SVD; ignores translation.
    Homography,
    /// Normalised eight-point F, E = KᵀFK, chirality.
    EightPoint,
    /// Stewénius's five-point E in a RANSAC loop, refit on the inliers, chirality.
    FivePoint,
    /// MLESAC (Torr & Zisserman) over eight-point samples, refit on the inliers.
    Mlesac,
}

impl Algorithm {
    pub const ALL: [Algorithm; 4] =
        [Algorithm::Homography, Algorithm::EightPoint, Algorithm::FivePoint, Algorithm::Mlesac];

    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Homography => "homography",
            Algorithm::EightPoint => "eight_point",
            Algorithm::FivePoint => "five_point",
            Algorithm::Mlesac => "mlesac",
        }
    }

    /// Fewest correspondences the method needs.
    pub fn min_points(self) -> usize {
        match self {
            Algorithm::Homography => 4,
            Algorithm::EightPoint | Algorithm::Mlesac => 8,
            Algorithm::FivePoint => 5,
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == s)
    }
}

/// How much to trust an estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quality {
    /// Correspondences given.
    pub points: usize,
    /// Correspondences the final model was fitted on (all for the direct methods).
    pub inliers: usize,
    /// RMS residual of the fitted model over those, px: transfer error for the
    /// homography, Sampson distance for F and E.
    pub rms_residual_px: f64,
    /// Hypotheses tried by a robust loop (1 for the direct methods).
    pub iterations: u32,
    /// The geometry barely constrains the model (nearly planar scene or
    /// nearly pure rotation for F and E, nearly collinear points for H):
    /// the estimate exists but may be far off.
    pub weak_geometry: bool,
}

/// A camera rotation between two frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationEstimate {
    pub algorithm: Algorithm,
    /// `x2 = R·x1 + t`, camera frames.
    pub rotation_cam: Rotation3<f64>,
    /// Unit direction of `t` (second camera frame), for the epipolar methods.
    pub translation_dir_cam: Option<Vector3<f64>>,
    pub quality: Quality,
}

/// Why no rotation came out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    #[error("{algorithm}: {got} correspondences, at least {needed} needed")]
    TooFewPoints { algorithm: &'static str, needed: usize, got: usize },
    #[error("{algorithm}: degenerate configuration: {why}")]
    Degenerate { algorithm: &'static str, why: &'static str },
    #[error("{algorithm}: no solution satisfies the constraints ({why})")]
    NoSolution { algorithm: &'static str, why: &'static str },
    #[error("{algorithm}: a correspondence is not finite")]
    NonFinite { algorithm: &'static str },
}

/// Estimates the camera rotation between two frames with `algorithm`.
pub fn estimate_rotation(
    algorithm: Algorithm,
    cam: &PinholeCamera,
    points: &[Correspondence],
    robust: &RobustConfig,
) -> Result<RotationEstimate, PoseError> {
    let name = algorithm.name();
    if points.len() < algorithm.min_points() {
        return Err(PoseError::TooFewPoints { algorithm: name, needed: algorithm.min_points(), got: points.len() });
    }
    if points.iter().any(|c| !(c.first_px.iter().chain(&c.second_px).all(|v| v.is_finite()))) {
        return Err(PoseError::NonFinite { algorithm: name });
    }
    match algorithm {
        Algorithm::Homography => homography::rotation_from_homography(cam, points),
        Algorithm::EightPoint => {
            let (p1, p2) = pixels(points);
            let fit = fundamental::eight_point(&p1, &p2)?;
            let e = essential::from_fundamental(&fit.f, cam);
            let quality = Quality {
                points: points.len(),
                inliers: points.len(),
                rms_residual_px: fundamental::rms_sampson_px(&fit.f, &p1, &p2),
                iterations: 1,
                weak_geometry: fit.weak_geometry,
            };
            essential::finish(algorithm, &e, cam, points, quality)
        }
        Algorithm::FivePoint => robust::five_point_ransac(cam, points, robust),
        Algorithm::Mlesac => robust::mlesac(cam, points, robust),
    }
}

/// The pixel coordinates of both frames as vectors.
pub(crate) fn pixels(points: &[Correspondence]) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
    points.iter().map(|c| (Vector2::from(c.first_px), Vector2::from(c.second_px))).unzip()
}

/// Normalised image coordinates `K⁻¹·[u v 1]ᵀ` of both frames.
pub(crate) fn normalised(cam: &PinholeCamera, points: &[Correspondence]) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let n = |p: [f64; 2]| Vector3::new((p[0] - cam.cx) / cam.fx, (p[1] - cam.cy) / cam.fy, 1.0);
    points.iter().map(|c| (n(c.first_px), n(c.second_px))).unzip()
}

/// The calibration matrix K.
pub fn calibration(cam: &PinholeCamera) -> Matrix3<f64> {
    Matrix3::new(cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0)
}

/// Hartley's isotropic normalisation: the similarity moving the points'
/// centroid to the origin and their mean distance to √2.
pub(crate) fn hartley(points: &[Vector2<f64>]) -> Matrix3<f64> {
    let n = points.len().max(1) as f64;
    let c = points.iter().fold(Vector2::zeros(), |a, p| a + p) / n;
    let mean_dist = points.iter().map(|p| (p - c).norm()).sum::<f64>() / n;
    let s = if mean_dist > 0.0 { std::f64::consts::SQRT_2 / mean_dist } else { 1.0 };
    Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
}

/// The angle of a rotation, rad, accurate down to tiny angles (atan2 of the
/// skew part against the trace, not acos of the trace).
pub fn rotation_angle_rad(r: &Rotation3<f64>) -> f64 {
    let m = r.matrix();
    let s = Vector3::new(m[(2, 1)] - m[(1, 2)], m[(0, 2)] - m[(2, 0)], m[(1, 0)] - m[(0, 1)]).norm() / 2.0;
    let c = (m.trace() - 1.0) / 2.0;
    s.atan2(c)
}

/// The rotation nearest to `m` (Frobenius), by SVD.
pub(crate) fn nearest_rotation(m: &Matrix3<f64>) -> Option<Rotation3<f64>> {
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let svd = m.try_svd(true, true, f64::EPSILON, 1000)?;
    let (u, v_t) = (svd.u?, svd.v_t?);
    let d = (u * v_t).determinant().signum();
    let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
    r.iter().all(|v| v.is_finite()).then(|| Rotation3::from_matrix_unchecked(r))
}

#[cfg(test)]
pub(crate) mod synthetic {
    //! Exact two-view geometry for the tests.
    use super::*;

    /// A deterministic scene: points 20–80 m ahead of the first camera, the
    /// second camera rotated by `euler_rad` and moved by `baseline_m`
    /// (first-camera frame).
    pub fn two_view(
        n: usize,
        euler_rad: [f64; 3],
        baseline_m: Vector3<f64>,
        planar: bool,
    ) -> (PinholeCamera, Vec<Correspondence>, Rotation3<f64>, Vector3<f64>) {
        let cam = PinholeCamera { width: 752, height: 480, fx: 616.0, fy: 613.0, cx: 376.0, cy: 240.0 };
        let r = Rotation3::from_euler_angles(euler_rad[0], euler_rad[1], euler_rad[2]);
        // x2 = R (x1 − c2) with c2 the second centre in frame 1: t = −R c2.
        let t = -(r * baseline_m);
        let mut rng = rng::SplitMix64::new(7);
        let mut out = Vec::new();
        while out.len() < n {
            let z = if planar { 50.0 } else { 20.0 + 60.0 * rng.next_f64() };
            let x1 = Vector3::new((rng.next_f64() - 0.5) * z * 1.1, (rng.next_f64() - 0.5) * z * 0.7, z);
            let x2 = r * x1 + t;
            let (Some(p1), Some(p2)) = (cam.project(&x1), cam.project(&x2)) else { continue };
            let inside = |p: [f64; 2]| p[0] >= 0.0 && p[0] < 752.0 && p[1] >= 0.0 && p[1] < 480.0;
            if inside(p1) && inside(p2) {
                out.push(Correspondence { first_px: p1, second_px: p2 });
            }
        }
        (cam, out, r, t)
    }

    /// Angle of the rotation between two rotations, degrees.
    pub fn angle_deg(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
        rotation_angle_rad(&(a.inverse() * b)).to_degrees()
    }
}
