//! Monte Carlo consistency of the intruder EKF.
//!
//! 1. Over 40 disjoint blocks of 100 encounters drawn from the filter's own
//!    model (its velocity and wingspan priors, its process and measurement
//!    noise), a block's time-averaged mean NEES lies in the 95 % χ² interval
//!    of 100 runs for a consistent filter with probability ≥ 95 % (≥, since
//!    averaging over time narrows it): at most 6 of 40 may fail (a
//!    consistent filter fails that with probability 0.3 %, Binomial(40,
//!    0.05) ≥ 7); and at each time the block mean is inside the interval
//!    95 % of the time for a Gaussian filter: at least 90 % over all blocks and
//!    times (the rest of the nonlinearity's tails; one block's times are
//!    strongly correlated, so no bound per block is asserted, only printed).
//! 2. None of 10 000 such runs diverges (time-mean NEES above 50).
//! 3. The 90° collision-course crossing (100 runs): its range error at 20 s
//!    after first detection, the improvement an own altitude change brings,
//!    and the avoider's ranging doublet at the issue's ≤ 10 %. Its NEES sits a
//!    little above the interval: the geometry is fixed, so the velocity
//!    prior's error is the same in every run (the closing speed is 58 m/s,
//!    the prior's mean 15 m/s), and only a bound is asserted.

use estimator::IntruderEkfConfig;
use estimator::synthetic::{EncounterSpec, MonteCarlo, nees_interval};

fn model_drawn() -> EncounterSpec {
    EncounterSpec { from_filter_prior: true, ..EncounterSpec::default() }
}

#[test]
fn the_filter_is_consistent_over_forty_seed_blocks() {
    let cfg = IntruderEkfConfig::default();
    let (lo, hi) = nees_interval(estimator::intruder::STATE_DIM, 100);
    let blocks: Vec<MonteCarlo> =
        (0..40).map(|b| MonteCarlo::run(&model_drawn(), &cfg, 100, 1_000_000 + b * 100)).collect();
    let failed = blocks.iter().filter(|m| !(m.overall_mean_nees > lo && m.overall_mean_nees < hi)).count();
    let inside = blocks.iter().map(|m| m.inside_fraction).sum::<f64>() / blocks.len() as f64;
    let worst = blocks.iter().map(|m| m.inside_fraction).fold(1.0, f64::min);
    let means: Vec<String> = blocks.iter().map(|m| format!("{:.2}", m.overall_mean_nees)).collect();
    println!(
        "{failed} of 40 blocks outside [{lo:.2}, {hi:.2}]; times inside {:.1} % (worst block {:.1} %); block means {}",
        inside * 100.0,
        worst * 100.0,
        means.join(" ")
    );
    assert!(failed <= 6, "{failed} of 40 blocks failed (a consistent filter: ~2)");
    assert!(inside >= 0.90, "times inside {inside}");
}

/// With the rendered loop's attitude errors (tilt σ 0.45°, heading σ 2°: a
/// slowly drifting bias on every line of sight, the filter's own model of it)
/// the filter stays near consistent: 20 blocks of 100, each block's mean NEES
/// below 1.25 × the interval's top (the bias's nonlinearity leaves it a
/// little over-confident: `nees_blocks 100 1 --attitude` has 23 of 100 blocks
/// above the interval, median block 7.51).
#[test]
fn the_line_of_sight_bias_keeps_the_filter_near_consistent() {
    let cfg = IntruderEkfConfig::default();
    let spec = EncounterSpec {
        attitude_sigma_rad: 0.45f64.to_radians(),
        heading_sigma_rad: 2f64.to_radians(),
        ..model_drawn()
    };
    let (_, hi) = nees_interval(estimator::intruder::STATE_DIM, 100);
    let means: Vec<f64> =
        (0..20).map(|b| MonteCarlo::run(&spec, &cfg, 100, 3_000_000 + b * 100).overall_mean_nees).collect();
    println!("block means with the attitude bias: {means:.2?}");
    assert!(means.iter().all(|m| *m < 1.25 * hi), "{means:?}");
}

#[test]
fn none_of_ten_thousand_runs_diverges() {
    let cfg = IntruderEkfConfig::default();
    let spec = model_drawn();
    let mut worst = (0.0, 0);
    for block in 0..100u64 {
        let first = 2_000_000 + block * 100;
        for (mean, seed) in MonteCarlo::run(&spec, &cfg, 100, first).run_mean_nees.into_iter().zip(first..) {
            assert!(mean.is_finite(), "seed {seed}: NEES {mean}");
            if mean > worst.0 {
                worst = (mean, seed);
            }
        }
    }
    println!("worst time-mean NEES of 10 000 runs: {:.1} (seed {})", worst.0, worst.1);
    assert!(worst.0 <= 50.0, "seed {} diverged: time-mean NEES {}", worst.1, worst.0);
}

#[test]
fn crossing_encounters_stay_near_consistent_and_an_altitude_change_brings_the_range_error_to_target() {
    let cfg = IntruderEkfConfig::default();
    let crossing = EncounterSpec::default();
    let mc = MonteCarlo::run(&crossing, &cfg, 100, 1);
    let (lo, hi) = mc.interval;
    println!(
        "crossing 90°: mean NEES {:.2} in [{lo:.2}, {hi:.2}], {:.0} % of times inside; range error RMS at 20 s {:.1} %",
        mc.overall_mean_nees,
        mc.inside_fraction * 100.0,
        mc.rel_range_error_at(20.0).unwrap_or(f64::NAN) * 100.0
    );
    assert!(mc.overall_mean_nees > lo && mc.overall_mean_nees < 1.25 * hi, "mean NEES {}", mc.overall_mean_nees);
    let at20 = mc.rel_range_error_at(20.0).expect("runs last 25 s");
    assert!(at20.is_finite() && at20 < 0.2, "range error RMS at 20 s {at20}");

    // Remedy (thesis 4.1): a small altitude change — 50 m at 5 m/s from 2 s on.
    let climb = EncounterSpec { own_climb: vec![(2.0, 5.0, 10.0)], ..crossing };
    let mc_climb = MonteCarlo::run(&climb, &cfg, 100, 1);
    let climb15 = mc_climb.rel_range_error_at(15.0).unwrap_or(f64::NAN);
    let base15 = mc.rel_range_error_at(15.0).unwrap_or(f64::NAN);
    println!(
        "with a 50 m climb: range error RMS at 15 s {:.1} % (level: {:.1} %), mean NEES {:.2}",
        climb15 * 100.0,
        base15 * 100.0,
        mc_climb.overall_mean_nees
    );
    assert!(climb15 < 0.75 * base15, "the climb should cut the range error: {climb15} vs {base15}");
    assert!(mc_climb.overall_mean_nees < 1.25 * hi);

    // The avoider's ranging doublet: 25 m up at 5 m/s and back down, from 2 s
    // on (10 s in all, no altitude lost). Three vertical velocity changes
    // instead of two: the target, ≤ 10 % of range at 20 s.
    let doublet = EncounterSpec { own_climb: vec![(2.0, 5.0, 5.0), (7.0, -5.0, 5.0)], ..crossing };
    let mc_doublet = MonteCarlo::run(&doublet, &cfg, 100, 1);
    let d20 = mc_doublet.rel_range_error_at(20.0).unwrap_or(f64::NAN);
    println!(
        "with a 25 m doublet: range error RMS at 20 s {:.1} % (median {:.1} %, level {:.1} %), mean NEES {:.2}",
        d20 * 100.0,
        mc_doublet.rel_range_error_quantile_at(20.0, 0.5).unwrap_or(f64::NAN) * 100.0,
        at20 * 100.0,
        mc_doublet.overall_mean_nees
    );
    assert!(d20 <= 0.10, "range error RMS at 20 s {d20} above 10 %");
    assert!(mc_doublet.overall_mean_nees < 1.25 * hi);
}

#[test]
fn the_monte_carlo_is_reproducible() {
    let cfg = IntruderEkfConfig::default();
    let a = MonteCarlo::run(&EncounterSpec::default(), &cfg, 5, 9);
    let b = MonteCarlo::run(&EncounterSpec::default(), &cfg, 5, 9);
    assert_eq!(a.mean_nees, b.mean_nees);
}
