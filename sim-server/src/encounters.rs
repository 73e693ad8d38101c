//! Monte Carlo encounter sets: scenario files sampled from documented
//! distributions of the encounter parameters, each reproducible from
//! (set seed, index) alone.
//!
//! The parameters are those of the MIT Lincoln Laboratory uncorrelated
//! encounter models (Kochenderfer et al., "Uncorrelated Encounter Model of
//! the National Airspace System", Project Report ATC-345, 2008): approach
//! geometry, speeds, vertical rates, horizontal and vertical miss distance at
//! the closest point of approach, and intruder manoeuvres. **The
//! distributions are our own**, not the report's fitted Bayesian networks
//! (those describe manned traffic above 500 ft and are not reproduced here):
//! every encounter is a threat by construction (miss distances concentrated
//! inside the NMAC cylinder, as in the collision-risk sets used to estimate
//! a risk ratio), so that an unequipped own aircraft has NMACs to avoid.
//! Defaults are listed in `EncounterDistributions::default` and in
//! docs/suites.md.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// A closed interval `[min, max]` sampled uniformly.
pub type Range = [f64; 2];

/// `[encounters]` in a suite file: the set and its distributions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncounterSet {
    /// The set's seed: with the index, it fixes every encounter.
    pub seed: u64,
    pub count: usize,
    /// Name prefix of the generated scenarios.
    #[serde(default = "default_prefix")]
    pub name: String,
    #[serde(default, flatten)]
    pub distributions: EncounterDistributions,
}

fn default_prefix() -> String {
    "mc".into()
}

/// The sampled parameters' distributions (uniform ranges unless said).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncounterDistributions {
    /// Time from the start to the CPA, s (both fly straight until then, bar manoeuvres).
    pub time_to_cpa_s: f64,
    /// Simulated after the CPA, s.
    pub after_cpa_s: f64,
    /// Intruder track relative to the own heading, deg (180 head-on, 0 overtaking).
    pub relative_track_deg: Range,
    /// Intruder ground speed, m/s (light general aviation).
    pub intruder_speed_mps: Range,
    /// Smallest horizontal relative speed, m/s: slower geometries are redrawn
    /// (an overtaking intruder at the own speed never arrives).
    pub min_relative_speed_mps: f64,
    /// Share of intruders climbing or descending; their rate, m/s (up +).
    pub vertical_rate_share: f64,
    pub vertical_rate_mps: Range,
    /// Horizontal miss at CPA, m, uniform in this range with a random side.
    pub horizontal_miss_m: Range,
    /// Vertical miss at CPA, m: normal with this σ, truncated at ±`vertical_miss_max_m`.
    pub vertical_miss_sigma_m: f64,
    pub vertical_miss_max_m: f64,
    /// Share of intruders that turn once before the CPA; the turn's rate
    /// (deg/s, either side) and duration (s); it starts within the first
    /// `turn_start_fraction` of the time to CPA.
    pub turn_share: f64,
    pub turn_rate_dps: Range,
    pub turn_duration_s: Range,
    pub turn_start_fraction: f64,
    /// Own heading, deg true, and airspeed, m/s.
    pub own_heading_deg: Range,
    pub own_airspeed_mps: Range,
    pub own_alt_m: Range,
    /// Sky conditions and their shares: clear, scattered low-contrast
    /// clouds, hazy (visibility `hazy_visibility_m`).
    pub sky_shares: [f64; 3],
    pub hazy_visibility_m: Range,
    pub sun_azimuth_deg: Range,
    pub sun_elevation_deg: Range,
}

impl Default for EncounterDistributions {
    fn default() -> Self {
        Self {
            time_to_cpa_s: 40.0,
            after_cpa_s: 15.0,
            relative_track_deg: [0.0, 360.0],
            intruder_speed_mps: [30.0, 70.0],
            min_relative_speed_mps: 15.0,
            vertical_rate_share: 0.3,
            vertical_rate_mps: [-3.0, 3.0],
            horizontal_miss_m: [0.0, 150.0],
            vertical_miss_sigma_m: 20.0,
            vertical_miss_max_m: 60.0,
            turn_share: 0.2,
            turn_rate_dps: [1.0, 3.0],
            turn_duration_s: [5.0, 15.0],
            turn_start_fraction: 0.5,
            own_heading_deg: [0.0, 360.0],
            own_airspeed_mps: [28.0, 32.0],
            own_alt_m: [800.0, 1500.0],
            sky_shares: [0.5, 0.3, 0.2],
            hazy_visibility_m: [8000.0, 20000.0],
            sun_azimuth_deg: [0.0, 360.0],
            sun_elevation_deg: [20.0, 70.0],
        }
    }
}

/// One sampled encounter (what the scenario file says, in numbers).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Encounter {
    pub index: usize,
    pub name: String,
    pub seed: u64,
    pub time_to_cpa_s: f64,
    pub duration_s: f64,
    pub relative_track_deg: f64,
    pub intruder_speed_mps: f64,
    pub vertical_rate_mps: f64,
    pub horizontal_miss_m: f64,
    pub vertical_miss_m: f64,
    /// (start s, rate deg/s, duration s).
    pub turn: Option<(f64, f64, f64)>,
    pub own_heading_deg: f64,
    pub own_airspeed_mps: f64,
    pub own_alt_m: f64,
    pub sky: &'static str,
    pub visibility_m: f64,
    pub sun_azimuth_deg: f64,
    pub sun_elevation_deg: f64,
}

/// splitmix64: decorrelates (seed, index) pairs into independent seeds.
pub fn mix_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl EncounterDistributions {
    /// The first invalid field and why.
    pub fn check(&self) -> Option<(String, String)> {
        let bad = |f: &str, m: String| Some((format!("encounters.{f}"), m));
        let ranges = [
            ("relative_track_deg", self.relative_track_deg),
            ("intruder_speed_mps", self.intruder_speed_mps),
            ("vertical_rate_mps", self.vertical_rate_mps),
            ("horizontal_miss_m", self.horizontal_miss_m),
            ("turn_rate_dps", self.turn_rate_dps),
            ("turn_duration_s", self.turn_duration_s),
            ("own_heading_deg", self.own_heading_deg),
            ("own_airspeed_mps", self.own_airspeed_mps),
            ("own_alt_m", self.own_alt_m),
            ("hazy_visibility_m", self.hazy_visibility_m),
            ("sun_azimuth_deg", self.sun_azimuth_deg),
            ("sun_elevation_deg", self.sun_elevation_deg),
        ];
        for (f, [a, b]) in ranges {
            if !(a.is_finite() && b.is_finite() && a <= b) {
                return bad(f, format!("must be [min, max] with min ≤ max, got [{a}, {b}]"));
            }
        }
        let positive = [
            ("intruder_speed_mps", self.intruder_speed_mps[0]),
            ("own_airspeed_mps", self.own_airspeed_mps[0]),
            ("turn_duration_s", self.turn_duration_s[0]),
            ("time_to_cpa_s", self.time_to_cpa_s),
            ("hazy_visibility_m", self.hazy_visibility_m[0] / 100.0),
        ];
        for (f, v) in positive {
            if v <= 0.0 {
                return bad(f, format!("must be positive, got {v}"));
            }
        }
        if !(self.min_relative_speed_mps.is_finite()
            && self.min_relative_speed_mps >= 0.0
            && self.min_relative_speed_mps < self.intruder_speed_mps[1] + self.own_airspeed_mps[1])
        {
            return bad("min_relative_speed_mps", "must be ≥ 0 and reachable with the speeds given".into());
        }
        if !(self.after_cpa_s.is_finite() && self.after_cpa_s >= 0.0) {
            return bad("after_cpa_s", format!("must be ≥ 0, got {}", self.after_cpa_s));
        }
        if self.time_to_cpa_s + self.after_cpa_s > 3600.0 {
            return bad("time_to_cpa_s", "an encounter longer than an hour is not an encounter".into());
        }
        if self.horizontal_miss_m[0] < 0.0 {
            return bad("horizontal_miss_m", "a miss distance is ≥ 0 (the side is drawn)".into());
        }
        if !(self.vertical_miss_sigma_m >= 0.0 && self.vertical_miss_max_m >= 0.0) {
            return bad("vertical_miss_sigma_m", "σ and the truncation must be ≥ 0".into());
        }
        for (f, v) in [
            ("vertical_rate_share", self.vertical_rate_share),
            ("turn_share", self.turn_share),
            ("turn_start_fraction", self.turn_start_fraction),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(f, format!("must be 0…1, got {v}"));
            }
        }
        if self.sky_shares.iter().any(|s| !(s.is_finite() && *s >= 0.0)) || self.sky_shares.iter().sum::<f64>() <= 0.0 {
            return bad("sky_shares", "three non-negative shares, not all zero".into());
        }
        if !(-10.0..=90.0).contains(&self.sun_elevation_deg[0]) || !(-10.0..=90.0).contains(&self.sun_elevation_deg[1])
        {
            return bad("sun_elevation_deg", "must lie in -10…90".into());
        }
        None
    }
}

impl EncounterSet {
    /// Encounter `index` of the set.
    pub fn sample(&self, index: usize) -> Encounter {
        let d = &self.distributions;
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(self.seed, index as u64));
        let mut uni = |r: Range| if r[1] > r[0] { rng.random_range(r[0]..=r[1]) } else { r[0] };
        let own_airspeed_mps = uni(d.own_airspeed_mps);
        // Geometry with too little closing speed starts at the CPA: redrawn
        // (a bounded number of times; the last draw stands).
        let (mut relative_track_deg, mut intruder_speed_mps) = (0.0_f64, 0.0_f64);
        for _ in 0..64 {
            relative_track_deg = uni(d.relative_track_deg);
            intruder_speed_mps = uni(d.intruder_speed_mps);
            let (s, c) = relative_track_deg.to_radians().sin_cos();
            if (intruder_speed_mps * c - own_airspeed_mps).hypot(intruder_speed_mps * s) >= d.min_relative_speed_mps {
                break;
            }
        }
        let vertical_rate_mps = uni(d.vertical_rate_mps);
        let hmd = uni(d.horizontal_miss_m);
        let turn_rate = uni(d.turn_rate_dps);
        let turn_duration = uni(d.turn_duration_s);
        let own_heading_deg = uni(d.own_heading_deg).rem_euclid(360.0);
        let own_alt_m = uni(d.own_alt_m);
        let hazy_visibility = uni(d.hazy_visibility_m);
        let sun_azimuth_deg = uni(d.sun_azimuth_deg).rem_euclid(360.0);
        let sun_elevation_deg = uni(d.sun_elevation_deg);
        // The discrete draws come after the continuous ones, in a fixed order.
        let climbing = rng.random::<f64>() < d.vertical_rate_share;
        let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
        let turning = rng.random::<f64>() < d.turn_share;
        let turn_side = if rng.random::<bool>() { 1.0 } else { -1.0 };
        let turn_start = rng.random::<f64>() * d.turn_start_fraction * d.time_to_cpa_s;
        let total: f64 = d.sky_shares.iter().sum();
        let pick = rng.random::<f64>() * total;
        let vmd = match Normal::new(0.0, d.vertical_miss_sigma_m.max(1e-9)) {
            Ok(n) => {
                (0..64).map(|_| n.sample(&mut rng)).find(|v: &f64| v.abs() <= d.vertical_miss_max_m).unwrap_or(0.0)
            }
            Err(_) => 0.0,
        };
        let vmd = if d.vertical_miss_sigma_m == 0.0 { 0.0 } else { vmd };
        let sky = if pick < d.sky_shares[0] {
            "clear"
        } else if pick < d.sky_shares[0] + d.sky_shares[1] {
            "scattered"
        } else {
            "hazy"
        };
        Encounter {
            index,
            name: format!("{}-{:05}", self.name, index),
            seed: mix_seed(self.seed ^ 0x5eed, index as u64) >> 1,
            time_to_cpa_s: d.time_to_cpa_s,
            duration_s: d.time_to_cpa_s + d.after_cpa_s,
            relative_track_deg,
            intruder_speed_mps,
            vertical_rate_mps: if climbing { vertical_rate_mps } else { 0.0 },
            horizontal_miss_m: side * hmd,
            vertical_miss_m: vmd,
            turn: turning.then_some((turn_start, turn_side * turn_rate, turn_duration)),
            own_heading_deg,
            own_airspeed_mps,
            own_alt_m,
            sky,
            visibility_m: if sky == "hazy" { hazy_visibility } else { 40_000.0 },
            sun_azimuth_deg,
            sun_elevation_deg,
        }
    }
}

impl Encounter {
    /// The scenario file of this encounter: `pass` asks for no NMAC.
    pub fn to_toml(&self, set_seed: u64) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# Generated by saa-sim: encounter set seed {set_seed}, index {}.", self.index);
        let _ = writeln!(s, "# Distributions: sim-server/src/encounters.rs (our own, see docs/suites.md).");
        let _ = writeln!(s, "name = {:?}", self.name);
        let _ = writeln!(
            s,
            "description = \"relative track {:.0}°, intruder {:.0} m/s, miss {:.0} m / {:.0} m, {} sky\"",
            self.relative_track_deg, self.intruder_speed_mps, self.horizontal_miss_m, self.vertical_miss_m, self.sky
        );
        let _ = writeln!(s, "seed = {}", self.seed);
        let _ = writeln!(s, "duration_s = {}", self.duration_s);
        let _ = writeln!(s, "\n[own]");
        let _ = writeln!(s, "alt_m = {}", self.own_alt_m);
        let _ = writeln!(s, "heading_deg = {}", self.own_heading_deg);
        let _ = writeln!(s, "airspeed_mps = {}", self.own_airspeed_mps);
        let _ = writeln!(s, "\n[[intruder]]\nname = \"intruder\"\nwingspan_m = 11.0");
        let _ = writeln!(s, "\n[intruder.encounter]");
        let _ = writeln!(s, "time_to_cpa_s = {}", self.time_to_cpa_s);
        let _ = writeln!(s, "horizontal_miss_m = {}", self.horizontal_miss_m);
        let _ = writeln!(s, "vertical_miss_m = {}", self.vertical_miss_m);
        let _ = writeln!(s, "speed_mps = {}", self.intruder_speed_mps);
        let _ = writeln!(s, "vertical_speed_mps = {}", self.vertical_rate_mps);
        let _ = writeln!(s, "relative_track_deg = {}", self.relative_track_deg);
        if let Some((start, rate, duration)) = self.turn {
            let _ = writeln!(s, "\n[[intruder.maneuver]]");
            let _ = writeln!(s, "start_s = {start}\nduration_s = {duration}\nturn_rate_dps = {rate}");
        }
        let _ = writeln!(s, "\n[pass]\nno_nmac = true");
        let _ = writeln!(s, "\n[scene]");
        let _ = writeln!(s, "visibility_m = {}", self.visibility_m);
        let _ = writeln!(s, "sun_azimuth_deg = {}", self.sun_azimuth_deg);
        let _ = writeln!(s, "sun_elevation_deg = {}", self.sun_elevation_deg);
        let _ = writeln!(s, "\n[scene.clouds]");
        match self.sky {
            "scattered" => {
                let _ = writeln!(s, "contrast = \"low\"\ncoverage = 0.35");
            }
            _ => {
                let _ = writeln!(s, "contrast = \"clear\"\ncoverage = 0.0");
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set() -> EncounterSet {
        EncounterSet { seed: 2026, count: 200, name: "mc".into(), distributions: Default::default() }
    }

    #[test]
    fn an_encounter_depends_only_on_the_set_seed_and_its_index() {
        let s = set();
        assert_eq!(s.sample(17), s.sample(17));
        assert_ne!(s.sample(17), s.sample(18));
        let other = EncounterSet { seed: 2027, ..set() };
        assert_ne!(s.sample(17).relative_track_deg, other.sample(17).relative_track_deg);
        // The count does not change what an index means (a larger set extends a smaller one).
        let bigger = EncounterSet { count: 5000, ..set() };
        assert_eq!(s.sample(5), bigger.sample(5));
    }

    #[test]
    fn samples_follow_the_distributions() {
        let s = set();
        let d = &s.distributions;
        let all: Vec<Encounter> = (0..2000).map(|i| s.sample(i)).collect();
        for e in &all {
            assert!((d.relative_track_deg[0]..=d.relative_track_deg[1]).contains(&e.relative_track_deg));
            assert!((d.intruder_speed_mps[0]..=d.intruder_speed_mps[1]).contains(&e.intruder_speed_mps));
            assert!(e.horizontal_miss_m.abs() <= d.horizontal_miss_m[1]);
            assert!(e.vertical_miss_m.abs() <= d.vertical_miss_max_m);
        }
        let share = |f: &dyn Fn(&Encounter) -> bool| all.iter().filter(|e| f(e)).count() as f64 / all.len() as f64;
        // 2000 draws: the binomial σ of a share near 0.3 is ~0.01.
        assert!((share(&|e| e.vertical_rate_mps != 0.0) - d.vertical_rate_share).abs() < 0.04);
        assert!((share(&|e| e.turn.is_some()) - d.turn_share).abs() < 0.04);
        assert!((share(&|e| e.sky == "clear") - 0.5).abs() < 0.04);
        assert!((share(&|e| e.horizontal_miss_m > 0.0) - 0.5).abs() < 0.04);
        // Redrawn slow overtakes take a little from the tail-on share only.
        let head_on = share(&|e| (e.relative_track_deg - 180.0).abs() < 45.0);
        assert!((head_on - 0.25).abs() < 0.05, "{head_on}");
        for e in &all {
            let (s, c) = e.relative_track_deg.to_radians().sin_cos();
            let v_rel = (e.intruder_speed_mps * c - e.own_airspeed_mps).hypot(e.intruder_speed_mps * s);
            assert!(v_rel >= d.min_relative_speed_mps, "{e:?}");
        }
        let mean_vmd_abs = all.iter().map(|e| e.vertical_miss_m.abs()).sum::<f64>() / all.len() as f64;
        // E|N(0, σ)| truncated at 3σ ≈ 0.79 σ.
        assert!((mean_vmd_abs / d.vertical_miss_sigma_m - 0.79).abs() < 0.06, "{mean_vmd_abs}");
    }

    #[test]
    fn generated_scenarios_parse() {
        let s = set();
        for i in 0..50 {
            let text = s.sample(i).to_toml(s.seed);
            let parsed = crate::Scenario::parse(&text, std::path::Path::new("generated.toml"));
            assert!(parsed.is_ok(), "{text}\n{:?}", parsed.err());
        }
    }

    #[test]
    fn check_names_the_bad_field() {
        let d = EncounterDistributions { intruder_speed_mps: [50.0, 20.0], ..Default::default() };
        assert_eq!(d.check().map(|c| c.0), Some("encounters.intruder_speed_mps".into()));
        let d = EncounterDistributions { turn_share: 1.5, ..Default::default() };
        assert_eq!(d.check().map(|c| c.0), Some("encounters.turn_share".into()));
        assert!(EncounterDistributions::default().check().is_none());
    }
}
