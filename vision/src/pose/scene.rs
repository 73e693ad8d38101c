//! Synthetic two-view scenes for tests and benchmarks: ground points seen by
//! a forward camera before and after a small attitude change and a short
//! flight, optionally with Gaussian pixel noise.

use super::Correspondence;
use super::attitude::camera_from_body;
use super::rng::SplitMix64;
use crate::measure::PinholeCamera;
use nalgebra::{Rotation3, Vector3};

/// The 752×480 camera of thesis 5.2.1 (62.77° × 42.74°).
pub const CAM_752: PinholeCamera =
    PinholeCamera { width: 752, height: 480, fx: 616.3, fy: 613.4, cx: 376.0, cy: 240.0 };

/// What to generate.
#[derive(Debug, Clone, Copy)]
pub struct SceneSpec {
    pub points: usize,
    /// Attitude change roll, pitch, yaw, rad.
    pub d_euler_rad: [f64; 3],
    /// Flight along the body x axis between the frames, m.
    pub forward_m: f64,
    /// σ of the noise added to every pixel coordinate.
    pub noise_px: f64,
    pub seed: u64,
}

/// Correspondences and the true camera rotation (`x2 = R·x1 + t`). Points
/// lie 250–800 m ahead, −400…400 m across, 23 m tall, the camera 100 m up.
pub fn forward_flight(spec: &SceneSpec) -> (PinholeCamera, Vec<Correspondence>, Rotation3<f64>) {
    let cam = CAM_752;
    let c = camera_from_body();
    let be1 = Rotation3::from_euler_angles(0.05, -0.08, 0.3).inverse();
    let d = spec.d_euler_rad;
    let be2 = Rotation3::from_euler_angles(0.05 + d[0], -0.08 + d[1], 0.3 + d[2]).inverse();
    let eb1 = Vector3::new(0.0, 0.0, -100.0);
    let eb2 = eb1 + be1.inverse() * Vector3::new(spec.forward_m, 0.0, 0.0);
    let mut uniform = SplitMix64::new(spec.seed);
    let mut noise = SplitMix64::new(spec.seed ^ 0x05EE_D0F0_015E);
    let mut gauss = || {
        // Box–Muller.
        let (u1, u2) = (noise.next_f64().max(1e-300), noise.next_f64());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let mut out = Vec::new();
    let mut tries = 0;
    while out.len() < spec.points && tries < spec.points * 1000 {
        tries += 1;
        let (a, b, h) = (uniform.next_f64(), uniform.next_f64(), uniform.next_f64());
        let p = Vector3::new(250.0 + 550.0 * a, -400.0 + 800.0 * b, -23.0 + 30.0 * h);
        let (x1, x2) = (c * be1 * (p - eb1), c * be2 * (p - eb2));
        let (Some(q1), Some(q2)) = (cam.project(&x1), cam.project(&x2)) else { continue };
        let inside = |q: [f64; 2]| (0.0..752.0).contains(&q[0]) && (0.0..480.0).contains(&q[1]);
        if inside(q1) && inside(q2) {
            let s = spec.noise_px;
            let n = [gauss() * s, gauss() * s, gauss() * s, gauss() * s];
            out.push(Correspondence {
                first_px: [q1[0] + n[0], q1[1] + n[1]],
                second_px: [q2[0] + n[2], q2[1] + n[3]],
            });
        }
    }
    (cam, out, c * be2 * be1.inverse() * c.inverse())
}
