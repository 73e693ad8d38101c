//! `saa-fc-emu`: the flight-controller emulator as its own process, speaking
//! the HIL packet protocol over a pty, a serial device or UDP — exactly as a
//! board on the bench would. `saa-sim run --fc …` connects to it.
//!
//! ```text
//! saa-fc-emu --pty                 # prints "pty /dev/pts/N"; then: saa-sim run S --fc serial:/dev/pts/N
//! saa-fc-emu --pty --slcan         # the same, speaking SLCAN: saa-sim run S --fc slcan:/dev/pts/N
//! saa-fc-emu --udp 127.0.0.1:14600 # then: saa-sim run S --fc udp:127.0.0.1:14600
//! saa-fc-emu --serial /dev/ttyUSB0@921600
//! saa-fc-emu --can vcan0 [--fd]     # then: saa-sim run S --fc can:vcan0 (canfd:vcan0)
//! ```

use anyhow::{Context, Result, bail};
use clap::Parser;
use hil_bridge::emulator::{EmulatorConfig, serve};
use hil_bridge::framing::can::{CanMode, NODE_FLIGHT_CONTROLLER};
use hil_bridge::link::Link;
use std::io::Write;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "saa-fc-emu", version, about = "Flight-controller emulator for saa-sim's HIL packet protocol")]
struct Cli {
    /// Create a pseudo-terminal and serve on it; its device path is printed as `pty PATH`.
    #[arg(long, conflicts_with_all = ["serial", "udp"])]
    pty: bool,
    /// Serve on a serial device, PATH[@BAUD] (default 921600).
    #[arg(long)]
    serial: Option<String>,
    /// Serve on UDP at HOST:PORT (port 0 picks one); the address is printed as `udp ADDR`.
    #[arg(long)]
    udp: Option<String>,
    /// Serve on a SocketCAN interface (e.g. vcan0); add --fd for CAN FD frames.
    #[arg(long, conflicts_with_all = ["pty", "serial", "udp"])]
    can: Option<String>,
    /// With --can: CAN FD frames (up to 64 bytes) instead of classic CAN.
    #[arg(long, requires = "can")]
    fd: bool,
    /// Speak SLCAN (CAN frames as ASCII, like a USB-CAN adapter) instead of COBS frames.
    #[arg(long)]
    slcan: bool,
    /// Autopilot gains and limits (TOML, the keys of a scenario's [flight_controller.autopilot]).
    #[arg(long)]
    autopilot: Option<PathBuf>,
    /// Serve this many sessions, then exit; 0 serves until killed (UDP and serial only:
    /// a pty is one session).
    #[arg(long, default_value_t = 1)]
    sessions: u32,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let mut cfg = EmulatorConfig::default();
    if let Some(path) = &cli.autopilot {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        cfg.autopilot =
            toml::from_str(&text).with_context(|| format!("{}: bad autopilot configuration", path.display()))?;
    }
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    runtime.block_on(async move {
        // Handlers first, before the address is printed: a SIGTERM right after it must find them.
        let stop = StopSignals::install()?;
        tokio::select! {
            served = serve_sessions(cli, cfg) => served,
            signal = stop.first() => {
                // In a container we are PID 1: a signal without a handler would be ignored
                // and `docker stop` would wait out its grace period.
                eprintln!("stopped by {signal}");
                Ok(())
            }
        }
    })
}

/// SIGTERM and SIGINT, caught.
struct StopSignals {
    term: tokio::signal::unix::Signal,
    int: tokio::signal::unix::Signal,
}

impl StopSignals {
    fn install() -> Result<Self> {
        use tokio::signal::unix::{SignalKind, signal};
        Ok(Self { term: signal(SignalKind::terminate())?, int: signal(SignalKind::interrupt())? })
    }

    /// The name of the first one to arrive.
    async fn first(mut self) -> &'static str {
        tokio::select! {
            _ = self.term.recv() => "SIGTERM",
            _ = self.int.recv() => "SIGINT",
        }
    }
}

async fn serve_sessions(mut cli: Cli, cfg: EmulatorConfig) -> Result<()> {
    let mut served = 0;
    loop {
        let link = open(&mut cli).await?;
        let report = serve(link, cfg.clone()).await;
        eprintln!("session ended: {}", serde_json::to_string(&report)?);
        served += 1;
        if cli.sessions != 0 && served >= cli.sessions {
            return Ok(());
        }
        if cli.pty {
            // A pty's path is gone with its master: one session per pty.
            return Ok(());
        }
    }
}

async fn open(cli: &mut Cli) -> Result<Link> {
    // Whoever started us may have stopped reading: a closed stdout is no reason to stop serving.
    let say = |line: String| {
        let mut out = std::io::stdout();
        let _ = writeln!(out, "{line}").and_then(|()| out.flush());
    };
    if cli.pty {
        let (master, slave) = tokio_serial::SerialStream::pair().context("cannot create a pty")?;
        let path = tokio_serial::SerialPort::name(&slave).context("the pty has no device path")?;
        // Keep the slave open so the master does not read EOF before the simulator connects.
        std::mem::forget(slave);
        say(format!("pty {path}"));
        return Ok(frame(cli, format!("pty:{path}"), master));
    }
    if let Some(spec) = &cli.serial {
        let (path, baud) = match spec.rsplit_once('@') {
            Some((p, b)) => (p, b.parse().with_context(|| format!("'{b}' is not a baud rate"))?),
            None => (spec.as_str(), 921_600),
        };
        let port = tokio_serial::SerialStream::open(&tokio_serial::new(path, baud))
            .with_context(|| format!("cannot open {path}"))?;
        return Ok(frame(cli, format!("serial:{path}"), port));
    }
    if let Some(addr) = &cli.udp {
        let addr = tokio::net::lookup_host(addr).await?.next().with_context(|| format!("'{addr}' is not HOST:PORT"))?;
        let (link, local) = Link::udp_listen(addr).await.with_context(|| format!("cannot listen on udp {addr}"))?;
        say(format!("udp {local}"));
        // The next session listens on the same port (port 0 picked one).
        cli.udp = Some(local.to_string());
        return Ok(link);
    }
    if let Some(iface) = &cli.can {
        let mode = if cli.fd { CanMode::Fd } else { CanMode::Classic };
        let link = Link::socketcan(iface, mode, NODE_FLIGHT_CONTROLLER, None)?;
        say(format!("can {iface}"));
        return Ok(link);
    }
    bail!("say where to serve: --pty, --serial PATH, --udp ADDR or --can IFACE")
}

fn frame<S: tokio::io::AsyncRead + tokio::io::AsyncWrite + Send + 'static>(cli: &Cli, name: String, s: S) -> Link {
    if cli.slcan { Link::slcan(name, s, NODE_FLIGHT_CONTROLLER, true, None) } else { Link::stream(name, s, None) }
}
