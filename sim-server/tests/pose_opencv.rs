//! Our rotation estimators against OpenCV's (findHomography,
//! findFundamentalMat, findEssentialMat + recoverPose) on the same
//! correspondences: identical answers on exact data, the same answer within
//! the noise on noisy data.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde_json::{Value, json};
use std::process::Command;
use vision::pose::scene::{SceneSpec, forward_flight};
use vision::pose::{Algorithm, RobustConfig, calibration, estimate_rotation, homography, rotation_angle_rad};

mod common;

fn mat(v: &Value) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| v[i][j].as_f64().unwrap())
}

fn angle_deg(a: &Rotation3<f64>, b: &Matrix3<f64>) -> f64 {
    rotation_angle_rad(&(a.inverse() * Rotation3::from_matrix_unchecked(*b))).to_degrees()
}

/// Frobenius distance of two matrices up to scale and sign.
fn projective_distance(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let (a, b) = (a / a.norm(), b / b.norm());
    (a - b).norm().min((a + b).norm())
}

#[test]
fn estimators_agree_with_opencv() {
    let Some(py) = common::python() else { return };
    let specs = [
        (
            "exact_translation",
            SceneSpec { points: 120, d_euler_rad: [0.004, -0.003, 0.006], forward_m: 3.0, noise_px: 0.0, seed: 3 },
        ),
        (
            "exact_rotation",
            SceneSpec { points: 120, d_euler_rad: [0.004, -0.003, 0.006], forward_m: 0.0, noise_px: 0.0, seed: 4 },
        ),
    ];
    let mut specs: Vec<(String, SceneSpec)> = specs.iter().map(|(n, s)| ((*n).to_owned(), *s)).collect();
    for seed in 0..20 {
        specs.push((
            format!("noisy_{seed}"),
            SceneSpec {
                points: 200,
                d_euler_rad: [0.01, -0.004, 0.008],
                forward_m: 10.0,
                noise_px: 0.5,
                seed: 100 + seed,
            },
        ));
    }
    let scenes: Vec<_> = specs.iter().map(|(name, s)| (name.as_str(), forward_flight(s))).collect();
    let mut noisy_errors: std::collections::BTreeMap<&str, (Vec<f64>, Vec<f64>)> = Default::default();
    let cases: Vec<Value> = scenes
        .iter()
        .map(|(name, (cam, pts, _))| {
            let k = calibration(cam);
            json!({
                "name": name,
                "K": (0..3).map(|i| (0..3).map(|j| k[(i, j)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
                "first": pts.iter().map(|c| c.first_px).collect::<Vec<_>>(),
                "second": pts.iter().map(|c| c.second_px).collect::<Vec<_>>(),
            })
        })
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let (cin, cout) = (tmp.path().join("cases.json"), tmp.path().join("cv.json"));
    std::fs::write(&cin, serde_json::to_string(&cases).unwrap()).unwrap();
    let o = Command::new(py)
        .arg(common::repo().join("tests/python/pose_cv.py"))
        .args(["solve", cin.to_str().unwrap(), cout.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cv: Vec<Value> = serde_json::from_str(&std::fs::read_to_string(&cout).unwrap()).unwrap();
    let cfg = RobustConfig::default();
    for ((name, (cam, pts, truth)), cv) in scenes.iter().zip(&cv) {
        let exact = !name.starts_with("noisy");
        let tol_deg = if exact { 1e-8 } else { 0.1 };
        // Homography: OpenCV refines the DLT by Levenberg–Marquardt; on
        // exact data both are the true H.
        let (p1, p2): (Vec<_>, Vec<_>) =
            pts.iter().map(|c| (nalgebra::Vector2::from(c.first_px), nalgebra::Vector2::from(c.second_px))).unzip();
        let h = homography::homography_dlt(&p1, &p2).unwrap();
        let dh = projective_distance(&h, &mat(&cv["H"]));
        println!("{name}: |H − H_cv| = {dh:.2e}");
        if *name == "exact_rotation" {
            let transfer = |h: &Matrix3<f64>| {
                let s: f64 = p1
                    .iter()
                    .zip(&p2)
                    .map(|(a, b)| {
                        let m = h * Vector3::new(a.x, a.y, 1.0);
                        (m.xy() / m.z - b).norm_squared()
                    })
                    .sum();
                (s / p1.len() as f64).sqrt()
            };
            let (t_ours, t_cv) = (transfer(&h), transfer(&mat(&cv["H"])));
            println!("{name}: transfer RMS ours {t_ours:.2e} px, OpenCV {t_cv:.2e} px");
            assert!(dh < 1e-4 && t_ours <= t_cv + 1e-12, "{name}: H differs by {dh}");
            let est = estimate_rotation(Algorithm::Homography, cam, pts, &cfg).unwrap();
            let k = calibration(cam);
            let r_cv = k.try_inverse().unwrap() * mat(&cv["H"]) * k;
            let r_cv = r_cv / r_cv.determinant().cbrt();
            let cv_to_truth = angle_deg(truth, &r_cv);
            assert!(rotation_angle_rad(&(est.rotation_cam.inverse() * truth)).to_degrees() < 1e-8);
            assert!(angle_deg(&est.rotation_cam, &r_cv) < 1e-8 + 2.0 * cv_to_truth);
        }
        if *name != "exact_rotation" {
            // F: the same normalised eight-point on both sides.
            let f = vision::pose::fundamental::eight_point(&p1, &p2).unwrap().f;
            let df = projective_distance(&f, &mat(&cv["F"]));
            let (rms, rms_cv) = (
                vision::pose::fundamental::rms_sampson_px(&f, &p1, &p2),
                vision::pose::fundamental::rms_sampson_px(&mat(&cv["F"]), &p1, &p2),
            );
            println!("{name}: |F − F_cv| = {df:.2e}; RMS Sampson ours {rms:.2e} px, OpenCV {rms_cv:.2e} px");
            // OpenCV solves the normal equations (AᵀA, squared condition
            // number); our SVD of A is the more exact one on exact data.
            assert!(df < if exact { 1e-4 } else { 0.05 }, "{name}: F differs by {df}");
            assert!(rms <= rms_cv * 1.01 + 1e-12, "{name}: our F fits worse than OpenCV's");
            for (alg, key) in [
                (Algorithm::EightPoint, "R_eight_point"),
                (Algorithm::FivePoint, "R_five_point"),
                (Algorithm::Mlesac, "R_five_point"),
            ] {
                let est = estimate_rotation(alg, cam, pts, &cfg).unwrap();
                let d = angle_deg(&est.rotation_cam, &mat(&cv[key]));
                let to_truth = rotation_angle_rad(&(est.rotation_cam.inverse() * truth)).to_degrees();
                let cv_to_truth = angle_deg(truth, &mat(&cv[key]));
                println!(
                    "{name}: {alg:?} vs OpenCV {key}: {d:.2e}°, ours→truth {to_truth:.2e}°, OpenCV→truth {cv_to_truth:.2e}°"
                );
                if exact {
                    // Agreement within OpenCV's own error (its eight-point is
                    // good to ~4e-6° on exact data: normal equations), ours exact.
                    assert!(d < tol_deg + 2.0 * cv_to_truth, "{name}: {alg:?} differs from OpenCV by {d}°");
                    assert!(to_truth < 1e-8, "{name}: {alg:?} is {to_truth}° off the truth");
                } else if alg == Algorithm::EightPoint {
                    // The same algorithm: the same answer, noise or not —
                    // unless recoverPose took the twisted pair (its chirality
                    // test ignores points beyond 50 baselines: all of them here).
                    assert!(d < 1e-3 || cv_to_truth > 90.0, "{name}: eight-point differs from OpenCV's by {d}°");
                } else {
                    let e = noisy_errors.entry(alg.name()).or_default();
                    e.0.push(to_truth);
                    e.1.push(cv_to_truth);
                }
            }
            if exact {
                let t: Vec<f64> = cv["t_five_point"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
                let est = estimate_rotation(Algorithm::FivePoint, cam, pts, &cfg).unwrap();
                let ours = est.translation_dir_cam.unwrap();
                let t_cv = Vector3::new(t[0], t[1], t[2]);
                // The same line; the sign is ours to trust: recoverPose counts
                // only points nearer than 50 baselines in its chirality test,
                // and every point here is 80–270 baselines away, so its sign is
                // arbitrary. Ours follows the flight (camera moving along +z
                // ⇒ t = −R·c along −z).
                assert!((ours - t_cv).norm().min((ours + t_cv).norm()) < 1e-6, "t {ours} vs {t:?}");
                assert!(ours.z < -0.99, "t {ours}");
            }
        }
    }
    // Under noise: the robust estimators against OpenCV's RANSAC five-point
    // over twenty scenes — not worse at the median.
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    assert_eq!(noisy_errors.len(), 2);
    for (alg, (ours, cv)) in &noisy_errors {
        let (m, m_cv) = (median(ours), median(cv));
        println!("noisy ×{}: {alg} median error {m:.3}°, OpenCV findEssentialMat+recoverPose {m_cv:.3}°", ours.len());
        assert!(m <= 1.2 * m_cv + 0.01, "{alg}: median {m}° vs OpenCV {m_cv}°");
    }
}
