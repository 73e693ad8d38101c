//! The essential matrix: from F (eq 5.6), and its decomposition into the four
//! (R, t) candidates (eq 5.7–5.9) of which chirality — the points in front of
//! both cameras — picks one.

use super::{Algorithm, Correspondence, PoseError, Quality, RotationEstimate, calibration, normalised};
use crate::measure::PinholeCamera;
use nalgebra::{Matrix3, Rotation3, Vector3};

/// E = KᵀFK (one camera, K' = K).
pub fn from_fundamental(f: &Matrix3<f64>, cam: &PinholeCamera) -> Matrix3<f64> {
    let k = calibration(cam);
    let e = k.transpose() * f * k;
    e / e.norm()
}

/// The four (R, t) of `E = [t]×R` (HZ 9.6.2), t unit.
pub fn candidates(e: &Matrix3<f64>) -> Option<[(Rotation3<f64>, Vector3<f64>); 4]> {
    if !e.iter().all(|v| v.is_finite()) {
        return None;
    }
    let svd = e.try_svd(true, true, f64::EPSILON, 1000)?;
    let (mut u, mut v_t) = (svd.u?, svd.v_t?);
    // E is defined up to sign: make U and V proper rotations.
    if u.determinant() < 0.0 {
        u = -u;
    }
    if v_t.determinant() < 0.0 {
        v_t = -v_t;
    }
    let w = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let ra = Rotation3::from_matrix_unchecked(u * w * v_t);
    let rb = Rotation3::from_matrix_unchecked(u * w.transpose() * v_t);
    let t: Vector3<f64> = u.column(2).into_owned();
    Some([(ra, t), (ra, -t), (rb, t), (rb, -t)])
}

/// Depths (d1, d2) of a correspondence under `x2 = R·x1 + t` (d·x the points).
#[inline]
pub fn depths(r: &Rotation3<f64>, t: &Vector3<f64>, x1: &Vector3<f64>, x2: &Vector3<f64>) -> Option<(f64, f64)> {
    let rx1 = r * x1;
    let c = x2.cross(&rx1);
    let cc = c.norm_squared();
    if cc < 1e-24 {
        return None; // no parallax
    }
    let d1 = -x2.cross(t).dot(&c) / cc;
    let d2 = (d1 * rx1 + t).dot(x2) / x2.norm_squared();
    Some((d1, d2))
}

/// The candidate with the most points in front of both cameras (eq 5.8).
pub fn chirality(
    e: &Matrix3<f64>,
    x1: &[Vector3<f64>],
    x2: &[Vector3<f64>],
) -> Option<(Rotation3<f64>, Vector3<f64>, usize)> {
    let cands = candidates(e)?;
    let mut best: Option<(Rotation3<f64>, Vector3<f64>, usize)> = None;
    for (r, t) in cands {
        let front = x1
            .iter()
            .zip(x2)
            .filter(|(a, b)| depths(&r, &t, a, b).is_some_and(|(d1, d2)| d1 > 0.0 && d2 > 0.0))
            .count();
        if best.as_ref().is_none_or(|b| front > b.2) {
            best = Some((r, t, front));
        }
    }
    best.filter(|b| b.2 > 0)
}

/// Decomposes `e`, checks chirality on `points`, builds the estimate.
pub(crate) fn finish(
    algorithm: Algorithm,
    e: &Matrix3<f64>,
    cam: &PinholeCamera,
    points: &[Correspondence],
    quality: Quality,
) -> Result<RotationEstimate, PoseError> {
    let (x1, x2) = normalised(cam, points);
    let (r, t, _) = chirality(e, &x1, &x2).ok_or(PoseError::NoSolution {
        algorithm: algorithm.name(),
        why: "no candidate puts the points in front of both cameras",
    })?;
    if !r.matrix().iter().chain(t.iter()).all(|v| v.is_finite()) {
        return Err(PoseError::NoSolution { algorithm: algorithm.name(), why: "E did not decompose" });
    }
    Ok(RotationEstimate { algorithm, rotation_cam: r, translation_dir_cam: Some(t), quality })
}

#[cfg(test)]
mod tests {
    use super::super::synthetic::{angle_deg, two_view};
    use super::*;

    fn skew(t: &Vector3<f64>) -> Matrix3<f64> {
        Matrix3::new(0.0, -t.z, t.y, t.z, 0.0, -t.x, -t.y, t.x, 0.0)
    }

    #[test]
    fn chirality_recovers_the_true_pose() {
        let (cam, pts, r, t) = two_view(30, [0.05, -0.03, 0.02], Vector3::new(1.0, -0.2, 3.0), false);
        let e = skew(&t) * r.matrix();
        let (x1, x2) = normalised(&cam, &pts);
        let (re, te, front) = chirality(&e, &x1, &x2).unwrap();
        assert_eq!(front, 30);
        assert!(angle_deg(&re, &r) < 1e-10);
        assert!((te - t.normalize()).norm() < 1e-10);
    }
}
