//! The few DroneCAN (UAVCAN v0) message types saa-hil needs, written from
//! their DSDL definitions; each is checked against pydronecan's encoding in the
//! tests (`tests/python/dronecan_peer.py`). Dynamic arrays we do not fill
//! (covariances) are sent empty.

use super::bits::{BitReader, BitWriter};

/// A message type: its id, its DSDL data type signature (which seeds the
/// transfer CRC) and its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DataType {
    pub id: u16,
    pub signature: u64,
    pub name: &'static str,
}

pub const NODE_STATUS: DataType =
    DataType { id: 341, signature: 0x0f08_68d0_c1a7_c6f1, name: "uavcan.protocol.NodeStatus" };
pub const MAGNETIC_FIELD_STRENGTH2: DataType =
    DataType { id: 1002, signature: 0xb6ac_0c44_2430_297e, name: "uavcan.equipment.ahrs.MagneticFieldStrength2" };
pub const RAW_IMU: DataType =
    DataType { id: 1003, signature: 0x8280_632c_40e5_74b5, name: "uavcan.equipment.ahrs.RawIMU" };
pub const ARRAY_COMMAND: DataType =
    DataType { id: 1010, signature: 0xd8a7_4862_38ec_3af3, name: "uavcan.equipment.actuator.ArrayCommand" };
pub const RAW_AIR_DATA: DataType =
    DataType { id: 1027, signature: 0xc77d_f38b_a122_f5da, name: "uavcan.equipment.air_data.RawAirData" };
pub const STATIC_PRESSURE: DataType =
    DataType { id: 1028, signature: 0xcdc7_c434_12bd_c89a, name: "uavcan.equipment.air_data.StaticPressure" };
pub const STATIC_TEMPERATURE: DataType =
    DataType { id: 1029, signature: 0x4927_2a64_77d9_6271, name: "uavcan.equipment.air_data.StaticTemperature" };
pub const RAW_COMMAND: DataType =
    DataType { id: 1030, signature: 0x217f_5c87_d7ec_951d, name: "uavcan.equipment.esc.RawCommand" };
pub const FIX2: DataType = DataType { id: 1063, signature: 0xca41_e700_0f37_435f, name: "uavcan.equipment.gnss.Fix2" };

pub const ALL: [DataType; 9] = [
    NODE_STATUS,
    MAGNETIC_FIELD_STRENGTH2,
    RAW_IMU,
    ARRAY_COMMAND,
    RAW_AIR_DATA,
    STATIC_PRESSURE,
    STATIC_TEMPERATURE,
    RAW_COMMAND,
    FIX2,
];

pub fn by_id(id: u16) -> Option<DataType> {
    ALL.into_iter().find(|t| t.id == id)
}

/// uavcan.protocol.NodeStatus
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeStatus {
    pub uptime_sec: u32,
    /// 0 OK, 1 warning, 2 error, 3 critical.
    pub health: u8,
    /// 0 operational, 1 initialization, 2 maintenance, 3 software update, 7 offline.
    pub mode: u8,
    pub sub_mode: u8,
    pub vendor_specific_status_code: u16,
}

impl NodeStatus {
    pub fn encode(&self) -> Vec<u8> {
        let mut w = BitWriter::new();
        w.uint(u64::from(self.uptime_sec), 32);
        w.uint(u64::from(self.health), 2);
        w.uint(u64::from(self.mode), 3);
        w.uint(u64::from(self.sub_mode), 3);
        w.uint(u64::from(self.vendor_specific_status_code), 16);
        w.finish()
    }
}

/// uavcan.equipment.ahrs.RawIMU (covariance left empty).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawImu {
    pub timestamp_usec: u64,
    pub integration_interval_s: f32,
    pub rate_gyro_latest_radps: [f32; 3],
    pub rate_gyro_integral_rad: [f32; 3],
    pub accelerometer_latest_mps2: [f32; 3],
    pub accelerometer_integral_mps: [f32; 3],
}

impl RawImu {
    pub fn encode(&self) -> Vec<u8> {
        let mut w = BitWriter::new();
        w.uint(self.timestamp_usec, 56);
        w.f32(self.integration_interval_s);
        self.rate_gyro_latest_radps.iter().for_each(|v| w.f16(*v));
        self.rate_gyro_integral_rad.iter().for_each(|v| w.f32(*v));
        self.accelerometer_latest_mps2.iter().for_each(|v| w.f16(*v));
        self.accelerometer_integral_mps.iter().for_each(|v| w.f32(*v));
        w.finish()
    }
}

/// uavcan.equipment.ahrs.MagneticFieldStrength2 (covariance empty).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagneticFieldStrength2 {
    pub sensor_id: u8,
    pub magnetic_field_ga: [f32; 3],
}

impl MagneticFieldStrength2 {
    pub fn encode(&self) -> Vec<u8> {
        let mut w = BitWriter::new();
        w.uint(u64::from(self.sensor_id), 8);
        self.magnetic_field_ga.iter().for_each(|v| w.f16(*v));
        w.finish()
    }
}

/// uavcan.equipment.air_data.StaticPressure
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticPressure {
    pub static_pressure_pa: f32,
    pub static_pressure_variance: f32,
}

impl StaticPressure {
    pub fn encode(&self) -> Vec<u8> {
        let mut w = BitWriter::new();
        w.f32(self.static_pressure_pa);
        w.f16(self.static_pressure_variance);
        w.finish()
    }
}

/// uavcan.equipment.air_data.StaticTemperature
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticTemperature {
    pub static_temperature_k: f32,
    pub static_temperature_variance: f32,
}

impl StaticTemperature {
    pub fn encode(&self) -> Vec<u8> {
        let mut w = BitWriter::new();
        w.f16(self.static_temperature_k);
        w.f16(self.static_temperature_variance);
        w.finish()
    }
}

/// uavcan.equipment.air_data.RawAirData (covariance empty).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawAirData {
    pub flags: u8,
    pub static_pressure_pa: f32,
    pub differential_pressure_pa: f32,
    pub static_pressure_sensor_temperature_k: f32,
    pub differential_pressure_sensor_temperature_k: f32,
    pub static_air_temperature_k: f32,
    pub pitot_temperature_k: f32,
}

impl RawAirData {
    pub fn encode(&self) -> Vec<u8> {
        let mut w = BitWriter::new();
        w.uint(u64::from(self.flags), 8);
        w.f32(self.static_pressure_pa);
        w.f32(self.differential_pressure_pa);
        w.f16(self.static_pressure_sensor_temperature_k);
        w.f16(self.differential_pressure_sensor_temperature_k);
        w.f16(self.static_air_temperature_k);
        w.f16(self.pitot_temperature_k);
        w.finish()
    }
}

/// uavcan.equipment.gnss.Fix2 (covariance and ECEF left empty).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix2 {
    pub timestamp_usec: u64,
    pub gnss_timestamp_usec: u64,
    /// 0 none, 1 TAI, 2 UTC, 3 GPS.
    pub gnss_time_standard: u8,
    pub num_leap_seconds: u8,
    pub longitude_deg_1e8: i64,
    pub latitude_deg_1e8: i64,
    pub height_ellipsoid_mm: i32,
    pub height_msl_mm: i32,
    pub ned_velocity_mps: [f32; 3],
    pub sats_used: u8,
    /// 0 no fix, 1 time only, 2 2-D, 3 3-D.
    pub status: u8,
    pub mode: u8,
    pub sub_mode: u8,
    pub pdop: f32,
}

impl Fix2 {
    pub fn encode(&self) -> Vec<u8> {
        let mut w = BitWriter::new();
        w.uint(self.timestamp_usec, 56);
        w.uint(self.gnss_timestamp_usec, 56);
        w.uint(u64::from(self.gnss_time_standard), 3);
        w.uint(0, 13); // void13
        w.uint(u64::from(self.num_leap_seconds), 8);
        w.int_saturated(self.longitude_deg_1e8, 37);
        w.int_saturated(self.latitude_deg_1e8, 37);
        w.int_saturated(i64::from(self.height_ellipsoid_mm), 27);
        w.int_saturated(i64::from(self.height_msl_mm), 27);
        self.ned_velocity_mps.iter().for_each(|v| w.f32(*v));
        w.uint(u64::from(self.sats_used), 6);
        w.uint(u64::from(self.status), 2);
        w.uint(u64::from(self.mode), 4);
        w.uint(u64::from(self.sub_mode), 6);
        w.uint(0, 6); // covariance: length 0 (not the last field, so it has a length prefix)
        w.f16(self.pdop);
        // ecef_position_velocity[<=1]: last field, tail-array optimised, empty.
        w.finish()
    }
}

/// uavcan.equipment.esc.RawCommand: int14[<=20], tail-array optimised.
pub fn decode_raw_command(payload: &[u8]) -> Option<Vec<i16>> {
    let mut r = BitReader::new(payload);
    let mut out = Vec::new();
    while r.remaining() >= 8 && out.len() < 20 {
        out.push(r.int(14)? as i16);
    }
    Some(out)
}

pub fn encode_raw_command(cmd: &[i16]) -> Vec<u8> {
    let mut w = BitWriter::new();
    for c in cmd.iter().take(20) {
        w.int_saturated(i64::from(*c), 14);
    }
    w.finish()
}

/// uavcan.equipment.actuator.Command
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorCommand {
    pub actuator_id: u8,
    /// 0 unitless (−1…1), 1 position (m or rad), 2 force, 3 speed, 4 PWM µs.
    pub command_type: u8,
    pub command_value: f32,
}

/// uavcan.equipment.actuator.ArrayCommand: Command[<=15], tail-array optimised.
pub fn decode_array_command(payload: &[u8]) -> Option<Vec<ActuatorCommand>> {
    let mut r = BitReader::new(payload);
    let mut out = Vec::new();
    while r.remaining() >= 8 && out.len() < 15 {
        out.push(ActuatorCommand {
            actuator_id: r.uint(8)? as u8,
            command_type: r.uint(8)? as u8,
            command_value: r.f16()?,
        });
    }
    Some(out)
}

pub fn encode_array_command(cmds: &[ActuatorCommand]) -> Vec<u8> {
    let mut w = BitWriter::new();
    for c in cmds.iter().take(15) {
        w.uint(u64::from(c.actuator_id), 8);
        w.uint(u64::from(c.command_type), 8);
        w.f16(c.command_value);
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_match_the_dsdl() {
        let imu = RawImu {
            timestamp_usec: 1,
            integration_interval_s: 0.01,
            rate_gyro_latest_radps: [0.0; 3],
            rate_gyro_integral_rad: [0.0; 3],
            accelerometer_latest_mps2: [0.0; 3],
            accelerometer_integral_mps: [0.0; 3],
        };
        assert_eq!(imu.encode().len(), 7 + 4 + 6 + 12 + 6 + 12);
        let fix = Fix2 {
            timestamp_usec: 1,
            gnss_timestamp_usec: 2,
            gnss_time_standard: 3,
            num_leap_seconds: 18,
            longitude_deg_1e8: 1_906_030_000,
            latitude_deg_1e8: 4_747_340_000,
            height_ellipsoid_mm: 1_000_000,
            height_msl_mm: 955_000,
            ned_velocity_mps: [30.0, 0.1, -0.2],
            sats_used: 11,
            status: 3,
            mode: 0,
            sub_mode: 0,
            pdop: 1.2,
        };
        // 56+56+3+13+8+37+37+27+27+96+6+2+4+6+6+16 = 400 bits
        assert_eq!(fix.encode().len(), 50);
        assert_eq!(
            NodeStatus { uptime_sec: 1, health: 0, mode: 0, sub_mode: 0, vendor_specific_status_code: 0 }
                .encode()
                .len(),
            7
        );
    }

    fn hex(b: &[u8]) -> String {
        b.iter().map(|x| format!("{x:02x}")).collect()
    }

    /// Golden payloads from pydronecan 1.0.27 (`Message._pack(tao=True)`)
    /// for the same values: our encoders are byte-for-byte the reference. (The
    /// data type signatures are checked end to end: pydronecan verifies the
    /// transfer CRC they seed on every multi-frame RawIMU and Fix2 we send.)
    #[test]
    fn encodings_match_pydronecan_byte_for_byte() {
        let ns =
            NodeStatus { uptime_sec: 123_456, health: 1, mode: 2, sub_mode: 3, vendor_specific_status_code: 0xbeef };
        assert_eq!(hex(&ns.encode()), "40e2010053efbe");
        let mag = MagneticFieldStrength2 { sensor_id: 0, magnetic_field_ga: [0.25, -0.125, 0.5] };
        assert_eq!(hex(&mag.encode()), "00003400b00038");
        let imu = RawImu {
            timestamp_usec: 1_234_567,
            integration_interval_s: 0.01,
            rate_gyro_latest_radps: [0.5, -0.25, 0.125],
            rate_gyro_integral_rad: [0.005, -0.0025, 0.00125],
            accelerometer_latest_mps2: [1.5, -0.75, -9.75],
            accelerometer_integral_mps: [0.015, -0.0075, -0.0975],
        };
        assert_eq!(
            hex(&imu.encode()),
            "87d612000000000ad7233c003800b400300ad7a33b0ad723bb0ad7a33a003e00bae0c88fc2753c8fc2f5bb14aec7bd"
        );
        let sp = StaticPressure { static_pressure_pa: 89_874.5, static_pressure_variance: 4.0 };
        assert_eq!(hex(&sp.encode()), "4089af470044");
        let st = StaticTemperature { static_temperature_k: 281.5, static_temperature_variance: 1.0 };
        assert_eq!(hex(&st.encode()), "665c003c");
        let air = RawAirData {
            flags: 0,
            static_pressure_pa: 89_874.5,
            differential_pressure_pa: 551.25,
            static_pressure_sensor_temperature_k: 281.5,
            differential_pressure_sensor_temperature_k: 281.5,
            static_air_temperature_k: 281.5,
            pitot_temperature_k: f32::NAN,
        };
        // pydronecan writes NaN as 0x7fff; any float16 NaN is NaN to a reader.
        let a = hex(&air.encode());
        assert_eq!(&a[..30], "004089af4700d00944665c665c665c");
        let pitot = u16::from_le_bytes([air.encode()[15], air.encode()[16]]);
        assert!(pitot & 0x7c00 == 0x7c00 && pitot & 0x03ff != 0, "NaN as {pitot:#06x}");
        let fix = Fix2 {
            timestamp_usec: 1_000_001,
            gnss_timestamp_usec: 999_000,
            gnss_time_standard: 3,
            num_leap_seconds: 18,
            longitude_deg_1e8: 1_906_030_000,
            latitude_deg_1e8: 4_747_340_000,
            height_ellipsoid_mm: 1_000_000,
            height_msl_mm: 955_000,
            ned_velocity_mps: [30.0, 0.5, -0.25],
            sats_used: 11,
            status: 3,
            mode: 0,
            sub_mode: 0,
            pdop: 1.25,
        };
        assert_eq!(
            hex(&fix.encode()),
            "41420f00000000583e0f00000000600012b0b59b71070547b0d0501083c3c490700000f0410000003f000080be2f0000003d"
        );
        assert_eq!(hex(&encode_raw_command(&[8191, -8191, 0, 1234])), "ff7c0600003484");
        let cmds = [
            ActuatorCommand { actuator_id: 0, command_type: 0, command_value: 0.5 },
            ActuatorCommand { actuator_id: 2, command_type: 0, command_value: -0.25 },
        ];
        assert_eq!(hex(&encode_array_command(&cmds)), "00000038020000b4");
    }

    #[test]
    fn commands_round_trip() {
        let raw = [8191i16, -8191, 0, 1234];
        assert_eq!(decode_raw_command(&encode_raw_command(&raw)).unwrap(), raw.to_vec());
        let cmds = [
            ActuatorCommand { actuator_id: 0, command_type: 0, command_value: 0.5 },
            ActuatorCommand { actuator_id: 2, command_type: 0, command_value: -0.25 },
        ];
        assert_eq!(decode_array_command(&encode_array_command(&cmds)).unwrap(), cmds.to_vec());
    }
}
