//! `saa-sim serve` as a client sees it: over HTTP on 127.0.0.1, with a plain
//! HTTP client (ureq), the metrics read by Prometheus' own Python parser and
//! the API description checked by openapi-spec-validator.

// Wall-clock timeouts for waiting on a server process, never simulation time.
#![allow(clippy::disallowed_methods)]

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

mod common;
use common::{python, repo};

const TOKEN: &str = "test-token-0123456789";

struct Server {
    child: Child,
    base: String,
    log: Arc<Mutex<String>>,
}

impl Server {
    /// Starts a server on a free port; `args` are added to the command line.
    fn start(data: &Path, args: &[&str]) -> Self {
        Self::start_with_env(data, args, &[])
    }

    fn start_with_env(data: &Path, args: &[&str], env: &[(&str, &str)]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
            .args(["serve", "--listen", "127.0.0.1:0", "--data"])
            .arg(data)
            .args(["--token", TOKEN, "--root"])
            .arg(repo())
            .args(args)
            // The runs here need the camera chain (measurement fidelity renders nothing).
            .env_remove("SAA_SIM_NO_VISION")
            .envs(env.iter().copied())
            .stderr(Stdio::piped())
            .spawn()
            .expect("saa-sim serve starts");
        let stderr = child.stderr.take().expect("stderr");
        let log = Arc::new(Mutex::new(String::new()));
        let (tx, rx) = std::sync::mpsc::channel();
        let sink = Arc::clone(&log);
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if let Some(addr) = line.strip_prefix("saa-sim serve: listening on ") {
                    let _ = tx.send(addr.to_owned());
                }
                sink.lock().unwrap().push_str(&(line + "\n"));
            }
        });
        let base = rx.recv_timeout(Duration::from_secs(30)).unwrap_or_else(|_| {
            let _ = child.kill();
            panic!("the server did not start:\n{}", log.lock().unwrap())
        });
        Self { child, base, log }
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// SIGTERM, then its exit status (within 60 s).
    fn terminate(mut self) -> std::process::ExitStatus {
        let pid = self.child.id().to_string();
        assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s;
            }
            assert!(t0.elapsed() < Duration::from_secs(60), "no exit after SIGTERM:\n{}", self.log.lock().unwrap());
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder().http_status_as_error(false).build().into()
}

fn bearer() -> String {
    format!("Bearer {TOKEN}")
}

/// (status, body) of a GET with the token.
fn get(url: &str) -> (u16, String) {
    let mut r = agent().get(url).header("Authorization", &bearer()).call().expect("GET");
    let status = r.status().as_u16();
    (status, r.body_mut().read_to_string().unwrap_or_default())
}

fn get_json(url: &str) -> serde_json::Value {
    let (status, body) = get(url);
    assert_eq!(status, 200, "{url}: {body}");
    serde_json::from_str(&body).unwrap()
}

fn post(url: &str, content_type: &str, body: &str) -> (u16, String, Option<String>) {
    let mut r = agent()
        .post(url)
        .header("Authorization", &bearer())
        .header("Content-Type", content_type)
        .send(body)
        .expect("POST");
    let status = r.status().as_u16();
    let retry = r.headers().get("retry-after").and_then(|v| v.to_str().ok()).map(str::to_owned);
    (status, r.body_mut().read_to_string().unwrap_or_default(), retry)
}

fn submit(server: &Server, query: &str, scenario: &str) -> String {
    let (status, body, _) = post(&server.url(&format!("/runs{query}")), "application/toml", scenario);
    assert_eq!(status, 201, "{body}");
    serde_json::from_str::<serde_json::Value>(&body).unwrap()["id"].as_str().unwrap().to_owned()
}

/// A server-sent event.
#[derive(Debug)]
struct Sse {
    event: String,
    data: serde_json::Value,
}

/// Reads the job's event stream; `until` returns true to stop early.
fn events(server: &Server, id: &str, mut until: impl FnMut(&Sse) -> bool) -> Vec<Sse> {
    let r = agent().get(&server.url(&format!("/runs/{id}/events"))).header("Authorization", &bearer()).call().unwrap();
    assert_eq!(r.status().as_u16(), 200);
    let ct = r.headers().get("content-type").and_then(|v| v.to_str().ok()).unwrap_or("").to_owned();
    assert!(ct.starts_with("text/event-stream"), "{ct}");
    let reader = BufReader::new(r.into_body().into_reader());
    let (mut out, mut event, mut data) = (Vec::new(), String::new(), String::new());
    for line in reader.lines() {
        let line = line.expect("stream line");
        if let Some(e) = line.strip_prefix("event: ") {
            event = e.to_owned();
        } else if let Some(d) = line.strip_prefix("data: ") {
            data.push_str(d);
        } else if line.is_empty() && !event.is_empty() {
            let e = Sse { event: std::mem::take(&mut event), data: serde_json::from_str(&data).unwrap() };
            data.clear();
            let stop = until(&e) || e.event == "end";
            out.push(e);
            if stop {
                break;
            }
        }
    }
    out
}

fn wait_state(server: &Server, id: &str, want: &str) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        let j = get_json(&server.url(&format!("/runs/{id}")));
        if j["state"] == want {
            return j;
        }
        let ended = ["passed", "failed", "cancelled", "error"].iter().any(|s| j["state"] == *s);
        assert!(!ended, "job {id} ended {} instead of {want}: {j}", j["state"]);
        assert!(t0.elapsed() < Duration::from_secs(120), "job {id} never {want}: {j}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn job_json(data: &Path, id: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(data.join("jobs").join(id).join("job.json")).unwrap()).unwrap()
}

fn head_on() -> String {
    std::fs::read_to_string(repo().join("scenarios/head-on.toml")).unwrap()
}

/// Metrics through prometheus_client's parser: {name{labels}: value}.
fn parse_metrics(text: &str) -> Option<serde_json::Value> {
    let py = python()?;
    let script = "import sys, json\n\
                  from prometheus_client.parser import text_string_to_metric_families\n\
                  out = {}\n\
                  for f in text_string_to_metric_families(sys.stdin.read()):\n\
                  \x20   for s in f.samples:\n\
                  \x20       labels = ','.join(f'{k}={v}' for k, v in sorted(s.labels.items()))\n\
                  \x20       out[s.name + '{' + labels + '}'] = s.value\n\
                  print(json.dumps(out))\n";
    let mut child = Command::new(py).args(["-c", script]).stdin(Stdio::piped()).stdout(Stdio::piped()).spawn().unwrap();
    std::io::Write::write_all(&mut child.stdin.take().unwrap(), text.as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "prometheus_client could not parse /metrics:\n{text}");
    Some(serde_json::from_slice(&out.stdout).unwrap())
}

#[test]
fn run_over_http_with_token_stream_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let server = Server::start(&data, &["--workers", "1", "--queue", "4"]);

    // Health needs no token; everything else does.
    let r = agent().get(&server.url("/health")).call().unwrap();
    assert_eq!(r.status().as_u16(), 200);
    for auth in [None, Some("Bearer wrong-token-000000000"), Some(TOKEN)] {
        let mut req = agent().get(&server.url("/runs"));
        if let Some(a) = auth {
            req = req.header("Authorization", a);
        }
        let mut r = req.call().unwrap();
        assert_eq!(r.status().as_u16(), 401, "{auth:?}");
        assert!(r.headers().get("www-authenticate").is_some());
        assert!(r.body_mut().read_to_string().unwrap().contains("access token"));
    }
    let r = agent().get(&server.url(&format!("/runs?access_token={TOKEN}"))).call().unwrap();
    assert_eq!(r.status().as_u16(), 200, "the token as a query parameter (EventSource)");

    // A malformed scenario: 400 with the parse error's line and field.
    let bad = head_on().replace("airspeed_mps = 30.0", "airspeed_mps = \"fast\"");
    assert_ne!(bad, head_on(), "the scenario has the line this test breaks");
    let (status, body, _) = post(&server.url("/runs"), "application/toml", &bad);
    assert_eq!(status, 400, "{body}");
    let err: serde_json::Value = serde_json::from_str(&body).unwrap();
    let message = err["error"].as_str().unwrap();
    assert!(message.starts_with("scenario.toml:") && message.contains("own.airspeed_mps"), "{message}");
    let (status, body, _) = post(&server.url("/runs?avoidance=maybe"), "application/toml", &head_on());
    assert_eq!(status, 400, "{body}");
    let (status, body, _) = post(&server.url("/runs?saa=gpu"), "application/toml", &head_on());
    assert_eq!(status, 400, "{body}");
    assert!(body.contains("saa:") && body.contains("external:HOST:PORT"), "{body}");

    // A run, watched live.
    let id = submit(&server, "?fidelity=measurement", &head_on());
    let stream = events(&server, &id, |_| false);
    let names: Vec<&str> = stream.iter().map(|e| e.event.as_str()).collect();
    assert_eq!(names.last(), Some(&"end"), "{names:?}");
    assert_eq!(stream.last().unwrap().data["state"], "passed");
    let states: Vec<&str> =
        stream.iter().filter(|e| e.event == "status").filter_map(|e| e.data["state"].as_str()).collect();
    assert!(states.contains(&"passed"), "{states:?}");
    let telemetry: Vec<&Sse> = stream.iter().filter(|e| e.event == "telemetry").collect();
    let topic_count = |t: &str| telemetry.iter().filter(|e| e.data["topic"] == t).count();
    // 60 s at ≤ 10 Hz (the stream may open after the run started).
    assert!((1..=601).contains(&topic_count("/separation")), "{}", topic_count("/separation"));
    let detections = telemetry.iter().filter(|e| e.data["topic"].as_str().is_some_and(|t| t.starts_with("/vision/")));
    assert!(detections.count() > 0, "detections are streamed");
    let t: Vec<f64> = telemetry
        .iter()
        .filter(|e| e.data["topic"] == "/separation")
        .map(|e| e.data["t_s"].as_f64().unwrap())
        .collect();
    assert!(t.windows(2).all(|w| w[1] - w[0] >= 0.1 - 1e-9), "thinned to 10 Hz");

    // The results.
    let info = get_json(&server.url(&format!("/runs/{id}")));
    assert_eq!(info["state"], "passed");
    let summary = get_json(&server.url(&format!("/runs/{id}/summary")));
    assert_eq!(summary["scenario"], "head-on");
    assert_eq!(summary["telemetry_sha256"], info["telemetry_sha256"]);
    assert!(summary["vision"]["intruders"][0]["first_confirmed_t_s"].is_number());
    let (status, html) = get(&server.url(&format!("/runs/{id}/report")));
    assert_eq!(status, 200);
    assert!(html.contains("<svg"), "the report has its plots");
    let mut r =
        agent().get(&server.url(&format!("/runs/{id}/telemetry"))).header("Authorization", &bearer()).call().unwrap();
    let mut mcap = Vec::new();
    r.body_mut().as_reader().read_to_end(&mut mcap).unwrap();
    assert!(mcap.starts_with(b"\x89MCAP0\r\n"), "an MCAP file");
    let files = get_json(&server.url(&format!("/runs/{id}/files")));
    let paths: Vec<&str> = files["files"].as_array().unwrap().iter().map(|f| f["path"].as_str().unwrap()).collect();
    for f in ["scenario.toml", "summary.json", "telemetry.mcap", "report.html", "job.json"] {
        assert!(paths.contains(&f), "{f} in {paths:?}");
    }
    let (status, toml) = get(&server.url(&format!("/runs/{id}/files/scenario.toml")));
    assert_eq!((status, toml), (200, head_on()));
    let (status, _) = get(&server.url(&format!("/runs/{id}/files/../job.json")));
    assert!(status == 400 || status == 404, "no way out of the job folder: {status}");
    assert_eq!(get(&server.url("/runs/999999")).0, 404);

    // The same scenario from the command line: the same telemetry, bit for bit.
    let cli_out = dir.path().join("cli");
    let cli = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", "scenarios/head-on.toml", "--fidelity", "measurement", "--json", "--out"])
        .arg(&cli_out)
        .env_remove("SAA_SIM_NO_VISION")
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(cli.status.success(), "{}", String::from_utf8_lossy(&cli.stderr));
    let cli_summary: serde_json::Value = serde_json::from_slice(&cli.stdout).unwrap();
    assert_eq!(cli_summary["telemetry_sha256"], summary["telemetry_sha256"], "the server runs what `run` runs");

    // A suite from its text, with paths under the server's root.
    let suite = "[suite]\nname = \"two-seeds\"\nscenarios = [\"scenarios/head-on.toml\"]\nseeds = [1, 2]\nfidelity = \"measurement\"\n";
    let (status, body, _) = post(&server.url("/suites"), "application/toml", suite);
    assert_eq!(status, 201, "{body}");
    let sid = serde_json::from_str::<serde_json::Value>(&body).unwrap()["id"].as_str().unwrap().to_owned();
    let stream = events(&server, &sid, |_| false);
    assert_eq!(stream.iter().filter(|e| e.event == "run").count(), 2);
    let suite_json = get_json(&server.url(&format!("/runs/{sid}/summary")));
    assert_eq!(suite_json["total_runs"], 2);
    assert_eq!(get_json(&server.url(&format!("/runs/{sid}")))["progress"]["done"], 2);
    let (status, body, _) = post(&server.url("/suites?count=0"), "application/toml", suite);
    assert_eq!(status, 400, "{body}");
    let (status, body, _) = post(&server.url("/suites?saa=gpu"), "application/toml", suite);
    assert!(status == 400 && body.contains("saa:"), "{status} {body}");
    // `saa` reaches every run: an external computer needs rendered frames,
    // so this measurement-fidelity suite's runs fail saying so.
    let (status, body, _) = post(&server.url("/suites?saa=external:127.0.0.1:9"), "application/toml", suite);
    assert_eq!(status, 201, "{body}");
    let xid = serde_json::from_str::<serde_json::Value>(&body).unwrap()["id"].as_str().unwrap().to_owned();
    let stream = events(&server, &xid, |_| false);
    assert_eq!(stream.last().unwrap().data["state"], "failed");
    let (_, records) = get(&server.url(&format!("/runs/{xid}/telemetry")));
    assert!(records.contains("external:127.0.0.1:9") && records.contains("rendered frames"), "{records}");
    let (status, body, _) = post(&server.url("/suites"), "application/json", r#"{"path": "../etc"}"#);
    assert_eq!(status, 400, "{body}");
    let (status, body, _) = post(&server.url("/suites"), "application/toml", "[suite]\nscenarios = []\n");
    assert_eq!(status, 400, "{body}");
    assert!(body.contains("suite.toml:"), "{body}");

    // The description and the metrics, by independent readers.
    let (status, spec) = get(&server.url("/openapi.json"));
    assert_eq!(status, 200);
    if let Some(py) = python() {
        let path = dir.path().join("openapi.json");
        std::fs::write(&path, spec).unwrap();
        let ok = Command::new(py)
            .args([
                "-c",
                "import sys, json; from openapi_spec_validator import validate; validate(json.load(open(sys.argv[1])))",
            ])
            .arg(&path)
            .status()
            .unwrap();
        assert!(ok.success(), "openapi-spec-validator rejects /openapi.json");
    }
    let (status, text) = get(&server.url("/metrics"));
    assert_eq!(status, 200);
    if let Some(m) = parse_metrics(&text) {
        assert_eq!(m["saa_sim_jobs_submitted_total{kind=run}"], 1.0);
        assert_eq!(
            m["saa_sim_jobs_submitted_total{kind=suite}"], 2.0,
            "the two-seed suite and its external-computer twin"
        );
        assert_eq!(m["saa_sim_jobs_finished_total{state=failed}"], 1.0);
        assert_eq!(m["saa_sim_jobs_finished_total{state=passed}"], 2.0);
        assert!(m["saa_sim_http_responses_total{code=401}"].as_f64().unwrap() >= 3.0);
        assert_eq!(m["saa_sim_simulated_seconds_total{}"], 60.0);
    }
    assert!(server.terminate().success());
}

#[test]
fn sigterm_cancels_the_running_job_and_keeps_finished_ones() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let server = Server::start(&data, &["--workers", "1", "--queue", "1"]);
    let finished = submit(&server, "?fidelity=measurement", &head_on());
    wait_state(&server, &finished, "passed");
    // Paced to the wall clock: still running when the signal comes.
    let running = submit(&server, "?fidelity=measurement&realtime=true", &head_on());
    // The worker takes it before the next one queues (on a loaded machine it
    // may not have yet, and then the queue of one is full too soon).
    wait_state(&server, &running, "running");
    let queued = submit(&server, "?fidelity=measurement", &head_on());
    // Back-pressure: one job may wait, the next is turned away.
    let (status, body, retry) = post(&server.url("/runs"), "application/toml", &head_on());
    assert_eq!(status, 503, "{body}");
    assert!(retry.is_some(), "503 says when to retry");
    // Watch the running job until telemetry flows.
    let seen = events(&server, &running, |e| e.event == "telemetry");
    assert_eq!(seen.last().map(|e| e.event.as_str()), Some("telemetry"));
    assert_eq!(get_json(&server.url(&format!("/runs/{running}")))["state"], "running");

    let status = server.terminate();
    assert!(status.success(), "graceful exit: {status}");

    let r = job_json(&data, &running);
    assert_eq!(r["state"], "cancelled", "{r}");
    assert!(r["message"].as_str().unwrap().contains("shut down"), "{r}");
    let jobs = data.join("jobs");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(jobs.join(&running).join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["interrupted"], true);
    assert!(s["simulated_s"].as_f64().unwrap() < 60.0);
    let log = sim_server::telemetry::read_log(&jobs.join(&running).join("telemetry.mcap")).expect("a whole MCAP file");
    assert!(!log.messages.is_empty());

    let q = job_json(&data, &queued);
    assert_eq!(q["state"], "cancelled", "{q}");
    assert!(!jobs.join(&queued).join("summary.json").exists(), "it never ran");

    let f = job_json(&data, &finished);
    assert_eq!(f["state"], "passed");
    sim_server::telemetry::read_log(&jobs.join(&finished).join("telemetry.mcap")).expect("the finished run's log");
    assert!(jobs.join(&finished).join("report.html").is_file());

    // A new server on the same folder lists what the first one did.
    let again = Server::start(&data, &["--workers", "1"]);
    let list = get_json(&again.url("/runs"));
    let states: Vec<(String, String)> = list["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| (j["id"].as_str().unwrap().to_owned(), j["state"].as_str().unwrap().to_owned()))
        .collect();
    assert_eq!(states, vec![(finished, "passed".into()), (running, "cancelled".into()), (queued, "cancelled".into())]);
    let next = submit(&again, "?fidelity=measurement&no_vision=true", &head_on());
    assert_eq!(next, "000004", "ids go on");
    drop(again);
}

/// docker/compose.yaml's topology without the containers: the server and
/// `saa-fc-emu` as two processes, every run's flight controller over UDP,
/// one emulator serving one session after another.
#[test]
fn server_runs_against_an_emulator_process_over_udp() {
    struct Emulator(Child);
    impl Drop for Emulator {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut emu = Emulator(
        Command::new(env!("CARGO_BIN_EXE_saa-fc-emu"))
            .args(["--udp", "127.0.0.1:0", "--sessions", "0"])
            .stdout(Stdio::piped())
            .spawn()
            .expect("saa-fc-emu starts"),
    );
    let mut out = BufReader::new(emu.0.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    // It announces its address again for every session: keep reading.
    std::thread::spawn(move || std::io::copy(&mut out, &mut std::io::sink()));
    let addr = line.trim().strip_prefix("udp ").unwrap_or_else(|| panic!("emulator said {line:?}")).to_owned();
    let dir = tempfile::tempdir().unwrap();
    let fc = format!("udp:{addr}");
    let server = Server::start(&dir.path().join("data"), &["--workers", "1", "--fc", &fc]);
    let ids: Vec<String> =
        (1..=2).map(|seed| submit(&server, &format!("?fidelity=measurement&seed={seed}"), &head_on())).collect();
    for id in &ids {
        let info = wait_state(&server, id, "passed");
        assert_eq!(info["simulated_s"], 60.0);
        let summary = get_json(&server.url(&format!("/runs/{id}/summary")));
        assert_eq!(summary["flight_controller"], fc.as_str());
        assert_eq!(summary["link"]["timeouts"].as_u64().unwrap_or(0), 0, "{}", summary["link"]);
    }
    assert!(server.terminate().success());
    drop(emu);
}

/// The server's resident memory, kB (Linux).
fn rss_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).expect("VmRSS");
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn a_hundred_rendered_jobs_leave_the_servers_memory_flat() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    // One malloc arena: with one per thread (each job starts new render and
    // vision threads) glibc's RSS swings by tens of MB from job to job,
    // which would drown the per-job trend this test is about.
    let server = Server::start_with_env(&data, &["--workers", "1", "--queue", "8"], &[("MALLOC_ARENA_MAX", "1")]);
    // Short runs with the camera stage on: one 752×480 camera, 0.5 s (six
    // captures each), so every job builds and tears down a renderer, the
    // stage's threads and the vision's topics.
    let scenario = head_on().replace("duration_s = 60.0", "duration_s = 0.5") + "\n[camera]\npreset = \"cam752\"\n";
    let mut samples = Vec::new();
    for k in 1..=100 {
        let id = submit(&server, "", &scenario);
        wait_state(&server, &id, "passed");
        if k == 1 {
            let summary = get_json(&server.url(&format!("/runs/{id}/summary")));
            assert_eq!(summary["saa_pipeline"]["captures"], 6, "{}", summary["saa_pipeline"]);
        }
        // From job 20 on (caches warm), every tenth job.
        if k >= 20 && k % 10 == 0 {
            samples.push((k as f64, rss_kb(server.child.id()) as f64));
        }
    }
    let slope_kb = growth_without_one_step(&samples);
    eprintln!("server RSS (job, kB): {samples:?}; trend {slope_kb:.1} kB per job");
    // A renderer or a frame kept per job is ≥ 350 kB a job, a finished job's
    // event channel was ~73 kB (measured); what stays now is 12–19 kB a job.
    assert!(slope_kb < 40.0, "RSS grows {slope_kb:.1} kB per job: {samples:?}");
}

/// kB per job between the samples, leaving out the largest single step: the
/// allocator grows its heap now and then by a few MB at once (seen once in
/// nine samples: +3.2 MB between two of them, 120 kB between all others),
/// which a leak does not look like; a leak grows every interval.
fn growth_without_one_step(points: &[(f64, f64)]) -> f64 {
    let mut steps: Vec<(f64, f64)> = points.windows(2).map(|w| (w[1].0 - w[0].0, w[1].1 - w[0].1)).collect();
    if steps.len() > 2 {
        let largest = (0..steps.len()).max_by(|&a, &b| steps[a].1.total_cmp(&steps[b].1)).unwrap_or(0);
        steps.remove(largest);
    }
    let (jobs, kb) = steps.iter().fold((0.0, 0.0), |(j, k), s| (j + s.0, k + s.1));
    kb / jobs.max(1.0)
}

#[test]
fn a_run_job_has_a_foxglove_live_view_while_it_runs() {
    let Some(py) = python() else { return };
    let data = tempfile::tempdir().unwrap();
    let server = Server::start(data.path(), &["--foxglove", "127.0.0.1", "--no-vision"]);
    let scenario = head_on().replace("duration_s = 60.0", "duration_s = 12.0");
    let id = submit(&server, "?realtime=true", &scenario);
    let t0 = Instant::now();
    let url = loop {
        let j = get_json(&server.url(&format!("/runs/{id}")));
        if let Some(u) = j["foxglove_url"].as_str() {
            assert_eq!(j["state"], "running", "{j}");
            break u.to_owned();
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no live view: {j}");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(url.starts_with("ws://127.0.0.1:"), "{url}");
    let received = data.path().join("live.json");
    common::foxglove_check(&py, &["live", &url, received.to_str().unwrap(), "30"]);
    let j = wait_state(&server, &id, "passed");
    assert!(j.get("foxglove_url").is_none(), "the view outlived its run: {j}");
    let mcap = data.path().join("jobs").join(&id).join("telemetry.mcap");
    common::assert_live_matches_file(&received, &mcap, true);
}
