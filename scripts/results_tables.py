#!/usr/bin/env python3
"""Markdown tables for docs/results.md from `reactgan eval --json` output.

    python3 scripts/results_tables.py runs/eval.json [runs/levers.json] > runs/tables.md

The first file gives the full tables (every measure per class); a second one
(the levers) gives one compact table of the overall figures per row.
"""
import json
import math
import sys

METRICS = [("afd_m", "AFD (m)", 3),
           ("afd_placed_m", "AFD with B's placement given (m; window-mean root moved onto the truth's)", 3),
           ("afd_start_placed_m", "AFD with B's place at the first frame given (m)", 3),
           ("mpjpe_mm", "MPJPE (mm)", 1),
           ("hand_ratio", "hand-speed ratio (generated / real; target 0.8-1.25)", 2),
           ("slow_hand_ratio", "hand-speed ratio over 5 frames (1/6 s)", 2),
           ("jitter_ratio", "jitter ratio (generated / real; target <= 1.5)", 2),
           ("speed_mm", "mean joint speed (mm/frame)", 2),
           ("hand_speed_mm", "hand speed (mm/frame)", 2),
           ("jitter_mm", "jitter (mm/frame²)", 2),
           ("bone_error_mm", "bone-length error (mm)", 1),
           ("att_entropy", "attention row entropy (1 = uniform)", 3),
           ("att_variation", "attention row-to-mean variation (target >= 0.1 offline)", 3),
           ("diversity_m", "diversity: mean AFD between 8 samples (m)", 3),
           ("sample_hand_ratio", "hand-speed ratio of the 8 samples", 2),
           ("accuracy", "recognition accuracy", 3)]

COMPACT = [("afd_m", "AFD", 3), ("afd_placed_m", "AFD placed", 3), ("hand_ratio", "hand", 2), ("slow_hand_ratio", "hand 1/6 s", 2),
           ("jitter_ratio", "jitter", 2), ("att_variation", "att. var.", 3),
           ("diversity_m", "diversity", 3), ("accuracy", "recognition", 3)]


def fmt(v, digits):
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def table(res, key, title, digits):
    rows = [r for r in res["rows"] if r["overall"].get(key) is not None]
    if not rows:
        return ""
    classes = list(rows[0]["classes"])
    out = [f"**{title}**", "", "| method | " + " | ".join(classes) + " | overall |",
           "|---|" + "---:|" * (len(classes) + 1)]
    for r in rows:
        cells = [fmt(r["classes"][c].get(key), digits) for c in classes]
        mark = " (trained on the test fold!)" if r.get("trained_on_test") else ""
        out.append(f"| {r['name']}{mark} | " + " | ".join(cells) +
                   f" | {fmt(r['overall'].get(key), digits)} |")
    return "\n".join(out) + "\n"


def compact(res):
    keys = [(k, t, d) for k, t, d in COMPACT
            if any(r["overall"].get(k) is not None for r in res["rows"])]
    out = ["| row | " + " | ".join(t for _, t, _ in keys) + " |",
           "|---|" + "---:|" * len(keys)]
    for r in res["rows"]:
        out.append(f"| {r['name']} | " +
                   " | ".join(fmt(r["overall"].get(k), d) for k, _, d in keys) + " |")
    return "\n".join(out) + "\n"


def main(paths):
    with open(paths[0]) as f:
        res = json.load(f)
    print(f"Folds (held-out pairs): {res['folds']}; windows of {res['window']} frames every "
          f"{res['stride']}.\n")
    for key, title, digits in METRICS:
        t = table(res, key, title, digits)
        if t:
            print(t)
    for p in paths[1:]:
        with open(p) as f:
            print(f"**{p}: overall figures of every row**\n")
            print(compact(json.load(f)))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
