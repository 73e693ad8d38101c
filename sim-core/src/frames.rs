//! Camera frames during a run: the renderer driven by the simulation's truth,
//! written as a PNG sequence, into the telemetry, or as one frame (`saa-sim
//! render`). Ground truth goes with every frame; it never reaches a pipeline.

use crate::error::{Result, SimError};
use crate::scenario::{FramesTo, Scenario};
use render::{BodyPose, Camera, Frame, IntruderPose, Mesh, Renderer};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Where the frames go.
#[derive(Debug, Clone)]
pub enum FrameSink {
    /// `DIR/<camera>/<n>.png` and `DIR/truth.jsonl`.
    Sequence(PathBuf),
    /// Into the telemetry (`/camera/<name>/image`, `/camera/truth`).
    Telemetry,
    /// One instant: `FILE.png` + `FILE.json` for one camera, else
    /// `FILE-<camera>.png` + `.json` per camera.
    Single(PathBuf),
}

/// When frames are due.
#[derive(Debug, Clone, Copy)]
pub enum FrameSchedule {
    Every { period_s: f64 },
    At { t_s: f64 },
}

/// What a run renders: built from the scenario, or by `saa-sim render`.
#[derive(Debug, Clone)]
pub struct FrameRequest {
    pub schedule: FrameSchedule,
    pub sink: FrameSink,
}

impl FrameRequest {
    /// The scenario's `[render]` frames, if any.
    pub fn from_scenario(s: &Scenario, out_dir: &Path) -> Option<Self> {
        (s.render.frames_hz > 0.0).then(|| Self {
            schedule: FrameSchedule::Every { period_s: 1.0 / s.render.frames_hz },
            sink: match s.render.frames_to {
                FramesTo::Png => FrameSink::Sequence(out_dir.join("frames")),
                FramesTo::Mcap => FrameSink::Telemetry,
            },
        })
    }
}

/// Frame bookkeeping for the summary.
#[derive(Debug, Clone, Serialize)]
pub struct FramesReport {
    pub adapter: String,
    pub cameras: Vec<String>,
    pub frames: u64,
    /// Where they went: a folder, "telemetry", or the files of one instant.
    pub written_to: Vec<String>,
}

/// A camera image for the telemetry (Foxglove's CompressedImage, PNG).
pub type CompressedImage = foxglove::messages::CompressedImage;

pub struct FrameRecorder {
    renderer: Renderer,
    cameras: Vec<Camera>,
    effects: render::SensorEffects,
    seed: u64,
    /// Frames to write; `None` when frames are rendered only for the vision pipeline.
    request: Option<FrameRequest>,
    frames: u64,
    truth_log: Option<std::io::BufWriter<std::fs::File>>,
    topics: Vec<String>,
    written: Vec<String>,
}

/// When frames are due: for writing (the request's schedule) and for the
/// vision pipeline (its period). Kept by the loop, which decides captures.
#[derive(Debug, Clone)]
pub struct CaptureSchedule {
    write: Option<FrameSchedule>,
    next_write: u64,
    vision_period_s: Option<f64>,
    next_vision: u64,
}

impl CaptureSchedule {
    pub fn new(request: Option<&FrameRequest>, vision_period_s: Option<f64>) -> Self {
        Self { write: request.map(|r| r.schedule), next_write: 0, vision_period_s, next_vision: 0 }
    }

    /// Whether a frame is due at `t_s` (an FDM tick) for writing and for the
    /// vision pipeline; `last` marks the run's final tick.
    pub fn due(&self, t_s: f64, last: bool) -> (bool, bool) {
        let write = self.write.is_some_and(|s| match s {
            FrameSchedule::Every { period_s } => t_s + 1e-9 >= self.next_write as f64 * period_s,
            FrameSchedule::At { t_s: at } => self.next_write == 0 && (t_s + 1e-9 >= at || last),
        });
        let vision = self.vision_period_s.is_some_and(|p| t_s + 1e-9 >= self.next_vision as f64 * p);
        (write, vision)
    }

    /// A capture at the instant `due` said, taken or dropped.
    pub fn advance(&mut self, (write, vision): (bool, bool)) {
        self.next_write += u64::from(write);
        self.next_vision += u64::from(vision);
    }

    /// The shortest period between captures, s (`None`: no capture ever).
    pub fn min_period_s(&self) -> Option<f64> {
        let w = match self.write {
            Some(FrameSchedule::Every { period_s }) => Some(period_s),
            _ => None,
        };
        match (w, self.vision_period_s) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }
}

/// One instant's frames, and the images for the telemetry when written there.
#[derive(Debug)]
pub struct Recorded {
    pub frames: Vec<Frame>,
    /// Whether the frames were written (their truth goes into the telemetry).
    pub written: bool,
    /// (topic, image) for `FrameSink::Telemetry`.
    pub images: Vec<(String, CompressedImage)>,
}

impl std::fmt::Debug for FrameRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameRecorder").field("renderer", &self.renderer).field("frames", &self.frames).finish()
    }
}

/// The intruder mesh of a scenario: its OBJ (relative to the scenario file) or the built-in C172.
pub fn intruder_mesh(s: &Scenario, scenario_path: &Path) -> std::result::Result<Mesh, String> {
    let span = s.intruders.first().map_or(11.0, |i| i.wingspan_m);
    let length = s.intruders.first().map_or(8.25, |i| i.length_m);
    match &s.render.model {
        None => Ok(Mesh::cessna172(span, length)),
        Some(p) => {
            let path =
                if p.is_absolute() { p.clone() } else { scenario_path.parent().unwrap_or(Path::new(".")).join(p) };
            Mesh::load_obj(&path, s.render.model_axes, span).map_err(|e| e.to_string())
        }
    }
}

impl FrameRecorder {
    /// `ground_down_m`: the ground's NED down coordinate in the run's frame.
    pub fn new(
        s: &Scenario,
        scenario_path: &Path,
        seed: u64,
        ground_down_m: f64,
        request: Option<FrameRequest>,
    ) -> Result<Self> {
        let cameras = s.camera.cameras().map_err(|m| SimError::Setup(format!("camera.{m}")))?;
        let mesh = intruder_mesh(s, scenario_path)
            .map_err(|message| SimError::Field { field: "render.model".into(), message })?;
        let renderer = Renderer::new(&s.scene, seed, mesh, ground_down_m).map_err(|e| {
            SimError::Setup(format!(
                "renderer: {e} (the cameras need a GPU or Mesa's lavapipe: scripts/setup-render installs it; \
                     `--no-vision` runs without cameras)"
            ))
        })?;
        let mut truth_log = None;
        if let Some(FrameRequest { sink: FrameSink::Sequence(dir), .. }) = &request {
            for c in &cameras {
                let d = dir.join(&c.name);
                std::fs::create_dir_all(&d).map_err(|source| SimError::Io { path: d.clone(), source })?;
            }
            let p = dir.join("truth.jsonl");
            let f = std::fs::File::create(&p).map_err(|source| SimError::Io { path: p, source })?;
            truth_log = Some(std::io::BufWriter::new(f));
        }
        let topics = cameras.iter().map(|c| format!("/camera/{}/image", c.name)).collect();
        Ok(Self {
            renderer,
            cameras,
            effects: s.render.sensor.clone(),
            seed,
            request,
            frames: 0,
            truth_log,
            topics,
            written: Vec::new(),
        })
    }

    pub fn adapter(&self) -> String {
        self.renderer.adapter_name()
    }

    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// Renders every camera at `pose` for this instant, writes the frames
    /// when `write` (files here; telemetry images returned), and returns them.
    pub fn record(
        &mut self,
        t: saa_types::SimTime,
        pose: &BodyPose,
        poses: &[IntruderPose],
        write: bool,
    ) -> Result<Recorded> {
        let t_s = t.seconds();
        let mut frames = self
            .renderer
            .render(&self.cameras, pose, poses, t_s)
            .map_err(|e| SimError::Setup(format!("render: {e}")))?;
        for (k, f) in frames.iter_mut().enumerate() {
            self.effects.apply(&mut f.pixels, f.width, f.height, f.color, self.seed, (self.frames << 8) | k as u64);
        }
        let mut images = Vec::new();
        let Some(request) = self.request.as_ref().filter(|_| write) else {
            return Ok(Recorded { frames, written: false, images });
        };
        let n = self.frames;
        self.frames += 1;
        let truths: Vec<&render::FrameTruth> = frames.iter().map(|f| &f.truth).collect();
        match &request.sink {
            FrameSink::Sequence(dir) => {
                for f in &frames {
                    let p = dir.join(&f.truth.camera).join(format!("{n:06}.png"));
                    save(f, &p)?;
                }
                if let Some(w) = &mut self.truth_log {
                    let line = serde_json::to_string(&truths).map_err(|e| SimError::Setup(e.to_string()))?;
                    writeln!(w, "{line}").map_err(|source| SimError::Io { path: dir.join("truth.jsonl"), source })?;
                }
                if self.written.is_empty() {
                    self.written.push(dir.display().to_string());
                }
            }
            FrameSink::Telemetry => {
                for (f, topic) in frames.iter().zip(&self.topics) {
                    let png = f.png_bytes().map_err(|e| SimError::Setup(e.to_string()))?;
                    let msg = CompressedImage {
                        timestamp: Some(crate::foxglove_views::timestamp(t)),
                        frame_id: f.truth.camera.clone(),
                        format: "png".into(),
                        data: png.into(),
                    };
                    images.push((topic.clone(), msg));
                }
                if self.written.is_empty() {
                    self.written.push("telemetry".into());
                }
            }
            FrameSink::Single(path) => {
                let single = frames.len() == 1;
                for f in &frames {
                    let png = if single { path.clone() } else { suffixed(path, &f.truth.camera) };
                    save(f, &png)?;
                    let json = png.with_extension("json");
                    let text = serde_json::to_string_pretty(&f.truth).map_err(|e| SimError::Setup(e.to_string()))?;
                    std::fs::write(&json, text).map_err(|source| SimError::Io { path: json.clone(), source })?;
                    self.written.push(png.display().to_string());
                    self.written.push(json.display().to_string());
                }
            }
        }
        Ok(Recorded { frames, written: true, images })
    }

    /// What was written; `None` when frames went only to the vision pipeline.
    pub fn finish(mut self) -> Result<Option<FramesReport>> {
        if self.request.is_none() {
            return Ok(None);
        }
        if let Some(w) = &mut self.truth_log {
            w.flush().map_err(|source| SimError::Io { path: PathBuf::from("frames/truth.jsonl"), source })?;
        }
        Ok(Some(FramesReport {
            adapter: self.renderer.adapter_name(),
            cameras: self.cameras.iter().map(|c| c.name.clone()).collect(),
            frames: self.frames,
            written_to: self.written,
        }))
    }
}

fn suffixed(path: &Path, camera: &str) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "frame".into());
    let ext = path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_else(|| "png".into());
    path.with_file_name(format!("{stem}-{camera}.{ext}"))
}

fn save(f: &Frame, path: &Path) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| SimError::Io { path: dir.to_owned(), source })?;
    }
    f.save_png(path).map_err(|e| SimError::Setup(e.to_string()))
}
