#!/usr/bin/env python3
"""Where B stands, seen from above in A's canonical frame: the real
reactor's place in the first window of every recording against a
zero-start model's, each recording's model the fold that did not see it.

    python3 scripts/plot_placement.py --data ../shared/data/hh \
        --model 'hh8=runs/r6/hh8/fold{k}.safetensors' -o docs/img/placement.png

The canonical frame is docs/model.md §2's: A's root at the origin, A facing
+z.  A place is the window-mean root joint (the torso), the translation
reactgan eval's "AFD with B's placement given" takes out.  docs/results.md,
"Where B stands", shows the picture.
"""
import argparse
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from hh_recordings import recordings  # noqa: E402
from plot_hands import react  # noqa: E402  (reactgan infer on one actor)

ROOT, LEFT, RIGHT = 0, 2, 3  # torso, shoulder_l, shoulder_r: hh8's root and facing joints
COLOURS = {"waving": "tab:blue", "shaking": "tab:orange", "rocket": "tab:green",
           "parachute": "tab:red"}


def canonical(first):
    """x, z of a point in the frame of A's first pose (mm)."""
    o = first[ROOT]
    ax, az = first[LEFT][0] - first[RIGHT][0], first[LEFT][2] - first[RIGHT][2]
    n = math.hypot(ax, az)
    fx, fz = -az / n, ax / n
    return lambda p: (fz * (p[0] - o[0]) - fx * (p[2] - o[2]), fx * (p[0] - o[0]) + fz * (p[2] - o[2]))


def place(frames, to_canon):
    xs, zs = zip(*(to_canon(f[ROOT]) for f in frames))
    return sum(xs) / len(xs) / 1000, sum(zs) / len(zs) / 1000  # metres


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--model", required=True, help="NAME=PATH, {k} in PATH: the held-out pair")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--tool", default="build/reactgan")
    ap.add_argument("-o", "--out", required=True)
    a = ap.parse_args()
    name, _, pattern = a.model.partition("=")
    fig, ax = plt.subplots(figsize=(6.5, 6))
    ax.plot([0], [0], marker="^", color="black", markersize=12, linestyle="none")
    ax.annotate("A (facing +z)", (0, 0), textcoords="offset points", xytext=(8, -4))
    errors = []
    for cls, pair, actor, reactor in recordings(a.data):
        if len(actor) < a.frames:
            continue
        actor, reactor = actor[:a.frames], reactor[:a.frames]
        to_canon = canonical(actor[0])
        real = place(reactor, to_canon)
        gen = place(react(a.tool, pattern.replace("{k}", str(pair)), actor, None), to_canon)
        errors.append(math.dist(real, gen))
        ax.plot(*real, marker="o", color=COLOURS[cls], linestyle="none")
        ax.plot(*gen, marker="o", markerfacecolor="none", color=COLOURS[cls], linestyle="none")
        ax.plot([real[0], gen[0]], [real[1], gen[1]], color=COLOURS[cls], linewidth=0.6)
    for cls, colour in COLOURS.items():
        ax.plot([], [], marker="o", color=colour, linestyle="none", label=cls)
    ax.plot([], [], marker="o", color="grey", linestyle="none", label="real B")
    ax.plot([], [], marker="o", markerfacecolor="none", color="grey", linestyle="none",
            label=f"{name} (held-out fold)")
    ax.set_aspect("equal")
    ax.set_xlabel("x, A's left (m)")
    ax.set_ylabel("z, ahead of A (m)")
    ax.set_title(f"Where B stands in the first window of each of {len(errors)} recordings\n"
                 f"(window-mean torso; {name} misses it by {sum(errors) / len(errors):.2f} m "
                 f"on average)", fontsize=10)
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(a.out, dpi=100)
    print(f"plot_placement: {a.out}: mean miss {sum(errors) / len(errors):.3f} m over "
          f"{len(errors)} recordings")


if __name__ == "__main__":
    main()
