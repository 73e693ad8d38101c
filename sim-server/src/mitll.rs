//! Encounter sets from the MIT Lincoln Laboratory uncorrelated encounter
//! models (`[encounter_model]` in a suite file): an intruder of a sampled
//! class and type flies a 1 Hz track of its class's model; it is placed so
//! that it reaches a closest point of approach (CPA) with the own aircraft at
//! `cpa_s`, with horizontal and vertical miss distances drawn from proposal
//! distributions that oversample close encounters, and each encounter carries
//! the importance weight p/q that makes weighted estimates those of the
//! nominal (uncorrelated-airspace) distribution — the pairing tool's method
//! (em-pairing-uncor-importancesampling), with the choices below ours:
//!
//! - **Own aircraft**: our UAV, straight and level at `own_altitude_ft` AGL
//!   (default 1000 ft: above the 400 ft sUAS ceiling, where a DAA system is
//!   needed, inside the models' 500–1200 ft layer), heading uniform.
//! - **Nominal miss distances**: HMD uniform on [0, `hmd_max_ft`] (uncorrelated
//!   straight tracks cross with a uniform lateral offset); VMD with the density
//!   of the intruder class's altitude at the own altitude + VMD (the model's
//!   layer marginal, uniform within layers), on [−`vmd_max_ft`, `vmd_max_ft`].
//! - **Proposals**: a share `near_share` uniform inside `hmd_near_ft` /
//!   `vmd_near_ft`, the rest uniform over the whole range.
//! - **The intruder's track** is drawn given the layer of its altitude at CPA;
//!   its vertical rate moves it through the layer as the model says.
//! - **Population**: classes with shares (the nominal mix; no weight), each a
//!   model and types with their wingspans and lengths (`Population::default`,
//!   documented in docs/daa-evaluation.md). Small UAS have no MIT LL model:
//!   they fly the single-engine model's dynamics at their own airspeeds.

use crate::encounters::mix_seed;
use encounter_model::{Conditions, EncounterModel, Track, Variable};
use nalgebra::Vector3;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sim_core::intruder::Intruder;
use sim_core::scenario::ManeuverConfig;
use std::fmt::Write as _;
use std::sync::OnceLock;

const FT_M: f64 = 0.3048;
const KT_MPS: f64 = 1852.0 / 3600.0;
const FPM_MPS: f64 = FT_M / 60.0;

/// `[encounter_model]` in a suite file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MitllSet {
    /// With the index, it fixes every encounter.
    pub seed: u64,
    pub count: usize,
    #[serde(default = "default_name")]
    pub name: String,
    #[serde(default)]
    pub pairing: Pairing,
    #[serde(default)]
    pub population: Population,
}

fn default_name() -> String {
    "mitll".into()
}

/// Where the CPA is and how miss distances are drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Pairing {
    /// Time of the CPA, s (the pairing tool: 150 s into 180 s).
    pub cpa_s: f64,
    /// Simulated after the CPA, s (the tool's encounters run 30 s more; the
    /// metrics need the CPA and a little after it).
    pub after_cpa_s: f64,
    pub own_altitude_ft: f64,
    pub own_airspeed_mps: [f64; 2],
    pub hmd_max_ft: f64,
    pub vmd_max_ft: f64,
    pub hmd_near_ft: f64,
    pub vmd_near_ft: f64,
    /// Share of draws inside the near ranges (both miss distances).
    pub near_share: f64,
}

impl Default for Pairing {
    fn default() -> Self {
        Self {
            cpa_s: 150.0,
            after_cpa_s: 15.0,
            own_altitude_ft: 1000.0,
            own_airspeed_mps: [28.0, 32.0],
            hmd_max_ft: 18_240.0,
            vmd_max_ft: 1500.0,
            hmd_near_ft: 2200.0,
            vmd_near_ft: 450.0,
            near_share: 0.8,
        }
    }
}

/// The intruder population: classes and their shares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Population {
    #[serde(rename = "class")]
    pub classes: Vec<IntruderClass>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntruderClass {
    pub name: String,
    pub share: f64,
    /// A shipped model: `fwse`, `fwme`, `rotorcraft`, `glider`.
    pub model: String,
    /// Tracks slower than this are redrawn, kt.
    pub min_airspeed_kt: f64,
    /// Replaces the model's airspeed (uniform), kt: for classes without a model of their own.
    #[serde(default)]
    pub airspeed_kt: Option<[f64; 2]>,
    #[serde(rename = "type")]
    pub types: Vec<IntruderType>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntruderType {
    pub name: String,
    pub share: f64,
    pub wingspan_m: f64,
    pub length_m: f64,
}

fn ty(name: &str, share: f64, wingspan_m: f64, length_m: f64) -> IntruderType {
    IntruderType { name: name.into(), share, wingspan_m, length_m }
}

impl Default for Population {
    /// Shares are our assumption for VFR traffic at 500–1200 ft AGL (not from
    /// the models, which are per class); dimensions are the types' published ones
    /// (rotorcraft: main-rotor diameter as the span).
    fn default() -> Self {
        let class = |name: &str, share, model: &str, min_airspeed_kt, airspeed_kt, types| IntruderClass {
            name: name.into(),
            share,
            model: model.into(),
            min_airspeed_kt,
            airspeed_kt,
            types,
        };
        Self {
            classes: vec![
                class(
                    "single-engine",
                    0.70,
                    "fwse",
                    45.0,
                    None,
                    vec![
                        ty("Cessna 172", 0.4, 11.0, 8.28),
                        ty("Piper PA-28", 0.3, 10.67, 7.25),
                        ty("Cirrus SR22", 0.2, 11.68, 7.92),
                        ty("Piper J-3 Cub", 0.1, 10.74, 6.83),
                    ],
                ),
                class(
                    "multi-engine",
                    0.10,
                    "fwme",
                    70.0,
                    None,
                    vec![
                        ty("Beechcraft Baron 58", 0.5, 11.53, 9.09),
                        ty("Piper PA-34 Seneca", 0.3, 11.86, 8.72),
                        ty("Diamond DA42", 0.2, 13.42, 8.56),
                    ],
                ),
                class(
                    "rotorcraft",
                    0.10,
                    "rotorcraft",
                    20.0,
                    None,
                    vec![
                        ty("Robinson R44", 0.5, 10.06, 11.66),
                        ty("Bell 206", 0.3, 10.16, 11.82),
                        ty("Airbus H125", 0.2, 10.69, 12.94),
                    ],
                ),
                class(
                    "glider",
                    0.05,
                    "glider",
                    35.0,
                    None,
                    vec![
                        ty("Schleicher ASK 21", 0.4, 17.0, 8.35),
                        ty("Schempp-Hirth Discus", 0.3, 15.0, 6.58),
                        ty("DG-1000", 0.3, 20.0, 8.57),
                    ],
                ),
                class(
                    "small UAS",
                    0.05,
                    "fwse",
                    25.0,
                    Some([30.0, 60.0]),
                    vec![ty("ScanEagle-class", 0.6, 3.11, 1.71), ty("eBee-class", 0.4, 1.16, 0.6)],
                ),
            ],
        }
    }
}

/// A shipped model, parsed once.
pub fn shipped_model(name: &str) -> Option<&'static EncounterModel> {
    macro_rules! model {
        ($file:literal) => {{
            static CELL: OnceLock<Option<EncounterModel>> = OnceLock::new();
            CELL.get_or_init(|| {
                EncounterModel::parse(include_str!(concat!("../../data/encounter-models/", $file)), $file).ok()
            })
            .as_ref()
        }};
    }
    match name {
        "fwse" => model!("uncor_1200only_fwse_v1p2.txt"),
        "fwme" => model!("uncor_1200only_fwme_v1p2.txt"),
        "rotorcraft" => model!("uncor_1200only_rotorcraft_v1p2.txt"),
        "glider" => model!("glider_v1.txt"),
        _ => None,
    }
}

/// One sampled encounter.
#[derive(Debug, Clone, Serialize)]
pub struct MitllEncounter {
    pub index: usize,
    pub name: String,
    pub seed: u64,
    pub class: String,
    pub intruder_type: String,
    pub wingspan_m: f64,
    pub length_m: f64,
    /// Signed: positive passes on the right of the relative track.
    pub hmd_ft: f64,
    /// Intruder above the own aircraft at CPA, ft.
    pub vmd_ft: f64,
    /// p/q of the miss distances.
    pub weight: f64,
    pub own_heading_deg: f64,
    pub own_airspeed_mps: f64,
    pub own_altitude_ft: f64,
    pub intruder_position_ned_m: [f64; 3],
    pub intruder_velocity_ned_mps: [f64; 3],
    pub maneuvers: Vec<ManeuverConfig>,
    pub duration_s: f64,
    pub sun_azimuth_deg: f64,
    pub sun_elevation_deg: f64,
}

impl MitllSet {
    /// The first invalid field and why.
    pub fn check(&self) -> Option<(String, String)> {
        let bad = |f: &str, m: String| Some((format!("encounter_model.{f}"), m));
        let p = &self.pairing;
        if !(p.cpa_s >= 10.0 && p.cpa_s + p.after_cpa_s <= 3600.0 && p.after_cpa_s >= 0.0) {
            return bad("pairing.cpa_s", "needs 10 ≤ cpa_s and cpa_s + after_cpa_s ≤ 3600".into());
        }
        for (f, near, max) in [("hmd", p.hmd_near_ft, p.hmd_max_ft), ("vmd", p.vmd_near_ft, p.vmd_max_ft)] {
            if !(near > 0.0 && near <= max) {
                return bad(&format!("pairing.{f}_near_ft"), format!("needs 0 < near ≤ max, got {near} and {max}"));
            }
        }
        if !(0.0..=1.0).contains(&p.near_share) {
            return bad("pairing.near_share", format!("must be 0…1, got {}", p.near_share));
        }
        if !(p.own_altitude_ft > 0.0 && p.own_airspeed_mps[0] > 0.0 && p.own_airspeed_mps[0] <= p.own_airspeed_mps[1]) {
            return bad("pairing.own_altitude_ft", "own altitude and airspeeds must be positive, [min, max]".into());
        }
        if self.population.classes.is_empty() {
            return bad("population.class", "needs at least one class".into());
        }
        for (i, c) in self.population.classes.iter().enumerate() {
            let f = |k: &str| format!("population.class[{i}].{k}");
            if shipped_model(&c.model).is_none() {
                return bad(&f("model"), format!("'{}' is not fwse, fwme, rotorcraft or glider", c.model));
            }
            if !(c.share >= 0.0 && c.share.is_finite()) || c.types.is_empty() {
                return bad(&f("share"), "a share ≥ 0 and at least one type".into());
            }
            for (j, t) in c.types.iter().enumerate() {
                if !(t.share >= 0.0 && t.wingspan_m > 0.0 && t.length_m > 0.0) {
                    return bad(&f(&format!("type[{j}]")), "share ≥ 0, wingspan_m and length_m > 0".into());
                }
            }
        }
        if self.population.classes.iter().map(|c| c.share).sum::<f64>() <= 0.0 {
            return bad("population.class", "the shares are all zero".into());
        }
        None
    }

    /// Encounter `index`.
    pub fn sample(&self, index: usize) -> MitllEncounter {
        let p = &self.pairing;
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(self.seed ^ 0x6d69_746c, index as u64));
        let classes = &self.population.classes;
        let class = &classes[pick(classes.iter().map(|c| c.share), &mut rng)];
        let kind = &class.types[pick(class.types.iter().map(|t| t.share), &mut rng)];
        // The parser of a shipped model is tested; check() refused unknown names.
        let model = shipped_model(&class.model).expect("a checked class has a shipped model");
        let own_airspeed_mps = uniform(p.own_airspeed_mps, &mut rng);
        let own_heading_deg: f64 = rng.random_range(0.0..360.0);
        let (hmd_ft, hmd_w) = draw_miss(p.hmd_max_ft, p.hmd_near_ft, p.near_share, &mut rng);
        let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
        let (vmd_ft, vmd_w) = VmdLaw::new(model, p).draw(p, &mut rng);
        let duration_s = p.cpa_s + p.after_cpa_s;
        let layer = layer_of(model, p.own_altitude_ft + vmd_ft);
        let track = draw_track(model, class, layer, duration_s.ceil() as usize, &mut rng);
        let heading_rad = rng.random_range(0.0..std::f64::consts::TAU);
        let sun_azimuth_deg = rng.random_range(0.0..360.0);
        let sun_elevation_deg = rng.random_range(20.0..70.0);
        let maneuvers = maneuvers_of(&track);
        let v0 = track.airspeed_kt * KT_MPS;
        let vel0 =
            Vector3::new(v0 * heading_rad.cos(), v0 * heading_rad.sin(), -track.steps[0].vertical_rate_fpm * FPM_MPS);
        // Where the track is at the CPA, from a start at the origin, flown as the simulator flies it.
        let (offset, vel_cpa) = fly(vel0, &maneuvers, p.cpa_s);
        let own_vel = Vector3::new(own_heading_deg.to_radians().cos(), own_heading_deg.to_radians().sin(), 0.0)
            * own_airspeed_mps;
        let rel = vel_cpa - own_vel;
        let n = Vector3::new(-rel.y, rel.x, 0.0).try_normalize(1e-9).unwrap_or(Vector3::new(0.0, 1.0, 0.0));
        let at_cpa = own_vel * p.cpa_s + n * (side * hmd_ft * FT_M) + Vector3::new(0.0, 0.0, -vmd_ft * FT_M);
        let start = at_cpa - offset;
        MitllEncounter {
            index,
            name: format!("{}-{:05}", self.name, index),
            seed: mix_seed(self.seed ^ 0x5eed, index as u64) >> 1,
            class: class.name.clone(),
            intruder_type: kind.name.clone(),
            wingspan_m: kind.wingspan_m,
            length_m: kind.length_m,
            hmd_ft: side * hmd_ft,
            vmd_ft,
            weight: hmd_w * vmd_w,
            own_heading_deg,
            own_airspeed_mps,
            own_altitude_ft: p.own_altitude_ft,
            intruder_position_ned_m: start.into(),
            intruder_velocity_ned_mps: vel0.into(),
            maneuvers,
            duration_s,
            sun_azimuth_deg,
            sun_elevation_deg,
        }
    }
}

fn uniform(r: [f64; 2], rng: &mut impl Rng) -> f64 {
    if r[1] > r[0] { rng.random_range(r[0]..r[1]) } else { r[0] }
}

/// An index drawn with probabilities proportional to `shares`.
fn pick(shares: impl Iterator<Item = f64> + Clone, rng: &mut impl Rng) -> usize {
    let total: f64 = shares.clone().sum();
    let u = rng.random::<f64>() * total;
    let mut acc = 0.0;
    let mut last = 0;
    for (i, s) in shares.enumerate() {
        acc += s;
        last = i;
        if u < acc {
            return i;
        }
    }
    last
}

/// HMD from the proposal (share `near` uniform on [0, near_ft], the rest on
/// [0, max_ft]) and its weight p/q against the nominal uniform on [0, max_ft].
fn draw_miss(max_ft: f64, near_ft: f64, near: f64, rng: &mut impl Rng) -> (f64, f64) {
    let x = if rng.random::<f64>() < near { rng.random_range(0.0..near_ft) } else { rng.random_range(0.0..max_ft) };
    let q = near * f64::from(x < near_ft) / near_ft + (1.0 - near) / max_ft;
    (x, (1.0 / max_ft) / q)
}

/// The nominal and proposal laws of the VMD for one class at the own altitude.
struct VmdLaw {
    edges: Vec<f64>,
    /// P(L) of the class's initial network.
    layer_p: Vec<f64>,
    /// Normalisers of the nominal and proposal densities over the nominal's support.
    zp: f64,
    zq: f64,
}

impl VmdLaw {
    fn new(model: &EncounterModel, p: &Pairing) -> Self {
        let mut law = Self {
            edges: model.edges(Variable::AltitudeLayer).to_vec(),
            layer_p: model.marginal(Variable::AltitudeLayer),
            zp: 0.0,
            zq: 0.0,
        };
        // A 1 ft grid: the densities are piecewise constant with edges on whole feet.
        for k in -(p.vmd_max_ft as i64)..(p.vmd_max_ft as i64) {
            let v = k as f64 + 0.5;
            if law.nominal(v, p) > 0.0 {
                law.zp += law.nominal(v, p);
                law.zq += proposal_vmd(v, p);
            }
        }
        law
    }

    /// The class's altitude density at the own altitude + `v`: P(layer) / its
    /// width (uniform within layers), zero outside ±vmd_max_ft.
    fn nominal(&self, v: f64, p: &Pairing) -> f64 {
        let h = p.own_altitude_ft + v;
        if v.abs() > p.vmd_max_ft {
            return 0.0;
        }
        let e = &self.edges;
        (0..e.len().saturating_sub(1))
            .find(|&b| h >= e[b] && h < e[b + 1])
            .map_or(0.0, |b| self.layer_p[b] / (e[b + 1] - e[b]))
    }

    /// A VMD from the proposal, restricted to the nominal's support, and its weight p/q.
    fn draw(&self, p: &Pairing, rng: &mut impl Rng) -> (f64, f64) {
        for _ in 0..1000 {
            let v = if rng.random::<f64>() < p.near_share {
                rng.random_range(-p.vmd_near_ft..p.vmd_near_ft)
            } else {
                rng.random_range(-p.vmd_max_ft..p.vmd_max_ft)
            };
            if self.nominal(v, p) > 0.0 {
                return (v, (self.nominal(v, p) / self.zp) / (proposal_vmd(v, p) / self.zq));
            }
        }
        (0.0, 1.0)
    }
}

fn proposal_vmd(v: f64, p: &Pairing) -> f64 {
    p.near_share * f64::from(v.abs() < p.vmd_near_ft) / (2.0 * p.vmd_near_ft)
        + (1.0 - p.near_share) / (2.0 * p.vmd_max_ft)
}

fn layer_of(model: &EncounterModel, h_ft: f64) -> usize {
    let edges = model.edges(Variable::AltitudeLayer);
    let last = edges.len().saturating_sub(2);
    (0..=last).find(|&b| h_ft < edges[b + 1]).unwrap_or(last)
}

/// A track whose airspeed stays at or above the class minimum (redrawn;
/// after 50 tries the last one, its decelerations cut at the minimum).
fn draw_track(
    model: &EncounterModel,
    class: &IntruderClass,
    layer: usize,
    seconds: usize,
    rng: &mut impl Rng,
) -> Track {
    let conditions = Conditions { altitude_layer: Some(layer) };
    let mut track = model.sample_track(&conditions, seconds, rng);
    for _ in 0..50 {
        if let Some(r) = class.airspeed_kt {
            track.airspeed_kt = uniform(r, rng);
        }
        if slowest_kt(&track) >= class.min_airspeed_kt {
            return track;
        }
        track = model.sample_track(&conditions, seconds, rng);
    }
    track.airspeed_kt = track.airspeed_kt.max(class.min_airspeed_kt);
    let mut v = track.airspeed_kt;
    for s in &mut track.steps {
        if v + s.acceleration_ktps < class.min_airspeed_kt {
            s.acceleration_ktps = 0.0;
        }
        v += s.acceleration_ktps;
    }
    track
}

/// The track's lowest airspeed, kt.
fn slowest_kt(track: &Track) -> f64 {
    let mut v = track.airspeed_kt;
    let mut min = v;
    for s in &track.steps {
        v += s.acceleration_ktps;
        min = min.min(v);
    }
    min
}

/// The track as the intruder's manoeuvre schedule: runs of equal turn rate
/// and acceleration merged; each vertical-rate change a 1 s ramp centred on
/// the second boundary.
fn maneuvers_of(track: &Track) -> Vec<ManeuverConfig> {
    let seg = ManeuverConfig::segment;
    let mut out = Vec::new();
    let steps = &track.steps;
    let mut k = 0;
    while k < steps.len() {
        let (turn, accel) = (steps[k].turn_rate_dps, steps[k].acceleration_ktps);
        let mut end = k + 1;
        while end < steps.len() && steps[end].turn_rate_dps == turn && steps[end].acceleration_ktps == accel {
            end += 1;
        }
        if turn != 0.0 || accel != 0.0 {
            let mut m = seg(k as f64, (end - k) as f64);
            m.turn_rate_dps = (turn != 0.0).then_some(turn);
            m.along_track_accel_mps2 = (accel != 0.0).then_some(accel * KT_MPS);
            out.push(m);
        }
        k = end;
    }
    for k in 1..steps.len() {
        let dh = steps[k].vertical_rate_fpm - steps[k - 1].vertical_rate_fpm;
        if dh != 0.0 {
            let mut m = seg(k as f64 - 0.5, 1.0);
            m.vertical_accel_mps2 = Some(dh * FPM_MPS);
            out.push(m);
        }
    }
    out
}

/// Position and velocity at `t_s` of an intruder starting at the origin, as
/// the simulator integrates it (120 Hz).
fn fly(vel0: Vector3<f64>, maneuvers: &[ManeuverConfig], t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
    let mut i = Intruder::new(String::new(), 1.0, 1.0, Vector3::zeros(), vel0, maneuvers.to_vec());
    let dt = 1.0 / 120.0;
    let steps = (t_s / dt).round() as usize;
    for k in 0..steps {
        i.step(k as f64 * dt, dt);
    }
    (i.pos_ned_m(), i.vel_ned_mps())
}

impl MitllEncounter {
    /// The scenario file of this encounter: `pass` asks for no NMAC.
    pub fn to_toml(&self, set_seed: u64) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Generated by saa-sim from the MIT LL uncorrelated encounter model: set seed {set_seed}, index {}.",
            self.index
        );
        let _ = writeln!(s, "# Importance weight {} (docs/daa-evaluation.md).", self.weight);
        let _ = writeln!(s, "name = {:?}", self.name);
        let _ = writeln!(
            s,
            "description = \"{} ({}), HMD {:.0} ft, VMD {:.0} ft at t = {} s\"",
            self.intruder_type, self.class, self.hmd_ft, self.vmd_ft, self.duration_s
        );
        let _ = writeln!(s, "seed = {}\nduration_s = {}", self.seed, self.duration_s);
        let _ = writeln!(s, "\n[own]\nalt_m = {}", self.own_altitude_ft * FT_M);
        let _ = writeln!(s, "heading_deg = {}\nairspeed_mps = {}", self.own_heading_deg, self.own_airspeed_mps);
        let _ = writeln!(
            s,
            "\n[[intruder]]\nname = {:?}\nwingspan_m = {}\nlength_m = {}",
            self.intruder_type, self.wingspan_m, self.length_m
        );
        let [x, y, z] = self.intruder_position_ned_m;
        let [u, v, w] = self.intruder_velocity_ned_mps;
        let _ =
            writeln!(s, "\n[intruder.initial]\nposition_ned_m = [{x}, {y}, {z}]\nvelocity_ned_mps = [{u}, {v}, {w}]");
        for m in &self.maneuvers {
            let _ = writeln!(s, "\n[[intruder.maneuver]]\nstart_s = {}\nduration_s = {}", m.start_s, m.duration_s);
            if let Some(r) = m.turn_rate_dps {
                let _ = writeln!(s, "turn_rate_dps = {r}");
            }
            if let Some(a) = m.along_track_accel_mps2 {
                let _ = writeln!(s, "along_track_accel_mps2 = {a}");
            }
            if let Some(a) = m.vertical_accel_mps2 {
                let _ = writeln!(s, "vertical_accel_mps2 = {a}");
            }
        }
        let _ = writeln!(s, "\n[pass]\nno_nmac = true");
        let _ = writeln!(s, "\n[scene]\nground_alt_m = 0.0");
        let _ =
            writeln!(s, "sun_azimuth_deg = {}\nsun_elevation_deg = {}", self.sun_azimuth_deg, self.sun_elevation_deg);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(count: usize) -> MitllSet {
        MitllSet {
            seed: 7,
            count,
            name: "mitll".into(),
            pairing: Pairing::default(),
            population: Population::default(),
        }
    }

    #[test]
    fn an_encounter_depends_only_on_the_seed_and_index_and_its_scenario_parses() {
        let s = set(40);
        assert_eq!(s.sample(3).to_toml(7), s.sample(3).to_toml(7));
        assert_ne!(s.sample(3).to_toml(7), s.sample(4).to_toml(7));
        for i in 0..40 {
            let text = s.sample(i).to_toml(s.seed);
            let parsed = crate::Scenario::parse(&text, std::path::Path::new("generated.toml"));
            assert!(parsed.is_ok(), "{text}\n{:?}", parsed.err());
        }
        assert!(s.check().is_none());
    }

    #[test]
    fn the_intruder_reaches_the_drawn_miss_distances_at_the_cpa() {
        let s = set(200);
        for i in 0..200 {
            let e = s.sample(i);
            let mut intr = Intruder::new(
                String::new(),
                e.wingspan_m,
                e.length_m,
                Vector3::from(e.intruder_position_ned_m),
                Vector3::from(e.intruder_velocity_ned_mps),
                e.maneuvers.clone(),
            );
            let dt = 1.0 / 120.0;
            let h = e.own_heading_deg.to_radians();
            let own_vel = Vector3::new(h.cos(), h.sin(), 0.0) * e.own_airspeed_mps;
            let mut horizontal = Vec::new();
            let cpa_step = (s.pairing.cpa_s / dt).round() as usize;
            for k in 0..=cpa_step + 120 {
                if k == cpa_step || k == cpa_step - 120 || k == cpa_step + 120 {
                    let rel = intr.pos_ned_m() - own_vel * (k as f64 * dt);
                    horizontal.push(rel.x.hypot(rel.y));
                    if k == cpa_step {
                        assert!((rel.x.hypot(rel.y) - e.hmd_ft.abs() * FT_M).abs() < 0.01, "{i}: {rel}");
                        assert!((-rel.z - e.vmd_ft * FT_M).abs() < 0.01, "{i}: {rel}");
                    }
                }
                intr.step(k as f64 * dt, dt);
            }
            // The CPA is the horizontal closest point: closer than a second either side
            // (manoeuvres may move it a little; a second is a generous bound).
            assert!(
                horizontal[1] <= horizontal[0] + 30.0 && horizontal[1] <= horizontal[2] + 30.0,
                "{i}: {horizontal:?}"
            );
        }
    }

    /// P(|HMD| < 500 ft, |VMD| < 100 ft) under the nominal distribution, by
    /// numeric integration of the nominal densities (independent of the draws).
    fn nominal_nmac_box(model: &EncounterModel, p: &Pairing) -> f64 {
        let law = VmdLaw::new(model, p);
        let density = |v: f64| law.nominal(v, p);
        let n = 30_000;
        let dv = 2.0 * p.vmd_max_ft / n as f64;
        let (mut inside, mut total) = (0.0, 0.0);
        for k in 0..n {
            let v = -p.vmd_max_ft + (k as f64 + 0.5) * dv;
            total += density(v);
            if v.abs() < 100.0 {
                inside += density(v);
            }
        }
        (500.0 / p.hmd_max_ft) * inside / total
    }

    #[test]
    fn weighted_estimates_are_those_of_the_nominal_distribution() {
        // One class so that the nominal VMD density is one model's.
        let mut s = set(0);
        s.population.classes.truncate(1);
        let model = shipped_model("fwse").unwrap();
        let exact = nominal_nmac_box(model, &s.pairing);
        let estimate = |s: &MitllSet, n: usize| {
            let law = VmdLaw::new(model, &s.pairing);
            let draws: Vec<(f64, bool)> = (0..n)
                .map(|i| {
                    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(s.seed, i as u64));
                    let (h, wh) =
                        draw_miss(s.pairing.hmd_max_ft, s.pairing.hmd_near_ft, s.pairing.near_share, &mut rng);
                    let (v, wv) = law.draw(&s.pairing, &mut rng);
                    (wh * wv, h < 500.0 && v.abs() < 100.0)
                })
                .collect();
            let mean_w = draws.iter().map(|d| d.0).sum::<f64>() / n as f64;
            let values: Vec<f64> = draws.iter().map(|d| if d.1 { d.0 } else { 0.0 }).collect();
            let m = values.iter().sum::<f64>() / n as f64;
            let var = values.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
            (m, (var / n as f64).sqrt(), mean_w)
        };
        // Importance sampled: 20 000 draws.
        let (m, se, mean_w) = estimate(&s, 20_000);
        assert!((m - exact).abs() < 4.0 * se, "weighted {m:.3e} ± {se:.1e}, nominal {exact:.3e}");
        assert!((mean_w - 1.0).abs() < 0.05, "mean weight {mean_w}");
        // Brute force: nominal HMD (no oversampling), 400 000 draws, VMD uniform and reweighted.
        let mut brute = s.clone();
        brute.pairing.near_share = 0.0;
        let (b, bse, _) = estimate(&brute, 400_000);
        assert!(
            (m - b).abs() < 4.0 * (se * se + bse * bse).sqrt(),
            "weighted {m:.3e}, brute force {b:.3e} ± {bse:.1e}"
        );
        // The proposal pays: the same precision from 20× fewer draws.
        assert!(se < bse * 3.0, "{se} vs {bse}");
    }

    #[test]
    fn the_population_follows_its_shares_and_the_prior_is_not_the_truth() {
        let s = set(3000);
        let all: Vec<MitllEncounter> = (0..3000).map(|i| s.sample(i)).collect();
        for c in &s.population.classes {
            let got = all.iter().filter(|e| e.class == c.name).count() as f64 / all.len() as f64;
            let sigma = (c.share * (1.0 - c.share) / all.len() as f64).sqrt();
            assert!((got - c.share).abs() < 4.5 * sigma, "{}: {got} vs {}", c.name, c.share);
        }
        let eleven = all.iter().filter(|e| e.wingspan_m == 11.0).count() as f64 / all.len() as f64;
        assert!(eleven < 0.35, "{eleven}");
        let spans: Vec<f64> = all.iter().map(|e| e.wingspan_m).collect();
        assert!(spans.iter().cloned().fold(f64::INFINITY, f64::min) < 2.0);
        assert!(spans.iter().cloned().fold(0.0, f64::max) >= 17.0);
        // Intruder speeds at the start respect the class minimum.
        for e in &all {
            let c = s.population.classes.iter().find(|c| c.name == e.class).unwrap();
            let v = Vector3::from(e.intruder_velocity_ned_mps);
            assert!(v.x.hypot(v.y) >= c.min_airspeed_kt * KT_MPS - 1e-9, "{e:?}");
        }
    }

    #[test]
    fn check_names_the_bad_field() {
        let mut s = set(1);
        s.population.classes[1].model = "jet".into();
        assert_eq!(s.check().map(|c| c.0), Some("encounter_model.population.class[1].model".into()));
        let mut s = set(1);
        s.pairing.near_share = 2.0;
        assert_eq!(s.check().map(|c| c.0), Some("encounter_model.pairing.near_share".into()));
    }
}
