//! From the camera's rotation to the aircraft's attitude change (thesis
//! 5.1.9). With `C` the body→camera rotation (eq 5.17 for the forward camera)
//! and BE the earth→body DCM, a camera rotation `x2 = R·x1` between frames
//! means `R·C = C·Δ` with `BE' = Δ·BE`, hence `Δ = Cᵀ·R·C`.
//!
//! Eq 5.16 prints `Δ = CB·Rᵀ·CB`; for the permutation of eq 5.17 `CB·CB ≠ I`
//! (it is a 3-cycle), and the test below shows `Cᵀ·R·C` is the one that
//! reproduces the true attitude change.

use nalgebra::{Matrix3, Rotation3};

/// Eq 5.17: body (x forward, y right, z down) to camera (x right, y down,
/// z forward) for a camera looking along the body's x axis.
pub fn camera_from_body() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0))
}

/// The attitude change Δ (as a DCM: `BE' = Δ·BE`) from the camera rotation,
/// for a camera mounted with `cam_from_body` (`x_cam = C·x_body`).
pub fn attitude_change_body(rotation_cam: &Rotation3<f64>, cam_from_body: &Rotation3<f64>) -> Rotation3<f64> {
    cam_from_body.inverse() * rotation_cam * cam_from_body
}

/// Roll, pitch, yaw (3-2-1) of a DCM `C = R₁(φ)·R₂(θ)·R₃(ψ)` (earth→body
/// style, the transpose of the active rotation nalgebra's Euler angles describe).
pub fn euler_321_rad(dcm: &Rotation3<f64>) -> [f64; 3] {
    let (roll, pitch, yaw) = dcm.inverse().euler_angles();
    [roll, pitch, yaw]
}

/// An angle wrapped to [−π, π), rad (for differences of Euler angles).
pub fn wrap_angle_rad(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI
}

/// Earth→body DCM from roll, pitch, yaw.
pub fn dcm_from_euler_rad(euler: [f64; 3]) -> Rotation3<f64> {
    Rotation3::from_euler_angles(euler[0], euler[1], euler[2]).inverse()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn attitude_change_from_the_camera_rotation_matches_the_truth() {
        let be1 = dcm_from_euler_rad([0.1, 0.05, 1.2]);
        let be2 = dcm_from_euler_rad([0.13, 0.04, 1.23]);
        let c = camera_from_body();
        // A world direction seen by the forward camera at both attitudes.
        let d = Vector3::new(0.3, -0.2, 0.9);
        let x1 = c * be1 * d;
        let x2 = c * be2 * d;
        let r_cam = c * be2 * be1.inverse() * c.inverse();
        assert!((r_cam * x1 - x2).norm() < 1e-15);
        let delta = attitude_change_body(&r_cam, &c);
        let truth = be2 * be1.inverse();
        assert!((delta.matrix() - truth.matrix()).norm() < 1e-14);
        // The printed eq 5.16 does not (a 3-cycle is not its own transpose).
        let printed = c.matrix() * r_cam.matrix().transpose() * c.matrix();
        assert!((printed - truth.matrix()).norm() > 0.1);
        let e = euler_321_rad(&be1);
        assert!((e[0] - 0.1).abs() < 1e-14 && (e[1] - 0.05).abs() < 1e-14 && (e[2] - 1.2).abs() < 1e-14);
    }
}
