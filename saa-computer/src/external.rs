//! An SAA computer in another process or on another machine
//! (`docs/saa-protocol.md`): the simulator sends it every capture's frames
//! with the camera models and the own estimate, it answers with detections,
//! which go through our trackers and the rest of the thesis chain.
//!
//! Messages are a little-endian `u32` header length, a JSON header, and a
//! binary payload of `payload_len` bytes (the pixels). A connection carries
//! one run.

use crate::camera::CameraModel;
use crate::computer::{CaptureInput, ExternalGuidance};
use crate::frame_region::FrameRegion;
use crate::vision::{FrameProcessor, VisionComputer, VisionOutput};
use saa_types::{Guidance, SaaStatus, SensorSample};
use serde::Serialize;
use serde_json::{Value, json};
use std::io::{Read, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vision::{Detection, FrameSearch, GrayImage, Polarity, Rect};

/// The protocol's version: the handshake refuses any other.
pub const PROTOCOL_VERSION: u64 = 1;
/// The longest JSON header either side accepts, bytes.
pub const MAX_HEADER_BYTES: usize = 1 << 20;
/// The most detections one camera's answer may carry.
pub const MAX_DETECTIONS: usize = 256;

/// Which SAA computer flies: `builtin` or `external:HOST:PORT` /
/// `external:unix:PATH`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum ComputerSpec {
    #[default]
    Builtin,
    External(Endpoint),
}

/// Where an external computer listens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    Tcp(String),
    Unix(PathBuf),
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Tcp(a) => write!(f, "{a}"),
            Self::Unix(p) => write!(f, "unix:{}", p.display()),
        }
    }
}

impl std::fmt::Display for ComputerSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Builtin => f.write_str("builtin"),
            Self::External(e) => write!(f, "external:{e}"),
        }
    }
}

impl std::str::FromStr for ComputerSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let usage = "`builtin`, `external:HOST:PORT` or `external:unix:PATH`";
        match s.split_once(':') {
            None if s == "builtin" => Ok(Self::Builtin),
            Some(("external", rest)) => match rest.strip_prefix("unix:") {
                Some("") => Err(format!("`{s}`: no socket path; the SAA computer is {usage}")),
                Some(path) => Ok(Self::External(Endpoint::Unix(PathBuf::from(path)))),
                None if rest.rsplit_once(':').is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok()) => {
                    Ok(Self::External(Endpoint::Tcp(rest.to_owned())))
                }
                None => Err(format!("`{s}`: `{rest}` is not HOST:PORT; the SAA computer is {usage}")),
            },
            _ => Err(format!("`{s}`: the SAA computer is {usage}")),
        }
    }
}

/// What an external computer answers each capture with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Returns {
    /// Detections: our trackers, intruder filters and avoidance do the rest.
    #[default]
    Detections,
    /// Its traffic status and guidance, flown as given: our vision and
    /// filters still run (the captures carry their estimates) but our avoider only assesses.
    Guidance,
    /// Its intruder estimates: our risk and avoidance decide on them (our
    /// trackers and filters do not run; the rotation camera does).
    Estimates,
}

impl Returns {
    pub fn name(self) -> &'static str {
        match self {
            Self::Detections => "detections",
            Self::Guidance => "guidance",
            Self::Estimates => "estimates",
        }
    }
}

/// Why the external computer cannot go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExternalError {
    #[error("cannot connect to the external SAA computer at {endpoint}: {reason}")]
    Connect { endpoint: String, reason: String },
    #[error("the external SAA computer at {endpoint} did not say hello properly: {reason}")]
    Handshake { endpoint: String, reason: String },
    #[error("the external SAA computer speaks protocol version {got}; this simulator speaks {PROTOCOL_VERSION}")]
    Version { got: u64 },
    #[error(
        "the external SAA computer returns `{returns}`; this simulator takes `detections`, `estimates` or `guidance` from it"
    )]
    Unsupported { returns: String },
    #[error("the external SAA computer did not answer capture {seq} (t = {t_s:.2} s) within {timeout_s} s")]
    Timeout { seq: u64, t_s: f64, timeout_s: f64 },
    #[error("the external SAA computer went away at capture {seq} (t = {t_s:.2} s): {reason}")]
    Lost { seq: u64, t_s: f64, reason: String },
}

/// The summary's `saa_computer` block for an external computer.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ExternalReport {
    pub kind: &'static str,
    pub endpoint: String,
    /// The name it gave in its hello.
    pub name: String,
    pub returns: String,
    /// How the frames travel: `inline` (after each capture's header) or `shm`.
    pub frames: &'static str,
    pub captures_sent: u64,
    pub answers: u64,
    /// Messages refused: not JSON, not an answer to the capture waited for,
    /// or with a bad field (each named in the log).
    pub malformed: u64,
    pub detections: u64,
    /// Why it stopped, when it did before the run's end.
    pub lost: Option<String>,
}

/// A connected stream, TCP or Unix.
enum Stream {
    Tcp(std::net::TcpStream),
    Unix(std::os::unix::net::UnixStream),
}

impl Stream {
    fn connect(endpoint: &Endpoint) -> std::io::Result<Self> {
        match endpoint {
            Endpoint::Tcp(a) => {
                let s = std::net::TcpStream::connect(a)?;
                s.set_nodelay(true)?;
                Ok(Self::Tcp(s))
            }
            Endpoint::Unix(p) => Ok(Self::Unix(std::os::unix::net::UnixStream::connect(p)?)),
        }
    }

    fn set_read_timeout(&self, d: Duration) -> std::io::Result<()> {
        let d = Some(d.max(Duration::from_millis(1)));
        match self {
            Self::Tcp(s) => s.set_read_timeout(d),
            Self::Unix(s) => s.set_read_timeout(d),
        }
    }

    fn io(&mut self) -> &mut dyn ReadWrite {
        match self {
            Self::Tcp(s) => s,
            Self::Unix(s) => s,
        }
    }
}

trait ReadWrite: Read + Write {}
impl<T: Read + Write> ReadWrite for T {}

/// Writes one message: header length, JSON header, the payload's parts in
/// order (the frames, without copying them into one buffer).
fn write_message(w: &mut dyn Write, header: &Value, payload: &[&[u8]]) -> std::io::Result<()> {
    let text = serde_json::to_vec(header).map_err(std::io::Error::other)?;
    let len = u32::try_from(text.len()).map_err(std::io::Error::other)?;
    // Length and header in one write: with TCP_NODELAY, one segment.
    let mut head = Vec::with_capacity(4 + text.len());
    head.extend_from_slice(&len.to_le_bytes());
    head.extend_from_slice(&text);
    w.write_all(&head)?;
    for part in payload {
        w.write_all(part)?;
    }
    w.flush()
}

/// A rotation as its rows, as the protocol writes matrices.
fn rows(m: &nalgebra::Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]])
}

/// What reading one message gave.
enum Incoming {
    Message(Value),
    /// A framed message whose header is not a JSON object.
    NotJson(String),
}

/// Reads one message; its payload, if any, is skipped (answers carry none).
fn read_message(r: &mut dyn Read) -> std::io::Result<Incoming> {
    let mut len = [0u8; 4];
    r.read_exact(&mut len)?;
    let len = u32::from_le_bytes(len) as usize;
    if len > MAX_HEADER_BYTES {
        // Nothing after this can be trusted to be in step.
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("a message header of {len} bytes (the limit is {MAX_HEADER_BYTES}): the stream is out of step"),
        ));
    }
    let mut text = vec![0u8; len];
    r.read_exact(&mut text)?;
    let header: Value = match serde_json::from_slice(&text) {
        Ok(v @ Value::Object(_)) => v,
        Ok(_) => return Ok(Incoming::NotJson("the header is not a JSON object".into())),
        Err(e) => return Ok(Incoming::NotJson(format!("the header is not JSON: {e}"))),
    };
    let skip = header.get("payload_len").and_then(Value::as_u64).unwrap_or(0);
    std::io::copy(&mut r.take(skip), &mut std::io::sink())?;
    Ok(Incoming::Message(header))
}

/// The camera models as the hello gives them.
fn camera_json(cameras: &[CameraModel]) -> Value {
    let list: Vec<Value> = cameras
        .iter()
        .enumerate()
        .map(|(id, c)| {
            let p = &c.pinhole;
            json!({
                "id": id, "name": c.name, "width": p.width, "height": p.height,
                "fx": p.fx, "fy": p.fy, "cx": p.cx, "cy": p.cy,
                "body_from_cam": rows(&c.body_from_cam),
                "pixel_format": if c.colour { "rgb8" } else { "gray8" },
            })
        })
        .collect();
    Value::Array(list)
}

/// The external SAA computer's frame processing: frames out, detections
/// back, then our trackers (and our rotation camera on the same frames).
pub struct ExternalVision {
    stream: Stream,
    cameras: Vec<CameraModel>,
    trackers: VisionComputer,
    /// Where the frames go when the computer asked for shared memory.
    region: Option<FrameRegion>,
    encoding: FrameEncoding,
    returns: Returns,
    timeout: Duration,
    next_seq: u64,
    report: ExternalReport,
    /// Once lost, every later capture fails at once with the same error.
    lost: Option<ExternalError>,
}

impl std::fmt::Debug for ExternalVision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExternalVision").field("report", &self.report).finish_non_exhaustive()
    }
}

/// What the hello says of the run.
#[derive(Debug, Clone, Serialize)]
pub struct RunInfo {
    pub scenario: String,
    pub seed: u64,
    /// The modelled processing latency: answers take effect this long after the capture.
    pub latency_s: f64,
    /// Unpaced (the simulator waits for every answer) or paced to the wall clock.
    pub realtime: bool,
}

impl ExternalVision {
    /// Connects and shakes hands. `trackers`: our vision computer, whose
    /// trackers (and rotation camera) take the answers.
    pub fn connect(
        endpoint: &Endpoint,
        cameras: Vec<CameraModel>,
        trackers: VisionComputer,
        run: &RunInfo,
        timeout: Duration,
    ) -> Result<Self, ExternalError> {
        let name = endpoint.to_string();
        let mut stream = Stream::connect(endpoint)
            .map_err(|e| ExternalError::Connect { endpoint: name.clone(), reason: e.to_string() })?;
        let hs = |reason: String| ExternalError::Handshake { endpoint: name.clone(), reason };
        let hello = json!({
            "type": "hello", "protocol": "saa-hil/saa", "version": PROTOCOL_VERSION,
            "run": run, "cameras": camera_json(&cameras), "frame_transports": ["inline", "shm"],
        });
        write_message(stream.io(), &hello, &[]).map_err(|e| hs(e.to_string()))?;
        stream.set_read_timeout(timeout).map_err(|e| hs(e.to_string()))?;
        let answer = match read_message(stream.io()).map_err(|e| hs(e.to_string()))? {
            Incoming::Message(v) => v,
            Incoming::NotJson(why) => return Err(hs(why)),
        };
        if answer["type"] != "hello" {
            return Err(hs(format!("the first message is {}, not a hello", answer["type"])));
        }
        let got = answer["version"].as_u64().ok_or_else(|| hs("no `version`".into()))?;
        if got != PROTOCOL_VERSION {
            return Err(ExternalError::Version { got });
        }
        let returns = match answer["returns"].as_str().unwrap_or("detections") {
            "detections" => Returns::Detections,
            "guidance" => Returns::Guidance,
            "estimates" => Returns::Estimates,
            other => return Err(ExternalError::Unsupported { returns: other.chars().take(100).collect() }),
        };
        let encoding = FrameEncoding::asked(&answer).map_err(hs)?;
        let region = match answer["frames"].as_str().unwrap_or("inline") {
            "inline" => None,
            "shm" => {
                let len = cameras.iter().map(|c| encoding.max_len(c)).sum();
                Some(FrameRegion::create(len).map_err(|e| hs(format!("the shared-memory frame region: {e}")))?)
            }
            other => return Err(hs(format!("`frames` is {other:?}, not \"inline\" or \"shm\""))),
        };
        let report = ExternalReport {
            kind: "external",
            endpoint: name,
            name: answer["name"].as_str().unwrap_or("unnamed").chars().take(100).collect(),
            returns: returns.name().to_owned(),
            frames: if region.is_some() { "shm" } else { "inline" },
            ..ExternalReport::default()
        };
        Ok(Self { stream, cameras, trackers, region, encoding, returns, timeout, next_seq: 0, report, lost: None })
    }

    /// What it answers with (as its hello said).
    pub fn returns(&self) -> Returns {
        self.returns
    }

    /// Sends one capture: its frames (inline after the header, or into the
    /// shared region first), the own estimate, the samples since the last one.
    fn send(&mut self, seq: u64, t_s: f64, images: &[Option<GrayImage>], input: &CaptureInput) -> std::io::Result<()> {
        let own = &input.own;
        let mut frames = Vec::new();
        let mut parts: Vec<std::borrow::Cow<'_, [u8]>> = Vec::new();
        let mut offset = 0usize;
        for (k, img) in images.iter().enumerate() {
            if let Some(img) = img {
                let rgb = input.rgb.get(k).and_then(Option::as_deref).filter(|_| self.encoding.rgb);
                let (format, data) = self.encoding.encode(img, rgb)?;
                let len = data.len();
                if let Some(region) = &self.region {
                    region.write_at(&data, offset as u64)?;
                }
                frames.push(json!({
                    "camera": k, "width": img.width, "height": img.height, "format": format,
                    "compression": if self.encoding.jpeg_quality.is_some() { "jpeg" } else { "none" },
                    "offset": offset, "len": len,
                }));
                offset += len;
                parts.push(data);
            }
        }
        let ned_from_body = own.ned_from_body.as_ref().map(rows);
        let mut header = json!({
            "type": "capture", "seq": seq, "t_s": t_s, "frames": frames,
            "own": { "ned_from_body": ned_from_body, "height_agl_m": own.height_agl_m },
            "sensors": input.samples.iter().map(sample_json).collect::<Vec<_>>(),
            "estimates": input.threats.iter().map(threat_json).collect::<Vec<_>>(),
        });
        let pixels: Vec<&[u8]> = match &self.region {
            Some(region) => {
                header["shm"] = json!({ "path": region.path(), "len": region.len() });
                Vec::new()
            }
            None => {
                header["payload_len"] = offset.into();
                parts.iter().map(|p| p.as_ref()).collect()
            }
        };
        write_message(self.stream.io(), &header, &pixels)
    }

    /// Waits for the answer to `seq`; refuses (and counts) anything else.
    fn answer(&mut self, seq: u64, t_s: f64, images: &[Option<GrayImage>]) -> Result<Answer, ExternalError> {
        #[allow(clippy::disallowed_methods)] // wall time: how long the answer may take
        let deadline = Instant::now() + self.timeout;
        loop {
            #[allow(clippy::disallowed_methods)]
            let left = deadline.saturating_duration_since(Instant::now());
            let timeout = ExternalError::Timeout { seq, t_s, timeout_s: self.timeout.as_secs_f64() };
            if left.is_zero() {
                return Err(timeout);
            }
            let lost = |reason: String| ExternalError::Lost { seq, t_s, reason };
            self.stream.set_read_timeout(left).map_err(|e| lost(e.to_string()))?;
            let msg = match read_message(self.stream.io()) {
                Ok(Incoming::Message(v)) => v,
                Ok(Incoming::NotJson(why)) => {
                    self.refuse(seq, &why);
                    continue;
                }
                Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                    return Err(timeout);
                }
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                    return Err(lost("it closed the connection".into()));
                }
                Err(e) => return Err(lost(e.to_string())),
            };
            let parsed = match self.returns {
                Returns::Detections => parse_answer(&msg, seq, &self.cameras, images).map(Answer::Detections),
                Returns::Guidance => parse_guidance(&msg, seq).map(Answer::Guidance),
                Returns::Estimates => parse_estimates(&msg, seq).map(Answer::Estimates),
            };
            match parsed {
                Ok(a) => return Ok(a),
                Err(why) => self.refuse(seq, &why),
            }
        }
    }

    fn refuse(&mut self, seq: u64, why: &str) {
        self.report.malformed += 1;
        tracing::warn!("external SAA computer, capture {seq}: message refused: {why}");
    }
}

impl FrameProcessor for ExternalVision {
    fn process(
        &mut self,
        t_s: f64,
        images: Vec<Option<GrayImage>>,
        input: &CaptureInput,
    ) -> Result<VisionOutput, ExternalError> {
        if let Some(e) = &self.lost {
            return Err(e.clone());
        }
        let seq = self.next_seq;
        self.next_seq += 1;
        let mut images = images;
        let result = self
            .send(seq, t_s, &images, input)
            .map_err(|e| ExternalError::Lost { seq, t_s, reason: e.to_string() })
            .and_then(|()| {
                self.report.captures_sent += 1;
                // A computer that decides gets our estimates; our vision runs
                // (on the frames themselves, not a copy) while it thinks.
                let ours = (self.returns == Returns::Guidance)
                    .then(|| self.trackers.process_frames(t_s, std::mem::take(&mut images), &input.own));
                let frames = ours.as_ref().map_or(&images, |o| &o.images);
                let answer = self.answer(seq, t_s, frames);
                answer.map(|a| (a, ours))
            });
        match result {
            Ok((Answer::Detections(detections), _)) => {
                self.report.answers += 1;
                self.report.detections += detections.iter().map(|(d, _)| d.len() as u64).sum::<u64>();
                Ok(self.trackers.process_detected(t_s, images, detections, &input.own))
            }
            Ok((Answer::Guidance(g), ours)) => {
                self.report.answers += 1;
                let mut out = ours.unwrap_or_default();
                out.guidance = Some(g);
                Ok(out)
            }
            Ok((Answer::Estimates(threats), _)) => {
                self.report.answers += 1;
                let mut out = self.trackers.rotation_only(t_s, images, &input.own);
                out.estimates = Some(threats);
                Ok(out)
            }
            Err(e) => {
                self.report.lost = Some(e.to_string());
                self.lost = Some(e.clone());
                Err(e)
            }
        }
    }

    fn report(&self) -> Option<ExternalReport> {
        Some(self.report.clone())
    }

    fn close(&mut self) {
        if self.lost.is_none() {
            let _ = write_message(self.stream.io(), &json!({ "type": "bye" }), &[]);
        }
    }
}

/// How the frames are sent, as the computer's hello asked: grey or (from
/// colour cameras) RGB8, raw or JPEG.
#[derive(Debug, Clone, Copy, Default)]
struct FrameEncoding {
    rgb: bool,
    jpeg_quality: Option<u8>,
}

impl FrameEncoding {
    fn asked(hello: &Value) -> Result<Self, String> {
        let rgb = match hello["pixel_format"].as_str().unwrap_or("gray8") {
            "gray8" => false,
            "rgb8" => true,
            other => return Err(format!("`pixel_format` is {other:?}, not \"gray8\" or \"rgb8\"")),
        };
        let jpeg_quality = match hello["compression"].as_str().unwrap_or("none") {
            "none" => None,
            "jpeg" => Some(match &hello["jpeg_quality"] {
                Value::Null => 90,
                q => q
                    .as_u64()
                    .filter(|q| (1..=100).contains(q))
                    .map(|q| q as u8)
                    .ok_or(format!("`jpeg_quality` {q} is not 1–100"))?,
            }),
            other => return Err(format!("`compression` is {other:?}, not \"none\" or \"jpeg\"")),
        };
        Ok(Self { rgb, jpeg_quality })
    }

    /// The most bytes one camera's frame can take (JPEG of noise can exceed raw).
    fn max_len(&self, c: &CameraModel) -> u64 {
        let channels = if self.rgb && c.colour { 3 } else { 1 };
        let raw = u64::from(c.pinhole.width) * u64::from(c.pinhole.height) * channels;
        if self.jpeg_quality.is_some() { 2 * raw + 4096 } else { raw }
    }

    /// One frame's pixel format and bytes: the grey image, or the colour
    /// pixels where asked and there are some; raw or as JPEG.
    fn encode<'a>(
        &self,
        gray: &'a GrayImage,
        rgb: Option<&'a [u8]>,
    ) -> std::io::Result<(&'static str, std::borrow::Cow<'a, [u8]>)> {
        let (format, raw, kind) = match rgb {
            Some(px) => ("rgb8", px, image::ExtendedColorType::Rgb8),
            None => ("gray8", gray.data.as_slice(), image::ExtendedColorType::L8),
        };
        let Some(q) = self.jpeg_quality else { return Ok((format, std::borrow::Cow::Borrowed(raw))) };
        let mut out = Vec::with_capacity(raw.len() / 8);
        let (w, h) = (gray.width as u32, gray.height as u32);
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, q)
            .encode(raw, w, h, kind)
            .map_err(std::io::Error::other)?;
        Ok((format, std::borrow::Cow::Owned(out)))
    }
}

/// What an answer carried, by what the computer returns.
enum Answer {
    Detections(Vec<(Vec<Detection>, FrameSearch)>),
    Guidance(ExternalGuidance),
    Estimates(Vec<estimator::avoid::Threat>),
}

/// The most intruder estimates one answer may carry.
pub const MAX_ESTIMATES: usize = 64;

/// The intruder estimates of an answer to capture `seq`; why not.
fn parse_estimates(msg: &Value, seq: u64) -> Result<Vec<estimator::avoid::Threat>, String> {
    if msg["type"] != "estimates" {
        return Err(format!("type {} where `estimates` was expected", msg["type"]));
    }
    if msg["seq"].as_u64() != Some(seq) {
        return Err(format!("seq {} where {seq} was expected", msg["seq"]));
    }
    let list = msg["estimates"].as_array().ok_or("no `estimates` list")?;
    if list.len() > MAX_ESTIMATES {
        return Err(format!("{} estimates (at most {MAX_ESTIMATES})", list.len()));
    }
    let mut out = Vec::with_capacity(list.len());
    for (i, e) in list.iter().enumerate() {
        let t = estimate(e).map_err(|why| format!("estimates[{i}]: {why}"))?;
        if out.iter().any(|o: &estimator::avoid::Threat| o.id == t.id) {
            return Err(format!("estimates[{i}]: id {} twice", t.id));
        }
        out.push(t);
    }
    Ok(out)
}

/// One estimate: relative position and velocity, NED, and their covariance
/// (symmetric, with a non-negative diagonal).
fn estimate(e: &Value) -> Result<estimator::avoid::Threat, String> {
    let id = e["id"].as_u64().and_then(|n| u32::try_from(n).ok()).ok_or("`id` is not a u32")?;
    let p = numbers::<3>(&e["position_ned_m"], "position_ned_m")?;
    let v = numbers::<3>(&e["velocity_ned_mps"], "velocity_ned_mps")?;
    if nalgebra::Vector3::from(p).norm() < 1.0 {
        return Err("`position_ned_m` is within 1 m of the own aircraft".into());
    }
    let rows = e["covariance"].as_array().filter(|r| r.len() == 6).ok_or("`covariance` is not 6 rows")?;
    let mut cov = nalgebra::Matrix6::zeros();
    for (i, row) in rows.iter().enumerate() {
        let r = numbers::<6>(row, "covariance row")?;
        for (j, x) in r.iter().enumerate() {
            cov[(i, j)] = *x;
        }
    }
    let symmetric =
        (0..6).all(|i| (0..6).all(|j| (cov[(i, j)] - cov[(j, i)]).abs() <= 1e-9 * (1.0 + cov[(i, j)].abs())));
    if !symmetric || (0..6).any(|i| cov[(i, i)] < 0.0) {
        return Err("`covariance` is not symmetric with a non-negative diagonal".into());
    }
    let measured = match &e["measured"] {
        Value::Null => true,
        m => m.as_bool().ok_or("`measured` is not true or false")?,
    };
    Ok(estimator::avoid::Threat { id, position_ned_m: p.into(), velocity_ned_mps: v.into(), covariance: cov, measured })
}

/// One of our intruder estimates as the capture carries it.
fn threat_json(t: &estimator::avoid::Threat) -> Value {
    let p = t.position_ned_m;
    let v = t.velocity_ned_mps;
    let cov: Vec<[f64; 6]> = (0..6).map(|i| [0, 1, 2, 3, 4, 5].map(|j| t.covariance[(i, j)])).collect();
    json!({
        "id": t.id, "position_ned_m": [p.x, p.y, p.z], "velocity_ned_mps": [v.x, v.y, v.z],
        "covariance": cov, "measured": t.measured,
    })
}

/// The status and guidance of an answer to capture `seq`; why not.
fn parse_guidance(msg: &Value, seq: u64) -> Result<ExternalGuidance, String> {
    if msg["type"] != "guidance" {
        return Err(format!("type {} where `guidance` was expected", msg["type"]));
    }
    if msg["seq"].as_u64() != Some(seq) {
        return Err(format!("seq {} where {seq} was expected", msg["seq"]));
    }
    let status = match msg["status"].as_str() {
        Some("clear") => SaaStatus::Clear,
        Some("traffic") => SaaStatus::Traffic,
        Some("avoiding") => SaaStatus::Avoiding,
        _ => return Err(format!("`status` is {}, not \"clear\", \"traffic\" or \"avoiding\"", msg["status"])),
    };
    let g = &msg["guidance"];
    if g.is_null() {
        return Ok(ExternalGuidance { status, guidance: None });
    }
    if !g.is_object() {
        return Err("`guidance` is not an object or null".into());
    }
    let field = |name: &str, ok: &dyn Fn(f64) -> bool, what: &str| -> Result<Option<f64>, String> {
        match &g[name] {
            Value::Null => Ok(None),
            v => v
                .as_f64()
                .filter(|x| x.is_finite() && ok(*x))
                .map(Some)
                .ok_or(format!("`guidance.{name}` {v} is not {what}")),
        }
    };
    let course_rad = field("course_rad", &|x| x.abs() <= 2.0 * std::f64::consts::TAU, "an angle in rad")?;
    let altitude_m = field("altitude_m", &|x| (-500.0..=20_000.0).contains(&x), "an altitude in m (−500…20000)")?;
    let airspeed_mps = field("airspeed_mps", &|x| (0.0..=150.0).contains(&x) && x > 0.0, "an airspeed in m/s (0…150)")?;
    Ok(ExternalGuidance { status, guidance: Some(Guidance { course_rad, altitude_m, airspeed_mps }) })
}

/// One sensor sample as the capture carries it: its fields and its `kind`.
fn sample_json(sample: &SensorSample) -> Value {
    let kind = match sample {
        SensorSample::Imu(_) => "imu",
        SensorSample::Mag(_) => "mag",
        SensorSample::Baro(_) => "baro",
        SensorSample::Pitot(_) => "pitot",
        SensorSample::Gps(_) => "gps",
    };
    let mut v = serde_json::to_value(sample).unwrap_or(Value::Null);
    if let Value::Object(m) = &mut v {
        m.insert("kind".into(), kind.into());
    }
    v
}

/// The detections of an answer to capture `seq`, per camera; why not.
fn parse_answer(
    msg: &Value,
    seq: u64,
    cameras: &[CameraModel],
    images: &[Option<GrayImage>],
) -> Result<Vec<(Vec<Detection>, FrameSearch)>, String> {
    if msg["type"] != "detections" {
        return Err(format!("type {} where `detections` was expected", msg["type"]));
    }
    if msg["seq"].as_u64() != Some(seq) {
        return Err(format!("seq {} where {seq} was expected", msg["seq"]));
    }
    let mut out = vec![(Vec::new(), FrameSearch::default()); cameras.len()];
    let list = msg["cameras"].as_array().ok_or("no `cameras` list")?;
    for (i, cam) in list.iter().enumerate() {
        let k = cam["camera"].as_u64().map(|k| k as usize).filter(|&k| k < cameras.len());
        let k = k.ok_or_else(|| format!("cameras[{i}].camera {} is not a camera of the rig", cam["camera"]))?;
        let img =
            images.get(k).and_then(Option::as_ref).ok_or_else(|| format!("cameras[{i}]: camera {k} sent no frame"))?;
        let dets = cam["detections"].as_array().ok_or_else(|| format!("cameras[{i}] has no `detections` list"))?;
        if dets.len() > MAX_DETECTIONS {
            return Err(format!("cameras[{i}]: {} detections (at most {MAX_DETECTIONS})", dets.len()));
        }
        for (j, d) in dets.iter().enumerate() {
            let d = detection(d, img).map_err(|why| format!("cameras[{i}].detections[{j}]: {why}"))?;
            out[k].0.push(d);
        }
        out[k].1 = frame_search(cam).map_err(|why| format!("cameras[{i}]: {why}"))?;
    }
    Ok(out)
}

fn numbers<const N: usize>(v: &Value, name: &str) -> Result<[f64; N], String> {
    let a = v.as_array().filter(|a| a.len() == N).ok_or_else(|| format!("`{name}` is not {N} numbers"))?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64().filter(|x| x.is_finite()).ok_or_else(|| format!("`{name}` is not {N} finite numbers"))?;
    }
    Ok(out)
}

/// One detection of an answer, with its contrast measured on our frame.
fn detection(d: &Value, img: &GrayImage) -> Result<Detection, String> {
    let c = numbers::<2>(&d["centroid_px"], "centroid_px")?;
    let b = numbers::<4>(&d["box_px"], "box_px")?;
    let (w, h) = (img.width as f64, img.height as f64);
    let inside = |x: f64, y: f64| (-0.5..w - 0.5).contains(&x) && (-0.5..h - 0.5).contains(&y);
    if !inside(c[0], c[1]) {
        return Err(format!("centroid_px {c:?} is outside the {}×{} frame", img.width, img.height));
    }
    if !(b[0] <= b[2] && b[1] <= b[3] && inside(b[0], b[1]) && inside(b[2], b[3])) {
        return Err(format!("box_px {b:?} is not x0 ≤ x1, y0 ≤ y1 inside the frame"));
    }
    let bbox_px = b.map(|v| v.round().max(0.0) as u32);
    let span_box = b[2] - b[0] + 1.0;
    let wingtips_px = match d.get("wingtips_px").filter(|v| !v.is_null()) {
        Some(v) => {
            let pts = v.as_array().filter(|a| a.len() == 2).ok_or("`wingtips_px` is not two points")?;
            [numbers::<2>(&pts[0], "wingtips_px[0]")?, numbers::<2>(&pts[1], "wingtips_px[1]")?]
        }
        None => [[c[0] - span_box / 2.0, c[1]], [c[0] + span_box / 2.0, c[1]]],
    };
    let span_px = (wingtips_px[1][0] - wingtips_px[0][0]).hypot(wingtips_px[1][1] - wingtips_px[0][1]);
    let m = measure_contrast(img, bbox_px);
    let margin = 20;
    let roi = Rect {
        x0: (bbox_px[0] as usize).saturating_sub(margin),
        y0: (bbox_px[1] as usize).saturating_sub(margin),
        x1: (bbox_px[2] as usize + 1 + margin).min(img.width),
        y1: (bbox_px[3] as usize + 1 + margin).min(img.height),
    };
    let at_image_border = bbox_px[0] == 0
        || bbox_px[1] == 0
        || bbox_px[2] as usize + 1 >= img.width
        || bbox_px[3] as usize + 1 >= img.height;
    let measured = Detection {
        centroid_px: c,
        binary_centroid_px: c,
        bbox_px,
        pixels: ((bbox_px[2] - bbox_px[0] + 1) * (bbox_px[3] - bbox_px[1] + 1)),
        wingtips_px,
        span_px,
        contrast: m.mean,
        peak_contrast: m.peak,
        noise_sigma: m.noise_sigma,
        sharpness: m.sharpness,
        // The background's structure is not measured here: the noise stands
        // for it unless the detector reports its own (`with_reported`).
        clutter_sigma: m.noise_sigma,
        score: 0.0,
        // Unknown unless reported: α is then taken as observable, as before.
        thickness_px: 0.0,
        polarity: m.polarity,
        roi,
        at_image_border,
    };
    let mut det = with_reported(d, measured, img)?;
    det.score = vision::ScoreConfig::default().score(
        det.peak_contrast,
        det.noise_sigma,
        det.clutter_sigma,
        det.sharpness,
        det.at_image_border,
    );
    Ok(det)
}

/// The optional fields a detector may report of its own segmentation in
/// place of what we measure on the frame (the built-in chain run through
/// the protocol sends them all).
fn with_reported(d: &Value, mut det: Detection, img: &GrayImage) -> Result<Detection, String> {
    let present = |name: &str| d.get(name).filter(|v| !v.is_null());
    let level = |name: &str| -> Result<Option<f64>, String> {
        present(name)
            .map(|v| v.as_f64().filter(|x| x.is_finite() && *x >= 0.0).ok_or(format!("`{name}` is not a number ≥ 0")))
            .transpose()
    };
    if let Some(v) = present("binary_centroid_px") {
        det.binary_centroid_px = numbers::<2>(v, "binary_centroid_px")?;
    }
    if let Some(v) = present("pixels") {
        det.pixels = v.as_u64().and_then(|n| u32::try_from(n).ok()).ok_or("`pixels` is not a count")?;
    }
    if let Some(v) = present("span_px") {
        det.span_px = v.as_f64().filter(|x| x.is_finite() && *x >= 0.0).ok_or("`span_px` is not a number ≥ 0")?;
    }
    det.contrast = level("contrast")?.unwrap_or(det.contrast);
    det.peak_contrast = level("peak_contrast")?.unwrap_or(det.peak_contrast);
    det.noise_sigma = level("noise_sigma")?.unwrap_or(det.noise_sigma);
    det.clutter_sigma = level("clutter_sigma")?.unwrap_or(det.noise_sigma);
    det.thickness_px = level("thickness_px")?.unwrap_or(det.thickness_px);
    det.sharpness = level("sharpness")?.unwrap_or(det.sharpness);
    if let Some(v) = present("polarity") {
        det.polarity = match v.as_str() {
            Some("dark") => Polarity::Dark,
            Some("bright") => Polarity::Bright,
            _ => return Err(format!("`polarity` is {v}, not \"dark\" or \"bright\"")),
        };
    }
    if let Some(v) = present("roi_px") {
        let r = numbers::<4>(v, "roi_px")?;
        let (w, h) = (img.width as f64, img.height as f64);
        if !(r.iter().all(|x| x.fract() == 0.0 && *x >= 0.0) && r[0] < r[2] && r[1] < r[3] && r[2] <= w && r[3] <= h) {
            return Err(format!("roi_px {r:?} is not whole x0 < x1 ≤ width, y0 < y1 ≤ height"));
        }
        det.roi = Rect { x0: r[0] as usize, y0: r[1] as usize, x1: r[2] as usize, y1: r[3] as usize };
    }
    if let Some(v) = present("at_image_border") {
        det.at_image_border = v.as_bool().ok_or("`at_image_border` is not true or false")?;
    }
    Ok(det)
}

/// How the detector searched a camera's frame (optional; default: all of it).
fn frame_search(cam: &Value) -> Result<FrameSearch, String> {
    let mut search = FrameSearch::default();
    if let Some(v) = cam.get("below_horizon").filter(|v| !v.is_null()) {
        search.below_horizon =
            v.as_u64().and_then(|n| u32::try_from(n).ok()).ok_or("`below_horizon` is not a count")?;
    }
    if let Some(v) = cam.get("full_frame").filter(|v| !v.is_null()) {
        search.full_frame = v.as_bool().ok_or("`full_frame` is not true or false")?;
    }
    Ok(search)
}

/// A box's contrast against the ring of pixels around it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Contrast {
    mean: f64,
    peak: f64,
    noise_sigma: f64,
    sharpness: f64,
    polarity: Polarity,
}

/// Background: the median of a 2-px ring around the box; noise: the ring's
/// robust σ (1.4826 × MAD); sharpness: the steepest step between
/// neighbouring pixels in the box (the smaller of rows and columns) over the
/// peak contrast, as the built-in detector measures it.
fn measure_contrast(img: &GrayImage, b: [u32; 4]) -> Contrast {
    let [x0, y0, x1, y1] = b.map(|v| v as usize);
    let (w, h) = (img.width, img.height);
    let mut ring = Vec::new();
    for y in y0.saturating_sub(2)..(y1 + 3).min(h) {
        for x in x0.saturating_sub(2)..(x1 + 3).min(w) {
            if !(x0..=x1).contains(&x) || !(y0..=y1).contains(&y) {
                ring.push(f64::from(img.get(x, y)));
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    let bg = median(&mut ring);
    let mut dev: Vec<f64> = ring.iter().map(|v| (v - bg).abs()).collect();
    let noise_sigma = (1.4826 * median(&mut dev)).max(0.5);
    let (mut sum, mut abs_sum, mut peak, mut n) = (0.0, 0.0, 0.0f64, 0.0);
    let (mut step_row, mut step_col) = (0.0f64, 0.0f64);
    for y in y0..=y1.min(h - 1) {
        for x in x0..=x1.min(w - 1) {
            let v = f64::from(img.get(x, y));
            sum += v - bg;
            abs_sum += (v - bg).abs();
            peak = peak.max((v - bg).abs());
            n += 1.0;
            if x + 1 < w {
                step_row = step_row.max((f64::from(img.get(x + 1, y)) - v).abs());
            }
            if y + 1 < h {
                step_col = step_col.max((f64::from(img.get(x, y + 1)) - v).abs());
            }
        }
    }
    Contrast {
        mean: if n > 0.0 { abs_sum / n } else { 0.0 },
        peak,
        noise_sigma,
        sharpness: if peak > 0.0 { (step_row.min(step_col) / peak).min(1.0) } else { 0.0 },
        polarity: if sum < 0.0 { Polarity::Dark } else { Polarity::Bright },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_nonsense_says_what_is_expected() {
        assert_eq!("builtin".parse::<ComputerSpec>(), Ok(ComputerSpec::Builtin));
        assert_eq!(
            "external:127.0.0.1:7100".parse::<ComputerSpec>(),
            Ok(ComputerSpec::External(Endpoint::Tcp("127.0.0.1:7100".into())))
        );
        assert_eq!(
            "external:unix:/tmp/saa.sock".parse::<ComputerSpec>(),
            Ok(ComputerSpec::External(Endpoint::Unix("/tmp/saa.sock".into())))
        );
        for bad in ["", "external", "external:", "external:host", "external:host:99999", "external:unix:", "gpu"] {
            let e = bad.parse::<ComputerSpec>().unwrap_err();
            assert!(e.contains("external:HOST:PORT"), "{bad}: {e}");
        }
    }

    fn frame_with_dark_square() -> GrayImage {
        let mut img = GrayImage::from_vec(40, 30, vec![200; 1200]).unwrap();
        for y in 10..14 {
            for x in 20..26 {
                img.data[y * 40 + x] = 80;
            }
        }
        img
    }

    #[test]
    fn a_box_is_measured_on_the_frame() {
        let img = frame_with_dark_square();
        let d = detection(&json!({"centroid_px": [22.5, 11.5], "box_px": [20, 10, 25, 13]}), &img).unwrap();
        assert_eq!(d.polarity, Polarity::Dark);
        assert!((d.peak_contrast - 120.0).abs() < 1e-9 && (d.contrast - 120.0).abs() < 1e-9, "{d:?}");
        assert_eq!(d.bbox_px, [20, 10, 25, 13]);
        assert!((d.span_px - 6.0).abs() < 1e-9);
        assert!(!d.at_image_border);
    }

    /// A 40×30 grey camera and its frame with a dark square.
    fn one_camera_with_a_square() -> (Vec<CameraModel>, Vec<Option<GrayImage>>) {
        let cams = vec![CameraModel {
            name: "front".into(),
            pinhole: vision::PinholeCamera { width: 40, height: 30, fx: 40.0, fy: 40.0, cx: 19.5, cy: 14.5 },
            body_from_cam: nalgebra::Matrix3::identity(),
            colour: false,
        }];
        (cams, vec![Some(frame_with_dark_square())])
    }

    #[test]
    fn bad_answers_are_refused_with_the_field() {
        let (cams, images) = one_camera_with_a_square();
        let ok = json!({"type": "detections", "seq": 3, "cameras": [
            {"camera": 0, "detections": [{"centroid_px": [22.5, 11.5], "box_px": [20, 10, 25, 13]}]}]});
        assert_eq!(parse_answer(&ok, 3, &cams, &images).unwrap()[0].0.len(), 1);
        let cases = [
            (json!({"type": "detections", "seq": 2, "cameras": []}), "seq 2"),
            (json!({"type": "hello", "seq": 3}), "type"),
            (json!({"type": "detections", "seq": 3, "cameras": [{"camera": 5, "detections": []}]}), "camera 5"),
            (
                json!({"type": "detections", "seq": 3, "cameras": [{"camera": 0, "detections": [{"centroid_px": [99, 1], "box_px": [0, 0, 1, 1]}]}]}),
                "outside",
            ),
            (
                json!({"type": "detections", "seq": 3, "cameras": [{"camera": 0, "detections": [{"centroid_px": [1, 1], "box_px": [5, 0, 1, 1]}]}]}),
                "box_px",
            ),
            (
                json!({"type": "detections", "seq": 3, "cameras": [{"camera": 0, "detections": [{"centroid_px": ["a", 1], "box_px": [0, 0, 1, 1]}]}]}),
                "finite",
            ),
        ];
        for (msg, want) in cases {
            let e = parse_answer(&msg, 3, &cams, &images).unwrap_err();
            assert!(e.contains(want), "{msg}: {e}");
        }
    }

    #[test]
    fn frames_go_as_the_hello_asked_raw_colour_or_jpeg() {
        let gray = frame_with_dark_square();
        let rgb: Vec<u8> = gray.data.iter().flat_map(|&v| [v / 2, v, v]).collect();
        let raw = FrameEncoding::asked(&json!({})).unwrap();
        assert!(!raw.rgb && raw.jpeg_quality.is_none(), "grey and raw unless asked");
        assert_eq!(raw.encode(&gray, None).unwrap().1.as_ref(), gray.data.as_slice());
        let colour = FrameEncoding::asked(&json!({"pixel_format": "rgb8"})).unwrap();
        assert!(colour.rgb);
        let (format, data) = colour.encode(&gray, Some(&rgb)).unwrap();
        assert_eq!((format, data.as_ref()), ("rgb8", rgb.as_slice()));
        assert_eq!(colour.encode(&gray, None).unwrap().0, "gray8", "a grey camera stays grey");
        let jpeg = FrameEncoding::asked(&json!({"compression": "jpeg", "jpeg_quality": 95})).unwrap();
        let (_, data) = jpeg.encode(&gray, None).unwrap();
        let back = image::load_from_memory_with_format(&data, image::ImageFormat::Jpeg).unwrap().into_luma8();
        let worst = back.as_raw().iter().zip(&gray.data).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
        assert!(back.dimensions() == (40, 30) && worst <= 24, "decodes to the frame within {worst} grey levels");
        for bad in [
            json!({"pixel_format": "yuv"}),
            json!({"compression": "png"}),
            json!({"compression": "jpeg", "jpeg_quality": 0}),
        ] {
            assert!(FrameEncoding::asked(&bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn guidance_and_estimates_answers_are_read_and_bad_ones_refused() {
        let ok = json!({"type": "guidance", "seq": 4, "status": "avoiding",
                        "guidance": {"course_rad": 0.5, "altitude_m": 1150.0, "airspeed_mps": null}});
        let g = parse_guidance(&ok, 4).unwrap();
        assert_eq!(g.status, SaaStatus::Avoiding);
        assert_eq!(g.guidance, Some(Guidance { course_rad: Some(0.5), altitude_m: Some(1150.0), airspeed_mps: None }));
        let none = json!({"type": "guidance", "seq": 4, "status": "clear", "guidance": null});
        assert_eq!(parse_guidance(&none, 4).unwrap().guidance, None);
        for (msg, want) in [
            (json!({"type": "guidance", "seq": 4, "status": "panic", "guidance": null}), "status"),
            (json!({"type": "guidance", "seq": 4, "status": "clear", "guidance": {"altitude_m": 1e9}}), "altitude_m"),
            (json!({"type": "guidance", "seq": 4, "status": "clear", "guidance": {"airspeed_mps": -3}}), "airspeed"),
            (json!({"type": "guidance", "seq": 5, "status": "clear", "guidance": null}), "seq 5"),
        ] {
            let e = parse_guidance(&msg, 4).unwrap_err();
            assert!(e.contains(want), "{msg}: {e}");
        }
        let eye: Vec<Vec<f64>> = (0..6).map(|i| (0..6).map(|j| if i == j { 4.0 } else { 0.0 }).collect()).collect();
        let est = |id: u32, cov: &Vec<Vec<f64>>| json!({"id": id, "position_ned_m": [1500.0, 0.0, 0.0], "velocity_ned_mps": [-100.0, 0.0, 0.0], "covariance": cov});
        let ok = json!({"type": "estimates", "seq": 1, "estimates": [est(7, &eye)]});
        let t = parse_estimates(&ok, 1).unwrap();
        assert_eq!((t[0].id, t[0].position_ned_m.x, t[0].covariance[(5, 5)], t[0].measured), (7, 1500.0, 4.0, true));
        let mut lopsided = eye.clone();
        lopsided[0][1] = 5.0;
        for (msg, want) in [
            (json!({"type": "estimates", "seq": 1, "estimates": [est(7, &lopsided)]}), "symmetric"),
            (json!({"type": "estimates", "seq": 1, "estimates": [est(7, &eye), est(7, &eye)]}), "twice"),
            (json!({"type": "estimates", "seq": 1, "estimates": [est(7, &eye[..5].to_vec())]}), "6 rows"),
            (json!({"type": "estimates", "seq": 1}), "no `estimates`"),
        ] {
            let e = parse_estimates(&msg, 1).unwrap_err();
            assert!(e.contains(want), "{msg}: {e}");
        }
    }

    #[test]
    fn what_a_detector_reports_of_its_segmentation_replaces_our_measurement() {
        let (cams, images) = one_camera_with_a_square();
        let reported = json!({"centroid_px": [22.5, 11.5], "box_px": [20, 10, 25, 13],
            "binary_centroid_px": [22.4, 11.6], "pixels": 21, "span_px": 5.5, "contrast": 33.0,
            "peak_contrast": 40.0, "noise_sigma": 1.5, "sharpness": 0.9, "polarity": "bright",
            "roi_px": [0, 0, 40, 30], "at_image_border": true});
        let msg = json!({"type": "detections", "seq": 0, "cameras": [
            {"camera": 0, "detections": [reported], "below_horizon": 4, "full_frame": false}]});
        let (dets, search) = parse_answer(&msg, 0, &cams, &images).unwrap().remove(0);
        let d = &dets[0];
        assert_eq!((d.binary_centroid_px, d.pixels, d.span_px), ([22.4, 11.6], 21, 5.5));
        assert_eq!((d.contrast, d.peak_contrast, d.noise_sigma, d.sharpness), (33.0, 40.0, 1.5, 0.9));
        assert_eq!(
            (d.polarity, d.roi, d.at_image_border),
            (Polarity::Bright, Rect { x0: 0, y0: 0, x1: 40, y1: 30 }, true)
        );
        assert_eq!(search, FrameSearch { below_horizon: 4, full_frame: false });
        let bad = [
            (json!({"polarity": "grey"}), "polarity"),
            (json!({"roi_px": [0, 0, 41, 30]}), "roi_px"),
            (json!({"pixels": -1}), "pixels"),
            (json!({"contrast": -3.0}), "contrast"),
        ];
        for (field, want) in bad {
            let mut det = json!({"centroid_px": [22.5, 11.5], "box_px": [20, 10, 25, 13]});
            det.as_object_mut().unwrap().extend(field.as_object().unwrap().clone());
            let msg = json!({"type": "detections", "seq": 0, "cameras": [{"camera": 0, "detections": [det]}]});
            let e = parse_answer(&msg, 0, &cams, &images).unwrap_err();
            assert!(e.contains(want), "{e}");
        }
    }

    #[test]
    fn messages_round_trip_and_oversized_headers_stop_the_stream() {
        let mut buf = Vec::new();
        write_message(&mut buf, &json!({"type": "x", "payload_len": 3}), &[b"ab", b"c"]).unwrap();
        write_message(&mut buf, &json!({"type": "y"}), &[]).unwrap();
        let mut r = std::io::Cursor::new(buf);
        assert!(matches!(read_message(&mut r).unwrap(), Incoming::Message(v) if v["type"] == "x"));
        assert!(matches!(read_message(&mut r).unwrap(), Incoming::Message(v) if v["type"] == "y"));
        let mut junk = std::io::Cursor::new(b"\x05\x00\x00\x00hello".to_vec());
        assert!(matches!(read_message(&mut junk).unwrap(), Incoming::NotJson(_)));
        let mut huge = std::io::Cursor::new(u32::MAX.to_le_bytes().to_vec());
        assert!(read_message(&mut huge).is_err());
    }
}
