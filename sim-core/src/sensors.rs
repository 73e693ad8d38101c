//! Sensor models of the thesis's IMU board (7.1.2): 3-axis gyro and
//! accelerometer, magnetometer, static and differential pressure, GPS. Every
//! model draws from its own seeded ChaCha stream, so a run's noise depends only
//! on the scenario seed, and adding one sensor does not shift another's noise.
//!
//! Sensors sample the own aircraft's truth of the latest FDM step (a zero-order
//! hold when a sensor's rate does not divide the FDM rate; the defaults do).

use crate::own_aircraft::OwnTruth;
use crate::scenario::{BaroConfig, GpsConfig, ImuConfig, MagConfig, PitotConfig};
use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use saa_types::atmosphere::impact_pressure_pa;
use saa_types::{BaroSample, GpsFix, GpsFixType, ImuSample, LocalFrame, MagSample, PitotSample, SensorSample};
use std::collections::VecDeque;

/// A seeded white-noise source.
#[derive(Debug, Clone)]
struct Noise(ChaCha8Rng);

impl Noise {
    fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self(rng)
    }

    fn gauss(&mut self, sigma: f64) -> f64 {
        let z: f64 = StandardNormal.sample(&mut self.0);
        sigma * z
    }

    fn gauss3(&mut self, sigma: f64) -> Vector3<f64> {
        Vector3::new(self.gauss(sigma), self.gauss(sigma), self.gauss(sigma))
    }
}

fn body_from_ned(euler: [f64; 3]) -> Rotation3<f64> {
    Rotation3::from_euler_angles(euler[0], euler[1], euler[2]).inverse()
}

#[derive(Debug, Clone)]
pub struct Imu {
    cfg: ImuConfig,
    noise: Noise,
    gyro_bias_radps: Vector3<f64>,
    accel_bias_mps2: Vector3<f64>,
}

impl Imu {
    pub fn new(cfg: ImuConfig, seed: u64) -> Self {
        let mut noise = Noise::new(seed, 1);
        let gyro_bias_radps = noise.gauss3(cfg.gyro_bias_dps.to_radians());
        let accel_bias_mps2 = noise.gauss3(cfg.accel_bias_mps2);
        Self { cfg, noise, gyro_bias_radps, accel_bias_mps2 }
    }

    pub fn sample(&mut self, t_s: f64, truth: &OwnTruth) -> ImuSample {
        let gyro = Vector3::from(truth.inertial_rates_body_radps)
            + self.gyro_bias_radps
            + self.noise.gauss3(self.cfg.gyro_noise_dps.to_radians());
        let accel = Vector3::from(truth.specific_force_body_mps2)
            + self.accel_bias_mps2
            + self.noise.gauss3(self.cfg.accel_noise_mps2);
        ImuSample { t_s, gyro_body_radps: gyro.into(), accel_body_mps2: accel.into() }
    }
}

#[derive(Debug, Clone)]
pub struct Magnetometer {
    cfg: MagConfig,
    noise: Noise,
    bias_ut: Vector3<f64>,
}

impl Magnetometer {
    pub fn new(cfg: MagConfig, seed: u64) -> Self {
        let mut noise = Noise::new(seed, 2);
        let bias_ut = noise.gauss3(cfg.bias_ut);
        Self { cfg, noise, bias_ut }
    }

    pub fn sample(&mut self, t_s: f64, truth: &OwnTruth) -> MagSample {
        let field = body_from_ned(truth.euler_rad) * Vector3::from(self.cfg.field_ned_ut)
            + self.bias_ut
            + self.noise.gauss3(self.cfg.noise_ut);
        MagSample { t_s, field_body_ut: field.into() }
    }
}

#[derive(Debug, Clone)]
pub struct Barometer {
    cfg: BaroConfig,
    noise: Noise,
    bias_pa: f64,
}

impl Barometer {
    pub fn new(cfg: BaroConfig, seed: u64) -> Self {
        let mut noise = Noise::new(seed, 3);
        let bias_pa = noise.gauss(cfg.bias_pa);
        Self { cfg, noise, bias_pa }
    }

    pub fn sample(&mut self, t_s: f64, truth: &OwnTruth) -> BaroSample {
        BaroSample {
            t_s,
            static_pa: truth.static_pa + self.bias_pa + self.noise.gauss(self.cfg.noise_pa),
            temperature_k: truth.temperature_k,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Pitot {
    cfg: PitotConfig,
    noise: Noise,
    bias_pa: f64,
}

impl Pitot {
    pub fn new(cfg: PitotConfig, seed: u64) -> Self {
        let mut noise = Noise::new(seed, 4);
        let bias_pa = noise.gauss(cfg.bias_pa);
        Self { cfg, noise, bias_pa }
    }

    pub fn sample(&mut self, t_s: f64, truth: &OwnTruth) -> PitotSample {
        let impact = impact_pressure_pa(truth.mach, truth.static_pa);
        PitotSample { t_s, differential_pa: impact + self.bias_pa + self.noise.gauss(self.cfg.noise_pa) }
    }
}

/// GPS receiver: Gauss-Markov position error, white velocity noise, latency.
#[derive(Debug, Clone)]
pub struct Gps {
    cfg: GpsConfig,
    noise: Noise,
    frame: LocalFrame,
    error_ned_m: Vector3<f64>,
    last_t_s: Option<f64>,
    pending: VecDeque<GpsFix>,
}

impl Gps {
    pub fn new(cfg: GpsConfig, seed: u64, frame: LocalFrame) -> Self {
        let mut noise = Noise::new(seed, 5);
        let error_ned_m = Vector3::new(
            noise.gauss(cfg.horizontal_sigma_m),
            noise.gauss(cfg.horizontal_sigma_m),
            noise.gauss(cfg.vertical_sigma_m),
        );
        Self { cfg, noise, frame, error_ned_m, last_t_s: None, pending: VecDeque::new() }
    }

    /// Takes a measurement at `t_s`; it is delivered `latency_s` later.
    pub fn measure(&mut self, t_s: f64, truth: &OwnTruth) {
        if let Some(last) = self.last_t_s {
            let phi = (-(t_s - last) / self.cfg.correlation_time_s).exp();
            let k = (1.0 - phi * phi).sqrt();
            let drive = Vector3::new(
                self.noise.gauss(self.cfg.horizontal_sigma_m),
                self.noise.gauss(self.cfg.horizontal_sigma_m),
                self.noise.gauss(self.cfg.vertical_sigma_m),
            );
            self.error_ned_m = phi * self.error_ned_m + k * drive;
        }
        self.last_t_s = Some(t_s);
        let reported = self.frame.to_geodetic(Vector3::from(truth.pos_ned_m) + self.error_ned_m);
        let vel = Vector3::from(truth.vel_ned_mps) + self.noise.gauss3(self.cfg.velocity_sigma_mps);
        self.pending.push_back(GpsFix {
            t_valid_s: t_s,
            t_delivered_s: t_s + self.cfg.latency_s,
            lat_deg: reported.lat_rad.to_degrees(),
            lon_deg: reported.lon_rad.to_degrees(),
            alt_m: reported.alt_m,
            vel_ned_mps: vel.into(),
            fix: GpsFixType::Fix3d,
            satellites: self.cfg.satellites,
            hdop: self.cfg.hdop,
        });
    }

    /// The newest fix whose delivery time has come (older ones are superseded).
    pub fn deliver(&mut self, t_s: f64) -> Option<GpsFix> {
        let mut newest = None;
        // A hair of tolerance: delivery times are sums of floats.
        while self.pending.front().is_some_and(|f| f.t_delivered_s <= t_s + 1e-9) {
            newest = self.pending.pop_front();
        }
        newest
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level_truth() -> OwnTruth {
        OwnTruth {
            t_s: 0.0,
            lat_deg: 47.0,
            lon_deg: 19.0,
            alt_m: 1000.0,
            pos_ned_m: [0.0, 0.0, -1000.0],
            vel_ned_mps: [30.0, 0.0, 0.0],
            euler_rad: [0.0, 0.0, 0.0],
            rates_body_radps: [0.0; 3],
            inertial_rates_body_radps: [0.0; 3],
            specific_force_body_mps2: [0.0, 0.0, -9.81],
            alpha_rad: 0.0,
            beta_rad: 0.0,
            tas_mps: 30.0,
            cas_mps: 28.6,
            mach: 30.0 / 336.4,
            static_pa: 89_875.0,
            temperature_k: 281.65,
            density_kgm3: 1.112,
            elevator_rad: 0.0,
            aileron_rad: 0.0,
            rudder_rad: 0.0,
            throttle_pos: 0.5,
        }
    }

    #[test]
    fn noise_is_seeded_and_per_sensor() {
        let t = level_truth();
        let a: Vec<_> =
            (0..5).map(|_| ()).scan(Imu::new(ImuConfig::default(), 7), |imu, _| Some(imu.sample(0.0, &t))).collect();
        let b: Vec<_> =
            (0..5).map(|_| ()).scan(Imu::new(ImuConfig::default(), 7), |imu, _| Some(imu.sample(0.0, &t))).collect();
        let c: Vec<_> =
            (0..5).map(|_| ()).scan(Imu::new(ImuConfig::default(), 8), |imu, _| Some(imu.sample(0.0, &t))).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn imu_statistics_match_the_configuration() {
        let t = level_truth();
        let cfg = ImuConfig { gyro_bias_dps: 0.0, accel_bias_mps2: 0.0, ..ImuConfig::default() };
        let mut imu = Imu::new(cfg.clone(), 3);
        let n = 20_000;
        let samples: Vec<f64> = (0..n).map(|_| imu.sample(0.0, &t).gyro_body_radps[0]).collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let sd = (samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!(mean.abs() < 3.0 * cfg.gyro_noise_dps.to_radians() / (n as f64).sqrt() + 1e-12);
        assert!((sd / cfg.gyro_noise_dps.to_radians() - 1.0).abs() < 0.03, "sd {sd}");
    }

    #[test]
    fn magnetometer_rotates_the_field_into_body_axes() {
        let mut t = level_truth();
        t.euler_rad = [0.0, 0.0, 90f64.to_radians()]; // heading east
        let cfg = MagConfig { noise_ut: 0.0, bias_ut: 0.0, field_ned_ut: [20.0, 0.0, 40.0], ..MagConfig::default() };
        let m = Magnetometer::new(cfg, 1).sample(0.0, &t);
        // North lies to the left (−y body) when heading east.
        assert!(
            (m.field_body_ut[0]).abs() < 1e-9
                && (m.field_body_ut[1] + 20.0).abs() < 1e-9
                && (m.field_body_ut[2] - 40.0).abs() < 1e-9
        );
    }

    #[test]
    fn gps_is_delivered_after_its_latency_with_bounded_error() {
        let t = level_truth();
        let frame = LocalFrame::new(saa_types::Geodetic::from_degrees(47.0, 19.0, 0.0));
        let mut gps = Gps::new(GpsConfig::default(), 5, frame);
        gps.measure(0.0, &t);
        assert!(gps.deliver(0.05).is_none());
        let fix = gps.deliver(0.1).expect("delivered at latency");
        assert_eq!(fix.t_valid_s, 0.0);
        let pos = frame.to_ned(saa_types::Geodetic::from_degrees(fix.lat_deg, fix.lon_deg, fix.alt_m));
        assert!((pos - Vector3::new(0.0, 0.0, -1000.0)).norm() < 20.0);
    }
}

/// The own aircraft's five sensors on their rate groups: one call per base
/// tick gives every sample due, in a fixed order (IMU, magnetometer,
/// barometer, pitot, then a GPS fix whose latency has passed).
#[derive(Debug)]
pub struct SensorSuite {
    imu: Imu,
    mag: Magnetometer,
    baro: Barometer,
    pitot: Pitot,
    gps: Gps,
    /// IMU, mag, baro, pitot, GPS.
    groups: [crate::clock::RateGroup; 5],
}

impl SensorSuite {
    pub fn new(
        cfg: &crate::scenario::SensorsConfig,
        seed: u64,
        frame: LocalFrame,
        clock: &crate::clock::Clock,
    ) -> Self {
        Self {
            imu: Imu::new(cfg.imu.clone(), seed),
            mag: Magnetometer::new(cfg.mag.clone(), seed),
            baro: Barometer::new(cfg.baro.clone(), seed),
            pitot: Pitot::new(cfg.pitot.clone(), seed),
            gps: Gps::new(cfg.gps.clone(), seed, frame),
            groups: ["imu", "mag", "baro", "pitot", "gps"].map(|n| clock.group(n)),
        }
    }

    /// The samples due at `tick` (time `t_s`) of the latest truth, into `out` (cleared first).
    pub fn sample(&mut self, tick: u64, t_s: f64, truth: &OwnTruth, out: &mut Vec<SensorSample>) {
        out.clear();
        let [imu, mag, baro, pitot, gps] = self.groups.map(|g| g.due(tick));
        if imu {
            out.push(SensorSample::Imu(self.imu.sample(t_s, truth)));
        }
        if mag {
            out.push(SensorSample::Mag(self.mag.sample(t_s, truth)));
        }
        if baro {
            out.push(SensorSample::Baro(self.baro.sample(t_s, truth)));
        }
        if pitot {
            out.push(SensorSample::Pitot(self.pitot.sample(t_s, truth)));
        }
        if gps {
            self.gps.measure(t_s, truth);
        }
        if let Some(fix) = self.gps.deliver(t_s) {
            out.push(SensorSample::Gps(fix));
        }
    }
}

/// The telemetry topic of a sample.
pub fn topic(sample: &SensorSample) -> &'static str {
    match sample {
        SensorSample::Imu(_) => "/sensors/imu",
        SensorSample::Mag(_) => "/sensors/mag",
        SensorSample::Baro(_) => "/sensors/baro",
        SensorSample::Pitot(_) => "/sensors/pitot",
        SensorSample::Gps(_) => "/sensors/gps",
    }
}
