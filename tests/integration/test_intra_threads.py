"""--intra-threads 2 (rg_workspace_set_intra_threads, docs/performance.md
"Step 4"): the real build/reactd started with it answers every request byte
for byte as the same daemon at --intra-threads 1 does -- the shipped paper-
size models (offline zero start, causal seeded, noise with seeds) and the
small test models, f32, bf16 and int8, one request at a time and several at once
(each pooled workspace has its own helper thread); --help lists the flag
with its default, REACTD_INTRA_THREADS is its twin, a bad value is a named
error, and reactgan infer gives the same file at 1 and 2.  That the split
is exact on every kernel variant and batch shape is tests/unit/
test_intra.c's."""
import math
import os
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import requests

from reactd_testlib import Daemon, make_models, reactd_bin

ROOT = Path(__file__).resolve().parents[2]
TOOL = Path(os.environ.get("REACTGAN", ROOT / "build" / "reactgan"))
WEIGHTS = ROOT / "model" / "weights"
SHIPPED = ("hh8", "hh8-online", "hh8-sampled")


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """The small test models plus copies of the shipped paper-size ones."""
    d = Path(make_models(tmp_path_factory.mktemp("models")))
    for name in SHIPPED:
        shutil.copy(WEIGHTS / f"{name}.safetensors", d / f"intra-{name}.safetensors")
    return str(d)


def actor(joints, frames, phase):
    return [[[0.3 * math.sin(0.7 * j + phase) + 0.02 * t * (j % 3 == 0),
              1.0 + 0.1 * math.cos(0.2 * t + j + phase),
              0.2 * math.sin(0.3 * t + phase) + 0.05 * j] for j in range(joints)]
            for t in range(frames)]


def requests_for(models_json):
    """A few requests per model: two lengths, classes and attention, and for
    a noise model two seeds."""
    out = []
    for m in models_json:
        for k, frames in enumerate((40, 23)):
            req = {"model": m["name"], "actor": actor(m["joints"], frames, 0.4 * k),
                   "return": ["classes", "attention"]}
            if m["start"] == "seeded":
                req["reactor_start"] = actor(m["joints"], 1, 1.0 + k)[0]
            out.append(req)
            if "sampled" in m["name"]:
                out.append(dict(req, seed=7 + k))
    return out


def answers(d, reqs, parallel):
    def one(req):
        r = requests.post(d.url("/v1/react"), json=req, timeout=60)
        assert r.status_code == 200, r.text
        return r.content
    if parallel == 1:
        return [one(q) for q in reqs]
    with ThreadPoolExecutor(parallel) as ex:
        return list(ex.map(one, reqs * 2))[:len(reqs)]


@pytest.mark.parametrize("precision", ["f32", "bf16", "int8"])
def test_daemon_intra2_answers_byte_for_byte(models, tmp_path, precision):
    got = {}
    for n in (1, 2):
        d = Daemon(["--models", models, "--threads", "3", "--precision", precision,
                    "--intra-threads", str(n)], tmp_path / f"reactd-{n}.log").wait_ready()
        try:
            ms = requests.get(d.url("/v1/models"), timeout=10).json()["models"]
            assert {f"intra-{s}" for s in SHIPPED} <= {m["name"] for m in ms}
            reqs = requests_for(ms)
            got[n] = (answers(d, reqs, 1), answers(d, reqs, 3))
        finally:
            d.stop()
        assert f"intra-threads {n}" in (tmp_path / f"reactd-{n}.log").read_text()
    (one_seq, one_par), (two_seq, two_par) = got[1], got[2]
    assert len(one_seq) >= 2 * 6
    assert one_seq == one_par, "intra-threads 1 is not deterministic across concurrency"
    for i, (a, b) in enumerate(zip(one_seq, two_seq)):
        assert a == b, f"request {i}: intra-threads 2 answered differently"
    assert two_par == two_seq, "intra-threads 2 under concurrent requests differs"


def test_daemon_intra_env_help_and_errors(models, tmp_path):
    p = subprocess.run([reactd_bin(), "--help"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "--intra-threads 1|2" in p.stdout
    assert "env REACTD_INTRA_THREADS, default 1" in p.stdout
    for how, args, env in (("flag", ["--intra-threads", "3"], {}),
                           ("env", [], {"REACTD_INTRA_THREADS": "0"})):
        p = subprocess.run([reactd_bin(), "--port", "0", "--models", models, *args],
                           capture_output=True, text=True, timeout=60,
                           env={**os.environ, **env})
        name = "--intra-threads" if how == "flag" else "REACTD_INTRA_THREADS"
        assert p.returncode == 2 and f"reactd: {name}: expected an integer in [1, 2]" in p.stderr
    d = Daemon(["--models", models], tmp_path / "env.log",
               env={"REACTD_INTRA_THREADS": "2"}).wait_ready()
    try:
        r = requests.post(d.url("/v1/react"), json={"model": "hh8", "actor": actor(8, 10, 0)},
                          timeout=30)
        assert r.status_code == 200, r.text
    finally:
        d.stop()
    assert "intra-threads 2" in (tmp_path / "env.log").read_text()


@pytest.mark.parametrize("precision", ["f32", "bf16", "int8"])
def test_reactgan_infer_intra2_same_file(tmp_path, precision):
    req = tmp_path / "req.json"
    req.write_text('{"actor": %s, "reactor_start": %s, "return": ["classes", "attention"]}'
                   % (actor(8, 40, 0.2), actor(8, 1, 2.0)[0]))
    outs = []
    for n in (1, 2):
        out = tmp_path / f"out-{n}.json"
        p = subprocess.run([str(TOOL), "infer", "-m", str(WEIGHTS / "hh8-online.safetensors"),
                            "-i", str(req), "-o", str(out), "--precision", precision,
                            "--intra-threads", str(n)], capture_output=True, text=True,
                           timeout=60)
        assert p.returncode == 0, p.stderr
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    p = subprocess.run([str(TOOL), "infer", "-m", str(WEIGHTS / "hh8.safetensors"),
                        "--intra-threads", "4"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "reactgan: --intra-threads 4: expected an integer in 1..2" in p.stderr
