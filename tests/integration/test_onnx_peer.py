"""The ONNX Runtime peer computes what the C model computes.

tests/ref/export_onnx.py exports a random model's generator (T = 40, opset
13); tests/bench/onnx/ort_peer.js runs it with npm's onnxruntime-node on the
actor features the reference prepares (canonical frame, standardization), and
the reaction it gives back (unstandardized, back in the world frame) and its
attention must match `build/reactgan infer` at 1e-4, as the PyTorch peer does
(test_peer_parity.py).  Skipped, with the reason, only where node or the
onnxruntime-node package is absent (npm ci in tests/bench/onnx, or
`make onnx-peer`, installs it; CI does); the tool missing is a failure."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, "tests", "ref"))
import reactgan_ref as R  # noqa: E402
import export_onnx  # noqa: E402

TOOL = os.environ.get("REACTGAN_TOOL") or os.path.join(REPO, "build", "reactgan")
ORT_DIR = os.path.join(REPO, "tests", "bench", "onnx")
ORT_PEER = os.path.join(ORT_DIR, "ort_peer.js")
ATOL = 1e-4
T = 40

# One of each attention mode and start, over both skeletons.
COMBOS = [("hh8", "offline", "zero"), ("sbu15", "causal", "seeded")]


@pytest.fixture(scope="module")
def node():
    exe = shutil.which("node")
    if not exe:
        pytest.skip("node not installed (apt-get install nodejs npm)")
    if not os.path.isdir(os.path.join(ORT_DIR, "node_modules", "onnxruntime-node")):
        npm = shutil.which("npm")
        if npm:  # as tests/browser/run.sh does for playwright-core
            subprocess.run([npm, "ci", "--ignore-scripts", "--no-audit", "--no-fund",
                            "--loglevel=error"], cwd=ORT_DIR, capture_output=True, timeout=600)
        if not os.path.isdir(os.path.join(ORT_DIR, "node_modules", "onnxruntime-node")):
            pytest.skip("onnxruntime-node not installed (make onnx-peer, or npm ci "
                        "--ignore-scripts in tests/bench/onnx)")
    return exe


def c_infer(case):
    if not os.access(TOOL, os.X_OK):
        pytest.fail(f"{TOOL} not built")
    out = os.path.join(case, "out.json")
    cmd = [TOOL, "infer", "-m", os.path.join(case, "model.safetensors"),
           "-i", os.path.join(case, "request.json"), "-o", out]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"{' '.join(cmd)}: rc {proc.returncode}\n{proc.stderr}"
    with open(out) as f:
        return json.load(f)


def ort_react(node, model, onnx_path, case, actor, seed_pose):
    """reactgan_ref.react's pre- and post-processing around the ONNX graph."""
    skel, norm = model.skel, model.norm
    J, D = skel.n_joints, model.gen.D
    o, rot = R.canonical_frame(skel, actor[0])
    a = norm.std_a(torch.tensor(R.to_canonical(actor, o, rot).reshape(1, T, -1),
                                dtype=torch.float32))
    x0 = torch.zeros(1, D)
    if seed_pose is not None:
        x0 = norm.std_b(torch.tensor(R.to_canonical(seed_pose, o, rot).reshape(1, -1),
                                     dtype=torch.float32))
    inp, outp = os.path.join(case, "ort_in.json"), os.path.join(case, "ort_out.json")
    with open(inp, "w") as f:
        json.dump({"B": 1, "T": T, "D": D, "actor": a.flatten().tolist(),
                   "x0": x0.flatten().tolist()}, f)
    proc = subprocess.run([node, ORT_PEER, "infer", onnx_path, inp, outp],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"ort_peer.js infer: rc {proc.returncode}\n{proc.stderr}"
    with open(outp) as f:
        got = json.load(f)
    x_hat = torch.tensor(got["reaction"], dtype=torch.float32).reshape(1, T, D)
    pose = norm.unstd_b(x_hat)[0].reshape(T, J, 3).double().numpy()
    return R.from_canonical(pose, o, rot), np.array(got["attention"]).reshape(T, T)


def assert_close(got, want, what):
    got, want = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
    assert got.shape == want.shape, f"{what}: shape {got.shape}, expected {want.shape}"
    err = np.abs(got - want)
    print(f"{what}: max |ONNX Runtime - C| {err.max():.3g}")
    assert err.max() <= ATOL, f"{what}: max error {err.max():.3g}"


_CASES = {}


def exported(tmp_path_factory, combo):
    """The case directory, model and .onnx of one combo, made once (an export
    of the 40 unrolled steps takes tens of seconds)."""
    if combo not in _CASES:
        case = str(tmp_path_factory.mktemp("onnx"))
        skeleton, attention, start = combo
        R.make_case(case, skeleton, attention=attention, start=start, frames=T,
                    seed=300 + COMBOS.index(combo))
        onnx_path = os.path.join(case, "model.onnx")
        model = export_onnx.export(os.path.join(case, "model.safetensors"), onnx_path, T)
        _CASES[combo] = (case, model, onnx_path)
    return _CASES[combo]


@pytest.mark.parametrize("skeleton,attention,start", COMBOS)
def test_onnx_matches_c(tmp_path_factory, node, skeleton, attention, start):
    case, model, onnx_path = exported(tmp_path_factory, (skeleton, attention, start))
    with open(os.path.join(case, "request.json")) as f:
        req = json.load(f)
    seed = req.get("reactor_start")
    reaction, attention_map = ort_react(node, model, onnx_path, case,
                                        np.array(req["actor"], dtype=np.float64),
                                        None if seed is None else np.array(seed))
    want = c_infer(case)
    assert_close(reaction, want["reaction"], "reaction")
    assert_close(attention_map, want["attention"], "attention")


def test_ort_peer_rejects_bad_input(tmp_path, tmp_path_factory, node):
    """A request of the wrong length is a named error, not a crash."""
    onnx_path = exported(tmp_path_factory, COMBOS[0])[2]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"B": 1, "T": T, "D": 24, "actor": [0.0] * 5, "x0": [0.0] * 24}))
    proc = subprocess.run([node, ORT_PEER, "infer", onnx_path, str(bad), str(tmp_path / "o.json")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1 and "wrong length" in proc.stderr
