//! The five-point relative pose for calibrated cameras (thesis 5.1.6),
//! Stewénius, Engels & Nistér's Gröbner-basis formulation: E in the 4-D null
//! space of the epipolar constraints, `E = x·X + y·Y + z·Z + W`; the cubic
//! constraints det E = 0 and 2·EEᵀE − tr(EEᵀ)·E = 0 give 10 equations in 20
//! monomials; Gauss–Jordan elimination and the 10×10 action matrix of x give
//! up to 10 real solutions as its eigenvalues/eigenvectors.
//!
//! With more than five points the null space is taken as the four smallest
//! right singular vectors (the least-squares generalisation).

use super::PoseError;
use super::fundamental::right_singular;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

const NAME: &str = "five_point";

/// Monomials of degree ≤ 3 in (x, y, z), graded lexicographic:
/// x³ x²y x²z xy² xyz xz² y³ y²z yz² z³ | x² xy xz y² yz z² | x y z 1.
type Cubic = [f64; 20];
/// x² xy xz y² yz z² x y z 1.
type Quadric = [f64; 10];
/// x y z 1.
type Linear = [f64; 4];

/// Index of (quadric monomial i) × (linear monomial j) among the cubic monomials.
const QUAD_TIMES_LIN: [[usize; 4]; 10] = [
    [0, 1, 2, 10],
    [1, 3, 4, 11],
    [2, 4, 5, 12],
    [3, 6, 7, 13],
    [4, 7, 8, 14],
    [5, 8, 9, 15],
    [10, 11, 12, 16],
    [11, 13, 14, 17],
    [12, 14, 15, 18],
    [16, 17, 18, 19],
];

fn lin_times_lin(a: &Linear, b: &Linear) -> Quadric {
    [
        a[0] * b[0],
        a[0] * b[1] + a[1] * b[0],
        a[0] * b[2] + a[2] * b[0],
        a[1] * b[1],
        a[1] * b[2] + a[2] * b[1],
        a[2] * b[2],
        a[0] * b[3] + a[3] * b[0],
        a[1] * b[3] + a[3] * b[1],
        a[2] * b[3] + a[3] * b[2],
        a[3] * b[3],
    ]
}

fn add_quad_times_lin(out: &mut Cubic, q: &Quadric, l: &Linear, scale: f64) {
    for (i, qi) in q.iter().enumerate() {
        if *qi == 0.0 {
            continue;
        }
        for (j, lj) in l.iter().enumerate() {
            out[QUAD_TIMES_LIN[i][j]] += scale * qi * lj;
        }
    }
}

fn quad_add(a: &Quadric, b: &Quadric, sb: f64) -> Quadric {
    std::array::from_fn(|i| a[i] + sb * b[i])
}

/// The ten cubic constraints on (x, y, z) for the null-space basis `basis`
/// (X, Y, Z, W as row-major 9-vectors).
fn constraints(basis: &[[f64; 9]; 4]) -> [Cubic; 10] {
    // e[i][j]: entry (i, j) of E as a linear polynomial.
    let e: [[Linear; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|j| std::array::from_fn(|k| basis[k][3 * i + j])));
    let mut out = [[0.0; 20]; 10];
    // det E by the first row's cofactors.
    let cof = |a: (usize, usize), b: (usize, usize), c: (usize, usize), d: (usize, usize)| {
        quad_add(&lin_times_lin(&e[a.0][a.1], &e[b.0][b.1]), &lin_times_lin(&e[c.0][c.1], &e[d.0][d.1]), -1.0)
    };
    add_quad_times_lin(&mut out[0], &cof((1, 1), (2, 2), (1, 2), (2, 1)), &e[0][0], 1.0);
    add_quad_times_lin(&mut out[0], &cof((1, 0), (2, 2), (1, 2), (2, 0)), &e[0][1], -1.0);
    add_quad_times_lin(&mut out[0], &cof((1, 0), (2, 1), (1, 1), (2, 0)), &e[0][2], 1.0);
    // EEᵀ and its trace.
    let mut eet = [[[0.0; 10]; 3]; 3];
    for i in 0..3 {
        for j in i..3 {
            let mut s = [0.0; 10];
            for (a, b) in e[i].iter().zip(&e[j]) {
                s = quad_add(&s, &lin_times_lin(a, b), 1.0);
            }
            eet[i][j] = s;
            eet[j][i] = s;
        }
    }
    let trace = quad_add(&quad_add(&eet[0][0], &eet[1][1], 1.0), &eet[2][2], 1.0);
    // 2·EEᵀE − tr(EEᵀ)·E.
    for i in 0..3 {
        for j in 0..3 {
            let row = &mut out[1 + 3 * i + j];
            for k in 0..3 {
                add_quad_times_lin(row, &eet[i][k], &e[k][j], 2.0);
            }
            add_quad_times_lin(row, &trace, &e[i][j], -1.0);
        }
    }
    out
}

/// Essential matrices consistent with ≥ 5 calibrated correspondences
/// (`x2ᵀ·E·x1 = 0`), each of unit Frobenius norm.
pub fn five_point(x1: &[Vector3<f64>], x2: &[Vector3<f64>]) -> Result<Vec<Matrix3<f64>>, PoseError> {
    five_point_with_spectrum(x1, x2).map(|(e, _)| e)
}

/// [`five_point`] and the singular values of the design matrix (σ₈ ≈ σ₉
/// flags a nearly planar scene or nearly pure rotation).
pub(crate) fn five_point_with_spectrum(
    x1: &[Vector3<f64>],
    x2: &[Vector3<f64>],
) -> Result<(Vec<Matrix3<f64>>, [f64; 9]), PoseError> {
    if x1.len() < 5 || x1.len() != x2.len() {
        return Err(PoseError::TooFewPoints { algorithm: NAME, needed: 5, got: x1.len().min(x2.len()) });
    }
    let rows: Vec<[f64; 9]> = x1
        .iter()
        .zip(x2)
        .map(|(a, b)| {
            [b.x * a.x, b.x * a.y, b.x * a.z, b.y * a.x, b.y * a.y, b.y * a.z, b.z * a.x, b.z * a.y, b.z * a.z]
        })
        .collect();
    let (s, v) =
        right_singular(&rows).ok_or(PoseError::NoSolution { algorithm: NAME, why: "the SVD did not converge" })?;
    let basis: [[f64; 9]; 4] = std::array::from_fn(|k| std::array::from_fn(|i| v[(i, 5 + k)]));
    solve_basis(&basis).map(|e| (e, s))
}

/// The real solutions of the constraint system for one null-space basis.
fn solve_basis(basis: &[[f64; 9]; 4]) -> Result<Vec<Matrix3<f64>>, PoseError> {
    let mut m = constraints(basis);
    // Gauss–Jordan with partial pivoting on the ten cubic monomials.
    for col in 0..10 {
        let piv = (col..10).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs())).unwrap_or(col);
        if m[piv][col].abs() < 1e-14 {
            return Err(PoseError::Degenerate {
                algorithm: NAME,
                why: "the constraint system is singular (pure rotation or too few independent points)",
            });
        }
        m.swap(col, piv);
        let p = m[col][col];
        for v in m[col].iter_mut() {
            *v /= p;
        }
        let pivot_row = m[col];
        for (r, row) in m.iter_mut().enumerate() {
            if r != col && row[col] != 0.0 {
                let f = row[col];
                for (v, pv) in row.iter_mut().zip(&pivot_row).skip(col) {
                    *v -= f * pv;
                }
            }
        }
    }
    // Action matrix of multiplication by x on the basis
    // b = (x², xy, xz, y², yz, z², x, y, z, 1): M·b = x·b.
    let mut action = SMatrix::<f64, 10, 10>::zeros();
    for (k, row) in m.iter().enumerate().take(6) {
        for j in 0..10 {
            action[(k, j)] = -row[10 + j];
        }
    }
    action[(6, 0)] = 1.0;
    action[(7, 1)] = 1.0;
    action[(8, 2)] = 1.0;
    action[(9, 6)] = 1.0;
    // nalgebra's plain Schur iterates without limit; a non-finite or
    // non-converging action matrix must end in an error, not a hang.
    if !action.iter().all(|v| v.is_finite()) {
        return Err(PoseError::Degenerate { algorithm: NAME, why: "the action matrix is not finite" });
    }
    let eig = nalgebra::linalg::Schur::try_new(action, f64::EPSILON, 500)
        .ok_or(PoseError::NoSolution { algorithm: NAME, why: "the eigenvalue iteration did not converge" })?
        .complex_eigenvalues();
    let mut out = Vec::new();
    for lambda in eig.iter() {
        if lambda.im.abs() > 1e-8 * (1.0 + lambda.re.abs()) {
            continue;
        }
        let Some(b) = eigenvector(&action, lambda.re) else { continue };
        if b[9].abs() < 1e-12 * b.amax() {
            continue;
        }
        let (x, y, z) = (b[6] / b[9], b[7] / b[9], b[8] / b[9]);
        let e = Matrix3::from_fn(|i, j| {
            let k = 3 * i + j;
            x * basis[0][k] + y * basis[1][k] + z * basis[2][k] + basis[3][k]
        });
        let n = e.norm();
        if n.is_finite() && n > 0.0 {
            out.push(e / n);
        }
    }
    if out.is_empty() {
        return Err(PoseError::NoSolution { algorithm: NAME, why: "no real root" });
    }
    Ok(out)
}

/// Eigenvector of `m` for the real eigenvalue `lambda`, by inverse iteration.
fn eigenvector(m: &SMatrix<f64, 10, 10>, lambda: f64) -> Option<SVector<f64, 10>> {
    let scale = m.amax().max(1.0);
    for shift in [1e-12, 1e-9, 1e-6] {
        let a = m - SMatrix::<f64, 10, 10>::identity() * (lambda + shift * scale);
        let lu = a.lu();
        let mut v = SVector::<f64, 10>::repeat(1.0);
        let mut ok = true;
        for _ in 0..3 {
            match lu.solve(&v) {
                Some(w) if w.iter().all(|x| x.is_finite()) && w.norm() > 0.0 => v = w / w.norm(),
                _ => {
                    ok = false;
                    break;
                }
            }
        }
        if ok {
            return Some(v);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::super::essential::chirality;
    use super::super::normalised;
    use super::super::synthetic::{angle_deg, two_view};
    use super::*;

    #[test]
    fn five_points_give_the_true_essential_matrix_among_the_roots() {
        let (cam, pts, r, t) = two_view(5, [0.04, -0.02, 0.03], Vector3::new(0.8, -0.3, 2.5), false);
        let (x1, x2) = normalised(&cam, &pts);
        let sols = five_point(&x1, &x2).unwrap();
        assert!(!sols.is_empty() && sols.len() <= 10);
        let tx = Matrix3::new(0.0, -t.z, t.y, t.z, 0.0, -t.x, -t.y, t.x, 0.0);
        let truth = tx * r.matrix();
        let truth = truth / truth.norm();
        let best = sols.iter().map(|e| (e - truth).norm().min((e + truth).norm())).fold(f64::MAX, f64::min);
        assert!(best < 1e-9, "{best}");
        for e in &sols {
            // Every root is an essential matrix satisfying the five constraints.
            for (a, b) in x1.iter().zip(&x2) {
                assert!(b.dot(&(e * a)).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn overdetermined_exact_data_recovers_the_rotation() {
        let (cam, pts, r, _) = two_view(50, [0.01, 0.03, -0.02], Vector3::new(0.3, 0.1, 1.5), false);
        let (x1, x2) = normalised(&cam, &pts);
        let sols = five_point(&x1, &x2).unwrap();
        let best = sols
            .iter()
            .filter_map(|e| chirality(e, &x1, &x2))
            .map(|(re, _, _)| angle_deg(&re, &r))
            .fold(f64::MAX, f64::min);
        assert!(best < 1e-8, "{best}°");
    }
}
