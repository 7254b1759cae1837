"""The benchmark tools docs/performance.md's figures come from, run for real
at their smallest: tests/bench/daemon_bench.py starts the real build/reactd
with the flags --reactd-arg passes (and says so in its figure line), a bad
flag stops it with reactd's own message and a non-zero status, and
tests/bench/ab_rounds.py's medians and ranges are the right ones over
interleaved rounds.  Nothing here asserts a time: only that the figures
are made, labelled and summed as the page says."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "tests" / "bench"
REACTD = Path(os.environ.get("REACTD_BIN") or ROOT / "build" / "reactd")
MODEL = ROOT / "model" / "weights" / "hh8.safetensors"


def lines(text):
    out = []
    for ln in text.splitlines():
        try:
            d = json.loads(ln)
        except ValueError:
            continue
        if isinstance(d, dict):
            out.append(d)
    return out


def daemon_bench(*extra, timeout=120):
    return subprocess.run([sys.executable, str(BENCH / "daemon_bench.py"), "--reactd", str(REACTD),
                           "--model", str(MODEL), "--seconds", "1", "--connections", "4", *extra],
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.skipif(not os.access(REACTD, os.X_OK), reason="build/reactd not built")
def test_daemon_bench_passes_its_flags():
    p = daemon_bench("--reactd-arg=--precision=int8", "--user-env")
    assert p.returncode == 0, p.stderr
    react = [d for d in lines(p.stdout) if d.get("figure") == "daemon_react"]
    assert len(react) == 1, p.stdout
    r = react[0]
    assert r["reactd_args"] == "--precision=int8" and r["user_env"] is True, r
    assert r["req_per_s"] > 0 and r["connections"] == 4, r
    assert r.get("non_2xx", 0) == 0, r


@pytest.mark.skipif(not os.access(REACTD, os.X_OK), reason="build/reactd not built")
def test_daemon_bench_names_a_bad_flag():
    """The flag reaches reactd: its refusal comes back, with a non-zero status."""
    p = daemon_bench("--reactd-arg=--precision=fp8", timeout=60)
    assert p.returncode != 0
    assert "reactd did not start (--precision=fp8)" in p.stderr, p.stderr
    assert 'unknown precision "fp8"' in p.stderr, p.stderr
    assert not [d for d in lines(p.stdout) if d.get("figure") == "daemon_react"]


FAKE = '''import json, os, sys
state, label = sys.argv[1], sys.argv[2]
n = int(open(state).read()) if os.path.exists(state) else 0
open(state, "w").write(str(n + 1))
values = {"a": [5.0, 1.0, 3.0], "b": [10.0, 30.0, 20.0]}[label]
print("noise that is not JSON")
print(json.dumps({"figure": "offline", "impl": "c", "threads": 1, "median_ms": values[n % 3],
                  "load1": 0.5}))
'''


def test_ab_rounds_medians_over_interleaved_rounds(tmp_path):
    fake = tmp_path / "fake.py"
    fake.write_text(FAKE)
    raw = tmp_path / "raw.jsonl"
    cmds = [f"{label}={sys.executable} {fake} {tmp_path / label} {label}" for label in "ab"]
    p = subprocess.run([sys.executable, str(BENCH / "ab_rounds.py"), "--rounds", "3",
                        "--fields", "median_ms", "--raw", str(raw), *cmds],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    got = {d["label"]: d for d in lines(p.stdout) if "label" in d}
    assert got["a"]["median_ms"] == 3.0 and got["a"]["median_ms_range"] == [1.0, 5.0], got
    assert got["b"]["median_ms"] == 20.0 and got["b"]["median_ms_range"] == [10.0, 30.0], got
    assert got["a"]["rounds"] == 3 and got["a"]["load1_range"] == [0.5, 0.5], got
    kept = lines(raw.read_text())
    assert len(kept) == 6, kept
    # interleaved: each round runs a, then b
    assert [(d["_round"], d["_label"]) for d in kept] == \
        [(r, lab) for r in range(3) for lab in "ab"], kept
