//! Subtended-angle relative state estimation (thesis 3.3, Fig 3.4): an EKF
//! per intruder on its position and velocity relative to the own aircraft
//! (NED) and its unknown wingspan b, run in log-polar coordinates
//! ([`LogPolar`]) and reported in Cartesian ones ([`State`]).
//!
//! Process: the intruder is a double integrator driven by white acceleration;
//! the own aircraft's velocity change over a step (from the own-state
//! estimator, never the truth) enters the relative velocity as a known input.
//! Measurements per camera frame: the direction of the line of sight as
//! azimuth and elevation, the subtended angle φ = 2·atan(b / 2‖x‖) (eq 3.8),
//! and optionally the relative direction angle α of chapter 4, which is the
//! intruder's course seen from the camera's horizontal boresight
//! (α ≡ ψ_boresight − ψ_intruder, mod 180°).
//!
//! Why α matters (thesis 4.1): bearings and φ alone are invariant under
//! scaling range, relative velocity and wingspan together, so range is only
//! as good as the wingspan prior while neither aircraft manoeuvres. α fixes
//! the direction of the intruder's own velocity, and the own velocity is
//! known in metres per second, which breaks the scale ambiguity; so does an
//! own acceleration (a small altitude change).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// State dimension: relative position (3), relative velocity (3), wingspan.
pub const STATE_DIM: usize = 7;
/// The Cartesian relative state: position (NED, m), velocity (NED, m/s),
/// wingspan (m) — the truth's form and the filter's outputs.
pub type State = SVector<f64, STATE_DIM>;
pub type Covariance = SMatrix<f64, STATE_DIM, STATE_DIM>;
/// The filter's state: [`LogPolar`] and the line of sight's bias (azimuth, elevation, rad).
pub const FILTER_DIM: usize = STATE_DIM + 2;
pub type FilterState = SVector<f64, FILTER_DIM>;
pub type FilterCovariance = SMatrix<f64, FILTER_DIM, FILTER_DIM>;
/// Index of the azimuth bias in [`FilterState`] (the elevation bias follows).
pub const LOS_BIAS: usize = STATE_DIM;
/// The smallest σ of the line-of-sight bias, rad (keeps its covariance regular
/// where the attitude is exact, as in the Monte Carlo).
const LOS_BIAS_FLOOR_RAD: f64 = 1e-5;

/// Filter tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntruderEkfConfig {
    /// Wingspan prior (mean, σ), m. 11 m: a Cessna 172.
    pub wingspan_prior_m: f64,
    pub wingspan_sigma_m: f64,
    /// Intruder velocity prior σ, horizontal and vertical, m/s (mean zero:
    /// nothing is known about its course at first sight).
    pub speed_sigma_horizontal_mps: f64,
    pub speed_sigma_vertical_mps: f64,
    /// White acceleration noise of the intruder, σ of the acceleration over 1 s, m/s²:
    /// horizontal, and vertical (an aircraft holds its altitude far more steadily
    /// than its course, and the vertical channel is the one an own altitude
    /// change excites, thesis 4.1).
    pub accel_noise_mps2: f64,
    pub accel_noise_vertical_mps2: f64,
    /// Noise of the measured own velocity change per second, m/s.
    pub own_dv_noise_mps: f64,
    /// Line-of-sight noise in image pixels (centroid, white) and an angle
    /// floor, rad.
    pub direction_sigma_px: f64,
    pub direction_floor_rad: f64,
    /// Correlation time of the line of sight's bias, s: the own attitude
    /// estimate's error turns every line of sight alike and drifts slowly
    /// (on rendered frames 8–14 px for seconds on end), so it is two states
    /// (azimuth, elevation), first-order Gauss–Markov with the attitude
    /// estimate's σ (heading, tilt), not white noise the filter would average away.
    pub los_bias_time_s: f64,
    /// Subtended-angle noise: px, plus a share of φ (the wingtips of a target
    /// a few pixels across are found only so well: the rendered chain's
    /// median relative error is 15–50 %).
    pub subtended_sigma_px: f64,
    pub subtended_rel_sigma: f64,
    /// The vision chain's size response: rows of [true span px, median
    /// measured / true span, σ of ln of that ratio], ascending in span. The
    /// expected measurement is the true φ times the ratio (the σ column is
    /// the measurement-fidelity model's; the filter keeps the two σ above).
    /// Empty: an unbiased φ.
    pub subtended_response: Vec<[f64; 3]>,
    /// α as a measurement, and its noise (thesis 4.3: ±6…37° at 1 km).
    pub use_alpha: bool,
    pub alpha_sigma_deg: f64,
    /// Below this estimated horizontal intruder speed α carries no course, m/s.
    pub alpha_min_speed_mps: f64,
    /// α is used once the filter's own course σ is below this, deg.
    pub alpha_max_prior_sigma_deg: f64,
    /// Innovation gates (χ², 99.9 %): 3 dof for (az, el, φ), 1 dof for α.
    pub gate_chi2: f64,
    pub alpha_gate_chi2: f64,
    /// This many rejected measurements in a row restart the filter from the
    /// latest one (a bad first φ or a lost intruder would keep it off forever).
    pub restart_after_rejections: u32,
    /// Range limits of the initial guess, m.
    pub min_initial_range_m: f64,
    pub max_initial_range_m: f64,
}

impl Default for IntruderEkfConfig {
    fn default() -> Self {
        Self {
            wingspan_prior_m: 11.0,
            wingspan_sigma_m: 1.5,
            speed_sigma_horizontal_mps: 50.0,
            speed_sigma_vertical_mps: 5.0,
            accel_noise_mps2: 0.3,
            accel_noise_vertical_mps2: 0.3,
            own_dv_noise_mps: 0.05,
            direction_sigma_px: 0.7,
            direction_floor_rad: 0.0,
            los_bias_time_s: 10.0,
            subtended_sigma_px: 0.7,
            // The rendered chain scatters more (σ ln 0.4–0.57 over all frames
            // and encounters, much of it a per-encounter bias, not white). 0.35
            // was as far as the Cartesian EKF before this one stayed consistent
            // (0.45: mean NEES 12), and with 0.25 it over-fitted φ's noise into a
            // head-on's range rate (+80 m/s for −100 at measurement fidelity).
            subtended_rel_sigma: 0.35,
            subtended_response: VISION_SIZE_RESPONSE.to_vec(),
            // Off by default: on rendered frames of a C172 a few pixels across the
            // wingtips do not give its course yet (head-on, α read −55…−81° for a
            // true 0°), and in the Monte Carlo α at 10° noise makes the filter
            // over-confident for little range gain (README, estimator section).
            use_alpha: false,
            alpha_sigma_deg: 10.0,
            alpha_min_speed_mps: 10.0,
            alpha_max_prior_sigma_deg: 15.0,
            gate_chi2: 16.27,
            alpha_gate_chi2: 10.83,
            restart_after_rejections: 10,
            min_initial_range_m: 50.0,
            max_initial_range_m: 20_000.0,
        }
    }
}

/// The rendered chain's size response, fitted on the standard encounter set
/// (`saa-sim calibrate`, 7 rendered runs, 1366 detections, docs/suites.md):
/// targets a few pixels across measure short — the faint wing ends drop
/// below the noise — by half at 2.5 px and by a fifth at 7–10 px. An
/// unmodelled bias of that size put the closed loop's range 2–3× long.
pub const VISION_SIZE_RESPONSE: [[f64; 3]; 6] = [
    [2.45, 0.491, 0.572],
    [3.46, 0.521, 0.533],
    [4.90, 0.580, 0.396],
    [6.93, 0.792, 0.268],
    [9.80, 0.817, 0.178],
    [13.86, 0.763, 0.198],
];

/// The first bad row of a size response and why (rows must be finite, span
/// ≥ 0, ratio > 0, σ ≥ 0, ascending in span).
pub fn check_size_response(rows: &[[f64; 3]]) -> Option<(usize, String)> {
    for (i, r) in rows.iter().enumerate() {
        if !(r.iter().all(|v| v.is_finite()) && r[0] >= 0.0 && r[1] > 0.0 && r[2] >= 0.0) {
            return Some((i, format!("needs span ≥ 0, ratio > 0, σ ≥ 0, got {r:?}")));
        }
        if i > 0 && r[0] <= rows[i - 1][0] {
            return Some((i, "rows must ascend in span".into()));
        }
    }
    None
}

/// (median ratio, σ ln ratio, d ratio / d span px) of a size response at a
/// true span: linear between rows, the end rows (slope 0) beyond.
pub fn size_response_at(rows: &[[f64; 3]], span_px: f64) -> (f64, f64, f64) {
    let Some(first) = rows.first() else { return (1.0, 0.0, 0.0) };
    if span_px <= first[0] {
        return (first[1], first[2], 0.0);
    }
    for w in rows.windows(2) {
        if span_px <= w[1][0] {
            let d = w[1][0] - w[0][0];
            let f = (span_px - w[0][0]) / d;
            return (w[0][1] + f * (w[1][1] - w[0][1]), w[0][2] + f * (w[1][2] - w[0][2]), (w[1][1] - w[0][1]) / d);
        }
    }
    rows.last().map_or((1.0, 0.0, 0.0), |r| (r[1], r[2], 0.0))
}

/// One camera measurement of one intruder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BearingMeasurement {
    /// Line of sight, NED, unit (through the own attitude estimate).
    pub u_ned: Vector3<f64>,
    /// Subtended angle, rad.
    pub subtended_rad: f64,
    /// One pixel as an angle for this camera (1 / focal length in px), rad.
    pub pixel_rad: f64,
    /// σ of the own attitude estimate's tilt and heading, rad: they show in
    /// every line of sight (elevation and azimuth).
    pub attitude_sigma_rad: f64,
    pub heading_sigma_rad: f64,
    /// α and the azimuth of the camera's horizontal boresight, rad.
    pub alpha: Option<AlphaMeasurement>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaMeasurement {
    pub alpha_rad: f64,
    pub boresight_azimuth_rad: f64,
}

/// What one update did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct UpdateOutcome {
    /// Normalised innovation squared of (az, el, φ); `None` when rejected before.
    pub nis: f64,
    pub accepted: bool,
    pub alpha_used: bool,
}

/// The filter's own coordinates (log-polar, after the modified spherical
/// coordinates of bearings-only tracking): azimuth (from north, east
/// positive), elevation (up positive), ln range, the relative velocity over
/// the range (NED, 1/s) and ln wingspan.
///
/// Why not Cartesian: at first sight the range is known only to ±40 % (one
/// φ and the wingspan prior), and a Cartesian EKF linearises the bearings
/// about a point that may be 3× too far; in 40 of 10 000 Monte Carlo runs the
/// first bearing update collapsed its range to a quarter and it never
/// recovered (time-mean NEES up to 40 000). Here the bearings are state
/// components, ln φ ≈ ln b − ln r is linear in the state, the log-normal range
/// prior is exactly Gaussian, and the angles and the velocity over range —
/// what the bearings observe — do not depend on the scale, which only an own
/// acceleration or the wingspan prior fixes (thesis 4.1).
pub type LogPolar = SVector<f64, STATE_DIM>;

/// Indices into [`LogPolar`].
pub const AZ: usize = 0;
pub const EL: usize = 1;
pub const LN_RANGE: usize = 2;
pub const VEL_OVER_RANGE: usize = 3;
pub const LN_WINGSPAN: usize = 6;

/// The line of sight of an azimuth and elevation (NED, unit).
fn line_of_sight(az: f64, el: f64) -> Vector3<f64> {
    Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), -el.sin())
}

/// The Cartesian state (relative position, relative velocity, wingspan) of filter coordinates.
pub fn to_cartesian(y: &LogPolar) -> State {
    let r = y[LN_RANGE].exp();
    let p = line_of_sight(y[AZ], y[EL]) * r;
    let v = y.fixed_rows::<3>(VEL_OVER_RANGE) * r;
    State::from_column_slice(&[p.x, p.y, p.z, v.x, v.y, v.z, y[LN_WINGSPAN].exp()])
}

/// ∂[`to_cartesian`]/∂y.
pub fn to_cartesian_jacobian(y: &LogPolar) -> Covariance {
    let c = to_cartesian(y);
    let r = y[LN_RANGE].exp();
    let (saz, caz) = y[AZ].sin_cos();
    let (sel, cel) = y[EL].sin_cos();
    let mut j = Covariance::zeros();
    j.fixed_view_mut::<3, 1>(0, AZ).copy_from(&(Vector3::new(-cel * saz, cel * caz, 0.0) * r));
    j.fixed_view_mut::<3, 1>(0, EL).copy_from(&(Vector3::new(-sel * caz, -sel * saz, -cel) * r));
    for i in 0..6 {
        j[(i, LN_RANGE)] = c[i];
    }
    for i in 0..3 {
        j[(3 + i, VEL_OVER_RANGE + i)] = r;
    }
    j[(6, LN_WINGSPAN)] = c[6];
    j
}

/// Filter coordinates of a Cartesian state.
pub fn from_cartesian(c: &State) -> LogPolar {
    let (n, e, d) = (c[0], c[1], c[2]);
    let r = (n * n + e * e + d * d).sqrt().max(1e-9);
    let s = c.fixed_rows::<3>(3) / r;
    LogPolar::from_column_slice(&[e.atan2(n), (-d).atan2(n.hypot(e)), r.ln(), s.x, s.y, s.z, c[6].max(1e-9).ln()])
}

/// ∂[`from_cartesian`]/∂c.
pub fn from_cartesian_jacobian(c: &State) -> Covariance {
    let (n, e, d) = (c[0], c[1], c[2]);
    let rho2 = (n * n + e * e).max(1e-12);
    let rho = rho2.sqrt();
    let r2 = rho2 + d * d;
    let r = r2.sqrt();
    let p = Vector3::new(n, e, d);
    let v: Vector3<f64> = c.fixed_rows::<3>(3).into();
    let mut g = Covariance::zeros();
    g[(AZ, 0)] = -e / rho2;
    g[(AZ, 1)] = n / rho2;
    g[(EL, 0)] = d * n / (rho * r2);
    g[(EL, 1)] = d * e / (rho * r2);
    g[(EL, 2)] = -rho / r2;
    for i in 0..3 {
        g[(LN_RANGE, i)] = p[i] / r2;
    }
    let ds_dp = -v * p.transpose() / (r2 * r);
    g.fixed_view_mut::<3, 3>(VEL_OVER_RANGE, 0).copy_from(&ds_dp);
    g.fixed_view_mut::<3, 3>(VEL_OVER_RANGE, 3).copy_from(&(Matrix3::identity() / r));
    g[(LN_WINGSPAN, 6)] = 1.0 / c[6].max(1e-9);
    g
}

/// Azimuth, elevation and the logarithm of the subtended angle (eq 3.8).
/// ln φ, not φ: the size error is relative, and in logarithms range and
/// wingspan enter linearly (ln φ ≈ ln b − ln r).
pub fn measure(y: &LogPolar) -> Vector3<f64> {
    Vector3::new(y[AZ], y[EL], ln_subtended(y[LN_WINGSPAN] - y[LN_RANGE]))
}

/// ln φ of ln(b / r): φ = 2·atan(b / 2r).
fn ln_subtended(ln_b_over_r: f64) -> f64 {
    (2.0 * (ln_b_over_r.exp() / 2.0).atan()).ln()
}

/// d ln φ / d ln(b / r).
fn ln_subtended_slope(ln_b_over_r: f64) -> f64 {
    let q = ln_b_over_r.exp() / 2.0;
    2.0 * q / ((1.0 + q * q) * 2.0 * q.atan())
}

/// ∂[`measure`]/∂y.
pub fn measure_jacobian(y: &LogPolar) -> SMatrix<f64, 3, STATE_DIM> {
    let mut h = SMatrix::<f64, 3, STATE_DIM>::zeros();
    h[(0, AZ)] = 1.0;
    h[(1, EL)] = 1.0;
    let k = ln_subtended_slope(y[LN_WINGSPAN] - y[LN_RANGE]);
    h[(2, LN_WINGSPAN)] = k;
    h[(2, LN_RANGE)] = -k;
    h
}

/// [`measure`] as the camera sees it: ln φ shifted by the size response at
/// the predicted span in pixels (`pixel_rad`: one pixel as an angle).
pub fn measure_seen(y: &LogPolar, response: &[[f64; 3]], pixel_rad: f64) -> Vector3<f64> {
    let mut z = measure(y);
    z[2] += size_response_at(response, z[2].exp() / pixel_rad).0.ln();
    z
}

/// ∂[`measure_seen`]/∂y: the ln φ row scaled by 1 + d ln ratio / d ln φ.
pub fn measure_seen_jacobian(y: &LogPolar, response: &[[f64; 3]], pixel_rad: f64) -> SMatrix<f64, 3, STATE_DIM> {
    let mut h = measure_jacobian(y);
    let span_px = measure(y)[2].exp() / pixel_rad;
    let (ratio, _, slope) = size_response_at(response, span_px);
    let scale = 1.0 + span_px * slope / ratio;
    for c in 0..STATE_DIM {
        h[(2, c)] *= scale;
    }
    h
}

/// The true φ whose response is the measured one (the inverse of the size
/// response; monotone in practice, solved by fixed-point iteration).
pub fn true_subtended(response: &[[f64; 3]], measured_rad: f64, pixel_rad: f64) -> f64 {
    let mut phi = measured_rad;
    for _ in 0..20 {
        phi = measured_rad / size_response_at(response, phi / pixel_rad).0;
    }
    phi
}

/// The intruder's own velocity (NED) of filter coordinates.
fn intruder_velocity(y: &LogPolar, own_vel_ned_mps: &Vector3<f64>) -> Vector3<f64> {
    y.fixed_rows::<3>(VEL_OVER_RANGE) * y[LN_RANGE].exp() + own_vel_ned_mps
}

/// α predicted from the state: the boresight azimuth minus the intruder's
/// course, folded into [−90°, 90°).
pub fn predicted_alpha(y: &LogPolar, own_vel_ned_mps: &Vector3<f64>, boresight_azimuth_rad: f64) -> f64 {
    let v = intruder_velocity(y, own_vel_ned_mps);
    fold_half_turn(boresight_azimuth_rad - v.y.atan2(v.x))
}

/// ∂α/∂y.
pub fn alpha_jacobian(y: &LogPolar, own_vel_ned_mps: &Vector3<f64>) -> SMatrix<f64, 1, STATE_DIM> {
    let v = intruder_velocity(y, own_vel_ned_mps);
    let vh2 = (v.x * v.x + v.y * v.y).max(1e-12);
    let (da_dvn, da_dve) = (v.y / vh2, -v.x / vh2);
    let r = y[LN_RANGE].exp();
    let mut h = SMatrix::<f64, 1, STATE_DIM>::zeros();
    h[(0, VEL_OVER_RANGE)] = da_dvn * r;
    h[(0, VEL_OVER_RANGE + 1)] = da_dve * r;
    h[(0, LN_RANGE)] = da_dvn * y[VEL_OVER_RANGE] * r + da_dve * y[VEL_OVER_RANGE + 1] * r;
    h
}

/// σ of an azimuth whose direction has σ `direction_sigma_rad` at elevation
/// `el_rad` (an azimuth spreads as the line of sight nears the vertical).
fn azimuth_sigma(direction_sigma_rad: f64, el_rad: f64) -> f64 {
    direction_sigma_rad / el_rad.cos().max(0.05)
}

/// An angle folded into [−90°, 90°) (α is a line's direction, not a vector's).
pub fn fold_half_turn(a: f64) -> f64 {
    a - PI * ((a + FRAC_PI_2) / PI).floor()
}

/// An angle wrapped into [−180°, 180°).
pub fn wrap_pi(a: f64) -> f64 {
    a - 2.0 * PI * ((a + PI) / (2.0 * PI)).floor()
}

/// The prior of the velocity over range s = v·w (w = 1 / r) at first
/// sight: the velocity prior (mean −v_own, σ horizontal / vertical) over a
/// log-normal range (median `r0_m`, variance of ln r `var_ln_r`), by its
/// exact second moments about s0 = v̄ / r0 — a first-order expansion in ln r
/// under-states them by e^{σ²}: with one φ a pixel or two across, σ of ln r
/// is 0.8, and in 1 of 10 000 Monte Carlo runs that prior was 9σ off the
/// truth's closing speed. Returns Cov(s), Cov(s, ln r) and Cov(s, ln b)
/// (Stein's lemma: Cov(w, x) = E[w′] Cov(ln r, x) = −E[w] Cov(ln r, x); ln b
/// covaries with ln r by its own variance).
fn velocity_over_range_prior(
    cfg: &IntruderEkfConfig,
    own_vel_ned_mps: &Vector3<f64>,
    r0_m: f64,
    var_ln_r: f64,
    sigma_ln_b: f64,
) -> (Matrix3<f64>, Vector3<f64>, Vector3<f64>) {
    let (sh, sv) = (cfg.speed_sigma_horizontal_mps, cfg.speed_sigma_vertical_mps);
    let vbar = -own_vel_ned_mps;
    let w0 = 1.0 / r0_m;
    let ew = w0 * (var_ln_r / 2.0).exp();
    let ew2 = w0 * w0 * (2.0 * var_ln_r).exp();
    let vv = vbar * vbar.transpose();
    let ps = (Matrix3::from_diagonal(&Vector3::new(sh * sh, sh * sh, sv * sv)) + vv) * ew2 - vv * (2.0 * ew * w0)
        + vv * (w0 * w0);
    (ps, vbar.map(|v| -v * ew * var_ln_r), vbar.map(|v| -v * ew * sigma_ln_b.powi(2)))
}

/// The EKF of one intruder, in [`LogPolar`] coordinates; its outputs are Cartesian.
#[derive(Debug, Clone)]
pub struct IntruderEkf {
    /// State ([`LogPolar`], then the line-of-sight bias) and its covariance.
    pub x: FilterState,
    pub p: FilterCovariance,
    cfg: IntruderEkfConfig,
    /// σ of the line-of-sight bias (azimuth, elevation) of the latest measurement, rad.
    los_bias_sigma_rad: [f64; 2],
    pub updates: u64,
    pub rejected: u64,
    pub alpha_updates: u64,
    pub restarts: u64,
    rejected_in_a_row: u32,
}

impl IntruderEkf {
    /// Starts a filter from a first measurement: range from φ and the
    /// wingspan prior, the intruder's velocity unknown (zero mean).
    pub fn new(m: &BearingMeasurement, own_vel_ned_mps: &Vector3<f64>, cfg: IntruderEkfConfig) -> Self {
        let b0 = cfg.wingspan_prior_m;
        let phi = true_subtended(&cfg.subtended_response, m.subtended_rad.max(0.25 * m.pixel_rad), m.pixel_rad);
        let sigma_ln_phi = Self::ln_subtended_sigma(&cfg, phi, m.pixel_rad);
        let r0 = (b0 / (2.0 * (phi / 2.0).tan())).clamp(cfg.min_initial_range_m, cfg.max_initial_range_m);
        let sigma_ln_b = cfg.wingspan_sigma_m / b0;
        let var_ln_r = sigma_ln_b.powi(2) + sigma_ln_phi.powi(2);
        let u = m.u_ned.normalize();
        let (az, el) = (u.y.atan2(u.x), (-u.z).atan2(u.x.hypot(u.y)));
        let s0 = -own_vel_ned_mps / r0;
        let mut y = LogPolar::zeros();
        y[AZ] = az;
        y[EL] = el;
        y[LN_RANGE] = r0.ln();
        y.fixed_rows_mut::<3>(VEL_OVER_RANGE).copy_from(&s0);
        y[LN_WINGSPAN] = b0.ln();
        let sd = Self::direction_sigma(&cfg, m);
        let bias = Self::los_bias_sigma(m);
        let mut p = FilterCovariance::zeros();
        // The measured direction is the true one plus the bias plus white noise.
        p[(AZ, AZ)] = azimuth_sigma(sd, el).powi(2) + bias[0].powi(2);
        p[(EL, EL)] = sd * sd + bias[1].powi(2);
        for (i, b) in bias.iter().enumerate() {
            p[(LOS_BIAS + i, LOS_BIAS + i)] = b * b;
            (p[(AZ + i, LOS_BIAS + i)], p[(LOS_BIAS + i, AZ + i)]) = (-b * b, -b * b);
        }
        // ln r = ln b − ln φ: range and wingspan are one unknown at first sight.
        p[(LN_RANGE, LN_RANGE)] = var_ln_r;
        p[(LN_WINGSPAN, LN_WINGSPAN)] = sigma_ln_b.powi(2);
        p[(LN_RANGE, LN_WINGSPAN)] = sigma_ln_b.powi(2);
        p[(LN_WINGSPAN, LN_RANGE)] = sigma_ln_b.powi(2);
        let (ps, cov_ln_r, cov_ln_b) = velocity_over_range_prior(&cfg, own_vel_ned_mps, r0, var_ln_r, sigma_ln_b);
        p.fixed_view_mut::<3, 3>(VEL_OVER_RANGE, VEL_OVER_RANGE).copy_from(&ps);
        for i in 0..3 {
            (p[(VEL_OVER_RANGE + i, LN_RANGE)], p[(LN_RANGE, VEL_OVER_RANGE + i)]) = (cov_ln_r[i], cov_ln_r[i]);
            (p[(VEL_OVER_RANGE + i, LN_WINGSPAN)], p[(LN_WINGSPAN, VEL_OVER_RANGE + i)]) = (cov_ln_b[i], cov_ln_b[i]);
        }
        let mut x = FilterState::zeros();
        x.fixed_rows_mut::<STATE_DIM>(0).copy_from(&y);
        Self {
            x,
            p,
            cfg,
            los_bias_sigma_rad: bias,
            updates: 0,
            rejected: 0,
            alpha_updates: 0,
            restarts: 0,
            rejected_in_a_row: 0,
        }
    }

    /// σ of a direction's white noise (the attitude's error is the bias's).
    fn direction_sigma(cfg: &IntruderEkfConfig, m: &BearingMeasurement) -> f64 {
        (cfg.direction_sigma_px * m.pixel_rad).hypot(cfg.direction_floor_rad).max(1e-7)
    }

    /// σ of the line-of-sight bias, azimuth (the heading's) and elevation (the tilt's), rad.
    fn los_bias_sigma(m: &BearingMeasurement) -> [f64; 2] {
        [m.heading_sigma_rad.max(LOS_BIAS_FLOOR_RAD), m.attitude_sigma_rad.max(LOS_BIAS_FLOOR_RAD)]
    }

    /// The filter's [`LogPolar`] coordinates.
    pub fn y(&self) -> LogPolar {
        self.x.fixed_rows::<STATE_DIM>(0).into()
    }

    /// σ of the measured ln φ where the true φ is `phi_rad`: pixels and a
    /// share of φ. Not the size response's σ column (0.57 at 2.5 px: the
    /// scatter over all frames *and* encounters, much of it a per-encounter
    /// bias, not white).
    pub fn ln_subtended_sigma(cfg: &IntruderEkfConfig, phi_rad: f64, pixel_rad: f64) -> f64 {
        let phi = phi_rad.max(1e-9);
        ((cfg.subtended_sigma_px * pixel_rad).hypot(cfg.subtended_rel_sigma * phi) / phi).max(1e-6)
    }

    pub fn config(&self) -> &IntruderEkfConfig {
        &self.cfg
    }

    /// The Cartesian state transition over `dt_s` with the own velocity change `own_dv_ned_mps`.
    pub fn transition(x: &State, dt_s: f64, own_dv_ned_mps: &Vector3<f64>) -> State {
        let mut y = *x;
        for i in 0..3 {
            y[i] = x[i] + x[3 + i] * dt_s - own_dv_ned_mps[i] * dt_s / 2.0;
            y[3 + i] = x[3 + i] - own_dv_ned_mps[i];
        }
        y
    }

    /// ∂transition/∂x.
    pub fn transition_jacobian(dt_s: f64) -> Covariance {
        let mut f = Covariance::identity();
        for i in 0..3 {
            f[(i, 3 + i)] = dt_s;
        }
        f
    }

    /// Propagates by `dt_s`; the own aircraft's velocity changed by
    /// `own_dv_ned_mps` meanwhile. The mean goes through the exact Cartesian
    /// motion; the covariance through the chain of Jacobians, and the
    /// process noise (white acceleration, Cartesian) through the last one.
    pub fn predict(&mut self, dt_s: f64, own_dv_ned_mps: &Vector3<f64>) {
        if dt_s <= 0.0 {
            return;
        }
        let y0 = self.y();
        let c0 = to_cartesian(&y0);
        let c1 = Self::transition(&c0, dt_s, own_dv_ned_mps);
        let g = from_cartesian_jacobian(&c1);
        let mut f = FilterCovariance::zeros();
        f.fixed_view_mut::<STATE_DIM, STATE_DIM>(0, 0)
            .copy_from(&(g * Self::transition_jacobian(dt_s) * to_cartesian_jacobian(&y0)));
        // The bias: first-order Gauss–Markov, stationary at the attitude's σ.
        let decay = (-dt_s / self.cfg.los_bias_time_s.max(1e-3)).exp();
        let mut qb = [0.0; 2];
        for (i, b) in self.los_bias_sigma_rad.iter().enumerate() {
            f[(LOS_BIAS + i, LOS_BIAS + i)] = decay;
            qb[i] = b * b * (1.0 - decay * decay);
        }
        let qdv = self.cfg.own_dv_noise_mps.powi(2) * dt_s;
        let mut qm = Covariance::zeros();
        for i in 0..3 {
            let q = if i == 2 { self.cfg.accel_noise_vertical_mps2 } else { self.cfg.accel_noise_mps2 }.powi(2);
            qm[(i, i)] = q * dt_s.powi(3) / 3.0;
            qm[(i, 3 + i)] = q * dt_s.powi(2) / 2.0;
            qm[(3 + i, i)] = q * dt_s.powi(2) / 2.0;
            qm[(3 + i, 3 + i)] = q * dt_s + qdv;
        }
        // In these coordinates the noise scales as 1 / r², and r is uncertain:
        // E[1 / r²] over a log-normal range is e^{2σ²} / r̂² (without it the
        // velocity over range was over-confident by a third in the Monte Carlo).
        let scale = (2.0 * self.p[(LN_RANGE, LN_RANGE)].max(0.0)).exp();
        let mut q = g * qm * g.transpose() * scale;
        q[(LN_WINGSPAN, LN_WINGSPAN)] = 1e-6 * dt_s / c1[6].powi(2);
        // Keep the azimuth continuous across ±180° within a step.
        let mut y1 = from_cartesian(&c1);
        y1[AZ] = y0[AZ] + wrap_pi(y1[AZ] - y0[AZ]);
        self.x.fixed_rows_mut::<STATE_DIM>(0).copy_from(&y1);
        for i in 0..2 {
            self.x[LOS_BIAS + i] *= decay;
        }
        let mut qf = FilterCovariance::zeros();
        qf.fixed_view_mut::<STATE_DIM, STATE_DIM>(0, 0).copy_from(&q);
        qf[(LOS_BIAS, LOS_BIAS)] = qb[0];
        qf[(LOS_BIAS + 1, LOS_BIAS + 1)] = qb[1];
        self.p = f * self.p * f.transpose() + qf;
        symmetrise(&mut self.p);
    }

    /// The measurement noise of (az, el, ln φ) at this state.
    fn noise(&self, m: &BearingMeasurement) -> Matrix3<f64> {
        let sd = Self::direction_sigma(&self.cfg, m);
        let z = measure(&self.y());
        let s_az = azimuth_sigma(sd, z[1]);
        let s_phi = Self::ln_subtended_sigma(&self.cfg, z[2].exp(), m.pixel_rad);
        Matrix3::from_diagonal(&Vector3::new(s_az * s_az, sd * sd, s_phi * s_phi))
    }

    /// Corrects with one measurement; `own_vel_ned_mps` is needed for α.
    pub fn update(&mut self, m: &BearingMeasurement, own_vel_ned_mps: &Vector3<f64>) -> UpdateOutcome {
        let u = m.u_ned.normalize();
        let phi_floor = 0.25 * m.pixel_rad; // a measured size of zero is a quarter pixel
        let z = Vector3::new(u.y.atan2(u.x), (-u.z).atan2(u.x.hypot(u.y)), m.subtended_rad.max(phi_floor).ln());
        self.los_bias_sigma_rad = Self::los_bias_sigma(m);
        let y = self.y();
        let mut zhat = measure_seen(&y, &self.cfg.subtended_response, m.pixel_rad);
        zhat[0] += self.x[LOS_BIAS];
        zhat[1] += self.x[LOS_BIAS + 1];
        let mut nu = z - zhat;
        nu[0] = wrap_pi(nu[0]);
        let mut h = SMatrix::<f64, 3, FILTER_DIM>::zeros();
        h.fixed_view_mut::<3, STATE_DIM>(0, 0).copy_from(&measure_seen_jacobian(
            &y,
            &self.cfg.subtended_response,
            m.pixel_rad,
        ));
        h[(0, LOS_BIAS)] = 1.0;
        h[(1, LOS_BIAS + 1)] = 1.0;
        let r = self.noise(m);
        let s = h * self.p * h.transpose() + r;
        let s_inv = s.try_inverse();
        let nis = s_inv.map_or(f64::NAN, |si| (nu.transpose() * si * nu)[0]);
        let Some(s_inv) = s_inv.filter(|_| nis.is_finite() && nis <= self.cfg.gate_chi2) else {
            self.rejected += 1;
            self.rejected_in_a_row += 1;
            if self.rejected_in_a_row >= self.cfg.restart_after_rejections.max(1) {
                let (updates, rejected, alpha_updates, restarts) =
                    (self.updates, self.rejected, self.alpha_updates, self.restarts + 1);
                *self = Self::new(m, own_vel_ned_mps, self.cfg.clone());
                (self.updates, self.rejected, self.alpha_updates, self.restarts) =
                    (updates, rejected, alpha_updates, restarts);
            }
            return UpdateOutcome { nis, accepted: false, alpha_used: false };
        };
        self.rejected_in_a_row = 0;
        let k = self.p * h.transpose() * s_inv;
        self.apply(&k, &nu, &h, &r);
        self.updates += 1;
        let mut alpha_used = false;
        if let Some(a) = m.alpha.filter(|_| self.cfg.use_alpha) {
            alpha_used = self.update_alpha(&a, own_vel_ned_mps);
        }
        UpdateOutcome { nis, accepted: true, alpha_used }
    }

    fn update_alpha(&mut self, a: &AlphaMeasurement, own_vel_ned_mps: &Vector3<f64>) -> bool {
        let y = self.y();
        let v = intruder_velocity(&y, own_vel_ned_mps);
        if v.x.hypot(v.y) < self.cfg.alpha_min_speed_mps {
            return false;
        }
        let nu = fold_half_turn(a.alpha_rad - predicted_alpha(&y, own_vel_ned_mps, a.boresight_azimuth_rad));
        let mut h = SMatrix::<f64, 1, FILTER_DIM>::zeros();
        h.fixed_view_mut::<1, STATE_DIM>(0, 0).copy_from(&alpha_jacobian(&y, own_vel_ned_mps));
        let prior = (h * self.p * h.transpose())[0];
        // While the course is barely known the linearisation of atan2 is
        // meaningless (and α is a line, two courses fit): wait for the bearings.
        let known = prior.sqrt() <= self.cfg.alpha_max_prior_sigma_deg.to_radians();
        if !known {
            return false;
        }
        let r = self.cfg.alpha_sigma_deg.to_radians().powi(2);
        let s = prior + r;
        if !(s > 0.0 && nu * nu / s <= self.cfg.alpha_gate_chi2) {
            return false;
        }
        let k = self.p * h.transpose() / s;
        self.apply(&k, &SVector::<f64, 1>::new(nu), &h, &SMatrix::<f64, 1, 1>::new(r));
        self.alpha_updates += 1;
        true
    }

    /// y += K ν, P = (I − KH) P (I − KH)ᵀ + K R Kᵀ (Joseph: stays positive).
    fn apply<const M: usize>(
        &mut self,
        k: &SMatrix<f64, FILTER_DIM, M>,
        nu: &SVector<f64, M>,
        h: &SMatrix<f64, M, FILTER_DIM>,
        r: &SMatrix<f64, M, M>,
    ) {
        self.x += k * nu;
        self.x[AZ] = wrap_pi(self.x[AZ]);
        let a = FilterCovariance::identity() - k * h;
        self.p = a * self.p * a.transpose() + k * r * k.transpose();
        symmetrise(&mut self.p);
        // A wingspan below a metre is no aircraft: keep the state physical.
        self.x[LN_WINGSPAN] = self.x[LN_WINGSPAN].max(0.5f64.ln());
    }

    /// The covariance of the [`LogPolar`] coordinates (the bias marginalised).
    pub fn log_polar_covariance(&self) -> Covariance {
        self.p.fixed_view::<STATE_DIM, STATE_DIM>(0, 0).into()
    }

    /// The Cartesian state: relative position and velocity (NED) and wingspan.
    pub fn state(&self) -> State {
        to_cartesian(&self.y())
    }

    pub fn position_ned_m(&self) -> Vector3<f64> {
        self.state().fixed_rows::<3>(0).into()
    }

    pub fn velocity_ned_mps(&self) -> Vector3<f64> {
        self.state().fixed_rows::<3>(3).into()
    }

    pub fn wingspan_m(&self) -> f64 {
        self.x[LN_WINGSPAN].exp()
    }

    pub fn range_m(&self) -> f64 {
        self.x[LN_RANGE].exp()
    }

    /// σ of the range, m (r · σ of ln r).
    pub fn range_sigma_m(&self) -> f64 {
        self.range_m() * self.p[(LN_RANGE, LN_RANGE)].max(0.0).sqrt()
    }

    /// The Cartesian covariance, linearised about the estimate.
    pub fn cartesian_covariance(&self) -> Covariance {
        let j = to_cartesian_jacobian(&self.y());
        let mut c = j * self.log_polar_covariance() * j.transpose();
        symmetrise(&mut c);
        c
    }

    /// Position and velocity covariance (6 × 6, Cartesian, linearised).
    pub fn kinematic_covariance(&self) -> SMatrix<f64, 6, 6> {
        self.cartesian_covariance().fixed_view::<6, 6>(0, 0).into()
    }

    /// The error of the estimate against a true Cartesian state, in filter
    /// coordinates (azimuth wrapped).
    pub fn error(&self, truth: &State) -> LogPolar {
        let mut e = from_cartesian(truth) - self.y();
        e[AZ] = wrap_pi(e[AZ]);
        e
    }

    /// Normalised estimation error squared against the true state, in the
    /// filter's own coordinates (where its covariance is Gaussian), over the
    /// seven kinematic and size coordinates (the bias marginalised: its truth
    /// is the attitude estimate's error, which a scorer need not know).
    pub fn nees(&self, truth: &State) -> Option<f64> {
        let e = self.error(truth);
        self.log_polar_covariance().try_inverse().map(|pi| (e.transpose() * pi * e)[0])
    }

    /// The NEES in Cartesian coordinates, with the linearised covariance (for
    /// comparison with a Cartesian filter; a log-normal range is skewed there).
    pub fn nees_cartesian(&self, truth: &State) -> Option<f64> {
        let e = truth - self.state();
        self.cartesian_covariance().try_inverse().map(|pi| (e.transpose() * pi * e)[0])
    }
}

fn symmetrise<const N: usize>(p: &mut SMatrix<f64, N, N>) {
    *p = (*p + p.transpose()) * 0.5;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_cartesian() -> State {
        State::from_column_slice(&[1500.0, -420.0, -35.0, -62.0, 18.0, 1.5, 10.5])
    }

    fn other_cartesian() -> State {
        State::from_column_slice(&[-300.0, 900.0, 120.0, 40.0, -70.0, -2.0, 9.0])
    }

    /// Central differences of f at x, column by column.
    fn numeric<const M: usize>(f: impl Fn(&State) -> SVector<f64, M>, x: &State) -> SMatrix<f64, M, STATE_DIM> {
        let mut j = SMatrix::<f64, M, STATE_DIM>::zeros();
        for c in 0..STATE_DIM {
            let h = 1e-6 * x[c].abs().max(1.0);
            let (mut a, mut b) = (*x, *x);
            a[c] += h;
            b[c] -= h;
            j.set_column(c, &((f(&a) - f(&b)) / (2.0 * h)));
        }
        j
    }

    fn assert_close<const M: usize>(a: &SMatrix<f64, M, STATE_DIM>, n: &SMatrix<f64, M, STATE_DIM>, rel: f64) {
        let err = (a - n).abs().max();
        assert!(err <= rel * a.abs().max().max(1e-6) + 1e-12, "max err {err}\n{a}\n{n}");
    }

    #[test]
    fn the_coordinates_round_trip_and_their_jacobians_match_finite_differences() {
        for c in [sample_cartesian(), other_cartesian()] {
            let y = from_cartesian(&c);
            assert!((to_cartesian(&y) - c).abs().max() < 1e-9);
            assert_close(&from_cartesian_jacobian(&c), &numeric(from_cartesian, &c), 1e-7);
            assert_close(&to_cartesian_jacobian(&y), &numeric(to_cartesian, &y), 1e-7);
            // The two Jacobians are each other's inverse.
            let id = from_cartesian_jacobian(&c) * to_cartesian_jacobian(&y);
            assert!((id - Covariance::identity()).abs().max() < 1e-9, "{id}");
        }
    }

    #[test]
    fn measurement_jacobian_matches_finite_differences() {
        for c in [sample_cartesian(), other_cartesian()] {
            let y = from_cartesian(&c);
            assert_close(&measure_jacobian(&y), &numeric(measure, &y), 1e-8);
            // φ is the Cartesian one.
            let phi = 2.0 * (c[6] / (2.0 * c.fixed_rows::<3>(0).norm())).atan();
            assert!((measure(&y)[2] - phi.ln()).abs() < 1e-12);
        }
    }

    #[test]
    fn seen_measurement_jacobian_matches_finite_differences() {
        let pixel_rad = 1.0 / 614.0;
        // Spans inside rows (not on a knot, where the slope jumps) and beyond the ends.
        for range_m in [3000.0, 1500.0, 1000.0, 600.0, 300.0] {
            let mut y = from_cartesian(&sample_cartesian());
            y[LN_RANGE] = f64::ln(range_m);
            let f = |y: &LogPolar| measure_seen(y, &VISION_SIZE_RESPONSE, pixel_rad);
            let analytic = measure_seen_jacobian(&y, &VISION_SIZE_RESPONSE, pixel_rad);
            assert_close(&analytic, &numeric(f, &y), 1e-7);
        }
    }

    #[test]
    fn the_size_response_is_inverted_and_an_empty_one_is_unbiased() {
        let pixel_rad = 1.0 / 614.0;
        for true_px in [1.5, 3.0, 4.2, 8.0, 20.0] {
            let phi = true_px * pixel_rad;
            let seen = phi * size_response_at(&VISION_SIZE_RESPONSE, true_px).0;
            let back = true_subtended(&VISION_SIZE_RESPONSE, seen, pixel_rad);
            assert!((back / phi - 1.0).abs() < 1e-6, "{true_px} px: {back} vs {phi}");
        }
        assert_eq!(size_response_at(&[], 3.0), (1.0, 0.0, 0.0));
        assert_eq!(true_subtended(&[], 0.004, pixel_rad), 0.004);
        let (r, s, d) = size_response_at(&VISION_SIZE_RESPONSE, 4.18);
        assert!((r - (0.521 + 0.059 * 0.5)).abs() < 1e-3 && (s - (0.533 - 0.137 * 0.5)).abs() < 1e-3 && d > 0.0);
    }

    #[test]
    fn alpha_jacobian_matches_finite_differences() {
        let own = Vector3::new(30.0, 2.0, 0.0);
        let y = from_cartesian(&sample_cartesian());
        let f = |y: &LogPolar| SVector::<f64, 1>::new(predicted_alpha(y, &own, 0.3));
        assert_close(&alpha_jacobian(&y, &own), &numeric(f, &y), 1e-7);
    }

    #[test]
    fn transition_jacobian_matches_finite_differences() {
        let dv = Vector3::new(0.2, -0.1, 0.05);
        let x = sample_cartesian();
        let num = numeric(|x| IntruderEkf::transition(x, 0.1, &dv), &x);
        assert!((IntruderEkf::transition_jacobian(0.1) - num).abs().max() < 1e-8);
    }

    #[test]
    fn prediction_follows_the_cartesian_motion_and_its_jacobian() {
        let m = BearingMeasurement {
            u_ned: Vector3::new(1.0, -0.3, 0.02).normalize(),
            subtended_rad: 0.006,
            pixel_rad: 1.0 / 614.0,
            attitude_sigma_rad: 0.0,
            heading_sigma_rad: 0.0,
            alpha: None,
        };
        let own = Vector3::new(30.0, 0.0, 0.0);
        let mut f = IntruderEkf::new(&m, &own, IntruderEkfConfig::default());
        f.x.fixed_rows_mut::<STATE_DIM>(0).copy_from(&from_cartesian(&sample_cartesian()));
        let dv = Vector3::new(0.2, -0.1, 0.5);
        let before = f.state();
        let p0 = f.log_polar_covariance();
        f.predict(0.1, &dv);
        assert!((f.state() - IntruderEkf::transition(&before, 0.1, &dv)).abs().max() < 1e-9);
        // The covariance went through the Jacobian of the whole step.
        let step = |y: &LogPolar| from_cartesian(&IntruderEkf::transition(&to_cartesian(y), 0.1, &dv));
        let fj = numeric(step, &from_cartesian(&before));
        let no_noise = fj * p0 * fj.transpose();
        assert!((f.log_polar_covariance() - no_noise).abs().max() < 1e-3 * no_noise.abs().max() + 1e-9);
        assert!(f.p.cholesky().is_some());
    }

    #[test]
    fn folding_keeps_lines_not_vectors() {
        assert!((fold_half_turn(100f64.to_radians()) - (-80f64).to_radians()).abs() < 1e-12);
        assert!((fold_half_turn(-95f64.to_radians()) - 85f64.to_radians()).abs() < 1e-12);
        assert!((fold_half_turn(0.2) - 0.2).abs() < 1e-15);
        assert!((wrap_pi(3.5 * PI) + 0.5 * PI).abs() < 1e-12);
    }

    #[test]
    fn alpha_of_a_crossing_intruder_is_its_course_from_the_boresight() {
        // Own flies north at 30 m/s; the intruder flies west (270°), so the
        // relative velocity is (−30, −50). Boresight north: α = 0 − 270° ≡ 90°.
        let own = Vector3::new(30.0, 0.0, 0.0);
        let y = from_cartesian(&State::from_column_slice(&[1000.0, 1000.0, 0.0, -30.0, -50.0, 0.0, 11.0]));
        assert!((predicted_alpha(&y, &own, 0.0).abs() - FRAC_PI_2).abs() < 1e-9);
    }

    #[test]
    fn first_measurement_sets_range_from_the_wingspan_prior() {
        let u = Vector3::new(1.0, 0.2, -0.05).normalize();
        let pixel_rad = 1.0 / 614.0;
        let true_phi = 2.0 * (5.5f64 / 2000.0).atan();
        let ideal = IntruderEkfConfig { subtended_response: Vec::new(), ..IntruderEkfConfig::default() };
        let seen = true_phi * size_response_at(&VISION_SIZE_RESPONSE, true_phi / pixel_rad).0;
        let own = Vector3::new(30.0, 0.0, 0.0);
        // An unbiased φ as it is; the vision chain's short φ through its response.
        for (cfg, phi) in [(ideal, true_phi), (IntruderEkfConfig::default(), seen)] {
            let m = BearingMeasurement {
                u_ned: u,
                subtended_rad: phi,
                pixel_rad,
                attitude_sigma_rad: 0.0,
                heading_sigma_rad: 0.0,
                alpha: None,
            };
            let f = IntruderEkf::new(&m, &own, cfg.clone());
            assert!((f.range_m() - 2000.0).abs() < 1.0, "{}", f.range_m());
            assert!((f.position_ned_m().normalize() - u).norm() < 1e-12);
            assert!((f.velocity_ned_mps() + own).norm() < 1e-9, "the intruder's velocity starts at zero");
            assert!(f.p.cholesky().is_some(), "initial covariance is positive definite");
            // Range σ combines the wingspan and φ uncertainty.
            let rel_phi = (0.7 * pixel_rad / true_phi).hypot(0.35);
            let expect = 2000.0 * ((1.5f64 / 11.0).powi(2) + rel_phi.powi(2)).sqrt();
            assert!((f.range_sigma_m() - expect).abs() / expect < 1e-4, "{} vs {expect}", f.range_sigma_m());
            // The Cartesian velocity covariance covers the prior's (50, 50, 5 m/s)
            // and the range's share, but not by more than the range's e^{2σ²}.
            let pv = f.kinematic_covariance().fixed_view::<3, 3>(3, 3).clone_owned();
            let inflation = (2.0 * (expect / 2000.0).powi(2)).exp();
            for (i, want) in [2500.0, 2500.0, 25.0].into_iter().enumerate() {
                assert!(pv[(i, i)] >= want && pv[(i, i)] <= 2.0 * inflation * want, "{pv}");
            }
        }
    }

    #[test]
    fn an_outlier_is_gated_and_counted() {
        let own = Vector3::new(30.0, 0.0, 0.0);
        let m = BearingMeasurement {
            u_ned: Vector3::new(1.0, 0.0, 0.0),
            subtended_rad: 0.005,
            pixel_rad: 1.0 / 614.0,
            attitude_sigma_rad: 0.0,
            heading_sigma_rad: 0.0,
            alpha: None,
        };
        let mut f = IntruderEkf::new(&m, &own, IntruderEkfConfig::default());
        f.predict(0.1, &Vector3::zeros());
        let bad = BearingMeasurement { u_ned: Vector3::new(0.0, 1.0, 0.0), ..m };
        let out = f.update(&bad, &own);
        assert!(!out.accepted && f.rejected == 1 && f.updates == 0);
        assert!(f.update(&m, &own).accepted);
    }

    #[test]
    fn the_nees_is_taken_in_filter_coordinates() {
        let m = BearingMeasurement {
            u_ned: Vector3::new(1.0, 0.1, 0.0).normalize(),
            subtended_rad: 0.005,
            pixel_rad: 1.0 / 614.0,
            attitude_sigma_rad: 0.0,
            heading_sigma_rad: 0.0,
            alpha: None,
        };
        let f = IntruderEkf::new(&m, &Vector3::new(30.0, 0.0, 0.0), IntruderEkfConfig::default());
        // One σ off in ln range alone: NEES 1.
        let mut y = f.y();
        y[LN_RANGE] += f.p[(LN_RANGE, LN_RANGE)].sqrt();
        let pr = f.p.fixed_view::<5, 5>(2, 2).clone_owned();
        let mut e = SVector::<f64, 5>::zeros();
        e[0] = y[LN_RANGE] - f.y()[LN_RANGE];
        let expect = (e.transpose() * pr.try_inverse().expect("positive") * e)[0];
        let nees = f.nees(&to_cartesian(&y)).expect("invertible");
        assert!((nees - expect).abs() < 1e-6 * expect, "{nees} vs {expect}");
        assert!(f.nees_cartesian(&to_cartesian(&y)).is_some());
    }
}
