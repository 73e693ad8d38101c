#!/usr/bin/env python3
"""An avoider as an external SAA computer for saa-hil: it decides and flies.

It answers every capture with guidance (``returns="guidance"``): saa-hil's
own vision and intruder filters still run on the frames, and each capture
carries their estimates (relative position and velocity, NED, with their
covariance); this avoider turns them into its own status and guidance,
which go straight to the flight controller. saa-hil's avoider only assesses.

The rule, chosen by hand on seed 1 of the default head-on (a tuning seed;
the README's figures are on the held-out seeds 11-20): an estimate closing
on us with its predicted miss under 500 m within 60 s is a threat; at the
first threat, turn 40 degrees right of the course flown and climb 150 m;
hold that until the closest approach predicted at the alert is 10 s past
and no estimate has been a threat for 10 s, then give the aircraft back to
its mission.

    python3 estimate_avoider.py --listen 127.0.0.1:7200
    saa-sim run scenarios/head-on.toml --saa external:127.0.0.1:7200
"""

import argparse
import math
import sys
from typing import Optional

import numpy as np

from saa_client import Server

MISS_M = 500.0
HORIZON_S = 60.0
TURN_DEG = 40.0
CLIMB_M = 150.0
RELEASE_S = 10.0

# ISA troposphere, as the flight controller turns static pressure into pressure altitude.
P0_PA, T0_K, LAPSE_K_PER_M, EXPONENT = 101_325.0, 288.15, 0.0065, 5.255877


def pressure_altitude_m(static_pa: float) -> float:
    return T0_K / LAPSE_K_PER_M * (1.0 - (static_pa / P0_PA) ** (1.0 / EXPONENT))


def time_to_cpa_s(p: np.ndarray, v: np.ndarray) -> Optional[float]:
    """When the straight-line closest approach comes, if closing."""
    vv = float(v @ v)
    if vv < 1e-6 or float(p @ v) >= 0.0:
        return None
    return -float(p @ v) / vv


def is_threat(p: np.ndarray, v: np.ndarray) -> bool:
    """Closing, and the straight-line miss under MISS_M within HORIZON_S."""
    t_cpa = time_to_cpa_s(p, v)
    if t_cpa is None:
        return False
    miss = float(np.linalg.norm(p + v * t_cpa))
    return t_cpa < HORIZON_S and miss < MISS_M


class Avoider:
    def __init__(self):
        self.course_rad: Optional[float] = None
        self.altitude_m: Optional[float] = None
        self.hold = None  # (course_rad, altitude_m) while avoiding
        self.last_threat_t_s = -math.inf
        self.cpa_t_s = -math.inf  # the closest approach predicted at the alert

    def own(self, sensors) -> None:
        """The own course (GPS velocity) and pressure altitude (barometer), latest samples."""
        for s in sensors:
            if s["kind"] == "gps" and s.get("fix") == "fix3d":
                vn, ve, _ = s["vel_ned_mps"]
                if math.hypot(vn, ve) > 1.0:
                    self.course_rad = math.atan2(ve, vn)
            elif s["kind"] == "baro":
                self.altitude_m = pressure_altitude_m(s["static_pa"])

    def decide(self, t_s: float, estimates):
        threats = [e for e in estimates if is_threat(e.position_ned_m, e.velocity_ned_mps)]
        if threats:
            self.last_threat_t_s = t_s
            if self.hold is None and self.course_rad is not None and self.altitude_m is not None:
                self.hold = (self.course_rad + math.radians(TURN_DEG), self.altitude_m + CLIMB_M)
                soonest = min(time_to_cpa_s(e.position_ned_m, e.velocity_ned_mps) for e in threats)
                self.cpa_t_s = t_s + soonest
        passed = t_s > self.cpa_t_s + RELEASE_S and t_s - self.last_threat_t_s > RELEASE_S
        if self.hold is not None and passed:
            self.hold = None
        if self.hold is not None:
            return "avoiding", self.hold
        return ("traffic" if estimates else "clear"), None


def fly(session) -> None:
    avoider = Avoider()
    answers = 0
    for capture in session.captures():
        avoider.own(capture.sensors)
        status, hold = avoider.decide(capture.t_s, capture.estimates)
        if hold is None:
            session.send_guidance(capture.seq, status)
        else:
            session.send_guidance(capture.seq, status, course_rad=hold[0], altitude_m=hold[1])
        answers += 1
    session.close()
    print(f"{session.run.get('scenario')} (seed {session.run.get('seed')}): {answers} answers", file=sys.stderr)


def serve(listen: str, sessions: int, frames: str) -> None:
    """`sessions` runs (0: until stopped), each on its own thread."""
    host, port = listen.rsplit(":", 1)
    with Server(host, int(port), name="estimate-avoider", frames=frames, returns="guidance") as server:
        server.serve(fly, sessions)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--listen", default="127.0.0.1:7200", help="HOST:PORT to listen on (port 0: any free one)")
    ap.add_argument("--sessions", type=int, default=1, help="runs to serve, one at a time or at once (0: until stopped)")
    ap.add_argument("--frames", choices=["inline", "shm"], default="shm",
                    help="it does not look at the frames: shared memory keeps them off the socket (same machine)")
    args = ap.parse_args()
    serve(args.listen, args.sessions, args.frames)
