//! The flight controller's software, as it would run on the board: it sees
//! only sensor samples (IMU, magnetometer, static and differential pressure,
//! GPS) and guidance, never the simulator's truth.
//!
//! - [`AttitudeFilter`]: the Mahony AHRS of `estimator::ahrs` (the SAA
//!   computer runs its own instance of the same algorithm).
//! - [`Autopilot`]: altitude hold (baro, complementary-filtered with the IMU),
//!   calibrated-airspeed hold (pitot) and course hold (GPS course between fixes
//!   propagated with the estimated yaw), through inner pitch and
//!   roll loops and a yaw damper. Gains are for the 10 kg, 3.2 m `saa_uav`.

mod autopilot;

pub use autopilot::{Autopilot, AutopilotConfig, AutopilotStatus, SensorInputs, Waypoint};
pub use estimator::ahrs::AttitudeFilter;
