//! MAVLink HIL over a 921600-baud line: the HIL_SENSOR rate sustained in
//! lockstep (each HIL_SENSOR answered by a HIL_ACTUATOR_CONTROLS before the
//! next), with and without HIL_GPS (5 Hz) and HIL_STATE_QUATERNION, against
//! PX4's norm of 250 Hz. The line is a pty paced to 921600 baud 8N1 in both
//! directions (a pty has no line rate of its own); the board is an echo.

#![allow(clippy::disallowed_methods)] // a benchmark measures wall time

use hil_bridge::mav::MavLink;
use mavlink::dialects::common::{
    HIL_ACTUATOR_CONTROLS_DATA, HIL_GPS_DATA, HIL_SENSOR_DATA, HIL_STATE_QUATERNION_DATA, HilActuatorControlsFlags,
    HilSensorUpdatedFlags, MavMessage, MavModeFlag,
};
use mavlink::{MavHeader, Message};
use std::time::{Duration, Instant};

const BAUD: u32 = 921_600;

fn frame_len(m: &MavMessage) -> usize {
    hil_bridge::mav::frame::encode(MavHeader::default(), m).len()
}

fn sensor(i: u64) -> MavMessage {
    MavMessage::HIL_SENSOR(HIL_SENSOR_DATA {
        time_usec: i * 4000,
        xacc: 0.1,
        yacc: 0.02,
        zacc: -9.8,
        xgyro: 0.001,
        ygyro: -0.002,
        zgyro: 0.003,
        xmag: 0.2,
        ymag: 0.02,
        zmag: 0.43,
        abs_pressure: 898.7,
        diff_pressure: 5.2,
        pressure_alt: 1000.0,
        temperature: 8.5,
        fields_updated: HilSensorUpdatedFlags::all(),
    })
}

fn gps() -> MavMessage {
    MavMessage::HIL_GPS(HIL_GPS_DATA {
        time_usec: 1,
        lat: 474_734_000,
        lon: 190_603_000,
        alt: 1_000_000,
        eph: 90,
        epv: 135,
        vel: 3000,
        vn: 3000,
        ve: 5,
        vd: -2,
        cog: 10,
        fix_type: 3,
        satellites_visible: 11,
    })
}

fn state() -> MavMessage {
    MavMessage::HIL_STATE_QUATERNION(HIL_STATE_QUATERNION_DATA {
        time_usec: 1,
        attitude_quaternion: [1.0, 0.001, 0.002, 0.0],
        rollspeed: 0.001,
        pitchspeed: 0.002,
        yawspeed: 0.003,
        lat: 474_734_000,
        lon: 190_603_000,
        alt: 1_000_000,
        vx: 3000,
        vy: 5,
        vz: -2,
        ind_airspeed: 2850,
        true_airspeed: 3000,
        xacc: 10,
        yacc: 2,
        zacc: -1000,
    })
}

fn actuators(t: u64) -> MavMessage {
    MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec: t,
        flags: HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
        controls: [0.1, -0.05, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
    })
}

/// `gps_every` / `state_every`: one extra message per that many HIL_SENSORs (0: none).
async fn measure(gps_every: u64, state_every: u64, seconds: f64) -> f64 {
    let (master, slave) = tokio_serial::SerialStream::pair().unwrap();
    let mut sim = MavLink::stream("sim".into(), slave, Some(BAUD));
    let mut board = MavLink::stream("board".into(), master, Some(BAUD));
    let echo = tokio::spawn(async move {
        while let Some(r) = board.recv().await {
            if let MavMessage::HIL_SENSOR(s) = r.message
                && !board.send(&actuators(s.time_usec)).await
            {
                return;
            }
        }
    });
    let start = Instant::now();
    let mut n = 0u64;
    while start.elapsed().as_secs_f64() < seconds {
        if gps_every > 0 && n.is_multiple_of(gps_every) {
            sim.send(&gps()).await;
        }
        if state_every > 0 && n.is_multiple_of(state_every) {
            sim.send(&state()).await;
        }
        sim.send(&sensor(n)).await;
        loop {
            match tokio::time::timeout(Duration::from_secs(2), sim.recv()).await {
                Ok(Some(r)) if r.message.message_id() == 93 => break,
                Ok(Some(_)) => continue,
                _ => panic!("no HIL_ACTUATOR_CONTROLS"),
            }
        }
        n += 1;
    }
    echo.abort();
    n as f64 / start.elapsed().as_secs_f64()
}

fn main() {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let byte_us = 10.0 / f64::from(BAUD) * 1e6;
    let (s, g, q, a) = (frame_len(&sensor(1)), frame_len(&gps()), frame_len(&state()), frame_len(&actuators(1)));
    println!("== MAVLink HIL on a {BAUD}-baud line (8N1: {byte_us:.2} µs/byte), lockstep");
    println!("  frame sizes: HIL_SENSOR {s} B, HIL_GPS {g} B, HIL_STATE_QUATERNION {q} B, HIL_ACTUATOR_CONTROLS {a} B");
    println!("  {:<46} {:>10} {:>12} {:>8}", "stream", "HIL_SENSOR/s", "line bound", "vs 250 Hz");
    let cases = [
        ("HIL_SENSOR only", 0, 0),
        ("+ HIL_GPS at 5 Hz (1 per 50 sensors)", 50, 0),
        ("+ HIL_GPS 5 Hz + HIL_STATE_QUATERNION 50 Hz", 50, 5),
        ("+ HIL_GPS 5 Hz + HIL_STATE_QUATERNION per sensor", 50, 1),
    ];
    for (name, gps_every, state_every) in cases {
        let rate = rt.block_on(measure(gps_every, state_every, 2.0));
        // Lockstep: the sensor (plus its share of extras) and the answer cross the line in turn.
        let up = s as f64
            + if gps_every > 0 { g as f64 / gps_every as f64 } else { 0.0 }
            + if state_every > 0 { q as f64 / state_every as f64 } else { 0.0 };
        let bound = 1e6 / ((up + a as f64) * byte_us);
        println!("  {name:<46} {rate:>10.0} {bound:>10.0}/s {:>7.2}x", rate / 250.0);
    }
}
