//! `saa-sim experiment attitude`: the coupled GPS/IMU/camera attitude EKF
//! of thesis 7.3–7.4 in its three modes on the sinusoidal path of chapter 5,
//! flown in the closed loop with the 752×480 camera rendered and Vision II's
//! five-point increments — GPS only, camera only, both — scored against the
//! truth (cf. Fig 7.6–7.9): the pitch bias of each mode.

use crate::rotation_experiment::{PathKind, path_scenario};
use crate::svg_plot::{Plot, Series, Style};
use crate::{RunOptions, Scenario};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How the experiment runs.
#[derive(Debug, Clone)]
pub struct AttitudeOptions {
    pub out_dir: PathBuf,
    /// Simulated seconds along the path.
    pub duration_s: f64,
    /// Camera frames per second (the thesis: 50).
    pub rate_hz: f64,
    pub seed: u64,
    /// Runs in parallel.
    pub jobs: usize,
    pub modes: Vec<Mode>,
}

impl AttitudeOptions {
    pub fn new(out_dir: PathBuf) -> Self {
        Self { out_dir, duration_s: 90.0, rate_hz: 25.0, seed: 1, jobs: 3, modes: Mode::ALL.to_vec() }
    }
}

/// The three modes of thesis 7.3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    GpsOnly,
    CameraOnly,
    GpsAndCamera,
}

impl Mode {
    pub const ALL: [Mode; 3] = [Mode::GpsOnly, Mode::CameraOnly, Mode::GpsAndCamera];

    pub fn name(self) -> &'static str {
        match self {
            Mode::GpsOnly => "gps_only",
            Mode::CameraOnly => "camera_only",
            Mode::GpsAndCamera => "gps_and_camera",
        }
    }

    fn flags(self) -> (bool, bool) {
        match self {
            Mode::GpsOnly => (true, false),
            Mode::CameraOnly => (false, true),
            Mode::GpsAndCamera => (true, true),
        }
    }

    fn color(self) -> &'static str {
        match self {
            Mode::GpsOnly => "#d62728",
            Mode::CameraOnly => "#2ca02c",
            Mode::GpsAndCamera => "#1f77b4",
        }
    }
}

/// Error statistics of one angle, deg.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct AngleStats {
    /// The mean error: the bias.
    pub mean: f64,
    pub rms: f64,
    pub max_abs: f64,
}

fn angle_stats(v: &[f64]) -> AngleStats {
    crate::saa::stats(v).map_or(AngleStats { mean: 0.0, rms: 0.0, max_abs: 0.0 }, |s| AngleStats {
        mean: s.mean,
        rms: s.rms,
        max_abs: s.max,
    })
}

/// One mode's result.
#[derive(Debug, Clone, Serialize)]
pub struct ModeResult {
    pub mode: Mode,
    /// Roll, pitch, yaw error statistics from `settle_s` on (estimate − truth), deg.
    pub roll: AngleStats,
    pub pitch: AngleStats,
    pub yaw: AngleStats,
    /// Pitch bias over the second half of the run, deg.
    pub pitch_mean_second_half_deg: f64,
    /// |gyro bias estimate − true gyro bias| at the end, deg/s.
    pub gyro_bias_error_end_dps: f64,
    pub accel_bias_error_end_mps2: f64,
    pub camera_updates: u64,
    pub samples: usize,
    /// Pitch bias from `settle_s` to `settle_s` + 20 s (before the path's turns separate the accelerometer bias), deg.
    pub pitch_mean_first_20s_deg: f64,
    /// (t, roll, pitch, yaw error) per vision frame, deg.
    #[serde(skip)]
    pub series: Vec<(f64, [f64; 3])>,
}

#[derive(Debug, Clone, Serialize)]
pub struct AttitudeReport {
    pub path: &'static str,
    pub duration_s: f64,
    pub camera_rate_hz: f64,
    pub settle_s: f64,
    pub modes: Vec<ModeResult>,
}

const SETTLE_S: f64 = 10.0;

/// The path's scenario with the camera, the vision and one mode's aiding.
pub fn scenario_text(mode: Mode, opts: &AttitudeOptions) -> String {
    let (gps, cam) = mode.flags();
    let base = path_scenario(PathKind::Sinusoidal)
        .replace("duration_s = 95.0", &format!("duration_s = {:.1}", opts.duration_s))
        .replace("seed = 1\n", &format!("seed = {}\n", opts.seed))
        .replace("name = \"rotation-path-sinusoidal\"", &format!("name = \"attitude-{}\"", mode.name()));
    let head = base.split("[vision]").next().unwrap_or(&base).to_owned();
    format!(
        "{head}[camera]\npreset = \"cam752\"\n\n\
         [scene]\nground_alt_m = 900.0\nsun_azimuth_deg = 135.0\nsun_elevation_deg = 50.0\n\n\
         [vision]\nrate_hz = {rate}\n\n\
         [estimator.attitude]\nuse_gps = {gps}\nuse_camera = {cam}\n",
        rate = opts.rate_hz
    )
}

#[derive(Deserialize)]
struct Truth {
    euler_rad: [f64; 3],
    inertial_rates_body_radps: [f64; 3],
    specific_force_body_mps2: [f64; 3],
}

#[derive(Deserialize)]
struct Own {
    euler_rad: [f64; 3],
    gyro_bias_radps: [f64; 3],
    accel_bias_mps2: [f64; 3],
}

#[derive(Deserialize)]
struct ImuMsg {
    gyro_body_radps: [f64; 3],
    accel_body_mps2: [f64; 3],
}

fn wrap_deg(a: f64) -> f64 {
    estimator::intruder::wrap_pi(a).to_degrees()
}

fn run_mode(mode: Mode, opts: &AttitudeOptions) -> anyhow::Result<ModeResult> {
    let dir = opts.out_dir.join(mode.name());
    std::fs::create_dir_all(&dir)?;
    let text = scenario_text(mode, opts);
    let file = dir.join("scenario.toml");
    std::fs::write(&file, &text)?;
    let scenario = Scenario::parse(&text, &file)?;
    let run_opts = RunOptions { out_dir: dir.clone(), ..RunOptions::default() };
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let summary = runtime.block_on(crate::run(&file, &text, &scenario, &run_opts))?;
    if let Some(why) = summary.aborted {
        anyhow::bail!("the {} run was aborted: {why}", mode.name());
    }
    let log = crate::telemetry::read_log(&dir.join("telemetry.mcap"))?;
    let mut truth: Option<Truth> = None;
    let (mut gyro_diff, mut accel_diff, mut n_imu) = ([0.0f64; 3], [0.0f64; 3], 0usize);
    let mut series = Vec::new();
    let mut last_own: Option<Own> = None;
    for m in &log.messages {
        match m.topic.as_str() {
            "/own/truth" => truth = serde_json::from_slice(&m.data).ok(),
            "/sensors/imu" => {
                if let (Some(t), Ok(s)) = (&truth, serde_json::from_slice::<ImuMsg>(&m.data)) {
                    for i in 0..3 {
                        gyro_diff[i] += s.gyro_body_radps[i] - t.inertial_rates_body_radps[i];
                        accel_diff[i] += s.accel_body_mps2[i] - t.specific_force_body_mps2[i];
                    }
                    n_imu += 1;
                }
            }
            "/saa/own" => {
                if let (Some(t), Ok(o)) = (&truth, serde_json::from_slice::<Own>(&m.data)) {
                    let e = [0, 1, 2].map(|i| wrap_deg(o.euler_rad[i] - t.euler_rad[i]));
                    series.push((m.log_time_ns as f64 * 1e-9, e));
                    last_own = Some(o);
                }
            }
            _ => {}
        }
    }
    // The IMU's constant biases: the mean of sample − truth (its noise is white).
    let n = n_imu.max(1) as f64;
    let (bg, ba) = (gyro_diff.map(|d| d / n), accel_diff.map(|d| d / n));
    let settled: Vec<&(f64, [f64; 3])> = series.iter().filter(|(t, _)| *t >= SETTLE_S).collect();
    let col = |k: usize| settled.iter().map(|(_, e)| e[k]).collect::<Vec<f64>>();
    let half = opts.duration_s / 2.0;
    let second: Vec<f64> = series.iter().filter(|(t, _)| *t >= half).map(|(_, e)| e[1]).collect();
    let (gb, ab) = match &last_own {
        Some(o) => (
            (0..3).map(|i| (o.gyro_bias_radps[i] - bg[i]).powi(2)).sum::<f64>().sqrt().to_degrees(),
            (0..3).map(|i| (o.accel_bias_mps2[i] - ba[i]).powi(2)).sum::<f64>().sqrt(),
        ),
        None => (f64::NAN, f64::NAN),
    };
    let camera_updates = summary.vision.as_ref().and_then(|v| v.rotation.as_ref()).map_or(0, |r| r.estimates);
    Ok(ModeResult {
        mode,
        roll: angle_stats(&col(0)),
        pitch: angle_stats(&col(1)),
        yaw: angle_stats(&col(2)),
        pitch_mean_second_half_deg: second.iter().sum::<f64>() / second.len().max(1) as f64,
        pitch_mean_first_20s_deg: {
            let early: Vec<f64> =
                series.iter().filter(|(t, _)| *t >= SETTLE_S && *t < SETTLE_S + 20.0).map(|(_, e)| e[1]).collect();
            early.iter().sum::<f64>() / early.len().max(1) as f64
        },
        gyro_bias_error_end_dps: gb,
        accel_bias_error_end_mps2: ab,
        camera_updates: if mode.flags().1 { camera_updates } else { 0 },
        samples: settled.len(),
        series,
    })
}

/// Runs the three modes (in parallel up to `jobs`) and writes the report and figures.
pub fn run_attitude_experiment(opts: &AttitudeOptions) -> anyhow::Result<AttitudeReport> {
    std::fs::create_dir_all(&opts.out_dir)?;
    let results: Vec<anyhow::Result<ModeResult>> = std::thread::scope(|s| {
        let mut out = Vec::new();
        for chunk in opts.modes.chunks(opts.jobs.max(1)) {
            let handles: Vec<_> = chunk.iter().map(|&m| s.spawn(move || run_mode(m, opts))).collect();
            for h in handles {
                out.push(h.join().unwrap_or_else(|_| Err(anyhow::anyhow!("a mode's run panicked"))));
            }
        }
        out
    });
    let modes = results.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
    let report = AttitudeReport {
        path: "sinusoidal",
        duration_s: opts.duration_s,
        camera_rate_hz: opts.rate_hz,
        settle_s: SETTLE_S,
        modes,
    };
    write(&report, &opts.out_dir)?;
    Ok(report)
}

fn write(report: &AttitudeReport, dir: &Path) -> anyhow::Result<()> {
    std::fs::write(dir.join("attitude_errors.json"), serde_json::to_string_pretty(report)? + "\n")?;
    for (k, angle) in ["roll", "pitch", "yaw"].iter().enumerate() {
        let mut plot = Plot {
            title: format!("Attitude EKF {angle} error by aiding mode (cf. Fig 7.7, 7.9)"),
            subtitle: format!(
                "sinusoidal path, 752×480 camera at {} Hz, five-point increments; estimate − truth",
                report.camera_rate_hz
            ),
            x_label: "time, s".into(),
            y_label: format!("{angle} error, deg"),
            ..Plot::default()
        };
        for m in &report.modes {
            plot.series.push(Series {
                name: m.mode.name().replace('_', " "),
                color: m.mode.color(),
                style: Style::Line,
                points: m.series.iter().map(|(t, e)| (*t, e[k])).collect(),
            });
        }
        std::fs::write(dir.join(format!("attitude_{angle}_error.svg")), plot.to_svg())?;
    }
    Ok(())
}

impl AttitudeReport {
    pub fn human(&self) -> String {
        let mut s = format!(
            "attitude EKF on the {} path, {:.0} s, camera {} Hz; errors from t = {:.0} s (estimate − truth, deg)\n",
            self.path, self.duration_s, self.camera_rate_hz, self.settle_s
        );
        s += "mode             roll mean/rms    pitch mean/rms   yaw mean/rms     pitch bias 10-30 s / 2nd half  gyro bias err  accel bias err\n";
        for m in &self.modes {
            s += &format!(
                "{:16} {:+.3}/{:.3}     {:+.3}/{:.3}     {:+.3}/{:.3}     {:+.3}° / {:+.3}°               {:.4} °/s     {:.4} m/s²\n",
                m.mode.name(),
                m.roll.mean,
                m.roll.rms,
                m.pitch.mean,
                m.pitch.rms,
                m.yaw.mean,
                m.yaw.rms,
                m.pitch_mean_first_20s_deg,
                m.pitch_mean_second_half_deg,
                m.gyro_bias_error_end_dps,
                m.accel_bias_error_end_mps2
            );
        }
        s
    }
}
