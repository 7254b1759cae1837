"""--precision bf16 and int8 (model/core/kern.h's bf16 and int8 GEMVs,
docs/performance.md steps 3 and 9): `reactgan infer --precision bf16|int8`
against f32 on windows of the real hh recordings (read in place from
../shared/data; skipped without them unless REACTD_REQUIRE_DATA=1) with the
shipped hh8 and hh8-online, within the tolerances below; `reactgan eval`
at each; the named errors of a bad value; and reactd started with
--precision bf16|int8 answers and says so in /v1/models and the log.  That
the kernels compute what a double reference of the same rounded or
quantized values does is tests/unit/test_bf16.c's and test_int8.c's."""
import json
import os
import subprocess
from pathlib import Path

import pytest
import requests

from reactd_testlib import Daemon, make_models, real_data, reactd_bin

ROOT = Path(__file__).resolve().parents[2]
TOOL = Path(os.environ.get("REACTGAN", ROOT / "build" / "reactgan"))
WEIGHTS = ROOT / "model" / "weights"
T = 40

# |bf16 - f32| over every coordinate of a window's reaction, in metres.
# Measured (docs/performance.md, "bf16 weights"), per window of T frames at
# stride 40 over every recording: hh8 median 1.1 mm, 99th percentile 22 mm,
# max 79 mm (244 windows); at stride 20 the max was 184 mm (470 windows).
# The large ones are windows where the model amplifies any rounding: there
# f32 with the portable kernels against f32 with the AVX-512 ones already
# differs by 84 um (its median is 0.4 um), and bf16's rounding is 2^15 times
# f32's.  So the test bounds the median tightly (a wrong weight, row or
# tail moves every window) and the max loosely (a blow-up).
MEDIAN_TOL_M = 0.005
MAX_TOL_M = 0.30
# |int8 - f32| likewise.  Measured (docs/performance.md, step 9) at stride
# 40 (244 windows): hh8 median 6.5 mm, 90th percentile 18 mm, 99th 95 mm,
# max 202 mm; hh8-online median 2.1 mm, max 20 mm.  int8 rounds every
# product's input to 8 bits with one scale per vector (bf16 keeps 8
# significant bits of every value, much finer for the small ones), W to 8
# bits with one scale per row, and at int8 the decoder's input product
# W_ih [x̂ ; r] is quantized too (f32 and bf16 keep it in f32 through
# enc_proj), so its median is 5-8x bf16's; the tolerances are set as bf16's:
# tight on the median (4.6x the measured one), loose on the max (2.5x).
TOLS = {"bf16": (MEDIAN_TOL_M, MAX_TOL_M), "int8": (0.030, 0.50)}


def hh_windows(stride=T, per_file=None):
    """(actor frames, reactor's first frame) windows of T frames from every
    recording: user 1 the actor, user 2 the reactor, mm -> m."""
    data = Path(real_data("hh", "annotation.txt")).parent
    out = []
    for a in sorted(data.glob("*/pair_*_user_1.txt")):
        b = a.with_name(a.name.replace("user_1", "user_2"))
        pa = [[float(v) / 1000 for v in l.split()[2:26]] for l in a.read_text().splitlines()]
        pb = [[float(v) / 1000 for v in l.split()[2:26]] for l in b.read_text().splitlines()]
        n = min(len(pa), len(pb))
        starts = list(range(0, n - T + 1, stride))[:per_file]
        for s in starts:
            act = [[r[3 * j:3 * j + 3] for j in range(8)] for r in pa[s:s + T]]
            out.append((act, [pb[s][3 * j:3 * j + 3] for j in range(8)]))
    return out


def infer(model, req_path, out_path, precision):
    p = subprocess.run([str(TOOL), "infer", "-m", str(model), "-i", str(req_path), "-o",
                        str(out_path), "--precision", precision],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(Path(out_path).read_text())["reaction"]


def pose_diffs(model, windows, tmp, precision="bf16"):
    """Per window, max |precision - f32| over the reaction's coordinates."""
    seeded = "start      seeded" in subprocess.run(
        [str(TOOL), "info", str(model)], capture_output=True, text=True).stdout
    out = []
    for i, (act, b0) in enumerate(windows):
        req = {"actor": act}
        if seeded:
            req["reactor_start"] = b0
        rq = Path(tmp) / f"req{i}.json"
        rq.write_text(json.dumps(req))
        f = infer(model, rq, Path(tmp) / "f32.json", "f32")
        b = infer(model, rq, Path(tmp) / f"{precision}.json", precision)
        out.append(max(abs(x - y) for fr, gr in zip(f, b)
                       for jf, jg in zip(fr, gr) for x, y in zip(jf, jg)))
    return out


@pytest.mark.parametrize("precision", ["bf16", "int8"])
@pytest.mark.parametrize("name", ["hh8", "hh8-online"])
def test_infer_near_f32_on_real_hh(tmp_path, name, precision):
    windows = hh_windows(stride=T, per_file=2)  # 80 windows, all 40 recordings
    d = sorted(pose_diffs(WEIGHTS / f"{name}.safetensors", windows, tmp_path, precision))
    med = d[len(d) // 2]
    print(f"{name} {precision}: {len(d)} windows, median {med:.3g} m, max {d[-1]:.3g} m")
    med_tol, max_tol = TOLS[precision]
    assert 0 < med <= med_tol and d[-1] <= max_tol, (med, d[-1])


# reactgan eval at bf16 / int8 against f32: the largest relative move of
# AFD and MPJPE allowed, and the largest rise of the jitter in mm/frame^2.
# Rounding adds a jitter of its own, about the same in millimetres whatever
# the model's, so its bound is absolute: a smoother model shows it as a
# larger share.  Measured on fold 1 (83 windows): the shipped hh8 of
# 2026-12-24 (before the velocity term) AFD 0.08390 -> 0.08408 m (+0.21%)
# at int8, MPJPE +0.26%, jitter 15.675 -> 16.415 (+0.74 mm/frame^2; bf16
# +0.03); an hh8 trained the same way with the velocity term (not shipped,
# docs/results.md) AFD 0.09194 -> 0.09197 (bf16) and 0.09197 (int8),
# jitter 8.682 -> 9.013 (bf16, +0.33) and 10.139 (int8, +1.46): its jitter
# is half the shipped one's, and 1% of it would have been 0.09.  The
# bounds leave 2-3x.
EVAL_TOL = {"bf16": 0.01, "int8": 0.10}
JITTER_RISE_MM = {"bf16": 1.0, "int8": 3.0}


@pytest.mark.parametrize("precision", ["bf16", "int8"])
def test_eval_on_real_hh(tmp_path, precision):
    """reactgan eval --precision bf16|int8 runs the generators at that
    precision (its batched path, B = 32, reads the same copies): the metrics
    move, but little."""
    data = Path(real_data("hh", "annotation.txt")).parent
    res = {}
    for prec in ("f32", precision):
        out = tmp_path / f"{prec}.json"
        p = subprocess.run([str(TOOL), "eval", "--data", str(data), "--format", "hh", "--folds",
                            "1", "--models", f"gen={WEIGHTS / 'hh8.safetensors'}", "--precision",
                            prec, "--json", str(out)], capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr
        res[prec] = {r["name"]: r for r in json.loads(out.read_text())["rows"]}["gen"]["overall"]
    f, b = res["f32"], res[precision]
    assert f["jitter_mm"] != b["jitter_mm"], f"{precision} did not change the generator's output"
    for k in ("afd_m", "mpjpe_mm"):
        print(precision, k, f[k], b[k])
        assert abs(b[k] - f[k]) <= EVAL_TOL[precision] * f[k], (k, f[k], b[k])
    print(precision, "jitter_mm", f["jitter_mm"], b["jitter_mm"])
    assert abs(b["jitter_mm"] - f["jitter_mm"]) <= JITTER_RISE_MM[precision], \
        ("jitter_mm", f["jitter_mm"], b["jitter_mm"])


def test_precision_named_errors(tmp_path):
    p = subprocess.run([str(TOOL), "infer", "-m", str(WEIGHTS / "hh8.safetensors"),
                        "--precision", "fp8"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert ('reactgan: --precision: unknown precision "fp8", expected f32, bf16 or int8'
            in p.stderr), p.stderr
    p = subprocess.run([reactd_bin(), "--port", "0", "--models", str(tmp_path),
                        "--precision", "int4"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and 'unknown precision "int4"' in p.stderr, p.stderr
    assert "expected f32, bf16 or int8" in p.stderr, p.stderr
    p = subprocess.run([reactd_bin(), "--port", "0", "--models", str(tmp_path)],
                       capture_output=True, text=True, timeout=60,
                       env={**os.environ, "REACTD_PRECISION": "int9"})
    assert p.returncode == 2 and 'unknown precision "int9"' in p.stderr, p.stderr


@pytest.mark.parametrize("precision", ["bf16", "int8"])
@pytest.mark.parametrize("how", ["flag", "env"])
def test_daemon_answers_and_says_so(tmp_path, how, precision):
    models = make_models(tmp_path / "models")
    args, env = ["--models", models], {}
    if how == "flag":
        args += ["--precision", precision]
    else:
        env["REACTD_PRECISION"] = precision
    d = Daemon(args, tmp_path / "reactd.log", env=env).wait_ready()
    try:
        ms = requests.get(d.url("/v1/models"), timeout=10).json()["models"]
        assert ms and all(m["precision"] == precision for m in ms), ms
        m = ms[0]
        frames = [[[0.1 * j, 1.0 + 0.01 * t, 0.05 * j] for j in range(m["joints"])]
                  for t in range(20)]
        req = {"model": m["name"], "actor": frames}
        if m["start"] == "seeded":
            req["reactor_start"] = frames[0]
        r = requests.post(d.url("/v1/react"), json=req, timeout=30)
        assert r.status_code == 200, r.text
        assert len(r.json()["reaction"]) == 20
    finally:
        d.stop()
    assert f"precision {precision}" in (tmp_path / "reactd.log").read_text()


def test_daemon_default_is_f32(tmp_path):
    d = Daemon(["--models", make_models(tmp_path / "models")], tmp_path / "reactd.log").wait_ready()
    try:
        ms = requests.get(d.url("/v1/models"), timeout=10).json()["models"]
        assert ms and all(m["precision"] == "f32" for m in ms), ms
    finally:
        d.stop()


if __name__ == "__main__":  # the measurement behind the tolerances
    import sys
    import tempfile
    stride = int(sys.argv[1]) if len(sys.argv) > 1 else T
    precisions = sys.argv[2].split(",") if len(sys.argv) > 2 else ["bf16", "int8"]
    w = hh_windows(stride)
    with tempfile.TemporaryDirectory() as tmp:
        for prec in precisions:
            for name in ("hh8", "hh8-online"):
                d = sorted(pose_diffs(WEIGHTS / f"{name}.safetensors", w, tmp, prec))
                print(name, len(d), f"windows, max |{prec} - f32| m: median", d[len(d) // 2],
                      "p90", d[int(0.90 * (len(d) - 1))], "p99", d[int(0.99 * (len(d) - 1))],
                      "max", d[-1], flush=True)
