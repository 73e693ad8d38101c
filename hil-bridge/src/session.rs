//! The simulator's side of a flight-controller link: handshake, sensor
//! packets out, lockstep steps with retransmission, free-running (real-time)
//! actuator intake, time-outs and the failsafe policy, round-trip statistics.
//!
//! Wall-clock time is used here on purpose: time-outs and round-trip times of
//! a link to a board are wall-clock by nature. In lockstep nothing wall-clock
//! reaches the simulation unless the controller is lost (then the failsafe
//! decides, as on a real bench).
#![allow(clippy::disallowed_methods)]

use crate::convert;
use crate::link::{Link, LinkCounters};
use crate::protocol::{self, Body, Engage, FcStatus, Hello, PROTOCOL_VERSION, Packet};
use saa_types::{ActuatorCommand, BaroSample, GpsFix, Guidance, ImuSample, MagSample, PitotSample};
use serde::{Deserialize, Serialize};
use std::time::Duration;
use tokio::time::Instant;

/// How long a lockstep step waits for the board's status after its actuator
/// packet, for a board that sends it after the actuator (a lost status is
/// simply not logged). A board that sends its status first — ours does, as
/// docs/hil-protocol.md recommends — costs no wait, and what is logged then
/// does not depend on timing.
const STATUS_WAIT: Duration = Duration::from_millis(20);

/// Where the board puts its per-step status, learned on the first lockstep step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StatusOrder {
    Unknown,
    /// Before the actuator packet: it is in when the step ends.
    Before,
    /// After it (or never): each step waits up to STATUS_WAIT.
    After,
}

/// What to fly when the controller stops answering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failsafe {
    /// Keep the last command received.
    #[default]
    Hold,
    /// The trimmed actuator state the controller engaged from.
    Neutral,
    /// Stop the run with an error (the telemetry so far is kept).
    Abort,
}

#[derive(Debug, Clone)]
pub struct SessionConfig {
    pub lockstep: bool,
    pub controller_rate_hz: u16,
    /// Re-send an unanswered Sync after this long.
    pub retry: Duration,
    /// Declare the controller lost after this long without an answer.
    pub timeout: Duration,
    pub failsafe: Failsafe,
    pub session_id: u32,
}

/// Median, p99 and maximum of the round trips, µs (None before the first).
pub fn rtt_percentiles(rtts_us: &[f64]) -> (Option<f64>, Option<f64>, Option<f64>) {
    let mut r = rtts_us.to_vec();
    r.sort_by(f64::total_cmp);
    let pct = |q: f64| (!r.is_empty()).then(|| r[((r.len() - 1) as f64 * q).round() as usize]);
    (pct(0.5), pct(0.99), r.last().copied())
}

/// A timeline entry for the summary.
#[derive(Debug, Clone, Serialize)]
pub struct LinkEvent {
    pub t_s: f64,
    pub event: String,
}

/// What a step's loss check decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Loss {
    /// The autopilot answers: use its commands.
    Fine,
    /// Lost (now or still): apply the failsafe this step.
    Failsafe,
    /// Just lost, and the failsafe is to abort the run.
    Abort,
}

/// The lost / answering-again bookkeeping of the MAVLink and DroneCAN
/// adapters: the time-out and failsafe-step counts and the event timeline.
#[derive(Debug, Default)]
pub(crate) struct LossWatch {
    pub lost: bool,
    pub timeouts: u64,
    pub failsafe_steps: u64,
    pub events: Vec<LinkEvent>,
}

impl LossWatch {
    pub fn note(&mut self, t_s: f64, event: String) {
        tracing::warn!(target: "hil", "t = {t_s:.3} s: {event}");
        self.events.push(LinkEvent { t_s, event });
    }

    /// One step: `lose` when this step's silence counts as a loss, `answered`
    /// when the autopilot answered; `why` and `back` word the events.
    pub fn check(
        &mut self,
        t_s: f64,
        answered: bool,
        lose: bool,
        failsafe: Failsafe,
        why: impl FnOnce() -> String,
        back: &str,
    ) -> Loss {
        if lose && !self.lost {
            self.lost = true;
            self.timeouts += 1;
            self.note(t_s, format!("{}: failsafe {failsafe:?}", why()));
            if failsafe == Failsafe::Abort {
                return Loss::Abort;
            }
        } else if answered && self.lost {
            self.lost = false;
            self.note(t_s, back.into());
        }
        if self.lost {
            self.failsafe_steps += 1;
            Loss::Failsafe
        } else {
            Loss::Fine
        }
    }
}

/// How the simulation and the board kept time together.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkMode {
    /// Every step waited for the board's answer (it took part in lockstep).
    Lockstep,
    /// Paced to the wall clock; the board answered when it could.
    Realtime,
    /// Neither: as fast as the simulation goes, not waiting for the board
    /// (lockstep asked for, but the board never answered in lockstep).
    Unpaced,
}

impl LinkMode {
    /// The mode of a run: the link's own (`Lockstep` or `Unpaced`) given
    /// whether the simulation was paced to the wall clock.
    pub fn paced(self, realtime: bool) -> Self {
        match self {
            Self::Lockstep => Self::Lockstep,
            _ if realtime => Self::Realtime,
            _ => Self::Unpaced,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
            Self::Unpaced => "unpaced",
        }
    }
}

impl std::fmt::Display for LinkMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Link health for `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct LinkReport {
    pub spec: String,
    pub mode: LinkMode,
    pub counters: LinkCounters,
    pub steps: u64,
    pub retries: u64,
    pub timeouts: u64,
    pub failsafe_steps: u64,
    pub stale_actuators: u64,
    pub rtt_median_us: Option<f64>,
    pub rtt_p99_us: Option<f64>,
    pub rtt_max_us: Option<f64>,
    pub events: Vec<LinkEvent>,
}

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("flight controller on {spec}: no answer to the handshake within {timeout:?}")]
    NoHandshake { spec: String, timeout: Duration },
    #[error("flight controller on {spec} speaks protocol version {got}; this simulator speaks {PROTOCOL_VERSION}")]
    Version { spec: String, got: u8 },
    #[error("flight controller on {spec} refused the session")]
    Refused { spec: String },
    #[error("flight controller on {spec}: the link closed")]
    Closed { spec: String },
    #[error(
        "flight controller on {spec} stopped answering at t = {t_s:.3} s (no actuator packet for {timeout:?}); failsafe = abort"
    )]
    Lost { spec: String, t_s: f64, timeout: Duration },
}

/// One step's outcome.
#[derive(Debug, Clone, Copy)]
pub struct StepOutcome {
    pub command: ActuatorCommand,
    /// The controller's latest self-report, if one arrived.
    pub status: Option<FcStatus>,
    /// The command is the failsafe's, not the controller's.
    pub failsafe: bool,
}

#[derive(Debug)]
pub struct Session {
    link: Link,
    cfg: SessionConfig,
    trim: ActuatorCommand,
    last: ActuatorCommand,
    status: Option<FcStatus>,
    status_order: StatusOrder,
    lost: bool,
    last_answer: Instant,
    rtts_us: Vec<f64>,
    /// Send time of recent packets by seq (free-running latency).
    sent: std::collections::VecDeque<(u32, Instant)>,
    report_counts: (u64, u64, u64, u64, u64), // steps, retries, timeouts, failsafe_steps, stale
    events: Vec<LinkEvent>,
}

impl Session {
    /// Handshake (`Hello` → `HelloAck`, version checked), then `Engage`.
    pub async fn connect(mut link: Link, cfg: SessionConfig, trim: ActuatorCommand) -> Result<Self, SessionError> {
        let spec = link.name().to_owned();
        let hello = Hello {
            protocol_version: PROTOCOL_VERSION,
            role: protocol::ROLE_SIMULATOR,
            lockstep: u8::from(cfg.lockstep),
            reserved: 0,
            controller_rate_hz: cfg.controller_rate_hz,
            reserved2: 0,
            session_id: cfg.session_id,
        };
        let deadline = Instant::now() + cfg.timeout.max(Duration::from_secs(2));
        let mut attempt = 0;
        let hello_packet = link.send(0, Body::Hello(hello)).await.ok_or(SessionError::Closed { spec: spec.clone() })?;
        loop {
            let wait = tokio::time::timeout(cfg.retry.max(Duration::from_millis(100)), link.recv()).await;
            match wait {
                Ok(Some(Packet { body: Body::HelloAck(ack), .. })) => {
                    if ack.protocol_version != PROTOCOL_VERSION {
                        return Err(SessionError::Version { spec, got: ack.protocol_version });
                    }
                    if ack.accepted == 0 {
                        return Err(SessionError::Refused { spec });
                    }
                    break;
                }
                Ok(Some(_)) => continue, // anything before the ack is stale
                Ok(None) => return Err(SessionError::Closed { spec }),
                Err(_) => {
                    if let Some(got) = link.foreign_version() {
                        return Err(SessionError::Version { spec, got });
                    }
                    if Instant::now() > deadline {
                        return Err(SessionError::NoHandshake {
                            spec,
                            timeout: cfg.timeout.max(Duration::from_secs(2)),
                        });
                    }
                    attempt += 1;
                    link.resend(&hello_packet, attempt).await;
                }
            }
        }
        link.send(0, Body::Engage(Engage { channels: convert::channels(&trim) })).await;
        Ok(Self {
            link,
            cfg,
            trim,
            last: trim,
            status: None,
            status_order: StatusOrder::Unknown,
            lost: false,
            last_answer: Instant::now(),
            rtts_us: Vec::new(),
            sent: std::collections::VecDeque::new(),
            report_counts: (0, 0, 0, 0, 0),
            events: Vec::new(),
        })
    }

    pub fn lockstep(&self) -> bool {
        self.cfg.lockstep
    }

    async fn send(&mut self, t_ns: u64, body: Body) {
        if let Some(p) = self.link.send(t_ns, body).await
            && matches!(body, Body::Imu(_))
        {
            self.sent.push_back((p.seq, Instant::now()));
            if self.sent.len() > 256 {
                self.sent.pop_front();
            }
        }
    }

    pub async fn imu(&mut self, s: &ImuSample) {
        self.send(convert::ns(s.t_s), Body::Imu(convert::imu_packet(s))).await;
    }
    pub async fn mag(&mut self, s: &MagSample) {
        self.send(convert::ns(s.t_s), Body::Mag(convert::mag_packet(s))).await;
    }
    pub async fn baro(&mut self, s: &BaroSample) {
        self.send(convert::ns(s.t_s), Body::Baro(convert::baro_packet(s))).await;
    }
    pub async fn pitot(&mut self, s: &PitotSample) {
        self.send(convert::ns(s.t_s), Body::Airdata(convert::airdata_packet(s))).await;
    }
    pub async fn gps(&mut self, f: &GpsFix) {
        self.send(convert::ns(f.t_delivered_s), Body::Gps(convert::gps_packet(f))).await;
    }

    pub async fn guidance(&mut self, t_s: f64, g: &Guidance, saa_status: saa_types::SaaStatus) {
        let mut valid = 0;
        let mut p = protocol::Guidance {
            mode: 0,
            valid: 0,
            saa_status: saa_status.code(),
            reserved: 0,
            course_rad: 0.0,
            altitude_m: 0.0,
            airspeed_mps: 0.0,
            reserved2: [0; 2],
        };
        if let Some(c) = g.course_rad {
            valid |= protocol::GUIDANCE_COURSE;
            p.course_rad = c as f32;
        }
        if let Some(a) = g.altitude_m {
            valid |= protocol::GUIDANCE_ALTITUDE;
            p.altitude_m = a as f32;
        }
        if let Some(v) = g.airspeed_mps {
            valid |= protocol::GUIDANCE_AIRSPEED;
            p.airspeed_mps = v as f32;
        }
        p.valid = valid;
        p.mode = u8::from(valid != 0);
        self.send(convert::ns(t_s), Body::Guidance(p)).await;
    }

    pub async fn heartbeat(&mut self, t_s: f64) {
        let hb = protocol::Heartbeat {
            uptime_ms: (t_s * 1e3) as u32,
            rx_bad: self.link.counters().rx_bad.min(u64::from(u16::MAX)) as u16,
            state: 1,
            reserved: 0,
        };
        self.send(convert::ns(t_s), Body::Heartbeat(hb)).await;
    }

    fn failsafe_command(&self) -> ActuatorCommand {
        match self.cfg.failsafe {
            Failsafe::Hold | Failsafe::Abort => self.last,
            Failsafe::Neutral => self.trim,
        }
    }

    fn note(&mut self, t_s: f64, event: String) {
        tracing::warn!(target: "hil", "t = {t_s:.3} s: {event}");
        self.events.push(LinkEvent { t_s, event });
    }

    fn absorb(&mut self, p: &Packet, t_s: f64) {
        match p.body {
            Body::FcStatus(s) => self.status = Some(s),
            Body::Actuator(a) if !self.cfg.lockstep => {
                self.last = convert::actuator_command(&a);
                self.last_answer = Instant::now();
                if let Some(pos) = self.sent.iter().position(|(seq, _)| *seq == a.ack_seq) {
                    self.rtts_us.push(self.sent[pos].1.elapsed().as_secs_f64() * 1e6);
                }
                if self.lost {
                    self.lost = false;
                    self.note(t_s, "controller answering again".into());
                }
            }
            _ => {}
        }
    }

    /// One controller step at simulation time `t_s` (tick `tick`).
    ///
    /// Lockstep: sends a `Sync`, waits for the `Actuator` that acknowledges it
    /// (re-sending every `retry`), and after `timeout` declares the controller
    /// lost and applies the failsafe; while lost, each step waits one `retry`.
    /// Free-running: takes whatever actuator packets have arrived.
    pub async fn step(&mut self, t_s: f64, tick: u64, dt_s: f64) -> Result<StepOutcome, SessionError> {
        self.report_counts.0 += 1;
        let t_ns = convert::ns(t_s);
        if !self.cfg.lockstep {
            if self.report_counts.0 == 1 {
                // A free-running board answers what it is sent: its silence
                // counts from the first step, not from the connection (the
                // simulator's own set-up, the renderer's start, comes between).
                self.last_answer = self.last_answer.max(Instant::now());
            }
            while let Some(p) = self.link.try_recv() {
                self.absorb(&p, t_s);
            }
            let silent = self.last_answer.elapsed();
            if silent > self.cfg.timeout && !self.lost {
                self.lost = true;
                self.report_counts.2 += 1;
                self.note(t_s, format!("no actuator packet for {silent:?}: failsafe {:?}", self.cfg.failsafe));
                if self.cfg.failsafe == Failsafe::Abort {
                    return Err(SessionError::Lost { spec: self.link.name().into(), t_s, timeout: self.cfg.timeout });
                }
            }
            let failsafe = self.lost;
            if failsafe {
                self.report_counts.3 += 1;
            }
            let command = if failsafe { self.failsafe_command() } else { self.last };
            return Ok(StepOutcome { command, status: self.status, failsafe });
        }

        let sync = protocol::Sync { tick, dt_ns: (dt_s * 1e9).round() as u32, reserved: 0 };
        let spec = self.link.name().to_owned();
        let sent = self.link.send(t_ns, Body::Sync(sync)).await.ok_or(SessionError::Closed { spec: spec.clone() })?;
        let started = Instant::now();
        let budget = if self.lost { self.cfg.retry } else { self.cfg.timeout };
        let mut attempt = 0;
        let mut next_retry = started + self.cfg.retry;
        // This step's status (t_ns = the Sync's), if it comes before the actuator packet.
        let mut step_status = None;
        loop {
            let until = next_retry.min(started + budget);
            match tokio::time::timeout_at(until, self.link.recv()).await {
                Ok(Some(p)) => {
                    if let Body::FcStatus(s) = p.body
                        && p.t_ns == t_ns
                    {
                        step_status = Some(s);
                        continue;
                    }
                    if let Body::Actuator(a) = p.body {
                        if a.ack_seq == sent.seq {
                            self.rtts_us.push(started.elapsed().as_secs_f64() * 1e6);
                            self.last = convert::actuator_command(&a);
                            if step_status.is_some() {
                                self.status_order = StatusOrder::Before;
                            } else if self.status_order != StatusOrder::Before {
                                // A board that sends its status after the actuator packet:
                                // wait a moment for it so the log depends less on timing.
                                let wait_until = Instant::now() + self.cfg.retry.min(STATUS_WAIT);
                                while let Ok(Some(p)) = tokio::time::timeout_at(wait_until, self.link.recv()).await {
                                    if let Body::FcStatus(s) = p.body
                                        && p.t_ns == t_ns
                                    {
                                        step_status = Some(s);
                                        self.status_order = StatusOrder::After;
                                        break;
                                    }
                                    self.absorb(&p, t_s);
                                }
                            }
                            self.status = step_status;
                            if self.lost {
                                self.lost = false;
                                self.note(t_s, "controller answering again".into());
                            }
                            return Ok(StepOutcome { command: self.last, status: self.status, failsafe: false });
                        }
                        self.report_counts.4 += 1; // an answer to an older Sync
                        continue;
                    }
                    self.absorb(&p, t_s);
                }
                Ok(None) => return Err(SessionError::Closed { spec }),
                Err(_) => {
                    let now = Instant::now();
                    if now >= started + budget {
                        if !self.lost {
                            self.lost = true;
                            self.report_counts.2 += 1;
                            self.note(
                                t_s,
                                format!(
                                    "no answer to Sync {} within {budget:?}: failsafe {:?}",
                                    sent.seq, self.cfg.failsafe
                                ),
                            );
                            if self.cfg.failsafe == Failsafe::Abort {
                                return Err(SessionError::Lost { spec, t_s, timeout: self.cfg.timeout });
                            }
                        }
                        self.report_counts.3 += 1;
                        return Ok(StepOutcome {
                            command: self.failsafe_command(),
                            status: self.status,
                            failsafe: true,
                        });
                    }
                    attempt += 1;
                    self.report_counts.1 += 1;
                    self.link.resend(&sent, attempt).await;
                    next_retry = now + self.cfg.retry;
                }
            }
        }
    }

    /// One line of live link health, for benches.
    pub fn health_line(&self) -> String {
        let c = self.link.counters();
        let last = self.rtts_us.iter().rev().take(200).copied().collect::<Vec<_>>();
        let median = if last.is_empty() {
            String::from("—")
        } else {
            let mut v = last.clone();
            v.sort_by(f64::total_cmp);
            format!("{:.0} µs", v[v.len() / 2])
        };
        format!(
            "{}: {} out, {} in, {} bad, {} retries, {} time-outs, rtt {median}{}",
            self.link.name(),
            c.tx_packets,
            c.rx_packets,
            c.rx_bad,
            self.report_counts.1,
            self.report_counts.2,
            if self.lost { ", CONTROLLER LOST (failsafe)" } else { "" }
        )
    }

    /// Ends the session: tells the controller, then closes the link.
    pub async fn close(mut self, t_s: f64, reason: protocol::EndReason) -> LinkReport {
        self.send(convert::ns(t_s), Body::Bye(protocol::Bye { reason: reason.code(), reserved: [0; 7] })).await;
        // Let the writer put it on the wire before the link's tasks stop.
        tokio::time::sleep(Duration::from_millis(20)).await;
        self.report()
    }

    pub fn report(&self) -> LinkReport {
        let (rtt_median_us, rtt_p99_us, rtt_max_us) = rtt_percentiles(&self.rtts_us);
        let (steps, retries, timeouts, failsafe_steps, stale) = self.report_counts;
        LinkReport {
            spec: self.link.name().to_owned(),
            mode: if self.cfg.lockstep { LinkMode::Lockstep } else { LinkMode::Unpaced },
            counters: self.link.counters(),
            steps,
            retries,
            timeouts,
            failsafe_steps,
            stale_actuators: stale,
            rtt_median_us,
            rtt_p99_us,
            rtt_max_us,
            events: self.events.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_watch_counts_a_loss_once_applies_the_failsafe_and_notes_the_recovery() {
        let mut w = LossWatch::default();
        let why = || "no answer".to_owned();
        assert_eq!(w.check(0.0, true, false, Failsafe::Hold, why, "back"), Loss::Fine);
        assert_eq!(w.check(1.0, false, true, Failsafe::Hold, why, "back"), Loss::Failsafe);
        assert_eq!(w.check(2.0, false, true, Failsafe::Hold, why, "back"), Loss::Failsafe);
        assert_eq!(w.check(3.0, true, false, Failsafe::Hold, why, "back"), Loss::Fine);
        assert_eq!((w.timeouts, w.failsafe_steps, w.lost), (1, 2, false));
        let events: Vec<_> = w.events.iter().map(|e| (e.t_s, e.event.as_str())).collect();
        assert_eq!(events, [(1.0, "no answer: failsafe Hold"), (3.0, "back")]);
        // Silence that does not count as a loss yet changes nothing.
        assert_eq!(w.check(4.0, false, false, Failsafe::Hold, why, "back"), Loss::Fine);
        assert_eq!(w.check(5.0, false, true, Failsafe::Abort, why, "back"), Loss::Abort);
        assert_eq!(w.timeouts, 2);
    }
}
