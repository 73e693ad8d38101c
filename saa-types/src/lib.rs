//! What crosses crate boundaries in saa-hil: simulation time, the earth and
//! body frames (thesis 3.1), standard-atmosphere helpers, sensor samples and
//! actuator commands. No I/O, no wall clock.
//!
//! Frames: `_ned` is the local North-East-Down tangent frame at the scenario
//! origin (the thesis's earth frame, treated as inertial); `_body` is x forward,
//! y right, z down at the CG. `ned_from_body` rotates body vectors into NED.

pub mod atmosphere;
pub mod config;
pub mod geodesy;
pub mod messages;
pub mod names;
pub mod time;

pub use geodesy::{Geodetic, LocalFrame};
pub use messages::{
    ActuatorCommand, BaroSample, GpsFix, GpsFixType, Guidance, ImuSample, MagSample, PitotSample, SaaStatus,
    SensorSample,
};
pub use time::SimTime;

/// Standard gravity, m/s².
pub const G0_MPS2: f64 = 9.806_65;
pub const FT_TO_M: f64 = 0.3048;
pub const M_TO_FT: f64 = 1.0 / 0.3048;
pub const KT_TO_MPS: f64 = 1852.0 / 3600.0;
pub const PSF_TO_PA: f64 = 47.880_258_888_9;
pub const SLUG_FT3_TO_KG_M3: f64 = 515.378_818;
