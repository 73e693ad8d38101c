//! One interface over every kind of flight-controller session: our native
//! packet protocol (any medium) or MAVLink HIL.

use crate::dronecan::{CanPort, DroneCanConfig, DroneCanError, DroneCanSession};
use crate::emulator::{EmulatorConfig, EmulatorReport};
use crate::faults::Faults;
use crate::mav::{HilOptions, MavError, MavLink, MavSession, Mixer};
use crate::protocol::FcStatus;
use crate::px4::{Px4Api, Px4Error, Px4Launch, Px4Process};
use crate::session::{LinkReport, Session, SessionConfig, SessionError, StepOutcome};
use crate::{ControllerSpec, Error, FcSpec, Protocol};
use saa_types::{ActuatorCommand, BaroSample, GpsFix, Guidance, ImuSample, MagSample, PitotSample};
use std::time::Duration;
use tokio::task::JoinHandle;

#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error(transparent)]
    Spec(#[from] Error),
    #[error(transparent)]
    Session(#[from] SessionError),
    #[error(transparent)]
    Mavlink(#[from] MavError),
    #[error(transparent)]
    Dronecan(#[from] DroneCanError),
    #[error(transparent)]
    Px4(#[from] Px4Error),
    #[error("PX4 SITL did not connect to the simulator port within {waited:?}; its log ends:\n{log_tail}")]
    Px4NoConnect { waited: Duration, log_tail: String },
}

impl ControllerError {
    /// The controller stopped answering and the failsafe is `abort`, or its
    /// link closed (a PX4 that died): the run ends there, with its summary.
    pub fn is_lost(&self) -> bool {
        matches!(
            self,
            Self::Session(SessionError::Lost { .. })
                | Self::Mavlink(MavError::Lost { .. } | MavError::Closed { .. } | MavError::NoActuators { .. })
                | Self::Dronecan(DroneCanError::Lost { .. })
        )
    }
}

/// How to reach and run the controller.
#[derive(Debug, Clone)]
pub struct ControllerOptions {
    pub faults: Option<Faults>,
    pub emulator: EmulatorConfig,
    pub session: SessionConfig,
    pub mixer: Mixer,
    pub hil: HilOptions,
    /// For `px4-sitl:`: the airframe, parameters and working directory
    /// (`build_dir` comes from the spec).
    pub px4: Option<Px4Launch>,
    pub dronecan: DroneCanConfig,
    pub trim: ActuatorCommand,
}

#[derive(Debug)]
pub enum Controller {
    Native(Box<Session>),
    Mavlink(Box<MavSession>),
    Dronecan(Box<DroneCanSession>),
    Px4(Box<Px4Sitl>),
}

/// A PX4 SITL the run started: its HIL session, its API link, its process.
#[derive(Debug)]
pub struct Px4Sitl {
    pub session: MavSession,
    pub api: Px4Api,
    pub process: Px4Process,
}

/// Binds the simulator port of the first PX4 instance whose port is free.
async fn free_px4_instance() -> Result<(tokio::net::TcpListener, u32), Px4Error> {
    for instance in 0..10 {
        let addr = std::net::SocketAddr::from(([127, 0, 0, 1], crate::px4::simulator_port(instance)));
        if let Ok(l) = tokio::net::TcpListener::bind(addr).await {
            return Ok((l, instance));
        }
    }
    Err(Px4Error::NoInstance)
}

async fn start_px4(dir: &std::path::Path, opts: ControllerOptions) -> Result<Controller, ControllerError> {
    let mut launch = opts.px4.clone().ok_or_else(|| Error::Spec {
        spec: format!("px4-sitl:{}", dir.display()),
        reason: "no PX4 launch settings".into(),
    })?;
    // Absolute: PX4 runs in its own working directory.
    launch.build_dir = std::fs::canonicalize(dir)
        .map_err(|e| Px4Error::Build { dir: dir.to_owned(), reason: format!("not a directory: {e}") })?;
    launch.work_dir = std::path::absolute(&launch.work_dir)
        .map_err(|source| Px4Error::Io { what: "the working directory".into(), source })?;
    launch.check()?;
    let (listener, instance) = free_px4_instance().await?;
    let mut process = launch.start(instance)?;
    let waited = Duration::from_secs(60);
    let link = match MavLink::tcp_accept(listener, waited).await {
        Ok(link) => link,
        Err(_) => {
            let log_tail = process.log_tail(20);
            process.stop(Duration::from_secs(2));
            return Err(ControllerError::Px4NoConnect { waited, log_tail });
        }
    };
    let session = MavSession::connect(link, opts.session, opts.hil, opts.mixer, opts.trim).await?;
    let api = Px4Api::open(instance)
        .await
        .map_err(|source| Px4Error::Io { what: "cannot open the API link".into(), source })?;
    Ok(Controller::Px4(Box::new(Px4Sitl { session, api, process })))
}

/// The ground truth HIL_STATE_QUATERNION carries.
#[derive(Debug, Clone, Copy)]
pub struct StateTruth {
    pub t_s: f64,
    pub quaternion_wxyz: [f64; 4],
    pub rates_body_radps: [f64; 3],
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
    pub vel_ned_mps: [f64; 3],
    pub cas_mps: f64,
    pub tas_mps: f64,
    pub accel_body_mps2: [f64; 3],
}

impl Controller {
    /// Opens the medium and does the protocol's handshake.
    pub async fn connect(
        spec: &FcSpec,
        opts: ControllerOptions,
    ) -> Result<(Self, Option<JoinHandle<EmulatorReport>>), ControllerError> {
        match spec.protocol {
            Protocol::Native => {
                let (link, emulator) = crate::open(&spec.medium, opts.faults, opts.emulator).await?;
                let session = Session::connect(link, opts.session, opts.trim).await?;
                Ok((Controller::Native(Box::new(session)), emulator))
            }
            Protocol::Mavlink if matches!(spec.medium, ControllerSpec::Px4Sitl { .. }) => {
                let ControllerSpec::Px4Sitl { dir } = &spec.medium else { unreachable!() };
                Ok((start_px4(dir, opts).await?, None))
            }
            Protocol::Mavlink => {
                let name = spec.to_string();
                let io = |e: std::io::Error| Error::Spec { spec: name.clone(), reason: e.to_string() };
                let link = match &spec.medium {
                    ControllerSpec::Serial { path, baud } => {
                        let port = tokio_serial::SerialStream::open(&tokio_serial::new(path, *baud)).map_err(|e| {
                            Error::Spec { spec: name.clone(), reason: format!("cannot open {path}: {e}") }
                        })?;
                        MavLink::stream(name.clone(), port, None)
                    }
                    ControllerSpec::Udp { addr } => MavLink::udp(*addr).await.map_err(io)?,
                    ControllerSpec::TcpListen { addr } => {
                        MavLink::tcp_listen(*addr, opts.session.timeout.max(Duration::from_secs(30)))
                            .await
                            .map_err(io)?
                    }
                    _ => {
                        return Err(Error::Spec {
                            spec: name,
                            reason: "MAVLink runs on serial:, udp: or tcp-listen:".into(),
                        }
                        .into());
                    }
                };
                let session = MavSession::connect(link, opts.session, opts.hil, opts.mixer, opts.trim).await?;
                Ok((Controller::Mavlink(Box::new(session)), None))
            }
            Protocol::Dronecan => {
                let name = spec.to_string();
                let port = match &spec.medium {
                    ControllerSpec::Slcan { path, baud } => {
                        let serial =
                            tokio_serial::SerialStream::open(&tokio_serial::new(path, *baud)).map_err(|e| {
                                Error::Spec { spec: name.clone(), reason: format!("cannot open {path}: {e}") }
                            })?;
                        CanPort::slcan(format!("slcan:{path}"), serial, false)
                    }
                    #[cfg(target_os = "linux")]
                    ControllerSpec::Can { iface, .. } => CanPort::socketcan(iface)
                        .map_err(|e| Error::Spec { spec: name.clone(), reason: e.to_string() })?,
                    _ => {
                        return Err(Error::Spec { spec: name, reason: "DroneCAN runs on slcan: or can:".into() }.into());
                    }
                };
                let session = DroneCanSession::connect(port, opts.dronecan, opts.session, opts.trim).await?;
                Ok((Controller::Dronecan(Box::new(session)), None))
            }
        }
    }

    /// The PX4 SITL this run started, if it did.
    pub fn px4(&mut self) -> Option<&mut Px4Sitl> {
        match self {
            Controller::Px4(p) => Some(p),
            _ => None,
        }
    }

    /// The MAVLink HIL session (a plain MAVLink autopilot's or PX4 SITL's).
    fn mav(&mut self) -> Option<&mut MavSession> {
        match self {
            Controller::Mavlink(c) => Some(c),
            Controller::Px4(p) => Some(&mut p.session),
            _ => None,
        }
    }

    /// Whether the autopilot says it is armed (MAVLink: HIL_ACTUATOR_CONTROLS
    /// `mode`); `None` where the protocol does not say.
    pub fn armed(&self) -> Option<bool> {
        match self {
            Controller::Mavlink(c) => Some(c.armed()),
            Controller::Px4(p) => Some(p.session.armed()),
            _ => None,
        }
    }

    pub fn is_mavlink(&self) -> bool {
        matches!(self, Controller::Mavlink(_) | Controller::Px4(_))
    }

    /// One sensor sample, whichever it is.
    pub async fn sensor(&mut self, sample: &saa_types::SensorSample) {
        use saa_types::SensorSample as S;
        match sample {
            S::Imu(s) => self.imu(s).await,
            S::Mag(s) => self.mag(s).await,
            S::Baro(s) => self.baro(s).await,
            S::Pitot(s) => self.pitot(s).await,
            S::Gps(f) => self.gps(f).await,
        }
    }

    pub async fn imu(&mut self, s: &ImuSample) {
        match self {
            Controller::Native(c) => c.imu(s).await,
            Controller::Dronecan(c) => c.imu(s).await,
            c => c.mav().expect("MAVLink").imu(s).await,
        }
    }

    pub async fn mag(&mut self, s: &MagSample) {
        match self {
            Controller::Native(c) => c.mag(s).await,
            Controller::Dronecan(c) => c.mag(s).await,
            c => c.mav().expect("MAVLink").mag(s),
        }
    }

    pub async fn baro(&mut self, s: &BaroSample) {
        match self {
            Controller::Native(c) => c.baro(s).await,
            Controller::Dronecan(c) => c.baro(s).await,
            c => c.mav().expect("MAVLink").baro(s),
        }
    }

    pub async fn pitot(&mut self, s: &PitotSample) {
        match self {
            Controller::Native(c) => c.pitot(s).await,
            Controller::Dronecan(c) => c.pitot(s).await,
            c => c.mav().expect("MAVLink").pitot(s),
        }
    }

    pub async fn gps(&mut self, f: &GpsFix) {
        match self {
            Controller::Native(c) => c.gps(f).await,
            Controller::Dronecan(c) => c.gps(f).await,
            c => c.mav().expect("MAVLink").gps(f).await,
        }
    }

    pub async fn heartbeat(&mut self, t_s: f64) {
        match self {
            Controller::Native(c) => c.heartbeat(t_s).await,
            Controller::Dronecan(c) => c.heartbeat(t_s).await,
            Controller::Mavlink(c) => c.heartbeat().await,
            Controller::Px4(p) => {
                p.session.heartbeat().await;
                p.api.heartbeat().await;
            }
        }
    }

    pub async fn guidance(&mut self, t_s: f64, g: &Guidance, saa_status: saa_types::SaaStatus) {
        match self {
            Controller::Native(c) => c.guidance(t_s, g, saa_status).await,
            Controller::Mavlink(c) => c.guidance(g).await,
            // DroneCAN has no guidance message of its own; nothing is sent.
            Controller::Dronecan(_) => {}
            // PX4 takes guidance on its API link, as DO_REPOSITION (the run's
            // flight plan sends it: it knows where to resume to).
            Controller::Px4(_) => {}
        }
    }

    /// Ground truth for the autopilot (MAVLink HIL_STATE_QUATERNION); the
    /// native protocol carries none.
    pub async fn state(&mut self, s: &StateTruth) {
        if let Some(c) = self.mav() {
            c.state(
                s.t_s,
                s.quaternion_wxyz,
                s.rates_body_radps,
                s.lat_deg,
                s.lon_deg,
                s.alt_m,
                s.vel_ned_mps,
                s.cas_mps,
                s.tas_mps,
                s.accel_body_mps2,
            )
            .await;
        }
    }

    pub async fn step(&mut self, t_s: f64, tick: u64, dt_s: f64) -> Result<StepOutcome, ControllerError> {
        match self {
            Controller::Native(c) => Ok(c.step(t_s, tick, dt_s).await?),
            Controller::Dronecan(c) => {
                let (command, failsafe) = c.step(t_s).await?;
                Ok(StepOutcome { command, status: None, failsafe })
            }
            c => {
                let (command, failsafe) = c.mav().expect("MAVLink").step(t_s).await?;
                Ok(StepOutcome { command, status: None::<FcStatus>, failsafe })
            }
        }
    }

    pub fn health_line(&self) -> String {
        match self {
            Controller::Native(c) => c.health_line(),
            Controller::Mavlink(c) => c.health_line(),
            Controller::Dronecan(c) => c.health_line(),
            Controller::Px4(p) => p.session.health_line(),
        }
    }

    pub fn report(&self) -> LinkReport {
        match self {
            Controller::Native(c) => c.report(),
            Controller::Mavlink(c) => c.report(),
            Controller::Dronecan(c) => c.report(),
            Controller::Px4(p) => p.session.report(),
        }
    }

    /// Ends the session; a PX4 the run started is stopped here (its stop is
    /// the report's last event).
    pub async fn close(self, t_s: f64, reason: crate::protocol::EndReason) -> LinkReport {
        match self {
            Controller::Native(c) => c.close(t_s, reason).await,
            Controller::Mavlink(c) => c.report(),
            Controller::Dronecan(c) => c.report(),
            Controller::Px4(p) => {
                let Px4Sitl { session, mut process, .. } = *p;
                let mut report = session.report();
                let how = tokio::task::spawn_blocking(move || process.stop(Duration::from_secs(5)))
                    .await
                    .unwrap_or_else(|e| format!("stop failed: {e}"));
                report.events.push(crate::session::LinkEvent { t_s, event: format!("PX4 SITL {how}") });
                report
            }
        }
    }
}
