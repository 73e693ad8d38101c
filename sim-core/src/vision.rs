//! The vision in a run, the simulation's side: `[vision]` (when the SAA
//! computer's vision runs and how), and the scoring of what it returned
//! (`saa_computer::VisionOutput`) against the truth of each capture:
//! detections, tracks, first detection, calibration bins, crops.

use crate::intruder::IntruderTruth;
use nalgebra::{Matrix3, Vector3};
use render::Camera;
use saa_computer::{CameraModel, VisionOutput};
use serde::{Deserialize, Serialize};
use vision::{FrameResult, GrayImage, PinholeCamera};

pub use crate::scenario::vision_config::{Fidelity, VisionConfig};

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
    /// The cameras' names.
    cameras: Vec<String>,
    report: VisionReport,
    scoring: Vec<Scoring>,
    /// Track (camera index, id) → ever confirmed, ever on an intruder.
    tracks: std::collections::BTreeMap<(usize, u32), (bool, bool)>,
    times_ms: Vec<f64>,
    topics: Vec<String>,
    /// `/camera/<name>/annotations`: the results drawn on the images.
    annotation_topics: Vec<String>,
    rotation: Option<crate::camera_rotation::CameraRotation>,
    snapshots: Option<Snapshots>,
}

/// The rig's cameras as the SAA computer knows them: calibration and mount.
pub fn camera_models(cameras: &[Camera]) -> Vec<CameraModel> {
    cameras
        .iter()
        .map(|c| {
            let k = &c.intrinsics;
            CameraModel {
                name: c.name.clone(),
                pinhole: PinholeCamera { width: c.width, height: c.height, fx: k.fx, fy: k.fy, cx: k.cx, cy: k.cy },
                body_from_cam: c.cam_from_body().transpose(),
                colour: c.color == render::ColorMode::Rgb,
            }
        })
        .collect()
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
    pub fn new(cameras: &[CameraModel], cfg: &VisionConfig, intruder_names: &[String]) -> Self {
        Self {
            cameras: cameras.iter().map(|c| c.name.clone()).collect(),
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
            annotation_topics: cameras.iter().map(|c| format!("/camera/{}/annotations", c.name)).collect(),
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

    /// What the SAA computer's vision returned for one capture: logged,
    /// counted and scored against the truth of its capture instant
    /// (`truths`: per camera; `intruders`).
    pub fn take(
        &mut self,
        t: saa_types::SimTime,
        truths: &[render::FrameTruth],
        out: &VisionOutput,
        intruders: &[IntruderTruth],
        log: &mut crate::telemetry::Telemetry,
    ) -> crate::error::Result<()> {
        let t_s = t.seconds();
        if let (Some(rot), Some(r)) = (&mut self.rotation, &out.rotation)
            && let Some(truth) = truths.get(rot.camera_index())
        {
            let truth_pose = Matrix3::from_fn(|i, j| truth.pose.cam_from_ned[i][j]);
            rot.score(t, r, truth_pose, log)?;
        }
        for (k, (cam, truth)) in out.cameras.iter().zip(truths).enumerate() {
            let Some(cam) = cam else { continue };
            if let Some(ms) = cam.ms {
                self.times_ms.push(ms);
            }
            let confirmed_before = self.first_confirmed_t_s().is_some();
            if !self.camera_done(k, t, truth, &cam.result, intruders, log)? {
                continue;
            }
            if let Some(img) = out.images.get(k).and_then(Option::as_ref) {
                self.snapshot(k, t_s, confirmed_before, img, Some(&cam.result), truth);
            }
        }
        Ok(())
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

    /// Logs, counts and scores one camera's result; whether the camera is the rig's.
    fn camera_done(
        &mut self,
        k: usize,
        t: saa_types::SimTime,
        truth: &render::FrameTruth,
        result: &FrameResult,
        intruders: &[IntruderTruth],
        log: &mut crate::telemetry::Telemetry,
    ) -> crate::error::Result<bool> {
        let Some(name) = self.cameras.get(k) else { return Ok(false) };
        // Image bytes depend on the adapter, and so does what is seen in
        // them: like the images, the results stay out of the fingerprint.
        log.write_unhashed(&self.topics[k], t, &VisionLog { camera: name, result })?;
        let annotations = crate::foxglove_views::image_annotations(t, result, truth);
        log.write_foxglove(&self.annotation_topics[k], t, &annotations)?;
        self.report.frames += 1;
        self.report.detections += result.detections.len() as u64;
        score(&mut self.report, &mut self.scoring, &mut self.tracks, k, name, truth, result, intruders);
        Ok(true)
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
