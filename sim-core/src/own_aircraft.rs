//! The own aircraft: one JSBSim FDM, its initial conditions and trim, the
//! truth it exposes each step, and the actuator inputs the controller drives.

use crate::error::{Result, SimError};
use crate::scenario::{OwnConfig, StartKind};
use jsbsim::{Fdm, Property, TrimMode};
use nalgebra::Vector3;
use saa_types::{ActuatorCommand, FT_TO_M, Geodetic, KT_TO_MPS, LocalFrame, M_TO_FT, PSF_TO_PA, SLUG_FT3_TO_KG_M3};
use serde::Serialize;
use std::path::Path;

/// One step of the initialisation sequence, recorded so a replay (our FFI or
/// the JSBSim Python wheel) can repeat it exactly.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum InitOp {
    Set { property: String, value: f64 },
    RunIc,
    Trim { mode: i32 },
}

/// The true state of the own aircraft at one instant (SI, NED origin frame).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct OwnTruth {
    pub t_s: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Height above the WGS-84 ellipsoid, m.
    pub alt_m: f64,
    pub pos_ned_m: [f64; 3],
    pub vel_ned_mps: [f64; 3],
    /// Roll, pitch, yaw relative to the local NED axes at the aircraft, rad.
    pub euler_rad: [f64; 3],
    /// Body rates relative to the earth, rad/s.
    pub rates_body_radps: [f64; 3],
    /// Body rates relative to inertial space (what a gyro senses), rad/s.
    pub inertial_rates_body_radps: [f64; 3],
    /// Specific force at the IMU (EYEPOINT), body axes, m/s².
    pub specific_force_body_mps2: [f64; 3],
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub tas_mps: f64,
    pub cas_mps: f64,
    pub mach: f64,
    pub static_pa: f64,
    pub temperature_k: f64,
    pub density_kgm3: f64,
    /// Surface deflections (elevator, aileron, rudder), rad, and throttle position.
    pub elevator_rad: f64,
    pub aileron_rad: f64,
    pub rudder_rad: f64,
    pub throttle_pos: f64,
}

/// Properties read every step, in the order `read_truth` unpacks them.
const TRUTH_PROPERTIES: &[&str] = &[
    "simulation/sim-time-sec",
    "position/lat-geod-rad",
    "position/long-gc-rad",
    "position/geod-alt-ft",
    "velocities/v-north-fps",
    "velocities/v-east-fps",
    "velocities/v-down-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "velocities/pi-rad_sec",
    "velocities/qi-rad_sec",
    "velocities/ri-rad_sec",
    "accelerations/a-pilot-x-ft_sec2",
    "accelerations/a-pilot-y-ft_sec2",
    "accelerations/a-pilot-z-ft_sec2",
    "aero/alpha-rad",
    "aero/beta-rad",
    "velocities/vt-fps",
    "velocities/vc-kts",
    "velocities/mach",
    "atmosphere/P-psf",
    "atmosphere/T-R",
    "atmosphere/rho-slugs_ft3",
    "fcs/elevator-pos-rad",
    "fcs/left-aileron-pos-rad",
    "fcs/rudder-pos-rad",
    "fcs/throttle-pos-norm",
];

/// The JSBSim own aircraft.
#[derive(Debug)]
pub struct OwnAircraft {
    fdm: Fdm,
    frame: LocalFrame,
    truth_props: Vec<Property>,
    truth_buf: Vec<f64>,
    input_props: Vec<Property>,
    input_names: Vec<String>,
    init_ops: Vec<InitOp>,
    dt_s: f64,
    catapult: Option<Property>,
}

/// Where the CG rests above the ground on the skids, m.
pub const GROUND_CG_HEIGHT_M: f64 = 0.16;
const CATAPULT_PROPERTY: &str = "external_reactions/catapult/magnitude";
const N_TO_LBF: f64 = 1.0 / 4.448_221_615_260_5;

impl OwnAircraft {
    /// Loads the model, applies the initial conditions and trims (if asked).
    /// A catapult start puts it at rest on the ground (`ground_alt_m`, the
    /// height of the terrain above the ellipsoid) instead.
    pub fn new(root: &Path, cfg: &OwnConfig, frame: LocalFrame, dt_s: f64, ground_alt_m: f64) -> Result<Self> {
        let mut fdm = Fdm::with_model(root, &cfg.model)?;
        fdm.set_dt(dt_s)?;
        let mut init_ops = Vec::new();
        let on_ground = cfg.start == StartKind::Catapult;
        let ground = [
            ("ic/lat-geod-deg", cfg.lat_deg),
            ("ic/long-gc-deg", cfg.lon_deg),
            ("ic/terrain-elevation-ft", ground_alt_m * M_TO_FT),
            // The skids are 0.15 m below the CG: resting, barely loaded.
            ("ic/h-sl-ft", (ground_alt_m + GROUND_CG_HEIGHT_M) * M_TO_FT),
            ("ic/psi-true-deg", cfg.heading_deg.rem_euclid(360.0)),
            ("ic/vt-kts", 0.0),
            ("ic/phi-deg", 0.0),
            ("ic/theta-deg", 0.0),
        ];
        let air = [
            ("ic/lat-geod-deg", cfg.lat_deg),
            ("ic/long-gc-deg", cfg.lon_deg),
            // JSBSim measures h-sl from the WGS-84 ellipsoid (equal to the geodetic
            // height to a few mm), and ic/geod-alt-ft is read-only.
            ("ic/h-sl-ft", cfg.alt_m * M_TO_FT),
            ("ic/psi-true-deg", cfg.heading_deg.rem_euclid(360.0)),
            ("ic/vt-kts", cfg.airspeed_mps / KT_TO_MPS),
            ("ic/phi-deg", 0.0),
            ("ic/gamma-deg", 0.0),
        ];
        let ic: &[(&str, f64)] = if on_ground { &ground } else { &air };
        for &(property, value) in ic {
            fdm.set_by_name(property, value)?;
            init_ops.push(InitOp::Set { property: property.into(), value });
        }
        fdm.run_ic()?;
        init_ops.push(InitOp::RunIc);
        fdm.set_by_name("propulsion/set-running", -1.0)?;
        init_ops.push(InitOp::Set { property: "propulsion/set-running".into(), value: -1.0 });
        if cfg.trim && !on_ground {
            fdm.trim(TrimMode::Full).map_err(|e| SimError::Field {
                field: "own.airspeed_mps".into(),
                message: format!(
                    "cannot trim '{}' straight and level at {} m/s and {} m ({e}); change own.airspeed_mps or own.alt_m, or set own.trim = false",
                    cfg.model, cfg.airspeed_mps, cfg.alt_m
                ),
            })?;
            init_ops.push(InitOp::Trim { mode: TrimMode::Full as i32 });
        }

        let truth_props = TRUTH_PROPERTIES.iter().map(|p| fdm.property(p)).collect::<jsbsim::Result<Vec<_>>>()?;
        let mut input_names: Vec<String> =
            ["fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/rudder-cmd-norm"].map(String::from).to_vec();
        // One throttle per engine: a stock twin gets both.
        for i in 0..16 {
            let name = format!("fcs/throttle-cmd-norm[{i}]");
            if fdm.has_property(&name)? {
                input_names.push(name);
            } else {
                break;
            }
        }
        if input_names.len() == 3 {
            return Err(SimError::Setup(format!(
                "aircraft '{}' has no engine (no fcs/throttle-cmd-norm[0])",
                cfg.model
            )));
        }
        let input_props = input_names.iter().map(|p| fdm.property(p)).collect::<jsbsim::Result<Vec<_>>>()?;
        let truth_buf = vec![0.0; truth_props.len()];
        let catapult = match on_ground {
            true if fdm.has_property(CATAPULT_PROPERTY)? => Some(fdm.property(CATAPULT_PROPERTY)?),
            true => {
                return Err(SimError::Field {
                    field: "own.start".into(),
                    message: format!(
                        "aircraft '{}' has no catapult (external_reactions/catapult): it cannot start on the ground",
                        cfg.model
                    ),
                });
            }
            false => None,
        };
        Ok(Self { fdm, frame, truth_props, truth_buf, input_props, input_names, init_ops, dt_s, catapult })
    }

    pub fn model(&self) -> &str {
        self.fdm.model().unwrap_or("")
    }

    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    pub fn init_ops(&self) -> &[InitOp] {
        &self.init_ops
    }

    /// The JSBSim properties written each step, in the order of [`OwnAircraft::apply`]'s output.
    pub fn input_names(&self) -> &[String] {
        &self.input_names
    }

    /// The actuator state after trim: where the flight controller takes over.
    pub fn initial_command(&mut self) -> Result<ActuatorCommand> {
        Ok(ActuatorCommand {
            aileron: self.fdm.get(self.input_props[0])?,
            elevator: self.fdm.get(self.input_props[1])?,
            rudder: self.fdm.get(self.input_props[2])?,
            throttle: self.fdm.get(self.input_props[3])?,
        })
    }

    /// Reads the whole truth state in one FFI crossing.
    pub fn truth(&mut self) -> Result<OwnTruth> {
        self.fdm.get_many(&self.truth_props, &mut self.truth_buf)?;
        let v = &self.truth_buf;
        // alpha and beta are undefined at rest; everything else must be a number.
        if let Some(k) = (0..v.len()).find(|&k| !v[k].is_finite() && !(19..=20).contains(&k)) {
            return Err(SimError::Diverged { t_s: v[0], property: TRUTH_PROPERTIES[k] });
        }
        let geo = Geodetic { lat_rad: v[1], lon_rad: v[2], alt_m: v[3] * FT_TO_M };
        let pos = self.frame.to_ned(geo);
        // Velocity in the aircraft's local NED, rotated into the origin's NED axes.
        let vel_local = Vector3::new(v[4], v[5], v[6]) * FT_TO_M;
        let vel = self.frame.origin_ned_from_local_ned(geo) * vel_local;
        Ok(OwnTruth {
            t_s: v[0],
            lat_deg: geo.lat_rad.to_degrees(),
            lon_deg: geo.lon_rad.to_degrees(),
            alt_m: geo.alt_m,
            pos_ned_m: pos.into(),
            vel_ned_mps: vel.into(),
            euler_rad: [v[7], v[8], v[9]],
            rates_body_radps: [v[10], v[11], v[12]],
            inertial_rates_body_radps: [v[13], v[14], v[15]],
            specific_force_body_mps2: [v[16] * FT_TO_M, v[17] * FT_TO_M, v[18] * FT_TO_M],
            alpha_rad: v[19],
            beta_rad: v[20],
            tas_mps: v[21] * FT_TO_M,
            cas_mps: v[22] * KT_TO_MPS,
            mach: v[23],
            static_pa: v[24] * PSF_TO_PA,
            temperature_k: v[25] / 1.8,
            density_kgm3: v[26] * SLUG_FT3_TO_KG_M3,
            elevator_rad: v[27],
            aileron_rad: v[28],
            rudder_rad: v[29],
            throttle_pos: v[30],
        })
    }

    /// Writes the controller's commands into the FDM; returns the exact values
    /// written (in [`OwnAircraft::input_names`] order) for the telemetry log.
    pub fn apply(&mut self, cmd: &ActuatorCommand) -> Result<Vec<f64>> {
        let cmd = cmd.clamped();
        let mut written = Vec::with_capacity(self.input_props.len());
        for (i, p) in self.input_props.iter().enumerate() {
            let value = match i {
                0 => cmd.aileron,
                1 => cmd.elevator,
                2 => cmd.rudder,
                _ => cmd.throttle,
            };
            self.fdm.set(*p, value)?;
            written.push(value);
        }
        Ok(written)
    }

    /// The catapult's push along its rail, N (0 once the stroke is over).
    pub fn set_catapult_force_n(&mut self, force_n: f64) -> Result<()> {
        if let Some(p) = self.catapult {
            self.fdm.set(p, force_n * N_TO_LBF)?;
        }
        Ok(())
    }

    /// The aircraft's mass, kg.
    pub fn mass_kg(&mut self) -> Result<f64> {
        Ok(self.fdm.get_by_name("inertia/mass-slugs")? * 14.593_902_937_206_4)
    }

    /// The wing span, m (JSBSim's `metrics/bw-ft`).
    pub fn wingspan_m(&mut self) -> Result<f64> {
        Ok(self.fdm.get_by_name("metrics/bw-ft")? * 0.3048)
    }

    /// Advances one FDM step.
    pub fn step(&mut self) -> Result<()> {
        if self.fdm.run()? {
            Ok(())
        } else {
            Err(SimError::Setup("JSBSim stopped the simulation (simulation/terminate)".into()))
        }
    }
}
