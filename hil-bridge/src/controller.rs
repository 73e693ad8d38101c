//! One interface over every kind of flight-controller session: our native
//! packet protocol (any medium) or MAVLink HIL.

use crate::dronecan::{CanPort, DroneCanConfig, DroneCanError, DroneCanSession};
use crate::emulator::{EmulatorConfig, EmulatorReport};
use crate::faults::Faults;
use crate::mav::{MavError, MavLink, MavSession, Mixer};
use crate::protocol::FcStatus;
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
}

impl ControllerError {
    /// The controller stopped answering and the failsafe is `abort`.
    pub fn is_lost(&self) -> bool {
        matches!(
            self,
            Self::Session(SessionError::Lost { .. })
                | Self::Mavlink(MavError::Lost { .. })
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
    pub dronecan: DroneCanConfig,
    pub trim: ActuatorCommand,
}

#[derive(Debug)]
pub enum Controller {
    Native(Box<Session>),
    Mavlink(Box<MavSession>),
    Dronecan(Box<DroneCanSession>),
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
                let session = MavSession::connect(link, opts.session, opts.mixer, opts.trim).await?;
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

    pub fn is_mavlink(&self) -> bool {
        matches!(self, Controller::Mavlink(_))
    }

    pub async fn imu(&mut self, s: &ImuSample) {
        match self {
            Controller::Native(c) => c.imu(s).await,
            Controller::Mavlink(c) => c.imu(s).await,
            Controller::Dronecan(c) => c.imu(s).await,
        }
    }

    pub async fn mag(&mut self, s: &MagSample) {
        match self {
            Controller::Native(c) => c.mag(s).await,
            Controller::Mavlink(c) => c.mag(s),
            Controller::Dronecan(c) => c.mag(s).await,
        }
    }

    pub async fn baro(&mut self, s: &BaroSample) {
        match self {
            Controller::Native(c) => c.baro(s).await,
            Controller::Mavlink(c) => c.baro(s),
            Controller::Dronecan(c) => c.baro(s).await,
        }
    }

    pub async fn pitot(&mut self, s: &PitotSample) {
        match self {
            Controller::Native(c) => c.pitot(s).await,
            Controller::Mavlink(c) => c.pitot(s),
            Controller::Dronecan(c) => c.pitot(s).await,
        }
    }

    pub async fn gps(&mut self, f: &GpsFix) {
        match self {
            Controller::Native(c) => c.gps(f).await,
            Controller::Mavlink(c) => c.gps(f).await,
            Controller::Dronecan(c) => c.gps(f).await,
        }
    }

    pub async fn heartbeat(&mut self, t_s: f64) {
        match self {
            Controller::Native(c) => c.heartbeat(t_s).await,
            Controller::Mavlink(c) => c.heartbeat().await,
            Controller::Dronecan(c) => c.heartbeat(t_s).await,
        }
    }

    pub async fn guidance(&mut self, t_s: f64, g: &Guidance, saa_status: u8) {
        match self {
            Controller::Native(c) => c.guidance(t_s, g, saa_status).await,
            Controller::Mavlink(c) => c.guidance(g).await,
            // DroneCAN has no guidance message of its own; nothing is sent.
            Controller::Dronecan(_) => {}
        }
    }

    /// Ground truth for the autopilot (MAVLink HIL_STATE_QUATERNION); the
    /// native protocol carries none.
    pub async fn state(&mut self, s: &StateTruth) {
        if let Controller::Mavlink(c) = self {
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
            Controller::Mavlink(c) => {
                let (command, failsafe) = c.step(t_s).await?;
                Ok(StepOutcome { command, status: None::<FcStatus>, failsafe })
            }
            Controller::Dronecan(c) => {
                let (command, failsafe) = c.step(t_s).await?;
                Ok(StepOutcome { command, status: None, failsafe })
            }
        }
    }

    pub fn health_line(&self) -> String {
        match self {
            Controller::Native(c) => c.health_line(),
            Controller::Mavlink(c) => c.health_line(),
            Controller::Dronecan(c) => c.health_line(),
        }
    }

    pub fn report(&self) -> LinkReport {
        match self {
            Controller::Native(c) => c.report(),
            Controller::Mavlink(c) => c.report(),
            Controller::Dronecan(c) => c.report(),
        }
    }

    pub async fn close(self, t_s: f64, reason: u8) -> LinkReport {
        match self {
            Controller::Native(c) => c.close(t_s, reason).await,
            Controller::Mavlink(c) => c.report(),
            Controller::Dronecan(c) => c.report(),
        }
    }
}
