//! The live stream of a run in progress: a tap on the telemetry log that
//! forwards a few topics, thinned to a rate a browser or a test can follow,
//! to whoever listens (`saa-sim serve`'s server-sent events).
//!
//! The tap sees the very JSON the MCAP file gets, so the stream and the log
//! never disagree; it sends only while someone listens, and a listener that
//! falls behind loses events (the broadcast channel's lag), never the run.

use std::collections::HashMap;
use std::sync::Arc;
use tokio::sync::broadcast;

/// One event of the stream: the SSE `event:` name and its JSON `data:`.
#[derive(Debug, Clone)]
pub struct LiveEvent {
    pub event: &'static str,
    pub data: Arc<str>,
}

impl LiveEvent {
    pub fn new(event: &'static str, data: String) -> Self {
        Self { event, data: data.into() }
    }
}

pub type LiveSender = broadcast::Sender<LiveEvent>;

/// A channel for one job's events; listeners further behind than this lose the oldest.
pub fn channel() -> LiveSender {
    broadcast::channel(1024).0
}

/// Topics the stream carries, with the least simulation time between two
/// events of a topic (0: every message).
const TOPICS: &[(&str, f64)] = &[
    ("/own/truth", 0.1),
    ("/intruders/truth", 0.1),
    ("/separation", 0.1),
    ("/saa/estimates", 0.1),
    ("/guidance", 0.0),
    ("/fc/status", 1.0),
];

/// Vision topics are per camera (`/vision/<camera>`): every frame that has a detection, at most 10 Hz.
const VISION_PREFIX: &str = "/vision/";
const VISION_EVERY_S: f64 = 0.1;

/// The telemetry log's tap.
#[derive(Debug)]
pub struct LiveTap {
    sender: LiveSender,
    /// Simulation time (ns) a topic may next be sent at.
    next_ns: HashMap<String, u64>,
}

impl LiveTap {
    pub fn new(sender: LiveSender) -> Self {
        Self { sender, next_ns: HashMap::new() }
    }

    /// Offers one logged message; sends it when its topic is live, due and someone listens.
    pub fn offer(&mut self, topic: &str, log_time_ns: u64, json: &[u8]) {
        if self.sender.receiver_count() == 0 {
            return;
        }
        let every_s = match TOPICS.iter().find(|(t, _)| *t == topic) {
            Some((_, every)) => *every,
            None if topic.starts_with(VISION_PREFIX) => {
                // Only frames with something in them.
                if !has_detections(json) {
                    return;
                }
                VISION_EVERY_S
            }
            None => return,
        };
        if !self.next_ns.contains_key(topic) {
            self.next_ns.insert(topic.to_owned(), 0);
        }
        let Some(next) = self.next_ns.get_mut(topic) else { return };
        if log_time_ns < *next {
            return;
        }
        *next = log_time_ns + (every_s * 1e9) as u64;
        let Ok(message) = std::str::from_utf8(json) else { return };
        let data = format!(r#"{{"topic":"{topic}","t_s":{},"message":{message}}}"#, log_time_ns as f64 / 1e9);
        // No listener left between the check and now is fine: the event is dropped.
        let _ = self.sender.send(LiveEvent::new("telemetry", data));
    }
}

/// Whether a vision frame message lists any detection (`"detections":[{`).
fn has_detections(json: &[u8]) -> bool {
    const KEY: &[u8] = b"\"detections\":[";
    json.windows(KEY.len()).position(|w| w == KEY).is_some_and(|i| json.get(i + KEY.len()) != Some(&b']'))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thins_topics_and_skips_empty_vision_frames() {
        let tx = channel();
        let mut rx = tx.subscribe();
        let mut tap = LiveTap::new(tx);
        for k in 0..100u64 {
            // 100 Hz for 1 s.
            tap.offer("/separation", k * 10_000_000, br#"{"intruders":[]}"#);
            tap.offer("/sensors/imu", k * 10_000_000, b"{}");
        }
        tap.offer("/vision/front", 0, br#"{"detections":[],"tracks":[]}"#);
        tap.offer("/vision/front", 1, br#"{"detections":[{"x":1}],"tracks":[]}"#);
        let mut got = Vec::new();
        while let Ok(e) = rx.try_recv() {
            got.push(e);
        }
        let separations = got.iter().filter(|e| e.data.contains("/separation")).count();
        assert_eq!(separations, 10, "100 Hz thinned to 10 Hz");
        assert!(!got.iter().any(|e| e.data.contains("/sensors/imu")));
        let vision: Vec<_> = got.iter().filter(|e| e.data.contains("/vision/front")).collect();
        assert_eq!(vision.len(), 1);
        let v: serde_json::Value = serde_json::from_str(&vision[0].data).unwrap();
        assert_eq!(v["message"]["detections"][0]["x"], 1);
    }

    #[test]
    fn sends_nothing_without_listeners() {
        let tx = channel();
        let mut tap = LiveTap::new(tx.clone());
        tap.offer("/guidance", 0, b"{}");
        assert!(tap.next_ns.is_empty());
        let mut rx = tx.subscribe();
        tap.offer("/guidance", 0, b"{}");
        assert_eq!(rx.try_recv().unwrap().event, "telemetry");
    }
}
