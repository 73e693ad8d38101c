//! Prints the intruder filter's Monte Carlo consistency on synthetic encounters.
use estimator::IntruderEkfConfig;
use estimator::synthetic::{EncounterSpec, MonteCarlo};

fn main() {
    let cfg = IntruderEkfConfig::default();
    for (name, spec) in [
        ("crossing 90", EncounterSpec::default()),
        (
            "crossing 90 +60 m alpha",
            EncounterSpec { vertical_offset_m: 60.0, alpha_from_height_px: Some(3.0), ..Default::default() },
        ),
        ("crossing 90 climb", EncounterSpec { own_climb: Some((2.0, 3.0, 8.0)), ..Default::default() }),
        (
            "head-on",
            EncounterSpec {
                relative_track_deg: 180.0,
                intruder_speed_mps: 70.0,
                duration_s: 18.0,
                ..Default::default()
            },
        ),
    ] {
        let mc = MonteCarlo::run(&spec, &cfg, 100, 1);
        println!(
            "{name}: interval {:.2?} inside {:.2} overall {:.2} rel range err @5 {:.3} @10 {:.3} @15 {:.3} @20 {:?}",
            mc.interval,
            mc.inside_fraction,
            mc.overall_mean_nees,
            mc.rel_range_error_at(5.0).unwrap_or(f64::NAN),
            mc.rel_range_error_at(10.0).unwrap_or(f64::NAN),
            mc.rel_range_error_at(15.0).unwrap_or(f64::NAN),
            mc.rel_range_error_at(20.0)
        );
        let pick: Vec<String> =
            (0..mc.t_s.len()).step_by(20).map(|k| format!("{:.0}:{:.1}", mc.t_s[k], mc.mean_nees[k])).collect();
        println!("   nees {}", pick.join(" "));
    }
}
