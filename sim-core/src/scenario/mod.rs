//! Scenario files (TOML): what one closed-loop run simulates.
//!
//! Every table denies unknown fields, and every error — syntax, unknown field,
//! wrong type, bad value — names the file, the line and the field. The format
//! is documented in `docs/scenario-format.md`.

mod geometry;
mod locate;
pub mod vision_config;

pub use geometry::{IntruderStart, encounter_start};

use autopilot::AutopilotConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A scenario that failed to load.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    /// `file:line:column: field: message`, the way compilers say it.
    #[error("{}:{line}:{column}: {}{message}", path.display(), field.as_deref().map(|f| format!("field `{f}`: ")).unwrap_or_default())]
    Invalid { path: PathBuf, line: usize, column: usize, field: Option<String>, message: String },
}

pub type Result<T> = std::result::Result<T, ScenarioError>;

fn default_seed() -> u64 {
    1
}
fn default_fdm_rate() -> u32 {
    120
}
fn default_model() -> String {
    "saa_uav".into()
}
fn default_alt() -> f64 {
    1000.0
}
fn default_airspeed() -> f64 {
    30.0
}
fn default_true() -> bool {
    true
}
fn default_lat() -> f64 {
    47.4734 // Budapest, where the thesis's rig flew
}
fn default_lon() -> f64 {
    19.0603
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default = "default_seed")]
    pub seed: u64,
    pub duration_s: f64,
    #[serde(default)]
    pub simulation: SimulationConfig,
    /// The NED origin; defaults to the own aircraft's start.
    #[serde(default)]
    pub origin: Option<OriginConfig>,
    pub own: OwnConfig,
    #[serde(default, rename = "intruder")]
    pub intruders: Vec<IntruderConfig>,
    #[serde(default)]
    pub sensors: SensorsConfig,
    #[serde(default)]
    pub flight_controller: FlightControllerConfig,
    /// Scripted guidance (avoidance commands) sent to the flight controller,
    /// until the SAA pipeline produces its own.
    #[serde(default, rename = "guidance")]
    pub guidance: Vec<GuidanceWindow>,
    #[serde(default)]
    pub criteria: SeparationCriteria,
    #[serde(default)]
    pub pass: PassCriteria,
    /// The camera rig (default: the thesis's five-camera Orca rig).
    #[serde(default)]
    pub camera: render::RigConfig,
    /// Sun, sky, clouds, terrain.
    #[serde(default)]
    pub scene: render::SceneConfig,
    #[serde(default)]
    pub render: RenderConfig,
    /// The detection and tracking chain on the rendered frames.
    #[serde(default)]
    pub vision: vision_config::VisionConfig,
    /// The intruder filters (and, later, the own-state estimator).
    #[serde(default)]
    pub estimator: saa_computer::EstimatorConfig,
    /// Collision risk, the avoidance decision and its manoeuvres.
    #[serde(default)]
    pub avoidance: estimator::avoid::AvoidanceConfig,
    /// Which SAA computer flies: the built-in thesis chain or an external one.
    #[serde(default)]
    pub saa: SaaConfig,
}

/// `[saa]`: which SAA computer flies (docs/saa-protocol.md for an external one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SaaConfig {
    /// `builtin`, `external:HOST:PORT` or `external:unix:PATH`.
    pub computer: String,
    /// How long an external computer may take to answer one capture, s
    /// (wall time); past it the run is aborted.
    pub timeout_s: f64,
}

impl Default for SaaConfig {
    fn default() -> Self {
        Self { computer: "builtin".into(), timeout_s: 10.0 }
    }
}

/// Where frames rendered during `run` go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FramesTo {
    /// PNG sequence and ground-truth JSON lines under `OUT/frames/`.
    #[default]
    Png,
    /// Into telemetry.mcap (PNG in foxglove.CompressedImage JSON), truth beside it.
    Mcap,
}

/// `[render]`: frames during `run` (off by default), the intruder model and
/// sensor effects.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderConfig {
    /// Frames per second of simulation time rendered during `run` (0: none).
    #[serde(default)]
    pub frames_hz: f64,
    #[serde(default)]
    pub frames_to: FramesTo,
    /// Intruder mesh: a Wavefront OBJ file (relative to the scenario file);
    /// default: the built-in Cessna 172-class model.
    #[serde(default)]
    pub model: Option<PathBuf>,
    #[serde(default)]
    pub model_axes: render::ModelAxes,
    #[serde(default)]
    pub sensor: render::SensorEffects,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationConfig {
    #[serde(default = "default_fdm_rate")]
    pub fdm_rate_hz: u32,
    /// UTC at t = 0 (`YYYY-MM-DDTHH:MM:SSZ`): the GPS time a flight controller gets.
    #[serde(default = "default_start_utc")]
    pub start_utc: String,
}

impl Default for SimulationConfig {
    fn default() -> Self {
        Self { fdm_rate_hz: default_fdm_rate(), start_utc: default_start_utc() }
    }
}

fn default_start_utc() -> String {
    "2026-06-21T10:00:00Z".into()
}

impl SimulationConfig {
    /// `start_utc` as µs since the Unix epoch.
    pub fn start_unix_us(&self) -> std::result::Result<u64, String> {
        parse_utc_unix_s(&self.start_utc).map(|s| s * 1_000_000)
    }
}

/// A relative path with no `..`: it stays inside the folder it is relative to.
pub fn relative_inside(p: &str) -> bool {
    let path = Path::new(p);
    !p.is_empty()
        && path.components().all(|c| matches!(c, std::path::Component::Normal(_) | std::path::Component::CurDir))
}

/// `YYYY-MM-DDTHH:MM:SSZ` → seconds since 1970-01-01T00:00:00Z (proleptic
/// Gregorian calendar, no leap seconds, as Unix time counts).
pub fn parse_utc_unix_s(text: &str) -> std::result::Result<u64, String> {
    let bad = || format!("'{text}' is not a UTC time like 2026-06-21T10:00:00Z");
    let b = text.as_bytes();
    if b.len() != 20 || b[4] != b'-' || b[7] != b'-' || b[10] != b'T' || b[13] != b':' || b[16] != b':' || b[19] != b'Z'
    {
        return Err(bad());
    }
    let num = |r: std::ops::Range<usize>| text.get(r).and_then(|t| t.parse::<i64>().ok()).ok_or_else(bad);
    let (y, mo, d, h, mi, se) = (num(0..4)?, num(5..7)?, num(8..10)?, num(11..13)?, num(14..16)?, num(17..19)?);
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let month_days = [31, if leap { 29 } else { 28 }, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    if !(1970..=2100).contains(&y) || !(1..=12).contains(&mo) || d < 1 || d > month_days[(mo - 1) as usize] {
        return Err(bad());
    }
    if h > 23 || mi > 59 || se > 59 {
        return Err(bad());
    }
    // Days from the civil date (H. Hinnant's algorithm).
    let (yy, mm) = if mo <= 2 { (y - 1, mo + 9) } else { (y, mo - 3) };
    let era = yy.div_euclid(400);
    let yoe = yy - era * 400;
    let doy = (153 * mm + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Ok((days * 86_400 + h * 3600 + mi * 60 + se) as u64)
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OriginConfig {
    pub lat_deg: f64,
    pub lon_deg: f64,
    #[serde(default)]
    pub alt_m: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OwnConfig {
    /// A JSBSim aircraft: `saa_uav` (ours) or any stock model such as `c172x`.
    #[serde(default = "default_model")]
    pub model: String,
    #[serde(default = "default_lat")]
    pub lat_deg: f64,
    #[serde(default = "default_lon")]
    pub lon_deg: f64,
    /// Height above the WGS-84 ellipsoid, m.
    #[serde(default = "default_alt")]
    pub alt_m: f64,
    #[serde(default)]
    pub heading_deg: f64,
    /// True airspeed, m/s (no wind: also the ground speed).
    #[serde(default = "default_airspeed")]
    pub airspeed_mps: f64,
    /// Trim straight and level with JSBSim's full trim before the run.
    #[serde(default = "default_true")]
    pub trim: bool,
    /// `air` (at alt_m and airspeed_mps, trimmed) or `catapult` (at rest on
    /// the ground at lat/lon, facing heading_deg; launched once the
    /// autopilot arms; the encounter starts where `climb_out` says).
    #[serde(default)]
    pub start: StartKind,
    #[serde(default)]
    pub catapult: CatapultConfig,
    #[serde(default)]
    pub climb_out: Option<ClimbOutConfig>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StartKind {
    #[default]
    Air,
    Catapult,
}

/// `[own.catapult]`: a rail launcher, 10° nose-up, pushing at the CG.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CatapultConfig {
    /// Speed at the end of the stroke, m/s.
    pub speed_mps: f64,
    pub stroke_m: f64,
    /// The ground crew fires this long after the autopilot reports armed, s.
    pub fire_after_armed_s: f64,
    /// Give up if the autopilot has not armed by then (simulated s).
    pub arm_timeout_s: f64,
}

impl Default for CatapultConfig {
    fn default() -> Self {
        Self { speed_mps: 22.0, stroke_m: 5.0, fire_after_armed_s: 3.0, arm_timeout_s: 120.0 }
    }
}

/// `[own.climb_out]`: where the encounter starts after a ground start. The
/// encounter's clock (its intruders' placement, `duration_s`) starts once the
/// own aircraft has held this altitude and course for `settle_s`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClimbOutConfig {
    /// Height above the WGS-84 ellipsoid, m (like own.alt_m).
    pub altitude_m: f64,
    /// Ground course, degrees true.
    pub course_deg: f64,
    #[serde(default = "default_settle_s")]
    pub settle_s: f64,
    #[serde(default = "default_altitude_tolerance_m")]
    pub altitude_tolerance_m: f64,
    #[serde(default = "default_course_tolerance_deg")]
    pub course_tolerance_deg: f64,
    /// The run fails if the encounter has not started by then (simulated s).
    #[serde(default = "default_climb_out_max_s")]
    pub max_s: f64,
}

fn default_settle_s() -> f64 {
    5.0
}
fn default_altitude_tolerance_m() -> f64 {
    15.0
}
fn default_course_tolerance_deg() -> f64 {
    5.0
}
fn default_climb_out_max_s() -> f64 {
    600.0
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntruderConfig {
    #[serde(default)]
    pub name: Option<String>,
    /// Wingspan, m (default: Cessna 172, 11 m).
    #[serde(default = "default_wingspan")]
    pub wingspan_m: f64,
    #[serde(default = "default_length")]
    pub length_m: f64,
    /// Start given as encounter geometry …
    #[serde(default)]
    pub encounter: Option<EncounterConfig>,
    /// … or as an explicit initial state (exactly one of the two).
    #[serde(default)]
    pub initial: Option<InitialStateConfig>,
    #[serde(default, rename = "maneuver")]
    pub maneuvers: Vec<ManeuverConfig>,
}

fn default_wingspan() -> f64 {
    11.0
}
fn default_length() -> f64 {
    8.3
}

/// Encounter geometry, in the terms engineers use: where and when the
/// closest point of approach (CPA) is, assuming both fly straight.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncounterConfig {
    pub time_to_cpa_s: f64,
    /// Horizontal miss distance at CPA, m; positive: the intruder passes on the
    /// own aircraft's right (or ahead of it, when the relative motion is along the wings).
    #[serde(default)]
    pub horizontal_miss_m: f64,
    /// Intruder altitude minus own altitude at CPA, m (positive: above).
    #[serde(default)]
    pub vertical_miss_m: f64,
    /// Intruder horizontal speed, m/s.
    pub speed_mps: f64,
    /// Intruder climb rate, m/s (positive up).
    #[serde(default)]
    pub vertical_speed_mps: f64,
    /// Intruder track, degrees true …
    #[serde(default)]
    pub track_deg: Option<f64>,
    /// … or relative to the own heading (180 = head-on, 90 = crossing left to right) …
    #[serde(default)]
    pub relative_track_deg: Option<f64>,
    /// … or the intruder's relative bearing at the start, clockwise from the
    /// own nose; its track is then solved for (exactly one of the three).
    #[serde(default)]
    pub bearing_deg: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialStateConfig {
    /// Position in the scenario's NED frame, m …
    #[serde(default)]
    pub position_ned_m: Option<[f64; 3]>,
    /// … or geodetic (all three together).
    #[serde(default)]
    pub lat_deg: Option<f64>,
    #[serde(default)]
    pub lon_deg: Option<f64>,
    #[serde(default)]
    pub alt_m: Option<f64>,
    pub velocity_ned_mps: [f64; 3],
}

/// One segment of an intruder's acceleration schedule. Segments may overlap;
/// their accelerations add.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManeuverConfig {
    pub start_s: f64,
    pub duration_s: f64,
    /// Coordinated horizontal turn at constant speed, deg/s (positive: right).
    #[serde(default)]
    pub turn_rate_dps: Option<f64>,
    /// Vertical acceleration, m/s² (positive: up).
    #[serde(default)]
    pub vertical_accel_mps2: Option<f64>,
    /// Acceleration along the horizontal velocity, m/s².
    #[serde(default)]
    pub along_track_accel_mps2: Option<f64>,
    /// A constant NED acceleration, m/s².
    #[serde(default)]
    pub accel_ned_mps2: Option<[f64; 3]>,
}

impl ManeuverConfig {
    /// A segment from `start_s` lasting `duration_s` with no acceleration yet.
    pub fn segment(start_s: f64, duration_s: f64) -> Self {
        Self {
            start_s,
            duration_s,
            turn_rate_dps: None,
            vertical_accel_mps2: None,
            along_track_accel_mps2: None,
            accel_ned_mps2: None,
        }
    }
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsConfig {
    #[serde(default)]
    pub imu: ImuConfig,
    #[serde(default)]
    pub mag: MagConfig,
    #[serde(default)]
    pub baro: BaroConfig,
    #[serde(default)]
    pub pitot: PitotConfig,
    #[serde(default)]
    pub gps: GpsConfig,
}

/// MEMS IMU of the thesis's class (7.1.2). Biases are drawn once per run
/// from N(0, σ); noise is white per sample.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    pub rate_hz: u32,
    pub gyro_noise_dps: f64,
    pub gyro_bias_dps: f64,
    pub accel_noise_mps2: f64,
    pub accel_bias_mps2: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self { rate_hz: 120, gyro_noise_dps: 0.05, gyro_bias_dps: 0.2, accel_noise_mps2: 0.03, accel_bias_mps2: 0.05 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MagConfig {
    pub rate_hz: u32,
    /// Earth field at the site, NED, µT (default: central Europe, ~48 µT, 64° dip).
    pub field_ned_ut: [f64; 3],
    pub noise_ut: f64,
    pub bias_ut: f64,
}

impl Default for MagConfig {
    fn default() -> Self {
        Self { rate_hz: 40, field_ned_ut: [20.6, 1.6, 43.4], noise_ut: 0.2, bias_ut: 0.5 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaroConfig {
    pub rate_hz: u32,
    pub noise_pa: f64,
    pub bias_pa: f64,
}

impl Default for BaroConfig {
    fn default() -> Self {
        Self { rate_hz: 40, noise_pa: 2.0, bias_pa: 10.0 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PitotConfig {
    pub rate_hz: u32,
    pub noise_pa: f64,
    pub bias_pa: f64,
}

impl Default for PitotConfig {
    fn default() -> Self {
        Self { rate_hz: 40, noise_pa: 1.0, bias_pa: 0.5 }
    }
}

/// u-blox LEA-6T class receiver (7.1.2): position error as a first-order
/// Gauss-Markov process, white velocity noise, fixed latency.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GpsConfig {
    pub rate_hz: u32,
    pub latency_s: f64,
    pub horizontal_sigma_m: f64,
    pub vertical_sigma_m: f64,
    pub correlation_time_s: f64,
    pub velocity_sigma_mps: f64,
    pub satellites: u8,
    pub hdop: f64,
}

impl Default for GpsConfig {
    fn default() -> Self {
        Self {
            rate_hz: 5,
            latency_s: 0.1,
            horizontal_sigma_m: 1.5,
            vertical_sigma_m: 3.0,
            correlation_time_s: 60.0,
            velocity_sigma_mps: 0.1,
            satellites: 11,
            hdop: 0.9,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightControllerConfig {
    /// `loopback` (the emulator in process), `serial:PATH[@BAUD]`, `udp:HOST:PORT`,
    /// `slcan:PATH[@BAUD]`; `--fc` overrides it.
    #[serde(default = "default_fc")]
    pub spec: String,
    #[serde(default = "default_fc_rate")]
    pub rate_hz: u32,
    /// Lockstep (a Sync per controller step, answered before the step) or
    /// free-running; default: lockstep, free-running with `--realtime`.
    #[serde(default)]
    pub lockstep: Option<bool>,
    /// Re-send an unanswered Sync after this long, ms.
    #[serde(default = "default_retry_ms")]
    pub retry_ms: f64,
    /// The controller counts as lost after this long without an answer, ms.
    #[serde(default = "default_timeout_ms")]
    pub timeout_ms: f64,
    /// What to fly when it is lost: `hold` (last command), `neutral` (trim), `abort`.
    #[serde(default)]
    pub failsafe: hil_bridge::session::Failsafe,
    /// Fault injection on the link (both directions).
    #[serde(default)]
    pub faults: hil_bridge::faults::FaultConfig,
    /// MAVLink HIL settings (`--fc …,mavlink`).
    #[serde(default)]
    pub mavlink: MavlinkConfig,
    #[serde(default)]
    pub px4: Px4Config,
    /// DroneCAN settings (`--fc slcan:…,dronecan` / `can:…,dronecan`): sensor node ids, actuator mapping.
    #[serde(default)]
    pub dronecan: hil_bridge::dronecan::DroneCanConfig,
    #[serde(default)]
    pub autopilot: AutopilotConfig,
}

/// `[flight_controller.mavlink]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MavlinkConfig {
    /// HIL_ACTUATOR_CONTROLS channels → surfaces: a preset's name
    /// (`px4-control-groups`, `px4-plane`) or a channel table. Default:
    /// `px4-plane` with `px4-sitl:`, `px4-control-groups` otherwise.
    pub mixer: Option<hil_bridge::mav::MixerSetting>,
    /// HIL_STATE_QUATERNION (ground truth) rate; 0 sends none.
    pub state_rate_hz: u32,
    /// The geoid's height above the ellipsoid at the site, m (MAVLink
    /// altitudes are MSL = ellipsoidal height − this).
    pub geoid_height_m: f64,
}

impl Default for MavlinkConfig {
    fn default() -> Self {
        Self { mixer: None, state_rate_hz: 50, geoid_height_m: 0.0 }
    }
}

/// `[flight_controller.px4]`: how `--fc px4-sitl:DIR` starts PX4.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Px4Config {
    /// `PX4_SIM_MODEL`: an airframe of the build by name.
    pub model: String,
    /// A QGroundControl/PX4 parameter file, relative to the scenario's
    /// folder (and inside it); applied over the airframe's defaults.
    pub params: Option<String>,
}

impl Default for Px4Config {
    fn default() -> Self {
        Self { model: "gazebo-classic_plane_catapult".into(), params: None }
    }
}

fn default_retry_ms() -> f64 {
    50.0
}
fn default_timeout_ms() -> f64 {
    1000.0
}

fn default_fc() -> String {
    "loopback".into()
}
fn default_fc_rate() -> u32 {
    120
}

impl Default for FlightControllerConfig {
    fn default() -> Self {
        Self {
            spec: default_fc(),
            rate_hz: default_fc_rate(),
            lockstep: None,
            retry_ms: default_retry_ms(),
            timeout_ms: default_timeout_ms(),
            failsafe: hil_bridge::session::Failsafe::default(),
            faults: hil_bridge::faults::FaultConfig::default(),
            mavlink: MavlinkConfig::default(),
            px4: Px4Config::default(),
            dronecan: hil_bridge::dronecan::DroneCanConfig::default(),
            autopilot: AutopilotConfig::default(),
        }
    }
}

/// One window of scripted guidance: from `start_s` to `end_s` the controller
/// is asked to fly these values (each optional), then to resume its own plan.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuidanceWindow {
    pub start_s: f64,
    pub end_s: f64,
    /// Course over ground, degrees true.
    #[serde(default)]
    pub course_deg: Option<f64>,
    /// Pressure altitude, m.
    #[serde(default)]
    pub altitude_m: Option<f64>,
    /// Calibrated airspeed, m/s.
    #[serde(default)]
    pub airspeed_mps: Option<f64>,
}

/// Separation thresholds: NMAC 500 ft / 100 ft; small-UAS well clear 2000 ft
/// / 250 ft (ASTM F3442, the one pass criteria and `well_clear_lost` use);
/// besides it, two more well-clear definitions are scored per run: RTCA
/// DO-365B's for non-cooperative intruders (a 2200 ft / 450 ft cylinder) and
/// DO-365's Phase I (DMOD 4000 ft, HMD* 4000 ft, τ*_mod 35 s, ZTHR 450 ft).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SeparationCriteria {
    pub nmac_horizontal_m: f64,
    pub nmac_vertical_m: f64,
    pub well_clear_horizontal_m: f64,
    pub well_clear_vertical_m: f64,
    pub noncooperative_horizontal_m: f64,
    pub noncooperative_vertical_m: f64,
    pub phase1_dmod_m: f64,
    pub phase1_hmd_m: f64,
    pub phase1_tau_mod_s: f64,
    pub phase1_zthr_m: f64,
}

impl Default for SeparationCriteria {
    fn default() -> Self {
        const FT: f64 = 0.3048;
        Self {
            nmac_horizontal_m: 500.0 * FT,
            nmac_vertical_m: 100.0 * FT,
            well_clear_horizontal_m: 2000.0 * FT,
            well_clear_vertical_m: 250.0 * FT,
            noncooperative_horizontal_m: 2200.0 * FT,
            noncooperative_vertical_m: 450.0 * FT,
            phase1_dmod_m: 4000.0 * FT,
            phase1_hmd_m: 4000.0 * FT,
            phase1_tau_mod_s: 35.0,
            phase1_zthr_m: 450.0 * FT,
        }
    }
}

/// What a run must achieve to pass (all optional).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PassCriteria {
    pub no_nmac: bool,
    pub no_well_clear_loss: bool,
    pub min_separation_m: Option<f64>,
    /// A run whose flight controller stops answering (a failsafe) passes
    /// only with this set: for scenarios that test the failsafe itself.
    pub allow_controller_loss: bool,
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).map_err(|source| ScenarioError::Read { path: path.to_owned(), source })?;
        Self::parse(&text, path)
    }

    /// Parses and validates scenario text; `path` is only used in messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| locate::from_toml_error(text, path, &e))?;
        scenario.validate().map_err(|(field, message)| locate::from_field(text, path, &field, message))?;
        Ok(scenario)
    }

    /// An error about `field` (a TOML path such as `own.model`) found after
    /// loading, e.g. by JSBSim, located in the scenario text.
    /// A TOML deserialisation error of any file of ours, with file, line and field.
    pub fn toml_error(text: &str, path: &Path, err: &toml::de::Error) -> ScenarioError {
        locate::from_toml_error(text, path, err)
    }

    pub fn error_at(text: &str, path: &Path, field: &str, message: impl Into<String>) -> ScenarioError {
        locate::from_field(text, path, field, message.into())
    }

    /// Semantic checks serde cannot express; the error names the field by its TOML path.
    fn validate(&self) -> std::result::Result<(), (String, String)> {
        let bad = |field: &str, message: String| Err((field.to_owned(), message));
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { bad(field, format!("must be a positive number, got {v}")) }
        };
        let finite = |field: &str, v: f64| {
            if v.is_finite() { Ok(()) } else { bad(field, format!("must be a finite number, got {v}")) }
        };
        if let Some(m) = saa_types::names::file_name_error(&self.name) {
            return bad("name", m);
        }
        positive("duration_s", self.duration_s)?;
        if self.duration_s > 24.0 * 3600.0 {
            return bad("duration_s", format!("{} s is longer than a day", self.duration_s));
        }
        let rate = |field: &str, hz: u32| {
            if (1..=10_000).contains(&hz) { Ok(()) } else { bad(field, format!("must be 1…10000 Hz, got {hz}")) }
        };
        rate("simulation.fdm_rate_hz", self.simulation.fdm_rate_hz)?;
        if let Some(o) = &self.origin {
            latlon("origin", o.lat_deg, o.lon_deg)?;
            finite("origin.alt_m", o.alt_m)?;
        }
        latlon("own", self.own.lat_deg, self.own.lon_deg)?;
        if !(-400.0..=20_000.0).contains(&self.own.alt_m) {
            return bad("own.alt_m", format!("{} m is outside -400…20000 m", self.own.alt_m));
        }
        finite("own.heading_deg", self.own.heading_deg)?;
        if let Err(m) = self.simulation.start_unix_us() {
            return bad("simulation.start_utc", m);
        }
        finite("flight_controller.mavlink.geoid_height_m", self.flight_controller.mavlink.geoid_height_m)?;
        if let Some(p) = &self.flight_controller.px4.params
            && !relative_inside(p)
        {
            return bad(
                "flight_controller.px4.params",
                format!("'{p}' must be a relative path inside the scenario's folder"),
            );
        }
        if self.own.start == StartKind::Catapult {
            let c = &self.own.catapult;
            positive("own.catapult.speed_mps", c.speed_mps)?;
            positive("own.catapult.stroke_m", c.stroke_m)?;
            positive("own.catapult.arm_timeout_s", c.arm_timeout_s)?;
            if !(c.fire_after_armed_s.is_finite() && c.fire_after_armed_s >= 0.0) {
                return bad("own.catapult.fire_after_armed_s", "must be ≥ 0".into());
            }
            let Some(climb) = &self.own.climb_out else {
                return bad("own.start", "a catapult start needs [own.climb_out]: where the encounter starts".into());
            };
            finite("own.climb_out.altitude_m", climb.altitude_m)?;
            finite("own.climb_out.course_deg", climb.course_deg)?;
            positive("own.climb_out.settle_s", climb.settle_s)?;
            positive("own.climb_out.altitude_tolerance_m", climb.altitude_tolerance_m)?;
            positive("own.climb_out.course_tolerance_deg", climb.course_tolerance_deg)?;
            positive("own.climb_out.max_s", climb.max_s)?;
            if climb.altitude_m < self.scene.ground_alt_m + 50.0 {
                return bad("own.climb_out.altitude_m", "must be at least 50 m above scene.ground_alt_m".into());
            }
            if let Some(i) = self.intruders.iter().position(|i| i.encounter.is_none()) {
                return bad(
                    &format!("intruder[{i}]"),
                    "after a catapult start intruders are placed by [intruder.encounter] only (relative to where the encounter starts)"
                        .into(),
                );
            }
        }
        positive("own.airspeed_mps", self.own.airspeed_mps)?;
        if self.own.airspeed_mps > 400.0 {
            return bad(
                "own.airspeed_mps",
                format!("{} m/s is faster than anything here flies", self.own.airspeed_mps),
            );
        }
        if self.own.model.is_empty() || self.own.model.contains(['/', '\\']) {
            return bad("own.model", "must be a JSBSim aircraft name such as saa_uav or c172x".into());
        }
        let prefixed = |table: &str, m: String| {
            let (field, message) = m.split_once(": ").unwrap_or(("", m.as_str()));
            let field = if field.is_empty() { table.to_owned() } else { format!("{table}.{field}") };
            Err((field, message.to_owned()))
        };
        match self.camera.cameras() {
            Err(m) => return prefixed("camera", m),
            Ok(cameras) => {
                for (i, c) in cameras.iter().enumerate() {
                    if let Some(m) = saa_types::names::file_name_error(&c.name) {
                        return bad(&format!("camera.custom[{i}].name"), m);
                    }
                }
            }
        }
        if let Err(m) = self.scene.validate() {
            return prefixed("scene", m);
        }
        if let Err(m) = self.render.sensor.validate() {
            return prefixed("render.sensor", m);
        }
        if let Some((field, message)) = self.vision.check() {
            return bad(&field, message);
        }
        if let Err(m) = self.saa.computer.parse::<saa_computer::external::ComputerSpec>() {
            return bad("saa.computer", m);
        }
        if !(self.saa.timeout_s.is_finite() && self.saa.timeout_s > 0.0 && self.saa.timeout_s <= 3600.0) {
            return bad("saa.timeout_s", format!("must be in (0, 3600] s, got {}", self.saa.timeout_s));
        }
        if let Some(e) = saa_computer::decision::check_avoidance(&self.avoidance) {
            return bad(&format!("avoidance.{}", e.field), e.message);
        }
        if let Some(e) = saa_computer::decision::check_estimator(&self.estimator) {
            return bad(&format!("estimator.{}", e.field), e.message);
        }
        if !(self.render.frames_hz.is_finite() && (0.0..=1000.0).contains(&self.render.frames_hz)) {
            return bad("render.frames_hz", format!("must be 0…1000, got {}", self.render.frames_hz));
        }
        for (i, intr) in self.intruders.iter().enumerate() {
            let f = |name: &str| format!("intruder[{i}].{name}");
            positive(&f("wingspan_m"), intr.wingspan_m)?;
            positive(&f("length_m"), intr.length_m)?;
            match (&intr.encounter, &intr.initial) {
                (Some(_), Some(_)) => {
                    return bad(
                        &f("initial"),
                        "give either [intruder.encounter] or [intruder.initial], not both".into(),
                    );
                }
                (None, None) => {
                    return bad(
                        &format!("intruder[{i}]"),
                        "needs an [intruder.encounter] or an [intruder.initial] table".into(),
                    );
                }
                _ => {}
            }
            if let Some(e) = &intr.encounter {
                let f = |name: &str| format!("intruder[{i}].encounter.{name}");
                positive(&f("time_to_cpa_s"), e.time_to_cpa_s)?;
                positive(&f("speed_mps"), e.speed_mps)?;
                finite(&f("horizontal_miss_m"), e.horizontal_miss_m)?;
                finite(&f("vertical_miss_m"), e.vertical_miss_m)?;
                finite(&f("vertical_speed_mps"), e.vertical_speed_mps)?;
                let given = [e.track_deg, e.relative_track_deg, e.bearing_deg].iter().filter(|v| v.is_some()).count();
                if given != 1 {
                    return bad(
                        &f("track_deg"),
                        "give exactly one of track_deg, relative_track_deg, bearing_deg".into(),
                    );
                }
                for (name, v) in [
                    ("track_deg", e.track_deg),
                    ("relative_track_deg", e.relative_track_deg),
                    ("bearing_deg", e.bearing_deg),
                ] {
                    if let Some(v) = v {
                        finite(&f(name), v)?;
                    }
                }
            }
            if let Some(s) = &intr.initial {
                let f = |name: &str| format!("intruder[{i}].initial.{name}");
                let geo = [s.lat_deg, s.lon_deg, s.alt_m].iter().filter(|v| v.is_some()).count();
                match (s.position_ned_m, geo) {
                    (Some(p), 0) => {
                        if p.iter().any(|v| !v.is_finite()) {
                            return bad(&f("position_ned_m"), "must be three finite numbers".into());
                        }
                    }
                    (None, 3) => {
                        latlon(&format!("intruder[{i}].initial"), s.lat_deg.unwrap_or(0.0), s.lon_deg.unwrap_or(0.0))?
                    }
                    _ => {
                        return bad(&f("position_ned_m"), "give position_ned_m, or lat_deg + lon_deg + alt_m".into());
                    }
                }
                if s.velocity_ned_mps.iter().any(|v| !v.is_finite()) {
                    return bad(&f("velocity_ned_mps"), "must be three finite numbers".into());
                }
            }
            for (j, m) in intr.maneuvers.iter().enumerate() {
                let f = |name: &str| format!("intruder[{i}].maneuver[{j}].{name}");
                if !(m.start_s.is_finite() && m.start_s >= 0.0) {
                    return bad(&f("start_s"), format!("must be ≥ 0, got {}", m.start_s));
                }
                positive(&f("duration_s"), m.duration_s)?;
                let kinds = [
                    m.turn_rate_dps.is_some(),
                    m.vertical_accel_mps2.is_some(),
                    m.along_track_accel_mps2.is_some(),
                    m.accel_ned_mps2.is_some(),
                ];
                if !kinds.iter().any(|k| *k) {
                    return bad(
                        &f("turn_rate_dps"),
                        "a maneuver needs turn_rate_dps, vertical_accel_mps2, along_track_accel_mps2 or accel_ned_mps2"
                            .into(),
                    );
                }
                for (name, v) in [
                    ("turn_rate_dps", m.turn_rate_dps),
                    ("vertical_accel_mps2", m.vertical_accel_mps2),
                    ("along_track_accel_mps2", m.along_track_accel_mps2),
                ] {
                    if let Some(v) = v {
                        finite(&f(name), v)?;
                        if v.abs() > 100.0 {
                            return bad(&f(name), format!("{v} is beyond any aircraft"));
                        }
                    }
                }
                if let Some(a) = m.accel_ned_mps2
                    && a.iter().any(|v| !v.is_finite())
                {
                    return bad(&f("accel_ned_mps2"), "must be three finite numbers".into());
                }
            }
        }
        let s = &self.sensors;
        rate("sensors.imu.rate_hz", s.imu.rate_hz)?;
        rate("sensors.mag.rate_hz", s.mag.rate_hz)?;
        rate("sensors.baro.rate_hz", s.baro.rate_hz)?;
        rate("sensors.pitot.rate_hz", s.pitot.rate_hz)?;
        rate("sensors.gps.rate_hz", s.gps.rate_hz)?;
        for (field, v) in [
            ("sensors.imu.gyro_noise_dps", s.imu.gyro_noise_dps),
            ("sensors.imu.gyro_bias_dps", s.imu.gyro_bias_dps),
            ("sensors.imu.accel_noise_mps2", s.imu.accel_noise_mps2),
            ("sensors.imu.accel_bias_mps2", s.imu.accel_bias_mps2),
            ("sensors.mag.noise_ut", s.mag.noise_ut),
            ("sensors.mag.bias_ut", s.mag.bias_ut),
            ("sensors.baro.noise_pa", s.baro.noise_pa),
            ("sensors.baro.bias_pa", s.baro.bias_pa),
            ("sensors.pitot.noise_pa", s.pitot.noise_pa),
            ("sensors.pitot.bias_pa", s.pitot.bias_pa),
            ("sensors.gps.latency_s", s.gps.latency_s),
            ("sensors.gps.horizontal_sigma_m", s.gps.horizontal_sigma_m),
            ("sensors.gps.vertical_sigma_m", s.gps.vertical_sigma_m),
            ("sensors.gps.velocity_sigma_mps", s.gps.velocity_sigma_mps),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, format!("must be ≥ 0, got {v}"));
            }
        }
        positive("sensors.gps.correlation_time_s", s.gps.correlation_time_s)?;
        if s.gps.latency_s > 2.0 {
            return bad("sensors.gps.latency_s", format!("{} s of latency is not a GPS receiver", s.gps.latency_s));
        }
        if s.mag.field_ned_ut.iter().any(|v| !v.is_finite()) || s.mag.field_ned_ut.iter().all(|v| *v == 0.0) {
            return bad("sensors.mag.field_ned_ut", "must be a finite, non-zero vector".into());
        }
        let fc = &self.flight_controller;
        rate("flight_controller.rate_hz", fc.rate_hz)?;
        if fc.rate_hz > u32::from(u16::MAX) {
            return bad("flight_controller.rate_hz", format!("{} Hz does not fit the protocol's u16", fc.rate_hz));
        }
        if let Err(e) = fc.dronecan.validate() {
            return bad("flight_controller.dronecan", e);
        }
        if let Some(Err(e)) = fc.mavlink.mixer.map(|m| m.mixer().validate()) {
            return bad("flight_controller.mavlink.mixer", e);
        }
        if let Err(e) = hil_bridge::FcSpec::parse(&fc.spec) {
            return bad("flight_controller.spec", e.to_string());
        }
        for (field, v, lo, hi) in
            [("retry_ms", fc.retry_ms, 1.0, 60_000.0), ("timeout_ms", fc.timeout_ms, 1.0, 600_000.0)]
        {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return bad(&format!("flight_controller.{field}"), format!("must be {lo}…{hi} ms, got {v}"));
            }
        }
        if fc.retry_ms > fc.timeout_ms {
            return bad(
                "flight_controller.retry_ms",
                format!("{} ms is longer than timeout_ms = {} ms", fc.retry_ms, fc.timeout_ms),
            );
        }
        if let Err((field, message)) = fc.faults.validate() {
            return bad(&format!("flight_controller.faults.{field}"), message);
        }
        for (i, g) in self.guidance.iter().enumerate() {
            let f = |name: &str| format!("guidance[{i}].{name}");
            if !(g.start_s.is_finite() && g.start_s >= 0.0) {
                return bad(&f("start_s"), format!("must be ≥ 0, got {}", g.start_s));
            }
            if !(g.end_s.is_finite() && g.end_s > g.start_s) {
                return bad(&f("end_s"), format!("must be after start_s, got {}", g.end_s));
            }
            if g.course_deg.is_none() && g.altitude_m.is_none() && g.airspeed_mps.is_none() {
                return bad(&f("course_deg"), "give course_deg, altitude_m and/or airspeed_mps".into());
            }
            for (name, v) in
                [("course_deg", g.course_deg), ("altitude_m", g.altitude_m), ("airspeed_mps", g.airspeed_mps)]
            {
                if let Some(v) = v {
                    finite(&f(name), v)?;
                }
            }
            if let Some(v) = g.airspeed_mps {
                positive(&f("airspeed_mps"), v)?;
            }
        }
        let c = &self.criteria;
        for (field, v) in [
            ("criteria.nmac_horizontal_m", c.nmac_horizontal_m),
            ("criteria.nmac_vertical_m", c.nmac_vertical_m),
            ("criteria.well_clear_horizontal_m", c.well_clear_horizontal_m),
            ("criteria.well_clear_vertical_m", c.well_clear_vertical_m),
            ("criteria.noncooperative_horizontal_m", c.noncooperative_horizontal_m),
            ("criteria.noncooperative_vertical_m", c.noncooperative_vertical_m),
            ("criteria.phase1_dmod_m", c.phase1_dmod_m),
            ("criteria.phase1_hmd_m", c.phase1_hmd_m),
            ("criteria.phase1_tau_mod_s", c.phase1_tau_mod_s),
            ("criteria.phase1_zthr_m", c.phase1_zthr_m),
        ] {
            positive(field, v)?;
        }
        if let Some(v) = self.pass.min_separation_m {
            positive("pass.min_separation_m", v)?;
        }
        Ok(())
    }
}

fn latlon(table: &str, lat: f64, lon: f64) -> std::result::Result<(), (String, String)> {
    if !(lat.is_finite() && (-90.0..=90.0).contains(&lat)) {
        return Err((format!("{table}.lat_deg"), format!("must be within ±90°, got {lat}")));
    }
    if !(lon.is_finite() && (-180.0..=360.0).contains(&lon)) {
        return Err((format!("{table}.lon_deg"), format!("must be within -180…360°, got {lon}")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "t"
duration_s = 10
[own]
airspeed_mps = 30
[[intruder]]
[intruder.encounter]
time_to_cpa_s = 20
speed_mps = 60
relative_track_deg = 180
"#;

    fn err(text: &str) -> (usize, Option<String>, String) {
        match Scenario::parse(text, Path::new("s.toml")).unwrap_err() {
            ScenarioError::Invalid { line, field, message, .. } => (line, field, message),
            other => panic!("{other}"),
        }
    }

    #[test]
    fn a_name_that_leaves_the_out_folder_is_refused() {
        let text = GOOD.replacen("name = \"t\"", "name = \"../../escape\"", 1);
        let (_, field, message) = err(&text);
        assert_eq!(field.as_deref(), Some("name"), "{message}");
        assert!(message.contains("not allowed"), "{message}");
    }

    #[test]
    fn a_good_scenario_parses_with_defaults() {
        let s = Scenario::parse(GOOD, Path::new("s.toml")).unwrap();
        assert_eq!(s.own.model, "saa_uav");
        assert_eq!(s.seed, 1);
        assert_eq!(s.intruders[0].wingspan_m, 11.0);
        assert_eq!(s.sensors.gps.rate_hz, 5);
        assert!((s.criteria.nmac_horizontal_m - 152.4).abs() < 1e-9);
    }

    #[test]
    fn unknown_fields_name_file_line_and_field() {
        let text = GOOD.replace("airspeed_mps = 30", "airspeed_mps = 30\nairsped = 3");
        let (line, field, message) = err(&text);
        assert_eq!(line, 6);
        assert_eq!(field.as_deref(), Some("own.airsped"));
        assert!(message.contains("unknown field"), "{message}");
        let e = Scenario::parse(&text, Path::new("dir/s.toml")).unwrap_err().to_string();
        assert!(e.starts_with("dir/s.toml:6:"), "{e}");
    }

    #[test]
    fn wrong_types_name_the_field() {
        let (line, field, message) = err(&GOOD.replace("speed_mps = 60", "speed_mps = \"fast\""));
        assert_eq!(line, 9);
        assert_eq!(field.as_deref(), Some("intruder[0].encounter.speed_mps"));
        assert!(message.contains("invalid type"), "{message}");
    }

    #[test]
    fn bad_values_name_the_field() {
        let (line, field, _) = err(&GOOD.replace("airspeed_mps = 30", "airspeed_mps = -30"));
        assert_eq!((line, field.as_deref()), (5, Some("own.airspeed_mps")));
        let (_, field, message) =
            err(&GOOD.replace("relative_track_deg = 180", "relative_track_deg = 180\ntrack_deg = 3"));
        assert_eq!(field.as_deref(), Some("intruder[0].encounter.track_deg"));
        assert!(message.contains("exactly one"), "{message}");
        let (_, field, _) = err(&GOOD.replace("duration_s = 10", "duration_s = 0"));
        assert_eq!(field.as_deref(), Some("duration_s"));
        let (_, field, _) = err(&format!("{GOOD}[sensors.gps]\nrate_hz = 0\n"));
        assert_eq!(field.as_deref(), Some("sensors.gps.rate_hz"));
    }

    #[test]
    fn missing_fields_and_syntax_errors_are_located() {
        let (_, field, message) = err(&GOOD.replace("speed_mps = 60\n", ""));
        assert_eq!(field.as_deref(), Some("intruder[0].encounter.speed_mps"));
        assert!(message.contains("missing field"), "{message}");
        let (line, _, _) = err("name = \"t\"\nduration_s = 10\n[own\n");
        assert_eq!(line, 3);
    }

    #[test]
    fn shipped_scenarios_all_load() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 4, "expected the shipped scenarios in {}", dir.display());
    }

    #[test]
    fn utc_start_times_become_unix_seconds() {
        // Reference values from `date -u -d ... +%s`.
        assert_eq!(parse_utc_unix_s("1970-01-01T00:00:00Z"), Ok(0));
        assert_eq!(parse_utc_unix_s("2000-03-01T00:00:00Z"), Ok(951_868_800));
        assert_eq!(parse_utc_unix_s("2026-06-21T10:00:00Z"), Ok(1_782_036_000));
        assert_eq!(parse_utc_unix_s("2024-02-29T23:59:59Z"), Ok(1_709_251_199));
        for bad in ["2023-02-29T00:00:00Z", "2026-06-21 10:00:00Z", "2026-06-21T24:00:00Z", "2026-6-21T10:00:00Z"] {
            assert!(parse_utc_unix_s(bad).is_err(), "{bad}");
        }
        assert!(relative_inside("px4/saa_uav.params"));
        assert!(!relative_inside("../aircraft/x.params") && !relative_inside("/etc/passwd") && !relative_inside(""));
    }
}
