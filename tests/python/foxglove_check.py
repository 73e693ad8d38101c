"""Checks a run's Foxglove views with independent readers.

  foxglove_check.py mcap FILE [--annotations]
      Reads telemetry.mcap with the `mcap` reader and decodes the protobuf
      messages with `mcap-protobuf-support` (Google's protobuf runtime, from
      the schemas in the file): the scene (models, trails, well-clear volume),
      the transform tree, every aircraft's location fix, and with
      --annotations the image annotations against the vision results.

  foxglove_check.py live URL OUT.json [SECONDS]
      A Foxglove WebSocket client (the `websockets` package, protocol
      foxglove.sdk.v1): reads serverInfo and the advertisements, subscribes
      to a few topics, decodes what arrives with the advertised schemas, and
      writes {topic: [[log_time, payload_hex], ...]} plus the time broadcasts
      to OUT.json for the caller to compare with the file.
"""

import asyncio
import base64
import json
import math
import struct
import sys
import time

FT = 0.3048


def enu(ned):
    n, e, d = ned
    return (e, n, -d)


def check_mcap(path, annotations):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        s = r.get_summary()
        schemas = {
            ch.topic: (s.schemas[ch.schema_id].name, s.schemas[ch.schema_id].encoding, ch.message_encoding)
            for ch in s.channels.values()
            if ch.schema_id
        }
        want = {
            "/foxglove/own/pose": "foxglove.PoseInFrame",
            "/foxglove/tf": "foxglove.FrameTransforms",
            "/foxglove/own/location": "foxglove.LocationFix",
            "/foxglove/intruders/poses": "foxglove.PosesInFrame",
            "/foxglove/intruders/C172/location": "foxglove.LocationFix",
            "/foxglove/scene": "foxglove.SceneUpdate",
            "/foxglove/scene/models": "foxglove.SceneUpdate",
        }
        for topic, name in want.items():
            assert schemas.get(topic) == (name, "protobuf", "protobuf"), (topic, schemas.get(topic))

        truth, seps, intr_ned = {}, {}, {}
        for _, ch, m in r.iter_messages(topics=["/own/truth", "/separation", "/intruders/truth"]):
            d = json.loads(m.data)
            if ch.topic == "/own/truth":
                truth[m.log_time] = d
            elif ch.topic == "/separation":
                seps[m.log_time] = d["intruders"]
            else:
                intr_ned[m.log_time] = d["intruders"][0]["pos_ned_m"]

        counts = {}
        own_fix = {}
        trail_lengths = []
        lost_seen = {True: 0, False: 0}
        models = []
        for _, ch, m, msg in r.iter_decoded_messages(topics=list(want)):
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
            t = m.log_time
            if ch.topic == "/foxglove/own/pose":
                assert msg.timestamp.seconds * 10**9 + msg.timestamp.nanos == t
                p = msg.pose.position
                assert (p.x, p.y, p.z) == enu(truth[t]["pos_ned_m"]), (p, truth[t]["pos_ned_m"])
                q = msg.pose.orientation
                assert abs(math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2) - 1) < 1e-9
            elif ch.topic == "/foxglove/own/location":
                own_fix[t] = msg
                assert abs(msg.latitude - truth[t]["lat_deg"]) < 1e-12 and abs(msg.altitude - truth[t]["alt_m"]) < 1e-9
            elif ch.topic == "/foxglove/intruders/C172/location":
                # North of ours by its NED offset (1 deg of latitude ~ 111.2 km here).
                north_m = (msg.latitude - own_fix[t].latitude) * 111_200
                want_n = intr_ned[t][0] - truth[t]["pos_ned_m"][0]
                assert abs(north_m - want_n) < 0.01 * abs(want_n) + 5, (north_m, want_n)
                assert msg.frame_id == "intruder/C172"
            elif ch.topic == "/foxglove/tf":
                tf = {x.child_frame_id: x for x in msg.transforms}
                assert set(tf) == {"own", "own/level", "intruder/C172"}, set(tf)
                lv = tf["own/level"]
                assert (lv.rotation.x, lv.rotation.y, lv.rotation.z, lv.rotation.w) == (0, 0, 0, 1)
                p = lv.translation
                assert (p.x, p.y, p.z) == enu(truth[t]["pos_ned_m"])
            elif ch.topic == "/foxglove/scene/models":
                models.append(t)
                ents = {e.id: e for e in msg.entities}
                assert set(ents) == {"own/model", "intruder/C172/model"}, set(ents)
                for e in ents.values():
                    assert e.frame_locked and len(e.models) == 1
                    mdl = e.models[0]
                    assert mdl.media_type == "model/stl"
                    n = struct.unpack_from("<I", mdl.data, 80)[0]
                    assert n > 100 and len(mdl.data) == 84 + 50 * n, (n, len(mdl.data))
                assert ents["intruder/C172/model"].frame_id == "intruder/C172"
                assert abs(ents["intruder/C172/model"].models[0].scale.x - 1.0) < 1e-9
            elif ch.topic == "/foxglove/scene":
                ents = {e.id: e for e in msg.entities}
                trail = ents["own/trail"].lines[0]
                trail_lengths.append(len(trail.points))
                last = trail.points[-1]
                assert (last.x, last.y, last.z) == enu(truth[t]["pos_ned_m"])
                wc = ents["own/well-clear"]
                assert wc.frame_id == "own/level" and wc.frame_locked
                size = wc.cylinders[0].size
                assert abs(size.x - 2 * 2000 * FT) < 1e-6 and abs(size.z - 2 * 250 * FT) < 1e-6, size
                lost = any(i["horizontal_m"] < 2000 * FT and i["vertical_m"] < 250 * FT for i in seps[t])
                red = wc.cylinders[0].color.r > 0.9
                assert red == lost, (t, red, seps[t])
                lost_seen[lost] += 1
        duration_ns = max(truth) - min(truth)
        assert 10 * duration_ns / 1e9 <= counts["/foxglove/own/pose"] <= 10 * duration_ns / 1e9 + 2, counts
        assert counts["/foxglove/intruders/C172/location"] == counts["/foxglove/own/location"]
        # 1 Hz scene, trail one point longer each time; models every 10 s.
        assert trail_lengths == list(range(1, len(trail_lengths) + 1)), trail_lengths
        assert models == [k * 10**10 for k in range(len(models))], models
        if annotations:
            check_annotations(r, s)
        print(json.dumps({"counts": counts, "well_clear_lost_updates": lost_seen[True]}))


def check_annotations(r, s):
    topics = [ch.topic for ch in s.channels.values()]
    cams = [t.split("/")[2] for t in topics if t.startswith("/camera/") and t.endswith("/annotations")]
    assert cams, topics
    totals = {"annotated_frames": 0, "detection_boxes": 0, "truth_rings": 0}
    for cam in cams:
        for k, v in check_camera(r, cam).items():
            totals[k] += v
    assert totals["detection_boxes"] > 0 and totals["truth_rings"] > 0, totals
    print(json.dumps(totals | {"cameras": len(cams)}))


def check_camera(r, cam):
    """One camera's annotations against its vision results and, where frames were written, its truth."""
    vis, frames = {}, {}
    for _, ch, m in r.iter_messages(topics=[f"/vision/{cam}", "/camera/truth"]):
        d = json.loads(m.data)
        if ch.topic == "/camera/truth":
            frames[m.log_time] = next(x for x in d if x["camera"] == cam)
        else:
            vis[m.log_time] = d
    n, circles, boxes = 0, 0, 0
    for _, ch, m, msg in r.iter_decoded_messages(topics=[f"/camera/{cam}/annotations"]):
        n += 1
        res = vis[m.log_time]
        assert len(msg.points) == len(res["detections"]) + len(res["tracks"])
        boxes += len(res["detections"])
        for det, p in zip(res["detections"], msg.points):
            x0, y0, x1, y1 = det["bbox_px"]
            assert [(q.x, q.y) for q in p.points] == [(x0, y0), (x1 + 1, y0), (x1 + 1, y1 + 1), (x0, y1 + 1)]
        labels = [t.text for t in msg.texts]
        for tr in res["tracks"]:
            assert f"track {tr['id']}" + ("" if tr["confirmed"] else "?") in labels, (labels, tr)
        truth = frames.get(m.log_time)
        if truth is not None:
            visible = [i for i in truth["intruders"] if i["visible"] and i["centroid_px"]]
            assert len(msg.circles) == len(visible), (len(msg.circles), visible)
            for c, i in zip(msg.circles, visible):
                assert abs(c.position.x - (i["centroid_px"][0] + 0.5)) < 1e-9
                assert abs(c.position.y - (i["centroid_px"][1] + 0.5)) < 1e-9
                circles += 1
    assert n == len(vis), (cam, n, len(vis))
    return {"annotated_frames": n, "detection_boxes": boxes, "truth_rings": circles}


def decoder(schema_b64, name):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    while pending:  # dependencies first
        f = pending.pop(0)
        try:
            pool.Add(f)
        except TypeError:
            pending.append(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


async def watch(url, out_path, seconds):
    import websockets

    topics = ["/foxglove/tf", "/foxglove/scene", "/foxglove/scene/models", "/own/truth"]
    got = {t: [] for t in topics}
    times = []
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        info = json.loads(await ws.recv())
        assert info["op"] == "serverInfo" and "time" in info["capabilities"], info
        channels, subs, decoders = {}, {}, {}
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - time.monotonic()))
            except (asyncio.TimeoutError, websockets.ConnectionClosed):
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "advertise":
                    for ch in msg["channels"]:
                        channels[ch["id"]] = ch
                        if ch["topic"] in topics and ch["id"] not in subs.values():
                            sub = len(subs) + 1
                            subs[sub] = ch["id"]
                            if ch["encoding"] == "protobuf":
                                assert ch["schemaEncoding"] == "protobuf", ch
                                decoders[sub] = decoder(ch["schema"], ch["schemaName"])
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": sub, "channelId": ch["id"]}]}))
                continue
            op = frame[0]
            if op == 2:
                times.append(struct.unpack_from("<Q", frame, 1)[0])
            elif op == 1:
                sub, log_time = struct.unpack_from("<IQ", frame, 1)
                payload = frame[13:]
                topic = channels[subs[sub]]["topic"]
                if sub in decoders:
                    decoders[sub].FromString(payload)  # decodes, or raises
                got[topic].append([log_time, payload.hex()])
    with open(out_path, "w") as f:
        json.dump({"topics": got, "times": times, "advertised": sorted(c["topic"] for c in channels.values())}, f)
    print(json.dumps({t: len(v) for t, v in got.items()} | {"times": len(times)}))


def main():
    mode = sys.argv[1]
    if mode == "mcap":
        check_mcap(sys.argv[2], "--annotations" in sys.argv[3:])
    elif mode == "live":
        asyncio.run(watch(sys.argv[2], sys.argv[3], float(sys.argv[4]) if len(sys.argv) > 4 else 30.0))
    else:
        sys.exit(f"unknown mode {mode}")


if __name__ == "__main__":
    main()
