//! The normalised eight-point algorithm (thesis 5.1.5, Hartley–Zisserman
//! 11.2): the fundamental matrix `x2ᵀ·F·x1 = 0` (eq 5.5) from ≥ 8 pixel
//! correspondences, least squares by SVD on Hartley-normalised coordinates,
//! rank 2 enforced.

use super::{PoseError, hartley};
use nalgebra::{DMatrix, Matrix3, SMatrix, Vector2, Vector3};

const NAME: &str = "eight_point";

/// A fundamental matrix and how well the data pinned it down.
#[derive(Debug, Clone, Copy)]
pub struct FundamentalFit {
    pub f: Matrix3<f64>,
    /// σ₈/σ₁ of the (normalised) design matrix: 0 for a pure rotation or a
    /// planar scene, where F is not unique.
    pub null_gap: f64,
    pub weak_geometry: bool,
}

/// One row of the epipolar design matrix.
fn row(a: &Vector3<f64>, b: &Vector3<f64>) -> [f64; 9] {
    [b.x * a.x, b.x * a.y, b.x, b.y * a.x, b.y * a.y, b.y, a.x, a.y, 1.0]
}

/// The right singular vectors of a design matrix with 9 columns, sorted by
/// decreasing singular value, and the singular values (padded with zeros
/// below 9 rows).
pub(crate) fn right_singular(rows: &[[f64; 9]]) -> Option<([f64; 9], SMatrix<f64, 9, 9>)> {
    let n = rows.len().max(9);
    let a = DMatrix::from_fn(n, 9, |i, j| rows.get(i).map_or(0.0, |r| r[j]));
    // Tall inputs: QR first, so the SVD works on 9×9 (same accuracy as the SVD of A).
    let r = if n > 9 { a.qr().r() } else { a };
    if !r.iter().all(|v| v.is_finite()) {
        return None;
    }
    // Bounded iterations: a pathological input fails instead of spinning.
    let svd = r.try_svd(false, true, f64::EPSILON, 1000)?;
    let v_t = svd.v_t?;
    let mut s = [0.0; 9];
    for (i, v) in svd.singular_values.iter().enumerate().take(9) {
        s[i] = *v;
    }
    let v = SMatrix::<f64, 9, 9>::from_fn(|i, j| v_t[(j, i)]);
    Some((s, v))
}

/// F from ≥ 8 pixel correspondences.
pub fn eight_point(first: &[Vector2<f64>], second: &[Vector2<f64>]) -> Result<FundamentalFit, PoseError> {
    if first.len() < 8 || first.len() != second.len() {
        return Err(PoseError::TooFewPoints { algorithm: NAME, needed: 8, got: first.len().min(second.len()) });
    }
    let (t1, t2) = (hartley(first), hartley(second));
    let rows: Vec<[f64; 9]> = first
        .iter()
        .zip(second)
        .map(|(p, q)| row(&(t1 * Vector3::new(p.x, p.y, 1.0)), &(t2 * Vector3::new(q.x, q.y, 1.0))))
        .collect();
    let no_svd = PoseError::NoSolution { algorithm: NAME, why: "the SVD did not converge" };
    let (s, v) = right_singular(&rows).ok_or(no_svd.clone())?;
    let null_gap = s[7] / s[0].max(1e-300);
    if null_gap < 1e-10 {
        return Err(PoseError::Degenerate {
            algorithm: NAME,
            why: "the correspondences fit a homography (pure rotation or a planar scene): F is not unique",
        });
    }
    let fh = Matrix3::from_fn(|i, j| v[(3 * i + j, 8)]);
    // Rank 2: drop the smallest singular value.
    let svd = fh.try_svd(true, true, f64::EPSILON, 1000).ok_or(no_svd.clone())?;
    let (u, v_t) = (svd.u.ok_or(no_svd.clone())?, svd.v_t.ok_or(no_svd)?);
    let sv = svd.singular_values;
    let f2 = u * Matrix3::from_diagonal(&Vector3::new(sv[0], sv[1], 0.0)) * v_t;
    let f = t2.transpose() * f2 * t1;
    let norm = f.norm();
    if !norm.is_finite() || norm == 0.0 {
        return Err(PoseError::NoSolution { algorithm: NAME, why: "F vanished" });
    }
    Ok(FundamentalFit { f: f / norm, null_gap, weak_geometry: s[7] < 3.0 * s[8] })
}

/// Squared Sampson distance of one correspondence to `x2ᵀ·M·x1 = 0`, in the
/// units of the coordinates.
#[inline]
pub fn sampson_sq(m: &Matrix3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ma = m * a;
    let mtb = m.tr_mul(b);
    let e = b.dot(&ma);
    let d = ma.x * ma.x + ma.y * ma.y + mtb.x * mtb.x + mtb.y * mtb.y;
    if d > 0.0 { e * e / d } else { f64::INFINITY }
}

/// RMS Sampson distance of pixel correspondences to F, px.
pub fn rms_sampson_px(f: &Matrix3<f64>, first: &[Vector2<f64>], second: &[Vector2<f64>]) -> f64 {
    let sum: f64 = first
        .iter()
        .zip(second)
        .map(|(p, q)| sampson_sq(f, &Vector3::new(p.x, p.y, 1.0), &Vector3::new(q.x, q.y, 1.0)))
        .sum();
    (sum / first.len().max(1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::super::pixels;
    use super::super::synthetic::two_view;
    use super::*;

    #[test]
    fn satisfies_the_epipolar_constraint_exactly() {
        let (_, pts, ..) = two_view(40, [0.01, 0.02, -0.01], Vector3::new(0.5, 0.1, 2.0), false);
        let (p1, p2) = pixels(&pts);
        let fit = eight_point(&p1, &p2).unwrap();
        assert!(rms_sampson_px(&fit.f, &p1, &p2) < 1e-9);
        assert!(!fit.weak_geometry);
    }

    #[test]
    fn pure_rotation_is_degenerate() {
        let (_, pts, ..) = two_view(40, [0.01, 0.02, -0.01], Vector3::zeros(), false);
        let (p1, p2) = pixels(&pts);
        assert!(matches!(eight_point(&p1, &p2), Err(PoseError::Degenerate { .. })));
    }

    #[test]
    fn planar_scene_is_degenerate() {
        let (_, pts, ..) = two_view(40, [0.01, 0.0, 0.0], Vector3::new(1.0, 0.0, 1.0), true);
        let (p1, p2) = pixels(&pts);
        assert!(matches!(eight_point(&p1, &p2), Err(PoseError::Degenerate { .. })));
    }
}
