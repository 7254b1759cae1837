#!/usr/bin/env python3
"""The hand-speed ratios of rows of `reactgan eval --json` files, per class,
against issue #13's band: where the reactors move as much as people do.

    python3 scripts/plot_motion.py \\
        --rows "hh8=runs/zero.json:hh8,real B despiked=runs/zero.json" -o docs/img/motion.png

Each --rows entry is LABEL=FILE or LABEL=FILE:ROW (ROW: the row's name in
that file, LABEL by default; split at the last colon unless FILE:ROW is
itself a file). The rows must be of one dataset (the same classes). Two panels, frame to frame (`hand_ratio`) and
over 5 frames, 1/6 s (`slow_hand_ratio`): one bar per row in each class and
overall, the band 0.8-1.25 shaded. Uses matplotlib (Debian's
python3-matplotlib).
"""
import argparse
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

BAND = (0.8, 1.25)


def fail(msg):
    sys.exit(f"{os.path.basename(sys.argv[0])}: {msg}")


def load_rows(spec):
    """[(label, {"classes": ..., "overall": ...})] from LABEL=FILE[:ROW],..."""
    out, files = [], {}
    for item in spec.split(","):
        label, eq, where = item.partition("=")
        if not eq or not label or not where:
            fail(f"--rows: '{item}': expected LABEL=FILE or LABEL=FILE:ROW")
        # FILE:ROW split at the last colon, unless the whole is a file (a
        # path with a colon in it)
        path, row = (where, "") if os.path.isfile(where) or ":" not in where else where.rsplit(":", 1)
        if path not in files:
            try:
                with open(path) as f:
                    files[path] = {r["name"]: r for r in json.load(f)["rows"]}
            except OSError as e:
                fail(f"{path}: {e.strerror}")
            except (ValueError, KeyError, TypeError):
                fail(f"{path}: not the JSON of reactgan eval --json")
        name = row or label
        if name not in files[path]:
            fail(f"{path}: no row '{name}' (it has: {', '.join(files[path])})")
        r = files[path][name]
        if not isinstance(r.get("classes"), dict) or not isinstance(r.get("overall"), dict):
            fail(f"{path}: row '{name}' has no per-class and overall figures")
        out.append((label, r))
    classes = list(out[0][1]["classes"])
    for label, r in out:
        if list(r["classes"]) != classes:
            fail(f"--rows: '{label}' has the classes {', '.join(r['classes'])}, "
                 f"the first row {', '.join(classes)}: rows of one dataset only")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", required=True, help="LABEL=FILE[:ROW],...")
    ap.add_argument("--title", default="hand speed / the real reactor's, pooled held-out windows")
    ap.add_argument("-o", "--out", required=True)
    args = ap.parse_args()
    rows = load_rows(args.rows)
    classes = list(rows[0][1]["classes"]) + ["overall"]
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    width = 0.8 / len(rows)
    for ax, key, name in ((axes[0], "hand_ratio", "frame to frame"),
                          (axes[1], "slow_hand_ratio", "over 1/6 s (5 frames)")):
        ax.axhspan(*BAND, color="tab:green", alpha=0.12, label="the band, 0.8-1.25")
        ax.axhline(1, color="grey", lw=0.8)
        for i, (label, r) in enumerate(rows):
            vals = [(r["classes"][c] if c != "overall" else r["overall"]).get(key) for c in classes]
            xs = [k + (i - (len(rows) - 1) / 2) * width for k in range(len(classes))]
            ax.bar(xs, [v or 0 for v in vals], width, label=label)
            for x, v in zip(xs, vals):
                if v is not None:
                    ax.text(x, v + 0.02, f"{v:.2f}", ha="center", va="bottom", fontsize=6.5)
        ax.set_ylabel(name)
        ax.set_ylim(0, 1.45)
    axes[1].set_xticks(range(len(classes)), classes)
    axes[0].legend(fontsize=7, ncol=3, loc="upper left")
    axes[0].set_title(args.title, fontsize=10)
    fig.tight_layout()
    try:
        fig.savefig(args.out, dpi=100)
    except OSError as e:
        fail(f"{args.out}: {e.strerror}")
    print(f"plot_motion: {args.out}")


if __name__ == "__main__":
    main()
