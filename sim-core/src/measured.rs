//! Measurement fidelity: the cameras' detections synthesised from the true
//! geometry instead of rendered and segmented, so that thousand-encounter
//! campaigns fit on one machine. Everything after the detections is the
//! rendered chain's own code: the tracker (fade-in, gates, ego-motion
//! compensation through the *estimated* attitude), the measurement of u(t)
//! and φ(t), the intruder filters, risk and avoidance.
//!
//! Per camera frame and intruder: the intruder's projection through the same
//! camera model and mesh as the renderer (field of view, ground occlusion,
//! the cloud layer's transmittance, haze), then
//! - detection when the *apparent size* (√ of the silhouette's area in
//!   pixels × the contrast left after haze and cloud) beats a threshold that wanders log-normally
//!   with a correlation time: P(detect) = Φ(ln(size / size₅₀) / σ) per frame,
//!   with runs of hits and misses like a real detector near its limit;
//! - the centroid with Gaussian pixel noise;
//! - the wingspan in pixels rounded to whole pixels (segmented silhouettes
//!   end on pixel edges), scaled by the φ-ratio table — the rendered chain
//!   measures small targets short — with log-normal scatter.
//!
//! The defaults are calibrated against the rendered chain (`vision.calibration`
//! in a rendered run's summary.json; `scripts/calibrate-measurement` merges
//! them and prints this table); docs/measurement-fidelity.md shows the fit.

use crate::intruder::IntruderTruth;
use crate::own_aircraft::OwnTruth;
use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use render::truth::{self, FrameTruth, IntruderPose};
use render::{BodyPose, Camera, CloudLayer, Mesh, SceneConfig};
use serde::Serialize;
use vision::{Detection, Polarity, Rect};

pub use crate::scenario::vision_config::MeasurementModel;

/// The model at work (its fields and checks are scenario data).
impl MeasurementModel {
    /// P(detect) in one frame for an apparent size.
    pub fn detect_probability(&self, size_px: f64) -> f64 {
        if size_px <= 0.0 {
            return 0.0;
        }
        self.detect_max * normal_cdf((size_px / self.detect_size_px_50).ln() / self.detect_log_sigma)
    }

    /// (median ratio, σ ln ratio) of the measured span at a true span.
    pub fn phi_ratio_at(&self, span_px: f64) -> (f64, f64) {
        let (ratio, sigma_ln, _) = estimator::intruder::size_response_at(&self.phi_ratio, span_px);
        (ratio, sigma_ln)
    }
}

/// Φ, the standard normal CDF (Abramowitz–Stegun 7.1.26 through erf; |ε| < 1.5e-7).
pub fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly =
        t * (0.254_829_592 + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    if x >= 0.0 { 0.5 * (1.0 + erf) } else { 0.5 * (1.0 - erf) }
}

/// What the synthesis produced for one camera.
#[derive(Debug)]
pub struct MeasuredFrame {
    pub truth: FrameTruth,
    pub detections: Vec<Detection>,
}

/// The synthetic cameras of a run.
#[derive(Debug)]
pub struct MeasuredCameras {
    cameras: Vec<Camera>,
    mesh: Mesh,
    clouds: CloudLayer,
    extinction_per_m: f64,
    ground_down_m: f64,
    model: MeasurementModel,
    rng: ChaCha8Rng,
    /// The detection threshold's and the dropout's wander per (camera,
    /// intruder): AR(1) processes, unit variance.
    wander: Vec<Vec<[f64; 2]>>,
    last_t_s: Option<f64>,
    period_s: f64,
    next: u64,
    /// The rotation camera (the most nearly forward one) and its last true pose.
    rotation_camera: Option<usize>,
    prev_cam_from_ned: Option<Matrix3<f64>>,
}

/// What one synthetic frame time gives.
#[derive(Debug)]
pub struct MeasuredStep {
    pub frames: Vec<MeasuredFrame>,
    /// The rotation camera's increment, as `VisionStep::rotation`.
    pub rotation: Option<Option<Matrix3<f64>>>,
}

impl MeasuredCameras {
    #[allow(clippy::too_many_arguments)] // each is one independent input of the synthesis
    pub fn new(
        cameras: Vec<Camera>,
        mesh: Mesh,
        scene: &SceneConfig,
        model: MeasurementModel,
        seed: u64,
        ground_down_m: f64,
        rate_hz: f64,
        intruders: usize,
        rotation: bool,
    ) -> Self {
        let rotation_camera = rotation
            .then(|| {
                (0..cameras.len())
                    .max_by(|&a, &b| cameras[a].cam_from_body()[(2, 0)].total_cmp(&cameras[b].cam_from_body()[(2, 0)]))
            })
            .flatten();
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d65_6173_7572_6564); // "measured"
        let wander = (0..cameras.len())
            .map(|_| {
                (0..intruders).map(|_| [StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng)]).collect()
            })
            .collect();
        Self {
            clouds: CloudLayer::new(scene, seed),
            extinction_per_m: scene.extinction_per_m(),
            cameras,
            mesh,
            ground_down_m,
            model,
            rng,
            wander,
            last_t_s: None,
            period_s: 1.0 / rate_hz,
            next: 0,
            rotation_camera,
            prev_cam_from_ned: None,
        }
    }

    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// Whether a frame is due at `t_s`.
    pub fn due(&self, t_s: f64) -> bool {
        t_s + 1e-9 >= self.next as f64 * self.period_s
    }

    /// Every camera's truth and detections at this instant.
    pub fn frame(&mut self, t_s: f64, own: &OwnTruth, intruders: &[IntruderTruth]) -> MeasuredStep {
        self.next += 1;
        let dt = self.last_t_s.map_or(0.0, |t| t_s - t);
        self.last_t_s = Some(t_s);
        let rho = match self.model.detect_correlation_s {
            c if c > 0.0 => (-dt / c).exp(),
            _ => 0.0,
        };
        let body = BodyPose::from_euler(Vector3::from(own.pos_ned_m), own.euler_rad);
        let poses: Vec<IntruderPose> = intruders.iter().map(IntruderTruth::render_pose).collect();
        let mut out = Vec::with_capacity(self.cameras.len());
        for (k, cam) in self.cameras.iter().enumerate() {
            let pose = cam.pose(&body);
            let h_agl = self.ground_down_m - pose.position_ned_m.z;
            let mut truths = Vec::with_capacity(poses.len());
            let mut detections = Vec::new();
            for (j, intr) in poses.iter().enumerate() {
                let placement = truth::place(cam, &pose, intr, &self.mesh, truth::NEAR_M);
                let tau = self.clouds.transmittance(&pose.position_ned_m, &intr.position_ned_m, h_agl);
                let t =
                    truth::intruder_truth(cam, &pose, intr, &self.mesh, &placement, h_agl, tau, self.extinction_per_m);
                // The wander advances every frame, seen or not: its correlation is in time.
                let w = &mut self.wander[k][j];
                for w in w.iter_mut() {
                    let e: f64 = StandardNormal.sample(&mut self.rng);
                    *w = rho * *w + (1.0 - rho * rho).sqrt() * e;
                }
                if let Some(d) = synthesise(cam, &t, &self.model, *w, &mut self.rng) {
                    detections.push(d);
                }
                truths.push(t);
            }
            out.push(MeasuredFrame { truth: FrameTruth::new(cam, &pose, t_s, h_agl, truths), detections });
        }
        let rotation = self.rotation_camera.map(|k| {
            let cam = &self.cameras[k];
            let now = cam.pose(&body).cam_from_ned;
            let prev = self.prev_cam_from_ned.replace(now)?;
            if self.rng.random::<f64>() < self.model.rotation_failure_share {
                return None;
            }
            let r_cam = Rotation3::from_matrix_unchecked(now * prev.transpose());
            let cam_from_body = Rotation3::from_matrix_unchecked(cam.cam_from_body());
            let delta = vision::pose::attitude::attitude_change_body(&r_cam, &cam_from_body);
            let s = self.model.rotation_sigma_deg.map(f64::to_radians);
            let mut g = || -> f64 { StandardNormal.sample(&mut self.rng) };
            let noise = Rotation3::new(Vector3::new(s[0] * g(), s[1] * g(), s[2] * g()));
            Some((noise * delta).into_inner())
        });
        MeasuredStep { frames: out, rotation }
    }
}

/// The apparent size that decides detection: the side of a square with the
/// silhouette's area, px (a nose-on intruder, all thin wing, is harder to see
/// than one showing its side), times the contrast left after haze and cloud.
pub fn apparent_size_px(t: &truth::IntruderFrameTruth) -> f64 {
    t.silhouette_area_px.max(0.0).sqrt() * (1.0 - t.haze) * t.cloud_transmittance
}

/// One intruder's detection in one frame, if it is detected.
fn synthesise(
    cam: &Camera,
    t: &truth::IntruderFrameTruth,
    model: &MeasurementModel,
    [wander, dropout]: [f64; 2],
    rng: &mut ChaCha8Rng,
) -> Option<Detection> {
    let centroid = t.centroid_px?;
    if !t.visible || !cam.contains(&Vector2::new(centroid[0], centroid[1])) {
        return None;
    }
    let fx = cam.intrinsics.fx;
    let size = apparent_size_px(t);
    // Detected when the size beats the wandering threshold size₅₀·exp(σ w).
    if size <= 0.0 || (size / model.detect_size_px_50).ln() < model.detect_log_sigma * wander {
        return None;
    }
    // Dropped in a share 1 − detect_max of the frames: Φ(dropout) > detect_max.
    if model.detect_max < 1.0 && normal_cdf(dropout) > model.detect_max {
        return None;
    }
    let mut gauss = || -> f64 { StandardNormal.sample(&mut *rng) };
    let c = [centroid[0] + model.centroid_sigma_px * gauss(), centroid[1] + model.centroid_sigma_px * gauss()];
    let true_span_px = t.subtended_angle_rad * fx;
    let (ratio, sigma_ln) = model.phi_ratio_at(true_span_px);
    let span_px = (true_span_px * ratio * (sigma_ln * gauss()).exp()).round().max(1.0);
    // Along the projected wing (banked intruders tilt it), else the image rows.
    let dir = match t.wingtips_px {
        [Some(a), Some(b)] => Vector2::new(b[0] - a[0], b[1] - a[1]).try_normalize(1e-9),
        _ => None,
    }
    .unwrap_or_else(|| Vector2::new(1.0, 0.0));
    let half = dir * (span_px / 2.0);
    let tips = [[c[0] - half.x, c[1] - half.y], [c[0] + half.x, c[1] + half.y]];
    let (w, h) = (f64::from(cam.width), f64::from(cam.height));
    let bb = t.bbox_px.unwrap_or([c[0] - span_px / 2.0, c[1] - 0.5, c[0] + span_px / 2.0, c[1] + 0.5]);
    let clip = |v: f64, hi: f64| v.round().clamp(0.0, hi - 1.0) as u32;
    let bbox_px = [clip(bb[0], w), clip(bb[1], h), clip(bb[2], w), clip(bb[3], h)];
    let at_image_border =
        bbox_px[0] == 0 || bbox_px[1] == 0 || bbox_px[2] + 1 >= cam.width || bbox_px[3] + 1 >= cam.height;
    let bw = (bbox_px[2] - bbox_px[0] + 1) as usize;
    let bh = (bbox_px[3] - bbox_px[1] + 1) as usize;
    let margin = 20usize;
    let roi = Rect {
        x0: (bbox_px[0] as usize).saturating_sub(margin),
        y0: (bbox_px[1] as usize).saturating_sub(margin),
        x1: (bbox_px[2] as usize + 1 + margin).min(cam.width as usize),
        y1: (bbox_px[3] as usize + 1 + margin).min(cam.height as usize),
    };
    // A hard-edged dark silhouette with the contrast the haze leaves (grey levels).
    let contrast = 60.0 * (1.0 - t.haze) * t.cloud_transmittance;
    Some(Detection {
        centroid_px: c,
        binary_centroid_px: c,
        bbox_px,
        pixels: ((bw * bh) as f64 * 0.35).ceil().max(1.0) as u32,
        wingtips_px: tips,
        span_px,
        contrast: contrast * 0.6,
        peak_contrast: contrast,
        noise_sigma: 2.0,
        sharpness: 1.0,
        clutter_sigma: 2.0,
        score: 1.0,
        // A wing seen broadside: α stays observable in the measured model.
        thickness_px: 0.0,
        polarity: Polarity::Dark,
        roi,
        at_image_border,
    })
}

/// A fitted model and how well it describes the calibration data.
#[derive(Debug, Clone, Serialize)]
pub struct Fit {
    pub model: MeasurementModel,
    /// Per apparent-size bin: frames, the rendered chain's detection rate, the model's.
    pub detection: Vec<FitRow>,
    /// Detections behind the φ table and the centroid σ.
    pub detections: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct FitRow {
    pub size_px_min: f64,
    pub size_px_max: Option<f64>,
    pub frames: u64,
    pub rendered_rate: f64,
    pub model_rate: f64,
}

/// A bin's representative size: the geometric middle (the open bin: 1.25 × its start).
fn bin_size(lo: f64, hi: Option<f64>) -> f64 {
    match hi {
        Some(h) if lo > 0.0 => (lo * h).sqrt(),
        Some(h) => 0.7 * h,
        None => 1.25 * lo,
    }
}

/// Fits the detection probit (maximum likelihood on a grid, then refined),
/// the φ-ratio table (bins with ≥ 20 detections) and the centroid σ to the
/// rendered chain's calibration sums. Keeps `base`'s correlation time (not
/// identifiable from per-frame sums).
pub fn fit(cal: &crate::vision::Calibration, base: &MeasurementModel) -> Result<Fit, String> {
    let bins: Vec<(f64, f64, f64)> = cal
        .detection
        .iter()
        .filter(|b| b.frames > 0)
        .map(|b| (bin_size(b.size_px_min, b.size_px_max).ln(), b.frames as f64, b.detected as f64))
        .collect();
    if bins.iter().map(|b| b.1).sum::<f64>() < 50.0 {
        return Err("fewer than 50 frames with an intruder on the image: nothing to fit".into());
    }
    let log_lik = |mu: f64, sigma: f64, top: f64| -> f64 {
        bins.iter()
            .map(|&(x, n, k)| {
                let p = (top * normal_cdf((x - mu) / sigma)).clamp(1e-12, 1.0 - 1e-12);
                k * p.ln() + (n - k) * (1.0 - p).ln()
            })
            .sum()
    };
    let (mut best, mut best_ll) = ((0.0, 0.5, 1.0), f64::NEG_INFINITY);
    for t in 0..=10 {
        let top = 0.5 + 0.05 * f64::from(t);
        for i in 0..=60 {
            let mu = (0.3f64).ln() + (40.0f64 / 0.3).ln() * f64::from(i) / 60.0;
            for j in 1..=40 {
                let sigma = 0.05 * f64::from(j);
                let ll = log_lik(mu, sigma, top);
                if ll > best_ll {
                    (best, best_ll) = ((mu, sigma, top), ll);
                }
            }
        }
    }
    // Refine by shrinking coordinate steps.
    let mut step = [0.04, 0.025, 0.025];
    for _ in 0..80 {
        let mut moved = false;
        for axis in 0..3 {
            for sign in [1.0, -1.0] {
                let mut c = [best.0, best.1, best.2];
                c[axis] += sign * step[axis];
                let cand = (c[0], c[1].max(1e-3), c[2].clamp(0.01, 1.0));
                let ll = log_lik(cand.0, cand.1, cand.2);
                if ll > best_ll {
                    (best, best_ll, moved) = (cand, ll, true);
                }
            }
        }
        if !moved {
            step = step.map(|s| s / 2.0);
        }
    }
    let mut model = base.clone();
    model.detect_size_px_50 = best.0.exp();
    model.detect_log_sigma = best.1;
    model.detect_max = best.2;
    let rows: Vec<[f64; 3]> = cal
        .span
        .iter()
        .filter(|b| b.detections >= 20)
        .map(|b| {
            let n = b.detections as f64;
            let mean = b.ln_ratio_sum / n;
            let var = (b.ln_ratio_sq_sum / n - mean * mean).max(0.0) * n / (n - 1.0);
            [bin_size(b.span_px_min, b.span_px_max), mean.exp(), var.sqrt()]
        })
        .collect();
    if !rows.is_empty() {
        model.phi_ratio = rows;
    }
    let detections: u64 = cal.span.iter().map(|b| b.detections).sum();
    if detections > 0 {
        let sq: f64 = cal.span.iter().map(|b| b.centroid_err_sq_sum).sum();
        model.centroid_sigma_px = (sq / (2.0 * detections as f64)).sqrt();
    }
    let detection = cal
        .detection
        .iter()
        .filter(|b| b.frames > 0)
        .map(|b| FitRow {
            size_px_min: b.size_px_min,
            size_px_max: b.size_px_max,
            frames: b.frames,
            rendered_rate: b.detected as f64 / b.frames as f64,
            model_rate: model.detect_probability(bin_size(b.size_px_min, b.size_px_max)),
        })
        .collect();
    Ok(Fit { model, detection, detections })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_cdf_matches_known_values() {
        for (x, p) in [(0.0, 0.5), (1.0, 0.841_344_7), (-1.96, 0.024_997_9), (2.5, 0.993_790_3)] {
            assert!((normal_cdf(x) - p).abs() < 2e-7, "Φ({x}) = {} vs {p}", normal_cdf(x));
        }
    }

    #[test]
    fn detection_probability_is_half_at_the_50_percent_size_and_grows() {
        let m = MeasurementModel::default();
        assert!((m.detect_probability(m.detect_size_px_50) - 0.5 * m.detect_max).abs() < 1e-9);
        assert!(m.detect_probability(0.3) < 0.01);
        assert!(m.detect_probability(6.0) > 0.99 * m.detect_max);
        assert_eq!(m.detect_probability(0.0), 0.0);
    }

    #[test]
    fn phi_ratio_interpolates_and_holds_the_ends() {
        let m = MeasurementModel { phi_ratio: vec![[2.0, 0.6, 0.3], [4.0, 0.8, 0.1]], ..Default::default() };
        assert_eq!(m.phi_ratio_at(1.0), (0.6, 0.3));
        let (r, s) = m.phi_ratio_at(3.0);
        assert!((r - 0.7).abs() < 1e-12 && (s - 0.2).abs() < 1e-12);
        assert_eq!(m.phi_ratio_at(10.0), (0.8, 0.1));
    }

    #[test]
    fn check_names_the_bad_field() {
        let m = MeasurementModel { phi_ratio: vec![[4.0, 0.8, 0.1], [2.0, 0.6, 0.3]], ..Default::default() };
        assert_eq!(m.check().map(|c| c.0), Some("vision.measurement.phi_ratio[1]".into()));
        let m = MeasurementModel { detect_log_sigma: 0.0, ..Default::default() };
        assert_eq!(m.check().map(|c| c.0), Some("vision.measurement.detect_log_sigma".into()));
        assert!(MeasurementModel::default().check().is_none());
    }

    #[test]
    fn fit_recovers_a_known_probit() {
        let truth =
            MeasurementModel { detect_size_px_50: 3.0, detect_log_sigma: 0.4, detect_max: 0.85, ..Default::default() };
        let mut cal = crate::vision::Calibration::default();
        for b in &mut cal.detection {
            let p = truth.detect_probability(bin_size(b.size_px_min, b.size_px_max));
            b.frames = 10_000;
            b.detected = (p * 10_000.0).round() as u64;
        }
        for b in &mut cal.span {
            b.detections = 100;
            b.ln_ratio_sum = 100.0 * 0.9f64.ln();
            b.ln_ratio_sq_sum = 100.0 * (0.9f64.ln().powi(2) + 0.01);
            b.centroid_err_sq_sum = 100.0 * 2.0 * 0.25;
        }
        let f = fit(&cal, &MeasurementModel::default()).unwrap();
        assert!((f.model.detect_size_px_50 - 3.0).abs() < 0.03, "{}", f.model.detect_size_px_50);
        assert!((f.model.detect_log_sigma - 0.4).abs() < 0.01, "{}", f.model.detect_log_sigma);
        assert!((f.model.detect_max - 0.85).abs() < 0.005, "{}", f.model.detect_max);
        assert!((f.model.phi_ratio[0][1] - 0.9).abs() < 1e-9);
        assert!((f.model.phi_ratio[0][2] - 0.1).abs() < 2e-3);
        assert!((f.model.centroid_sigma_px - 0.5).abs() < 1e-9);
        assert!(f.model.check().is_none());
        assert!(fit(&crate::vision::Calibration::default(), &MeasurementModel::default()).is_err());
    }

    fn rig() -> Vec<Camera> {
        render::RigConfig::default().cameras().unwrap()
    }

    fn own_at(north_m: f64) -> OwnTruth {
        OwnTruth { pos_ned_m: [north_m, 0.0, 0.0], ..OwnTruth::default() }
    }

    fn intruder_at(north_m: f64) -> IntruderTruth {
        IntruderTruth {
            name: "C172".into(),
            pos_ned_m: [north_m, 0.0, 0.0],
            vel_ned_mps: [-70.0, 0.0, 0.0],
            euler_rad: [0.0, 0.0, std::f64::consts::PI],
            wingspan_m: 11.0,
        }
    }

    /// The fraction of frames with a detection of an intruder dead ahead at this range.
    fn detected_fraction(range_m: f64, frames: usize, detect_max: f64) -> f64 {
        let model = MeasurementModel { detect_correlation_s: 0.0, detect_max, ..Default::default() };
        let mut m = MeasuredCameras::new(
            rig(),
            Mesh::cessna172(11.0, 8.3),
            &SceneConfig::default(),
            model,
            7,
            1000.0,
            10.0,
            1,
            false,
        );
        let hits = (0..frames)
            .filter(|&i| {
                let f = m.frame(i as f64 * 0.1, &own_at(0.0), &[intruder_at(range_m)]);
                f.frames.iter().any(|c| !c.detections.is_empty())
            })
            .count();
        hits as f64 / frames as f64
    }

    #[test]
    fn near_intruders_are_always_seen_far_ones_never() {
        assert_eq!(detected_fraction(500.0, 50, 1.0), 1.0);
        assert_eq!(detected_fraction(20_000.0, 50, 1.0), 0.0);
        // The dropouts take their share however near.
        let f = detected_fraction(500.0, 400, 0.8);
        assert!((f - 0.8).abs() < 0.06, "{f}");
    }

    #[test]
    fn the_detection_rate_follows_the_model_near_its_limit() {
        // The range at which the apparent size is size₅₀ gives half (× detect_max) the frames.
        let m = MeasurementModel::default();
        let mut cams = MeasuredCameras::new(
            rig(),
            Mesh::cessna172(11.0, 8.3),
            &SceneConfig::default(),
            m.clone(),
            1,
            1000.0,
            10.0,
            1,
            false,
        );
        let mut size_at =
            |r: f64| apparent_size_px(&cams.frame(0.0, &own_at(0.0), &[intruder_at(r)]).frames[2].truth.intruders[0]);
        let (mut lo, mut hi) = (100.0_f64, 20_000.0_f64);
        for _ in 0..50 {
            let r = 0.5 * (lo + hi);
            if size_at(r) > m.detect_size_px_50 { lo = r } else { hi = r }
        }
        let f = detected_fraction(lo, 400, m.detect_max);
        let want = 0.5 * m.detect_max;
        assert!((f - want).abs() < 0.08, "{f} of the frames at the 50 % range {lo:.0} m, want {want}");
    }

    #[test]
    fn detections_measure_close_to_the_truth_and_repeat_with_the_seed() {
        let run = || {
            let mut m = MeasuredCameras::new(
                rig(),
                Mesh::cessna172(11.0, 8.3),
                &SceneConfig::default(),
                MeasurementModel::default(),
                3,
                1000.0,
                10.0,
                1,
                false,
            );
            m.frame(0.0, &own_at(0.0), &[intruder_at(800.0)]).frames
        };
        let (a, b) = (run(), run());
        let (da, db) = (&a[2].detections, &b[2].detections);
        assert_eq!(da.len(), 1, "the centre camera sees it");
        assert_eq!(da[0], db[0], "same seed, same detection");
        let t = a[2].truth.intruders[0].centroid_px.unwrap();
        let c = da[0].centroid_px;
        assert!((c[0] - t[0]).hypot(c[1] - t[1]) < 2.0, "{c:?} vs {t:?}");
        let true_span = a[2].truth.intruders[0].subtended_angle_rad * rig()[2].intrinsics.fx;
        assert!(da[0].span_px >= 1.0 && (da[0].span_px / true_span - 1.0).abs() < 0.6);
    }
}
