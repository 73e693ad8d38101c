#!/usr/bin/env python3
"""A threshold detector as an external SAA computer for saa-hil.

On each frame: the sky above the own estimate's horizon, each pixel against
the mean of its 9x9 neighbourhood; pixels darker than it by 2.5 robust sigmas
grouped into 8-connected blobs, and every blob with a pixel darker by 6
sigmas (at least 8 grey levels) is a detection. saa-hil's trackers, intruder filters and avoidance take it from
there. It proves the path, not a detector worth flying.

    python3 threshold_detector.py --listen 127.0.0.1:7100
    saa-sim run scenarios/head-on.toml --saa external:127.0.0.1:7100

    python3 threshold_detector.py --listen 127.0.0.1:7100 --sessions 0 &
    saa-sim suite suites/ci.toml --fidelity rendered --saa external:127.0.0.1:7100
"""

import argparse
import math
import sys

import numpy as np

from saa_client import Detection, Server

EARTH_RADIUS_M = 6_371_000.0
HORIZON_MARGIN_DEG = 0.25
MAX_CANDIDATES = 4000
MAX_DETECTIONS = 10


def box_mean(img: np.ndarray, half: int) -> np.ndarray:
    """Mean over a (2 half + 1)^2 window, edges clamped (integral image)."""
    p = np.pad(img.astype(np.float64), half + 1, mode="edge")
    s = p.cumsum(0).cumsum(1)
    k = 2 * half + 1
    h, w = img.shape
    total = s[k:k + h, k:k + w] - s[0:h, k:k + w] - s[k:k + h, 0:w] + s[0:h, 0:w]
    return total / (k * k)


class SkyMask:
    """Per camera: the pixels' rays, for the part of the frame above the horizon."""

    def __init__(self, camera):
        ys, xs = np.mgrid[0:camera.height, 0:camera.width]
        rays = np.stack([(xs - camera.cx) / camera.fx, (ys - camera.cy) / camera.fy, np.ones(xs.shape)], -1)
        self.rays_body = rays.reshape(-1, 3) @ camera.body_from_cam.T
        self.shape = (camera.height, camera.width)

    def sky(self, ned_from_body: np.ndarray, height_m: float) -> np.ndarray:
        down = self.rays_body @ ned_from_body[2]
        norm = np.linalg.norm(self.rays_body, axis=1)
        dip = math.acos(EARTH_RADIUS_M / (EARTH_RADIUS_M + max(height_m, 0.01)))
        # The horizon is `dip` below the horizontal (z is down): sky is above
        # it, less a margin for the estimate's error.
        limit = math.sin(dip - math.radians(HORIZON_MARGIN_DEG))
        return (down / norm < limit).reshape(self.shape)


def blobs(mask: np.ndarray, darkness: np.ndarray):
    """8-connected groups of the mask's pixels: (ys, xs) per group."""
    ys, xs = np.nonzero(mask)
    where = {(int(y), int(x)): i for i, (y, x) in enumerate(zip(ys, xs))}
    parent = list(range(len(where)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for (y, x), i in where.items():
        for dy, dx in ((0, 1), (1, -1), (1, 0), (1, 1)):
            j = where.get((y + dy, x + dx))
            if j is not None:
                a, b = find(i), find(j)
                if a != b:
                    parent[a] = b
    groups = {}
    for (y, x), i in where.items():
        groups.setdefault(find(i), []).append((y, x))
    return [np.array(g).T for g in groups.values()]


def detect(img: np.ndarray, sky: np.ndarray):
    """Blobs of pixels darker than their neighbourhood by a low threshold
    that hold at least one pixel past a high one (hysteresis: the faint
    wings stay with the body, so the box spans the aircraft)."""
    if not sky.any():
        return []
    darkness = box_mean(img, 4) - img.astype(np.float64)
    d = darkness[sky][::7]
    sigma = 1.4826 * np.median(np.abs(d - np.median(d)))
    high, low = max(8.0, 6.0 * sigma), max(3.0, 2.5 * sigma)
    candidates = sky & (darkness > low)
    if candidates.sum() > MAX_CANDIDATES:
        return []  # clutter: nothing to say about this frame
    found = []
    for ys, xs in blobs(candidates, darkness):
        wgt = darkness[ys, xs]
        if wgt.max() <= high:
            continue
        cx, cy = float((xs * wgt).sum() / wgt.sum()), float((ys * wgt).sum() / wgt.sum())
        box = (int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max()))
        found.append((float(wgt.max()), Detection(centroid_px=(cx, cy), box_px=box, score=float(wgt.max()) / 255)))
    found.sort(key=lambda f: -f[0])
    return [d for _, d in found[:MAX_DETECTIONS]]


def fly(session) -> None:
    """One run: every capture answered."""
    masks = {c.id: SkyMask(c) for c in session.cameras}
    frames = 0
    for capture in session.captures():
        answer = {}
        if capture.ned_from_body is not None and capture.height_agl_m is not None:
            for cam, img in capture.frames.items():
                answer[cam] = detect(img, masks[cam].sky(capture.ned_from_body, capture.height_agl_m))
                frames += 1
        session.send_detections(capture.seq, answer)
    session.close()
    print(f"{session.run.get('scenario')} (seed {session.run.get('seed')}): {frames} frames", file=sys.stderr)


def serve(listen: str, sessions: int, frames: str) -> None:
    """`sessions` runs (0: until stopped), each on its own thread."""
    host, port = listen.rsplit(":", 1)
    with Server(host, int(port), name="threshold-detector", frames=frames) as server:
        server.serve(fly, sessions)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--listen", default="127.0.0.1:7100", help="HOST:PORT to listen on (port 0: any free one)")
    ap.add_argument("--sessions", type=int, default=1, help="runs to serve, one at a time or at once (0: until stopped)")
    ap.add_argument("--frames", choices=["inline", "shm"], default="inline",
                    help="frames in the capture messages, or through the simulator's shared memory (same machine)")
    args = ap.parse_args()
    serve(args.listen, args.sessions, args.frames)
