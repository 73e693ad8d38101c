//! `saa-sim`: the command line of the saa-hil simulation server.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use signal_hook::consts::{SIGINT, SIGTERM};
use sim_server::frames::{FrameRequest, FrameSchedule, FrameSink};
use sim_server::scenario::FramesTo;
use sim_server::{RunOptions, Scenario};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

#[derive(Parser, Debug)]
#[command(
    name = "saa-sim",
    version,
    about = "Hardware-in-the-loop simulation for visual sense-and-avoid on small fixed-wing UAVs"
)]
struct Cli {
    /// Log filter (tracing's env-filter syntax), e.g. `debug` or `jsbsim=debug`; also RUST_LOG.
    #[arg(long, global = true)]
    log: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one closed-loop encounter (faster than real time unless --realtime).
    Run {
        /// The scenario file (TOML); see docs/scenario-format.md.
        scenario: PathBuf,
        /// Output folder for summary.json and telemetry.mcap [default: out/<scenario name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Overrides the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Flight controller: WHERE[,PROTOCOL]. WHERE: `loopback` (the emulator in
        /// process), `serial:PATH[@BAUD]`, `udp:HOST:PORT`, `slcan:PATH[@BAUD]`,
        /// `can:IFACE`, `canfd:IFACE` (SocketCAN), `tcp-listen:HOST:PORT`, or
        /// `px4-sitl:DIR` (starts PX4 SITL from its build folder). PROTOCOL:
        /// `native` (the default; docs/hil-protocol.md), `mavlink` (serial, udp,
        /// tcp-listen) or `dronecan` (slcan, can).
        #[arg(long)]
        fc: Option<String>,
        /// Pace the simulation to the wall clock.
        #[arg(long)]
        realtime: bool,
        /// Watch the run in Foxglove as it happens: a Foxglove WebSocket
        /// server on HOST:PORT [default: 127.0.0.1:8765; port 0: a free one,
        /// printed] carrying everything the telemetry gets. Implies --realtime.
        #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
        live: Option<String>,
        /// Exit 0 even when a pass criterion of the scenario fails (without
        /// it a failed verdict exits 3).
        #[arg(long)]
        allow_fail: bool,
        /// Accepted for old scripts: failing criteria exit 3 without it now.
        #[arg(long, hide = true)]
        strict: bool,
        /// Print summary.json instead of the human summary.
        #[arg(long)]
        json: bool,
        /// Render camera frames at this rate (simulation time), overriding `[render] frames_hz`.
        #[arg(long)]
        frames_hz: Option<f64>,
        /// Where those frames go: `png` (OUT/frames/<camera>/NNNNNN.png + truth.jsonl) or
        /// `mcap` (into telemetry.mcap) [default: the scenario's `[render] frames_to`].
        #[arg(long)]
        frames_to: Option<String>,
        /// Do not run the vision pipeline (nor render the frames it needs);
        /// also SAA_SIM_NO_VISION=true.
        #[arg(long, env = "SAA_SIM_NO_VISION")]
        no_vision: bool,
        /// `on` or `off`: fly avoidance manoeuvres or only estimate and assess,
        /// overriding `[avoidance] enabled`.
        #[arg(long)]
        avoidance: Option<String>,
        /// `rendered` (frames → vision) or `measurement` (detections synthesised
        /// from the true geometry, no rendering), overriding `[vision] fidelity`.
        #[arg(long)]
        fidelity: Option<sim_server::vision::Fidelity>,
        /// Threads the vision may use for a frame's cameras [default: the
        /// machine's cores]. The telemetry does not depend on it.
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
        vision_threads: Option<u16>,
        /// The SAA computer's processing latency in seconds, overriding
        /// `[vision] latency_s` [default: one vision frame period].
        #[arg(long)]
        latency_s: Option<f64>,
        /// Which SAA computer flies: `builtin` (the thesis chain) or
        /// `external:HOST:PORT` / `external:unix:PATH` (your own, over
        /// docs/saa-protocol.md), overriding `[saa] computer`.
        #[arg(long)]
        saa: Option<String>,
    },
    /// The long-running server: an HTTP API to submit scenarios and suites,
    /// follow runs live (server-sent events), cancel them and fetch their
    /// files; Prometheus metrics; a graceful stop on SIGTERM. See docs/server.md.
    Serve {
        /// Address to listen on (port 0: any free port, printed at start).
        #[arg(long, default_value = "127.0.0.1:8080")]
        listen: std::net::SocketAddr,
        /// Folder for the jobs' files (DATA/jobs/<id>/).
        #[arg(long, default_value = "out/serve")]
        data: PathBuf,
        /// Where suite paths submitted over HTTP start (they may not leave it).
        #[arg(long, default_value = ".")]
        root: PathBuf,
        /// The access token (at least 16 characters); also SAA_SIM_TOKEN.
        /// Without one a random token is made and written to DATA/token.
        #[arg(long, env = "SAA_SIM_TOKEN", hide_env_values = true)]
        token: Option<String>,
        /// Read the token from this file instead.
        #[arg(long, conflicts_with = "token")]
        token_file: Option<PathBuf>,
        /// Jobs run at once [default: the cores].
        #[arg(long)]
        workers: Option<usize>,
        /// Jobs that may wait; one more gets 503 with Retry-After.
        #[arg(long, default_value_t = 16)]
        queue: usize,
        /// Parallel runs inside one suite job.
        #[arg(long, default_value_t = 1)]
        suite_jobs: usize,
        /// Skip the vision pipeline in every run; also SAA_SIM_NO_VISION=true.
        #[arg(long, env = "SAA_SIM_NO_VISION")]
        no_vision: bool,
        /// The flight controller of every run whose request names none
        /// (as `saa-sim run --fc`), e.g. `udp:fc-emu:14600` for an emulator container.
        #[arg(long)]
        fc: Option<String>,
        /// Give each run job a Foxglove live view (as `run --live`) on HOST
        /// and a free port; `GET /runs/{id}` says its `foxglove_url` while it
        /// runs. It has no token: bind it where only trusted clients reach.
        #[arg(long, value_name = "HOST")]
        foxglove: Option<String>,
    },
    /// The vision chain on image files.
    Vision {
        #[command(subcommand)]
        command: VisionCommand,
    },
    /// Render every camera of the scenario's rig at one instant of the closed loop
    /// (flown as `run` flies it, vision and avoidance included, up to T):
    /// FILE.png and FILE.json (ground truth), or FILE-<camera>.png/json for a rig.
    Render {
        scenario: PathBuf,
        /// Simulation time of the frame, s (the loop runs up to it).
        #[arg(long, default_value_t = 0.0)]
        time: f64,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
        /// Overrides the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Fly the loop to T without the vision chain (much faster; but then
        /// nothing is detected or avoided, so once `run` would have avoided,
        /// the camera is not where `run` has it). Also SAA_SIM_NO_VISION=true.
        #[arg(long, env = "SAA_SIM_NO_VISION")]
        no_vision: bool,
    },
    /// Reproduce an experiment of the thesis.
    Experiment {
        #[command(subcommand)]
        command: ExperimentCommand,
    },
    /// Many runs: a folder of scenarios, a suite file (scenarios × sweeps ×
    /// seeds × equipage) or a generated Monte Carlo encounter set; in
    /// parallel, optionally one shard of N. Writes OUT/suite.json (totals and
    /// campaign metrics), OUT/runs.jsonl, OUT/runs/<id>/ (summary, scenario,
    /// telemetry of failed runs). Exit status 3 when any pass criterion fails.
    Suite {
        /// A folder of scenario files, a suite file, or one scenario file.
        path: PathBuf,
        /// Runs at once [default: the cores].
        #[arg(long)]
        jobs: Option<usize>,
        /// Run only shard I of N (runs with index ≡ I−1 mod N), e.g. 2/4.
        #[arg(long)]
        shard: Option<String>,
        /// Also write a JUnit XML report here.
        #[arg(long)]
        junit: Option<PathBuf>,
        /// Output folder [default: out/suite-<name>, with -shard-I-of-N].
        #[arg(long)]
        out: Option<PathBuf>,
        /// `rendered` or `measurement` for every run, overriding the suite and scenarios.
        #[arg(long)]
        fidelity: Option<sim_server::vision::Fidelity>,
        /// `on`, `off` or `both` (every run twice: the risk ratio), overriding the suite.
        #[arg(long)]
        avoidance: Option<String>,
        /// Overrides the encounter set's size.
        #[arg(long)]
        count: Option<usize>,
        /// Keep every run's telemetry.mcap (default: failed runs only).
        #[arg(long)]
        keep_telemetry: bool,
        /// Print suite.json instead of the human summary.
        #[arg(long)]
        json: bool,
        /// Print the run ids (after --filter and --shard) and run nothing.
        #[arg(long)]
        list: bool,
        /// Only the runs whose id matches this glob (`*` any characters), e.g. `*head-on*`.
        #[arg(long)]
        filter: Option<String>,
        /// Start no run after the first failure (the running ones finish); exit 3.
        #[arg(long)]
        fail_fast: bool,
        /// Which SAA computer flies every run (`builtin`, `external:HOST:PORT`,
        /// `external:unix:PATH`), overriding the scenarios' `[saa] computer`;
        /// an external one gets a connection per run, `--jobs` at a time.
        #[arg(long)]
        saa: Option<String>,
    },
    /// Merge shard folders of one suite into one report (same totals as an unsharded run).
    Merge {
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        junit: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Write a Monte Carlo encounter set's scenario files (see docs/suites.md).
    Encounters {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 100)]
        count: usize,
        #[arg(long)]
        out: PathBuf,
    },
    /// Fit the measurement-fidelity model to rendered runs: merges the
    /// `vision.calibration` of their summary.json files and prints the
    /// `[vision.measurement]` table with the detection rates it reproduces.
    Calibrate {
        #[arg(required = true)]
        summaries: Vec<PathBuf>,
        /// Also write the fit (model, per-bin rates) as JSON here.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Parse and validate scenario and suite files (or folders of them) without
    /// running them; the aircraft model must be there.
    Check {
        /// Scenario files, suite files, or folders of them (their *.toml).
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
    },
    /// Replay a run's telemetry open-loop through JSBSim and compare the trajectory.
    Replay {
        /// A telemetry.mcap written by `saa-sim run`.
        telemetry: PathBuf,
    },
    /// Rewrite the telemetry of a run killed hard (it ends inside a chunk and
    /// lacks its index) into a complete, indexed MCAP: every whole chunk, at
    /// most the last second of simulation time lost; and rebuild what its
    /// summary can still say (separations, NMAC, well clear) as
    /// summary.recovered.json beside it.
    Recover {
        /// The damaged telemetry.mcap.
        telemetry: PathBuf,
        /// The file to write [default: TELEMETRY with `.recovered.mcap`].
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Serve the built-in vision (detection, segmentation, tracking) as an
    /// external SAA computer (docs/saa-protocol.md) for runs flown with
    /// `--saa external:ADDR`: on another machine, or to check the protocol
    /// (the telemetry is the built-in run's). Prints `listening on ADDR`.
    SaaComputer {
        /// The scenario whose `[vision]` settings the detector and trackers use.
        scenario: PathBuf,
        /// `HOST:PORT` (port 0: any free one) or `unix:PATH`.
        #[arg(long, default_value = "127.0.0.1:5760")]
        listen: String,
        /// Runs to serve, one after another (0: until stopped).
        #[arg(long, default_value_t = 0)]
        sessions: u64,
        /// Threads for a capture's cameras [default: the machine's cores].
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
        vision_threads: Option<u16>,
        /// Ask for the frames through the simulator's shared memory (same
        /// machine only) instead of in the capture messages.
        #[arg(long)]
        shm: bool,
    },
    /// Print the folder holding the JSBSim data (stock aircraft, engines, systems, ours).
    DataDir,
}

#[derive(Subcommand, Debug)]
enum ExperimentCommand {
    /// Chapter 5: the camera rotation between frames by the homography,
    /// eight-point, five-point and MLESAC against the truth, on paths flown by
    /// the closed loop, for the cameras of Table 1, sample times 20–200 ms and
    /// four feature precisions. Prints the tables; with --out also writes
    /// rotation_errors.json, homography_correction.json and SVG figures.
    Rotation {
        /// Folder for rotation_errors.json, homography_correction.json, the figures and the flown paths.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Two cameras, four sample times, a pair every second (a first look, ~1/20 of the work).
        #[arg(long)]
        quick: bool,
        /// Seeds the point field, the pixel noise and the robust loops.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Worker threads [default: the cores].
        #[arg(long)]
        jobs: Option<usize>,
        /// Spacing of the frame pairs' start times along the path, s [default: 0.2, quick: 1].
        #[arg(long)]
        pair_step_s: Option<f64>,
    },
    /// Chapter 7.3–7.4: the GPS/IMU/camera attitude EKF in its three modes
    /// (GPS only, camera only, both) on the sinusoidal path, flown in the
    /// closed loop with the 752×480 camera rendered; prints each mode's
    /// roll/pitch/yaw error (bias, RMS) and writes attitude_errors.json and
    /// the error figures into --out.
    Attitude {
        #[arg(long, default_value = "out/attitude")]
        out: PathBuf,
        /// Simulated seconds along the path.
        #[arg(long, default_value_t = 90.0)]
        duration_s: f64,
        /// Camera frames per second (the thesis: 50).
        #[arg(long, default_value_t = 25.0)]
        rate_hz: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Modes run in parallel.
        #[arg(long, default_value_t = 3)]
        jobs: usize,
    },
}

#[derive(Subcommand, Debug)]
enum VisionCommand {
    /// Detect and segment aircraft in images (PNG, JPEG): one JSON line per
    /// detection with its centroid, box, pixels, subtended angle, wingtips and α.
    /// α assumes a level camera. Without intrinsics: a 60° horizontal field of view.
    Detect {
        /// Horizontal field of view, degrees (square pixels, centred principal point).
        #[arg(long, conflicts_with_all = ["preset", "fx"])]
        hfov_deg: Option<f64>,
        /// A camera preset's intrinsics: orca, cam752, hd1080, fg2200.
        #[arg(long, conflicts_with = "fx")]
        preset: Option<String>,
        /// Focal lengths and principal point, px (OpenCV convention).
        #[arg(long, requires_all = ["fy", "cx", "cy"])]
        fx: Option<f64>,
        #[arg(long)]
        fy: Option<f64>,
        #[arg(long)]
        cx: Option<f64>,
        #[arg(long)]
        cy: Option<f64>,
        /// List every segmented object, not only the aircraft-like ones.
        #[arg(long, conflicts_with = "min_score")]
        all: bool,
        /// List detections scoring at least this, 0–1 (default: the detector's threshold, 0.5).
        #[arg(long)]
        min_score: Option<f64>,
        /// Segment at most this many objects per image, those that stand out
        /// most first, within the detector's ROI area budget (default 32; 0:
        /// every object the threshold finds, no budget).
        #[arg(long)]
        max_objects: Option<usize>,
        /// The speck channel's threshold, grey levels (default 3, raised to
        /// 5 × the image's noise σ; 0: off — only the first threshold's objects).
        #[arg(long)]
        speck_offset: Option<u8>,
        /// Images to process.
        #[arg(required = true)]
        images: Vec<PathBuf>,
    },
}

/// A random access token for a server started without one, kept in DATA/token (owner-only).
/// `HOST:PORT`, `[V6]:PORT` → (host, port).
fn host_port(text: &str) -> Result<(String, u16)> {
    let (host, port) = text.rsplit_once(':').context("expected HOST:PORT")?;
    let port = port.parse::<u16>().with_context(|| format!("port {port:?}"))?;
    let host = host.strip_prefix('[').and_then(|h| h.strip_suffix(']')).unwrap_or(host);
    anyhow::ensure!(!host.is_empty(), "expected HOST:PORT");
    Ok((host.to_owned(), port))
}

fn new_token(data: &std::path::Path) -> Result<String> {
    use rand::RngExt;
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut rng = rand::rng();
    let token: String = (0..32).map(|_| format!("{:x}", rng.random_range(0..16u8))).collect();
    std::fs::create_dir_all(data).with_context(|| data.display().to_string())?;
    let path = data.join("token");
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(&path)
        .with_context(|| path.display().to_string())?;
    writeln!(f, "{token}")?;
    eprintln!("saa-sim serve: no --token given; made one, in {}", path.display());
    Ok(token)
}

fn init_logging(filter: Option<&str>) {
    let filter = filter
        .map(tracing_subscriber::EnvFilter::new)
        .or_else(|| tracing_subscriber::EnvFilter::try_from_default_env().ok())
        .unwrap_or_else(|| tracing_subscriber::EnvFilter::new("warn"));
    // Colours only on a terminal: CI logs and files get plain text.
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(|| LogLine(Vec::new()))
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(true)
        .init();
}

/// One log line, printed to stderr when the logger is done with it, above
/// the progress bar (which it would otherwise break).
struct LogLine(Vec<u8>);

impl std::io::Write for LogLine {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Drop for LogLine {
    fn drop(&mut self) {
        let line = std::mem::take(&mut self.0);
        sim_server::progress::suspended(|| {
            let _ = std::io::Write::write_all(&mut std::io::stderr(), &line);
        });
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.log.as_deref());
    match real_main(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            ExitCode::from(1)
        }
    }
}

/// An error and its causes on one line, each cause once: our errors print
/// their source in their own message already (`path: os error`), so the
/// plain `{:#}` chain would say it twice.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text = format!("{text}: {c}");
        }
    }
    text
}

/// A file as it is, or a folder's `*.toml` files (sorted; not its subfolders).
fn check_files(path: &std::path::Path) -> Result<Vec<PathBuf>> {
    if !path.is_dir() {
        return Ok(vec![path.to_owned()]);
    }
    let files = sim_server::suite::toml_files_in(path)?;
    if files.is_empty() {
        anyhow::bail!("{}: a folder without *.toml files", path.display());
    }
    Ok(files)
}

/// One scenario (its aircraft among `models`) or one suite (and every run it makes).
fn check_file(path: &std::path::Path, models: &[String]) -> Result<String> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    if sim_server::suite::is_suite_text(&text) {
        let suite = sim_server::suite::Suite::load(path, &sim_server::suite::SuiteOptions::default())?;
        return Ok(format!("suite {}, {} runs", suite.name, suite.runs.len()));
    }
    let s = Scenario::parse(&text, path)?;
    if !models.contains(&s.own.model) {
        let m = format!("no aircraft model `{}` (the models: {})", s.own.model, models.join(", "));
        return Err(Scenario::error_at(&text, path, "own.model", m).into());
    }
    Ok(s.name)
}

/// Where a suite's results went: the summary, the report a user opens, JUnit.
fn print_suite_files(out_dir: &std::path::Path, junit: Option<&std::path::Path>) {
    println!("wrote        {}", out_dir.join("suite.json").display());
    println!("report       {}", out_dir.join("index.html").display());
    if let Some(j) = junit {
        println!("junit        {}", j.display());
    }
}

fn real_main(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Render { scenario, time, out, seed, no_vision } => {
            let text =
                std::fs::read_to_string(&scenario).with_context(|| format!("cannot read {}", scenario.display()))?;
            let mut parsed = Scenario::parse(&text, &scenario)?;
            if !(time.is_finite() && (0.0..=24.0 * 3600.0).contains(&time)) {
                anyhow::bail!("--time {time}: must be 0…86400 s");
            }
            parsed.duration_s = time;
            // The loop's own telemetry is not the product here: a scratch folder, removed after.
            let scratch = std::env::temp_dir().join(format!("saa-render-{}", std::process::id()));
            let opts = RunOptions {
                out_dir: scratch.clone(),
                seed,
                frames: Some(FrameRequest { schedule: FrameSchedule::At { t_s: time }, sink: FrameSink::Single(out) }),
                // The same loop as `run` (vision, decision, avoidance) unless told otherwise.
                no_vision,
                ..RunOptions::default()
            };
            let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            let result = runtime.block_on(sim_server::run(&scenario, &text, &parsed, &opts));
            std::fs::remove_dir_all(&scratch).ok();
            let summary = result?;
            if let Some(f) = &summary.frames {
                println!("adapter      {}", f.adapter);
                for w in &f.written_to {
                    println!("wrote        {w}");
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Vision {
            command:
                VisionCommand::Detect {
                    hfov_deg,
                    preset,
                    fx,
                    fy,
                    cx,
                    cy,
                    all,
                    min_score,
                    max_objects,
                    speck_offset,
                    images,
                },
        } => {
            use sim_server::detect::Intrinsics;
            let intrinsics = match (hfov_deg, preset, fx, fy, cx, cy) {
                (_, _, Some(fx), Some(fy), Some(cx), Some(cy)) => Intrinsics::Given { fx, fy, cx, cy },
                (_, Some(p), ..) => Intrinsics::Preset(p),
                (Some(h), ..) => Intrinsics::Hfov(h),
                _ => Intrinsics::Hfov(60.0),
            };
            let mut out = std::io::stdout().lock();
            let listing = match (all, min_score) {
                (true, _) => sim_server::detect::Listing::All,
                (false, s) => {
                    sim_server::detect::Listing::AtLeast(s.unwrap_or(vision::DetectorConfig::default().score.min_score))
                }
            };
            sim_server::detect::detect_files(&images, &intrinsics, listing, max_objects, speck_offset, &mut out)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Suite {
            path,
            jobs,
            shard,
            junit,
            out,
            fidelity,
            avoidance,
            count,
            keep_telemetry,
            json,
            list,
            filter,
            fail_fast,
            saa,
        } => {
            use sim_server::suite::{self, Suite, SuiteOptions};
            let shard = shard.as_deref().map(suite::parse_shard).transpose().map_err(anyhow::Error::msg)?;
            let avoidance = match avoidance.as_deref() {
                None => None,
                Some(a) => Some(
                    suite::parse_equipage(a)
                        .ok_or_else(|| anyhow::anyhow!("--avoidance {a}: must be on, off or both"))?,
                ),
            };
            if count == Some(0) {
                anyhow::bail!("--count 0: a suite needs at least one encounter");
            }
            if let Some(s) = &saa {
                s.parse::<sim_server::ComputerSpec>().map_err(|m| anyhow::anyhow!("--saa {m}"))?;
            }
            let stop = Arc::new(AtomicBool::new(false));
            for signal in [SIGINT, SIGTERM] {
                signal_hook::flag::register_conditional_shutdown(signal, 130, Arc::clone(&stop))?;
                signal_hook::flag::register(signal, Arc::clone(&stop))?;
            }
            let mut opts = SuiteOptions {
                jobs: jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
                shard,
                out_dir: PathBuf::new(),
                junit,
                fidelity,
                avoidance,
                count,
                keep_telemetry,
                progress: std::io::stderr().is_terminal() && !json,
                stop: Some(stop),
                fail_fast,
                saa,
                ..SuiteOptions::default()
            };
            let mut loaded = Suite::load(&path, &opts)?;
            if let Some(glob) = &filter {
                loaded.runs.retain(|r| suite::glob_match(glob, &r.id));
                if loaded.runs.is_empty() {
                    anyhow::bail!(
                        "--filter {glob}: no run id matches (saa-sim suite {} --list shows them)",
                        path.display()
                    );
                }
            }
            if list {
                for r in loaded.shard(opts.shard) {
                    println!("{}", r.id);
                }
                return Ok(ExitCode::SUCCESS);
            }
            opts.out_dir = out.unwrap_or_else(|| {
                let shard = shard.map_or(String::new(), |(i, n)| format!("-shard-{i}-of-{n}"));
                PathBuf::from("out").join(format!("suite-{}{shard}", loaded.name))
            });
            let outcome = suite::run(&loaded, &opts)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&outcome.report)?);
            } else {
                print!("{}", suite::human(&outcome.report, &outcome.records));
                print_suite_files(&opts.out_dir, opts.junit.as_deref());
            }
            let m = &outcome.report.metrics;
            if fail_fast && m.failed > 0 && !outcome.report.complete {
                eprintln!("stopped      after the first failure (--fail-fast): {} runs done", outcome.records.len());
            }
            Ok(if outcome.report.interrupted {
                ExitCode::from(130)
            } else if m.failed > 0 {
                ExitCode::from(3)
            } else {
                ExitCode::SUCCESS
            })
        }
        Command::Merge { shards, out, junit, json } => {
            let outcome = sim_server::suite::merge(&shards, &out, junit.as_deref())?;
            if json {
                println!("{}", serde_json::to_string_pretty(&outcome.report)?);
            } else {
                print!("{}", sim_server::suite::human(&outcome.report, &outcome.records));
                print_suite_files(&out, junit.as_deref());
            }
            if !outcome.report.complete {
                eprintln!(
                    "warning: the shards hold {} of the suite's {} runs",
                    outcome.records.len(),
                    outcome.report.total_runs
                );
            }
            Ok(if outcome.report.metrics.failed > 0 { ExitCode::from(3) } else { ExitCode::SUCCESS })
        }
        Command::Calibrate { summaries, out } => {
            let mut cal: Option<sim_server::vision::Calibration> = None;
            for p in &summaries {
                let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
                let v: serde_json::Value =
                    serde_json::from_str(&text).with_context(|| format!("{}: not JSON", p.display()))?;
                let Some(c) = v.pointer("/vision/calibration") else {
                    eprintln!("{}: no vision.calibration (not a rendered run with vision): skipped", p.display());
                    continue;
                };
                let c: sim_server::vision::Calibration = serde_json::from_value(c.clone())
                    .with_context(|| format!("{}: vision.calibration", p.display()))?;
                match &mut cal {
                    None => cal = Some(c),
                    Some(acc) => acc.merge(&c).map_err(|m| anyhow::anyhow!("{}: {m}", p.display()))?,
                }
            }
            let cal = cal.ok_or_else(|| anyhow::anyhow!("no summary had calibration data"))?;
            let fit = sim_server::measured::fit(&cal, &Default::default()).map_err(anyhow::Error::msg)?;
            println!(
                "# {} summaries, {} detections; paste into a scenario or keep as the default",
                summaries.len(),
                fit.detections
            );
            println!("[vision.measurement]");
            println!("detect_size_px_50 = {:.3}", fit.model.detect_size_px_50);
            println!("detect_log_sigma = {:.3}", fit.model.detect_log_sigma);
            println!("detect_max = {:.3}", fit.model.detect_max);
            println!("detect_correlation_s = {}", fit.model.detect_correlation_s);
            println!("centroid_sigma_px = {:.3}", fit.model.centroid_sigma_px);
            let rows: Vec<String> =
                fit.model.phi_ratio.iter().map(|r| format!("[{:.2}, {:.3}, {:.3}]", r[0], r[1], r[2])).collect();
            println!("phi_ratio = [{}]", rows.join(", "));
            // The intruder EKF expects the same size response.
            println!();
            println!("[estimator.intruder]");
            println!("subtended_response = [{}]", rows.join(", "));
            println!();
            println!("apparent size px   frames   rendered   model");
            for r in &fit.detection {
                let hi = r.size_px_max.map_or("…".into(), |h| format!("{h:.1}"));
                println!(
                    "{:>6.1} – {:<6}  {:>7}   {:>7.3}   {:>6.3}",
                    r.size_px_min, hi, r.frames, r.rendered_rate, r.model_rate
                );
            }
            if let Some(o) = out {
                std::fs::write(&o, serde_json::to_string_pretty(&fit)? + "\n")
                    .with_context(|| format!("cannot write {}", o.display()))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Encounters { seed, count, out } => {
            let set = sim_server::encounters::EncounterSet {
                seed,
                count,
                name: "mc".into(),
                distributions: Default::default(),
            };
            std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
            for i in 0..count {
                let e = set.sample(i);
                let p = out.join(format!("{}.toml", e.name));
                std::fs::write(&p, e.to_toml(seed)).with_context(|| format!("cannot write {}", p.display()))?;
            }
            println!("wrote        {count} encounters to {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Run {
            scenario,
            out,
            seed,
            fc,
            realtime,
            live,
            allow_fail,
            strict: _,
            json,
            frames_hz,
            frames_to,
            no_vision,
            avoidance,
            fidelity,
            vision_threads,
            latency_s,
            saa,
        } => {
            let text =
                std::fs::read_to_string(&scenario).with_context(|| format!("cannot read {}", scenario.display()))?;
            let mut parsed = Scenario::parse(&text, &scenario)?;
            if let Some(hz) = frames_hz {
                if !(hz.is_finite() && (0.0..=1000.0).contains(&hz)) {
                    anyhow::bail!("--frames-hz {hz}: must be 0…1000");
                }
                parsed.render.frames_hz = hz;
            }
            if let Some(to) = frames_to {
                parsed.render.frames_to = match to.as_str() {
                    "png" => FramesTo::Png,
                    "mcap" => FramesTo::Mcap,
                    other => anyhow::bail!("--frames-to {other}: must be png or mcap"),
                };
            }
            if let Some(a) = avoidance {
                parsed.avoidance.enabled = match a.as_str() {
                    "on" => true,
                    "off" => false,
                    other => anyhow::bail!("--avoidance {other}: must be on or off"),
                };
            }
            if let Some(f) = fidelity {
                parsed.vision.fidelity = f;
            }
            if let Some(l) = latency_s {
                if !(l.is_finite() && (0.0..=10.0).contains(&l)) {
                    anyhow::bail!("--latency-s {l}: must be 0…10 s");
                }
                parsed.vision.latency_s = Some(l);
            }
            let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&parsed.name));
            // Ctrl-C stops the run cleanly (telemetry closed, summary written); a
            // second Ctrl-C kills the process.
            let stop = Arc::new(AtomicBool::new(false));
            for signal in [SIGINT, SIGTERM] {
                signal_hook::flag::register_conditional_shutdown(signal, 130, Arc::clone(&stop))?;
                signal_hook::flag::register(signal, Arc::clone(&stop))?;
            }
            let view = match &live {
                Some(addr) => {
                    let (host, port) = host_port(addr).with_context(|| format!("--live {addr}"))?;
                    let server = sim_server::foxglove_live::LiveServer::start(&host, port)?;
                    eprintln!("live view    {} (Foxglove: Open connection → Foxglove WebSocket)", server.url());
                    Some(Arc::new(server))
                }
                None => None,
            };
            let opts = RunOptions {
                out_dir,
                seed,
                fc,
                realtime: realtime || view.is_some(),
                view,
                progress: std::io::stderr().is_terminal() && !json,
                jsbsim_root: None,
                stop: Some(stop),
                frames: None,
                no_vision,
                live: None,
                vision_threads: vision_threads.map(usize::from),
                saa,
            };
            // One thread: JSBSim's FDM never leaves the thread that made it.
            let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            let summary = runtime.block_on(sim_server::run(&scenario, &text, &parsed, &opts))?;
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                println!("{}", summary.human());
                println!("summary      {}", opts.out_dir.join("summary.json").display());
                let report = opts.out_dir.join("report.html");
                if report.is_file() {
                    println!("report       {}", report.display());
                }
            }
            if let Some(why) = &summary.aborted {
                eprintln!("error: the run was aborted: {why} (telemetry kept up to then)");
                return Ok(ExitCode::from(5));
            }
            Ok(if summary.interrupted {
                ExitCode::from(130)
            } else if !summary.pass.passed && !allow_fail {
                eprintln!("error: the verdict is FAIL: {} (--allow-fail exits 0)", summary.pass.failures.join("; "));
                ExitCode::from(3)
            } else {
                ExitCode::SUCCESS
            })
        }
        Command::Experiment { command: ExperimentCommand::Rotation { out, quick, seed, jobs, pair_step_s } } => {
            use sim_server::rotation_experiment::{ExperimentOptions, run_experiment};
            let mut opts = if quick { ExperimentOptions::quick(seed) } else { ExperimentOptions::full(seed) };
            if let Some(j) = jobs {
                opts.jobs = j.max(1);
            }
            if let Some(step) = pair_step_s {
                if !(step.is_finite() && (0.02..=10.0).contains(&step)) {
                    anyhow::bail!("--pair-step-s {step}: must be 0.02…10 s");
                }
                opts.pair_step_s = step;
            }
            opts.out_dir = out.clone();
            let report = run_experiment(&opts, std::io::stderr().is_terminal())?;
            println!("{}", report.human());
            if let Some(dir) = out {
                for p in report.write(&dir)? {
                    println!("wrote        {}", p.display());
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Experiment { command: ExperimentCommand::Attitude { out, duration_s, rate_hz, seed, jobs } } => {
            use sim_server::attitude_experiment::{AttitudeOptions, run_attitude_experiment};
            if !(duration_s.is_finite() && (15.0..=600.0).contains(&duration_s)) {
                anyhow::bail!("--duration-s {duration_s}: must be 15…600");
            }
            if !(rate_hz.is_finite() && (1.0..=100.0).contains(&rate_hz)) {
                anyhow::bail!("--rate-hz {rate_hz}: must be 1…100");
            }
            let opts =
                AttitudeOptions { duration_s, rate_hz, seed, jobs: jobs.max(1), ..AttitudeOptions::new(out.clone()) };
            let report = run_attitude_experiment(&opts)?;
            println!("{}", report.human());
            println!("wrote        {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { scenarios } => {
            let root = jsbsim::data::default_root()?;
            let models = jsbsim::data::aircraft_models(&root);
            let mut bad = 0;
            for path in &scenarios {
                for file in check_files(path)? {
                    match check_file(&file, &models) {
                        Ok(what) => println!("ok  {} ({what})", file.display()),
                        Err(e) => {
                            eprintln!("error: {}", error_text(&e));
                            bad += 1;
                        }
                    }
                }
            }
            Ok(if bad == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Command::Replay { telemetry } => {
            let log = sim_server::telemetry::read_log(&telemetry)?;
            let report = sim_server::replay::replay(&log, &jsbsim::data::default_root()?)?;
            println!("{}", serde_json::to_string_pretty(&report)?);
            Ok(if report.bit_exact { ExitCode::SUCCESS } else { ExitCode::from(4) })
        }
        Command::SaaComputer { scenario, listen, sessions, vision_threads, shm } => {
            let threads = vision_threads
                .map(usize::from)
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
            let frames = if shm { saa_client::FrameTransport::Shm } else { saa_client::FrameTransport::Inline };
            sim_server::builtin_computer::serve(&scenario, &listen, sessions, threads, frames)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Recover { telemetry, out } => {
            let out = out.unwrap_or_else(|| sim_server::recover::default_output(&telemetry));
            let r = sim_server::recover::recover(&telemetry, &out)?;
            println!("recovered    {} messages, {:.1} s of simulation time", r.messages, r.span_s());
            match &r.stopped {
                Some(why) => println!("input        ends inside a record ({why}): what followed is lost"),
                None if r.input_complete => println!("input        was complete"),
                None => println!("input        ended between records"),
            }
            println!("wrote        {}", r.path.display());
            // The run's figures that the telemetry still holds, beside the recovered file.
            let dir = r.path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
            match sim_server::recovered_summary::rebuild(&r.path)? {
                Some(summary) => {
                    let path = sim_server::recovered_summary::write(&summary, dir)?;
                    println!("summary      {} (verdict FAIL: the run did not finish)", path.display());
                }
                None => println!("summary      none: the file has no run metadata"),
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Serve {
            listen,
            data,
            root,
            token,
            token_file,
            workers,
            queue,
            suite_jobs,
            no_vision,
            fc,
            foxglove,
        } => {
            if let Some(spec) = &fc {
                hil_bridge::FcSpec::parse(spec).with_context(|| format!("--fc {spec}"))?;
            }
            let token = match (token, token_file) {
                (Some(t), _) => t,
                (None, Some(f)) => std::fs::read_to_string(&f)
                    .with_context(|| format!("--token-file {}", f.display()))?
                    .trim()
                    .to_owned(),
                (None, None) => new_token(&data)?,
            };
            let opts = sim_server::serve::ServeOptions {
                listen,
                data_dir: data,
                root,
                token,
                workers: workers.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
                queue,
                suite_jobs,
                no_vision,
                fc,
                foxglove_host: foxglove,
            };
            let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            runtime.block_on(async {
                let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
                    .context("SIGTERM handler")?;
                let stop = async move {
                    tokio::select! {
                        _ = term.recv() => eprintln!("SIGTERM: stopping"),
                        _ = tokio::signal::ctrl_c() => eprintln!("interrupt: stopping"),
                    }
                };
                sim_server::serve::serve(opts, stop, |addr| {
                    eprintln!("saa-sim serve: listening on http://{addr}");
                })
                .await
                .map_err(anyhow::Error::from)
            })?;
            eprintln!("saa-sim serve: stopped");
            Ok(ExitCode::SUCCESS)
        }
        Command::DataDir => {
            println!("{}", jsbsim::data::default_root()?.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}
