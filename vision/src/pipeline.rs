//! One camera's vision chain per frame: detection and segmentation, the
//! ground filter by the horizon, measurements, tracking with ego-motion
//! compensation, and the α average per track.

use crate::alpha::AlphaAverage;
use crate::image::{GrayImage, Rect};
use crate::measure::{Measurement, PinholeCamera, measure};
use crate::segment::{Detection, Detector, DetectorConfig, SearchPlan};
use crate::tracker::{Tracker, TrackerConfig};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Earth radius for the horizon dip, m (the renderer's sphere).
const EARTH_RADIUS_M: f64 = 6_371_000.0;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    pub detector: DetectorConfig,
    pub tracker: TrackerConfig,
    /// Drop objects below the horizon (ground objects), by this margin, deg.
    pub ground_filter: bool,
    pub horizon_margin_deg: f64,
    /// Search only foveal windows around the tracks, with a full frame every `full_frame_every` frames.
    pub foveal: bool,
    pub full_frame_every: u32,
    /// A foveal window is a track's size + the ROI margin + this (prediction error), px.
    pub foveal_slack_px: f64,
    /// Frames of the α average (thesis: 25); 1 = none.
    pub alpha_average_frames: usize,
    /// Smallest wingtip height above/below the camera's horizontal plane for α, px.
    pub alpha_min_height_px: f64,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            detector: DetectorConfig::default(),
            tracker: TrackerConfig::default(),
            ground_filter: true,
            horizon_margin_deg: 0.3,
            foveal: false,
            full_frame_every: 10,
            foveal_slack_px: 10.0,
            alpha_average_frames: 25,
            alpha_min_height_px: 1.0,
        }
    }
}

/// The own aircraft's state as the pipeline knows it (estimated, never truth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OwnEstimate {
    /// NED ← camera rotation (the attitude estimate times the mount).
    pub ned_from_cam: Matrix3<f64>,
    /// Height above the ground, m (for the horizon's dip).
    pub height_agl_m: f64,
}

/// One detection and what it measures.
#[derive(Debug, Clone, Serialize)]
pub struct DetectionReport {
    #[serde(flatten)]
    pub detection: Detection,
    #[serde(flatten)]
    pub measurement: Measurement,
}

/// One track after this frame.
#[derive(Debug, Clone, Serialize)]
pub struct TrackReport {
    pub id: u32,
    pub confirmed: bool,
    pub hits: u32,
    pub misses: u32,
    pub position_px: [f64; 2],
    pub velocity_pxps: [f64; 2],
    pub size_px: [f64; 2],
    /// This frame's measurement, when one was assigned.
    pub measurement: Option<Measurement>,
    /// α averaged over the last frames with an observable α, rad.
    pub alpha_mean_rad: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct FrameResult {
    pub t_s: f64,
    pub detections: Vec<DetectionReport>,
    pub tracks: Vec<TrackReport>,
    /// Objects of the first threshold dropped as ground objects.
    pub below_horizon: u32,
    /// Whether the full frame was searched (else foveal windows).
    pub full_frame: bool,
}

/// How a frame was searched, as a detector elsewhere reports it (it goes
/// into the frame's result as the built-in detector's does).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameSearch {
    /// Objects of the first threshold dropped as ground objects.
    pub below_horizon: u32,
    /// The full frame searched (else windows around the tracks).
    pub full_frame: bool,
}

impl Default for FrameSearch {
    fn default() -> Self {
        Self { below_horizon: 0, full_frame: true }
    }
}

#[derive(Debug)]
pub struct CameraPipeline {
    pub camera: PinholeCamera,
    pub config: PipelineConfig,
    detector: Detector,
    tracker: Tracker,
    alphas: BTreeMap<u32, AlphaAverage>,
    last: Option<(f64, Option<Matrix3<f64>>)>,
    frames: u32,
}

impl CameraPipeline {
    pub fn new(camera: PinholeCamera, config: PipelineConfig) -> Self {
        Self {
            camera,
            detector: Detector::new(config.detector.clone()),
            tracker: Tracker::new(config.tracker.clone()),
            config,
            alphas: BTreeMap::new(),
            last: None,
            frames: 0,
        }
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// Processes one frame taken at `t_s`.
    pub fn process(&mut self, img: &GrayImage, t_s: f64, own: Option<&OwnEstimate>) -> FrameResult {
        let cam = self.camera;
        let dt_s = self.last.map_or(0.1, |(t, _)| (t_s - t).max(1e-3));
        let ned_from_cam = own.map(|o| o.ned_from_cam);
        self.compensate_ego_motion(ned_from_cam);
        let full_frame = !self.config.foveal
            || self.tracker.tracks().is_empty()
            || self.frames.is_multiple_of(self.config.full_frame_every.max(1));
        let mut plan = SearchPlan::default();
        for (p, size) in self.tracker.predicted(dt_s) {
            plan.span_hints.push((p, size[0].max(size[1])));
            if !full_frame {
                let half = size[0].max(size[1]) / 2.0
                    + self.config.detector.roi_margin_px as f64
                    + self.config.foveal_slack_px;
                plan.areas.push(Rect::around(p[0], p[1], half, half, img.width, img.height));
            }
        }
        // Ground objects: below the horizon (dip from the height) by the margin.
        let horizon = own.filter(|_| self.config.ground_filter).map(|o| {
            let h = o.height_agl_m.max(0.01);
            let dip = (EARTH_RADIUS_M / (EARTH_RADIUS_M + h)).acos();
            (o.ned_from_cam, -(dip + self.config.horizon_margin_deg.to_radians()))
        });
        let below = std::cell::Cell::new(0u32);
        let keep = |c: [f64; 2]| match &horizon {
            Some((r, limit)) => {
                let d = r * cam.ray_cam(c);
                let above = (-d.z).asin() >= *limit;
                if !above {
                    below.set(below.get() + 1);
                }
                above
            }
            None => true,
        };
        let detections = self.detector.detect(img, &plan, keep);
        self.track(t_s, dt_s, detections, ned_from_cam, below.get(), full_frame)
    }

    /// Detections that come from elsewhere than this pipeline's detector (the
    /// measurement-fidelity model synthesises them from the true geometry; an
    /// external SAA computer sends them, with how it searched the frame):
    /// ego-motion compensation, tracking, measurement and α as in `process`.
    pub fn process_detections(
        &mut self,
        detections: Vec<Detection>,
        search: FrameSearch,
        t_s: f64,
        own: Option<&OwnEstimate>,
    ) -> FrameResult {
        let dt_s = self.last.map_or(0.1, |(t, _)| (t_s - t).max(1e-3));
        let ned_from_cam = own.map(|o| o.ned_from_cam);
        self.compensate_ego_motion(ned_from_cam);
        self.track(t_s, dt_s, detections, ned_from_cam, search.below_horizon, search.full_frame)
    }

    /// Ego-motion: a track's image position under the rotation since the last frame.
    fn compensate_ego_motion(&mut self, ned_from_cam: Option<Matrix3<f64>>) {
        let cam = self.camera;
        if let (Some((_, Some(prev))), Some(now)) = (self.last, ned_from_cam) {
            let cam_now_from_prev = now.transpose() * prev;
            self.tracker.compensate(|p| cam.project(&(cam_now_from_prev * cam.ray_cam(p))));
        }
    }

    fn track(
        &mut self,
        t_s: f64,
        dt_s: f64,
        detections: Vec<Detection>,
        ned_from_cam: Option<Matrix3<f64>>,
        below_horizon: u32,
        full_frame: bool,
    ) -> FrameResult {
        let cam = self.camera;
        self.tracker.step(dt_s, &detections);
        let min_h = self.config.alpha_min_height_px;
        let reports: Vec<DetectionReport> = detections
            .into_iter()
            .map(|d| {
                let m = measure(&d, &cam, ned_from_cam.as_ref(), min_h);
                DetectionReport { detection: d, measurement: m }
            })
            .collect();
        let n_avg = self.config.alpha_average_frames;
        let mut tracks = Vec::new();
        for t in self.tracker.tracks() {
            let m = t.detection.as_ref().map(|d| measure(d, &cam, ned_from_cam.as_ref(), min_h));
            let avg = self.alphas.entry(t.id).or_insert_with(|| AlphaAverage::new(n_avg));
            let alpha_mean_rad = m.as_ref().and_then(|m| m.alpha_rad).map(|a| avg.push(a));
            tracks.push(TrackReport {
                id: t.id,
                confirmed: t.confirmed,
                hits: t.hits,
                misses: t.misses,
                position_px: t.position_px(),
                velocity_pxps: t.velocity_pxps(),
                size_px: t.size_px(),
                measurement: m,
                alpha_mean_rad,
            });
        }
        let live: std::collections::BTreeSet<u32> = self.tracker.tracks().iter().map(|t| t.id).collect();
        self.alphas.retain(|id, _| live.contains(id));
        self.last = Some((t_s, ned_from_cam));
        self.frames += 1;
        FrameResult { t_s, detections: reports, tracks, below_horizon, full_frame }
    }
}
