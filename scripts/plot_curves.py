#!/usr/bin/env python3
"""Training curves of `reactgan train` (OUT.curve.jsonl) drawn as a PNG.

    python3 scripts/plot_curves.py model.safetensors.curve.jsonl [more.jsonl ...] -o curves.png

One column per run: the loss terms (L_D, L_G and each of L_G's terms), the
validation AFD (and the held-out test's, when the run reported one), and the
motion of the validation reactions against the real reactor (hand-speed and
jitter ratios, 1 = moves like the real person, with the 0.8-1.25 band), with
the kept epoch marked.  Uses matplotlib (Debian's python3-matplotlib).
"""
import argparse
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read_curve(path):
    rows = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError as e:
                sys.exit(f"{path}:{n}: not a JSON line ({e.msg})")
    if not rows:
        sys.exit(f"{path}: no epochs")
    return rows


def series(rows, *keys):
    xs, ys = [], []
    for r in rows:
        v = r
        for k in keys:
            v = v.get(k) if isinstance(v, dict) else None
        if isinstance(v, (int, float)):
            xs.append(r["epoch"])
            ys.append(v)
    return xs, ys


def kept_epoch(rows):
    kept = [r["epoch"] for r in rows if r.get("kept")]
    return kept[-1] if kept else None


def draw(rows, name, axes):
    ax_loss, ax_afd, ax_motion = axes
    for key, label in [("l_d", "L_D"), ("g_adv", "adv"), ("g_cls", "cls"), ("bone", "bone"),
                       ("con", "con"), ("l1", "L1"), ("vel", "vel"), ("speed", "speed"),
                       ("att", "att")]:
        xs, ys = series(rows, key)
        if ys and max(abs(y) for y in ys) > 0:
            ax_loss.plot(xs, ys, label=label, lw=1)
    ax_loss.set_yscale("log")
    ax_loss.set_title(name, fontsize=9)
    ax_loss.set_ylabel("loss (log)")
    ax_loss.legend(fontsize=6, ncol=2)
    for where, style in [("val", "-"), ("test", "--")]:
        xs, ys = series(rows, where, "afd_m")
        if ys:
            ax_afd.plot(xs, ys, style, label=f"{where} AFD", lw=1.2)
    ax_afd.set_ylabel("AFD (m)")
    if not series(rows, "val", "afd_m")[1] and not series(rows, "test", "afd_m")[1]:
        # trained on every subject (the shipped models): nothing held out to score
        for ax in (ax_afd, ax_motion):
            ax.text(0.5, 0.5, "no held-out data\n(trained on every subject;\nsee the folds' curves)",
                    ha="center", va="center", fontsize=8, color="grey", transform=ax.transAxes)
    else:
        ax_afd.legend(fontsize=6)
    ax_motion.axhspan(0.8, 1.25, color="tab:green", alpha=0.12, lw=0)
    for key, label in [("hand_ratio", "hand speed"), ("jitter_ratio", "jitter"),
                       ("att_variation", "attention row variation")]:
        xs, ys = series(rows, "val", key)
        if ys:
            ax_motion.plot(xs, ys, label=label, lw=1.2)
    ax_motion.axhline(1.0, color="grey", lw=0.6)
    ax_motion.set_ylabel("ratio to real B")
    ax_motion.set_xlabel("epoch")
    if ax_motion.get_legend_handles_labels()[0]:
        ax_motion.legend(fontsize=6)
    k = kept_epoch(rows)
    for ax in axes:
        ax.grid(alpha=0.3)
        if k:
            ax.axvline(k, color="tab:red", lw=0.8, ls=":")


def run_name(path):
    """The title of a run: its file's name, with its folder's for a fold
    (runs/hh8/fold5.safetensors.curve.jsonl -> hh8 fold5)."""
    name = os.path.basename(path).replace(".safetensors.curve.jsonl", "").replace(".curve.jsonl", "")
    folder = os.path.basename(os.path.dirname(os.path.abspath(path)))
    return f"{folder} {name}" if name.startswith("fold") else name


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("curves", nargs="+", help="OUT.curve.jsonl files of reactgan train")
    ap.add_argument("-o", "--out", required=True, help="the PNG to write")
    args = ap.parse_args()
    runs = [(run_name(p), read_curve(p)) for p in args.curves]
    fig, axes = plt.subplots(3, len(runs), figsize=(3.2 * len(runs) + 0.6, 7.5), squeeze=False,
                             sharex="col")
    for i, (name, rows) in enumerate(runs):
        draw(rows, name, [axes[0][i], axes[1][i], axes[2][i]])
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
