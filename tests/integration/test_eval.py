"""The paper's evaluation on the real hh recordings (read in place from
../shared/data; skipped without it, unless REACTD_REQUIRE_DATA=1),
CI-sized: one held-out pair, a small generator trained for a few epochs,
`reactgan eval` with every baseline; and the shipped models load and answer
in `reactgan infer`."""
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from reactd_testlib import real_data

ROOT = Path(__file__).resolve().parents[2]
TOOL = Path(os.environ.get("REACTGAN", ROOT / "build" / "reactgan"))
WEIGHTS = ROOT / "model" / "weights"


def run(*args):
    p = subprocess.run([str(TOOL), *map(str, args)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return p


def test_real_hh_is_there():
    assert Path(real_data("hh", "annotation.txt")).is_file()


def test_short_evaluation_on_real_hh(tmp_path):
    data = Path(real_data("hh", "annotation.txt")).parent
    runs = tmp_path / "gen"
    runs.mkdir()
    run("train", "--data", data, "--format", "hh", "--he", "16", "--ha", "32", "--hd", "64",
        "--hdisc", "16", "--epochs", "3", "--lr", "0.003", "--stride", "10", "--holdout", "5",
        "--threads", "2", "--out", runs / "fold5.safetensors")
    out, prof = tmp_path / "eval.json", tmp_path / "profile.json"
    p = run("eval", "--data", data, "--format", "hh", "--folds", "5",
            "--models", f"gen={runs}/fold{{k}}.safetensors", "--json", out, "--profile", prof)
    for title in ("AFD", "MPJPE", "bone-length error", "jitter"):
        assert title in p.stdout
    res = json.loads(out.read_text())
    rows = {r["name"]: r for r in res["rows"]}
    assert set(rows) >= {"mean pose", "nearest neighbour", "zero velocity", "real B", "gen"}
    for name in ("mean pose", "nearest neighbour", "gen"):
        o = rows[name]["overall"]
        assert o["windows"] > 0 and 0 < o["afd_m"] < 5 and o["mpjpe_mm"] > 0
        assert set(rows[name]["classes"]) == {"waving", "shaking", "rocket", "parachute"}
    assert rows["zero velocity"]["overall"]["jitter_mm"] == 0
    assert rows["real B"]["overall"]["afd_m"] == 0
    # the smoothed real reaction: centimetres from the truth, but without the
    # sensor's tremble it moves more slowly frame to frame, and jitters less
    smooth = rows["real B smoothed"]["overall"]
    assert 0 < smooth["afd_m"] < 0.05
    assert 0.3 < smooth["hand_ratio"] < smooth["slow_hand_ratio"] < 1
    assert smooth["jitter_ratio"] < 0.5
    # the despiked one (a 3-frame median) takes out only the one-frame
    # glitches: closer to the truth than the Gaussian, faster than it frame
    # to frame and over 1/6 s, slower than the recording (pair 5: 0.78 and
    # 0.97 of its hand speed, against the Gaussian's 0.59 and 0.86)
    despiked = rows["real B despiked"]["overall"]
    assert 0 < despiked["afd_m"] < smooth["afd_m"]
    assert smooth["hand_ratio"] < despiked["hand_ratio"] < 1
    assert smooth["slow_hand_ratio"] < despiked["slow_hand_ratio"] < 1
    # the seeded linear regression of B's motion on A's: on real pairs it
    # beats holding the first pose still (pair 5: 0.185 against 0.252 m)
    lin = rows["seeded linear"]["overall"]
    assert 0 < lin["afd_m"] < 0.9 * rows["zero velocity"]["overall"]["afd_m"]
    assert lin["hand_ratio"] > 0
    # with B's placement given, the mean pose loses most of its error (where
    # B stands is not in A's motion: pair 5 0.83 -> 0.43 m), and real B is
    # still 0
    for name in ("mean pose", "nearest neighbour", "gen"):
        o = rows[name]["overall"]
        assert 0 < o["afd_placed_m"] < o["afd_m"], name
    mp = rows["mean pose"]["overall"]
    assert mp["afd_placed_m"] < 0.7 * mp["afd_m"]
    assert rows["real B"]["overall"]["afd_placed_m"] == 0
    # placed from the first frame only: between the two for the mean pose
    # (it does not move, so its first frame's offset is every frame's)
    assert mp["afd_placed_m"] <= mp["afd_start_placed_m"] < mp["afd_m"]
    assert rows["real B"]["overall"]["afd_start_placed_m"] == 0
    # zero velocity holds B's true first pose: its first frame is already
    # in place, so placing it from that frame moves nothing
    zv = rows["zero velocity"]["overall"]
    assert zv["afd_start_placed_m"] == pytest.approx(zv["afd_m"], rel=1e-9)
    assert "AFD with B's place at the first frame given" in p.stdout
    assert "AFD with B's placement given" in p.stdout
    check_start_step(rows, p.stdout)
    check_profile(rows, json.loads(prof.read_text()))
    # the per-frame picture and table of docs/results.md from that profile
    png = tmp_path / "start_step.png"
    sp = script("plot_start_step.py", "--profile", prof, "--rows", "gen", "-o", png)
    assert sp.returncode == 0, sp.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert re.search(r"plot_start_step: gen: start step \d+\.\d mm \(real \d+\.\d\), "
                     r"\d+\.\dx its mean later step; frame 0 error", sp.stdout), sp.stdout
    # without --rows it shows the models, the rows after the references
    dp = script("plot_start_step.py", "--profile", prof)
    assert dp.returncode == 0, dp.stderr
    assert re.findall(r"^plot_start_step: ([^:]+):", dp.stdout, re.M) == ["gen"], dp.stdout
    # a profile without the reference rows: a message, not a traceback
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({"rows": [r for r in json.loads(prof.read_text())["rows"]
                                         if not r["name"].startswith("real B ")]}))
    bp = script("plot_start_step.py", "--profile", bare)
    assert bp.returncode == 1 and "no reference row" in bp.stderr and "Traceback" not in bp.stderr, bp.stderr
    # that ratio is eval's start_step_vs_later: both are means over windows and frames
    m = re.search(r"(\d+\.\d)x its mean later step", sp.stdout)
    assert float(m.group(1)) == pytest.approx(rows["gen"]["overall"]["start_step_vs_later"], abs=0.051)
    # the nearest neighbour is a real baseline: better than the mean pose
    assert rows["nearest neighbour"]["overall"]["afd_m"] < rows["mean pose"]["overall"]["afd_m"]
    # the hand-trace picture of docs/results.md, from the same fold's model
    png = tmp_path / "hands.png"
    p = subprocess.run(["/usr/bin/python3", str(ROOT / "scripts" / "plot_hands.py"), "--data",
                        str(data), "--class", "shaking", "--pair", "5", "--first", "10",
                        "--models", f"gen={runs}/fold{{k}}.safetensors",
                        "--tool", str(TOOL), "-o", str(png)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the placement picture of docs/results.md (one model for every pair here)
    place = tmp_path / "placement.png"
    p = subprocess.run(["/usr/bin/python3", str(ROOT / "scripts" / "plot_placement.py"), "--data",
                        str(data), "--model", f"gen={runs}/fold5.safetensors",
                        "--tool", str(TOOL), "-o", str(place)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert place.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert re.search(r"mean miss \d+\.\d+ m over 40 recordings", p.stdout), p.stdout
    bad = subprocess.run(["/usr/bin/python3", str(ROOT / "scripts" / "plot_hands.py"), "--data",
                          str(data), "--class", "shaking", "--pair", "5", "--first", "5000",
                          "--models", f"gen={runs}/fold5.safetensors", "-o", str(png)],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "the window ends at 5040" in bad.stderr


START_KEYS = ("start_step_mm", "start_step_real_mm", "start_step_ratio", "start_step_vs_later")


def check_start_step(rows, stdout):
    """The start step (the faster hand's move from frame 0 to frame 1) of
    every row: measured against the same real reactor, 0 for the baselines
    that stand still, real B's own ratio 1."""
    real = rows["real B"]["overall"]
    for name in ("gen", "nearest neighbour", "nn sequence", "seeded linear", "real B",
                 "real B smoothed"):
        for part in [rows[name]["overall"], *rows[name]["classes"].values()]:
            for key in START_KEYS:
                v = part[key]  # null (None) where it was not measured
                assert isinstance(v, (int, float)) and math.isfinite(v) and v > 0, (name, key, v)
        o = rows[name]["overall"]
        assert o["start_step_real_mm"] == real["start_step_real_mm"], name
        assert o["start_step_ratio"] == pytest.approx(o["start_step_mm"] / o["start_step_real_mm"],
                                                      rel=1e-5)
    assert real["start_step_mm"] == real["start_step_real_mm"] and real["start_step_ratio"] == 1
    for name in ("mean pose", "zero velocity"):  # no step at all: no later step to divide by
        o = rows[name]["overall"]
        assert o["start_step_mm"] == 0 and o["start_step_ratio"] == 0, name
        assert o["start_step_vs_later"] is None, name
    # the smoothed copy takes the sensor's tremble out of the first step too
    assert rows["real B smoothed"]["overall"]["start_step_ratio"] < 1
    for title in ("start step (mm: the faster hand's move from frame 0 to frame 1)",
                  "start-step ratio (this B / real B)", "start step / mean later step"):
        assert title in stdout


def check_profile(rows, prof):
    """--profile: each row's frames 0..T-1; its step into frame 1 is the
    start step, real B's errors are 0."""
    assert prof["window"] == 40
    by_name = {r["name"]: r for r in prof["rows"]}
    assert set(by_name) == set(rows)
    for name, r in by_name.items():
        assert r["windows"] == rows[name]["overall"]["windows"]
        for key in ("afd_m", "afd_root_placed_m", "hand_step_mm", "hand_step_real_mm",
                    "root_step_mm", "root_step_real_mm"):
            assert len(r[key]) == 40, (name, key)
        assert r["hand_step_mm"][0] is None and r["root_step_mm"][0] is None
        assert r["hand_step_mm"][1] == pytest.approx(rows[name]["overall"]["start_step_mm"],
                                                     rel=1e-4, abs=1e-9), name
    assert all(v == 0 for v in by_name["real B"]["afd_m"] + by_name["real B"]["afd_root_placed_m"])
    # zero velocity holds B's true first pose: frame 0 exact, later frames not
    zv = by_name["zero velocity"]
    assert zv["afd_m"][0] == 0 and zv["afd_root_placed_m"][0] == 0 and zv["afd_m"][39] > 0
    assert all(v == 0 for v in zv["hand_step_mm"][1:])
    # the mean pose stands where B's mean stands: placing its root at
    # every frame takes out most of its error (as the window's placement)
    mp = by_name["mean pose"]
    assert all(p < 0.7 * a for p, a in zip(mp["afd_root_placed_m"], mp["afd_m"]))
    assert by_name["gen"]["afd_m"][0] > 0


def test_start_step_of_real_b_matches_the_windows(tmp_path):
    """The real reactor's start step in reactgan eval against numpy on the
    recordings themselves (scripts/hh_recordings.py): pair 5's windows of 40
    frames every 20 inside each annotated interaction, the faster of hh8's
    hands (joints 6 and 7) from the window's frame 0 to frame 1, in mm.
    The distance needs no canonical frame (a rotation and a shift keep it)."""
    np = pytest.importorskip("numpy")
    data = Path(real_data("hh", "annotation.txt")).parent
    out = tmp_path / "eval.json"
    run("eval", "--data", data, "--format", "hh", "--folds", "5", "--json", out)
    rows = {r["name"]: r for r in json.loads(out.read_text())["rows"]}
    sys.path.insert(0, str(ROOT / "scripts"))
    from hh_recordings import recordings
    first, later, by_class = [], [], {}
    for cls, pair, _, reactor in recordings(data):
        if pair != 5:
            continue
        b = np.asarray(reactor, dtype=float)
        for t0 in range(0, len(b) - 40 + 1, 20):
            hands = b[t0:t0 + 40, 6:8]
            steps = np.linalg.norm(np.diff(hands, axis=0), axis=2).max(axis=1)
            first.append(steps[0])
            later.append(np.mean(steps[1:]))
            by_class.setdefault(cls, []).append(steps[0])
    real = rows["real B"]
    assert real["overall"]["windows"] == len(first)
    assert real["overall"]["start_step_mm"] == pytest.approx(np.mean(first), rel=1e-4)
    assert real["overall"]["start_step_vs_later"] == pytest.approx(np.sum(first) / np.sum(later),
                                                                   rel=1e-4)
    for cls, v in by_class.items():
        assert real["classes"][cls]["start_step_mm"] == pytest.approx(np.mean(v), rel=1e-4), cls
    # every row is measured against that same real reactor
    for r in rows.values():
        assert r["overall"]["start_step_real_mm"] == pytest.approx(np.mean(first), rel=1e-4)


SHIPPED = ["hh8", "hh8-seeded", "hh8-online", "hh8-sampled", "sbu15-synth"]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_model_answers(tmp_path, name):
    path = WEIGHTS / f"{name}.safetensors"
    assert path.exists(), f"{path} is not shipped"
    info = run("info", path).stdout
    skeleton = "sbu15" if name.startswith("sbu15") else "hh8"
    assert f"skeleton   {skeleton}" in info
    seeded = "start      seeded" in info
    # a synthetic actor from the generator, never real data
    d = tmp_path / "syn"
    run("synth", "--skeleton", skeleton, "--out", d, "--per-class", "1", "--seed", "4")
    if skeleton == "hh8":
        rows = [l.split() for l in (d / "waving" / "pair_1_rec_0_user_1.txt").read_text().splitlines()]
        frames = [[[float(v) / 1000 for v in r[2 + 3 * j:5 + 3 * j]] for j in range(8)] for r in rows[:40]]
    else:
        f = next(d.rglob("skeleton_pos.txt"))
        rows = [[float(v) for v in l.split(",")] for l in f.read_text().splitlines()[:40]]
        def conv(x, y, z):  # the SBU conversion, metres, y up
            return [(1280 - 2560 * x) / 1000, (960 - 1920 * y) / 1000, z * 10000 / 7.8125 / 1000]
        frames = [[conv(*r[1 + 3 * j:4 + 3 * j]) for j in range(15)] for r in rows]
    req = {"actor": frames, "return": ["classes", "attention"]}
    if seeded:
        req["reactor_start"] = frames[0]  # any plausible pose will do for a smoke test
    (tmp_path / "req.json").write_text(json.dumps(req))
    run("infer", "-m", path, "-i", tmp_path / "req.json", "-o", tmp_path / "out.json")
    resp = json.loads((tmp_path / "out.json").read_text())
    T = len(frames)
    assert resp["frames"] == T and len(resp["reaction"]) == T
    assert abs(sum(resp["classes"]["probabilities"]) - 1) < 1e-5
    assert all(abs(sum(r) - 1) < 1e-4 for r in resp["attention"])


def test_shipped_classifier_scores_real_hh():
    """The shipped recognition classifier loads and names the real
    interactions it was trained on (all five pairs); its held-out accuracy
    is docs/results.md's prototype row."""
    path = WEIGHTS / "classifier" / "hh8-classifier.safetensors"
    assert path.exists(), f"{path} is not shipped"
    data = Path(real_data("hh", "annotation.txt")).parent
    p = run("classifier", "eval", "--data", data, "--format", "hh", "-c", path)
    line = next(l for l in p.stdout.splitlines() if l.startswith("prototype"))
    acc = float(line.split("accuracy ")[1].split("%")[0])
    assert acc > 95, line


def script(name, *args):
    return subprocess.run(["/usr/bin/python3", str(ROOT / "scripts" / name), *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_scripts_name_a_missing_dataset(tmp_path):
    # no annotation.txt: a one-line error naming the file, not a traceback
    for name, extra in (("count_glitches.py", []), ("phase_coupling.py", []),
                        ("plot_placement.py", ["--model", "x=m.safetensors", "-o",
                                               tmp_path / "p.png"])):
        p = script(name, "--data", tmp_path / "nothing", *extra)
        assert p.returncode == 1, (name, p.stderr)
        assert f"{name}: {tmp_path / 'nothing' / 'annotation.txt'}: No such file" in p.stderr
        assert "Traceback" not in p.stderr, p.stderr


def test_start_step_names_a_missing_profile(tmp_path):
    p = script("plot_start_step.py", "--profile", tmp_path / "none.json")
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert f"plot_start_step.py: {tmp_path / 'none.json'}: No such file" in p.stderr


def test_eval_preroll(tmp_path):
    """--preroll K scores a zero-start model with K unshown frames first: its
    reaction changes and the baselines stay; a value out of range is
    refused, naming the option."""
    data = Path(real_data("hh", "annotation.txt")).parent
    m = tmp_path / "m.safetensors"
    subprocess.run([str(TOOL), "init", "--skeleton", "hh8", "--he", "8", "--ha", "8", "--hd", "8",
                    "--hdisc", "4", "-o", str(m)], check=True, capture_output=True)
    common = ["eval", "--data", data, "--format", "hh", "--folds", "5", "--models", f"m={m}"]
    rows = {}
    for k in ("0", "3"):
        out = tmp_path / f"e{k}.json"
        p = subprocess.run([str(TOOL), *map(str, common), "--preroll", k, "--json", str(out)],
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr
        rows[k] = {r["name"]: r for r in json.loads(out.read_text())["rows"]}
    assert rows["0"]["m"]["overall"]["afd_m"] != rows["3"]["m"]["overall"]["afd_m"]
    assert rows["0"]["nearest neighbour"] == rows["3"]["nearest neighbour"]
    p = subprocess.run([str(TOOL), *map(str, common), "--preroll", "33"], capture_output=True,
                       text=True, timeout=60)
    # eval answers 1 for a bad number, as for --window (docs/architecture.md)
    assert p.returncode == 1 and "--preroll 33: expected an integer in 0..32" in p.stderr, p.stderr


def test_placement_names_a_bad_model(tmp_path):
    data = Path(real_data("hh", "annotation.txt")).parent
    p = script("plot_placement.py", "--data", data, "--model", f"x={tmp_path}/none.safetensors",
               "--tool", TOOL, "-o", tmp_path / "p.png")
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert f"plot_placement.py: reactgan infer -m {tmp_path}/none.safetensors" in p.stderr
    assert not (tmp_path / "p.png").exists()


def test_glitch_count_on_real_hh():
    # docs/results.md quotes this count: the actors' one-frame tracking
    # glitches (which the skip's median removes) outnumber two-frame ones
    data = Path(real_data("hh", "annotation.txt")).parent
    p = subprocess.run(["/usr/bin/python3", str(ROOT / "scripts" / "count_glitches.py"),
                        "--data", str(data)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    m = re.match(r"(\d+) actor frames: (\d+) one-frame events, (\d+) two-frame events", p.stdout)
    assert m, p.stdout
    frames, one, two = map(int, m.groups())
    assert frames > 8000 and one > two > 0 and one < frames // 20


def test_plot_motion(tmp_path):
    """scripts/plot_motion.py draws rows of eval's JSON; a row or file that
    is not there is one line naming it, and no picture."""
    cls = {"waving": {"hand_ratio": 0.5, "slow_hand_ratio": 0.7},
           "shaking": {"hand_ratio": 0.9, "slow_hand_ratio": None}}
    res = {"rows": [{"name": n, "classes": cls, "overall": {"hand_ratio": 0.6, "slow_hand_ratio": 0.8}}
                    for n in ("a", "real B despiked")]}
    js = tmp_path / "e.json"
    js.write_text(json.dumps(res))
    png = tmp_path / "m.png"
    p = script("plot_motion.py", "--rows", f"a={js},despiked={js}:real B despiked", "-o", png)
    assert p.returncode == 0, p.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    png.unlink()
    for rows, why in ((f"b={js}", f"{js}: no row 'b' (it has: a, real B despiked)"),
                      (f"a={tmp_path}/none.json", f"{tmp_path}/none.json: No such file"),
                      ("a", "--rows: 'a': expected LABEL=FILE or LABEL=FILE:ROW")):
        p = script("plot_motion.py", "--rows", rows, "-o", png)
        assert p.returncode == 1 and why in p.stderr and "Traceback" not in p.stderr, p.stderr
        assert not png.exists()
    js.write_text("[1, 2]")
    p = script("plot_motion.py", "--rows", f"a={js}", "-o", png)
    assert p.returncode == 1 and "not the JSON of reactgan eval --json" in p.stderr, p.stderr
    # a row without per-class figures, and rows of two datasets
    js.write_text(json.dumps({"rows": [{"name": "a"}] + res["rows"][1:]}))
    p = script("plot_motion.py", "--rows", f"a={js}", "-o", png)
    assert p.returncode == 1 and "row 'a' has no per-class and overall figures" in p.stderr, p.stderr
    other = tmp_path / "o:ther.json"  # a colon in the path
    other.write_text(json.dumps({"rows": [{"name": "b", "classes": {"x": {}}, "overall": {}}]}))
    js.write_text(json.dumps(res))
    p = script("plot_motion.py", "--rows", f"a={js},b={other}", "-o", png)
    assert p.returncode == 1 and "'b' has the classes x, the first row waving, shaking" in p.stderr, p.stderr
    assert not png.exists()


def test_phase_coupling_on_real_hh():
    # docs/results.md quotes this table: at lag 0 the shaking reactor's hand
    # follows the actor's far beyond chance (the hands meet), the waving
    # reactor's no more than another pair's waving reactor does
    data = Path(real_data("hh", "annotation.txt")).parent
    p = script("phase_coupling.py", "--data", data, "--max-lag", 0)
    assert p.returncode == 0, p.stderr
    rows = {f[1].strip(): [float(v) for v in f[3:5]]
            for f in (line.split("|") for line in p.stdout.splitlines()[2:])}
    assert set(rows) == {"waving", "shaking", "rocket", "parachute"}, p.stdout
    paired, other = rows["shaking"]
    assert paired > 2 * other, p.stdout
    paired, other = rows["waving"]
    assert paired < 0.3 and other < 0.3, p.stdout


@pytest.mark.parametrize("flag,where,code,why", [
    ("--profile", "missing-folder", 4, "No such file or directory"),  # "no such file or directory"
    ("--json", "a-folder", 3, "Is a directory"),     # "a file could not be read or written"
    ("--json", "full-disk", 3, "write failed: No space left on device"),  # /dev/full
])
def test_eval_names_a_file_it_cannot_write(tmp_path, flag, where, code, why):
    """--profile or --json where no file can be written (opened or not): a
    named error after the tables (the evaluation itself ran) and the exit
    status of its kind that reactgan --help lists."""
    data = Path(real_data("hh", "annotation.txt")).parent
    bad = {"missing-folder": tmp_path / "no-such-folder" / "out.json",
           "a-folder": tmp_path / "a-folder", "full-disk": Path("/dev/full")}[where]
    if where == "a-folder":
        bad.mkdir()
    if where == "full-disk" and not bad.exists():
        pytest.skip("no /dev/full here")
    p = subprocess.run([str(TOOL), "eval", "--data", str(data), "--format", "hh", "--folds", "5",
                        "--models", f"gen={WEIGHTS / 'hh8.safetensors'}", flag, str(bad)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == code, p.stderr
    assert f"{bad}: {why}" in p.stderr, p.stderr
    assert "start step" in p.stdout
    if where == "missing-folder":
        assert not bad.exists()
    assert f"  {code}  " in subprocess.run([str(TOOL), "--help"], capture_output=True,
                                          text=True).stdout
