//! The telemetry opens in Foxglove: its standard schemas on the pose, fix and
//! transform topics, read back by the Python `mcap` reader (an independent one).

use std::process::Command;

mod common;
use common::{python, repo};

#[test]
fn runs_carry_foxglove_poses_fixes_and_transforms() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("scenarios/head-on.toml")).unwrap();
    let scenario = tmp.path().join("short.toml");
    std::fs::write(&scenario, text.replace("duration_s = 60.0", "duration_s = 5.0")).unwrap();
    let out = tmp.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_saa-sim"))
        .args(["run", scenario.to_str().unwrap(), "--no-vision", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = r#"
import sys, json, math
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    r = make_reader(f)
    s = r.get_summary()
    schemas = {ch.topic: (s.schemas[ch.schema_id].name, s.schemas[ch.schema_id].encoding, ch.message_encoding)
               for ch in s.channels.values() if ch.schema_id}
    want = {"/foxglove/own/pose": "foxglove.PoseInFrame", "/foxglove/tf": "foxglove.FrameTransform",
            "/foxglove/own/location": "foxglove.LocationFix", "/foxglove/intruders/poses": "foxglove.PosesInFrame",
            "/foxglove/intruders/C172/location": "foxglove.LocationFix"}
    for topic, name in want.items():
        assert schemas[topic] == (name, "jsonschema", "json"), (topic, schemas.get(topic))
    truth = {}
    poses = []
    for sch, ch, m in r.iter_messages(topics=["/own/truth", "/foxglove/own/pose", "/foxglove/own/location"]):
        d = json.loads(m.data)
        if ch.topic == "/own/truth":
            truth[m.log_time] = d
        elif ch.topic == "/foxglove/own/pose":
            poses.append((m.log_time, d))
        else:
            t = truth[m.log_time]
            assert abs(d["latitude"] - t["lat_deg"]) < 1e-12 and abs(d["altitude"] - t["alt_m"]) < 1e-9
    # The intruder on the map: its fix north of ours by its NED offset (1 deg of
    # latitude ~ 111.2 km here), checked at every fix.
    own_fix, intr_ned, fixes = {}, {}, 0
    for sch, ch, m in r.iter_messages(topics=["/foxglove/own/location", "/intruders/truth", "/foxglove/intruders/C172/location"]):
        d = json.loads(m.data)
        if ch.topic == "/foxglove/own/location":
            own_fix[m.log_time] = d
        elif ch.topic == "/intruders/truth":
            intr_ned[m.log_time] = d["intruders"][0]["pos_ned_m"]
        else:
            fixes += 1
            north_m = (d["latitude"] - own_fix[m.log_time]["latitude"]) * 111_200
            own_n = truth[m.log_time]["pos_ned_m"][0]
            assert abs(north_m - (intr_ned[m.log_time][0] - own_n)) < 0.01 * abs(intr_ned[m.log_time][0] - own_n) + 5, (north_m, d)
            assert d["frame_id"] == "C172"
    assert fixes >= 50, fixes
    # 10 Hz over 5 s (both ends).
    assert 50 <= len(poses) <= 52, len(poses)
    for t, p in poses:
        n, e, dn = truth[t]["pos_ned_m"]
        pos = p["pose"]["position"]
        assert (pos["x"], pos["y"], pos["z"]) == (e, n, -dn), (pos, truth[t]["pos_ned_m"])
        assert p["timestamp"]["sec"] * 10**9 + p["timestamp"]["nsec"] == t
        q = p["pose"]["orientation"]
        assert abs(math.sqrt(sum(q[k] ** 2 for k in "xyzw")) - 1) < 1e-9
print("ok")
"#;
    let o = Command::new(py).args(["-c", script, out.join("telemetry.mcap").to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
}
