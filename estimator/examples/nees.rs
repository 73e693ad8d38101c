//! Prints the intruder filter's Monte Carlo consistency on synthetic
//! encounters: 100 runs per row from seed `[first seed]` (default 1; the
//! README's table is seed 5 000 001, a range no development looked at).
use estimator::IntruderEkfConfig;
use estimator::synthetic::{EncounterSpec, MonteCarlo};

fn main() {
    let first_seed: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(1);
    let base = IntruderEkfConfig::default();
    let alpha = |s: f64| EncounterSpec {
        vertical_offset_m: 60.0,
        alpha_from_height_px: Some(3.0),
        alpha_sigma_deg: s,
        ..Default::default()
    };
    let climb = vec![(2.0, 5.0, 10.0)];
    let climb20 = vec![(2.0, 5.0, 20.0)];
    // The avoider's ranging doublet: 25 m up at 5 m/s and back.
    let doublet = vec![(2.0, 5.0, 5.0), (7.0, -5.0, 5.0)];
    for (name, spec, sa) in [
        ("crossing 90", EncounterSpec::default(), 10.0),
        ("60 m above, no α", EncounterSpec { vertical_offset_m: 60.0, ..Default::default() }, 10.0),
        ("alpha 10", alpha(10.0), 10.0),
        ("alpha 20", alpha(20.0), 20.0),
        ("climb 5x10", EncounterSpec { own_climb: climb.clone(), ..Default::default() }, 10.0),
        ("climb 5x20", EncounterSpec { own_climb: climb20, ..Default::default() }, 10.0),
        ("doublet 25 m", EncounterSpec { own_climb: doublet.clone(), ..Default::default() }, 10.0),
        (
            "doublet at 45",
            EncounterSpec { relative_track_deg: 45.0, own_climb: doublet.clone(), ..Default::default() },
            10.0,
        ),
        (
            "crossing 45 climb",
            EncounterSpec { relative_track_deg: 45.0, own_climb: climb.clone(), ..Default::default() },
            10.0,
        ),
        ("alpha 10 at 45", EncounterSpec { relative_track_deg: 45.0, ..alpha(10.0) }, 10.0),
        ("alpha 20 + climb", EncounterSpec { own_climb: climb.clone(), ..alpha(20.0) }, 20.0),
        (
            "head-on",
            EncounterSpec {
                relative_track_deg: 180.0,
                intruder_speed_mps: 70.0,
                duration_s: 18.0,
                ..Default::default()
            },
            10.0,
        ),
    ] {
        let cfg =
            IntruderEkfConfig { alpha_sigma_deg: sa, use_alpha: spec.alpha_from_height_px.is_some(), ..base.clone() };
        let mc = MonteCarlo::run(&spec, &cfg, 100, first_seed);
        let at = |t| mc.rel_range_error_at(t).map_or("-".into(), |e| format!("{:.0} %", e * 100.0));
        let median = mc.rel_range_error_quantile_at(20.0, 0.5).map_or("-".into(), |e| format!("{:.0} %", e * 100.0));
        println!(
            "{name:18} NEES mean {:5.2} (95 % interval {:.2}–{:.2}, {:3.0} % of times inside); range error RMS at 5/10/15/20 s: {} {} {} {} (median at 20 s {median})",
            mc.overall_mean_nees,
            mc.interval.0,
            mc.interval.1,
            mc.inside_fraction * 100.0,
            at(5.0),
            at(10.0),
            at(15.0),
            at(20.0)
        );
    }
}
