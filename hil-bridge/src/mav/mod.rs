//! The MAVLink HIL adapter: PX4's HIL interface (HIL_SENSOR, HIL_GPS,
//! HIL_STATE_QUATERNION out; HIL_ACTUATOR_CONTROLS in; HEARTBEAT both ways)
//! over a serial line, UDP, or a TCP server on port 4560 like PX4 SITL's
//! simulator side. Lockstep when the autopilot's HIL_ACTUATOR_CONTROLS carry
//! the lockstep flag: one answer per HIL_SENSOR before the simulation steps.
//!
//! Guidance reaches a MAVLink autopilot as SET_POSITION_TARGET_GLOBAL_INT: a
//! point 2 km ahead on the commanded course at the commanded altitude
//! (position-only type mask), refreshed once a second while it lasts.
//!
//! Wall-clock time here is the link's own (time-outs, round trips, line-rate
//! pacing), as in `session.rs`.
#![allow(clippy::disallowed_methods)]

pub mod frame;

use crate::session::{Failsafe, LinkReport, Loss, LossWatch, SessionConfig};
use frame::{FrameParser, FrameStats, Received};
use mavlink::MavHeader;
use mavlink::dialects::common::{
    HEARTBEAT_DATA, HIL_GPS_DATA, HIL_SENSOR_DATA, HIL_STATE_QUATERNION_DATA, HilActuatorControlsFlags,
    HilSensorUpdatedFlags, MavAutopilot, MavFrame, MavMessage, MavModeFlag, MavState, MavType, PositionTargetTypemask,
    SET_POSITION_TARGET_GLOBAL_INT_DATA,
};
use saa_types::atmosphere::pressure_altitude_m;
use saa_types::{ActuatorCommand, BaroSample, GpsFix, Guidance, ImuSample, MagSample, PitotSample};
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio::time::Instant;

/// One output of HIL_ACTUATOR_CONTROLS mapped to one of our actuators:
/// `value = offset + scale · (controls[channel] − controls[minus])`, the
/// second term only with `minus` (a split aileron: right − left).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MixChannel {
    pub channel: usize,
    pub scale: f64,
    #[serde(default)]
    pub offset: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub minus: Option<usize>,
}

impl MixChannel {
    const fn one(channel: usize, scale: f64) -> Self {
        Self { channel, scale, offset: 0.0, minus: None }
    }
}

/// Named output layouts, for `mixer = "NAME"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MixerPreset {
    /// 0 roll, 1 pitch, 2 yaw, 3 throttle (PX4's fixed-wing control group order).
    Px4ControlGroups,
    /// PX4's stock SITL planes (airframes 1030–1039): 2 rudder, 4 motor,
    /// 5 left aileron, 6 right aileron, 7 elevator.
    Px4Plane,
}

/// A mixer as a scenario gives it: a preset's name or the channel table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum MixerSetting {
    Preset(MixerPreset),
    Table(Mixer),
}

impl MixerSetting {
    pub fn mixer(&self) -> Mixer {
        match *self {
            Self::Preset(p) => Mixer::preset(p),
            Self::Table(m) => m,
        }
    }
}

/// HIL_ACTUATOR_CONTROLS → our surfaces and throttle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mixer {
    pub aileron: MixChannel,
    pub elevator: MixChannel,
    pub rudder: MixChannel,
    pub throttle: MixChannel,
}

impl Default for Mixer {
    /// PX4 fixed-wing output order: 0 roll, 1 pitch, 2 yaw, 3 throttle. PX4's
    /// +pitch is nose up and +yaw nose right; JSBSim's +elevator is nose down
    /// and +rudder nose left, hence the −1 scales.
    fn default() -> Self {
        Self::preset(MixerPreset::Px4ControlGroups)
    }
}

impl Mixer {
    /// PX4's servo outputs are torque-signed (`CA_SV_CS*_TRQ_*`): a positive
    /// roll torque moves the left aileron by −0.5 and the right by +0.5, a
    /// positive pitch (nose up) or yaw (nose right) torque moves elevator or
    /// rudder positive; JSBSim's elevator and rudder are the other way round.
    pub const fn preset(p: MixerPreset) -> Self {
        match p {
            MixerPreset::Px4ControlGroups => Self {
                aileron: MixChannel::one(0, 1.0),
                elevator: MixChannel::one(1, -1.0),
                rudder: MixChannel::one(2, -1.0),
                throttle: MixChannel::one(3, 1.0),
            },
            MixerPreset::Px4Plane => Self {
                aileron: MixChannel { channel: 6, scale: 1.0, offset: 0.0, minus: Some(5) },
                elevator: MixChannel::one(7, -1.0),
                rudder: MixChannel::one(2, -1.0),
                throttle: MixChannel::one(4, 1.0),
            },
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        for (name, c) in [
            ("aileron", self.aileron),
            ("elevator", self.elevator),
            ("rudder", self.rudder),
            ("throttle", self.throttle),
        ] {
            if c.channel >= 16 || c.minus.is_some_and(|m| m >= 16) {
                return Err(format!("{name}: channels are 0..15 (HIL_ACTUATOR_CONTROLS has 16)"));
            }
            if !(c.scale.is_finite() && c.offset.is_finite()) {
                return Err(format!("{name}: scale and offset must be finite"));
            }
        }
        Ok(())
    }

    pub fn apply(&self, controls: &[f32; 16]) -> ActuatorCommand {
        let v = |c: MixChannel| {
            let minus = c.minus.map_or(0.0, |m| f64::from(controls[m]));
            c.offset + c.scale * (f64::from(controls[c.channel]) - minus)
        };
        ActuatorCommand {
            aileron: v(self.aileron),
            elevator: v(self.elevator),
            rudder: v(self.rudder),
            throttle: v(self.throttle),
        }
        .clamped()
    }
}

/// Counters of a MAVLink link.
#[derive(Debug, Default, Clone, Copy, Serialize)]
pub struct MavCounters {
    pub tx_frames: u64,
    pub tx_bytes: u64,
    pub rx_bytes: u64,
    #[serde(flatten)]
    pub parser: FrameStats,
}

#[derive(Debug, Default)]
struct Shared {
    counters: Mutex<MavCounters>,
}

/// MAVLink frames over a medium.
pub struct MavLink {
    name: String,
    tx: mpsc::Sender<Vec<u8>>,
    rx: mpsc::Receiver<Received>,
    shared: Arc<Shared>,
    tasks: Vec<JoinHandle<()>>,
    seq: u8,
    header: (u8, u8),
}

impl std::fmt::Debug for MavLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MavLink").field("name", &self.name).finish()
    }
}

impl Drop for MavLink {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

fn feed(parser: &mut FrameParser, shared: &Shared, bytes: &[u8], out: &mut Vec<Received>) {
    parser.push(bytes, out);
    let mut c = shared.counters.lock().unwrap_or_else(|e| e.into_inner());
    c.rx_bytes += bytes.len() as u64;
    c.parser = parser.stats;
}

impl MavLink {
    fn new(
        name: String,
        tx: mpsc::Sender<Vec<u8>>,
        rx: mpsc::Receiver<Received>,
        shared: Arc<Shared>,
        tasks: Vec<JoinHandle<()>>,
    ) -> Self {
        Self { name, tx, rx, shared, tasks, seq: 0, header: (1, 1) }
    }

    /// MAVLink on a byte stream (serial device, pty, TCP connection). With
    /// `baud`, writes are paced to that line rate (ptys and TCP have none).
    pub fn stream<S: AsyncRead + AsyncWrite + Send + 'static>(name: String, s: S, baud: Option<u32>) -> MavLink {
        let (mut r, mut w) = tokio::io::split(s);
        let shared = Arc::new(Shared::default());
        let (tx, mut out_rx) = mpsc::channel::<Vec<u8>>(1024);
        let (in_tx, rx) = mpsc::channel::<Received>(1024);
        let ws = shared.clone();
        let writer = tokio::spawn(async move {
            let mut line_free_at = Instant::now();
            while let Some(bytes) = out_rx.recv().await {
                if let Some(baud) = baud {
                    // 10 bits per byte on an 8N1 line.
                    let busy = Duration::from_secs_f64(bytes.len() as f64 * 10.0 / f64::from(baud));
                    let now = Instant::now();
                    line_free_at = line_free_at.max(now) + busy;
                    // tokio's timer has 1 ms resolution; a frame takes ~0.8 ms at 921600
                    // baud, so short waits sleep on a blocking-pool thread instead.
                    let wait = line_free_at.saturating_duration_since(now);
                    if wait > Duration::from_millis(3) {
                        tokio::time::sleep_until(line_free_at).await;
                    } else if !wait.is_zero() {
                        let _ = tokio::task::spawn_blocking(move || std::thread::sleep(wait)).await;
                    }
                }
                if w.write_all(&bytes).await.is_err() {
                    break;
                }
                let _ = w.flush().await;
                let mut c = ws.counters.lock().unwrap_or_else(|e| e.into_inner());
                c.tx_frames += 1;
                c.tx_bytes += bytes.len() as u64;
            }
        });
        let rs = shared.clone();
        let reader = tokio::spawn(async move {
            let mut parser = FrameParser::new();
            let mut buf = vec![0u8; 4096];
            let mut out = Vec::new();
            while let Ok(n) = r.read(&mut buf).await {
                if n == 0 {
                    break;
                }
                feed(&mut parser, &rs, &buf[..n], &mut out);
                for m in out.drain(..) {
                    if in_tx.send(m).await.is_err() {
                        return;
                    }
                }
            }
        });
        Self::new(name, tx, rx, shared, vec![writer, reader])
    }

    /// MAVLink over UDP to `peer` (the autopilot listens there, as PX4 does on 14560).
    pub async fn udp(peer: SocketAddr) -> std::io::Result<MavLink> {
        let bind: SocketAddr = if peer.is_ipv6() { "[::]:0".parse().unwrap() } else { "0.0.0.0:0".parse().unwrap() };
        let sock = Arc::new(UdpSocket::bind(bind).await?);
        let shared = Arc::new(Shared::default());
        let (tx, mut out_rx) = mpsc::channel::<Vec<u8>>(1024);
        let (in_tx, rx) = mpsc::channel::<Received>(1024);
        let (ws, wsock) = (shared.clone(), sock.clone());
        let writer = tokio::spawn(async move {
            while let Some(bytes) = out_rx.recv().await {
                if wsock.send_to(&bytes, peer).await.is_ok() {
                    let mut c = ws.counters.lock().unwrap_or_else(|e| e.into_inner());
                    c.tx_frames += 1;
                    c.tx_bytes += bytes.len() as u64;
                }
            }
        });
        let rs = shared.clone();
        let reader = tokio::spawn(async move {
            let mut parser = FrameParser::new();
            let mut buf = vec![0u8; 65_536];
            let mut out = Vec::new();
            while let Ok((n, from)) = sock.recv_from(&mut buf).await {
                if from != peer {
                    continue;
                }
                feed(&mut parser, &rs, &buf[..n], &mut out);
                for m in out.drain(..) {
                    if in_tx.send(m).await.is_err() {
                        return;
                    }
                }
            }
        });
        Ok(Self::new(format!("udp:{peer},mavlink"), tx, rx, shared, vec![writer, reader]))
    }

    /// The PX4-SITL simulator side: listen on TCP (port 4560 by convention)
    /// and serve the first autopilot that connects.
    pub async fn tcp_listen(bind: SocketAddr, accept_timeout: Duration) -> std::io::Result<MavLink> {
        let listener = tokio::net::TcpListener::bind(bind).await?;
        Self::tcp_accept(listener, accept_timeout).await
    }

    /// Serves the first autopilot that connects to a bound listener.
    pub async fn tcp_accept(listener: tokio::net::TcpListener, accept_timeout: Duration) -> std::io::Result<MavLink> {
        let bind = listener.local_addr()?;
        let (sock, from) = tokio::time::timeout(accept_timeout, listener.accept()).await.map_err(|_| {
            std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                format!("no autopilot connected to {bind} within {accept_timeout:?}"),
            )
        })??;
        sock.set_nodelay(true)?;
        Ok(Self::stream(format!("tcp:{bind}<-{from},mavlink"), sock, None))
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Our MAVLink system and component ids (default 1, 1: the HIL simulator).
    pub fn set_ids(&mut self, system: u8, component: u8) {
        self.header = (system, component);
    }

    pub async fn send(&mut self, message: &MavMessage) -> bool {
        let header = MavHeader { system_id: u32::from(self.header.0), component_id: self.header.1, sequence: self.seq };
        self.seq = self.seq.wrapping_add(1);
        self.tx.send(frame::encode(header, message)).await.is_ok()
    }

    pub async fn recv(&mut self) -> Option<Received> {
        self.rx.recv().await
    }

    pub fn try_recv(&mut self) -> Option<Received> {
        self.rx.try_recv().ok()
    }

    pub fn counters(&self) -> MavCounters {
        *self.shared.counters.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MavError {
    #[error("MAVLink autopilot on {spec}: no HEARTBEAT within {timeout:?}")]
    NoHeartbeat { spec: String, timeout: Duration },
    #[error("MAVLink autopilot on {spec}: the link closed")]
    Closed { spec: String },
    #[error("MAVLink autopilot on {spec}: no HIL_ACTUATOR_CONTROLS within {waited:?} of connecting")]
    NoActuators { spec: String, waited: Duration },
    #[error(
        "MAVLink autopilot on {spec} stopped answering at t = {t_s:.3} s (no HIL_ACTUATOR_CONTROLS for {timeout:?}); failsafe = abort"
    )]
    Lost { spec: String, t_s: f64, timeout: Duration },
}

/// PX4 reads a `time_usec` of 0 as "no timestamp" (`timestamp_sample: 0`):
/// HIL_SENSOR and HIL_STATE_QUATERNION time starts 1 s after boot.
pub const HIL_TIME_OFFSET_US: u64 = 1_000_000;

/// What the HIL messages carry beyond the samples themselves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HilOptions {
    /// UTC at simulated t = 0, µs since the Unix epoch: HIL_GPS `time_usec`,
    /// which PX4 takes for its UTC clock.
    pub epoch_unix_us: u64,
    /// The geoid's height above the WGS-84 ellipsoid at the site, m: MAVLink
    /// altitudes are MSL, ours are ellipsoidal.
    pub geoid_height_m: f64,
    /// The receiver's 1σ accuracies, m (HIL_GPS `eph`/`epv`, which PX4 reads as cm).
    pub gps_eph_m: f64,
    pub gps_epv_m: f64,
    /// How long the autopilot may take from connecting to its first
    /// HIL_ACTUATOR_CONTROLS (PX4 starts its loop ~1–2 s after the first sensors).
    pub startup_timeout: Duration,
}

impl Default for HilOptions {
    fn default() -> Self {
        Self {
            epoch_unix_us: 1_781_000_000_000_000,
            geoid_height_m: 0.0,
            gps_eph_m: 1.5,
            gps_epv_m: 3.0,
            startup_timeout: Duration::from_secs(30),
        }
    }
}

fn hil_time_us(t_s: f64) -> u64 {
    HIL_TIME_OFFSET_US + (t_s.max(0.0) * 1e6).round() as u64
}

/// The simulator's side of a MAVLink HIL session.
#[derive(Debug)]
pub struct MavSession {
    link: MavLink,
    cfg: SessionConfig,
    hil: HilOptions,
    mixer: Mixer,
    trim: ActuatorCommand,
    last: ActuatorCommand,
    lockstep_seen: bool,
    watch: LossWatch,
    last_answer: Instant,
    pending_sensor_sent: Option<Instant>,
    answered_since_sensor: bool,
    mag: Option<MagSample>,
    baro: Option<BaroSample>,
    pitot: Option<PitotSample>,
    fresh: HilSensorUpdatedFlags,
    last_position: Option<(f64, f64)>,
    rtts_us: Vec<f64>,
    counts: (u64, u64), // steps, HIL_SENSOR sent
    boot: Instant,
    /// The first HIL_ACTUATOR_CONTROLS has come: from then on silence counts.
    started: bool,
    /// The autopilot's arming state (HIL_ACTUATOR_CONTROLS `mode`).
    armed: bool,
}

impl MavSession {
    /// Waits for the autopilot's HEARTBEAT, sends ours.
    pub async fn connect(
        mut link: MavLink,
        cfg: SessionConfig,
        hil: HilOptions,
        mixer: Mixer,
        trim: ActuatorCommand,
    ) -> Result<Self, MavError> {
        let spec = link.name().to_owned();
        let timeout = cfg.timeout.max(Duration::from_secs(3));
        let deadline = Instant::now() + timeout;
        let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GENERIC,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        loop {
            // Ours first: an autopilot listening on UDP learns our address from it.
            if !link.send(&heartbeat).await {
                return Err(MavError::Closed { spec });
            }
            // Any message says the autopilot is there (PX4 SITL's first are
            // not always HEARTBEATs); the deadline holds for chatty peers too.
            match tokio::time::timeout_at(deadline.min(Instant::now() + Duration::from_millis(250)), link.recv()).await
            {
                Ok(Some(_)) => break,
                Ok(None) => return Err(MavError::Closed { spec }),
                Err(_) if Instant::now() >= deadline => return Err(MavError::NoHeartbeat { spec, timeout }),
                Err(_) => {}
            }
        }
        Ok(Self {
            link,
            cfg,
            hil,
            mixer,
            trim,
            last: trim,
            lockstep_seen: false,
            watch: LossWatch::default(),
            last_answer: Instant::now(),
            pending_sensor_sent: None,
            answered_since_sensor: true,
            mag: None,
            baro: None,
            pitot: None,
            fresh: HilSensorUpdatedFlags::empty(),
            last_position: None,
            rtts_us: Vec::new(),
            counts: (0, 0),
            boot: Instant::now(),
            started: false,
            armed: false,
        })
    }

    pub fn mag(&mut self, s: &MagSample) {
        self.mag = Some(*s);
        self.fresh |= HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_XMAG
            | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_YMAG
            | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ZMAG;
    }

    pub fn baro(&mut self, s: &BaroSample) {
        self.baro = Some(*s);
        self.fresh |= HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ABS_PRESSURE
            | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_PRESSURE_ALT
            | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_TEMPERATURE;
    }

    pub fn pitot(&mut self, s: &PitotSample) {
        self.pitot = Some(*s);
        self.fresh |= HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_DIFF_PRESSURE;
    }

    /// One HIL_SENSOR per IMU sample, carrying the latest of every sensor
    /// and `fields_updated` bits for the ones that are new.
    pub async fn imu(&mut self, s: &ImuSample) {
        let mag = self.mag.map_or([0.0; 3], |m| m.field_body_ut.map(|v| (v / 100.0) as f32)); // µT → gauss
        let (abs_hpa, pressure_alt, temperature) = self.baro.map_or((0.0, 0.0, 0.0), |b| {
            ((b.static_pa / 100.0) as f32, pressure_altitude_m(b.static_pa) as f32, (b.temperature_k - 273.15) as f32)
        });
        let diff_hpa = self.pitot.map_or(0.0, |p| (p.differential_pa / 100.0) as f32);
        let fields = self.fresh
            | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_XACC
            | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_YACC
            | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ZACC
            | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_XGYRO
            | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_YGYRO
            | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ZGYRO;
        self.fresh = HilSensorUpdatedFlags::empty();
        let msg = MavMessage::HIL_SENSOR(HIL_SENSOR_DATA {
            time_usec: hil_time_us(s.t_s),
            xacc: s.accel_body_mps2[0] as f32,
            yacc: s.accel_body_mps2[1] as f32,
            zacc: s.accel_body_mps2[2] as f32,
            xgyro: s.gyro_body_radps[0] as f32,
            ygyro: s.gyro_body_radps[1] as f32,
            zgyro: s.gyro_body_radps[2] as f32,
            xmag: mag[0],
            ymag: mag[1],
            zmag: mag[2],
            abs_pressure: abs_hpa,
            diff_pressure: diff_hpa,
            pressure_alt,
            temperature,
            fields_updated: fields,
        });
        if self.link.send(&msg).await {
            self.counts.1 += 1;
            self.pending_sensor_sent = Some(Instant::now());
            self.answered_since_sensor = false;
        }
    }

    pub async fn gps(&mut self, f: &GpsFix) {
        let [vn, ve, vd] = f.vel_ned_mps;
        let cog = ve.atan2(vn).to_degrees().rem_euclid(360.0);
        self.last_position = Some((f.lat_deg, f.lon_deg));
        let cm = |v: f64| (v * 100.0).round().clamp(-32768.0, 32767.0) as i16;
        let msg = MavMessage::HIL_GPS(HIL_GPS_DATA {
            time_usec: self.hil.epoch_unix_us + (f.t_valid_s.max(0.0) * 1e6).round() as u64,
            lat: (f.lat_deg * 1e7).round() as i32,
            lon: (f.lon_deg * 1e7).round() as i32,
            alt: ((f.alt_m - self.hil.geoid_height_m) * 1e3).round() as i32,
            eph: (self.hil.gps_eph_m * 100.0).round().clamp(1.0, 65534.0) as u16,
            epv: (self.hil.gps_epv_m * 100.0).round().clamp(1.0, 65534.0) as u16,
            vel: (vn.hypot(ve) * 100.0).round().min(65534.0) as u16,
            vn: cm(vn),
            ve: cm(ve),
            vd: cm(vd),
            cog: (cog * 100.0).round().min(35999.0) as u16,
            fix_type: 3,
            satellites_visible: f.satellites,
        });
        self.link.send(&msg).await;
    }

    /// Ground truth, as PX4 SITL expects it (attitude quaternion NED←body).
    #[allow(clippy::too_many_arguments)]
    pub async fn state(
        &mut self,
        t_s: f64,
        quaternion_wxyz: [f64; 4],
        rates_body_radps: [f64; 3],
        lat_deg: f64,
        lon_deg: f64,
        alt_m: f64,
        vel_ned_mps: [f64; 3],
        cas_mps: f64,
        tas_mps: f64,
        accel_body_mps2: [f64; 3],
    ) {
        let cm = |v: f64| (v * 100.0).round().clamp(-32768.0, 32767.0) as i16;
        let mg = |a: f64| (a / saa_types::G0_MPS2 * 1000.0).round().clamp(-32768.0, 32767.0) as i16;
        let msg = MavMessage::HIL_STATE_QUATERNION(HIL_STATE_QUATERNION_DATA {
            time_usec: hil_time_us(t_s),
            attitude_quaternion: quaternion_wxyz.map(|q| q as f32),
            rollspeed: rates_body_radps[0] as f32,
            pitchspeed: rates_body_radps[1] as f32,
            yawspeed: rates_body_radps[2] as f32,
            lat: (lat_deg * 1e7).round() as i32,
            lon: (lon_deg * 1e7).round() as i32,
            alt: ((alt_m - self.hil.geoid_height_m) * 1e3).round() as i32,
            vx: cm(vel_ned_mps[0]),
            vy: cm(vel_ned_mps[1]),
            vz: cm(vel_ned_mps[2]),
            ind_airspeed: (cas_mps * 100.0).round().clamp(0.0, 65535.0) as u16,
            true_airspeed: (tas_mps * 100.0).round().clamp(0.0, 65535.0) as u16,
            xacc: mg(accel_body_mps2[0]),
            yacc: mg(accel_body_mps2[1]),
            zacc: mg(accel_body_mps2[2]),
        });
        self.link.send(&msg).await;
    }

    pub async fn heartbeat(&mut self) {
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GENERIC,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        self.link.send(&hb).await;
    }

    /// Guidance as a global position target 2 km ahead on the commanded course.
    pub async fn guidance(&mut self, g: &Guidance) {
        let (Some(course), Some((lat, lon))) = (g.course_rad, self.last_position) else { return };
        let ahead_m = 2000.0;
        let dlat = ahead_m * course.cos() / 6_371_000.0;
        let dlon = ahead_m * course.sin() / (6_371_000.0 * lat.to_radians().cos());
        let msg = MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
            time_boot_ms: self.boot.elapsed().as_millis() as u32,
            lat_int: ((lat + dlat.to_degrees()) * 1e7).round() as i32,
            lon_int: ((lon + dlon.to_degrees()) * 1e7).round() as i32,
            alt: g.altitude_m.unwrap_or(0.0) as f32,
            type_mask: PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VX_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VY_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VZ_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AX_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AY_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AZ_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE
                | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
            target_system: 1,
            target_component: 1,
            // PX4 takes only the _INT frames here (MSL altitude).
            #[allow(deprecated)]
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_INT,
            ..Default::default()
        });
        self.link.send(&msg).await;
    }

    fn take(&mut self, r: &Received) -> bool {
        if let MavMessage::HIL_ACTUATOR_CONTROLS(a) = &r.message {
            self.last = self.mixer.apply(&a.controls);
            self.lockstep_seen |= a.flags.contains(HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP);
            self.armed = a.mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            self.started = true;
            self.last_answer = Instant::now();
            if let Some(sent) = self.pending_sensor_sent.take() {
                self.rtts_us.push(sent.elapsed().as_secs_f64() * 1e6);
            }
            self.answered_since_sensor = true;
            return true;
        }
        false
    }

    /// One controller step. In lockstep (our mode and the autopilot's flag)
    /// it waits for the HIL_ACTUATOR_CONTROLS answering the latest HIL_SENSOR.
    pub async fn step(&mut self, t_s: f64) -> Result<(ActuatorCommand, bool), MavError> {
        self.counts.0 += 1;
        while let Some(r) = self.link.try_recv() {
            self.take(&r);
        }
        if !self.started {
            return self.starting().await;
        }
        let wait = self.cfg.lockstep && (self.lockstep_seen || self.counts.1 <= 1) && !self.answered_since_sensor;
        if wait {
            let budget = if self.watch.lost { self.cfg.retry } else { self.cfg.timeout };
            let until = Instant::now() + budget;
            loop {
                match tokio::time::timeout_at(until, self.link.recv()).await {
                    Ok(Some(r)) => {
                        if self.take(&r) {
                            break;
                        }
                    }
                    Ok(None) => return Err(MavError::Closed { spec: self.link.name().into() }),
                    Err(_) => break,
                }
            }
        }
        let silent = self.last_answer.elapsed();
        let answered = self.answered_since_sensor || !wait && silent < self.cfg.timeout;
        let failsafe = self.cfg.failsafe;
        let lose = !answered && (wait || silent >= self.cfg.timeout);
        let why = || format!("no HIL_ACTUATOR_CONTROLS for {silent:?}");
        match self.watch.check(t_s, answered, lose, failsafe, why, "autopilot answering again") {
            Loss::Abort => {
                return Err(MavError::Lost { spec: self.link.name().into(), t_s, timeout: self.cfg.timeout });
            }
            Loss::Failsafe => return Ok((if failsafe == Failsafe::Neutral { self.trim } else { self.last }, true)),
            Loss::Fine => {}
        }
        Ok((self.last, false))
    }

    /// Before the autopilot's first answer it is still booting, so nothing
    /// counts as a time-out. The first step waits up to 0.5 s (a peer that
    /// answers every sensor message stays in lockstep from the start; PX4,
    /// which needs a few sensor messages before its loop runs, logs a poll
    /// time-out after 1 s without one); later ones give it a little wall
    /// time each and fly the trim.
    async fn starting(&mut self) -> Result<(ActuatorCommand, bool), MavError> {
        if self.boot.elapsed() > self.hil.startup_timeout {
            return Err(MavError::NoActuators { spec: self.link.name().into(), waited: self.hil.startup_timeout });
        }
        let budget = match self.counts.0 {
            // Free-running (--realtime): never wait, the wall clock paces it.
            _ if !self.cfg.lockstep => Duration::ZERO,
            0 | 1 => self.cfg.timeout.min(Duration::from_millis(500)),
            _ => self.cfg.retry.min(Duration::from_millis(20)),
        };
        let until = Instant::now() + budget;
        while let Ok(got) = tokio::time::timeout_at(until, self.link.recv()).await {
            match got {
                Some(r) if self.take(&r) => break,
                Some(_) => {}
                None => return Err(MavError::Closed { spec: self.link.name().into() }),
            }
        }
        self.last_answer = Instant::now();
        Ok((self.last, false))
    }

    /// Whether the autopilot says it is armed (HIL_ACTUATOR_CONTROLS `mode`).
    pub fn armed(&self) -> bool {
        self.armed
    }

    pub fn health_line(&self) -> String {
        let c = self.link.counters();
        format!(
            "{}: {} frames out, {} in, {} CRC errors, {} time-outs{}",
            self.link.name(),
            c.tx_frames,
            c.parser.frames_ok,
            c.parser.crc_errors,
            self.watch.timeouts,
            if self.watch.lost { ", AUTOPILOT LOST (failsafe)" } else { "" }
        )
    }

    pub fn report(&self) -> LinkReport {
        let c = self.link.counters();
        let (rtt_median_us, rtt_p99_us, rtt_max_us) = crate::session::rtt_percentiles(&self.rtts_us);
        LinkReport {
            spec: self.link.name().to_owned(),
            // Lockstep only when the board took part: a board that never sent
            // a lockstep HIL_ACTUATOR_CONTROLS was not waited for.
            mode: if self.cfg.lockstep && self.lockstep_seen {
                crate::session::LinkMode::Lockstep
            } else {
                crate::session::LinkMode::Unpaced
            },
            counters: crate::link::LinkCounters {
                tx_packets: c.tx_frames,
                tx_units: c.tx_frames,
                tx_bytes: c.tx_bytes,
                rx_packets: c.parser.frames_ok,
                rx_units: c.parser.frames_ok + c.parser.crc_errors + c.parser.unknown_ids + c.parser.parse_errors,
                rx_bytes: c.rx_bytes,
                rx_bad: c.parser.crc_errors + c.parser.unknown_ids + c.parser.parse_errors,
                ..Default::default()
            },
            steps: self.counts.0,
            retries: 0,
            timeouts: self.watch.timeouts,
            failsafe_steps: self.watch.failsafe_steps,
            stale_actuators: 0,
            rtt_median_us,
            rtt_p99_us,
            rtt_max_us,
            events: self.watch.events.clone(),
        }
    }

    pub fn mav_counters(&self) -> MavCounters {
        self.link.counters()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_px4_plane_preset_reads_pxs_stock_plane_outputs() {
        // PX4 rolling right with full torque: left aileron -0.5, right +0.5;
        // pitching up (+0.4 on the elevator), yawing right (+0.2), motor 0.7.
        let mut c = [0.0f32; 16];
        (c[5], c[6], c[7], c[2], c[4]) = (-0.5, 0.5, 0.4, 0.2, 0.7);
        let a = Mixer::preset(MixerPreset::Px4Plane).apply(&c);
        assert!((a.aileron - 1.0).abs() < 1e-6, "{a:?}");
        assert!((a.elevator + 0.4).abs() < 1e-6, "JSBSim's +elevator is nose down: {a:?}");
        assert!((a.rudder + 0.2).abs() < 1e-6, "JSBSim's +rudder is nose left: {a:?}");
        assert!((a.throttle - 0.7).abs() < 1e-6, "{a:?}");
        // The control-group order is what the default always was.
        assert_eq!(Mixer::default(), Mixer::preset(MixerPreset::Px4ControlGroups));
    }

    #[test]
    fn a_mixer_is_a_preset_name_or_a_table() {
        #[derive(Deserialize)]
        struct T {
            mixer: MixerSetting,
        }
        let t: T = toml::from_str("mixer = \"px4-plane\"").unwrap();
        assert_eq!(t.mixer.mixer(), Mixer::preset(MixerPreset::Px4Plane));
        let table = "[mixer]\naileron = { channel = 6, scale = 1.0, minus = 5 }\nelevator = { channel = 7, scale = -1.0 }\n\
                     rudder = { channel = 2, scale = -1.0 }\nthrottle = { channel = 4, scale = 1.0 }\n";
        let t: T = toml::from_str(table).unwrap();
        assert_eq!(t.mixer.mixer(), Mixer::preset(MixerPreset::Px4Plane));
        assert!(toml::from_str::<T>("mixer = \"ardupilot\"").is_err());
    }

    #[test]
    fn hil_time_starts_after_zero() {
        assert_eq!(hil_time_us(0.0), HIL_TIME_OFFSET_US);
        assert_eq!(hil_time_us(2.5), HIL_TIME_OFFSET_US + 2_500_000);
    }
}
