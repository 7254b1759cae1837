"""Parity of the C tool with the independent PyTorch reference.

A model file written by tests/ref/reactgan_ref.py, which follows docs/model.md
only, must give the same numbers in `build/reactgan infer` (float32) as in the
reference (float64), to ~1e-4.  The tests fail when the tool is missing;
REACT_SKIP_PEER=1 skips them instead.  REACTGAN_TOOL=path tests another tool
with the same command line (e.g. `reactgan_ref.py infer --float32`)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, "tests", "ref"))
import reactgan_ref as R  # noqa: E402

TOOL = os.environ.get("REACTGAN_TOOL") or os.path.join(REPO, "build", "reactgan")
ATOL = 1e-4

COMBOS = [(s, a, st) for s in ("hh8", "sbu15") for a in ("offline", "causal")
          for st in ("zero", "seeded")]


def need_tool():
    """The tool's path; fails (skips only with REACT_SKIP_PEER=1) if missing."""
    if os.environ.get("REACT_SKIP_PEER") == "1":
        pytest.skip("REACT_SKIP_PEER=1")
    if not os.access(TOOL, os.X_OK):
        pytest.fail(f"{TOOL} not built (set REACT_SKIP_PEER=1 to skip)")
    return TOOL


def run_infer(case, extra=()):
    """Run `reactgan infer` on a case directory; the parsed response."""
    out = os.path.join(case, "out.json")
    cmd = [need_tool(), "infer", "-m", os.path.join(case, "model.safetensors"),
           "-i", os.path.join(case, "request.json"), "-o", out, *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"{' '.join(cmd)}: rc {proc.returncode}\n{proc.stderr}"
    with open(out) as f:
        return json.load(f)


def assert_close(got, want, what):
    got, want = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
    assert got.shape == want.shape, f"{what}: shape {got.shape}, expected {want.shape}"
    err = np.abs(got - want)
    worst = np.unravel_index(int(np.argmax(err)), err.shape) if err.size else ()
    assert err.size == 0 or err.max() <= ATOL, \
        f"{what}: max error {err.max():.3g} at {worst}: {got[worst]} vs {want[worst]}"


def assert_response(got, want):
    """Compare a C response to the reference's docs/api.md response."""
    assert got["frames"] == want["frames"] and got["joints"] == want["joints"]
    assert_close(got["reaction"], want["reaction"], "reaction")
    assert got["classes"]["labels"] == want["classes"]["labels"]
    assert_close(got["classes"]["probabilities"], want["classes"]["probabilities"],
                 "probabilities")
    assert_close(got["realism"], want["realism"], "realism")
    assert_close(got["attention"], want["attention"], "attention")
    probs = sorted(want["classes"]["probabilities"][:-1])
    if probs[-1] - probs[-2] > 1e-3:  # a near tie may flip in float32
        assert got["classes"]["predicted"] == want["classes"]["predicted"]


@pytest.mark.parametrize("skeleton,attention,start", COMBOS)
def test_parity(tmp_path, skeleton, attention, start):
    need_tool()
    seed = 100 + COMBOS.index((skeleton, attention, start))
    R.make_case(str(tmp_path), skeleton, attention=attention, start=start,
                frames=40, seed=seed)
    with open(tmp_path / "expected.json") as f:
        want = json.load(f)
    assert_response(run_infer(str(tmp_path)), want)


@pytest.mark.parametrize("skeleton,start", [("hh8", "zero"), ("sbu15", "seeded")])
def test_causal_flag_on_offline_model(tmp_path, skeleton, start):
    need_tool()
    model = R.make_case(str(tmp_path), skeleton, attention="offline", start=start,
                        frames=40, seed=200 + len(skeleton))
    with open(tmp_path / "request.json") as f:
        req = json.load(f)
    seed_pose = req.get("reactor_start")
    result = R.react(model, np.array(req["actor"]),
                     None if seed_pose is None else np.array(seed_pose), causal=True)
    want = R.response_json(model, result)
    got = run_infer(str(tmp_path), ["--causal"])
    assert_response(got, want)
    att = np.asarray(got["attention"])
    assert np.all(att[np.triu_indices(len(att), 1)] == 0.0)


def check_extension_case(tmp_path, skeleton, attention, start, output, skip):
    """A case written by the peer with these extensions; reactgan infer gives
    its expected response.  Returns the expected response."""
    need_tool()
    R.make_case(str(tmp_path), skeleton, attention=attention, start=start, frames=40,
                seed=(400 if skip else 300) + len(skeleton), output=output, skip=skip)
    with open(tmp_path / "expected.json") as f:
        want = json.load(f)
    assert_response(run_infer(str(tmp_path)), want)
    return want


@pytest.mark.parametrize("skeleton,attention,start,output",
                         [("hh8", "offline", "seeded", "residual"),
                          ("sbu15", "causal", "zero", "residual"),
                          ("hh8", "causal", "seeded", "anchored"),
                          ("sbu15", "offline", "seeded", "anchored")])
def test_parity_output_extensions(tmp_path, skeleton, attention, start, output):
    """The project's "output" extensions (residual, anchored), written by the peer."""
    check_extension_case(tmp_path, skeleton, attention, start, output, skip=False)


@pytest.mark.parametrize("skeleton,attention,start,output",
                         [("hh8", "offline", "seeded", "residual"),
                          ("hh8", "causal", "seeded", "residual"),
                          ("sbu15", "offline", "seeded", "anchored"),
                          ("hh8", "offline", "zero", "absolute")])
def test_parity_actor_skip(tmp_path, skeleton, attention, start, output):
    """The "skip" extension (the actor's motion into the pose, docs/model.md
    §3.5), written by the peer with random S."""
    want = check_extension_case(tmp_path, skeleton, attention, start, output, skip=True)
    model = R.Model.load(str(tmp_path / "model.safetensors"))
    assert model.skip and float(model.gen.out_weight_skip.abs().max()) > 0.1
    # the same file without its skip answers differently: S is used
    tensors, meta = R.load_safetensors(str(tmp_path / "model.safetensors"))
    plain = R.Model.from_tensors(tensors, {k: v for k, v in meta.items() if k != "skip"})
    with open(tmp_path / "request.json") as f:
        req = json.load(f)
    seed = req.get("reactor_start")
    other = R.react(plain, np.array(req["actor"]), None if seed is None else np.array(seed))
    assert np.abs(np.asarray(other["reaction"]) - np.asarray(want["reaction"])).max() > 1e-3


@pytest.mark.parametrize("skeleton,attention,start,output",
                         [("hh8", "offline", "seeded", "residual"),
                          ("hh8", "causal", "seeded", "residual"),
                          ("sbu15", "offline", "seeded", "anchored")])
def test_parity_actor_skip_median(tmp_path, skeleton, attention, start, output):
    """The skip through its 3-frame median (metadata skip = actor-median3),
    written by the peer; the same file read as a plain skip answers
    differently, so the median is applied."""
    want = check_extension_case(tmp_path, skeleton, attention, start, output,
                                skip="actor-median3")
    tensors, meta = R.load_safetensors(str(tmp_path / "model.safetensors"))
    assert meta["skip"] == "actor-median3"
    plain = R.Model.from_tensors(tensors, {**meta, "skip": "actor"})
    with open(tmp_path / "request.json") as f:
        req = json.load(f)
    seed = req.get("reactor_start")
    other = R.react(plain, np.array(req["actor"]), None if seed is None else np.array(seed))
    assert np.abs(np.asarray(other["reaction"]) - np.asarray(want["reaction"])).max() > 1e-4


@pytest.mark.parametrize("skeleton,attention,start", [("hh8", "offline", "zero"),
                                                      ("sbu15", "causal", "seeded")])
def test_parity_disc_velocity(tmp_path, skeleton, attention, start):
    """D reading the velocity too (metadata disc_input = pose+velocity, the
    peer's D reads [x_t, x_t - x_{t-1}] through one input weight [W_ih |
    W_vel]): the class probabilities and realism agree; the same file read
    with the paper's D answers differently, so the velocity is read."""
    need_tool()
    R.make_case(str(tmp_path), skeleton, attention=attention, start=start, frames=40,
                seed=500 + len(skeleton), disc_velocity=True)
    with open(tmp_path / "expected.json") as f:
        want = json.load(f)
    assert_response(run_infer(str(tmp_path)), want)
    tensors, meta = R.load_safetensors(str(tmp_path / "model.safetensors"))
    assert meta["disc_input"] == "pose+velocity" and "disc.bwd.weight_vel" in tensors
    plain = R.Model.from_tensors(tensors, {k: v for k, v in meta.items() if k != "disc_input"})
    with open(tmp_path / "request.json") as f:
        req = json.load(f)
    seed = req.get("reactor_start")
    other = R.response_json(plain, R.react(plain, np.array(req["actor"]),
                                           None if seed is None else np.array(seed)))
    assert np.abs(np.asarray(other["classes"]["probabilities"]) -
                  np.asarray(want["classes"]["probabilities"])).max() > 1e-3


@pytest.mark.parametrize("skeleton,attention", [("hh8", "offline"), ("sbu15", "causal")])
def test_parity_preroll(tmp_path, skeleton, attention):
    """A zero-start model with a pre-roll (metadata preroll = 3: the peer runs
    three copies of the first actor frame first, drops them, adds their
    attention to frame 0's and lets D judge the shown frames): reactions,
    classes and attention agree, and differ from the same file without it."""
    need_tool()
    R.make_case(str(tmp_path), skeleton, attention=attention, start="zero", frames=40,
                seed=600 + len(skeleton), preroll=3)
    with open(tmp_path / "expected.json") as f:
        want = json.load(f)
    got = run_infer(str(tmp_path))
    assert_response(got, want)
    assert np.allclose(np.asarray(got["attention"]).sum(axis=1), 1, atol=1e-5)
    tensors, meta = R.load_safetensors(str(tmp_path / "model.safetensors"))
    assert meta["preroll"] == "3"
    plain = R.Model.from_tensors(tensors, {k: v for k, v in meta.items() if k != "preroll"})
    with open(tmp_path / "request.json") as f:
        req = json.load(f)
    other = R.react(plain, np.array(req["actor"]))
    assert np.abs(np.asarray(other["reaction"]) - np.asarray(want["reaction"])).max() > 1e-3
