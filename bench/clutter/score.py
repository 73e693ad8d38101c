#!/usr/bin/env python3
"""Scores `saa-sim vision detect --all` output against generate.py's truth.

usage: score.py SET_DIR DETECTIONS.jsonl TIMES.txt LABEL
A detection is on the aircraft when its centroid lies in the aircraft's box
grown by 3 px; every other listed detection is a false one. Prints the share
of images whose aircraft is listed, false detections per image (mean, median,
max, and by clutter kind), the aircraft's rank in the listing (best score
first), and the detector's time per image.
"""
import json
import os
import statistics
import sys


def main():
    set_dir, det_path, times_path, label = sys.argv[1:5]
    truth = {}
    for line in open(os.path.join(set_dir, "truth.jsonl")):
        t = json.loads(line)
        truth[t["file"]] = t
    dets = {name: [] for name in truth}
    for line in open(det_path):
        d = json.loads(line)
        dets[os.path.basename(d["file"])].append(d)
    times = []
    for line in open(times_path):
        # "PATH: N listed of M objects, X ms"
        if line.rstrip().endswith(" ms") and ": " in line:
            times.append(float(line.rsplit(",", 1)[1].split()[0]))

    def on_aircraft(d, t):
        b = t["bbox_px"]
        x, y = d["centroid_px"]
        return b[0] - 3 <= x <= b[2] + 3 and b[1] - 3 <= y <= b[3] + 3

    found, false, ranks, missed, per_clutter = 0, [], [], [], {}
    for name, t in truth.items():
        listed = dets[name]
        hits = [i for i, d in enumerate(listed) if on_aircraft(d, t)]
        if hits:
            found += 1
            ranks.append(hits[0] + 1)
        else:
            missed.append(f"{name} ({t['clutter']}, {t['view']}, span {t['span_px']} px, contrast {t['contrast']}, veil {t['veil']})")
        f = sum(1 for d in listed if not on_aircraft(d, t))
        false.append(f)
        per_clutter.setdefault(t["clutter"], []).append(f)
    n = len(truth)
    print(
        f"  {label}: aircraft listed {found}/{n}; false per image mean {statistics.mean(false):.2f}, "
        f"median {statistics.median(false):.0f}, max {max(false)}; the aircraft's rank median "
        f"{statistics.median(ranks) if ranks else float('nan'):.0f}, worst {max(ranks) if ranks else '—'}"
    )
    print("    false per image by clutter: " + ", ".join(f"{k} {statistics.mean(v):.2f}" for k, v in sorted(per_clutter.items())))
    if times:
        times.sort()
        print(f"    detector time per image: median {statistics.median(times):.1f} ms, worst {times[-1]:.1f} ms")
    for m in missed:
        print(f"    missed {m}")


if __name__ == "__main__":
    main()
