#!/usr/bin/env python3
"""A DroneCAN autopilot written with pydronecan, on SLCAN over a pty, for
saa-sim's DroneCAN adapter.

It subscribes to the simulated sensor nodes (RawIMU, MagneticFieldStrength2,
StaticPressure, StaticTemperature, RawAirData, Fix2, NodeStatus), checks the
values, and answers every RawIMU with an actuator.ArrayCommand (aileron 0,
elevator 1, rudder 2: wings level, pitch hold) and an esc.RawCommand
(throttle), plus an aileron pulse from 5.0 to 5.5 s. At 3 s it puts three
malformed ArrayCommand transfers on the bus (wrong CRC, wrong toggle, no start
of transfer) that must be counted and dropped, and a LogMessage (a type the
simulator has no use for) that must be ignored.

usage: dronecan_peer.py COMMANDS_JSON [IFACE]
Without IFACE it makes an SLCAN pty pair; first line out: "pty PATH" (for
saa-sim --fc slcan:PATH,dronecan). With IFACE (e.g. vcan0) it joins that
SocketCAN bus instead (saa-sim --fc can:IFACE,dronecan). Last line:
a JSON report. The commands sent and the sensor values received are
written to COMMANDS_JSON, for the test to compare with saa-sim's telemetry.
"""
import json
import math
import os
import select
import sys
import threading
import time
import tty

import dronecan

G = 9.80665


def bridge(a, b):
    """Copies bytes between two pty masters, like a null-modem cable."""
    while True:
        r, _, _ = select.select([a, b], [], [], 0.5)
        for src in r:
            try:
                data = os.read(src, 4096)
            except OSError:
                return
            os.write(b if src == a else a, data)


def main(commands_path, iface=None):
    if iface:
        # pydronecan's own SocketCAN driver: its python-can one calls
        # flush_tx_buffer, which python-can's socketcan bus does not have.
        node = dronecan.node.Node(dronecan.driver.socketcan.SocketCAN(iface), node_id=10)
        print(f"iface {iface}", flush=True)
    else:
        ma, sa = os.openpty()
        mb, sb = os.openpty()
        for fd in (ma, sa, mb, sb):
            tty.setraw(fd)
        threading.Thread(target=bridge, args=(ma, mb), daemon=True).start()
        print(f"pty {os.ttyname(sa)}", flush=True)
        node = dronecan.make_node(os.ttyname(sb), node_id=10, bitrate=1000000, baudrate=115200)
    seen = {k: 0 for k in ["imu", "mag", "pressure", "temperature", "airdata", "fix", "status"]}
    bad = []
    nodes = {}
    level_az = []
    sent = []
    got = {"imu": [], "mag": [], "pressure": [], "airdata": [], "fix": []}
    state = {"last_rx": time.time(), "alt_p": None, "thr": 0.6, "injected": 0, "tid": 7}

    def note(what):
        if len(bad) < 20:
            bad.append(what)

    def inject_malformed():
        """Three broken two-frame ArrayCommand transfers, each one error; the
        commands in them (elevator 1.0) must never reach the surfaces."""
        cmds = [dronecan.uavcan.equipment.actuator.Command(actuator_id=i, command_type=0, command_value=1.0)
                for i in range(3)]
        for case in ("crc", "toggle", "no-start"):
            t = dronecan.transport.Transfer(payload=dronecan.uavcan.equipment.actuator.ArrayCommand(commands=cmds),
                                            source_node_id=10, transfer_id=state["tid"], transfer_priority=30,
                                            service_not_message=False)
            state["tid"] = (state["tid"] + 1) % 32
            frames = [(f.message_id, bytearray(f.bytes)) for f in t.to_frames()]
            assert len(frames) == 2, len(frames)
            if case == "crc":
                frames[1][1][0] ^= 0x01
            elif case == "toggle":
                frames[1][1][-1] ^= 0x20
            else:
                frames = frames[1:]
            for mid, data in frames:
                node.can_driver.send(mid, bytes(data), extended=True)
        node.broadcast(dronecan.uavcan.protocol.debug.LogMessage(
            level=dronecan.uavcan.protocol.debug.LogLevel(value=1), source="peer", text="three bad transfers sent"))
        state["injected"] = 3

    def on_imu(e):
        m = e.message
        seen["imu"] += 1
        nodes.setdefault("imu", e.transfer.source_node_id)
        state["last_rx"] = time.time()
        ax, ay, az = m.accelerometer_latest
        p, q, _ = m.rate_gyro_latest
        roll = math.atan2(-ay, -az)
        pitch = math.asin(max(-1, min(1, ax / G)))
        if abs(roll) < math.radians(5) and abs(pitch) < math.radians(5):
            level_az.append(az)
        if abs(math.sqrt(ax * ax + ay * ay + az * az) - G) > 3:
            note(f"accel magnitude {ax} {ay} {az}")
        t = m.timestamp.usec * 1e-6
        if t >= 3.0 and not state["injected"]:
            inject_malformed()
        got["imu"].append([m.timestamp.usec, ax, ay, az, p, q, m.rate_gyro_latest[2]])
        aileron = max(-1, min(1, -1.5 * roll - 0.2 * p))
        if 5.0 <= t < 5.5:
            aileron = 0.2
        # JSBSim's convention: +elevator is nose down.
        elevator = max(-1, min(1, -(2.0 * (0.0 - pitch) - 0.3 * q)))
        cmds = [dronecan.uavcan.equipment.actuator.Command(actuator_id=i, command_type=0, command_value=v)
                for i, v in ((0, aileron), (1, elevator), (2, 0.0))]
        node.broadcast(dronecan.uavcan.equipment.actuator.ArrayCommand(commands=cmds))
        raw = int(round(state["thr"] * 8191))
        node.broadcast(dronecan.uavcan.equipment.esc.RawCommand(cmd=[raw]))
        sent.append([m.timestamp.usec, aileron, elevator, 0.0, raw])

    def on_mag(e):
        seen["mag"] += 1
        nodes.setdefault("mag", e.transfer.source_node_id)
        f = math.sqrt(sum(x * x for x in e.message.magnetic_field_ga))
        got["mag"].append(list(e.message.magnetic_field_ga))
        if not (0.3 < f < 0.7):
            note(f"mag {f} gauss")

    def on_pressure(e):
        seen["pressure"] += 1
        got["pressure"].append(e.message.static_pressure)
        nodes.setdefault("air", e.transfer.source_node_id)
        if not (85000 < e.message.static_pressure < 95000):
            note(f"static pressure {e.message.static_pressure}")

    def on_temperature(e):
        seen["temperature"] += 1
        if not (270 < e.message.static_temperature < 295):
            note(f"static temperature {e.message.static_temperature}")

    def on_airdata(e):
        seen["airdata"] += 1
        d = e.message.differential_pressure
        got["airdata"].append(d)
        if not (300 < d < 800):
            note(f"differential pressure {d}")
        if abs(e.message.static_pressure - 89900) > 1500:
            note(f"airdata static {e.message.static_pressure}")

    def on_fix(e):
        seen["fix"] += 1
        nodes.setdefault("gps", e.transfer.source_node_id)
        m = e.message
        lat, lon = m.latitude_deg_1e8 * 1e-8, m.longitude_deg_1e8 * 1e-8
        got["fix"].append([m.timestamp.usec, m.gnss_timestamp.usec, m.latitude_deg_1e8, m.longitude_deg_1e8,
                           m.height_ellipsoid_mm, *m.ned_velocity, m.sats_used])
        if abs(lat - 47.47) > 0.1 or abs(lon - 19.06) > 0.1:
            note(f"fix position {lat} {lon}")
        if abs(m.height_ellipsoid_mm * 1e-3 - 1000) > 50:
            note(f"fix height {m.height_ellipsoid_mm}")
        if m.status != 3 or m.sats_used < 4:
            note(f"fix status {m.status} sats {m.sats_used}")
        if abs(m.ned_velocity[0] - 30) > 3:
            note(f"fix velocity {list(m.ned_velocity)}")

    def on_status(e):
        seen["status"] += 1

    node.add_handler(dronecan.uavcan.equipment.ahrs.RawIMU, on_imu)
    node.add_handler(dronecan.uavcan.equipment.ahrs.MagneticFieldStrength2, on_mag)
    node.add_handler(dronecan.uavcan.equipment.air_data.StaticPressure, on_pressure)
    node.add_handler(dronecan.uavcan.equipment.air_data.StaticTemperature, on_temperature)
    node.add_handler(dronecan.uavcan.equipment.air_data.RawAirData, on_airdata)
    node.add_handler(dronecan.uavcan.equipment.gnss.Fix2, on_fix)
    node.add_handler(dronecan.uavcan.protocol.NodeStatus, on_status)

    started = time.time()
    while True:
        try:
            node.spin(timeout=0.05)
        except dronecan.transport.TransferError as ex:
            note(f"transfer error {ex}")
        if seen["imu"] and time.time() - state["last_rx"] > 3:
            break
        if not seen["imu"] and time.time() - started > 40:
            note("no RawIMU for 40 s")
            break
    node.close()
    with open(commands_path, "w") as f:
        json.dump(dict(sent=sent, got=got), f)
    report = dict(seen=seen, bad=bad, nodes=nodes, commands=len(sent), injected=state["injected"],
                  accel_z_level_mean=(sum(level_az) / len(level_az)) if level_az else None)
    print(json.dumps(report), flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:3])
