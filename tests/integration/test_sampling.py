"""Sampling a noise model through the API (issue #16): POST /v1/react's
"samples" and "seed", the stream start's "seed", the noise size in
/v1/models, `reactgan init --noise` and `reactgan infer --samples --seed`,
against the real build/reactd with a small noise model made by
`reactgan init --noise 8` in the test."""
import asyncio
import json
import os
import subprocess

import pytest
import requests
import websockets

from reactd_testlib import actor, make_model, reactgan_for_daemon

TIMEOUT = 60
ACTOR = actor(12, seed=3)


@pytest.fixture(scope="module")
def noise_models(tmp_path_factory):
    d = tmp_path_factory.mktemp("noise-models")
    make_model(d / "hh8.safetensors", "--skeleton", "hh8", seed=1)  # no noise
    make_model(d / "hh8-noise.safetensors", "--skeleton", "hh8", "--noise", "8", seed=4)
    make_model(d / "hh8-noise-online.safetensors", "--skeleton", "hh8", "--noise", "8",
               "--causal", "--start", "seeded", seed=5)
    return str(d)


@pytest.fixture(scope="module")
def nd(start_daemon, noise_models):
    return start_daemon(["--models", noise_models, "--threads", "4"])


def react(d, body, status=200):
    r = requests.post(d.url("/v1/react"), json=body, timeout=TIMEOUT)
    assert r.status_code == status, r.text
    return r


def test_models_list_noise(nd):
    ms = {m["name"]: m for m in requests.get(nd.url("/v1/models"), timeout=TIMEOUT).json()["models"]}
    assert ms["hh8"]["noise"] == 0
    assert ms["hh8-noise"]["noise"] == 8
    assert requests.get(nd.url("/v1/models/hh8-noise"), timeout=TIMEOUT).json()["noise"] == 8


def test_samples_differ_and_repeat(nd):
    body = {"model": "hh8-noise", "actor": ACTOR, "samples": 3, "seed": 11,
            "return": ["classes"]}
    a = react(nd, body)
    d = a.json()
    assert d["samples"] == 3 and d["seed"] == 11 and "reaction" not in d
    assert [s["seed"] for s in d["reactions"]] == [11, 12, 13]
    for s in d["reactions"]:
        assert len(s["reaction"]) == 12 and len(s["reaction"][0]) == 8
        assert abs(sum(s["classes"]["probabilities"]) - 1) < 1e-4 and 0 <= s["realism"] <= 1
    r = [s["reaction"] for s in d["reactions"]]
    assert r[0] != r[1] and r[1] != r[2] and r[0] != r[2], "three draws gave equal reactions"
    # the same request, the same bytes; sample i is the one-reaction answer of seed + i
    assert react(nd, body).content == a.content
    one = react(nd, {"model": "hh8-noise", "actor": ACTOR, "seed": 12}).json()
    assert one["reaction"] == r[1] and "reactions" not in one


def test_seed_default_is_the_mean(nd):
    """No seed is seed 0, z = 0: what a request without either key gets."""
    plain = react(nd, {"model": "hh8-noise", "actor": ACTOR}).json()["reaction"]
    assert react(nd, {"model": "hh8-noise", "actor": ACTOR, "seed": 0}).json()["reaction"] == plain
    first = react(nd, {"model": "hh8-noise", "actor": ACTOR, "samples": 2}).json()
    assert first["seed"] == 0 and first["reactions"][0]["reaction"] == plain
    assert first["reactions"][1]["reaction"] != plain


def test_model_without_noise(nd):
    # one sample and any seed are fine: the seed changes nothing there
    a = react(nd, {"model": "hh8", "actor": ACTOR}).json()["reaction"]
    assert react(nd, {"model": "hh8", "actor": ACTOR, "seed": 99}).json()["reaction"] == a
    assert react(nd, {"model": "hh8", "actor": ACTOR, "samples": 1}).json()["reactions"][0][
        "reaction"] == a
    e = react(nd, {"model": "hh8", "actor": ACTOR, "samples": 2}, 400).json()["error"]
    assert e["type"] == "invalid_request"
    assert e["message"].startswith("samples: model hh8 has no noise input"), e


@pytest.mark.parametrize("extra, msg", [
    ({"samples": 17}, "samples: 17 is more than the limit of 16 reactions a request"),
    ({"samples": 0}, "samples: expected an integer from 1 to 16, got 0"),
    ({"seed": -3}, "seed: expected an integer from 0 to 9007199254740991, got -3"),
    ({"seed": "7"}, "seed: expected an integer from 0 to 9007199254740991, got a string"),
])
def test_bad_fields(nd, extra, msg):
    e = react(nd, {"model": "hh8-noise", "actor": ACTOR, **extra}, 400).json()["error"]
    assert e == {"code": 400, "type": "invalid_request", "message": msg}


def test_samples_of_attention_bounded(nd):
    """Attention is T x T a sample: no more of it in one answer than one
    request of --max-frames (1024) frames holds."""
    long = actor(300, seed=9)
    e = react(nd, {"model": "hh8-noise", "actor": long, "samples": 16,
                   "return": ["attention"]}, 413).json()["error"]
    assert e["message"].startswith("samples: 16 samples of 300 x 300 attention weights are more "
                                   "than the 1024 x 1024 of one request"), e
    d = react(nd, {"model": "hh8-noise", "actor": long, "samples": 16}).json()
    assert len(d["reactions"]) == 16


def test_reactgan_same_bytes(nd, noise_models, tmp_path):
    """`reactgan infer --samples --seed` answers the daemon's bytes."""
    body = {"model": "hh8-noise", "actor": ACTOR, "samples": 4, "seed": 5,
            "return": ["classes", "attention"]}
    want = react(nd, body).content
    req = tmp_path / "req.json"
    req.write_text(json.dumps({"model": "hh8-noise", "actor": ACTOR,
                               "return": ["classes", "attention"]}))
    model = os.path.join(noise_models, "hh8-noise.safetensors")
    p = subprocess.run([reactgan_for_daemon(), "infer", "-m", model, "-i", str(req),
                        "--samples", "4", "--seed", "5"], capture_output=True, timeout=TIMEOUT)
    assert p.returncode == 0, p.stderr
    assert p.stdout == want
    # the request's own fields, without the flags
    req.write_text(json.dumps(body))
    p = subprocess.run([reactgan_for_daemon(), "infer", "-m", model, "-i", str(req)],
                       capture_output=True, timeout=TIMEOUT)
    assert p.returncode == 0 and p.stdout == want, p.stderr
    p = subprocess.run([reactgan_for_daemon(), "infer", "-m",
                        os.path.join(noise_models, "hh8.safetensors"), "-i", str(req)],
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert p.returncode == 1 and "the request's \"samples\" 4: " in p.stderr and \
        "has no noise input" in p.stderr, p.stderr  # the body's field is named, not a flag
    p = subprocess.run([reactgan_for_daemon(), "infer", "-m",
                        os.path.join(noise_models, "hh8.safetensors"), "-i", str(req),
                        "--samples", "3"], capture_output=True, text=True, timeout=TIMEOUT)
    assert p.returncode == 1 and "--samples 3: " in p.stderr, p.stderr


def test_batched_samples(start_daemon, noise_models):
    """With --batch-max the seeds reach the batched call: the same answer,
    up to float rounding, as the unbatched daemon's."""
    d = start_daemon(["--models", noise_models, "--threads", "4", "--batch-max", "4",
                      "--batch-delay-us", "2000"])
    body = {"model": "hh8-noise", "actor": ACTOR, "samples": 3, "seed": 21}
    got = react(d, body).json()["reactions"]
    ref = [react(d, {"model": "hh8-noise", "actor": ACTOR, "seed": 21 + i}).json()["reaction"]
           for i in range(3)]
    for g, r in zip(got, ref):
        assert max(abs(a - b) for fa, fb in zip(g["reaction"], r) for ja, jb in zip(fa, fb)
                   for a, b in zip(ja, jb)) < 1e-5
    assert got[0]["reaction"] != got[1]["reaction"]


def stream(d, seed=None):
    async def go():
        async with websockets.connect(f"ws://127.0.0.1:{d.port}/v1/stream") as ws:
            start = {"type": "start", "model": "hh8-noise-online", "reactor_start": ACTOR[0]}
            if seed is not None:
                start["seed"] = seed
            await ws.send(json.dumps(start))
            ready = json.loads(await ws.recv())
            out = []
            for p in ACTOR[:6]:
                await ws.send(json.dumps({"type": "frame", "pose": p}))
                out.append(json.loads(await ws.recv()))
            await ws.send(json.dumps({"type": "end"}))
            await ws.recv()
            return ready, [m["pose"] for m in out]
    return asyncio.run(asyncio.wait_for(go(), TIMEOUT))


def test_stream_seed(nd):
    ready, a = stream(nd, 77)
    assert ready["type"] == "ready" and ready["noise"] == 8 and ready["seed"] == 77
    assert stream(nd, 77)[1] == a, "the same seed streams the same reaction"
    ready0, z = stream(nd)
    assert ready0["seed"] == 0 and z != a
    assert stream(nd, 0)[1] == z

    async def bad():
        async with websockets.connect(f"ws://127.0.0.1:{nd.port}/v1/stream") as ws:
            await ws.send(json.dumps({"type": "start", "model": "hh8-noise-online",
                                      "reactor_start": ACTOR[0], "seed": 1.5}))
            return json.loads(await ws.recv())
    m = asyncio.run(asyncio.wait_for(bad(), TIMEOUT))
    assert m["type"] == "error" and m["error"]["message"] == \
        "seed: expected an integer from 0 to 9007199254740991, got 1.5", m
