//! The vision pipeline in a run: rendered frames of every camera go through
//! `vision::CameraPipeline` with the own attitude the pipeline itself
//! estimates from the IMU, magnetometer, pitot and barometer (an AHRS on the
//! SAA computer; the GPS/IMU/camera EKF will replace it). Truth is used only
//! afterwards, to score detections in the summary.

use crate::intruder::IntruderTruth;
use autopilot::AttitudeFilter;
use nalgebra::{Matrix3, Vector3};
use render::Camera;
use saa_types::atmosphere::{calibrated_airspeed_mps, pressure_altitude_m};
use saa_types::{BaroSample, ImuSample, MagSample, PitotSample};
use serde::{Deserialize, Serialize};
use vision::{CameraPipeline, FrameResult, GrayImage, PinholeCamera, PipelineConfig};

/// `[vision]` in a scenario: when the pipeline runs, and its parameters
/// (`vision::PipelineConfig`'s fields, at the same level).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct VisionConfig {
    /// Run the detection chain on rendered frames during `run`.
    pub enabled: bool,
    /// Camera frames per second of simulation time fed to the pipeline.
    pub rate_hz: f64,
    /// The SAA computer's processing latency, s: a frame captured at t gives
    /// its detections, estimates and decision at t + latency_s [default: one
    /// frame period, 1 / rate_hz]. 0 models an instantaneous computer.
    pub latency_s: Option<f64>,
    /// Wall-clock time added to each rendered capture's processing, ms: a
    /// slower SAA computer, for `--realtime` tests of a pipeline that falls
    /// behind. Unpaced results do not depend on it.
    pub extra_compute_ms: f64,
    /// `rendered` (frames → detection and segmentation) or `measurement`
    /// (detections synthesised from the true geometry, no frames).
    pub fidelity: Fidelity,
    /// The detection model of `measurement` fidelity.
    pub measurement: crate::measured::MeasurementModel,
    /// The camera as an attitude sensor: rotation increments between frames.
    pub rotation: crate::camera_rotation::RotationConfig,
    #[serde(flatten)]
    pub pipeline: PipelineConfig,
    /// Keys neither of the above knows (flattened tables cannot deny them
    /// themselves): reported by `check` with the file, line and field.
    #[serde(flatten, skip_serializing)]
    pub unknown: std::collections::BTreeMap<String, toml::Value>,
}

impl Default for VisionConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            rate_hz: 10.0,
            latency_s: None,
            extra_compute_ms: 0.0,
            fidelity: Fidelity::Rendered,
            measurement: Default::default(),
            rotation: Default::default(),
            pipeline: PipelineConfig::default(),
            unknown: Default::default(),
        }
    }
}

/// How much of the camera chain a run simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Fidelity {
    /// Rendered frames through detection, segmentation and tracking.
    #[default]
    Rendered,
    /// Detections synthesised from the true geometry (crate::measured), then tracking.
    Measurement,
}

impl std::str::FromStr for Fidelity {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rendered" => Ok(Self::Rendered),
            "measurement" => Ok(Self::Measurement),
            other => Err(format!("`{other}`: the fidelity is `rendered` or `measurement`")),
        }
    }
}

impl std::fmt::Display for Fidelity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Rendered => "rendered",
            Self::Measurement => "measurement",
        })
    }
}

impl VisionConfig {
    /// The SAA computer's processing latency, s.
    pub fn latency_s(&self) -> f64 {
        self.latency_s.unwrap_or(1.0 / self.rate_hz)
    }

    /// The first invalid field and why.
    pub fn check(&self) -> Option<(String, String)> {
        let bad = |f: &str, m: String| Some((format!("vision.{f}"), m));
        if let Some(key) = self.unknown.keys().next() {
            return bad(key, "unknown field".into());
        }
        if let Some(found) = self.measurement.check() {
            return Some(found);
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return bad("rate_hz", format!("must be in (0, 1000], got {}", self.rate_hz));
        }
        if let Some(l) = self.latency_s
            && !(l.is_finite() && (0.0..=10.0).contains(&l))
        {
            return bad("latency_s", format!("must be in [0, 10] s, got {l}"));
        }
        if !(self.extra_compute_ms.is_finite() && (0.0..=10_000.0).contains(&self.extra_compute_ms)) {
            return bad("extra_compute_ms", format!("must be in [0, 10000] ms, got {}", self.extra_compute_ms));
        }
        let w = self.pipeline.detector.window_px;
        if !(3..=255).contains(&w) || w.is_multiple_of(2) {
            return bad("detector.window_px", format!("must be odd, 3…255, got {w}"));
        }
        if !(self.pipeline.detector.sigma_px.is_finite() && self.pipeline.detector.sigma_px > 0.0) {
            return bad("detector.sigma_px", format!("must be positive, got {}", self.pipeline.detector.sigma_px));
        }
        if !(self.pipeline.tracker.gate_px.is_finite() && self.pipeline.tracker.gate_px > 0.0) {
            return bad("tracker.gate_px", format!("must be positive, got {}", self.pipeline.tracker.gate_px));
        }
        let f = &self.rotation.features;
        if f.klt_half_window_px == 0 || f.klt_half_window_px > 50 {
            return bad("rotation.features.klt_half_window_px", format!("must be 1…50, got {}", f.klt_half_window_px));
        }
        if !(f.min_distance_px.is_finite() && f.min_distance_px >= 0.0) {
            return bad("rotation.features.min_distance_px", format!("must be ≥ 0, got {}", f.min_distance_px));
        }
        if !(self.rotation.robust.threshold_px.is_finite() && self.rotation.robust.threshold_px > 0.0) {
            return bad(
                "rotation.robust.threshold_px",
                format!("must be positive, got {}", self.rotation.robust.threshold_px),
            );
        }
        if self.pipeline.tracker.max_tracks == 0 {
            return bad("tracker.max_tracks", "must be at least 1".into());
        }
        None
    }
}

/// The SAA computer's own-state estimate from the raw sensors: the
/// GPS/IMU/camera attitude EKF (thesis 7.3) once a GPS fix has aligned it; a
/// Mahony AHRS (IMU, magnetometer, airspeed) before that.
#[derive(Debug)]
pub struct OwnEstimator {
    attitude: AttitudeFilter,
    nav_cfg: Option<estimator::nav::NavConfig>,
    pub nav: Option<estimator::nav::NavEkf>,
    last_imu_t_s: Option<f64>,
    last_accel: Option<Vector3<f64>>,
    last_mag: Option<Vector3<f64>>,
    last_mag_for_nav: Option<Vector3<f64>>,
    airspeed_mps: f64,
    pub baro_alt_m: Option<f64>,
    /// The latest GPS velocity, NED.
    pub gps_vel_ned_mps: Option<Vector3<f64>>,
    /// The EKF's attitude at the last capture whose increment arrived.
    last_capture_ned_from_body: Option<Matrix3<f64>>,
}

impl OwnEstimator {
    /// `nav`: the attitude EKF's configuration (`None`: the AHRS only).
    pub fn new(mag_field_ned_ut: [f64; 3], nav: Option<estimator::nav::NavConfig>) -> Self {
        Self {
            attitude: AttitudeFilter::new(Vector3::from(mag_field_ned_ut)),
            nav_cfg: nav.map(|c| estimator::nav::NavConfig { mag_field_ned_ut, ..c }),
            nav: None,
            last_imu_t_s: None,
            last_accel: None,
            last_mag: None,
            last_mag_for_nav: None,
            airspeed_mps: 0.0,
            baro_alt_m: None,
            gps_vel_ned_mps: None,
            last_capture_ned_from_body: None,
        }
    }

    pub fn imu(&mut self, s: &ImuSample) {
        let (g, a) = (Vector3::from(s.gyro_body_radps), Vector3::from(s.accel_body_mps2));
        if !self.attitude.is_initialised() {
            if let Some(m) = self.last_mag {
                self.attitude.initialise(a, m);
            }
        } else if let Some(t0) = self.last_imu_t_s {
            self.attitude.update(s.t_s - t0, g, a, self.last_mag.take(), self.airspeed_mps);
        }
        if let Some(nav) = &mut self.nav {
            nav.propagate(s.t_s, &g, &a);
            if let Some(m) = self.last_mag_for_nav.take() {
                nav.mag(&m);
            }
        }
        self.last_imu_t_s = Some(s.t_s);
        self.last_accel = Some(a);
    }

    pub fn mag(&mut self, s: &MagSample) {
        self.last_mag = Some(Vector3::from(s.field_body_ut));
        self.last_mag_for_nav = self.last_mag;
    }

    pub fn gps(&mut self, fix: &saa_types::GpsFix) {
        if matches!(fix.fix, saa_types::GpsFixType::NoFix) {
            return;
        }
        self.gps_vel_ned_mps = Some(Vector3::from(fix.vel_ned_mps));
        let input = estimator::nav::GpsInput {
            t_valid_s: fix.t_valid_s,
            lat_rad: fix.lat_deg.to_radians(),
            lon_rad: fix.lon_deg.to_radians(),
            alt_m: fix.alt_m,
            vel_ned_mps: Vector3::from(fix.vel_ned_mps),
        };
        match (&mut self.nav, &self.nav_cfg, self.last_accel, self.last_imu_t_s) {
            (Some(nav), ..) => nav.gps(&input),
            (None, Some(cfg), Some(a), Some(t)) => {
                self.nav = Some(estimator::nav::NavEkf::align(cfg.clone(), t, &a, self.last_mag.as_ref(), &input));
            }
            _ => {}
        }
    }

    /// A camera frame of the rotation camera: its increment (if any) for the EKF.
    pub fn camera_rotation(&mut self, delta_body: Option<&Matrix3<f64>>) {
        if let Some(nav) = &mut self.nav {
            nav.camera_frame(delta_body);
        }
    }

    pub fn pitot(&mut self, s: &PitotSample) {
        self.airspeed_mps = calibrated_airspeed_mps(s.differential_pa);
    }

    pub fn baro(&mut self, s: &BaroSample) {
        self.baro_alt_m = Some(pressure_altitude_m(s.static_pa));
    }

    /// NED ← body: the EKF's once aligned, else the AHRS's once initialised.
    pub fn ned_from_body(&self) -> Option<Matrix3<f64>> {
        if let Some(nav) = &self.nav {
            return Some(nav.ned_from_body());
        }
        self.attitude.is_initialised().then(|| self.attitude.ned_from_body().to_rotation_matrix().into_inner())
    }

    /// σ of the attitude's tilt (roll/pitch), rad: the EKF's; 2° for the AHRS.
    /// Heading errors turn every line of sight alike, which the relative
    /// geometry mostly tolerates, so they are left out.
    pub fn tilt_sigma_rad(&self) -> f64 {
        self.nav.as_ref().map_or(2f64.to_radians(), |n| {
            let s = n.estimate().attitude_sigma_deg;
            (s[0].hypot(s[1]) / std::f64::consts::SQRT_2).to_radians()
        })
    }

    /// What the vision uses of the estimate at a frame's capture.
    pub fn snapshot(&self, ground_alt_m: f64) -> OwnSnapshot {
        OwnSnapshot { ned_from_body: self.ned_from_body(), height_agl_m: self.baro_alt_m.map(|a| a - ground_alt_m) }
    }

    /// The own motion the estimation and avoidance work with, once known.
    pub fn motion(&self) -> Option<crate::saa::OwnMotion> {
        Some(crate::saa::OwnMotion {
            velocity_ned_mps: self.velocity_ned_mps()?,
            altitude_m: self.baro_alt_m?,
            tilt_sigma_rad: self.tilt_sigma_rad(),
        })
    }

    /// A rotation increment between two captures, arriving a latency after
    /// the second: Δ relates the attitudes at the captures (`captured`: the
    /// EKF's at this one), while the EKF's reference is its attitude when the
    /// previous increment arrived. Δ is carried over onto that interval with
    /// the EKF's own (gyro-propagated) rotation over the latency at both
    /// ends: Δ' = (C_nowᵀ C_k) Δ (C_k-1ᵀ C_ref), with Δ ≈ C_kᵀ C_k-1.
    pub fn camera_rotation_late(&mut self, delta_body: Option<&Matrix3<f64>>, captured: Option<Matrix3<f64>>) {
        let prev_captured = std::mem::replace(&mut self.last_capture_ned_from_body, captured);
        let Some(nav) = &mut self.nav else { return };
        let shifted = match (delta_body, prev_captured, captured, nav.camera_reference()) {
            (Some(d), Some(c_prev), Some(c_k), Some(c_ref)) => {
                Some(nav.ned_from_body().transpose() * c_k * d * c_prev.transpose() * c_ref)
            }
            _ => None,
        };
        nav.camera_frame(shifted.as_ref());
    }

    /// The own velocity, NED: the EKF's, else the latest GPS fix's.
    pub fn velocity_ned_mps(&self) -> Option<Vector3<f64>> {
        self.nav.as_ref().map(|n| n.velocity_ned_mps()).or(self.gps_vel_ned_mps)
    }
}

/// What one vision step produced for the estimators.
#[derive(Debug)]
pub struct VisionStep {
    pub cameras: Vec<crate::saa::CameraResult>,
    /// The rotation camera's frame: `Some(increment)` when it was processed
    /// (`Some(None)`: no increment from this pair), `None` when not.
    pub rotation: Option<Option<Matrix3<f64>>>,
}

/// Per-intruder scoring against the truth (after the fact).
#[derive(Debug, Clone, Default, Serialize)]
pub struct IntruderVision {
    pub name: String,
    /// First frame with a confirmed track on it: time, true range, camera.
    pub first_confirmed_t_s: Option<f64>,
    pub first_confirmed_range_m: Option<f64>,
    pub first_confirmed_camera: Option<String>,
    /// First frame with any detection on it.
    pub first_detected_t_s: Option<f64>,
    pub first_detected_range_m: Option<f64>,
    /// Detections matched to this intruder, and their errors against the truth.
    pub matched_detections: u64,
    pub centroid_error_px_median: Option<f64>,
    pub centroid_error_px_max: Option<f64>,
    /// |φ − φ_true| / φ_true for matches whose true size is ≥ 5 px.
    pub subtended_angle_rel_error_median: Option<f64>,
    /// Angle between the measured u_ned (through the pipeline's attitude
    /// estimate) and the true line of sight, deg: the attitude error shows here.
    pub bearing_error_deg_median: Option<f64>,
}

/// The `vision` block of `summary.json`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct VisionReport {
    /// `rendered` or `measurement` (detections synthesised, no frames).
    pub fidelity: Fidelity,
    pub cameras: Vec<String>,
    pub frames: u64,
    pub detections: u64,
    /// Distinct tracks that were ever confirmed.
    pub confirmed_tracks: u64,
    /// Confirmed tracks never on an intruder (clutter, ground, clouds).
    pub false_confirmed_tracks: u64,
    pub intruders: Vec<IntruderVision>,
    /// Wall time of the pipeline per camera frame, median, ms.
    pub ms_per_frame_median: Option<f64>,
    /// The rotation increments between frames (`[vision.rotation]`).
    pub rotation: Option<crate::camera_rotation::RotationReport>,
    /// How detection and φ depend on the intruder's size in pixels: the
    /// measurement-fidelity model's calibration data.
    pub calibration: Calibration,
}

/// Upper edges of the apparent-size bins, px (the last bin is open): fine
/// below 2 px, where detection sets in.
const SIZE_EDGES_PX: [f64; 24] = [
    0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.4, 1.7, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0,
    40.0, 80.0,
];
/// Upper edges of the true-span bins, px.
const SPAN_EDGES_PX: [f64; 12] = [1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0, 64.0, 128.0];

/// Per frame of a camera with an intruder on its image: was it detected, by
/// apparent size (`measured::apparent_size_px`); and for the detections,
/// how the measured span compares with the truth, by true span. Sums, so
/// that runs merge (`saa-sim calibrate`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Calibration {
    pub detection: Vec<DetectionBin>,
    pub span: Vec<SpanBin>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct DetectionBin {
    pub size_px_min: f64,
    pub size_px_max: Option<f64>,
    pub frames: u64,
    pub detected: u64,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct SpanBin {
    pub span_px_min: f64,
    pub span_px_max: Option<f64>,
    pub detections: u64,
    /// Σ ln(measured span / true span) and Σ of its square.
    pub ln_ratio_sum: f64,
    pub ln_ratio_sq_sum: f64,
    /// Σ centroid error², px².
    pub centroid_err_sq_sum: f64,
}

impl Default for Calibration {
    fn default() -> Self {
        let bins = |edges: &[f64]| -> Vec<(f64, Option<f64>)> {
            let mut lo = 0.0;
            let mut v: Vec<(f64, Option<f64>)> = edges
                .iter()
                .map(|&hi| {
                    let b = (lo, Some(hi));
                    lo = hi;
                    b
                })
                .collect();
            v.push((lo, None));
            v
        };
        Self {
            detection: bins(&SIZE_EDGES_PX)
                .into_iter()
                .map(|(a, b)| DetectionBin { size_px_min: a, size_px_max: b, ..Default::default() })
                .collect(),
            span: bins(&SPAN_EDGES_PX)
                .into_iter()
                .map(|(a, b)| SpanBin { span_px_min: a, span_px_max: b, ..Default::default() })
                .collect(),
        }
    }
}

impl Calibration {
    fn bin(edges: &[f64], v: f64) -> usize {
        edges.iter().position(|&hi| v < hi).unwrap_or(edges.len())
    }

    pub fn add_frame(&mut self, size_px: f64, detected: bool) {
        let b = &mut self.detection[Self::bin(&SIZE_EDGES_PX, size_px)];
        b.frames += 1;
        b.detected += u64::from(detected);
    }

    pub fn add_detection(&mut self, true_span_px: f64, measured_span_px: f64, centroid_err_px: f64) {
        if !(true_span_px > 0.0 && measured_span_px > 0.0) {
            return;
        }
        let b = &mut self.span[Self::bin(&SPAN_EDGES_PX, true_span_px)];
        let l = (measured_span_px / true_span_px).ln();
        b.detections += 1;
        b.ln_ratio_sum += l;
        b.ln_ratio_sq_sum += l * l;
        b.centroid_err_sq_sum += centroid_err_px * centroid_err_px;
    }

    /// Adds another run's sums (bins must match: same build).
    pub fn merge(&mut self, other: &Calibration) -> Result<(), String> {
        if self.detection.len() != other.detection.len() || self.span.len() != other.span.len() {
            return Err("calibration bins differ (summaries from another version)".into());
        }
        for (a, b) in self.detection.iter_mut().zip(&other.detection) {
            a.frames += b.frames;
            a.detected += b.detected;
        }
        for (a, b) in self.span.iter_mut().zip(&other.span) {
            a.detections += b.detections;
            a.ln_ratio_sum += b.ln_ratio_sum;
            a.ln_ratio_sq_sum += b.ln_ratio_sq_sum;
            a.centroid_err_sq_sum += b.centroid_err_sq_sum;
        }
        Ok(())
    }
}

#[derive(Debug, Default)]
struct Scoring {
    centroid_err: Vec<f64>,
    phi_err: Vec<f64>,
    bearing_err_deg: Vec<f64>,
}

/// The simulation's side of the vision: logs what the SAA computer's vision
/// produced and scores it against the truth of the frames' capture instant.
#[derive(Debug)]
pub struct VisionRun {
    /// Per camera: name, one pixel as an angle (rad).
    cameras: Vec<(String, f64)>,
    report: VisionReport,
    scoring: Vec<Scoring>,
    /// Track (camera index, id) → ever confirmed, ever on an intruder.
    tracks: std::collections::BTreeMap<(usize, u32), (bool, bool)>,
    times_ms: Vec<f64>,
    topics: Vec<String>,
    rotation: Option<crate::camera_rotation::CameraRotation>,
    snapshots: Option<Snapshots>,
}

/// What the vision uses of the SAA computer's own estimate, taken when a
/// frame is captured.
#[derive(Debug, Clone, Copy, Default)]
pub struct OwnSnapshot {
    pub ned_from_body: Option<Matrix3<f64>>,
    pub height_agl_m: Option<f64>,
}

impl OwnSnapshot {
    fn camera(&self, body_from_cam: &Matrix3<f64>) -> Option<vision::OwnEstimate> {
        match (self.ned_from_body, self.height_agl_m) {
            (Some(r), Some(h)) => Some(vision::OwnEstimate { ned_from_cam: r * *body_from_cam, height_agl_m: h }),
            _ => None,
        }
    }
}

/// One camera's output for one capture.
#[derive(Debug)]
pub struct CameraOutput {
    pub result: FrameResult,
    /// NED ← camera through the own estimate (`None` before it is ready).
    pub ned_from_cam: Option<Matrix3<f64>>,
    /// Wall time of the pipeline, ms (rendered frames only): for the report.
    pub ms: Option<f64>,
}

/// What the vision computer produced for one capture: per camera (`None`
/// where the frame was unusable), the rotation camera's increment, and the
/// images (the simulation side saves crops of the first detection).
#[derive(Debug, Default)]
pub struct VisionOutput {
    pub cameras: Vec<Option<CameraOutput>>,
    pub rotation: Option<crate::camera_rotation::RotationOutput>,
    /// Measurement fidelity's synthetic increment (as `VisionStep::rotation`).
    pub synthetic_rotation: Option<Option<Matrix3<f64>>>,
    pub images: Vec<Option<GrayImage>>,
}

/// The SAA computer's image processing: one detection and tracking pipeline
/// per camera and the rotation camera's increments. It gets frames (or, at
/// measurement fidelity, detections) and the own estimate; never the truth.
/// Cameras are processed on `threads` threads; each camera's pipeline is
/// independent, so the results do not depend on how many.
#[derive(Debug)]
pub struct VisionComputer {
    pipelines: Vec<(CameraPipeline, Matrix3<f64>)>,
    rotation: Option<crate::camera_rotation::RotationComputer>,
    threads: usize,
}

/// One unit of a capture's work.
enum Task<'a> {
    Camera(&'a mut CameraPipeline, Option<&'a GrayImage>, Option<vision::OwnEstimate>),
    Rotation(&'a mut crate::camera_rotation::RotationComputer, &'a GrayImage, Option<(Matrix3<f64>, f64)>),
}

enum TaskDone {
    Camera(Option<(FrameResult, f64)>),
    Rotation(crate::camera_rotation::RotationOutput),
}

/// A rig camera as the vision's pinhole model.
pub fn pinhole(c: &Camera) -> PinholeCamera {
    let k = &c.intrinsics;
    PinholeCamera { width: c.width, height: c.height, fx: k.fx, fy: k.fy, cx: k.cx, cy: k.cy }
}

/// Runs `tasks` on up to `threads` threads (contiguous chunks; the first on
/// this thread) and returns their results in order.
fn run_split<T: Send, R: Send>(tasks: Vec<T>, threads: usize, f: impl Fn(T) -> R + Sync) -> Vec<R> {
    let per = tasks.len().div_ceil(threads.max(1)).max(1);
    let mut chunks: Vec<Vec<T>> = Vec::new();
    let mut it = tasks.into_iter().peekable();
    while it.peek().is_some() {
        chunks.push(it.by_ref().take(per).collect());
    }
    let f = &f;
    std::thread::scope(|s| {
        let mut chunks = chunks.into_iter();
        let first = chunks.next();
        let handles: Vec<_> = chunks.map(|c| s.spawn(move || c.into_iter().map(f).collect::<Vec<R>>())).collect();
        let mut out: Vec<R> = first.map(|c| c.into_iter().map(f).collect()).unwrap_or_default();
        for h in handles {
            out.extend(h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)));
        }
        out
    })
}

impl VisionComputer {
    /// `threads`: how many threads a capture's cameras may use (at least 1).
    pub fn new(cameras: &[Camera], cfg: &VisionConfig, threads: usize) -> Self {
        let pipelines = cameras
            .iter()
            .map(|c| (CameraPipeline::new(pinhole(c), cfg.pipeline.clone()), c.cam_from_body().transpose()))
            .collect();
        Self {
            pipelines,
            // Rotation increments need images: none in measurement fidelity.
            rotation: match cfg.fidelity {
                Fidelity::Rendered => crate::camera_rotation::RotationComputer::new(&cfg.rotation, cameras),
                Fidelity::Measurement => None,
            },
            threads: threads.max(1),
        }
    }

    /// Every camera's frame through its pipeline, and the rotation camera's
    /// increment, with the own estimate taken at the frames' capture.
    pub fn process_frames(&mut self, t_s: f64, images: Vec<Option<GrayImage>>, own: &OwnSnapshot) -> VisionOutput {
        let own_cams: Vec<Option<vision::OwnEstimate>> = self.pipelines.iter().map(|(_, b)| own.camera(b)).collect();
        let rot_k = self.rotation.as_ref().map(|r| r.camera_index());
        let mut tasks: Vec<Task<'_>> = Vec::with_capacity(self.pipelines.len() + 1);
        for (k, (pipe, _)) in self.pipelines.iter_mut().enumerate() {
            tasks.push(Task::Camera(pipe, images.get(k).and_then(Option::as_ref), own_cams[k]));
        }
        if let (Some(rot), Some(k)) = (self.rotation.as_mut(), rot_k)
            && let Some(img) = images.get(k).and_then(Option::as_ref)
        {
            let own_cam = own_cams.get(k).copied().flatten();
            tasks.push(Task::Rotation(rot, img, own_cam.map(|o| (o.ned_from_cam, o.height_agl_m))));
        }
        let done = run_split(tasks, self.threads, |task| match task {
            Task::Camera(pipe, Some(img), own_est) => {
                #[allow(clippy::disallowed_methods)] // wall time of the pipeline for the report only
                let started = std::time::Instant::now();
                let result = pipe.process(img, t_s, own_est.as_ref());
                TaskDone::Camera(Some((result, started.elapsed().as_secs_f64() * 1e3)))
            }
            Task::Camera(_, None, _) => TaskDone::Camera(None),
            Task::Rotation(rot, img, own_cam) => TaskDone::Rotation(rot.process(t_s, img, own_cam)),
        });
        let mut out = VisionOutput { images, ..VisionOutput::default() };
        let mut k = 0;
        for d in done {
            match d {
                TaskDone::Camera(r) => {
                    let ned_from_cam = own_cams.get(k).copied().flatten().map(|o| o.ned_from_cam);
                    out.cameras.push(r.map(|(result, ms)| CameraOutput { result, ned_from_cam, ms: Some(ms) }));
                    k += 1;
                }
                TaskDone::Rotation(r) => out.rotation = Some(r),
            }
        }
        out
    }

    /// Measurement fidelity: every camera's synthesised detections through its tracker.
    pub fn process_detections(
        &mut self,
        t_s: f64,
        detections: Vec<Vec<vision::Detection>>,
        own: &OwnSnapshot,
    ) -> VisionOutput {
        let mut out = VisionOutput::default();
        for ((pipe, body_from_cam), d) in self.pipelines.iter_mut().zip(detections) {
            let own_est = own.camera(body_from_cam);
            let result = pipe.process_detections(d, t_s, own_est.as_ref());
            out.cameras.push(Some(CameraOutput { result, ned_from_cam: own_est.map(|o| o.ned_from_cam), ms: None }));
        }
        out
    }
}

/// Crops of the frames around the first confirmed track, for the run report.
#[derive(Debug)]
struct Snapshots {
    dir: std::path::PathBuf,
    /// Each camera's previous frame.
    previous: Vec<Option<GrayImage>>,
    /// After the first confirmation, the crops still to save.
    pending: Option<PendingCrops>,
    done: bool,
}

/// (camera, centre px, box size px, times still to save).
type PendingCrops = (usize, [f64; 2], [f64; 2], Vec<f64>);

/// Writes a 4× crop of `img` around `centre` with the track's box drawn.
/// What a first-detection crop shows, beside it as `<crop>.json`.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct CropCaption {
    pub file: String,
    pub camera: String,
    pub t_s: f64,
    /// The nearest intruder and its true range, m.
    pub nearest: Option<(String, f64)>,
    pub track_size_px: [f64; 2],
}

fn save_caption(dir: &std::path::Path, c: &CropCaption) {
    let path = dir.join(format!("{}.json", c.file));
    let written = serde_json::to_string(c)
        .map_err(|e| e.to_string())
        .and_then(|t| std::fs::write(&path, t).map_err(|e| e.to_string()));
    if let Err(e) = written {
        tracing::warn!("{}: {e}", path.display());
    }
}

fn save_crop(dir: &std::path::Path, name: &str, img: &GrayImage, centre: [f64; 2], size: [f64; 2]) {
    const HALF: i64 = 48;
    const ZOOM: u32 = 4;
    let side = (2 * HALF) as u32 * ZOOM;
    let mut out = image::RgbImage::new(side, side);
    let (cx, cy) = (centre[0].round() as i64, centre[1].round() as i64);
    for y in 0..side {
        for x in 0..side {
            let (sx, sy) = (cx - HALF + i64::from(x / ZOOM), cy - HALF + i64::from(y / ZOOM));
            let v = if sx >= 0 && sy >= 0 && (sx as usize) < img.width && (sy as usize) < img.height {
                img.get(sx as usize, sy as usize)
            } else {
                0
            };
            out.put_pixel(x, y, image::Rgb([v, v, v]));
        }
    }
    // The box, 3 px outside the track's extent, in red.
    let to_out = |v: f64, c: i64| ((v - (c - HALF) as f64) * f64::from(ZOOM)).round() as i64;
    let (x0, x1) = (to_out(centre[0] - size[0] / 2.0 - 3.0, cx), to_out(centre[0] + size[0] / 2.0 + 3.0, cx));
    let (y0, y1) = (to_out(centre[1] - size[1] / 2.0 - 3.0, cy), to_out(centre[1] + size[1] / 2.0 + 3.0, cy));
    let mut put = |x: i64, y: i64| {
        if x >= 0 && y >= 0 && (x as u32) < side && (y as u32) < side {
            out.put_pixel(x as u32, y as u32, image::Rgb([230, 30, 30]));
        }
    };
    for x in x0..=x1 {
        put(x, y0);
        put(x, y1);
    }
    for y in y0..=y1 {
        put(x0, y);
        put(x1, y);
    }
    if std::fs::create_dir_all(dir).is_ok()
        && let Err(e) = out.save(dir.join(name))
    {
        tracing::warn!("first-detection frame {name}: {e}");
    }
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    Some(*v.select_nth_unstable_by(mid, f64::total_cmp).1)
}

/// One camera frame's result, for the telemetry.
#[derive(Serialize)]
struct VisionLog<'a> {
    camera: &'a str,
    #[serde(flatten)]
    result: &'a FrameResult,
}

impl VisionRun {
    pub fn new(cameras: &[Camera], cfg: &VisionConfig, intruder_names: &[String]) -> Self {
        Self {
            cameras: cameras.iter().map(|c| (c.name.clone(), 1.0 / c.intrinsics.fx)).collect(),
            report: VisionReport {
                fidelity: cfg.fidelity,
                cameras: cameras.iter().map(|c| c.name.clone()).collect(),
                intruders: intruder_names
                    .iter()
                    .map(|n| IntruderVision { name: n.clone(), ..IntruderVision::default() })
                    .collect(),
                ..VisionReport::default()
            },
            scoring: intruder_names.iter().map(|_| Scoring::default()).collect(),
            tracks: Default::default(),
            times_ms: Vec::new(),
            topics: cameras.iter().map(|c| format!("/vision/{}", c.name)).collect(),
            snapshots: None,
            rotation: match cfg.fidelity {
                Fidelity::Rendered => crate::camera_rotation::CameraRotation::new(&cfg.rotation, cameras),
                Fidelity::Measurement => None,
            },
        }
    }

    /// Saves crops of the frames around the first confirmed track into `dir`
    /// (the frame before, the first confirmed, 0.5 s and 1 s after).
    pub fn with_snapshots(mut self, dir: std::path::PathBuf) -> Self {
        let previous = vec![None; self.cameras.len()];
        self.snapshots = Some(Snapshots { dir, previous, pending: None, done: false });
        self
    }

    /// One capture's vision output: logged, counted, scored against the
    /// truth of its capture instant (`truths`: per camera; `intruders`), and
    /// handed on for the estimators.
    pub fn take(
        &mut self,
        t: saa_types::SimTime,
        truths: &[render::FrameTruth],
        out: VisionOutput,
        intruders: &[IntruderTruth],
        log: &mut crate::telemetry::Telemetry,
    ) -> crate::error::Result<VisionStep> {
        let t_s = t.seconds();
        let mut step = VisionStep { cameras: Vec::with_capacity(out.cameras.len()), rotation: out.synthetic_rotation };
        if let (Some(rot), Some(r)) = (&mut self.rotation, out.rotation)
            && let Some(truth) = truths.get(rot.camera_index())
        {
            let truth_pose = Matrix3::from_fn(|i, j| truth.pose.cam_from_ned[i][j]);
            step.rotation = Some(rot.score(t, r, truth_pose, log)?);
        }
        let mut images = out.images.into_iter();
        for (k, (cam, truth)) in out.cameras.into_iter().zip(truths).enumerate() {
            let img = images.next().flatten();
            let Some(cam) = cam else { continue };
            if let Some(ms) = cam.ms {
                self.times_ms.push(ms);
            }
            let confirmed_before = self.first_confirmed_t_s().is_some();
            self.camera_done(k, t, truth, cam.result, cam.ned_from_cam, intruders, log, &mut step)?;
            if let Some(img) = &img {
                self.snapshot(k, t_s, confirmed_before, img, step.cameras.last().map(|c| &c.result), truth);
            }
        }
        Ok(step)
    }

    fn snapshot(
        &mut self,
        k: usize,
        t_s: f64,
        confirmed_before: bool,
        img: &GrayImage,
        result: Option<&FrameResult>,
        truth: &render::FrameTruth,
    ) {
        let first_now = !confirmed_before && self.first_confirmed_t_s().is_some();
        let Some(snap) = &mut self.snapshots else { return };
        // The report's caption of a crop: which camera, how far the nearest
        // intruder was (truth: this is the scoring side), the track's size.
        let caption = |name: &str, size: [f64; 2]| CropCaption {
            file: name.to_owned(),
            camera: truth.camera.clone(),
            t_s,
            nearest: truth
                .intruders
                .iter()
                .min_by(|a, b| a.range_m.total_cmp(&b.range_m))
                .map(|i| (i.name.clone(), i.range_m)),
            track_size_px: size,
        };
        if first_now
            && !snap.done
            && let Some(tr) = result.and_then(|r| r.tracks.iter().find(|t| t.confirmed))
        {
            let (c, size) = (tr.position_px, tr.size_px);
            if let Some(prev) = &snap.previous[k] {
                let name = format!("1-t{:07.2}-before.png", t_s - 0.1);
                save_crop(&snap.dir, &name, prev, c, size);
                // This frame's truth is not the previous one's: no range for it.
                save_caption(&snap.dir, &CropCaption { t_s: t_s - 0.1, nearest: None, ..caption(&name, size) });
            }
            let name = format!("2-t{t_s:07.2}-first-confirmed.png");
            save_crop(&snap.dir, &name, img, c, size);
            save_caption(&snap.dir, &caption(&name, size));
            snap.pending = Some((k, c, size, vec![t_s + 0.5, t_s + 1.0]));
            snap.done = true;
        }
        if let Some((cam, c, size, times)) = &mut snap.pending
            && *cam == k
            && times.first().is_some_and(|&at| t_s + 1e-6 >= at)
        {
            // Follow the track if it is still there.
            let tr = result.and_then(|r| {
                r.tracks.iter().filter(|t| t.confirmed).min_by(|a, b| {
                    let d = |t: &vision::TrackReport| (t.position_px[0] - c[0]).hypot(t.position_px[1] - c[1]);
                    d(a).total_cmp(&d(b))
                })
            });
            if let Some(tr) = tr {
                (*c, *size) = (tr.position_px, tr.size_px);
            }
            let n = 5 - times.len();
            let name = format!("{n}-t{t_s:07.2}-after.png");
            save_crop(&snap.dir, &name, img, *c, *size);
            save_caption(&snap.dir, &caption(&name, *size));
            times.remove(0);
        }
        if snap.pending.as_ref().is_some_and(|p| p.3.is_empty()) {
            snap.pending = None;
        }
        // The previous frames are needed only until the first confirmation.
        if !snap.done {
            snap.previous[k] = Some(img.clone());
        }
    }

    /// Logs, counts and scores one camera's result and hands it on.
    #[allow(clippy::too_many_arguments)] // one camera's result with what scoring it needs
    fn camera_done(
        &mut self,
        k: usize,
        t: saa_types::SimTime,
        truth: &render::FrameTruth,
        result: FrameResult,
        ned_from_cam: Option<Matrix3<f64>>,
        intruders: &[IntruderTruth],
        log: &mut crate::telemetry::Telemetry,
        out: &mut VisionStep,
    ) -> crate::error::Result<()> {
        let Some((name, pixel_rad)) = self.cameras.get(k) else { return Ok(()) };
        // Image bytes depend on the adapter, and so does what is seen in
        // them: like the images, the results stay out of the fingerprint.
        log.write_unhashed(&self.topics[k], t, &VisionLog { camera: name, result: &result })?;
        self.report.frames += 1;
        self.report.detections += result.detections.len() as u64;
        score(&mut self.report, &mut self.scoring, &mut self.tracks, k, name, truth, &result, intruders);
        out.cameras.push(crate::saa::CameraResult { camera: k, ned_from_cam, pixel_rad: *pixel_rad, result });
        Ok(())
    }

    /// The first confirmed track on any intruder so far, s.
    pub fn first_confirmed_t_s(&self) -> Option<f64> {
        self.report.intruders.iter().filter_map(|i| i.first_confirmed_t_s).reduce(f64::min)
    }

    pub fn finish(mut self) -> VisionReport {
        for (iv, s) in self.report.intruders.iter_mut().zip(&mut self.scoring) {
            iv.centroid_error_px_median = median(&mut s.centroid_err);
            iv.centroid_error_px_max = s.centroid_err.iter().copied().reduce(f64::max);
            iv.subtended_angle_rel_error_median = median(&mut s.phi_err);
            iv.bearing_error_deg_median = median(&mut s.bearing_err_deg);
        }
        self.report.confirmed_tracks = self.tracks.values().filter(|(c, _)| *c).count() as u64;
        self.report.false_confirmed_tracks = self.tracks.values().filter(|(c, on)| *c && !*on).count() as u64;
        self.report.ms_per_frame_median = median(&mut self.times_ms);
        self.report.rotation = self.rotation.map(crate::camera_rotation::CameraRotation::finish);
        self.report
    }
}

/// Matches detections and tracks to the truth of this frame.
#[allow(clippy::too_many_arguments)] // one scoring pass over the run's bookkeeping
fn score(
    report: &mut VisionReport,
    scoring: &mut [Scoring],
    tracks: &mut std::collections::BTreeMap<(usize, u32), (bool, bool)>,
    cam_index: usize,
    cam_name: &str,
    truth: &render::FrameTruth,
    result: &FrameResult,
    intruders: &[IntruderTruth],
) {
    // A detection is on an intruder when the intruder's projection lies within
    // its box grown by 2 px (a 2 px target's box is its whole extent).
    let on = |bbox: [f64; 4], it: &render::truth::IntruderFrameTruth| {
        it.visible
            && it.centroid_px.is_some_and(|c| {
                c[0] >= bbox[0] - 2.0 && c[0] <= bbox[2] + 2.0 && c[1] >= bbox[1] - 2.0 && c[1] <= bbox[3] + 2.0
            })
    };
    let range_of = |name: &str| truth.intruders.iter().find(|i| i.name == name).map(|i| i.range_m);
    let fx = truth.intrinsics.fx;
    for it in &truth.intruders {
        let on_image = it.centroid_px.is_some_and(|c| {
            c[0] >= -0.5
                && c[1] >= -0.5
                && c[0] <= f64::from(truth.width) - 0.5
                && c[1] <= f64::from(truth.height) - 0.5
        });
        if !(it.visible && on_image) {
            continue;
        }
        let hit = result.detections.iter().find(|d| on(d.detection.bbox_px.map(f64::from), it));
        report.calibration.add_frame(crate::measured::apparent_size_px(it), hit.is_some());
        if let (Some(d), Some(c)) = (hit, it.centroid_px) {
            let measured_span_px = d.measurement.subtended_angle_rad * fx;
            let e = (d.detection.centroid_px[0] - c[0]).hypot(d.detection.centroid_px[1] - c[1]);
            report.calibration.add_detection(it.subtended_angle_rad * fx, measured_span_px, e);
        }
    }
    for d in &result.detections {
        let b = d.detection.bbox_px.map(f64::from);
        for (k, it) in truth.intruders.iter().enumerate() {
            let Some(idx) = intruders.iter().position(|i| i.name == it.name) else { continue };
            if !on(b, it) || k >= truth.intruders.len() {
                continue;
            }
            let iv = &mut report.intruders[idx];
            iv.matched_detections += 1;
            if iv.first_detected_t_s.is_none() {
                iv.first_detected_t_s = Some(result.t_s);
                iv.first_detected_range_m = Some(it.range_m);
            }
            if let Some(u) = d.measurement.u_ned {
                let los = Vector3::from(intruders[idx].pos_ned_m) - Vector3::from(truth.pose.position_ned_m);
                if let Some(los) = los.try_normalize(1e-9) {
                    scoring[idx].bearing_err_deg.push(Vector3::from(u).dot(&los).clamp(-1.0, 1.0).acos().to_degrees());
                }
            }
            if let Some(c) = it.centroid_px {
                let e = (d.detection.centroid_px[0] - c[0]).hypot(d.detection.centroid_px[1] - c[1]);
                scoring[idx].centroid_err.push(e);
            }
            // Scored for targets ≥ 5 px across (their true size, not the measured one).
            if it.subtended_angle_rad > 0.0 && it.subtended_angle_rad * fx >= 5.0 {
                let rel = (d.measurement.subtended_angle_rad - it.subtended_angle_rad).abs() / it.subtended_angle_rad;
                scoring[idx].phi_err.push(rel);
            }
        }
    }
    for t in &result.tracks {
        let entry = tracks.entry((cam_index, t.id)).or_insert((false, false));
        entry.0 |= t.confirmed;
        let [x, y] = t.position_px;
        let [w, h] = t.size_px;
        let bbox = [x - w / 2.0, y - h / 2.0, x + w / 2.0, y + h / 2.0];
        for it in truth.intruders.iter().filter(|it| on(bbox, it)) {
            entry.1 = true;
            if t.confirmed
                && let Some(iv) = report.intruders.iter_mut().find(|iv| iv.name == it.name)
                && iv.first_confirmed_t_s.is_none()
            {
                iv.first_confirmed_t_s = Some(result.t_s);
                iv.first_confirmed_range_m = range_of(&it.name);
                iv.first_confirmed_camera = Some(cam_name.to_owned());
            }
        }
    }
}
