"""The rendered chain's measurement errors as the intruder filter sees them.

For each run's telemetry.mcap: every confirmed track's measurement (the line
of sight through the own attitude estimate, and φ) against the truth at the
same time — the bearing error in pixels (Orca pixel, 1/614 rad) and the
residual of ln φ about the size response's median (the estimator's default
table, estimator::intruder::VISION_SIZE_RESPONSE): its mean per run (a
per-encounter bias), its σ about that mean, and its lag-1 autocorrelation.

    .venv/bin/python bench/estimator/los_residuals.py out/head-on-*/telemetry.mcap
"""
import json
import math
import sys

import numpy as np
from mcap.reader import make_reader

SIZE_RESPONSE = [[2.45, 0.491], [3.46, 0.521], [4.90, 0.580], [6.93, 0.792], [9.80, 0.817], [13.86, 0.763]]
PIXEL_RAD = 1 / 614.0
VISION_TOPICS = ["/vision/front", "/vision/left-47", "/vision/right-47", "/vision/left-95", "/vision/right-95"]


def ratio(span_px):
    if span_px <= SIZE_RESPONSE[0][0]:
        return SIZE_RESPONSE[0][1]
    for a, b in zip(SIZE_RESPONSE, SIZE_RESPONSE[1:]):
        if span_px <= b[0]:
            return a[1] + (span_px - a[0]) / (b[0] - a[0]) * (b[1] - a[1])
    return SIZE_RESPONSE[-1][1]


def read(path):
    own, intruder, measurements = {}, {}, []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=["/own/truth", "/intruders/truth"] + VISION_TOPICS):
            d = json.loads(message.data)
            t = message.log_time / 1e9
            if channel.topic == "/own/truth":
                own[t] = np.array(d["pos_ned_m"])
            elif channel.topic == "/intruders/truth":
                if d["intruders"]:
                    intruder[t] = (np.array(d["intruders"][0]["pos_ned_m"]), d["intruders"][0]["wingspan_m"])
            else:
                for track in d.get("tracks", []):
                    m = track.get("measurement")
                    if track.get("confirmed") and m and m.get("u_ned"):
                        measurements.append((d["t_s"], np.array(m["u_ned"]), m["subtended_angle_rad"]))
    return own, intruder, measurements


def residuals(path):
    own, intruder, measurements = read(path)
    own_t, int_t = np.array(sorted(own)), np.array(sorted(intruder))
    bearing_px, ln_phi = [], []
    for t, u, phi in measurements:
        p_own = own[own_t[np.argmin(np.abs(own_t - t))]]
        p_int, span_m = intruder[int_t[np.argmin(np.abs(int_t - t))]]
        rel = p_int - p_own
        r = np.linalg.norm(rel)
        true_phi = 2 * math.atan(span_m / (2 * r))
        ln_phi.append(math.log(max(phi, 0.25 * PIXEL_RAD)) - math.log(true_phi * ratio(true_phi / PIXEL_RAD)))
        bearing_px.append(math.acos(max(-1.0, min(1.0, float(np.dot(u, rel / r))))) / PIXEL_RAD)
    return np.array(bearing_px), np.array(ln_phi)


def main(paths):
    for path in paths:
        bearing, ln_phi = residuals(path)
        if len(ln_phi) < 4:
            print(f"{path}: fewer than 4 confirmed measurements")
            continue
        lag1 = np.corrcoef(ln_phi[:-1], ln_phi[1:])[0, 1]
        print(
            f"{path}: {len(ln_phi)} measurements; bearing error median {np.median(bearing):.1f} px, "
            f"90 % {np.percentile(bearing, 90):.1f} px; ln φ residual mean {ln_phi.mean():+.3f}, "
            f"σ {ln_phi.std():.3f}, lag-1 correlation {lag1:+.2f}"
        )


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
