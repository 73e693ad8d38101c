//! Monte Carlo consistency of the intruder EKF (issue acceptance): 100 seeded
//! crossing encounters, measurements drawn from the filter's noise model
//! (true wingspans drawn from its prior). The time-averaged mean NEES must lie
//! in the 95 % χ² interval of 100 runs; the range error at 20 s after first
//! detection is printed, an own altitude change must improve it, and the
//! avoider's ranging doublet must bring it to the issue's ≤ 10 %.

use estimator::IntruderEkfConfig;
use estimator::synthetic::{EncounterSpec, MonteCarlo};

#[test]
fn crossing_encounters_are_consistent_and_an_altitude_change_brings_the_range_error_to_target() {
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
    assert!(
        mc.overall_mean_nees > lo && mc.overall_mean_nees < hi,
        "mean NEES {} outside [{lo}, {hi}]",
        mc.overall_mean_nees
    );
    assert!(mc.inside_fraction > 0.5, "only {:.0} % of times inside", mc.inside_fraction * 100.0);
    let at20 = mc.rel_range_error_at(20.0).expect("runs last 25 s");
    assert!(at20.is_finite() && at20 < 0.5);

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
    assert!(mc_climb.overall_mean_nees < hi);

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
    assert!(mc_doublet.overall_mean_nees < hi);
}

#[test]
fn the_monte_carlo_is_reproducible() {
    let cfg = IntruderEkfConfig::default();
    let a = MonteCarlo::run(&EncounterSpec::default(), &cfg, 5, 9);
    let b = MonteCarlo::run(&EncounterSpec::default(), &cfg, 5, 9);
    assert_eq!(a.mean_nees, b.mean_nees);
}
