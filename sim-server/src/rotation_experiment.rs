//! The error analysis of thesis 5.2: the camera rotation between frames by
//! the four estimators against the truth, on flight paths flown by our own
//! closed loop (JSBSim + the flight-controller emulator), 350 random ground
//! points in a 2000 × 3000 × 30 m prism, visibility 800 m, the cameras of
//! Table 1, sample times 20…200 ms, four precision modes.

use crate::svg_plot::{Plot, Series, Style};
use crate::{RunOptions, Scenario};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use saa_types::{Geodetic, LocalFrame};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use vision::PinholeCamera;
use vision::pose::bound::{RotationBound, TwoViews, rotation_bound};
use vision::pose::{
    Algorithm, Correspondence, RobustConfig, attitude_change_body, camera_from_body, estimate_rotation, euler_321_rad,
};

/// The 752×480 calibration's field of view (5.2.1: 62.77° × 42.74°).
const HFOV_DEG: f64 = 62.77;
const VFOV_DEG: f64 = 42.74;
/// Table 1: the same field of view at six resolutions.
pub const RESOLUTIONS: [(u32, u32); 6] = [(564, 360), (752, 480), (1017, 649), (1280, 817), (1540, 960), (1692, 1080)];
pub const SAMPLE_TIMES_S: [f64; 10] = [0.02, 0.04, 0.06, 0.08, 0.10, 0.12, 0.14, 0.16, 0.18, 0.20];
const POINTS: usize = 350;
const VISIBILITY_M: f64 = 800.0;
/// Height of the flight above the prism's ground level, m (not given in the thesis).
pub const ALTITUDE_AGL_M: f64 = 100.0;
/// Where the path starts in the prism (x north from its near edge, m): the
/// camera sees 250–800 m ahead, so the view starts inside the prism.
const START_X_M: f64 = -300.0;
/// The thesis's plots and tables use 40 ms.
pub const TABLE_SAMPLE_TIME_S: f64 = 0.04;
const NOISE_SD_PX: f64 = 0.5;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    Sinusoidal,
    Zigzag,
}

impl PathKind {
    pub fn name(self) -> &'static str {
        match self {
            PathKind::Sinusoidal => "sinusoidal",
            PathKind::Zigzag => "zigzag",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// Exact projections.
    Absolute,
    /// Exact + N(0, 0.5 px): a sub-pixel feature extractor.
    Subpixel,
    /// Rounded to the pixel grid.
    Pixelized,
    /// Rounded, then N(0, 0.5 px).
    PixelizedNoise,
}

impl Precision {
    pub const ALL: [Precision; 4] =
        [Precision::Absolute, Precision::Subpixel, Precision::Pixelized, Precision::PixelizedNoise];
    pub fn name(self) -> &'static str {
        match self {
            Precision::Absolute => "absolute",
            Precision::Subpixel => "subpixel",
            Precision::Pixelized => "pixelized",
            Precision::PixelizedNoise => "pixelized_noise",
        }
    }

    /// The pixel error's standard deviation per coordinate (rounding: uniform
    /// over a pixel, 1/√12 px); none for exact points.
    pub fn noise_sd_px(self) -> Option<f64> {
        let rounding_var: f64 = 1.0 / 12.0;
        match self {
            Precision::Absolute => None,
            Precision::Subpixel => Some(NOISE_SD_PX),
            Precision::Pixelized => Some(rounding_var.sqrt()),
            Precision::PixelizedNoise => Some((rounding_var + NOISE_SD_PX * NOISE_SD_PX).sqrt()),
        }
    }
}

const ANGLES: [&str; 3] = ["roll", "pitch", "yaw"];

/// The experiment's knobs.
#[derive(Debug, Clone)]
pub struct ExperimentOptions {
    pub seed: u64,
    /// Start times of the frame pairs are this far apart along the path, s
    /// (the same pairs for every sample time).
    pub pair_step_s: f64,
    pub resolutions: Vec<(u32, u32)>,
    pub sample_times_s: Vec<f64>,
    pub paths: Vec<PathKind>,
    pub jobs: usize,
    /// Keep the flown paths' telemetry here (else a scratch folder).
    pub out_dir: Option<PathBuf>,
}

impl ExperimentOptions {
    /// The full grid of the thesis.
    pub fn full(seed: u64) -> Self {
        Self {
            seed,
            pair_step_s: 0.2,
            resolutions: RESOLUTIONS.to_vec(),
            sample_times_s: SAMPLE_TIMES_S.to_vec(),
            paths: vec![PathKind::Sinusoidal, PathKind::Zigzag],
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            out_dir: None,
        }
    }

    /// A few cells of it, for tests and a first look.
    pub fn quick(seed: u64) -> Self {
        Self {
            pair_step_s: 1.0,
            resolutions: vec![(752, 480), (1280, 817)],
            sample_times_s: vec![0.02, 0.04, 0.1, 0.2],
            ..Self::full(seed)
        }
    }
}

/// One row of `rotation_errors.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorRow {
    pub algorithm: String,
    pub precision: String,
    pub angle: String,
    pub cpar_deg_per_px: f64,
    pub resolution: [u32; 2],
    pub sample_time_s: f64,
    pub path: String,
    pub mean_deg: f64,
    pub median_deg: f64,
    /// Corrected (n − 1) standard deviation of the absolute error.
    pub sd_deg: f64,
    /// Frame pairs estimated.
    pub pairs: usize,
    /// Frame pairs where the estimator returned an error (not in the statistics).
    pub failures: usize,
    /// Mean number of correspondences per pair (points visible in both frames).
    pub mean_points: f64,
    /// The least mean absolute error any unbiased estimator can reach on
    /// these pairs' correspondences at this precision's pixel noise (the
    /// two-view Cramér–Rao bound, `vision::pose::bound`), averaged over the
    /// pairs, deg; none without noise (absolute precision).
    #[serde(default)]
    pub bound_mean_deg: Option<f64>,
    /// Per pair (error / the bound's σ)², averaged over the pairs the
    /// estimator solved: the bound is on the variance, so this is ≥ 1 for
    /// any unbiased estimator (1: efficient); below 1 only for a biased one
    /// or one that knows more than the images (the corrected homography knows
    /// speed and height). A mean |error| below `bound_mean_deg` is possible
    /// for heavy-tailed errors of the same variance; this is not.
    #[serde(default)]
    pub mse_over_bound: Option<f64>,
}

/// The translation correction of 5.2.3: f(τ) at the experiment's altitude
/// and speed, scaled as `f·(v/v_ref)·(h_ref/h)` elsewhere (the ground flow a
/// translation causes grows with v·τ/h). The thesis uses one f for pitch
/// (eq 5.19) and yaw (eq 5.20); as printed, eq 5.20 adds it to the yaw at
/// zero roll and doubles the yaw error, so the yaw's f is fitted on its own
/// (the same (cos φ − sin φ)/cos φ shape, its own magnitude and sign).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HomographyCorrection {
    pub altitude_agl_m: f64,
    pub speed_mps: f64,
    /// (sample time s, f rad) of the pitch term, increasing τ.
    pub table: Vec<(f64, f64)>,
    /// (sample time s, f rad) of the yaw term, increasing τ.
    #[serde(default)]
    pub yaw_table: Vec<(f64, f64)>,
}

/// A table's value at τ: linear between its points, clamped at its ends.
fn interpolate(t: &[(f64, f64)], tau_s: f64) -> f64 {
    match t.iter().position(|p| p.0 >= tau_s) {
        None => t.last().map_or(0.0, |p| p.1),
        Some(0) => t[0].1 * tau_s / t[0].0.max(1e-9),
        Some(i) => {
            let (a, b) = (t[i - 1], t[i]);
            a.1 + (b.1 - a.1) * (tau_s - a.0) / (b.0 - a.0)
        }
    }
}

impl HomographyCorrection {
    /// The pitch term's f(τ, alt, v), rad.
    pub fn f_rad(&self, tau_s: f64, altitude_agl_m: f64, speed_mps: f64) -> f64 {
        interpolate(&self.table, tau_s) * self.scale(altitude_agl_m, speed_mps)
    }

    /// The yaw term's f(τ, alt, v), rad.
    pub fn f_yaw_rad(&self, tau_s: f64, altitude_agl_m: f64, speed_mps: f64) -> f64 {
        interpolate(&self.yaw_table, tau_s) * self.scale(altitude_agl_m, speed_mps)
    }

    fn scale(&self, altitude_agl_m: f64, speed_mps: f64) -> f64 {
        (speed_mps / self.speed_mps.max(1e-9)) * (self.altitude_agl_m / altitude_agl_m.max(1.0))
    }

    /// Eq 5.19–5.20: the terms added to the homography's pitch and yaw, rad.
    pub fn corrections_rad(f_rad: f64, roll_rad: f64) -> (f64, f64) {
        let (s, c) = roll_rad.sin_cos();
        let c = if c.abs() < 1e-3 { 1e-3f64.copysign(c) } else { c };
        ((c + s) / c * f_rad, (c - s) / c * f_rad)
    }
}

/// Everything the experiment produced.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentReport {
    pub rows: Vec<ErrorRow>,
    /// Fitted on each path, applied to the other ("held out") for the
    /// `homography_corrected` rows; the run-time table is fitted on both.
    pub correction_by_path: BTreeMap<String, HomographyCorrection>,
    pub correction: HomographyCorrection,
    pub paths: Vec<FlownPath>,
    #[serde(skip)]
    pub series: Vec<PairSeries>,
    #[serde(skip)]
    pub timings_us: BTreeMap<String, f64>,
}

/// A flown path: the truth sampled along it.
#[derive(Debug, Clone, Serialize)]
pub struct FlownPath {
    pub kind: PathKind,
    pub scenario_toml: String,
    pub mean_speed_mps: f64,
    pub altitude_span_m: f64,
    pub max_roll_deg: f64,
    /// (north, east) in the prism frame every 0.5 s, for the top view.
    pub track_xy_m: Vec<(f64, f64)>,
    #[serde(skip)]
    samples: Vec<PoseSample>,
}

#[derive(Debug, Clone, Copy)]
struct PoseSample {
    t_s: f64,
    pos_prism_m: Vector3<f64>,
    q_body_to_ned: UnitQuaternion<f64>,
}

/// Per algorithm, the signed roll/pitch/yaw error of one pair (deg), or None when it failed.
pub type SignedErrors = BTreeMap<Algorithm, Option<[f64; 3]>>;

/// Per-pair values of one configuration, for the time-series plots.
#[derive(Debug, Clone)]
pub struct PairSeries {
    pub path: PathKind,
    pub resolution: (u32, u32),
    pub sample_time_s: f64,
    pub precision: Precision,
    /// Start time, the true attitude change (roll, pitch, yaw, deg), and per
    /// algorithm the signed error (deg) or None when it failed.
    pub pairs: Vec<(f64, [f64; 3], SignedErrors)>,
    /// The homography's errors with the held-out correction.
    pub corrected: Vec<Option<[f64; 3]>>,
}

/// The scenario flying one path (a route for the emulator's autopilot).
pub fn path_scenario(kind: PathKind) -> String {
    let (lat0, lon0, alt) = (47.4734, 19.0603, 1000.0);
    let frame = LocalFrame::new(Geodetic::from_degrees(lat0, lon0, alt));
    let ne: Vec<(f64, f64)> = match kind {
        // 150 m amplitude, 1 km wavelength.
        PathKind::Sinusoidal => (1..=26)
            .map(|i| {
                let n = 300.0 + 100.0 * f64::from(i);
                (n, 150.0 * (std::f64::consts::TAU * (n - 300.0) / 1000.0).sin())
            })
            .collect(),
        // ±150 m legs every 500 m.
        PathKind::Zigzag => {
            (0..=6).map(|i| (300.0 + 250.0 + 500.0 * f64::from(i), if i % 2 == 0 { 150.0 } else { -150.0 })).collect()
        }
    };
    let mut route = String::new();
    for (n, e) in ne {
        let g = frame.to_geodetic(Vector3::new(n, e, 0.0));
        let _ = writeln!(
            route,
            "    {{ lat_deg = {:.9}, lon_deg = {:.9}, alt_m = {alt:.1} }},",
            g.lat_rad.to_degrees(),
            g.lon_rad.to_degrees()
        );
    }
    let radius = match kind {
        // Larger than the points' cross-track spacing, else the autopilot orbits a missed point.
        PathKind::Sinusoidal => 60.0,
        PathKind::Zigzag => 40.0,
    };
    format!(
        "# Flight path for the rotation experiment (thesis 5.2.1): {name}, nearly constant altitude,\n\
         # flown by the flight-controller emulator's autopilot.\n\
         name = \"rotation-path-{name}\"\n\
         seed = 1\n\
         duration_s = 95.0\n\n\
         [own]\nlat_deg = {lat0}\nlon_deg = {lon0}\nalt_m = {alt:.1}\nheading_deg = 0.0\nairspeed_mps = 30.0\n\n\
         [flight_controller.autopilot]\nwaypoint_radius_m = {radius:.1}\nroute = [\n{route}]\n\n\
         [vision]\nenabled = false\n",
        name = kind.name()
    )
}

#[derive(Deserialize)]
struct TruthMsg {
    t_s: f64,
    pos_ned_m: [f64; 3],
    euler_rad: [f64; 3],
}

/// Flies the path in the closed loop and samples its truth.
fn fly(kind: PathKind, dir: &Path) -> anyhow::Result<FlownPath> {
    let text = path_scenario(kind);
    let file = dir.join(format!("{}.toml", kind.name()));
    std::fs::create_dir_all(dir)?;
    std::fs::write(&file, &text)?;
    let scenario = Scenario::parse(&text, &file)?;
    let out_dir = dir.join(kind.name());
    let opts = RunOptions { out_dir: out_dir.clone(), no_vision: true, ..RunOptions::default() };
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let summary = runtime.block_on(crate::run(&file, &text, &scenario, &opts))?;
    if let Some(why) = summary.aborted {
        anyhow::bail!("the {} path's run was aborted: {why}", kind.name());
    }
    let log = crate::telemetry::read_log(&out_dir.join("telemetry.mcap"))?;
    let mut samples = Vec::new();
    let mut origin: Option<Vector3<f64>> = None;
    for m in log.topic::<TruthMsg>("/own/truth") {
        let (_, m) = m?;
        let p = Vector3::from(m.pos_ned_m);
        let o = *origin.get_or_insert(p);
        let e = m.euler_rad;
        samples.push(PoseSample {
            t_s: m.t_s,
            pos_prism_m: p - o + Vector3::new(START_X_M, 0.0, -ALTITUDE_AGL_M),
            q_body_to_ned: UnitQuaternion::from_euler_angles(e[0], e[1], e[2]),
        });
    }
    // The first seconds are the engagement transient, not the path.
    let window = |s: &&PoseSample| (10.0..=90.0).contains(&s.t_s);
    let used: Vec<&PoseSample> = samples.iter().filter(window).collect();
    let (first, last) = (used.first().copied(), used.last().copied());
    let mean_speed_mps = match (first, last) {
        (Some(a), Some(b)) if b.t_s > a.t_s => {
            used.windows(2).map(|w| (w[1].pos_prism_m - w[0].pos_prism_m).norm()).sum::<f64>() / (b.t_s - a.t_s)
        }
        _ => 0.0,
    };
    let zs: Vec<f64> = used.iter().map(|s| s.pos_prism_m.z).collect();
    let altitude_span_m = zs.iter().copied().fold(f64::MIN, f64::max) - zs.iter().copied().fold(f64::MAX, f64::min);
    let max_roll_deg = used.iter().map(|s| s.q_body_to_ned.euler_angles().0.abs().to_degrees()).fold(0.0, f64::max);
    let track_xy_m = samples.iter().step_by(60).map(|s| (s.pos_prism_m.x, s.pos_prism_m.y)).collect();
    Ok(FlownPath { kind, scenario_toml: text, mean_speed_mps, altitude_span_m, max_roll_deg, track_xy_m, samples })
}

impl FlownPath {
    /// Position and attitude at `t_s` (linear / slerp between the FDM steps).
    fn at(&self, t_s: f64) -> Option<(Vector3<f64>, UnitQuaternion<f64>)> {
        let i = self.samples.partition_point(|s| s.t_s <= t_s);
        if i == 0 || i >= self.samples.len() {
            return None;
        }
        let (a, b) = (&self.samples[i - 1], &self.samples[i]);
        let u = (t_s - a.t_s) / (b.t_s - a.t_s);
        Some((a.pos_prism_m.lerp(&b.pos_prism_m, u), a.q_body_to_ned.slerp(&b.q_body_to_ned, u)))
    }
}

/// The camera of one resolution of Table 1.
pub fn table1_camera(width: u32, height: u32) -> PinholeCamera {
    let fx = 376.0 / (HFOV_DEG / 2.0).to_radians().tan() * f64::from(width) / 752.0;
    let fy = 240.0 / (VFOV_DEG / 2.0).to_radians().tan() * f64::from(height) / 480.0;
    PinholeCamera { width, height, fx, fy, cx: f64::from(width) / 2.0, cy: f64::from(height) / 2.0 }
}

/// Eq 5.3, degrees per pixel.
pub fn cpar_deg(cam: &PinholeCamera) -> f64 {
    (1.0 / cam.fx).atan().to_degrees()
}

/// The ground points (5.2.1): uniform in x 0…3000 m, y −1000…1000 m,
/// altitude −7…23 m above ground level (30 m tall, up to 23 m, holes below).
fn feature_points(seed: u64) -> Vec<Vector3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..POINTS)
        .map(|_| {
            let x = rng.random_range(0.0..3000.0);
            let y = rng.random_range(-1000.0..1000.0);
            let alt = rng.random_range(-7.0..23.0);
            Vector3::new(x, y, -alt)
        })
        .collect()
}

use vision::pose::wrap_angle_rad as wrap;

/// One cell of the grid: a path, a camera, a sample time, a precision.
#[derive(Debug, Clone, Copy)]
struct Cell {
    path: usize,
    res: (u32, u32),
    tau_idx: usize,
    tau_s: f64,
    precision: Precision,
}

struct CellResult {
    cell: Cell,
    /// Per pair: t, truth (deg), roll_true at t (rad), per algorithm signed error (deg).
    pairs: Vec<(f64, [f64; 3], f64, SignedErrors)>,
    /// Per pair: the Cramér–Rao bound on roll, pitch, yaw.
    bounds: Vec<Option<RotationBound>>,
    points_sum: usize,
    time_us: BTreeMap<Algorithm, (f64, usize)>,
}

#[allow(clippy::disallowed_methods)] // wall time of the estimators, reported, never fed back
fn now() -> std::time::Instant {
    std::time::Instant::now()
}

fn run_cell(cell: Cell, path: &FlownPath, points: &[Vector3<f64>], opts: &ExperimentOptions) -> CellResult {
    let cam = table1_camera(cell.res.0, cell.res.1);
    let c = camera_from_body();
    let noise = Normal::new(0.0, NOISE_SD_PX).expect("valid σ");
    let t_end = 90.0 - 0.2;
    let n_pairs = ((t_end - 10.0) / opts.pair_step_s).floor() as usize + 1;
    let mut out = CellResult {
        cell,
        pairs: Vec::with_capacity(n_pairs),
        bounds: Vec::with_capacity(n_pairs),
        points_sum: 0,
        time_us: BTreeMap::new(),
    };
    for k in 0..n_pairs {
        let t1 = 10.0 + k as f64 * opts.pair_step_s;
        let (Some((p1, q1)), Some((p2, q2))) = (path.at(t1), path.at(t1 + cell.tau_s)) else { continue };
        // Earth→body DCMs and the camera's view of the points.
        let be1 = q1.to_rotation_matrix().inverse();
        let be2 = q2.to_rotation_matrix().inverse();
        let pair_seed = opts.seed
            ^ ((cell.path as u64) << 56)
            ^ (u64::from(cell.res.0) << 40)
            ^ ((cell.tau_idx as u64) << 32)
            ^ ((cell.precision as u64) << 28)
            ^ k as u64;
        let mut rng = ChaCha8Rng::seed_from_u64(pair_seed);
        let mut corr = Vec::new();
        let mut seen_cam1 = Vec::new();
        for p in points {
            let (x1, x2) = (c * be1 * (p - p1), c * be2 * (p - p2));
            if (p - p1).norm() > VISIBILITY_M || (p - p2).norm() > VISIBILITY_M {
                continue;
            }
            let (Some(a), Some(b)) = (cam.project(&x1), cam.project(&x2)) else { continue };
            let inside = |q: [f64; 2]| {
                (-0.5..f64::from(cam.width) - 0.5).contains(&q[0])
                    && (-0.5..f64::from(cam.height) - 0.5).contains(&q[1])
            };
            if !(inside(a) && inside(b)) {
                continue;
            }
            let mut apply = |q: [f64; 2]| -> [f64; 2] {
                match cell.precision {
                    Precision::Absolute => q,
                    Precision::Subpixel => [q[0] + noise.sample(&mut rng), q[1] + noise.sample(&mut rng)],
                    Precision::Pixelized => [q[0].round(), q[1].round()],
                    Precision::PixelizedNoise => {
                        [q[0].round() + noise.sample(&mut rng), q[1].round() + noise.sample(&mut rng)]
                    }
                }
            };
            corr.push(Correspondence { first_px: apply(a), second_px: apply(b) });
            seen_cam1.push(x1);
        }
        out.points_sum += corr.len();
        // The bound at the truth of this pair: x₂ = R·x₁ + t in camera axes.
        let views = TwoViews {
            cam: &cam,
            points_cam1_m: &seen_cam1,
            rotation_cam: c * be2 * be1.inverse() * c.inverse(),
            translation_cam_m: c * be2 * (p1 - p2),
            cam_from_body: c,
        };
        let bound = cell.precision.noise_sd_px().and_then(|sd| rotation_bound(&views, sd));
        out.bounds.push(bound);
        let truth_delta = be2 * be1.inverse();
        let truth = euler_321_rad(&truth_delta);
        let truth_deg = truth.map(f64::to_degrees);
        let roll1 = euler_321_rad(&be1)[0];
        let robust = RobustConfig { seed: pair_seed, ..RobustConfig::default() };
        let mut errs = BTreeMap::new();
        for alg in Algorithm::ALL {
            let start = now();
            let est = estimate_rotation(alg, &cam, &corr, &robust);
            let dt = start.elapsed().as_secs_f64() * 1e6;
            let e = out.time_us.entry(alg).or_insert((0.0, 0));
            e.0 += dt;
            e.1 += 1;
            let err = est.ok().map(|est| {
                let d = euler_321_rad(&attitude_change_body(&est.rotation_cam, &c));
                [0, 1, 2].map(|i| wrap(d[i] - truth[i]).to_degrees())
            });
            errs.insert(alg, err);
        }
        out.pairs.push((t1, truth_deg, roll1, errs));
    }
    out
}

/// The mean over a cell's pairs of the least mean |error| on one angle
/// (σ·√(2/π) of the bound's σ, deg); none when no pair has one.
fn mean_bound(bounds: &[Option<RotationBound>], angle: usize) -> Option<f64> {
    let v: Vec<f64> = bounds.iter().flatten().map(|b| b.mean_abs_rad()[angle].to_degrees()).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// The mean over pairs of (error / bound σ)² for one angle; none without bounds.
fn mse_over_bound(errs: &[Option<[f64; 3]>], bounds: &[Option<RotationBound>], angle: usize) -> Option<f64> {
    let v: Vec<f64> = errs
        .iter()
        .zip(bounds)
        .filter_map(|(e, b)| {
            let sd_deg = b.as_ref()?.sd_rad[angle].to_degrees();
            (sd_deg > 0.0).then_some((e.as_ref()?[angle] / sd_deg).powi(2))
        })
        .collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Mean, median and corrected standard deviation of |values|.
pub fn abs_stats(values: &[f64]) -> (f64, f64, f64) {
    if values.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let mut a: Vec<f64> = values.iter().map(|v| v.abs()).collect();
    a.sort_by(f64::total_cmp);
    let n = a.len();
    let mean = a.iter().sum::<f64>() / n as f64;
    let median = if n % 2 == 1 { a[n / 2] } else { 0.5 * (a[n / 2 - 1] + a[n / 2]) };
    let sd = if n > 1 { (a.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { 0.0 };
    (mean, median, sd)
}

/// Least-squares f per sample time, for pitch and for yaw separately, from
/// the homography's signed errors (absolute precision, the 752×480 camera)
/// of one or more paths.
fn fit_correction(results: &[&CellResult], speed_mps: f64) -> HomographyCorrection {
    // Per τ: (τ, pitch numerator, pitch denominator, yaw numerator, yaw denominator).
    let mut by_tau: BTreeMap<usize, (f64, [f64; 4])> = BTreeMap::new();
    for r in results {
        let e = by_tau.entry(r.cell.tau_idx).or_insert((r.cell.tau_s, [0.0; 4]));
        for (_, _, roll, errs) in &r.pairs {
            let Some(Some(err)) = errs.get(&Algorithm::Homography) else { continue };
            let (cp, cy) = HomographyCorrection::corrections_rad(1.0, *roll);
            // Correction added to the estimate: f ≈ −error / coefficient.
            e.1[0] -= cp * err[1].to_radians();
            e.1[1] += cp * cp;
            e.1[2] -= cy * err[2].to_radians();
            e.1[3] += cy * cy;
        }
    }
    let ratio = |num: f64, den: f64| if den > 0.0 { num / den } else { 0.0 };
    HomographyCorrection {
        altitude_agl_m: ALTITUDE_AGL_M,
        speed_mps,
        table: by_tau.values().map(|&(tau, s)| (tau, ratio(s[0], s[1]))).collect(),
        yaw_table: by_tau.values().map(|&(tau, s)| (tau, ratio(s[2], s[3]))).collect(),
    }
}

/// Runs the whole grid.
pub fn run_experiment(opts: &ExperimentOptions, progress: bool) -> anyhow::Result<ExperimentReport> {
    let scratch = tempdir_for(opts)?;
    let mut paths = Vec::new();
    for &kind in &opts.paths {
        if progress {
            eprintln!("flying the {} path (JSBSim + autopilot)…", kind.name());
        }
        paths.push(fly(kind, &scratch.0)?);
    }
    if scratch.1 {
        std::fs::remove_dir_all(&scratch.0).ok();
    }
    let points = feature_points(opts.seed);
    let mut cells = Vec::new();
    for p in 0..paths.len() {
        for &res in &opts.resolutions {
            for (tau_idx, &tau_s) in opts.sample_times_s.iter().enumerate() {
                for precision in Precision::ALL {
                    cells.push(Cell { path: p, res, tau_idx, tau_s, precision });
                }
            }
        }
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(Vec::with_capacity(cells.len()));
    let total = cells.len();
    std::thread::scope(|s| {
        for _ in 0..opts.jobs.max(1) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&cell) = cells.get(i) else { break };
                    let r = run_cell(cell, &paths[cell.path], &points, opts);
                    let mut guard = results.lock().unwrap_or_else(|e| e.into_inner());
                    guard.push((i, r));
                    if progress && guard.len() % 20 == 0 {
                        eprint!("\r{}/{total} cells", guard.len());
                    }
                }
            });
        }
    });
    if progress {
        eprintln!("\r{total}/{total} cells");
    }
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|(i, _)| *i);
    let results: Vec<CellResult> = results.into_iter().map(|(_, r)| r).collect();

    // The correction, fitted per path on the 752×480 absolute cells.
    let is_fit_cell = |r: &CellResult| r.cell.res == (752, 480) && r.cell.precision == Precision::Absolute;
    let mut correction_by_path = BTreeMap::new();
    for (pi, p) in paths.iter().enumerate() {
        let own: Vec<&CellResult> = results.iter().filter(|r| r.cell.path == pi && is_fit_cell(r)).collect();
        if !own.is_empty() {
            correction_by_path.insert(p.kind.name().to_owned(), fit_correction(&own, p.mean_speed_mps));
        }
    }
    let all_fit: Vec<&CellResult> = results.iter().filter(|r| is_fit_cell(r)).collect();
    let mean_speed = paths.iter().map(|p| p.mean_speed_mps).sum::<f64>() / paths.len().max(1) as f64;
    let correction = fit_correction(&all_fit, mean_speed);

    let mut rows = Vec::new();
    let mut series = Vec::new();
    let mut timings: BTreeMap<Algorithm, (f64, usize)> = BTreeMap::new();
    for r in &results {
        let path = &paths[r.cell.path];
        // Held out: the other path's fit (the path's own when it flew alone).
        let other = paths.iter().find(|p| p.kind != path.kind).unwrap_or(path);
        let corr_table = correction_by_path.get(other.kind.name()).unwrap_or(&correction);
        let f = corr_table.f_rad(r.cell.tau_s, ALTITUDE_AGL_M, path.mean_speed_mps);
        let f_yaw = corr_table.f_yaw_rad(r.cell.tau_s, ALTITUDE_AGL_M, path.mean_speed_mps);
        let corrected: Vec<Option<[f64; 3]>> = r
            .pairs
            .iter()
            .map(|(_, _, roll, errs)| {
                errs.get(&Algorithm::Homography).copied().flatten().map(|e| {
                    let (cp, _) = HomographyCorrection::corrections_rad(f, *roll);
                    let (_, cy) = HomographyCorrection::corrections_rad(f_yaw, *roll);
                    [e[0], e[1] + cp.to_degrees(), e[2] + cy.to_degrees()]
                })
            })
            .collect();
        let cam = table1_camera(r.cell.res.0, r.cell.res.1);
        let mut push = |name: &str, errs: Vec<Option<[f64; 3]>>| {
            let ok: Vec<[f64; 3]> = errs.iter().flatten().copied().collect();
            for (ai, angle) in ANGLES.iter().enumerate() {
                let v: Vec<f64> = ok.iter().map(|e| e[ai]).collect();
                let (mean_deg, median_deg, sd_deg) = abs_stats(&v);
                rows.push(ErrorRow {
                    algorithm: name.to_owned(),
                    precision: r.cell.precision.name().to_owned(),
                    angle: (*angle).to_owned(),
                    cpar_deg_per_px: cpar_deg(&cam),
                    resolution: [r.cell.res.0, r.cell.res.1],
                    sample_time_s: r.cell.tau_s,
                    path: path.kind.name().to_owned(),
                    mean_deg,
                    median_deg,
                    sd_deg,
                    pairs: errs.len(),
                    failures: errs.len() - ok.len(),
                    mean_points: r.points_sum as f64 / r.pairs.len().max(1) as f64,
                    bound_mean_deg: mean_bound(&r.bounds, ai),
                    mse_over_bound: mse_over_bound(&errs, &r.bounds, ai),
                });
            }
        };
        for alg in Algorithm::ALL {
            push(alg.name(), r.pairs.iter().map(|p| p.3.get(&alg).copied().flatten()).collect());
        }
        push("homography_corrected", corrected.clone());
        for (alg, (sum, n)) in &r.time_us {
            let e = timings.entry(*alg).or_insert((0.0, 0));
            e.0 += sum;
            e.1 += n;
        }
        series.push(PairSeries {
            path: path.kind,
            resolution: r.cell.res,
            sample_time_s: r.cell.tau_s,
            precision: r.cell.precision,
            pairs: r.pairs.iter().map(|(t, tr, _, e)| (*t, *tr, e.clone())).collect(),
            corrected,
        });
    }
    let timings_us = timings.into_iter().map(|(a, (s, n))| (a.name().to_owned(), s / n.max(1) as f64)).collect();
    Ok(ExperimentReport { rows, correction_by_path, correction, paths, series, timings_us })
}

/// Where the flown paths go: `OUT/paths` (kept) or a scratch folder (removed).
fn tempdir_for(opts: &ExperimentOptions) -> anyhow::Result<(PathBuf, bool)> {
    Ok(match &opts.out_dir {
        Some(d) => (d.join("paths"), false),
        None => (std::env::temp_dir().join(format!("saa-rotation-{}", std::process::id())), true),
    })
}

/// The thesis's published numbers (Tables 2 and 3), degrees.
pub const TABLE3_ROLL_MEAN: [(&str, [f64; 3]); 4] = [
    ("five_point", [3.171e-11, 1.234e-1, 9.371e-2]),
    ("eight_point", [2.087e-3, 1.080e-2, 5.476e-1]),
    ("homography", [5.065e-2, 7.150e-2, 1.169e-1]),
    ("mlesac", [1.323e-3, 1.959e-3, 3.240e-1]),
];
/// Table 2: homography yaw, CPAR 0.055, (mean, median, sd) per precision.
pub const TABLE2_HOMOGRAPHY_YAW: [(&str, [f64; 3]); 4] = [
    ("absolute", [4.422e-2, 3.119e-2, 4.670e-2]),
    ("subpixel", [4.609e-2, 3.278e-2, 5.065e-2]),
    ("pixelized", [6.036e-2, 3.845e-2, 6.924e-2]),
    ("pixelized_noise", [7.002e-2, 4.051e-2, 9.379e-2]),
];

impl ExperimentReport {
    /// Mean correspondences per pair for one camera and sample time.
    fn mean_points(&self, res: (u32, u32), tau: f64) -> f64 {
        let v: Vec<f64> = self
            .rows
            .iter()
            .filter(|r| r.resolution == [res.0, res.1] && (r.sample_time_s - tau).abs() < 1e-9)
            .map(|r| r.mean_points)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    }

    /// The Cramér–Rao bound of one cell (mean absolute error, deg), pooled
    /// over the paths; it does not depend on the algorithm.
    pub fn pooled_bound(&self, prec: &str, angle: &str, res: (u32, u32), tau: f64) -> Option<f64> {
        let v: Vec<f64> =
            self.cell_rows("homography", prec, angle, res, tau).filter_map(|r| r.bound_mean_deg).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }

    /// One cell's rows, one per path.
    fn cell_rows<'a>(
        &'a self,
        alg: &'a str,
        prec: &'a str,
        angle: &'a str,
        res: (u32, u32),
        tau: f64,
    ) -> impl Iterator<Item = &'a ErrorRow> + 'a {
        self.rows.iter().filter(move |r| {
            r.algorithm == alg
                && r.precision == prec
                && r.angle == angle
                && r.resolution == [res.0, res.1]
                && (r.sample_time_s - tau).abs() < 1e-9
        })
    }

    /// Rows of one cell, pooled over the paths (mean of the paths' values).
    fn pooled(&self, alg: &str, prec: &str, angle: &str, res: (u32, u32), tau: f64) -> Option<(f64, f64, f64)> {
        let v: Vec<&ErrorRow> = self.cell_rows(alg, prec, angle, res, tau).collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len() as f64;
        Some((
            v.iter().map(|r| r.mean_deg).sum::<f64>() / n,
            v.iter().map(|r| r.median_deg).sum::<f64>() / n,
            v.iter().map(|r| r.sd_deg).sum::<f64>() / n,
        ))
    }

    /// The terminal tables: every algorithm at the thesis's camera and 40 ms,
    /// then Table 3 and Table 2 side by side with the thesis.
    pub fn human(&self) -> String {
        let mut s = String::new();
        for p in &self.paths {
            let _ = writeln!(
                s,
                "path {:<11} {:.1} m/s, altitude within {:.1} m, |roll| up to {:.1}°",
                p.kind.name(),
                p.mean_speed_mps,
                p.altitude_span_m,
                p.max_roll_deg
            );
        }
        let tau = TABLE_SAMPLE_TIME_S;
        let cam = table1_camera(752, 480);
        let _ = writeln!(
            s,
            "\nmean |error| of the attitude increment, deg — 752×480 (CPAR {:.3}°/px), τ = {:.0} ms, mean over the paths",
            cpar_deg(&cam),
            tau * 1e3
        );
        let _ = writeln!(s, "({:.1} correspondences per frame pair on average)", self.mean_points((752, 480), tau));
        let _ = writeln!(s, "{:<22}{:<17}{:>11}{:>11}{:>11}", "algorithm", "precision", "roll", "pitch", "yaw");
        let algs = ["homography", "homography_corrected", "eight_point", "five_point", "mlesac"];
        for alg in algs {
            for prec in Precision::ALL {
                let v: Vec<String> = ANGLES
                    .iter()
                    .map(|a| {
                        self.pooled(alg, prec.name(), a, (752, 480), tau)
                            .map_or("—".into(), |x| format!("{:.3e}", x.0))
                    })
                    .collect();
                let _ = writeln!(s, "{alg:<22}{:<17}{:>11}{:>11}{:>11}", prec.name(), v[0], v[1], v[2]);
            }
        }
        for prec in Precision::ALL.iter().filter(|p| p.noise_sd_px().is_some()) {
            let v: Vec<String> = ANGLES
                .iter()
                .map(|a| {
                    self.pooled_bound(prec.name(), a, (752, 480), tau).map_or("—".into(), |x| format!("{x:.3e}"))
                })
                .collect();
            let label = if *prec == Precision::Subpixel { "Cramér–Rao bound" } else { "(Gaussian, same σ)" };
            let _ = writeln!(s, "{label:<22}{:<17}{:>11}{:>11}{:>11}", prec.name(), v[0], v[1], v[2]);
        }
        let _ = writeln!(s, "\nTable 3 — roll mean |error|, deg, CPAR 0.093, τ = 40 ms: ours / thesis (ratio)");
        // Only the subpixel noise is Gaussian; for rounding the same-variance
        // Gaussian bound is shown for scale but bounds nothing.
        let bounds = [None, self.pooled_bound("subpixel", "roll", (752, 480), tau), None];
        let _ = writeln!(
            s,
            "{:<13}  subpixel {} (Cramér–Rao: an efficient unbiased estimator's mean |error|; thesis<bound: the thesis is below it)",
            "bound",
            bounds[1].map_or("—".into(), |b| format!("{b:.2e}")),
        );
        for (alg, thesis) in TABLE3_ROLL_MEAN {
            let _ = write!(s, "{alg:<13}");
            for (k, prec) in ["absolute", "subpixel", "pixelized"].iter().enumerate() {
                match self.pooled(alg, prec, "roll", (752, 480), tau) {
                    Some(x) => {
                        // A thesis cell under the bound is flagged: no estimator reaches it on this data.
                        let below = bounds[k].is_some_and(|b| thesis[k] < b);
                        let flag = if below { " thesis<bound" } else { "" };
                        let _ = write!(s, "  {prec} {:.2e}/{:.2e} ({:.2}){flag}", x.0, thesis[k], x.0 / thesis[k]);
                    }
                    None => {
                        let _ = write!(s, "  {prec} —");
                    }
                }
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(
            s,
            "\nTable 2 — homography yaw |error|, deg, CPAR 0.055 (1280×817), τ = 40 ms: mean, median, sd — ours / thesis"
        );
        for (prec, thesis) in TABLE2_HOMOGRAPHY_YAW {
            for alg in ["homography", "homography_corrected"] {
                match self.pooled(alg, prec, "yaw", (1280, 817), tau) {
                    Some(x) => {
                        let _ = writeln!(
                            s,
                            "{prec:<16}{alg:<22}{:.2e}/{:.2e}  {:.2e}/{:.2e}  {:.2e}/{:.2e}",
                            x.0, thesis[0], x.1, thesis[1], x.2, thesis[2]
                        );
                    }
                    None => {
                        let _ = writeln!(s, "{prec:<16}{alg:<22}— (1280×817 not in this run)");
                    }
                }
            }
        }
        let _ = writeln!(s, "\nµs per estimate (mean over every pair of the run, this machine):");
        for (alg, us) in &self.timings_us {
            let _ = writeln!(s, "  {alg:<12} {us:>8.1}");
        }
        s
    }

    /// rotation_errors.json, homography_correction.json, the figures.
    pub fn write(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir)?;
        let mut written = Vec::new();
        let mut put = |name: &str, text: String| -> anyhow::Result<()> {
            let p = dir.join(name);
            std::fs::write(&p, text)?;
            written.push(p);
            Ok(())
        };
        put("rotation_errors.json", serde_json::to_string_pretty(&self.rows)?)?;
        put(
            "homography_correction.json",
            serde_json::to_string_pretty(&serde_json::json!({
                "run_time": self.correction,
                "by_path": self.correction_by_path,
            }))?,
        )?;
        for (name, plot) in self.figures() {
            put(&name, plot.to_svg())?;
        }
        Ok(written)
    }

    fn figures(&self) -> Vec<(String, Plot)> {
        const COLORS: [(&str, &str); 5] = [
            ("five_point", "#1f4fd8"),
            ("eight_point", "#d62728"),
            ("homography", "#2ca02c"),
            ("mlesac", "#c020c0"),
            ("homography_corrected", "#8c6d31"),
        ];
        let color = |a: &str| COLORS.iter().find(|c| c.0 == a).map_or("#000", |c| c.1);
        let mut figs = Vec::new();
        let series_for = |prec: Precision| {
            self.series.iter().find(|s| {
                s.path == PathKind::Sinusoidal
                    && s.resolution == (752, 480)
                    && (s.sample_time_s - TABLE_SAMPLE_TIME_S).abs() < 1e-9
                    && s.precision == prec
            })
        };
        let cam = table1_camera(752, 480);
        let sub = format!("sinusoidal path, 752×480, CPAR {:.3}°/px, τ = 40 ms", cpar_deg(&cam));
        let time_plot = |prec: Precision, angle: usize, title: &str, file: &str| -> Option<(String, Plot)> {
            let ps = series_for(prec)?;
            let mut plot = Plot {
                title: title.into(),
                subtitle: format!("{sub}, {} precision", prec.name()),
                x_label: "time along the path, s".into(),
                y_label: format!("|{} error|, deg", ANGLES[angle]),
                log_y: true,
                ..Plot::default()
            };
            for alg in Algorithm::ALL {
                let pts = ps
                    .pairs
                    .iter()
                    .filter_map(|(t, _, e)| e.get(&alg).copied().flatten().map(|e| (*t, e[angle].abs())))
                    .collect();
                plot.series.push(Series {
                    name: alg.name().into(),
                    color: color(alg.name()),
                    style: Style::Markers,
                    points: pts,
                });
            }
            Some((file.into(), plot))
        };
        if let Some(ps) = series_for(Precision::Absolute) {
            let mut plot = Plot {
                title: "Roll increment between frames (cf. Fig 5.8, top)".into(),
                subtitle: format!("{sub}, absolute precision"),
                x_label: "time along the path, s".into(),
                y_label: "roll increment, deg".into(),
                ..Plot::default()
            };
            plot.series.push(Series {
                name: "truth".into(),
                color: "#000",
                style: Style::Line,
                points: ps.pairs.iter().map(|(t, tr, _)| (*t, tr[0])).collect(),
            });
            for alg in Algorithm::ALL {
                let pts = ps
                    .pairs
                    .iter()
                    .filter_map(|(t, tr, e)| e.get(&alg).copied().flatten().map(|e| (*t, tr[0] + e[0])))
                    .collect();
                plot.series.push(Series {
                    name: alg.name().into(),
                    color: color(alg.name()),
                    style: Style::Markers,
                    points: pts,
                });
            }
            figs.push(("fig5_8_roll_absolute.svg".into(), plot));
            // Fig 5.6/5.7: the homography's pitch error with and without the correction.
            let mut plot = Plot {
                title: "Homography pitch error without / with the translation correction (cf. Fig 5.7)".into(),
                subtitle: format!("{sub}, absolute precision; correction fitted on the other path"),
                x_label: "time along the path, s".into(),
                y_label: "|pitch error|, deg".into(),
                log_y: true,
                ..Plot::default()
            };
            let raw = ps
                .pairs
                .iter()
                .filter_map(|(t, _, e)| e.get(&Algorithm::Homography).copied().flatten().map(|e| (*t, e[1].abs())));
            plot.series.push(Series {
                name: "homography".into(),
                color: color("homography"),
                style: Style::Markers,
                points: raw.collect(),
            });
            let cor = ps.pairs.iter().zip(&ps.corrected).filter_map(|((t, ..), c)| c.map(|c| (*t, c[1].abs())));
            plot.series.push(Series {
                name: "corrected".into(),
                color: color("homography_corrected"),
                style: Style::Markers,
                points: cor.collect(),
            });
            figs.push(("fig5_7_homography_correction.svg".into(), plot));
        }
        figs.extend(time_plot(
            Precision::Absolute,
            0,
            "Roll error, absolute precision (cf. Fig 5.8, bottom)",
            "fig5_8_roll_error_absolute.svg",
        ));
        figs.extend(time_plot(
            Precision::Subpixel,
            0,
            "Roll error with sub-pixel noise (cf. Fig 5.10)",
            "fig5_10_roll_error_subpixel.svg",
        ));
        figs.extend(time_plot(
            Precision::Pixelized,
            1,
            "Pitch error with pixelization (cf. Fig 5.12)",
            "fig5_12_pitch_error_pixelized.svg",
        ));
        // Mean error against the sample time (Fig 5.9, 5.11).
        for (prec, file, title) in [
            (
                Precision::Absolute,
                "fig5_9_pitch_mean_vs_sample_time_absolute.svg",
                "Pitch mean error vs sample time, absolute precision (cf. Fig 5.9)",
            ),
            (
                Precision::Subpixel,
                "fig5_11_pitch_mean_vs_sample_time_subpixel.svg",
                "Pitch mean error vs sample time, sub-pixel noise (cf. Fig 5.11)",
            ),
        ] {
            let mut plot = Plot {
                title: title.into(),
                subtitle: "sinusoidal path, 752×480".into(),
                x_label: "sample time, s".into(),
                y_label: "mean |pitch error|, deg".into(),
                log_y: true,
                ..Plot::default()
            };
            for (alg, col) in COLORS {
                let pts = self
                    .rows
                    .iter()
                    .filter(|r| {
                        r.algorithm == alg
                            && r.precision == prec.name()
                            && r.angle == "pitch"
                            && r.path == "sinusoidal"
                            && r.resolution == [752, 480]
                    })
                    .map(|r| (r.sample_time_s, r.mean_deg))
                    .collect();
                plot.series.push(Series { name: alg.into(), color: col, style: Style::LineMarkers, points: pts });
            }
            figs.push((file.into(), plot));
        }
        // Fig 5.13: roll mean error against CPAR, pixelized.
        let mut plot = Plot {
            title: "Roll mean error vs CPAR, pixelized (cf. Fig 5.13)".into(),
            subtitle: "sinusoidal path, τ = 40 ms".into(),
            x_label: "CPAR, deg/px".into(),
            y_label: "mean |roll error|, deg".into(),
            log_y: true,
            ..Plot::default()
        };
        for (alg, col) in COLORS {
            let mut pts: Vec<(f64, f64)> = self
                .rows
                .iter()
                .filter(|r| {
                    r.algorithm == alg
                        && r.precision == "pixelized"
                        && r.angle == "roll"
                        && r.path == "sinusoidal"
                        && (r.sample_time_s - TABLE_SAMPLE_TIME_S).abs() < 1e-9
                })
                .map(|r| (r.cpar_deg_per_px, r.mean_deg))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            plot.series.push(Series { name: alg.into(), color: col, style: Style::LineMarkers, points: pts });
        }
        figs.push(("fig5_13_roll_mean_vs_cpar_pixelized.svg".into(), plot));
        // Fig 5.2/5.3: the paths, top view.
        let mut plot = Plot {
            title: "Flight paths (cf. Fig 5.2, 5.3), top view".into(),
            subtitle: "prism frame: x north from the point field's near edge".into(),
            x_label: "east, m".into(),
            y_label: "north, m".into(),
            equal_axes: true,
            ..Plot::default()
        };
        for (p, col) in self.paths.iter().zip(["#1f4fd8", "#d62728"]) {
            plot.series.push(Series {
                name: p.kind.name().into(),
                color: col,
                style: Style::Line,
                points: p.track_xy_m.iter().map(|&(n, e)| (e, n)).collect(),
            });
        }
        figs.push(("paths.svg".into(), plot));
        figs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table1_cameras_have_the_thesis_cpar() {
        let want = [0.12, 0.093, 0.068, 0.055, 0.046, 0.041];
        for ((w, h), c) in RESOLUTIONS.iter().zip(want) {
            let got = cpar_deg(&table1_camera(*w, *h));
            assert!((got - c).abs() / c < 0.04, "{w}×{h}: {got} vs {c}");
        }
        assert!((cpar_deg(&table1_camera(752, 480)) - 0.09297).abs() < 2e-4);
    }

    #[test]
    fn stats_are_of_absolute_values_with_the_corrected_sd() {
        let (m, med, sd) = abs_stats(&[-1.0, 2.0, -3.0, 4.0]);
        assert_eq!((m, med), (2.5, 2.5));
        assert!((sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn correction_follows_eq_5_19_and_interpolates() {
        let c = HomographyCorrection {
            altitude_agl_m: 100.0,
            speed_mps: 30.0,
            table: vec![(0.02, 1e-4), (0.04, 3e-4)],
            yaw_table: vec![(0.02, -1e-4), (0.04, -2e-4)],
        };
        assert!((c.f_rad(0.03, 100.0, 30.0) - 2e-4).abs() < 1e-15);
        assert!((c.f_yaw_rad(0.03, 200.0, 60.0) + 1.5e-4).abs() < 1e-15);
        assert!((c.f_rad(0.03, 200.0, 60.0) - 2e-4).abs() < 1e-15);
        assert!((c.f_rad(0.5, 100.0, 30.0) - 3e-4).abs() < 1e-15);
        let (p, y) = HomographyCorrection::corrections_rad(1.0, 0.0);
        assert_eq!((p, y), (1.0, 1.0));
        let (p, y) = HomographyCorrection::corrections_rad(1.0, 0.3);
        assert!((p - (1.0 + 0.3f64.tan())).abs() < 1e-12 && (y - (1.0 - 0.3f64.tan())).abs() < 1e-12);
    }
}
