"""OpenCV's counterparts of our rotation estimators on the same correspondences.

usage: pose_cv.py solve CASES.json OUT.json   -- H, F, E + recoverPose per case
       pose_cv.py bench CASES.json REPEATS    -- µs per call (median), JSON on stdout

CASES.json: [{"name", "K": 3x3, "first": [[u, v]...], "second": [[u, v]...]}]
"""
import json
import sys
import time

import cv2
import numpy as np

cv2.setNumThreads(1)


def load(path):
    cases = json.load(open(path))
    for c in cases:
        c["K"] = np.array(c["K"], dtype=np.float64)
        c["p1"] = np.array(c["first"], dtype=np.float64).reshape(-1, 1, 2)
        c["p2"] = np.array(c["second"], dtype=np.float64).reshape(-1, 1, 2)
    return cases


def homography(c):
    h, _ = cv2.findHomography(c["p1"], c["p2"], 0)
    return h


def eight_point(c):
    f, _ = cv2.findFundamentalMat(c["p1"], c["p2"], cv2.FM_8POINT)
    return f


def pose_from_f(c, f):
    k = c["K"]
    e = k.T @ f @ k
    _, r, t, _ = cv2.recoverPose(e, c["p1"], c["p2"], k)
    return r, t


def five_point(c):
    e, mask = cv2.findEssentialMat(c["p1"], c["p2"], c["K"], cv2.RANSAC, 0.999, 1.0)
    e = e[:3]  # several stacked solutions when the sample is minimal
    _, r, t, _ = cv2.recoverPose(e, c["p1"], c["p2"], c["K"], mask=mask)
    return e, r, t


def ransac_f(c):
    f, _ = cv2.findFundamentalMat(c["p1"], c["p2"], cv2.FM_RANSAC, 1.0, 0.999)
    return f[:3]


def solve(cases_path, out_path):
    out = []
    for c in load(cases_path):
        res = {"name": c["name"]}
        if len(c["first"]) >= 4:
            res["H"] = homography(c).tolist()
        if len(c["first"]) >= 8:
            f = eight_point(c)
            if f is not None and f.shape == (3, 3):
                res["F"] = f.tolist()
                r, t = pose_from_f(c, f)
                res["R_eight_point"] = r.tolist()
        if len(c["first"]) >= 5:
            e, r, t = five_point(c)
            res["E"] = e.tolist()
            res["R_five_point"] = r.tolist()
            res["t_five_point"] = t.ravel().tolist()
        out.append(res)
    json.dump(out, open(out_path, "w"))


def bench(cases_path, repeats):
    timings = {}
    for c in load(cases_path):
        k = c["K"]
        fns = {
            "homography": lambda: homography(c),
            "eight_point": lambda: pose_from_f(c, eight_point(c)),
            "five_point": lambda: five_point(c),
            "mlesac": lambda: pose_from_f(c, ransac_f(c)),
        }
        for name, fn in fns.items():
            fn()
            ts = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                fn()
                ts.append((time.perf_counter() - t0) * 1e6)
            ts.sort()
            timings[f"{name}@{c['name']}"] = ts[len(ts) // 2]
        del k
    print(json.dumps(timings))


if __name__ == "__main__":
    if sys.argv[1] == "solve":
        solve(sys.argv[2], sys.argv[3])
    else:
        bench(sys.argv[2], int(sys.argv[3]))
