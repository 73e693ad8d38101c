//! Separation metrics: minimum 3-D, horizontal and vertical separation, NMAC
//! and well-clear loss under three definitions (thresholds from the
//! scenario's `[criteria]`).

use crate::scenario::SeparationCriteria;
use nalgebra::Vector3;
use serde::Serialize;

/// A minimum and when it happened.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Minimum {
    pub value_m: f64,
    pub t_s: f64,
}

impl Minimum {
    fn new() -> Self {
        Self { value_m: f64::INFINITY, t_s: f64::NAN }
    }

    fn offer(&mut self, value_m: f64, t_s: f64) {
        if value_m < self.value_m {
            *self = Self { value_m, t_s };
        }
    }
}

/// Separation from one intruder over a run.
#[derive(Debug, Clone, Serialize)]
pub struct Separation {
    pub intruder: String,
    pub min_3d: Minimum,
    pub min_horizontal: Minimum,
    pub min_vertical: Minimum,
    /// Vertical separation at the time of minimum horizontal separation, m.
    pub vertical_at_min_horizontal_m: f64,
    pub nmac: bool,
    pub nmac_first_t_s: Option<f64>,
    pub well_clear_lost: bool,
    pub well_clear_first_loss_t_s: Option<f64>,
    /// Every definition's loss, ASTM F3442's (the one above) included.
    pub well_clear: Vec<WellClearLoss>,
}

/// A run's separations over all its intruders: what the summaries report.
#[derive(Debug, Clone, PartialEq)]
pub struct OverallSeparation {
    /// The closest approaches (value m, t s), over every intruder.
    pub min_3d: Option<(f64, f64)>,
    pub min_horizontal: Option<(f64, f64)>,
    pub min_vertical: Option<(f64, f64)>,
    pub nmac: bool,
    pub well_clear_lost: bool,
    /// Per definition, the first loss with any intruder.
    pub well_clear: Vec<WellClearLoss>,
}

impl OverallSeparation {
    pub fn of(separations: &[Separation]) -> Self {
        let overall = |f: fn(&Separation) -> (f64, f64)| {
            separations.iter().map(f).filter(|(v, _)| v.is_finite()).min_by(|a, b| a.0.total_cmp(&b.0))
        };
        let well_clear = WellClearDefinition::ALL
            .map(|definition| {
                let first = separations
                    .iter()
                    .flat_map(|s| &s.well_clear)
                    .filter(|w| w.definition == definition)
                    .filter_map(|w| w.first_loss_t_s)
                    .min_by(f64::total_cmp);
                WellClearLoss { definition, lost: first.is_some(), first_loss_t_s: first }
            })
            .to_vec();
        Self {
            min_3d: overall(|s| (s.min_3d.value_m, s.min_3d.t_s)),
            min_horizontal: overall(|s| (s.min_horizontal.value_m, s.min_horizontal.t_s)),
            min_vertical: overall(|s| (s.min_vertical.value_m, s.min_vertical.t_s)),
            nmac: separations.iter().any(|s| s.nmac),
            well_clear_lost: separations.iter().any(|s| s.well_clear_lost),
            well_clear,
        }
    }
}

/// Loss of well clear under one definition.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct WellClearLoss {
    pub definition: WellClearDefinition,
    pub lost: bool,
    pub first_loss_t_s: Option<f64>,
}

/// The well-clear definitions scored, by the standard that defines them.
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum WellClearDefinition {
    /// ASTM F3442 small-UAS well clear: 2000 ft / 250 ft (`criteria.well_clear_*`).
    AstmF3442,
    /// RTCA DO-365B, non-cooperative intruders: 2200 ft / 450 ft.
    Do365bNoncooperative,
    /// RTCA DO-365 Phase I: τ_mod ≤ 35 s with HMD ≤ 4000 ft (or range ≤ DMOD 4000 ft), |Δh| ≤ 450 ft.
    Do365Phase1,
}

impl WellClearDefinition {
    pub const ALL: [WellClearDefinition; 3] =
        [WellClearDefinition::AstmF3442, WellClearDefinition::Do365bNoncooperative, WellClearDefinition::Do365Phase1];

    /// Its name in summaries and records.
    pub fn name(self) -> &'static str {
        match self {
            Self::AstmF3442 => "astm_f3442",
            Self::Do365bNoncooperative => "do365b_noncooperative",
            Self::Do365Phase1 => "do365_phase1",
        }
    }

    /// Is well clear violated with the intruder at `rel_pos` moving at `rel_vel` (intruder − own, NED)?
    /// Boundaries count as clear for the cylinders (strictly inside loses) and as
    /// violated for Phase I's thresholds (DO-365's ≤).
    pub fn violated(self, rel_pos_ned_m: Vector3<f64>, rel_vel_ned_mps: Vector3<f64>, c: &SeparationCriteria) -> bool {
        let horizontal_m = rel_pos_ned_m.x.hypot(rel_pos_ned_m.y);
        let vertical_m = rel_pos_ned_m.z.abs();
        match self {
            Self::AstmF3442 => horizontal_m < c.well_clear_horizontal_m && vertical_m < c.well_clear_vertical_m,
            Self::Do365bNoncooperative => {
                horizontal_m < c.noncooperative_horizontal_m && vertical_m < c.noncooperative_vertical_m
            }
            Self::Do365Phase1 => vertical_m <= c.phase1_zthr_m && horizontal_phase1(rel_pos_ned_m, rel_vel_ned_mps, c),
        }
    }
}

/// DO-365 Phase I's horizontal test: inside DMOD, or closing with the modified
/// tau (DMOD² − r²) / (r·ṙ) within τ*_mod and the predicted horizontal miss within HMD*.
fn horizontal_phase1(s: Vector3<f64>, v: Vector3<f64>, c: &SeparationCriteria) -> bool {
    let (sx, sy, vx, vy) = (s.x, s.y, v.x, v.y);
    let r2 = sx * sx + sy * sy;
    let dmod2 = c.phase1_dmod_m * c.phase1_dmod_m;
    if r2 <= dmod2 {
        return true;
    }
    let sv = sx * vx + sy * vy;
    if sv >= 0.0 {
        return false;
    }
    let tau_mod_s = (dmod2 - r2) / sv;
    let v2 = vx * vx + vy * vy;
    let t_cpa = (-sv / v2).max(0.0);
    let hmd_m = (sx + vx * t_cpa).hypot(sy + vy * t_cpa);
    tau_mod_s <= c.phase1_tau_mod_s && hmd_m <= c.phase1_hmd_m
}

/// Instantaneous separation, for the telemetry log.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SeparationSample {
    pub range_3d_m: f64,
    pub horizontal_m: f64,
    pub vertical_m: f64,
}

impl Separation {
    pub fn new(intruder: String) -> Self {
        Self {
            intruder,
            min_3d: Minimum::new(),
            min_horizontal: Minimum::new(),
            min_vertical: Minimum::new(),
            vertical_at_min_horizontal_m: f64::NAN,
            nmac: false,
            nmac_first_t_s: None,
            well_clear_lost: false,
            well_clear_first_loss_t_s: None,
            well_clear: WellClearDefinition::ALL
                .map(|definition| WellClearLoss { definition, lost: false, first_loss_t_s: None })
                .to_vec(),
        }
    }

    /// Positions and velocities in NED (m, m/s).
    pub fn update(
        &mut self,
        t_s: f64,
        own: (Vector3<f64>, Vector3<f64>),
        intruder: (Vector3<f64>, Vector3<f64>),
        c: &SeparationCriteria,
    ) -> SeparationSample {
        let d = intruder.0 - own.0;
        for w in &mut self.well_clear {
            if !w.lost && w.definition.violated(d, intruder.1 - own.1, c) {
                w.lost = true;
                w.first_loss_t_s = Some(t_s);
            }
        }
        let horizontal_m = d.x.hypot(d.y);
        let vertical_m = d.z.abs();
        let range_3d_m = d.norm();
        self.min_3d.offer(range_3d_m, t_s);
        if horizontal_m < self.min_horizontal.value_m {
            self.vertical_at_min_horizontal_m = vertical_m;
        }
        self.min_horizontal.offer(horizontal_m, t_s);
        self.min_vertical.offer(vertical_m, t_s);
        if horizontal_m < c.nmac_horizontal_m && vertical_m < c.nmac_vertical_m && !self.nmac {
            self.nmac = true;
            self.nmac_first_t_s = Some(t_s);
        }
        if horizontal_m < c.well_clear_horizontal_m && vertical_m < c.well_clear_vertical_m && !self.well_clear_lost {
            self.well_clear_lost = true;
            self.well_clear_first_loss_t_s = Some(t_s);
        }
        SeparationSample { range_3d_m, horizontal_m, vertical_m }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nmac_needs_both_horizontal_and_vertical_proximity() {
        let c = SeparationCriteria::default();
        let mut s = Separation::new("x".into());
        // 100 m apart horizontally but 50 m vertically: inside 500 ft, outside 100 ft.
        let still = Vector3::zeros();
        s.update(0.0, (Vector3::zeros(), still), (Vector3::new(100.0, 0.0, -50.0), still), &c);
        assert!(!s.nmac && s.well_clear_lost);
        assert!(s.well_clear.iter().all(|w| w.lost && w.first_loss_t_s == Some(0.0)), "{:?}", s.well_clear);
        s.update(1.0, (Vector3::zeros(), still), (Vector3::new(100.0, 0.0, -20.0), still), &c);
        assert!(s.nmac);
        assert_eq!(s.nmac_first_t_s, Some(1.0));
        assert_eq!(s.min_vertical.value_m, 20.0);
        assert!((s.min_3d.value_m - 100f64.hypot(20.0)).abs() < 1e-12);
    }

    const FT: f64 = 0.3048;

    fn violated(d: WellClearDefinition, pos: [f64; 3], vel: [f64; 3]) -> bool {
        d.violated(Vector3::from(pos), Vector3::from(vel), &SeparationCriteria::default())
    }

    #[test]
    fn the_cylinders_by_hand_with_their_boundaries() {
        use WellClearDefinition::*;
        let still = [0.0; 3];
        // 2100 ft away, 200 ft above: inside DO-365B's 2200 ft / 450 ft, outside ASTM's 2000 ft.
        let p = [2100.0 * FT, 0.0, -200.0 * FT];
        assert!(!violated(AstmF3442, p, still) && violated(Do365bNoncooperative, p, still));
        // 1000 ft away, 300 ft above: outside ASTM's 250 ft, inside DO-365B's 450 ft.
        let p = [0.0, 1000.0 * FT, 300.0 * FT];
        assert!(!violated(AstmF3442, p, still) && violated(Do365bNoncooperative, p, still));
        // Exactly on a boundary is clear; a millimetre inside is not.
        assert!(!violated(AstmF3442, [2000.0 * FT, 0.0, 0.0], still));
        assert!(violated(AstmF3442, [2000.0 * FT - 0.001, 0.0, 0.0], still));
        assert!(!violated(Do365bNoncooperative, [0.0, 0.0, 450.0 * FT], still));
        assert!(violated(Do365bNoncooperative, [0.0, 0.0, 450.0 * FT - 0.001], still));
    }

    #[test]
    fn phase_one_by_hand() {
        use WellClearDefinition::Do365Phase1;
        let dmod = 4000.0 * FT; // 1219.2 m
        // Head-on, closing at 100 m/s: τ_mod = (DMOD² − r²)/(r·ṙ).
        // r = 2000 m: (1219.2² − 2000²)/(2000·−100) = 12.57 s ≤ 35 s: violated.
        assert!(violated(Do365Phase1, [2000.0, 0.0, 0.0], [-100.0, 0.0, 0.0]));
        // r = 5000 m: 47.03 s > 35 s: clear. The 35 s boundary: r with (r² − DMOD²)/(100 r) = 35.
        assert!(!violated(Do365Phase1, [5000.0, 0.0, 0.0], [-100.0, 0.0, 0.0]));
        let r35 = (3500.0 + (3500.0f64 * 3500.0 + 4.0 * dmod * dmod).sqrt()) / 2.0;
        assert!(violated(Do365Phase1, [r35 - 0.01, 0.0, 0.0], [-100.0, 0.0, 0.0]));
        assert!(!violated(Do365Phase1, [r35 + 0.01, 0.0, 0.0], [-100.0, 0.0, 0.0]));
        // Diverging outside DMOD: clear however close in time; inside DMOD: violated regardless.
        assert!(!violated(Do365Phase1, [1300.0, 0.0, 0.0], [100.0, 0.0, 0.0]));
        assert!(violated(Do365Phase1, [1200.0, 0.0, 0.0], [100.0, 0.0, 0.0]));
        // Closing fast but passing 4500 ft abeam: HMD > HMD* 4000 ft, clear.
        let abeam = 4500.0 * FT;
        assert!(!violated(Do365Phase1, [1500.0, abeam, 0.0], [-100.0, 0.0, 0.0]));
        // 3500 ft abeam: HMD within 4000 ft; r = √(1500² + 1066.8²) = 1840.7 m, r·ṙ = −150 000:
        // τ_mod = (1486449 − 3388096)/−150000 = 12.7 s: violated.
        assert!(violated(Do365Phase1, [1500.0, 3500.0 * FT, 0.0], [-100.0, 0.0, 0.0]));
        // ZTHR 450 ft: the same geometry 460 ft above is clear, 440 ft above violated.
        assert!(!violated(Do365Phase1, [2000.0, 0.0, -460.0 * FT], [-100.0, 0.0, 0.0]));
        assert!(violated(Do365Phase1, [2000.0, 0.0, -440.0 * FT], [-100.0, 0.0, 0.0]));
    }
}
