//! One closed-loop run: JSBSim own aircraft, intruders, sensors and a flight
//! controller stepped on the simulation clock, logged to MCAP, summarised.
//!
//! Per base tick, in this order (each only when its rate group is due):
//! 1. FDM tick: read the own truth at this instant, step-free reads only;
//!    update separations; log truth.
//! 2. Sensors sample the latest truth; GPS fixes are queued for their latency.
//! 3. Controller tick: the samples since its last tick (and delivered GPS
//!    fixes) go in, actuator commands come out.
//! 4. FDM tick: the current commands are written into JSBSim (and logged as
//!    the step's inputs), JSBSim and the intruders advance one step.

use crate::camera_stage::{CameraStage, Completed, StageOptions};
use crate::clock::{Clock, RateGroup};
use crate::error::{Result, SimError};
use crate::frames::{CaptureSchedule, FrameRecorder, FrameRequest};
use crate::intruder::Intruder;
use crate::launch::{Launch, LaunchOutcome};
use crate::measured::MeasuredCameras;
use crate::metrics::{Separation, SeparationSample};
use crate::own_aircraft::{OwnAircraft, OwnTruth};
use crate::px4_flight::Px4FlightPlan;
use crate::saa::SaaScoring;
use crate::scenario::{Scenario, StartKind, encounter_start};
use crate::sensors::SensorSuite;
use crate::summary::ComputerInfo;
use crate::summary::{Counts, FdmInfo, GroundImpact, PassResult, Summary};
use crate::telemetry::Telemetry;
use crate::vision::{Fidelity, VisionRun, camera_models};
use hil_bridge::controller::{Controller, ControllerOptions, StateTruth};
use hil_bridge::emulator::{EmulatorConfig, EmulatorReport};
use hil_bridge::faults::Faults;
use hil_bridge::mav::{HilOptions, Mixer, MixerPreset};
use hil_bridge::protocol::EndReason;
use hil_bridge::px4::Px4Launch;
use hil_bridge::session::{LinkMode, SessionConfig};
use hil_bridge::{ControllerSpec, FcSpec};
use nalgebra::Vector3;
use saa_computer::external::{ComputerSpec, ExternalVision, Returns, RunInfo};
use saa_computer::{FrameProcessor, SaaComputer, ThesisComputer, ThesisConfig, VisionComputer};
use saa_types::{Geodetic, LocalFrame, SaaStatus, SensorSample, SimTime};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How to run (the command line's options).
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    /// Overrides the scenario's seed.
    pub seed: Option<u64>,
    /// Overrides the scenario's flight-controller spec.
    pub fc: Option<String>,
    /// Pace to the wall clock.
    pub realtime: bool,
    pub progress: bool,
    /// JSBSim data root; default: the embedded data.
    pub jsbsim_root: Option<PathBuf>,
    /// Set (e.g. by a Ctrl-C handler) to stop the run early: telemetry and
    /// summary are still written, with `interrupted: true`.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Frames to render; default: the scenario's `[render] frames_hz` (none when 0).
    pub frames: Option<FrameRequest>,
    /// Skip the vision pipeline (and the frames it needs) whatever `[vision]` says.
    pub no_vision: bool,
    /// The live stream: a few topics of the log while the run goes (see `live`).
    pub live: Option<crate::live::LiveSender>,
    /// The Foxglove live view: everything logged goes to it too (see `foxglove_live`).
    pub view: Option<std::sync::Arc<crate::foxglove_live::LiveServer>>,
    /// Threads the vision's cameras may use; default: the machine's cores.
    /// The telemetry does not depend on it.
    pub vision_threads: Option<usize>,
    /// Which SAA computer flies (`builtin`, `external:…`), overriding `[saa] computer`.
    pub saa: Option<String>,
}

/// Which SAA computer flies: the command line's, else the scenario's. An
/// external one needs rendered frames (`with_frames`).
fn computer_spec(scenario: &Scenario, opts: &RunOptions, with_frames: bool) -> Result<ComputerSpec> {
    let spec = match &opts.saa {
        Some(text) => text.parse::<ComputerSpec>().map_err(|m| SimError::Setup(format!("--saa {m}")))?,
        None => scenario
            .saa
            .computer
            .parse::<ComputerSpec>()
            .map_err(|message| SimError::Field { field: "saa.computer".into(), message })?,
    };
    if matches!(spec, ComputerSpec::External(_)) && !with_frames {
        return Err(SimError::Setup(format!(
            "the SAA computer {spec} takes rendered frames: it needs the vision on (no --no-vision, no SAA_SIM_NO_VISION=true) at rendered fidelity"
        )));
    }
    Ok(spec)
}

/// The capture's frame processing: the built-in vision, or an external
/// computer (its detections through our trackers, or its own guidance),
/// with what the external one returns.
fn frame_processor(
    spec: &ComputerSpec,
    builtin: VisionComputer,
    models: &[saa_computer::CameraModel],
    run: &RunInfo,
    timeout_s: f64,
) -> Result<(Box<dyn FrameProcessor>, Option<Returns>)> {
    Ok(match spec {
        ComputerSpec::Builtin => (Box::new(builtin), None),
        ComputerSpec::External(endpoint) => {
            let timeout = Duration::from_secs_f64(timeout_s);
            let external = ExternalVision::connect(endpoint, models.to_vec(), builtin, run, timeout)?;
            let returns = external.returns();
            tracing::info!("the external SAA computer at {endpoint} flies this run ({})", returns.name());
            (Box::new(external), Some(returns))
        }
    })
}

/// The SAA computer and the simulation's scoring of what it returns.
struct SaaSide {
    computer: Box<dyn SaaComputer>,
    /// Scoring, with the vision on.
    scoring: Option<(VisionRun, SaaScoring)>,
}

impl SaaSide {
    /// A capture's outputs taking effect at `now`: its frames into the log,
    /// its vision logged and scored, then the SAA computer's own effect (the
    /// rotation increment, the estimators and the avoidance decision as of
    /// the capture), logged and scored.
    fn take_effect(&mut self, c: Completed, now: SimTime, log: &mut Telemetry) -> Result<()> {
        log_frames(log, &c)?;
        let (Some(out), Some((vision, estimates))) = (c.vision.as_ref(), self.scoring.as_mut()) else { return Ok(()) };
        vision.take(c.t, &c.truths, out, &c.truth.intruders, log)?;
        let effect = self.computer.take_effect(c.t, out);
        if let Some(own) = &effect.own {
            log.write_unhashed("/saa/own", now, own)?;
        }
        if let Some(step) = &effect.step {
            // Derived from the vision results, which depend on the render adapter: unhashed like them.
            log.write_unhashed("/saa/estimates", c.t, step)?;
            let truth = &c.truth;
            estimates.step(c.t.seconds(), step, truth.own_pos_ned_m, truth.own_vel_ned_mps, &truth.intruders);
        }
        Ok(())
    }
}

/// A capture's written frames: their truth (hashed) and images into the log.
fn log_frames(log: &mut Telemetry, c: &Completed) -> Result<()> {
    if c.written {
        let truths: Vec<&render::FrameTruth> = c.truths.iter().collect();
        log.write("/camera/truth", c.t, &truths)?;
        for (topic, image) in &c.images {
            // Pixels depend on the adapter (GPU vs CPU rasteriser); the
            // fingerprint covers the analytic truth, not the image bytes.
            log.write_foxglove(topic, c.t, image)?;
        }
    }
    Ok(())
}

#[derive(Serialize)]
struct FdmInputs<'a> {
    step: u64,
    values: &'a [f64],
}

#[derive(Serialize)]
struct GuidanceLog {
    active: bool,
    guidance: saa_types::Guidance,
    /// `scripted` (the scenario's `[[guidance]]`) or `saa` (the avoidance decision).
    source: &'static str,
    /// 0 clear, 1 traffic, 2 avoiding.
    saa_status: SaaStatus,
}

#[derive(Serialize)]
struct Intruders<'a> {
    intruders: &'a [crate::intruder::IntruderTruth],
}

#[derive(Serialize)]
struct Separations<'a> {
    intruders: &'a [SeparationSample],
}

/// Builds the intruders from the scenario, in the origin frame.
/// `t0_s`: when the encounter starts (0 after an air start; where the climb-out
/// ends after a ground start): the geometry is solved from the own state
/// then, and the manoeuvre times count from then.
fn build_intruders(s: &Scenario, frame: &LocalFrame, own: &OwnTruth, t0_s: f64) -> Result<Vec<Intruder>> {
    let own_pos = Vector3::from(own.pos_ned_m);
    let own_vel = Vector3::from(own.vel_ned_mps);
    let heading_deg = match &s.own.climb_out {
        Some(c) if s.own.start == StartKind::Catapult => c.course_deg,
        _ => s.own.heading_deg,
    };
    s.intruders
        .iter()
        .enumerate()
        .map(|(i, cfg)| {
            let name = cfg.name.clone().unwrap_or_else(|| format!("intruder-{i}"));
            let (pos, vel) = match (&cfg.encounter, &cfg.initial) {
                (Some(e), _) => {
                    let st = encounter_start(own_pos, own_vel, heading_deg, e).map_err(|message| SimError::Field {
                        field: format!("intruder[{i}].encounter.bearing_deg"),
                        message,
                    })?;
                    (st.position_ned_m, st.velocity_ned_mps)
                }
                (None, Some(init)) => {
                    let pos = match (init.position_ned_m, init.lat_deg, init.lon_deg, init.alt_m) {
                        (Some(p), ..) => Vector3::from(p),
                        (None, Some(lat), Some(lon), Some(alt)) => frame.to_ned(Geodetic::from_degrees(lat, lon, alt)),
                        _ => {
                            let (field, message) = (format!("intruder[{i}].initial"), "has no position".into());
                            return Err(SimError::Field { field, message });
                        }
                    };
                    (pos, Vector3::from(init.velocity_ned_mps))
                }
                (None, None) => {
                    let message = "has neither `encounter` nor `initial`".into();
                    return Err(SimError::Field { field: format!("intruder[{i}]"), message });
                }
            };
            let mut maneuvers = cfg.maneuvers.clone();
            for m in &mut maneuvers {
                m.start_s += t0_s;
            }
            Ok(Intruder::new(name, cfg.wingspan_m, cfg.length_m, pos, vel, maneuvers))
        })
        .collect()
}

/// Above this height the own aircraft counts as flying, m.
const AIRBORNE_AGL_M: f64 = 5.0;
/// A flying aircraft whose CG comes this close to the ground has hit it
/// (resting on its skids the CG is 0.16 m up), m.
const IMPACT_AGL_M: f64 = 0.3;

/// How `--fc px4-sitl:DIR` starts PX4 for this scenario: the airframe, the
/// parameter file (relative to the scenario's folder), a fresh working
/// directory in the run's output folder (PX4's log stays with the run).
fn px4_launch(s: &Scenario, scenario_path: &Path, out_dir: &Path) -> Result<Px4Launch> {
    let cfg = &s.flight_controller.px4;
    let params = match &cfg.params {
        Some(p) => {
            let path = scenario_path.parent().unwrap_or(Path::new(".")).join(p);
            hil_bridge::px4::read_params(&path)
                .map_err(|e| SimError::Field { field: "flight_controller.px4.params".into(), message: e.to_string() })?
        }
        None => Vec::new(),
    };
    let work_dir = out_dir.join("px4");
    // Fresh: PX4 keeps its parameters in its working directory.
    if work_dir.exists() {
        std::fs::remove_dir_all(&work_dir).map_err(|source| SimError::Io { path: work_dir.clone(), source })?;
    }
    Ok(Px4Launch { build_dir: PathBuf::new(), work_dir, model: cfg.model.clone(), params })
}

/// The ground truth a MAVLink autopilot receives as HIL_STATE_QUATERNION.
fn state_truth(t: &OwnTruth) -> StateTruth {
    let q = nalgebra::UnitQuaternion::from_euler_angles(t.euler_rad[0], t.euler_rad[1], t.euler_rad[2]);
    StateTruth {
        t_s: t.t_s,
        quaternion_wxyz: [q.w, q.i, q.j, q.k],
        rates_body_radps: t.rates_body_radps,
        lat_deg: t.lat_deg,
        lon_deg: t.lon_deg,
        alt_m: t.alt_m,
        vel_ned_mps: t.vel_ned_mps,
        cas_mps: t.cas_mps,
        tas_mps: t.tas_mps,
        accel_body_mps2: t.specific_force_body_mps2,
    }
}

/// The round of a run's duration to whole FDM steps, in base ticks (the run
/// ends on an FDM tick).
fn end_after(clock: &Clock, fdm: RateGroup, duration_s: f64) -> u64 {
    let t = clock.ticks_for(duration_s);
    t - t % fdm.period_ticks()
}

/// What a step says of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tick {
    Continue,
    /// The run is over (its end, an interruption or an abort): `finish` next.
    Ended,
}

/// One closed-loop run in its phases: [`Sim::build`] (everything the
/// scenario asks for set up, or a typed error), [`Sim::step`] (one base
/// tick: FDM truth, cameras, sensors, controller, advance) until it says
/// [`Tick::Ended`], then [`Sim::finish`] (the summary, written with the
/// telemetry and the report).
pub struct Sim<'a> {
    scenario: &'a Scenario,
    scenario_path: &'a Path,
    scenario_text: &'a str,
    opts: &'a RunOptions,
    seed: u64,
    computer: ComputerSpec,
    fc_spec: FcSpec,
    clock: Clock,
    fdm_group: RateGroup,
    ctrl_group: RateGroup,
    dt_s: f64,
    frame: LocalFrame,
    ground_alt_m: f64,
    own: OwnAircraft,
    truth: OwnTruth,
    launch: Option<Launch>,
    intruders: Vec<Intruder>,
    separations: Vec<Separation>,
    seps: Vec<SeparationSample>,
    intruder_truths: Vec<crate::intruder::IntruderTruth>,
    log: Telemetry,
    controller: Controller,
    emulator_task: Option<tokio::task::JoinHandle<EmulatorReport>>,
    px4_plan: Option<Px4FlightPlan>,
    state_every: Option<u32>,
    stages: Vec<CameraStage>,
    saa: SaaSide,
    sensors: SensorSuite,
    samples: Vec<SensorSample>,
    /// Foxglove's views of the truth (transforms, fixes, the 3D scene).
    views: crate::foxglove_views::Views,
    end_tick: u64,
    airborne: bool,
    ground_impact: Option<GroundImpact>,
    progress: indicatif::ProgressBar,
    aborted: Option<String>,
    interrupted: bool,
    guidance_sent: Option<saa_types::Guidance>,
    status_sent: SaaStatus,
    cmd: saa_types::ActuatorCommand,
    counts: Counts,
    fdm_step: u64,
    tick: u64,
    wall_start: tokio::time::Instant,
    deadline_misses: u64,
    max_lateness: Duration,
}

impl std::fmt::Debug for Sim<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sim").field("scenario", &self.scenario.name).field("tick", &self.tick).finish_non_exhaustive()
    }
}

/// Runs one scenario to the end and writes `summary.json` and `telemetry.mcap`
/// into `opts.out_dir` (the application's `sim_server::run` adds the report).
pub async fn run(scenario_path: &Path, scenario_text: &str, scenario: &Scenario, opts: &RunOptions) -> Result<Summary> {
    let mut sim = Sim::build(scenario_path, scenario_text, scenario, opts).await?;
    while sim.step().await? == Tick::Continue {}
    sim.finish().await
}

impl<'a> Sim<'a> {
    /// Sets the run up: the clock, JSBSim and the trim, the intruders, the
    /// telemetry, the flight controller (connected), the camera stages, the
    /// SAA computer and the sensors.
    pub async fn build(
        scenario_path: &'a Path,
        scenario_text: &'a str,
        scenario: &'a Scenario,
        opts: &'a RunOptions,
    ) -> Result<Self> {
        let seed = opts.seed.unwrap_or(scenario.seed);
        let fc_spec_text = opts.fc.clone().unwrap_or_else(|| scenario.flight_controller.spec.clone());
        let fc_spec = FcSpec::parse(&fc_spec_text)?;

        let sensors = &scenario.sensors;
        let clock = Clock::new(&[
            ("fdm", scenario.simulation.fdm_rate_hz),
            ("imu", sensors.imu.rate_hz),
            ("mag", sensors.mag.rate_hz),
            ("baro", sensors.baro.rate_hz),
            ("pitot", sensors.pitot.rate_hz),
            ("gps", sensors.gps.rate_hz),
            ("controller", scenario.flight_controller.rate_hz),
        ])
        .map_err(SimError::Setup)?;
        let fdm_group = clock.group("fdm");
        let ctrl_group = clock.group("controller");
        let dt_s = fdm_group.period_s();

        let origin = match &scenario.origin {
            Some(o) => Geodetic::from_degrees(o.lat_deg, o.lon_deg, o.alt_m),
            // On the ground at a catapult start; own.alt_m is for air starts.
            None if scenario.own.start == StartKind::Catapult => {
                Geodetic::from_degrees(scenario.own.lat_deg, scenario.own.lon_deg, scenario.scene.ground_alt_m)
            }
            None => Geodetic::from_degrees(scenario.own.lat_deg, scenario.own.lon_deg, scenario.own.alt_m),
        };
        let frame = LocalFrame::new(origin);

        let root = match &opts.jsbsim_root {
            Some(r) => r.clone(),
            None => jsbsim::data::default_root()?,
        };
        let located = |field: &str, message: String| {
            SimError::Scenario(Scenario::error_at(scenario_text, scenario_path, field, message))
        };
        // A setup error one field explains names that field's file and line.
        let locate = |e: SimError| match e {
            SimError::Field { field, message } => located(&field, message),
            other => other,
        };
        let ground_alt_m = scenario.scene.ground_alt_m;
        let mut own = OwnAircraft::new(&root, &scenario.own, frame, dt_s, ground_alt_m).map_err(|e| match e {
            SimError::Jsbsim(e @ jsbsim::Error::ModelLoad { .. }) => located("own.model", e.to_string()),
            other => locate(other),
        })?;
        let truth = own.truth()?;
        // After a ground start the intruders appear when the encounter starts.
        let launch = match (scenario.own.start, scenario.own.climb_out) {
            (StartKind::Catapult, Some(climb)) => Some(Launch::new(scenario.own.catapult, climb, own.mass_kg()?)),
            _ => None,
        };
        let intruders = match launch {
            None => build_intruders(scenario, &frame, &truth, 0.0).map_err(locate)?,
            Some(_) => Vec::new(),
        };
        let separations: Vec<Separation> = intruders.iter().map(|i| Separation::new(i.name.clone())).collect();

        std::fs::create_dir_all(&opts.out_dir).map_err(|source| SimError::Io { path: opts.out_dir.clone(), source })?;
        let mut log = Telemetry::create(&opts.out_dir.join("telemetry.mcap"))?;
        if let Some(view) = &opts.view {
            log.view(std::sync::Arc::clone(view));
        }
        if let Some(live) = &opts.live {
            log.tap(live.clone());
        }
        let mut meta = BTreeMap::new();
        meta.insert("format_version".into(), "1".into());
        meta.insert("scenario_name".into(), scenario.name.clone());
        meta.insert("scenario_toml".into(), scenario_text.to_owned());
        meta.insert("seed".into(), seed.to_string());
        meta.insert("jsbsim_version".into(), jsbsim::version().to_owned());
        meta.insert("jsbsim_data".into(), jsbsim::data::DATA_KEY.to_owned());
        meta.insert("model".into(), own.model().to_owned());
        meta.insert("fdm_dt_s".into(), serde_json::to_string(&dt_s).unwrap_or_default());
        meta.insert("fdm_rate_hz".into(), fdm_group.hz.to_string());
        meta.insert("base_rate_hz".into(), clock.base_hz().to_string());
        meta.insert("init_ops".into(), json(own.init_ops()));
        meta.insert("fdm_inputs".into(), json(own.input_names()));
        meta.insert("origin".into(), json(&origin));
        log.metadata("saa-hil.run", meta)?;

        let initial_cmd = own.initial_command()?;
        let fc = &scenario.flight_controller;
        let lockstep = fc.lockstep.unwrap_or(!opts.realtime);
        let faults = (!fc.faults.is_clean()).then(|| Faults::new(fc.faults.clone(), seed));
        let emulator_cfg = EmulatorConfig { autopilot: fc.autopilot.clone(), ..EmulatorConfig::default() };
        let session_cfg = SessionConfig {
            lockstep,
            controller_rate_hz: fc.rate_hz.min(u32::from(u16::MAX)) as u16,
            retry: Duration::from_secs_f64(fc.retry_ms / 1000.0),
            timeout: Duration::from_secs_f64(fc.timeout_ms / 1000.0),
            failsafe: fc.failsafe,
            session_id: (seed & 0xffff_ffff) as u32,
        };
        let px4_sitl = matches!(fc_spec.medium, ControllerSpec::Px4Sitl { .. });
        let mixer = match (fc.mavlink.mixer, px4_sitl) {
            (Some(m), _) => m.mixer(),
            (None, true) => Mixer::preset(MixerPreset::Px4Plane),
            (None, false) => Mixer::default(),
        };
        let hil = HilOptions {
            epoch_unix_us: scenario.simulation.start_unix_us().map_err(SimError::Setup)?,
            geoid_height_m: fc.mavlink.geoid_height_m,
            gps_eph_m: sensors.gps.horizontal_sigma_m,
            gps_epv_m: sensors.gps.vertical_sigma_m,
            ..HilOptions::default()
        };
        let px4 = match px4_sitl {
            true => Some(px4_launch(scenario, scenario_path, &opts.out_dir).map_err(locate)?),
            false => None,
        };
        let options = ControllerOptions {
            faults,
            emulator: emulator_cfg,
            session: session_cfg,
            mixer,
            hil,
            px4,
            dronecan: fc.dronecan,
            trim: initial_cmd,
        };
        let (controller, emulator_task) = Controller::connect(&fc_spec, options).await?;
        let px4_plan = match (px4_sitl, scenario.own.climb_out) {
            (true, Some(climb)) => Some(Px4FlightPlan::new(
                climb,
                (scenario.own.lat_deg, scenario.own.lon_deg),
                ground_alt_m,
                fc.mavlink.geoid_height_m,
            )),
            _ => None,
        };
        // MAVLink autopilots get the ground truth too (HIL_STATE_QUATERNION).
        let state_every = match (controller.is_mavlink(), fc.mavlink.state_rate_hz) {
            (true, hz) if hz > 0 => Some((fdm_group.hz / hz.min(fdm_group.hz)).max(1)),
            _ => None,
        };
        // Not part of the hash: the same run over another transport must hash the same.
        let mut link_meta = BTreeMap::new();
        link_meta.insert("flight_controller".into(), fc_spec.to_string());
        // What was asked for; summary.json's link.mode says what the board did.
        let asked = if lockstep { LinkMode::Lockstep } else { LinkMode::Unpaced.paced(opts.realtime) };
        link_meta.insert("mode".into(), asked.name().into());
        log.metadata_unhashed("saa-hil.link", link_meta)?;
        let frame_request = opts.frames.clone().or_else(|| FrameRequest::from_scenario(scenario, &opts.out_dir));
        let vision_on = scenario.vision.enabled && !opts.no_vision;
        let measurement = vision_on && scenario.vision.fidelity == Fidelity::Measurement;
        // Rendered frames feed the vision only at rendered fidelity.
        let vision_period_s = (vision_on && !measurement).then(|| 1.0 / scenario.vision.rate_hz);
        // From the scenario: after a ground start the intruders appear later.
        let intruder_names: Vec<String> = scenario
            .intruders
            .iter()
            .enumerate()
            .map(|(i, cfg)| cfg.name.clone().unwrap_or_else(|| format!("intruder-{i}")))
            .collect();
        let vision_cfg = &scenario.vision;
        let stage_opts = StageOptions {
            latency_s: vision_cfg.latency_s(),
            vision_threads: opts.vision_threads.unwrap_or_else(crate::camera_stage::default_vision_threads).max(1),
            realtime: opts.realtime,
            extra_compute: Duration::from_secs_f64(vision_cfg.extra_compute_ms / 1e3),
        };
        let ground_down_m = origin.alt_m - ground_alt_m;
        let needs_cameras = frame_request.is_some() || vision_on;
        let cameras = match needs_cameras {
            true => scenario.camera.cameras().map_err(|m| SimError::Setup(format!("camera.{m}")))?,
            false => Vec::new(),
        };
        let models = camera_models(&cameras);
        // The stages in the order their outputs are logged: rendered frames (for
        // recording and, at rendered fidelity, the vision), then synthesised ones.
        let computer_spec = computer_spec(scenario, opts, vision_on && !measurement).map_err(locate)?;
        let mut stages: Vec<CameraStage> = Vec::new();
        let mut external_returns = None;
        if frame_request.is_some() || vision_period_s.is_some() {
            let schedule = CaptureSchedule::new(frame_request.as_ref(), vision_period_s);
            let (s, path) = (scenario.clone(), scenario_path.to_owned());
            let build = move || FrameRecorder::new(&s, &path, seed, ground_down_m, frame_request);
            let rotation = Some(&vision_cfg.rotation);
            let vision = match vision_period_s {
                Some(_) => {
                    let builtin =
                        VisionComputer::new(&models, &vision_cfg.pipeline, rotation, stage_opts.vision_threads);
                    let run = RunInfo {
                        scenario: scenario.name.clone(),
                        seed,
                        latency_s: stage_opts.latency_s,
                        realtime: opts.realtime,
                    };
                    let (processor, returns) =
                        frame_processor(&computer_spec, builtin, &models, &run, scenario.saa.timeout_s)?;
                    external_returns = returns;
                    Some(processor)
                }
                None => None,
            };
            let stage = CameraStage::rendered(build, schedule, vision, stage_opts).map_err(locate)?;
            let mut m = BTreeMap::new();
            m.insert("adapter".into(), stage.adapter().unwrap_or_default().to_owned());
            log.metadata_unhashed("saa-hil.render", m)?;
            stages.push(stage);
        }
        if measurement {
            let mesh = crate::frames::intruder_mesh(scenario, scenario_path).map_err(|m| located("render.model", m))?;
            let synth = MeasuredCameras::new(
                cameras.clone(),
                mesh,
                &scenario.scene,
                scenario.vision.measurement.clone(),
                seed,
                ground_down_m,
                scenario.vision.rate_hz,
                scenario.intruders.len(),
                scenario.vision.rotation.enabled,
            );
            // Synthesised detections come without images: no rotation camera.
            let vision = VisionComputer::new(&models, &vision_cfg.pipeline, None, stage_opts.vision_threads);
            stages.push(CameraStage::measured(synth, vision, scenario.vision.rate_hz, stage_opts));
        }
        let scoring = vision_on.then(|| {
            let v = VisionRun::new(&models, vision_cfg, &intruder_names);
            let v = match measurement {
                true => v,
                false => v.with_snapshots(opts.out_dir.join("first-detection")),
            };
            (v, SaaScoring::new(&intruder_names))
        });
        let computer = ThesisComputer::new(ThesisConfig {
            cameras: models,
            mag_field_ned_ut: fc.autopilot.mag_field_ned_ut,
            // The attitude EKF runs with the vision (it feeds it and takes its rotation increments).
            nav: (vision_on && scenario.estimator.attitude_ekf).then(|| scenario.estimator.attitude.clone()),
            decision: vision_on.then(|| (scenario.estimator.clone(), scenario.avoidance.clone())),
            ground_alt_m,
            instantaneous: stage_opts.latency_s == 0.0,
            forward_samples: matches!(computer_spec, ComputerSpec::External(_)),
            external_guidance: external_returns == Some(Returns::Guidance),
        });
        let saa = SaaSide { computer: Box::new(computer), scoring };
        let sensor_suite = SensorSuite::new(sensors, seed, frame, &clock);
        let samples: Vec<SensorSample> = Vec::with_capacity(6);

        // Foxglove's views of the truth at 10 Hz.
        let views =
            foxglove_views(scenario, scenario_path, &intruders, &mut own, u64::from((fdm_group.hz / 10).max(1)))?;
        // A ground start's encounter clock starts when the climb-out ends; until
        // then the run may last the climb-out's limit.
        let climb_s = scenario.own.climb_out.filter(|_| launch.is_some()).map_or(0.0, |c| c.max_s);
        let end_tick = end_after(&clock, fdm_group, scenario.duration_s + climb_s);
        let airborne = truth.alt_m - ground_alt_m > AIRBORNE_AGL_M;
        let progress = progress_bar(opts.progress, end_tick, clock.base_hz());
        let seps = vec![SeparationSample { range_3d_m: 0.0, horizontal_m: 0.0, vertical_m: 0.0 }; intruders.len()];
        let intruder_truths = Vec::with_capacity(intruders.len());

        #[allow(clippy::disallowed_methods)]
        // wall time for the RTF and pacing, never for the simulation
        let wall_start = tokio::time::Instant::now();
        Ok(Self {
            scenario,
            scenario_path,
            scenario_text,
            opts,
            seed,
            computer: computer_spec,
            fc_spec,
            clock,
            fdm_group,
            ctrl_group,
            dt_s,
            frame,
            ground_alt_m,
            own,
            truth,
            launch,
            intruders,
            separations,
            seps,
            intruder_truths,
            log,
            controller,
            emulator_task,
            px4_plan,
            state_every,
            stages,
            saa,
            sensors: sensor_suite,
            samples,
            views,
            end_tick,
            airborne,
            ground_impact: None,
            progress,
            aborted: None,
            interrupted: false,
            guidance_sent: None,
            status_sent: SaaStatus::Clear,
            cmd: initial_cmd,
            counts: Counts::default(),
            fdm_step: 0,
            tick: 0,
            wall_start,
            deadline_misses: 0,
            max_lateness: Duration::ZERO,
        })
    }

    /// A setup error that one scenario field explains, with that field's file and line.
    fn locate(&self, e: SimError) -> SimError {
        match e {
            SimError::Field { field, message } => {
                SimError::Scenario(Scenario::error_at(self.scenario_text, self.scenario_path, &field, message))
            }
            other => other,
        }
    }

    /// One base tick, in the order of ARCHITECTURE.md's "One tick".
    pub async fn step(&mut self) -> Result<Tick> {
        let t = self.clock.time(self.tick);
        let fdm_due = self.fdm_group.due(self.tick);
        if fdm_due {
            self.pace(t).await;
            match self.observe(t).await {
                Ok(()) => {}
                // An external SAA computer that went away ends the run like a lost controller.
                Err(SimError::SaaComputer(e)) => {
                    self.aborted = Some(e.to_string());
                    return Ok(Tick::Ended);
                }
                Err(e) => return Err(e),
            }
        }
        self.sense(t).await?;
        if self.ctrl_group.due(self.tick) && self.control(t).await? == Tick::Ended {
            return Ok(Tick::Ended);
        }
        if self.tick >= self.end_tick {
            return Ok(Tick::Ended);
        }
        if fdm_due && self.opts.stop.as_ref().is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed)) {
            self.interrupted = true;
            return Ok(Tick::Ended);
        }
        if fdm_due && self.advance(t)? == Tick::Ended {
            return Ok(Tick::Ended);
        }
        self.tick += 1;
        Ok(Tick::Continue)
    }

    /// `--realtime`: waits for this FDM tick's wall-clock deadline, or counts it late.
    async fn pace(&mut self, t: SimTime) {
        if !self.opts.realtime {
            return;
        }
        let deadline = self.wall_start + Duration::from_nanos(t.nanos());
        #[allow(clippy::disallowed_methods)]
        let now = tokio::time::Instant::now();
        if now > deadline {
            let late = now - deadline;
            self.max_lateness = self.max_lateness.max(late);
            if late > Duration::from_millis(2) {
                self.deadline_misses += 1;
            }
        } else {
            tokio::time::sleep_until(deadline).await;
        }
    }

    /// FDM tick, first half: the truth now, separations, the log, the
    /// cameras' captures and the SAA outputs that take effect now.
    async fn observe(&mut self, t: SimTime) -> Result<()> {
        let t_s = t.seconds();
        self.truth = self.own.truth()?;
        let own = (Vector3::from(self.truth.pos_ned_m), Vector3::from(self.truth.vel_ned_mps));
        self.intruder_truths.clear();
        for (k, intr) in self.intruders.iter().enumerate() {
            let intruder = (intr.pos_ned_m(), intr.vel_ned_mps());
            self.seps[k] = self.separations[k].update(t_s, own, intruder, &self.scenario.criteria);
            self.intruder_truths.push(intr.truth());
        }
        self.log.write("/own/truth", t, &self.truth)?;
        if let Some(every) = self.state_every
            && self.fdm_step.is_multiple_of(u64::from(every))
        {
            self.controller.state(&state_truth(&self.truth)).await;
        }
        if !self.intruders.is_empty() {
            self.log.write("/intruders/truth", t, &Intruders { intruders: &self.intruder_truths })?;
            self.log.write("/separation", t, &Separations { intruders: &self.seps })?;
        }
        let c = &self.scenario.criteria;
        let well_clear_lost = self
            .seps
            .iter()
            .any(|s| s.horizontal_m < c.well_clear_horizontal_m && s.vertical_m < c.well_clear_vertical_m);
        let now = crate::foxglove_views::Instant {
            t,
            fdm_step: self.fdm_step,
            frame: &self.frame,
            own: &self.truth,
            intruders: &self.intruder_truths,
            well_clear_lost,
        };
        self.views.write(&mut self.log, &now)?;
        let last = self.tick >= self.end_tick;
        for stage in &mut self.stages {
            stage.capture(t, last, &self.truth, &self.intruder_truths, self.saa.computer.as_mut())?;
        }
        for stage in &mut self.stages {
            for c in stage.collect(t_s)? {
                self.saa.take_effect(c, t, &mut self.log)?;
            }
        }
        Ok(())
    }

    /// Every sensor sample due goes the same way: the log, the SAA computer, the controller.
    async fn sense(&mut self, t: SimTime) -> Result<()> {
        self.sensors.sample(self.tick, t.seconds(), &self.truth, &mut self.samples);
        for sample in &self.samples {
            self.log.write(crate::sensors::topic(sample), t, sample)?;
            self.saa.computer.sensor(sample);
            self.controller.sensor(sample).await;
            self.counts.add(sample);
        }
        if self.tick.is_multiple_of(u64::from(self.clock.base_hz())) {
            self.controller.heartbeat(t.seconds()).await;
        }
        Ok(())
    }

    /// Controller tick: guidance, PX4's flight plan, the controller's step.
    async fn control(&mut self, t: SimTime) -> Result<Tick> {
        let t_s = t.seconds();
        self.guide(t).await?;
        if let (Some(plan), Some(px4)) = (&mut self.px4_plan, self.controller.px4()) {
            let avoidance = self.guidance_sent.filter(|g| g.course_rad.is_some());
            plan.step(t_s, &self.truth, &mut px4.api, avoidance.as_ref()).await;
        }
        match self.controller.step(t_s, self.tick, self.ctrl_group.period_s()).await {
            Ok(outcome) => {
                self.cmd = outcome.command;
                self.counts.controller_steps += 1;
                self.log.write("/fc/actuators", t, &self.cmd)?;
                if let Some(status) = outcome.status {
                    self.log.write("/fc/status", t, &status)?;
                }
                Ok(Tick::Continue)
            }
            Err(e) if e.is_lost() => {
                self.aborted = Some(e.to_string());
                Ok(Tick::Ended)
            }
            Err(e) => Err(e.into()),
        }
    }

    /// Guidance: the avoidance decision's, else the scenario's scripted
    /// windows; sent when it changes, and refreshed once a second.
    async fn guide(&mut self, t: SimTime) -> Result<()> {
        let t_s = t.seconds();
        let active = self.scenario.guidance.iter().find(|g| t_s >= g.start_s && t_s < g.end_s);
        let scripted = active.map(|g| saa_types::Guidance {
            course_rad: g.course_deg.map(f64::to_radians),
            altitude_m: g.altitude_m,
            airspeed_mps: g.airspeed_mps,
        });
        let (wanted, status, source) = match self.saa.computer.guidance() {
            Some((g, st)) => (Some(g), st, "saa"),
            None if scripted.is_some() => (scripted, SaaStatus::Avoiding, "scripted"),
            None => (None, self.saa.computer.status(), "scripted"),
        };
        let refresh = self.tick.is_multiple_of(u64::from(self.clock.base_hz()));
        let changed = wanted != self.guidance_sent || status != self.status_sent;
        if changed || (refresh && (!self.scenario.guidance.is_empty() || wanted.is_some())) {
            self.controller.guidance(t_s, &wanted.unwrap_or_default(), status).await;
            if changed {
                let guidance = wanted.unwrap_or_default();
                let entry = GuidanceLog { active: wanted.is_some(), guidance, source, saa_status: status };
                self.log.write("/guidance", t, &entry)?;
            }
            self.guidance_sent = wanted;
            self.status_sent = status;
        }
        Ok(())
    }

    /// FDM tick, second half: a ground impact ends the run; the launch; the
    /// commands into JSBSim, which advances one step, and so do the intruders.
    fn advance(&mut self, t: SimTime) -> Result<Tick> {
        let t_s = t.seconds();
        let agl_m = self.truth.alt_m - self.ground_alt_m;
        self.airborne |= agl_m > AIRBORNE_AGL_M;
        if self.airborne && agl_m < IMPACT_AGL_M {
            let [vn, ve, vd] = self.truth.vel_ned_mps;
            let g = GroundImpact { t_s, ground_speed_mps: vn.hypot(ve), descent_rate_mps: vd };
            self.aborted = Some(format!(
                "the own aircraft hit the ground at t = {:.2} s ({:.1} m/s, descending {:.1} m/s)",
                g.t_s, g.ground_speed_mps, g.descent_rate_mps
            ));
            self.ground_impact = Some(g);
            return Ok(Tick::Ended);
        }
        if self.launch_step(t_s)? == Tick::Ended {
            return Ok(Tick::Ended);
        }
        let written = self.own.apply(&self.cmd)?;
        self.log.write("/fdm/inputs", t, &FdmInputs { step: self.fdm_step, values: &written })?;
        self.own.step()?;
        for intr in &mut self.intruders {
            intr.step(t_s, self.dt_s);
        }
        self.fdm_step += 1;
        self.counts.fdm_steps += 1;
        if self.fdm_step.is_multiple_of(60) {
            self.show_progress(t_s);
        }
        Ok(Tick::Continue)
    }

    /// After a ground start: the catapult, and the intruders once the climb-out has settled.
    fn launch_step(&mut self, t_s: f64) -> Result<Tick> {
        let Some(l) = &mut self.launch else { return Ok(Tick::Continue) };
        let (force_n, outcome) = l.step(t_s, self.controller.armed().unwrap_or(false), &self.truth);
        self.own.set_catapult_force_n(force_n)?;
        match outcome {
            LaunchOutcome::Continue => {}
            LaunchOutcome::EncounterStarts => {
                let intruders =
                    build_intruders(self.scenario, &self.frame, &self.truth, t_s).map_err(|e| self.locate(e))?;
                self.separations = intruders.iter().map(|i| Separation::new(i.name.clone())).collect();
                self.seps =
                    vec![SeparationSample { range_3d_m: 0.0, horizontal_m: 0.0, vertical_m: 0.0 }; intruders.len()];
                let every = u64::from((self.fdm_group.hz / 10).max(1));
                self.views = foxglove_views(self.scenario, self.scenario_path, &intruders, &mut self.own, every)?;
                self.intruders = intruders;
                self.end_tick = self.tick + end_after(&self.clock, self.fdm_group, self.scenario.duration_s);
                tracing::info!(t_s, "the encounter starts: intruders placed");
            }
            LaunchOutcome::Failed(why) => {
                self.aborted = Some(why);
                return Ok(Tick::Ended);
            }
        }
        Ok(Tick::Continue)
    }

    fn show_progress(&self, t_s: f64) {
        self.progress.set_position(self.tick);
        let health = if self.opts.realtime || self.fc_spec.medium != ControllerSpec::Loopback {
            format!("  {}", self.controller.health_line())
        } else {
            String::new()
        };
        self.progress.set_message(format!("{:.1} / {:.1} s simulated{health}", t_s, self.scenario.duration_s));
        // Benches without a terminal still get the link health, every 5 s.
        if self.opts.realtime
            && self.progress.is_hidden()
            && self.fdm_step.is_multiple_of(u64::from(self.fdm_group.hz) * 5)
        {
            eprintln!("t = {t_s:6.1} s  {}", self.controller.health_line());
        }
    }

    /// Ends the run: what is still in flight in the camera stages, the
    /// controller's goodbye, the telemetry closed, the verdict; writes
    /// `summary.json` and the report.
    pub async fn finish(self) -> Result<Summary> {
        let Sim { mut log, stages, controller, emulator_task, saa, scenario, opts, .. } = self;
        self.progress.finish_and_clear();
        // What is still in flight: its frames belong in the log; its vision
        // output would take effect after the end.
        let mut frames = None;
        let mut pipeline = None;
        let mut external = None;
        let vision_stage = stages.len().saturating_sub(1);
        for (k, stage) in stages.into_iter().enumerate() {
            let end = stage.finish()?;
            for c in end.rest {
                log_frames(&mut log, &c)?;
            }
            frames = frames.or(end.frames);
            external = external.or(end.external);
            if k == vision_stage {
                pipeline = Some(end.report);
            }
        }
        let saa_computer = ComputerInfo { spec: self.computer.to_string(), external };
        let simulated_s = self.clock.time(self.tick.min(self.end_tick)).seconds();
        let reason = match (&self.aborted, self.interrupted) {
            (Some(_), _) => EndReason::Aborted,
            (None, true) => EndReason::Interrupted,
            (None, false) => EndReason::Completed,
        };
        let mut link = controller.close(simulated_s, reason).await; // the emulator (if in process) ends
        link.mode = link.mode.paced(opts.realtime);
        let emulator: Option<EmulatorReport> = match emulator_task {
            Some(task) => task.await.ok(),
            None => None,
        };
        #[allow(clippy::disallowed_methods)]
        let wall_s = self.wall_start.elapsed().as_secs_f64();
        let telemetry = log.finish()?;
        let decision = saa.computer.finish();
        let (vision, saa) = match saa.scoring {
            Some((vision, estimates)) => {
                let vision = vision.finish();
                let first_confirmed = vision.intruders.iter().filter_map(|i| i.first_confirmed_t_s).reduce(f64::min);
                (Some(vision), Some(estimates.finish(decision.unwrap_or_default(), first_confirmed)))
            }
            None => (None, None),
        };
        // The first confirmed track on any intruder.
        let first_confirmed = vision.as_ref().and_then(|v| {
            v.intruders
                .iter()
                .filter_map(|i| Some((i.first_confirmed_t_s?, i.first_confirmed_range_m?)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
        });
        let separations = self.separations;
        let crate::metrics::OverallSeparation {
            min_3d: min3d,
            min_horizontal: minh,
            min_vertical: minv,
            nmac,
            well_clear_lost,
            well_clear,
        } = crate::metrics::OverallSeparation::of(&separations);
        let verdict = Verdict { nmac, well_clear_lost, min_3d_m: min3d.map(|m| m.0), simulated_s };
        let failures = verdict.failures(scenario, self.interrupted, self.aborted.as_deref(), &link);

        let summary = Summary {
            saa_computer,
            frames,
            saa_pipeline: pipeline,
            scenario: scenario.name.clone(),
            scenario_file: self.scenario_path.display().to_string(),
            seed: self.seed,
            fdm: FdmInfo {
                name: "JSBSim",
                version: jsbsim::version().to_owned(),
                model: self.own.model().to_owned(),
                rate_hz: self.fdm_group.hz,
            },
            flight_controller: self.fc_spec.to_string(),
            simulated_s,
            wall_s,
            real_time_factor: if wall_s > 0.0 { simulated_s / wall_s } else { f64::INFINITY },
            realtime: opts.realtime,
            deadline_misses: opts.realtime.then_some(self.deadline_misses),
            max_lateness_s: opts.realtime.then_some(self.max_lateness.as_secs_f64()),
            min_separation_3d_m: min3d.map(|m| m.0),
            min_separation_3d_t_s: min3d.map(|m| m.1),
            min_separation_horizontal_m: minh.map(|m| m.0),
            min_separation_horizontal_t_s: minh.map(|m| m.1),
            min_separation_vertical_m: minv.map(|m| m.0),
            min_separation_vertical_t_s: minv.map(|m| m.1),
            nmac,
            well_clear_lost,
            well_clear,
            first_detection_t_s: first_confirmed.map(|f| f.0),
            first_detection_range_m: first_confirmed.map(|f| f.1),
            vision,
            avoidance_start_t_s: saa.as_ref().and_then(|s| s.decision.first_avoid_t_s),
            estimator_range_error_m: saa
                .as_ref()
                .and_then(|s| s.intruders.iter().find_map(|i| i.range_error_m.clone())),
            estimator_bearing_error_deg: saa
                .as_ref()
                .and_then(|s| s.intruders.iter().find_map(|i| i.bearing_error_deg.clone())),
            saa,
            telemetry_sha256: telemetry.sha256.clone(),
            telemetry,
            intruders: separations,
            pass: PassResult { passed: failures.is_empty(), failures },
            counts: self.counts,
            interrupted: self.interrupted,
            aborted: self.aborted,
            link,
            emulator,
            launch: self.launch.map(|l| l.report),
            px4: self.px4_plan.map(|p| p.report),
            ground_impact: self.ground_impact,
        };
        write_summary(&opts.out_dir, &summary)?;
        Ok(summary)
    }
}

/// What the verdict looks at.
struct Verdict {
    nmac: bool,
    well_clear_lost: bool,
    min_3d_m: Option<f64>,
    simulated_s: f64,
}

impl Verdict {
    /// The scenario's pass criteria that failed, in words.
    fn failures(
        &self,
        scenario: &Scenario,
        interrupted: bool,
        aborted: Option<&str>,
        link: &hil_bridge::session::LinkReport,
    ) -> Vec<String> {
        let pass = &scenario.pass;
        let mut failures = Vec::new();
        if pass.no_nmac && self.nmac {
            failures.push("NMAC: the aircraft came within the NMAC cylinder (pass.no_nmac)".to_owned());
        }
        if pass.no_well_clear_loss && self.well_clear_lost {
            failures.push("well clear was lost (pass.no_well_clear_loss)".to_owned());
        }
        if interrupted {
            failures.push(format!("interrupted at t = {:.2} s of {} s", self.simulated_s, scenario.duration_s));
        }
        if let Some(why) = aborted {
            failures.push(format!("aborted: {why}"));
        }
        if link.timeouts > 0 && !pass.allow_controller_loss {
            failures.push(format!(
                "the flight controller stopped answering {} time(s) ({} steps on failsafe; pass.allow_controller_loss is not set)",
                link.timeouts, link.failsafe_steps
            ));
        }
        if let (Some(limit), Some(min)) = (pass.min_separation_m, self.min_3d_m)
            && min < limit
        {
            failures.push(format!("minimum separation {min:.1} m is below pass.min_separation_m = {limit} m"));
        }
        failures
    }
}

/// `summary.json`.
fn write_summary(out_dir: &Path, summary: &Summary) -> Result<()> {
    let path = out_dir.join("summary.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| SimError::Telemetry(e.to_string()))?;
    std::fs::write(&path, text + "\n").map_err(|source| SimError::Io { path, source })
}

/// The 3D scene's aircraft: ours (the built-in model at our JSBSim span) and
/// the intruders (the mesh the renderer draws, at each one's span).
fn foxglove_views(
    scenario: &Scenario,
    scenario_path: &Path,
    intruders: &[Intruder],
    own: &mut OwnAircraft,
    every_fdm: u64,
) -> Result<crate::foxglove_views::Views> {
    use crate::foxglove_views::{SceneAircraft, intruder_frame, stl};
    let own_span_m = own.wingspan_m()?;
    let own_model = stl(&render::Mesh::cessna172(own_span_m, 0.75 * own_span_m));
    let mut aircraft =
        vec![(SceneAircraft { id: "own".into(), frame_id: "own".into(), scale: 1.0, rgb: [0.2, 0.5, 1.0] }, own_model)];
    if let Some(first) = intruders.first() {
        // A model the renderer could not load fails the run elsewhere; here the built-in one stands in.
        let mesh = crate::frames::intruder_mesh(scenario, scenario_path)
            .unwrap_or_else(|_| render::Mesh::cessna172(first.wingspan_m, first.length_m));
        let model = stl(&mesh);
        for i in intruders {
            let a = SceneAircraft {
                id: intruder_frame(&i.name),
                frame_id: intruder_frame(&i.name),
                scale: i.wingspan_m / mesh.span_m,
                rgb: [1.0, 0.45, 0.1],
            };
            aircraft.push((a, model.clone()));
        }
    }
    let c = &scenario.criteria;
    let scene = crate::foxglove_views::Scene::new(aircraft, c.well_clear_horizontal_m, c.well_clear_vertical_m);
    Ok(crate::foxglove_views::Views::new(every_fdm, scene))
}

fn progress_bar(visible: bool, end_tick: u64, base_hz: u32) -> indicatif::ProgressBar {
    if !visible {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(end_tick);
    let style = indicatif::ProgressStyle::with_template(&format!(
        "{{spinner}} [{{bar:40}}] {{percent:>3}}%  {{msg}}  ({{elapsed}} wall, clock {base_hz} Hz)"
    ))
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    crate::progress::show(bar)
}

/// A value as a JSON metadata string.
fn json<T: Serialize + ?Sized>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_default()
}
