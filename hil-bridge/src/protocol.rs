//! The saa-hil HIL packet protocol, version 1.
//!
//! Every packet is a 16-byte header followed by a fixed-size payload that
//! depends only on the packet type. All integers and floats are little endian
//! and fixed width (bincode 2 with fixed-int encoding; no padding between
//! fields). The byte-level layout is in `docs/hil-protocol.md` — written so a
//! firmware engineer can implement the board side in C — and the tests below
//! check the encoder against it.
//!
//! Sensor values travel as `f32` (what the board's FPU computes with); GPS
//! position as 1e-7 degrees and millimetres in `i32` (the u-blox convention).

use serde::{Deserialize, Serialize};

/// Bumped on any incompatible change of the layout.
pub const PROTOCOL_VERSION: u8 = 1;
pub const HEADER_LEN: usize = 16;
/// The largest packet of this version (header + largest payload).
pub const MAX_PACKET_LEN: usize = HEADER_LEN + 48;

/// Packet type codes (header byte 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[repr(u8)]
pub enum Kind {
    Hello = 0x01,
    HelloAck = 0x02,
    Engage = 0x03,
    Bye = 0x04,
    Imu = 0x10,
    Mag = 0x11,
    Baro = 0x12,
    Airdata = 0x13,
    Gps = 0x14,
    Sync = 0x20,
    Actuator = 0x30,
    FcStatus = 0x31,
    Guidance = 0x40,
    Heartbeat = 0x50,
}

impl Kind {
    pub const ALL: [Kind; 14] = [
        Kind::Hello,
        Kind::HelloAck,
        Kind::Engage,
        Kind::Bye,
        Kind::Imu,
        Kind::Mag,
        Kind::Baro,
        Kind::Airdata,
        Kind::Gps,
        Kind::Sync,
        Kind::Actuator,
        Kind::FcStatus,
        Kind::Guidance,
        Kind::Heartbeat,
    ];

    pub fn from_code(code: u8) -> Option<Kind> {
        Self::ALL.into_iter().find(|k| *k as u8 == code)
    }

    /// Payload length in bytes (fixed per type).
    pub const fn payload_len(self) -> usize {
        match self {
            Kind::Hello => 12,
            Kind::HelloAck => 8,
            Kind::Engage => 32,
            Kind::Bye => 8,
            Kind::Imu => 24,
            Kind::Mag => 12,
            Kind::Baro => 8,
            Kind::Airdata => 4,
            Kind::Gps => 36,
            Kind::Sync => 16,
            Kind::Actuator => 48,
            Kind::FcStatus => 48,
            Kind::Guidance => 24,
            Kind::Heartbeat => 8,
        }
    }

    pub const fn packet_len(self) -> usize {
        HEADER_LEN + self.payload_len()
    }
}

/// Bytes 0..16 of every packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// [`Kind`] code.
    pub kind: u8,
    /// [`PROTOCOL_VERSION`].
    pub version: u8,
    /// Reserved, 0.
    pub flags: u16,
    /// Per-sender counter, +1 for every packet sent (any type), wrapping.
    pub seq: u32,
    /// Simulation time of validity, nanoseconds since the run started.
    pub t_ns: u64,
}

/// Role of the sender of a [`Hello`].
pub const ROLE_SIMULATOR: u8 = 0;
pub const ROLE_FLIGHT_CONTROLLER: u8 = 1;

/// Simulator → controller at connect: who we are and how we step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    pub protocol_version: u8,
    pub role: u8,
    /// 1: lockstep (answer every [`Sync`]); 0: free-running real time.
    pub lockstep: u8,
    pub reserved: u8,
    pub controller_rate_hz: u16,
    pub reserved2: u16,
    pub session_id: u32,
}

/// Controller → simulator: the answer to [`Hello`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HelloAck {
    pub protocol_version: u8,
    /// 1 if the controller accepts the session (same protocol version, supported mode).
    pub accepted: u8,
    pub reserved: u16,
    pub board_id: u32,
}

/// Simulator → controller, after the handshake: take over from these
/// actuator positions (the trimmed state), as a board does when switched to
/// automatic flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Engage {
    /// aileron, elevator, rudder, throttle, spare 1–4 (as in [`Actuator`]).
    pub channels: [f32; 8],
}

/// Why a session ends (`Bye::reason` on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum EndReason {
    Completed = 0,
    Interrupted = 1,
    Aborted = 2,
}

impl EndReason {
    /// The wire byte.
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// Simulator → controller: the session is over (the run ended).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bye {
    /// 0 completed, 1 interrupted, 2 aborted.
    pub reason: u8,
    pub reserved: [u8; 7],
}

/// 3-axis gyro and accelerometer (thesis 7.1.2), body axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Imu {
    pub gyro_body_radps: [f32; 3],
    pub accel_body_mps2: [f32; 3],
}

/// 3-axis magnetometer, body axes, µT.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mag {
    pub field_body_ut: [f32; 3],
}

/// Static pressure sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Baro {
    pub static_pa: f32,
    pub temperature_k: f32,
}

/// Differential (pitot − static) pressure sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Airdata {
    pub differential_pa: f32,
}

/// GPS fix types.
pub const GPS_NO_FIX: u8 = 0;
pub const GPS_FIX_2D: u8 = 2;
pub const GPS_FIX_3D: u8 = 3;

/// GPS fix; the header time is when it was delivered, `t_valid_ns` its epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gps {
    pub t_valid_ns: u64,
    pub lat_e7: i32,
    pub lon_e7: i32,
    /// Height above the WGS-84 ellipsoid, mm.
    pub alt_mm: i32,
    pub vel_ned_mmps: [i32; 3],
    pub fix_type: u8,
    pub satellites: u8,
    pub hdop_centi: u16,
}

/// Simulator → controller, lockstep: run your control step for this tick and
/// answer with an [`Actuator`] whose `ack_seq` is this packet's header seq.
/// Re-sent with the same seq if the answer is lost; answer duplicates again.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sync {
    pub tick: u64,
    /// Controller step length, ns.
    pub dt_ns: u32,
    pub reserved: u32,
}

/// Controller → simulator: normalised actuator commands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Actuator {
    /// Header seq of the [`Sync`] this answers (lockstep); 0 when free-running.
    pub ack_seq: u32,
    pub reserved: u32,
    /// The board's own clock when it computed the command, ns.
    pub board_time_ns: u64,
    /// aileron, elevator, rudder (−1…1), throttle (0…1), spare 1–4.
    pub channels: [f32; 8],
}

/// Controller → simulator: what the board believes (telemetry only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FcStatus {
    pub roll_rad: f32,
    pub pitch_rad: f32,
    pub yaw_rad: f32,
    pub course_rad: f32,
    pub altitude_m: f32,
    pub climb_rate_mps: f32,
    pub airspeed_mps: f32,
    pub target_course_rad: f32,
    pub target_altitude_m: f32,
    pub target_airspeed_mps: f32,
    /// 0 manual/trim, 1 holding, 2 route, 3 avoiding.
    pub mode: u8,
    pub engaged: u8,
    pub waypoint: u16,
    pub reserved: u32,
}

pub const GUIDANCE_COURSE: u8 = 1 << 0;
pub const GUIDANCE_ALTITUDE: u8 = 1 << 1;
pub const GUIDANCE_AIRSPEED: u8 = 1 << 2;

/// Simulator (SAA pipeline) → controller: avoidance commands and SAA status.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Guidance {
    /// 0: no avoidance (resume the route), 1: fly the commands below.
    pub mode: u8,
    /// Which of the fields below are valid (`GUIDANCE_*` bits).
    pub valid: u8,
    /// 0 clear, 1 traffic detected, 2 collision alert.
    pub saa_status: u8,
    pub reserved: u8,
    pub course_rad: f32,
    pub altitude_m: f32,
    pub airspeed_mps: f32,
    pub reserved2: [u32; 2],
}

/// Both directions, 1 Hz: alive, and how the sender's receive side is doing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    pub uptime_ms: u32,
    /// Frames the sender rejected (bad CRC, bad framing, bad layout) so far.
    pub rx_bad: u16,
    pub state: u8,
    pub reserved: u8,
}

/// A decoded packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Body {
    Hello(Hello),
    HelloAck(HelloAck),
    Engage(Engage),
    Bye(Bye),
    Imu(Imu),
    Mag(Mag),
    Baro(Baro),
    Airdata(Airdata),
    Gps(Gps),
    Sync(Sync),
    Actuator(Actuator),
    FcStatus(FcStatus),
    Guidance(Guidance),
    Heartbeat(Heartbeat),
}

impl Body {
    pub fn kind(&self) -> Kind {
        match self {
            Body::Hello(_) => Kind::Hello,
            Body::HelloAck(_) => Kind::HelloAck,
            Body::Engage(_) => Kind::Engage,
            Body::Bye(_) => Kind::Bye,
            Body::Imu(_) => Kind::Imu,
            Body::Mag(_) => Kind::Mag,
            Body::Baro(_) => Kind::Baro,
            Body::Airdata(_) => Kind::Airdata,
            Body::Gps(_) => Kind::Gps,
            Body::Sync(_) => Kind::Sync,
            Body::Actuator(_) => Kind::Actuator,
            Body::FcStatus(_) => Kind::FcStatus,
            Body::Guidance(_) => Kind::Guidance,
            Body::Heartbeat(_) => Kind::Heartbeat,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Packet {
    pub seq: u32,
    pub t_ns: u64,
    pub body: Body,
}

/// Why bytes were not a packet.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("packet too short: {0} bytes")]
    Short(usize),
    #[error("unknown packet type 0x{0:02x}")]
    UnknownKind(u8),
    #[error("protocol version {got} (this side speaks {PROTOCOL_VERSION})")]
    Version { got: u8 },
    #[error("a {kind:?} packet is {expected} bytes, got {got}")]
    Length { kind: Kind, expected: usize, got: usize },
    #[error("malformed payload: {0}")]
    Payload(String),
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_fixed_int_encoding().with_little_endian()
}

fn put<T: Serialize>(value: &T, out: &mut [u8]) -> usize {
    // The buffers are sized from the fixed layout, so encoding cannot fail.
    bincode::serde::encode_into_slice(value, out, config()).expect("fixed-size packet fits its buffer")
}

fn get<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    let (value, used) =
        bincode::serde::decode_from_slice(bytes, config()).map_err(|e| DecodeError::Payload(e.to_string()))?;
    if used != bytes.len() {
        return Err(DecodeError::Payload(format!("{used} of {} payload bytes used", bytes.len())));
    }
    Ok(value)
}

impl Packet {
    pub fn new(seq: u32, t_ns: u64, body: Body) -> Self {
        Self { seq, t_ns, body }
    }

    pub fn kind(&self) -> Kind {
        self.body.kind()
    }

    /// The packet's bytes: header then payload.
    pub fn encode(&self) -> Vec<u8> {
        let kind = self.kind();
        let mut out = vec![0u8; kind.packet_len()];
        let header = Header { kind: kind as u8, version: PROTOCOL_VERSION, flags: 0, seq: self.seq, t_ns: self.t_ns };
        let n = put(&header, &mut out[..HEADER_LEN]);
        debug_assert_eq!(n, HEADER_LEN);
        let payload = &mut out[HEADER_LEN..];
        let n = match &self.body {
            Body::Hello(p) => put(p, payload),
            Body::HelloAck(p) => put(p, payload),
            Body::Engage(p) => put(p, payload),
            Body::Bye(p) => put(p, payload),
            Body::Imu(p) => put(p, payload),
            Body::Mag(p) => put(p, payload),
            Body::Baro(p) => put(p, payload),
            Body::Airdata(p) => put(p, payload),
            Body::Gps(p) => put(p, payload),
            Body::Sync(p) => put(p, payload),
            Body::Actuator(p) => put(p, payload),
            Body::FcStatus(p) => put(p, payload),
            Body::Guidance(p) => put(p, payload),
            Body::Heartbeat(p) => put(p, payload),
        };
        debug_assert_eq!(n, kind.payload_len(), "{kind:?} layout");
        out
    }

    /// Parses exactly one packet; never panics, never allocates beyond the packet.
    pub fn decode(bytes: &[u8]) -> Result<Packet, DecodeError> {
        if bytes.len() < HEADER_LEN {
            return Err(DecodeError::Short(bytes.len()));
        }
        let header: Header = get(&bytes[..HEADER_LEN])?;
        let kind = Kind::from_code(header.kind).ok_or(DecodeError::UnknownKind(header.kind))?;
        if header.version != PROTOCOL_VERSION {
            return Err(DecodeError::Version { got: header.version });
        }
        if bytes.len() != kind.packet_len() {
            return Err(DecodeError::Length { kind, expected: kind.packet_len(), got: bytes.len() });
        }
        let p = &bytes[HEADER_LEN..];
        let body = match kind {
            Kind::Hello => Body::Hello(get(p)?),
            Kind::HelloAck => Body::HelloAck(get(p)?),
            Kind::Engage => Body::Engage(get(p)?),
            Kind::Bye => Body::Bye(get(p)?),
            Kind::Imu => Body::Imu(get(p)?),
            Kind::Mag => Body::Mag(get(p)?),
            Kind::Baro => Body::Baro(get(p)?),
            Kind::Airdata => Body::Airdata(get(p)?),
            Kind::Gps => Body::Gps(get(p)?),
            Kind::Sync => Body::Sync(get(p)?),
            Kind::Actuator => Body::Actuator(get(p)?),
            Kind::FcStatus => Body::FcStatus(get(p)?),
            Kind::Guidance => Body::Guidance(get(p)?),
            Kind::Heartbeat => Body::Heartbeat(get(p)?),
        };
        Ok(Packet { seq: header.seq, t_ns: header.t_ns, body })
    }
}

/// One sample of every packet type, for the tests of the framing layers.
#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;

    pub(crate) fn sample_packets() -> Vec<Packet> {
        super::tests::samples()
            .into_iter()
            .enumerate()
            .map(|(i, b)| Packet::new(i as u32 + 1, 1_000 * i as u64, b))
            .collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    pub(crate) fn samples() -> Vec<Body> {
        vec![
            Body::Hello(Hello {
                protocol_version: 1,
                role: ROLE_SIMULATOR,
                lockstep: 1,
                reserved: 0,
                controller_rate_hz: 120,
                reserved2: 0,
                session_id: 7,
            }),
            Body::HelloAck(HelloAck { protocol_version: 1, accepted: 1, reserved: 0, board_id: 42 }),
            Body::Engage(Engage { channels: [0.0, -0.05, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0] }),
            Body::Bye(Bye { reason: 0, reserved: [0; 7] }),
            Body::Imu(Imu { gyro_body_radps: [0.1, -0.2, 0.3], accel_body_mps2: [0.5, 0.0, -9.81] }),
            Body::Mag(Mag { field_body_ut: [20.0, 1.5, 43.0] }),
            Body::Baro(Baro { static_pa: 89_875.0, temperature_k: 281.65 }),
            Body::Airdata(Airdata { differential_pa: 512.25 }),
            Body::Gps(Gps {
                t_valid_ns: 100,
                lat_e7: 474_734_000,
                lon_e7: 190_603_000,
                alt_mm: 1_000_000,
                vel_ned_mmps: [30_000, -10, 5],
                fix_type: GPS_FIX_3D,
                satellites: 11,
                hdop_centi: 90,
            }),
            Body::Sync(Sync { tick: 12345, dt_ns: 8_333_333, reserved: 0 }),
            Body::Actuator(Actuator {
                ack_seq: 9,
                reserved: 0,
                board_time_ns: 77,
                channels: [0.1, -0.2, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0],
            }),
            Body::FcStatus(FcStatus {
                roll_rad: 0.1,
                pitch_rad: 0.0,
                yaw_rad: 1.0,
                course_rad: 1.0,
                altitude_m: 1000.0,
                climb_rate_mps: 0.0,
                airspeed_mps: 28.0,
                target_course_rad: 1.0,
                target_altitude_m: 1000.0,
                target_airspeed_mps: 28.0,
                mode: 1,
                engaged: 1,
                waypoint: 3,
                reserved: 0,
            }),
            Body::Guidance(Guidance {
                mode: 1,
                valid: GUIDANCE_COURSE | GUIDANCE_ALTITUDE,
                saa_status: 2,
                reserved: 0,
                course_rad: 0.5,
                altitude_m: 1100.0,
                airspeed_mps: 0.0,
                reserved2: [0; 2],
            }),
            Body::Heartbeat(Heartbeat { uptime_ms: 1000, rx_bad: 3, state: 1, reserved: 0 }),
        ]
    }

    #[test]
    fn every_type_round_trips_at_its_documented_length() {
        for body in samples() {
            let p = Packet::new(5, 123_456_789, body);
            let bytes = p.encode();
            assert_eq!(bytes.len(), body.kind().packet_len(), "{:?}", body.kind());
            assert!(bytes.len() <= MAX_PACKET_LEN);
            assert_eq!(Packet::decode(&bytes).unwrap(), p);
        }
    }

    #[test]
    fn lengths_match_the_protocol_document() {
        // docs/hil-protocol.md, column "total length".
        let documented = [
            (Kind::Hello, 28),
            (Kind::HelloAck, 24),
            (Kind::Engage, 48),
            (Kind::Bye, 24),
            (Kind::Imu, 40),
            (Kind::Mag, 28),
            (Kind::Baro, 24),
            (Kind::Airdata, 20),
            (Kind::Gps, 52),
            (Kind::Sync, 32),
            (Kind::Actuator, 64),
            (Kind::FcStatus, 64),
            (Kind::Guidance, 40),
            (Kind::Heartbeat, 24),
        ];
        assert_eq!(documented.len(), Kind::ALL.len());
        for (kind, len) in documented {
            assert_eq!(kind.packet_len(), len, "{kind:?}");
        }
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/hil-protocol.md")).unwrap();
        for (kind, len) in documented {
            let row = format!("| 0x{:02x} | {kind:?} |", kind as u8);
            let line = doc.lines().find(|l| l.starts_with(&row)).unwrap_or_else(|| panic!("{row} not in the document"));
            assert!(line.contains(&format!("| {len} |")), "{line}");
        }
    }

    #[test]
    fn the_header_layout_is_the_documented_one() {
        let bytes = Packet::new(0x0403_0201, 0x0c0b_0a09_0807_0605, samples()[4]).encode();
        assert_eq!(&bytes[..16], &[0x10, 1, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]);
        // Imu payload: gyro x as f32 LE at offset 16.
        assert_eq!(&bytes[16..20], &0.1f32.to_le_bytes());
        assert_eq!(&bytes[36..40], &(-9.81f32).to_le_bytes());
    }

    #[test]
    fn gps_and_actuator_offsets_match_the_document() {
        let Body::Gps(g) = samples()[8] else { unreachable!() };
        let b = Packet::new(1, 2, Body::Gps(g)).encode();
        assert_eq!(&b[16..24], &100u64.to_le_bytes());
        assert_eq!(&b[24..28], &474_734_000i32.to_le_bytes());
        assert_eq!(&b[32..36], &1_000_000i32.to_le_bytes());
        assert_eq!(b[48], GPS_FIX_3D);
        assert_eq!(b[49], 11);
        assert_eq!(&b[50..52], &90u16.to_le_bytes());
        let Body::Actuator(a) = samples()[10] else { unreachable!() };
        let b = Packet::new(1, 2, Body::Actuator(a)).encode();
        assert_eq!(&b[16..20], &9u32.to_le_bytes());
        assert_eq!(&b[24..32], &77u64.to_le_bytes());
        assert_eq!(&b[44..48], &0.6f32.to_le_bytes());
    }

    #[test]
    fn a_version_mismatch_is_a_clear_error() {
        let mut bytes = Packet::new(1, 2, samples()[0]).encode();
        bytes[1] = 2;
        assert_eq!(Packet::decode(&bytes), Err(DecodeError::Version { got: 2 }));
        assert!(DecodeError::Version { got: 2 }.to_string().contains("speaks 1"));
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = Packet::decode(&bytes);
        }

        #[test]
        fn mutated_packets_never_panic(which in 0usize..14, pos in 0usize..64, value in any::<u8>(), cut in 0usize..70) {
            let mut bytes = Packet::new(3, 4, samples()[which]).encode();
            let pos = pos % bytes.len();
            bytes[pos] = value;
            bytes.truncate(cut.max(1).min(bytes.len()));
            let _ = Packet::decode(&bytes);
        }
    }
}
