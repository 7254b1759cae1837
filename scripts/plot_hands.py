#!/usr/bin/env python3
"""The reactor's hand over one window of a real recording, as the models
make it and as the real person did: what a viewer of the reaction sees.

    python3 scripts/plot_hands.py --data ../shared/data/hh --class shaking --pair 5 --rec 0 \\
        --first 30 --models hh8=runs/hh8/fold5.safetensors,... -o docs/img/hands.png

Each model (its fold for the held-out pair, so the recording is unseen) is
run by `reactgan infer` on the actor's frames of the window (seeded models
get the real reactor's first pose).  The figure has two rows: the height
of the reactor's more active hand over time, and that hand's speed frame
to frame, for the real reactor, the real reactor smoothed by a 67 ms
Gaussian (the same reference row as `reactgan eval`'s "real B smoothed":
the motion without the Kinect's frame-to-frame noise), and each model.
Uses matplotlib (Debian's python3-matplotlib).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CLASSES = {"w": "waving", "s": "shaking", "r": "rocket", "p": "parachute"}
HANDS = (6, 7)  # hand_l, hand_r in the hh joint order (data README)


def recording(data, cls, pair, rec):
    """(actor frames, reactor frames) in mm, inside the annotated interaction."""
    for line in open(os.path.join(data, "annotation.txt")):
        f = line.split()
        if len(f) < 6 or CLASSES.get(f[0]) != cls or int(f[1]) != pair or int(f[2]) != rec:
            continue
        start, stop, leader = int(f[3]), int(f[4]), int(f[5])
        users = []
        for u in (1, 2):
            path = os.path.join(data, cls, f"pair_{pair}_rec_{rec}_user_{u}.txt")
            frames = []
            for row in open(path):
                v = [float(x) for x in row.split()[2:]]
                frames.append([v[3 * j:3 * j + 3] for j in range(len(v) // 3)])
            users.append(frames[start:stop])
        return (users[0], users[1]) if leader == 0 else (users[1], users[0])
    sys.exit(f"plot_hands: no {cls} pair {pair} rec {rec} in {data}/annotation.txt")


def seeded(tool, model):
    out = subprocess.run([tool, "info", model], capture_output=True, text=True, check=True).stdout
    return any(l.split()[:2] == ["start", "seeded"] for l in out.splitlines())


def react(tool, model, actor, start):
    req = {"actor": actor, "units": "mm"}
    if start is not None:
        req["reactor_start"] = start
    with tempfile.TemporaryDirectory() as d:
        src, dst = os.path.join(d, "req.json"), os.path.join(d, "resp.json")
        with open(src, "w") as f:
            json.dump(req, f)
        p = subprocess.run([tool, "infer", "-m", model, "-i", src, "-o", dst],
                           capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(f"{os.path.basename(sys.argv[0])}: reactgan infer -m {model}: {p.stderr.strip()}")
        with open(dst) as f:
            return json.load(f)["reaction"]


def smoothed(frames, sigma=2.0):
    """The same Gaussian as reactgan eval's reference row (3 sigma, renormalized at the ends)."""
    reach, n = math.ceil(3 * sigma), len(frames)
    out = []
    for t in range(n):
        ws = [(s, math.exp(-(s - t) ** 2 / (2 * sigma * sigma)))
              for s in range(max(0, t - reach), min(n, t + reach + 1))]
        total = sum(w for _, w in ws)
        out.append([[sum(w * frames[s][j][a] for s, w in ws) / total for a in range(3)]
                    for j in range(len(frames[t]))])
    return out


def speed(frames, j):
    return [math.dist(frames[t][j], frames[t - 1][j]) for t in range(1, len(frames))]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--class", dest="cls", required=True, choices=sorted(CLASSES.values()))
    ap.add_argument("--pair", type=int, required=True)
    ap.add_argument("--rec", type=int, default=0)
    ap.add_argument("--first", type=int, default=0, help="first frame inside the interaction")
    ap.add_argument("--frames", type=int, default=40, help="window length (the models train on 40)")
    ap.add_argument("--models", required=True, help="NAME=PATH,... ({k} in PATH: the pair)")
    ap.add_argument("--tool", default="build/reactgan")
    ap.add_argument("-o", "--out", required=True)
    a = ap.parse_args()
    actor, reactor = recording(a.data, a.cls, a.pair, a.rec)
    lo, hi = a.first, a.first + a.frames
    if hi > len(actor):
        sys.exit(f"plot_hands: the interaction has {len(actor)} frames, the window ends at {hi}")
    actor, reactor = actor[lo:hi], reactor[lo:hi]
    hand = max(HANDS, key=lambda j: sum(speed(smoothed(reactor), j)))
    rows = [("real B", reactor, "black", "-"), ("real B smoothed", smoothed(reactor), "grey", "--")]
    palette = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    for i, spec in enumerate(a.models.split(",")):
        name, _, path = spec.partition("=")
        path = path.replace("{k}", str(a.pair))
        start = reactor[0] if seeded(a.tool, path) else None
        rows.append((name, react(a.tool, path, actor, start), palette[i % len(palette)], "-"))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for name, frames, colour, style in rows:
        top.plot([f[hand][1] for f in frames], color=colour, linestyle=style, label=name)
        sp = speed(frames, hand)
        bottom.plot(range(1, len(frames)), sp, color=colour, linestyle=style,
                    label=f"{name} (mean {sum(sp) / len(sp):.1f})")
    side = "left" if hand == 6 else "right"
    top.set_title(f"{a.cls}, pair {a.pair} rec {a.rec}, frames {lo}-{hi - 1} of the interaction: "
                  f"the reactor's {side} hand", fontsize=10)
    top.set_ylabel("hand height (mm)")
    bottom.set_ylabel("hand speed (mm/frame)")
    bottom.set_xlabel("frame (30 Hz)")
    top.legend(fontsize=8)
    bottom.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out, dpi=100)
    print(f"plot_hands: {a.out}")


if __name__ == "__main__":
    main()
