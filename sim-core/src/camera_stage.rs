//! The camera and vision stage of a run, off the loop's thread.
//!
//! A capture at simulation time t is decided by the loop (the truth at t
//! positions the renderer; the SAA computer's own estimate at t goes to the
//! vision), rendered on the render thread and processed on the vision thread
//! while the loop goes on. Its outputs take effect at t + L, L being the SAA
//! computer's modelled processing latency (`[vision] latency_s`):
//!
//! - unpaced, the loop waits at t + L for them, so the telemetry does not
//!   depend on thread timing or on how many threads the vision uses;
//! - with `--realtime` the loop never waits: an output not ready at t + L is
//!   late (counted; it takes effect when it comes), and a capture that would
//!   put more than `1 + ⌈L / period⌉` captures in flight is dropped (counted),
//!   as a real camera pipeline drops frames when it falls behind. The stage's
//!   threads then run at the lowest priority, so the loop wins the CPU.
//!
//! Measurement fidelity synthesises detections from the geometry on the
//! loop's thread (it is cheap), with the same latency.

use crate::error::{Result, SimError};
use crate::frames::{CaptureSchedule, CompressedImage, FrameRecorder, FramesReport};
use crate::intruder::IntruderTruth;
use crate::measured::MeasuredCameras;
use crate::own_aircraft::OwnTruth;
use nalgebra::Vector3;
use render::{BodyPose, FrameTruth, IntruderPose};
use saa_computer::external::ExternalReport;
use saa_computer::{CaptureInput, FrameProcessor, SaaComputer, VisionComputer, VisionOutput};
use saa_types::SimTime;
use serde::Serialize;
use std::collections::VecDeque;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, TryRecvError, channel};
use std::thread::JoinHandle;
use std::time::Duration;

/// How the stage runs.
#[derive(Debug, Clone, Copy)]
pub struct StageOptions {
    /// The SAA computer's processing latency L, s.
    pub latency_s: f64,
    /// Threads a capture's cameras may use on the vision thread.
    pub vision_threads: usize,
    /// Paced to the wall clock: never wait, count late and dropped captures.
    pub realtime: bool,
    /// Wall time added to each rendered capture's vision (a slower computer).
    pub extra_compute: Duration,
}

/// The stage's counts in `summary.json` (`saa_pipeline`).
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageReport {
    /// The graphics adapter that rendered the frames (none at measurement
    /// fidelity). The telemetry hash holds per adapter: another rasteriser's
    /// pixels can move a detection, so compare hashes only where this agrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapter: Option<String>,
    pub latency_s: f64,
    pub vision_threads: usize,
    /// Captures taken (rendered or synthesised).
    pub captures: u64,
    /// Captures dropped because the pipeline was behind (`--realtime` only).
    pub dropped: u64,
    /// Outputs not ready at t + L (`--realtime` only), and the worst delay past it, s.
    pub late: u64,
    pub max_late_s: f64,
    /// Captures still in flight when the run ended (their vision output never took effect).
    pub unfinished: u64,
    /// Of those, given up without waiting (`--realtime`, a computer more than
    /// latency + 1 s behind at the end): their frames' truth is not in the log.
    pub abandoned: u64,
}

/// What the simulation keeps of one capture for scoring: the truth at t.
#[derive(Debug, Clone)]
pub struct CaptureTruth {
    pub own_pos_ned_m: Vector3<f64>,
    pub own_vel_ned_mps: Vector3<f64>,
    pub intruders: Vec<IntruderTruth>,
}

/// What a finished stage hands back.
#[derive(Debug)]
pub struct StageEnd {
    /// Captures still in flight at the end.
    pub rest: Vec<Completed>,
    pub frames: Option<FramesReport>,
    pub report: StageReport,
    /// An external SAA computer's counts.
    pub external: Option<ExternalReport>,
}

/// A capture whose outputs take effect now.
#[derive(Debug)]
pub struct Completed {
    pub t: SimTime,
    /// Every camera's truth at the capture.
    pub truths: Vec<FrameTruth>,
    /// The frames were written (their truth goes into the telemetry).
    pub written: bool,
    /// Images for the telemetry (`FrameSink::Telemetry`).
    pub images: Vec<(String, CompressedImage)>,
    /// The vision's output, when the capture was for the vision.
    pub vision: Option<VisionOutput>,
    pub truth: CaptureTruth,
}

/// A capture for the render thread.
struct RenderJob {
    seq: u64,
    t: SimTime,
    pose: BodyPose,
    intruders: Vec<IntruderPose>,
    write: bool,
    /// The own estimate for the vision (`None`: not for the vision).
    vision: Option<CaptureInput>,
}

/// A rendered capture for the vision thread.
struct VisionJob {
    seq: u64,
    t: SimTime,
    rendered: Result<crate::frames::Recorded>,
    vision: Option<CaptureInput>,
}

/// What the workers made of one capture.
struct Processed {
    truths: Vec<FrameTruth>,
    written: bool,
    images: Vec<(String, CompressedImage)>,
    vision: Option<VisionOutput>,
}

/// What the workers hand back for one capture.
struct Done {
    seq: u64,
    result: Result<Processed>,
}

struct InFlight {
    seq: u64,
    t: SimTime,
    due_t_s: f64,
    truth: CaptureTruth,
    done: Option<Done>,
    late: bool,
}

/// Where captures are processed.
enum Workers {
    /// Render and vision threads.
    Rendered {
        jobs: Option<Sender<RenderJob>>,
        done: Receiver<Done>,
        render: Option<JoinHandle<Result<Option<FramesReport>>>>,
        vision: Option<JoinHandle<Option<ExternalReport>>>,
    },
    /// Synthesised detections through the trackers, on the loop's thread.
    /// Their outputs are done at the capture; only their effect waits.
    Measured { cameras: Box<MeasuredCameras>, vision: Box<VisionComputer> },
}

/// The camera and vision stage.
pub struct CameraStage {
    schedule: CaptureSchedule,
    workers: Workers,
    opts: StageOptions,
    max_in_flight: usize,
    in_flight: VecDeque<InFlight>,
    next_seq: u64,
    report: StageReport,
    adapter: Option<String>,
}

impl std::fmt::Debug for CameraStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CameraStage").field("report", &self.report).finish()
    }
}

/// Lowers the calling thread's priority (and so that of the threads it
/// starts, lavapipe's rasteriser included) below the loop's: Linux's
/// SCHED_IDLE, which any runnable normal thread preempts at once (nice 19
/// alone left the loop's wake-ups a few ms late under load).
fn yield_to_the_loop() {
    use thread_priority::unix::{
        NormalThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy, thread_native_id,
    };
    let idle = ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle);
    if let Err(e) = set_thread_priority_and_policy(thread_native_id(), thread_priority::ThreadPriority::Min, idle) {
        tracing::warn!("camera stage: cannot lower the worker's priority: {e:?}");
    }
}

impl CameraStage {
    /// Rendered frames: `build` makes the recorder on the render thread (so
    /// that the renderer's own threads share its priority); `vision` is the
    /// SAA computer's vision, when the frames feed it.
    pub fn rendered(
        build: impl FnOnce() -> Result<FrameRecorder> + Send + 'static,
        schedule: CaptureSchedule,
        vision: Option<Box<dyn FrameProcessor>>,
        opts: StageOptions,
    ) -> Result<Self> {
        let (job_tx, job_rx) = channel::<RenderJob>();
        let (vjob_tx, vjob_rx) = channel::<VisionJob>();
        let (done_tx, done_rx) = channel::<Done>();
        let (ready_tx, ready_rx) = channel::<Result<String>>();
        let realtime = opts.realtime;
        let render = std::thread::Builder::new()
            .name("saa-render".into())
            .spawn(move || {
                if realtime {
                    yield_to_the_loop();
                }
                let mut rec = match build() {
                    Ok(rec) => {
                        let _ = ready_tx.send(Ok(rec.adapter()));
                        rec
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return Ok(None);
                    }
                };
                for job in job_rx {
                    let rendered = rec.record(job.t, &job.pose, &job.intruders, job.write);
                    let vjob = VisionJob { seq: job.seq, t: job.t, rendered, vision: job.vision };
                    if vjob_tx.send(vjob).is_err() {
                        break;
                    }
                }
                rec.finish()
            })
            .map_err(|e| SimError::Setup(format!("camera stage: cannot start the render thread: {e}")))?;
        let vision_thread = std::thread::Builder::new()
            .name("saa-vision".into())
            .spawn(move || {
                if realtime {
                    yield_to_the_loop();
                }
                let mut vision = vision;
                let extra = opts.extra_compute;
                for job in vjob_rx {
                    let result = job.rendered.and_then(|rec| vision_of(job.t, rec, job.vision, vision.as_mut()));
                    if !extra.is_zero() {
                        std::thread::sleep(extra);
                    }
                    if done_tx.send(Done { seq: job.seq, result }).is_err() {
                        break;
                    }
                }
                let mut vision = vision?;
                vision.close();
                vision.report()
            })
            .map_err(|e| SimError::Setup(format!("camera stage: cannot start the vision thread: {e}")))?;
        let adapter = match ready_rx.recv() {
            Ok(Ok(adapter)) => adapter,
            Ok(Err(e)) => {
                drop(job_tx);
                let _ = render.join();
                let _ = vision_thread.join();
                return Err(e);
            }
            Err(_) => return Err(SimError::Setup("camera stage: the render thread stopped while starting".into())),
        };
        let workers =
            Workers::Rendered { jobs: Some(job_tx), done: done_rx, render: Some(render), vision: Some(vision_thread) };
        Ok(Self::with(schedule, workers, opts, Some(adapter)))
    }

    /// Measurement fidelity: detections synthesised from the geometry.
    pub fn measured(cameras: MeasuredCameras, vision: VisionComputer, vision_rate_hz: f64, opts: StageOptions) -> Self {
        let schedule = CaptureSchedule::new(None, Some(1.0 / vision_rate_hz));
        let workers = Workers::Measured { cameras: Box::new(cameras), vision: Box::new(vision) };
        Self::with(schedule, workers, opts, None)
    }

    fn with(schedule: CaptureSchedule, workers: Workers, opts: StageOptions, adapter: Option<String>) -> Self {
        let period_s = schedule.min_period_s().unwrap_or(f64::INFINITY);
        let behind = (opts.latency_s / period_s - 1e-9).ceil().max(0.0);
        let max_in_flight = 1 + if behind.is_finite() { behind as usize } else { 0 };
        let report = StageReport {
            adapter: adapter.clone(),
            latency_s: opts.latency_s,
            vision_threads: opts.vision_threads,
            ..Default::default()
        };
        Self { schedule, workers, opts, max_in_flight, in_flight: VecDeque::new(), next_seq: 0, report, adapter }
    }

    /// The graphics adapter (rendered frames only).
    pub fn adapter(&self) -> Option<&str> {
        self.adapter.as_deref()
    }

    /// Takes a capture at this FDM tick when one is due (`last`: the run's
    /// final tick), or drops it when the pipeline is behind (`--realtime`).
    /// A capture for the vision is announced to the SAA computer, whose own
    /// estimate at the capture goes with the frames.
    pub fn capture(
        &mut self,
        t: SimTime,
        last: bool,
        own_truth: &OwnTruth,
        intruders: &[IntruderTruth],
        computer: &mut dyn SaaComputer,
    ) -> Result<()> {
        let t_s = t.seconds();
        let due = self.schedule.due(t_s, last);
        if !(due.0 || due.1) {
            return Ok(());
        }
        self.schedule.advance(due);
        if self.opts.realtime && self.in_flight.len() >= self.max_in_flight {
            self.report.dropped += 1;
            return Ok(());
        }
        self.report.captures += 1;
        let seq = self.next_seq;
        self.next_seq += 1;
        let truth = CaptureTruth {
            own_pos_ned_m: Vector3::from(own_truth.pos_ned_m),
            own_vel_ned_mps: Vector3::from(own_truth.vel_ned_mps),
            intruders: intruders.to_vec(),
        };
        let done = match &mut self.workers {
            Workers::Rendered { jobs, .. } => {
                let job = RenderJob {
                    seq,
                    t,
                    pose: BodyPose::from_euler(Vector3::from(own_truth.pos_ned_m), own_truth.euler_rad),
                    intruders: intruders.iter().map(IntruderTruth::render_pose).collect(),
                    write: due.0,
                    vision: due.1.then(|| computer.capture(t)),
                };
                let sent = jobs.as_ref().is_some_and(|j| j.send(job).is_ok());
                if !sent {
                    return Err(self.stopped());
                }
                None
            }
            Workers::Measured { cameras, vision } => {
                let m = cameras.frame(t_s, own_truth, intruders);
                let (truths, detections): (Vec<FrameTruth>, Vec<_>) =
                    m.frames.into_iter().map(|f| (f.truth, f.detections)).unzip();
                let mut out = vision.process_detections(t_s, detections, &computer.capture(t).own);
                out.synthetic_rotation = m.rotation;
                let processed = Processed { truths, written: false, images: Vec::new(), vision: Some(out) };
                Some(Done { seq, result: Ok(processed) })
            }
        };
        let due_t_s = t_s + self.opts.latency_s;
        self.in_flight.push_back(InFlight { seq, t, due_t_s, truth, done, late: false });
        Ok(())
    }

    /// The captures whose outputs take effect at `t_s`, in capture order.
    pub fn collect(&mut self, t_s: f64) -> Result<Vec<Completed>> {
        let mut out = Vec::new();
        while let Some(front) = self.in_flight.front()
            && front.due_t_s <= t_s + 1e-9
        {
            let seq = front.seq;
            if self.in_flight[0].done.is_none() {
                if self.opts.realtime {
                    self.poll()?;
                } else {
                    self.wait_for(seq)?;
                }
            }
            let front = &mut self.in_flight[0];
            if front.done.is_none() {
                // Real time: not ready at t + L; later captures wait behind it.
                if !front.late {
                    front.late = true;
                    self.report.late += 1;
                }
                break;
            }
            if front.late {
                self.report.max_late_s = self.report.max_late_s.max(t_s - front.due_t_s);
            }
            if let Some(f) = self.in_flight.pop_front() {
                out.push(completed(f)?);
            }
        }
        Ok(out)
    }

    /// Ends the stage: waits for what is in flight, stops the threads. The
    /// captures still in flight come back (their frames' truth belongs in the
    /// telemetry; their vision output is past the run's end), and so does an
    /// external SAA computer's report.
    pub fn finish(mut self) -> Result<StageEnd> {
        if self.opts.realtime && !self.drain_within(Duration::from_secs_f64(self.opts.latency_s + 1.0))? {
            // A starved or slow computer: what is still in flight is given up
            // (the threads end on their own), so the run ends on time.
            self.report.unfinished += self.in_flight.len() as u64;
            self.report.abandoned = self.in_flight.len() as u64;
            return Ok(StageEnd { rest: Vec::new(), frames: None, report: self.report, external: None });
        }
        let mut rest = Vec::new();
        while let Some(seq) = self.in_flight.front().map(|f| f.seq) {
            if self.in_flight[0].done.is_none() {
                self.wait_for(seq)?;
            }
            if let Some(f) = self.in_flight.pop_front() {
                self.report.unfinished += 1;
                match completed(f) {
                    Ok(c) => rest.push(c),
                    // A lost external computer: the run says so already.
                    Err(SimError::SaaComputer(_)) => {}
                    Err(e) => return Err(e),
                }
            }
        }
        let (frames, external) = match &mut self.workers {
            Workers::Rendered { jobs, render, vision, .. } => {
                jobs.take();
                let frames = render.take().map(|h| h.join());
                let external = match vision.take() {
                    Some(v) => {
                        v.join().map_err(|_| SimError::Setup("camera stage: the vision thread failed".into()))?
                    }
                    None => None,
                };
                let frames = match frames {
                    Some(Ok(r)) => r?,
                    Some(Err(_)) => return Err(SimError::Setup("camera stage: the render thread failed".into())),
                    None => None,
                };
                (frames, external)
            }
            Workers::Measured { .. } => (None, None),
        };
        Ok(StageEnd { rest, frames, report: self.report, external })
    }

    /// Real time: waits at most `limit` of wall time for every capture in
    /// flight to come back; whether they all did.
    fn drain_within(&mut self, limit: Duration) -> Result<bool> {
        #[allow(clippy::disallowed_methods)] // wall time: how long a real-time run's end may wait
        let until = std::time::Instant::now() + limit;
        loop {
            self.poll()?;
            if self.in_flight.iter().all(|f| f.done.is_some()) {
                return Ok(true);
            }
            #[allow(clippy::disallowed_methods)]
            let now = std::time::Instant::now();
            let Workers::Rendered { done, .. } = &mut self.workers else { return Ok(true) };
            match done.recv_timeout(until.saturating_duration_since(now)) {
                Ok(d) => self.file(d),
                Err(RecvTimeoutError::Timeout) => return Ok(false),
                Err(RecvTimeoutError::Disconnected) => return Err(self.stopped()),
            }
        }
    }

    /// Files every finished capture that has come back, without waiting.
    fn poll(&mut self) -> Result<()> {
        loop {
            let Workers::Rendered { done, .. } = &mut self.workers else { return Ok(()) };
            let done = match done.try_recv() {
                Ok(d) => d,
                Err(TryRecvError::Empty) => return Ok(()),
                Err(TryRecvError::Disconnected) => return Err(self.stopped()),
            };
            self.file(done);
        }
    }

    /// Waits until capture `seq` is back.
    fn wait_for(&mut self, seq: u64) -> Result<()> {
        while self.in_flight.iter().any(|f| f.seq == seq && f.done.is_none()) {
            let Workers::Rendered { done, .. } = &mut self.workers else {
                return Err(SimError::Setup(format!("camera stage: capture {seq} was never taken")));
            };
            let done = match done.recv() {
                Ok(d) => d,
                Err(_) => return Err(self.stopped()),
            };
            self.file(done);
        }
        Ok(())
    }

    fn file(&mut self, done: Done) {
        if let Some(f) = self.in_flight.iter_mut().find(|f| f.seq == done.seq) {
            f.done = Some(done);
        }
    }

    /// The error of a worker that is gone: its own, when it said one.
    fn stopped(&mut self) -> SimError {
        if let Workers::Rendered { render, .. } = &mut self.workers
            && let Some(h) = render.take()
            && let Ok(Err(e)) = h.join()
        {
            return e;
        }
        SimError::Setup("camera stage: a worker thread stopped".into())
    }
}

/// The vision thread's work on one rendered capture.
fn vision_of(
    t: SimTime,
    rec: crate::frames::Recorded,
    own: Option<CaptureInput>,
    vision: Option<&mut Box<dyn FrameProcessor>>,
) -> Result<Processed> {
    let Some((own, vision)) = own.zip(vision) else {
        let truths = rec.frames.into_iter().map(|f| f.truth).collect();
        return Ok(Processed { truths, written: rec.written, images: rec.images, vision: None });
    };
    let mut own = own;
    let mut truths = Vec::with_capacity(rec.frames.len());
    let mut images = Vec::with_capacity(rec.frames.len());
    // The frames are consumed: a gray frame's pixels become the image without
    // a copy; a colour frame's go on beside its luma.
    for frame in rec.frames {
        let (w, h) = (frame.width as usize, frame.height as usize);
        let (image, rgb) = match frame.color {
            render::ColorMode::Gray => (vision::GrayImage::from_vec(w, h, frame.pixels), None),
            render::ColorMode::Rgb => (vision::GrayImage::from_rgb(w, h, &frame.pixels), Some(frame.pixels)),
        };
        images.push(image);
        own.rgb.push(rgb);
        truths.push(frame.truth);
    }
    let vision = Some(vision.process(t.seconds(), images, &own)?);
    Ok(Processed { truths, written: rec.written, images: rec.images, vision })
}

fn completed(f: InFlight) -> Result<Completed> {
    let Some(done) = f.done else {
        return Err(SimError::Setup(format!("camera stage: capture {} is not back", f.seq)));
    };
    let p = done.result?;
    Ok(Completed { t: f.t, truths: p.truths, written: p.written, images: p.images, vision: p.vision, truth: f.truth })
}

/// Threads for the vision's cameras by default: the machine's.
pub fn default_vision_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
