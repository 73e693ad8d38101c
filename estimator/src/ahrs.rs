//! A Mahony AHRS: the attitude of a board or of the SAA computer from its own
//! IMU, magnetometer and airspeed, with gyro-bias estimation.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Mahony-style attitude filter on the unit quaternion `ned_from_body`.
#[derive(Debug, Clone)]
pub struct AttitudeFilter {
    ned_from_body: UnitQuaternion<f64>,
    gyro_bias_radps: Vector3<f64>,
    initialised: bool,
    /// Reference magnetic field direction in NED (unit vector).
    mag_ref_ned: Vector3<f64>,
    kp_accel: f64,
    kp_mag: f64,
    ki: f64,
}

impl AttitudeFilter {
    /// `mag_field_ned` is the local earth field the board is configured with
    /// (any scale; only its direction is used).
    pub fn new(mag_field_ned: Vector3<f64>) -> Self {
        let mag_ref_ned = mag_field_ned.try_normalize(1e-12).unwrap_or_else(Vector3::x);
        Self {
            ned_from_body: UnitQuaternion::identity(),
            gyro_bias_radps: Vector3::zeros(),
            initialised: false,
            mag_ref_ned,
            kp_accel: 1.0,
            kp_mag: 0.5,
            // Gyro-bias time constant ~10 s: short enough to settle within an encounter.
            ki: 0.1,
        }
    }

    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    pub fn ned_from_body(&self) -> UnitQuaternion<f64> {
        self.ned_from_body
    }

    pub fn gyro_bias_radps(&self) -> Vector3<f64> {
        self.gyro_bias_radps
    }

    /// (roll, pitch, yaw) in radians.
    pub fn euler_rad(&self) -> (f64, f64, f64) {
        self.ned_from_body.euler_angles()
    }

    /// Levels from the accelerometer, heads from the magnetometer.
    pub fn initialise(&mut self, accel_body_mps2: Vector3<f64>, mag_body: Vector3<f64>) {
        // At rest the specific force points up, so its negative is "down" in body axes.
        let down_body = -accel_body_mps2;
        let roll = down_body.y.atan2(down_body.z);
        let pitch = (-down_body.x).atan2(down_body.y.hypot(down_body.z));
        let tilt = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
        // Heading: the level-frame field against the reference's horizontal direction.
        let m_level = tilt * mag_body;
        let yaw = self.mag_ref_ned.y.atan2(self.mag_ref_ned.x) - m_level.y.atan2(m_level.x);
        self.ned_from_body = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
        self.initialised = true;
    }

    /// One filter step with a gyro/accel sample, the latest magnetometer
    /// reading (if any) and the airspeed for the centripetal correction.
    pub fn update(
        &mut self,
        dt_s: f64,
        gyro_body_radps: Vector3<f64>,
        accel_body_mps2: Vector3<f64>,
        mag_body: Option<Vector3<f64>>,
        airspeed_mps: f64,
    ) {
        let omega = gyro_body_radps - self.gyro_bias_radps;
        let body_from_ned: Matrix3<f64> = self.ned_from_body.inverse().to_rotation_matrix().into_inner();
        let mut error = Vector3::zeros();

        // Specific force minus the centripetal acceleration ω × v (v ≈ airspeed along x)
        // leaves −g, which points "up" in body axes.
        let v_body = Vector3::new(airspeed_mps.max(0.0), 0.0, 0.0);
        let f = accel_body_mps2 - omega.cross(&v_body);
        let norm = f.norm();
        if norm > 4.0 && norm < 16.0 {
            let measured_up = f / norm;
            let predicted_up = body_from_ned * Vector3::new(0.0, 0.0, -1.0);
            error += self.kp_accel * measured_up.cross(&predicted_up);
        }
        if let Some(m) = mag_body
            && let Some(m) = m.try_normalize(1e-9)
        {
            // Heading only: compare horizontal projections in NED, mapped back to body.
            let m_ned = self.ned_from_body * m;
            let measured_h = Vector3::new(m_ned.x, m_ned.y, 0.0);
            let reference_h = Vector3::new(self.mag_ref_ned.x, self.mag_ref_ned.y, 0.0);
            if let (Some(mh), Some(rh)) = (measured_h.try_normalize(1e-9), reference_h.try_normalize(1e-9)) {
                let yaw_error_ned = Vector3::new(0.0, 0.0, mh.cross(&rh).z);
                error += self.kp_mag * (body_from_ned * yaw_error_ned);
            }
        }
        self.gyro_bias_radps -= self.ki * error * dt_s;
        let corrected = omega + error;
        self.ned_from_body *= UnitQuaternion::from_scaled_axis(corrected * dt_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FIELD_NED: [f64; 3] = [21.0, 1.5, 43.0];

    fn sense(att: UnitQuaternion<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let body_from_ned = att.inverse();
        let accel = body_from_ned * Vector3::new(0.0, 0.0, -9.81);
        let mag = body_from_ned * Vector3::from(FIELD_NED);
        (accel, mag)
    }

    #[test]
    fn initialises_from_accel_and_mag() {
        let truth = UnitQuaternion::from_euler_angles(0.2, -0.1, 2.5);
        let (accel, mag) = sense(truth);
        let mut f = AttitudeFilter::new(Vector3::from(FIELD_NED));
        f.initialise(accel, mag);
        assert!(f.ned_from_body().angle_to(&truth) < 1e-9);
    }

    #[test]
    fn converges_and_learns_gyro_bias() {
        let truth = UnitQuaternion::from_euler_angles(0.05, 0.02, 1.0);
        let (accel, mag) = sense(truth);
        let mut f = AttitudeFilter::new(Vector3::from(FIELD_NED));
        f.initialise(accel, mag);
        let bias = Vector3::new(0.01, -0.02, 0.015);
        for _ in 0..(120 * 600) {
            f.update(1.0 / 120.0, bias, accel, Some(mag), 0.0);
        }
        assert!(f.ned_from_body().angle_to(&truth) < 0.2_f64.to_radians());
        assert!((f.gyro_bias_radps() - bias).norm() < 1e-3, "{:?}", f.gyro_bias_radps());
    }
}
