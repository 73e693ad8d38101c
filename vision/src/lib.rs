//! The thesis's image processing: detection, segmentation and tracking of
//! intruders (3.5, 3.6), bearing and subtended angle (3.3), wingtips and the
//! relative direction angle (chapter 4), camera rotation estimation (chapter 5).
//!
//! Not implemented yet — the vision issues fill this crate. `saa-sim run`
//! reports detection fields as null until then.
