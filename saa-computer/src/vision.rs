//! The SAA computer's image processing: one detection, segmentation and
//! tracking pipeline (`vision::CameraPipeline`) per camera, and the rotation
//! camera's increments. It gets frames (or, at measurement fidelity,
//! detections) and its own estimate at their capture; never the truth.

use crate::camera::CameraModel;
use crate::own::OwnSnapshot;
use crate::rotation::{RotationComputer, RotationConfig, RotationOutput};
use nalgebra::Matrix3;
use vision::{CameraPipeline, FrameResult, FrameSearch, GrayImage, PipelineConfig};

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
    pub rotation: Option<RotationOutput>,
    /// Measurement fidelity: the synthesised increment (`Some(None)`: none for
    /// this pair), a simulated sensor reading like the detections.
    pub synthetic_rotation: Option<Option<Matrix3<f64>>>,
    pub images: Vec<Option<GrayImage>>,
    /// An external computer's status and guidance for this capture, when it decides.
    pub guidance: Option<crate::computer::ExternalGuidance>,
    /// An external computer's intruder estimates for this capture, when it
    /// estimates (our trackers and filters then do not run).
    pub estimates: Option<Vec<estimator::avoid::Threat>>,
}

/// The SAA computer's image processing: one detection and tracking pipeline
/// per camera and the rotation camera's increments. It gets frames (or, at
/// measurement fidelity, detections) and the own estimate; never the truth.
/// Cameras are processed on `threads` threads; each camera's pipeline is
/// independent, so the results do not depend on how many.
#[derive(Debug)]
pub struct VisionComputer {
    pipelines: Vec<(CameraPipeline, Matrix3<f64>)>,
    rotation: Option<RotationComputer>,
    threads: usize,
}

/// A capture's frame processing, on the camera stage's vision thread: the
/// built-in [`VisionComputer`], or an external computer's detections through
/// our trackers (`crate::external`).
pub trait FrameProcessor: Send {
    /// Every camera's frame (`None`: unusable) with what the computer gave the capture.
    fn process(
        &mut self,
        t_s: f64,
        images: Vec<Option<GrayImage>>,
        input: &crate::CaptureInput,
    ) -> Result<VisionOutput, crate::external::ExternalError>;
    /// An external computer's counts, for the summary.
    fn report(&self) -> Option<crate::external::ExternalReport> {
        None
    }
    /// The run is over.
    fn close(&mut self) {}
}

impl FrameProcessor for VisionComputer {
    fn process(
        &mut self,
        t_s: f64,
        images: Vec<Option<GrayImage>>,
        input: &crate::CaptureInput,
    ) -> Result<VisionOutput, crate::external::ExternalError> {
        Ok(self.process_frames(t_s, images, &input.own))
    }
}

/// One unit of a capture's work.
enum Task<'a> {
    Camera(&'a mut CameraPipeline, Option<&'a GrayImage>, Option<vision::OwnEstimate>),
    Rotation(&'a mut RotationComputer, &'a GrayImage, Option<(Matrix3<f64>, f64)>),
}

enum TaskDone {
    Camera(Option<(FrameResult, f64)>),
    Rotation(RotationOutput),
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
    /// `rotation`: the rotation camera's configuration, when its frames
    /// come as images (synthesised detections carry none).
    pub fn new(
        cameras: &[CameraModel],
        pipeline: &PipelineConfig,
        rotation: Option<&RotationConfig>,
        threads: usize,
    ) -> Self {
        let pipelines =
            cameras.iter().map(|c| (CameraPipeline::new(c.pinhole, pipeline.clone()), c.body_from_cam)).collect();
        Self { pipelines, rotation: rotation.and_then(|r| RotationComputer::new(r, cameras)), threads: threads.max(1) }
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

    /// Detections made elsewhere (an external computer) through the tracker
    /// of each camera that sent a frame, and the rotation camera on the same
    /// frames.
    pub fn process_detected(
        &mut self,
        t_s: f64,
        images: Vec<Option<GrayImage>>,
        detections: Vec<(Vec<vision::Detection>, FrameSearch)>,
        own: &OwnSnapshot,
    ) -> VisionOutput {
        let detections = detections.into_iter().zip(&images).map(|(d, img)| img.as_ref().map(|_| d)).collect();
        let mut out = self.track_detections(t_s, detections, own);
        out.rotation = self.rotation_on(t_s, &images, own);
        out.images = images;
        out
    }

    /// The rotation camera alone on the frames (the own attitude's
    /// increments), when another computer does the intruders.
    pub fn rotation_only(&mut self, t_s: f64, images: Vec<Option<GrayImage>>, own: &OwnSnapshot) -> VisionOutput {
        let cameras = (0..self.pipelines.len()).map(|_| None).collect();
        VisionOutput { cameras, rotation: self.rotation_on(t_s, &images, own), images, ..Default::default() }
    }

    /// The rotation camera's increment on its frame, if it has one.
    fn rotation_on(&mut self, t_s: f64, images: &[Option<GrayImage>], own: &OwnSnapshot) -> Option<RotationOutput> {
        let k = self.rotation.as_ref()?.camera_index();
        let img = images.get(k)?.as_ref()?;
        let own_cam = self.pipelines.get(k).and_then(|(_, b)| own.camera(b));
        Some(self.rotation.as_mut()?.process(t_s, img, own_cam.map(|o| (o.ned_from_cam, o.height_agl_m))))
    }

    /// Measurement fidelity: every camera's synthesised detections through its tracker.
    pub fn process_detections(
        &mut self,
        t_s: f64,
        detections: Vec<Vec<vision::Detection>>,
        own: &OwnSnapshot,
    ) -> VisionOutput {
        let detections = detections.into_iter().map(|d| Some((d, FrameSearch::default()))).collect();
        self.track_detections(t_s, detections, own)
    }

    /// Each camera's detections (`None`: no frame) through its tracker.
    fn track_detections(
        &mut self,
        t_s: f64,
        detections: Vec<Option<(Vec<vision::Detection>, FrameSearch)>>,
        own: &OwnSnapshot,
    ) -> VisionOutput {
        let mut out = VisionOutput::default();
        for ((pipe, body_from_cam), camera) in self.pipelines.iter_mut().zip(detections) {
            let Some((d, search)) = camera else {
                out.cameras.push(None);
                continue;
            };
            let own_est = own.camera(body_from_cam);
            let result = pipe.process_detections(d, search, t_s, own_est.as_ref());
            out.cameras.push(Some(CameraOutput { result, ned_from_cam: own_est.map(|o| o.ned_from_cam), ms: None }));
        }
        out
    }
}
