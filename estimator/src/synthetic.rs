//! Synthetic straight-line encounters for the intruder filter's Monte Carlo
//! checks: true kinematics of both aircraft and camera measurements drawn
//! from the filter's own noise model (white pixel noise on the line of
//! sight and φ, α with a fixed σ where the wing is off the horizontal plane).
//! The rendered chain is tested separately; this isolates the estimator.

use crate::intruder::{
    AlphaMeasurement, BearingMeasurement, IntruderEkf, IntruderEkfConfig, State, fold_half_turn, size_response_at,
};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};
use serde::Serialize;

/// One encounter and how it is measured.
#[derive(Debug, Clone, PartialEq)]
pub struct EncounterSpec {
    pub own_speed_mps: f64,
    pub intruder_speed_mps: f64,
    /// Intruder course minus own course (180° head-on, 90° from the left… ), deg.
    pub relative_track_deg: f64,
    /// True range when the track is first confirmed, m.
    pub first_range_m: f64,
    /// Intruder height above the own aircraft at the CPA, m.
    pub vertical_offset_m: f64,
    /// Horizontal miss distance at the CPA, m (to the right of the own track).
    pub horizontal_miss_m: f64,
    /// Own altitude changes, each a segment: start after first detection (s),
    /// vertical speed (m/s, up), duration (s). Overlapping segments add.
    pub own_climb: Vec<(f64, f64, f64)>,
    /// Measurement rate and how long after first detection, Hz / s.
    pub rate_hz: f64,
    pub duration_s: f64,
    /// Camera: one pixel as an angle, rad (Orca 752 px over 63°: 1/614).
    pub pixel_rad: f64,
    /// α measured (with `alpha_sigma_deg`) once the intruder is this far off the horizontal plane, px.
    pub alpha_from_height_px: Option<f64>,
    pub alpha_sigma_deg: f64,
    /// The intruder flies the filter's own process model: white acceleration
    /// of the filter's σ about the nominal straight track (false: exactly
    /// straight, which leaves the filter conservative by its process noise).
    pub intruder_white_accel: bool,
    /// Draw the whole encounter from the filter's own model (the consistency
    /// test's encounters): the intruder's velocity from the filter's prior
    /// (zero mean, σ horizontal / vertical), first seen at `first_range_m`
    /// on a line of sight uniform within ±60° azimuth and ±5° elevation of
    /// the own course; `intruder_speed_mps`, `relative_track_deg` and the
    /// miss distances are then unused.
    pub from_filter_prior: bool,
    /// σ of the own attitude estimate's tilt and heading error, rad: a bias
    /// on every line of sight, first-order Gauss–Markov with the filter's
    /// correlation time (the filter's own model of it).
    pub attitude_sigma_rad: f64,
    pub heading_sigma_rad: f64,
}

impl Default for EncounterSpec {
    fn default() -> Self {
        Self {
            own_speed_mps: 30.0,
            intruder_speed_mps: 50.0,
            relative_track_deg: 90.0,
            first_range_m: 2000.0,
            vertical_offset_m: 0.0,
            horizontal_miss_m: 0.0,
            own_climb: Vec::new(),
            rate_hz: 10.0,
            duration_s: 25.0,
            pixel_rad: 1.0 / 614.0,
            alpha_from_height_px: None,
            alpha_sigma_deg: 10.0,
            intruder_white_accel: true,
            from_filter_prior: false,
            attitude_sigma_rad: 0.0,
            heading_sigma_rad: 0.0,
        }
    }
}

/// Per measurement time of one run: errors and consistency.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Sample {
    pub t_s: f64,
    pub true_range_m: f64,
    pub range_error_m: f64,
    /// NEES in the filter's coordinates (its covariance's own space).
    pub nees: f64,
    /// NEES of position (az, el, ln r), velocity over range and ln wingspan alone (3, 3, 1 dof).
    pub nees_parts: [f64; 3],
    /// NEES in Cartesian coordinates with the linearised covariance (for comparison).
    pub nees_cartesian: f64,
    pub alpha_used: bool,
}

impl Sample {
    fn of(t_s: f64, f: &IntruderEkf, truth: &State, alpha_used: bool) -> Self {
        let r = truth.fixed_rows::<3>(0).norm();
        let e = f.error(truth);
        let part = |i: usize, n: usize| {
            let p = f.p.view((i, i), (n, n)).clone_owned();
            let e = e.rows(i, n).clone_owned();
            p.try_inverse().map_or(f64::NAN, |pi| (e.transpose() * pi * e)[0])
        };
        Self {
            t_s,
            true_range_m: r,
            range_error_m: f.range_m() - r,
            nees: f.nees(truth).unwrap_or(f64::NAN),
            nees_parts: [part(0, 3), part(3, 3), part(6, 1)],
            nees_cartesian: f.nees_cartesian(truth).unwrap_or(f64::NAN),
            alpha_used,
        }
    }
}

/// Runs the filter over one seeded encounter; the true wingspan is drawn
/// from the filter's prior (log-normal, so that NEES tests the filter, not the prior).
pub fn run(spec: &EncounterSpec, cfg: &IntruderEkfConfig, seed: u64) -> Vec<Sample> {
    let mut out = Vec::new();
    run_with(spec, cfg, seed, |t_s, f, truth, alpha_used| out.push(Sample::of(t_s, f, truth, alpha_used)));
    out
}

/// [`run`], handing the filter and the true state at every measurement time to `visit`.
pub fn run_with(
    spec: &EncounterSpec,
    cfg: &IntruderEkfConfig,
    seed: u64,
    mut visit: impl FnMut(f64, &IntruderEkf, &State, bool),
) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sigma_ln_b = cfg.wingspan_sigma_m / cfg.wingspan_prior_m;
    let wingspan = Normal::new(cfg.wingspan_prior_m.ln(), sigma_ln_b)
        .map(|d| d.sample(&mut rng).exp())
        .unwrap_or(cfg.wingspan_prior_m);
    let mut gauss = move |s: f64| -> f64 {
        let z: f64 = StandardNormal.sample(&mut rng);
        s * z
    };
    let own_v0 = Vector3::new(spec.own_speed_mps, 0.0, 0.0);
    let (mut v_int, p_rel0) = if spec.from_filter_prior {
        let (sh, sv) = (cfg.speed_sigma_horizontal_mps, cfg.speed_sigma_vertical_mps);
        let v = Vector3::new(gauss(sh), gauss(sh), gauss(sv));
        let az = (2.0 * unit(&mut gauss) - 1.0) * 60f64.to_radians();
        let el = (2.0 * unit(&mut gauss) - 1.0) * 5f64.to_radians();
        (v, Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), -el.sin()) * spec.first_range_m)
    } else {
        let trk = spec.relative_track_deg.to_radians();
        let v = Vector3::new(trk.cos(), trk.sin(), 0.0) * spec.intruder_speed_mps;
        let v_rel0 = v - own_v0;
        let t_cpa = spec.first_range_m / v_rel0.norm().max(1e-6);
        // CPA point relative to the own aircraft's position then: offset across the relative track.
        let across = Vector3::new(-v_rel0.y, v_rel0.x, 0.0).normalize();
        (v, -v_rel0 * t_cpa + across * spec.horizontal_miss_m - Vector3::z() * spec.vertical_offset_m)
    };
    let dt = 1.0 / spec.rate_hz;
    let steps = (spec.duration_s * spec.rate_hz).round() as usize;
    let (mut p_own, mut v_own) = (Vector3::zeros(), own_v0);
    let mut p_int = p_rel0;
    let sd = cfg.direction_sigma_px * spec.pixel_rad;

    let mut filter: Option<IntruderEkf> = None;
    let decay = (-dt / cfg.los_bias_time_s.max(1e-3)).exp();
    let bias_sigma = [spec.heading_sigma_rad, spec.attitude_sigma_rad];
    let mut bias = [gauss(bias_sigma[0]), gauss(bias_sigma[1])];
    for k in 0..=steps {
        let t = k as f64 * dt;
        if k > 0 {
            let climb: f64 =
                spec.own_climb.iter().filter(|(t0, _, d)| t - dt >= *t0 && t - dt < t0 + d).map(|c| c.1).sum();
            let v_new = Vector3::new(spec.own_speed_mps, 0.0, -climb);
            let dv = v_new - v_own;
            p_own += (v_own + v_new) * dt / 2.0;
            v_own = v_new;
            p_int += v_int * dt;
            for (b, sigma) in bias.iter_mut().zip(bias_sigma) {
                *b = decay * *b + gauss(sigma * (1.0 - decay * decay).sqrt());
            }
            if spec.intruder_white_accel {
                let (dp, dv_int) = white_accel_step(cfg, dt, &mut gauss);
                p_int += dp;
                v_int += dv_int;
            }
            let dv_meas = dv + Vector3::new(gauss(1.0), gauss(1.0), gauss(1.0)) * cfg.own_dv_noise_mps * dt.sqrt();
            if let Some(f) = &mut filter {
                f.predict(dt, &dv_meas);
            }
        }
        let rel = p_int - p_own;
        let r = rel.norm();
        let (az, el) = (rel.y.atan2(rel.x), (-rel.z).atan2(rel.x.hypot(rel.y)));
        let (az_m, el_m) = (az + bias[0] + gauss(sd) / el.cos(), el + bias[1] + gauss(sd));
        let u = Vector3::new(el_m.cos() * az_m.cos(), el_m.cos() * az_m.sin(), -el_m.sin());
        // Size errors are relative (the filter's model): log-normal about the
        // size response's median.
        let phi_true = 2.0 * (wingspan / (2.0 * r)).atan();
        let ratio = size_response_at(&cfg.subtended_response, phi_true / spec.pixel_rad).0;
        let size_sigma = IntruderEkf::ln_subtended_sigma(cfg, phi_true, spec.pixel_rad);
        let phi = phi_true * ratio * gauss(size_sigma).exp();
        let alpha = spec.alpha_from_height_px.filter(|h| el.abs() / spec.pixel_rad >= *h).map(|_| {
            let truth = fold_half_turn(0.0 - v_int.y.atan2(v_int.x));
            AlphaMeasurement {
                alpha_rad: fold_half_turn(truth + gauss(spec.alpha_sigma_deg.to_radians())),
                boresight_azimuth_rad: 0.0,
            }
        });
        let m = BearingMeasurement {
            u_ned: u,
            subtended_rad: phi,
            pixel_rad: spec.pixel_rad,
            attitude_sigma_rad: spec.attitude_sigma_rad,
            heading_sigma_rad: spec.heading_sigma_rad,
            alpha,
        };
        let mut alpha_used = false;
        match &mut filter {
            None => filter = Some(IntruderEkf::new(&m, &v_own, cfg.clone())),
            Some(f) => alpha_used = f.update(&m, &v_own).alpha_used,
        }
        let f = filter.as_ref().expect("set above");
        let truth = State::from_column_slice(&[
            rel.x,
            rel.y,
            rel.z,
            v_int.x - v_own.x,
            v_int.y - v_own.y,
            v_int.z - v_own.z,
            wingspan,
        ]);
        visit(t, f, &truth, alpha_used);
    }
}

/// A uniform draw on [0, 1) from two standard normal ones (the angle of a
/// 2-D standard normal is uniform).
fn unit(gauss: &mut impl FnMut(f64) -> f64) -> f64 {
    let (a, b) = (gauss(1.0), gauss(1.0));
    (b.atan2(a) + std::f64::consts::PI) / std::f64::consts::TAU
}

/// One step of the continuous white-acceleration model (the filter's
/// process noise, exactly discretised): the position and velocity changes,
/// correlated as q·[dt³/3, dt²/2; dt²/2, dt].
fn white_accel_step(
    cfg: &IntruderEkfConfig,
    dt: f64,
    gauss: &mut impl FnMut(f64) -> f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let a = (dt.powi(3) / 3.0).sqrt();
    let c = dt * dt / 2.0 / a;
    let d = (dt - c * c).max(0.0).sqrt();
    let mut dp = Vector3::zeros();
    let mut dv = Vector3::zeros();
    for i in 0..3 {
        let q = if i == 2 { cfg.accel_noise_vertical_mps2 } else { cfg.accel_noise_mps2 };
        let (z1, z2) = (gauss(1.0), gauss(1.0));
        dp[i] = q * a * z1;
        dv[i] = q * (c * z1 + d * z2);
    }
    (dp, dv)
}

/// The 95 % two-sided interval of the mean of `runs` NEES values of a
/// `dof`-dimensional Gaussian: χ²(runs·dof) quantiles / runs (Wilson–Hilferty).
pub fn nees_interval(dof: usize, runs: usize) -> (f64, f64) {
    let n = (dof * runs) as f64;
    let q = |z: f64| n * (1.0 - 2.0 / (9.0 * n) + z * (2.0 / (9.0 * n)).sqrt()).powi(3) / runs as f64;
    (q(-1.959_964), q(1.959_964))
}

/// Monte Carlo over `runs` seeds: per time, the mean NEES, and the relative
/// range errors.
#[derive(Debug, Clone, Serialize)]
pub struct MonteCarlo {
    pub runs: usize,
    pub dof: usize,
    pub interval: (f64, f64),
    pub t_s: Vec<f64>,
    pub mean_nees: Vec<f64>,
    /// Share of times whose mean NEES lies in the interval.
    pub inside_fraction: f64,
    /// Mean NEES over runs and times.
    pub overall_mean_nees: f64,
    /// RMS of range error / true range per time.
    pub rms_rel_range_error: Vec<f64>,
    /// |range error| / true range per time, sorted over the runs.
    #[serde(skip)]
    pub abs_rel_range_errors: Vec<Vec<f64>>,
    /// Each run's NEES averaged over its times, in seed order (a run diverged
    /// when this is large: the consistency checks take 50).
    pub run_mean_nees: Vec<f64>,
}

impl MonteCarlo {
    pub fn run(spec: &EncounterSpec, cfg: &IntruderEkfConfig, runs: usize, seed: u64) -> Self {
        let all: Vec<Vec<Sample>> = (0..runs as u64).map(|i| run(spec, cfg, seed.wrapping_add(i))).collect();
        let n = all.iter().map(Vec::len).min().unwrap_or(0);
        let dof = crate::intruder::STATE_DIM;
        let interval = nees_interval(dof, runs);
        let mut t_s = Vec::with_capacity(n);
        let mut mean_nees = Vec::with_capacity(n);
        let mut rms = Vec::with_capacity(n);
        let mut abs_errs = Vec::with_capacity(n);
        for k in 0..n {
            t_s.push(all[0][k].t_s);
            mean_nees.push(all.iter().map(|r| r[k].nees).sum::<f64>() / runs as f64);
            let ms = all.iter().map(|r| (r[k].range_error_m / r[k].true_range_m).powi(2)).sum::<f64>() / runs as f64;
            rms.push(ms.sqrt());
            let mut abs: Vec<f64> = all.iter().map(|r| (r[k].range_error_m / r[k].true_range_m).abs()).collect();
            abs.sort_by(f64::total_cmp);
            abs_errs.push(abs);
        }
        // The first second is the prior itself: counted like every other time.
        let inside = mean_nees.iter().filter(|v| **v >= interval.0 && **v <= interval.1).count();
        let overall = mean_nees.iter().sum::<f64>() / n.max(1) as f64;
        let run_mean_nees = all.iter().map(|r| r.iter().map(|x| x.nees).sum::<f64>() / r.len() as f64).collect();
        Self {
            run_mean_nees,
            runs,
            dof,
            interval,
            t_s,
            inside_fraction: inside as f64 / n.max(1) as f64,
            overall_mean_nees: overall,
            mean_nees,
            rms_rel_range_error: rms,
            abs_rel_range_errors: abs_errs,
        }
    }

    /// The RMS relative range error at `t_s` after first detection.
    pub fn rel_range_error_at(&self, t_s: f64) -> Option<f64> {
        let k = self.t_s.iter().position(|t| *t >= t_s - 1e-9)?;
        Some(self.rms_rel_range_error[k])
    }

    /// The `q` quantile (0…1) of |range error| / true range over the runs at `t_s`.
    pub fn rel_range_error_quantile_at(&self, t_s: f64, q: f64) -> Option<f64> {
        let k = self.t_s.iter().position(|t| *t >= t_s - 1e-9)?;
        let v = &self.abs_rel_range_errors[k];
        let i = ((v.len() as f64 - 1.0) * q.clamp(0.0, 1.0)).round() as usize;
        v.get(i).copied()
    }
}
