#!/usr/bin/env python3
"""A flight controller written with pymavlink, for saa-sim's MAVLink HIL adapter.

It answers every HIL_SENSOR with a HIL_ACTUATOR_CONTROLS (lockstep flag set),
flying wings level, holding the first pressure altitude and airspeed it sees,
from the HIL sensors alone, in PX4's fixed-wing output order (0 roll, 1 pitch
(+ nose up), 2 yaw, 3 throttle). It checks every field it decodes.

usage: mavlink_fc.py udp | pty | tcp HOST:PORT [--heartbeat-only]
(--heartbeat-only: a board that sends HEARTBEATs and never answers)
First line out: "udp ADDR" or "pty PATH" (where saa-sim should connect) or
"tcp ADDR" (connected to saa-sim's PX4-SITL-style TCP server); last line: a
JSON report.
"""
import json
import math
import os
import sys
import time
import tty

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

G = 9.80665


class FdFile(mavutil.mavfile):
    """pymavlink over a raw file descriptor (the pty master)."""

    def __init__(self, fd, address):
        super().__init__(fd, address, source_system=1, source_component=1)

    def recv(self, n=None):
        try:
            return os.read(self.fd, n or 4096)
        except BlockingIOError:
            return b""

    def write(self, buf):
        os.write(self.fd, buf)

    def close(self):
        os.close(self.fd)


def isa_pressure_alt(hpa):
    return 288.15 / 0.0065 * (1.0 - (hpa / 1013.25) ** (1.0 / 5.255877))


def main(kind):
    if kind == "tcp":
        addr = sys.argv[2]
        deadline = time.time() + 20
        while True:
            try:
                conn = mavutil.mavlink_connection(f"tcp:{addr}", source_system=1, source_component=1, dialect="common", retries=0)
                break
            except Exception:
                if time.time() > deadline:
                    raise
                time.sleep(0.2)
        print(f"tcp {addr}", flush=True)
    elif kind == "udp":
        conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=1, source_component=1, dialect="common")
        print(f"udp 127.0.0.1:{conn.port.getsockname()[1]}", flush=True)
    else:
        master, slave = os.openpty()
        tty.setraw(master)
        tty.setraw(slave)
        os.set_blocking(master, False)
        print(f"pty {os.ttyname(slave)}", flush=True)
        conn = FdFile(master, os.ttyname(slave))

    report = {"hil_sensor": 0, "hil_gps": 0, "hil_state": 0, "heartbeats": 0, "answered": 0,
              "bad": [], "accel_z_level": [], "pressure_alt_error_m": 0.0, "max_time_step_us": 0}
    alt_ref = ias_ref = None
    thr_int = 0.0
    last_t = None
    last_rx = time.time()
    started = False
    last_hb = 0.0

    def bad(what):
        if len(report["bad"]) < 20:
            report["bad"].append(what)

    while True:
        if time.time() - last_hb > 1.0:
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_FIXED_WING, mavutil.mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0)
            last_hb = time.time()
        msg = conn.recv_match(blocking=True, timeout=0.2)
        if msg is None:
            if started and time.time() - last_rx > 2.0:
                break
            if time.time() - last_rx > 30.0:
                bad("nothing received for 30 s")
                break
            continue
        last_rx = time.time()
        started = True
        t = msg.get_type()
        if t == "HEARTBEAT":
            report["heartbeats"] += 1
        elif t == "HIL_GPS":
            report["hil_gps"] += 1
            if msg.fix_type != 3 or msg.satellites_visible < 4:
                bad(f"gps fix {msg.fix_type} sats {msg.satellites_visible}")
            if abs(msg.lat * 1e-7 - 47.47) > 0.2 or abs(msg.lon * 1e-7 - 19.06) > 0.2:
                bad(f"gps position {msg.lat} {msg.lon}")
            if abs(math.hypot(msg.vn, msg.ve) / 100.0 - msg.vel / 100.0) > 0.02:
                bad("gps vel inconsistent with vn/ve")
        elif t == "HIL_STATE_QUATERNION":
            report["hil_state"] += 1
            q = msg.attitude_quaternion
            if abs(math.sqrt(sum(x * x for x in q)) - 1.0) > 1e-3:
                bad(f"quaternion norm {q}")
        elif t == "HIL_SENSOR":
            report["hil_sensor"] += 1
            if last_t is not None:
                report["max_time_step_us"] = max(report["max_time_step_us"], msg.time_usec - last_t)
                if msg.time_usec <= last_t:
                    bad("time_usec not increasing")
            last_t = msg.time_usec
            if msg.fields_updated & 0x3F != 0x3F:
                bad(f"fields_updated 0x{msg.fields_updated:x} lacks accel/gyro")
            fx, fy, fz = msg.xacc, msg.yacc, msg.zacc
            roll = math.atan2(-fy, -fz)
            pitch = math.asin(max(-1.0, min(1.0, fx / G)))
            if abs(roll) < math.radians(5) and abs(pitch) < math.radians(5):
                report["accel_z_level"].append(fz)
            if msg.abs_pressure > 0:
                err = abs(isa_pressure_alt(msg.abs_pressure) - msg.pressure_alt)
                report["pressure_alt_error_m"] = max(report["pressure_alt_error_m"], err)
                if not (-40 < msg.temperature < 50):
                    bad(f"temperature {msg.temperature}")
            mag = math.sqrt(msg.xmag ** 2 + msg.ymag ** 2 + msg.zmag ** 2)
            if mag > 0 and not (0.2 < mag < 0.7):
                bad(f"mag field {mag} gauss")
            ias = math.sqrt(max(0.0, 2 * msg.diff_pressure * 100.0 / 1.225))
            if alt_ref is None and msg.abs_pressure > 0 and ias > 5:
                alt_ref, ias_ref = msg.pressure_alt, ias
            # Wings level, pitch for altitude, throttle for airspeed (PX4 sign conventions).
            p, q = msg.xgyro, msg.ygyro
            roll_ctl = max(-1, min(1, -1.5 * roll - 0.2 * p))
            theta_cmd = 0.0 if alt_ref is None else max(-0.2, min(0.2, 0.02 * (alt_ref - msg.pressure_alt)))
            pitch_ctl = max(-1, min(1, 2.0 * (theta_cmd - pitch) - 0.3 * q))
            if ias_ref is not None:
                thr_int = max(-0.5, min(0.5, thr_int + 0.002 * (ias_ref - ias)))
                throttle = max(0, min(1, 0.6 + 0.05 * (ias_ref - ias) + thr_int))
            else:
                throttle = 0.6
            controls = [roll_ctl, pitch_ctl, 0.0, throttle] + [0.0] * 12
            if "--heartbeat-only" in sys.argv:
                continue
            conn.mav.hil_actuator_controls_send(msg.time_usec, controls, mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 1)
            report["answered"] += 1
    report["receive_errors"] = conn.mav.total_receive_errors
    z = report.pop("accel_z_level")
    report["accel_z_level_mean"] = sum(z) / len(z) if z else None
    report["accel_z_level_samples"] = len(z)
    print(json.dumps(report), flush=True)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "udp")
