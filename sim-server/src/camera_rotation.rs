//! The camera as an attitude sensor during a run (thesis 5, 7.3): on one
//! camera's frames, Harris corners on the ground below the horizon, KLT
//! matches into the next frame, the configured estimator's rotation, turned
//! into the aircraft's attitude change Δ. Logged as `/vision/rotation` for
//! the attitude EKF; scored against the renderer's truth for the summary.

use nalgebra::{Matrix3, Rotation3, Vector3};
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

/// One estimator's score on the run's frame pairs.
#[derive(Debug, Clone, Default, Serialize)]
pub struct AlgorithmScore {
    pub estimates: u64,
    pub failures: u64,
    pub error_deg_median: Option<[f64; 3]>,
    pub error_deg_mean: Option<[f64; 3]>,
    /// Wall time per estimate, median, µs.
    pub us_per_estimate_median: Option<f64>,
}

/// The summary's `vision.rotation` block.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RotationReport {
    pub camera: String,
    pub algorithm: String,
    /// Frame pairs tried, and those that gave an estimate.
    pub pairs: u64,
    pub estimates: u64,
    /// Pairs with too few matches or a degenerate/failed estimate.
    pub failures: u64,
    pub matches_median: Option<f64>,
    /// |estimated − true| attitude increment per Euler angle (roll, pitch, yaw), deg.
    pub error_deg_median: Option<[f64; 3]>,
    pub error_deg_mean: Option<[f64; 3]>,
    /// Wall time per frame (corners, KLT, estimate), median, ms.
    pub ms_per_frame_median: Option<f64>,
    /// With `compare_all`: every estimator on the same matches.
    pub by_algorithm: Option<std::collections::BTreeMap<String, AlgorithmScore>>,
}

/// One frame pair's result in the telemetry.
#[derive(Debug, Serialize)]
struct RotationLog<'a> {
    camera: &'a str,
    t_s: f64,
    dt_s: f64,
    algorithm: &'static str,
    matches: usize,
    /// Δ as roll, pitch, yaw increments (3-2-1 of `BE' = Δ·BE`), rad.
    delta_euler_rad: Option<[f64; 3]>,
    inliers: Option<usize>,
    rms_residual_px: Option<f64>,
    weak_geometry: Option<bool>,
    error: Option<String>,
}

struct Previous {
    t_s: f64,
    pyramid: Pyramid,
    corners: Vec<[f64; 2]>,
}

/// One estimator's errors (deg), failures and µs per estimate (compare_all).
type Compared = (Vec<[f64; 3]>, u64, Vec<f64>);

/// The rotation camera of a rig: the named one, else the one looking most
/// nearly along the body's x axis (a sideways camera sees the flight as a
/// translation across its view, which the homography takes for rotation).
fn rotation_camera(cfg: &RotationConfig, cameras: &[render::Camera]) -> Option<usize> {
    if !cfg.enabled {
        return None;
    }
    match &cfg.camera {
        Some(n) => cameras.iter().position(|c| &c.name == n),
        None => (0..cameras.len()).max_by(|&a, &b| {
            let fwd = |i: usize| cameras[i].cam_from_body()[(2, 0)];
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

use vision::pose::wrap_angle_rad as wrap;

impl RotationComputer {
    /// `None` when disabled or the named camera is not in the rig.
    pub fn new(cfg: &RotationConfig, cameras: &[render::Camera]) -> Option<Self> {
        let idx = rotation_camera(cfg, cameras)?;
        let c = cameras.get(idx)?;
        Some(Self {
            cfg: cfg.clone(),
            camera_index: idx,
            pin: crate::vision::pinhole(c),
            cam_from_body: Rotation3::from_matrix_unchecked(c.cam_from_body()),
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
                let dip = render::truth::horizon_dip_rad(height_m);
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

/// The simulation's side of the rotation camera: scores each increment
/// against the renderer's truth, logs it, and reports.
pub struct CameraRotation {
    cfg: RotationConfig,
    camera_index: usize,
    camera: String,
    cam_from_body: Rotation3<f64>,
    prev_cam_from_ned_true: Option<Matrix3<f64>>,
    report: RotationReport,
    errors: Vec<[f64; 3]>,
    matches: Vec<f64>,
    times_ms: Vec<f64>,
    /// Per algorithm (compare_all): errors, failures, µs.
    compared: std::collections::BTreeMap<Algorithm, Compared>,
}

impl std::fmt::Debug for CameraRotation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CameraRotation").field("camera", &self.camera).field("report", &self.report).finish()
    }
}

impl CameraRotation {
    /// `None` when disabled or the named camera is not in the rig.
    pub fn new(cfg: &RotationConfig, cameras: &[render::Camera]) -> Option<Self> {
        let camera_index = rotation_camera(cfg, cameras)?;
        let c = cameras.get(camera_index)?;
        Some(Self {
            cfg: cfg.clone(),
            camera_index,
            camera: c.name.clone(),
            cam_from_body: Rotation3::from_matrix_unchecked(c.cam_from_body()),
            prev_cam_from_ned_true: None,
            report: RotationReport {
                camera: c.name.clone(),
                algorithm: cfg.algorithm.name().to_owned(),
                ..RotationReport::default()
            },
            errors: Vec::new(),
            matches: Vec::new(),
            times_ms: Vec::new(),
            compared: Default::default(),
        })
    }

    pub fn camera_index(&self) -> usize {
        self.camera_index
    }

    /// Scores and logs one frame's output; returns the increment for the
    /// attitude EKF. `cam_from_ned_true` is this frame's true camera attitude.
    pub fn score(
        &mut self,
        t: saa_types::SimTime,
        out: RotationOutput,
        cam_from_ned_true: Matrix3<f64>,
        log: &mut crate::telemetry::Telemetry,
    ) -> crate::error::Result<Option<Matrix3<f64>>> {
        let prev_true = self.prev_cam_from_ned_true.replace(cam_from_ned_true);
        self.times_ms.push(out.ms);
        let (Some(pair), Some(prev_true)) = (out.pair, prev_true) else { return Ok(None) };
        let t_s = t.seconds();
        self.report.pairs += 1;
        self.matches.push(pair.matches as f64);
        let r_true = Rotation3::from_matrix_unchecked(cam_from_ned_true * prev_true.transpose());
        let d_true = euler_321_rad(&attitude_change_body(&r_true, &self.cam_from_body));
        let err = |d: &[f64; 3]| [0, 1, 2].map(|i| wrap(d[i] - d_true[i]).abs().to_degrees());
        for (alg, d, us) in &pair.compared {
            let slot = self.compared.entry(*alg).or_default();
            slot.2.push(*us);
            match d {
                Some(d) => slot.0.push(err(d)),
                None => slot.1 += 1,
            }
        }
        let mut entry = RotationLog {
            camera: &self.camera,
            t_s,
            dt_s: pair.dt_s,
            algorithm: self.cfg.algorithm.name(),
            matches: pair.matches,
            delta_euler_rad: None,
            inliers: None,
            rms_residual_px: None,
            weak_geometry: None,
            error: None,
        };
        let mut delta_body = None;
        match pair.estimate {
            Ok(e) => {
                let d = euler_321_rad(&Rotation3::from_matrix_unchecked(e.delta_body));
                self.errors.push(err(&d));
                self.report.estimates += 1;
                entry.delta_euler_rad = Some(d);
                entry.inliers = Some(e.inliers);
                entry.rms_residual_px = Some(e.rms_residual_px);
                entry.weak_geometry = Some(e.weak_geometry);
                delta_body = Some(e.delta_body);
            }
            Err(err) => {
                self.report.failures += 1;
                entry.error = Some(err);
            }
        }
        // Computed from the pixels, like the detections: outside the hash.
        log.write_unhashed("/vision/rotation", t, &entry)?;
        Ok(delta_body)
    }

    pub fn finish(mut self) -> RotationReport {
        let med = |v: &mut Vec<f64>| {
            if v.is_empty() {
                return None;
            }
            v.sort_by(f64::total_cmp);
            Some(v[v.len() / 2])
        };
        self.report.matches_median = med(&mut self.matches);
        self.report.ms_per_frame_median = med(&mut self.times_ms);
        (self.report.error_deg_median, self.report.error_deg_mean) = error_stats(&self.errors);
        if self.cfg.compare_all {
            let mut by = std::collections::BTreeMap::new();
            for (alg, (errs, failures, mut us)) in std::mem::take(&mut self.compared) {
                let (m, mean) = error_stats(&errs);
                by.insert(
                    alg.name().to_owned(),
                    AlgorithmScore {
                        estimates: errs.len() as u64,
                        failures,
                        error_deg_median: m,
                        error_deg_mean: mean,
                        us_per_estimate_median: med(&mut us),
                    },
                );
            }
            self.report.by_algorithm = Some(by);
        }
        self.report
    }
}

/// Per-angle median and mean of absolute errors.
fn error_stats(errors: &[[f64; 3]]) -> (Option<[f64; 3]>, Option<[f64; 3]>) {
    if errors.is_empty() {
        return (None, None);
    }
    let n = errors.len() as f64;
    let mut m = [0.0; 3];
    let mut mean = [0.0; 3];
    for (i, (mi, me)) in m.iter_mut().zip(mean.iter_mut()).enumerate() {
        let mut col: Vec<f64> = errors.iter().map(|e| e[i]).collect();
        *me = col.iter().sum::<f64>() / n;
        col.sort_by(f64::total_cmp);
        *mi = col[col.len() / 2];
    }
    (Some(m), Some(mean))
}
