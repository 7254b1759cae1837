#!/usr/bin/env python3
"""Count the actors' short tracking glitches in the hh recordings.

    python3 scripts/count_glitches.py [--data ../shared/data/hh] [--jump 0.08] [--back 0.04]

An event at frame t: some joint is more than JUMP metres from its place at
frame t-1, and is back within BACK metres of that place one frame later (a
one-frame glitch, which the skip's causal 3-frame median removes) or two
frames later while still more than JUMP away at t+1 (a two-frame one, which
passes through it).  Frames are counted once per event, whatever the number
of joints.  Only the annotated interaction of each recording, and only the
actor (the leader).  docs/results.md, "What was not done", quotes the output.
"""
import argparse

import numpy as np

from hh_recordings import recordings

def count(a, jump, back):
    one = two = 0
    for t in range(1, len(a) - 2):
        off = lambda k: np.linalg.norm(a[t + k] - a[t - 1], axis=1)  # noqa: E731
        out0, out1, out2 = off(0), off(1), off(2)
        one += bool(((out0 > jump) & (out1 < back)).any())
        two += bool(((out0 > jump) & (out1 > jump) & (out2 < back)).any())
    return one, two


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="../shared/data/hh")
    ap.add_argument("--jump", type=float, default=0.08)
    ap.add_argument("--back", type=float, default=0.04)
    args = ap.parse_args()
    frames = one = two = 0
    for _, _, actor, _ in recordings(args.data):
        a = np.array(actor) / 1000.0  # millimetres -> metres
        frames += len(a)
        o, t = count(a, args.jump, args.back)
        one += o
        two += t
    print(f"{frames} actor frames: {one} one-frame events, {two} two-frame events "
          f"(jump > {args.jump} m, back within {args.back} m)")


if __name__ == "__main__":
    main()
