//! The intruder filter's consistency over many seed blocks (issue 21 item 5):
//! `blocks` disjoint blocks of 100 seeded encounters drawn from the filter's
//! own model (`--crossing`: the 90° collision-course crossing); a block fails
//! when its time-averaged mean NEES leaves the 95 % χ² interval of 100 runs
//! (chance: 5 % of blocks); a run diverges when its own time-mean NEES is
//! above 50. Usage: `nees_blocks [blocks] [first seed] [--crossing]
//! [--attitude]` (`--attitude`: the own attitude estimate's error, tilt σ
//! 0.45° and heading σ 2° as in the rendered loop, biases every line of sight).
use estimator::IntruderEkfConfig;
use estimator::synthetic::{EncounterSpec, MonteCarlo, nees_interval};

fn main() {
    let crossing = std::env::args().any(|a| a == "--crossing");
    // The loop's attitude estimate: tilt σ 0.45°, heading σ 2° (a bias on every line of sight).
    let attitude = std::env::args().any(|a| a == "--attitude");
    let args: Vec<u64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let blocks = args.first().copied().unwrap_or(100);
    let first = args.get(1).copied().unwrap_or(1);
    let cfg = IntruderEkfConfig::default();
    let (tilt, heading) = if attitude { (0.45f64.to_radians(), 2f64.to_radians()) } else { (0.0, 0.0) };
    let spec = EncounterSpec {
        from_filter_prior: !crossing,
        attitude_sigma_rad: tilt,
        heading_sigma_rad: heading,
        ..EncounterSpec::default()
    };
    let mut failed = 0;
    let mut block_means = Vec::new();
    let mut inside = Vec::new();
    let mut worst: Vec<(f64, u64)> = Vec::new();
    for b in 0..blocks {
        let seed = first + b * 100;
        let mc = MonteCarlo::run(&spec, &cfg, 100, seed);
        let (lo, hi) = mc.interval;
        block_means.push(mc.overall_mean_nees);
        inside.push(mc.inside_fraction);
        if !(mc.overall_mean_nees > lo && mc.overall_mean_nees < hi) {
            failed += 1;
        }
        worst.extend(mc.run_mean_nees.iter().zip(seed..).map(|(m, s)| (*m, s)));
    }
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    let diverged = worst.iter().filter(|w| w.0 > 50.0 || w.0.is_nan()).count();
    println!(
        "{}: {blocks} blocks of 100 from seed {first}: {failed} failed the 95 % interval (chance {:.1}); {diverged} of {} runs diverged (time-mean NEES > 50)",
        if crossing { "crossing 90°" } else { "drawn from the filter's model" },
        blocks as f64 * 0.05,
        worst.len()
    );
    block_means.sort_by(f64::total_cmp);
    let q = |p: f64| block_means[((block_means.len() - 1) as f64 * p).round() as usize];
    let (lo, hi) = nees_interval(estimator::intruder::STATE_DIM, 100);
    println!(
        "  block means: min {:.2}, median {:.2}, max {:.2} (95 % interval of one block {lo:.2}–{hi:.2})",
        q(0.0),
        q(0.5),
        q(1.0)
    );
    inside.sort_by(f64::total_cmp);
    println!(
        "  share of times whose mean NEES over the block's 100 runs is inside that interval: mean {:.1} %, worst block {:.1} % (a consistent filter: 95 %)",
        inside.iter().sum::<f64>() / inside.len() as f64 * 100.0,
        inside[0] * 100.0
    );
    for (m, s) in worst.iter().take(8) {
        println!("  seed {s}: time-mean NEES {m:.1}");
    }
}
