//! The avoidance decision and manoeuvre (thesis 2.1, Fig 2.1–2.2).
//!
//! Layered thresholds: an intruder whose predicted well-clear loss is likely
//! within the look-ahead is *traffic*; once that loss, or an NMAC, is likely
//! sooner than the own aircraft needs to manoeuvre away (`alert_time_s`), the
//! system *avoids*. The manoeuvre is the candidate course
//! change and/or altitude change, flown within the own aircraft's bank,
//! load-factor and climb limits, that maximises the predicted (robust, over
//! the estimate's samples) miss distance; it is sent to the flight controller
//! as guidance and re-planned every `replan_s` without reversing on a small
//! gain. Once every intruder diverges and the well-clear loss probability
//! has stayed low for `clear_hold_s` — and no intruder lost from view while
//! closing is still before its predicted CPA (only a measured estimate, not a
//! coasting one, can say it stopped closing) — guidance ends and the flight
//! controller returns to its route.
//!
//! Before that, while an intruder is only traffic and its range is poorly
//! known (on a collision course the bearing stands still and range is weakly
//! observable, thesis 4.1), the avoider may fly a *ranging doublet*: a small
//! altitude step away from the intruder and back. The own vertical
//! accelerations it brings make the range observable (the synthetic Monte
//! Carlo: 23 % → 9 % RMS at 20 s) at the cost of a few tens of metres.

use crate::risk::{Risk, RiskAssessor, RiskConfig, Volume};
use nalgebra::{SMatrix, Vector3};
use serde::{Deserialize, Serialize};

const G_MPS2: f64 = 9.80665;

/// What the own aircraft can fly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OwnLimits {
    pub max_bank_deg: f64,
    pub max_load_factor: f64,
    pub climb_rate_mps: f64,
    pub descent_rate_mps: f64,
    /// Time constants of the flight controller's course and altitude response, s.
    pub course_time_constant_s: f64,
    pub altitude_time_constant_s: f64,
}

impl Default for OwnLimits {
    fn default() -> Self {
        // The emulator's autopilot banks to 35° at most and pitches to 15°:
        // saa_uav climbed at up to 9 m/s and descended at up to 12 m/s in the
        // encounter set's manoeuvres (airspeed held 28–35 m/s). Keep a margin;
        // at 4 / 5 m/s the planner scored altitude changes too slow to help and
        // the head-on with the intruder 20 m above lost well clear.
        Self {
            max_bank_deg: 30.0,
            max_load_factor: 1.5,
            climb_rate_mps: 7.5,
            descent_rate_mps: 7.5,
            course_time_constant_s: 1.0,
            altitude_time_constant_s: 4.0,
        }
    }
}

impl OwnLimits {
    /// The steady turn rate at this airspeed, rad/s.
    pub fn turn_rate_radps(&self, speed_mps: f64) -> f64 {
        let by_load = (1.0 / self.max_load_factor.max(1.0)).acos();
        let bank = self.max_bank_deg.to_radians().min(by_load);
        G_MPS2 * bank.tan() / speed_mps.max(5.0)
    }
}

/// `[avoidance]` in a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AvoidanceConfig {
    /// Send avoidance guidance (off: estimate and assess only).
    pub enabled: bool,
    pub limits: OwnLimits,
    pub risk: RiskConfig,
    /// Candidate course changes (each to both sides), deg.
    pub course_changes_deg: Vec<f64>,
    /// Candidate altitude changes (each up and down), m.
    pub altitude_changes_m: Vec<f64>,
    /// P(well-clear loss within the look-ahead) that makes an intruder traffic.
    pub traffic_probability: f64,
    /// P(well-clear loss sooner than `alert_time_s`) that starts avoidance.
    pub avoid_probability: f64,
    /// P(NMAC sooner than `alert_time_s`) that starts avoidance.
    pub nmac_probability: f64,
    /// The time the own aircraft needs to get out of the way, s.
    pub alert_time_s: f64,
    /// Avoidance ends when P(well-clear loss) stays below this for `clear_hold_s`.
    pub clear_probability: f64,
    pub clear_hold_s: f64,
    pub replan_s: f64,
    /// A new plan replaces the flown one only when better by this much (normalised separation).
    pub replan_margin: f64,
    /// A plan turning the other way than the flown one must beat the best
    /// same-side plan by this much (normalised separation).
    pub reversal_margin: f64,
    /// Penalty per 90° of course change and per 100 m of altitude change (normalised separation).
    pub manoeuvre_cost: f64,
    /// Samples of the estimate a plan is scored on.
    pub plan_samples: usize,
    /// An intruder not measured for this long is dropped, s.
    pub coast_s: f64,
    pub ranging: RangingConfig,
}

/// `[avoidance.ranging]`: the altitude doublet flown to observe range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RangingConfig {
    pub enabled: bool,
    /// The step's height (away from the intruder's side), m.
    pub altitude_m: f64,
    /// Out for this long, then back for as long, s.
    pub half_period_s: f64,
    /// A traffic intruder whose range σ / range exceeds this asks for a doublet.
    pub min_range_sigma: f64,
}

impl Default for RangingConfig {
    fn default() -> Self {
        Self { enabled: true, altitude_m: 25.0, half_period_s: 8.0, min_range_sigma: 0.10 }
    }
}

impl Default for AvoidanceConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            limits: OwnLimits::default(),
            risk: RiskConfig::default(),
            course_changes_deg: vec![0.0, 30.0, 60.0, 90.0],
            altitude_changes_m: vec![0.0, 60.0, 120.0],
            traffic_probability: 0.05,
            avoid_probability: 0.2,
            nmac_probability: 0.05,
            alert_time_s: 30.0,
            clear_probability: 0.02,
            clear_hold_s: 3.0,
            replan_s: 2.0,
            replan_margin: 0.2,
            reversal_margin: 0.5,
            manoeuvre_cost: 0.05,
            plan_samples: 48,
            coast_s: 8.0,
            ranging: RangingConfig::default(),
        }
    }
}

/// Alert levels (the guidance packet's `saa_status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    #[default]
    Clear = 0,
    Traffic = 1,
    Avoid = 2,
}

impl From<Level> for saa_types::SaaStatus {
    fn from(level: Level) -> Self {
        match level {
            Level::Clear => Self::Clear,
            Level::Traffic => Self::Traffic,
            Level::Avoid => Self::Avoiding,
        }
    }
}

/// An intruder estimate, relative to the own aircraft, NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Threat {
    pub id: u32,
    pub position_ned_m: Vector3<f64>,
    pub velocity_ned_mps: Vector3<f64>,
    /// Covariance of (position, velocity).
    pub covariance: SMatrix<f64, 6, 6>,
    /// Updated by a measurement just now. A coasting estimate (the intruder
    /// out of view, e.g. behind the turn we fly) only extrapolates: with the
    /// range this weakly observed its drift can look like divergence, so it
    /// never releases a hold set while the intruder was seen closing.
    pub measured: bool,
}

/// The own aircraft as the SAA computer sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OwnState {
    pub velocity_ned_mps: Vector3<f64>,
    /// The flight controller's altitude (pressure altitude), m.
    pub altitude_m: f64,
}

/// A manoeuvre: course and altitude relative to those at its start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Manoeuvre {
    pub course_change_deg: f64,
    pub altitude_change_m: f64,
    /// The predicted robust miss (10th percentile over samples of min normalised well-clear separation).
    pub predicted_separation: f64,
    /// The same for flying straight on.
    pub straight_separation: f64,
}

/// Guidance to send.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Command {
    pub course_rad: f64,
    pub altitude_m: f64,
}

/// One decision step's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decision {
    pub level: Level,
    pub risks: Vec<(u32, Risk)>,
    pub manoeuvre: Option<Manoeuvre>,
    pub command: Option<Command>,
    /// This step started the avoidance.
    pub started: bool,
    /// This step ended it.
    pub ended: bool,
    /// The ranging doublet flown now (none while avoiding).
    pub ranging: Option<Ranging>,
}

/// A ranging doublet: `altitude_change_m` from `base_altitude_m` until
/// `start_t_s + half_period_s`, then back to the base until twice that.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ranging {
    /// The intruder whose range it is for.
    pub id: u32,
    pub start_t_s: f64,
    pub base_altitude_m: f64,
    pub course_rad: f64,
    pub altitude_change_m: f64,
    pub half_period_s: f64,
    /// That intruder's range σ / range when it started.
    pub start_range_sigma: f64,
}

impl Ranging {
    fn command(&self, t_s: f64) -> Command {
        let out = t_s - self.start_t_s < self.half_period_s;
        Command {
            course_rad: self.course_rad,
            altitude_m: self.base_altitude_m + if out { self.altitude_change_m } else { 0.0 },
        }
    }

    fn done(&self, t_s: f64) -> bool {
        t_s - self.start_t_s >= 2.0 * self.half_period_s
    }
}

#[derive(Debug, Clone)]
struct Active {
    start_course_rad: f64,
    start_altitude_m: f64,
    manoeuvre: Manoeuvre,
    last_plan_s: f64,
    clear_since_s: Option<f64>,
    /// Per intruder, not before its latest predicted CPA while it was closing:
    /// an intruder that leaves every camera (a climb or turn can take it out of
    /// the rig's field) is not gone. Released when it is seen diverging.
    hold_until_s: std::collections::BTreeMap<u32, f64>,
}

/// The decision state machine.
#[derive(Debug, Clone)]
pub struct Avoider {
    pub cfg: AvoidanceConfig,
    risk: RiskAssessor,
    active: Option<Active>,
    ranging: Option<Ranging>,
    /// Intruders a doublet was flown for (one each).
    ranged: std::collections::BTreeSet<u32>,
}

/// σ along the estimate's line of sight of its position (`block` 0, m) or
/// velocity (`block` 3, m/s): the range's and the range rate's (velocity part).
fn line_of_sight_sigma(t: &Threat, block: usize) -> f64 {
    let u = t.position_ned_m / t.position_ned_m.norm().max(1.0);
    let p = t.covariance.fixed_view::<3, 3>(block, block);
    (u.transpose() * p * u)[0].max(0.0).sqrt()
}

impl Avoider {
    pub fn new(cfg: AvoidanceConfig) -> Self {
        Self {
            risk: RiskAssessor::new(cfg.risk.clone()),
            cfg,
            active: None,
            ranging: None,
            ranged: std::collections::BTreeSet::new(),
        }
    }

    pub fn is_avoiding(&self) -> bool {
        self.active.is_some()
    }

    pub fn step(&mut self, t_s: f64, own: &OwnState, threats: &[Threat]) -> Decision {
        let cfg = &self.cfg;
        let risks: Vec<(u32, Risk)> = threats
            .iter()
            .map(|t| (t.id, self.risk.assess(&t.position_ned_m, &t.velocity_ned_mps, &t.covariance, cfg.alert_time_s)))
            .collect();
        let urgent = risks
            .iter()
            .any(|(_, r)| r.p_nmac_soon >= cfg.nmac_probability || r.p_well_clear_loss_soon >= cfg.avoid_probability);
        let traffic = risks.iter().any(|(_, r)| r.p_well_clear_loss >= cfg.traffic_probability);
        let course = own.velocity_ned_mps.y.atan2(own.velocity_ned_mps.x);
        let (mut started, mut ended) = (false, false);
        match &mut self.active {
            None if urgent && cfg.enabled => {
                // A doublet under way gives way; the manoeuvre is relative to its base.
                let (base_course, base_alt) =
                    self.ranging.take().map_or((course, own.altitude_m), |r| (r.course_rad, r.base_altitude_m));
                let m = plan(
                    cfg,
                    &self.risk,
                    own,
                    threats,
                    wrap(course - base_course),
                    own.altitude_m - base_alt,
                    base_course,
                    None,
                )
                .0;
                self.active = Some(Active {
                    start_course_rad: base_course,
                    start_altitude_m: base_alt,
                    manoeuvre: m,
                    last_plan_s: t_s,
                    clear_since_s: None,
                    hold_until_s: risks
                        .iter()
                        .zip(threats)
                        .filter_map(|((id, r), t)| hold_for(cfg, t_s, r, t).map(|until| (*id, until)))
                        .collect(),
                });
                started = true;
            }
            None => {}
            Some(a) => {
                for ((id, r), threat) in risks.iter().zip(threats) {
                    match (hold_for(cfg, t_s, r, threat), threat.measured) {
                        (Some(until), true) => {
                            a.hold_until_s.insert(*id, until);
                        }
                        // Coasting: it may extend the hold, never shorten or release it.
                        (Some(until), false) => {
                            let h = a.hold_until_s.entry(*id).or_insert(until);
                            *h = h.max(until);
                        }
                        (None, true) => {
                            a.hold_until_s.remove(id);
                        }
                        (None, false) => {}
                    }
                }
                // Re-plan from where the manoeuvre started, against the current estimates.
                if t_s - a.last_plan_s >= cfg.replan_s && !threats.is_empty() {
                    let (dc, dh) = (wrap(course - a.start_course_rad), own.altitude_m - a.start_altitude_m);
                    let current = a.manoeuvre;
                    let side = current.course_change_deg.signum();
                    let (any, same_side) = plan(cfg, &self.risk, own, threats, dc, dh, a.start_course_rad, Some(side));
                    // Turning the other way throws away the turn flown so far
                    // (the default head-on reversed +60° → −90° 2 s in, on a
                    // first estimate's side): only for a much better plan.
                    let reverses = current.course_change_deg != 0.0 && any.course_change_deg * side < 0.0;
                    let fresh = if reverses
                        && any.predicted_separation <= same_side.predicted_separation + cfg.reversal_margin
                    {
                        same_side
                    } else {
                        any
                    };
                    let kept = score_of(cfg, &self.risk, own, threats, current, course, a.start_course_rad, dh);
                    a.manoeuvre = if fresh.predicted_separation > kept.predicted_separation + cfg.replan_margin {
                        fresh
                    } else {
                        kept
                    };
                    a.last_plan_s = t_s;
                }
                let diverging = risks.iter().all(|(_, r)| r.range_rate_mps > 0.0);
                let quiet = risks.iter().all(|(_, r)| r.p_well_clear_loss < cfg.clear_probability);
                let held = a.hold_until_s.values().any(|until| t_s < *until);
                if diverging && quiet && !held {
                    let since = *a.clear_since_s.get_or_insert(t_s);
                    if t_s - since >= cfg.clear_hold_s {
                        self.active = None;
                        ended = true;
                    }
                } else {
                    a.clear_since_s = None;
                }
            }
        }
        if self.active.is_none() {
            self.step_ranging(t_s, own, threats, &risks, course);
        }
        let command = match (&self.active, &self.ranging) {
            (Some(a), _) => Some(Command {
                course_rad: wrap(a.start_course_rad + a.manoeuvre.course_change_deg.to_radians()),
                altitude_m: a.start_altitude_m + a.manoeuvre.altitude_change_m,
            }),
            (None, Some(r)) => Some(r.command(t_s)),
            (None, None) => None,
        };
        let level = if self.active.is_some() || urgent {
            Level::Avoid
        } else if traffic || self.ranging.is_some() {
            Level::Traffic
        } else {
            Level::Clear
        };
        Decision {
            level,
            risks,
            manoeuvre: self.active.as_ref().map(|a| a.manoeuvre),
            command,
            started,
            ended,
            ranging: self.ranging,
        }
    }

    /// Ends a finished doublet; starts one for the traffic intruder whose
    /// range is least known, once per intruder, while not avoiding.
    fn step_ranging(&mut self, t_s: f64, own: &OwnState, threats: &[Threat], risks: &[(u32, Risk)], course: f64) {
        let rc = &self.cfg.ranging;
        if self.ranging.is_some_and(|r| r.done(t_s)) {
            self.ranging = None;
        }
        if self.ranging.is_some() || !rc.enabled || !self.cfg.enabled {
            return;
        }
        let wanted = threats
            .iter()
            .zip(risks)
            .filter(|(t, (_, r))| {
                t.measured && !self.ranged.contains(&t.id) && r.p_well_clear_loss >= self.cfg.traffic_probability
            })
            .map(|(t, _)| (t, line_of_sight_sigma(t, 0) / t.position_ned_m.norm().max(1.0)))
            .filter(|(_, s)| *s > rc.min_range_sigma)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((t, sigma)) = wanted {
            // Away from the intruder's side (NED: z > 0 is below us).
            let sign = if t.position_ned_m.z > 0.0 { 1.0 } else { -1.0 };
            self.ranged.insert(t.id);
            self.ranging = Some(Ranging {
                id: t.id,
                start_t_s: t_s,
                base_altitude_m: own.altitude_m,
                course_rad: course,
                altitude_change_m: sign * rc.altitude_m,
                half_period_s: rc.half_period_s,
                start_range_sigma: sigma,
            });
        }
    }
}

/// Until when an intruder holds the manoeuvre, if it does: a closing one to
/// its predicted CPA; one whose range rate is not known to 2σ to be opening
/// for the whole look-ahead (an intruder seen for a second still has its
/// prior velocity, and a turn can take it out of view for good: the
/// encounter set's overtaker, seen for a second, was released on a prior
/// that said "diverging" and came back unseen); none once it surely opens.
fn hold_for(cfg: &AvoidanceConfig, t_s: f64, r: &Risk, t: &Threat) -> Option<f64> {
    if r.range_rate_mps < 0.0 {
        return Some(t_s + r.t_cpa_s.min(cfg.risk.lookahead_s));
    }
    (r.range_rate_mps < 2.0 * line_of_sight_sigma(t, 3)).then_some(t_s + cfg.risk.lookahead_s)
}

fn wrap(a: f64) -> f64 {
    crate::intruder::wrap_pi(a)
}

/// Every candidate, scored once; the best (ties: the earlier, i.e. smaller,
/// manoeuvre), and the best of those that turn to `side`'s sign or not at
/// all (the best itself without `side`).
/// `course_done_rad` / `altitude_done_m`: what has been flown since the start.
#[allow(clippy::too_many_arguments)] // one plan's inputs, named
fn plan(
    cfg: &AvoidanceConfig,
    risk: &RiskAssessor,
    own: &OwnState,
    threats: &[Threat],
    course_done_rad: f64,
    altitude_done_m: f64,
    start_course_rad: f64,
    side: Option<f64>,
) -> (Manoeuvre, Manoeuvre) {
    let course = own.velocity_ned_mps.y.atan2(own.velocity_ned_mps.x);
    let mut candidates = Vec::new();
    for &c in &cfg.course_changes_deg {
        for &h in &cfg.altitude_changes_m {
            for (sc, sh) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
                let m = (c * sc, h * sh);
                if !candidates.contains(&m) {
                    candidates.push(m);
                }
            }
        }
    }
    let straight = Manoeuvre {
        course_change_deg: course_done_rad.to_degrees(),
        altitude_change_m: altitude_done_m,
        predicted_separation: 0.0,
        straight_separation: 0.0,
    };
    let straight_sep =
        score_of(cfg, risk, own, threats, straight, course, start_course_rad, altitude_done_m).predicted_separation;
    // (value, manoeuvre) of the best so far, overall and on `side`.
    let mut best: Option<(f64, Manoeuvre)> = None;
    let mut best_on_side: Option<(f64, Manoeuvre)> = None;
    for (c, h) in candidates {
        let m = Manoeuvre {
            course_change_deg: c,
            altitude_change_m: h,
            predicted_separation: 0.0,
            straight_separation: 0.0,
        };
        let scored = score_of(cfg, risk, own, threats, m, course, start_course_rad, altitude_done_m);
        let value = scored.predicted_separation - cfg.manoeuvre_cost * (c.abs() / 90.0 + h.abs() / 100.0);
        if best.as_ref().is_none_or(|(b, _)| value > *b + 1e-9) {
            best = Some((value, scored));
        }
        if side.is_none_or(|s| c * s >= 0.0) && best_on_side.as_ref().is_none_or(|(b, _)| value > *b + 1e-9) {
            best_on_side = Some((value, scored));
        }
    }
    let finish =
        |b: Option<(f64, Manoeuvre)>| Manoeuvre { straight_separation: straight_sep, ..b.map_or(straight, |b| b.1) };
    (finish(best), finish(best_on_side))
}

/// Predicts the manoeuvre against the threats: 10th percentile over samples
/// of the minimum normalised well-clear separation within the look-ahead.
#[allow(clippy::too_many_arguments)] // one prediction's inputs, named
fn score_of(
    cfg: &AvoidanceConfig,
    risk: &RiskAssessor,
    own: &OwnState,
    threats: &[Threat],
    m: Manoeuvre,
    course_now_rad: f64,
    start_course_rad: f64,
    altitude_done_m: f64,
) -> Manoeuvre {
    let dt = 0.5;
    let steps = (cfg.risk.lookahead_s / dt).ceil() as usize;
    let speed = own.velocity_ned_mps.x.hypot(own.velocity_ned_mps.y).max(5.0);
    let omega_max = cfg.limits.turn_rate_radps(speed);
    let target_course = start_course_rad + m.course_change_deg.to_radians();
    let target_dh = m.altitude_change_m - altitude_done_m;
    // The own path, relative to where it is now.
    let mut path = Vec::with_capacity(steps + 1);
    let (mut pos, mut psi, mut dh, mut vz) = (Vector3::zeros(), course_now_rad, 0.0f64, -own.velocity_ned_mps.z);
    path.push(pos);
    for _ in 0..steps {
        let e = wrap(target_course - psi);
        let omega = (e / cfg.limits.course_time_constant_s).clamp(-omega_max, omega_max);
        psi += omega * dt;
        let vz_cmd = ((target_dh - dh) / cfg.limits.altitude_time_constant_s)
            .clamp(-cfg.limits.descent_rate_mps, cfg.limits.climb_rate_mps);
        vz += (vz_cmd - vz) * (dt / 1.0).min(1.0);
        dh += vz * dt;
        pos += Vector3::new(psi.cos() * speed, psi.sin() * speed, -vz) * dt;
        path.push(pos);
    }
    let wc: Volume = cfg.risk.well_clear;
    let mut worst = f64::INFINITY;
    for t in threats {
        let mut seps: Vec<f64> = std::iter::once((t.position_ned_m, t.velocity_ned_mps))
            .chain(risk.samples(&t.position_ned_m, &t.velocity_ned_mps, &t.covariance).take(cfg.plan_samples))
            .map(|(p, v)| {
                // The intruder flies straight; its velocity is relative + own.
                let vi = v + own.velocity_ned_mps;
                path.iter()
                    .enumerate()
                    .map(|(k, o)| wc.normalised_separation(&(p + vi * (k as f64 * dt) - o)))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        seps.sort_by(f64::total_cmp);
        let q = seps[(seps.len() / 10).min(seps.len() - 1)];
        worst = worst.min(q);
    }
    Manoeuvre { predicted_separation: if worst.is_finite() { worst } else { 10.0 }, ..m }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn head_on(range_m: f64, sigma_m: f64) -> Threat {
        let mut cov = SMatrix::<f64, 6, 6>::identity();
        for i in 0..3 {
            cov[(i, i)] = sigma_m * sigma_m;
            cov[(3 + i, 3 + i)] = 4.0;
        }
        Threat {
            id: 1,
            position_ned_m: Vector3::new(range_m, 0.0, 0.0),
            velocity_ned_mps: Vector3::new(-100.0, 0.0, 0.0),
            covariance: cov,
            measured: true,
        }
    }

    fn own() -> OwnState {
        OwnState { velocity_ned_mps: Vector3::new(30.0, 0.0, 0.0), altitude_m: 1000.0 }
    }

    #[test]
    fn a_far_head_on_is_traffic_a_near_one_is_avoided_and_the_plan_beats_straight() {
        let mut a = Avoider::new(AvoidanceConfig::default());
        let far = a.step(0.0, &own(), &[head_on(5500.0, 30.0)]);
        assert_eq!(far.level, Level::Traffic, "{far:?}");
        assert!(far.command.is_none());
        let near = a.step(0.1, &own(), &[head_on(2000.0, 30.0)]);
        assert_eq!(near.level, Level::Avoid);
        assert!(near.started);
        let m = near.manoeuvre.unwrap();
        assert!(m.predicted_separation > m.straight_separation + 0.5, "{m:?}");
        assert!(m.altitude_change_m != 0.0 || m.course_change_deg != 0.0);
        let cmd = near.command.unwrap();
        assert!((cmd.altitude_m - 1000.0 - m.altitude_change_m).abs() < 1e-9);
    }

    #[test]
    fn avoidance_ends_once_diverging_and_quiet_for_the_hold_time() {
        let mut a = Avoider::new(AvoidanceConfig::default());
        assert!(a.step(0.0, &own(), &[head_on(2000.0, 30.0)]).started);
        let mut passed = head_on(-800.0, 30.0);
        passed.position_ned_m.z = -150.0;
        let d1 = a.step(1.0, &own(), &[passed]);
        assert!(d1.command.is_some() && !d1.ended);
        let d2 = a.step(4.5, &own(), &[passed]);
        assert!(d2.ended && d2.command.is_none(), "{d2:?}");
        assert_eq!(d2.level, Level::Clear);
    }

    #[test]
    fn an_intruder_lost_from_view_while_closing_holds_the_manoeuvre_to_its_predicted_cpa() {
        let mut a = Avoider::new(AvoidanceConfig::default());
        assert!(a.step(0.0, &own(), &[head_on(2000.0, 30.0)]).started);
        // Last seen at 1.5 s, 1850 m out at 130 m/s closing: CPA about 14 s later.
        assert!(a.step(1.5, &own(), &[head_on(1850.0, 30.0)]).command.is_some());
        for t in [2.0, 6.0, 12.0, 15.0] {
            assert!(a.step(t, &own(), &[]).command.is_some(), "still avoiding at {t} s");
        }
        let d = (16..40).map(|k| a.step(k as f64, &own(), &[])).find(|d| d.ended).expect("ends");
        assert!(d.command.is_none());
    }

    #[test]
    fn a_coasting_estimate_that_drifts_to_diverging_does_not_end_the_manoeuvre() {
        let mut a = Avoider::new(AvoidanceConfig::default());
        assert!(a.step(0.0, &own(), &[head_on(2000.0, 30.0)]).started);
        // Out of view from 1 s on: the extrapolated estimate says it turned away.
        let mut drifted = head_on(2500.0, 300.0);
        drifted.velocity_ned_mps = Vector3::new(40.0, 0.0, 0.0);
        drifted.measured = false;
        for k in 1..12 {
            let d = a.step(k as f64, &own(), &[drifted]);
            assert!(d.command.is_some() && !d.ended, "still avoiding at {k} s: {d:?}");
        }
        // The same estimate from measurements does release it.
        drifted.measured = true;
        let ended = (12..20).map(|k| a.step(k as f64, &own(), &[drifted])).any(|d| d.ended);
        assert!(ended);
    }

    /// Far out, range known to ±18 % along the line of sight, 30 m across it, 20 m below.
    fn poorly_ranged(range_m: f64) -> Threat {
        let mut t = head_on(range_m, 30.0);
        t.covariance[(0, 0)] = (0.18 * range_m).powi(2);
        t.position_ned_m.z = 20.0;
        t
    }

    #[test]
    fn a_poorly_ranged_traffic_intruder_gets_one_doublet_away_from_it_and_back() {
        let mut a = Avoider::new(AvoidanceConfig::default());
        let half = a.cfg.ranging.half_period_s;
        let d = a.step(0.0, &own(), &[poorly_ranged(5500.0)]);
        assert_eq!(d.level, Level::Traffic, "{d:?}");
        let r = d.ranging.expect("a doublet starts");
        assert!(r.start_range_sigma > 0.17 && r.altitude_change_m == 25.0, "{r:?} (intruder below: up)");
        assert!((d.command.unwrap().altitude_m - 1025.0).abs() < 1e-9);
        assert!(!d.started && d.manoeuvre.is_none(), "a doublet is not avoidance");
        let back = a.step(half + 0.1, &own(), &[poorly_ranged(5500.0)]);
        assert!((back.command.unwrap().altitude_m - 1000.0).abs() < 1e-9, "{back:?}");
        let done = a.step(2.0 * half + 0.1, &own(), &[poorly_ranged(5500.0)]);
        assert!(done.ranging.is_none() && done.command.is_none(), "{done:?}");
        assert!(a.step(2.0 * half + 1.0, &own(), &[poorly_ranged(5500.0)]).ranging.is_none(), "once per intruder");
    }

    #[test]
    fn a_doublet_gives_way_to_avoidance_which_plans_from_its_base() {
        let mut a = Avoider::new(AvoidanceConfig::default());
        assert!(a.step(0.0, &own(), &[poorly_ranged(5500.0)]).ranging.is_some());
        // Half-way up when the intruder turns out near.
        let up = OwnState { altitude_m: 1012.0, ..own() };
        let d = a.step(3.0, &up, &[head_on(2000.0, 30.0)]);
        assert!(d.started && d.ranging.is_none(), "{d:?}");
        let m = d.manoeuvre.unwrap();
        assert!((d.command.unwrap().altitude_m - (1000.0 + m.altitude_change_m)).abs() < 1e-9, "{d:?}");
    }

    #[test]
    fn a_well_ranged_or_disabled_case_flies_no_doublet() {
        let mut a = Avoider::new(AvoidanceConfig::default());
        assert!(a.step(0.0, &own(), &[head_on(5500.0, 30.0)]).ranging.is_none());
        let mut cfg = AvoidanceConfig::default();
        cfg.ranging.enabled = false;
        assert!(Avoider::new(cfg).step(0.0, &own(), &[poorly_ranged(5500.0)]).ranging.is_none());
        let off = AvoidanceConfig { enabled: false, ..AvoidanceConfig::default() };
        assert!(Avoider::new(off).step(0.0, &own(), &[poorly_ranged(5500.0)]).command.is_none());
    }

    #[test]
    fn an_intruder_lost_before_its_velocity_is_known_holds_the_manoeuvre_for_the_lookahead() {
        let mut a = Avoider::new(AvoidanceConfig::default());
        assert!(a.step(0.0, &own(), &[head_on(2000.0, 30.0)]).started);
        // Seen briefly behind us: the prior velocity says "opening at 15 m/s", σ 40 m/s.
        let mut behind = head_on(-1000.0, 30.0);
        behind.velocity_ned_mps = Vector3::new(-15.0, 0.0, 0.0);
        for i in 3..6 {
            behind.covariance[(i, i)] = 1600.0;
        }
        assert!(a.step(1.0, &own(), &[behind]).command.is_some());
        let lookahead = a.cfg.risk.lookahead_s;
        for t in [5.0, 20.0, lookahead] {
            assert!(a.step(t, &own(), &[]).command.is_some(), "still avoiding at {t} s");
        }
        assert!((61..70).map(|k| a.step(k as f64, &own(), &[])).any(|d| d.ended));
        // Known to open (σ 2 m/s): released as before.
        let mut b = Avoider::new(AvoidanceConfig::default());
        assert!(b.step(0.0, &own(), &[head_on(2000.0, 30.0)]).started);
        let mut opening = head_on(-1000.0, 30.0);
        opening.velocity_ned_mps = Vector3::new(-15.0, 0.0, 0.0);
        assert!((1..8).map(|k| b.step(k as f64, &own(), &[opening])).any(|d| d.ended));
    }

    #[test]
    fn a_replan_does_not_reverse_the_turn_for_a_small_gain() {
        // First seen a little to the right, then (a better estimate) well to the left.
        let offset = |east_m: f64| {
            let mut t = head_on(2500.0, 30.0);
            t.position_ned_m.y = east_m;
            t
        };
        let run = |reversal_margin: f64| {
            let mut a = Avoider::new(AvoidanceConfig { reversal_margin, ..AvoidanceConfig::default() });
            let first = a.step(0.0, &own(), &[offset(60.0)]).manoeuvre.expect("avoids");
            let later = a.step(2.0, &own(), &[offset(-150.0)]).manoeuvre.unwrap();
            (first.course_change_deg, later.course_change_deg)
        };
        let (first, free) = run(0.0);
        assert!(first != 0.0 && free * first < 0.0, "the test case reverses without the margin: {first} → {free}");
        let (first, held) = run(100.0);
        assert!(held * first > 0.0, "kept the side: {first} → {held}");
    }

    #[test]
    fn disabled_avoidance_assesses_but_commands_nothing() {
        let mut a = Avoider::new(AvoidanceConfig { enabled: false, ..AvoidanceConfig::default() });
        let d = a.step(0.0, &own(), &[head_on(2000.0, 30.0)]);
        assert_eq!(d.level, Level::Avoid);
        assert!(d.command.is_none() && !d.started);
    }

    #[test]
    fn turn_rate_respects_bank_and_load_factor() {
        let l = OwnLimits { max_bank_deg: 60.0, max_load_factor: 1.5, ..OwnLimits::default() };
        let bank = (1.0f64 / 1.5).acos();
        assert!((l.turn_rate_radps(30.0) - G_MPS2 * bank.tan() / 30.0).abs() < 1e-12);
    }
}
