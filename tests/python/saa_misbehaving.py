#!/usr/bin/env python3
"""An external SAA computer that misbehaves on purpose (tests/external_saa.rs):

  garbage     every answer comes after junk: a header that is not JSON, an
              answer to another capture, a detection outside the frame
  stall       answers captures 0..4, then never again
  disconnect  answers captures 0..4, then closes the connection
  huge        answers captures 0..4, then a header length past any limit
  old         says hello with protocol version 99
  estimates   answers with intruder estimates (returns="estimates"): from
              t = 2 s a made-up intruder straight ahead along the GPS velocity,
              1500 m off and closing at 100 m/s (a path test, not an
              estimator), each answer after one with a bad covariance
  rgb         asks for colour frames (a colour camera's come as (h, w, 3) RGB,
              the sky bluer than red); a frame otherwise is answered wrongly
  jpeg        asks for JPEG frames (decoded to (h, w) with a bright sky); likewise
  slow        answers every capture 0.25 s late (wall time): in --realtime the
              outputs come late and captures are dropped, the run goes on
  unix PATH   behaves, on a Unix socket at PATH, and checks the sensor samples
              of each capture (IMU at 120 Hz, in time order, after the last
              capture's): a capture without them is answered wrongly

Prints "listening on HOST:PORT" once it listens.
"""

import socket
import struct
import sys
import time

from saa_client import Server, write_message

mode = sys.argv[1]
unix_path = sys.argv[2] if mode == "unix" else None
returns = "estimates" if mode == "estimates" else "detections"
encoding = {"rgb": dict(pixel_format="rgb8"), "jpeg": dict(compression="jpeg", jpeg_quality=80)}.get(mode, {})
with Server("127.0.0.1", 0, name=f"misbehaving-{mode}", unix_path=unix_path, returns=returns, **encoding) as server:
    print(f"listening on {server.address}", flush=True)
    if mode == "old":
        conn, _ = server.sock.accept()
        from saa_client import read_message
        read_message(conn)
        write_message(conn, {"type": "hello", "version": 99, "name": "old", "returns": "detections"})
        time.sleep(2)
        sys.exit(0)
    session = server.accept()
    last_t = -1.0
    vel = None
    for capture in session.captures():
        if mode == "unix":
            imu = [s for s in capture.sensors if s["kind"] == "imu" and len(s["gyro_body_radps"]) == 3]
            times = [s["t_s"] for s in imu]
            ordered = times == sorted(times) and (not times or times[0] > last_t)
            if capture.seq > 0 and (len(imu) < 10 or not ordered):
                print(f"capture {capture.seq}: {len(imu)} IMU samples, ordered {ordered}", file=sys.stderr)
                write_message(session.sock, {"type": "detections", "seq": -1, "cameras": []})
            last_t = times[-1] if times else last_t
        if mode == "garbage":
            session.sock.sendall(struct.pack("<I", 7) + b"garbage")
            write_message(session.sock, {"type": "detections", "seq": capture.seq + 1000, "cameras": []})
            bad = {"camera": 0, "detections": [{"centroid_px": [1e6, 1], "box_px": [0, 0, 1, 1]}]}
            write_message(session.sock, {"type": "detections", "seq": capture.seq, "cameras": [bad]})
            session.send_detections(capture.seq, {})
            continue
        if mode == "estimates":
            for g in capture.sensors:
                if g["kind"] == "gps" and g.get("fix") == "fix3d":
                    vel = g["vel_ned_mps"]
            found = []
            if capture.t_s >= 2.0 and vel is not None:
                u = [x / max(1e-3, sum(c * c for c in vel) ** 0.5) for x in vel]
                r = max(100.0, 1500.0 - 100.0 * (capture.t_s - 2.0))
                cov = [[100.0 if i == j and i < 3 else (4.0 if i == j else 0.0) for j in range(6)] for i in range(6)]
                found = [{"id": 7, "position_ned_m": [r * x for x in u], "velocity_ned_mps": [-100.0 * x for x in u],
                          "covariance": cov, "measured": True}]
                lopsided = [row[:] for row in cov]
                lopsided[0][1] = 5.0  # not symmetric: refused
                bad = [dict(found[0], covariance=lopsided)]
                write_message(session.sock, {"type": "estimates", "seq": capture.seq, "estimates": bad})
            write_message(session.sock, {"type": "estimates", "seq": capture.seq, "estimates": found})
            continue
        if mode in ("rgb", "jpeg"):
            ok = bool(capture.frames)
            for img in capture.frames.values():
                if mode == "rgb":
                    top = img[: img.shape[0] // 8].reshape(-1, 3).mean(0) if img.ndim == 3 else None
                    ok &= img.ndim == 3 and img.shape[2] == 3 and top[2] > top[0]
                else:
                    ok &= img.ndim == 2 and img[: img.shape[0] // 8].mean() > 60
            if not ok:
                print(f"capture {capture.seq}: frames {[f.shape for f in capture.frames.values()]}", file=sys.stderr)
                write_message(session.sock, {"type": "detections", "seq": -1, "cameras": []})
        if mode == "slow":
            time.sleep(0.25)
        if capture.seq >= 5:
            if mode == "stall":
                time.sleep(30)
            elif mode == "disconnect":
                session.sock.shutdown(socket.SHUT_RDWR)
                session.close()
                sys.exit(0)
            elif mode == "huge":
                session.sock.sendall(struct.pack("<I", 0xFFFFFFF0))
                time.sleep(30)
        session.send_detections(capture.seq, {})
