//! Collision risk from an intruder estimate (thesis 2.1, Fig 2.1): the
//! predicted closest point of approach of the relative straight-line motion,
//! and the probability that the relative trajectory enters a cylinder (NMAC
//! 500 ft / 100 ft, small-UAS well clear 2000 ft / 250 ft) within a look-ahead,
//! over samples of the estimate's Gaussian. The samples are drawn once from a
//! seeded generator and reused (common random numbers): the probability
//! changes only when the estimate does, and runs are reproducible.

use nalgebra::{SMatrix, SVector, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// A cylinder around the own aircraft.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Volume {
    pub horizontal_m: f64,
    pub vertical_m: f64,
}

impl Volume {
    pub const NMAC: Volume = Volume { horizontal_m: 500.0 * 0.3048, vertical_m: 100.0 * 0.3048 };
    pub const WELL_CLEAR_SUAS: Volume = Volume { horizontal_m: 2000.0 * 0.3048, vertical_m: 250.0 * 0.3048 };

    /// When a relative straight line p + v·t is inside, within [0, horizon]: (entry, exit).
    pub fn violation(&self, p: &Vector3<f64>, v: &Vector3<f64>, horizon_s: f64) -> Option<(f64, f64)> {
        let (t0, t1) = horizontal_interval(p, v, self.horizontal_m)?;
        let (s0, s1) = vertical_interval(p.z, v.z, self.vertical_m)?;
        let (a, b) = (t0.max(s0).max(0.0), t1.min(s1).min(horizon_s));
        (a <= b).then_some((a, b))
    }

    /// max(horizontal / H, vertical / V): below 1 inside the cylinder.
    pub fn normalised_separation(&self, d: &Vector3<f64>) -> f64 {
        (d.x.hypot(d.y) / self.horizontal_m).max(d.z.abs() / self.vertical_m)
    }
}

/// Times when the horizontal distance of p + v·t is below `h`.
fn horizontal_interval(p: &Vector3<f64>, v: &Vector3<f64>, h: f64) -> Option<(f64, f64)> {
    let a = v.x * v.x + v.y * v.y;
    let b = 2.0 * (p.x * v.x + p.y * v.y);
    let c = p.x * p.x + p.y * p.y - h * h;
    if a < 1e-12 {
        return (c < 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let disc = b * b - 4.0 * a * c;
    if disc <= 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    Some(((-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a)))
}

fn vertical_interval(z: f64, vz: f64, v: f64) -> Option<(f64, f64)> {
    if vz.abs() < 1e-12 {
        return (z.abs() < v).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let (a, b) = ((-v - z) / vz, (v - z) / vz);
    Some((a.min(b), a.max(b)))
}

/// `[avoidance.risk]`-style knobs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RiskConfig {
    pub nmac: Volume,
    pub well_clear: Volume,
    /// How far ahead straight-line motion is extrapolated, s.
    pub lookahead_s: f64,
    /// Samples of the estimate for the probabilities.
    pub samples: usize,
    pub seed: u64,
}

impl Default for RiskConfig {
    fn default() -> Self {
        Self { nmac: Volume::NMAC, well_clear: Volume::WELL_CLEAR_SUAS, lookahead_s: 60.0, samples: 500, seed: 7 }
    }
}

/// The risk of one intruder now.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Risk {
    pub range_m: f64,
    /// d‖x‖/dt of the estimate: negative while closing.
    pub range_rate_mps: f64,
    /// Time and separation at the horizontal CPA of the mean estimate (t ≥ 0).
    pub t_cpa_s: f64,
    pub miss_horizontal_m: f64,
    pub miss_vertical_m: f64,
    /// Probability of entering the volume within the look-ahead.
    pub p_nmac: f64,
    pub p_well_clear_loss: f64,
    /// The same within the alert time (the time the own aircraft needs to get away).
    pub p_nmac_soon: f64,
    pub p_well_clear_loss_soon: f64,
    /// When the mean estimate enters the well-clear volume (`None`: it does not within the look-ahead).
    pub t_well_clear_loss_s: Option<f64>,
}

/// Draws the standard-normal samples once.
#[derive(Debug, Clone)]
pub struct RiskAssessor {
    pub cfg: RiskConfig,
    normals: Vec<SVector<f64, 6>>,
}

impl RiskAssessor {
    pub fn new(cfg: RiskConfig) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let normals = (0..cfg.samples)
            .map(|_| {
                SVector::<f64, 6>::from_fn(|_, _| {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    z
                })
            })
            .collect();
        Self { cfg, normals }
    }

    /// Samples of (relative position, relative velocity) from the estimate.
    pub fn samples(
        &self,
        p: &Vector3<f64>,
        v: &Vector3<f64>,
        cov: &SMatrix<f64, 6, 6>,
    ) -> impl Iterator<Item = (Vector3<f64>, Vector3<f64>)> + '_ {
        let l = cholesky_or_diagonal(cov);
        let mean = SVector::<f64, 6>::from_iterator(p.iter().chain(v.iter()).copied());
        self.normals.iter().map(move |z| {
            let s = mean + l * z;
            (s.fixed_rows::<3>(0).into(), s.fixed_rows::<3>(3).into())
        })
    }

    /// The risk now; `alert_s`: the horizon of the `_soon` probabilities.
    pub fn assess(&self, p: &Vector3<f64>, v: &Vector3<f64>, cov: &SMatrix<f64, 6, 6>, alert_s: f64) -> Risk {
        let horizon = self.cfg.lookahead_s;
        let range = p.norm();
        let range_rate = if range > 0.0 { p.dot(v) / range } else { 0.0 };
        let vh2 = v.x * v.x + v.y * v.y;
        let t_cpa = if vh2 > 1e-12 { (-(p.x * v.x + p.y * v.y) / vh2).max(0.0) } else { 0.0 };
        let at = p + v * t_cpa;
        let (mut nmac, mut wc, mut nmac_soon, mut wc_soon) = (0usize, 0usize, 0usize, 0usize);
        let mut n = 0usize;
        for (ps, vs) in self.samples(p, v, cov) {
            n += 1;
            if let Some((t, _)) = self.cfg.nmac.violation(&ps, &vs, horizon) {
                nmac += 1;
                nmac_soon += usize::from(t <= alert_s);
            }
            if let Some((t, _)) = self.cfg.well_clear.violation(&ps, &vs, horizon) {
                wc += 1;
                wc_soon += usize::from(t <= alert_s);
            }
        }
        let n = n.max(1) as f64;
        Risk {
            range_m: range,
            range_rate_mps: range_rate,
            t_cpa_s: t_cpa,
            miss_horizontal_m: at.x.hypot(at.y),
            miss_vertical_m: at.z.abs(),
            p_nmac: nmac as f64 / n,
            p_well_clear_loss: wc as f64 / n,
            p_nmac_soon: nmac_soon as f64 / n,
            p_well_clear_loss_soon: wc_soon as f64 / n,
            t_well_clear_loss_s: self.cfg.well_clear.violation(p, v, horizon).map(|(a, _)| a),
        }
    }
}

/// The lower Cholesky factor; for a covariance that lost definiteness, the
/// square roots of its (clamped) diagonal.
pub(crate) fn cholesky_or_diagonal(cov: &SMatrix<f64, 6, 6>) -> SMatrix<f64, 6, 6> {
    match cov.cholesky() {
        Some(c) => c.l(),
        None => SMatrix::<f64, 6, 6>::from_diagonal(&cov.diagonal().map(|d| d.max(0.0).sqrt())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn head_on_at_the_same_altitude_enters_both_volumes() {
        let p = Vector3::new(2000.0, 0.0, 0.0);
        let v = Vector3::new(-100.0, 0.0, 0.0);
        let (a, b) = Volume::NMAC.violation(&p, &v, 60.0).expect("collision course");
        assert!((a - (2000.0 - 152.4) / 100.0).abs() < 1e-9 && (b - (2000.0 + 152.4) / 100.0).abs() < 1e-9);
        let (a, _) = Volume::WELL_CLEAR_SUAS.violation(&p, &v, 60.0).unwrap();
        assert!((a - (2000.0 - 609.6) / 100.0).abs() < 1e-9);
        // Too far ahead for the look-ahead.
        assert!(Volume::NMAC.violation(&p, &v, 10.0).is_none());
    }

    #[test]
    fn vertical_offset_or_a_miss_keeps_out() {
        let v = Vector3::new(-100.0, 0.0, 0.0);
        assert!(Volume::NMAC.violation(&Vector3::new(2000.0, 0.0, -40.0), &v, 60.0).is_none());
        assert!(Volume::NMAC.violation(&Vector3::new(2000.0, 200.0, 0.0), &v, 60.0).is_none());
        assert!(Volume::WELL_CLEAR_SUAS.violation(&Vector3::new(2000.0, 200.0, 0.0), &v, 60.0).is_some());
        // A climbing intruder passes through the vertical band only briefly.
        let (a, b) =
            Volume::NMAC.violation(&Vector3::new(0.0, 0.0, 100.0), &Vector3::new(0.0, 0.0, -10.0), 60.0).unwrap();
        assert!((a - (100.0 - 30.48) / 10.0).abs() < 1e-9 && (b - (100.0 + 30.48) / 10.0).abs() < 1e-9);
        // Diverging: nothing ahead.
        assert!(Volume::NMAC.violation(&Vector3::new(2000.0, 0.0, 0.0), &-v, 60.0).is_none());
    }

    #[test]
    fn probability_follows_the_uncertainty() {
        let r = RiskAssessor::new(RiskConfig::default());
        let p = Vector3::new(2000.0, 0.0, 0.0);
        let v = Vector3::new(-100.0, 0.0, 0.0);
        let tight = SMatrix::<f64, 6, 6>::identity() * 1e-4;
        let risk = r.assess(&p, &v, &tight, 30.0);
        assert_eq!(risk.p_nmac, 1.0);
        assert!((risk.t_cpa_s - 20.0).abs() < 1e-9 && risk.miss_horizontal_m < 1e-9);
        // A lateral offset of 150 m with σ 150 m across: about half the samples are inside.
        let mut wide = tight;
        wide[(1, 1)] = 150.0f64.powi(2);
        let risk = r.assess(&Vector3::new(2000.0, 152.4, 0.0), &v, &wide, 30.0);
        assert!((risk.p_nmac - 0.5).abs() < 0.08, "{}", risk.p_nmac);
        assert_eq!(risk.t_well_clear_loss_s.map(|t| t > 10.0), Some(true));
        // Same input, same answer (common random numbers).
        assert_eq!(risk, r.assess(&Vector3::new(2000.0, 152.4, 0.0), &v, &wide, 30.0));
    }
}
