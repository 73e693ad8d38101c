//! Frame transport to an external SAA computer (issue 24): the round trip of
//! one capture — frames out, an empty answer back — for the 5-camera Orca
//! rig (5 × 752×480) and one 1920×1080 camera, over TCP (loopback), a Unix
//! socket and shared memory, against the same exchange without frames (the
//! added latency per capture is the difference). The computer side is the
//! `saa-client` crate on another thread; the simulator side is
//! `ExternalVision`, as in a run. Medians over `REPEATS` captures.
//!
//! With PYTHON, the same against the Python client (`bench/saa_echo_computer.py`).
//!
//! usage: transport-bench [REPEATS] [PYTHON]   (scripts/bench-saa-transport)

use saa_client::{FrameTransport, Listener, Message};
use saa_computer::external::{Endpoint, ExternalVision, RunInfo};
use saa_computer::{CameraModel, CaptureInput, FrameProcessor, OwnSnapshot, VisionComputer};
use std::time::{Duration, Instant};
use vision::{GrayImage, PinholeCamera, PipelineConfig};

struct Case {
    name: &'static str,
    cameras: usize,
    width: u32,
    height: u32,
    /// The capture rate it has to sustain, Hz.
    rate_hz: f64,
}

const CASES: [Case; 2] = [
    Case { name: "rig 5×752×480", cameras: 5, width: 752, height: 480, rate_hz: 10.0 },
    Case { name: "1920×1080", cameras: 1, width: 1920, height: 1080, rate_hz: 30.0 },
];

fn models(case: &Case) -> Vec<CameraModel> {
    (0..case.cameras)
        .map(|k| CameraModel {
            name: format!("cam{k}"),
            pinhole: PinholeCamera::from_hfov(case.width, case.height, 60f64.to_radians()),
            body_from_cam: nalgebra::Matrix3::identity(),
            colour: false,
        })
        .collect()
}

/// The computer: answers every capture at once with no detections.
fn computer(listener: Listener, transport: FrameTransport) {
    let options = saa_client::Options { transport, ..saa_client::Options::default() };
    let mut session = listener.accept_with("bench", &options).expect("handshake");
    while let Ok(Message::Capture(c)) = session.receive() {
        std::hint::black_box(c.frames.iter().map(|f| f.pixels.len()).sum::<usize>());
        session.answer(c.seq, &[]).expect("answer");
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The Python computer (`bench/saa_echo_computer.py` with `python`) listening on `listen`.
fn python_computer(python: &str, listen: &str, frames: &str) -> (std::process::Child, String) {
    use std::io::BufRead;
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../bench/saa_echo_computer.py");
    let mut child = std::process::Command::new(python)
        .args([script, "--listen", listen, "--frames", frames])
        .env("PYTHONPATH", concat!(env!("CARGO_MANIFEST_DIR"), "/../clients/python"))
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("python starts");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().expect("stdout")).read_line(&mut line).expect("its address");
    let addr = line.trim().strip_prefix("listening on ").expect("listening on ADDR").to_owned();
    (child, addr)
}

/// The computer at the other end: a thread with the Rust client, or a Python process.
enum Peer {
    Rust(std::thread::JoinHandle<()>),
    Python(std::process::Child),
}

/// ms per capture with frames and without, over one connection.
fn measure(case: &Case, transport: &str, python: Option<&str>, repeats: usize) -> (Vec<f64>, Vec<f64>) {
    let dir = std::env::temp_dir().join(format!("saa-transport-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch");
    let (listen, frames) = match transport {
        "tcp" => ("127.0.0.1:0".to_owned(), FrameTransport::Inline),
        "unix" => (format!("unix:{}", dir.join("b.sock").display()), FrameTransport::Inline),
        _ => (format!("unix:{}", dir.join("b.sock").display()), FrameTransport::Shm),
    };
    let (peer, addr) = match python {
        Some(py) => {
            let mode = if frames == FrameTransport::Shm { "shm" } else { "inline" };
            let (child, addr) = python_computer(py, &listen, mode);
            (Peer::Python(child), addr)
        }
        None => {
            let listener = Listener::bind(&listen).expect("bind");
            let addr = listener.address().expect("address");
            (Peer::Rust(std::thread::spawn(move || computer(listener, frames))), addr)
        }
    };
    let endpoint = match addr.strip_prefix("unix:") {
        Some(path) => Endpoint::Unix(path.into()),
        None => Endpoint::Tcp(addr),
    };
    let cams = models(case);
    let trackers = VisionComputer::new(&cams, &PipelineConfig::default(), None, 1);
    let run = RunInfo { scenario: "bench".into(), seed: 0, latency_s: 0.0, realtime: false };
    let mut ext =
        ExternalVision::connect(&endpoint, cams.clone(), trackers, &run, Duration::from_secs(10)).expect("connect");
    let input = CaptureInput { own: OwnSnapshot { ned_from_body: None, height_agl_m: None }, ..Default::default() };
    let frame = |k: usize| {
        let mut img = GrayImage::new(case.width as usize, case.height as usize);
        img.data.iter_mut().enumerate().for_each(|(i, p)| *p = ((i + k) % 251) as u8);
        img
    };
    let images: Vec<Option<GrayImage>> = (0..case.cameras).map(|k| Some(frame(k))).collect();
    let (mut full, mut empty) = (Vec::new(), Vec::new());
    for i in 0..repeats * 2 {
        let with_frames = i % 2 == 0;
        // The loop hands the computer its frames: the copy made here is not the transport's.
        let imgs = if with_frames { images.clone() } else { vec![None; case.cameras] };
        #[allow(clippy::disallowed_methods)] // a benchmark: wall time is what it measures
        let t0 = Instant::now();
        ext.process(i as f64 * 0.1, imgs, &input).expect("answered");
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        if with_frames { full.push(ms) } else { empty.push(ms) }
    }
    ext.close();
    drop(ext);
    match peer {
        Peer::Rust(thread) => thread.join().expect("the computer thread"),
        Peer::Python(mut child) => {
            child.wait().expect("python exits");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    (full, empty)
}

const TRANSPORTS: [&str; 3] = ["tcp", "unix", "shm"];
/// Rounds over every case and transport, each a fresh connection, so that
/// a noisy spell of the machine spreads over all of them.
const ROUNDS: usize = 5;

fn main() {
    let repeats: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    let python = std::env::args().nth(2);
    let peers: Vec<Option<&str>> = std::iter::once(None).chain(python.as_deref().map(Some)).collect();
    let per_round = repeats.div_ceil(ROUNDS).max(1);
    let rows = CASES.len() * TRANSPORTS.len();
    let mut samples = vec![(Vec::new(), Vec::new()); rows * peers.len()];
    for _ in 0..ROUNDS {
        for (p, peer) in peers.iter().enumerate() {
            for (c, case) in CASES.iter().enumerate() {
                for (t, transport) in TRANSPORTS.iter().enumerate() {
                    let (full, empty) = measure(case, transport, *peer, per_round);
                    let s = &mut samples[p * rows + c * TRANSPORTS.len() + t];
                    s.0.extend(full);
                    s.1.extend(empty);
                }
            }
        }
    }
    println!(
        "one capture's round trip to an external SAA computer (frames out, an empty answer back), median of {} in {ROUNDS} rounds",
        per_round * ROUNDS
    );
    for (p, peer) in peers.iter().enumerate() {
        let who = if peer.is_some() { "the Python client (NumPy arrays)" } else { "the Rust client" };
        println!("\ncomputer: {who}");
        table(&samples[p * rows..(p + 1) * rows]);
    }
}

fn table(samples: &[(Vec<f64>, Vec<f64>)]) {
    println!("{:<15}{:>6}{:>10}{:>10}{:>10}{:>10}{:>11}", "frames", "via", "MB", "ms", "added ms", "MB/s", "× needed");
    for (c, case) in CASES.iter().enumerate() {
        let mb = case.cameras as f64 * f64::from(case.width) * f64::from(case.height) / 1e6;
        for (t, transport) in TRANSPORTS.iter().enumerate() {
            let (full, empty) = samples[c * TRANSPORTS.len() + t].clone();
            let (full, empty) = (median(full), median(empty));
            let rate = 1e3 / full;
            println!(
                "{:<15}{:>6}{:>10.2}{:>10.3}{:>10.3}{:>10.0}{:>10.1}×",
                case.name,
                transport,
                mb,
                full,
                full - empty,
                mb * rate,
                rate / case.rate_hz
            );
        }
        println!("  (needed: {} Hz, {:.0} MB/s)", case.rate_hz, mb * case.rate_hz);
    }
}
