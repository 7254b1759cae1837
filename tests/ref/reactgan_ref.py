#!/usr/bin/python3
"""Independent PyTorch reference of the reactive-motion model (docs/model.md).

This module does not use any code of the C implementation.  It exists to check
that implementation: a model file written here, following docs/model.md only,
must give the same numbers in `build/reactgan`.  It also serves as the
benchmark peer and, through autograd, as a gradient reference for training.

Sections follow docs/model.md:
  §1 skeletons            SKELETONS, Skeleton
  §2 canonical frame      canonical_frame, to_canonical, from_canonical, Norm
  §3 generator            LSTM, Generator
  §4 discriminator        Discriminator
  §5 losses               loss_d, loss_g and the single terms
  §7 file format          save_safetensors, load_safetensors, Model.save/load
  docs/api.md POST /v1/react   react
CLI: `make-case` writes a random model, a request and the expected response;
`infer -m MODEL -i REQUEST -o OUT [--causal] [--float32]` answers a request
like `build/reactgan infer` does.
"""
import argparse
import json
import math
import os
import struct
import sys
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

# ---------------------------------------------------------------- §1 skeletons


@dataclass(frozen=True)
class Skeleton:
    """Joint names, bones (parent, child), body parts, root and facing pair."""
    name: str
    joints: tuple
    bones: tuple
    parts: tuple
    root: int
    facing: tuple  # (left, right)

    @property
    def n_joints(self):
        return len(self.joints)

    def to_json(self):
        """The skeleton JSON of the model file's metadata (§7)."""
        return json.dumps({"name": self.name, "joints": list(self.joints),
                           "bones": [list(b) for b in self.bones],
                           "parts": [list(p) for p in self.parts],
                           "root": self.root, "facing": list(self.facing)})

    @staticmethod
    def from_json(text):
        d = json.loads(text)
        return Skeleton(d["name"], tuple(d["joints"]),
                        tuple(tuple(b) for b in d["bones"]),
                        tuple(tuple(p) for p in d["parts"]),
                        int(d["root"]), tuple(d["facing"]))


SKELETONS = {
    "hh8": Skeleton(
        "hh8",
        ("torso", "head", "shoulder_l", "shoulder_r",
         "elbow_l", "elbow_r", "hand_l", "hand_r"),
        ((0, 1), (0, 2), (0, 3), (2, 4), (4, 6), (3, 5), (5, 7)),
        ((0, 1), (2, 4, 6), (3, 5, 7)),
        0, (2, 3)),
    "sbu15": Skeleton(
        "sbu15",
        ("head", "neck", "torso", "shoulder_l", "elbow_l", "hand_l",
         "shoulder_r", "elbow_r", "hand_r", "hip_l", "knee_l", "foot_l",
         "hip_r", "knee_r", "foot_r"),
        ((0, 1), (1, 2), (1, 3), (3, 4), (4, 5), (1, 6), (6, 7), (7, 8),
         (2, 9), (9, 10), (10, 11), (2, 12), (12, 13), (13, 14)),
        ((0, 1, 2), (3, 4, 5), (6, 7, 8), (9, 10, 11), (12, 13, 14)),
        2, (3, 6)),
}

DEFAULT_CLASSES = {
    "hh8": ["waving", "shaking", "rocket", "parachute"],
    "sbu15": ["approaching", "departing", "kicking", "pushing",
              "shaking", "hugging", "exchanging", "punching"],
}
DEFAULT_FPS = {"hh8": 30, "sbu15": 15}
SYNTHESIZED = "synthesized"

# ---------------------------------------------------- §2 canonical frame, norm

STD_FLOOR = 1e-3
DEGENERATE = 1e-6


def canonical_frame(skel, first_pose):
    """(o, R) of §2 from A's first pose [J,3] (numpy float64).

    o is A's root; R is the rotation about y that maps forward =
    normalize(cross(across, up)) to +z, across = left - right facing joint
    with y set to 0.  Raises ValueError when |across| < 1e-6."""
    pose = np.asarray(first_pose, dtype=np.float64)
    o = pose[skel.root].copy()
    across = pose[skel.facing[0]] - pose[skel.facing[1]]
    across[1] = 0.0
    norm = float(np.linalg.norm(across))
    if not norm >= DEGENERATE:
        raise ValueError("degenerate pose: facing joints coincide in the xz plane")
    forward = np.cross(across, np.array([0.0, 1.0, 0.0]))
    fx, _, fz = forward / np.linalg.norm(forward)
    # R_y(theta) with cos = fz, sin = -fx: rows are the new x, y, z axes.
    rot = np.array([[fz, 0.0, -fx], [0.0, 1.0, 0.0], [fx, 0.0, fz]])
    return o, rot


def to_canonical(points, o, rot):
    """p' = R (p - o) for points [..., 3]."""
    return (np.asarray(points, dtype=np.float64) - o) @ rot.T


def from_canonical(points, o, rot):
    """p = R^T p' + o for points [..., 3]."""
    return np.asarray(points, dtype=np.float64) @ rot + o


class Norm:
    """Standardization statistics of §2 (std floored at 1e-3) and bone_ref."""

    def __init__(self, a_mean, a_std, b_mean, b_std, bone_ref):
        self.a_mean, self.a_std = a_mean, a_std.clamp_min(STD_FLOOR)
        self.b_mean, self.b_std = b_mean, b_std.clamp_min(STD_FLOOR)
        self.bone_ref = bone_ref

    def std_a(self, p):
        return (p - self.a_mean) / self.a_std

    def std_b(self, p):
        return (p - self.b_mean) / self.b_std

    def unstd_b(self, f):
        return f * self.b_std + self.b_mean

# ----------------------------------------------------------- §3 generator


def _uniform(shape, bound, gen):
    return (torch.rand(shape, generator=gen, dtype=torch.float64) * 2 - 1) * bound


class LSTM(nn.Module):
    """One LSTM with the contract's single bias, gate order i, f, g, o."""

    def __init__(self, n_in, hidden):
        super().__init__()
        self.hidden = hidden
        self.weight_ih = nn.Parameter(torch.zeros(4 * hidden, n_in, dtype=torch.float64))
        self.weight_hh = nn.Parameter(torch.zeros(4 * hidden, hidden, dtype=torch.float64))
        self.bias = nn.Parameter(torch.zeros(4 * hidden, dtype=torch.float64))

    def input_weight(self):
        return self.weight_ih

    def cell(self, x, h, c):
        """One step: x [B,in], h,c [B,H] -> h', c'."""
        z = x @ self.input_weight().T + h @ self.weight_hh.T + self.bias
        H = self.hidden
        i = torch.sigmoid(z[:, 0:H])
        f = torch.sigmoid(z[:, H:2 * H])
        g = torch.tanh(z[:, 2 * H:3 * H])
        o = torch.sigmoid(z[:, 3 * H:4 * H])
        c = f * c + i * g
        return o * torch.tanh(c), c

    def zero_state(self, batch, like):
        z = like.new_zeros(batch, self.hidden)
        return z, z

    def run(self, xs, reverse=False):
        """States [B,T,H] after each frame of xs [B,T,in], from a zero state.

        With reverse=True the frames are read T..1; out[:, t] is still the
        state after reading frame t."""
        h, c = self.zero_state(xs.shape[0], xs)
        order = range(xs.shape[1] - 1, -1, -1) if reverse else range(xs.shape[1])
        out = [None] * xs.shape[1]
        for t in order:
            h, c = self.cell(xs[:, t], h, c)
            out[t] = h
        return torch.stack(out, dim=1)


def part_columns(skel):
    """Feature columns of each part: x y z of each joint, in part order."""
    return [[3 * j + a for j in part for a in range(3)] for part in skel.parts]


def skip_kind(skip):
    """The "skip" extension's metadata value for a skip argument: None (no
    skip; False or "none"), "actor" (also True) or "actor-median3"."""
    if not skip or skip == "none":
        return None
    kind = "actor" if skip is True else skip
    assert kind in ("actor", "actor-median3"), kind
    return kind


def skip_view(a, kind):
    """The skip's view of the actor a [B,T,D] (docs/model.md §3.5): a itself,
    or for actor-median3 the median of frames t-2, t-1, t (frames before 0
    read frame 0), value by value."""
    if kind != "actor-median3":
        return a
    pad = torch.cat([a[:, :1], a[:, :1], a], dim=1)
    return torch.stack([pad[:, :-2], pad[:, 1:-1], pad[:, 2:]], dim=-1).median(dim=-1).values


class Generator(nn.Module):
    """Part-based LSTM encoder, additive attention, autoregressive decoder."""

    def __init__(self, skel, he, ha, hd, output="absolute", skip=False):
        super().__init__()
        self.skel = skel
        self.output = output  # the project's "output" extension: residual or anchored
        self.skip = skip_kind(skip)  # the "skip" extension: the actor's motion into the pose
        self.D = 3 * skel.n_joints
        self.E = len(skel.parts) * he
        self.cols = part_columns(skel)
        self.enc = nn.ModuleList(LSTM(len(c), he) for c in self.cols)
        self.att_w_h = nn.Parameter(torch.zeros(ha, self.E, dtype=torch.float64))
        self.att_w_d = nn.Parameter(torch.zeros(ha, hd, dtype=torch.float64))
        self.att_b = nn.Parameter(torch.zeros(ha, dtype=torch.float64))
        self.att_v = nn.Parameter(torch.zeros(ha, dtype=torch.float64))
        self.dec = LSTM(self.D + self.E, hd)
        self.out_weight = nn.Parameter(torch.zeros(self.D, hd, dtype=torch.float64))
        self.out_bias = nn.Parameter(torch.zeros(self.D, dtype=torch.float64))
        if skip:
            self.out_weight_skip = nn.Parameter(torch.zeros(self.D, self.D, dtype=torch.float64))

    def encode(self, a):
        """Encoder states h_s [B,T,E] of standardized actor features a [B,T,D]."""
        return torch.cat([lstm.run(a[:, :, cols]) for lstm, cols
                          in zip(self.enc, self.cols)], dim=2)

    def attend(self, hs, keys, h_dec, t, causal):
        """α(·,t) [B,T] and r_t [B,E]; keys = W_h h_s [B,T,Ha]; t is 0-based."""
        q = h_dec @ self.att_w_d.T + self.att_b
        score = torch.tanh(keys + q[:, None, :]) @ self.att_v
        if causal:
            mask = torch.arange(hs.shape[1], device=hs.device) > t
            score = score.masked_fill(mask, float("-inf"))
        alpha = torch.softmax(score, dim=1)
        return alpha, torch.einsum("bs,bse->be", alpha, hs)

    def forward(self, a, x0=None, causal=False):
        """x̂ [B,T,D] and attention [B,T,T] (row t = α(·,t)) for actor a [B,T,D].

        x0 [B,D] is the standardized seed pose (seeded start), None for 0."""
        hs = self.encode(a)
        keys = hs @ self.att_w_h.T
        h, c = self.dec.zero_state(a.shape[0], a)
        x = a.new_zeros(a.shape[0], self.D) if x0 is None else x0
        start = x
        poses, alphas = [], []
        view = skip_view(a, self.skip)
        for t in range(a.shape[1]):
            alpha, r = self.attend(hs, keys, h, t, causal)
            h, c = self.dec.cell(torch.cat([x, r], dim=1), h, c)
            base = {"absolute": 0, "residual": x, "anchored": start}[self.output]
            if self.skip:  # S (ã_t - ã_{t-1}) for residual (0 at t = 0), else S (ã_t - a_1)
                ref = view[:, t - 1] if self.output == "residual" and t else a[:, 0]
                base = base + (view[:, t] - ref) @ self.out_weight_skip.T
            x = h @ self.out_weight.T + self.out_bias + base
            poses.append(x)
            alphas.append(alpha)
        return torch.stack(poses, dim=1), torch.stack(alphas, dim=1)

# -------------------------------------------------------- §4 discriminator


class VelocityLSTM(LSTM):
    """The LSTM of a velocity D (metadata disc_input = pose+velocity): it reads
    [x_t, x_t - x_{t-1}], so its input weight is [W_ih | W_vel] (docs/model.md
    §4), written here as one concatenated input rather than a second product."""

    def __init__(self, n_in, hidden):
        super().__init__(n_in, hidden)
        self.weight_vel = nn.Parameter(torch.zeros(4 * hidden, n_in, dtype=torch.float64))

    def input_weight(self):
        return torch.cat([self.weight_ih, self.weight_vel], dim=1)


def with_velocity(x):
    """[x_t, x_t - x_{t-1}] of x [B,T,D], the difference 0 at the first frame."""
    v = torch.cat([torch.zeros_like(x[:, :1]), x[:, 1:] - x[:, :-1]], dim=1)
    return torch.cat([x, v], dim=2)


class Discriminator(nn.Module):
    """BiLSTM over B's features; heads Db (real/fake) and Dm (N+1 classes)."""

    def __init__(self, D, hdisc, n_classes, velocity=False):
        super().__init__()
        self.velocity = velocity
        cell = VelocityLSTM if velocity else LSTM
        self.fwd = cell(D, hdisc)
        self.bwd = cell(D, hdisc)
        self.b_weight = nn.Parameter(torch.zeros(1, 2 * hdisc, dtype=torch.float64))
        self.b_bias = nn.Parameter(torch.zeros(1, dtype=torch.float64))
        self.m_weight = nn.Parameter(torch.zeros(n_classes + 1, 2 * hdisc, dtype=torch.float64))
        self.m_bias = nn.Parameter(torch.zeros(n_classes + 1, dtype=torch.float64))

    def features(self, x):
        """φ = h_fwd_T ⊕ h_bwd_1 [B,2Hdisc] of x [B,T,D]."""
        if self.velocity:
            x = with_velocity(x)
        h_fwd = self.fwd.run(x)[:, -1]
        h_bwd = self.bwd.run(x, reverse=True)[:, 0]
        return torch.cat([h_fwd, h_bwd], dim=1)

    def forward(self, x):
        """(Db logit [B], Dm logits [B,N+1])."""
        phi = self.features(x)
        db = (phi @ self.b_weight.T + self.b_bias)[:, 0]
        return db, phi @ self.m_weight.T + self.m_bias

# ------------------------------------------------------------ whole model

# Contract name (§7) -> attribute path in Model.  Filled per part by names().
_FIXED_NAMES = [
    ("att.w_h", "gen.att_w_h"), ("att.w_d", "gen.att_w_d"),
    ("att.b", "gen.att_b"), ("att.v", "gen.att_v"),
    ("dec.weight_ih", "gen.dec.weight_ih"), ("dec.weight_hh", "gen.dec.weight_hh"),
    ("dec.bias", "gen.dec.bias"),
    ("out.weight", "gen.out_weight"), ("out.bias", "gen.out_bias"),
] + [(f"disc.{d}.{w}", f"disc.{d}.{w}") for d in ("fwd", "bwd")
     for w in ("weight_ih", "weight_hh", "bias")] + [
    ("disc.b.weight", "disc.b_weight"), ("disc.b.bias", "disc.b_bias"),
    ("disc.m.weight", "disc.m_weight"), ("disc.m.bias", "disc.m_bias"),
]
# Init gains that differ from the default 2 (encoder names without "enc.partK.").
INIT_GAIN = {"weight_ih": 6.0, "att.w_h": 8.0, "att.v": 4.0,
             # a frame's difference is small beside the pose: weigh it up, so
             # that the velocity's share of D's answer shows in a parity test
             "disc.fwd.weight_vel": 30.0, "disc.bwd.weight_vel": 30.0}
NORM_NAMES = ["norm.a_mean", "norm.a_std", "norm.b_mean", "norm.b_std", "norm.bone_ref"]


class Model(nn.Module):
    """Generator, discriminator, normalization and metadata of one model file."""

    def __init__(self, skel, classes, he, ha, hd, hdisc,
                 attention="offline", start="zero", fps=30, output="absolute", skip=False,
                 disc_velocity=False, preroll=0):
        super().__init__()
        assert attention in ("offline", "causal") and start in ("zero", "seeded")
        assert output in ("absolute", "residual", "anchored")
        self.skel, self.classes = skel, list(classes)
        self.attention, self.start, self.fps, self.output = attention, start, fps, output
        self.skip = skip_kind(skip)
        assert preroll == 0 or start == "zero"
        self.preroll = int(preroll)
        self.gen = Generator(skel, he, ha, hd, output, skip)
        self.disc = Discriminator(self.gen.D, hdisc, len(classes), disc_velocity)
        D, nb = self.gen.D, len(skel.bones)
        for name, shape in zip(NORM_NAMES, [D, D, D, D, nb]):
            self.register_buffer(name.replace(".", "_"),
                                 torch.ones(shape, dtype=torch.float64))
        self.norm_a_mean.zero_()
        self.norm_b_mean.zero_()

    @property
    def n_classes(self):
        return len(self.classes)

    @property
    def norm(self):
        return Norm(self.norm_a_mean, self.norm_a_std, self.norm_b_mean,
                    self.norm_b_std, self.norm_bone_ref)

    def names(self):
        """[(contract name, attribute path)] in the §7 order."""
        parts = [(f"enc.part{k}.{w}", f"gen.enc.{k}.{w}")
                 for k in range(len(self.skel.parts))
                 for w in ("weight_ih", "weight_hh", "bias")]
        norms = [(n, n.replace(".", "_")) for n in NORM_NAMES]
        fixed = list(_FIXED_NAMES)
        if self.skip:  # the last generator tensor (after out.bias: no noise here)
            at = [n for n, _ in fixed].index("out.bias") + 1
            fixed.insert(at, ("out.weight_skip", "gen.out_weight_skip"))
        if self.disc.velocity:  # the last of D
            fixed += [(f"disc.{d}.weight_vel", f"disc.{d}.weight_vel") for d in ("fwd", "bwd")]
        return parts + fixed + norms

    def _get(self, path):
        obj = self
        for p in path.split("."):
            obj = getattr(obj, p)
        return obj

    def tensors(self):
        """{contract name: tensor} of every parameter and norm statistic."""
        return {name: self._get(path) for name, path in self.names()}

    def metadata(self):
        meta = {"format": "reactgan-1", "skeleton": self.skel.to_json(),
                "classes": json.dumps(self.classes), "attention": self.attention,
                "fps": str(self.fps), "start": self.start}
        if self.output != "absolute":
            meta["output"] = self.output
        if self.skip:
            meta["skip"] = self.skip
        if self.disc.velocity:
            meta["disc_input"] = "pose+velocity"
        if self.preroll:
            meta["preroll"] = str(self.preroll)
        return meta

    def save(self, path):
        save_safetensors(path, {k: v.detach() for k, v in self.tensors().items()},
                         self.metadata())

    @staticmethod
    def load(path, dtype=torch.float64):
        tensors, meta = load_safetensors(path)
        return Model.from_tensors(tensors, meta).to(dtype)

    @staticmethod
    def from_tensors(tensors, meta):
        """A model from §7 tensors and metadata; sizes are read from shapes."""
        if meta.get("format") != "reactgan-1":
            raise ValueError("not a reactgan-1 file")
        skel = Skeleton.from_json(meta["skeleton"])
        he = tensors["enc.part0.weight_hh"].shape[1]
        ha = tensors["att.v"].shape[0]
        hd = tensors["dec.weight_hh"].shape[1]
        hdisc = tensors["disc.fwd.weight_hh"].shape[1]
        fps = float(meta.get("fps", 30))
        m = Model(skel, json.loads(meta["classes"]), he, ha, hd, hdisc,
                  meta.get("attention", "offline"), meta.get("start", "zero"),
                  int(fps) if fps.is_integer() else fps, meta.get("output", "absolute"),
                  meta.get("skip"), meta.get("disc_input", "pose") == "pose+velocity",
                  int(meta.get("preroll", "0")))
        with torch.no_grad():
            for name, t in m.tensors().items():
                if name not in tensors:
                    raise ValueError(f"{name}: missing")
                src = torch.as_tensor(tensors[name], dtype=torch.float64)
                if tuple(src.shape) != tuple(t.shape):
                    raise ValueError(f"{name}: shape {tuple(src.shape)}, expected {tuple(t.shape)}")
                t.copy_(src)
        return m

    def randomize(self, seed, random_norm=True):
        """Random weights, uniform ±gain/sqrt(fan), and, with random_norm,
        means ~N(0,0.3), stds in [0.5,1.5], bone_ref in [0.1,0.5].

        The gains (INIT_GAIN) are large enough that the encoder states follow
        the actor's motion and the attention is far from uniform, so that a
        parity test sees every part of the model."""
        gen = torch.Generator().manual_seed(seed)
        with torch.no_grad():
            for name, t in self.tensors().items():
                if name.startswith("norm."):
                    continue
                fan = t.shape[-1] if t.dim() == 2 else t.shape[0]
                gain = INIT_GAIN.get(name.split(".", 2)[-1] if name.startswith("enc.")
                                     else name, 2.0)
                t.copy_(_uniform(t.shape, gain / math.sqrt(fan), gen))
            if random_norm:
                for name in ("norm.a_mean", "norm.b_mean"):
                    self._get(name.replace(".", "_")).copy_(
                        torch.randn(self.gen.D, generator=gen, dtype=torch.float64) * 0.3)
                for name in ("norm.a_std", "norm.b_std"):
                    self._get(name.replace(".", "_")).copy_(
                        0.5 + torch.rand(self.gen.D, generator=gen, dtype=torch.float64))
                self.norm_bone_ref.copy_(0.1 + 0.4 * torch.rand(
                    len(self.skel.bones), generator=gen, dtype=torch.float64))
        return self

# ----------------------------------------------------------------- §5 losses


def bce(logits, target):
    """BCE with logits against a constant target, per window [B]."""
    return F.binary_cross_entropy_with_logits(
        logits, torch.full_like(logits, target), reduction="none")


def ce(logits, labels):
    """Cross entropy over N+1 classes, per window [B]."""
    return F.cross_entropy(logits, labels, reduction="none")


def loss_skl(x_hat, norm, skel):
    """Σ_t Σ_bones | ‖q[child] − q[parent]‖ − ref | on de-standardized x̂, [B]."""
    q = norm.unstd_b(x_hat).reshape(*x_hat.shape[:2], -1, 3)
    par = torch.tensor([b[0] for b in skel.bones])
    chi = torch.tensor([b[1] for b in skel.bones])
    length = (q[:, :, chi] - q[:, :, par]).norm(dim=3)
    return (length - norm.bone_ref).abs().sum(dim=(1, 2))


def loss_con(x_hat, delta=1, k=5, lam=0.1):
    """Σ_t | ‖x̂_{t+Δ} − x̂_t‖² − ‖x̂_{t+kΔ} − x̂_t‖² + λ | over t + kΔ ≤ T, [B]."""
    n = x_hat.shape[1] - k * delta
    if n <= 0:
        return x_hat.new_zeros(x_hat.shape[0])
    x0 = x_hat[:, :n]
    near = (x_hat[:, delta:delta + n] - x0).pow(2).sum(dim=2)
    far = (x_hat[:, k * delta:k * delta + n] - x0).pow(2).sum(dim=2)
    return (near - far + lam).abs().sum(dim=1)


def loss_l1(x_hat, b):
    """Σ_t Σ_d |x̂ − B| on standardized features, [B]."""
    return (x_hat - b).abs().sum(dim=(1, 2))


def generate(model, a, b=None, causal=None):
    """x̂ and attention for a batch of standardized windows a [B,T,D];
    a seeded model takes x̂_0 = b[:, 0] (B's standardized first frame)."""
    causal = model.attention == "causal" if causal is None else causal
    x0 = b[:, 0] if model.start == "seeded" else None
    return model.gen(a, x0, causal)


def loss_d(model, a, b, y, x_hat=None):
    """L_D (G fixed: x̂ is detached), mean over the batch."""
    if x_hat is None:
        x_hat = generate(model, a, b)[0]
    x_hat = x_hat.detach()
    db_real, dm_real = model.disc(b)
    db_fake, dm_fake = model.disc(x_hat)
    synth = torch.full_like(y, model.n_classes)
    total = (bce(db_real, 0.9) + bce(db_fake, 0.0)
             + ce(dm_real, y) + ce(dm_fake, synth))
    return total.mean()


def loss_g(model, a, b, y, alpha=0.01, beta=0.01, gamma=1.0, x_hat=None):
    """L_G, mean over the batch.  D's parameters receive gradients too; a
    trainer that keeps D fixed simply ignores (or zeroes) them."""
    if x_hat is None:
        x_hat = generate(model, a, b)[0]
    db, dm = model.disc(x_hat)
    total = (bce(db, 1.0) + ce(dm, y)
             + alpha * loss_skl(x_hat, model.norm, model.skel)
             + beta * loss_con(x_hat) + gamma * loss_l1(x_hat, b))
    return total.mean()

# ------------------------------------------------------------ §7 safetensors

def save_safetensors(path, tensors, metadata):
    """Write {name: tensor/array} as F32 little-endian safetensors.

    The header is JSON padded with spaces to a multiple of 8 bytes;
    `__metadata__` holds string values only."""
    header, blobs, offset = {}, [], 0
    for name, t in tensors.items():
        arr = np.ascontiguousarray(np.asarray(
            t.detach().cpu().numpy() if torch.is_tensor(t) else t, dtype="<f4"))
        data = arr.tobytes()
        header[name] = {"dtype": "F32", "shape": list(arr.shape),
                        "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    header["__metadata__"] = {k: str(v) for k, v in metadata.items()}
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for data in blobs:
            f.write(data)


def load_safetensors(path):
    """({name: float32 numpy array}, metadata dict) of a safetensors file."""
    with open(path, "rb") as f:
        raw = f.read()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    meta = header.pop("__metadata__", {})
    base, tensors = 8 + n, {}
    for name, h in header.items():
        if h["dtype"] != "F32":
            raise ValueError(f"{name}: dtype {h['dtype']}, expected F32")
        lo, hi = h["data_offsets"]
        count = int(np.prod(h["shape"], dtype=np.int64))
        if hi - lo != 4 * count or base + hi > len(raw):
            raise ValueError(f"{name}: bad data_offsets")
        data = np.frombuffer(raw[base + lo:base + hi], dtype="<f4")
        tensors[name] = data.reshape(h["shape"]).copy()
    return tensors, meta

# ------------------------------------------------------- docs/api.md react


def react(model, actor_world, reactor_start=None, causal=None):
    """The POST /v1/react response for one actor sequence [T][J][3].

    causal=None uses the model's attention mode, True/False force it.
    Returns reaction [T][J][3] (world frame), probabilities [N+1], realism
    and attention [T][T] (row t = α(·,t)), computed in the model's dtype."""
    skel, norm = model.skel, model.norm
    dtype = model.gen.att_v.dtype
    actor = np.asarray(actor_world, dtype=np.float64)
    T, J = actor.shape[:2]
    if J != skel.n_joints:
        raise ValueError(f"actor: expected {skel.n_joints} joints, got {J}")
    if (reactor_start is None) != (model.start == "zero"):
        raise ValueError("reactor_start: required by seeded models only")
    o, rot = canonical_frame(skel, actor[0])
    # the pre-roll (metadata preroll, zero start): K copies of the first
    # actor frame run first and are not shown
    K = model.preroll
    run = np.concatenate([np.repeat(actor[:1], K, axis=0), actor]) if K else actor
    a = norm.std_a(torch.tensor(to_canonical(run, o, rot).reshape(1, T + K, -1), dtype=dtype))
    x0 = None
    if reactor_start is not None:
        seed = to_canonical(reactor_start, o, rot).reshape(1, -1)
        x0 = norm.std_b(torch.tensor(seed, dtype=dtype))
    causal = model.attention == "causal" if causal is None else causal
    with torch.no_grad():
        x_hat, att = model.gen(a, x0, causal)
        x_hat = x_hat[:, K:]  # shown; D judges these
        att = torch.cat([att[:, K:, :K + 1].sum(dim=2, keepdim=True), att[:, K:, K + 1:]], dim=2)
        db, dm = model.disc(x_hat)
    pose = norm.unstd_b(x_hat)[0].reshape(T, J, 3).double().numpy()
    probs = torch.softmax(dm[0].double(), dim=0).numpy()
    return {"reaction": from_canonical(pose, o, rot), "probabilities": probs,
            "realism": float(torch.sigmoid(db[0].double())),
            "attention": att[0].double().numpy()}


def response_json(model, result, name="model"):
    """The docs/api.md response object of a react() result."""
    labels = model.classes + [SYNTHESIZED]
    probs = result["probabilities"]
    T, J = result["reaction"].shape[:2]
    return {"model": name, "frames": T, "joints": J,
            "reaction": result["reaction"].tolist(),
            "classes": {"labels": labels, "probabilities": probs.tolist(),
                        "predicted": labels[int(np.argmax(probs[:-1]))]},
            "realism": result["realism"],
            "attention": result["attention"].tolist()}

# ---------------------------------------------------------------- test cases

# Rest poses in a local frame: facing +z, left at +x, y up, feet at y = 0.
_REST = {
    "hh8": [(0, 1.20, 0), (0, 1.62, 0), (0.18, 1.45, 0), (-0.18, 1.45, 0),
            (0.24, 1.18, 0.03), (-0.24, 1.18, 0.03), (0.27, 0.93, 0.08),
            (-0.27, 0.93, 0.08)],
    "sbu15": [(0, 1.65, 0), (0, 1.45, 0), (0, 1.15, 0), (0.18, 1.42, 0),
              (0.24, 1.15, 0.03), (0.27, 0.90, 0.08), (-0.18, 1.42, 0),
              (-0.24, 1.15, 0.03), (-0.27, 0.90, 0.08), (0.10, 0.92, 0),
              (0.11, 0.50, 0.02), (0.11, 0.06, 0), (-0.10, 0.92, 0),
              (-0.11, 0.50, 0.02), (-0.11, 0.06, 0)],
}
_HANDS = {"hh8": (6, 7, 4, 5), "sbu15": (5, 8, 4, 7)}  # hand_l hand_r elbow_l elbow_r


def yaw_matrix(psi):
    """Rotation by psi about +y."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def actor_motion(skel_name, frames, fps, rng):
    """A smooth, plausible local-frame actor motion [T,J,3] (arms swinging,
    body swaying and stepping slowly forward)."""
    rest = np.array(_REST[skel_name], dtype=np.float64)
    hl, hr, el, er = _HANDS[skel_name]
    t = np.arange(frames) / fps
    w = rng.uniform(2.0, 5.0, size=3)
    ph = rng.uniform(0, 2 * math.pi, size=3)
    seq = np.repeat(rest[None], frames, axis=0)
    seq[:, hl, 1] += 0.25 * np.sin(w[0] * t + ph[0])
    seq[:, hl, 2] += 0.20 * (1 - np.cos(w[0] * t + ph[0]))
    seq[:, el, 1] += 0.10 * np.sin(w[0] * t + ph[0])
    seq[:, hr, 2] += 0.15 * (1 + np.sin(w[1] * t + ph[1]))
    seq[:, er, 2] += 0.06 * (1 + np.sin(w[1] * t + ph[1]))
    seq[:, :, 0] += 0.03 * np.sin(w[2] * t + ph[2])[:, None]
    seq[:, :, 2] += 0.15 * t[:, None]
    return seq + rng.normal(0, 0.003, size=seq.shape)


def make_request(skel_name, frames, fps, rng, seeded):
    """(actor world [T,J,3], reactor_start [J,3] or None): A about 1 m from
    the origin at a random yaw; B about 1 m in front of A, facing A."""
    psi = rng.uniform(-math.pi, math.pi)
    theta = rng.uniform(-math.pi, math.pi)
    pos = np.array([math.cos(theta), 0.0, math.sin(theta)]) * rng.uniform(0.8, 1.2)
    rot = yaw_matrix(psi)
    actor = actor_motion(skel_name, frames, fps, rng) @ rot.T + pos
    if not seeded:
        return actor, None
    rest = np.array(_REST[skel_name]) + rng.normal(0, 0.01, size=(len(_REST[skel_name]), 3))
    b_local = rest @ yaw_matrix(math.pi).T + np.array([0.0, 0.0, 1.0])
    return actor, b_local @ rot.T + pos


def make_case(out_dir, skeleton="hh8", he=6, ha=5, hd=7, hdisc=4,
              attention="offline", start="zero", frames=40, seed=1, output="absolute",
              skip=False, disc_velocity=False, preroll=0):
    """Write model.safetensors, request.json and expected.json (float64)
    into out_dir; returns the model as read back from the file."""
    os.makedirs(out_dir, exist_ok=True)
    skel = SKELETONS[skeleton]
    model = Model(skel, DEFAULT_CLASSES[skeleton], he, ha, hd, hdisc,
                  attention, start, DEFAULT_FPS[skeleton], output, skip,
                  disc_velocity, preroll).randomize(seed)
    path = os.path.join(out_dir, "model.safetensors")
    model.save(path)
    model = Model.load(path)  # the F32-rounded weights the C tool sees
    rng = np.random.default_rng(seed)
    actor, seed_pose = make_request(skeleton, frames, model.fps, rng, start == "seeded")
    request = {"actor": actor.tolist(), "return": ["classes", "attention"]}
    if seed_pose is not None:
        request["reactor_start"] = seed_pose.tolist()
    result = react(model, actor, seed_pose)
    _write_json(os.path.join(out_dir, "request.json"), request)
    _write_json(os.path.join(out_dir, "expected.json"), response_json(model, result))
    return model


def infer_file(model_path, request_path, out_path, causal=None, dtype=torch.float64):
    """`reactgan infer` in the reference: request JSON in, docs/api.md response out."""
    model = Model.load(model_path, dtype)
    with open(request_path) as f:
        req = json.load(f)
    seed = req.get("reactor_start")
    result = react(model, np.array(req["actor"], dtype=np.float64),
                   None if seed is None else np.array(seed, dtype=np.float64), causal)
    resp = response_json(model, result, os.path.splitext(os.path.basename(model_path))[0])
    want = req.get("return", [])
    for key, field in (("classes", "realism"), ("attention", None)):
        if key not in want:
            resp.pop(key)
            if field:
                resp.pop(field)
    _write_json(out_path, resp)


def _write_json(path, obj):
    with open(path, "w") as f:
        json.dump(obj, f)
        f.write("\n")

# ---------------------------------------------------------------------- CLI


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    mc = sub.add_parser("make-case", help="random model, request and expected response")
    mc.add_argument("--skeleton", choices=sorted(SKELETONS), default="hh8")
    mc.add_argument("--he", type=int, default=6)
    mc.add_argument("--ha", type=int, default=5)
    mc.add_argument("--hd", type=int, default=7)
    mc.add_argument("--hdisc", type=int, default=4)
    mc.add_argument("--attention", choices=["offline", "causal"], default="offline")
    mc.add_argument("--start", choices=["zero", "seeded"], default="zero")
    mc.add_argument("--output", choices=["absolute", "residual", "anchored"], default="absolute")
    mc.add_argument("--skip", choices=["none", "actor", "actor-median3"], default="none")
    mc.add_argument("--frames", type=int, default=40)
    mc.add_argument("--seed", type=int, default=1)
    mc.add_argument("--out", required=True)
    inf = sub.add_parser("infer", help="POST /v1/react on a file (benchmark peer)")
    inf.add_argument("-m", "--model", required=True)
    inf.add_argument("-i", "--input", required=True)
    inf.add_argument("-o", "--output", required=True)
    inf.add_argument("--causal", action="store_true", help="force causal attention")
    inf.add_argument("--float32", action="store_true", help="compute in float32")
    args = ap.parse_args(argv)
    if args.cmd == "infer":
        infer_file(args.model, args.input, args.output, True if args.causal else None,
                   torch.float32 if args.float32 else torch.float64)
        return 0
    make_case(args.out, args.skeleton, args.he, args.ha, args.hd, args.hdisc,
              args.attention, args.start, args.frames, args.seed, args.output,
              args.skip)
    return 0


if __name__ == "__main__":
    sys.exit(main())
