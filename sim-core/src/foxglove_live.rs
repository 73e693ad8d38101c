//! The live view: the Foxglove SDK's WebSocket server, carrying every message
//! the telemetry log gets while the run goes, so a user watches a run in
//! Foxglove as it happens (Open connection → Foxglove WebSocket →
//! `ws://HOST:PORT`). The server publishes the simulation time, so
//! Foxglove's clock is the run's.
//!
//! Nothing waits on a viewer: the SDK encodes nothing for a channel nobody
//! subscribed to, and a client that falls behind loses messages (its queue
//! is bounded), never the run. The server runs on a thread of its own (a
//! one-worker runtime), whatever runtime the run itself is on.

use crate::error::{Result, SimError};
use foxglove::websocket::Capability;
use foxglove::{Context, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use std::collections::HashMap;
use std::sync::Arc;

/// A running live-view server.
pub struct LiveServer {
    context: Arc<Context>,
    handle: Option<WebSocketServerHandle>,
    runtime: Option<tokio::runtime::Runtime>,
    host: String,
    port: u16,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer").field("url", &self.url()).finish()
    }
}

impl LiveServer {
    /// Binds `host:port` (port 0: a free one) and starts serving.
    pub fn start(host: &str, port: u16) -> Result<Self> {
        let (owned_host, context) = (host.to_owned(), Context::new());
        let ctx = Arc::clone(&context);
        // Its own thread: building and entering a runtime from inside the
        // run's runtime is not allowed.
        let started = std::thread::spawn(move || {
            let runtime = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(1)
                .thread_name("foxglove-live")
                .enable_all()
                .build()
                .map_err(|e| e.to_string())?;
            let server = WebSocketServer::new()
                .name("saa-sim")
                .bind(owned_host, port)
                .context(&ctx)
                .capabilities([Capability::Time])
                .tokio_runtime(runtime.handle());
            let handle = runtime.block_on(server.start()).map_err(|e| e.to_string())?;
            Ok::<_, String>((runtime, handle))
        })
        .join()
        .map_err(|_| SimError::Setup("the live-view server's thread panicked".into()))?;
        let (runtime, handle) =
            started.map_err(|e| SimError::Setup(format!("the live view cannot listen on {host}:{port}: {e}")))?;
        let port = handle.port();
        tracing::info!(url = %format!("ws://{host}:{port}"), "Foxglove live view");
        Ok(Self { context, handle: Some(handle), runtime: Some(runtime), host: host.to_owned(), port })
    }

    pub fn port(&self) -> u16 {
        self.port
    }

    /// The address to give Foxglove.
    pub fn url(&self) -> String {
        match self.host.contains(':') {
            true => format!("ws://[{}]:{}", self.host, self.port),
            false => format!("ws://{}:{}", self.host, self.port),
        }
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.handle.as_ref().map_or(0, WebSocketServerHandle::client_count)
    }

    fn broadcast_time(&self, nanos: u64) {
        if let Some(h) = &self.handle {
            h.broadcast_time(nanos);
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            // Dropping the shutdown handle aborts the client tasks at once.
            drop(h.stop());
        }
        if let Some(rt) = self.runtime.take() {
            // Allowed inside another runtime, unlike a plain drop.
            rt.shutdown_background();
        }
    }
}

/// The telemetry log's tap into a live server: one SDK channel per topic.
pub struct LiveTap {
    server: Arc<LiveServer>,
    channels: HashMap<String, Arc<RawChannel>>,
    /// The simulation time last published (ns).
    last_time_ns: Option<u64>,
}

impl std::fmt::Debug for LiveTap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveTap").field("server", &self.server).field("channels", &self.channels.len()).finish()
    }
}

/// Least simulation time between two time broadcasts (ns): 10 Hz.
const TIME_EVERY_NS: u64 = 100_000_000;

impl LiveTap {
    pub fn new(server: Arc<LiveServer>) -> Self {
        Self { server, channels: HashMap::new(), last_time_ns: None }
    }

    /// One logged message; `schema` and `encoding` as in the MCAP file.
    pub fn offer(&mut self, topic: &str, schema: Option<&Schema>, encoding: &str, log_time_ns: u64, data: &[u8]) {
        let channel = match self.channels.get(topic) {
            Some(c) => c,
            None => {
                let built = self
                    .server
                    .context
                    .channel_builder(topic)
                    .message_encoding(encoding)
                    .schema(schema.cloned())
                    .build_raw();
                match built {
                    Ok(c) => self.channels.entry(topic.to_owned()).or_insert(c),
                    Err(e) => {
                        // A view, not the record: say so once and go on without the topic.
                        tracing::warn!(topic, error = %e, "the live view leaves a topic out");
                        return;
                    }
                }
            }
        };
        if channel.has_sinks() {
            channel.log_with_meta(data, foxglove::PartialMetadata { log_time: Some(log_time_ns) });
        }
        if self.last_time_ns.is_none_or(|t| log_time_ns >= t + TIME_EVERY_NS) {
            self.server.broadcast_time(log_time_ns);
            self.last_time_ns = Some(log_time_ns);
        }
    }
}

impl Drop for LiveTap {
    fn drop(&mut self) {
        for c in self.channels.values() {
            c.close();
        }
    }
}
