//! Sensor samples and actuator commands: what the simulator and a flight
//! controller exchange. SI units, body frame unless the name says otherwise.

use serde::{Deserialize, Serialize};

/// One IMU sample (thesis 7.1.2: 3-axis gyro and accelerometer).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    pub t_s: f64,
    /// Angular rate relative to inertial space, body axes, rad/s.
    pub gyro_body_radps: [f64; 3],
    /// Specific force (non-gravitational acceleration), body axes, m/s².
    pub accel_body_mps2: [f64; 3],
}

/// Magnetic field in body axes (thesis 7.1.2: 3-axis magnetic sensor).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MagSample {
    pub t_s: f64,
    pub field_body_ut: [f64; 3],
}

/// Static pressure sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BaroSample {
    pub t_s: f64,
    pub static_pa: f64,
    pub temperature_k: f64,
}

/// Differential (pitot − static) pressure sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PitotSample {
    pub t_s: f64,
    pub differential_pa: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GpsFixType {
    NoFix,
    Fix2d,
    Fix3d,
}

/// A GPS fix as the receiver reports it (u-blox class, 5 Hz).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GpsFix {
    /// When the fix was valid (the receiver's measurement epoch), s.
    pub t_valid_s: f64,
    /// When the fix reached the flight controller (t_valid + latency), s.
    pub t_delivered_s: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Height above the WGS-84 ellipsoid, m.
    pub alt_m: f64,
    pub vel_ned_mps: [f64; 3],
    pub fix: GpsFixType,
    pub satellites: u8,
    pub hdop: f64,
}

/// Normalised actuator commands from the flight controller, JSBSim's sign
/// conventions: aileron +1 = roll right, elevator +1 = nose down (trailing edge
/// down), rudder +1 = nose left (trailing edge left), throttle 0…1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorCommand {
    pub aileron: f64,
    pub elevator: f64,
    pub rudder: f64,
    pub throttle: f64,
}

impl ActuatorCommand {
    /// Limits every channel to its range, NaNs to neutral: a controller's
    /// output never takes the FDM outside what a servo can do.
    pub fn clamped(self) -> Self {
        let sym = |v: f64| {
            if v.is_finite() { v.clamp(-1.0, 1.0) } else { 0.0 }
        };
        let unit = |v: f64| {
            if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 }
        };
        Self {
            aileron: sym(self.aileron),
            elevator: sym(self.elevator),
            rudder: sym(self.rudder),
            throttle: unit(self.throttle),
        }
    }
}

/// What the SAA computer says of the traffic, with its guidance (the
/// guidance packet's `saa_status` byte on the wire).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum SaaStatus {
    #[default]
    Clear = 0,
    /// Traffic detected, no manoeuvre.
    Traffic = 1,
    /// A collision alert: fly the guidance.
    Avoiding = 2,
}

impl SaaStatus {
    /// The wire byte.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// From the wire byte; `None` for a value no status has.
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::Clear),
            1 => Some(Self::Traffic),
            2 => Some(Self::Avoiding),
            _ => None,
        }
    }
}

// In JSON (telemetry, summaries) the status stays the wire byte.
impl Serialize for SaaStatus {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(self.code())
    }
}

impl<'de> Deserialize<'de> for SaaStatus {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let code = u8::deserialize(d)?;
        Self::from_code(code).ok_or_else(|| serde::de::Error::custom(format!("saa_status {code} is not 0, 1 or 2")))
    }
}

/// What the SAA pipeline asks the flight controller to fly; `None` holds the
/// current value.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Guidance {
    /// Course over ground, true, rad.
    pub course_rad: Option<f64>,
    /// Pressure altitude, m.
    pub altitude_m: Option<f64>,
    /// Calibrated airspeed, m/s.
    pub airspeed_mps: Option<f64>,
}

/// One own-sensor sample, as it leaves the sensor: what the flight
/// controller and the SAA computer are fed, one path for all five. It
/// serialises as the sample itself (the topic says which).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum SensorSample {
    Imu(ImuSample),
    Mag(MagSample),
    Baro(BaroSample),
    Pitot(PitotSample),
    /// A fix, once its latency has passed (`t_delivered_s`).
    Gps(GpsFix),
}
