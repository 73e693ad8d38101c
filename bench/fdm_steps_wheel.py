#!/usr/bin/env python3
"""FDM steps per second with the JSBSim Python wheel: the same model, initial
conditions, trim and step loop as jsbsim/benches/fdm_steps.rs.

usage: fdm_steps_wheel.py JSBSIM_ROOT [--steps N] [--repeats R]
prints one JSON line like the Rust benchmark.
"""
import argparse
import json
import time

import jsbsim


def trimmed(root):
    fdm = jsbsim.FGFDMExec(root)
    fdm.set_debug_level(0)
    fdm.load_model("saa_uav")
    fdm.set_dt(1.0 / 120.0)
    fdm["ic/lat-geod-deg"] = 47.4734
    fdm["ic/long-gc-deg"] = 19.0603
    fdm["ic/h-sl-ft"] = 1000.0 / 0.3048
    fdm["ic/vt-kts"] = 30.0 / 0.514444
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm["simulation/do_simple_trim"] = 1
    return fdm


def main():
    p = argparse.ArgumentParser()
    p.add_argument("root")
    p.add_argument("--steps", type=int, default=36000)
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args()
    rates = []
    for _ in range(a.repeats):
        fdm = trimmed(a.root)
        run = fdm.run
        start = time.perf_counter()
        for _ in range(a.steps):
            run()
        rates.append(a.steps / (time.perf_counter() - start))
    median = sorted(rates)[len(rates) // 2]
    print(json.dumps({"impl": "wheel", "steps": a.steps, "repeats": a.repeats, "steps_per_s_median": round(median, 1), "steps_per_s_all": rates}))


if __name__ == "__main__":
    main()
