//! The flight controller's software, as it would run on the board: it sees
//! only sensor samples (IMU, magnetometer, static and differential pressure,
//! GPS) and guidance, never the simulator's truth.
//!
//! - [`AttitudeFilter`]: a Mahony complementary filter (gyro integration
//!   corrected by the accelerometer's gravity direction, with the centripetal
//!   term removed using airspeed, and by the magnetometer for heading) with
//!   gyro-bias estimation.
//! - [`Autopilot`]: altitude hold (baro, complementary-filtered with the IMU),
//!   calibrated-airspeed hold (pitot) and course hold (GPS course between fixes
//!   propagated with the estimated yaw), through inner pitch and
//!   roll loops and a yaw damper. Gains are for the 10 kg, 3.2 m `saa_uav`.

mod attitude;
mod autopilot;

pub use attitude::AttitudeFilter;
pub use autopilot::{Autopilot, AutopilotConfig, AutopilotStatus, SensorInputs, Waypoint};
