//! The camera as an attitude sensor, the simulation's side: each increment
//! the SAA computer's rotation camera returned (`saa_computer::rotation`)
//! logged as `/vision/rotation` and scored against the renderer's truth for
//! the summary.

use nalgebra::{Matrix3, Rotation3};
use saa_computer::CameraModel;
use saa_computer::rotation::{RotationConfig, RotationOutput, rotation_camera};
use serde::Serialize;
use vision::pose::{Algorithm, attitude_change_body, euler_321_rad};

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

/// One estimator's errors (deg), failures and µs per estimate (compare_all).
type Compared = (Vec<[f64; 3]>, u64, Vec<f64>);

use vision::pose::wrap_angle_rad as wrap;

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
    pub fn new(cfg: &RotationConfig, cameras: &[CameraModel]) -> Option<Self> {
        let camera_index = rotation_camera(cfg, cameras)?;
        let c = cameras.get(camera_index)?;
        Some(Self {
            cfg: cfg.clone(),
            camera_index,
            camera: c.name.clone(),
            cam_from_body: Rotation3::from_matrix_unchecked(c.body_from_cam.transpose()),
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

    /// Scores and logs one frame's output (what the SAA computer's rotation
    /// camera returned). `cam_from_ned_true` is this frame's true camera attitude.
    pub fn score(
        &mut self,
        t: saa_types::SimTime,
        out: &RotationOutput,
        cam_from_ned_true: Matrix3<f64>,
        log: &mut crate::telemetry::Telemetry,
    ) -> crate::error::Result<()> {
        let prev_true = self.prev_cam_from_ned_true.replace(cam_from_ned_true);
        self.times_ms.push(out.ms);
        let (Some(pair), Some(prev_true)) = (&out.pair, prev_true) else { return Ok(()) };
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
        match &pair.estimate {
            Ok(e) => {
                let d = euler_321_rad(&Rotation3::from_matrix_unchecked(e.delta_body));
                self.errors.push(err(&d));
                self.report.estimates += 1;
                entry.delta_euler_rad = Some(d);
                entry.inliers = Some(e.inliers);
                entry.rms_residual_px = Some(e.rms_residual_px);
                entry.weak_geometry = Some(e.weak_geometry);
            }
            Err(err) => {
                self.report.failures += 1;
                entry.error = Some(err.clone());
            }
        }
        // Computed from the pixels, like the detections: outside the hash.
        log.write_unhashed("/vision/rotation", t, &entry)?;
        Ok(())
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
