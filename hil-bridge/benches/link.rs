//! HIL link benchmarks: sensor→actuator round trip (median, p99) and maximum
//! sustained packet rate per transport, and the CAN bus load of the default
//! packet stream on 1 Mbit/s classic CAN (from the identifier plan, frame
//! sizes and worst-case bit stuffing) and of the DroneCAN stream (the frames
//! our encoders and transfer layer produce). `scripts/bench-hil` runs it.
//!
//! The board side is a minimal echo (Sync in, Actuator out) in the same
//! process, so the figures are the link's own cost, not the autopilot's.

#![allow(clippy::disallowed_methods)] // a benchmark measures wall time

use hil_bridge::framing::can::{CanMode, Fragmenter, NODE_SIMULATOR, classic_frame_bits};
use hil_bridge::link::Link;
use hil_bridge::protocol::{Actuator, Body, Imu, Kind, Packet, Sync};
use std::time::{Duration, Instant};

const IMU: Body = Body::Imu(Imu { gyro_body_radps: [0.01, -0.02, 0.03], accel_body_mps2: [0.1, 0.0, -9.8] });

async fn echo(mut board: Link) {
    while let Some(p) = board.recv().await {
        if let Body::Sync(_) = p.body {
            let a = Actuator { ack_seq: p.seq, reserved: 0, board_time_ns: p.t_ns, channels: [0.0; 8] };
            if board.send(p.t_ns, Body::Actuator(a)).await.is_none() {
                return;
            }
        }
    }
}

struct Figures {
    median_us: f64,
    p99_us: f64,
    rate_pps: f64,
}

async fn measure(mut sim: Link, board: Link, mut board_rx: Link, mut sim_tx: Link) -> Figures {
    // Round trips: Imu + Sync out, Actuator back.
    let echo_task = tokio::spawn(echo(board));
    let mut rtts = Vec::new();
    for i in 0..3000u64 {
        let start = Instant::now();
        sim.send(i, IMU).await;
        let sync = sim.send(i, Body::Sync(Sync { tick: i, dt_ns: 8_333_333, reserved: 0 })).await.unwrap();
        loop {
            match tokio::time::timeout(Duration::from_secs(2), sim.recv()).await {
                Ok(Some(Packet { body: Body::Actuator(a), .. })) if a.ack_seq == sync.seq => break,
                Ok(Some(_)) => continue,
                _ => panic!("no answer"),
            }
        }
        if i >= 200 {
            rtts.push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    echo_task.abort();
    rtts.sort_by(f64::total_cmp);
    let q = |x: f64| rtts[((rtts.len() - 1) as f64 * x) as usize];

    // Sustained rate: Imu packets one way for 1 s, counted at the far end.
    let window = Duration::from_secs(1);
    let counter = tokio::spawn(async move {
        let mut n = 0u64;
        let mut first: Option<Instant> = None;
        while let Ok(Some(_)) = tokio::time::timeout(Duration::from_millis(300), board_rx.recv()).await {
            first.get_or_insert_with(Instant::now);
            n += 1;
        }
        (n, first.map(|f| f.elapsed().saturating_sub(Duration::from_millis(300))))
    });
    let start = Instant::now();
    let mut i = 0u64;
    while start.elapsed() < window {
        for _ in 0..64 {
            sim_tx.send(i, IMU).await;
            i += 1;
        }
        tokio::task::yield_now().await;
    }
    let (received, span) = counter.await.unwrap();
    let span = span.unwrap_or(window).max(Duration::from_millis(1));
    Figures { median_us: q(0.5), p99_us: q(0.99), rate_pps: received as f64 / span.as_secs_f64() }
}

async fn pty_pair(slcan: bool) -> (Link, Link) {
    let (master, slave) = tokio_serial::SerialStream::pair().unwrap();
    if slcan {
        (
            Link::slcan("pty-slcan".into(), slave, NODE_SIMULATOR, false, None),
            Link::slcan("board".into(), master, 10, true, None),
        )
    } else {
        (Link::stream("pty".into(), slave, None), Link::stream("board".into(), master, None))
    }
}

async fn udp_pair() -> (Link, Link) {
    let (board, addr) = Link::udp_listen("127.0.0.1:0".parse().unwrap()).await.unwrap();
    let sim = Link::udp_connect(addr, None).await.unwrap();
    (sim, board)
}

async fn pair(transport: &str) -> (Link, Link) {
    match transport {
        "in-process" => Link::in_process_pair(None),
        "udp" => udp_pair().await,
        "pty (COBS)" => pty_pair(false).await,
        _ => pty_pair(true).await,
    }
}

fn bus_load() {
    let bits = |kind: Kind| {
        let body = match kind {
            Kind::Imu => IMU,
            _ => unreachable!(),
        };
        let mut f = Fragmenter::new(CanMode::Classic, NODE_SIMULATOR);
        f.fragment(&Packet::new(1, 1, body).encode())
            .iter()
            .map(|fr| classic_frame_bits(usize::from(fr.len)))
            .sum::<usize>()
    };
    let per_packet = |len: usize| {
        // Frames of a transfer of `len` packet bytes (+2 CRC bytes if multi-frame).
        let stream = if len <= 7 { len } else { len + 2 };
        let frames = stream.div_ceil(7);
        (0..frames).map(|i| classic_frame_bits(if i + 1 == frames { stream - 7 * i + 1 } else { 8 })).sum::<usize>()
    };
    assert_eq!(bits(Kind::Imu), per_packet(Kind::Imu.packet_len()));
    let stream = [
        ("Imu", 250.0, Kind::Imu),
        ("Mag", 40.0, Kind::Mag),
        ("Baro", 40.0, Kind::Baro),
        ("Airdata", 40.0, Kind::Airdata),
        ("Gps", 5.0, Kind::Gps),
    ];
    let sensors: f64 = stream.iter().map(|(_, hz, k)| hz * per_packet(k.packet_len()) as f64).sum();
    let imu_gps = 250.0 * per_packet(Kind::Imu.packet_len()) as f64 + 5.0 * per_packet(Kind::Gps.packet_len()) as f64;
    let control = 120.0
        * (per_packet(Kind::Sync.packet_len())
            + per_packet(Kind::Actuator.packet_len())
            + per_packet(Kind::FcStatus.packet_len())) as f64;
    println!("== CAN bus load, 1 Mbit/s classic CAN, worst-case bit stuffing");
    println!("  IMU 250 Hz + GPS 5 Hz:                          {:5.1} %  (target < 50 %)", imu_gps / 1e4);
    println!("  all sensors (IMU 250, mag/baro/airdata 40, GPS 5): {:5.1} %", sensors / 1e4);
    println!("  + lockstep control at 120 Hz (Sync, Actuator, FcStatus): {:5.1} %", (sensors + control) / 1e4);
}

/// DroneCAN on 1 Mbit/s classic CAN: the frames each of our transfers takes
/// (payload + tail bytes, + transfer CRC when multi-frame), at our rates.
fn dronecan_bus_load() {
    use hil_bridge::dronecan::transfer::Transmitter;
    use hil_bridge::dronecan::types::*;
    let mut tx = Transmitter::default();
    let mut bits = |dt: DataType, payload: Vec<u8>| {
        tx.frames(&dt, 16, 20, &payload).iter().map(|f| classic_frame_bits(usize::from(f.len))).sum::<usize>() as f64
    };
    let imu = bits(
        RAW_IMU,
        RawImu {
            timestamp_usec: 1,
            integration_interval_s: 0.008,
            rate_gyro_latest_radps: [0.0; 3],
            rate_gyro_integral_rad: [0.0; 3],
            accelerometer_latest_mps2: [0.0; 3],
            accelerometer_integral_mps: [0.0; 3],
        }
        .encode(),
    );
    let mag =
        bits(MAGNETIC_FIELD_STRENGTH2, MagneticFieldStrength2 { sensor_id: 0, magnetic_field_ga: [0.0; 3] }.encode());
    let baro =
        bits(STATIC_PRESSURE, StaticPressure { static_pressure_pa: 0.0, static_pressure_variance: 0.0 }.encode())
            + bits(
                STATIC_TEMPERATURE,
                StaticTemperature { static_temperature_k: 0.0, static_temperature_variance: 0.0 }.encode(),
            );
    let air = bits(
        RAW_AIR_DATA,
        RawAirData {
            flags: 0,
            static_pressure_pa: 0.0,
            differential_pressure_pa: 0.0,
            static_pressure_sensor_temperature_k: 0.0,
            differential_pressure_sensor_temperature_k: 0.0,
            static_air_temperature_k: 0.0,
            pitot_temperature_k: 0.0,
        }
        .encode(),
    );
    let gps = bits(
        FIX2,
        Fix2 {
            timestamp_usec: 1,
            gnss_timestamp_usec: 1,
            gnss_time_standard: 0,
            num_leap_seconds: 0,
            longitude_deg_1e8: 0,
            latitude_deg_1e8: 0,
            height_ellipsoid_mm: 0,
            height_msl_mm: 0,
            ned_velocity_mps: [0.0; 3],
            sats_used: 0,
            status: 3,
            mode: 0,
            sub_mode: 0,
            pdop: 0.0,
        }
        .encode(),
    );
    let status = 4.0
        * bits(
            NODE_STATUS,
            NodeStatus { uptime_sec: 0, health: 0, mode: 0, sub_mode: 0, vendor_specific_status_code: 0 }.encode(),
        );
    let cmd = ActuatorCommand { actuator_id: 0, command_type: 0, command_value: 0.0 };
    let commands =
        bits(ARRAY_COMMAND, encode_array_command(&[cmd; 3])) + bits(RAW_COMMAND, encode_raw_command(&[0; 4]));
    let others = 40.0 * (mag + baro + air) + 5.0 * gps + status;
    println!("== DroneCAN bus load, 1 Mbit/s classic CAN, worst-case bit stuffing");
    for imu_hz in [120.0, 250.0] {
        println!(
            "  RawIMU {imu_hz:3.0} Hz + mag/pressure+temperature/airdata 40 Hz + Fix2 5 Hz + 4 NodeStatus: {:5.1} %; + ArrayCommand(3) and RawCommand(4) per RawIMU: {:5.1} %",
            (imu_hz * imu + others) / 1e4,
            (imu_hz * (imu + commands) + others) / 1e4
        );
    }
}

fn main() {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    println!("== round trip (Imu + Sync out, Actuator back; board = echo in this process) and sustained one-way rate");
    println!("  {:<14} {:>10} {:>10} {:>14}", "transport", "median µs", "p99 µs", "packets/s");
    for transport in ["in-process", "udp", "pty (COBS)", "pty (SLCAN)"] {
        let f = rt.block_on(async {
            let (sim, board) = pair(transport).await;
            let (sim_tx, board_rx) = pair(transport).await;
            measure(sim, board, board_rx, sim_tx).await
        });
        println!("  {transport:<14} {:>10.1} {:>10.1} {:>14.0}", f.median_us, f.p99_us, f.rate_pps);
    }
    println!("  targets: in-process and UDP p99 < 200 µs; serial/pty p99 < 1000 µs");
    bus_load();
    dronecan_bus_load();
}
