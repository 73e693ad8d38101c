//! `saa-sim suite` and `saa-sim merge` as CI pipelines and campaign users run them.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::{python, repo, saa_sim};

fn text(o: &Output) -> String {
    format!("{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn json(path: &Path) -> serde_json::Value {
    let t = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&t).unwrap()
}

fn records(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("runs.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// Counts from a JUnit file read by junitparser (an independent reader).
fn junit_counts(path: &Path) -> Option<(u64, u64, u64)> {
    let py = python()?;
    let script = "import sys, junitparser\n\
                  x = junitparser.JUnitXml.fromfile(sys.argv[1])\n\
                  s = list(x)\n\
                  cases = [c for suite in s for c in suite]\n\
                  fail = sum(1 for c in cases if any(isinstance(r, junitparser.Failure) for r in c.result))\n\
                  err = sum(1 for c in cases if any(isinstance(r, junitparser.Error) for r in c.result))\n\
                  print(len(cases), fail, err)\n";
    let o = Command::new(py).args(["-c", script, path.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "junitparser: {}", text(&o));
    let v: Vec<u64> = String::from_utf8_lossy(&o.stdout).split_whitespace().map(|n| n.parse().unwrap()).collect();
    Some((v[0], v[1], v[2]))
}

fn write(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

#[test]
fn the_ci_suite_passes_every_shipped_scenario_with_avoidance_on_and_writes_junit() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, junit) = (tmp.path().join("out"), tmp.path().join("junit.xml"));
    let o = saa_sim(&[
        "suite",
        "suites/ci.toml",
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--junit",
        junit.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    for printed in [out.join("index.html"), junit.clone()] {
        assert!(text(&o).contains(&printed.display().to_string()), "the summary names {}", printed.display());
    }
    let shipped = std::fs::read_dir(repo().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        // suites/ci.toml leaves out the scenarios that need a PX4 SITL.
        .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with("px4-"))
        .count() as u64;
    let report = json(&out.join("suite.json"));
    let m = &report["metrics"];
    assert_eq!(m["runs"], shipped);
    assert_eq!(m["passed"], shipped, "{}", text(&o));
    assert_eq!(m["equipped"]["runs"], shipped, "avoidance on in every run");
    assert_eq!(m["equipped"]["nmac"]["count"], 0);
    assert!(report["complete"].as_bool().unwrap());
    for r in records(&out) {
        assert_eq!(r["fidelity"], "measurement");
        let dir = out.join("runs").join(r["id"].as_str().unwrap());
        assert!(dir.join("summary.json").exists() && dir.join("scenario.toml").exists());
        assert!(!dir.join("telemetry.mcap").exists(), "passed runs keep no telemetry by default");
    }
    if let Some((tests, failures, errors)) = junit_counts(&junit) {
        assert_eq!((tests, failures, errors), (shipped, 0, 0));
    }
}

#[test]
fn a_failing_criterion_turns_the_exit_status_non_zero() {
    let tmp = tempfile::tempdir().unwrap();
    let head_on = repo().join("scenarios/head-on.toml");
    let suite = write(
        tmp.path(),
        "strict.toml",
        &format!(
            "[suite]\nname = \"strict\"\nscenarios = [{:?}]\nfidelity = \"measurement\"\n\
             [[suite.sweep]]\nfield = \"pass.min_separation_m\"\nvalues = [5000.0]\n",
            head_on.display().to_string()
        ),
    );
    let (out, junit) = (tmp.path().join("out"), tmp.path().join("junit.xml"));
    let o = saa_sim(&[
        "suite",
        suite.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--junit",
        junit.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("below pass.min_separation_m"), "{}", text(&o));
    let recs = records(&out);
    assert_eq!(recs.len(), 1);
    let dir = out.join("runs").join(recs[0]["id"].as_str().unwrap());
    assert!(dir.join("telemetry.mcap").exists(), "a failed run keeps its telemetry");
    if let Some(counts) = junit_counts(&junit) {
        assert_eq!(counts, (1, 1, 0));
    }
}

#[test]
fn two_shards_merged_equal_the_unsharded_campaign() {
    let tmp = tempfile::tempdir().unwrap();
    let suite = write(
        tmp.path(),
        "mc.toml",
        "[suite]\nname = \"mc-small\"\navoidance = [\"on\", \"off\"]\nfidelity = \"measurement\"\n\
         [encounters]\nseed = 7\ncount = 6\nafter_cpa_s = 5.0\ntime_to_cpa_s = 30.0\n",
    );
    let dir = |n: &str| tmp.path().join(n);
    let s = suite.to_str().unwrap();
    let all = saa_sim(&["suite", s, "--jobs", "2", "--out", dir("all").to_str().unwrap()]);
    assert!(matches!(all.status.code(), Some(0 | 3)), "{}", text(&all));
    for (shard, name) in [("1/2", "s1"), ("2/2", "s2")] {
        let o = saa_sim(&["suite", s, "--shard", shard, "--jobs", "2", "--out", dir(name).to_str().unwrap()]);
        assert!(matches!(o.status.code(), Some(0 | 3)), "{}", text(&o));
    }
    assert_eq!(records(&dir("s1")).len(), 6, "shard 1 of 2: every other run");
    let merged = saa_sim(&[
        "merge",
        dir("s1").to_str().unwrap(),
        dir("s2").to_str().unwrap(),
        "--out",
        dir("merged").to_str().unwrap(),
    ]);
    assert_eq!(merged.status.code(), all.status.code(), "{}", text(&merged));
    let (a, m) = (json(&dir("all").join("suite.json")), json(&dir("merged").join("suite.json")));
    assert_eq!(a["metrics"], m["metrics"], "the merged metrics are the unsharded ones, exactly");
    assert_eq!(m["total_runs"], 12);
    assert!(m["complete"].as_bool().unwrap());
    let strip = |mut v: Vec<serde_json::Value>| {
        for r in &mut v {
            r.as_object_mut().unwrap().remove("wall_s");
        }
        v
    };
    assert_eq!(strip(records(&dir("all"))), strip(records(&dir("merged"))), "same runs, same results");
    // Both equipages flew every encounter: the campaign has its pairs.
    assert_eq!(a["metrics"]["paired_encounters"], 6);

    // A shard given twice is refused; one shard alone is an incomplete merge.
    let twice = saa_sim(&[
        "merge",
        dir("s1").to_str().unwrap(),
        dir("s1").to_str().unwrap(),
        "--out",
        dir("bad").to_str().unwrap(),
    ]);
    assert_eq!(twice.status.code(), Some(1));
    assert!(text(&twice).contains("more than one shard"), "{}", text(&twice));
    let half = saa_sim(&["merge", dir("s1").to_str().unwrap(), "--out", dir("half").to_str().unwrap()]);
    assert!(text(&half).contains("hold 6 of the suite's 12 runs"), "{}", text(&half));
    assert!(!json(&dir("half").join("suite.json"))["complete"].as_bool().unwrap());
}

#[test]
fn malformed_suite_files_name_the_file_line_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        ("[suite]\nname = \"x\"\nscenarioz = []\n", "scenarioz", 3),
        ("[suite]\navoidance = [\"maybe\"]\nscenarios = [\"nowhere\"]\n", "suite.avoidance[0]", 2),
        ("[encounters]\nseed = 1\ncount = 0\n", "encounters.count", 3),
        ("[encounters]\nseed = 1\ncount = 5\nturn_share = 2.0\n", "encounters.turn_share", 4),
        ("[suite]\ndescription = \"empty\"\n", "suite.scenarios", 1),
    ];
    for (k, (body, field, line)) in cases.iter().enumerate() {
        let p = write(tmp.path(), &format!("bad-{k}.toml"), body);
        let o = saa_sim(&["suite", p.to_str().unwrap(), "--out", tmp.path().join("o").to_str().unwrap()]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(1), "{body}: {t}");
        assert!(t.contains(&format!("bad-{k}.toml:{line}:")), "{body}: wants line {line}: {t}");
        assert!(t.contains(field), "{body}: wants `{field}`: {t}");
    }
    let o = saa_sim(&["suite", "suites/ci.toml", "--shard", "3/2"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("--shard 3/2"), "{}", text(&o));
}

#[test]
fn measurement_fidelity_is_deterministic_and_flies_the_avoidance() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str| {
        let out = tmp.path().join(name);
        let o =
            saa_sim(&["run", "scenarios/head-on.toml", "--fidelity", "measurement", "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", text(&o));
        json(&out.join("summary.json"))
    };
    let (a, b) = (run("a"), run("b"));
    assert_eq!(a["telemetry_sha256"], b["telemetry_sha256"], "same scenario and seed, same telemetry");
    assert_eq!(a["nmac"], false);
    assert!(a["saa"]["first_avoid_t_s"].is_number(), "the SAA decided to avoid: {}", a["saa"]);
    let range = a["first_detection_range_m"].as_f64().unwrap();
    assert!((1000.0..4000.0).contains(&range), "first confirmed track at {range} m");
    assert!(a["vision"]["frames"].as_u64().unwrap() > 1000, "five cameras at 10 Hz");
    assert!(a["vision"]["rotation"].is_null(), "no images, no rotation increments");
}

#[test]
fn list_filter_and_fail_fast() {
    let o = saa_sim(&["suite", "suites/ci.toml", "--list"]);
    assert!(o.status.success(), "{}", text(&o));
    let ids = String::from_utf8_lossy(&o.stdout).lines().map(str::to_owned).collect::<Vec<_>>();
    assert!(ids.len() >= 7 && ids.iter().any(|i| i.ends_with("-head-on-avoid-on")), "{ids:?}");
    let o = saa_sim(&["suite", "suites/ci.toml", "--list", "--filter", "*head-on*"]);
    let some = String::from_utf8_lossy(&o.stdout).lines().map(str::to_owned).collect::<Vec<_>>();
    assert!(!some.is_empty() && some.len() < ids.len() && some.iter().all(|i| i.contains("head-on")), "{some:?}");
    let o = saa_sim(&["suite", "suites/ci.toml", "--filter", "nothing-like-this"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("no run id matches"), "{}", text(&o));

    // Five runs that all fail; one at a time, the first failure stops the rest.
    let tmp = tempfile::tempdir().unwrap();
    let suite = write(
        tmp.path(),
        "failing.toml",
        &format!(
            "[suite]\nname = \"failing\"\nscenarios = [{:?}]\nfidelity = \"measurement\"\nseeds = [1, 2, 3, 4, 5]\n\
             [[suite.sweep]]\nfield = \"pass.min_separation_m\"\nvalues = [5000.0]\n",
            repo().join("scenarios/head-on.toml").display().to_string()
        ),
    );
    let out = tmp.path().join("out");
    let o = saa_sim(&["suite", suite.to_str().unwrap(), "--jobs", "1", "--fail-fast", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("--fail-fast"), "{}", text(&o));
    assert_eq!(records(&out).len(), 1, "one run, then stop");
    assert_eq!(json(&out.join("suite.json"))["complete"], false);
}

#[test]
fn an_mitll_encounter_set_flies_weighted_and_its_shards_merge_to_the_same_weighted_numbers() {
    let tmp = tempfile::tempdir().unwrap();
    let suite = write(
        tmp.path(),
        "ml.toml",
        "[suite]\nname = \"ml-small\"\navoidance = [\"on\", \"off\"]\nfidelity = \"measurement\"\n\
         [encounter_model]\nseed = 3\ncount = 4\n[encounter_model.pairing]\ncpa_s = 60.0\nafter_cpa_s = 5.0\n",
    );
    let dir = |n: &str| tmp.path().join(n);
    let s = suite.to_str().unwrap();
    let all = saa_sim(&["suite", s, "--jobs", "2", "--out", dir("all").to_str().unwrap()]);
    assert!(matches!(all.status.code(), Some(0 | 3)), "{}", text(&all));
    let recs = records(&dir("all"));
    assert_eq!(recs.len(), 8);
    for r in &recs {
        assert!(r["weight"].as_f64().is_some_and(|w| w > 0.0 && w.is_finite()), "{r}");
        assert!(r["error"].is_null(), "{r}");
        // The generated scenario's intruder is one of the population's types, not always a C172.
        assert!(r["scenario"].as_str().unwrap().starts_with("mitll-"), "{r}");
    }
    for r in &recs {
        let defs: Vec<&str> =
            r["well_clear"].as_array().unwrap().iter().map(|d| d["definition"].as_str().unwrap()).collect();
        assert_eq!(defs, ["astm_f3442", "do365b_noncooperative", "do365_phase1"], "{r}");
        // The ASTM entry is the record's own well-clear verdict.
        assert_eq!(r["well_clear"][0]["lost"], r["well_clear_lost"], "{r}");
    }
    let m = json(&dir("all").join("suite.json"));
    let w = &m["metrics"]["weighted"];
    assert_eq!(w["encounters"], 4, "{w}");
    assert_eq!(w["well_clear"].as_array().unwrap().len(), 3, "{w}");
    assert!(text(&all).contains("weighted     4 encounters"), "{}", text(&all));
    // Every paired encounter that lost well clear is resolved, unresolved or induced.
    for d in w["well_clear"].as_array().unwrap() {
        let n = |k: &str| d[k].as_u64().unwrap();
        assert_eq!(n("resolved") + n("unresolved"), d["unequipped"]["count"].as_u64().unwrap(), "{d}");
        assert_eq!(n("unresolved") + n("induced"), d["equipped"]["count"].as_u64().unwrap(), "{d}");
    }
    let index = std::fs::read_to_string(dir("all").join("index.html")).unwrap();
    assert!(index.contains("Weighted: the nominal airspace") && index.contains("do365_phase1"), "no weighted table");
    for (shard, name) in [("1/2", "s1"), ("2/2", "s2")] {
        let o = saa_sim(&["suite", s, "--shard", shard, "--jobs", "2", "--out", dir(name).to_str().unwrap()]);
        assert!(matches!(o.status.code(), Some(0 | 3)), "{}", text(&o));
    }
    let merged = saa_sim(&[
        "merge",
        dir("s1").to_str().unwrap(),
        dir("s2").to_str().unwrap(),
        "--out",
        dir("m").to_str().unwrap(),
    ]);
    assert!(matches!(merged.status.code(), Some(0 | 3)), "{}", text(&merged));
    assert_eq!(json(&dir("m").join("suite.json"))["metrics"]["weighted"], *w, "merged weighted metrics = unsharded");
}

#[test]
fn a_bad_encounter_model_field_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let suite = write(
        tmp.path(),
        "bad.toml",
        "[encounter_model]\nseed = 3\ncount = 4\n[[encounter_model.population.class]]\nname = \"jets\"\nshare = 1.0\n\
         model = \"airliner\"\nmin_airspeed_kt = 100.0\n[[encounter_model.population.class.type]]\nname = \"A320\"\n\
         share = 1.0\nwingspan_m = 35.8\nlength_m = 37.6\n",
    );
    let o = saa_sim(&["suite", suite.to_str().unwrap(), "--out", tmp.path().join("o").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("encounter_model.population.class[0].model"), "{}", text(&o));
    assert!(text(&o).contains("'airliner'"), "{}", text(&o));
}
