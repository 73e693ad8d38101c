//! DroneCAN (UAVCAN v0) adapter: simulated sensor nodes publish RawIMU,
//! MagneticFieldStrength2, StaticPressure, StaticTemperature, RawAirData and
//! Fix2 (plus NodeStatus) on the CAN bus; the autopilot's esc.RawCommand and
//! actuator.ArrayCommand move our throttle and surfaces. No crate has these
//! types; they are written here from the DSDL and checked against pydronecan.

// Wall time only for link timeouts and pacing against a real bus.
#![allow(clippy::disallowed_methods)]

pub mod bits;
pub mod transfer;
pub mod types;

use crate::framing::can::CanFrame;
use crate::session::{Failsafe, LinkReport, Loss, LossWatch, SessionConfig};
use crate::slcan;
use saa_types::{ActuatorCommand, BaroSample, GpsFix, ImuSample, MagSample, PitotSample};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio::time::Instant;
use transfer::{Receiver, ReceiverStats, Transmitter};
use types::*;

/// Raw CAN frames in and out of an SLCAN adapter or a SocketCAN interface.
pub struct CanPort {
    name: String,
    tx: mpsc::Sender<CanFrame>,
    rx: mpsc::Receiver<CanFrame>,
    tasks: Vec<JoinHandle<()>>,
    pub tx_frames: Arc<AtomicU64>,
    pub rx_frames: Arc<AtomicU64>,
    pub rx_bad_lines: Arc<AtomicU64>,
}

impl std::fmt::Debug for CanPort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CanPort").field("name", &self.name).finish()
    }
}

impl Drop for CanPort {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

impl CanPort {
    /// SLCAN on a byte stream. `adapter`: answer setup commands the way a
    /// USB-CAN adapter does (when our side stands for the bus, as in a pty test).
    pub fn slcan<S: AsyncRead + AsyncWrite + Send + 'static>(name: String, s: S, adapter: bool) -> CanPort {
        let (mut r, mut w) = tokio::io::split(s);
        let (tx, mut out_rx) = mpsc::channel::<CanFrame>(4096);
        let (in_tx, rx) = mpsc::channel::<CanFrame>(4096);
        let (wire_tx, mut wire_rx) = mpsc::channel::<Vec<u8>>(4096);
        let (txc, rxc, bad) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
        let wire = tokio::spawn(async move {
            if !adapter {
                let _ = w.write_all(b"C\rS8\rO\r").await;
            }
            while let Some(bytes) = wire_rx.recv().await {
                if w.write_all(&bytes).await.is_err() {
                    break;
                }
                let _ = w.flush().await;
            }
        });
        let (wt, tc) = (wire_tx.clone(), txc.clone());
        let writer = tokio::spawn(async move {
            while let Some(f) = out_rx.recv().await {
                if wt.send(slcan::encode(&f).into_bytes()).await.is_err() {
                    break;
                }
                tc.fetch_add(1, Relaxed);
            }
        });
        let (rc, bc) = (rxc.clone(), bad.clone());
        let reader = tokio::spawn(async move {
            let mut dec = slcan::LineDecoder::default();
            let mut buf = vec![0u8; 4096];
            let mut frames = Vec::new();
            while let Ok(n) = r.read(&mut buf).await {
                if n == 0 {
                    break;
                }
                let mut acks = 0;
                dec.push(&buf[..n], |line| match line {
                    slcan::Line::Frame(f) => frames.push(f),
                    slcan::Line::Bad => {
                        bc.fetch_add(1, Relaxed);
                    }
                    // A host's setup command means the other end is a host
                    // (pydronecan over a null-modem pty), not an adapter: ack
                    // it as an adapter would. Adapters never send these, and
                    // their own acks and `z` replies are left unanswered, so
                    // two ends cannot ping-pong.
                    slcan::Line::Command(c) if adapter || slcan::is_host_setup_command(c) => acks += 1,
                    _ => {}
                });
                for _ in 0..acks {
                    let _ = wire_tx.send(b"\r".to_vec()).await;
                }
                for f in frames.drain(..) {
                    rc.fetch_add(1, Relaxed);
                    if in_tx.send(f).await.is_err() {
                        return;
                    }
                }
            }
        });
        CanPort { name, tx, rx, tasks: vec![wire, writer, reader], tx_frames: txc, rx_frames: rxc, rx_bad_lines: bad }
    }

    /// A SocketCAN interface (classic CAN).
    #[cfg(target_os = "linux")]
    pub fn socketcan(iface: &str) -> std::io::Result<CanPort> {
        let sock = Arc::new(crate::socketcan_io::Socket::open(iface, crate::framing::can::CanMode::Classic)?);
        let (tx, mut out_rx) = mpsc::channel::<CanFrame>(4096);
        let (in_tx, rx) = mpsc::channel::<CanFrame>(4096);
        let (txc, rxc, bad) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
        let (ws, tc) = (sock.clone(), txc.clone());
        let writer = tokio::spawn(async move {
            while let Some(f) = out_rx.recv().await {
                if ws.write(&f).await.is_ok() {
                    tc.fetch_add(1, Relaxed);
                }
            }
        });
        let rc = rxc.clone();
        let reader = tokio::spawn(async move {
            loop {
                match sock.read().await {
                    Ok(Some(f)) => {
                        rc.fetch_add(1, Relaxed);
                        if in_tx.send(f).await.is_err() {
                            return;
                        }
                    }
                    Ok(None) => {}
                    Err(_) => return,
                }
            }
        });
        Ok(CanPort {
            name: format!("can:{iface}"),
            tx,
            rx,
            tasks: vec![writer, reader],
            tx_frames: txc,
            rx_frames: rxc,
            rx_bad_lines: bad,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub async fn send(&self, f: CanFrame) -> bool {
        self.tx.send(f).await.is_ok()
    }

    pub async fn recv(&mut self) -> Option<CanFrame> {
        self.rx.recv().await
    }

    pub fn try_recv(&mut self) -> Option<CanFrame> {
        self.rx.try_recv().ok()
    }
}

/// One of our actuators driven by an actuator.ArrayCommand entry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorMap {
    pub actuator_id: u8,
    pub scale: f64,
}

/// Node ids of the simulated sensors and the actuator mapping.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DroneCanConfig {
    pub imu_node: u8,
    pub mag_node: u8,
    pub air_data_node: u8,
    pub gps_node: u8,
    pub aileron: ActuatorMap,
    pub elevator: ActuatorMap,
    pub rudder: ActuatorMap,
    /// esc.RawCommand index that drives the throttle (cmd / 8191, negative = 0).
    pub throttle_esc: usize,
    /// How long to wait at start for another node (the autopilot's 1 Hz
    /// NodeStatus, or a command) before giving up, s.
    pub wait_for_node_s: f64,
}

impl Default for DroneCanConfig {
    fn default() -> Self {
        Self {
            imu_node: 20,
            mag_node: 21,
            air_data_node: 22,
            gps_node: 23,
            aileron: ActuatorMap { actuator_id: 0, scale: 1.0 },
            elevator: ActuatorMap { actuator_id: 1, scale: 1.0 },
            rudder: ActuatorMap { actuator_id: 2, scale: 1.0 },
            throttle_esc: 0,
            wait_for_node_s: 10.0,
        }
    }
}

impl DroneCanConfig {
    pub fn validate(&self) -> Result<(), String> {
        for (name, n) in [
            ("imu_node", self.imu_node),
            ("mag_node", self.mag_node),
            ("air_data_node", self.air_data_node),
            ("gps_node", self.gps_node),
        ] {
            if !(1..=125).contains(&n) {
                return Err(format!("{name} {n} is not a DroneCAN node id (1…125)"));
            }
        }
        if !(0.1..=600.0).contains(&self.wait_for_node_s) {
            return Err(format!("wait_for_node_s {} is not within 0.1…600 s", self.wait_for_node_s));
        }
        if self.throttle_esc >= 20 {
            return Err(format!("throttle_esc {} is beyond RawCommand's 20 channels", self.throttle_esc));
        }
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DroneCanError {
    #[error(
        "DroneCAN on {spec}: no other node (no NodeStatus, no command) heard within {timeout:?} — is the autopilot on the bus, at the same bit rate?"
    )]
    NoNode { spec: String, timeout: Duration },
    #[error("DroneCAN autopilot on {spec}: the CAN port closed")]
    Closed { spec: String },
    #[error(
        "DroneCAN autopilot on {spec} stopped commanding at t = {t_s:.3} s (no RawCommand/ArrayCommand for {timeout:?}); failsafe = abort"
    )]
    Lost { spec: String, t_s: f64, timeout: Duration },
}

/// The simulator's side of a DroneCAN bus: sensor nodes out, commands in.
#[derive(Debug)]
pub struct DroneCanSession {
    port: CanPort,
    cfg: DroneCanConfig,
    session: SessionConfig,
    tx: Transmitter,
    rx: Receiver,
    trim: ActuatorCommand,
    last: ActuatorCommand,
    last_imu_t: Option<f64>,
    last_baro: Option<BaroSample>,
    commanded_since_imu: bool,
    imu_sent_at: Option<Instant>,
    /// Command types the autopilot has sent, and those received since the last RawIMU:
    /// a synchronous step waits until every kind it knows has come.
    kinds_seen: std::collections::BTreeSet<u16>,
    kinds_since_imu: std::collections::BTreeSet<u16>,
    /// The first foreign node heard (the autopilot, presumably).
    peer_node: Option<u8>,
    watch: LossWatch,
    last_answer: Instant,
    rtts_us: Vec<f64>,
    counts: (u64, u64), // steps, commands
}

impl DroneCanSession {
    pub fn new(port: CanPort, cfg: DroneCanConfig, session: SessionConfig, trim: ActuatorCommand) -> Self {
        Self {
            port,
            cfg,
            session,
            tx: Transmitter::default(),
            rx: Receiver::new(),
            trim,
            last: trim,
            last_imu_t: None,
            last_baro: None,
            commanded_since_imu: true,
            imu_sent_at: None,
            kinds_seen: Default::default(),
            kinds_since_imu: Default::default(),
            peer_node: None,
            watch: LossWatch::default(),
            last_answer: Instant::now(),
            rtts_us: Vec::new(),
            counts: (0, 0),
        }
    }

    /// Announces our sensor nodes and waits until another node speaks
    /// (autopilots send NodeStatus at 1 Hz), so a run never starts against an
    /// empty bus.
    pub async fn connect(
        port: CanPort,
        cfg: DroneCanConfig,
        session: SessionConfig,
        trim: ActuatorCommand,
    ) -> Result<Self, DroneCanError> {
        let timeout = Duration::from_secs_f64(cfg.wait_for_node_s);
        let mut s = Self::new(port, cfg, session, trim);
        tracing::info!(target: "hil", "{}: waiting up to {timeout:?} for the autopilot's NodeStatus", s.port.name());
        let deadline = Instant::now() + timeout;
        while s.peer_node.is_none() {
            s.heartbeat(0.0).await;
            let until = (Instant::now() + Duration::from_millis(500)).min(deadline);
            while s.peer_node.is_none() {
                match tokio::time::timeout_at(until, s.port.recv()).await {
                    Ok(Some(f)) => s.take(&f),
                    Ok(None) => return Err(DroneCanError::Closed { spec: s.port.name().into() }),
                    Err(_) => break,
                }
            }
            if s.peer_node.is_none() && Instant::now() >= deadline {
                return Err(DroneCanError::NoNode { spec: s.port.name().into(), timeout });
            }
        }
        tracing::info!(target: "hil", "{}: node {} is on the bus", s.port.name(), s.peer_node.unwrap_or(0));
        s.last_answer = Instant::now();
        Ok(s)
    }

    async fn publish(&mut self, dt: DataType, priority: u8, node: u8, payload: Vec<u8>) {
        for f in self.tx.frames(&dt, priority, node, &payload) {
            self.port.send(f).await;
        }
    }

    pub async fn imu(&mut self, s: &ImuSample) {
        // Late commands of the previous cycle belong to it, not to this one.
        while let Some(f) = self.port.try_recv() {
            self.take(&f);
        }
        self.kinds_since_imu.clear();
        let dt = self.last_imu_t.map_or(0.0, |t| (s.t_s - t).max(0.0));
        self.last_imu_t = Some(s.t_s);
        let f = |v: [f64; 3]| v.map(|x| x as f32);
        let integral = |v: [f64; 3]| v.map(|x| (x * dt) as f32);
        let m = RawImu {
            timestamp_usec: (s.t_s * 1e6).round() as u64,
            integration_interval_s: dt as f32,
            rate_gyro_latest_radps: f(s.gyro_body_radps),
            rate_gyro_integral_rad: integral(s.gyro_body_radps),
            accelerometer_latest_mps2: f(s.accel_body_mps2),
            accelerometer_integral_mps: integral(s.accel_body_mps2),
        };
        self.publish(RAW_IMU, 8, self.cfg.imu_node, m.encode()).await;
        self.commanded_since_imu = false;
        self.imu_sent_at = Some(Instant::now());
    }

    pub async fn mag(&mut self, s: &MagSample) {
        let m = MagneticFieldStrength2 { sensor_id: 0, magnetic_field_ga: s.field_body_ut.map(|v| (v / 100.0) as f32) };
        self.publish(MAGNETIC_FIELD_STRENGTH2, 16, self.cfg.mag_node, m.encode()).await;
    }

    pub async fn baro(&mut self, s: &BaroSample) {
        self.last_baro = Some(*s);
        let p = StaticPressure { static_pressure_pa: s.static_pa as f32, static_pressure_variance: 4.0 };
        self.publish(STATIC_PRESSURE, 16, self.cfg.air_data_node, p.encode()).await;
        let t = StaticTemperature { static_temperature_k: s.temperature_k as f32, static_temperature_variance: 1.0 };
        self.publish(STATIC_TEMPERATURE, 16, self.cfg.air_data_node, t.encode()).await;
    }

    pub async fn pitot(&mut self, s: &PitotSample) {
        let (static_pa, temp_k) =
            self.last_baro.map_or((f32::NAN, f32::NAN), |b| (b.static_pa as f32, b.temperature_k as f32));
        let a = RawAirData {
            flags: 0,
            static_pressure_pa: static_pa,
            differential_pressure_pa: s.differential_pa as f32,
            static_pressure_sensor_temperature_k: temp_k,
            differential_pressure_sensor_temperature_k: temp_k,
            static_air_temperature_k: temp_k,
            pitot_temperature_k: temp_k,
        };
        self.publish(RAW_AIR_DATA, 16, self.cfg.air_data_node, a.encode()).await;
    }

    pub async fn gps(&mut self, f: &GpsFix) {
        let m = Fix2 {
            timestamp_usec: (f.t_delivered_s * 1e6).round() as u64,
            gnss_timestamp_usec: (f.t_valid_s * 1e6).round() as u64,
            gnss_time_standard: 0,
            num_leap_seconds: 0,
            longitude_deg_1e8: (f.lon_deg * 1e8).round() as i64,
            latitude_deg_1e8: (f.lat_deg * 1e8).round() as i64,
            height_ellipsoid_mm: (f.alt_m * 1e3).round() as i32,
            height_msl_mm: (f.alt_m * 1e3).round() as i32,
            ned_velocity_mps: f.vel_ned_mps.map(|v| v as f32),
            sats_used: f.satellites.min(63),
            status: match f.fix {
                saa_types::GpsFixType::Fix3d => 3,
                saa_types::GpsFixType::Fix2d => 2,
                saa_types::GpsFixType::NoFix => 0,
            },
            mode: 0,
            sub_mode: 0,
            pdop: (f.hdop * 1.3) as f32,
        };
        self.publish(FIX2, 16, self.cfg.gps_node, m.encode()).await;
    }

    /// NodeStatus from every simulated sensor node (once a second).
    pub async fn heartbeat(&mut self, t_s: f64) {
        let s = NodeStatus { uptime_sec: t_s as u32, health: 0, mode: 0, sub_mode: 0, vendor_specific_status_code: 0 };
        for node in [self.cfg.imu_node, self.cfg.mag_node, self.cfg.air_data_node, self.cfg.gps_node] {
            self.publish(NODE_STATUS, 24, node, s.encode()).await;
        }
    }

    fn take(&mut self, f: &CanFrame) {
        let Some(Ok(t)) = self.rx.push(f) else { return };
        if self.peer_node.is_none()
            && ![self.cfg.imu_node, self.cfg.mag_node, self.cfg.air_data_node, self.cfg.gps_node]
                .contains(&t.source_node)
        {
            self.peer_node = Some(t.source_node);
        }
        let changed = match t.data_type_id {
            id if id == RAW_COMMAND.id => match decode_raw_command(&t.payload) {
                Some(cmd) if cmd.len() > self.cfg.throttle_esc => {
                    self.last.throttle = (f64::from(cmd[self.cfg.throttle_esc]) / 8191.0).clamp(0.0, 1.0);
                    true
                }
                _ => false,
            },
            id if id == ARRAY_COMMAND.id => match decode_array_command(&t.payload) {
                Some(cmds) => {
                    for c in &cmds {
                        let v = f64::from(c.command_value);
                        for (map, slot) in [
                            (self.cfg.aileron, &mut self.last.aileron),
                            (self.cfg.elevator, &mut self.last.elevator),
                            (self.cfg.rudder, &mut self.last.rudder),
                        ] {
                            if c.actuator_id == map.actuator_id {
                                *slot = (v * map.scale).clamp(-1.0, 1.0);
                            }
                        }
                    }
                    true
                }
                None => false,
            },
            _ => false,
        };
        if changed {
            self.counts.1 += 1;
            self.kinds_seen.insert(t.data_type_id);
            self.kinds_since_imu.insert(t.data_type_id);
            self.commanded_since_imu = self.kinds_since_imu.is_superset(&self.kinds_seen);
            self.last_answer = Instant::now();
            if let Some(sent) = self.imu_sent_at.take() {
                self.rtts_us.push(sent.elapsed().as_secs_f64() * 1e6);
            }
        }
    }

    /// One controller step. Synchronous mode (lockstep, the default without
    /// `--realtime`): waits until every kind of command the autopilot sends
    /// (ArrayCommand, RawCommand) has arrived after the latest RawIMU — for
    /// autopilots that answer each IMU sample. Free-running: takes what is there.
    pub async fn step(&mut self, t_s: f64) -> Result<(ActuatorCommand, bool), DroneCanError> {
        self.counts.0 += 1;
        while let Some(f) = self.port.try_recv() {
            self.take(&f);
        }
        if self.session.lockstep && !self.commanded_since_imu {
            let budget = if self.watch.lost { self.session.retry } else { self.session.timeout };
            let until = Instant::now() + budget;
            while !self.commanded_since_imu {
                match tokio::time::timeout_at(until, self.port.recv()).await {
                    Ok(Some(f)) => self.take(&f),
                    Ok(None) => return Err(DroneCanError::Closed { spec: self.port.name().into() }),
                    Err(_) => break,
                }
            }
        }
        let silent = self.last_answer.elapsed();
        let answered = if self.session.lockstep { self.commanded_since_imu } else { silent < self.session.timeout };
        let failsafe = self.session.failsafe;
        let why = || format!("no DroneCAN command for {silent:?}");
        match self.watch.check(t_s, answered, !answered, failsafe, why, "autopilot commanding again") {
            Loss::Abort => {
                return Err(DroneCanError::Lost { spec: self.port.name().into(), t_s, timeout: self.session.timeout });
            }
            Loss::Failsafe => {
                return Ok((if failsafe == Failsafe::Neutral { self.trim } else { self.last }, true));
            }
            Loss::Fine => {}
        }
        Ok((self.last, false))
    }

    pub fn receiver_stats(&self) -> ReceiverStats {
        self.rx.stats
    }

    pub fn health_line(&self) -> String {
        format!(
            "{} (autopilot node {}): {} frames out, {} in, {} bad transfers, {} commands, {} time-outs{}",
            self.port.name(),
            self.peer_node.map_or("?".into(), |n| n.to_string()),
            self.port.tx_frames.load(Relaxed),
            self.port.rx_frames.load(Relaxed),
            self.rx.stats.errors,
            self.counts.1,
            self.watch.timeouts,
            if self.watch.lost { ", AUTOPILOT LOST (failsafe)" } else { "" }
        )
    }

    pub fn report(&self) -> LinkReport {
        let (rtt_median_us, rtt_p99_us, rtt_max_us) = crate::session::rtt_percentiles(&self.rtts_us);
        LinkReport {
            spec: format!("{},dronecan", self.port.name()),
            mode: if self.session.lockstep {
                crate::session::LinkMode::Lockstep
            } else {
                crate::session::LinkMode::Unpaced
            },
            counters: crate::link::LinkCounters {
                tx_packets: self.port.tx_frames.load(Relaxed),
                tx_units: self.port.tx_frames.load(Relaxed),
                rx_packets: self.rx.stats.transfers,
                rx_units: self.port.rx_frames.load(Relaxed),
                rx_bad: self.rx.stats.errors + self.port.rx_bad_lines.load(Relaxed),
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
}
