//! The thesis's image processing: detection, segmentation and tracking of
//! intruders (3.5, 3.6), bearing and subtended angle (3.3), wingtips and the
//! relative direction angle (chapter 4).
//!
//! No dependency on the renderer: frames come in as 8-bit grayscale images,
//! cameras as pinhole intrinsics and rotations, so the same code runs on
//! rendered frames, image files and a real camera's video.

pub mod alpha;
pub mod components;
pub mod features;
pub mod filter;
pub mod image;
pub mod segment;

pub use alpha::{AlphaAverage, Unobservable, relative_direction_angle};
pub use filter::Polarity;
pub use image::{GrayImage, Rect};
pub use segment::{Detection, Detector, DetectorConfig, ScoreConfig, SearchPlan};
pub mod measure;
pub mod tracker;
pub use measure::{MAX_THICKNESS_OVER_SPAN, Measurement, PinholeCamera, measure};
pub use tracker::{Track, Tracker, TrackerConfig};
pub mod pipeline;
pub mod pose;
pub use pipeline::{
    CameraPipeline, DetectionReport, FrameResult, FrameSearch, OwnEstimate, PipelineConfig, TrackReport,
};
