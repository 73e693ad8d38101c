use crate::AttitudeFilter;
use nalgebra::Vector3;
use saa_types::atmosphere::{calibrated_airspeed_mps, pressure_altitude_m};
use saa_types::{ActuatorCommand, BaroSample, GpsFix, Guidance, ImuSample, MagSample, PitotSample};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// New sensor samples since the previous controller step (any may be absent).
#[derive(Debug, Clone, Default)]
pub struct SensorInputs {
    pub imu: Option<ImuSample>,
    pub mag: Option<MagSample>,
    pub baro: Option<BaroSample>,
    pub pitot: Option<PitotSample>,
    pub gps: Option<GpsFix>,
}

/// Gains and limits. The defaults fly `saa_uav` between 20 and 40 m/s.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotConfig {
    /// The local earth magnetic field the board is configured with, NED, µT.
    pub mag_field_ned_ut: [f64; 3],
    pub max_bank_deg: f64,
    pub max_pitch_deg: f64,
    pub course_to_bank: f64,
    pub bank_kp: f64,
    pub bank_ki: f64,
    pub roll_rate_kd: f64,
    pub altitude_kp_rad_per_m: f64,
    pub altitude_ki: f64,
    pub climb_rate_kd: f64,
    pub pitch_kp: f64,
    pub pitch_ki: f64,
    pub pitch_rate_kd: f64,
    pub airspeed_kp: f64,
    pub airspeed_ki: f64,
    pub yaw_damper_kr: f64,
    /// Waypoints to fly in order (empty: hold the course found at engagement).
    pub route: Vec<Waypoint>,
    /// A waypoint counts as reached within this distance, m.
    pub waypoint_radius_m: f64,
    /// After the last waypoint, start again from the first (else hold its course).
    pub route_loop: bool,
}

/// A route point; its altitude is WGS-84 height (the autopilot flies it as the
/// equivalent pressure altitude, using the baro−GPS offset seen at engagement).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

impl Default for AutopilotConfig {
    fn default() -> Self {
        Self {
            mag_field_ned_ut: [20.6, 1.6, 43.4],
            max_bank_deg: 35.0,
            max_pitch_deg: 15.0,
            course_to_bank: 1.2,
            bank_kp: 1.2,
            bank_ki: 0.2,
            roll_rate_kd: 0.15,
            altitude_kp_rad_per_m: 0.012,
            altitude_ki: 0.002,
            climb_rate_kd: 0.03,
            pitch_kp: 2.0,
            pitch_ki: 0.5,
            pitch_rate_kd: 0.25,
            airspeed_kp: 0.08,
            airspeed_ki: 0.03,
            yaw_damper_kr: 0.4,
            route: Vec::new(),
            waypoint_radius_m: 80.0,
            route_loop: false,
        }
    }
}

/// What the controller believes, for telemetry.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct AutopilotStatus {
    pub engaged: bool,
    /// Flying guidance commands rather than its own targets.
    pub avoiding: bool,
    /// Index of the waypoint being flown to, when following a route.
    pub waypoint: Option<usize>,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    /// Course over ground estimate (GPS course propagated with yaw), rad.
    pub course_rad: f64,
    pub altitude_m: f64,
    pub climb_rate_mps: f64,
    pub airspeed_mps: f64,
    pub target_course_rad: f64,
    pub target_altitude_m: f64,
    pub target_airspeed_mps: f64,
    pub bank_cmd_rad: f64,
    pub pitch_cmd_rad: f64,
}

/// Altitude/airspeed/heading hold, reading sensor samples only.
#[derive(Debug, Clone)]
pub struct Autopilot {
    cfg: AutopilotConfig,
    attitude: AttitudeFilter,
    trim: ActuatorCommand,
    last_imu: Option<ImuSample>,
    last_mag: Option<Vector3<f64>>,
    baro_alt_m: Option<f64>,
    alt_est_m: f64,
    climb_est_mps: f64,
    airspeed_mps: Option<f64>,
    /// Course from the last GPS fix and the estimated yaw at that moment: the
    /// course between fixes is propagated with the yaw change.
    gps_course: Option<(f64, f64)>,
    course_target_from_gps: bool,
    /// Last GPS position (lat, lon, alt) and baro − GPS altitude offset.
    gps_position: Option<(f64, f64, f64)>,
    baro_minus_gps_m: Option<f64>,
    waypoint: usize,
    targets: Option<(f64, f64, f64)>, // course, altitude, airspeed
    int_bank: f64,
    int_alt: f64,
    int_pitch: f64,
    int_speed: f64,
    yaw_washout: f64,
    status: AutopilotStatus,
}

fn wrap_pi(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

impl Autopilot {
    /// `trim` is the actuator state at engagement (the controller takes over
    /// from it, as a real board does when the pilot switches to auto).
    pub fn new(cfg: AutopilotConfig, trim: ActuatorCommand) -> Self {
        let attitude = AttitudeFilter::new(Vector3::from(cfg.mag_field_ned_ut));
        Self {
            cfg,
            attitude,
            trim,
            last_imu: None,
            last_mag: None,
            baro_alt_m: None,
            alt_est_m: 0.0,
            climb_est_mps: 0.0,
            airspeed_mps: None,
            gps_course: None,
            course_target_from_gps: false,
            gps_position: None,
            baro_minus_gps_m: None,
            waypoint: 0,
            targets: None,
            int_bank: 0.0,
            int_alt: 0.0,
            int_pitch: 0.0,
            int_speed: 0.0,
            yaw_washout: 0.0,
            status: AutopilotStatus::default(),
        }
    }

    pub fn status(&self) -> AutopilotStatus {
        self.status
    }

    pub fn attitude(&self) -> &AttitudeFilter {
        &self.attitude
    }

    /// One control step of `dt_s` seconds.
    pub fn step(&mut self, dt_s: f64, inputs: &SensorInputs, guidance: &Guidance) -> ActuatorCommand {
        if let Some(m) = inputs.mag {
            self.last_mag = Some(Vector3::from(m.field_body_ut));
        }
        if let Some(p) = inputs.pitot {
            let cas = calibrated_airspeed_mps(p.differential_pa);
            self.airspeed_mps = Some(match self.airspeed_mps {
                Some(prev) => prev + 0.3 * (cas - prev),
                None => cas,
            });
        }
        if let Some(b) = inputs.baro {
            self.baro_alt_m = Some(pressure_altitude_m(b.static_pa));
        }
        let airspeed = self.airspeed_mps.unwrap_or(0.0);

        if let Some(imu) = inputs.imu {
            let gyro = Vector3::from(imu.gyro_body_radps);
            let accel = Vector3::from(imu.accel_body_mps2);
            if !self.attitude.is_initialised() {
                if let Some(m) = self.last_mag {
                    self.attitude.initialise(accel, m);
                }
            } else {
                self.attitude.update(dt_s, gyro, accel, inputs.mag.map(|m| Vector3::from(m.field_body_ut)), airspeed);
            }
            // Vertical channel: IMU vertical acceleration, corrected by the baro altitude.
            if self.attitude.is_initialised() {
                let a_ned = self.attitude.ned_from_body() * accel + Vector3::new(0.0, 0.0, saa_types::G0_MPS2);
                let climb_accel = -a_ned.z;
                if let Some(baro) = self.baro_alt_m {
                    let err = baro - self.alt_est_m;
                    self.climb_est_mps += (climb_accel + 0.5 * err) * dt_s;
                    self.alt_est_m += (self.climb_est_mps + 1.2 * err) * dt_s;
                }
            }
            self.last_imu = Some(imu);
        }

        // Engage once attitude, altitude and airspeed are known.
        let (Some(imu), Some(_), Some(_)) = (self.last_imu, self.baro_alt_m, self.airspeed_mps) else {
            return self.trim;
        };
        if !self.attitude.is_initialised() {
            return self.trim;
        }
        let (roll, pitch, yaw) = self.attitude.euler_rad();
        // Track, not heading, is held (as fixed-wing autopilots do): GPS course
        // when moving, else the magnetic heading, whose bias would drift the track.
        if let Some(fix) = inputs.gps {
            let [vn, ve, _] = fix.vel_ned_mps;
            if vn.hypot(ve) > 5.0 {
                self.gps_course = Some((ve.atan2(vn), yaw));
            }
            self.gps_position = Some((fix.lat_deg, fix.lon_deg, fix.alt_m));
            if self.baro_minus_gps_m.is_none() {
                self.baro_minus_gps_m = self.baro_alt_m.map(|b| b - fix.alt_m);
            }
        }
        let course = match self.gps_course {
            Some((gps_course, yaw_then)) => wrap_pi(gps_course + wrap_pi(yaw - yaw_then)),
            None => yaw,
        };
        let targets = *self.targets.get_or_insert_with(|| {
            self.alt_est_m = self.baro_alt_m.unwrap_or(0.0);
            (course, self.alt_est_m, airspeed)
        });
        // The first GPS course replaces a target taken from the magnetic heading.
        let course_target = if self.gps_course.is_some() && !self.course_target_from_gps {
            self.course_target_from_gps = true;
            course
        } else {
            targets.0
        };
        self.targets = Some((course_target, targets.1, targets.2));
        // The route, when there is one and GPS says where we are.
        let (mut course_plan, mut altitude_plan) = (course_target, targets.1);
        let mut on_route = None;
        if let (Some((lat, lon, _)), false) = (self.gps_position, self.cfg.route.is_empty()) {
            let n = self.cfg.route.len();
            let to = |wp: &Waypoint| {
                let dn = (wp.lat_deg - lat).to_radians() * 6_371_000.0;
                let de = (wp.lon_deg - lon).to_radians() * 6_371_000.0 * lat.to_radians().cos();
                (dn.hypot(de), de.atan2(dn))
            };
            if self.waypoint < n && to(&self.cfg.route[self.waypoint]).0 < self.cfg.waypoint_radius_m {
                self.waypoint += 1;
                if self.waypoint == n && self.cfg.route_loop {
                    self.waypoint = 0;
                }
            }
            let wp = self.cfg.route[self.waypoint.min(n - 1)];
            if self.waypoint < n {
                course_plan = to(&wp).1;
                on_route = Some(self.waypoint);
            } else {
                // Past the last waypoint: keep its inbound course.
                let prev = self.cfg.route[n.saturating_sub(2)];
                let (_, c) = if n >= 2 {
                    let dn = (wp.lat_deg - prev.lat_deg).to_radians();
                    let de = (wp.lon_deg - prev.lon_deg).to_radians() * wp.lat_deg.to_radians().cos();
                    (0.0, de.atan2(dn))
                } else {
                    (0.0, course_target)
                };
                course_plan = c;
            }
            if let Some(offset) = self.baro_minus_gps_m {
                altitude_plan = wp.alt_m + offset;
            }
        }
        let course_cmd = guidance.course_rad.unwrap_or(course_plan);
        let altitude_cmd = guidance.altitude_m.unwrap_or(altitude_plan);
        let airspeed_cmd = guidance.airspeed_mps.unwrap_or(targets.2);

        let cfg = &self.cfg;
        let gyro = Vector3::from(imu.gyro_body_radps) - self.attitude.gyro_bias_radps();
        let (p, q, r) = (gyro.x, gyro.y, gyro.z);

        // Lateral: course → bank → aileron; washed-out yaw rate → rudder.
        let max_bank = cfg.max_bank_deg.to_radians();
        let bank_cmd = (cfg.course_to_bank * wrap_pi(course_cmd - course)).clamp(-max_bank, max_bank);
        let bank_err = bank_cmd - roll;
        self.int_bank = (self.int_bank + bank_err * dt_s).clamp(-0.3, 0.3);
        let aileron = self.trim.aileron + cfg.bank_kp * bank_err + cfg.bank_ki * self.int_bank - cfg.roll_rate_kd * p;
        self.yaw_washout += (r - self.yaw_washout) * (dt_s / 1.0);
        let rudder = self.trim.rudder + cfg.yaw_damper_kr * (r - self.yaw_washout);

        // Longitudinal: altitude → pitch → elevator (negative = nose up); airspeed → throttle.
        let max_pitch = cfg.max_pitch_deg.to_radians();
        let alt_err = altitude_cmd - self.alt_est_m;
        self.int_alt = (self.int_alt + alt_err * dt_s).clamp(-100.0, 100.0);
        let pitch_cmd = (cfg.altitude_kp_rad_per_m * alt_err + cfg.altitude_ki * self.int_alt
            - cfg.climb_rate_kd * self.climb_est_mps)
            .clamp(-max_pitch, max_pitch);
        let pitch_err = pitch_cmd - pitch;
        self.int_pitch = (self.int_pitch + pitch_err * dt_s).clamp(-0.5, 0.5);
        // Extra lift needed in a bank comes from the pitch loop's integrator; help it.
        let bank_comp = 0.08 * (1.0 / roll.cos().max(0.5) - 1.0);
        let elevator = self.trim.elevator
            - (cfg.pitch_kp * pitch_err + cfg.pitch_ki * self.int_pitch - cfg.pitch_rate_kd * q)
            - bank_comp;

        let speed_err = airspeed_cmd - airspeed;
        self.int_speed = (self.int_speed + speed_err * dt_s).clamp(-10.0, 10.0);
        let throttle = self.trim.throttle + cfg.airspeed_kp * speed_err + cfg.airspeed_ki * self.int_speed;

        self.status = AutopilotStatus {
            engaged: true,
            avoiding: guidance.course_rad.is_some() || guidance.altitude_m.is_some() || guidance.airspeed_mps.is_some(),
            waypoint: on_route,
            roll_rad: roll,
            pitch_rad: pitch,
            yaw_rad: yaw,
            course_rad: course,
            altitude_m: self.alt_est_m,
            climb_rate_mps: self.climb_est_mps,
            airspeed_mps: airspeed,
            target_course_rad: course_cmd,
            target_altitude_m: altitude_cmd,
            target_airspeed_mps: airspeed_cmd,
            bank_cmd_rad: bank_cmd,
            pitch_cmd_rad: pitch_cmd,
        };
        ActuatorCommand { aileron, elevator, rudder, throttle }.clamped()
    }
}
