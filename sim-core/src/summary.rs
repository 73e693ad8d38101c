//! `summary.json` and the human summary printed at the end of a run.

use crate::metrics::Separation;
use crate::telemetry::TelemetryInfo;
use serde::Serialize;

/// Error statistics of an estimate (filled by the estimator issue).
#[derive(Debug, Clone, Serialize)]
pub struct ErrorStats {
    pub mean: f64,
    pub rms: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct FdmInfo {
    pub name: &'static str,
    pub version: String,
    pub model: String,
    pub rate_hz: u32,
}

#[derive(Debug, Clone, Serialize)]
pub struct PassResult {
    pub passed: bool,
    pub failures: Vec<String>,
}

/// Counts of what the run produced.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Counts {
    pub fdm_steps: u64,
    pub controller_steps: u64,
    pub imu_samples: u64,
    pub mag_samples: u64,
    pub baro_samples: u64,
    pub pitot_samples: u64,
    pub gps_fixes: u64,
}

impl Counts {
    /// One more sample of its kind.
    pub fn add(&mut self, sample: &saa_types::SensorSample) {
        use saa_types::SensorSample as S;
        *match sample {
            S::Imu(_) => &mut self.imu_samples,
            S::Mag(_) => &mut self.mag_samples,
            S::Baro(_) => &mut self.baro_samples,
            S::Pitot(_) => &mut self.pitot_samples,
            S::Gps(_) => &mut self.gps_fixes,
        } += 1;
    }
}

/// Which SAA computer flew (`builtin` or `external:…`) and, for an external
/// one, its name and counts.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ComputerInfo {
    pub spec: String,
    #[serde(flatten)]
    pub external: Option<saa_computer::external::ExternalReport>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub scenario: String,
    /// Which SAA computer flew.
    pub saa_computer: ComputerInfo,
    pub scenario_file: String,
    pub seed: u64,
    pub fdm: FdmInfo,
    pub flight_controller: String,
    pub simulated_s: f64,
    pub wall_s: f64,
    pub real_time_factor: f64,
    pub realtime: bool,
    /// Steps that started later than their wall-clock deadline (`--realtime` only).
    pub deadline_misses: Option<u64>,
    pub max_lateness_s: Option<f64>,
    pub min_separation_3d_m: Option<f64>,
    pub min_separation_3d_t_s: Option<f64>,
    pub min_separation_horizontal_m: Option<f64>,
    pub min_separation_horizontal_t_s: Option<f64>,
    pub min_separation_vertical_m: Option<f64>,
    pub min_separation_vertical_t_s: Option<f64>,
    pub nmac: bool,
    pub well_clear_lost: bool,
    /// Loss of well clear under each definition (over all intruders: the first loss).
    pub well_clear: Vec<crate::metrics::WellClearLoss>,
    /// Filled once vision runs in the loop (detection issue); null until then.
    pub first_detection_t_s: Option<f64>,
    pub first_detection_range_m: Option<f64>,
    /// The vision pipeline's counts and its scoring against the truth; absent when it did not run.
    pub vision: Option<crate::vision::VisionReport>,
    /// Filled once avoidance runs in the loop (estimation/avoidance issue).
    pub avoidance_start_t_s: Option<f64>,
    pub estimator_range_error_m: Option<ErrorStats>,
    pub estimator_bearing_error_deg: Option<ErrorStats>,
    /// Estimation and avoidance: decisions, manoeuvres, per-intruder errors and NEES (with vision).
    pub saa: Option<crate::saa::SaaReport>,
    pub telemetry_sha256: String,
    pub telemetry: TelemetryInfo,
    pub intruders: Vec<Separation>,
    pub pass: PassResult,
    pub counts: Counts,
    pub interrupted: bool,
    /// Why the run stopped early (e.g. the controller was lost with failsafe = abort).
    pub aborted: Option<String>,
    /// The flight-controller link: counters, round trips, retries, time-outs, events.
    pub link: hil_bridge::session::LinkReport,
    /// The in-process emulator's own counts (`--fc loopback`).
    pub emulator: Option<hil_bridge::emulator::EmulatorReport>,
    /// Camera frames rendered during the run (none unless asked for).
    pub frames: Option<crate::frames::FramesReport>,
    /// The camera and vision stage: latency, captures, late and dropped ones.
    pub saa_pipeline: Option<crate::camera_stage::StageReport>,
    /// A ground start's milestones.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub launch: Option<crate::launch::LaunchReport>,
    /// What the ground station / companion did with a PX4 SITL, and what PX4 said.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub px4: Option<crate::px4_flight::Px4FlightReport>,
    /// The own aircraft hit the ground (the run ended there).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground_impact: Option<GroundImpact>,
}

/// Where and how the own aircraft hit the ground.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GroundImpact {
    pub t_s: f64,
    pub ground_speed_mps: f64,
    pub descent_rate_mps: f64,
}

fn opt_m(v: Option<f64>) -> String {
    v.map_or_else(|| "—".into(), |v| format!("{v:.1} m"))
}

fn opt_s(v: Option<f64>) -> String {
    v.map_or_else(|| "—".into(), |v| format!("t = {v:.2} s"))
}

impl Summary {
    /// The height apart at the least horizontal separation to any intruder.
    pub fn vertical_at_least_horizontal_m(&self) -> Option<f64> {
        self.intruders
            .iter()
            .filter(|i| i.vertical_at_min_horizontal_m.is_finite())
            .min_by(|a, b| a.min_horizontal.value_m.total_cmp(&b.min_horizontal.value_m))
            .map(|i| i.vertical_at_min_horizontal_m)
    }

    /// The terminal summary.
    pub fn human(&self) -> String {
        let mut s = String::new();
        let verdict = if self.pass.passed { "PASS" } else { "FAIL" };
        s += &format!(
            "scenario     {} (seed {}){}\n",
            self.scenario,
            self.seed,
            if self.interrupted { "  [interrupted]" } else { "" }
        );
        s += &format!(
            "aircraft     {} on JSBSim {} at {} Hz; flight controller: {}\n",
            self.fdm.model, self.fdm.version, self.fdm.rate_hz, self.flight_controller
        );
        s += &format!(
            "time         {:.1} s simulated in {:.2} s wall: {} real time{}\n",
            self.simulated_s,
            self.wall_s,
            if self.real_time_factor >= 10.0 {
                format!("{:.0}x", self.real_time_factor)
            } else {
                format!("{:.2}x", self.real_time_factor)
            },
            match (self.deadline_misses, self.max_lateness_s) {
                (Some(m), Some(l)) => format!(" (paced; {m} late steps, worst {:.1} ms)", l * 1e3),
                _ => String::new(),
            }
        );
        s += &format!("min 3-D      {}  {}\n", opt_m(self.min_separation_3d_m), opt_s(self.min_separation_3d_t_s));
        s += &format!(
            "min horiz.   {}  {}\n",
            opt_m(self.min_separation_horizontal_m),
            opt_s(self.min_separation_horizontal_t_s)
        );
        // The least vertical separation is often the start (a co-altitude
        // encounter); what matters is the height apart at the closest pass.
        if let Some(v) = self.vertical_at_least_horizontal_m() {
            s += &format!("vert. there  {v:.1} m  (at the least horizontal separation)\n");
        }
        s += &format!("NMAC         {}    well clear lost: {}\n", yes_no(self.nmac), yes_no(self.well_clear_lost));
        if let Some(l) = &self.launch {
            s += &format!(
                "launch       armed {}, catapult fired {}, released {} at {}, encounter started {}\n",
                opt_s(l.armed_t_s),
                opt_s(l.fired_t_s),
                opt_s(l.released_t_s),
                l.release_speed_mps.map_or_else(|| "—".into(), |v| format!("{v:.1} m/s")),
                opt_s(l.encounter_start_t_s),
            );
        }
        if let Some(p) = &self.px4 {
            s += &format!(
                "PX4          modes {}; {} repositions ({} for the avoidance{}), resumed {} time(s){}\n",
                p.modes_seen.join(" → "),
                p.repositions_sent,
                p.avoidance_repositions,
                match (p.course_at_avoidance_deg, p.commanded_course_deg, p.flown_course_change_deg) {
                    (Some(from), Some(to), Some(flown)) => format!(
                        ": course {:.0}° → commanded {:.0}°, flown {:+.0}°",
                        from.rem_euclid(360.0),
                        to.rem_euclid(360.0),
                        flown
                    ),
                    _ => String::new(),
                },
                p.resumed_t_s.len(),
                if p.refused_commands.is_empty() {
                    String::new()
                } else {
                    format!("; refused: {}", p.refused_commands.join(", "))
                },
            );
        }
        if let Some(g) = &self.ground_impact {
            s += &format!(
                "GROUND       hit the ground at t = {:.2} s, {:.1} m/s, descending {:.1} m/s\n",
                g.t_s, g.ground_speed_mps, g.descent_rate_mps
            );
        }
        let c = &self.link.counters;
        s += &format!(
            "link         {} ({}): {} packets out, {} in, {} bad, {} retries, {} time-outs{}{}\n",
            self.link.spec,
            self.link.mode,
            c.tx_packets,
            c.rx_packets,
            c.rx_bad,
            self.link.retries,
            self.link.timeouts,
            self.link.rtt_median_us.map(|m| format!(", round trip median {m:.0} µs")).unwrap_or_default(),
            self.link.rtt_p99_us.map(|m| format!(" p99 {m:.0} µs")).unwrap_or_default(),
        );
        if c.fault_dropped + c.fault_corrupted + c.fault_duplicated + c.fault_delayed > 0 {
            s += &format!(
                "faults       {} dropped, {} corrupted, {} duplicated, {} delayed\n",
                c.fault_dropped, c.fault_corrupted, c.fault_duplicated, c.fault_delayed
            );
        }
        if let Some(f) = &self.frames {
            s += &format!(
                "frames       {} × {} camera(s) on {} → {}\n",
                f.frames,
                f.cameras.len(),
                f.adapter,
                f.written_to.join(", ")
            );
        }
        if let Some(p) = &self.saa_pipeline {
            s += &format!(
                "pipeline     SAA latency {:.0} ms, {} vision thread(s): {} captures, {} late{}, {} dropped{}\n",
                p.latency_s * 1e3,
                p.vision_threads,
                p.captures,
                p.late,
                if p.late > 0 { format!(" (worst {:.0} ms past due)", p.max_late_s * 1e3) } else { String::new() },
                p.dropped,
                match (p.unfinished, p.abandoned) {
                    (0, _) => String::new(),
                    (u, 0) => format!(", {u} still in flight at the end"),
                    (u, a) => format!(", {u} still in flight at the end ({a} given up)"),
                },
            );
        }
        if let Some(x) = &self.saa_computer.external {
            s += &format!(
                "saa computer {} (\"{}\", {}): {} captures sent, {} answered, {} messages refused{}\n",
                self.saa_computer.spec,
                x.name,
                x.returns,
                x.captures_sent,
                x.answers,
                x.malformed,
                x.lost.as_ref().map_or(String::new(), |l| format!("; lost: {l}")),
            );
        }
        match &self.vision {
            Some(v) => {
                let first = v.intruders.iter().filter_map(|i| Some((i.first_confirmed_range_m?, &i.name))).next();
                s += &format!(
                    "vision       {}{} camera frames, {} detections, {} confirmed tracks ({} false){}\n",
                    match v.fidelity {
                        crate::vision::Fidelity::Rendered => "",
                        crate::vision::Fidelity::Measurement => "measurement fidelity: ",
                    },
                    v.frames,
                    v.detections,
                    v.confirmed_tracks,
                    v.false_confirmed_tracks,
                    first.map(|(r, n)| format!("; {n} first confirmed at {r:.0} m")).unwrap_or_default()
                );
                if let Some(r) = &v.rotation {
                    s += &format!(
                        "rotation     {} on {}: {}/{} frame pairs, {} matches (median){}\n",
                        r.algorithm,
                        r.camera,
                        r.estimates,
                        r.pairs,
                        r.matches_median.map_or("no".into(), |m| format!("{m:.0}")),
                        r.error_deg_median
                            .map(|e| format!(
                                ", increment error roll/pitch/yaw {:.3}/{:.3}/{:.3}° (median)",
                                e[0], e[1], e[2]
                            ))
                            .unwrap_or_default()
                    );
                }
            }
            None => s += "vision       off (--no-vision or [vision] enabled = false)\n",
        }
        if let Some(a) = &self.saa {
            for iv in a.intruders.iter().filter(|i| i.first_estimate_t_s.is_some()) {
                let at: Vec<String> =
                    iv.range_rel_error_at_s.iter().map(|(k, v)| format!("{k} s {:.0} %", v * 100.0)).collect();
                s += &format!(
                    "estimate     {}: {} filter(s) from {}; range error {} after first estimate; NEES mean {}, inside its 95 % interval {}\n",
                    iv.name,
                    iv.filters,
                    opt_s(iv.first_estimate_t_s),
                    if at.is_empty() { "-".into() } else { at.join(", ") },
                    iv.nees_mean.map_or("-".into(), |n| format!("{n:.1}")),
                    iv.nees_inside_95.map_or("-".into(), |n| format!("{:.0} % of steps", n * 100.0)),
                );
            }
            let mode = if a.decision.avoidance_enabled { "on" } else { "off (assess only)" };
            s += &format!(
                "avoidance    {mode}; traffic from {}, avoid from {}{}\n",
                opt_s(a.decision.first_traffic_t_s),
                opt_s(a.decision.first_avoid_t_s),
                a.detection_to_decision_s
                    .map(|d| format!(" ({d:.1} s after first confirmed track)"))
                    .unwrap_or_default()
            );
            for r in &a.decision.ranging {
                s += &format!("ranging      {}\n", r.describe());
            }
            for m in &a.decision.manoeuvres {
                s += &format!("manoeuvre    {}\n", m.describe());
            }
        }
        s += &format!("telemetry    {} ({} messages)\n", self.telemetry.path.display(), self.telemetry.messages);
        s += &format!("sha256       {}\n", self.telemetry_sha256);
        s += &format!("verdict      {verdict}");
        for f in &self.pass.failures {
            s += &format!("\n  - {f}");
        }
        s
    }
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}
