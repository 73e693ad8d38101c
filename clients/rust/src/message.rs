//! The messages, as serde types: what the simulator sends (hello, capture)
//! and what the computer answers (detections).

use serde::{Deserialize, Serialize};

/// What the simulator's hello says of the run.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RunInfo {
    pub scenario: String,
    pub seed: u64,
    /// Answers take effect this long after their capture (simulation time), s.
    pub latency_s: f64,
    pub realtime: bool,
}

/// One camera of the rig: OpenCV intrinsics and the mount.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CameraInfo {
    pub id: usize,
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Body ← camera, row-major.
    pub body_from_cam: [[f64; 3]; 3],
    pub pixel_format: String,
}

/// The simulator's hello.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Hello {
    pub protocol: String,
    pub version: u64,
    pub run: RunInfo,
    pub cameras: Vec<CameraInfo>,
}

/// The SAA computer's own estimate at the capture (`None` until ready).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
pub struct Own {
    /// NED ← body, row-major.
    pub ned_from_body: Option<[[f64; 3]; 3]>,
    pub height_agl_m: Option<f64>,
}

/// One camera's frame of a capture, row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub camera: usize,
    pub width: u32,
    pub height: u32,
    pub format: crate::PixelFormat,
    /// `pixels` are JPEG bytes (asked for with `Options::jpeg_quality`).
    pub jpeg: bool,
    pub pixels: Vec<u8>,
}

/// One capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    pub seq: u64,
    pub t_s: f64,
    /// The usable frames (a camera whose frame was unusable is left out).
    pub frames: Vec<Frame>,
    pub own: Own,
    /// The own sensor samples since the previous capture, as sent (`kind` and its fields).
    pub sensors: Vec<serde_json::Value>,
}

/// What the simulator sent next.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    Capture(Capture),
    /// The run is over.
    Bye,
}

/// One detection. `centroid_px` and `box_px` are required; the rest is
/// optional: what is left out the simulator measures on the frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Detection {
    pub centroid_px: [f64; 2],
    /// x0, y0, x1, y1, inclusive.
    pub box_px: [u32; 4],
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wingtips_px: Option<[[f64; 2]; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub score: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub binary_centroid_px: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pixels: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub span_px: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contrast: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_contrast: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_sigma: Option<f64>,
    /// The background's structure around it: robust σ about a fitted plane, grey levels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clutter_sigma: Option<f64>,
    /// The silhouette's extent across the wingtip chord, px.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thickness_px: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sharpness: Option<f64>,
    /// `dark` or `bright`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub polarity: Option<String>,
    /// The window it was segmented in: x0, y0, x1, y1, half-open.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub roi_px: Option<[usize; 4]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at_image_border: Option<bool>,
}

/// One camera's answer.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct CameraDetections {
    pub camera: usize,
    pub detections: Vec<Detection>,
    /// Objects dropped as ground objects (informational).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub below_horizon: Option<u32>,
    /// Whether the whole frame was searched (default: yes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub full_frame: Option<bool>,
}
