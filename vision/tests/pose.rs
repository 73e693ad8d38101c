//! The four rotation estimators on exact synthetic two-view geometry, and
//! their answers to degenerate input.

use nalgebra::Rotation3;
use vision::PinholeCamera;
use vision::pose::scene::{SceneSpec, forward_flight};
use vision::pose::{
    Algorithm, Correspondence, PoseError, RobustConfig, attitude_change_body, camera_from_body, estimate_rotation,
    rotation_angle_rad,
};

const CAM: PinholeCamera = vision::pose::scene::CAM_752;

/// Ground points seen by a forward camera 100 m up, before and after a small
/// attitude change and `forward_m` of flight.
fn scene(n: usize, d_euler: [f64; 3], forward_m: f64) -> (Vec<Correspondence>, Rotation3<f64>) {
    let spec = SceneSpec { points: n, d_euler_rad: d_euler, forward_m, noise_px: 0.0, seed: 99 };
    let (_, pts, r) = forward_flight(&spec);
    (pts, r)
}

fn err_deg(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    rotation_angle_rad(&(a.inverse() * b)).to_degrees()
}

#[test]
fn epipolar_methods_are_exact_with_translation() {
    let (pts, truth) = scene(120, [0.004, -0.003, 0.006], 2.0);
    for alg in [Algorithm::EightPoint, Algorithm::FivePoint, Algorithm::Mlesac] {
        let est = estimate_rotation(alg, &CAM, &pts, &RobustConfig::default()).unwrap();
        let e = err_deg(&est.rotation_cam, &truth);
        println!("{alg:?}: {e:.3e}° {:?}", est.quality);
        assert!(e <= 1e-8, "{alg:?}: {e}°");
        // t points along the flight direction (camera z), unit.
        let t = est.translation_dir_cam.unwrap();
        assert!((t.norm() - 1.0).abs() < 1e-12 && t.z < -0.9, "{alg:?}: t = {t}");
    }
}

#[test]
fn homography_is_exact_for_pure_rotation_and_biased_by_translation() {
    let (pts, truth) = scene(120, [0.004, -0.003, 0.006], 0.0);
    let est = estimate_rotation(Algorithm::Homography, &CAM, &pts, &RobustConfig::default()).unwrap();
    assert!(err_deg(&est.rotation_cam, &truth) <= 1e-8);
    let (pts, truth) = scene(120, [0.004, -0.003, 0.006], 2.0);
    let est = estimate_rotation(Algorithm::Homography, &CAM, &pts, &RobustConfig::default()).unwrap();
    let e = err_deg(&est.rotation_cam, &truth);
    assert!(e > 1e-3 && e < 2.0, "{e}°");
    // Mostly a pitch error (thesis 5.2.3): the ground flows down the image.
    let d_est = vision::pose::euler_321_rad(&attitude_change_body(&est.rotation_cam, &camera_from_body()));
    let d_true = vision::pose::euler_321_rad(&attitude_change_body(&truth, &camera_from_body()));
    let de: Vec<f64> = (0..3).map(|i| (d_est[i] - d_true[i]).abs()).collect();
    assert!(de[1] > de[0] && de[1] > de[2], "{de:?}");
}

#[test]
fn degenerate_input_is_an_error_not_nan() {
    let cfg = RobustConfig::default();
    let (pts, _) = scene(12, [0.0, 0.0, 0.01], 1.0);
    for alg in Algorithm::ALL {
        let few = &pts[..alg.min_points() - 1];
        assert!(matches!(estimate_rotation(alg, &CAM, few, &cfg), Err(PoseError::TooFewPoints { .. })), "{alg:?}");
    }
    let mut bad = pts.clone();
    bad[3].second_px[0] = f64::NAN;
    for alg in Algorithm::ALL {
        assert!(matches!(estimate_rotation(alg, &CAM, &bad, &cfg), Err(PoseError::NonFinite { .. })));
    }
    // Pure rotation: F is not unique.
    let (rot_only, _) = scene(60, [0.003, 0.002, 0.001], 0.0);
    assert!(matches!(
        estimate_rotation(Algorithm::EightPoint, &CAM, &rot_only, &cfg),
        Err(PoseError::Degenerate { .. })
    ));
    // Collinear image points break the homography.
    let line: Vec<Correspondence> = (0..20)
        .map(|i| {
            let x = 10.0 + 30.0 * f64::from(i);
            Correspondence { first_px: [x, 0.5 * x], second_px: [x + 1.0, 0.5 * x + 2.0] }
        })
        .collect();
    assert!(matches!(estimate_rotation(Algorithm::Homography, &CAM, &line, &cfg), Err(PoseError::Degenerate { .. })));
    // Whatever the others make of pure rotation or a line, never NaN.
    for alg in Algorithm::ALL {
        for input in [&rot_only, &line] {
            if let Ok(est) = estimate_rotation(alg, &CAM, input, &cfg) {
                assert!(est.rotation_cam.matrix().iter().all(|v| v.is_finite()), "{alg:?}");
            }
        }
    }
}
