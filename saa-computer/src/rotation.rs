//! The camera as an attitude sensor (thesis 5, 7.3), the SAA computer's
//! side: on one camera's frames, Harris corners on the ground below the
//! (estimated) horizon, KLT matches into the next frame, the configured
//! estimator's rotation, turned into the aircraft's attitude change Δ for the
//! attitude EKF. It sees the frames and its own estimate, never the truth.

use crate::camera::CameraModel;
use nalgebra::{Matrix3, Rotation3, Vector3};
use saa_types::config::FieldError;
use serde::{Deserialize, Serialize};
use vision::features::{FeatureConfig, Pyramid, harris_corners, track};
use vision::pose::{Algorithm, Correspondence, RobustConfig, attitude_change_body, estimate_rotation, euler_321_rad};
use vision::{GrayImage, PinholeCamera};

/// Five-point by default: its increments are unbiased, so the attitude EKF can
/// take them as measurements. The homography's (the thesis's choice where
/// computing is scarce) carry a translation-induced pitch bias — about 0.09°
/// per 0.1 s pair in forward flight over rendered ground — that the EKF would
/// read as a 0.9°/s gyro bias; it costs ~0.5 ms more per pair, against ~15 ms
/// for the features.
fn default_algorithm() -> Algorithm {
    Algorithm::FivePoint
}

/// `[vision.rotation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RotationConfig {
    pub enabled: bool,
    /// `homography` (default: the cheapest, thesis 5.4), `eight_point`, `five_point`, `mlesac`.
    #[serde(default = "default_algorithm")]
    pub algorithm: Algorithm,
    /// The camera whose frames are used [default: the one looking most nearly forward].
    pub camera: Option<String>,
    /// Corners only this far below the (estimated) horizon, deg.
    pub horizon_margin_deg: f64,
    pub features: FeatureConfig,
    pub robust: RobustConfig,
    /// Also run the other three estimators on the same matches and score
    /// them all (the rendered-frame comparison; costs their time).
    pub compare_all: bool,
}

impl Default for RotationConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            algorithm: default_algorithm(),
            camera: None,
            horizon_margin_deg: 1.0,
            features: FeatureConfig::default(),
            robust: RobustConfig::default(),
            compare_all: false,
        }
    }
}

impl RotationConfig {
    /// The first invalid field (relative to `[vision.rotation]`) and why.
    pub fn check(&self) -> Option<FieldError> {
        let f = &self.features;
        if f.klt_half_window_px == 0 || f.klt_half_window_px > 50 {
            return Some(FieldError::new(
                "features.klt_half_window_px",
                format!("must be 1…50, got {}", f.klt_half_window_px),
            ));
        }
        if !(f.min_distance_px.is_finite() && f.min_distance_px >= 0.0) {
            return Some(FieldError::new(
                "features.min_distance_px",
                format!("must be ≥ 0, got {}", f.min_distance_px),
            ));
        }
        if !(self.robust.threshold_px.is_finite() && self.robust.threshold_px > 0.0) {
            let got = self.robust.threshold_px;
            return Some(FieldError::new("robust.threshold_px", format!("must be positive, got {got}")));
        }
        None
    }
}

struct Previous {
    t_s: f64,
    pyramid: Pyramid,
    corners: Vec<[f64; 2]>,
}

/// The rotation camera of a rig: the named one, else the one looking most
/// nearly along the body's x axis (a sideways camera sees the flight as a
/// translation across its view, which the homography takes for rotation).
pub fn rotation_camera(cfg: &RotationConfig, cameras: &[CameraModel]) -> Option<usize> {
    if !cfg.enabled {
        return None;
    }
    match &cfg.camera {
        Some(n) => cameras.iter().position(|c| &c.name == n),
        None => (0..cameras.len()).max_by(|&a, &b| {
            let fwd = |i: usize| cameras[i].forwardness();
            fwd(a).total_cmp(&fwd(b)).then(b.cmp(&a))
        }),
    }
}

/// The configured estimator's increment on one frame pair.
#[derive(Debug, Clone)]
pub struct RotationEstimate {
    /// Δ, body frame (`BE' = Δ·BE`).
    pub delta_body: Matrix3<f64>,
    pub inliers: usize,
    pub rms_residual_px: f64,
    pub weak_geometry: bool,
}

/// One frame pair: matches, the configured estimator's result and, with
/// `compare_all`, every estimator's increment (roll, pitch, yaw, rad) and µs.
#[derive(Debug, Clone)]
pub struct PairEstimate {
    pub dt_s: f64,
    pub matches: usize,
    pub estimate: Result<RotationEstimate, String>,
    pub compared: Vec<(Algorithm, Option<[f64; 3]>, f64)>,
}

/// What one frame of the rotation camera gave.
#[derive(Debug, Clone)]
pub struct RotationOutput {
    /// `None` on the first frame (no pair yet).
    pub pair: Option<PairEstimate>,
    /// Wall time (corners, KLT, estimate), ms: for the report only.
    pub ms: f64,
}

/// Rotation increments on one camera's frames: the SAA computer's side. It
/// sees the frames and the own estimate only.
pub struct RotationComputer {
    cfg: RotationConfig,
    camera_index: usize,
    pin: PinholeCamera,
    cam_from_body: Rotation3<f64>,
    prev: Option<Previous>,
}

impl std::fmt::Debug for RotationComputer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RotationComputer").field("camera_index", &self.camera_index).finish()
    }
}

impl RotationComputer {
    /// `None` when disabled or the named camera is not in the rig.
    pub fn new(cfg: &RotationConfig, cameras: &[CameraModel]) -> Option<Self> {
        let idx = rotation_camera(cfg, cameras)?;
        let c = cameras.get(idx)?;
        Some(Self {
            cfg: cfg.clone(),
            camera_index: idx,
            pin: c.pinhole,
            cam_from_body: Rotation3::from_matrix_unchecked(c.body_from_cam.transpose()),
            prev: None,
        })
    }

    pub fn camera_index(&self) -> usize {
        self.camera_index
    }

    /// One frame of the camera: the increment since the previous frame, and
    /// this frame's corners for the next. `own` (NED ← camera, height above
    /// ground) is the SAA computer's own estimate, never the truth.
    pub fn process(&mut self, t_s: f64, img: &GrayImage, own: Option<(Matrix3<f64>, f64)>) -> RotationOutput {
        #[allow(clippy::disallowed_methods)] // wall time for the report only
        let started = std::time::Instant::now();
        let pyramid = Pyramid::new(img, self.cfg.features.klt_levels);
        let pair = self.prev.take().map(|prev| {
            let m = track(&prev.pyramid, &pyramid, &prev.corners, &self.cfg.features);
            let corr: Vec<Correspondence> =
                m.iter().map(|(a, b)| Correspondence { first_px: *a, second_px: *b }).collect();
            self.pair(t_s - prev.t_s, &corr)
        });
        // Corners for the next pair, on the ground only.
        let corners = match own {
            Some((ned_from_cam, height_m)) => {
                let dip = saa_types::geodesy::horizon_dip_rad(height_m);
                let limit = (dip + self.cfg.horizon_margin_deg.to_radians()).sin();
                let pin = self.pin;
                harris_corners(img, &self.cfg.features, |x, y| {
                    let ray = pin.ray_cam([x as f64, y as f64]);
                    let d: Vector3<f64> = ned_from_cam * ray;
                    d.z > limit
                })
            }
            None => Vec::new(),
        };
        self.prev = Some(Previous { t_s, pyramid, corners });
        RotationOutput { pair, ms: started.elapsed().as_secs_f64() * 1e3 }
    }

    fn pair(&self, dt_s: f64, corr: &[Correspondence]) -> PairEstimate {
        let mut compared = Vec::new();
        let mut main_est = None;
        if self.cfg.compare_all {
            for alg in Algorithm::ALL {
                #[allow(clippy::disallowed_methods)] // wall time for the report only
                let t0 = std::time::Instant::now();
                let e = estimate_rotation(alg, &self.pin, corr, &self.cfg.robust);
                let us = t0.elapsed().as_secs_f64() * 1e6;
                let d =
                    e.as_ref().ok().map(|e| euler_321_rad(&attitude_change_body(&e.rotation_cam, &self.cam_from_body)));
                compared.push((alg, d, us));
                if alg == self.cfg.algorithm {
                    main_est = Some(e);
                }
            }
        }
        // The configured estimator's result, computed once.
        let est = main_est.unwrap_or_else(|| estimate_rotation(self.cfg.algorithm, &self.pin, corr, &self.cfg.robust));
        let estimate = est
            .map(|e| RotationEstimate {
                delta_body: attitude_change_body(&e.rotation_cam, &self.cam_from_body).into_inner(),
                inliers: e.quality.inliers,
                rms_residual_px: e.quality.rms_residual_px,
                weak_geometry: e.quality.weak_geometry,
            })
            .map_err(|e| e.to_string());
        PairEstimate { dt_s, matches: corr.len(), estimate, compared }
    }
}
