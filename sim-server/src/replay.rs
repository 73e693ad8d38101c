//! Open-loop replay of a run's log through JSBSim: the logged initialisation,
//! then the logged FDM inputs step by step, compared with the logged truth.
//! A faithful FFI and a complete log reproduce the trajectory bit for bit.

use crate::error::{Result, SimError};
use crate::own_aircraft::InitOp;
use crate::telemetry::LogContents;
use jsbsim::{Fdm, TrimMode};
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Debug, Deserialize)]
struct FdmInputs {
    step: u64,
    values: Vec<f64>,
}

#[derive(Debug, Deserialize)]
struct Truth {
    lat_deg: f64,
    lon_deg: f64,
    alt_m: f64,
    euler_rad: [f64; 3],
}

/// How closely the replay matched the log.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    pub steps: u64,
    /// Every compared value equal to the last bit.
    pub bit_exact: bool,
    pub max_position_error_m: f64,
    pub max_attitude_error_rad: f64,
}

fn meta<'a>(log: &'a LogContents, key: &str) -> Result<&'a str> {
    log.metadata
        .get(key)
        .map(String::as_str)
        .ok_or_else(|| SimError::Telemetry(format!("the log has no '{key}' metadata")))
}

/// Replays `log` through a fresh FDM on the JSBSim data at `root`.
pub fn replay(log: &LogContents, root: &Path) -> Result<ReplayReport> {
    let bad = |what: &str, e: serde_json::Error| SimError::Telemetry(format!("{what}: {e}"));
    let model = meta(log, "model")?;
    let dt_s: f64 = serde_json::from_str(meta(log, "fdm_dt_s")?).map_err(|e| bad("fdm_dt_s", e))?;
    let init: Vec<InitOp> = serde_json::from_str(meta(log, "init_ops")?).map_err(|e| bad("init_ops", e))?;
    let inputs: Vec<String> = serde_json::from_str(meta(log, "fdm_inputs")?).map_err(|e| bad("fdm_inputs", e))?;

    let mut fdm = Fdm::with_model(root, model)?;
    fdm.set_dt(dt_s)?;
    for op in &init {
        match op {
            InitOp::Set { property, value } => fdm.set_by_name(property, *value)?,
            InitOp::RunIc => fdm.run_ic()?,
            InitOp::Trim { mode } => fdm.trim(match mode {
                0 => TrimMode::Longitudinal,
                2 => TrimMode::Ground,
                _ => TrimMode::Full,
            })?,
        }
    }
    let input_props = inputs.iter().map(|n| fdm.property(n)).collect::<jsbsim::Result<Vec<_>>>()?;
    // The same properties and unit conversions as the run's truth record.
    let read = [
        "position/lat-geod-rad",
        "position/long-gc-rad",
        "position/geod-alt-ft",
        "attitude/phi-rad",
        "attitude/theta-rad",
        "attitude/psi-rad",
    ]
    .map(|n| fdm.property(n));
    let read = read.into_iter().collect::<jsbsim::Result<Vec<_>>>()?;

    let truths = log.topic::<Truth>("/own/truth").collect::<Result<Vec<_>>>()?;
    let steps = log.topic::<FdmInputs>("/fdm/inputs").collect::<Result<Vec<_>>>()?;
    if truths.len() != steps.len() + 1 {
        return Err(SimError::Telemetry(format!(
            "{} truth records for {} steps: the log is incomplete",
            truths.len(),
            steps.len()
        )));
    }
    let mut report = ReplayReport { steps: 0, bit_exact: true, max_position_error_m: 0.0, max_attitude_error_rad: 0.0 };
    let mut values = vec![0.0; read.len()];
    for (k, (_, truth)) in truths.iter().enumerate() {
        fdm.get_many(&read, &mut values)?;
        let [lat_rad, lon_rad, alt_ft, phi, theta, psi] =
            [values[0], values[1], values[2], values[3], values[4], values[5]];
        let (lat, lon, alt) = (lat_rad.to_degrees(), lon_rad.to_degrees(), alt_ft * saa_types::FT_TO_M);
        let exact =
            lat == truth.lat_deg && lon == truth.lon_deg && alt == truth.alt_m && [phi, theta, psi] == truth.euler_rad;
        report.bit_exact &= exact;
        let dn = (lat - truth.lat_deg).to_radians() * 6_371_000.0;
        let de = (lon - truth.lon_deg).to_radians() * 6_371_000.0 * truth.lat_deg.to_radians().cos();
        let dpos = (dn * dn + de * de + (alt - truth.alt_m).powi(2)).sqrt();
        report.max_position_error_m = report.max_position_error_m.max(dpos);
        let datt = (0..3)
            .map(|i| {
                let d = [phi, theta, psi][i] - truth.euler_rad[i];
                (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
            })
            .fold(0.0f64, |m, d| m.max(d.abs()));
        report.max_attitude_error_rad = report.max_attitude_error_rad.max(datt);
        if let Some((_, step)) = steps.get(k) {
            if step.step != k as u64 || step.values.len() != input_props.len() {
                return Err(SimError::Telemetry(format!("FDM input record {k} is malformed")));
            }
            for (p, v) in input_props.iter().zip(&step.values) {
                fdm.set(*p, *v)?;
            }
            fdm.run()?;
            report.steps += 1;
        }
    }
    Ok(report)
}
