//! The flight controller in the loop.
//!
//! Today this crate holds the interface the simulator drives every controller
//! through ([`FlightController`]) and the `loopback` controller: the
//! [`autopilot`] crate's software running in process, fed only with the sensor
//! models' samples. Packet codecs, the serial/CAN/UDP transports and the
//! lockstep bridge to a real board are the HIL-bridge issue's work and are not
//! here yet; `saa-sim` refuses any `--fc` other than `loopback` until they are.

pub mod faults;
pub mod framing;
pub mod link;
mod loopback;
pub mod protocol;
pub mod slcan;

pub use loopback::Loopback;

use saa_types::{ActuatorCommand, Guidance, SimTime};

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
    /// The autopilot in process.
    Loopback,
}

impl ControllerSpec {
    pub fn parse(spec: &str) -> Result<Self> {
        let err = |reason: &str| Error::Spec { spec: spec.to_owned(), reason: reason.to_owned() };
        match spec.trim() {
            "loopback" => Ok(Self::Loopback),
            s if ["serial:", "can:", "slcan:", "udp:"].iter().any(|p| s.starts_with(p)) => Err(err(
                "links to an external flight controller (serial, CAN, SLCAN, UDP) are not implemented yet; use 'loopback'",
            )),
            _ => Err(err(
                "expected 'loopback' (or, once the HIL bridge lands, serial:PATH[@BAUD], can:IFACE, slcan:PATH, udp:ADDR)",
            )),
        }
    }
}

impl std::fmt::Display for ControllerSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Loopback => f.write_str("loopback"),
        }
    }
}

/// A flight controller as the simulator sees it: sensor samples in, actuator
/// commands out, once per controller tick.
pub trait FlightController {
    /// Runs one controller step at `t` with the samples that arrived since the
    /// previous one, returning the commands to apply from now on.
    fn step(
        &mut self,
        t: SimTime,
        dt_s: f64,
        inputs: &autopilot::SensorInputs,
        guidance: &Guidance,
    ) -> Result<ActuatorCommand>;

    /// What the controller believes (estimated attitude, targets), for telemetry.
    fn status(&self) -> autopilot::AutopilotStatus;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_loopback_is_accepted_today() {
        assert_eq!(ControllerSpec::parse("loopback").unwrap(), ControllerSpec::Loopback);
        let err = ControllerSpec::parse("serial:/dev/ttyACM0@921600").unwrap_err().to_string();
        assert!(err.contains("not implemented yet"), "{err}");
        assert!(ControllerSpec::parse("bogus").is_err());
    }
}
