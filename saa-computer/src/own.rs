//! The SAA computer's own state from its own sensors (the raw IMU,
//! magnetometer, barometer, pitot and GPS samples): a Mahony AHRS until a GPS
//! fix aligns the GPS/IMU/camera attitude EKF of thesis 7.3, then the EKF.

use estimator::ahrs::AttitudeFilter;
use nalgebra::{Matrix3, Vector3};
use saa_types::atmosphere::{calibrated_airspeed_mps, pressure_altitude_m};
use saa_types::{BaroSample, ImuSample, MagSample, PitotSample};

/// The SAA computer's own-state estimate from the raw sensors: the
/// GPS/IMU/camera attitude EKF (thesis 7.3) once a GPS fix has aligned it; a
/// Mahony AHRS (IMU, magnetometer, airspeed) before that.
#[derive(Debug)]
pub struct OwnEstimator {
    attitude: AttitudeFilter,
    nav_cfg: Option<estimator::nav::NavConfig>,
    pub nav: Option<estimator::nav::NavEkf>,
    last_imu_t_s: Option<f64>,
    last_accel: Option<Vector3<f64>>,
    last_mag: Option<Vector3<f64>>,
    last_mag_for_nav: Option<Vector3<f64>>,
    airspeed_mps: f64,
    pub baro_alt_m: Option<f64>,
    /// The latest GPS velocity, NED.
    pub gps_vel_ned_mps: Option<Vector3<f64>>,
    /// The EKF's attitude at the last capture whose increment arrived.
    last_capture_ned_from_body: Option<Matrix3<f64>>,
}

impl OwnEstimator {
    /// `nav`: the attitude EKF's configuration (`None`: the AHRS only).
    pub fn new(mag_field_ned_ut: [f64; 3], nav: Option<estimator::nav::NavConfig>) -> Self {
        Self {
            attitude: AttitudeFilter::new(Vector3::from(mag_field_ned_ut)),
            nav_cfg: nav.map(|c| estimator::nav::NavConfig { mag_field_ned_ut, ..c }),
            nav: None,
            last_imu_t_s: None,
            last_accel: None,
            last_mag: None,
            last_mag_for_nav: None,
            airspeed_mps: 0.0,
            baro_alt_m: None,
            gps_vel_ned_mps: None,
            last_capture_ned_from_body: None,
        }
    }

    pub fn imu(&mut self, s: &ImuSample) {
        let (g, a) = (Vector3::from(s.gyro_body_radps), Vector3::from(s.accel_body_mps2));
        if !self.attitude.is_initialised() {
            if let Some(m) = self.last_mag {
                self.attitude.initialise(a, m);
            }
        } else if let Some(t0) = self.last_imu_t_s {
            self.attitude.update(s.t_s - t0, g, a, self.last_mag.take(), self.airspeed_mps);
        }
        if let Some(nav) = &mut self.nav {
            nav.propagate(s.t_s, &g, &a);
            if let Some(m) = self.last_mag_for_nav.take() {
                nav.mag(&m);
            }
        }
        self.last_imu_t_s = Some(s.t_s);
        self.last_accel = Some(a);
    }

    pub fn mag(&mut self, s: &MagSample) {
        self.last_mag = Some(Vector3::from(s.field_body_ut));
        self.last_mag_for_nav = self.last_mag;
    }

    pub fn gps(&mut self, fix: &saa_types::GpsFix) {
        if matches!(fix.fix, saa_types::GpsFixType::NoFix) {
            return;
        }
        self.gps_vel_ned_mps = Some(Vector3::from(fix.vel_ned_mps));
        let input = estimator::nav::GpsInput {
            t_valid_s: fix.t_valid_s,
            lat_rad: fix.lat_deg.to_radians(),
            lon_rad: fix.lon_deg.to_radians(),
            alt_m: fix.alt_m,
            vel_ned_mps: Vector3::from(fix.vel_ned_mps),
        };
        match (&mut self.nav, &self.nav_cfg, self.last_accel, self.last_imu_t_s) {
            (Some(nav), ..) => nav.gps(&input),
            (None, Some(cfg), Some(a), Some(t)) => {
                self.nav = Some(estimator::nav::NavEkf::align(cfg.clone(), t, &a, self.last_mag.as_ref(), &input));
            }
            _ => {}
        }
    }

    /// A camera frame of the rotation camera: its increment (if any) for the EKF.
    pub fn camera_rotation(&mut self, delta_body: Option<&Matrix3<f64>>) {
        if let Some(nav) = &mut self.nav {
            nav.camera_frame(delta_body);
        }
    }

    pub fn pitot(&mut self, s: &PitotSample) {
        self.airspeed_mps = calibrated_airspeed_mps(s.differential_pa);
    }

    pub fn baro(&mut self, s: &BaroSample) {
        self.baro_alt_m = Some(pressure_altitude_m(s.static_pa));
    }

    /// NED ← body: the EKF's once aligned, else the AHRS's once initialised.
    pub fn ned_from_body(&self) -> Option<Matrix3<f64>> {
        if let Some(nav) = &self.nav {
            return Some(nav.ned_from_body());
        }
        self.attitude.is_initialised().then(|| self.attitude.ned_from_body().to_rotation_matrix().into_inner())
    }

    /// σ of the attitude's tilt (roll/pitch), rad: the EKF's; 2° for the AHRS.
    pub fn tilt_sigma_rad(&self) -> f64 {
        self.nav.as_ref().map_or(2f64.to_radians(), |n| {
            let s = n.estimate().attitude_sigma_deg;
            (s[0].hypot(s[1]) / std::f64::consts::SQRT_2).to_radians()
        })
    }

    /// σ of the attitude's heading, rad: the EKF's; 5° for the AHRS (its
    /// magnetometer heading, uncalibrated). Heading errors turn every line of
    /// sight alike: the intruder filters carry them as a bias.
    pub fn heading_sigma_rad(&self) -> f64 {
        self.nav.as_ref().map_or(5f64.to_radians(), |n| n.estimate().attitude_sigma_deg[2].to_radians())
    }

    /// What the vision uses of the estimate at a frame's capture.
    pub fn snapshot(&self, ground_alt_m: f64) -> OwnSnapshot {
        OwnSnapshot { ned_from_body: self.ned_from_body(), height_agl_m: self.baro_alt_m.map(|a| a - ground_alt_m) }
    }

    /// The own motion the estimation and avoidance work with, once known.
    pub fn motion(&self) -> Option<OwnMotion> {
        Some(OwnMotion {
            velocity_ned_mps: self.velocity_ned_mps()?,
            altitude_m: self.baro_alt_m?,
            tilt_sigma_rad: self.tilt_sigma_rad(),
            heading_sigma_rad: self.heading_sigma_rad(),
        })
    }

    /// A rotation increment between two captures, arriving a latency after
    /// the second: Δ relates the attitudes at the captures (`captured`: the
    /// EKF's at this one), while the EKF's reference is its attitude when the
    /// previous increment arrived. Δ is carried over onto that interval with
    /// the EKF's own (gyro-propagated) rotation over the latency at both
    /// ends: Δ' = (C_nowᵀ C_k) Δ (C_k-1ᵀ C_ref), with Δ ≈ C_kᵀ C_k-1.
    pub fn camera_rotation_late(&mut self, delta_body: Option<&Matrix3<f64>>, captured: Option<Matrix3<f64>>) {
        let prev_captured = std::mem::replace(&mut self.last_capture_ned_from_body, captured);
        let Some(nav) = &mut self.nav else { return };
        let shifted = match (delta_body, prev_captured, captured, nav.camera_reference()) {
            (Some(d), Some(c_prev), Some(c_k), Some(c_ref)) => {
                Some(nav.ned_from_body().transpose() * c_k * d * c_prev.transpose() * c_ref)
            }
            _ => None,
        };
        nav.camera_frame(shifted.as_ref());
    }

    /// The own velocity, NED: the EKF's, else the latest GPS fix's.
    pub fn velocity_ned_mps(&self) -> Option<Vector3<f64>> {
        self.nav.as_ref().map(|n| n.velocity_ned_mps()).or(self.gps_vel_ned_mps)
    }
}

/// What the vision uses of the SAA computer's own estimate, taken when a
/// frame is captured.
#[derive(Debug, Clone, Copy, Default)]
pub struct OwnSnapshot {
    pub ned_from_body: Option<Matrix3<f64>>,
    pub height_agl_m: Option<f64>,
}

impl OwnSnapshot {
    pub fn camera(&self, body_from_cam: &Matrix3<f64>) -> Option<vision::OwnEstimate> {
        match (self.ned_from_body, self.height_agl_m) {
            (Some(r), Some(h)) => Some(vision::OwnEstimate { ned_from_cam: r * *body_from_cam, height_agl_m: h }),
            _ => None,
        }
    }
}

/// The own state the SAA computer works with.
#[derive(Debug, Clone, Copy)]
pub struct OwnMotion {
    pub velocity_ned_mps: Vector3<f64>,
    pub altitude_m: f64,
    /// σ of the attitude estimate's tilt and heading, rad.
    pub tilt_sigma_rad: f64,
    pub heading_sigma_rad: f64,
}
