//! A ground start, sim side: the ground crew fires the catapult once the
//! autopilot says it is armed, and the encounter starts once the own aircraft
//! has climbed out to the scenario's altitude and course and held them.
//! Everything here reads the truth: it is the world and the ground crew,
//! never the SAA computer.

use crate::own_aircraft::OwnTruth;
use crate::scenario::{CatapultConfig, ClimbOutConfig};
use serde::Serialize;

/// Where the launch is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    WaitingForArm,
    Armed { since_s: f64 },
    Stroke { start_ned_m: [f64; 3] },
    ClimbOut,
    Encounter,
}

/// What one step of the launch decided.
#[derive(Debug, Clone, PartialEq)]
pub enum LaunchOutcome {
    Continue,
    /// The own aircraft is where the encounter starts: place the intruders now.
    EncounterStarts,
    /// The launch failed: why (the run ends, failed).
    Failed(String),
}

/// The launch's milestones for the summary (simulated seconds).
#[derive(Debug, Clone, Default, Serialize)]
pub struct LaunchReport {
    pub armed_t_s: Option<f64>,
    pub fired_t_s: Option<f64>,
    pub released_t_s: Option<f64>,
    pub release_speed_mps: Option<f64>,
    pub encounter_start_t_s: Option<f64>,
}

#[derive(Debug)]
pub struct Launch {
    catapult: CatapultConfig,
    climb: ClimbOutConfig,
    force_n: f64,
    phase: Phase,
    settled_since_s: Option<f64>,
    pub report: LaunchReport,
}

impl Launch {
    /// The stroke's force gives `speed_mps` at its end: F = m v² / (2 s).
    pub fn new(catapult: CatapultConfig, climb: ClimbOutConfig, mass_kg: f64) -> Self {
        let force_n = mass_kg * catapult.speed_mps.powi(2) / (2.0 * catapult.stroke_m);
        Self {
            catapult,
            climb,
            force_n,
            phase: Phase::WaitingForArm,
            settled_since_s: None,
            report: LaunchReport::default(),
        }
    }

    /// One FDM step: the catapult force to apply (N) and what happened.
    pub fn step(&mut self, t_s: f64, armed: bool, own: &OwnTruth) -> (f64, LaunchOutcome) {
        match self.phase {
            Phase::WaitingForArm if armed => {
                self.report.armed_t_s = Some(t_s);
                self.phase = Phase::Armed { since_s: t_s };
            }
            Phase::WaitingForArm if t_s > self.catapult.arm_timeout_s => {
                let why = format!(
                    "the autopilot had not armed by t = {:.0} s (own.catapult.arm_timeout_s): no launch",
                    self.catapult.arm_timeout_s
                );
                return (0.0, LaunchOutcome::Failed(why));
            }
            Phase::Armed { since_s } if t_s - since_s >= self.catapult.fire_after_armed_s => {
                self.report.fired_t_s = Some(t_s);
                self.phase = Phase::Stroke { start_ned_m: own.pos_ned_m };
            }
            Phase::Stroke { start_ned_m } => {
                let d = own.pos_ned_m.iter().zip(start_ned_m).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
                if d < self.catapult.stroke_m {
                    return (self.force_n, LaunchOutcome::Continue);
                }
                self.report.released_t_s = Some(t_s);
                self.report.release_speed_mps = Some(norm(own.vel_ned_mps));
                self.phase = Phase::ClimbOut;
            }
            Phase::ClimbOut => return (0.0, self.climb_out(t_s, own)),
            _ => {}
        }
        (0.0, LaunchOutcome::Continue)
    }

    fn climb_out(&mut self, t_s: f64, own: &OwnTruth) -> LaunchOutcome {
        let [vn, ve, _] = own.vel_ned_mps;
        let course_deg = ve.atan2(vn).to_degrees();
        let course_err = (course_deg - self.climb.course_deg + 540.0).rem_euclid(360.0) - 180.0;
        let on_profile = (own.alt_m - self.climb.altitude_m).abs() <= self.climb.altitude_tolerance_m
            && course_err.abs() <= self.climb.course_tolerance_deg;
        self.settled_since_s = if on_profile { self.settled_since_s.or(Some(t_s)) } else { None };
        if self.settled_since_s.is_some_and(|since| t_s - since >= self.climb.settle_s) {
            self.report.encounter_start_t_s = Some(t_s);
            self.phase = Phase::Encounter;
            return LaunchOutcome::EncounterStarts;
        }
        if t_s > self.climb.max_s {
            return LaunchOutcome::Failed(format!(
                "the own aircraft had not reached {:.0} m on course {:.0}° by t = {:.0} s (own.climb_out): no encounter",
                self.climb.altitude_m, self.climb.course_deg, self.climb.max_s
            ));
        }
        LaunchOutcome::Continue
    }

    /// Whether the catapult is pushing.
    pub fn pushing(&self) -> bool {
        matches!(self.phase, Phase::Stroke { .. })
    }
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn climb() -> ClimbOutConfig {
        ClimbOutConfig {
            altitude_m: 300.0,
            course_deg: 90.0,
            settle_s: 2.0,
            altitude_tolerance_m: 10.0,
            course_tolerance_deg: 5.0,
            max_s: 100.0,
        }
    }

    #[test]
    fn fires_after_arming_pushes_for_the_stroke_and_starts_the_encounter_once_settled() {
        let cat = CatapultConfig { speed_mps: 20.0, stroke_m: 5.0, fire_after_armed_s: 1.0, arm_timeout_s: 60.0 };
        let mut l = Launch::new(cat, climb(), 10.0);
        let mut own = OwnTruth::default();
        assert_eq!(l.step(0.0, false, &own), (0.0, LaunchOutcome::Continue));
        l.step(1.0, true, &own);
        assert_eq!(l.step(1.5, true, &own).0, 0.0, "fires only fire_after_armed_s after arming");
        l.step(2.0, true, &own);
        assert!(l.pushing());
        // 10 kg, 20 m/s over 5 m: 400 N.
        assert!((l.step(2.1, true, &own).0 - 400.0).abs() < 1e-9);
        own.pos_ned_m = [5.0, 0.0, 0.0];
        own.vel_ned_mps = [20.0, 0.0, 0.0];
        assert_eq!(l.step(2.3, true, &own).0, 0.0);
        assert_eq!(l.report.release_speed_mps, Some(20.0));
        // On altitude and course (east) for settle_s.
        own.alt_m = 305.0;
        own.vel_ned_mps = [0.5, 25.0, 0.0];
        assert_eq!(l.step(10.0, true, &own).1, LaunchOutcome::Continue);
        own.vel_ned_mps = [10.0, 25.0, 0.0]; // 22° off: the settling starts again
        assert_eq!(l.step(11.0, true, &own).1, LaunchOutcome::Continue);
        own.vel_ned_mps = [0.5, 25.0, 0.0];
        assert_eq!(l.step(12.0, true, &own).1, LaunchOutcome::Continue);
        assert_eq!(l.step(14.0, true, &own).1, LaunchOutcome::EncounterStarts);
        assert_eq!(l.report.encounter_start_t_s, Some(14.0));
    }

    #[test]
    fn an_autopilot_that_never_arms_or_never_climbs_out_fails_the_launch() {
        let cat = CatapultConfig { arm_timeout_s: 10.0, ..CatapultConfig::default() };
        let mut l = Launch::new(cat, climb(), 10.0);
        let own = OwnTruth::default();
        assert!(matches!(l.step(10.5, false, &own).1, LaunchOutcome::Failed(m) if m.contains("not armed")));
        let mut l = Launch::new(CatapultConfig::default(), climb(), 10.0);
        l.phase = Phase::ClimbOut;
        assert!(matches!(l.step(100.5, true, &own).1, LaunchOutcome::Failed(m) if m.contains("no encounter")));
    }
}
