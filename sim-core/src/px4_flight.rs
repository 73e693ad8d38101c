//! What a ground station and a companion computer do for a PX4 SITL flight,
//! over PX4's API link: takeoff mode and arming on the ground, then, once the
//! takeoff is done, `MAV_CMD_DO_REPOSITION` to a cruise point on the climb-out
//! course; during an avoidance, repositions along the commanded course and
//! altitude; after it, the cruise point again (the "mission" resumes).
//!
//! Why DO_REPOSITION in Hold and not offboard setpoints: it is PX4's
//! fixed-wing way to be sent somewhere (offboard position control is
//! multicopter-first, and stops the vehicle with a failsafe when the setpoint
//! stream pauses for COM_OF_LOSS_T); a reposition stays in force if the
//! companion goes quiet, and the flight controller keeps its own
//! airspeed/TECS and loiter logic.
//!
//! The plan reads the own aircraft's true position only to compute where
//! to send it (as a companion reads the autopilot's position); it never
//! steers the aircraft itself.

use crate::own_aircraft::OwnTruth;
use crate::scenario::ClimbOutConfig;
use hil_bridge::px4::Px4Api;
use saa_types::Guidance;
use serde::Serialize;

/// How far ahead a course command is placed, m.
const AHEAD_M: f64 = 2000.0;
/// The cruise point's distance from the launch point along the course, m.
const CRUISE_M: f64 = 40_000.0;
/// Takeoff counts as done at this height above the ground (PX4 then loiters), m.
const TAKEOFF_DONE_AGL_M: f64 = 35.0;
const EARTH_R_M: f64 = 6_371_000.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanPhase {
    Arming,
    TakingOff,
    Cruise,
    Avoiding,
}

/// What the plan did, for the summary.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Px4FlightReport {
    pub takeoff_done_t_s: Option<f64>,
    pub repositions_sent: u64,
    pub avoidance_repositions: u64,
    pub resumed_t_s: Vec<f64>,
    /// The ground course when the first avoidance began, and the commanded one, degrees.
    pub course_at_avoidance_deg: Option<f64>,
    pub commanded_course_deg: Option<f64>,
    /// How far PX4's flown course turned from `course_at_avoidance_deg`
    /// during the avoidance (the largest change, signed), degrees.
    pub flown_course_change_deg: Option<f64>,
    pub modes_seen: Vec<String>,
    pub refused_commands: Vec<String>,
    pub status_texts: Vec<String>,
}

#[derive(Debug)]
pub struct Px4FlightPlan {
    climb: ClimbOutConfig,
    launch_lat_lon_deg: (f64, f64),
    ground_alt_m: f64,
    geoid_height_m: f64,
    phase: PlanPhase,
    next_send_s: f64,
    pub report: Px4FlightReport,
}

/// A point `distance_m` from (lat, lon) along `course_rad` (flat-earth step).
fn ahead(lat_deg: f64, lon_deg: f64, course_rad: f64, distance_m: f64) -> (f64, f64) {
    let dlat = distance_m * course_rad.cos() / EARTH_R_M;
    let dlon = distance_m * course_rad.sin() / (EARTH_R_M * lat_deg.to_radians().cos());
    (lat_deg + dlat.to_degrees(), lon_deg + dlon.to_degrees())
}

impl Px4FlightPlan {
    pub fn new(climb: ClimbOutConfig, launch_lat_lon_deg: (f64, f64), ground_alt_m: f64, geoid_height_m: f64) -> Self {
        Self {
            climb,
            launch_lat_lon_deg,
            ground_alt_m,
            geoid_height_m,
            phase: PlanPhase::Arming,
            next_send_s: 2.0,
            report: Px4FlightReport::default(),
        }
    }

    pub fn phase(&self) -> PlanPhase {
        self.phase
    }

    /// One controller step: read PX4's messages, send what is due.
    pub async fn step(&mut self, t_s: f64, own: &OwnTruth, api: &mut Px4Api, avoidance: Option<&Guidance>) {
        api.poll();
        self.note(api);
        match self.phase {
            PlanPhase::Arming if api.state.armed => self.phase = PlanPhase::TakingOff,
            PlanPhase::Arming if t_s >= self.next_send_s && api.ready() => {
                // Takeoff mode first: armed in it, a launch-detecting plane
                // waits for the catapult with its motor idle.
                api.takeoff().await;
                api.arm().await;
                self.next_send_s = t_s + 2.0;
            }
            PlanPhase::TakingOff if own.alt_m - self.ground_alt_m >= TAKEOFF_DONE_AGL_M => {
                self.report.takeoff_done_t_s = Some(t_s);
                self.phase = PlanPhase::Cruise;
                self.next_send_s = t_s;
            }
            _ => {}
        }
        let course = avoidance.and_then(|g| g.course_rad);
        self.follow(own, course);
        match (self.phase, course) {
            (PlanPhase::Cruise, Some(_)) => {
                self.phase = PlanPhase::Avoiding;
                self.next_send_s = t_s;
            }
            (PlanPhase::Avoiding, None) => {
                self.phase = PlanPhase::Cruise;
                self.report.resumed_t_s.push(t_s);
                self.next_send_s = t_s;
            }
            _ => {}
        }
        if t_s < self.next_send_s {
            return;
        }
        let msl = |alt_m: f64| alt_m - self.geoid_height_m;
        match (self.phase, avoidance, course) {
            (PlanPhase::Cruise, ..) => {
                let (lat, lon) = self.launch_lat_lon_deg;
                let (lat, lon) = ahead(lat, lon, self.climb.course_deg.to_radians(), CRUISE_M);
                api.reposition(lat, lon, msl(self.climb.altitude_m)).await;
                self.report.repositions_sent += 1;
                self.next_send_s = t_s + 5.0;
            }
            (PlanPhase::Avoiding, Some(g), Some(course)) => {
                // The course from where it is now; the altitude commanded, else kept.
                let (lat, lon) = ahead(own.lat_deg, own.lon_deg, course, AHEAD_M);
                let alt = g.altitude_m.unwrap_or(own.alt_m);
                api.reposition(lat, lon, msl(alt)).await;
                self.report.repositions_sent += 1;
                self.report.avoidance_repositions += 1;
                self.next_send_s = t_s + 1.0;
            }
            _ => {}
        }
    }

    /// Records how PX4's flown course follows the commanded one.
    fn follow(&mut self, own: &OwnTruth, commanded_rad: Option<f64>) {
        let flown_deg = own.vel_ned_mps[1].atan2(own.vel_ned_mps[0]).to_degrees();
        let r = &mut self.report;
        match (commanded_rad, r.course_at_avoidance_deg) {
            (Some(c), None) => {
                r.course_at_avoidance_deg = Some(flown_deg);
                r.commanded_course_deg = Some(c.to_degrees());
            }
            (Some(c), Some(start)) if self.phase == PlanPhase::Avoiding => {
                let off = |deg: f64| (deg - start + 540.0).rem_euclid(360.0) - 180.0;
                // The commanded course furthest from the start (a ranging
                // manoeuvre may keep the course first), and the flown one.
                if r.commanded_course_deg.is_none_or(|m| off(c.to_degrees()).abs() > off(m).abs()) {
                    r.commanded_course_deg = Some(c.to_degrees());
                }
                let change = off(flown_deg);
                if r.flown_course_change_deg.is_none_or(|m: f64| change.abs() > m.abs()) {
                    r.flown_course_change_deg = Some(change);
                }
            }
            _ => {}
        }
    }

    /// Keeps what PX4 said: its modes (each change), refusals, status texts.
    fn note(&mut self, api: &mut Px4Api) {
        if let Some(mode) = api.state.mode {
            let name = format!("{mode:?}");
            if self.report.modes_seen.last() != Some(&name) {
                self.report.modes_seen.push(name);
            }
        }
        self.report.refused_commands.append(&mut api.state.refused);
        self.report.status_texts.append(&mut api.state.messages);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_ahead_are_at_the_distance_and_course() {
        let (lat, lon) = ahead(47.0, 19.0, 90f64.to_radians(), 2000.0);
        assert!((lat - 47.0).abs() < 1e-9);
        let east_m = (lon - 19.0).to_radians() * EARTH_R_M * 47f64.to_radians().cos();
        assert!((east_m - 2000.0).abs() < 1e-6, "{east_m}");
        let (lat, _) = ahead(47.0, 19.0, 0.0, 1000.0);
        assert!(((lat - 47.0).to_radians() * EARTH_R_M - 1000.0).abs() < 1e-6);
    }
}
