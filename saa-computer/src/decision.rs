//! The SAA computer's estimation and decision stage (thesis Fig 3.1):
//! confirmed vision tracks → one intruder EKF each → collision risk → the
//! avoidance decision → guidance for the flight controller. It sees the
//! vision's results and its own motion estimate, never the truth.

use crate::own::OwnMotion;
use estimator::avoid::{AvoidanceConfig, Avoider, Decision, Level, OwnState, Threat};
use estimator::{AlphaMeasurement, BearingMeasurement, IntruderEkf, IntruderEkfConfig};
use nalgebra::{Matrix3, Vector3};
use saa_types::SaaStatus;
use saa_types::config::FieldError;
use serde::{Deserialize, Serialize};
use vision::FrameResult;

/// `[estimator]` in a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    pub intruder: IntruderEkfConfig,
    /// The GPS/IMU/camera attitude EKF (thesis 7.3); its magnetic field is
    /// the flight controller's (`[flight_controller.autopilot] mag_field_ned_ut`).
    pub attitude: estimator::nav::NavConfig,
    /// Run the attitude EKF (off: the AHRS alone gives the vision its attitude).
    pub attitude_ekf: bool,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self { intruder: IntruderEkfConfig::default(), attitude: Default::default(), attitude_ekf: true }
    }
}

/// One camera's frame result with what the measurement needs.
#[derive(Debug, Clone, Copy)]
pub struct CameraResult<'a> {
    pub camera: usize,
    pub result: &'a FrameResult,
    /// NED ← camera through the own attitude estimate (`None` before it is ready).
    pub ned_from_cam: Option<Matrix3<f64>>,
    /// One pixel as an angle, rad.
    pub pixel_rad: f64,
}

/// A filter updated within this long counts as measured (vision at 10 Hz:
/// a few missed frames), not coasting.
const MEASURED_WITHIN_S: f64 = 0.5;

#[derive(Debug)]
struct Filter {
    id: u32,
    ekf: IntruderEkf,
    last_t_s: f64,
    last_update_t_s: f64,
    first_t_s: f64,
    /// Tracks (camera, track id) feeding it.
    tracks: Vec<(usize, u32)>,
}

/// A live estimate as the step left it: our filter's, or one an external
/// computer returned.
#[derive(Debug, Clone)]
pub struct FilterState {
    pub id: u32,
    pub first_t_s: f64,
    /// Relative to the own aircraft, NED, with the covariance of (position, velocity).
    pub threat: Threat,
    /// Our EKF (its full state, wingspan included); `None` for an external estimate.
    pub ekf: Option<IntruderEkf>,
}

/// An estimate's range σ: its position covariance along the line of sight, m.
fn range_sigma_m(t: &Threat) -> f64 {
    let u = t.position_ned_m.normalize();
    (u.transpose() * t.covariance.fixed_view::<3, 3>(0, 0) * u)[0].max(0.0).sqrt()
}

/// An estimate's range σ over its range.
fn range_sigma_rel(t: &Threat) -> f64 {
    range_sigma_m(t) / t.position_ned_m.norm().max(1.0)
}

/// One filter's estimate, logged per vision frame (`/saa/estimates`).
#[derive(Debug, Clone, Serialize)]
pub struct EstimateLog {
    pub id: u32,
    pub position_ned_m: [f64; 3],
    pub velocity_ned_mps: [f64; 3],
    /// Our filter's wingspan estimate (`null` for an external estimate).
    pub wingspan_m: Option<f64>,
    pub range_m: f64,
    pub range_sigma_m: f64,
    pub updates: u64,
    pub rejected: u64,
    pub alpha_updates: u64,
    pub restarts: u64,
}

/// What one step of the estimation and decision produced (`/saa/estimates`).
#[derive(Debug, Clone, Serialize)]
pub struct SaaStep {
    /// Filters started in this step, with the line of sight each started on.
    #[serde(skip)]
    pub started: Vec<(u32, Vector3<f64>)>,
    /// Every live filter after the step: id, start time, the EKF (its state
    /// and covariance, for the simulation's scoring; not logged).
    #[serde(skip)]
    pub filters: Vec<FilterState>,
    pub estimates: Vec<EstimateLog>,
    pub decision: Decision,
}

/// Whose avoidance guidance the flight controller was given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GuidanceSource {
    #[default]
    Builtin,
    External,
}

/// What the decision stage did over a run (the summary's `saa` block, with
/// the simulation's scoring beside it).
#[derive(Debug, Clone, Default, Serialize)]
pub struct DecisionReport {
    pub avoidance_enabled: bool,
    /// Whose guidance flew: our avoider's, or an external computer's (then
    /// the times are its alerts and the manoeuvre records are empty).
    pub guidance_by: GuidanceSource,
    pub first_traffic_t_s: Option<f64>,
    pub first_avoid_t_s: Option<f64>,
    /// Avoidance manoeuvres: start, end (None: still flying at the end), the manoeuvre.
    pub manoeuvres: Vec<ManoeuvreRecord>,
    /// Ranging doublets (altitude out and back, for range observability).
    pub ranging: Vec<RangingRecord>,
    pub filters_started: u32,
    pub measurements: u64,
    pub rejected: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct ManoeuvreRecord {
    pub start_t_s: f64,
    pub end_t_s: Option<f64>,
    pub course_change_deg: f64,
    pub altitude_change_m: f64,
    pub predicted_separation: f64,
    pub straight_separation: f64,
}

/// One ranging doublet: when, how high, and the intruder's range σ / range
/// at its start and end (the filter's own figure; the truth's is in `intruders`).
#[derive(Debug, Clone, Serialize)]
pub struct RangingRecord {
    pub start_t_s: f64,
    pub end_t_s: Option<f64>,
    pub altitude_change_m: f64,
    pub range_sigma_rel_start: f64,
    pub range_sigma_rel_end: Option<f64>,
    /// Avoidance took over before the doublet was done.
    pub gave_way: bool,
}

impl RangingRecord {
    pub fn describe(&self) -> String {
        format!(
            "t = {:.1}…{} s: altitude {:+.0} m and back; range σ {:.0} % → {}{}",
            self.start_t_s,
            self.end_t_s.map_or("end".into(), |e| format!("{e:.1}")),
            self.altitude_change_m,
            self.range_sigma_rel_start * 100.0,
            self.range_sigma_rel_end.map_or("–".into(), |e| format!("{:.0} %", e * 100.0)),
            if self.gave_way { " (gave way to avoidance)" } else { "" }
        )
    }
}

impl ManoeuvreRecord {
    /// "t = a…b s: course …, altitude … (predicted separation …)", for the summaries.
    pub fn describe(&self) -> String {
        format!(
            "t = {:.1}…{} s: course {:+.0}°, altitude {:+.0} m (predicted separation {:.2} vs {:.2} straight, × well clear)",
            self.start_t_s,
            self.end_t_s.map_or("end".into(), |e| format!("{e:.1}")),
            self.course_change_deg,
            self.altitude_change_m,
            self.predicted_separation,
            self.straight_separation
        )
    }
}

/// The estimation and avoidance stage of the SAA computer: it sees the
/// vision's results and its own motion estimate, never the truth.
#[derive(Debug)]
pub struct DecisionStage {
    cfg: IntruderEkfConfig,
    filters: Vec<Filter>,
    next_id: u32,
    avoider: Avoider,
    last_own_velocity: Option<Vector3<f64>>,
    report: DecisionReport,
    decision: Option<Decision>,
    /// The intruder estimates of the last step, as the decision took them.
    threats: Vec<Threat>,
    /// An external computer's estimates: when each id was first seen.
    external_first_t_s: std::collections::BTreeMap<u32, f64>,
}

impl DecisionStage {
    pub fn new(est: &EstimatorConfig, avoid: &AvoidanceConfig) -> Self {
        Self {
            cfg: est.intruder.clone(),
            filters: Vec::new(),
            next_id: 1,
            avoider: Avoider::new(avoid.clone()),
            last_own_velocity: None,
            report: DecisionReport { avoidance_enabled: avoid.enabled, ..DecisionReport::default() },
            decision: None,
            threats: Vec::new(),
            external_first_t_s: std::collections::BTreeMap::new(),
        }
    }

    /// The intruder estimates of the last step (relative to the own
    /// aircraft, NED, with their covariance): what an external avoider is sent.
    pub fn threats(&self) -> &[Threat] {
        &self.threats
    }

    /// The latest decision's guidance, if avoiding.
    pub fn command(&self) -> Option<(saa_types::Guidance, SaaStatus)> {
        let d = self.decision.as_ref()?;
        let status = SaaStatus::from(d.level);
        Some((
            d.command.map(|c| saa_types::Guidance {
                course_rad: Some(c.course_rad),
                altitude_m: Some(c.altitude_m),
                airspeed_mps: None,
            })?,
            status,
        ))
    }

    /// The alert level now.
    pub fn level(&self) -> Level {
        self.decision.as_ref().map_or(Level::Clear, |d| d.level)
    }

    /// One vision step: predict, associate, update, assess, decide.
    pub fn step(&mut self, t: saa_types::SimTime, results: &[CameraResult<'_>], own: &OwnMotion) -> SaaStep {
        let t_s = t.seconds();
        let mut started = Vec::new();
        let dv = self.last_own_velocity.map_or(Vector3::zeros(), |v| own.velocity_ned_mps - v);
        self.last_own_velocity = Some(own.velocity_ned_mps);
        for f in &mut self.filters {
            f.ekf.predict(t_s - f.last_t_s, &dv);
            f.last_t_s = t_s;
        }
        for cr in results {
            let Some(ned_from_cam) = cr.ned_from_cam else { continue };
            let boresight = ned_from_cam * Vector3::z();
            let boresight_az = boresight.y.atan2(boresight.x);
            for tr in cr.result.tracks.iter().filter(|t| t.confirmed) {
                let Some(m) = &tr.measurement else { continue };
                let Some(u) = m.u_ned else { continue };
                let meas = BearingMeasurement {
                    u_ned: Vector3::from(u),
                    subtended_rad: m.subtended_angle_rad,
                    pixel_rad: cr.pixel_rad,
                    attitude_sigma_rad: own.tilt_sigma_rad,
                    heading_sigma_rad: own.heading_sigma_rad,
                    alpha: tr
                        .alpha_mean_rad
                        .map(|a| AlphaMeasurement { alpha_rad: a, boresight_azimuth_rad: boresight_az }),
                };
                self.report.measurements += 1;
                let key = (cr.camera, tr.id);
                let idx = match self.filters.iter().position(|f| f.tracks.contains(&key)) {
                    Some(i) => Some(i),
                    None => self.associate(&meas.u_ned).inspect(|&i| self.filters[i].tracks.push(key)),
                };
                match idx {
                    Some(i) => {
                        let f = &mut self.filters[i];
                        let out = f.ekf.update(&meas, &own.velocity_ned_mps);
                        if out.accepted {
                            f.last_update_t_s = t_s;
                        } else {
                            self.report.rejected += 1;
                        }
                    }
                    None => {
                        let ekf = IntruderEkf::new(&meas, &own.velocity_ned_mps, self.cfg.clone());
                        self.filters.push(Filter {
                            id: self.next_id,
                            ekf,
                            last_t_s: t_s,
                            last_update_t_s: t_s,
                            first_t_s: t_s,
                            tracks: vec![key],
                        });
                        started.push((self.next_id, meas.u_ned));
                        self.next_id += 1;
                        self.report.filters_started += 1;
                    }
                }
            }
        }
        let coast = self.avoider.cfg.coast_s;
        self.filters.retain(|f| t_s - f.last_update_t_s <= coast);

        let threats: Vec<Threat> = self
            .filters
            .iter()
            .map(|f| Threat {
                id: f.id,
                position_ned_m: f.ekf.position_ned_m(),
                velocity_ned_mps: f.ekf.velocity_ned_mps(),
                covariance: f.ekf.kinematic_covariance(),
                measured: t_s - f.last_update_t_s <= MEASURED_WITHIN_S,
            })
            .collect();
        let estimates: Vec<EstimateLog> = self
            .filters
            .iter()
            .map(|f| EstimateLog {
                id: f.id,
                position_ned_m: f.ekf.position_ned_m().into(),
                velocity_ned_mps: f.ekf.velocity_ned_mps().into(),
                wingspan_m: Some(f.ekf.wingspan_m()),
                range_m: f.ekf.range_m(),
                range_sigma_m: f.ekf.range_sigma_m(),
                updates: f.ekf.updates,
                rejected: f.ekf.rejected,
                alpha_updates: f.ekf.alpha_updates,
                restarts: f.ekf.restarts,
            })
            .collect();
        let filters = self
            .filters
            .iter()
            .zip(&threats)
            .map(|(f, t)| FilterState { id: f.id, first_t_s: f.first_t_s, threat: *t, ekf: Some(f.ekf.clone()) })
            .collect();
        let decision = self.decide(t_s, own, threats);
        SaaStep { started, filters, estimates, decision }
    }

    /// One step on an external computer's intruder estimates (relative,
    /// NED, with covariance) in place of our filters: assess and decide.
    pub fn step_external(&mut self, t: saa_types::SimTime, threats: Vec<Threat>, own: &OwnMotion) -> SaaStep {
        let t_s = t.seconds();
        let mut started = Vec::new();
        for th in &threats {
            if let std::collections::btree_map::Entry::Vacant(e) = self.external_first_t_s.entry(th.id) {
                e.insert(t_s);
                started.push((th.id, th.position_ned_m));
                self.report.filters_started += 1;
            }
        }
        let estimates = threats
            .iter()
            .map(|th| EstimateLog {
                id: th.id,
                position_ned_m: th.position_ned_m.into(),
                velocity_ned_mps: th.velocity_ned_mps.into(),
                wingspan_m: None,
                range_m: th.position_ned_m.norm(),
                range_sigma_m: range_sigma_m(th),
                updates: 0,
                rejected: 0,
                alpha_updates: 0,
                restarts: 0,
            })
            .collect();
        let first = |id: u32| self.external_first_t_s.get(&id).copied().unwrap_or(t_s);
        let filters = threats
            .iter()
            .map(|th| FilterState { id: th.id, first_t_s: first(th.id), threat: *th, ekf: None })
            .collect();
        let decision = self.decide(t_s, own, threats);
        SaaStep { started, filters, estimates, decision }
    }

    /// Risk and the avoidance decision on this step's estimates, and the report's records.
    fn decide(&mut self, t_s: f64, own: &OwnMotion, threats: Vec<Threat>) -> Decision {
        let own_state = OwnState { velocity_ned_mps: own.velocity_ned_mps, altitude_m: own.altitude_m };
        let decision = self.avoider.step(t_s, &own_state, &threats);
        self.threats = threats;
        if decision.level >= Level::Traffic {
            self.report.first_traffic_t_s.get_or_insert(t_s);
        }
        if decision.started {
            self.report.first_avoid_t_s.get_or_insert(t_s);
            if let Some(m) = decision.manoeuvre {
                self.report.manoeuvres.push(ManoeuvreRecord {
                    start_t_s: t_s,
                    end_t_s: None,
                    course_change_deg: m.course_change_deg,
                    altitude_change_m: m.altitude_change_m,
                    predicted_separation: m.predicted_separation,
                    straight_separation: m.straight_separation,
                });
            }
        }
        if let (Some(rec), Some(m)) = (self.report.manoeuvres.last_mut(), decision.manoeuvre) {
            // Re-plans may change the manoeuvre: the record keeps the latest.
            rec.course_change_deg = m.course_change_deg;
            rec.altitude_change_m = m.altitude_change_m;
        }
        if decision.ended
            && let Some(rec) = self.report.manoeuvres.last_mut()
        {
            rec.end_t_s = Some(t_s);
        }
        // The doublet that ended (its record first), then one that started:
        // both can happen in one step.
        let was = self.decision.as_ref().and_then(|d| d.ranging);
        if let Some(w) = was
            && decision.ranging.is_none_or(|r| r.start_t_s != w.start_t_s)
            && let Some(rec) = self.report.ranging.last_mut()
        {
            rec.end_t_s = Some(t_s);
            rec.gave_way = decision.started;
            rec.range_sigma_rel_end = self.threats.iter().find(|t| t.id == w.id).map(range_sigma_rel);
        }
        if let Some(r) = decision.ranging
            && was.is_none_or(|w| w.start_t_s != r.start_t_s)
        {
            self.report.ranging.push(RangingRecord {
                start_t_s: r.start_t_s,
                end_t_s: None,
                altitude_change_m: r.altitude_change_m,
                range_sigma_rel_start: r.start_range_sigma,
                range_sigma_rel_end: None,
                gave_way: false,
            });
        }
        self.decision = Some(decision.clone());
        decision
    }

    /// The filter whose line of sight is within 3σ (+ 1°) of this one.
    fn associate(&self, u_ned: &Vector3<f64>) -> Option<usize> {
        let u = u_ned.normalize();
        self.filters
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let p = f.ekf.position_ned_m();
                let r = p.norm().max(1.0);
                let angle = p.normalize().dot(&u).clamp(-1.0, 1.0).acos();
                let sigma = (f.ekf.kinematic_covariance().fixed_view::<3, 3>(0, 0).trace() / 3.0).sqrt() / r;
                (i, angle, 3.0 * sigma + 1f64.to_radians())
            })
            .filter(|(_, a, gate)| a < gate)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, ..)| i)
    }

    /// The report of the computer's own doings (the scoring adds the errors).
    pub fn finish(self) -> DecisionReport {
        self.report
    }
}

fn in_range(name: &str, v: f64, lo: f64, hi: f64) -> Option<FieldError> {
    (!(v.is_finite() && v >= lo && v <= hi)).then(|| FieldError::new(name, format!("must be {lo}…{hi}, got {v}")))
}

/// The first invalid `[avoidance]` field and why.
pub fn check_avoidance(a: &AvoidanceConfig) -> Option<FieldError> {
    let l = &a.limits;
    let r = &a.risk;
    in_range("traffic_probability", a.traffic_probability, 0.0, 1.0)
        .or_else(|| in_range("avoid_probability", a.avoid_probability, 0.0, 1.0))
        .or_else(|| in_range("nmac_probability", a.nmac_probability, 0.0, 1.0))
        .or_else(|| in_range("clear_probability", a.clear_probability, 0.0, 1.0))
        .or_else(|| in_range("alert_time_s", a.alert_time_s, 0.0, 600.0))
        .or_else(|| in_range("clear_hold_s", a.clear_hold_s, 0.0, 600.0))
        .or_else(|| in_range("replan_s", a.replan_s, 0.0, 600.0))
        .or_else(|| in_range("replan_margin", a.replan_margin, 0.0, 100.0))
        .or_else(|| in_range("reversal_margin", a.reversal_margin, 0.0, 100.0))
        .or_else(|| in_range("manoeuvre_cost", a.manoeuvre_cost, 0.0, 100.0))
        .or_else(|| in_range("coast_s", a.coast_s, 0.0, 600.0))
        .or_else(|| in_range("ranging.altitude_m", a.ranging.altitude_m, 0.0, 500.0))
        .or_else(|| in_range("ranging.half_period_s", a.ranging.half_period_s, 0.1, 120.0))
        .or_else(|| in_range("ranging.min_range_sigma", a.ranging.min_range_sigma, 0.0, 10.0))
        .or_else(|| in_range("plan_samples", a.plan_samples as f64, 1.0, 10_000.0))
        .or_else(|| a.course_changes_deg.iter().find_map(|c| in_range("course_changes_deg", *c, -180.0, 180.0)))
        .or_else(|| a.altitude_changes_m.iter().find_map(|h| in_range("altitude_changes_m", *h, -2000.0, 2000.0)))
        .or_else(|| {
            (a.course_changes_deg.is_empty() || a.altitude_changes_m.is_empty()).then(|| {
                FieldError::new("course_changes_deg", "needs at least one course and one altitude change (0 = none)")
            })
        })
        .or_else(|| in_range("limits.max_bank_deg", l.max_bank_deg, 1.0, 80.0))
        .or_else(|| in_range("limits.max_load_factor", l.max_load_factor, 1.0, 10.0))
        .or_else(|| in_range("limits.climb_rate_mps", l.climb_rate_mps, 0.0, 100.0))
        .or_else(|| in_range("limits.descent_rate_mps", l.descent_rate_mps, 0.0, 100.0))
        .or_else(|| in_range("limits.course_time_constant_s", l.course_time_constant_s, 0.01, 60.0))
        .or_else(|| in_range("limits.altitude_time_constant_s", l.altitude_time_constant_s, 0.01, 60.0))
        .or_else(|| in_range("risk.lookahead_s", r.lookahead_s, 1.0, 600.0))
        .or_else(|| in_range("risk.samples", r.samples as f64, 1.0, 100_000.0))
        .or_else(|| in_range("risk.nmac.horizontal_m", r.nmac.horizontal_m, 0.0, 1e5))
        .or_else(|| in_range("risk.nmac.vertical_m", r.nmac.vertical_m, 0.0, 1e5))
        .or_else(|| in_range("risk.well_clear.horizontal_m", r.well_clear.horizontal_m, 0.0, 1e5))
        .or_else(|| in_range("risk.well_clear.vertical_m", r.well_clear.vertical_m, 0.0, 1e5))
}

/// The first invalid `[estimator]` field and why.
pub fn check_estimator(e: &EstimatorConfig) -> Option<FieldError> {
    let i = &e.intruder;
    let n = &e.attitude;
    in_range("intruder.wingspan_prior_m", i.wingspan_prior_m, 0.5, 100.0)
        .or_else(|| in_range("intruder.wingspan_sigma_m", i.wingspan_sigma_m, 0.01, 100.0))
        .or_else(|| in_range("intruder.speed_sigma_horizontal_mps", i.speed_sigma_horizontal_mps, 0.1, 1000.0))
        .or_else(|| in_range("intruder.speed_sigma_vertical_mps", i.speed_sigma_vertical_mps, 0.1, 1000.0))
        .or_else(|| in_range("intruder.accel_noise_mps2", i.accel_noise_mps2, 0.0, 100.0))
        .or_else(|| in_range("intruder.accel_noise_vertical_mps2", i.accel_noise_vertical_mps2, 0.0, 100.0))
        .or_else(|| in_range("intruder.direction_sigma_px", i.direction_sigma_px, 0.01, 100.0))
        .or_else(|| in_range("intruder.subtended_sigma_px", i.subtended_sigma_px, 0.01, 100.0))
        .or_else(|| in_range("intruder.subtended_rel_sigma", i.subtended_rel_sigma, 0.0, 10.0))
        .or_else(|| {
            estimator::intruder::check_size_response(&i.subtended_response)
                .map(|(k, why)| FieldError::new(format!("intruder.subtended_response[{k}]"), why))
        })
        .or_else(|| in_range("intruder.alpha_sigma_deg", i.alpha_sigma_deg, 0.01, 90.0))
        .or_else(|| in_range("intruder.gate_chi2", i.gate_chi2, 0.1, 1e6))
        .or_else(|| in_range("intruder.min_initial_range_m", i.min_initial_range_m, 1.0, i.max_initial_range_m))
        .or_else(|| in_range("attitude.gyro_noise_dps", n.gyro_noise_dps, 1e-6, 100.0))
        .or_else(|| in_range("attitude.accel_noise_mps2", n.accel_noise_mps2, 1e-6, 100.0))
        .or_else(|| in_range("attitude.gps_horizontal_sigma_m", n.gps_horizontal_sigma_m, 1e-3, 1e4))
        .or_else(|| in_range("attitude.gps_vertical_sigma_m", n.gps_vertical_sigma_m, 1e-3, 1e4))
        .or_else(|| in_range("attitude.gps_velocity_sigma_mps", n.gps_velocity_sigma_mps, 1e-4, 100.0))
        .or_else(|| in_range("attitude.camera_sigma_deg", n.camera_sigma_deg, 1e-5, 90.0))
        .or_else(|| in_range("attitude.mag_heading_sigma_deg", n.mag_heading_sigma_deg, 1e-3, 180.0))
        .or_else(|| in_range("attitude.mag_rate_hz", n.mag_rate_hz, 0.01, 1000.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_nonsense_is_named() {
        assert_eq!(check_avoidance(&AvoidanceConfig::default()), None);
        assert_eq!(check_estimator(&EstimatorConfig::default()), None);
        let bad = AvoidanceConfig { avoid_probability: 1.5, ..AvoidanceConfig::default() };
        assert_eq!(check_avoidance(&bad).map(|b| b.field), Some("avoid_probability".into()));
        let mut bad = EstimatorConfig::default();
        bad.attitude.camera_sigma_deg = f64::NAN;
        assert_eq!(check_estimator(&bad).map(|b| b.field), Some("attitude.camera_sigma_deg".into()));
    }
}
