//! Golden packets shared with the C board library (`boards/c`): one sample
//! of every packet type, its field values in wire order, its bytes, its
//! serial frame, its classic-CAN and CAN FD frames and its SLCAN lines, all
//! from this crate's encoders. The C tests encode the same values and must
//! produce the same bytes. The file is checked here so it cannot go stale:
//! `SAA_UPDATE_GOLDEN=1 cargo test -p hil-bridge --test golden_c` rewrites it.

use hil_bridge::framing::can::{CanMode, Fragmenter, NODE_FLIGHT_CONTROLLER, NODE_SIMULATOR};
use hil_bridge::framing::serial::encode_frame;
use hil_bridge::protocol::*;
use std::fmt::Write;

fn samples() -> Vec<(Packet, Vec<String>)> {
    let f = |v: &[f32]| v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>();
    let n = |v: &[i64]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let cat = |a: Vec<String>, b: Vec<String>| a.into_iter().chain(b).collect::<Vec<_>>();
    let ch = [0.01f32, -0.25, 0.5, 0.75, -1.0, 1.0, 0.0, 3.4028235e38];
    vec![
        (
            Packet::new(
                1,
                0,
                Body::Hello(Hello {
                    protocol_version: 1,
                    role: 0,
                    lockstep: 1,
                    reserved: 0,
                    controller_rate_hz: 50,
                    reserved2: 0,
                    session_id: 0xDEAD_BEEF,
                }),
            ),
            n(&[1, 0, 1, 0, 50, 0, 0xDEAD_BEEF]),
        ),
        (
            Packet::new(
                2,
                5,
                Body::HelloAck(HelloAck { protocol_version: 1, accepted: 1, reserved: 0, board_id: 4242 }),
            ),
            n(&[1, 1, 0, 4242]),
        ),
        (Packet::new(3, 10, Body::Engage(Engage { channels: ch })), f(&ch)),
        (Packet::new(4, 60_000_000_000, Body::Bye(Bye { reason: 2, reserved: [0; 7] })), n(&[2, 0, 0, 0, 0, 0, 0, 0])),
        (
            Packet::new(
                5,
                8_333_333,
                Body::Imu(Imu { gyro_body_radps: [0.001, -0.002, 0.5], accel_body_mps2: [0.1, -0.0, -9.80665] }),
            ),
            f(&[0.001, -0.002, 0.5, 0.1, -0.0, -9.80665]),
        ),
        (Packet::new(6, 25_000_000, Body::Mag(Mag { field_body_ut: [20.5, -3.25, 43.0] })), f(&[20.5, -3.25, 43.0])),
        (
            Packet::new(7, 25_000_000, Body::Baro(Baro { static_pa: 89876.5, temperature_k: 281.65 })),
            f(&[89876.5, 281.65]),
        ),
        (Packet::new(8, 25_000_000, Body::Airdata(Airdata { differential_pa: 612.25 })), f(&[612.25])),
        (
            Packet::new(
                9,
                200_000_000,
                Body::Gps(Gps {
                    t_valid_ns: 150_000_000,
                    lat_e7: 473_977_418,
                    lon_e7: -85_455_938,
                    alt_mm: 1_048_123,
                    vel_ned_mmps: [29_950, -1_203, 15],
                    fix_type: 3,
                    satellites: 12,
                    hdop_centi: 85,
                }),
            ),
            n(&[150_000_000, 473_977_418, -85_455_938, 1_048_123, 29_950, -1_203, 15, 3, 12, 85]),
        ),
        (
            Packet::new(0xFFFF_FFFF, 20_000_000, Body::Sync(Sync { tick: 2400, dt_ns: 20_000_000, reserved: 0 })),
            n(&[2400, 20_000_000, 0]),
        ),
        (
            Packet::new(
                11,
                20_000_000,
                Body::Actuator(Actuator {
                    ack_seq: 0xFFFF_FFFF,
                    reserved: 0,
                    board_time_ns: 123_456_789_012,
                    channels: ch,
                }),
            ),
            cat(n(&[0xFFFF_FFFF, 0, 123_456_789_012]), f(&ch)),
        ),
        (
            Packet::new(
                12,
                20_000_000,
                Body::FcStatus(FcStatus {
                    roll_rad: 0.1,
                    pitch_rad: -0.05,
                    yaw_rad: 3.1,
                    course_rad: 3.0,
                    altitude_m: 1000.5,
                    climb_rate_mps: -0.25,
                    airspeed_mps: 30.0,
                    target_course_rad: 0.7,
                    target_altitude_m: 1150.0,
                    target_airspeed_mps: 30.0,
                    mode: 3,
                    engaged: 1,
                    waypoint: 2,
                    reserved: 0,
                }),
            ),
            cat(f(&[0.1, -0.05, 3.1, 3.0, 1000.5, -0.25, 30.0, 0.7, 1150.0, 30.0]), n(&[3, 1, 2, 0])),
        ),
        (
            Packet::new(
                13,
                24_200_000_000,
                Body::Guidance(Guidance {
                    mode: 1,
                    valid: GUIDANCE_COURSE | GUIDANCE_ALTITUDE,
                    saa_status: 2,
                    reserved: 0,
                    course_rad: 0.696,
                    altitude_m: 1149.8,
                    airspeed_mps: 0.0,
                    reserved2: [0; 2],
                }),
            ),
            cat(cat(n(&[1, 3, 2, 0]), f(&[0.696, 1149.8, 0.0])), n(&[0, 0])),
        ),
        (
            Packet::new(
                14,
                1_000_000_000,
                Body::Heartbeat(Heartbeat { uptime_ms: 1000, rx_bad: 3, state: 2, reserved: 0 }),
            ),
            n(&[1000, 3, 2, 0]),
        ),
    ]
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn golden() -> String {
    let mut s = String::from(
        "# Golden packets: written by hil-bridge/tests/golden_c.rs from the Rust encoders, read by tests/test_board.c.\n\
         # Per packet: `packet NAME SEQ T_NS`, `fields` (wire order), `bytes`, `serial` (frame with its 0x00),\n\
         # `can`/`canfd` (ID:DATA per frame, transfer id 0, sender node 1 or 10), `slcan` (lines, CR as \\r).\n",
    );
    for (p, fields) in samples() {
        let bytes = p.encode();
        let kind = p.kind();
        let node = match kind {
            Kind::HelloAck | Kind::Actuator | Kind::FcStatus => NODE_FLIGHT_CONTROLLER,
            _ => NODE_SIMULATOR,
        };
        let frames = |mode| {
            Fragmenter::new(mode, node)
                .fragment(&bytes)
                .iter()
                .map(|f| format!("{:08x}:{}", f.id, hex(f.bytes())))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let slcan: String = Fragmenter::new(CanMode::Classic, node)
            .fragment(&bytes)
            .iter()
            .map(|f| hil_bridge::slcan::encode(f).replace('\r', "\\r"))
            .collect();
        let _ = writeln!(s, "packet {kind:?} {} {}", p.seq, p.t_ns);
        let _ = writeln!(s, "fields {}", fields.join(" "));
        let _ = writeln!(s, "bytes {}", hex(&bytes));
        let _ = writeln!(s, "serial {}", hex(&encode_frame(&bytes)));
        let _ = writeln!(s, "can {}", frames(CanMode::Classic));
        let _ = writeln!(s, "canfd {}", frames(CanMode::Fd));
        let _ = writeln!(s, "slcan {slcan}");
    }
    s
}

#[test]
fn the_c_library_golden_packets_are_this_crates_encoding() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../boards/c/tests/golden.txt");
    let now = golden();
    assert_eq!(samples().len(), Kind::ALL.len(), "a sample of every packet type");
    for (p, _) in samples() {
        assert_eq!(Packet::decode(&p.encode()).unwrap(), p, "{:?} round trip", p.kind());
    }
    if std::env::var_os("SAA_UPDATE_GOLDEN").is_some() {
        std::fs::write(&path, &now).unwrap();
    }
    let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        on_disk == now,
        "{} is stale: SAA_UPDATE_GOLDEN=1 cargo test -p hil-bridge --test golden_c",
        path.display()
    );
}
