//! Intruders: point masses with double-integrator dynamics (thesis 3.3, 3.4)
//! driven by a scheduled acceleration profile, with an attitude aligned with
//! the velocity (for the renderer) and a wingspan (for the subtended angle).

use crate::scenario::ManeuverConfig;
use nalgebra::Vector3;
use saa_types::G0_MPS2;
use serde::Serialize;

#[derive(Debug, Clone)]
pub struct Intruder {
    pub name: String,
    pub wingspan_m: f64,
    pub length_m: f64,
    pos_ned_m: Vector3<f64>,
    vel_ned_mps: Vector3<f64>,
    maneuvers: Vec<ManeuverConfig>,
    turn_rate_radps: f64,
}

/// The true state of one intruder.
#[derive(Debug, Clone, Serialize)]
pub struct IntruderTruth {
    pub name: String,
    pub pos_ned_m: [f64; 3],
    pub vel_ned_mps: [f64; 3],
    /// Roll (coordinated-turn bank), pitch (flight-path angle), yaw (track), rad.
    pub euler_rad: [f64; 3],
    pub wingspan_m: f64,
}

impl IntruderTruth {
    /// Where the renderer (and measurement fidelity's projection) places it.
    pub fn render_pose(&self) -> render::IntruderPose {
        render::IntruderPose {
            name: self.name.clone(),
            position_ned_m: nalgebra::Vector3::from(self.pos_ned_m),
            euler_rad: self.euler_rad,
            wingspan_m: self.wingspan_m,
        }
    }
}

impl Intruder {
    pub fn new(
        name: String,
        wingspan_m: f64,
        length_m: f64,
        pos: Vector3<f64>,
        vel: Vector3<f64>,
        maneuvers: Vec<ManeuverConfig>,
    ) -> Self {
        Self { name, wingspan_m, length_m, pos_ned_m: pos, vel_ned_mps: vel, maneuvers, turn_rate_radps: 0.0 }
    }

    pub fn pos_ned_m(&self) -> Vector3<f64> {
        self.pos_ned_m
    }

    pub fn vel_ned_mps(&self) -> Vector3<f64> {
        self.vel_ned_mps
    }

    /// Advances from `t_s` to `t_s + dt_s`. Accelerations are held over the
    /// step (evaluated at its middle) and integrated exactly; a turn rotates the
    /// horizontal velocity exactly.
    pub fn step(&mut self, t_s: f64, dt_s: f64) {
        let mid = t_s + 0.5 * dt_s;
        let mut accel = Vector3::zeros();
        let mut turn = 0.0;
        let horizontal = Vector3::new(self.vel_ned_mps.x, self.vel_ned_mps.y, 0.0);
        let along = horizontal.try_normalize(1e-9).unwrap_or_else(Vector3::zeros);
        for m in &self.maneuvers {
            if mid < m.start_s || mid >= m.start_s + m.duration_s {
                continue;
            }
            if let Some(a) = m.accel_ned_mps2 {
                accel += Vector3::from(a);
            }
            if let Some(a) = m.vertical_accel_mps2 {
                accel.z -= a;
            }
            if let Some(a) = m.along_track_accel_mps2 {
                accel += along * a;
            }
            if let Some(w) = m.turn_rate_dps {
                turn += w.to_radians();
            }
        }
        self.turn_rate_radps = turn;

        // Horizontal displacement under rotation at rate `turn`: ∫ R(ωτ) dτ · v0.
        let (vx, vy) = (self.vel_ned_mps.x, self.vel_ned_mps.y);
        let angle = turn * dt_s;
        let (dx, dy, vx1, vy1) = if turn.abs() < 1e-12 {
            (vx * dt_s, vy * dt_s, vx, vy)
        } else {
            let (s, c) = angle.sin_cos();
            let (a, b) = (s / turn, (1.0 - c) / turn);
            (a * vx - b * vy, b * vx + a * vy, c * vx - s * vy, s * vx + c * vy)
        };
        self.pos_ned_m += Vector3::new(dx, dy, self.vel_ned_mps.z * dt_s) + 0.5 * accel * dt_s * dt_s;
        self.vel_ned_mps = Vector3::new(vx1, vy1, self.vel_ned_mps.z) + accel * dt_s;
    }

    pub fn truth(&self) -> IntruderTruth {
        let v = self.vel_ned_mps;
        let vh = v.x.hypot(v.y);
        let yaw = v.y.atan2(v.x);
        let pitch = (-v.z).atan2(vh);
        let roll = (self.turn_rate_radps * vh / G0_MPS2).atan();
        IntruderTruth {
            name: self.name.clone(),
            pos_ned_m: self.pos_ned_m.into(),
            vel_ned_mps: v.into(),
            euler_rad: [roll, pitch, yaw],
            wingspan_m: self.wingspan_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn maneuver(start_s: f64, duration_s: f64) -> ManeuverConfig {
        ManeuverConfig::segment(start_s, duration_s)
    }

    #[test]
    fn constant_velocity_is_exact() {
        let mut i = Intruder::new(
            "a".into(),
            11.0,
            8.0,
            Vector3::new(1000.0, 0.0, -500.0),
            Vector3::new(-60.0, 5.0, 0.0),
            vec![],
        );
        for k in 0..1200 {
            i.step(k as f64 / 120.0, 1.0 / 120.0);
        }
        assert!((i.pos_ned_m() - Vector3::new(400.0, 50.0, -500.0)).norm() < 1e-9);
    }

    #[test]
    fn a_turn_keeps_speed_and_closes_a_circle() {
        let mut m = maneuver(0.0, 1000.0);
        m.turn_rate_dps = Some(3.0); // 120 s per circle
        let mut i = Intruder::new("a".into(), 11.0, 8.0, Vector3::zeros(), Vector3::new(50.0, 0.0, 0.0), vec![m]);
        for k in 0..(120 * 30) {
            i.step(k as f64 / 120.0, 1.0 / 120.0);
        }
        // A quarter circle to the right: heading east, displaced by the turn radius.
        let r = 50.0 / 3f64.to_radians();
        assert!((i.vel_ned_mps() - Vector3::new(0.0, 50.0, 0.0)).norm() < 1e-6);
        assert!((i.pos_ned_m() - Vector3::new(r, r, 0.0)).norm() < 1e-6, "{:?}", i.pos_ned_m());
        assert!(i.truth().euler_rad[0] > 0.2, "banked right");
    }

    #[test]
    fn climb_and_acceleration_segments_integrate_exactly() {
        let mut up = maneuver(1.0, 2.0);
        up.vertical_accel_mps2 = Some(1.0);
        let mut i = Intruder::new("a".into(), 11.0, 8.0, Vector3::zeros(), Vector3::new(10.0, 0.0, 0.0), vec![up]);
        for k in 0..(120 * 4) {
            i.step(k as f64 / 120.0, 1.0 / 120.0);
        }
        // 2 s at 1 m/s² up: +2 m/s climb; height 0.5·1·2² + 2·1 = 4 m.
        assert!((i.vel_ned_mps().z + 2.0).abs() < 1e-9);
        assert!((i.pos_ned_m().z + 4.0).abs() < 1e-9, "{}", i.pos_ned_m().z);
        assert!(i.truth().euler_rad[1] > 0.0, "nose up while climbing");
    }
}
