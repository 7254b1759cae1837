#!/usr/bin/env python3
"""Markdown tables for docs/results.md from `reactgan eval --json` output.

    python3 scripts/results_tables.py runs/eval.json > runs/tables.md
"""
import json
import sys

METRICS = [("afd_m", "AFD (m)", 3), ("mpjpe_mm", "MPJPE (mm)", 1),
           ("bone_error_mm", "bone-length error (mm)", 1), ("jitter_mm", "jitter (mm/frame²)", 2),
           ("accuracy", "recognition accuracy", 3)]


def fmt(v, digits):
    return "–" if v is None else f"{v:.{digits}f}"


def table(res, key, title, digits):
    rows = [r for r in res["rows"] if r["overall"].get(key) is not None]
    if not rows:
        return ""
    classes = list(rows[0]["classes"])
    out = [f"**{title}**", "", "| method | " + " | ".join(classes) + " | overall |",
           "|---|" + "---:|" * (len(classes) + 1)]
    for r in rows:
        cells = [fmt(r["classes"][c].get(key), digits) for c in classes]
        out.append(f"| {r['name']} | " + " | ".join(cells) + f" | {fmt(r['overall'].get(key), digits)} |")
    return "\n".join(out) + "\n"


def main(path):
    with open(path) as f:
        res = json.load(f)
    print(f"Folds (held-out pairs): {res['folds']}; windows of {res['window']} frames every "
          f"{res['stride']}.\n")
    for key, title, digits in METRICS:
        t = table(res, key, title, digits)
        if t:
            print(t)


if __name__ == "__main__":
    main(sys.argv[1])
