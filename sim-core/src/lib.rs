//! The simulation core of saa-hil: scenario files (plain data and their
//! checks), the simulation clock, the JSBSim own aircraft, intruders, sensor
//! models, the camera stage, the flight controller in the loop, separation
//! metrics, the scoring of the SAA computer against the truth, telemetry and
//! summaries. One run is a [`runner::Sim`] (build, step, finish); the
//! application (`sim-server`: the CLI, `serve`, suites, reports) is on top.

pub mod camera_rotation;
pub mod camera_stage;
pub mod clock;
pub mod error;
pub mod foxglove_live;
pub mod foxglove_views;
pub mod frames;
pub mod intruder;
pub mod launch;
pub mod live;
pub mod measured;
pub mod metrics;
pub mod own_aircraft;
pub mod progress;
pub mod px4_flight;
pub mod recover;
pub mod recovered_summary;
pub mod runner;
pub mod saa;
pub mod scenario;
pub mod sensors;
pub mod summary;
pub mod telemetry;
pub mod vision;

pub use error::{Result, SimError};
pub use runner::{RunOptions, Sim, Tick, run};
pub use saa_computer::external::ComputerSpec;
pub use scenario::Scenario;
