//! FDM steps per second through our FFI: saa_uav trimmed at 30 m/s, 1000 m,
//! then `run()` in a tight loop. `bench/fdm_steps_wheel.py` does the same with
//! the JSBSim Python wheel; `scripts/bench-core` runs both and prints the ratio.
//!
//! Prints one JSON line: {"impl":"ffi","steps":N,"repeats":R,"steps_per_s_median":…,"steps_per_s_all":[…]}

use jsbsim::{Fdm, TrimMode};
use std::time::Instant;

fn trimmed(root: &std::path::Path) -> Fdm {
    let mut fdm = Fdm::with_model(root, "saa_uav").expect("saa_uav loads");
    fdm.set_dt(1.0 / 120.0).unwrap();
    fdm.set_by_name("ic/lat-geod-deg", 47.4734).unwrap();
    fdm.set_by_name("ic/long-gc-deg", 19.0603).unwrap();
    fdm.set_by_name("ic/h-sl-ft", 1000.0 / 0.3048).unwrap();
    fdm.set_by_name("ic/vt-kts", 30.0 / 0.514_444).unwrap();
    fdm.run_ic().unwrap();
    fdm.set_by_name("propulsion/set-running", -1.0).unwrap();
    fdm.trim(TrimMode::Full).unwrap();
    fdm
}

#[allow(clippy::disallowed_methods)] // a benchmark measures wall time
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str, default: usize| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let steps = arg("--steps", 36_000);
    let repeats = arg("--repeats", 5);
    let root = jsbsim::data::default_root().unwrap();
    let mut rates = Vec::new();
    for _ in 0..repeats {
        let mut fdm = trimmed(&root);
        let start = Instant::now();
        for _ in 0..steps {
            fdm.run().unwrap();
        }
        rates.push(steps as f64 / start.elapsed().as_secs_f64());
    }
    let mut sorted = rates.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    println!(
        "{{\"impl\":\"ffi\",\"steps\":{steps},\"repeats\":{repeats},\"steps_per_s_median\":{median:.1},\"steps_per_s_all\":{rates:?}}}"
    );
}
