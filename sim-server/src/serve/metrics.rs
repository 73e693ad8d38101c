//! `/metrics` in the Prometheus text exposition format (version 0.0.4).

use super::jobs::Snapshot;
use std::fmt::Write;

pub const CONTENT_TYPE: &str = "text/plain; version=0.0.4; charset=utf-8";

struct Out(String);

impl Out {
    fn family(&mut self, name: &str, kind: &str, help: &str) {
        let _ = writeln!(self.0, "# HELP {name} {help}\n# TYPE {name} {kind}");
    }

    fn sample(&mut self, name: &str, labels: &[(&str, &str)], value: f64) {
        let _ = write!(self.0, "{name}");
        if !labels.is_empty() {
            let body: Vec<String> = labels.iter().map(|(k, v)| format!("{k}=\"{}\"", escape(v))).collect();
            let _ = write!(self.0, "{{{}}}", body.join(","));
        }
        let _ = writeln!(self.0, " {value}");
    }
}

fn escape(v: &str) -> String {
    v.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n")
}

/// The exposition text of a snapshot.
pub fn render(s: &Snapshot) -> String {
    let mut o = Out(String::new());
    let c = &s.counters;
    o.family("saa_sim_jobs_submitted_total", "counter", "Jobs accepted into the queue, by kind.");
    for kind in ["run", "suite"] {
        o.sample("saa_sim_jobs_submitted_total", &[("kind", kind)], c.submitted.get(kind).copied().unwrap_or(0) as f64);
    }
    o.family("saa_sim_jobs_rejected_total", "counter", "Submissions turned away (queue full, shutting down).");
    for reason in ["queue_full", "shutting_down"] {
        o.sample(
            "saa_sim_jobs_rejected_total",
            &[("reason", reason)],
            c.rejected.get(reason).copied().unwrap_or(0) as f64,
        );
    }
    o.family("saa_sim_jobs_finished_total", "counter", "Jobs that reached a final state, by state.");
    for state in ["passed", "failed", "cancelled", "error"] {
        o.sample(
            "saa_sim_jobs_finished_total",
            &[("state", state)],
            c.finished.get(state).copied().unwrap_or(0) as f64,
        );
    }
    o.family("saa_sim_jobs", "gauge", "Jobs the server knows (this and earlier servers on the data folder), by state.");
    for (state, n) in &s.by_state {
        o.sample("saa_sim_jobs", &[("state", state)], *n as f64);
    }
    o.family("saa_sim_queue_depth", "gauge", "Jobs waiting for a worker.");
    o.sample("saa_sim_queue_depth", &[], s.queued as f64);
    o.family("saa_sim_queue_capacity", "gauge", "Jobs that may wait before submissions get 503.");
    o.sample("saa_sim_queue_capacity", &[], s.capacity as f64);
    o.family("saa_sim_workers", "gauge", "Jobs run at once.");
    o.sample("saa_sim_workers", &[], s.workers as f64);
    o.family("saa_sim_jobs_running", "gauge", "Jobs running now.");
    o.sample("saa_sim_jobs_running", &[], s.running as f64);
    o.family("saa_sim_simulated_seconds_total", "counter", "Simulation time of finished single runs.");
    o.sample("saa_sim_simulated_seconds_total", &[], c.simulated_s);
    o.family("saa_sim_job_wall_seconds_total", "counter", "Wall time finished jobs took.");
    o.sample("saa_sim_job_wall_seconds_total", &[], c.run_wall_s);
    o.family("saa_sim_live_listeners", "gauge", "Event streams open now.");
    o.sample("saa_sim_live_listeners", &[], c.live_listeners as f64);
    o.family("saa_sim_http_responses_total", "counter", "HTTP responses, by status code.");
    for (code, n) in &c.http {
        o.sample("saa_sim_http_responses_total", &[("code", &code.to_string())], *n as f64);
    }
    o.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::serve::jobs::Counters;

    #[test]
    fn exposition_lines_are_well_formed() {
        let mut counters = Counters::default();
        counters.http.insert(401, 2);
        counters.submitted.insert("run", 3);
        let s = Snapshot {
            counters,
            queued: 1,
            running: 2,
            capacity: 8,
            workers: 2,
            by_state: [("queued", 1), ("running", 2)].into_iter().collect(),
        };
        let text = render(&s);
        assert!(text.contains("saa_sim_http_responses_total{code=\"401\"} 2\n"));
        assert!(text.contains("saa_sim_jobs_submitted_total{kind=\"run\"} 3\n"));
        assert!(text.contains("saa_sim_queue_depth 1\n"));
        for line in text.lines().filter(|l| !l.starts_with('#')) {
            let (name, value) = line.rsplit_once(' ').unwrap();
            assert!(name.starts_with("saa_sim_"), "{line}");
            value.parse::<f64>().unwrap();
        }
        assert_eq!(escape("a\"b\\"), "a\\\"b\\\\");
    }
}
