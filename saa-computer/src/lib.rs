//! The onboard SAA computer of the thesis (Fig 3.1), behind a message
//! boundary: it takes what the aircraft's computer gets — camera frames with
//! their capture time and camera model, and the own sensor samples (IMU,
//! magnetometer, barometer, pitot, GPS) — and returns what it produces:
//! detections, tracks, intruder estimates, the decision and guidance.
//!
//! No truth, no telemetry, no simulator types: this crate depends on the
//! algorithms (`vision`, `estimator`) and the message types (`saa-types`)
//! only, which `cargo tree -p saa-computer` shows. Scoring against the truth
//! is the simulation's business, from what the computer returned.
//!
//! - [`SaaComputer`]: the loop's side of the boundary (sensor samples in,
//!   captures announced, their outputs taking effect, guidance out);
//!   [`ThesisComputer`] is the built-in implementation.
//! - [`FrameProcessor`]: the frame processing of a capture, on worker
//!   threads: [`VisionComputer`] (the thesis chain) or
//!   [`external::ExternalVision`] (detections from another process over
//!   `docs/saa-protocol.md`, through our trackers).

pub mod camera;
pub mod computer;
pub mod decision;
pub mod external;
pub mod frame_region;
pub mod own;
pub mod rotation;
pub mod vision;

pub use camera::CameraModel;
pub use computer::{CaptureInput, Effect, ExternalGuidance, SaaComputer, ThesisComputer, ThesisConfig};
pub use decision::{DecisionReport, DecisionStage, EstimatorConfig, GuidanceSource, SaaStep};
pub use own::{OwnEstimator, OwnMotion, OwnSnapshot};
pub use rotation::{RotationComputer, RotationConfig, RotationOutput};
pub use vision::{CameraOutput, FrameProcessor, VisionComputer, VisionOutput};
