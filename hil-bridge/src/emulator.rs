//! The flight-controller emulator: the autopilot behind the packet protocol,
//! exactly as a board would run it — in process for `--fc loopback`, or as
//! the `saa-fc-emu` binary on a pty, UDP or SLCAN. It knows only what the
//! sensor packets tell it.
//!
//! Lockstep: it steps once per `Sync`, with the sensors received since the
//! previous one, and answers with an `Actuator` that acknowledges the Sync's
//! sequence number (a repeated Sync gets the same answer again). Free-running
//! (`Hello.lockstep = 0`): it steps on its own timer at the controller rate.

use crate::convert;
use crate::link::{Link, LinkCounters};
use crate::protocol::{self, Body, FcStatus, HelloAck, PROTOCOL_VERSION, Packet};
use autopilot::{Autopilot, AutopilotConfig, SensorInputs};
use saa_types::{ActuatorCommand, Guidance};
use serde::Serialize;
use std::time::Duration;

#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    pub autopilot: AutopilotConfig,
    pub board_id: u32,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self { autopilot: AutopilotConfig::default(), board_id: 0x5aa1 }
    }
}

/// What the emulator did, when its link closed.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EmulatorReport {
    pub steps: u64,
    pub repeated_syncs: u64,
    pub sensor_packets: u64,
    pub rejected_hellos: u64,
    pub link: LinkCounters,
}

fn status_packet(ap: &Autopilot) -> FcStatus {
    let s = ap.status();
    FcStatus {
        roll_rad: s.roll_rad as f32,
        pitch_rad: s.pitch_rad as f32,
        yaw_rad: s.yaw_rad as f32,
        course_rad: s.course_rad as f32,
        altitude_m: s.altitude_m as f32,
        climb_rate_mps: s.climb_rate_mps as f32,
        airspeed_mps: s.airspeed_mps as f32,
        target_course_rad: s.target_course_rad as f32,
        target_altitude_m: s.target_altitude_m as f32,
        target_airspeed_mps: s.target_airspeed_mps as f32,
        mode: if !s.engaged {
            0
        } else if s.avoiding {
            3
        } else if s.waypoint.is_some() {
            2
        } else {
            1
        },
        engaged: u8::from(s.engaged),
        waypoint: s.waypoint.map_or(u16::MAX, |w| w.min(usize::from(u16::MAX - 1)) as u16),
        reserved: 0,
    }
}

struct State {
    cfg: EmulatorConfig,
    autopilot: Option<Autopilot>,
    pending: SensorInputs,
    guidance: Guidance,
    last_sync_seq: Option<u32>,
    last_answer: Option<(Body, Body)>,
    last_imu_seq: u32,
    lockstep: bool,
    rate_hz: u16,
    report: EmulatorReport,
}

impl State {
    fn step(&mut self, dt_s: f64) -> Option<(protocol::Actuator, FcStatus)> {
        let ap = self.autopilot.as_mut()?;
        let cmd: ActuatorCommand = ap.step(dt_s, &self.pending, &self.guidance);
        self.pending = SensorInputs::default();
        self.report.steps += 1;
        let actuator =
            protocol::Actuator { ack_seq: 0, reserved: 0, board_time_ns: 0, channels: convert::channels(&cmd) };
        Some((actuator, status_packet(ap)))
    }
}

/// Serves one simulator session until the link closes.
pub async fn serve(mut link: Link, cfg: EmulatorConfig) -> EmulatorReport {
    let mut st = State {
        cfg,
        autopilot: None,
        pending: SensorInputs::default(),
        guidance: Guidance::default(),
        last_sync_seq: None,
        last_answer: None,
        last_imu_seq: 0,
        lockstep: true,
        rate_hz: 120,
        report: EmulatorReport::default(),
    };
    let mut timer: Option<tokio::time::Interval> = None;
    let mut last_t_ns = 0u64;
    loop {
        let packet = match &mut timer {
            Some(t) => tokio::select! {
                p = link.recv() => p,
                _ = t.tick() => {
                    // Free-running: our own clock sets the pace.
                    let dt = 1.0 / f64::from(st.rate_hz.max(1));
                    if let Some((mut a, s)) = st.step(dt) {
                        a.ack_seq = st.last_imu_seq;
                        let _ = link.send(last_t_ns, Body::Actuator(a)).await;
                        let _ = link.send(last_t_ns, Body::FcStatus(s)).await;
                    }
                    continue;
                }
            },
            None => link.recv().await,
        };
        let Some(Packet { seq, t_ns, body }) = packet else { break };
        last_t_ns = last_t_ns.max(t_ns);
        match body {
            Body::Hello(h) => {
                let ok = h.protocol_version == PROTOCOL_VERSION && h.role == protocol::ROLE_SIMULATOR;
                if !ok {
                    st.report.rejected_hellos += 1;
                }
                st.lockstep = h.lockstep != 0;
                st.rate_hz = h.controller_rate_hz;
                let ack = HelloAck {
                    protocol_version: PROTOCOL_VERSION,
                    accepted: u8::from(ok),
                    reserved: 0,
                    board_id: st.cfg.board_id,
                };
                let _ = link.send(t_ns, Body::HelloAck(ack)).await;
                timer = (!st.lockstep && ok).then(|| {
                    let mut t = tokio::time::interval(Duration::from_secs_f64(1.0 / f64::from(st.rate_hz.max(1))));
                    t.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
                    t
                });
            }
            Body::Engage(e) => {
                st.autopilot = Some(Autopilot::new(st.cfg.autopilot.clone(), convert::command(&e.channels)));
            }
            Body::Imu(p) => {
                st.pending.imu = Some(convert::imu_sample(t_ns, &p));
                st.last_imu_seq = seq;
                st.report.sensor_packets += 1;
            }
            Body::Mag(p) => {
                st.pending.mag = Some(convert::mag_sample(t_ns, &p));
                st.report.sensor_packets += 1;
            }
            Body::Baro(p) => {
                st.pending.baro = Some(convert::baro_sample(t_ns, &p));
                st.report.sensor_packets += 1;
            }
            Body::Airdata(p) => {
                st.pending.pitot = Some(convert::pitot_sample(t_ns, &p));
                st.report.sensor_packets += 1;
            }
            Body::Gps(p) => {
                st.pending.gps = Some(convert::gps_fix(t_ns, &p));
                st.report.sensor_packets += 1;
            }
            Body::Guidance(g) => {
                st.guidance = if g.mode == 0 {
                    Guidance::default()
                } else {
                    Guidance {
                        course_rad: (g.valid & protocol::GUIDANCE_COURSE != 0).then_some(f64::from(g.course_rad)),
                        altitude_m: (g.valid & protocol::GUIDANCE_ALTITUDE != 0).then_some(f64::from(g.altitude_m)),
                        airspeed_mps: (g.valid & protocol::GUIDANCE_AIRSPEED != 0).then_some(f64::from(g.airspeed_mps)),
                    }
                };
            }
            Body::Sync(sync) => {
                if st.last_sync_seq == Some(seq) {
                    // A retransmitted Sync: our answer was lost; say it again.
                    st.report.repeated_syncs += 1;
                    if let Some((a, s)) = st.last_answer {
                        let _ = link.send(t_ns, s).await;
                        let _ = link.send(t_ns, a).await;
                    }
                    continue;
                }
                let dt = f64::from(sync.dt_ns) * 1e-9;
                if let Some((mut a, s)) = st.step(dt) {
                    a.ack_seq = seq;
                    a.board_time_ns = t_ns;
                    let answer = (Body::Actuator(a), Body::FcStatus(s));
                    st.last_sync_seq = Some(seq);
                    st.last_answer = Some(answer);
                    // The status first: the simulator has it when the actuator packet ends its step.
                    let _ = link.send(t_ns, answer.1).await;
                    let _ = link.send(t_ns, answer.0).await;
                }
            }
            Body::Heartbeat(_) => {
                let hb = protocol::Heartbeat {
                    uptime_ms: (t_ns / 1_000_000) as u32,
                    rx_bad: link.counters().rx_bad.min(u64::from(u16::MAX)) as u16,
                    state: u8::from(st.autopilot.is_some()),
                    reserved: 0,
                };
                let _ = link.send(t_ns, Body::Heartbeat(hb)).await;
            }
            Body::Bye(_) => break,
            Body::HelloAck(_) | Body::Actuator(_) | Body::FcStatus(_) => {}
        }
    }
    st.report.link = link.counters();
    // The port is free again when we return: a next session may bind it at once.
    link.close().await;
    st.report
}
