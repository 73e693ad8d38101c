//! The robust loops: RANSAC around the five-point (MSAC scoring, then the
//! over-determined five-point on the inliers) and MLESAC (Torr & Zisserman
//! 2000) over eight-point samples: each hypothesis scored by the negative
//! log-likelihood of a Gaussian-inlier / uniform-outlier mixture whose mixing
//! weight is found by EM; the best one's inliers refitted, then the
//! likelihood maximised over (R, t) by Gauss–Newton on the Sampson errors.

use super::essential::{self, chirality};
use super::five_point::five_point_with_spectrum;
use super::fundamental::{eight_point, sampson_sq};
use super::rng::SplitMix64;
use super::{Algorithm, Correspondence, PoseError, Quality, RotationEstimate, normalised, pixels};
use crate::measure::PinholeCamera;
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Parameters of the robust loops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobustConfig {
    /// Sampson distance below which a correspondence is an inlier, px.
    pub threshold_px: f64,
    /// Probability of having drawn one all-inlier sample when the loop stops.
    pub confidence: f64,
    pub max_iterations: u32,
    /// MLESAC's inlier noise σ, px.
    pub mlesac_sigma_px: f64,
    /// Seed of the sampling (estimates are reproducible).
    pub seed: u64,
}

impl Default for RobustConfig {
    fn default() -> Self {
        Self { threshold_px: 1.0, confidence: 0.999, max_iterations: 1000, mlesac_sigma_px: 1.0, seed: 1 }
    }
}

/// Samples needed to draw an all-inlier one of size `s` with `confidence`.
fn iterations_needed(inlier_ratio: f64, s: i32, confidence: f64, max: u32) -> u32 {
    if inlier_ratio >= 1.0 {
        return 1;
    }
    let all_in = inlier_ratio.powi(s);
    if all_in <= f64::EPSILON {
        return max;
    }
    let n = (1.0 - confidence).ln() / (1.0 - all_in).ln();
    if n.is_finite() { (n.ceil() as u32).clamp(1, max) } else { max }
}

/// RANSAC (MSAC cost) around the five-point, refit on the inliers.
pub fn five_point_ransac(
    cam: &PinholeCamera,
    points: &[Correspondence],
    cfg: &RobustConfig,
) -> Result<RotationEstimate, PoseError> {
    let (x1, x2) = normalised(cam, points);
    let n = points.len();
    let f2 = cam.fx * cam.fy;
    let th2 = cfg.threshold_px * cfg.threshold_px;
    let cost = |e: &Matrix3<f64>| -> (f64, usize) {
        let mut c = 0.0;
        let mut k = 0;
        for (a, b) in x1.iter().zip(&x2) {
            let s = sampson_sq(e, a, b) * f2;
            if s < th2 {
                k += 1;
                c += s;
            } else {
                c += th2;
            }
        }
        (c, k)
    };
    if n == 5 {
        return five_point_minimal(cam, points, &x1, &x2, f2);
    }
    let mut rng = SplitMix64::new(cfg.seed);
    let mut sample = Vec::with_capacity(5);
    let (mut s1, mut s2) = (Vec::with_capacity(5), Vec::with_capacity(5));
    let mut best: Option<(Matrix3<f64>, f64, usize)> = None;
    let mut needed = cfg.max_iterations.max(1);
    let mut iterations = 0;
    while iterations < needed {
        iterations += 1;
        rng.sample_distinct(n, 5, &mut sample);
        s1.clear();
        s2.clear();
        s1.extend(sample.iter().map(|&i| x1[i]));
        s2.extend(sample.iter().map(|&i| x2[i]));
        let Ok((sols, _)) = five_point_with_spectrum(&s1, &s2) else { continue };
        for e in sols {
            let (c, k) = cost(&e);
            if best.as_ref().is_none_or(|b| c < b.1) {
                best = Some((e, c, k));
                needed = iterations_needed(k as f64 / n as f64, 5, cfg.confidence, cfg.max_iterations);
            }
        }
    }
    let (mut e, mut c, _) =
        best.ok_or(PoseError::NoSolution { algorithm: "five_point", why: "no sample gave a solution" })?;
    let inlier_idx =
        |e: &Matrix3<f64>| -> Vec<usize> { (0..n).filter(|&i| sampson_sq(e, &x1[i], &x2[i]) * f2 < th2).collect() };
    let mut inl = inlier_idx(&e);
    let mut weak = false;
    if inl.len() > 5 {
        let a: Vec<_> = inl.iter().map(|&i| x1[i]).collect();
        let b: Vec<_> = inl.iter().map(|&i| x2[i]).collect();
        if let Ok((sols, s)) = five_point_with_spectrum(&a, &b) {
            weak = inl.len() >= 9 && s[7] < 3.0 * s[8];
            for cand in sols {
                let (cc, _) = cost(&cand);
                if cc <= c {
                    e = cand;
                    c = cc;
                }
            }
            inl = inlier_idx(&e);
        }
    }
    // Maximum likelihood on the inliers (Sampson errors), as for MLESAC: the
    // algebraic refit alone is as noise-sensitive as the eight-point.
    if inl.len() > 5 {
        let a: Vec<_> = inl.iter().map(|&i| x1[i]).collect();
        let b: Vec<_> = inl.iter().map(|&i| x2[i]).collect();
        if let Some((r, t, _)) = chirality(&e, &a, &b) {
            let (r, t) = refine_sampson(r, t, &a, &b, 20);
            e = skew(&t) * r.matrix();
            inl = inlier_idx(&e);
        }
    }
    finish_inliers(Algorithm::FivePoint, &e, cam, points, &x1, &x2, &inl, iterations, weak, f2)
}

/// Exactly five points: every real root fits them exactly, so the data cannot
/// choose. Consecutive frames rotate little, so the root with the smallest
/// rotation is taken, and the estimate is flagged when there was a choice.
fn five_point_minimal(
    cam: &PinholeCamera,
    points: &[Correspondence],
    x1: &[Vector3<f64>],
    x2: &[Vector3<f64>],
    f2: f64,
) -> Result<RotationEstimate, PoseError> {
    let (sols, _) = five_point_with_spectrum(x1, x2)?;
    let valid: Vec<(Matrix3<f64>, f64)> = sols
        .iter()
        .filter_map(|e| {
            chirality(e, x1, x2).filter(|c| c.2 == x1.len()).map(|(r, _, _)| (*e, super::rotation_angle_rad(&r)))
        })
        .collect();
    let (e, _) = valid.iter().min_by(|a, b| a.1.total_cmp(&b.1)).copied().ok_or(PoseError::NoSolution {
        algorithm: "five_point",
        why: "no root puts the five points in front of both cameras",
    })?;
    let all: Vec<usize> = (0..5).collect();
    finish_inliers(Algorithm::FivePoint, &e, cam, points, x1, x2, &all, 1, valid.len() > 1, f2)
}

/// Chirality and quality on the inliers.
#[allow(clippy::too_many_arguments)] // the loops' shared tail: every value is already at hand
fn finish_inliers(
    algorithm: Algorithm,
    e: &Matrix3<f64>,
    cam: &PinholeCamera,
    points: &[Correspondence],
    x1: &[Vector3<f64>],
    x2: &[Vector3<f64>],
    inl: &[usize],
    iterations: u32,
    weak: bool,
    f2: f64,
) -> Result<RotationEstimate, PoseError> {
    let sub: Vec<Correspondence> = inl.iter().map(|&i| points[i]).collect();
    let rms = (inl.iter().map(|&i| sampson_sq(e, &x1[i], &x2[i]) * f2).sum::<f64>() / inl.len().max(1) as f64).sqrt();
    let quality =
        Quality { points: points.len(), inliers: inl.len(), rms_residual_px: rms, iterations, weak_geometry: weak };
    essential::finish(algorithm, e, cam, if sub.is_empty() { points } else { &sub }, quality)
}

/// Negative log-likelihood of squared errors under the inlier/outlier mixture,
/// the mixing weight from EM, and each point's inlier posterior.
fn mixture_nll(e2: &[f64], sigma: f64, area: f64, z: &mut Vec<f64>) -> (f64, f64) {
    let norm = 1.0 / (2.0 * std::f64::consts::PI * sigma * sigma);
    let two_s2 = 2.0 * sigma * sigma;
    let p_in: Vec<f64> = e2.iter().map(|&v| norm * (-v / two_s2).exp()).collect();
    let p_out = 1.0 / area;
    let mut gamma = 0.5;
    z.clear();
    z.resize(e2.len(), 0.0);
    for _ in 0..6 {
        let mut sum = 0.0;
        for (zi, &pi) in z.iter_mut().zip(&p_in) {
            let a = gamma * pi;
            *zi = a / (a + (1.0 - gamma) * p_out);
            sum += *zi;
        }
        gamma = (sum / e2.len().max(1) as f64).clamp(1e-6, 1.0 - 1e-9);
    }
    let nll = -p_in.iter().map(|&pi| (gamma * pi + (1.0 - gamma) * p_out).ln()).sum::<f64>();
    (nll, gamma)
}

/// MLESAC over eight-point samples; the maximum-likelihood (R, t) after.
pub fn mlesac(
    cam: &PinholeCamera,
    points: &[Correspondence],
    cfg: &RobustConfig,
) -> Result<RotationEstimate, PoseError> {
    let (p1, p2) = pixels(points);
    let (x1, x2) = normalised(cam, points);
    let n = points.len();
    let area = f64::from(cam.width.max(1)) * f64::from(cam.height.max(1));
    let sigma = cfg.mlesac_sigma_px.max(1e-6);
    let h1: Vec<Vector3<f64>> = p1.iter().map(|p| Vector3::new(p.x, p.y, 1.0)).collect();
    let h2: Vec<Vector3<f64>> = p2.iter().map(|p| Vector3::new(p.x, p.y, 1.0)).collect();
    let mut rng = SplitMix64::new(cfg.seed);
    let mut sample = Vec::with_capacity(8);
    let (mut s1, mut s2): (Vec<Vector2<f64>>, Vec<Vector2<f64>>) = (Vec::with_capacity(8), Vec::with_capacity(8));
    let mut e2 = vec![0.0; n];
    let mut z = Vec::new();
    let mut best: Option<(Matrix3<f64>, f64, Vec<f64>)> = None;
    let mut needed = cfg.max_iterations.max(1);
    let mut iterations = 0;
    let mut last_err = None;
    while iterations < needed {
        iterations += 1;
        rng.sample_distinct(n, 8, &mut sample);
        s1.clear();
        s2.clear();
        s1.extend(sample.iter().map(|&i| p1[i]));
        s2.extend(sample.iter().map(|&i| p2[i]));
        let f = match eight_point(&s1, &s2) {
            Ok(fit) => fit.f,
            Err(err) => {
                last_err = Some(err);
                continue;
            }
        };
        for (v, (a, b)) in e2.iter_mut().zip(h1.iter().zip(&h2)) {
            *v = sampson_sq(&f, a, b);
        }
        let (nll, gamma) = mixture_nll(&e2, sigma, area, &mut z);
        if best.as_ref().is_none_or(|b| nll < b.1) {
            best = Some((f, nll, z.clone()));
            needed = iterations_needed(gamma, 8, cfg.confidence, cfg.max_iterations);
        }
    }
    let Some((f, _, post)) = best else {
        return Err(match last_err {
            Some(PoseError::Degenerate { why, .. }) => PoseError::Degenerate { algorithm: "mlesac", why },
            _ => PoseError::NoSolution { algorithm: "mlesac", why: "no sample gave a fundamental matrix" },
        });
    };
    let inl: Vec<usize> = (0..n).filter(|&i| post[i] > 0.5).collect();
    let (f_refit, weak) = if inl.len() >= 8 {
        let a: Vec<_> = inl.iter().map(|&i| p1[i]).collect();
        let b: Vec<_> = inl.iter().map(|&i| p2[i]).collect();
        eight_point(&a, &b).map(|fit| (fit.f, fit.weak_geometry)).unwrap_or((f, false))
    } else {
        (f, false)
    };
    let sub1: Vec<_> = inl.iter().map(|&i| x1[i]).collect();
    let sub2: Vec<_> = inl.iter().map(|&i| x2[i]).collect();
    let f2 = cam.fx * cam.fy;
    // The likelihood maximised from both the refit and the best sample (in a
    // weak geometry the eight-point refit can start in the wrong valley).
    let sampson_sum = |e: &Matrix3<f64>| sub1.iter().zip(&sub2).map(|(a, b)| sampson_sq(e, a, b)).sum::<f64>();
    let mut e = essential::from_fundamental(&f_refit, cam);
    let mut best_cost = f64::INFINITY;
    for start in [f_refit, f] {
        let e0 = essential::from_fundamental(&start, cam);
        if let Some((r, t, _)) = chirality(&e0, &sub1, &sub2) {
            let (r, t) = refine_sampson(r, t, &sub1, &sub2, 20);
            let cand = skew(&t) * r.matrix();
            let c = sampson_sum(&cand);
            if c < best_cost {
                (e, best_cost) = (cand, c);
            }
        }
    }
    finish_inliers(Algorithm::Mlesac, &e, cam, points, &x1, &x2, &inl, iterations, weak, f2)
}

fn skew(t: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -t.z, t.y, t.z, 0.0, -t.x, -t.y, t.x, 0.0)
}

/// Gauss–Newton (Levenberg damped) on the Sampson errors of `E = [t]×R` over
/// the 5 degrees of freedom of (R, t/|t|).
pub fn refine_sampson(
    mut r: Rotation3<f64>,
    mut t: Vector3<f64>,
    x1: &[Vector3<f64>],
    x2: &[Vector3<f64>],
    iterations: usize,
) -> (Rotation3<f64>, Vector3<f64>) {
    let cost = |r: &Rotation3<f64>, t: &Vector3<f64>| -> f64 {
        let e = skew(t) * r.matrix();
        x1.iter().zip(x2).map(|(a, b)| sampson_sq(&e, a, b)).sum()
    };
    let mut c = cost(&r, &t);
    let mut mu = 1e-6;
    for _ in 0..iterations {
        let e = skew(&t) * r.matrix();
        // Tangent basis of the unit sphere at t.
        let t_n = t.normalize();
        let helper = if t_n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let b1 = t_n.cross(&helper).normalize();
        let b2 = t_n.cross(&b1);
        let tx = skew(&t);
        let d_e: [Matrix3<f64>; 5] = [
            tx * skew(&Vector3::x()) * r.matrix(),
            tx * skew(&Vector3::y()) * r.matrix(),
            tx * skew(&Vector3::z()) * r.matrix(),
            skew(&b1) * r.matrix(),
            skew(&b2) * r.matrix(),
        ];
        let mut jtj = SMatrix::<f64, 5, 5>::zeros();
        let mut jtr = SVector::<f64, 5>::zeros();
        for (a, b) in x1.iter().zip(x2) {
            let ea = e * a;
            let etb = e.tr_mul(b);
            let den = ea.x * ea.x + ea.y * ea.y + etb.x * etb.x + etb.y * etb.y;
            if den <= 0.0 {
                continue;
            }
            let w = 1.0 / den.sqrt();
            let res = b.dot(&ea) * w;
            let j = SVector::<f64, 5>::from_fn(|k, _| b.dot(&(d_e[k] * a)) * w);
            jtj += j * j.transpose();
            jtr += j * res;
        }
        let mut improved = false;
        for _ in 0..6 {
            let damped = jtj + SMatrix::<f64, 5, 5>::from_diagonal(&jtj.diagonal()) * mu;
            let Some(delta) = damped.cholesky().map(|ch| ch.solve(&(-jtr))) else {
                mu *= 10.0;
                continue;
            };
            let r_new = Rotation3::new(Vector3::new(delta[0], delta[1], delta[2])) * r;
            let t_new = (t_n + b1 * delta[3] + b2 * delta[4]).normalize();
            let c_new = cost(&r_new, &t_new);
            if c_new < c {
                (r, t, c) = (r_new, t_new, c_new);
                mu = (mu * 0.1).max(1e-12);
                improved = true;
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (r, t)
}

#[cfg(test)]
mod tests {
    use super::super::synthetic::{angle_deg, two_view};
    use super::super::{Algorithm, estimate_rotation};
    use super::*;

    #[test]
    fn both_loops_are_exact_without_noise_and_reject_outliers() {
        let (cam, mut pts, r, _) = two_view(80, [0.02, -0.01, 0.015], Vector3::new(0.5, 0.2, 2.0), false);
        for alg in [Algorithm::FivePoint, Algorithm::Mlesac] {
            let est = estimate_rotation(alg, &cam, &pts, &RobustConfig::default()).unwrap();
            let err = angle_deg(&est.rotation_cam, &r);
            assert!(err < 1e-8, "{alg:?}: {err}°");
        }
        // A quarter of gross outliers.
        for (i, c) in pts.iter_mut().enumerate().filter(|(i, _)| i % 4 == 0) {
            c.second_px = [(i * 37 % 700) as f64, (i * 53 % 450) as f64];
        }
        for alg in [Algorithm::FivePoint, Algorithm::Mlesac] {
            let est = estimate_rotation(alg, &cam, &pts, &RobustConfig::default()).unwrap();
            let err = angle_deg(&est.rotation_cam, &r);
            // An outlier may land within a pixel of its epipolar line by chance
            // (one does here) and then counts, as in any RANSAC.
            assert!(err < 0.05, "{alg:?} with outliers: {err}°, {:?}", est.quality);
            assert!((60..=62).contains(&est.quality.inliers), "{alg:?}: {:?}", est.quality);
        }
    }

    #[test]
    fn iterations_follow_the_inlier_ratio() {
        assert_eq!(iterations_needed(1.0, 5, 0.999, 1000), 1);
        assert_eq!(iterations_needed(0.0, 5, 0.999, 1000), 1000);
        let n = iterations_needed(0.5, 5, 0.99, 1000);
        assert!((145..=147).contains(&n), "{n}");
    }
}
