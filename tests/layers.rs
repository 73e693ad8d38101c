//! The layering of the workspace, as `cargo metadata` sees it: the SAA
//! computer and the algorithm crates do not reach the simulation core, the
//! renderer, JSBSim or the flight-controller side, and the simulation core
//! does not reach the application.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// Every workspace crate and the workspace crates it depends on (normal
/// dependencies, which is what a build of it pulls in).
fn workspace_graph() -> BTreeMap<String, Vec<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(root)
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "cargo metadata: {}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
    let members: BTreeSet<&str> =
        meta["workspace_members"].as_array().expect("members").iter().filter_map(|m| m.as_str()).collect();
    let mut graph = BTreeMap::new();
    for p in meta["packages"].as_array().expect("packages") {
        if !p["id"].as_str().is_some_and(|id| members.contains(id)) {
            continue;
        }
        let deps = p["dependencies"]
            .as_array()
            .expect("dependencies")
            .iter()
            .filter(|d| d["kind"].is_null() && d["path"].is_string())
            .filter_map(|d| d["name"].as_str().map(str::to_owned))
            .collect();
        graph.insert(p["name"].as_str().expect("name").to_owned(), deps);
    }
    graph
}

/// The workspace crates `name` depends on, directly or not.
fn closure(graph: &BTreeMap<String, Vec<String>>, name: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo = vec![name.to_owned()];
    while let Some(n) = todo.pop() {
        for d in graph.get(&n).into_iter().flatten() {
            if seen.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    seen
}

#[test]
fn the_saa_computer_depends_on_algorithms_and_messages_only() {
    let graph = workspace_graph();
    let deps = closure(&graph, "saa-computer");
    assert_eq!(deps, ["estimator", "saa-types", "vision"].map(String::from).into(), "saa-computer depends on {deps:?}");
}

#[test]
fn the_rust_client_stands_alone() {
    // A detector written against the protocol pulls in none of the simulator.
    let graph = workspace_graph();
    assert!(graph.contains_key("saa-client"), "the workspace has the Rust client");
    let deps = closure(&graph, "saa-client");
    assert!(deps.is_empty(), "saa-client depends on {deps:?}");
    assert!(!closure(&graph, "saa-computer").contains("saa-client"), "the simulator side speaks the protocol itself");
}

#[test]
fn the_algorithms_do_not_reach_the_simulator() {
    let graph = workspace_graph();
    let simulator = ["sim-server", "sim-core", "render", "jsbsim", "jsbsim-sys", "hil-bridge", "saa-computer"];
    for algorithm in ["vision", "estimator", "saa-types"] {
        let deps = closure(&graph, algorithm);
        let bad: Vec<_> = simulator.iter().filter(|s| deps.contains(**s)).collect();
        assert!(bad.is_empty(), "{algorithm} depends on {bad:?}");
    }
    // The test itself would pass on an empty graph: check it saw the crates.
    assert!(closure(&graph, "sim-server").contains("saa-computer"));
}

#[test]
fn the_simulation_core_is_below_the_application() {
    let graph = workspace_graph();
    let core = closure(&graph, "sim-core");
    assert!(!core.contains("sim-server"), "sim-core depends on the application: {core:?}");
    assert!(core.contains("saa-computer") && core.contains("jsbsim") && core.contains("render"), "{core:?}");
    assert!(closure(&graph, "sim-server").contains("sim-core"));
}

#[test]
fn scenario_files_are_plain_data_at_the_bottom_of_the_core() {
    // The scenario module (and each crate's own config types) is what every
    // other module reads: it must not read them back (the old import cycle
    // ran scenario → vision → telemetry → error → scenario).
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim-core/src/scenario");
    let mut files = 0;
    for entry in std::fs::read_dir(&dir).expect("sim-core/src/scenario") {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or_default();
            let outside = code.match_indices("crate::").any(|(i, _)| !code[i..].starts_with("crate::scenario"));
            assert!(!outside, "{}:{}: the scenario reaches into the core: {line}", path.display(), n + 1);
        }
        files += 1;
    }
    assert!(files >= 3, "{files} files in {}", dir.display());
}
