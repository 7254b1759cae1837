#!/usr/bin/env python3
"""Where in the window a reactor's error and its jumps are: the per-frame
profile `reactgan eval --profile` writes, as a table and a picture.

    build/reactgan eval --data ../shared/data/hh --format hh \\
        --models 'hh8=runs/r6/hh8/fold{k}.safetensors' --profile profile.json
    python3 scripts/plot_start_step.py --profile profile.json --rows hh8 \\
        -o docs/img/start_step.png

For each frame t of the eval's windows (pooled over every fold's test
windows) the profile has the mean AFD of frame t alone, the same with that
frame's root put on the truth's (the pose without where it stands), and
the mean step into frame t of the faster hand and of the root.  A
zero-start model's first step (docs/results.md, "The zero-start models'
first frame") is frame 1 of the steps; whether frame 0 is also its worst
pose is frame 0 of the errors.  Uses matplotlib (Debian's
python3-matplotlib).
"""
import argparse
import json
import os
import statistics
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

FIRST = 6  # frames the table shows before the mean of the rest


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except OSError as e:
        raise SystemExit(f"{os.path.basename(sys.argv[0])}: {path}: {e.strerror} "
                         "(write it with reactgan eval --profile)")


def later(values):
    """The mean over frames 2..T-1, as reactgan eval's start_step_vs_later
    takes it: the frames after the start."""
    return statistics.mean(values[2:])


def table(rows):
    head = " ".join(f"{t:>7}" for t in range(FIRST))
    lines = [f"{'row':<24} {'quantity':<18} {head} {'mean 2+':>9}"]
    for r in rows:
        for key, fmt in (("afd_m", "{:7.3f}"), ("afd_root_placed_m", "{:7.3f}"),
                         ("hand_step_mm", "{:7.1f}"), ("root_step_mm", "{:7.1f}")):
            v = r[key]
            cells = " ".join("      -" if x is None else fmt.format(x) for x in v[:FIRST])
            lines.append(f"{r['name']:<24} {key:<18} {cells} {fmt.format(later(v)):>9}")
    return "\n".join(lines)


def plot(rows, real, out):
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    T = len(real["hand_step_mm"])
    frames = range(T)
    for i, r in enumerate(rows):
        colour = f"C{i}"
        ax1.plot(frames, r["afd_m"], color=colour, label=f"{r['name']}: AFD of frame t")
        ax1.plot(frames, r["afd_root_placed_m"], color=colour, linestyle="--",
                 label=f"{r['name']}: same, frame t's root on the truth's")
        ax2.plot(frames[1:], r["hand_step_mm"][1:], color=colour, label=f"{r['name']}: hand")
        ax2.plot(frames[1:], r["root_step_mm"][1:], color=colour, linestyle="--",
                 label=f"{r['name']}: root")
    ax2.plot(frames[1:], real["hand_step_real_mm"][1:], color="black", label="real B: hand")
    ax2.plot(frames[1:], real["root_step_real_mm"][1:], color="black", linestyle="--",
             label="real B: root")
    ax1.set_ylabel("error (m)")
    ax1.set_ylim(bottom=0)
    ax1.set_title(f"Per frame over {rows[0]['windows']} test windows: the error, and the step "
                  "into frame t", fontsize=10)
    ax2.set_ylabel("step into frame t (mm)\n(the faster hand; the root)")
    ax2.set_xlabel("frame t of the window")
    ax2.set_ylim(bottom=0)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(out, dpi=100)


# eval's last baseline rows, after which it writes the models (files from
# before the ninth session end with the first)
REFERENCES = ("real B smoothed", "real B despiked")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", required=True, help="reactgan eval --profile's JSON")
    ap.add_argument("--rows", default="", help="rows to show, comma-separated (default: the "
                    "rows after the reference rows, the models)")
    ap.add_argument("-o", "--out", help="also draw the picture here (PNG)")
    a = ap.parse_args()
    prof = load(a.profile)
    by_name = {r["name"]: r for r in prof["rows"]}
    names = [n for n in a.rows.split(",") if n]
    if not names:  # the models: eval writes them after its baselines
        all_names = [r["name"] for r in prof["rows"]]
        last = max((all_names.index(n) for n in REFERENCES if n in all_names), default=None)
        if last is None:
            raise SystemExit(f"plot_start_step.py: {a.profile}: no reference row ({', '.join(REFERENCES)})"
                             f" to find the models after; name them with --rows (rows: {', '.join(all_names)})")
        names = all_names[last + 1:]
    missing = [n for n in names if n not in by_name]
    if missing or not names:
        raise SystemExit(f"plot_start_step.py: {a.profile}: no row {', '.join(missing) or '(none)'}"
                         f"; rows: {', '.join(by_name)}")
    rows = [by_name[n] for n in names]
    print(table(rows + [by_name["real B"]]))
    if a.out:
        plot(rows, by_name["real B"], a.out)
    for r in rows:
        print(f"plot_start_step: {r['name']}: start step {r['hand_step_mm'][1]:.1f} mm "
              f"(real {r['hand_step_real_mm'][1]:.1f}), {r['hand_step_mm'][1] / later(r['hand_step_mm']):.1f}x "
              f"its mean later step; frame 0 error {r['afd_m'][0]:.3f} m "
              f"(root placed {r['afd_root_placed_m'][0]:.3f}) against {later(r['afd_m']):.3f} "
              f"({later(r['afd_root_placed_m']):.3f}) later")


if __name__ == "__main__":
    main()
