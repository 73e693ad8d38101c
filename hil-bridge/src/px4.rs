//! PX4 SITL as the run's flight controller: starts a PX4 build in a fresh
//! working directory (its airframe, our parameter file as `PX4_PARAM_*`
//! overrides), and talks to it the way a companion computer does, over its
//! API link (UDP 14540 + instance): HEARTBEATs, arming, takeoff and
//! `MAV_CMD_DO_REPOSITION`. The HIL sensor link (TCP 4560 + instance) is a
//! [`crate::mav::MavSession`] like any other MAVLink autopilot's.
//!
//! Wall-clock time here is the process's and the link's own (start-up and
//! stop time-outs), as in `session.rs`.
#![allow(clippy::disallowed_methods)]

use crate::mav::MavLink;
use mavlink::dialects::common::{
    COMMAND_INT_DATA, COMMAND_LONG_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavFrame, MavMessage, MavModeFlag,
    MavResult, MavState, MavType,
};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum Px4Error {
    #[error("PX4 SITL in {dir}: {reason}")]
    Build { dir: PathBuf, reason: String },
    #[error("PX4 parameter file {path}, line {line}: {reason}")]
    Params { path: PathBuf, line: usize, reason: String },
    #[error("PX4 SITL: {what}")]
    Io { what: String, source: std::io::Error },
    #[error("PX4 SITL: no free instance (simulator ports 4560..4569 are all taken)")]
    NoInstance,
}

/// One parameter of a PX4 parameter file (QGroundControl's format, which
/// PX4 HITL boards load too: `vehicle component NAME VALUE TYPE`).
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: String,
    pub value: String,
}

/// Reads a QGroundControl/PX4 `.params` file: `#` comments, then
/// tab- or space-separated `1 1 NAME VALUE TYPE` lines.
pub fn read_params(path: &Path) -> Result<Vec<Param>, Px4Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| Px4Error::Io { what: format!("cannot read {}", path.display()), source })?;
    parse_params(&text).map_err(|(line, reason)| Px4Error::Params { path: path.to_owned(), line, reason })
}

fn parse_params(text: &str) -> Result<Vec<Param>, (usize, String)> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        let [_, _, name, value, kind] = fields[..] else {
            return Err((
                i + 1,
                format!("expected 5 fields (vehicle component NAME VALUE TYPE), found {}", fields.len()),
            ));
        };
        let valid_name = !name.is_empty()
            && name.len() <= 16
            && name.chars().all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_');
        if !valid_name {
            return Err((i + 1, format!("'{name}' is not a PX4 parameter name")));
        }
        // MAV_PARAM_TYPE: 6 is an int32, 9 a float.
        let parses = match kind {
            "6" => value.parse::<i32>().is_ok(),
            "9" => value.parse::<f32>().is_ok_and(f32::is_finite),
            _ => return Err((i + 1, format!("type {kind} of {name}: PX4 uses 6 (int32) or 9 (float)"))),
        };
        if !parses {
            return Err((i + 1, format!("{name} = '{value}' is not a number of type {kind}")));
        }
        out.push(Param { name: name.to_owned(), value: value.to_owned() });
    }
    Ok(out)
}

/// A running PX4 SITL process; stopped (its whole process group) on drop.
#[derive(Debug)]
pub struct Px4Process {
    child: Child,
    pub instance: u32,
    pub work_dir: PathBuf,
}

/// How to start PX4.
#[derive(Debug, Clone)]
pub struct Px4Launch {
    /// A PX4 SITL build: `bin/px4` and `etc/`.
    pub build_dir: PathBuf,
    /// A fresh, writable directory (PX4 writes its parameters and logs there).
    pub work_dir: PathBuf,
    /// `PX4_SIM_MODEL`: the airframe by name (e.g. `gazebo-classic_plane_catapult`).
    pub model: String,
    pub params: Vec<Param>,
}

/// The simulator port PX4 instance `i` connects to.
pub fn simulator_port(instance: u32) -> u16 {
    4560 + instance as u16
}

/// The port PX4 instance `i` listens on for its API (offboard) link.
pub fn api_port(instance: u32) -> u16 {
    14580 + instance as u16
}

impl Px4Launch {
    pub fn check(&self) -> Result<(), Px4Error> {
        let bin = self.build_dir.join("bin/px4");
        let err = |reason: String| Px4Error::Build { dir: self.build_dir.clone(), reason };
        if !bin.is_file() {
            return Err(err("no bin/px4 (give a PX4 SITL build: bin/ and etc/)".into()));
        }
        let airframes = self.build_dir.join("etc/init.d-posix/airframes");
        let found = std::fs::read_dir(&airframes)
            .map_err(|e| err(format!("cannot list etc/init.d-posix/airframes: {e}")))?
            .filter_map(|e| e.ok())
            .any(|e| e.file_name().to_string_lossy().split_once('_').is_some_and(|(_, m)| m == self.model));
        if !found {
            return Err(err(format!("no airframe named '{}' in etc/init.d-posix/airframes", self.model)));
        }
        Ok(())
    }

    /// `px4-<module>` commands are links to `px4` (it acts by its argv[0]);
    /// a copied build may hold them as plain files, so the working directory
    /// gets its own `bin/` of links to the build's binary.
    fn module_links(&self) -> std::io::Result<PathBuf> {
        let bin = self.work_dir.join("bin");
        std::fs::create_dir_all(&bin)?;
        let px4 = self.build_dir.join("bin/px4");
        for entry in std::fs::read_dir(self.build_dir.join("bin"))? {
            let entry = entry?;
            let name = entry.file_name();
            let Some(n) = name.to_str() else { continue };
            // A module link (or its flattened copy, the text "px4") → the
            // binary; anything else (px4-alias.sh) → itself.
            let module = n.starts_with("px4-") && !n.ends_with(".sh");
            let target = if n == "px4" || module { px4.clone() } else { entry.path() };
            let link = bin.join(n);
            if std::fs::symlink_metadata(&link).is_err() {
                std::os::unix::fs::symlink(&target, &link)?;
            }
        }
        Ok(bin)
    }

    /// Starts PX4 as instance `instance` (ports 4560+i, 14580+i), its output
    /// into `px4.log` in the working directory.
    pub fn start(&self, instance: u32) -> Result<Px4Process, Px4Error> {
        self.check()?;
        let io =
            |what: String| move |source: std::io::Error| Px4Error::Io { what: format!("{what}: {source}"), source };
        std::fs::create_dir_all(&self.work_dir).map_err(io(format!("cannot create {}", self.work_dir.display())))?;
        let log_path = self.work_dir.join("px4.log");
        let log = std::fs::File::create(&log_path).map_err(io(format!("cannot create {}", log_path.display())))?;
        let log2 = log.try_clone().map_err(io("px4.log".into()))?;
        let bin = self.module_links().map_err(io("cannot link PX4's modules into the working directory".into()))?;
        let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
        let mut cmd = Command::new(bin.join("px4"));
        cmd.arg("-d")
            .args(["-i", &instance.to_string()])
            .arg(self.build_dir.join("etc"))
            .current_dir(&self.work_dir)
            .env("PX4_SIM_MODEL", &self.model)
            .env("PATH", path)
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(log2);
        for p in &self.params {
            cmd.env(format!("PX4_PARAM_{}", p.name), &p.value);
        }
        // Its own process group, so that stopping it stops every thread and child.
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        let child = cmd.spawn().map_err(io(format!("cannot start {}", self.build_dir.join("bin/px4").display())))?;
        tracing::info!(instance, work_dir = %self.work_dir.display(), "PX4 SITL started");
        Ok(Px4Process { child, instance, work_dir: self.work_dir.clone() })
    }
}

impl Px4Process {
    /// Whether it is still running (`Some(status)` once it has exited).
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.child.try_wait().ok().flatten()
    }

    /// SIGTERM to its group, SIGKILL after `grace`; returns how it ended.
    pub fn stop(&mut self, grace: Duration) -> String {
        if let Some(status) = self.exited() {
            return format!("had exited ({status})");
        }
        let pgid = self.child.id() as i32;
        // SIGTERM lets PX4 close its log; it was started as a group leader.
        signal_group(pgid, Signal::Term);
        let until = std::time::Instant::now() + grace;
        while std::time::Instant::now() < until {
            if let Some(status) = self.exited() {
                return format!("stopped ({status})");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        signal_group(pgid, Signal::Kill);
        let status = self.child.wait().map(|s| s.to_string()).unwrap_or_else(|e| e.to_string());
        format!("killed after {grace:?} ({status})")
    }

    /// The last `n` lines of PX4's console log.
    pub fn log_tail(&self, n: usize) -> String {
        let text = std::fs::read_to_string(self.work_dir.join("px4.log")).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(n)..].join("\n")
    }
}

impl Drop for Px4Process {
    fn drop(&mut self) {
        if self.exited().is_none() {
            self.stop(Duration::from_secs(2));
        }
    }
}

enum Signal {
    Term,
    Kill,
}

/// Signals a process group through `kill(1)`: no unsafe code outside the FFI crates.
fn signal_group(pgid: i32, signal: Signal) {
    let name = match signal {
        Signal::Term => "-TERM",
        Signal::Kill => "-KILL",
    };
    let _ = Command::new("kill").args([name, "--", &format!("-{pgid}")]).stderr(Stdio::null()).status();
}

/// PX4's fixed-wing flight modes as its HEARTBEAT `custom_mode` says them
/// (main mode in bits 16..23, auto sub-mode in bits 24..31).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Px4Mode {
    Manual,
    Altitude,
    Position,
    Offboard,
    Takeoff,
    Loiter,
    Mission,
    ReturnToLaunch,
    Land,
    Other(u32),
}

impl Px4Mode {
    pub fn from_custom_mode(m: u32) -> Self {
        let main = (m >> 16) & 0xff;
        let sub = (m >> 24) & 0xff;
        match (main, sub) {
            (1, _) => Self::Manual,
            (2, _) => Self::Altitude,
            (3, _) => Self::Position,
            (6, _) => Self::Offboard,
            (4, 2) => Self::Takeoff,
            (4, 3) => Self::Loiter,
            (4, 4) => Self::Mission,
            (4, 5) => Self::ReturnToLaunch,
            (4, 6) => Self::Land,
            _ => Self::Other(m),
        }
    }
}

/// What PX4 last said on its API link.
#[derive(Debug, Clone, Default)]
pub struct Px4State {
    pub heartbeat_seen: bool,
    /// PX4's MAVLink system id (`MAV_SYS_ID`: instance + 1 in SITL), from its HEARTBEAT.
    pub system_id: u8,
    pub armed: bool,
    pub mode: Option<Px4Mode>,
    /// STATUSTEXT lines, in order.
    pub messages: Vec<String>,
    /// Commands PX4 refused (`COMMAND_ACK` other than accepted/in progress).
    pub refused: Vec<String>,
}

/// The companion-computer side of PX4's API link.
#[derive(Debug)]
pub struct Px4Api {
    link: MavLink,
    pub state: Px4State,
}

impl Px4Api {
    /// Opens the link to PX4's API port on this host (PX4 answers the
    /// address our datagrams come from).
    pub async fn open(instance: u32) -> std::io::Result<Self> {
        let peer: SocketAddr = ([127, 0, 0, 1], api_port(instance)).into();
        let mut link = MavLink::udp(peer).await?;
        link.set_ids(245, 191); // a companion computer's ids (MAV_COMP_ID_ONBOARD_COMPUTER)
        Ok(Self { link, state: Px4State::default() })
    }

    /// Drains what PX4 sent: heartbeats (armed, mode), status texts, acks.
    pub fn poll(&mut self) {
        while let Some(r) = self.link.try_recv() {
            match r.message {
                MavMessage::HEARTBEAT(h) if h.autopilot == MavAutopilot::MAV_AUTOPILOT_PX4 => {
                    self.state.heartbeat_seen = true;
                    self.state.system_id = r.header.system_id as u8;
                    self.state.armed = h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                    self.state.mode = Some(Px4Mode::from_custom_mode(h.custom_mode));
                }
                MavMessage::STATUSTEXT(t) => {
                    let text = String::from_utf8_lossy(t.text.as_ref()).trim_end_matches('\0').to_owned();
                    tracing::info!("PX4: {text}");
                    self.state.messages.push(text);
                }
                MavMessage::COMMAND_ACK(a)
                    if !matches!(a.result, MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS) =>
                {
                    self.state.refused.push(format!("{:?}: {:?}", a.command, a.result));
                }
                _ => {}
            }
        }
    }

    pub async fn heartbeat(&mut self) {
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        self.link.send(&hb).await;
    }

    async fn command_long(&mut self, command: MavCmd, params: [f32; 7]) {
        let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: params[0],
            param2: params[1],
            param3: params[2],
            param4: params[3],
            param5: params[4],
            param6: params[5],
            param7: params[6],
            command,
            target_system: self.state.system_id,
            target_component: 1,
            confirmation: 0,
        });
        self.link.send(&msg).await;
    }

    /// Whether PX4 has been heard (commands need its system id).
    pub fn ready(&self) -> bool {
        self.state.heartbeat_seen
    }

    /// `MAV_CMD_NAV_TAKEOFF` (fixed-wing: takeoff mode; a launch-detecting
    /// airframe waits for the catapult) at PX4's own takeoff altitude.
    pub async fn takeoff(&mut self) {
        self.command_long(MavCmd::MAV_CMD_NAV_TAKEOFF, [-1.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, f32::NAN]).await;
    }

    pub async fn arm(&mut self) {
        self.command_long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).await;
    }

    /// `MAV_CMD_DO_REPOSITION` to a point at an MSL altitude, switching PX4
    /// to Hold (it flies there, then circles it).
    pub async fn reposition(&mut self, lat_deg: f64, lon_deg: f64, alt_msl_m: f64) {
        const CHANGE_MODE: f32 = 1.0; // MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        let msg = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            param1: -1.0, // default ground speed
            param2: CHANGE_MODE,
            param3: 0.0,
            param4: f32::NAN, // keep the yaw behaviour
            x: (lat_deg * 1e7).round() as i32,
            y: (lon_deg * 1e7).round() as i32,
            z: alt_msl_m as f32,
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            target_system: self.state.system_id,
            target_component: 1,
            // MSL altitude. PX4 refuses MAV_FRAME_GLOBAL here ("frame invalid
            // for command 192"), though MAVLink calls _INT deprecated.
            #[allow(deprecated)]
            frame: MavFrame::MAV_FRAME_GLOBAL_INT,
            current: 0,
            autocontinue: 0,
        });
        self.link.send(&msg).await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qgc_parameter_files_parse_and_bad_lines_are_named() {
        let text = "# comment\n1\t1\tFW_AIRSPD_TRIM\t28.0\t9\n1 1 NAV_DLL_ACT 0 6\n";
        let p = parse_params(text).unwrap();
        assert_eq!(
            p,
            vec![
                Param { name: "FW_AIRSPD_TRIM".into(), value: "28.0".into() },
                Param { name: "NAV_DLL_ACT".into(), value: "0".into() },
            ]
        );
        assert_eq!(parse_params("1 1 FW_X 1.5 6\n").unwrap_err().0, 1);
        assert!(parse_params("\n1 1 fw_x 1 6\n").unwrap_err().1.contains("not a PX4 parameter name"));
        assert!(parse_params("1 1 FW_X 1\n").unwrap_err().1.contains("5 fields"));
        assert!(parse_params("1 1 FW_X nan 9\n").is_err());
        assert!(parse_params("1 1 FW_X 1 3\n").unwrap_err().1.contains("type 3"));
    }

    #[test]
    fn px4_custom_modes_decode() {
        // main 4 (auto), sub 2 (takeoff) / 3 (loiter); main 6 offboard.
        assert_eq!(Px4Mode::from_custom_mode((4 << 16) | (2 << 24)), Px4Mode::Takeoff);
        assert_eq!(Px4Mode::from_custom_mode((4 << 16) | (3 << 24)), Px4Mode::Loiter);
        assert_eq!(Px4Mode::from_custom_mode(6 << 16), Px4Mode::Offboard);
        assert_eq!(Px4Mode::from_custom_mode(9 << 16), Px4Mode::Other(9 << 16));
    }
}
