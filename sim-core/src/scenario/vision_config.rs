//! `[vision]` as plain data: when the SAA computer's vision runs, its
//! parameters, its latency, the fidelity, and measurement fidelity's
//! detection model, with their checks.

use serde::{Deserialize, Serialize};
use vision::PipelineConfig;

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
    pub measurement: MeasurementModel,
    /// The camera as an attitude sensor: rotation increments between frames.
    pub rotation: saa_computer::RotationConfig,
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
        if let Some(e) = self.rotation.check() {
            let e = e.within("rotation");
            return bad(&e.field, e.message);
        }
        if self.pipeline.tracker.max_tracks == 0 {
            return bad("tracker.max_tracks", "must be at least 1".into());
        }
        None
    }
}

/// `[vision.measurement]`: the detection model of measurement fidelity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeasurementModel {
    /// Apparent size (px) detected in half of the frames.
    pub detect_size_px_50: f64,
    /// σ of ln(size) of the detection threshold (the probit's width).
    pub detect_log_sigma: f64,
    /// Largest share of frames with a detection, however large the target
    /// (the rendered chain loses targets against terrain and cloud): a second
    /// wander, with the same correlation time, drops the rest.
    pub detect_max: f64,
    /// Correlation time of the threshold's wander, s (0: independent frames).
    pub detect_correlation_s: f64,
    /// Centroid noise per axis, px.
    pub centroid_sigma_px: f64,
    /// Measured / true wingspan in pixels, by true span: rows of
    /// [true span px, median ratio, σ of ln ratio], ascending in span;
    /// linear in between, the end rows beyond.
    pub phi_ratio: Vec<[f64; 3]>,
    /// The rotation camera's attitude increments between frames (for the
    /// attitude EKF, as the rendered chain's five-point gives them): the true
    /// increment times a random rotation of this σ per body axis (roll, pitch, yaw), deg …
    pub rotation_sigma_deg: [f64; 3],
    /// … with this share of frame pairs giving none.
    pub rotation_failure_share: f64,
}

impl Default for MeasurementModel {
    fn default() -> Self {
        // Fitted to the rendered chain on the standard encounter set
        // (`saa-sim calibrate`, 7 rendered runs, 1366 detections; docs/suites.md).
        Self {
            detect_size_px_50: 0.528,
            detect_log_sigma: 0.173,
            detect_max: 0.889,
            // Not identifiable from per-frame sums: of 0, 0.2 and 0.5 s, the
            // value whose first-confirmation ranges match the rendered set best.
            detect_correlation_s: 0.0,
            centroid_sigma_px: 0.218,
            // The same fit the intruder EKF's size response is (one table).
            phi_ratio: estimator::intruder::VISION_SIZE_RESPONSE.to_vec(),
            // The rendered five-point's median errors 0.003/0.008/0.003° at 10 Hz
            // (README, rotation) are 0.674 σ of a normal.
            rotation_sigma_deg: [0.005, 0.012, 0.005],
            rotation_failure_share: 0.06,
        }
    }
}

impl MeasurementModel {
    /// The first invalid field and why.
    pub fn check(&self) -> Option<(String, String)> {
        let bad = |f: &str, m: String| Some((format!("vision.measurement.{f}"), m));
        if !(self.detect_size_px_50.is_finite() && self.detect_size_px_50 > 0.0) {
            return bad("detect_size_px_50", format!("must be positive, got {}", self.detect_size_px_50));
        }
        if !(self.detect_log_sigma.is_finite() && self.detect_log_sigma > 0.0) {
            return bad("detect_log_sigma", format!("must be positive, got {}", self.detect_log_sigma));
        }
        if !(self.detect_max > 0.0 && self.detect_max <= 1.0) {
            return bad("detect_max", format!("must be in (0, 1], got {}", self.detect_max));
        }
        if !(self.detect_correlation_s.is_finite() && self.detect_correlation_s >= 0.0) {
            return bad("detect_correlation_s", format!("must be ≥ 0, got {}", self.detect_correlation_s));
        }
        if !(self.centroid_sigma_px.is_finite() && self.centroid_sigma_px >= 0.0) {
            return bad("centroid_sigma_px", format!("must be ≥ 0, got {}", self.centroid_sigma_px));
        }
        if self.rotation_sigma_deg.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return bad("rotation_sigma_deg", "three σ ≥ 0, deg".into());
        }
        if !(0.0..=1.0).contains(&self.rotation_failure_share) {
            return bad("rotation_failure_share", format!("must be 0…1, got {}", self.rotation_failure_share));
        }
        if self.phi_ratio.is_empty() {
            return bad("phi_ratio", "needs at least one row [span px, ratio, σ ln]".into());
        }
        estimator::intruder::check_size_response(&self.phi_ratio)
            .and_then(|(i, why)| bad(&format!("phi_ratio[{i}]"), why))
    }
}
