#!/usr/bin/python3
"""Interleaved A/B rounds of benchmark commands, medians per figure.

    tests/bench/ab_rounds.py --rounds 3 \\
        'base=/tmp/bench-base --model M --figures offline' \\
        'avx512=build/bench/bench --model M --figures offline' \\
        'avx2=env REACTD_KERNELS=avx2 build/bench/bench --model M --figures offline' \\
        'peer=/usr/bin/python3 tests/bench/peer/bench_peer.py --model M --figures offline --onnx O'

Each round runs every command once, in the order given, so that a change in
the machine's load hits all of them alike (docs/performance.md).  Every
command prints figure lines (tests/bench/benchlib.py's JSON); the lines are
keyed by label, impl, figure, threads and B, and the summary gives, per key,
the median of each numeric field named by --fields over the rounds, its
range, and the 1-minute load average seen by the lines.  --raw FILE keeps
every line with its round and label."""
import argparse
import json
import shlex
import statistics
import subprocess
import sys

FIELDS = "median_ms,us_per_frame_median,seq_per_s,s_per_epoch,cpu_median_ms"


def run(label, cmd, rnd, raw):
    proc = subprocess.run(shlex.split(cmd), capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        sys.stderr.write(f"{label}: rc {proc.returncode}\n{proc.stderr[-2000:]}\n")
    lines = []
    for ln in proc.stdout.splitlines():
        try:
            d = json.loads(ln)
        except ValueError:
            continue
        if isinstance(d, dict) and "figure" in d:
            d["_label"], d["_round"] = label, rnd
            lines.append(d)
            if raw:
                raw.write(json.dumps(d) + "\n")
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--fields", default=FIELDS)
    ap.add_argument("--raw", default="")
    ap.add_argument("commands", nargs="+", help="LABEL=COMMAND")
    args = ap.parse_args()
    cmds = []
    for c in args.commands:
        label, sep, cmd = c.partition("=")
        if not sep or not label or not cmd:
            ap.error(f"{c!r}: expected LABEL=COMMAND")
        cmds.append((label, cmd))
    raw = open(args.raw, "w") if args.raw else None
    lines = []
    for rnd in range(args.rounds):
        for label, cmd in cmds:
            lines += run(label, cmd, rnd, raw)
    if raw:
        raw.close()
    fields = args.fields.split(",")
    groups = {}
    for d in lines:
        key = (d["_label"], d.get("impl"), d["figure"], d.get("threads"), d.get("B"))
        groups.setdefault(key, []).append(d)
    for key in sorted(groups, key=lambda k: (k[2], str(k[4]), str(k[3]), k[0])):
        ds = groups[key]
        loads = [d.get("load1", 0) for d in ds]
        out = {"label": key[0], "impl": key[1], "figure": key[2], "threads": key[3]}
        if key[4] is not None:
            out["B"] = key[4]
        for f in fields:
            v = [d[f] for d in ds if isinstance(d.get(f), (int, float))]
            if v:
                out[f] = round(statistics.median(v), 4)
                out[f + "_range"] = [round(min(v), 4), round(max(v), 4)]
        if "kernels" in ds[0]:
            out["kernels"] = ds[0]["kernels"]
        out["rounds"] = len(ds)
        out["load1_range"] = [min(loads), max(loads)]
        print(json.dumps(out))


if __name__ == "__main__":
    main()
