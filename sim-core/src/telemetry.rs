//! The telemetry log: an MCAP file (the robotics log container; readable by
//! Foxglove, the `mcap` CLI and the Python `mcap` package) with JSON messages
//! (ours) and protobuf ones (Foxglove's types, from its SDK), zstd-compressed
//! chunks, and simulation time as the log time.
//!
//! A chunk closes after [`CHUNK_SPAN_NS`] of simulation time and goes to the
//! file at once: a run killed hard (SIGKILL, the OOM killer, a power cut on
//! the bench) loses at most the chunk in progress, and `saa-sim recover`
//! rewrites what is left into a complete, indexed file.
//!
//! A SHA-256 over every message (topic, log time, payload) and the run
//! metadata is the run's reproducibility fingerprint: same scenario and seed,
//! same hash. Nothing wall-clock enters the file. Topics and fields are
//! documented in `docs/telemetry.md`.

use crate::error::{Result, SimError};
use saa_types::SimTime;
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Serialize)]
pub struct TelemetryInfo {
    pub path: PathBuf,
    pub messages: u64,
    pub sha256: String,
}

/// Simulation time one chunk spans at most (1 s).
pub const CHUNK_SPAN_NS: u64 = 1_000_000_000;

pub struct Telemetry {
    writer: mcap::Writer<BufWriter<File>>,
    /// Log time of the first message in the open chunk.
    chunk_start_ns: Option<u64>,
    channels: HashMap<String, Channel>,
    sequence: HashMap<u16, u32>,
    hasher: Sha256,
    messages: u64,
    path: PathBuf,
    scratch: Vec<u8>,
    /// The live stream's tap (`saa-sim serve`), if anyone may listen.
    live: Option<crate::live::LiveTap>,
    /// The Foxglove live view's tap (`run --live`, `serve --foxglove`).
    view: Option<crate::foxglove_live::LiveTap>,
}

/// A topic's MCAP channel, and what the live view needs to advertise it.
struct Channel {
    id: u16,
    schema: Option<foxglove::Schema>,
    encoding: String,
}

impl std::fmt::Debug for Telemetry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Telemetry").field("path", &self.path).field("messages", &self.messages).finish()
    }
}

fn mcap_err(e: mcap::McapError) -> SimError {
    SimError::Telemetry(e.to_string())
}

impl Telemetry {
    pub fn create(path: &Path) -> Result<Self> {
        let file = File::create(path).map_err(|source| SimError::Io { path: path.to_owned(), source })?;
        let writer = write_options(concat!("saa-hil ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        Ok(Self {
            writer,
            chunk_start_ns: None,
            channels: HashMap::new(),
            sequence: HashMap::new(),
            hasher: Sha256::new(),
            messages: 0,
            path: path.to_owned(),
            scratch: Vec::with_capacity(1024),
            live: None,
            view: None,
        })
    }

    /// Forwards the live topics of what is logged from now on to `sender`.
    pub fn tap(&mut self, sender: crate::live::LiveSender) {
        self.live = Some(crate::live::LiveTap::new(sender));
    }

    /// Sends everything logged from now on to a Foxglove live view too.
    pub fn view(&mut self, server: std::sync::Arc<crate::foxglove_live::LiveServer>) {
        self.view = Some(crate::foxglove_live::LiveTap::new(server));
    }

    /// A metadata record (run description); part of the hash.
    pub fn metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<()> {
        self.hasher.update(b"metadata\0");
        self.hasher.update(name.as_bytes());
        for (k, v) in &entries {
            self.hasher.update([0]);
            self.hasher.update(k.as_bytes());
            self.hasher.update([0]);
            self.hasher.update(v.as_bytes());
        }
        self.writer
            .write_metadata(&mcap::records::Metadata { name: name.to_owned(), metadata: entries })
            .map_err(mcap_err)
    }

    /// A metadata record that is not part of the hash (how the run was
    /// connected, which must not change its fingerprint).
    pub fn metadata_unhashed(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<()> {
        self.writer
            .write_metadata(&mcap::records::Metadata { name: name.to_owned(), metadata: entries })
            .map_err(mcap_err)
    }

    /// The channel of a topic, made on first use: schemaless JSON, or a
    /// Foxglove message type's schema and encoding.
    fn channel(&mut self, topic: &str, schema: Option<foxglove::Schema>, encoding: &str) -> Result<u16> {
        if let Some(c) = self.channels.get(topic) {
            return Ok(c.id);
        }
        let schema_id = match &schema {
            Some(s) => self.writer.add_schema(&s.name, &s.encoding, &s.data).map_err(mcap_err)?,
            None => 0,
        };
        let id = self.writer.add_channel(schema_id, topic, encoding, &BTreeMap::new()).map_err(mcap_err)?;
        self.channels.insert(topic.to_owned(), Channel { id, schema, encoding: encoding.to_owned() });
        Ok(id)
    }

    /// An unhashed message of one of Foxglove's types (the SDK's schema and encoding).
    pub fn write_foxglove<T: foxglove::Encode>(&mut self, topic: &str, t: SimTime, message: &T) -> Result<()> {
        let channel_id = self.channel(topic, T::get_schema(), &T::get_message_encoding())?;
        let mut bytes = Vec::with_capacity(message.encoded_len().unwrap_or(256));
        message.encode(&mut bytes).map_err(|e| SimError::Telemetry(format!("{topic}: {e}")))?;
        self.put(topic, channel_id, t.nanos(), &bytes)
    }

    /// Writes one JSON message on `topic` stamped with simulation time `t`.
    pub fn write<T: Serialize>(&mut self, topic: &str, t: SimTime, message: &T) -> Result<()> {
        let channel_id = self.channel(topic, None, "json")?;
        let mut scratch = std::mem::take(&mut self.scratch);
        scratch.clear();
        serde_json::to_writer(&mut scratch, message).map_err(|e| SimError::Telemetry(e.to_string()))?;
        let log_time = t.nanos();
        self.hasher.update(topic.as_bytes());
        self.hasher.update([0]);
        self.hasher.update(log_time.to_le_bytes());
        self.hasher.update((scratch.len() as u64).to_le_bytes());
        self.hasher.update(&scratch);
        let written = self.put(topic, channel_id, log_time, &scratch);
        self.scratch = scratch;
        written
    }

    /// Writes a JSON message that is not part of the fingerprint (what
    /// depends on the graphics adapter).
    pub fn write_unhashed<T: Serialize>(&mut self, topic: &str, t: SimTime, message: &T) -> Result<()> {
        let channel_id = self.channel(topic, None, "json")?;
        let bytes = serde_json::to_vec(message).map_err(|e| SimError::Telemetry(e.to_string()))?;
        self.put(topic, channel_id, t.nanos(), &bytes)
    }

    /// One message into the file, and to the live stream and view.
    fn put(&mut self, topic: &str, channel_id: u16, log_time: u64, bytes: &[u8]) -> Result<()> {
        let seq = self.sequence.entry(channel_id).or_insert(0);
        *seq += 1;
        let header = mcap::records::MessageHeader { channel_id, sequence: *seq, log_time, publish_time: log_time };
        self.bound_chunk(log_time)?;
        self.writer.write_to_known_channel(&header, bytes).map_err(mcap_err)?;
        self.messages += 1;
        if let Some(live) = &mut self.live {
            live.offer(topic, log_time, bytes);
        }
        if let (Some(view), Some(c)) = (&mut self.view, self.channels.get(topic)) {
            view.offer(topic, c.schema.as_ref(), &c.encoding, log_time, bytes);
        }
        Ok(())
    }

    /// Closes the open chunk and hands it to the OS once it spans
    /// [`CHUNK_SPAN_NS`] (before the message at `log_time_ns` goes in).
    fn bound_chunk(&mut self, log_time_ns: u64) -> Result<()> {
        match self.chunk_start_ns {
            Some(start) if log_time_ns.saturating_sub(start) >= CHUNK_SPAN_NS => {
                self.writer.flush().map_err(mcap_err)?;
                self.chunk_start_ns = Some(log_time_ns);
            }
            Some(_) => {}
            None => self.chunk_start_ns = Some(log_time_ns),
        }
        Ok(())
    }

    /// The hash of everything written so far (without closing the file).
    pub fn sha256_so_far(&self) -> String {
        hex(&self.hasher.clone().finalize())
    }

    pub fn finish(mut self) -> Result<TelemetryInfo> {
        self.writer.finish().map_err(mcap_err)?;
        Ok(TelemetryInfo { path: self.path, messages: self.messages, sha256: hex(&self.hasher.finalize()) })
    }
}

/// How our MCAP files are written (`library`: the writer's name in the header).
/// zstd level 1 on the calling thread: compression was half the loop's time
/// at the default level, and suites run one job per core anyway.
pub fn write_options(library: &str) -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        .compression_threads(0)
        .profile("saa-hil")
        .library(library)
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// A telemetry log read back: the run metadata and every message in log order.
#[derive(Debug, Clone)]
pub struct LogContents {
    pub metadata: BTreeMap<String, String>,
    pub messages: Vec<LoggedMessage>,
}

#[derive(Debug, Clone)]
pub struct LoggedMessage {
    pub topic: String,
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

impl LogContents {
    /// The messages of one topic, decoded.
    pub fn topic<'a, T: serde::de::DeserializeOwned + 'a>(
        &'a self,
        topic: &'a str,
    ) -> impl Iterator<Item = Result<(u64, T)>> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic).map(|m| {
            serde_json::from_slice(&m.data)
                .map(|v| (m.log_time_ns, v))
                .map_err(|e| SimError::Telemetry(format!("{}: {e}", m.topic)))
        })
    }
}

/// Reads a whole telemetry file written by [`Telemetry`].
pub fn read_log(path: &Path) -> Result<LogContents> {
    let bytes = std::fs::read(path).map_err(|source| SimError::Io { path: path.to_owned(), source })?;
    let mut metadata = BTreeMap::new();
    for record in mcap::read::LinearReader::new(&bytes).map_err(mcap_err)? {
        if let mcap::records::Record::Metadata(m) = record.map_err(mcap_err)?
            && m.name == "saa-hil.run"
        {
            metadata = m.metadata;
        }
    }
    let mut messages = Vec::new();
    for message in mcap::MessageStream::new(&bytes).map_err(mcap_err)? {
        let message = message.map_err(mcap_err)?;
        messages.push(LoggedMessage {
            topic: message.channel.topic.clone(),
            log_time_ns: message.log_time,
            data: message.data.into_owned(),
        });
    }
    Ok(LogContents { metadata, messages })
}
