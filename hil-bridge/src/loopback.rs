use crate::{FlightController, Result};
use autopilot::{Autopilot, AutopilotConfig, AutopilotStatus, SensorInputs};
use saa_types::{ActuatorCommand, Guidance, SimTime};

/// The autopilot running in process: the emulator of a flight controller board.
#[derive(Debug)]
pub struct Loopback {
    autopilot: Autopilot,
}

impl Loopback {
    pub fn new(cfg: AutopilotConfig, initial: ActuatorCommand) -> Self {
        Self { autopilot: Autopilot::new(cfg, initial) }
    }
}

impl FlightController for Loopback {
    fn step(&mut self, _t: SimTime, dt_s: f64, inputs: &SensorInputs, guidance: &Guidance) -> Result<ActuatorCommand> {
        Ok(self.autopilot.step(dt_s, inputs, guidance))
    }

    fn status(&self) -> AutopilotStatus {
        self.autopilot.status()
    }
}
