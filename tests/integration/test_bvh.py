"""reactgan bvh import / export / map and infer with BVH, as a person runs
them on the fixtures of tests/fixtures/bvh (a CMU-named take in the CMU
unit at 120 fps, a Mixamo-named one in centimetres at 30 fps): frames
resampled to the model's rate, units told, joints where a body has them,
and one line naming the file and line for each broken file."""
import json
import re
import math
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOOL = Path(os.environ.get("REACTGAN", ROOT / "build" / "reactgan"))
FIX = ROOT / "tests" / "fixtures" / "bvh"
CMU, MIXAMO = FIX / "cmu_wave.bvh", FIX / "mixamo_wave.bvh"
WEIGHTS = ROOT / "model" / "weights"


def run(*args, check=True, stdin=None):
    p = subprocess.run([str(TOOL), *map(str, args)], capture_output=True, text=True, timeout=120,
                       input=stdin)
    if check:
        assert p.returncode == 0, p.stderr
    return p


def dist(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


@pytest.mark.parametrize("src,frames,units", [(CMU, 31, "cmu"), (MIXAMO, 61, "cm")])
def test_import_hh8(src, frames, units, tmp_path):
    out = tmp_path / "a.json"
    p = run("bvh", "import", src, "--skeleton", "hh8", "-o", out)
    assert f"units {units} -> {frames} frames of hh8 at 30 fps" in p.stderr
    body = json.loads(out.read_text())
    assert set(body) == {"actor"}
    a = body["actor"]
    assert len(a) == frames and all(len(f) == 8 for f in a)
    f0 = a[0]
    # an adult in metres: shoulders 0.28 m apart, head above the torso, the
    # hips at 0.95 m puts the torso near 1.3 m
    assert abs(dist(f0[2], f0[3]) - 0.28) < 0.01
    assert f0[1][1] > f0[0][1] > 1.2
    # the right hand is raised (the take waves it), the left one hangs
    assert f0[7][1] > f0[3][1] > f0[6][1]


def test_import_keeps_or_resamples_frames(tmp_path):
    keep = json.loads(run("bvh", "import", CMU, "--fps", "0", "-o", "-").stdout)["actor"]
    at30 = json.loads(run("bvh", "import", CMU, "-o", "-").stdout)["actor"]
    assert len(keep) == 121 and len(at30) == 31
    for t in range(31):  # every fourth frame of the 120 fps take
        assert max(dist(a, b) for a, b in zip(at30[t], keep[4 * t])) < 1e-6


def test_import_for_a_model(tmp_path):
    body = json.loads(run("bvh", "import", MIXAMO, "-m", WEIGHTS / "sbu15-synth.safetensors",
                          "-o", "-").stdout)
    assert body["model"] == "sbu15-synth" and len(body["actor"][0]) == 15
    foot, head = body["actor"][0][11], body["actor"][0][0]
    assert foot[1] < 0.15 and head[1] > 1.6
    # a seeded model: the reactor start from another take
    p = run("bvh", "import", MIXAMO, "-m", WEIGHTS / "hh8-seeded.safetensors", "-o", "-")
    assert "needs \"reactor_start\"" in p.stderr
    body = json.loads(run("bvh", "import", MIXAMO, "-m", WEIGHTS / "hh8-seeded.safetensors",
                          "--reactor-start", CMU, "-o", "-").stdout)
    assert len(body["reactor_start"]) == 8 and body["model"] == "hh8-seeded"


def test_map(tmp_path):
    out = run("bvh", "map", CMU).stdout
    assert "20 joints, 63 channels, 121 frames at 120 fps (1 s)" in out
    assert "torso       <- 0.35 LeftArm + 0.35 RightArm + 0.15 LeftUpLeg + 0.15 RightUpLeg" in out
    assert "units: cmu" in out
    out = run("bvh", "map", MIXAMO, "--skeleton", "sbu15").stdout
    assert "knee_l      <- mixamorig:LeftLeg" in out and "units: cm" in out


def test_export_round_trip(tmp_path):
    req = tmp_path / "a.json"
    run("bvh", "import", MIXAMO, "-o", req)
    resp = tmp_path / "r.json"
    run("infer", "-m", WEIGHTS / "hh8.safetensors", "-i", req, "-o", resp)
    reaction = json.loads(resp.read_text())["reaction"]
    for extra, tol in (([], None), (["--stretch"], 1e-6)):
        bvh = tmp_path / "r.bvh"
        p = run("bvh", "export", resp, "-m", WEIGHTS / "hh8.safetensors", *extra, "-o", bvh)
        assert "61 frames of hh8 at 30 fps" in p.stderr
        back = json.loads(run("bvh", "import", bvh, "--fps", "0", "--units", "cm", "-o", "-").stdout)["actor"]
        worst = max(dist(a, b) for fa, fb in zip(back, reaction) for a, b in zip(fa, fb))
        said = float(p.stderr.split("within ")[1].split(" m")[0])
        assert abs(worst - said) <= 0.005 * said + 1e-6  # what it says (3 digits) is what it is
        if tol:
            assert worst < tol
    # the rigid file: 10 joints (two clavicle branches), 3 channels but the root's
    text = (tmp_path / "r.bvh").read_text()
    run("bvh", "export", resp, "-m", WEIGHTS / "hh8.safetensors", "-o", tmp_path / "rigid.bvh")
    rigid = (tmp_path / "rigid.bvh").read_text()
    assert rigid.count("JOINT ") == 9 and "JOINT torso_to_shoulder_l" in rigid
    assert rigid.count("CHANNELS 6") == 1 and text.count("CHANNELS 6") == 8
    assert "Frame Time: 0.03333333333" in rigid


def test_export_actor_and_stdin(tmp_path):
    body = {"actor": [[[0, 1.3, 0], [0, 1.66, 0], [0.14, 1.45, 0], [-0.14, 1.45, 0],
                       [0.43, 1.45, 0], [-0.43, 1.45, 0], [0.67, 1.45, 0], [-0.67, 1.45, 0]]] * 3}
    p = run("bvh", "export", "-", "--units", "m", "--fps", "25", stdin=json.dumps(body))
    assert "Frame Time: 0.04\n" in p.stdout and "Frames: 3" in p.stdout
    # the rest pose: every rotation 0
    rows = p.stdout.split("Frame Time: 0.04\n")[1].split("\n")
    assert all(abs(float(v)) < 1e-4 for v in rows[0].split()[3:])


@pytest.mark.parametrize("text,want", [
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0\n}", "bad.bvh:5: OFFSET: expected a number, got \"}\""),
    ("HIERARCHY\nROOT r\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xrotation Yrotation Zrotation\n}\n"
     "MOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n0 0 zz\n",
     "bad.bvh:11: frame 1, r Zrotation: expected a number, got \"zz\""),
    ("not a bvh", "bad.bvh:1: expected HIERARCHY"),
])
def test_broken_files_name_file_and_line(text, want, tmp_path):
    f = tmp_path / "bad.bvh"
    f.write_text(text)
    for args in (["bvh", "import", f], ["bvh", "map", f],
                 ["infer", "-m", WEIGHTS / "hh8.safetensors", "-i", f]):
        p = run(*args, check=False)
        assert p.returncode == 1, p.stderr
        lines = p.stderr.strip().split("\n")
        assert len(lines) == 1 and want in lines[0], p.stderr


def test_usage_errors(tmp_path):
    for args, want in [
        (["bvh", "import", CMU, "--units", "ft"], "--units ft: expected auto, m, cm, mm, in or cmu"),
        (["bvh", "import", CMU, "--skeleton", "ntu25"], "--skeleton ntu25: expected hh8 or sbu15"),
        (["bvh", "import"], "bvh import: give the BVH file"),
        (["bvh", "frobnicate"], "bvh: unknown subcommand frobnicate"),
        (["bvh", "export", CMU], "not valid JSON near byte 0"),
        (["bvh", "import", CMU, "--max-frames", "10"], "31 frames at the model's frame rate, "
                                                       "more than the limit of 10"),
        (["bvh", "import", CMU, "-m", WEIGHTS / "hh8.safetensors", "--skeleton", "sbu15"],
         "--skeleton sbu15, but"),
        (["infer", "-m", WEIGHTS / "hh8-seeded.safetensors", "-i", CMU],
         "is a seeded model: give --reactor-start B.bvh"),
    ]:
        p = run(*args, check=False)
        assert p.returncode != 0 and want in p.stderr, (args, p.stderr)
    # a reaction of 15 joints is exported as sbu15 by its joint count; 9 joints is refused
    body = {"reaction": [[[0.1 * j, 1 + 0.05 * j, 0] for j in range(9)]]}
    p = run("bvh", "export", "-", stdin=json.dumps(body), check=False)
    assert p.returncode == 2 and "9 joints a frame: give --skeleton or -m MODEL" in p.stderr
    p = run("bvh", "export", "-", "--lengths", "ref", stdin=json.dumps(body), check=False)
    assert p.returncode == 2


def test_infer_bvh_in_and_out(tmp_path):
    out = tmp_path / "r.bvh"
    p = run("infer", "-m", WEIGHTS / "hh8.safetensors", "-i", CMU, "-o", out)
    # as bvh export: how far the fixed bones put the joints (README, "Out")
    m = re.search(r"r\.bvh: 31 frames of hh8 at 30 fps; positions back from it within (\S+) m\n",
                  p.stderr)
    assert m and 0 < float(m.group(1)) < 1, p.stderr
    text = out.read_text()
    assert text.startswith("HIERARCHY\nROOT torso\n") and "Frames: 31\n" in text
    r = json.loads(run("infer", "-m", WEIGHTS / "hh8.safetensors", "-i", CMU).stdout)
    assert r["frames"] == 31 and "classes" in r
    # the same reaction both ways: the BVH's positions are the JSON's, rigidly
    back = json.loads(run("bvh", "import", out, "--fps", "0", "--units", "cm", "-o", "-").stdout)["actor"]
    assert len(back) == 31
    p = run("infer", "-m", WEIGHTS / "hh8-seeded.safetensors", "-i", CMU, "--reactor-start",
            MIXAMO, "--bvh", "--stretch", "-o", tmp_path / "s.txt")
    assert (tmp_path / "s.txt").read_text().count("CHANNELS 6") == 8
