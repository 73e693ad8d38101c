"""The issue-6 detection chain built from OpenCV, timed on the images that
sim-server's vision-bench example wrote (same parameters: 3x3 Gaussian
sigma 0.8, 15x15 mean adaptive threshold +-6 levels, 8-connected components,
ROI = object + 20 px, dark/bright thresholds +-3, OR, 3x3 closing,
reconstruction by dilation seeded by the object's pixels). One thread.

usage: vision_chain_cv.py DIR [REPEATS]
"""
import json
import statistics
import sys
import time

import cv2
import numpy as np

cv2.setNumThreads(1)
K3 = np.ones((3, 3), np.uint8)


def chain(img, area, horizon_row):
    x0, y0, x1, y1 = area
    g = cv2.GaussianBlur(img[y0:y1, x0:x1], (3, 3), 0.8)
    dark = cv2.adaptiveThreshold(g, 1, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, 15, 6)
    bright = cv2.adaptiveThreshold(255 - g, 1, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, 15, 6)
    binary = dark | bright
    n, labels, stats, cents = cv2.connectedComponentsWithStats(binary, connectivity=8)
    found = []
    for k in range(1, n):
        x, y, w, h, area_px = stats[k]
        if w > 400 or h > 400 or cents[k][1] + y0 >= horizon_row:
            continue
        half = max(w, h) / 2 + 20
        cx, cy = cents[k]
        rx0, ry0 = int(max(cx - half, 0)), int(max(cy - half, 0))
        rx1, ry1 = int(min(cx + half + 1, g.shape[1])), int(min(cy + half + 1, g.shape[0]))
        roi = g[ry0:ry1, rx0:rx1]
        d = cv2.adaptiveThreshold(roi, 1, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, 15, 3)
        b = cv2.adaptiveThreshold(255 - roi, 1, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, 15, 3)
        marker = (labels[ry0:ry1, rx0:rx1] == k).astype(np.uint8)
        mask = cv2.morphologyEx(d | b, cv2.MORPH_CLOSE, K3) | marker
        # Reconstruction by dilation: grow the marker inside the mask until stable.
        prev = None
        while prev is None or not np.array_equal(prev, marker):
            prev = marker
            marker = cv2.dilate(marker, K3) & mask
        ys, xs = np.nonzero(marker)
        found.append((xs.mean() + rx0 + x0, ys.mean() + ry0 + y0, len(xs)))
    return found


def main():
    folder = sys.argv[1]
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 40
    manifest = json.load(open(f"{folder}/manifest.json"))
    print(f"{'image':<10} {'opencv full ms':>15} {'opencv roi ms':>14} {'ours full':>10} {'ours roi':>9} {'ratio full':>11} {'ratio roi':>10}")
    for m in manifest:
        img = cv2.imread(f"{folder}/{m['image']}", cv2.IMREAD_GRAYSCALE)
        full_area = (0, 0, img.shape[1], img.shape[0])
        wx0, wy0, wx1, wy1 = m["window"]
        grow = 15 // 2 + 1
        roi_area = (max(wx0 - grow, 0), max(wy0 - grow, 0), min(wx1 + grow, img.shape[1]), min(wy1 + grow, img.shape[0]))
        times = {}
        for name, area, n in (("full", full_area, repeats), ("roi", roi_area, repeats * 10)):
            t = []
            for _ in range(n):
                t0 = time.perf_counter()
                chain(img, area, m["horizon_row"])
                t.append((time.perf_counter() - t0) * 1e3)
            times[name] = statistics.median(t)
        print(f"{m['image'][:-4]:<10} {times['full']:>15.3f} {times['roi']:>14.4f} {m['full_ms']:>10.3f} {m['roi_ms']:>9.4f}"
              f" {times['full'] / m['full_ms']:>10.2f}x {times['roi'] / m['roi_ms']:>9.2f}x")
    print("ratio = OpenCV time / ours (above 1: ours is faster)")


if __name__ == "__main__":
    main()
