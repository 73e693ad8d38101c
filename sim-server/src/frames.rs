//! Camera frames during a run: the renderer driven by the simulation's truth,
//! written as a PNG sequence, into the telemetry, or as one frame (`saa-sim
//! render`). Ground truth goes with every frame; it never reaches a pipeline.

use crate::error::{Result, SimError};
use crate::intruder::IntruderTruth;
use crate::own_aircraft::OwnTruth;
use crate::scenario::{FramesTo, Scenario};
use base64::Engine;
use nalgebra::Vector3;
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

#[derive(Serialize)]
struct CompressedImage<'a> {
    timestamp: Stamp,
    frame_id: &'a str,
    format: &'static str,
    data: String,
}

#[derive(Serialize)]
struct Stamp {
    sec: u64,
    nsec: u32,
}

pub struct FrameRecorder {
    renderer: Renderer,
    cameras: Vec<Camera>,
    effects: render::SensorEffects,
    seed: u64,
    /// Frames to write; `None` when frames are rendered only for the vision pipeline.
    request: Option<FrameRequest>,
    next: u64,
    /// Frames for the vision pipeline: their period and the next one's index.
    vision_period_s: Option<f64>,
    next_vision: u64,
    frames: u64,
    truth_log: Option<std::io::BufWriter<std::fs::File>>,
    topics: Vec<&'static str>,
    written: Vec<String>,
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
        vision_period_s: Option<f64>,
    ) -> Result<Self> {
        let cameras = s.camera.cameras().map_err(|m| SimError::Setup(format!("camera.{m}")))?;
        let mesh = intruder_mesh(s, scenario_path).map_err(|m| SimError::Setup(format!("render.model: {m}")))?;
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
        // Telemetry topics are static names: one per camera, made once per run.
        let topics =
            cameras.iter().map(|c| &*Box::leak(format!("/camera/{}/image", c.name).into_boxed_str())).collect();
        Ok(Self {
            renderer,
            cameras,
            effects: s.render.sensor.clone(),
            seed,
            request,
            next: 0,
            vision_period_s,
            next_vision: 0,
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

    /// Whether a frame is due at `t_s` (an FDM tick) for writing and for the
    /// vision pipeline; `last` marks the run's final tick.
    pub fn due(&self, t_s: f64, last: bool) -> (bool, bool) {
        let write = self.request.as_ref().is_some_and(|r| match r.schedule {
            FrameSchedule::Every { period_s } => t_s + 1e-9 >= self.next as f64 * period_s,
            FrameSchedule::At { t_s: at } => self.next == 0 && (t_s + 1e-9 >= at || last),
        });
        let vision = self.vision_period_s.is_some_and(|p| t_s + 1e-9 >= self.next_vision as f64 * p);
        (write, vision)
    }

    /// Renders every camera for this instant, writes the frames when `write`,
    /// and returns them.
    pub fn record(
        &mut self,
        t: saa_types::SimTime,
        own: &OwnTruth,
        intruders: &[IntruderTruth],
        (write, vision): (bool, bool),
        log: &mut crate::telemetry::Telemetry,
    ) -> Result<Vec<Frame>> {
        let t_s = t.seconds();
        let pose = BodyPose::from_euler(Vector3::from(own.pos_ned_m), own.euler_rad);
        let poses: Vec<IntruderPose> = intruders.iter().map(IntruderTruth::render_pose).collect();
        let mut frames = self
            .renderer
            .render(&self.cameras, &pose, &poses, t_s)
            .map_err(|e| SimError::Setup(format!("render: {e}")))?;
        for (k, f) in frames.iter_mut().enumerate() {
            self.effects.apply(&mut f.pixels, f.width, f.height, f.color, self.seed, (self.frames << 8) | k as u64);
        }
        if vision {
            self.next_vision += 1;
        }
        let Some(request) = self.request.as_ref().filter(|_| write) else { return Ok(frames) };
        let n = self.frames;
        self.frames += 1;
        self.next += 1;
        let truths: Vec<&render::FrameTruth> = frames.iter().map(|f| &f.truth).collect();
        log.write("/camera/truth", t, &truths)?;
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
                        timestamp: Stamp { sec: t.nanos() / 1_000_000_000, nsec: (t.nanos() % 1_000_000_000) as u32 },
                        frame_id: &f.truth.camera,
                        format: "png",
                        data: base64::engine::general_purpose::STANDARD.encode(png),
                    };
                    // Pixels depend on the adapter (GPU vs CPU rasteriser); the
                    // fingerprint covers the analytic truth, not the image bytes.
                    log.write_foxglove(topic, crate::foxglove::COMPRESSED_IMAGE, t, &msg)?;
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
        Ok(frames)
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
