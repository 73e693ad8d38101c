//! Estimation and avoidance (thesis Fig 3.1): the intruder relative-state EKF
//! (3.3), the GPS/IMU/camera attitude EKF (7.3), collision risk and the
//! avoidance decision and manoeuvre (2.1), and a Mahony AHRS (gyro integration
//! corrected by the accelerometer's gravity direction, centripetal term removed
//! with airspeed, and the magnetometer for heading, with gyro-bias estimation).

pub mod ahrs;
pub mod avoid;
pub mod intruder;
pub mod nav;
pub mod risk;
pub mod synthetic;

pub use intruder::{AlphaMeasurement, BearingMeasurement, IntruderEkf, IntruderEkfConfig};
