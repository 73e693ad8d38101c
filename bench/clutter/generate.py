#!/usr/bin/env python3
"""Cluttered sky images with one aircraft each, and their truth.

The cloud model is this script's own (not the renderer's, nor the issue's
Gaussian-grid texture): fractal value noise of several octaves shaped into
cumulus by a coverage threshold with a soft or hard edge, shaded bases, cirrus
streaks (anisotropic noise, rotated), a sky gradient, haze, and the camera's
blur and sensor noise. The aircraft is a front or oblique silhouette (wing,
fuselage, tail) drawn 8x supersampled and area-averaged, dark or bright,
optionally behind thin cloud (its contrast reduced by the cloud's density).

usage: generate.py OUT_DIR --seed S --count N [--width 1920 --height 1080]
writes OUT_DIR/NNN.png and OUT_DIR/truth.jsonl (one line per image).
"""
import argparse
import json
import math
import os

import cv2
import numpy as np

CLUTTER = ["clear", "cirrus", "scattered", "broken", "overcast_texture"]


def fractal(rng, w, h, base_cells, octaves, persistence, stretch=(1.0, 1.0)):
    """Value noise: random grids of growing resolution, cubic-upsampled, summed."""
    out = np.zeros((h, w), np.float32)
    amp, total = 1.0, 0.0
    for k in range(octaves):
        gx = max(2, int(base_cells * 2**k * stretch[0]))
        gy = max(2, int(base_cells * 2**k * h / w * stretch[1]))
        grid = rng.standard_normal((gy, gx)).astype(np.float32)
        out += amp * cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)
        total += amp
        amp *= persistence
    return out / total


def smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def sky(rng, w, h, kind):
    y = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None]
    top, horizon = rng.uniform(110, 160), rng.uniform(175, 215)
    img = np.broadcast_to(top + (horizon - top) * y**1.5, (h, w)).astype(np.float32).copy()
    density = np.zeros((h, w), np.float32)
    if kind in ("scattered", "broken", "overcast_texture"):
        n = fractal(rng, w, h, rng.uniform(2.5, 5.0), 7, rng.uniform(0.5, 0.62))
        n = (n - n.mean()) / (n.std() + 1e-6)
        coverage = {"scattered": 0.9, "broken": 0.1, "overcast_texture": -1.5}[kind] + rng.uniform(-0.3, 0.3)
        softness = rng.choice([0.05, 0.2, 0.6])  # hard cumulus edges to soft fluff
        density = smoothstep((n - coverage) / softness)
        shade = fractal(rng, w, h, 6.0, 5, 0.55)
        lit = rng.uniform(215, 245)
        cloud = lit - rng.uniform(20, 70) * smoothstep(0.5 - shade)  # darker bases and folds
        img = img * (1 - density) + cloud * density
    if kind in ("cirrus", "broken") or rng.random() < 0.3:
        streak = fractal(rng, w * 2, h * 2, 3.0, 6, 0.6, stretch=(0.15, 3.0))
        m = cv2.getRotationMatrix2D((w, h), rng.uniform(-40, 40), 1.0)
        streak = cv2.warpAffine(streak, m, (w * 2, h * 2), borderMode=cv2.BORDER_REFLECT)[h // 2: h // 2 + h, w // 2: w // 2 + w]
        streak = (streak - streak.mean()) / (streak.std() + 1e-6)
        cirrus = smoothstep((streak - 0.8) / 1.2) * rng.uniform(0.2, 0.5)
        img = img * (1 - cirrus) + 235 * cirrus
        density = np.maximum(density, cirrus)
    return img, density


def silhouette(rng, span_px):
    """Alpha mask (area coverage) of an aircraft with the given wingspan, and its anchor offset."""
    ss = 8
    size = int(math.ceil(span_px * 1.3)) + 6
    canvas = np.zeros((size * ss, size * ss), np.uint8)
    c = size * ss / 2
    s = span_px * ss
    view = rng.choice(["front", "oblique", "top"])
    roll = rng.uniform(-0.5, 0.5)
    polys = []
    def rect(cx, cy, lx, ly, ang):
        ca, sa = math.cos(ang), math.sin(ang)
        pts = [(-lx / 2, -ly / 2), (lx / 2, -ly / 2), (lx / 2, ly / 2), (-lx / 2, ly / 2)]
        return np.array([[c + cx + x * ca - y * sa, c + cy + x * sa + y * ca] for x, y in pts], np.int32)
    if view == "front":
        polys.append(rect(0, 0, s, max(s * 0.05, ss), roll))          # wing
        polys.append(rect(0, 0, s * 0.11, s * 0.11, roll))            # fuselage
        polys.append(rect(-s * 0.09 * math.sin(roll), -s * 0.09 * math.cos(roll), s * 0.03 + ss * 0.5, s * 0.18, roll))  # fin
        polys.append(rect(0, -s * 0.02, s * 0.35, max(s * 0.03, ss * 0.6), roll))  # tail plane
    else:
        fore = 0.25 if view == "oblique" else 1.0
        polys.append(rect(0, 0, s, s * 0.14 * fore + ss * 0.5, roll))                 # wing (foreshortened)
        polys.append(rect(0, s * 0.1 * fore, s * 0.08, s * 0.8 * fore + ss * 0.5, roll))  # fuselage
        polys.append(rect(0, s * 0.45 * fore, s * 0.35, s * 0.08 * fore + ss * 0.5, roll))  # tail plane
    for p in polys:
        cv2.fillPoly(canvas, [p], 255)
    alpha = cv2.resize(canvas.astype(np.float32) / 255.0, (size, size), interpolation=cv2.INTER_AREA)
    return alpha, view


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--count", type=int, default=40)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    os.makedirs(a.out, exist_ok=True)
    w, h = a.width, a.height
    with open(os.path.join(a.out, "truth.jsonl"), "w") as truth:
        for i in range(a.count):
            kind = CLUTTER[i % len(CLUTTER)]
            img, density = sky(rng, w, h, kind)
            span = float(np.exp(rng.uniform(math.log(4.0), math.log(40.0))))
            alpha, view = silhouette(rng, span)
            size = alpha.shape[0]
            x0 = int(rng.integers(20, w - size - 20))
            y0 = int(rng.integers(20, h - size - 20))
            patch = img[y0:y0 + size, x0:x0 + size]
            bg = float(np.median(patch))
            dark = rng.random() < 0.8  # aircraft against the sky are mostly darker
            contrast = rng.uniform(25, 90)
            # Behind thin cloud: the cloud in front scatters light over it.
            veil = float(density[y0 + size // 2, x0 + size // 2]) * rng.uniform(0.0, 0.7)
            target = (bg - contrast) if dark else min(255.0, bg + contrast)
            target = target * (1 - veil) + bg * veil
            img[y0:y0 + size, x0:x0 + size] = patch * (1 - alpha) + target * alpha
            img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.4, 0.8))
            img += rng.normal(0.0, rng.uniform(0.8, 2.5), img.shape).astype(np.float32)
            out = np.clip(np.round(img), 0, 255).astype(np.uint8)
            name = f"{i:03d}.png"
            cv2.imwrite(os.path.join(a.out, name), out)
            ys, xs = np.nonzero(alpha > 0.2)
            wsum = alpha.sum()
            cy = float((alpha * np.arange(size)[:, None]).sum() / wsum) + y0
            cx = float((alpha * np.arange(size)[None, :]).sum() / wsum) + x0
            rec = {
                "file": name, "clutter": kind, "view": view, "span_px": round(span, 2),
                "centroid_px": [round(cx, 2), round(cy, 2)],
                "bbox_px": [int(xs.min()) + x0, int(ys.min()) + y0, int(xs.max()) + x0, int(ys.max()) + y0],
                "contrast": round(abs(target - bg), 1), "dark": bool(dark), "veil": round(veil, 3),
            }
            truth.write(json.dumps(rec) + "\n")


if __name__ == "__main__":
    main()
