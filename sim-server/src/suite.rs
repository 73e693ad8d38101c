//! Suites: many runs from a folder of scenarios, a suite file (scenarios ×
//! parameter sweeps × seeds × equipage) or a generated encounter set, run in
//! parallel, sliced into shards, merged, and reported (suite.json with the
//! campaign metrics, runs.jsonl, JUnit XML).
//!
//! The run list is a pure function of the suite's inputs: every run has a
//! fixed index, a shard takes the indices `i ≡ I−1 (mod N)`, and the metrics
//! are computed from the records in index order — so N shards merged equal
//! one unsharded suite exactly.

use crate::campaign::{self, CampaignMetrics, RunRecord};
use crate::encounters::EncounterSet;
use crate::mitll::MitllSet;
use crate::scenario::{Scenario, ScenarioError};
use crate::summary::Summary;
use crate::vision::Fidelity;
use crate::{RunOptions, SimError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// A suite that failed to load, run or merge.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Invalid(String),
}

pub type Result<T> = std::result::Result<T, SuiteError>;

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SuiteError + '_ {
    move |source| SuiteError::Io { path: path.to_owned(), source }
}

/// `[suite]` in a suite file.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteTable {
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub description: String,
    /// Scenario files or folders (their *.toml), relative to the suite file.
    #[serde(default)]
    pub scenarios: Vec<PathBuf>,
    /// File names (`*` matches any run of characters) that a folder in
    /// `scenarios` leaves out, e.g. `["px4-*.toml"]` for scenarios that need
    /// a PX4 SITL.
    #[serde(default)]
    pub exclude: Vec<String>,
    /// Every scenario once per seed (default: each scenario's own seed).
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// `on`, `off`: every run once per equipage (default: as the scenario says).
    #[serde(default)]
    pub avoidance: Vec<String>,
    /// Overrides every scenario's `[vision] fidelity`.
    #[serde(default)]
    pub fidelity: Option<Fidelity>,
    /// Parameter sweeps: their cartesian product applies to every scenario.
    #[serde(default)]
    pub sweep: Vec<Sweep>,
    /// The first K runs (with avoidance on, or the first equipage) run once
    /// more at rendered fidelity, as references for measurement fidelity's
    /// agreement (suite.json `metrics.agreement`); not counted in the metrics.
    #[serde(default)]
    pub rendered_sample: usize,
}

/// One swept scenario field: a dotted path (`intruder[0].encounter.speed_mps`) and its values.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    pub field: String,
    pub values: Vec<toml::Value>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteFile {
    #[serde(default)]
    suite: SuiteTable,
    #[serde(default)]
    encounters: Option<EncounterSet>,
    /// Encounters from the MIT LL uncorrelated encounter model.
    #[serde(default)]
    encounter_model: Option<MitllSet>,
}

/// The importance-weighted block of the suite summary.
fn weighted_lines(w: &crate::campaign::Weighted) -> String {
    let num = |x: f64| if x == 0.0 { "0".to_owned() } else { format!("{x:.2e}") };
    let rate = |r: &crate::campaign::WeightedRate| format!("{} [{}, {}]", num(r.p), num(r.ci95[0]), num(r.ci95[1]));
    let ratio = |r: &crate::campaign::WeightedRatio| {
        let ci = r.ci95.map_or(String::new(), |[a, b]| format!(" [{a:.3}, {b:.3}]"));
        format!("{}{ci}", r.ratio.map_or("—".into(), |v| format!("{v:.3}")))
    };
    let mut s = format!(
        "weighted     {} encounters (worth {:.0} unweighted), 95 % bootstrap intervals:\n\
         \x20            P(NMAC) equipped {}, unequipped {}; risk ratio {}\n",
        w.encounters,
        w.effective_encounters,
        rate(&w.nmac_equipped),
        rate(&w.nmac_unequipped),
        ratio(&w.risk_ratio_nmac),
    );
    for d in &w.well_clear {
        let lead = d.alert_lead_s.median.map_or("—".into(), |m| format!("{m:.1} s"));
        s += &format!(
            "             LoWC {:<22} equipped {}, unequipped {}; risk ratio {}; alert before the unequipped loss: median {lead}, none in {}; {} resolved, {} unresolved, {} induced\n",
            d.definition,
            rate(&d.equipped),
            rate(&d.unequipped),
            ratio(&d.risk_ratio),
            d.losses_without_alert,
            d.resolved,
            d.unresolved,
            d.induced,
        );
    }
    s
}

/// The generated encounter sets of a suite file.
#[derive(Debug, Clone, Default)]
struct Generated {
    stress: Option<EncounterSet>,
    mitll: Option<MitllSet>,
}

/// Options from the command line.
#[derive(Debug, Clone, Default)]
pub struct SuiteOptions {
    pub jobs: usize,
    /// (I, N): this machine runs shard I of N (1-based).
    pub shard: Option<(usize, usize)>,
    pub out_dir: PathBuf,
    pub junit: Option<PathBuf>,
    pub fidelity: Option<Fidelity>,
    /// Overrides the equipage list.
    pub avoidance: Option<Vec<bool>>,
    /// Overrides the encounter set's size.
    pub count: Option<usize>,
    /// Keep telemetry.mcap of every run (default: only of failed runs).
    pub keep_telemetry: bool,
    pub progress: bool,
    pub stop: Option<Arc<AtomicBool>>,
    /// Each finished run's record goes here as a `run` event (`saa-sim serve`).
    pub live: Option<crate::live::LiveSender>,
    /// Counts finished runs as they come (`saa-sim serve`'s progress).
    pub done: Option<Arc<AtomicUsize>>,
    /// Start no run after the first that fails (those running finish).
    pub fail_fast: bool,
    /// Which SAA computer flies every run, overriding `[saa] computer`.
    pub saa: Option<String>,
}

/// One run of the list.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub index: usize,
    pub id: String,
    pub group: String,
    pub scenario_path: PathBuf,
    pub scenario_text: String,
    pub seed: Option<u64>,
    pub avoidance: Option<bool>,
    pub fidelity: Option<Fidelity>,
    pub encounter: Option<usize>,
    /// The encounter's importance weight (MIT LL sets).
    pub weight: Option<f64>,
    /// A rendered reference run (see `SuiteTable::rendered_sample`).
    pub reference: bool,
}

/// A suite's identity and its run list.
#[derive(Debug, Clone)]
pub struct Suite {
    pub name: String,
    pub description: String,
    pub source: PathBuf,
    pub runs: Vec<RunSpec>,
}

/// `on`, `off` or `both` (the command line's and the server's `avoidance`).
pub fn parse_equipage(s: &str) -> Option<Vec<bool>> {
    match s {
        "on" => Some(vec![true]),
        "off" => Some(vec![false]),
        "both" => Some(vec![true, false]),
        _ => None,
    }
}

/// Shard `I/N` as written on the command line.
pub fn parse_shard(s: &str) -> std::result::Result<(usize, usize), String> {
    let bad = || format!("--shard {s}: must be I/N with 1 ≤ I ≤ N, e.g. 2/4");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

fn slug(s: &str) -> String {
    let mut out: String =
        s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '_' }).collect();
    out.truncate(80);
    out
}

/// The `*.toml` files of a folder (not its subfolders), sorted.
pub fn toml_files_in(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    Ok(files)
}

/// Scenario files of a folder, sorted (suite files, which have `[suite]` or `[encounters]`, are skipped).
fn scenarios_in(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for f in toml_files_in(dir)? {
        let text = std::fs::read_to_string(&f).map_err(io(&f))?;
        if !is_suite_text(&text) {
            out.push(f);
        }
    }
    Ok(out)
}

/// `*` matches any run of characters; everything else matches itself.
pub fn glob_match(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if parts.len() == 1 {
        return pattern == name;
    }
    if !name.starts_with(first) || name.len() < first.len() + last.len() || !name.ends_with(last) {
        return false;
    }
    let mut rest = &name[first.len()..name.len() - last.len()];
    for mid in &parts[1..parts.len() - 1] {
        match rest.find(mid) {
            Some(i) => rest = &rest[i + mid.len()..],
            None => return false,
        }
    }
    true
}

pub fn is_suite_text(text: &str) -> bool {
    text.parse::<toml::Table>()
        .is_ok_and(|t| t.contains_key("suite") || t.contains_key("encounters") || t.contains_key("encounter_model"))
}

/// Sets `field` (dotted, with `name[i]` for arrays of tables) in a TOML document.
fn set_field(text: &str, field: &str, value: &toml::Value) -> std::result::Result<String, String> {
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e| format!("{e}"))?;
    let parts: Vec<&str> = field.split('.').collect();
    let Some((last, tables)) = parts.split_last() else { return Err("empty field".into()) };
    let mut table: &mut toml_edit::Table = doc.as_table_mut();
    for part in tables {
        let (name, index) = match part.split_once('[') {
            Some((n, rest)) => {
                let i: usize = rest.trim_end_matches(']').parse().map_err(|_| format!("bad index in `{part}`"))?;
                (n, Some(i))
            }
            None => (*part, None),
        };
        let item = table.entry(name).or_insert_with(|| {
            let mut t = toml_edit::Table::new();
            t.set_implicit(true);
            toml_edit::Item::Table(t)
        });
        table = match (index, item) {
            (None, toml_edit::Item::Table(t)) => t,
            (Some(i), toml_edit::Item::ArrayOfTables(a)) => {
                let len = a.len();
                a.get_mut(i).ok_or_else(|| format!("`{name}` has {len} entries, no [{i}]"))?
            }
            _ => return Err(format!("`{part}` is not a table here")),
        };
    }
    let v: toml_edit::Value =
        value.to_string().parse().map_err(|e| format!("value {value} is not a TOML value: {e}"))?;
    table.insert(last, toml_edit::Item::Value(v));
    Ok(doc.to_string())
}

impl Suite {
    /// A folder of scenarios, a suite file, or one scenario file.
    pub fn load(path: &Path, opts: &SuiteOptions) -> Result<Self> {
        if path.is_dir() {
            let table = SuiteTable { scenarios: vec![PathBuf::from(".")], ..SuiteTable::default() };
            let name = path.file_name().map_or("suite".into(), |n| n.to_string_lossy().into_owned());
            return Self::build(path, &path.join("."), name, table, Generated::default(), opts);
        }
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        if !is_suite_text(&text) {
            // One scenario: a suite of one.
            Scenario::parse(&text, path)?;
            let table = SuiteTable { scenarios: vec![path.to_owned()], ..SuiteTable::default() };
            let name = path.file_stem().map_or("suite".into(), |n| n.to_string_lossy().into_owned());
            return Self::build(path, Path::new(""), name, table, Generated::default(), opts);
        }
        Self::from_text(path, &text, path.parent().unwrap_or(Path::new("")), opts)
    }

    /// A suite file's text: `path` names it in errors, `base` is where its
    /// relative scenario paths start (`saa-sim serve` takes suites over HTTP).
    pub fn from_text(path: &Path, text: &str, base: &Path, opts: &SuiteOptions) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| Scenario::toml_error(text, path, &e))?;
        if !["suite", "encounters", "encounter_model"].iter().any(|k| table.contains_key(*k)) {
            return Err(SuiteError::Invalid(format!(
                "{}: not a suite file (it needs a [suite], [encounters] or [encounter_model] table)",
                path.display()
            )));
        }
        let text = text.to_owned();
        let file: SuiteFile = toml::from_str(&text).map_err(|e| Scenario::toml_error(&text, path, &e))?;
        let located = |field: &str, m: String| SuiteError::Scenario(Scenario::error_at(&text, path, field, m));
        if let Some(e) = &file.encounters {
            if let Some((field, m)) = e.distributions.check() {
                return Err(located(&field, m));
            }
            if let Some(m) = saa_types::names::file_name_error(&e.name) {
                return Err(located("encounters.name", m));
            }
            if e.count == 0 || e.count > 1_000_000 {
                return Err(located("encounters.count", format!("must be 1…1000000, got {}", e.count)));
            }
        }
        if let Some(e) = &file.encounter_model {
            if let Some((field, m)) = e.check() {
                return Err(located(&field, m));
            }
            if let Some(m) = saa_types::names::file_name_error(&e.name) {
                return Err(located("encounter_model.name", m));
            }
            if e.count == 0 || e.count > 1_000_000 {
                return Err(located("encounter_model.count", format!("must be 1…1000000, got {}", e.count)));
            }
        }
        for (i, a) in file.suite.avoidance.iter().enumerate() {
            if a != "on" && a != "off" {
                return Err(located(&format!("suite.avoidance[{i}]"), format!("`{a}`: must be \"on\" or \"off\"")));
            }
        }
        if file.suite.scenarios.is_empty() && file.encounters.is_none() && file.encounter_model.is_none() {
            return Err(located(
                "suite.scenarios",
                "a suite needs scenarios, an [encounters] set or an [encounter_model] set".into(),
            ));
        }
        if let Some(m) = file.suite.name.as_deref().and_then(saa_types::names::file_name_error) {
            return Err(located("suite.name", m));
        }
        let name = file
            .suite
            .name
            .clone()
            .unwrap_or_else(|| path.file_stem().map_or("suite".into(), |n| n.to_string_lossy().into_owned()));
        let sets = Generated { stress: file.encounters, mitll: file.encounter_model };
        Self::build(path, base, name, file.suite, sets, opts).map_err(|e| match e {
            SuiteError::Invalid(m) if m.starts_with("suite.") => {
                let field = m.split(':').next().unwrap_or("suite").to_owned();
                located(&field, m[field.len() + 1..].trim().to_owned())
            }
            other => other,
        })
    }

    fn build(
        source: &Path,
        base: &Path,
        name: String,
        table: SuiteTable,
        sets: Generated,
        opts: &SuiteOptions,
    ) -> Result<Self> {
        // (path, text, encounter index, importance weight) of every base scenario, in order.
        let mut bases: Vec<(PathBuf, String, Option<usize>, Option<f64>)> = Vec::new();
        for p in &table.scenarios {
            let p = if p.is_absolute() || base.as_os_str().is_empty() { p.clone() } else { base.join(p) };
            let mut files = if p.is_dir() { scenarios_in(&p)? } else { vec![p.clone()] };
            files.retain(|f| {
                let name = f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                !table.exclude.iter().any(|pattern| glob_match(pattern, &name))
            });
            if files.is_empty() {
                return Err(SuiteError::Invalid(format!("suite.scenarios: {} holds no scenario files", p.display())));
            }
            for f in files {
                let text = std::fs::read_to_string(&f).map_err(io(&f))?;
                Scenario::parse(&text, &f)?;
                bases.push((f, text, None, None));
            }
        }
        // (set name, index, scenario name, text, weight) of every generated encounter.
        let mut generated: Vec<(String, usize, String, String, Option<f64>)> = Vec::new();
        if let Some(set) = sets.stress {
            for i in 0..opts.count.unwrap_or(set.count) {
                let e = set.sample(i);
                generated.push((set.name.clone(), i, e.name.clone(), e.to_toml(set.seed), None));
            }
        }
        if let Some(set) = sets.mitll {
            for i in 0..opts.count.unwrap_or(set.count) {
                let e = set.sample(i);
                generated.push((set.name.clone(), i, e.name.clone(), e.to_toml(set.seed), Some(e.weight)));
            }
        }
        for (set_name, i, name, text, weight) in generated {
            let dir = source.parent().unwrap_or(Path::new("")).join(format!("{set_name}-generated"));
            let path = dir.join(format!("{name}.toml"));
            Scenario::parse(&text, &path)?;
            bases.push((path, text, Some(i), weight));
        }
        // Sweeps: the cartesian product, first sweep slowest.
        let mut variants: Vec<(String, Vec<(String, toml::Value)>)> = vec![(String::new(), Vec::new())];
        for (k, sw) in table.sweep.iter().enumerate() {
            if sw.values.is_empty() {
                return Err(SuiteError::Invalid(format!("suite.sweep[{k}].values: needs at least one value")));
            }
            variants = variants
                .into_iter()
                .flat_map(|(label, sets)| {
                    sw.values.iter().map(move |v| {
                        let short = sw.field.rsplit('.').next().unwrap_or(&sw.field);
                        let mut sets = sets.clone();
                        sets.push((sw.field.clone(), v.clone()));
                        (format!("{label}-{short}={v}"), sets)
                    })
                })
                .collect();
        }
        let seeds: Vec<Option<u64>> =
            if table.seeds.is_empty() { vec![None] } else { table.seeds.iter().map(|s| Some(*s)).collect() };
        let equipage: Vec<Option<bool>> = match &opts.avoidance {
            Some(v) => v.iter().map(|a| Some(*a)).collect(),
            None if table.avoidance.is_empty() => vec![None],
            None => table.avoidance.iter().map(|a| Some(a == "on")).collect(),
        };
        let fidelity = opts.fidelity.or(table.fidelity);
        let mut runs = Vec::new();
        for (path, text, enc, weight) in &bases {
            for (k, (label, sets)) in variants.iter().enumerate() {
                let mut text = text.clone();
                for (field, value) in sets {
                    text = set_field(&text, field, value).map_err(|m| {
                        SuiteError::Invalid(format!("suite.sweep[{k}].field: {field} in {}: {m}", path.display()))
                    })?;
                }
                let scenario = Scenario::parse(&text, path)?;
                for seed in &seeds {
                    for avoid in &equipage {
                        let mut group = format!("{}{label}", scenario.name);
                        if let Some(s) = seed {
                            group.push_str(&format!("-seed{s}"));
                        }
                        let equip = match avoid {
                            Some(true) => "-avoid-on",
                            Some(false) => "-avoid-off",
                            None => "",
                        };
                        let index = runs.len();
                        runs.push(RunSpec {
                            index,
                            id: format!("{index:05}-{}", slug(&format!("{group}{equip}"))),
                            group,
                            scenario_path: path.clone(),
                            scenario_text: text.clone(),
                            seed: *seed,
                            avoidance: *avoid,
                            fidelity,
                            encounter: *enc,
                            weight: *weight,
                            reference: false,
                        });
                    }
                }
            }
        }
        // References after every main run: the main runs' indices (and so the
        // shards) do not depend on the sample's size.
        let first_equipage = equipage.first().copied().flatten();
        let sample: Vec<RunSpec> =
            runs.iter().filter(|r| r.avoidance == first_equipage).take(table.rendered_sample).cloned().collect();
        for mut r in sample {
            r.index = runs.len();
            r.id = format!("{:05}-{}-rendered", r.index, &r.id[6..]);
            r.fidelity = Some(Fidelity::Rendered);
            r.reference = true;
            runs.push(r);
        }
        Ok(Self { name, description: table.description, source: source.to_owned(), runs })
    }

    /// The runs of shard (I, N): indices ≡ I−1 mod N.
    pub fn shard(&self, shard: Option<(usize, usize)>) -> Vec<&RunSpec> {
        match shard {
            None => self.runs.iter().collect(),
            Some((i, n)) => self.runs.iter().filter(|r| r.index % n == i - 1).collect(),
        }
    }
}

/// suite.json: the suite, this result's coverage, and the metrics.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SuiteReport {
    pub name: String,
    pub description: String,
    pub source: String,
    /// Runs in the whole suite, and the indices this report holds.
    pub total_runs: usize,
    pub shard: Option<[usize; 2]>,
    /// The shards merged into this report (empty: not a merge).
    pub merged_from: Vec<String>,
    pub complete: bool,
    pub interrupted: bool,
    pub wall_s: f64,
    pub metrics: CampaignMetrics,
}

fn record_of(spec: &RunSpec, s: &Summary, scenario: &Scenario) -> RunRecord {
    let saa = s.saa.as_ref();
    let at = |k: &str| saa.and_then(|a| a.intruders.iter().find_map(|i| i.range_rel_error_at_s.get(k).copied()));
    RunRecord {
        index: spec.index,
        id: spec.id.clone(),
        scenario: s.scenario.clone(),
        group: spec.group.clone(),
        seed: s.seed,
        avoidance: scenario.avoidance.enabled,
        fidelity: scenario.vision.fidelity.to_string(),
        encounter: spec.encounter,
        weight: spec.weight,
        passed: s.pass.passed,
        failures: s.pass.failures.clone(),
        error: None,
        nmac: s.nmac,
        well_clear_lost: s.well_clear_lost,
        well_clear: s
            .well_clear
            .iter()
            .map(|w| crate::campaign::WellClearRecord {
                definition: w.definition.name().to_owned(),
                lost: w.lost,
                alert_lead_s: w
                    .first_loss_t_s
                    .zip(saa.and_then(|a| a.decision.first_traffic_t_s))
                    .map(|(loss, alert)| loss - alert),
            })
            .collect(),
        alerted: saa.is_some_and(|a| a.decision.first_traffic_t_s.is_some()),
        avoided: saa.is_some_and(|a| a.decision.first_avoid_t_s.is_some()),
        min_separation_3d_m: s.min_separation_3d_m,
        min_separation_horizontal_m: s.min_separation_horizontal_m,
        min_separation_vertical_m: s.min_separation_vertical_m,
        first_detection_t_s: s.first_detection_t_s,
        first_detection_range_m: s.first_detection_range_m,
        detection_to_decision_s: saa.and_then(|a| a.detection_to_decision_s),
        range_rel_error_10s: at("10"),
        range_rel_error_20s: at("20"),
        simulated_s: s.simulated_s,
        telemetry_sha256: Some(s.telemetry_sha256.clone()),
        wall_s: s.wall_s,
        reference: spec.reference,
    }
}

fn error_record(spec: &RunSpec, message: String) -> RunRecord {
    RunRecord {
        index: spec.index,
        id: spec.id.clone(),
        scenario: spec.group.clone(),
        group: spec.group.clone(),
        seed: spec.seed.unwrap_or(0),
        avoidance: spec.avoidance.unwrap_or(true),
        fidelity: spec.fidelity.map_or("scenario".into(), |f| f.to_string()),
        encounter: spec.encounter,
        weight: spec.weight,
        passed: false,
        failures: vec![format!("error: {message}")],
        error: Some(message),
        nmac: false,
        well_clear_lost: false,
        well_clear: Vec::new(),
        alerted: false,
        avoided: false,
        min_separation_3d_m: None,
        min_separation_horizontal_m: None,
        min_separation_vertical_m: None,
        first_detection_t_s: None,
        first_detection_range_m: None,
        detection_to_decision_s: None,
        range_rel_error_10s: None,
        range_rel_error_20s: None,
        simulated_s: 0.0,
        telemetry_sha256: None,
        wall_s: 0.0,
        reference: spec.reference,
    }
}

/// Runs one spec to its record; the run's files go to `runs/<id>/`.
fn run_one(spec: &RunSpec, opts: &SuiteOptions) -> RunRecord {
    // Whatever the run logs says which run it is (the loop runs on this thread).
    let _span = tracing::warn_span!("run", id = %spec.id).entered();
    let dir = opts.out_dir.join("runs").join(&spec.id);
    let attempt = || -> std::result::Result<RunRecord, String> {
        let mut scenario = Scenario::parse(&spec.scenario_text, &spec.scenario_path).map_err(|e| e.to_string())?;
        if let Some(a) = spec.avoidance {
            scenario.avoidance.enabled = a;
        }
        if let Some(f) = spec.fidelity {
            scenario.vision.fidelity = f;
        }
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        // The exact scenario of the run, for `saa-sim run` to reproduce it.
        std::fs::write(dir.join("scenario.toml"), &spec.scenario_text).map_err(|e| e.to_string())?;
        let run_opts = RunOptions {
            out_dir: dir.clone(),
            seed: spec.seed,
            progress: false,
            stop: opts.stop.clone(),
            saa: opts.saa.clone(),
            ..RunOptions::default()
        };
        let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
        let summary = runtime
            .block_on(crate::run(&spec.scenario_path, &spec.scenario_text, &scenario, &run_opts))
            .map_err(|e: SimError| e.to_string())?;
        Ok(record_of(spec, &summary, &scenario))
    };
    let record = attempt().unwrap_or_else(|m| error_record(spec, m));
    if record.passed && !opts.keep_telemetry {
        std::fs::remove_file(dir.join("telemetry.mcap")).ok();
    }
    record
}

/// What a suite run returns.
#[derive(Debug)]
pub struct SuiteOutcome {
    pub report: SuiteReport,
    pub records: Vec<RunRecord>,
}

/// Runs the suite's shard with `opts.jobs` workers; writes runs.jsonl, suite.json and the JUnit file.
pub fn run(suite: &Suite, opts: &SuiteOptions) -> Result<SuiteOutcome> {
    let list = suite.shard(opts.shard);
    std::fs::create_dir_all(&opts.out_dir).map_err(io(&opts.out_dir))?;
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(list.len() as u64);
        let style =
            indicatif::ProgressStyle::with_template("{spinner} [{bar:40}] {pos}/{len} runs  {msg}  ({elapsed} wall)")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
        b.set_style(style);
        sim_core::progress::show(b)
    } else {
        indicatif::ProgressBar::hidden()
    };
    #[allow(clippy::disallowed_methods)] // wall time for the report only
    let started = std::time::Instant::now();
    let next = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let halt = AtomicBool::new(false);
    let jobs = opts.jobs.max(1).min(list.len().max(1));
    let (tx, rx) = std::sync::mpsc::channel::<RunRecord>();
    let mut records: Vec<RunRecord> = std::thread::scope(|s| {
        for _ in 0..jobs {
            let tx = tx.clone();
            let (list, next, halt) = (&list, &next, &halt);
            s.spawn(move || {
                loop {
                    if opts.stop.as_ref().is_some_and(|f| f.load(Ordering::Relaxed)) || halt.load(Ordering::Relaxed) {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(spec) = list.get(k) else { break };
                    let record = run_one(spec, opts);
                    // Here, not where records are collected: a worker must not
                    // take its next run before the failure is seen.
                    if opts.fail_fast && !record.passed {
                        halt.store(true, Ordering::Relaxed);
                    }
                    if tx.send(record).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut got = Vec::with_capacity(list.len());
        for r in rx {
            if let Some(done) = &opts.done {
                done.fetch_add(1, Ordering::Relaxed);
            }
            if let (Some(live), Ok(json)) = (&opts.live, serde_json::to_string(&r)) {
                let _ = live.send(crate::live::LiveEvent::new("run", json));
            }
            if !r.passed {
                failed.fetch_add(1, Ordering::Relaxed);
            }
            let line = format!(
                "{:>5} {:<44} {:<4} {}",
                r.index,
                truncate(&r.id[6.min(r.id.len())..], 44),
                if r.passed { "pass" } else { "FAIL" },
                r.failures.first().map_or_else(|| separation_note(&r), |f| truncate(f, 70)),
            );
            if bar.is_hidden() {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
            bar.inc(1);
            bar.set_message(format!("{} failed", failed.load(Ordering::Relaxed)));
            got.push(r);
        }
        got
    });
    bar.finish_and_clear();
    records.sort_by_key(|r| r.index);
    let interrupted = opts.stop.as_ref().is_some_and(|f| f.load(Ordering::Relaxed));
    let report = SuiteReport {
        name: suite.name.clone(),
        description: suite.description.clone(),
        source: suite.source.display().to_string(),
        total_runs: suite.runs.len(),
        shard: opts.shard.map(|(i, n)| [i, n]),
        merged_from: Vec::new(),
        complete: records.len() == list.len() && !interrupted,
        interrupted,
        wall_s: started.elapsed().as_secs_f64(),
        metrics: campaign::compute(&records),
    };
    write_outputs(&opts.out_dir, &report, &records, opts.junit.as_deref())?;
    Ok(SuiteOutcome { report, records })
}

fn separation_note(r: &RunRecord) -> String {
    match r.min_separation_3d_m {
        Some(m) => format!("min 3-D {m:.0} m  ({:.1} s wall)", r.wall_s),
        None => format!("({:.1} s wall)", r.wall_s),
    }
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n { s.to_owned() } else { s.chars().take(n - 1).chain(['…']).collect() }
}

fn write_outputs(dir: &Path, report: &SuiteReport, records: &[RunRecord], junit: Option<&Path>) -> Result<()> {
    let mut lines = String::new();
    for r in records {
        lines.push_str(&serde_json::to_string(r).map_err(|e| SuiteError::Invalid(e.to_string()))?);
        lines.push('\n');
    }
    let p = dir.join("runs.jsonl");
    std::fs::write(&p, lines).map_err(io(&p))?;
    let p = dir.join("suite.json");
    let text = serde_json::to_string_pretty(report).map_err(|e| SuiteError::Invalid(e.to_string()))?;
    std::fs::write(&p, text + "\n").map_err(io(&p))?;
    let p = dir.join("index.html");
    std::fs::write(&p, crate::report::suite_report(&report.name, &report.description, &report.metrics, records))
        .map_err(io(&p))?;
    if let Some(j) = junit {
        if let Some(parent) = j.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(io(parent))?;
        }
        std::fs::write(j, junit_xml(report, records)).map_err(io(j))?;
    }
    Ok(())
}

fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // XML 1.0 forbids most control characters even escaped.
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// JUnit XML (the Ant/Jenkins schema that CI services read): one testcase per run.
pub fn junit_xml(report: &SuiteReport, records: &[RunRecord]) -> String {
    let failures = records.iter().filter(|r| !r.passed && r.error.is_none()).count();
    let errors = records.iter().filter(|r| r.error.is_some()).count();
    let time: f64 = records.iter().map(|r| r.wall_s).sum();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x.push_str(&format!(
        "<testsuites name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" time=\"{time:.3}\">\n",
        xml_escape(&report.name),
        records.len()
    ));
    x.push_str(&format!(
        "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"0\" time=\"{time:.3}\">\n",
        xml_escape(&report.name),
        records.len()
    ));
    for r in records {
        x.push_str(&format!(
            "    <testcase name=\"{}\" classname=\"{}\" time=\"{:.3}\"",
            xml_escape(&r.id),
            xml_escape(&format!("saa-sim.{}", r.scenario)),
            r.wall_s
        ));
        if r.passed {
            x.push_str(" />\n");
            continue;
        }
        x.push_str(">\n");
        let (tag, kind) = if r.error.is_some() { ("error", "RunError") } else { ("failure", "PassCriterion") };
        let message = r.failures.join("; ");
        x.push_str(&format!(
            "      <{tag} message=\"{}\" type=\"{kind}\">{}</{tag}>\n",
            xml_escape(&message),
            xml_escape(&r.failures.join("\n"))
        ));
        x.push_str("    </testcase>\n");
    }
    x.push_str("  </testsuite>\n</testsuites>\n");
    x
}

/// Reads a suite output folder's report and records.
pub fn read_result(dir: &Path) -> Result<(SuiteReport, Vec<RunRecord>)> {
    let p = dir.join("suite.json");
    let text = std::fs::read_to_string(&p).map_err(io(&p))?;
    let report: SuiteReport =
        serde_json::from_str(&text).map_err(|e| SuiteError::Invalid(format!("{}: {e}", p.display())))?;
    let p = dir.join("runs.jsonl");
    let text = std::fs::read_to_string(&p).map_err(io(&p))?;
    let mut records = Vec::new();
    for (k, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        records.push(
            serde_json::from_str(line).map_err(|e| SuiteError::Invalid(format!("{}:{}: {e}", p.display(), k + 1)))?,
        );
    }
    Ok((report, records))
}

/// Combines shard results into one report: the shards must be of the same
/// suite and cover every run exactly once.
pub fn merge(dirs: &[PathBuf], out_dir: &Path, junit: Option<&Path>) -> Result<SuiteOutcome> {
    let mut parts = Vec::new();
    for d in dirs {
        parts.push((d, read_result(d)?));
    }
    let Some((_, (first, _))) = parts.first() else {
        return Err(SuiteError::Invalid("merge needs at least one shard folder".into()));
    };
    let (name, total) = (first.name.clone(), first.total_runs);
    let mut records: Vec<RunRecord> = Vec::with_capacity(total);
    let mut wall_s: f64 = 0.0;
    let mut interrupted = false;
    for (d, (rep, recs)) in &parts {
        if rep.name != name || rep.total_runs != total || rep.source != first.source {
            return Err(SuiteError::Invalid(format!(
                "{}: suite `{}` ({} runs) is not suite `{name}` ({total} runs)",
                d.display(),
                rep.name,
                rep.total_runs
            )));
        }
        wall_s = wall_s.max(rep.wall_s);
        interrupted |= rep.interrupted;
        records.extend(recs.iter().cloned());
    }
    records.sort_by_key(|r| r.index);
    if let Some(w) = records.windows(2).find(|w| w[0].index == w[1].index) {
        return Err(SuiteError::Invalid(format!("run {} is in more than one shard", w[0].index)));
    }
    let complete = records.len() == total && records.iter().enumerate().all(|(k, r)| r.index == k) && !interrupted;
    let report = SuiteReport {
        name,
        description: first.description.clone(),
        source: first.source.clone(),
        total_runs: total,
        shard: None,
        merged_from: dirs.iter().map(|d| d.display().to_string()).collect(),
        complete,
        interrupted,
        wall_s,
        metrics: campaign::compute(&records),
    };
    std::fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    write_outputs(out_dir, &report, &records, junit)?;
    Ok(SuiteOutcome { report, records })
}

fn fmt_p(p: &campaign::Proportion) -> String {
    match (p.p, p.ci95) {
        (Some(v), Some([lo, hi])) => format!("{:>3}/{:<4} {:.3} [{lo:.3}, {hi:.3}]", p.count, p.n, v),
        _ => "—".into(),
    }
}

/// The human summary of a suite result.
pub fn human(report: &SuiteReport, records: &[RunRecord]) -> String {
    let m = &report.metrics;
    let mut s = String::new();
    let shard = report.shard.map_or(String::new(), |[i, n]| format!(", shard {i}/{n}"));
    let refs = if m.references > 0 { format!(", {} of them rendered references", m.references) } else { String::new() };
    s.push_str(&format!(
        "suite        {} ({} of {} runs{refs}{shard}{})\n",
        report.name,
        records.len(),
        report.total_runs,
        if report.complete { "" } else { ", incomplete" }
    ));
    s.push_str(&format!("result       {} passed, {} failed ({} errors)\n", m.passed, m.failed, m.errors));
    let arm = |label: &str, a: &campaign::Arm| {
        format!(
            "{label:<12} {:>4} runs  NMAC {}  well clear lost {}  alerts {}\n",
            a.runs,
            fmt_p(&a.nmac),
            fmt_p(&a.well_clear_loss),
            fmt_p(&a.alert)
        )
    };
    if m.equipped.runs > 0 {
        s.push_str(&arm("equipped", &m.equipped));
    }
    if m.unequipped.runs > 0 {
        s.push_str(&arm("unequipped", &m.unequipped));
    }
    if m.paired_encounters > 0 {
        let rr = &m.risk_ratio;
        let ratio = rr.ratio.map_or("—".into(), |r| format!("{r:.3}"));
        let ci = rr.ci95.map_or(String::new(), |[a, b]| format!(" [{a:.3}, {b:.3}] 95 %"));
        s.push_str(&format!(
            "risk ratio   {ratio}{ci}  ({} paired encounters: {} NMACs resolved, {} unresolved, {} induced)\n",
            m.paired_encounters, m.nmac_resolved, m.nmac_unresolved, m.nmac_induced
        ));
    }
    if let Some(w) = &m.weighted {
        s.push_str(&weighted_lines(w));
    }
    let d = &m.equipped.detection_range_m;
    if let (Some(p10), Some(med), Some(p90)) = (d.p10, d.median, d.p90) {
        s.push_str(&format!("detection    range p10/median/p90 {p10:.0} / {med:.0} / {p90:.0} m ({} runs)\n", d.n));
    }
    if let Some(a) = &m.agreement {
        let d = &a.detection_range_rel_diff;
        let sep = &a.min_separation_diff_m;
        s.push_str(&format!(
            "fidelity     {} encounters rendered vs measurement: NMAC agree {}/{}, well clear {}/{}, alert {}/{}; \
             detection range (meas − rend)/rend median {}, min separation Δ median {}\n",
            a.pairs,
            a.nmac_agree,
            a.pairs,
            a.well_clear_agree,
            a.pairs,
            a.alert_agree,
            a.pairs,
            d.median.map_or("—".into(), |v| format!("{:+.0} %", v * 100.0)),
            sep.median.map_or("—".into(), |v| format!("{v:+.0} m")),
        ));
    }
    let failed: Vec<&RunRecord> = records.iter().filter(|r| !r.passed).collect();
    for r in failed.iter().take(20) {
        s.push_str(&format!("  FAIL {}: {}\n", r.id, r.failures.join("; ")));
    }
    if failed.len() > 20 {
        s.push_str(&format!("  … and {} more (runs.jsonl)\n", failed.len() - 20));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exclusion_globs_match_file_names() {
        assert!(glob_match("px4-*.toml", "px4-head-on.toml"));
        assert!(!glob_match("px4-*.toml", "head-on.toml"));
        assert!(glob_match("*-on*", "head-on.toml") && glob_match("a.toml", "a.toml"));
        assert!(!glob_match("a*b*c", "acb") && glob_match("a*b*c", "axbyc"));
        assert!(!glob_match("ab*ba", "aba"), "the two ends may not overlap");
    }

    #[test]
    fn shards_partition_the_runs() {
        assert_eq!(parse_shard("2/4"), Ok((2, 4)));
        for bad in ["0/4", "5/4", "1/0", "x", "1-2"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn set_field_edits_nested_tables_and_arrays_of_tables() {
        let text = "name = \"x\"\n[[intruder]]\nname = \"a\"\n[intruder.encounter]\nspeed_mps = 70.0\n";
        let out = set_field(text, "intruder[0].encounter.speed_mps", &toml::Value::Float(50.0)).unwrap();
        assert!(out.contains("speed_mps = 50.0"), "{out}");
        let out = set_field(text, "scene.visibility_m", &toml::Value::Float(9000.0)).unwrap();
        let t: toml::Table = out.parse().unwrap();
        assert_eq!(t["scene"]["visibility_m"].as_float(), Some(9000.0));
        assert!(set_field(text, "intruder[3].encounter.speed_mps", &toml::Value::Float(1.0)).is_err());
        assert!(set_field(text, "name.x", &toml::Value::Float(1.0)).is_err());
    }

    #[test]
    fn junit_escapes_and_counts() {
        let rec = |i: usize, passed: bool, error: Option<&str>| {
            RunRecord {
            passed,
            error: error.map(String::from),
            failures: if passed { vec![] } else { vec!["NMAC <\"&\">".into()] },
            ..serde_json::from_str::<RunRecord>(&format!(
                r#"{{"index":{i},"id":"r{i}","scenario":"s","group":"g","seed":1,"avoidance":true,"fidelity":"measurement","encounter":null,"passed":true,"failures":[],"error":null,"nmac":false,"well_clear_lost":false,"alerted":false,"avoided":false,"min_separation_3d_m":null,"min_separation_horizontal_m":null,"min_separation_vertical_m":null,"first_detection_t_s":null,"first_detection_range_m":null,"detection_to_decision_s":null,"range_rel_error_10s":null,"range_rel_error_20s":null,"simulated_s":1.0,"telemetry_sha256":null,"wall_s":0.5}}"#
            ))
            .unwrap()
        }
        };
        let records = vec![rec(0, true, None), rec(1, false, None), rec(2, false, Some("boom"))];
        let report = SuiteReport {
            name: "a&b".into(),
            description: String::new(),
            source: String::new(),
            total_runs: 3,
            shard: None,
            merged_from: vec![],
            complete: true,
            interrupted: false,
            wall_s: 1.0,
            metrics: campaign::compute(&records),
        };
        let x = junit_xml(&report, &records);
        assert!(x.contains("name=\"a&amp;b\" tests=\"3\" failures=\"1\" errors=\"1\""), "{x}");
        assert!(x.contains("NMAC &lt;&quot;&amp;&quot;&gt;"));
        assert_eq!(x.matches("<testcase").count(), 3);
    }
}
