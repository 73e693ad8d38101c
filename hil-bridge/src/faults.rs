//! Seeded, reproducible fault injection on a link: drop, delay with jitter
//! (which also reorders), duplicate, corrupt (one bit flip, caught by the
//! CRCs), and outage windows in simulation time.
//!
//! A unit's fate is a pure function of (seed, direction, packet type, packet
//! sequence number, retransmission attempt, fragment index): the same packets
//! meet the same faults in every run, whatever the wall-clock timing.

use serde::{Deserialize, Serialize};
use std::time::Duration;

/// Faults for one link (both directions), from the scenario's
/// `[flight_controller.faults]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Probability that a wire unit (datagram, serial frame, CAN frame) is lost.
    pub drop: f64,
    /// Probability that a unit is delivered twice.
    pub duplicate: f64,
    /// Probability that one bit of a unit is flipped.
    pub corrupt: f64,
    /// Fixed extra latency, ms.
    pub delay_ms: f64,
    /// Extra latency uniform in 0…jitter_ms (units overtake each other).
    pub jitter_ms: f64,
    /// Simulation-time windows `[start_s, end_s]` in which nothing gets through.
    pub outages: Vec<[f64; 2]>,
}

impl FaultConfig {
    pub fn is_clean(&self) -> bool {
        *self == Self::default()
    }

    pub fn validate(&self) -> Result<(), (String, String)> {
        for (name, p) in [("drop", self.drop), ("duplicate", self.duplicate), ("corrupt", self.corrupt)] {
            if !(0.0..=1.0).contains(&p) {
                return Err((name.into(), format!("a probability is 0…1, got {p}")));
            }
        }
        for (name, v) in [("delay_ms", self.delay_ms), ("jitter_ms", self.jitter_ms)] {
            if !(v.is_finite() && (0.0..=10_000.0).contains(&v)) {
                return Err((name.into(), format!("must be 0…10000 ms, got {v}")));
            }
        }
        for w in &self.outages {
            if !(w[0].is_finite() && w[1].is_finite() && w[0] >= 0.0 && w[1] > w[0]) {
                return Err((
                    "outages".into(),
                    format!("a window is [start_s, end_s] with end > start ≥ 0, got {w:?}"),
                ));
            }
        }
        Ok(())
    }
}

/// Which way a unit travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Simulator → controller.
    Up = 1,
    /// Controller → simulator.
    Down = 2,
}

/// What happens to one unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Fate {
    pub drop: bool,
    pub duplicate: bool,
    /// Bit to flip, modulo the unit's length in bits.
    pub corrupt_bit: Option<u32>,
    pub delay: Duration,
}

/// Identity of a unit for its fate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnitKey {
    pub kind: u8,
    pub seq: u32,
    pub attempt: u32,
    pub fragment: u32,
}

#[derive(Debug, Clone)]
pub struct Faults {
    cfg: FaultConfig,
    seed: u64,
}

/// SplitMix64: a well-mixed 64-bit hash of the key.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Faults {
    pub fn new(cfg: FaultConfig, seed: u64) -> Self {
        Self { cfg, seed }
    }

    pub fn config(&self) -> &FaultConfig {
        &self.cfg
    }

    fn uniform(&self, dir: Direction, key: UnitKey, purpose: u64) -> f64 {
        let mut h = mix(self.seed ^ 0x5aa5_0000_0000_0000);
        for part in [
            dir as u64,
            u64::from(key.kind),
            u64::from(key.seq),
            u64::from(key.attempt),
            u64::from(key.fragment),
            purpose,
        ] {
            h = mix(h ^ part);
        }
        (h >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn fate(&self, dir: Direction, key: UnitKey, t_ns: u64) -> Fate {
        let t_s = t_ns as f64 * 1e-9;
        if self.cfg.outages.iter().any(|w| t_s >= w[0] && t_s <= w[1]) {
            return Fate { drop: true, ..Fate::default() };
        }
        let drop = self.uniform(dir, key, 1) < self.cfg.drop;
        let duplicate = self.uniform(dir, key, 2) < self.cfg.duplicate;
        let corrupt_bit =
            (self.uniform(dir, key, 3) < self.cfg.corrupt).then(|| (self.uniform(dir, key, 4) * 4096.0) as u32);
        let delay_ms = self.cfg.delay_ms + self.cfg.jitter_ms * self.uniform(dir, key, 5);
        Fate { drop, duplicate, corrupt_bit, delay: Duration::from_secs_f64(delay_ms / 1000.0) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(seq: u32) -> UnitKey {
        UnitKey { kind: 0x10, seq, attempt: 0, fragment: 0 }
    }

    #[test]
    fn fates_are_reproducible_and_near_their_probabilities() {
        let cfg = FaultConfig { drop: 0.2, duplicate: 0.05, corrupt: 0.01, jitter_ms: 50.0, ..FaultConfig::default() };
        let a = Faults::new(cfg.clone(), 9);
        let b = Faults::new(cfg, 9);
        let n = 20_000;
        let fates: Vec<Fate> = (0..n).map(|s| a.fate(Direction::Up, key(s), 0)).collect();
        assert!(fates.iter().zip((0..n).map(|s| b.fate(Direction::Up, key(s), 0))).all(|(x, y)| *x == y));
        let drops = fates.iter().filter(|f| f.drop).count() as f64 / f64::from(n);
        assert!((drops - 0.2).abs() < 0.01, "{drops}");
        let max_delay = fates.iter().map(|f| f.delay).max().unwrap();
        assert!(max_delay <= Duration::from_millis(50) && max_delay > Duration::from_millis(49));
        // A retransmission meets a fate of its own.
        let retry = UnitKey { attempt: 1, ..key(7) };
        let differs = (0..100)
            .filter(|s| a.fate(Direction::Up, UnitKey { seq: *s, ..retry }, 0) != a.fate(Direction::Up, key(*s), 0))
            .count();
        assert!(differs > 50);
    }

    #[test]
    fn outages_drop_everything_inside_the_window() {
        let f = Faults::new(FaultConfig { outages: vec![[10.0, 12.0]], ..FaultConfig::default() }, 1);
        assert!(f.fate(Direction::Down, key(1), 11_000_000_000).drop);
        assert!(!f.fate(Direction::Down, key(1), 9_000_000_000).drop);
        assert!(FaultConfig { outages: vec![[5.0, 4.0]], ..FaultConfig::default() }.validate().is_err());
    }
}
