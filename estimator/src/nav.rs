//! The coupled GPS/IMU/camera attitude estimator (thesis 7.3, eq 7.1–7.4).
//!
//! An error-state EKF: the nominal attitude (NED ← body quaternion),
//! velocity (NED), LLA position and gyro and accelerometer biases are
//! propagated with the IMU; the error state is δθ (attitude error, NED, with
//! C_true = (I + [δθ×]) C_est), δv, δp (NED, m), δb_g, δb_a — and δθ of the
//! attitude at the previous camera frame (a stochastic clone, see below).
//!
//! Aiding, each used when its data arrive (the thesis's three modes: GPS only,
//! camera only, both):
//! - GPS position and velocity (5 Hz), compared with the state at the fix's
//!   epoch (the receiver's latency is compensated from a short history);
//! - the camera rotation increment Δ of Vision II between two frames, with
//!   BE' = Δ·BE^camera (eq 7.1) against BE' = (I + [δE]×)·BE^GPS/IMU (eq 7.2):
//!   [δE]×' = Δ·BE^camera·(BE^GPS/IMU)ᵀ − I (eq 7.3), made skew-symmetric by
//!   eq 7.4; its vector is the measurement. BE^camera is the filter's own
//!   attitude at the first of the two frames, so the measurement is of the
//!   error *difference* between the two frames: z = C_bn (δθ_prev − δθ_now).
//!   The previous frame's error is kept as a cloned state so the EKF weighs
//!   it correctly (treating BE^camera as exact would make the filter
//!   over-confident);
//! - optionally the magnetometer's heading (the real platform has one), with
//!   its own slowly varying error (hard iron, declination) as a state, so the
//!   GPS can correct the heading in turns instead of fighting a biased compass.

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

pub const NAV_DIM: usize = 19;
pub type NavCovariance = SMatrix<f64, NAV_DIM, NAV_DIM>;
type NavVector = SVector<f64, NAV_DIM>;

const OMEGA_EARTH_RADPS: f64 = 7.292_115e-5;
const WGS84_A_M: f64 = 6_378_137.0;
const WGS84_E2: f64 = 6.694_379_990_14e-3;

// Error-state indices.
const TH: usize = 0;
const V: usize = 3;
const P: usize = 6;
const BG: usize = 9;
const BA: usize = 12;
const CL: usize = 15;
const MB: usize = 18;

/// `[estimator.attitude]`: noise and aiding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavConfig {
    /// White noise of one gyro / accelerometer sample (σ per sample).
    pub gyro_noise_dps: f64,
    pub accel_noise_mps2: f64,
    /// Initial σ of the biases.
    pub gyro_bias_sigma_dps: f64,
    pub accel_bias_sigma_mps2: f64,
    /// Bias random walks, per √s.
    pub gyro_bias_walk_dps: f64,
    pub accel_bias_walk_mps2: f64,
    /// Initial attitude σ (roll, pitch, yaw), deg.
    pub initial_attitude_sigma_deg: [f64; 3],
    pub use_gps: bool,
    pub gps_horizontal_sigma_m: f64,
    pub gps_vertical_sigma_m: f64,
    pub gps_velocity_sigma_mps: f64,
    pub use_camera: bool,
    /// σ of one camera rotation increment per axis, deg.
    pub camera_sigma_deg: f64,
    /// Innovation gate of a camera increment (χ², 3 dof).
    pub camera_gate_chi2: f64,
    pub use_mag: bool,
    /// White noise of one heading (applied at most `mag_rate_hz`), its bias σ and random walk per √s.
    pub mag_heading_sigma_deg: f64,
    pub mag_heading_bias_sigma_deg: f64,
    pub mag_heading_bias_walk_deg: f64,
    pub mag_rate_hz: f64,
    /// The local magnetic field, NED, µT (only its direction is used).
    pub mag_field_ned_ut: [f64; 3],
}

impl Default for NavConfig {
    fn default() -> Self {
        Self {
            gyro_noise_dps: 0.05,
            accel_noise_mps2: 0.03,
            gyro_bias_sigma_dps: 0.3,
            accel_bias_sigma_mps2: 0.08,
            gyro_bias_walk_dps: 0.0005,
            accel_bias_walk_mps2: 0.0005,
            initial_attitude_sigma_deg: [2.0, 2.0, 10.0],
            use_gps: true,
            gps_horizontal_sigma_m: 2.0,
            gps_vertical_sigma_m: 4.0,
            gps_velocity_sigma_mps: 0.15,
            use_camera: true,
            camera_sigma_deg: 0.05,
            camera_gate_chi2: 16.27,
            use_mag: true,
            mag_heading_sigma_deg: 1.0,
            mag_heading_bias_sigma_deg: 3.0,
            mag_heading_bias_walk_deg: 0.05,
            mag_rate_hz: 5.0,
            mag_field_ned_ut: [20.6, 1.6, 43.4],
        }
    }
}

/// Which aiding corrected the filter within the last second (thesis 7.3 modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NavMode {
    Inertial,
    GpsOnly,
    CameraOnly,
    GpsAndCamera,
}

/// A GPS fix as the filter takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsInput {
    pub t_valid_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub alt_m: f64,
    pub vel_ned_mps: Vector3<f64>,
}

/// The estimate, for telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NavEstimate {
    pub t_s: f64,
    pub euler_rad: [f64; 3],
    pub vel_ned_mps: [f64; 3],
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
    pub gyro_bias_radps: [f64; 3],
    pub accel_bias_mps2: [f64; 3],
    /// 1σ of roll, pitch, yaw errors, deg.
    pub attitude_sigma_deg: [f64; 3],
    pub mode: NavMode,
}

/// Meridian and prime-vertical radii of curvature at a latitude.
fn radii_m(lat_rad: f64) -> (f64, f64) {
    let s2 = lat_rad.sin().powi(2);
    let d = 1.0 - WGS84_E2 * s2;
    (WGS84_A_M * (1.0 - WGS84_E2) / d.powf(1.5), WGS84_A_M / d.sqrt())
}

/// Normal gravity (Somigliana) with the free-air gradient, m/s².
fn gravity_mps2(lat_rad: f64, h_m: f64) -> f64 {
    let s2 = lat_rad.sin().powi(2);
    9.780_325_335_9 * (1.0 + 0.001_931_852_652_41 * s2) / (1.0 - WGS84_E2 * s2).sqrt() - 3.086e-6 * h_m
}

pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The vector of the skew-symmetric part of `m` (eq 7.4).
pub fn vex_of_skew_part(m: &Matrix3<f64>) -> Vector3<f64> {
    let s = (m - m.transpose()) * 0.5;
    Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)])
}

/// The camera measurement of eq 7.1–7.4: Δ · BE^camera · (BE^GPS/IMU)ᵀ − I,
/// skew part, as a vector (body frame). `ned_from_body_*` are C_nb = BEᵀ.
pub fn camera_residual(
    delta_body: &Matrix3<f64>,
    ned_from_body_prev: &Matrix3<f64>,
    ned_from_body_now: &Matrix3<f64>,
) -> Vector3<f64> {
    let m = delta_body * ned_from_body_prev.transpose() * ned_from_body_now - Matrix3::identity();
    vex_of_skew_part(&m)
}

#[derive(Debug, Clone, Copy)]
struct HistoryEntry {
    t_s: f64,
    lat_rad: f64,
    lon_rad: f64,
    alt_m: f64,
    vel: Vector3<f64>,
}

/// The filter.
#[derive(Debug, Clone)]
pub struct NavEkf {
    cfg: NavConfig,
    q: UnitQuaternion<f64>,
    vel: Vector3<f64>,
    lat_rad: f64,
    lon_rad: f64,
    alt_m: f64,
    bg: Vector3<f64>,
    ba: Vector3<f64>,
    clone: Option<Matrix3<f64>>,
    /// The magnetometer's heading error, rad.
    mag_bias_rad: f64,
    last_mag_t_s: f64,
    p: NavCovariance,
    t_s: f64,
    history: VecDeque<HistoryEntry>,
    last_gps_t_s: f64,
    last_camera_t_s: f64,
    pub gps_updates: u64,
    pub camera_updates: u64,
    pub camera_rejected: u64,
    pub mag_updates: u64,
}

impl NavEkf {
    /// Aligns on the first IMU sample, magnetometer and GPS fix: roll and
    /// pitch from the specific force (as if unaccelerated), heading from the
    /// magnetometer (or the GPS course without one), velocity and position
    /// from the fix.
    pub fn align(
        cfg: NavConfig,
        t_s: f64,
        accel_body_mps2: &Vector3<f64>,
        mag_body_ut: Option<&Vector3<f64>>,
        gps: &GpsInput,
    ) -> Self {
        let f = accel_body_mps2;
        let roll = (-f.y).atan2(-f.z);
        let pitch = f.x.atan2(f.y.hypot(f.z));
        let level = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
        let yaw = match mag_body_ut {
            Some(m) => {
                let m_level = level * m;
                let r = Vector3::from(cfg.mag_field_ned_ut);
                r.y.atan2(r.x) - m_level.y.atan2(m_level.x)
            }
            None => gps.vel_ned_mps.y.atan2(gps.vel_ned_mps.x),
        };
        let q = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
        let mut p = NavCovariance::zeros();
        let att = cfg.initial_attitude_sigma_deg.map(f64::to_radians);
        // Roll/pitch/yaw σ to the NED error angles (small angles about north, east, down).
        let d = Matrix3::from_diagonal(&Vector3::new(att[0].powi(2), att[1].powi(2), 0.0));
        let heading = Rotation3::from_euler_angles(0.0, 0.0, yaw).into_inner();
        let tilt = heading * d * heading.transpose();
        p.fixed_view_mut::<3, 3>(TH, TH).copy_from(&tilt);
        p[(TH + 2, TH + 2)] = att[2].powi(2);
        for i in 0..3 {
            p[(V + i, V + i)] = cfg.gps_velocity_sigma_mps.powi(2) * 4.0;
            let s = if i < 2 { cfg.gps_horizontal_sigma_m } else { cfg.gps_vertical_sigma_m };
            p[(P + i, P + i)] = s * s;
            p[(BG + i, BG + i)] = cfg.gyro_bias_sigma_dps.to_radians().powi(2);
            p[(BA + i, BA + i)] = cfg.accel_bias_sigma_mps2.powi(2);
        }
        p[(MB, MB)] = cfg.mag_heading_bias_sigma_deg.to_radians().powi(2);
        // The initial heading came from the compass: its error is the compass's.
        if mag_body_ut.is_some() {
            p[(TH + 2, MB)] = -p[(MB, MB)];
            p[(MB, TH + 2)] = -p[(MB, MB)];
            p[(TH + 2, TH + 2)] = p[(TH + 2, TH + 2)].max(p[(MB, MB)] * 1.01);
        }
        Self {
            cfg,
            q,
            vel: gps.vel_ned_mps,
            lat_rad: gps.lat_rad,
            lon_rad: gps.lon_rad,
            alt_m: gps.alt_m,
            bg: Vector3::zeros(),
            ba: Vector3::zeros(),
            clone: None,
            mag_bias_rad: 0.0,
            last_mag_t_s: f64::NEG_INFINITY,
            p,
            t_s,
            history: VecDeque::new(),
            last_gps_t_s: f64::NEG_INFINITY,
            last_camera_t_s: f64::NEG_INFINITY,
            gps_updates: 0,
            camera_updates: 0,
            camera_rejected: 0,
            mag_updates: 0,
        }
    }

    pub fn config(&self) -> &NavConfig {
        &self.cfg
    }

    pub fn ned_from_body(&self) -> Matrix3<f64> {
        self.q.to_rotation_matrix().into_inner()
    }

    pub fn velocity_ned_mps(&self) -> Vector3<f64> {
        self.vel
    }

    pub fn euler_rad(&self) -> [f64; 3] {
        let (r, p, y) = self.q.euler_angles();
        [r, p, y]
    }

    pub fn covariance(&self) -> &NavCovariance {
        &self.p
    }

    /// The continuous-time error dynamics at the current state for specific
    /// force `f_body` (bias-corrected): ∂δẋ/∂δx.
    pub fn error_dynamics(&self, f_body: &Vector3<f64>) -> NavCovariance {
        let c = self.ned_from_body();
        let mut a = NavCovariance::zeros();
        a.fixed_view_mut::<3, 3>(TH, BG).copy_from(&(-c));
        a.fixed_view_mut::<3, 3>(V, TH).copy_from(&(-skew(&(c * f_body))));
        a.fixed_view_mut::<3, 3>(V, BA).copy_from(&(-c));
        a.fixed_view_mut::<3, 3>(P, V).copy_from(&Matrix3::identity());
        a
    }

    /// Nominal propagation over one IMU sample.
    pub fn propagate(&mut self, t_s: f64, gyro_body_radps: &Vector3<f64>, accel_body_mps2: &Vector3<f64>) {
        let dt = t_s - self.t_s;
        if !(dt > 0.0 && dt < 1.0) {
            self.t_s = t_s;
            return;
        }
        let w = gyro_body_radps - self.bg;
        let f = accel_body_mps2 - self.ba;
        let (rm, rn) = radii_m(self.lat_rad);
        let (sl, cl) = self.lat_rad.sin_cos();
        let w_ie = Vector3::new(OMEGA_EARTH_RADPS * cl, 0.0, -OMEGA_EARTH_RADPS * sl);
        let w_en = Vector3::new(
            self.vel.y / (rn + self.alt_m),
            -self.vel.x / (rm + self.alt_m),
            -self.vel.y * sl / cl.max(1e-6) / (rn + self.alt_m),
        );
        let a_dyn = self.error_dynamics(&f);
        let c = self.ned_from_body();
        let w_nb = w - c.transpose() * (w_ie + w_en);
        self.q *= UnitQuaternion::from_scaled_axis(w_nb * dt);
        let g = Vector3::new(0.0, 0.0, gravity_mps2(self.lat_rad, self.alt_m));
        let acc = c * f + g - (2.0 * w_ie + w_en).cross(&self.vel);
        let v_old = self.vel;
        self.vel += acc * dt;
        let v_mid = (v_old + self.vel) * 0.5;
        self.lat_rad += v_mid.x / (rm + self.alt_m) * dt;
        self.lon_rad += v_mid.y / ((rn + self.alt_m) * cl.max(1e-6)) * dt;
        self.alt_m -= v_mid.z * dt;
        self.t_s = t_s;

        let phi = NavCovariance::identity() + a_dyn * dt + a_dyn * a_dyn * (dt * dt / 2.0);
        let mut q = NavCovariance::zeros();
        let sg = self.cfg.gyro_noise_dps.to_radians() * dt;
        let sa = self.cfg.accel_noise_mps2 * dt;
        let wg = self.cfg.gyro_bias_walk_dps.to_radians().powi(2) * dt;
        let wa = self.cfg.accel_bias_walk_mps2.powi(2) * dt;
        for i in 0..3 {
            q[(TH + i, TH + i)] = sg * sg;
            q[(V + i, V + i)] = sa * sa;
            q[(BG + i, BG + i)] = wg;
            q[(BA + i, BA + i)] = wa;
        }
        q[(MB, MB)] = self.cfg.mag_heading_bias_walk_deg.to_radians().powi(2) * dt;
        self.p = phi * self.p * phi.transpose() + q;
        self.p = (self.p + self.p.transpose()) * 0.5;
        self.history.push_back(HistoryEntry {
            t_s,
            lat_rad: self.lat_rad,
            lon_rad: self.lon_rad,
            alt_m: self.alt_m,
            vel: self.vel,
        });
        while self.history.len() > 2 && self.history.front().is_some_and(|h| t_s - h.t_s > 2.0) {
            self.history.pop_front();
        }
    }

    /// GPS position and velocity at the fix's epoch.
    pub fn gps(&mut self, fix: &GpsInput) {
        if !self.cfg.use_gps {
            return;
        }
        let then = self
            .history
            .iter()
            .min_by(|a, b| (a.t_s - fix.t_valid_s).abs().total_cmp(&(b.t_s - fix.t_valid_s).abs()))
            .copied()
            .unwrap_or(HistoryEntry {
                t_s: self.t_s,
                lat_rad: self.lat_rad,
                lon_rad: self.lon_rad,
                alt_m: self.alt_m,
                vel: self.vel,
            });
        let (rm, rn) = radii_m(then.lat_rad);
        let dp = Vector3::new(
            (fix.lat_rad - then.lat_rad) * (rm + then.alt_m),
            (fix.lon_rad - then.lon_rad) * (rn + then.alt_m) * then.lat_rad.cos(),
            -(fix.alt_m - then.alt_m),
        );
        let dv = fix.vel_ned_mps - then.vel;
        let z = SVector::<f64, 6>::from_iterator(dp.iter().chain(dv.iter()).copied());
        let mut h = SMatrix::<f64, 6, NAV_DIM>::zeros();
        h.fixed_view_mut::<3, 3>(0, P).copy_from(&Matrix3::identity());
        h.fixed_view_mut::<3, 3>(3, V).copy_from(&Matrix3::identity());
        let (sh, sv, svel) =
            (self.cfg.gps_horizontal_sigma_m, self.cfg.gps_vertical_sigma_m, self.cfg.gps_velocity_sigma_mps);
        let r = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::<f64, 6>::from_column_slice(&[
            sh * sh,
            sh * sh,
            sv * sv,
            svel * svel,
            svel * svel,
            svel * svel,
        ]));
        if self.correct(&z, &h, &r, None) {
            self.gps_updates += 1;
            self.last_gps_t_s = self.t_s;
        }
    }

    /// The attitude cloned at the last camera frame: the reference the next
    /// increment is measured against.
    pub fn camera_reference(&self) -> Option<Matrix3<f64>> {
        self.clone
    }

    /// A camera frame: the rotation increment from the previous frame (when
    /// Vision II produced one) corrects the filter; the attitude now becomes
    /// the reference of the next increment.
    pub fn camera_frame(&mut self, delta_body: Option<&Matrix3<f64>>) {
        if let (true, Some(d), Some(prev)) = (self.cfg.use_camera, delta_body, self.clone) {
            let c = self.ned_from_body();
            let z = camera_residual(d, &prev, &c);
            let cbn = c.transpose();
            let mut h = SMatrix::<f64, 3, NAV_DIM>::zeros();
            h.fixed_view_mut::<3, 3>(0, TH).copy_from(&(-cbn));
            h.fixed_view_mut::<3, 3>(0, CL).copy_from(&cbn);
            let s = self.cfg.camera_sigma_deg.to_radians();
            let r = Matrix3::from_diagonal_element(s * s);
            if self.correct(&z, &h, &r, Some(self.cfg.camera_gate_chi2)) {
                self.camera_updates += 1;
                self.last_camera_t_s = self.t_s;
            } else {
                self.camera_rejected += 1;
            }
        }
        // Clone the attitude (and its error's covariance) for the next increment.
        self.clone = Some(self.ned_from_body());
        let rows: SMatrix<f64, 3, NAV_DIM> = self.p.fixed_rows::<3>(TH).into();
        self.p.fixed_rows_mut::<3>(CL).copy_from(&rows);
        let cols: SMatrix<f64, NAV_DIM, 3> = self.p.fixed_columns::<3>(TH).into();
        self.p.fixed_columns_mut::<3>(CL).copy_from(&cols);
        let block: Matrix3<f64> = self.p.fixed_view::<3, 3>(TH, TH).into();
        self.p.fixed_view_mut::<3, 3>(CL, CL).copy_from(&block);
    }

    /// Magnetometer heading.
    pub fn mag(&mut self, field_body_ut: &Vector3<f64>) {
        if !self.cfg.use_mag || self.t_s - self.last_mag_t_s < 1.0 / self.cfg.mag_rate_hz.max(1e-3) - 1e-9 {
            return;
        }
        self.last_mag_t_s = self.t_s;
        let m_n = self.ned_from_body() * field_body_ut;
        let r = Vector3::from(self.cfg.mag_field_ned_ut);
        if m_n.x.hypot(m_n.y) < 1e-9 || r.x.hypot(r.y) < 1e-9 {
            return;
        }
        // angle(ref) − angle(C_est·m) = δψ − (compass error); with its estimate added back: δψ − δb.
        let z =
            SVector::<f64, 1>::new(crate::intruder::wrap_pi(r.y.atan2(r.x) - m_n.y.atan2(m_n.x) + self.mag_bias_rad));
        let mut h = SMatrix::<f64, 1, NAV_DIM>::zeros();
        h[(0, TH + 2)] = 1.0;
        h[(0, MB)] = -1.0;
        let s = self.cfg.mag_heading_sigma_deg.to_radians();
        if self.correct(&z, &h, &SMatrix::<f64, 1, 1>::new(s * s), Some(10.83)) {
            self.mag_updates += 1;
        }
    }

    /// The EKF correction with error-state injection; false when gated out.
    fn correct<const M: usize>(
        &mut self,
        z: &SVector<f64, M>,
        h: &SMatrix<f64, M, NAV_DIM>,
        r: &SMatrix<f64, M, M>,
        gate: Option<f64>,
    ) -> bool {
        let s = h * self.p * h.transpose() + r;
        let Some(s_inv) = s.try_inverse() else { return false };
        let nis = (z.transpose() * s_inv * z)[0];
        if !nis.is_finite() || gate.is_some_and(|g| nis > g) {
            return false;
        }
        let k = self.p * h.transpose() * s_inv;
        let dx: NavVector = k * z;
        let a = NavCovariance::identity() - k * h;
        self.p = a * self.p * a.transpose() + k * r * k.transpose();
        self.p = (self.p + self.p.transpose()) * 0.5;
        self.inject(&dx);
        true
    }

    fn inject(&mut self, dx: &NavVector) {
        let dth = Vector3::new(dx[TH], dx[TH + 1], dx[TH + 2]);
        self.q = UnitQuaternion::from_scaled_axis(dth) * self.q;
        self.vel += Vector3::new(dx[V], dx[V + 1], dx[V + 2]);
        let (rm, rn) = radii_m(self.lat_rad);
        self.lat_rad += dx[P] / (rm + self.alt_m);
        self.lon_rad += dx[P + 1] / ((rn + self.alt_m) * self.lat_rad.cos());
        self.alt_m -= dx[P + 2];
        self.bg += Vector3::new(dx[BG], dx[BG + 1], dx[BG + 2]);
        self.ba += Vector3::new(dx[BA], dx[BA + 1], dx[BA + 2]);
        self.mag_bias_rad += dx[MB];
        if let Some(c) = &mut self.clone {
            let dc = Vector3::new(dx[CL], dx[CL + 1], dx[CL + 2]);
            *c = UnitQuaternion::from_scaled_axis(dc).to_rotation_matrix().into_inner() * *c;
        }
    }

    pub fn mode(&self) -> NavMode {
        let gps = self.t_s - self.last_gps_t_s <= 1.0;
        let cam = self.t_s - self.last_camera_t_s <= 1.0;
        match (gps, cam) {
            (true, true) => NavMode::GpsAndCamera,
            (true, false) => NavMode::GpsOnly,
            (false, true) => NavMode::CameraOnly,
            (false, false) => NavMode::Inertial,
        }
    }

    pub fn estimate(&self) -> NavEstimate {
        // Roll/pitch/yaw σ from the NED error angles: rotate into the heading frame.
        let yaw = self.euler_rad()[2];
        let hz = Rotation3::from_euler_angles(0.0, 0.0, yaw).into_inner();
        let pth: Matrix3<f64> = self.p.fixed_view::<3, 3>(TH, TH).into();
        let ph = hz.transpose() * pth * hz;
        NavEstimate {
            t_s: self.t_s,
            euler_rad: self.euler_rad(),
            vel_ned_mps: self.vel.into(),
            lat_deg: self.lat_rad.to_degrees(),
            lon_deg: self.lon_rad.to_degrees(),
            alt_m: self.alt_m,
            gyro_bias_radps: self.bg.into(),
            accel_bias_mps2: self.ba.into(),
            attitude_sigma_deg: [
                ph[(0, 0)].max(0.0).sqrt().to_degrees(),
                ph[(1, 1)].max(0.0).sqrt().to_degrees(),
                ph[(2, 2)].max(0.0).sqrt().to_degrees(),
            ],
            mode: self.mode(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn numeric_jacobian<const M: usize>(
        f: impl Fn(&Vector3<f64>) -> SVector<f64, M>,
        x: &Vector3<f64>,
    ) -> SMatrix<f64, M, 3> {
        let mut j = SMatrix::<f64, M, 3>::zeros();
        for c in 0..3 {
            let h = 1e-7;
            let (mut a, mut b) = (*x, *x);
            a[c] += h;
            b[c] -= h;
            j.set_column(c, &((f(&a) - f(&b)) / (2.0 * h)));
        }
        j
    }

    fn rot(r: f64, p: f64, y: f64) -> Matrix3<f64> {
        Rotation3::from_euler_angles(r, p, y).into_inner()
    }

    /// The camera measurement's Jacobian (−C_bn for the error now, +C_bn for the
    /// clone) against finite differences of eq 7.3–7.4.
    #[test]
    fn camera_measurement_jacobian_matches_finite_differences() {
        let prev_true = rot(0.1, 0.05, 0.8);
        let delta = rot(0.002, -0.003, 0.004);
        let now_true = prev_true * delta.transpose(); // C_nb(k) = C_nb(k−1)·Δᵀ
        let perturb = |c: &Matrix3<f64>, e: &Vector3<f64>| {
            UnitQuaternion::from_scaled_axis(*e).to_rotation_matrix().into_inner() * c
        };
        // Estimates are the truth perturbed by −δθ (δθ = true − estimate).
        let z_now = |e: &Vector3<f64>| camera_residual(&delta, &prev_true, &perturb(&now_true, &(-e)));
        let z_prev = |e: &Vector3<f64>| camera_residual(&delta, &perturb(&prev_true, &(-e)), &now_true);
        let cbn = now_true.transpose();
        let j_now = numeric_jacobian(z_now, &Vector3::zeros());
        let j_prev = numeric_jacobian(z_prev, &Vector3::zeros());
        assert!((j_now + cbn).abs().max() < 1e-6, "{j_now}\n{}", -cbn);
        assert!((j_prev - cbn).abs().max() < 1e-6, "{j_prev}\n{cbn}");
        // Exact increments and attitudes: no residual.
        assert!(z_now(&Vector3::zeros()).norm() < 1e-15);
    }

    /// The error dynamics' attitude → velocity block (−[C f ×]) and bias
    /// blocks against finite differences of the nominal equations.
    #[test]
    fn error_dynamics_match_finite_differences() {
        let c = rot(0.2, -0.1, 1.0);
        let f = Vector3::new(0.5, -0.3, -9.7);
        // v̇ = C f: perturb the attitude by δθ (C → (I+[δθ×])C).
        let vdot = |e: &Vector3<f64>| UnitQuaternion::from_scaled_axis(*e).to_rotation_matrix().into_inner() * c * f;
        let j = numeric_jacobian(vdot, &Vector3::zeros());
        assert!((j + skew(&(c * f))).abs().max() < 1e-6);
        // The true v̇ = C (f_m − b̂_a − δb_a) with δb_a = true − estimated bias.
        let vdot_b = |db: &Vector3<f64>| c * (f - db);
        let jb = numeric_jacobian(vdot_b, &Vector3::zeros());
        assert!((jb + c).abs().max() < 1e-6, "{jb}");
        // The filter's A matrix has exactly these blocks.
        let mut ekf = NavEkf::align(
            NavConfig::default(),
            0.0,
            &Vector3::new(0.0, 0.0, -9.81),
            None,
            &GpsInput {
                t_valid_s: 0.0,
                lat_rad: 0.8,
                lon_rad: 0.3,
                alt_m: 1000.0,
                vel_ned_mps: Vector3::new(30.0, 0.0, 0.0),
            },
        );
        ekf.q = UnitQuaternion::from_matrix(&c);
        let a = ekf.error_dynamics(&f);
        assert!((a.fixed_view::<3, 3>(V, TH) + skew(&(c * f))).abs().max() < 1e-9);
        assert!((a.fixed_view::<3, 3>(V, BA) + c).abs().max() < 1e-9);
        assert!((a.fixed_view::<3, 3>(TH, BG) + c).abs().max() < 1e-9);
        assert!((a.fixed_view::<3, 3>(P, V) - Matrix3::identity()).abs().max() < 1e-12);
    }

    #[test]
    fn level_alignment_reads_roll_pitch_and_heading() {
        let c = rot(0.1, 0.05, 0.7);
        let f_body = c.transpose() * Vector3::new(0.0, 0.0, -9.81);
        let field = Vector3::new(20.6, 1.6, 43.4);
        let m_body = c.transpose() * field;
        let gps = GpsInput { t_valid_s: 0.0, lat_rad: 0.8, lon_rad: 0.3, alt_m: 500.0, vel_ned_mps: Vector3::zeros() };
        let ekf = NavEkf::align(NavConfig::default(), 0.0, &f_body, Some(&m_body), &gps);
        let e = ekf.euler_rad();
        assert!((e[0] - 0.1).abs() < 1e-9 && (e[1] - 0.05).abs() < 1e-9 && (e[2] - 0.7).abs() < 1e-9, "{e:?}");
    }

    #[test]
    fn at_rest_the_filter_stays_put_and_learns_the_gyro_bias_from_gps() {
        // A stationary IMU with a gyro bias; GPS at 5 Hz.
        let lat = 0.83f64;
        let g = gravity_mps2(lat, 100.0);
        let bias = Vector3::new(0.002, -0.003, 0.001);
        let (sl, cl) = lat.sin_cos();
        let w_ie = Vector3::new(OMEGA_EARTH_RADPS * cl, 0.0, -OMEGA_EARTH_RADPS * sl);
        let gps = GpsInput { t_valid_s: 0.0, lat_rad: lat, lon_rad: 0.33, alt_m: 100.0, vel_ned_mps: Vector3::zeros() };
        let field = Vector3::new(20.6, 1.6, 43.4);
        let cfg = NavConfig { mag_field_ned_ut: field.into(), ..NavConfig::default() };
        let mut ekf = NavEkf::align(cfg, 0.0, &Vector3::new(0.0, 0.0, -g), Some(&field), &gps);
        for k in 1..=120 * 120 {
            let t = k as f64 / 120.0;
            ekf.propagate(t, &(w_ie + bias), &Vector3::new(0.0, 0.0, -g));
            if k % 24 == 0 {
                ekf.gps(&GpsInput { t_valid_s: t, ..gps });
            }
            if k % 12 == 0 {
                ekf.mag(&field);
            }
        }
        let e = ekf.estimate();
        assert!(e.euler_rad.iter().all(|a| a.abs() < 0.2f64.to_radians()), "{e:?}");
        // Roll/pitch-axis gyro biases show in the tilt; yaw's through the magnetometer.
        assert!((Vector3::from(e.gyro_bias_radps) - bias).norm() < 3e-4, "{:?}", e.gyro_bias_radps);
        assert!(ekf.gps_updates == 600);
    }
}
