"""BVH against a real reader and writer: Debian's Blender (blender -b) with its
own io_anim_bvh importer and exporter (tests/clients/blender_bvh.py).

- A reaction exported by `reactgan bvh export --stretch` comes back from
  Blender's importer at the reaction's positions within 1e-4 m (Blender
  reads floats; the file has 6 decimals of a cm).
- Rigid (the default: 3 rotation channels a joint at the model's reference
  bone lengths), each joint is off by at most the sum, along its chain
  from the root, of |bone length in the frame - reference| (+ 1e-4 m), and
  Blender agrees with reactgan's own forward kinematics of the file to
  1e-4 m.
- The round trip BVH -> reactd -> BVH: a CMU-named take in the CMU unit at
  120 fps, imported (`reactgan bvh import`), answered by a live reactd
  (POST /v1/react), exported, read by Blender.
- Blender's reading of that CMU-named take is reactgan's: its bones' heads
  are the joints `reactgan bvh import --fps 0` maps (to 1e-4 m).
- Blender's own exporter writes a BVH (6 channels on every joint, z up)
  that `reactgan bvh import` reads back to Blender's positions (1e-4 m)."""
import json
import math
import os
import shutil
import subprocess
import urllib.request

import pytest

from reactd_testlib import REACTGAN, REPO

BLENDER = shutil.which("blender")
SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "blender_bvh.py")
FIXTURES = os.path.join(REPO, "tests", "fixtures", "bvh")
HH8_MODEL = os.path.join(REPO, "model", "weights", "hh8.safetensors")
TOL = 1e-4  # metres

pytestmark = pytest.mark.skipif(not BLENDER, reason="blender is not installed (.ci/run installs it)")


def run(*args):
    p = subprocess.run([REACTGAN, *map(str, args)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return p


def blender(bvh, out_json, scale, frames, export=None):
    args = [BLENDER, "-b", "--factory-startup", "--python-exit-code", "3", "--python", SCRIPT,
            "--", str(bvh), str(out_json), str(scale), str(frames)]
    if export:
        args.append(str(export))
    p = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    with open(out_json) as f:
        return json.load(f)


def file_frame(p):
    """Blender's (x, y, z), z up, back to the file's frame (y up)."""
    return [p[0], p[2], -p[1]]


def dist(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


HH8 = ["torso", "head", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "hand_l", "hand_r"]
HH8_BONES = [(0, 1), (0, 2), (0, 3), (2, 4), (4, 6), (3, 5), (5, 7)]


def chain_bound(pose, ref):
    """Per joint: the sum along its chain from the root of |length - ref|."""
    b = [0.0] * len(pose)
    for k, (a, c) in enumerate(HH8_BONES):  # parents come first in this order
        b[c] = b[a] + abs(dist(pose[a], pose[c]) - ref[k])
    return b


def bvh_lengths(path):
    """The bone lengths (metres) of an exported hh8 BVH: its joints' OFFSETs."""
    off, name = {}, None
    for line in open(path):
        w = line.split()
        if w and w[0] in ("ROOT", "JOINT"):
            name = w[1]
        elif w and w[0] == "OFFSET" and name:
            off[name] = math.sqrt(sum(float(x) ** 2 for x in w[1:4])) / 100
            name = None
        elif w and w[0] == "MOTION":
            break
    return [off[HH8[c]] for _, c in HH8_BONES]


@pytest.fixture(scope="module")
def daemon(start_daemon):
    """reactd serving the shipped models (a trained hh8 moves like a person)."""
    return start_daemon(["--models", os.path.join(REPO, "model", "weights"), "--threads", "2"])


@pytest.fixture(scope="module")
def reaction(url, tmp_path_factory):
    """The hh8 model's answer to a CMU-named BVH take, through a live reactd."""
    d = tmp_path_factory.mktemp("bvh")
    req = d / "actor.json"
    run("bvh", "import", os.path.join(FIXTURES, "cmu_wave.bvh"), "--skeleton", "hh8", "-o", req)
    body = json.loads(req.read_text())
    body["model"] = "hh8"
    rq = urllib.request.Request(url + "/v1/react", data=json.dumps(body).encode(),
                                headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(rq, timeout=60) as r:
        resp = json.loads(r.read())
    assert resp["frames"] == 31 and resp["joints"] == 8  # 1 s at 120 fps -> 30 fps
    (d / "response.json").write_text(json.dumps(resp))
    return d, resp


def test_stretch_export_reads_back_exactly(reaction):
    d, resp = reaction
    run("bvh", "export", d / "response.json", "--skeleton", "hh8", "--stretch", "-o",
        d / "stretch.bvh")
    got = blender(d / "stretch.bvh", d / "stretch.json", 0.01, resp["frames"])
    worst = 0.0
    for t, frame in enumerate(got["frames"]):
        for j, name in enumerate(HH8):
            worst = max(worst, dist(file_frame(frame[name]), resp["reaction"][t][j]))
    print(f"stretch: Blender's positions within {worst:.2e} m of the reaction")
    assert worst < TOL
    assert got["fps"] == 30


def test_rigid_export_within_the_bone_length_changes(reaction):
    d, resp = reaction
    run("bvh", "export", d / "response.json", "-m", HH8_MODEL, "-o", d / "rigid.bvh")
    ref = bvh_lengths(d / "rigid.bvh")
    got = blender(d / "rigid.bvh", d / "rigid.json", 0.01, resp["frames"])
    # reactgan's own reading of the same file, joint for joint (exact names)
    ours = json.loads(run("bvh", "import", d / "rigid.bvh", "--skeleton", "hh8", "--fps", "0",
                          "--units", "cm", "-o", "-").stdout)["actor"]
    worst_excess = worst = worst_ours = 0.0
    for t, frame in enumerate(got["frames"]):
        pose = resp["reaction"][t]
        bound = chain_bound(pose, ref)
        for j, name in enumerate(HH8):
            p = file_frame(frame[name])
            e = dist(p, pose[j])
            worst = max(worst, e)
            worst_excess = max(worst_excess, e - bound[j])
            worst_ours = max(worst_ours, dist(p, ours[t][j]))
        # upright in Blender (z up there): the head above the torso
        assert frame["head"][2] > frame["torso"][2]
    print(f"rigid: Blender vs reaction max {worst:.3f} m, beyond the chain bound "
          f"{worst_excess:.1e} m; Blender vs reactgan's reading {worst_ours:.1e} m")
    assert worst_excess < TOL
    assert worst_ours < TOL


def test_blender_reads_a_cmu_take_as_reactgan_does(tmp_path):
    src = os.path.join(FIXTURES, "cmu_wave.bvh")
    ours = json.loads(run("bvh", "import", src, "--skeleton", "hh8", "--fps", "0", "-o",
                          "-").stdout)["actor"]
    assert len(ours) == 121
    cmu = 0.0254 / 0.45  # metres per CMU unit
    got = blender(src, tmp_path / "cmu.json", cmu, 121)
    bones = {"shoulder_l": "LeftArm", "shoulder_r": "RightArm", "elbow_l": "LeftForeArm",
             "elbow_r": "RightForeArm", "hand_l": "LeftHand", "hand_r": "RightHand"}
    worst = 0.0
    for t in range(0, 121, 10):
        for j, name in enumerate(HH8):
            if name in bones:
                worst = max(worst, dist(file_frame(got["frames"][t][bones[name]]), ours[t][j]))
    print(f"CMU take: Blender's bone heads within {worst:.2e} m of reactgan's joints")
    assert worst < TOL


def test_blender_exported_bvh_reads_back(reaction):
    d, resp = reaction
    run("bvh", "export", d / "response.json", "--skeleton", "hh8", "-o", d / "mine.bvh")
    got = blender(d / "mine.bvh", d / "mine.json", 0.01, resp["frames"], export=d / "blender.bvh")
    text = (d / "blender.bvh").read_text()
    assert "CHANNELS 6" in text.split("MOTION")[0].split("JOINT", 1)[1]  # Blender's way
    back = json.loads(run("bvh", "import", d / "blender.bvh", "--skeleton", "hh8", "--fps", "0",
                          "--units", "cm", "-o", "-").stdout)["actor"]
    assert len(back) == resp["frames"]
    worst = 0.0
    for t, frame in enumerate(got["frames"]):
        for j, name in enumerate(HH8):
            worst = max(worst, dist(frame[name], back[t][j]))  # both in Blender's z-up frame
    print(f"Blender's own BVH: reactgan reads it within {worst:.2e} m of Blender's positions")
    assert worst < TOL
