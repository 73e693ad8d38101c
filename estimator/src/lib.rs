//! Estimation and avoidance: the intruder relative-state EKF (thesis 3.3),
//! the GPS/IMU/camera attitude EKF (7.3), collision risk and avoidance
//! manoeuvres.
//!
//! Not implemented yet — the estimation/avoidance issue fills this crate.
//! `saa-sim run` flies no avoidance until then; its estimator fields are null.
