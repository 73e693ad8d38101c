//! The simulation's side of the SAA computer's estimation and decision
//! (`saa_computer::DecisionStage`): each filter it returned matched to the
//! intruder it started on and scored against the truth of its capture
//! instant (errors, NEES), for the summary's `saa` block.

use crate::intruder::IntruderTruth;
use estimator::intruder::State;
use nalgebra::Vector3;
use saa_computer::{DecisionReport, SaaStep};
use serde::Serialize;
use std::collections::BTreeMap;

/// The `saa` block of `summary.json`: what the computer did, and how its
/// estimates compared with the truth.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SaaReport {
    #[serde(flatten)]
    pub decision: DecisionReport,
    /// From the first confirmed track to the avoidance decision, s.
    pub detection_to_decision_s: Option<f64>,
    pub intruders: Vec<IntruderEstimate>,
}

/// Per intruder: estimation errors against the truth.
#[derive(Debug, Clone, Default, Serialize)]
pub struct IntruderEstimate {
    pub name: String,
    /// First time a filter on this intruder existed.
    pub first_estimate_t_s: Option<f64>,
    /// |range error| / true range at these times after the first estimate.
    pub range_rel_error_at_s: BTreeMap<String, f64>,
    pub range_error_m: Option<crate::summary::ErrorStats>,
    pub bearing_error_deg: Option<crate::summary::ErrorStats>,
    pub velocity_error_mps: Option<crate::summary::ErrorStats>,
    /// Mean NEES over the filter's life (7 states; consistent ≈ 7).
    pub nees_mean: Option<f64>,
    /// Share of the filter's steps whose NEES lies in the two-sided 95 % χ²
    /// interval of its dimension (a consistent filter: 0.95).
    pub nees_inside_95: Option<f64>,
    pub filters: u32,
}

#[derive(Debug, Default)]
struct Scoring {
    range_err: Vec<f64>,
    bearing_err_deg: Vec<f64>,
    velocity_err: Vec<f64>,
    nees: Vec<f64>,
    nees_inside: u32,
    rel_at: BTreeMap<String, f64>,
}

/// The two-sided 95 % interval of χ² with 7 (our filter) and 6 (an external
/// estimate's position and velocity) degrees of freedom.
const CHI2_95_DOF7: (f64, f64) = (1.690, 16.013);
const CHI2_95_DOF6: (f64, f64) = (1.237, 14.449);

const REPORT_AT_S: [f64; 4] = [5.0, 10.0, 15.0, 20.0];

/// The simulation's side of the estimation: each filter matched to the
/// intruder it started on, its estimates scored against the truth of the
/// capture instant (errors, NEES) for the summary.
#[derive(Debug)]
pub struct SaaScoring {
    intruders: Vec<IntruderEstimate>,
    scoring: Vec<Scoring>,
    /// Filter id → the intruder it was matched to at its start.
    truth_of: BTreeMap<u32, Option<usize>>,
}

impl SaaScoring {
    pub fn new(intruder_names: &[String]) -> Self {
        Self {
            intruders: intruder_names
                .iter()
                .map(|n| IntruderEstimate { name: n.clone(), ..IntruderEstimate::default() })
                .collect(),
            scoring: intruder_names.iter().map(|_| Scoring::default()).collect(),
            truth_of: BTreeMap::new(),
        }
    }

    /// Scores what one step of the SAA computer returned with the truth at its capture.
    pub fn step(
        &mut self,
        t_s: f64,
        step: &SaaStep,
        own_pos: Vector3<f64>,
        own_vel: Vector3<f64>,
        intruders: &[IntruderTruth],
    ) {
        for (id, u_ned) in &step.started {
            let truth = match_truth(u_ned, own_pos, intruders);
            self.truth_of.insert(*id, truth);
            if let Some(iv) = truth.and_then(|k| self.intruders.get_mut(k)) {
                iv.filters += 1;
                iv.first_estimate_t_s.get_or_insert(t_s);
            }
        }
        for f in &step.filters {
            let (first_t_s, th) = (f.first_t_s, &f.threat);
            let Some(k) = self.truth_of.get(&f.id).copied().flatten() else { continue };
            let (Some(it), Some(s)) = (intruders.get(k), self.scoring.get_mut(k)) else { continue };
            let rel = Vector3::from(it.pos_ned_m) - own_pos;
            let vrel = Vector3::from(it.vel_ned_mps) - own_vel;
            let r = rel.norm();
            let err = th.position_ned_m.norm() - r;
            s.range_err.push(err);
            s.bearing_err_deg
                .push(th.position_ned_m.normalize().dot(&rel.normalize()).clamp(-1.0, 1.0).acos().to_degrees());
            s.velocity_err.push((th.velocity_ned_mps - vrel).norm());
            // Our filter over its whole state (the wingspan too); an external
            // estimate over position and velocity.
            let nees = match &f.ekf {
                Some(ekf) => {
                    ekf.nees(&State::from_iterator(rel.iter().chain(vrel.iter()).copied().chain([it.wingspan_m])))
                }
                None => {
                    let e = nalgebra::Vector6::from_iterator(rel.iter().chain(vrel.iter()).copied())
                        - nalgebra::Vector6::from_iterator(
                            th.position_ned_m.iter().chain(th.velocity_ned_mps.iter()).copied(),
                        );
                    th.covariance.try_inverse().map(|pi| (e.transpose() * pi * e)[0])
                }
            };
            if let Some(n) = nees {
                let (lo, hi) = if f.ekf.is_some() { CHI2_95_DOF7 } else { CHI2_95_DOF6 };
                s.nees_inside += u32::from((lo..=hi).contains(&n));
                s.nees.push(n);
            }
            let age = t_s - first_t_s;
            for at in REPORT_AT_S {
                let key = format!("{at:.0}");
                if age >= at - 1e-6 && !s.rel_at.contains_key(&key) {
                    s.rel_at.insert(key, err.abs() / r);
                }
            }
        }
    }

    /// The computer's report with the per-intruder errors beside it, and the
    /// time from the first confirmed track on an intruder to the first
    /// avoidance decision.
    pub fn finish(mut self, decision: DecisionReport, first_confirmed_t_s: Option<f64>) -> SaaReport {
        for (iv, s) in self.intruders.iter_mut().zip(&self.scoring) {
            iv.range_error_m = stats(&s.range_err);
            iv.bearing_error_deg = stats(&s.bearing_err_deg);
            iv.velocity_error_mps = stats(&s.velocity_err);
            iv.nees_mean = (!s.nees.is_empty()).then(|| s.nees.iter().sum::<f64>() / s.nees.len() as f64);
            iv.nees_inside_95 = (!s.nees.is_empty()).then(|| f64::from(s.nees_inside) / s.nees.len() as f64);
            iv.range_rel_error_at_s = s.rel_at.clone();
        }
        let detection_to_decision_s = match (first_confirmed_t_s, decision.first_avoid_t_s) {
            (Some(d), Some(a)) if d <= a => Some(a - d),
            _ => None,
        };
        SaaReport { decision, detection_to_decision_s, intruders: self.intruders }
    }
}

/// Mean (signed), RMS and max |·| of a series.
pub fn stats(v: &[f64]) -> Option<crate::summary::ErrorStats> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    Some(crate::summary::ErrorStats {
        mean: v.iter().sum::<f64>() / n,
        rms: (v.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
        max: v.iter().fold(0.0f64, |m, x| m.max(x.abs())),
    })
}

/// The intruder whose true line of sight is nearest (within 3°) to `u_ned`.
fn match_truth(u_ned: &Vector3<f64>, own_pos: Vector3<f64>, intruders: &[IntruderTruth]) -> Option<usize> {
    intruders
        .iter()
        .enumerate()
        .filter_map(|(k, it)| {
            let los = (Vector3::from(it.pos_ned_m) - own_pos).try_normalize(1e-9)?;
            Some((k, los.dot(&u_ned.normalize()).clamp(-1.0, 1.0).acos()))
        })
        .filter(|(_, a)| *a < 3f64.to_radians())
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}
