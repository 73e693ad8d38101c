//! The boundary of the onboard SAA computer, and the thesis chain behind it.
//!
//! The simulation feeds a [`SaaComputer`] what the aircraft's computer gets —
//! own sensor samples as they leave the sensors, and camera captures — and
//! takes back what it produces. Frame processing ([`crate::VisionComputer`])
//! runs on worker threads between a capture and the moment its outputs take
//! effect; everything else of the computer runs on the loop's thread, here.

use crate::CameraModel;
use crate::decision::{CameraResult, DecisionReport, DecisionStage, EstimatorConfig, SaaStep};
use crate::own::{OwnEstimator, OwnMotion, OwnSnapshot};
use crate::vision::VisionOutput;
use estimator::avoid::{AvoidanceConfig, Threat};
use estimator::nav::NavEstimate;
use nalgebra::Matrix3;
use saa_types::{Guidance, SaaStatus, SensorSample, SimTime};
use std::collections::VecDeque;

/// What a capture's outputs did when they took effect.
#[derive(Debug, Default)]
pub struct Effect {
    /// The computer's own-state estimate after the capture's rotation increment.
    pub own: Option<NavEstimate>,
    /// The estimation and decision step on the capture's results (`None`
    /// before the own motion is known or without a decision stage).
    pub step: Option<SaaStep>,
}

/// What goes with a capture's frames to the frame processing: the computer's
/// own estimate at the capture, and (for an external computer) the own
/// sensor samples since the previous capture, in the order they came, and
/// the intruder estimates as of the last capture that took effect.
#[derive(Debug, Clone, Default)]
pub struct CaptureInput {
    pub own: OwnSnapshot,
    pub samples: Vec<SensorSample>,
    pub threats: Vec<Threat>,
    /// Per camera, a colour camera's RGB8 pixels (row by row), which the
    /// camera stage adds beside the grey frames (`None`: a grey camera).
    pub rgb: Vec<Option<Vec<u8>>>,
}

/// What an external SAA computer that decides for itself returned for a
/// capture: its traffic status and the guidance to fly (`None`: none, the
/// flight controller flies its mission).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExternalGuidance {
    pub status: SaaStatus,
    pub guidance: Option<Guidance>,
}

/// The onboard SAA computer, as the simulation loop sees it.
pub trait SaaComputer: Send {
    /// One own-sensor sample, when the sensor gives it.
    fn sensor(&mut self, sample: &SensorSample);
    /// A camera capture at `t`: what the frame processing needs of the
    /// computer (its attitude and height estimate then; the samples since
    /// the last capture where the frames go to another process).
    fn capture(&mut self, t: SimTime) -> CaptureInput;
    /// The frame processing's output for the capture at `t_capture` takes
    /// effect now (captures take effect in capture order).
    fn take_effect(&mut self, t_capture: SimTime, out: &VisionOutput) -> Effect;
    /// The guidance to fly and the status, while avoiding.
    fn guidance(&self) -> Option<(Guidance, SaaStatus)>;
    /// The traffic status now.
    fn status(&self) -> SaaStatus;
    /// What the decision stage did over the run.
    fn finish(self: Box<Self>) -> Option<DecisionReport>;
}

/// How the thesis chain is set up.
#[derive(Debug, Clone)]
pub struct ThesisConfig {
    pub cameras: Vec<CameraModel>,
    /// The local earth field the computer is configured with, µT.
    pub mag_field_ned_ut: [f64; 3],
    /// The attitude EKF (`None`: the AHRS alone).
    pub nav: Option<estimator::nav::NavConfig>,
    /// The intruder estimation and avoidance (`None`: own state only).
    pub decision: Option<(EstimatorConfig, AvoidanceConfig)>,
    /// The ground's elevation below the aircraft, as its map gives it, m.
    pub ground_alt_m: f64,
    /// Outputs take effect at their capture (no modelled latency): a
    /// capture's increment then needs no carrying over.
    pub instantaneous: bool,
    /// Hand the own sensor samples and the intruder estimates on with each
    /// capture (an external computer's frame processing takes them).
    pub forward_samples: bool,
    /// The guidance comes from an external computer (its answers), not from
    /// our avoider, which then only estimates and assesses.
    pub external_guidance: bool,
}

/// What the computer had of itself at a capture.
#[derive(Debug, Clone, Copy)]
struct AtCapture {
    t: SimTime,
    motion: Option<OwnMotion>,
    /// The attitude EKF's NED ← body (rotation increments that take effect
    /// later are shifted with it).
    nav_ned_from_body: Option<Matrix3<f64>>,
}

/// The thesis chain: own-state estimation (AHRS, attitude EKF), and the
/// intruder EKFs, risk and avoidance on the vision's results.
#[derive(Debug)]
pub struct ThesisComputer {
    own: OwnEstimator,
    decision: Option<DecisionStage>,
    pixel_rad: Vec<f64>,
    ground_alt_m: f64,
    instantaneous: bool,
    captures: VecDeque<AtCapture>,
    /// The samples since the last capture, when they are handed on.
    samples: Option<Vec<SensorSample>>,
    /// The external computer's guidance, when it decides (`Some` from the start).
    flown: Option<Flown>,
}

/// The guidance an external computer gave, and when it first alerted and avoided.
#[derive(Debug, Clone, Copy, Default)]
struct Flown {
    latest: Option<ExternalGuidance>,
    first_traffic_t_s: Option<f64>,
    first_avoid_t_s: Option<f64>,
}

impl ThesisComputer {
    pub fn new(cfg: ThesisConfig) -> Self {
        Self {
            own: OwnEstimator::new(cfg.mag_field_ned_ut, cfg.nav),
            decision: cfg.decision.map(|(est, avoid)| DecisionStage::new(&est, &avoid)),
            pixel_rad: cfg.cameras.iter().map(CameraModel::pixel_rad).collect(),
            ground_alt_m: cfg.ground_alt_m,
            instantaneous: cfg.instantaneous,
            captures: VecDeque::new(),
            samples: cfg.forward_samples.then(Vec::new),
            flown: cfg.external_guidance.then(Flown::default),
        }
    }

    /// What was recorded at the capture at `t` (older ones never took effect).
    fn at_capture(&mut self, t: SimTime) -> Option<AtCapture> {
        while let Some(c) = self.captures.pop_front() {
            if c.t == t {
                return Some(c);
            }
        }
        None
    }
}

impl SaaComputer for ThesisComputer {
    fn sensor(&mut self, sample: &SensorSample) {
        if let Some(buf) = &mut self.samples {
            buf.push(*sample);
        }
        match sample {
            SensorSample::Imu(s) => self.own.imu(s),
            SensorSample::Mag(s) => self.own.mag(s),
            SensorSample::Baro(s) => self.own.baro(s),
            SensorSample::Pitot(s) => self.own.pitot(s),
            SensorSample::Gps(f) => self.own.gps(f),
        }
    }

    fn capture(&mut self, t: SimTime) -> CaptureInput {
        let nav_ned_from_body = self.own.nav.as_ref().map(|n| n.ned_from_body());
        self.captures.push_back(AtCapture { t, motion: self.own.motion(), nav_ned_from_body });
        let samples = self.samples.as_mut().map(std::mem::take).unwrap_or_default();
        let threats = match (&self.samples, &self.decision) {
            (Some(_), Some(d)) => d.threats().to_vec(),
            _ => Vec::new(),
        };
        CaptureInput { own: self.own.snapshot(self.ground_alt_m), samples, threats, rgb: Vec::new() }
    }

    fn take_effect(&mut self, t_capture: SimTime, out: &VisionOutput) -> Effect {
        let at = self.at_capture(t_capture);
        // The rotation camera's increment: `Some(None)` when its frame gave none.
        let rotation = match &out.rotation {
            Some(r) => Some(r.pair.as_ref().and_then(|p| p.estimate.as_ref().ok().map(|e| e.delta_body))),
            None => out.synthetic_rotation,
        };
        if let Some(delta) = &rotation {
            match self.instantaneous {
                true => self.own.camera_rotation(delta.as_ref()),
                false => self.own.camera_rotation_late(delta.as_ref(), at.and_then(|a| a.nav_ned_from_body)),
            }
        }
        let own = self.own.nav.as_ref().map(|n| n.estimate());
        // The own motion as of the capture; with no latency, after this
        // frame's increment (the computer's order within one frame).
        let motion = match self.instantaneous {
            true => self.own.motion(),
            false => at.and_then(|a| a.motion),
        };
        let results: Vec<CameraResult<'_>> = out
            .cameras
            .iter()
            .enumerate()
            .filter_map(|(k, cam)| {
                let cam = cam.as_ref()?;
                let pixel_rad = *self.pixel_rad.get(k)?;
                Some(CameraResult { camera: k, result: &cam.result, ned_from_cam: cam.ned_from_cam, pixel_rad })
            })
            .collect();
        let step = match (&mut self.decision, motion, &out.estimates) {
            (Some(d), Some(m), Some(external)) => Some(d.step_external(t_capture, external.clone(), &m)),
            (Some(d), Some(m), None) => Some(d.step(t_capture, &results, &m)),
            _ => None,
        };
        if let (Some(flown), Some(g)) = (&mut self.flown, out.guidance) {
            let t_s = t_capture.seconds();
            if g.status >= SaaStatus::Traffic {
                flown.first_traffic_t_s.get_or_insert(t_s);
            }
            if g.status == SaaStatus::Avoiding {
                flown.first_avoid_t_s.get_or_insert(t_s);
            }
            flown.latest = Some(g);
        }
        Effect { own, step }
    }

    fn guidance(&self) -> Option<(Guidance, SaaStatus)> {
        match &self.flown {
            Some(f) => f.latest.and_then(|g| g.guidance.map(|c| (c, g.status))),
            None => self.decision.as_ref()?.command(),
        }
    }

    fn status(&self) -> SaaStatus {
        match &self.flown {
            Some(f) => f.latest.map_or(SaaStatus::Clear, |g| g.status),
            None => self.decision.as_ref().map_or(SaaStatus::Clear, |d| d.level().into()),
        }
    }

    fn finish(self: Box<Self>) -> Option<DecisionReport> {
        let mut report = self.decision.map(DecisionStage::finish)?;
        if let Some(f) = self.flown {
            // What flew was the external computer's: our avoider only assessed.
            report.guidance_by = crate::decision::GuidanceSource::External;
            report.first_traffic_t_s = f.first_traffic_t_s;
            report.first_avoid_t_s = f.first_avoid_t_s;
            report.manoeuvres.clear();
            report.ranging.clear();
        }
        Some(report)
    }
}
