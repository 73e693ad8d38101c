//! The saa-hil application on the simulation core (`sim-core`): the
//! `saa-sim` command line (src/main.rs), `saa-sim serve`, suites and
//! campaigns, encounter sets, reports, the experiments and the offline tools
//! (detect, replay). The core's modules are re-exported under their names.

pub mod attitude_experiment;
pub mod builtin_computer;
pub mod campaign;
pub mod detect;
pub mod encounters;
pub mod mitll;
pub mod replay;
pub mod report;
pub mod rotation_experiment;
pub mod serve;
pub mod suite;
pub mod svg_plot;

pub use sim_core::{ComputerSpec, RunOptions, Sim, Tick};
pub use sim_core::{
    Result, Scenario, SimError, camera_rotation, camera_stage, clock, error, foxglove_live, foxglove_views, frames,
    intruder, launch, live, measured, metrics, own_aircraft, progress, px4_flight, recover, recovered_summary, runner,
    saa, scenario, sensors, summary, telemetry, vision,
};

use std::path::Path;

/// Runs one scenario to the end: `summary.json` and `telemetry.mcap` into
/// `opts.out_dir` (the core's run), then `report.html` beside them (a view of
/// those files: a failure to make it costs the run nothing).
pub async fn run(
    scenario_path: &Path,
    scenario_text: &str,
    scenario: &Scenario,
    opts: &RunOptions,
) -> Result<summary::Summary> {
    let summary = sim_core::run(scenario_path, scenario_text, scenario, opts).await?;
    if let Err(e) = report::write_run_report(&opts.out_dir, &summary) {
        tracing::warn!("report.html: {e}");
    }
    Ok(summary)
}
