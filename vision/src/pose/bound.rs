//! The Cramér–Rao bound on the rotation between two views, from the
//! correspondences a pair really has: no unbiased estimator of the rotation
//! from those image points, with independent pixel noise of σ on each
//! coordinate, has a smaller variance.
//!
//! The model is the two-view bundle adjustment: each point is its pixel in
//! view 1 and its inverse depth there (3 unknowns), and the second view
//! sees it through the rotation (3 unknowns) and the translation direction
//! (2 unknowns: the scale is not observable from images). Both views'
//! pixels are measured. The Fisher information of the rotation is the
//! Schur complement of the points and the translation direction (the
//! nuisance parameters: an estimator does not know them either), and the
//! bound is its inverse, mapped to the roll, pitch and yaw of the body
//! attitude change (3-2-1, as the estimators' errors are scored).
//!
//! A vanishing baseline leaves the depths and the translation direction
//! unobservable; they then decouple from the rotation, and a prior far
//! weaker than any data (information 10⁻⁶ on each inverse depth, m⁻¹, and
//! on each translation-direction angle, rad) keeps the information matrix
//! invertible without moving the bound (a prior of ±1 rad on the direction
//! moved it by up to 15 % at a 2 m baseline: the yaw–sideways-translation
//! ambiguity of a narrow view leaves little information on the direction).

use crate::measure::PinholeCamera;
use crate::pose::attitude::{attitude_change_body, euler_321_rad, wrap_angle_rad};
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

/// The bound on one pair's body attitude change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationBound {
    /// Standard deviations of roll, pitch, yaw, rad.
    pub sd_rad: [f64; 3],
}

impl RotationBound {
    /// The least mean absolute error, rad: σ·√(2/π) (for a Gaussian error at the bound).
    pub fn mean_abs_rad(&self) -> [f64; 3] {
        self.sd_rad.map(|s| s * (2.0 / std::f64::consts::PI).sqrt())
    }
}

/// What the pair is: the truth the bound is evaluated at.
#[derive(Debug, Clone, Copy)]
pub struct TwoViews<'a> {
    pub cam: &'a PinholeCamera,
    /// The points in camera-1 coordinates (only those both views see).
    pub points_cam1_m: &'a [Vector3<f64>],
    /// `x₂ = R·x₁ + t` in camera coordinates.
    pub rotation_cam: Rotation3<f64>,
    pub translation_cam_m: Vector3<f64>,
    pub cam_from_body: Rotation3<f64>,
}

/// Pose parameters: rotation perturbation (3), translation direction (2).
type Pose = SVector<f64, 5>;
/// Per point: pixel in view 1 (2), inverse depth (1).
type Point = SVector<f64, 3>;

const PRIOR_INFO_INVERSE_DEPTH: f64 = 1e-6; // m²
const PRIOR_INFO_DIRECTION: f64 = 1e-6; // rad⁻²

/// The bound for pixel noise of `sigma_px` per coordinate; None with fewer
/// than 5 points or no noise (then nothing bounds the error above zero).
pub fn rotation_bound(views: &TwoViews<'_>, sigma_px: f64) -> Option<RotationBound> {
    if views.points_cam1_m.len() < 5 || sigma_px <= 0.0 || !sigma_px.is_finite() {
        return None;
    }
    let model = Model::new(views);
    // Information of (pose, points) = Jᵀ J / σ²; the points' blocks are 3×3 and
    // independent, so their Schur complement is a sum over points.
    let mut pose_info = SMatrix::<f64, 5, 5>::zeros();
    pose_info[(3, 3)] = PRIOR_INFO_DIRECTION * sigma_px * sigma_px;
    pose_info[(4, 4)] = PRIOR_INFO_DIRECTION * sigma_px * sigma_px;
    for p in views.points_cam1_m {
        let (j_pose, j_point) = model.jacobians(p)?;
        let a = j_pose.transpose() * j_pose;
        let b = j_pose.transpose() * j_point;
        let mut c = j_point.transpose() * j_point;
        c[(2, 2)] += PRIOR_INFO_INVERSE_DEPTH * sigma_px * sigma_px;
        pose_info += a - b * c.try_inverse()? * b.transpose();
    }
    let pose_info = pose_info / (sigma_px * sigma_px);
    let rot_info: Matrix3<f64> = {
        // Schur complement of the translation direction.
        let arr = pose_info.fixed_view::<3, 3>(0, 0).into_owned();
        let art = pose_info.fixed_view::<3, 2>(0, 3).into_owned();
        let att = pose_info.fixed_view::<2, 2>(3, 3).into_owned();
        arr - art * att.try_inverse()? * art.transpose()
    };
    let cov_rot = rot_info.try_inverse()?;
    let g = model.euler_jacobian();
    let cov_euler = g * cov_rot * g.transpose();
    let sd = [0, 1, 2].map(|i| cov_euler[(i, i)].max(0.0).sqrt());
    sd.iter().all(|s| s.is_finite()).then_some(RotationBound { sd_rad: sd })
}

struct Model<'a> {
    views: &'a TwoViews<'a>,
    /// Two unit vectors orthogonal to the translation (its direction's tangent plane).
    tangent: [Vector3<f64>; 2],
    baseline_m: f64,
}

/// Step of the numerical derivatives (the model is smooth; central differences).
const H: f64 = 1e-6;

impl<'a> Model<'a> {
    fn new(views: &'a TwoViews<'a>) -> Self {
        let t = views.translation_cam_m;
        let baseline_m = t.norm();
        let dir = if baseline_m > 1e-12 { t / baseline_m } else { Vector3::z() };
        let helper = if dir.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let e1 = dir.cross(&helper).normalize();
        let e2 = dir.cross(&e1);
        Self { views, tangent: [e1, e2], baseline_m }
    }

    /// The four pixel coordinates (view 1, view 2) at a pose and point parameter.
    fn observe(&self, pose: &Pose, point: &Point) -> Option<[f64; 4]> {
        let v = self.views;
        let cam = v.cam;
        let ray = Vector3::new((point[0] - cam.cx) / cam.fx, (point[1] - cam.cy) / cam.fy, 1.0);
        let x1 = ray / point[2];
        let r = Rotation3::new(Vector3::new(pose[0], pose[1], pose[2])) * v.rotation_cam;
        let t0 = if self.baseline_m > 1e-12 { v.translation_cam_m / self.baseline_m } else { Vector3::z() };
        let t = (t0 + self.tangent[0] * pose[3] + self.tangent[1] * pose[4]).normalize() * self.baseline_m;
        let q = cam.project(&(r * x1 + t))?;
        Some([point[0], point[1], q[0], q[1]])
    }

    /// ∂(pixels)/∂(pose) and ∂(pixels)/∂(point) at the truth.
    fn jacobians(&self, p_cam1_m: &Vector3<f64>) -> Option<(SMatrix<f64, 4, 5>, SMatrix<f64, 4, 3>)> {
        let px = self.views.cam.project(p_cam1_m)?;
        let point = Point::new(px[0], px[1], 1.0 / p_cam1_m.z);
        let pose = Pose::zeros();
        let mut j_pose = SMatrix::<f64, 4, 5>::zeros();
        for k in 0..5 {
            let step = Pose::from_fn(|i, _| if i == k { H } else { 0.0 });
            let (a, b) = (self.observe(&(pose + step), &point)?, self.observe(&(pose - step), &point)?);
            for r in 0..4 {
                j_pose[(r, k)] = (a[r] - b[r]) / (2.0 * H);
            }
        }
        let mut j_point = SMatrix::<f64, 4, 3>::zeros();
        for k in 0..3 {
            // Relative steps: pixels and inverse depth differ by orders of magnitude.
            let h = H * point[k].abs().max(1e-3);
            let step = Point::from_fn(|i, _| if i == k { h } else { 0.0 });
            let (a, b) = (self.observe(&pose, &(point + step))?, self.observe(&pose, &(point - step))?);
            for r in 0..4 {
                j_point[(r, k)] = (a[r] - b[r]) / (2.0 * h);
            }
        }
        Some((j_pose, j_point))
    }

    /// ∂(roll, pitch, yaw of the body attitude change)/∂(rotation perturbation).
    fn euler_jacobian(&self) -> Matrix3<f64> {
        let v = self.views;
        let euler = |w: Vector3<f64>| {
            let r = Rotation3::new(w) * v.rotation_cam;
            euler_321_rad(&attitude_change_body(&r, &v.cam_from_body))
        };
        let mut g = Matrix3::zeros();
        for k in 0..3 {
            let step = Vector3::from_fn(|i, _| if i == k { H } else { 0.0 });
            let (a, b) = (euler(step), euler(-step));
            for r in 0..3 {
                g[(r, k)] = wrap_angle_rad(a[r] - b[r]) / (2.0 * H);
            }
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::attitude::camera_from_body;

    fn cam() -> PinholeCamera {
        PinholeCamera::from_hfov(752, 480, 60f64.to_radians())
    }

    /// Points spread over the view, 300–800 m away.
    fn points(n: usize) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|k| {
                let (a, b) = ((k as f64 * 0.618_034).fract() - 0.5, (k as f64 * 0.414_214).fract() - 0.5);
                let z = 300.0 + 500.0 * (k as f64 * 0.732_051).fract();
                Vector3::new(a * 1.0 * z, b * 0.6 * z, z)
            })
            .collect()
    }

    fn views<'a>(cam: &'a PinholeCamera, pts: &'a [Vector3<f64>], t: Vector3<f64>) -> TwoViews<'a> {
        TwoViews {
            cam,
            points_cam1_m: pts,
            rotation_cam: Rotation3::from_euler_angles(0.01, -0.02, 0.005),
            translation_cam_m: t,
            cam_from_body: camera_from_body(),
        }
    }

    #[test]
    fn without_a_baseline_the_bound_is_that_of_rotating_known_rays() {
        // t = 0: the second view is x₂ = π(R·x₁); with the first view's pixels
        // as the only nuisance, the rotation's information can be written down
        // directly: each point's 2×3 ∂x₂/∂ω with the first pixel's noise
        // carried through (a 2×2 covariance σ²(I + M Mᵀ), M = ∂x₂/∂x₁).
        let (c, pts) = (cam(), points(40));
        let v = views(&c, &pts, Vector3::zeros());
        let sigma = 0.5;
        let bound = rotation_bound(&v, sigma).unwrap();
        let mut info = Matrix3::zeros();
        let r0 = v.rotation_cam;
        let proj = |r: &Rotation3<f64>, px: [f64; 2]| c.project(&(r * c.ray_cam(px))).unwrap();
        for p in &pts {
            let px = c.project(p).unwrap();
            let mut jw = nalgebra::Matrix2x3::zeros();
            for k in 0..3 {
                let s = Vector3::from_fn(|i, _| if i == k { 1e-6 } else { 0.0 });
                let (a, b) = (proj(&(Rotation3::new(s) * r0), px), proj(&(Rotation3::new(-s) * r0), px));
                jw[(0, k)] = (a[0] - b[0]) / 2e-6;
                jw[(1, k)] = (a[1] - b[1]) / 2e-6;
            }
            let mut m = nalgebra::Matrix2::zeros();
            for k in 0..2 {
                let mut hi = px;
                let mut lo = px;
                hi[k] += 1e-4;
                lo[k] -= 1e-4;
                let (a, b) = (proj(&r0, hi), proj(&r0, lo));
                m[(0, k)] = (a[0] - b[0]) / 2e-4;
                m[(1, k)] = (a[1] - b[1]) / 2e-4;
            }
            let cov = (nalgebra::Matrix2::identity() + m * m.transpose()) * sigma * sigma;
            info += jw.transpose() * cov.try_inverse().unwrap() * jw;
        }
        let g = Model::new(&v).euler_jacobian();
        let cov = g * info.try_inverse().unwrap() * g.transpose();
        for i in 0..3 {
            let direct = cov[(i, i)].sqrt();
            assert!((bound.sd_rad[i] / direct - 1.0).abs() < 1e-3, "{i}: {} vs {direct}", bound.sd_rad[i]);
        }
    }

    #[test]
    fn the_bound_scales_with_the_noise_and_falls_with_more_points() {
        let c = cam();
        let t = Vector3::new(0.3, 0.1, 2.0);
        let (few, many) = (points(20), points(320));
        let b20 = rotation_bound(&views(&c, &few, t), 0.5).unwrap();
        let b20x2 = rotation_bound(&views(&c, &few, t), 1.0).unwrap();
        let b320 = rotation_bound(&views(&c, &many, t), 0.5).unwrap();
        for i in 0..3 {
            // Linear in σ (the priors are far weaker than the data).
            assert!((b20x2.sd_rad[i] / b20.sd_rad[i] - 2.0).abs() < 1e-4, "{i}: {b20x2:?} {b20:?}");
            // 16× the points: about a quarter of the spread (√16), not exactly (other points).
            let ratio = b320.sd_rad[i] / b20.sd_rad[i];
            assert!((0.15..0.4).contains(&ratio), "{i}: {ratio}");
        }
        assert!(rotation_bound(&views(&c, &few[..4], t), 0.5).is_none());
        assert!(rotation_bound(&views(&c, &few, t), 0.0).is_none());
    }
}
