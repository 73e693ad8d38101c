//! Rotation from the inter-frame homography (thesis 5.1.4): the inhomogeneous
//! DLT (eq 5.4, h₃₃ = 1) on Hartley-normalised calibrated coordinates, solved
//! by its 8×8 normal equations, then the rotation nearest to K⁻¹HK by SVD.
//! Exact for a pure rotation; translation shows up as a rotation error (5.2.3).

use super::{Algorithm, Correspondence, PoseError, Quality, RotationEstimate, hartley, nearest_rotation, normalised};
use crate::measure::PinholeCamera;
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};

const NAME: &str = "homography";

/// The homography `x2 ~ H·x1` between two point sets by the inhomogeneous DLT.
pub fn homography_dlt(first: &[Vector2<f64>], second: &[Vector2<f64>]) -> Result<Matrix3<f64>, PoseError> {
    if first.len() < 4 || first.len() != second.len() {
        return Err(PoseError::TooFewPoints { algorithm: NAME, needed: 4, got: first.len().min(second.len()) });
    }
    let (t1, t2) = (hartley(first), hartley(second));
    let mut ata = SMatrix::<f64, 8, 8>::zeros();
    let mut atb = SVector::<f64, 8>::zeros();
    for (p, q) in first.iter().zip(second) {
        let a = t1 * Vector3::new(p.x, p.y, 1.0);
        let b = t2 * Vector3::new(q.x, q.y, 1.0);
        let (x, y, u, v) = (a.x, a.y, b.x, b.y);
        let r1 = [x, y, 1.0, 0.0, 0.0, 0.0, -x * u, -y * u];
        let r2 = [0.0, 0.0, 0.0, x, y, 1.0, -x * v, -y * v];
        // Only the upper triangle: the normal matrix is symmetric.
        for i in 0..8 {
            for j in i..8 {
                ata[(i, j)] += r1[i] * r1[j] + r2[i] * r2[j];
            }
            atb[i] += r1[i] * u + r2[i] * v;
        }
    }
    for i in 0..8 {
        for j in 0..i {
            ata[(i, j)] = ata[(j, i)];
        }
    }
    let degenerate = PoseError::Degenerate { algorithm: NAME, why: "the points are (nearly) collinear" };
    let chol = ata.cholesky().ok_or(degenerate.clone())?;
    let l = chol.l_dirty();
    let (lo, hi) = (0..8).map(|i| l[(i, i)] * l[(i, i)]).fold((f64::MAX, 0.0f64), |(lo, hi), d| (lo.min(d), hi.max(d)));
    if lo <= hi * 1e-12 {
        return Err(degenerate);
    }
    let h = chol.solve(&atb);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
    let t2_inv = t2.try_inverse().ok_or(degenerate)?;
    let m = t2_inv * hn * t1;
    Ok(m / m[(2, 2)])
}

/// The camera rotation from the homography of calibrated coordinates.
pub fn rotation_from_homography(cam: &PinholeCamera, points: &[Correspondence]) -> Result<RotationEstimate, PoseError> {
    let (x1, x2) = normalised(cam, points);
    let p1: Vec<Vector2<f64>> = x1.iter().map(|x| x.xy()).collect();
    let p2: Vec<Vector2<f64>> = x2.iter().map(|x| x.xy()).collect();
    let h = homography_dlt(&p1, &p2)?;
    let det = h.determinant();
    if !det.is_finite() || det.abs() < 1e-12 {
        return Err(PoseError::Degenerate { algorithm: NAME, why: "the homography is singular" });
    }
    // For a pure rotation H = λR: scale to unit determinant, then the nearest rotation.
    let rotation_cam = nearest_rotation(&(h / det.cbrt()))
        .ok_or(PoseError::NoSolution { algorithm: NAME, why: "the SVD of H did not converge" })?;
    let f = 0.5 * (cam.fx + cam.fy);
    let rms = (p1
        .iter()
        .zip(&p2)
        .map(|(a, b)| {
            let m = h * Vector3::new(a.x, a.y, 1.0);
            (m.xy() / m.z - b).norm_squared()
        })
        .sum::<f64>()
        / p1.len() as f64)
        .sqrt()
        * f;
    // Weak when the points span a thin strip only (the DLT then extrapolates).
    let spread = |p: &[Vector2<f64>]| {
        let c = p.iter().fold(Vector2::zeros(), |a, q| a + q) / p.len() as f64;
        let cov = p.iter().fold(nalgebra::Matrix2::zeros(), |a, q| a + (q - c) * (q - c).transpose());
        let e = cov.symmetric_eigenvalues();
        e.min() / e.max().max(1e-300)
    };
    Ok(RotationEstimate {
        algorithm: Algorithm::Homography,
        rotation_cam,
        translation_dir_cam: None,
        quality: Quality {
            points: points.len(),
            inliers: points.len(),
            rms_residual_px: rms,
            iterations: 1,
            weak_geometry: spread(&p1) < 1e-3,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::super::synthetic::{angle_deg, two_view};
    use super::*;

    #[test]
    fn exact_for_a_pure_rotation() {
        let (cam, pts, r, _) = two_view(60, [0.02, -0.015, 0.03], Vector3::zeros(), false);
        let est = rotation_from_homography(&cam, &pts).unwrap();
        let err = angle_deg(&est.rotation_cam, &r);
        assert!(err < 1e-10, "{err}°");
        assert!(est.quality.rms_residual_px < 1e-8);
    }

    #[test]
    fn translation_biases_it() {
        let (cam, pts, r, _) = two_view(60, [0.0, 0.0, 0.0], Vector3::new(0.0, 0.0, 1.0), false);
        let est = rotation_from_homography(&cam, &pts).unwrap();
        assert!(angle_deg(&est.rotation_cam, &r) < 2.0);
        assert!(est.quality.rms_residual_px > 0.1);
    }

    #[test]
    fn collinear_points_are_an_error() {
        let p1: Vec<Vector2<f64>> = (0..10).map(|i| Vector2::new(f64::from(i), 2.0 * f64::from(i))).collect();
        let p2 = p1.clone();
        assert!(matches!(homography_dlt(&p1, &p2), Err(PoseError::Degenerate { .. })));
    }
}
