//! Headless camera rendering (wgpu): camera rig, sky and clouds, terrain,
//! intruder aircraft, per-frame ground truth.
//!
//! Not implemented yet — this crate is the rendering issue's. Nothing in the
//! closed loop depends on it today: `saa-sim run` renders no frames, and its
//! summary says so ("detection: not in the loop yet").
