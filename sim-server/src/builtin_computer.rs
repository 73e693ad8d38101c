//! `saa-sim saa-computer`: the built-in thesis vision (detection,
//! segmentation and tracking per camera) served as an external SAA computer
//! over docs/saa-protocol.md, through the `saa-client` crate. It proves the
//! protocol carries what the thesis chain needs: flown with
//! `--saa external:ADDR`, a run's telemetry is the built-in run's, hash for
//! hash. It also lets the vision run on another machine.
//!
//! The camera models come from the simulator's hello; the detector and
//! tracker settings from the scenario given here (the computer's own
//! configuration, as a companion computer has its own).

use anyhow::{Context, Result};
use saa_client::{CameraDetections, Capture, FrameTransport, Listener, Message, Session};
use saa_computer::{CameraModel, OwnSnapshot, VisionComputer};
use std::path::Path;
use vision::{Detection, GrayImage, PinholeCamera, PipelineConfig, Polarity};

/// The name this computer gives in its hello (and the summary shows).
pub const NAME: &str = "saa-sim builtin vision";

/// Listens on `addr` and serves `sessions` runs one after another (0: until
/// stopped), printing `listening on ADDR` first. A run that fails is logged
/// and the next one served.
pub fn serve(scenario: &Path, addr: &str, sessions: u64, threads: usize, frames: FrameTransport) -> Result<()> {
    let pipeline = sim_core::scenario::Scenario::load(scenario)
        .with_context(|| format!("{}", scenario.display()))?
        .vision
        .pipeline;
    let listener = Listener::bind(addr).with_context(|| format!("--listen {addr}"))?;
    println!("listening on {}", listener.address()?);
    let mut served = 0;
    while sessions == 0 || served < sessions {
        served += 1;
        let options = saa_client::Options { transport: frames, ..saa_client::Options::default() };
        match listener.accept_with(NAME, &options) {
            Ok(session) => match run(session, &pipeline, threads) {
                Ok(n) => tracing::info!("run {served}: {n} captures answered"),
                Err(e) => tracing::warn!("run {served}: {e:#}"),
            },
            Err(e) => tracing::warn!("run {served}: handshake: {e}"),
        }
    }
    Ok(())
}

/// One run: every capture through the pipelines, answered with everything
/// the built-in detector measured. Returns the captures answered.
fn run(mut session: Session, pipeline: &PipelineConfig, threads: usize) -> Result<u64> {
    let models: Vec<CameraModel> = session.hello.cameras.iter().map(model).collect();
    tracing::info!("run of {} seed {}: {} cameras", session.hello.run.scenario, session.hello.run.seed, models.len());
    // The rotation camera stays with the simulator: it needs no detections.
    let mut vision = VisionComputer::new(&models, pipeline, None, threads);
    let mut answered = 0;
    loop {
        let capture = match session.receive()? {
            Message::Capture(c) => c,
            Message::Bye => return Ok(answered),
        };
        let (seq, t_s) = (capture.seq, capture.t_s);
        let (images, own) = inputs(capture, &models)?;
        let out = vision.process_frames(t_s, images, &own);
        let answer: Vec<CameraDetections> = out
            .cameras
            .iter()
            .enumerate()
            .filter_map(|(k, cam)| cam.as_ref().map(|c| (k, &c.result)))
            .map(|(camera, r)| CameraDetections {
                camera,
                detections: r.detections.iter().map(|d| wire(&d.detection)).collect(),
                below_horizon: Some(r.below_horizon),
                full_frame: Some(r.full_frame),
            })
            .collect();
        session.answer(seq, &answer)?;
        answered += 1;
    }
}

fn model(c: &saa_client::CameraInfo) -> CameraModel {
    CameraModel {
        name: c.name.clone(),
        pinhole: PinholeCamera { width: c.width, height: c.height, fx: c.fx, fy: c.fy, cx: c.cx, cy: c.cy },
        body_from_cam: matrix(&c.body_from_cam),
        colour: c.pixel_format == "rgb8",
    }
}

fn matrix(rows: &[[f64; 3]; 3]) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::from_fn(|i, j| rows[i][j])
}

/// A capture's frames per camera (`None`: none sent) and the own estimate.
fn inputs(capture: Capture, models: &[CameraModel]) -> Result<(Vec<Option<GrayImage>>, OwnSnapshot)> {
    let mut images: Vec<Option<GrayImage>> = vec![None; models.len()];
    for f in capture.frames {
        let slot = images.get_mut(f.camera).with_context(|| format!("capture {}: camera {}", capture.seq, f.camera))?;
        // Grey frames, raw (the hello asked for nothing else).
        *slot = match (f.format, f.jpeg) {
            (saa_client::PixelFormat::Gray8, false) => {
                GrayImage::from_vec(f.width as usize, f.height as usize, f.pixels)
            }
            _ => {
                anyhow::bail!("capture {}: camera {} sent a frame this computer did not ask for", capture.seq, f.camera)
            }
        };
    }
    let own = OwnSnapshot {
        ned_from_body: capture.own.ned_from_body.as_ref().map(matrix),
        height_agl_m: capture.own.height_agl_m,
    };
    Ok((images, own))
}

/// A detection with every field the built-in detector measured.
fn wire(d: &Detection) -> saa_client::Detection {
    saa_client::Detection {
        centroid_px: d.centroid_px,
        box_px: d.bbox_px,
        wingtips_px: Some(d.wingtips_px),
        score: None,
        binary_centroid_px: Some(d.binary_centroid_px),
        pixels: Some(d.pixels),
        span_px: Some(d.span_px),
        contrast: Some(d.contrast),
        peak_contrast: Some(d.peak_contrast),
        noise_sigma: Some(d.noise_sigma),
        clutter_sigma: Some(d.clutter_sigma),
        thickness_px: Some(d.thickness_px),
        sharpness: Some(d.sharpness),
        // A silhouette is one or the other; `Both` (never made) is left to the simulator.
        polarity: match d.polarity {
            Polarity::Dark => Some("dark".into()),
            Polarity::Bright => Some("bright".into()),
            Polarity::Both => None,
        },
        roi_px: Some([d.roi.x0, d.roi.y0, d.roi.x1, d.roi.y1]),
        at_image_border: Some(d.at_image_border),
    }
}
