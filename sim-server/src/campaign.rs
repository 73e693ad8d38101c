//! Campaign metrics over a suite's runs: NMAC probability with and without
//! avoidance and their risk ratio, well-clear loss, alert and avoidance
//! rates, the detection-range distribution and estimation errors — each with
//! a 95 % interval. Computed from the per-run records alone, in index order,
//! so that shards merged give exactly the numbers of an unsharded run.

use serde::{Deserialize, Serialize};

/// What a suite keeps of one run (`runs.jsonl`, one per line).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub index: usize,
    pub id: String,
    pub scenario: String,
    /// The run's encounter without the equipage: runs sharing it pair up
    /// for the risk ratio.
    pub group: String,
    pub seed: u64,
    /// Avoidance flown (equipped) or not.
    pub avoidance: bool,
    pub fidelity: String,
    /// Index in the generated encounter set, if it came from one.
    pub encounter: Option<usize>,
    /// Its importance weight, where the encounter set has them (MIT LL sets).
    #[serde(default)]
    pub weight: Option<f64>,
    pub passed: bool,
    pub failures: Vec<String>,
    /// The run could not start or died (scenario error, FDM failure).
    pub error: Option<String>,
    pub nmac: bool,
    /// ASTM F3442's well clear (the scenario's `criteria.well_clear_*`).
    pub well_clear_lost: bool,
    /// Every well-clear definition's loss (`astm_f3442`, `do365b_noncooperative`, `do365_phase1`).
    #[serde(default)]
    pub well_clear: Vec<WellClearRecord>,
    /// The SAA reached the traffic level (an alert), and began an avoidance manoeuvre.
    pub alerted: bool,
    pub avoided: bool,
    pub min_separation_3d_m: Option<f64>,
    pub min_separation_horizontal_m: Option<f64>,
    pub min_separation_vertical_m: Option<f64>,
    pub first_detection_t_s: Option<f64>,
    pub first_detection_range_m: Option<f64>,
    pub detection_to_decision_s: Option<f64>,
    /// |range error| / range at 10 s and 20 s after the first estimate.
    pub range_rel_error_10s: Option<f64>,
    pub range_rel_error_20s: Option<f64>,
    pub simulated_s: f64,
    pub telemetry_sha256: Option<String>,
    /// Wall time: reported, never part of the metrics (they must not depend on the machine).
    pub wall_s: f64,
    /// A rendered-fidelity reference run of an encounter the suite also runs
    /// at measurement fidelity: compared, not counted in the metrics.
    #[serde(default)]
    pub reference: bool,
}

/// Loss of well clear under one definition, in a run record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WellClearRecord {
    pub definition: String,
    pub lost: bool,
    /// Where lost: how long before the loss the SAA first alerted (traffic), s
    /// (negative: after it; null: no alert).
    pub alert_lead_s: Option<f64>,
}

/// A proportion with its Wilson 95 % score interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Proportion {
    pub count: usize,
    pub n: usize,
    pub p: Option<f64>,
    pub ci95: Option<[f64; 2]>,
}

const Z95: f64 = 1.959_963_984_540_054;

impl Proportion {
    pub fn new(count: usize, n: usize) -> Self {
        if n == 0 {
            return Self { count, n, p: None, ci95: None };
        }
        let (k, n_f) = (count as f64, n as f64);
        let p = k / n_f;
        let z2 = Z95 * Z95;
        let centre = (p + z2 / (2.0 * n_f)) / (1.0 + z2 / n_f);
        let half = Z95 / (1.0 + z2 / n_f) * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt();
        Self { count, n, p: Some(p), ci95: Some([(centre - half).max(0.0), (centre + half).min(1.0)]) }
    }
}

/// P(NMAC | equipped) / P(NMAC | unequipped) with the Katz log interval
/// (0.5 added to every cell when one of them is zero, the usual correction).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RiskRatio {
    pub ratio: Option<f64>,
    pub ci95: Option<[f64; 2]>,
    pub method: String,
}

pub fn risk_ratio(equipped: &Proportion, unequipped: &Proportion) -> RiskRatio {
    let method = "Katz log interval, +0.5 per cell when a cell is zero".to_owned();
    let (a, n1, c, n2) = (equipped.count as f64, equipped.n as f64, unequipped.count as f64, unequipped.n as f64);
    if n1 == 0.0 || n2 == 0.0 || (c == 0.0 && a == 0.0) {
        return RiskRatio { ratio: None, ci95: None, method };
    }
    let ratio = (c > 0.0).then(|| (a / n1) / (c / n2));
    let zero = a == 0.0 || c == 0.0 || a == n1 || c == n2;
    let (a, n1, c, n2) = if zero { (a + 0.5, n1 + 1.0, c + 0.5, n2 + 1.0) } else { (a, n1, c, n2) };
    let log_rr = ((a / n1) / (c / n2)).ln();
    let se = (1.0 / a - 1.0 / n1 + 1.0 / c - 1.0 / n2).sqrt();
    RiskRatio { ratio, ci95: Some([(log_rr - Z95 * se).exp(), (log_rr + Z95 * se).exp()]), method }
}

/// A sample's mean with a normal 95 % interval, and its quantiles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub n: usize,
    pub mean: Option<f64>,
    pub mean_ci95: Option<[f64; 2]>,
    pub p10: Option<f64>,
    pub median: Option<f64>,
    pub p90: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

/// Linear-interpolated quantile of sorted values.
fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    Some(sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64))
}

impl Sample {
    pub fn new(values: impl IntoIterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let mean = (n > 0).then(|| v.iter().sum::<f64>() / n as f64);
        let mean_ci95 = match (mean, n) {
            (Some(m), n) if n >= 2 => {
                let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
                let half = Z95 * (var / n as f64).sqrt();
                Some([m - half, m + half])
            }
            _ => None,
        };
        Self {
            n,
            mean,
            mean_ci95,
            p10: quantile(&v, 0.1),
            median: quantile(&v, 0.5),
            p90: quantile(&v, 0.9),
            min: v.first().copied(),
            max: v.last().copied(),
        }
    }
}

/// One equipage's numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Arm {
    pub runs: usize,
    pub nmac: Proportion,
    pub well_clear_loss: Proportion,
    pub alert: Proportion,
    pub avoid: Proportion,
    pub min_separation_3d_m: Sample,
    pub detection_range_m: Sample,
    pub detection_to_decision_s: Sample,
    pub range_rel_error_10s: Sample,
    pub range_rel_error_20s: Sample,
}

impl Arm {
    fn new(runs: &[&RunRecord]) -> Self {
        let n = runs.len();
        let count = |f: fn(&RunRecord) -> bool| runs.iter().filter(|r| f(r)).count();
        Self {
            runs: n,
            nmac: Proportion::new(count(|r| r.nmac), n),
            well_clear_loss: Proportion::new(count(|r| r.well_clear_lost), n),
            alert: Proportion::new(count(|r| r.alerted), n),
            avoid: Proportion::new(count(|r| r.avoided), n),
            min_separation_3d_m: Sample::new(runs.iter().filter_map(|r| r.min_separation_3d_m)),
            detection_range_m: Sample::new(runs.iter().filter_map(|r| r.first_detection_range_m)),
            detection_to_decision_s: Sample::new(runs.iter().filter_map(|r| r.detection_to_decision_s)),
            range_rel_error_10s: Sample::new(runs.iter().filter_map(|r| r.range_rel_error_10s)),
            range_rel_error_20s: Sample::new(runs.iter().filter_map(|r| r.range_rel_error_20s)),
        }
    }
}

/// A histogram with fixed bins.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    pub bin_width: f64,
    /// (bin start, count), ascending, bins with counts only.
    pub bins: Vec<(f64, usize)>,
}

impl Histogram {
    pub fn new(values: impl IntoIterator<Item = f64>, bin_width: f64) -> Self {
        let mut counts = std::collections::BTreeMap::<i64, usize>::new();
        for v in values.into_iter().filter(|v| v.is_finite()) {
            *counts.entry((v / bin_width).floor() as i64).or_default() += 1;
        }
        Self { bin_width, bins: counts.into_iter().map(|(k, c)| (k as f64 * bin_width, c)).collect() }
    }
}

/// The `metrics` block of suite.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignMetrics {
    /// Runs behind the metrics (the rendered references not counted).
    pub runs: usize,
    /// Rendered reference runs (`agreement`).
    pub references: usize,
    /// Verdicts over every run, references included.
    pub passed: usize,
    pub failed: usize,
    /// Runs that could not start or died.
    pub errors: usize,
    pub equipped: Arm,
    pub unequipped: Arm,
    /// Encounters flown both ways.
    pub paired_encounters: usize,
    pub risk_ratio: RiskRatio,
    /// Of the paired encounters: NMAC unequipped and avoided equipped, and
    /// the other way round (induced); NMAC both ways (unresolved).
    pub nmac_resolved: usize,
    pub nmac_induced: usize,
    #[serde(default)]
    pub nmac_unresolved: usize,
    pub detection_range_histogram_m: Histogram,
    pub min_separation_histogram_m: Histogram,
    /// Rendered reference runs against their measurement-fidelity twins.
    pub agreement: Option<Agreement>,
    /// Importance-weighted estimates, where every paired encounter has a weight
    /// (MIT LL encounter sets): those of the nominal airspace.
    #[serde(default)]
    pub weighted: Option<Weighted>,
}

/// A weighted rate (Σ w·x / Σ w) with its bootstrap 95 % interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightedRate {
    pub p: f64,
    pub ci95: [f64; 2],
    /// Encounters where it happened (unweighted).
    pub count: usize,
}

/// A weighted risk ratio (equipped / unequipped) with its bootstrap 95 % interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightedRatio {
    pub ratio: Option<f64>,
    pub ci95: Option<[f64; 2]>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Weighted {
    /// Paired encounters behind the estimates.
    pub encounters: usize,
    /// (Σ w)² / Σ w²: how many unweighted encounters the estimates are worth.
    pub effective_encounters: f64,
    pub nmac_equipped: WeightedRate,
    pub nmac_unequipped: WeightedRate,
    pub well_clear_loss_equipped: WeightedRate,
    pub well_clear_loss_unequipped: WeightedRate,
    pub risk_ratio_nmac: WeightedRatio,
    pub risk_ratio_well_clear: WeightedRatio,
    /// Each well-clear definition (ASTM F3442, DO-365B non-cooperative, DO-365 Phase I).
    #[serde(default)]
    pub well_clear: Vec<WeightedWellClear>,
    pub method: String,
}

/// One well-clear definition's weighted loss rates, and how early the SAA
/// alerted before the unequipped losses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightedWellClear {
    pub definition: String,
    pub equipped: WeightedRate,
    pub unequipped: WeightedRate,
    pub risk_ratio: WeightedRatio,
    /// Over the unequipped losses (unweighted): loss time − first alert time, s.
    pub alert_lead_s: Sample,
    /// Unequipped losses with no alert before the end of the run.
    pub losses_without_alert: usize,
    /// Of the paired encounters (unweighted): lost unequipped and kept
    /// equipped (resolved), lost both ways (unresolved), kept unequipped and
    /// lost equipped (induced: the manoeuvre caused it).
    #[serde(default)]
    pub resolved: usize,
    #[serde(default)]
    pub unresolved: usize,
    #[serde(default)]
    pub induced: usize,
}

const BOOTSTRAP_RESAMPLES: usize = 2000;

/// Weighted estimates over paired encounters (equipped, unequipped), with
/// percentile intervals from a paired bootstrap over encounters (a fixed
/// seed: the same records give the same intervals, merged or not).
fn weighted(pairs: &[(&RunRecord, &RunRecord)]) -> Option<Weighted> {
    use rand::{RngExt, SeedableRng};
    // The definitions every equipped record has, in its order (older records: none).
    let definitions: Vec<String> =
        pairs.first().map(|(e, _)| e.well_clear.iter().map(|w| w.definition.clone()).collect()).unwrap_or_default();
    let lost = |r: &RunRecord, d: &str| r.well_clear.iter().any(|w| w.definition == d && w.lost);
    // Per encounter: its weight and the indicators (NMAC eq/un, ASTM LoWC eq/un, then each definition eq/un).
    let rows: Vec<(f64, Vec<bool>)> = pairs
        .iter()
        .map(|(e, u)| {
            let mut x = vec![e.nmac, u.nmac, e.well_clear_lost, u.well_clear_lost];
            for d in &definitions {
                x.extend([lost(e, d), lost(u, d)]);
            }
            Some((e.weight?, x))
        })
        .collect::<Option<_>>()?;
    if rows.is_empty() {
        return None;
    }
    let columns = rows[0].1.len();
    let estimate = |sample: &mut dyn Iterator<Item = usize>| {
        let mut sums = vec![0.0; columns + 1];
        for i in sample {
            let (w, x) = &rows[i];
            sums[0] += w;
            for k in 0..columns {
                sums[k + 1] += if x[k] { *w } else { 0.0 };
            }
        }
        sums[1..].iter().map(|v| v / sums[0]).collect::<Vec<f64>>()
    };
    let point = estimate(&mut (0..rows.len()));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5aa_b007);
    let n = rows.len();
    let boots: Vec<Vec<f64>> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            let picks: Vec<usize> = (0..n).map(|_| rng.random_range(0..n)).collect();
            estimate(&mut picks.into_iter())
        })
        .collect();
    let interval = |values: Vec<f64>| -> Option<[f64; 2]> {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.len() < BOOTSTRAP_RESAMPLES / 2 {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Some([at(0.025), at(0.975)])
    };
    let (sw, sw2) = rows.iter().fold((0.0, 0.0), |(a, b), r| (a + r.0, b + r.0 * r.0));
    let effective = sw * sw / sw2;
    let count = |k: usize| rows.iter().filter(|r| r.1[k]).count();
    let rate = |k: usize| WeightedRate {
        p: point[k],
        // No event at all: the bootstrap has nothing to resample; the upper bound
        // is the exact (Clopper–Pearson) one for 0 of the effective number.
        ci95: if count(k) == 0 {
            [0.0, 1.0 - 0.025_f64.powf(1.0 / effective)]
        } else {
            interval(boots.iter().map(|b| b[k]).collect()).unwrap_or([point[k], point[k]])
        },
        count: count(k),
    };
    // A ratio with no events on either side has no bootstrap interval.
    let ratio = |eq: usize, un: usize| WeightedRatio {
        ratio: (point[un] > 0.0).then(|| point[eq] / point[un]),
        ci95: (count(eq) > 0 && count(un) > 0)
            .then(|| interval(boots.iter().filter(|b| b[un] > 0.0).map(|b| b[eq] / b[un]).collect()))
            .flatten(),
    };
    let well_clear = definitions
        .iter()
        .enumerate()
        .map(|(j, d)| {
            let (eq, un) = (4 + 2 * j, 5 + 2 * j);
            // The unequipped run's SAA still alerts (it only does not fly): how
            // long before the loss it saw the traffic.
            let leads: Vec<Option<f64>> = pairs
                .iter()
                .filter_map(|(_, u)| u.well_clear.iter().find(|w| w.definition == *d && w.lost))
                .map(|w| w.alert_lead_s)
                .collect();
            WeightedWellClear {
                definition: d.clone(),
                equipped: rate(eq),
                unequipped: rate(un),
                risk_ratio: ratio(eq, un),
                alert_lead_s: Sample::new(leads.iter().flatten().copied()),
                losses_without_alert: leads.iter().filter(|l| l.is_none()).count(),
                resolved: rows.iter().filter(|r| r.1[un] && !r.1[eq]).count(),
                unresolved: rows.iter().filter(|r| r.1[un] && r.1[eq]).count(),
                induced: rows.iter().filter(|r| !r.1[un] && r.1[eq]).count(),
            }
        })
        .collect();
    Some(Weighted {
        encounters: n,
        effective_encounters: effective,
        nmac_equipped: rate(0),
        nmac_unequipped: rate(1),
        well_clear_loss_equipped: rate(2),
        well_clear_loss_unequipped: rate(3),
        risk_ratio_nmac: ratio(0, 1),
        risk_ratio_well_clear: ratio(2, 3),
        well_clear,
        method: format!(
            "self-normalised importance weights (Σ w·x / Σ w) over paired encounters; percentile intervals from \
             {BOOTSTRAP_RESAMPLES} paired bootstrap resamples of the encounters (fixed seed); a rate with no event: \
             [0, Clopper–Pearson upper bound for 0 of the effective number]; a ratio with no event on a side: no interval"
        ),
    })
}

/// How measurement fidelity agrees with the rendered chain on the same encounters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Agreement {
    pub pairs: usize,
    pub nmac_agree: usize,
    pub well_clear_agree: usize,
    pub alert_agree: usize,
    /// (measurement − rendered) / rendered first-detection range.
    pub detection_range_rel_diff: Sample,
    /// measurement − rendered minimum 3-D separation, m.
    pub min_separation_diff_m: Sample,
    pub rows: Vec<AgreementRow>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgreementRow {
    pub group: String,
    pub avoidance: bool,
    /// [rendered, measurement].
    pub detection_range_m: [Option<f64>; 2],
    pub detection_t_s: [Option<f64>; 2],
    pub min_separation_3d_m: [Option<f64>; 2],
    pub nmac: [bool; 2],
    pub well_clear_lost: [bool; 2],
    pub alerted: [bool; 2],
}

fn agreement(records: &[RunRecord]) -> Option<Agreement> {
    let rows: Vec<AgreementRow> = records
        .iter()
        .filter(|r| r.reference && r.error.is_none())
        .filter_map(|rend| {
            let meas = records.iter().find(|m| {
                !m.reference && m.error.is_none() && m.group == rend.group && m.avoidance == rend.avoidance
            })?;
            Some(AgreementRow {
                group: rend.group.clone(),
                avoidance: rend.avoidance,
                detection_range_m: [rend.first_detection_range_m, meas.first_detection_range_m],
                detection_t_s: [rend.first_detection_t_s, meas.first_detection_t_s],
                min_separation_3d_m: [rend.min_separation_3d_m, meas.min_separation_3d_m],
                nmac: [rend.nmac, meas.nmac],
                well_clear_lost: [rend.well_clear_lost, meas.well_clear_lost],
                alerted: [rend.alerted, meas.alerted],
            })
        })
        .collect();
    if rows.is_empty() {
        return None;
    }
    Some(Agreement {
        pairs: rows.len(),
        nmac_agree: rows.iter().filter(|r| r.nmac[0] == r.nmac[1]).count(),
        well_clear_agree: rows.iter().filter(|r| r.well_clear_lost[0] == r.well_clear_lost[1]).count(),
        alert_agree: rows.iter().filter(|r| r.alerted[0] == r.alerted[1]).count(),
        detection_range_rel_diff: Sample::new(rows.iter().filter_map(|r| match r.detection_range_m {
            [Some(a), Some(b)] if a > 0.0 => Some((b - a) / a),
            _ => None,
        })),
        min_separation_diff_m: Sample::new(rows.iter().filter_map(|r| match r.min_separation_3d_m {
            [Some(a), Some(b)] => Some(b - a),
            _ => None,
        })),
        rows,
    })
}

pub fn compute(all: &[RunRecord]) -> CampaignMetrics {
    let records: Vec<&RunRecord> = all.iter().filter(|r| !r.reference).collect();
    let ok: Vec<&RunRecord> = records.iter().copied().filter(|r| r.error.is_none()).collect();
    let equipped: Vec<&RunRecord> = ok.iter().copied().filter(|r| r.avoidance).collect();
    let unequipped: Vec<&RunRecord> = ok.iter().copied().filter(|r| !r.avoidance).collect();
    let eq = Arm::new(&equipped);
    let un = Arm::new(&unequipped);
    let mut by_group = std::collections::BTreeMap::<&str, (Option<&RunRecord>, Option<&RunRecord>)>::new();
    for r in &ok {
        let e = by_group.entry(r.group.as_str()).or_default();
        if r.avoidance {
            e.0 = Some(r);
        } else {
            e.1 = Some(r);
        }
    }
    let pairs: Vec<(&RunRecord, &RunRecord)> = by_group.values().filter_map(|(a, b)| Some(((*a)?, (*b)?))).collect();
    CampaignMetrics {
        runs: records.len(),
        references: all.len() - records.len(),
        passed: all.iter().filter(|r| r.passed).count(),
        failed: all.iter().filter(|r| !r.passed).count(),
        errors: all.iter().filter(|r| r.error.is_some()).count(),
        risk_ratio: risk_ratio(&eq.nmac, &un.nmac),
        equipped: eq,
        unequipped: un,
        paired_encounters: pairs.len(),
        nmac_resolved: pairs.iter().filter(|(e, u)| u.nmac && !e.nmac).count(),
        nmac_induced: pairs.iter().filter(|(e, u)| e.nmac && !u.nmac).count(),
        nmac_unresolved: pairs.iter().filter(|(e, u)| e.nmac && u.nmac).count(),
        detection_range_histogram_m: Histogram::new(ok.iter().filter_map(|r| r.first_detection_range_m), 250.0),
        min_separation_histogram_m: Histogram::new(ok.iter().filter_map(|r| r.min_separation_3d_m), 50.0),
        agreement: agreement(all),
        weighted: weighted(&pairs),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_published_values() {
        // Newcombe (1998), Table I: 15/148 → 0.0624…0.1605; 0/20 → 0…0.1611.
        let p = Proportion::new(15, 148);
        let [lo, hi] = p.ci95.unwrap();
        assert!((lo - 0.0624).abs() < 5e-4 && (hi - 0.1605).abs() < 5e-4, "{lo} {hi}");
        let [lo, hi] = Proportion::new(0, 20).ci95.unwrap();
        assert!(lo == 0.0 && (hi - 0.1611).abs() < 5e-4, "{hi}");
        assert_eq!(Proportion::new(0, 0).p, None);
    }

    #[test]
    fn risk_ratio_with_and_without_zero_cells() {
        // 10/100 vs 40/100: RR 0.25, Katz: exp(ln 0.25 ± 1.96 √(1/10 − 1/100 + 1/40 − 1/100)) = 0.1325…0.4718.
        let rr = risk_ratio(&Proportion::new(10, 100), &Proportion::new(40, 100));
        assert!((rr.ratio.unwrap() - 0.25).abs() < 1e-12);
        let [lo, hi] = rr.ci95.unwrap();
        assert!((lo - 0.1325).abs() < 2e-4 && (hi - 0.4718).abs() < 2e-4, "{lo} {hi}");
        // No equipped NMAC: the ratio is 0, the interval comes from the corrected cells.
        let rr = risk_ratio(&Proportion::new(0, 100), &Proportion::new(60, 100));
        assert_eq!(rr.ratio, Some(0.0));
        let [lo, hi] = rr.ci95.unwrap();
        assert!(lo > 0.0 && lo < 0.01 && hi > 0.05 && hi < 0.2, "{lo} {hi}");
        // Nothing to compare.
        assert_eq!(risk_ratio(&Proportion::new(0, 10), &Proportion::new(0, 10)).ratio, None);
    }

    fn record(index: usize, group: &str, avoidance: bool, nmac: bool) -> RunRecord {
        RunRecord {
            index,
            id: format!("{index}"),
            scenario: group.into(),
            group: group.into(),
            seed: 1,
            avoidance,
            fidelity: "measurement".into(),
            encounter: None,
            weight: None,
            well_clear: Vec::new(),
            passed: !nmac,
            failures: vec![],
            error: None,
            nmac,
            well_clear_lost: nmac,
            alerted: avoidance,
            avoided: avoidance,
            min_separation_3d_m: Some(if nmac { 20.0 } else { 300.0 }),
            min_separation_horizontal_m: None,
            min_separation_vertical_m: None,
            first_detection_t_s: Some(10.0),
            first_detection_range_m: Some(1500.0 + index as f64),
            detection_to_decision_s: None,
            range_rel_error_10s: None,
            range_rel_error_20s: None,
            simulated_s: 60.0,
            telemetry_sha256: None,
            wall_s: index as f64,
            reference: false,
        }
    }

    #[test]
    fn pairs_and_resolved_nmacs_are_counted() {
        let recs = vec![
            record(0, "a", true, false),
            record(1, "a", false, true),
            record(2, "b", true, true),
            record(3, "b", false, false),
            record(4, "c", true, false),
            record(5, "c", false, true),
        ];
        let m = compute(&recs);
        assert_eq!(m.paired_encounters, 3);
        assert_eq!((m.nmac_resolved, m.nmac_induced), (2, 1));
        assert_eq!((m.equipped.nmac.count, m.unequipped.nmac.count), (1, 2));
        assert!((m.risk_ratio.ratio.unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(m.failed, 3);
        // Wall time never enters the metrics.
        let mut other = recs.clone();
        for r in &mut other {
            r.wall_s += 100.0;
        }
        assert_eq!(compute(&other), m);
    }

    #[test]
    fn sample_quantiles() {
        let s = Sample::new([5.0, 1.0, 3.0, 2.0, 4.0]);
        assert_eq!((s.median, s.min, s.max, s.mean), (Some(3.0), Some(1.0), Some(5.0), Some(3.0)));
        assert!((s.p10.unwrap() - 1.4).abs() < 1e-12);
        let h = Histogram::new([10.0, 260.0, 240.0, 499.0], 250.0);
        assert_eq!(h.bins, vec![(0.0, 2), (250.0, 2)]);
    }

    #[test]
    fn weighted_rates_and_ratios_are_the_weighted_sums() {
        // Four encounters, each flown both ways: weights 1, 3, 0.5, 0.5.
        let mut all = Vec::new();
        let cases = [(1.0, false, true), (3.0, true, true), (0.5, false, false), (0.5, false, true)];
        for (k, (w, nmac_eq, nmac_un)) in cases.into_iter().enumerate() {
            let g = format!("e{k}");
            let mut e = record(2 * k, &g, true, nmac_eq);
            let mut u = record(2 * k + 1, &g, false, nmac_un);
            e.weight = Some(w);
            u.weight = Some(w);
            u.well_clear_lost = true;
            all.extend([e, u]);
        }
        let m = compute(&all);
        let w = m.weighted.expect("every pair has a weight");
        assert_eq!(w.encounters, 4);
        // Σw = 5: unequipped NMAC weight 4.5, equipped 3.
        assert!((w.nmac_unequipped.p - 0.9).abs() < 1e-12);
        assert!((w.nmac_equipped.p - 0.6).abs() < 1e-12);
        assert!((w.risk_ratio_nmac.ratio.unwrap() - 0.6 / 0.9).abs() < 1e-12);
        assert_eq!(w.well_clear_loss_unequipped.p, 1.0);
        // The helper loses well clear with every NMAC.
        assert!((w.well_clear_loss_equipped.p - 0.6).abs() < 1e-12);
        assert!((w.effective_encounters - 25.0 / 10.5).abs() < 1e-12);
        let [lo, hi] = w.nmac_equipped.ci95;
        assert!((0.0..=0.6).contains(&lo) && (0.6..=1.0).contains(&hi), "{lo} {hi}");
        // The same records give the same intervals (the bootstrap's seed is fixed).
        assert_eq!(compute(&all).weighted, Some(w));
        // Per definition: the records' own losses and alert leads.
        let mut with_defs = all.clone();
        for r in &mut with_defs {
            let lost = !r.avoidance;
            r.well_clear = vec![
                WellClearRecord { definition: "wide".into(), lost, alert_lead_s: lost.then_some(20.0) },
                WellClearRecord { definition: "never".into(), lost: false, alert_lead_s: None },
            ];
        }
        let w = compute(&with_defs).weighted.unwrap();
        let names: Vec<&str> = w.well_clear.iter().map(|d| d.definition.as_str()).collect();
        assert_eq!(names, ["wide", "never"]);
        assert_eq!((w.well_clear[0].unequipped.p, w.well_clear[0].equipped.p), (1.0, 0.0));
        assert_eq!(w.well_clear[0].risk_ratio.ratio, Some(0.0));
        assert_eq!(w.well_clear[0].alert_lead_s.median, Some(20.0));
        assert_eq!(w.well_clear[1].risk_ratio.ratio, None);
        let counts = |d: &WeightedWellClear| (d.resolved, d.unresolved, d.induced);
        assert_eq!(counts(&w.well_clear[0]), (4, 0, 0));
        assert_eq!(counts(&w.well_clear[1]), (0, 0, 0));
        // Lost both ways in one encounter, lost only equipped in another.
        let mut mixed = with_defs.clone();
        for (k, r) in mixed.iter_mut().enumerate() {
            if k < 2 || (k / 2 == 1 && r.avoidance) {
                r.well_clear[0].lost = true;
            }
            if k / 2 == 1 && !r.avoidance {
                r.well_clear[0].lost = false;
            }
        }
        let w = compute(&mixed).weighted.unwrap();
        assert_eq!(counts(&w.well_clear[0]), (2, 1, 1));
        // Without weights there is no weighted block.
        let unweighted: Vec<RunRecord> = all.iter().cloned().map(|r| RunRecord { weight: None, ..r }).collect();
        assert_eq!(compute(&unweighted).weighted, None);
    }
}
