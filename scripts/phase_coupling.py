#!/usr/bin/env python3
"""How much of the reactor's hand motion the actor's says, per class.

    python3 scripts/phase_coupling.py [--data ../shared/data/hh] [--max-lag 8] [--seed 1]

For each 40-frame window (every 20 frames, as `reactgan eval` cuts them)
of each annotated interaction: the most active hand axis of each person
(of the two hands' x, y and z, the one whose frame-to-frame velocity has
the largest energy; positions through a 3-frame median first, so that a
one-frame tracking glitch does not choose it), and the largest absolute
correlation between the actor's and the reactor's velocity on it over lags
of -MAX_LAG..MAX_LAG frames. The same for the actor against the reactor of
a random window of the same class from another pair, who did not see this
actor: the figure chance gives. Where the two are alike, the reactor's
hand does not follow the actor's in time, so no model that sees only the
actor can know the reactor's phase; a reactor that minimises its error
then holds the middle of a wave instead of waving. docs/results.md
("Why waving stays under the band") quotes the output.
"""
import argparse
import random
import statistics

from hh_recordings import recordings

WINDOW, STRIDE, HANDS = 40, 20, (6, 7)


def median3(x):
    return [x[0]] + [sorted(x[t - 1:t + 2])[1] for t in range(1, len(x) - 1)] + [x[-1]]


def active_velocity(frames):
    """The velocity of the most active hand axis (the largest energy)."""
    best = None
    for j in HANDS:
        for ax in range(3):
            x = median3([f[j][ax] for f in frames])
            v = [x[t] - x[t - 1] for t in range(1, len(x))]
            e = sum(u * u for u in v)
            if best is None or e > best[0]:
                best = (e, v)
    return best[1]


def corr(a, b):
    """Pearson's r; 0 for a hand that did not move on that axis."""
    try:
        return statistics.correlation(a, b)
    except statistics.StatisticsError:  # a constant series
        return 0.0


def coupling(va, vb, max_lag):
    """max over lags L of |corr(actor at t, reactor at t + L)|"""
    best = 0.0
    for lag in range(-max_lag, max_lag + 1):
        a, b = (va[:len(va) - lag], vb[lag:]) if lag >= 0 else (va[-lag:], vb[:len(vb) + lag])
        best = max(best, abs(corr(a, b)))
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/data/hh")
    ap.add_argument("--max-lag", type=int, default=8, help="frames either way (8: 0.27 s at 30 Hz)")
    ap.add_argument("--seed", type=int, default=1, help="for the other-pair reactors")
    args = ap.parse_args()
    wins = {}
    for cls, pair, a, b in recordings(args.data):
        for w0 in range(0, len(b) - WINDOW + 1, STRIDE):
            wins.setdefault(cls, []).append(
                (pair, active_velocity(a[w0:w0 + WINDOW]), active_velocity(b[w0:w0 + WINDOW])))
    rng = random.Random(args.seed)
    print("| class | windows | paired | other pair | paired > 0.6 | other pair > 0.6 |")
    print("|---|---:|---:|---:|---:|---:|")
    for cls, ws in wins.items():
        paired = [coupling(va, vb, args.max_lag) for _, va, vb in ws]
        other = [coupling(va, rng.choice([w for w in ws if w[0] != p])[2], args.max_lag)
                 for p, va, _ in ws]
        share = lambda xs: sum(x > 0.6 for x in xs) / len(xs)  # noqa: E731
        print(f"| {cls} | {len(ws)} | {statistics.median(paired):.2f} | {statistics.median(other):.2f} | "
              f"{share(paired):.2f} | {share(other):.2f} |")


if __name__ == "__main__":
    main()
