"""Self-tests of the PyTorch reference (reactgan_ref.py) against docs/model.md,
independent of the C implementation.  Run: /usr/bin/python3 -m pytest -q tests/ref"""
import json
import math
import struct

import numpy as np
import pytest
import torch

import reactgan_ref as R

HH8 = R.SKELETONS["hh8"]
SBU = R.SKELETONS["sbu15"]


def small_model(skel=HH8, attention="offline", start="zero", seed=1):
    classes = R.DEFAULT_CLASSES[skel.name]
    return R.Model(skel, classes, 6, 5, 7, 4, attention, start).randomize(seed)


def actor(skel=HH8, frames=20, seed=2):
    return R.make_request(skel.name, frames, 30, np.random.default_rng(seed), False)[0]


def std_actor(model, a):
    o, rot = R.canonical_frame(model.skel, a[0])
    x = torch.tensor(R.to_canonical(a, o, rot).reshape(1, len(a), -1))
    return model.norm.std_a(x)

# ------------------------------------------------------------ §1 skeletons


@pytest.mark.parametrize("skel", [HH8, SBU])
def test_skeleton_consistent(skel):
    joints = sorted(j for p in skel.parts for j in p)
    assert joints == list(range(skel.n_joints))
    assert all(0 <= a < skel.n_joints and 0 <= b < skel.n_joints for a, b in skel.bones)
    assert len(skel.bones) == skel.n_joints - 1  # a tree
    assert R.Skeleton.from_json(skel.to_json()) == skel
    assert skel.joints[skel.facing[0]].endswith("_l")
    assert skel.joints[skel.facing[1]].endswith("_r")

# ------------------------------------------------------- §2 canonical frame


@pytest.mark.parametrize("skel", [HH8, SBU])
@pytest.mark.parametrize("psi", [0.0, 0.7, 2.5, -2.0, math.pi])
def test_canonical_frame_constructed_pose(skel, psi):
    # The rest pose faces +z with its left side at +x; place it in the world
    # with a yaw psi and an offset: the canonical frame must undo exactly that.
    rest = np.array(R._REST[skel.name])
    offset = np.array([0.4, -0.2, 1.3])
    world = rest @ R.yaw_matrix(psi).T + offset
    o, rot = R.canonical_frame(skel, world)
    canon = R.to_canonical(world, o, rot)
    np.testing.assert_allclose(canon[skel.root], 0, atol=1e-12)
    np.testing.assert_allclose(canon, rest - rest[skel.root], atol=1e-12)
    # A's facing direction (the world image of +z) maps to +z.
    facing_world = R.yaw_matrix(psi) @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(rot @ facing_world, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)


def test_canonical_inverse_round_trip():
    rng = np.random.default_rng(5)
    pts = rng.normal(size=(30, 8, 3))
    o, rot = R.canonical_frame(HH8, pts[0])
    back = R.from_canonical(R.to_canonical(pts, o, rot), o, rot)
    np.testing.assert_allclose(back, pts, atol=1e-12)


def test_canonical_degenerate_rejected():
    pose = np.array(R._REST["hh8"])
    pose[3] = pose[2] + [0.0, 0.3, 0.0]  # right shoulder straight above left
    with pytest.raises(ValueError):
        R.canonical_frame(HH8, pose)


def test_std_floor():
    d = torch.ones(3, dtype=torch.float64)
    n = R.Norm(0 * d, torch.tensor([1e-6, 0.5, 2.0]), 0 * d, d, d)
    np.testing.assert_allclose(n.std_a(d).numpy(), [1e3, 2.0, 0.5])

# -------------------------------------------------------------- §3 LSTM, G


def test_lstm_cell_equals_torch():
    torch.manual_seed(0)
    ours = R.LSTM(5, 4)
    ref = torch.nn.LSTMCell(5, 4).double()
    with torch.no_grad():
        for p in ours.parameters():
            p.uniform_(-1, 1)
        ref.weight_ih.copy_(ours.weight_ih)
        ref.weight_hh.copy_(ours.weight_hh)
        ref.bias_ih.copy_(ours.bias)
        ref.bias_hh.zero_()
    x = torch.randn(3, 5, dtype=torch.float64)
    h = torch.randn(3, 4, dtype=torch.float64)
    c = torch.randn(3, 4, dtype=torch.float64)
    h1, c1 = ours.cell(x, h, c)
    h2, c2 = ref(x, (h, c))
    torch.testing.assert_close(h1, h2)
    torch.testing.assert_close(c1, c2)


def test_encoder_and_discriminator_equal_torch_lstm():
    model = small_model(SBU)
    x = torch.randn(2, 9, model.gen.D, dtype=torch.float64)
    # Encoder part k = a unidirectional torch LSTM on the part's columns.
    hs = model.gen.encode(x)
    for k, (lstm, cols) in enumerate(zip(model.gen.enc, model.gen.cols)):
        ref = _torch_lstm(len(cols), lstm.hidden, [lstm])
        want = ref(x[:, :, cols])[0]
        torch.testing.assert_close(hs[:, :, 6 * k:6 * (k + 1)], want)
    # φ = h_fwd_T ⊕ h_bwd_1 of a bidirectional torch LSTM.
    d = model.disc
    ref = _torch_lstm(model.gen.D, d.fwd.hidden, [d.fwd, d.bwd])
    out = ref(x)[0]
    H = d.fwd.hidden
    want = torch.cat([out[:, -1, :H], out[:, 0, H:]], dim=1)
    torch.testing.assert_close(d.features(x), want)


def _torch_lstm(n_in, hidden, ours):
    ref = torch.nn.LSTM(n_in, hidden, batch_first=True,
                        bidirectional=len(ours) == 2).double()
    with torch.no_grad():
        for suffix, lstm in zip(["", "_reverse"], ours):
            getattr(ref, "weight_ih_l0" + suffix).copy_(lstm.weight_ih)
            getattr(ref, "weight_hh_l0" + suffix).copy_(lstm.weight_hh)
            getattr(ref, "bias_ih_l0" + suffix).copy_(lstm.bias)
            getattr(ref, "bias_hh_l0" + suffix).zero_()
    return ref


@pytest.mark.parametrize("attention", ["offline", "causal"])
def test_attention_rows_sum_to_one(attention):
    model = small_model(attention=attention)
    att = R.react(model, actor())["attention"]
    np.testing.assert_allclose(att.sum(axis=1), 1.0, atol=1e-12)
    assert (att >= 0).all()


def test_attention_not_uniform():
    # The random init must give a parity test an attention worth checking.
    att = R.react(small_model(SBU), actor(SBU, 40))["attention"]
    assert att.max() - att.min() > 0.01


def test_causal_attention_zero_beyond_t():
    att = R.react(small_model(attention="causal"), actor())["attention"]
    T = len(att)
    assert np.all(att[np.triu_indices(T, 1)] == 0.0)
    assert att[0, 0] == pytest.approx(1.0)
    assert np.all(att[np.tril_indices(T)] > 0)


def test_causal_prefix_unchanged_by_later_frames():
    model = small_model(attention="causal")
    a1 = actor()
    a2 = a1.copy()
    a2[12:] += np.random.default_rng(9).normal(0, 0.2, size=a2[12:].shape)
    r1, r2 = R.react(model, a1), R.react(model, a2)
    np.testing.assert_array_equal(r1["reaction"][:12], r2["reaction"][:12])
    np.testing.assert_array_equal(r1["attention"][:12], r2["attention"][:12])
    assert np.abs(r1["reaction"][12:] - r2["reaction"][12:]).max() > 1e-3


def test_offline_changes_with_later_frames():
    model = small_model(attention="offline")
    a1 = actor()
    a2 = a1.copy()
    a2[12:] += np.random.default_rng(9).normal(0, 0.2, size=a2[12:].shape)
    r1, r2 = R.react(model, a1), R.react(model, a2)
    assert np.abs(r1["reaction"][:12] - r2["reaction"][:12]).max() > 1e-6
    assert np.abs(r1["reaction"][0] - r2["reaction"][0]).max() > 1e-6


def test_causal_override_on_offline_model():
    off = small_model(attention="offline", seed=4)
    cau = small_model(attention="causal", seed=4)
    a = actor()
    r_off, r_cau = R.react(off, a, causal=True), R.react(cau, a)
    np.testing.assert_array_equal(r_off["reaction"], r_cau["reaction"])
    assert np.abs(R.react(off, a)["reaction"] - r_off["reaction"]).max() > 1e-4


def test_seeded_start_uses_reactor_start():
    model = small_model(start="seeded")
    a, seed = R.make_request("hh8", 20, 30, np.random.default_rng(3), True)
    r1 = R.react(model, a, seed)
    r2 = R.react(model, a, seed + 0.1)
    assert np.abs(r1["reaction"][0] - r2["reaction"][0]).max() > 1e-4
    with pytest.raises(ValueError):
        R.react(model, a)
    with pytest.raises(ValueError):
        R.react(small_model(), a, seed)


def test_seeded_x0_is_standardized_seed():
    # With x̂_0 = f(b_1): feeding the seed by hand gives the same first frame.
    model = small_model(start="seeded")
    a, seed = R.make_request("hh8", 10, 30, np.random.default_rng(3), True)
    o, rot = R.canonical_frame(HH8, a[0])
    x0 = model.norm.std_b(torch.tensor(R.to_canonical(seed, o, rot).reshape(1, -1)))
    with torch.no_grad():
        x_hat = model.gen(std_actor(model, a), x0)[0]
    pose = model.norm.unstd_b(x_hat)[0].reshape(10, 8, 3).numpy()
    np.testing.assert_allclose(R.from_canonical(pose, o, rot),
                               R.react(model, a, seed)["reaction"], atol=1e-12)


def test_float32_close_to_float64():
    # The tolerance of the parity tests (float32 C vs float64 reference).
    model = small_model(SBU, seed=7)
    a = actor(SBU, 40)
    r64 = R.react(model, a)
    r32 = R.react(model.to(torch.float32), a)
    for key in ("reaction", "probabilities", "attention"):
        np.testing.assert_allclose(r32[key], r64[key], atol=2e-5)


def test_batch_equals_single():
    model = small_model()
    x = torch.randn(3, 11, model.gen.D, dtype=torch.float64)
    with torch.no_grad():
        xb, ab = model.gen(x, causal=True)
        db, dm = model.disc(xb)
        for i in range(3):
            xi, ai = model.gen(x[i:i + 1], causal=True)
            torch.testing.assert_close(xb[i:i + 1], xi)
            torch.testing.assert_close(ab[i:i + 1], ai)
            dbi, dmi = model.disc(xi)
            torch.testing.assert_close(db[i:i + 1], dbi)
            torch.testing.assert_close(dm[i:i + 1], dmi)

# ---------------------------------------------------------------- §5 losses


def test_loss_terms_by_hand():
    logit = torch.tensor([0.3], dtype=torch.float64)
    s = 1 / (1 + math.exp(-0.3))
    want = -(0.9 * math.log(s) + 0.1 * math.log(1 - s))
    assert float(R.bce(logit, 0.9)) == pytest.approx(want)
    logits = torch.tensor([[1.0, 2.0, 0.5]], dtype=torch.float64)
    want = -math.log(math.exp(2.0) / sum(math.exp(v) for v in (1.0, 2.0, 0.5)))
    assert float(R.ce(logits, torch.tensor([1]))) == pytest.approx(want)
    # L_con on a 1-D ramp x_t = t: |1 - 25 + 0.1| per t, t + 5 <= T.
    x = torch.arange(8, dtype=torch.float64).reshape(1, 8, 1)
    assert float(R.loss_con(x)) == pytest.approx(3 * 23.9)
    assert float(R.loss_l1(x, x + 0.5)) == pytest.approx(4.0)


def test_loss_skl_by_hand():
    model = small_model()
    norm = model.norm
    q = torch.tensor(R._REST["hh8"], dtype=torch.float64).reshape(1, 1, -1).repeat(1, 2, 1)
    x_hat = norm.std_b(q)
    lengths = [np.linalg.norm(np.subtract(R._REST["hh8"][c], R._REST["hh8"][p]))
               for p, c in HH8.bones]
    want = 2 * np.abs(np.array(lengths) - norm.bone_ref.numpy()).sum()
    assert float(R.loss_skl(x_hat, norm, HH8)) == pytest.approx(want)


def test_losses_backward_and_finite_difference():
    model = small_model(start="seeded", seed=3)
    gen = torch.Generator().manual_seed(0)
    a = torch.randn(2, 8, model.gen.D, generator=gen, dtype=torch.float64)
    b = torch.randn(2, 8, model.gen.D, generator=gen, dtype=torch.float64)
    y = torch.tensor([1, 3])
    ld = R.loss_d(model, a, b, y)
    ld.backward()
    assert model.gen.out_weight.grad is None  # G is fixed in the D step
    assert torch.isfinite(model.disc.m_weight.grad).all()
    model.zero_grad()
    lg = R.loss_g(model, a, b, y)
    lg.backward()
    p = model.gen.enc[1].weight_ih
    g = p.grad[3, 2].item()
    eps = 1e-6
    with torch.no_grad():
        p[3, 2] += eps
        up = R.loss_g(model, a, b, y).item()
        p[3, 2] -= 2 * eps
        down = R.loss_g(model, a, b, y).item()
    assert g == pytest.approx((up - down) / (2 * eps), rel=1e-5, abs=1e-8)

# ----------------------------------------------------------- §7 safetensors


def test_safetensors_round_trip(tmp_path):
    model = small_model(SBU, attention="causal", start="seeded")
    path = tmp_path / "m.safetensors"
    model.save(path)
    raw = path.read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    assert n % 8 == 0
    header = json.loads(raw[8:8 + n])
    meta = header.pop("__metadata__")
    assert meta == {"format": "reactgan-1", "skeleton": SBU.to_json(),
                    "classes": json.dumps(R.DEFAULT_CLASSES["sbu15"]),
                    "attention": "causal", "fps": "30", "start": "seeded"}
    assert all(isinstance(v, str) for v in meta.values())
    offsets = sorted(h["data_offsets"] for h in header.values())
    assert offsets[0][0] == 0 and offsets[-1][1] == len(raw) - 8 - n
    assert all(x[1] == y[0] for x, y in zip(offsets, offsets[1:]))
    tensors, meta2 = R.load_safetensors(path)
    assert meta2 == meta
    want = {k: v.detach().float().numpy() for k, v in model.tensors().items()}
    assert set(tensors) == set(want)
    for k in want:
        assert tensors[k].dtype == np.float32
        np.testing.assert_array_equal(tensors[k], want[k])
    again = R.Model.load(path)
    for k, v in again.tensors().items():
        np.testing.assert_array_equal(v.detach().numpy(), want[k].astype(np.float64))


def test_safetensors_contract_names_and_shapes():
    model = R.Model(HH8, ["a", "b", "c"], 6, 5, 7, 4)
    shapes = {k: tuple(v.shape) for k, v in model.tensors().items()}
    D, E = 24, 18
    assert shapes["enc.part1.weight_ih"] == (24, 9)
    assert shapes["enc.part0.weight_hh"] == (24, 6)
    assert shapes["att.w_h"] == (5, E) and shapes["att.w_d"] == (5, 7)
    assert shapes["dec.weight_ih"] == (28, D + E)
    assert shapes["out.weight"] == (D, 7) and shapes["out.bias"] == (D,)
    assert shapes["disc.bwd.weight_ih"] == (16, D)
    assert shapes["disc.b.weight"] == (1, 8) and shapes["disc.m.weight"] == (4, 8)
    assert shapes["norm.bone_ref"] == (7,)
    assert len(shapes) == 3 * 3 + 4 + 3 + 2 + 6 + 4 + 5


def test_make_case_cli(tmp_path):
    assert R.main(["make-case", "--skeleton", "hh8", "--start", "seeded",
                   "--frames", "12", "--seed", "5", "--out", str(tmp_path)]) == 0
    req = json.loads((tmp_path / "request.json").read_text())
    exp = json.loads((tmp_path / "expected.json").read_text())
    actor_pose = np.array(req["actor"])
    assert actor_pose.shape == (12, 8, 3) and np.array(req["reactor_start"]).shape == (8, 3)
    assert 0.6 < np.linalg.norm(actor_pose[0, 0, [0, 2]]) < 1.4
    assert req["return"] == ["classes", "attention"]
    assert exp["frames"] == 12 and exp["joints"] == 8
    assert np.array(exp["reaction"]).shape == (12, 8, 3)
    assert np.array(exp["attention"]).shape == (12, 12)
    assert len(exp["classes"]["probabilities"]) == 5
    assert exp["classes"]["labels"][-1] == "synthesized"
    tensors, _ = R.load_safetensors(tmp_path / "model.safetensors")
    assert np.abs(tensors["norm.a_mean"]).max() > 0.05
    assert 0.5 <= tensors["norm.b_std"].min() and tensors["norm.b_std"].max() <= 1.5
    assert (tensors["norm.bone_ref"] > 0).all()


def test_infer_cli_matches_expected(tmp_path):
    R.make_case(str(tmp_path), "sbu15", attention="causal", start="seeded", frames=10, seed=8)
    out = tmp_path / "out.json"
    assert R.main(["infer", "-m", str(tmp_path / "model.safetensors"),
                   "-i", str(tmp_path / "request.json"), "-o", str(out)]) == 0
    got = json.loads(out.read_text())
    want = json.loads((tmp_path / "expected.json").read_text())
    assert got == want
