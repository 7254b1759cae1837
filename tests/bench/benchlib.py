"""What the Python benchmarks share: the machine's description and the
figure line format of tests/bench/bench.c (one JSON object per figure)."""
import json
import math
import os


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


CPU, CORES = cpu_model(), os.cpu_count() or 1


def emit(impl, figure, threads, load, **kv):
    """One figure line: impl, figure, cpu, cores, threads, load1, then kv."""
    d = {"impl": impl, "figure": figure, "cpu": CPU, "cores": CORES, "threads": threads,
         "load1": round(load, 2)}
    d.update(kv)
    print(json.dumps(d), flush=True)


def quantile(v, q):
    """The q-quantile of v, nearest rank."""
    v = sorted(v)
    return v[max(0, min(len(v) - 1, math.ceil(q * len(v)) - 1))]
