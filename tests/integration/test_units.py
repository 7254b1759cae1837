"""Millimetre input (issue #16): a body in the datasets' millimetres (or in
centimetres) is refused with a named 400 that says so, on /v1/react, the
KServe route, a stream's first pose and `reactgan infer`; "units": "mm"
(or "cm", "m") is accepted, scaled to metres, and the reaction comes back
in the request's units.  Against the real build/reactd."""
import asyncio
import json
import os
import struct
import subprocess

import pytest
import requests
import websockets

from reactd_testlib import reactgan_for_daemon

TIMEOUT = 60
# a person in metres (hh8: torso, head, shoulders, elbows, hands), waving
STAND = [[0, 1.2, 0], [0, 1.65, 0], [0.18, 1.45, 0], [-0.18, 1.45, 0], [0.25, 1.2, 0.1],
         [-0.25, 1.2, 0.1], [0.3, 1.0, 0.3], [-0.3, 1.0, 0.3]]
ACTOR = [[[x + 0.01 * t, y + (0.03 * t if j == 6 else 0), z] for j, (x, y, z) in enumerate(STAND)]
         for t in range(10)]


def pose(joints=8, seed=2):
    return [[1 + x, y, z + 0.05 * seed] for x, y, z in STAND]


def scaled(seq, k):
    return [[[c * k for c in j] for j in p] for p in seq]


def maxdiff(a, b):
    return max(abs(x - y) for p, q in zip(a, b) for u, v in zip(p, q) for x, y in zip(u, v))


def post(d, path, body, status):
    r = requests.post(d.url(path), json=body, timeout=TIMEOUT)
    assert r.status_code == status, r.text
    return r.json()


def test_millimetres_refused_by_name(daemon):
    e = post(daemon, "/v1/react", {"model": "hh8", "actor": scaled(ACTOR, 1000)}, 400)["error"]
    assert e["type"] == "invalid_request"
    assert e["message"].startswith("actor: bone lengths look like millimetres (median "), e
    assert 'send "units": "mm" or divide by 1000' in e["message"]
    e = post(daemon, "/v1/react", {"model": "hh8", "actor": scaled(ACTOR, 100)}, 400)["error"]
    assert e["message"].startswith("actor: bone lengths look like centimetres"), e
    # a seeded model's reactor_start is held to the same
    e = post(daemon, "/v1/react", {"model": "hh8-online", "actor": ACTOR,
                                   "reactor_start": scaled([pose(8, seed=2)], 1000)[0]},
             400)["error"]
    assert e["message"].startswith("reactor_start: bone lengths look like millimetres"), e


@pytest.mark.parametrize("units, k", [("mm", 1000), ("cm", 100), ("m", 1)])
def test_units_accepted_and_answered_in_them(daemon, units, k):
    ref = post(daemon, "/v1/react", {"model": "hh8", "actor": ACTOR}, 200)["reaction"]
    got = post(daemon, "/v1/react", {"model": "hh8", "actor": scaled(ACTOR, k), "units": units},
               200)["reaction"]
    # the same reaction, in the request's units (float rounding of the scaling aside)
    assert maxdiff(scaled(ref, k), got) < 1e-4 * k


def test_units_with_samples_and_seeded(daemon):
    start = pose(8, seed=2)
    body = {"model": "hh8-online", "actor": scaled(ACTOR, 1000), "units": "mm",
            "reactor_start": scaled([start], 1000)[0], "samples": 1}
    got = post(daemon, "/v1/react", body, 200)["reactions"][0]["reaction"]
    ref = post(daemon, "/v1/react", {"model": "hh8-online", "actor": ACTOR,
                                     "reactor_start": start}, 200)["reaction"]
    assert maxdiff(scaled(ref, 1000), got) < 0.1


def test_bad_units(daemon):
    e = post(daemon, "/v1/react", {"actor": ACTOR, "units": "inch"}, 400)["error"]
    assert e["message"] == 'units: expected "m", "cm" or "mm", got "inch"'


def test_kserve_millimetres(daemon):
    a = scaled(ACTOR, 1000)
    body = {"inputs": [{"name": "actor", "datatype": "FP32", "shape": [len(a), 8, 3],
                        "data": a}]}
    r = requests.post(daemon.url("/v2/models/hh8/infer"), json=body, timeout=TIMEOUT)
    assert r.status_code == 400, r.text
    assert "bone lengths look like millimetres" in r.text


def test_stream_first_pose_in_millimetres(daemon):
    async def go():
        async with websockets.connect(f"ws://127.0.0.1:{daemon.port}/v1/stream") as ws:
            await ws.send(json.dumps({"type": "start", "model": "hh8"}))
            assert json.loads(await ws.recv())["type"] == "ready"
            await ws.send(json.dumps({"type": "frame", "pose": scaled(ACTOR, 1000)[0]}))
            err = json.loads(await ws.recv())
            # the session waits for a usable first pose
            await ws.send(json.dumps({"type": "frame", "pose": ACTOR[0]}))
            ok = json.loads(await ws.recv())
            return err, ok
    err, ok = asyncio.run(asyncio.wait_for(go(), TIMEOUT))
    assert err["type"] == "error" and err["error"]["code"] == 400
    assert err["error"]["message"].startswith("pose: bone lengths look like millimetres"), err
    assert ok["type"] == "reaction" and ok["t"] == 0


def stream_poses(d, model, poses, start=None, **kw):
    """One session: the reactions to poses (json, or f32 with encoding)."""
    async def go():
        async with websockets.connect(f"ws://127.0.0.1:{d.port}/v1/stream") as ws:
            msg = {"type": "start", "model": model, **kw}
            if start is not None:
                msg["reactor_start"] = start
            await ws.send(json.dumps(msg))
            ready = json.loads(await ws.recv())
            assert ready["type"] == "ready", ready
            out = []
            for p in poses:
                if kw.get("encoding") == "f32":
                    v = [c for j in p for c in j]
                    await ws.send(struct.pack("<%df" % len(v), *v))
                    b = await ws.recv()
                    f = struct.unpack("<%df" % (len(b) // 4), b)
                    out.append([list(f[i:i + 3]) for i in range(0, len(f), 3)])
                else:
                    await ws.send(json.dumps({"type": "frame", "pose": p}))
                    out.append(json.loads(await ws.recv())["pose"])
            return ready, out
    return asyncio.run(asyncio.wait_for(go(), TIMEOUT))


@pytest.mark.parametrize("encoding", ["json", "f32"])
def test_stream_units(daemon, encoding):
    start = pose(8, seed=2)
    _, ref = stream_poses(daemon, "hh8-online", ACTOR[:5], start=start, encoding=encoding)
    ready, got = stream_poses(daemon, "hh8-online", scaled(ACTOR[:5], 1000),
                              start=scaled([start], 1000)[0], units="mm", encoding=encoding)
    assert ready["units"] == "mm"
    assert maxdiff(scaled(ref, 1000), got) < 0.5  # float32 in and out, in millimetres


def test_reactgan_infer_units(models_dir, tmp_path, daemon):
    model = os.path.join(models_dir, "hh8.safetensors")
    req = tmp_path / "mm.json"
    req.write_text(json.dumps({"model": "hh8", "actor": scaled(ACTOR, 1000)}))
    p = subprocess.run([reactgan_for_daemon(), "infer", "-m", model, "-i", str(req)],
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert p.returncode == 1 and "bone lengths look like millimetres" in p.stderr, p.stderr
    body = {"model": "hh8", "actor": scaled(ACTOR, 1000), "units": "mm"}
    req.write_text(json.dumps(body))
    p = subprocess.run([reactgan_for_daemon(), "infer", "-m", model, "-i", str(req)],
                       capture_output=True, timeout=TIMEOUT)
    assert p.returncode == 0, p.stderr
    # the daemon's bytes, as for every other request
    assert p.stdout == requests.post(daemon.url("/v1/react"), json=body, timeout=TIMEOUT).content
