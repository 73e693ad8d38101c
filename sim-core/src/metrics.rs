//! Separation metrics: minimum 3-D, horizontal and vertical separation, NMAC
//! and well-clear loss (thresholds from the scenario's `[criteria]`).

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
        }
    }

    pub fn update(
        &mut self,
        t_s: f64,
        own_ned_m: Vector3<f64>,
        intruder_ned_m: Vector3<f64>,
        c: &SeparationCriteria,
    ) -> SeparationSample {
        let d = intruder_ned_m - own_ned_m;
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
        s.update(0.0, Vector3::zeros(), Vector3::new(100.0, 0.0, -50.0), &c);
        assert!(!s.nmac && s.well_clear_lost);
        s.update(1.0, Vector3::zeros(), Vector3::new(100.0, 0.0, -20.0), &c);
        assert!(s.nmac);
        assert_eq!(s.nmac_first_t_s, Some(1.0));
        assert_eq!(s.min_vertical.value_m, 20.0);
        assert!((s.min_3d.value_m - 100f64.hypot(20.0)).abs() < 1e-12);
    }
}
