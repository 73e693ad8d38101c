//! The flight controller in the loop.
//!
//! - [`protocol`]: the packet types and their fixed little-endian layout
//!   (`docs/hil-protocol.md`), version checked at connect.
//! - [`framing`]: COBS + CRC-32 for byte streams, CRC-32 datagrams, the CAN
//!   identifier plan and multi-frame transfers; [`slcan`] for USB-CAN adapters.
//! - [`link`]: packets over a medium (in-process, UDP, serial/pty, SLCAN) with
//!   counters and [`faults`] injection.
//! - [`session`]: the simulator's side — handshake, lockstep with
//!   retransmission, free-running intake, time-outs and failsafe.
//! - [`emulator`]: the flight controller's side — the [`autopilot`] behind
//!   the packets, in process or as the `saa-fc-emu` binary.

pub mod controller;
pub mod convert;
pub mod dronecan;
pub mod emulator;
pub mod faults;
pub mod framing;
pub mod link;
pub mod mav;
pub mod protocol;
pub mod px4;
pub mod session;
pub mod slcan;
#[cfg(target_os = "linux")]
mod socketcan_io;

/// Errors of a flight-controller link.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("flight controller spec '{spec}': {reason}")]
    Spec { spec: String, reason: String },
}

pub type Result<T> = std::result::Result<T, Error>;

/// Which controller a run talks to (the `--fc` option).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ControllerSpec {
    /// The emulator in process, over an in-process link.
    Loopback,
    /// COBS frames on a serial device (or pty), e.g. `serial:/dev/ttyACM0@921600`.
    Serial { path: String, baud: u32 },
    /// Datagrams to `udp:HOST:PORT`.
    Udp { addr: std::net::SocketAddr },
    /// CAN frames through an SLCAN (Lawicel) USB-CAN adapter, `slcan:/dev/ttyACM0[@BAUD]`.
    Slcan { path: String, baud: u32 },
    /// SocketCAN interface, `can:can0` (classic) or `canfd:can0`.
    Can { iface: String, fd: bool },
    /// Listen on TCP and serve the first controller that connects (PX4 SITL's
    /// simulator side, port 4560), `tcp-listen:HOST:PORT`.
    TcpListen { addr: std::net::SocketAddr },
    /// A PX4 SITL build the run starts and stops itself, `px4-sitl:DIR`
    /// (MAVLink HIL on 4560 + instance, its API link on 14580 + instance).
    Px4Sitl { dir: std::path::PathBuf },
}

/// What the link speaks: our packet protocol or MAVLink HIL.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    Native,
    Mavlink,
    Dronecan,
}

/// A full `--fc` value: where, and in which protocol (`…,mavlink`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FcSpec {
    pub medium: ControllerSpec,
    pub protocol: Protocol,
}

impl FcSpec {
    pub fn parse(spec: &str) -> Result<Self> {
        let err = |reason: String| Error::Spec { spec: spec.to_owned(), reason };
        let (medium, protocol) = match spec.trim().rsplit_once(',') {
            Some((m, "native")) => (m, Protocol::Native),
            Some((m, "mavlink")) => (m, Protocol::Mavlink),
            Some((m, "dronecan")) => (m, Protocol::Dronecan),
            Some((_, p)) => return Err(err(format!("unknown protocol '{p}': native, mavlink or dronecan"))),
            None if spec.trim().starts_with("px4-sitl:") => (spec.trim(), Protocol::Mavlink),
            None => (spec.trim(), Protocol::Native),
        };
        let medium = ControllerSpec::parse(medium).map_err(|e| match e {
            Error::Spec { reason, .. } => err(reason),
        })?;
        match (&medium, protocol) {
            (
                ControllerSpec::Loopback | ControllerSpec::Slcan { .. } | ControllerSpec::Can { .. },
                Protocol::Mavlink,
            ) => Err(err("MAVLink runs on serial:, udp: or tcp-listen:".into())),
            (ControllerSpec::Px4Sitl { .. }, p) if p != Protocol::Mavlink => {
                Err(err("px4-sitl: speaks MAVLink (leave the protocol out)".into()))
            }
            (ControllerSpec::TcpListen { .. }, Protocol::Native) => {
                Err(err("tcp-listen: is for MAVLink (PX4 SITL); add ,mavlink".into()))
            }
            (ControllerSpec::Slcan { .. } | ControllerSpec::Can { fd: false, .. }, Protocol::Dronecan) => {
                Ok(Self { medium, protocol })
            }
            (_, Protocol::Dronecan) => Err(err("DroneCAN runs on slcan: or can: (classic CAN)".into())),
            _ => Ok(Self { medium, protocol }),
        }
    }
}

impl std::fmt::Display for FcSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.protocol {
            Protocol::Native => write!(f, "{}", self.medium),
            Protocol::Mavlink if matches!(self.medium, ControllerSpec::Px4Sitl { .. }) => write!(f, "{}", self.medium),
            Protocol::Mavlink => write!(f, "{},mavlink", self.medium),
            Protocol::Dronecan => write!(f, "{},dronecan", self.medium),
        }
    }
}

impl ControllerSpec {
    pub fn parse(spec: &str) -> Result<Self> {
        let err = |reason: String| Error::Spec { spec: spec.to_owned(), reason };
        let spec_t = spec.trim();
        let path_baud = |rest: &str, default: u32| -> Result<(String, u32)> {
            let (path, baud) = match rest.rsplit_once('@') {
                Some((p, b)) => (p, b.parse().map_err(|_| err(format!("'{b}' is not a baud rate")))?),
                None => (rest, default),
            };
            if path.is_empty() {
                return Err(err("no device path".into()));
            }
            Ok((path.to_owned(), baud))
        };
        if spec_t == "loopback" {
            return Ok(Self::Loopback);
        }
        if let Some(rest) = spec_t.strip_prefix("serial:") {
            let (path, baud) = path_baud(rest, 921_600)?;
            return Ok(Self::Serial { path, baud });
        }
        if let Some(rest) = spec_t.strip_prefix("slcan:") {
            let (path, baud) = path_baud(rest, 115_200)?;
            return Ok(Self::Slcan { path, baud });
        }
        if let Some(rest) = spec_t.strip_prefix("udp:") {
            let addr = std::net::ToSocketAddrs::to_socket_addrs(rest)
                .ok()
                .and_then(|mut a| a.next())
                .ok_or_else(|| err(format!("'{rest}' is not HOST:PORT")))?;
            return Ok(Self::Udp { addr });
        }
        if let Some(rest) = spec_t.strip_prefix("tcp-listen:") {
            let addr = std::net::ToSocketAddrs::to_socket_addrs(rest)
                .ok()
                .and_then(|mut a| a.next())
                .ok_or_else(|| err(format!("'{rest}' is not HOST:PORT")))?;
            return Ok(Self::TcpListen { addr });
        }
        if let Some(dir) = spec_t.strip_prefix("px4-sitl:") {
            if dir.is_empty() {
                return Err(err("no PX4 SITL directory (px4-sitl:DIR)".into()));
            }
            return Ok(Self::Px4Sitl { dir: dir.into() });
        }
        for (prefix, fd) in [("can:", false), ("canfd:", true)] {
            if let Some(iface) = spec_t.strip_prefix(prefix) {
                if iface.is_empty() {
                    return Err(err("no interface name".into()));
                }
                return Ok(Self::Can { iface: iface.to_owned(), fd });
            }
        }
        Err(err(
            "expected loopback, serial:PATH[@BAUD], udp:HOST:PORT, slcan:PATH[@BAUD], can:IFACE, canfd:IFACE, tcp-listen:HOST:PORT or px4-sitl:DIR, then optionally ,native (the default), ,mavlink (serial, udp, tcp-listen) or ,dronecan (slcan, can)".into()
        ))
    }
}

impl std::fmt::Display for ControllerSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Loopback => f.write_str("loopback"),
            Self::Serial { path, baud } => write!(f, "serial:{path}@{baud}"),
            Self::Udp { addr } => write!(f, "udp:{addr}"),
            Self::Slcan { path, baud } => write!(f, "slcan:{path}@{baud}"),
            Self::Can { iface, fd } => write!(f, "{}:{iface}", if *fd { "canfd" } else { "can" }),
            Self::TcpListen { addr } => write!(f, "tcp-listen:{addr}"),
            Self::Px4Sitl { dir } => write!(f, "px4-sitl:{}", dir.display()),
        }
    }
}

/// Opens the link a spec names. For `loopback` the emulator is spawned on
/// the other end; its report comes back through the join handle.
pub async fn open(
    spec: &ControllerSpec,
    faults: Option<faults::Faults>,
    emulator: emulator::EmulatorConfig,
) -> Result<(link::Link, Option<tokio::task::JoinHandle<emulator::EmulatorReport>>)> {
    let io =
        |what: String| move |e: std::io::Error| Error::Spec { spec: spec.to_string(), reason: format!("{what}: {e}") };
    match spec {
        ControllerSpec::Loopback => {
            let (ours, theirs) = link::Link::in_process_pair(faults);
            let task = tokio::spawn(emulator::serve(theirs, emulator));
            Ok((ours, Some(task)))
        }
        ControllerSpec::Serial { path, baud } => {
            let port = tokio_serial::SerialStream::open(&tokio_serial::new(path, *baud))
                .map_err(|e| Error::Spec { spec: spec.to_string(), reason: format!("cannot open {path}: {e}") })?;
            Ok((link::Link::stream(spec.to_string(), port, faults), None))
        }
        ControllerSpec::Slcan { path, baud } => {
            let port = tokio_serial::SerialStream::open(&tokio_serial::new(path, *baud))
                .map_err(|e| Error::Spec { spec: spec.to_string(), reason: format!("cannot open {path}: {e}") })?;
            Ok((link::Link::slcan(spec.to_string(), port, framing::can::NODE_SIMULATOR, false, faults), None))
        }
        ControllerSpec::Udp { addr } => {
            let link = link::Link::udp_connect(*addr, faults)
                .await
                .map_err(io(format!("cannot open a UDP socket for {addr}")))?;
            Ok((link, None))
        }
        #[cfg(target_os = "linux")]
        ControllerSpec::Can { iface, fd } => {
            let mode = if *fd { framing::can::CanMode::Fd } else { framing::can::CanMode::Classic };
            let link = link::Link::socketcan(iface, mode, framing::can::NODE_SIMULATOR, faults)
                .map_err(|e| Error::Spec { spec: spec.to_string(), reason: e.to_string() })?;
            Ok((link, None))
        }
        ControllerSpec::TcpListen { .. } => Err(Error::Spec {
            spec: spec.to_string(),
            reason: "tcp-listen: carries MAVLink only (add ,mavlink)".into(),
        }),
        ControllerSpec::Px4Sitl { .. } => {
            Err(Error::Spec { spec: spec.to_string(), reason: "px4-sitl: speaks MAVLink only".into() })
        }
        #[cfg(not(target_os = "linux"))]
        ControllerSpec::Can { .. } => {
            Err(Error::Spec { spec: spec.to_string(), reason: "SocketCAN exists on Linux only; use slcan:PATH".into() })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse() {
        assert_eq!(ControllerSpec::parse("loopback").unwrap(), ControllerSpec::Loopback);
        assert_eq!(
            ControllerSpec::parse("serial:/dev/ttyACM0@921600").unwrap(),
            ControllerSpec::Serial { path: "/dev/ttyACM0".into(), baud: 921_600 }
        );
        assert_eq!(
            ControllerSpec::parse("slcan:/dev/ttyUSB0").unwrap(),
            ControllerSpec::Slcan { path: "/dev/ttyUSB0".into(), baud: 115_200 }
        );
        assert_eq!(ControllerSpec::parse("udp:127.0.0.1:14560").unwrap().to_string(), "udp:127.0.0.1:14560");
        assert_eq!(
            ControllerSpec::parse("canfd:vcan0").unwrap(),
            ControllerSpec::Can { iface: "vcan0".into(), fd: true }
        );
        for bad in ["bogus", "serial:", "serial:/dev/x@fast", "udp:nowhere", "can:"] {
            assert!(ControllerSpec::parse(bad).is_err(), "{bad}");
        }
        let m = FcSpec::parse("serial:/dev/ttyACM0@921600,mavlink").unwrap();
        assert_eq!(m.protocol, Protocol::Mavlink);
        assert_eq!(m.to_string(), "serial:/dev/ttyACM0@921600,mavlink");
        assert_eq!(FcSpec::parse("tcp-listen:127.0.0.1:4560,mavlink").unwrap().protocol, Protocol::Mavlink);
        assert_eq!(FcSpec::parse("udp:127.0.0.1:9,native").unwrap().protocol, Protocol::Native);
        assert_eq!(FcSpec::parse("slcan:/dev/ttyACM0,dronecan").unwrap().protocol, Protocol::Dronecan);
        assert_eq!(FcSpec::parse("can:can0,dronecan").unwrap().to_string(), "can:can0,dronecan");
        for bad in [
            "loopback,mavlink",
            "can:can0,mavlink",
            "tcp-listen:127.0.0.1:4560",
            "serial:/dev/x,smoke",
            "udp:127.0.0.1:1,dronecan",
            "canfd:can0,dronecan",
        ] {
            assert!(FcSpec::parse(bad).is_err(), "{bad}");
        }
    }
}
