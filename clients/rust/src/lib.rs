//! The SAA computer's side of the saa-hil external SAA computer protocol
//! (`docs/saa-protocol.md`, version 1): listen, shake hands, take each
//! capture (frames, the own estimate, sensor samples) and answer it with
//! detections. Independent of the simulator's crates: a detector written in
//! Rust depends on this one only.
//!
//! ```no_run
//! let listener = saa_client::Listener::bind("127.0.0.1:5760")?;
//! let mut session = listener.accept("my-detector")?;
//! while let saa_client::Message::Capture(capture) = session.receive()? {
//!     let answer: Vec<saa_client::CameraDetections> = Vec::new(); // your detector here
//!     session.answer(capture.seq, &answer)?;
//! }
//! # Ok::<(), saa_client::ClientError>(())
//! ```

mod message;
mod transport;

pub use message::{CameraDetections, CameraInfo, Capture, Detection, Frame, Hello, Message, Own, RunInfo};
pub use transport::{FrameTransport, Listener, Options, PixelFormat, Session};

/// The protocol version this crate speaks.
pub const PROTOCOL_VERSION: u64 = 1;
/// The longest JSON header either side accepts, bytes.
pub const MAX_HEADER_BYTES: usize = 1 << 20;
/// The largest capture payload this side accepts, bytes (eight 4K frames).
pub const MAX_PAYLOAD_BYTES: u64 = 8 * 3840 * 2160;

/// Why a session failed.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The simulator sent something the protocol does not allow.
    #[error("protocol: {0}")]
    Protocol(String),
    #[error("the simulator speaks protocol version {got}; this client speaks {PROTOCOL_VERSION}")]
    Version { got: u64 },
}
