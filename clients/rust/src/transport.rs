//! Listening, framing (a `u32` LE header length, the JSON header, the
//! payload), the handshake and the capture/answer exchange.

use crate::message::{CameraDetections, Capture, Frame, Hello, Message, Own};
use crate::{ClientError, MAX_HEADER_BYTES, MAX_PAYLOAD_BYTES, PROTOCOL_VERSION};
use serde::Deserialize;
use serde_json::{Value, json};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;

/// Where the computer listens: `HOST:PORT` or `unix:PATH`.
#[derive(Debug)]
pub enum Listener {
    Tcp(TcpListener),
    Unix(UnixListener, PathBuf),
}

impl Listener {
    /// Binds `HOST:PORT` (port 0: any free one) or `unix:PATH` (a stale socket file is replaced).
    pub fn bind(addr: &str) -> Result<Self, ClientError> {
        match addr.strip_prefix("unix:") {
            Some(path) => {
                let path = PathBuf::from(path);
                if std::fs::symlink_metadata(&path)
                    .is_ok_and(|m| std::os::unix::fs::FileTypeExt::is_socket(&m.file_type()))
                {
                    std::fs::remove_file(&path)?;
                }
                Ok(Self::Unix(UnixListener::bind(&path)?, path))
            }
            None => Ok(Self::Tcp(TcpListener::bind(addr)?)),
        }
    }

    /// The address as `--saa external:` takes it.
    pub fn address(&self) -> Result<String, ClientError> {
        Ok(match self {
            Self::Tcp(l) => l.local_addr()?.to_string(),
            Self::Unix(_, path) => format!("unix:{}", path.display()),
        })
    }

    /// Waits for the simulator and shakes hands, answering as `name`; the
    /// frames come inline, after each capture's header.
    pub fn accept(&self, name: &str) -> Result<Session, ClientError> {
        self.accept_with(name, &Options::default())
    }

    /// As [`Listener::accept`], asking for the frames as `options` says
    /// (shared memory only where the simulator offers it: on this machine).
    pub fn accept_with(&self, name: &str, options: &Options) -> Result<Session, ClientError> {
        let stream = match self {
            Self::Tcp(l) => {
                let (s, _) = l.accept()?;
                s.set_nodelay(true)?;
                Stream::Tcp(s)
            }
            Self::Unix(l, _) => Stream::Unix(l.accept()?.0),
        };
        Session::handshake(stream, name, options)
    }
}

/// What the computer asks of the frames in its hello.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Options {
    pub transport: FrameTransport,
    /// `Rgb8`: colour cameras' frames in colour (grey cameras send grey).
    pub pixel_format: PixelFormat,
    /// JPEG at this quality (1–100) for slow links; the frames' `pixels`
    /// are then the JPEG bytes, for the application to decode.
    pub jpeg_quality: Option<u8>,
}

/// A frame's pixels: one byte a pixel, or three (R, G, B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PixelFormat {
    #[default]
    Gray8,
    Rgb8,
}

impl PixelFormat {
    fn name(self) -> &'static str {
        match self {
            Self::Gray8 => "gray8",
            Self::Rgb8 => "rgb8",
        }
    }

    fn channels(self) -> usize {
        match self {
            Self::Gray8 => 1,
            Self::Rgb8 => 3,
        }
    }
}

/// How the frames travel from the simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrameTransport {
    /// In the capture message, after its header.
    #[default]
    Inline,
    /// Through a file on tmpfs the simulator names in each capture (`shm`):
    /// the pixels cross no socket. Same machine only.
    Shm,
}

impl Drop for Listener {
    fn drop(&mut self) {
        if let Self::Unix(_, path) = self {
            let _ = std::fs::remove_file(path);
        }
    }
}

#[derive(Debug)]
enum Stream {
    Tcp(TcpStream),
    Unix(UnixStream),
}

impl Stream {
    fn io(&mut self) -> &mut dyn ReadWrite {
        match self {
            Self::Tcp(s) => s,
            Self::Unix(s) => s,
        }
    }
}

trait ReadWrite: Read + Write {}
impl<T: Read + Write> ReadWrite for T {}

/// One run, from the hello to the bye.
#[derive(Debug)]
pub struct Session {
    stream: Stream,
    pub hello: Hello,
    /// The frames' transport agreed in the handshake.
    pub transport: FrameTransport,
    /// The simulator's frame region, once a capture named it.
    region: Option<(PathBuf, std::fs::File)>,
}

impl Session {
    fn handshake(mut stream: Stream, name: &str, options: &Options) -> Result<Self, ClientError> {
        let (header, _) = read_message(stream.io())?;
        if header["type"] != "hello" {
            return Err(ClientError::Protocol(format!("the first message is {}, not a hello", header["type"])));
        }
        let got = header["version"].as_u64().ok_or_else(|| ClientError::Protocol("hello without a version".into()))?;
        if got != PROTOCOL_VERSION {
            return Err(ClientError::Version { got });
        }
        let hello = Hello::deserialize(&header).map_err(|e| ClientError::Protocol(format!("hello: {e}")))?;
        let offered = header["frame_transports"].as_array().is_some_and(|a| a.iter().any(|t| t == "shm"));
        let transport = if offered { options.transport } else { FrameTransport::Inline };
        let frames = match transport {
            FrameTransport::Inline => "inline",
            FrameTransport::Shm => "shm",
        };
        let answer = json!({"type": "hello", "version": PROTOCOL_VERSION, "name": name, "returns": "detections", "frames": frames});
        write_message(stream.io(), &answer)?;
        Ok(Self { stream, hello, transport, region: None })
    }

    /// The next capture, or the bye.
    pub fn receive(&mut self) -> Result<Message, ClientError> {
        let (header, payload) = read_message(self.stream.io())?;
        match header["type"].as_str() {
            Some("capture") => {
                let source = match header.get("shm") {
                    Some(shm) => Pixels::Region(self.region(shm)?),
                    None => Pixels::Payload(payload),
                };
                capture(&header, &source).map(Message::Capture)
            }
            Some("bye") => Ok(Message::Bye),
            _ => Err(ClientError::Protocol(format!("a message of type {}", header["type"]))),
        }
    }

    /// The simulator's frame region, opened when first named, and its length.
    fn region(&mut self, shm: &Value) -> Result<(&std::fs::File, u64), ClientError> {
        let path = shm["path"].as_str().ok_or_else(|| ClientError::Protocol("`shm` without a path".into()))?;
        let len = shm["len"].as_u64().ok_or_else(|| ClientError::Protocol(format!("`shm.len` {}", shm["len"])))?;
        if self.region.as_ref().is_none_or(|(p, _)| p.as_path() != std::path::Path::new(path)) {
            self.region = Some((PathBuf::from(path), std::fs::File::open(path)?));
        }
        let (_, file) = self.region.as_ref().ok_or_else(|| ClientError::Protocol("no frame region".into()))?;
        Ok((file, len))
    }

    /// Answers capture `seq` with every camera's detections.
    pub fn answer(&mut self, seq: u64, cameras: &[CameraDetections]) -> Result<(), ClientError> {
        write_message(self.stream.io(), &json!({"type": "detections", "seq": seq, "cameras": cameras}))
    }
}

#[derive(Deserialize)]
struct FrameHeader {
    camera: usize,
    width: u32,
    height: u32,
    format: String,
    #[serde(default)]
    compression: Option<String>,
    offset: usize,
    len: usize,
}

#[derive(Deserialize)]
struct CaptureHeader {
    seq: u64,
    t_s: f64,
    frames: Vec<FrameHeader>,
    own: Own,
    #[serde(default)]
    sensors: Vec<Value>,
}

/// Where a capture's pixels are: after its header, or in the frame region.
enum Pixels<'a> {
    Payload(Vec<u8>),
    Region((&'a std::fs::File, u64)),
}

impl Pixels<'_> {
    /// `len` bytes at `offset` (one copy out of the region).
    fn get(&self, offset: usize, len: usize) -> Option<Vec<u8>> {
        let end = offset.checked_add(len)?;
        match self {
            Self::Payload(p) => p.get(offset..end).map(<[u8]>::to_vec),
            Self::Region((file, region_len)) => {
                if end as u64 > *region_len {
                    return None;
                }
                let mut out = vec![0u8; len];
                std::os::unix::fs::FileExt::read_exact_at(*file, &mut out, offset as u64).ok()?;
                Some(out)
            }
        }
    }
}

fn capture(header: &Value, source: &Pixels<'_>) -> Result<Capture, ClientError> {
    let h = CaptureHeader::deserialize(header).map_err(|e| ClientError::Protocol(format!("capture: {e}")))?;
    let mut frames = Vec::with_capacity(h.frames.len());
    for f in h.frames {
        let bad = |why: String| ClientError::Protocol(format!("capture {}, camera {}: {why}", h.seq, f.camera));
        let format = match f.format.as_str() {
            "gray8" => PixelFormat::Gray8,
            "rgb8" => PixelFormat::Rgb8,
            other => return Err(bad(format!("pixel format {other:?}"))),
        };
        let jpeg = match f.compression.as_deref() {
            None | Some("none") => false,
            Some("jpeg") => true,
            Some(other) => return Err(bad(format!("compression {other:?}"))),
        };
        if !jpeg && f.len != f.width as usize * f.height as usize * format.channels() {
            return Err(bad(format!("{} bytes for {}×{} {}", f.len, f.width, f.height, format.name())));
        }
        let pixels = source.get(f.offset, f.len).ok_or_else(|| bad("outside the payload".into()))?;
        frames.push(Frame { camera: f.camera, width: f.width, height: f.height, format, jpeg, pixels });
    }
    Ok(Capture { seq: h.seq, t_s: h.t_s, frames, own: h.own, sensors: h.sensors })
}

fn read_message(r: &mut dyn Read) -> Result<(Value, Vec<u8>), ClientError> {
    let mut len = [0u8; 4];
    r.read_exact(&mut len)?;
    let len = u32::from_le_bytes(len) as usize;
    if len > MAX_HEADER_BYTES {
        return Err(ClientError::Protocol(format!("a header of {len} bytes (at most {MAX_HEADER_BYTES})")));
    }
    let mut text = vec![0u8; len];
    r.read_exact(&mut text)?;
    let header: Value =
        serde_json::from_slice(&text).map_err(|e| ClientError::Protocol(format!("the header is not JSON: {e}")))?;
    let payload_len = header.get("payload_len").and_then(Value::as_u64).unwrap_or(0);
    if payload_len > MAX_PAYLOAD_BYTES {
        return Err(ClientError::Protocol(format!("a payload of {payload_len} bytes (at most {MAX_PAYLOAD_BYTES})")));
    }
    let mut payload = vec![0u8; payload_len as usize];
    r.read_exact(&mut payload)?;
    Ok((header, payload))
}

fn write_message(w: &mut dyn Write, header: &Value) -> Result<(), ClientError> {
    let text = serde_json::to_vec(header).map_err(std::io::Error::other)?;
    let len = u32::try_from(text.len()).map_err(std::io::Error::other)?;
    let mut out = Vec::with_capacity(4 + text.len());
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(&text);
    w.write_all(&out)?;
    w.flush()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The simulator's side of a message: length, header, payload.
    fn send(w: &mut UnixStream, header: &Value, payload: &[u8]) {
        let text = serde_json::to_vec(header).unwrap();
        w.write_all(&(text.len() as u32).to_le_bytes()).unwrap();
        w.write_all(&text).unwrap();
        w.write_all(payload).unwrap();
    }

    fn hello(version: u64) -> Value {
        let eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        json!({"type": "hello", "protocol": "saa-hil/saa", "version": version,
               "run": {"scenario": "s", "seed": 3, "latency_s": 0.1, "realtime": false},
               "cameras": [{"id": 0, "name": "front", "width": 2, "height": 2, "fx": 1.0, "fy": 1.0,
                            "cx": 0.5, "cy": 0.5, "body_from_cam": eye, "pixel_format": "gray8"}]})
    }

    fn capture(seq: u64, offset: usize) -> Value {
        json!({"type": "capture", "seq": seq, "t_s": 0.1,
               "frames": [{"camera": 0, "width": 2, "height": 2, "format": "gray8", "offset": offset, "len": 4}],
               "own": {"ned_from_body": null, "height_agl_m": 12.5}, "sensors": [], "payload_len": 4})
    }

    #[test]
    fn a_session_takes_captures_and_answers_them() {
        let (mut sim, computer) = UnixStream::pair().unwrap();
        send(&mut sim, &hello(1), &[]);
        send(&mut sim, &capture(0, 0), &[1, 2, 3, 4]);
        send(&mut sim, &json!({"type": "bye"}), &[]);
        let mut session = Session::handshake(Stream::Unix(computer), "t", &Options::default()).unwrap();
        assert_eq!(session.hello.cameras[0].name, "front");
        assert_eq!(session.hello.run.seed, 3);
        let Message::Capture(c) = session.receive().unwrap() else { panic!("a capture") };
        assert_eq!((c.seq, c.frames[0].pixels.as_slice(), c.own.height_agl_m), (0, &[1u8, 2, 3, 4][..], Some(12.5)));
        let det = crate::Detection { centroid_px: [0.5, 0.5], box_px: [0, 0, 1, 1], ..Default::default() };
        session.answer(0, &[CameraDetections { camera: 0, detections: vec![det], ..Default::default() }]).unwrap();
        assert_eq!(session.receive().unwrap(), Message::Bye);
        let (ours, _) = read_message(&mut sim).unwrap();
        assert_eq!((ours["type"].as_str(), ours["returns"].as_str()), (Some("hello"), Some("detections")));
        let (answer, _) = read_message(&mut sim).unwrap();
        // Optional fields left out are not sent (the simulator measures them).
        assert_eq!(answer["cameras"][0]["detections"][0], json!({"centroid_px": [0.5, 0.5], "box_px": [0, 0, 1, 1]}));
    }

    #[test]
    fn another_version_and_a_frame_outside_the_payload_are_errors() {
        let (mut sim, computer) = UnixStream::pair().unwrap();
        send(&mut sim, &hello(2), &[]);
        let err = Session::handshake(Stream::Unix(computer), "t", &Options::default()).unwrap_err();
        assert!(matches!(err, ClientError::Version { got: 2 }), "{err}");
        let (mut sim, computer) = UnixStream::pair().unwrap();
        send(&mut sim, &hello(1), &[]);
        send(&mut sim, &capture(0, 2), &[1, 2, 3, 4]);
        let mut session = Session::handshake(Stream::Unix(computer), "t", &Options::default()).unwrap();
        let err = session.receive().unwrap_err();
        assert!(matches!(&err, ClientError::Protocol(why) if why.contains("outside the payload")), "{err}");
    }
}
