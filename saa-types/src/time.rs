use serde::{Deserialize, Serialize};

/// Simulated time as an integer count of base-rate ticks: every rate group
/// (FDM, IMU, GPS, camera, controller) fires on exact ticks, so runs replay
/// bit for bit and no rate drifts against another.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct SimTime {
    pub tick: u64,
    pub base_hz: u32,
}

impl SimTime {
    pub const fn new(tick: u64, base_hz: u32) -> Self {
        Self { tick, base_hz }
    }

    pub fn seconds(self) -> f64 {
        self.tick as f64 / f64::from(self.base_hz)
    }

    /// Nanoseconds since the start (exact while tick·1e9 fits in u128, always).
    pub fn nanos(self) -> u64 {
        (u128::from(self.tick) * 1_000_000_000u128 / u128::from(self.base_hz)) as u64
    }
}
