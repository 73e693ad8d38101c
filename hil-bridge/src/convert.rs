//! Between the simulator's sensor samples (f64, SI) and the wire packets
//! (f32, fixed point for GPS position).

use crate::protocol::{Actuator, Airdata, Baro, GPS_FIX_2D, GPS_FIX_3D, GPS_NO_FIX, Gps, Imu, Mag};
use saa_types::{ActuatorCommand, BaroSample, GpsFix, GpsFixType, ImuSample, MagSample, PitotSample};

fn f32x3(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

fn f64x3(v: [f32; 3]) -> [f64; 3] {
    v.map(f64::from)
}

pub fn ns(t_s: f64) -> u64 {
    (t_s * 1e9).round().max(0.0) as u64
}

pub fn seconds(t_ns: u64) -> f64 {
    t_ns as f64 * 1e-9
}

pub fn imu_packet(s: &ImuSample) -> Imu {
    Imu { gyro_body_radps: f32x3(s.gyro_body_radps), accel_body_mps2: f32x3(s.accel_body_mps2) }
}

pub fn imu_sample(t_ns: u64, p: &Imu) -> ImuSample {
    ImuSample {
        t_s: seconds(t_ns),
        gyro_body_radps: f64x3(p.gyro_body_radps),
        accel_body_mps2: f64x3(p.accel_body_mps2),
    }
}

pub fn mag_packet(s: &MagSample) -> Mag {
    Mag { field_body_ut: f32x3(s.field_body_ut) }
}

pub fn mag_sample(t_ns: u64, p: &Mag) -> MagSample {
    MagSample { t_s: seconds(t_ns), field_body_ut: f64x3(p.field_body_ut) }
}

pub fn baro_packet(s: &BaroSample) -> Baro {
    Baro { static_pa: s.static_pa as f32, temperature_k: s.temperature_k as f32 }
}

pub fn baro_sample(t_ns: u64, p: &Baro) -> BaroSample {
    BaroSample { t_s: seconds(t_ns), static_pa: f64::from(p.static_pa), temperature_k: f64::from(p.temperature_k) }
}

pub fn airdata_packet(s: &PitotSample) -> Airdata {
    Airdata { differential_pa: s.differential_pa as f32 }
}

pub fn pitot_sample(t_ns: u64, p: &Airdata) -> PitotSample {
    PitotSample { t_s: seconds(t_ns), differential_pa: f64::from(p.differential_pa) }
}

pub fn gps_packet(f: &GpsFix) -> Gps {
    let e7 = |deg: f64| (deg * 1e7).round() as i32;
    let mm = |m: f64| (m * 1e3).round() as i32;
    Gps {
        t_valid_ns: ns(f.t_valid_s),
        lat_e7: e7(f.lat_deg),
        lon_e7: e7(f.lon_deg),
        alt_mm: mm(f.alt_m),
        vel_ned_mmps: f.vel_ned_mps.map(mm),
        fix_type: match f.fix {
            GpsFixType::NoFix => GPS_NO_FIX,
            GpsFixType::Fix2d => GPS_FIX_2D,
            GpsFixType::Fix3d => GPS_FIX_3D,
        },
        satellites: f.satellites,
        hdop_centi: (f.hdop * 100.0).round().clamp(0.0, 65535.0) as u16,
    }
}

pub fn gps_fix(t_ns: u64, p: &Gps) -> GpsFix {
    GpsFix {
        t_valid_s: seconds(p.t_valid_ns),
        t_delivered_s: seconds(t_ns),
        lat_deg: f64::from(p.lat_e7) * 1e-7,
        lon_deg: f64::from(p.lon_e7) * 1e-7,
        alt_m: f64::from(p.alt_mm) * 1e-3,
        vel_ned_mps: p.vel_ned_mmps.map(|v| f64::from(v) * 1e-3),
        fix: match p.fix_type {
            GPS_FIX_3D => GpsFixType::Fix3d,
            GPS_FIX_2D => GpsFixType::Fix2d,
            _ => GpsFixType::NoFix,
        },
        satellites: p.satellites,
        hdop: f64::from(p.hdop_centi) / 100.0,
    }
}

pub fn channels(c: &ActuatorCommand) -> [f32; 8] {
    [c.aileron as f32, c.elevator as f32, c.rudder as f32, c.throttle as f32, 0.0, 0.0, 0.0, 0.0]
}

pub fn command(channels: &[f32; 8]) -> ActuatorCommand {
    ActuatorCommand {
        aileron: f64::from(channels[0]),
        elevator: f64::from(channels[1]),
        rudder: f64::from(channels[2]),
        throttle: f64::from(channels[3]),
    }
    .clamped()
}

pub fn actuator_command(a: &Actuator) -> ActuatorCommand {
    command(&a.channels)
}
