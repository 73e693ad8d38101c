#!/usr/bin/env python3
"""Replay a saa-sim telemetry log open-loop with the JSBSim *Python wheel*.

An independent check of the log and of our FFI: the PyPI wheel (its own build
of JSBSim 1.3.3, its own bindings) repeats the logged initialisation, then sets
the logged FDM inputs before every step, and its trajectory is compared with
the truth saa-sim logged. Reads the MCAP file with the `mcap` package.

usage: replay_with_wheel.py TELEMETRY.mcap JSBSIM_ROOT
prints one JSON object: steps, bit_exact, max_position_error_m, max_attitude_error_rad
"""
import json
import math
import sys

import jsbsim
from mcap.reader import make_reader

FT_TO_M = 0.3048


def main(log_path, root):
    with open(log_path, "rb") as f:
        reader = make_reader(f)
        meta = {}
        for record in reader.iter_metadata():
            if record.name == "saa-hil.run":
                meta = dict(record.metadata)
        truths, inputs = [], []
        for _schema, channel, message in reader.iter_messages(topics=["/own/truth", "/fdm/inputs"]):
            (truths if channel.topic == "/own/truth" else inputs).append(json.loads(message.data))

    fdm = jsbsim.FGFDMExec(root)
    fdm.set_debug_level(0)
    if not fdm.load_model(meta["model"]):
        raise SystemExit(f"the wheel could not load {meta['model']} from {root}")
    fdm.set_dt(json.loads(meta["fdm_dt_s"]))
    for op in json.loads(meta["init_ops"]):
        if op == "run_ic":
            fdm.run_ic()
        elif "set" in op:
            fdm[op["set"]["property"]] = op["set"]["value"]
        elif "trim" in op:
            fdm["simulation/do_simple_trim"] = op["trim"]["mode"]
        else:
            raise SystemExit(f"unknown init op {op}")
    names = json.loads(meta["fdm_inputs"])

    exact, max_pos, max_att, steps = True, 0.0, 0.0, 0
    for k, truth in enumerate(truths):
        lat = math.degrees(fdm["position/lat-geod-rad"])
        lon = math.degrees(fdm["position/long-gc-rad"])
        alt = fdm["position/geod-alt-ft"] * FT_TO_M
        att = [fdm["attitude/phi-rad"], fdm["attitude/theta-rad"], fdm["attitude/psi-rad"]]
        exact &= (lat, lon, alt) == (truth["lat_deg"], truth["lon_deg"], truth["alt_m"]) and att == truth["euler_rad"]
        dn = math.radians(lat - truth["lat_deg"]) * 6371000.0
        de = math.radians(lon - truth["lon_deg"]) * 6371000.0 * math.cos(math.radians(truth["lat_deg"]))
        max_pos = max(max_pos, math.sqrt(dn * dn + de * de + (alt - truth["alt_m"]) ** 2))
        for a, b in zip(att, truth["euler_rad"]):
            d = (a - b + math.pi) % (2 * math.pi) - math.pi
            max_att = max(max_att, abs(d))
        if k < len(inputs):
            step = inputs[k]
            assert step["step"] == k, f"input record {k} out of order"
            for name, value in zip(names, step["values"]):
                fdm[name] = value
            fdm.run()
            steps += 1
    print(json.dumps({"steps": steps, "bit_exact": exact, "max_position_error_m": max_pos, "max_attitude_error_rad": max_att}))


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    main(sys.argv[1], sys.argv[2])
