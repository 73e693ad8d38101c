//! The saa-hil simulation server: scenario files, the simulation clock, the
//! JSBSim own aircraft, double-integrator intruders, sensor models, the
//! flight controller in the loop, separation metrics, telemetry and summaries.
//! The `saa-sim` binary (src/main.rs) is its command line.

pub mod attitude_experiment;
pub mod camera_rotation;
pub mod camera_stage;
pub mod campaign;
pub mod clock;
pub mod detect;
pub mod encounters;
pub mod error;
pub mod foxglove;
pub mod frames;
pub mod intruder;
pub mod launch;
pub mod live;
pub mod measured;
pub mod metrics;
pub mod own_aircraft;
pub mod px4_flight;
pub mod recover;
pub mod replay;
pub mod report;
pub mod rotation_experiment;
pub mod runner;
pub mod saa;
pub mod scenario;
pub mod sensors;
pub mod serve;
pub mod suite;
pub mod summary;
pub mod svg_plot;
pub mod telemetry;
pub mod vision;

pub use error::{Result, SimError};
pub use runner::{RunOptions, run};
pub use scenario::Scenario;
