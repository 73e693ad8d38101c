//! What a crashed run's summary can still say, rebuilt from its recovered
//! telemetry: the scenario (its text is in the run metadata), how far it got,
//! and the separation figures — minima, NMAC, loss of well clear under every
//! definition — scored again from the logged truth with the scenario's own
//! criteria, the way the run scores them. The verdict is FAIL: the run did
//! not finish. What only the finished run knows (vision, estimator, link,
//! timing, the telemetry hash) is not guessed at.
//!
//! Written as `summary.recovered.json`, never over a `summary.json`.

use crate::error::{Result, SimError};
use crate::metrics::{OverallSeparation, Separation, WellClearLoss};
use crate::scenario::Scenario;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Serialize)]
pub struct RecoveredSummary {
    /// Always true: a summary rebuilt from a crashed run's telemetry.
    pub recovered: bool,
    pub scenario: String,
    pub seed: u64,
    /// The scenario's duration, and the simulation time the telemetry reaches.
    pub duration_s: f64,
    pub simulated_s: f64,
    pub min_separation_3d_m: Option<f64>,
    pub min_separation_3d_t_s: Option<f64>,
    pub min_separation_horizontal_m: Option<f64>,
    pub min_separation_vertical_m: Option<f64>,
    pub nmac: bool,
    pub well_clear_lost: bool,
    pub well_clear: Vec<WellClearLoss>,
    pub intruders: Vec<Separation>,
    pub passed: bool,
    pub failures: Vec<String>,
    pub telemetry: PathBuf,
}

#[derive(Deserialize)]
struct Truth {
    t_s: f64,
    pos_ned_m: [f64; 3],
    vel_ned_mps: [f64; 3],
}

#[derive(Deserialize)]
struct IntruderTruth {
    name: String,
    pos_ned_m: [f64; 3],
    vel_ned_mps: [f64; 3],
}

#[derive(Deserialize)]
struct Intruders {
    intruders: Vec<IntruderTruth>,
}

/// Rebuilds what it can from a complete (recovered) telemetry file; None
/// when the file has no run metadata to say what was flown.
pub fn rebuild(telemetry: &Path) -> Result<Option<RecoveredSummary>> {
    let log = crate::telemetry::read_log(telemetry)?;
    let (Some(text), Some(seed)) = (log.metadata.get("scenario_toml"), log.metadata.get("seed")) else {
        return Ok(None);
    };
    let seed = seed.parse::<u64>().map_err(|e| SimError::Telemetry(format!("run metadata seed {seed:?}: {e}")))?;
    let scenario = Scenario::parse(text, &telemetry.with_file_name("scenario.toml (from the run metadata)"))?;
    let mut own_at: HashMap<u64, Truth> = HashMap::new();
    for m in log.topic::<Truth>("/own/truth") {
        let (t, truth) = m?;
        own_at.insert(t, truth);
    }
    let mut separations: Vec<Separation> = Vec::new();
    let mut simulated_s: f64 = own_at.values().map(|t| t.t_s).fold(0.0, f64::max);
    for m in log.topic::<Intruders>("/intruders/truth") {
        let (t, intruders) = m?;
        // Both truths are written on the same FDM step, with the same log time.
        let Some(own) = own_at.get(&t) else { continue };
        let own_state = (Vector3::from(own.pos_ned_m), Vector3::from(own.vel_ned_mps));
        for i in intruders.intruders {
            let k = match separations.iter().position(|s| s.intruder == i.name) {
                Some(k) => k,
                None => {
                    separations.push(Separation::new(i.name.clone()));
                    separations.len() - 1
                }
            };
            let intruder = (Vector3::from(i.pos_ned_m), Vector3::from(i.vel_ned_mps));
            separations[k].update(own.t_s, own_state, intruder, &scenario.criteria);
        }
        simulated_s = simulated_s.max(own.t_s);
    }
    Ok(Some(summarise(&scenario, seed, simulated_s, separations, telemetry)))
}

fn summarise(
    scenario: &Scenario,
    seed: u64,
    simulated_s: f64,
    separations: Vec<Separation>,
    telemetry: &Path,
) -> RecoveredSummary {
    let OverallSeparation {
        min_3d: min3d,
        min_horizontal: minh,
        min_vertical: minv,
        nmac,
        well_clear_lost,
        well_clear,
    } = OverallSeparation::of(&separations);
    let pass = &scenario.pass;
    let mut failures = vec![format!(
        "the run did not finish: its telemetry ends at t = {simulated_s:.2} s of {} s",
        scenario.duration_s
    )];
    if pass.no_nmac && nmac {
        failures.push("NMAC: the aircraft came within the NMAC cylinder (pass.no_nmac)".to_owned());
    }
    if pass.no_well_clear_loss && well_clear_lost {
        failures.push("well clear was lost (pass.no_well_clear_loss)".to_owned());
    }
    if let (Some(limit), Some((min, _))) = (pass.min_separation_m, min3d)
        && min < limit
    {
        failures.push(format!("minimum separation {min:.1} m is below pass.min_separation_m = {limit} m"));
    }
    RecoveredSummary {
        recovered: true,
        scenario: scenario.name.clone(),
        seed,
        duration_s: scenario.duration_s,
        simulated_s,
        min_separation_3d_m: min3d.map(|m| m.0),
        min_separation_3d_t_s: min3d.map(|m| m.1),
        min_separation_horizontal_m: minh.map(|m| m.0),
        min_separation_vertical_m: minv.map(|m| m.0),
        nmac,
        well_clear_lost,
        well_clear,
        intruders: separations,
        passed: false,
        failures,
        telemetry: telemetry.to_owned(),
    }
}

/// `summary.recovered.json` in the recovered file's folder.
pub fn write(summary: &RecoveredSummary, dir: &Path) -> Result<PathBuf> {
    let path = dir.join("summary.recovered.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| SimError::Telemetry(e.to_string()))?;
    std::fs::write(&path, text + "\n").map_err(|source| SimError::Io { path: path.clone(), source })?;
    Ok(path)
}
