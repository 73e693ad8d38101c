//! The simulation clock: integer ticks of a base rate that every rate group
//! divides, so each group fires on exact ticks.

use saa_types::SimTime;

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// The largest base rate we accept (keeps the tick loop cheap).
pub const MAX_BASE_HZ: u64 = 1_000_000;

/// A periodic activity (FDM step, a sensor, the controller).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RateGroup {
    pub name: &'static str,
    pub hz: u32,
    period_ticks: u64,
}

impl RateGroup {
    pub fn period_ticks(&self) -> u64 {
        self.period_ticks
    }

    pub fn period_s(&self) -> f64 {
        1.0 / f64::from(self.hz)
    }

    /// Whether this group runs at `tick`.
    pub fn due(&self, tick: u64) -> bool {
        tick.is_multiple_of(self.period_ticks)
    }
}

/// The base rate and its rate groups.
#[derive(Debug, Clone)]
pub struct Clock {
    base_hz: u32,
    groups: Vec<RateGroup>,
}

impl Clock {
    /// The base rate is the least common multiple of all group rates.
    pub fn new(rates: &[(&'static str, u32)]) -> Result<Self, String> {
        let mut base: u64 = 1;
        for (name, hz) in rates {
            if *hz == 0 {
                return Err(format!("rate of {name} must be positive"));
            }
            base = base / gcd(base, u64::from(*hz)) * u64::from(*hz);
            if base > MAX_BASE_HZ {
                return Err(format!(
                    "the rates {:?} need a base rate above {MAX_BASE_HZ} Hz; pick rates with a smaller common multiple",
                    rates.iter().map(|(n, h)| format!("{n} {h} Hz")).collect::<Vec<_>>()
                ));
            }
        }
        let base_hz = base as u32;
        let groups =
            rates.iter().map(|(name, hz)| RateGroup { name, hz: *hz, period_ticks: base / u64::from(*hz) }).collect();
        Ok(Self { base_hz, groups })
    }

    pub fn base_hz(&self) -> u32 {
        self.base_hz
    }

    pub fn group(&self, name: &str) -> RateGroup {
        *self.groups.iter().find(|g| g.name == name).unwrap_or_else(|| panic!("no rate group named {name}"))
    }

    pub fn time(&self, tick: u64) -> SimTime {
        SimTime::new(tick, self.base_hz)
    }

    /// Ticks needed to cover `seconds` (rounded to the nearest tick).
    pub fn ticks_for(&self, seconds: f64) -> u64 {
        (seconds * f64::from(self.base_hz)).round().max(0.0) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base_rate_is_the_lcm_and_groups_land_on_exact_ticks() {
        let clock = Clock::new(&[("fdm", 120), ("camera", 50), ("gps", 5), ("imu", 120)]).unwrap();
        assert_eq!(clock.base_hz(), 600);
        let fdm = clock.group("fdm");
        let cam = clock.group("camera");
        assert_eq!(fdm.period_ticks(), 5);
        assert_eq!(cam.period_ticks(), 12);
        // Over one second: exactly 120 FDM steps, 50 frames, 5 fixes.
        let count = |g: RateGroup| (0..600).filter(|t| g.due(*t)).count();
        assert_eq!(count(fdm), 120);
        assert_eq!(count(cam), 50);
        assert_eq!(count(clock.group("gps")), 5);
        assert_eq!(clock.time(600).seconds(), 1.0);
        assert_eq!(clock.time(1).nanos(), 1_666_666);
    }

    #[test]
    fn rejects_zero_and_runaway_rates() {
        assert!(Clock::new(&[("a", 0)]).is_err());
        assert!(Clock::new(&[("a", 9973), ("b", 9967), ("c", 9949)]).is_err());
    }
}
