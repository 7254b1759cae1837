"""The Python client (clients/python) against a live reactd: the library,
the WebSocket stream, the motion-file readers and the command line.

Two ways to run it:

  - as tests/run does, under the python of a venv the package was
    pip-installed into (REACTD_CLIENT_VENV=DIR, python DIR/bin/python): the
    module must then come from DIR's site-packages and the command line is
    the `reactd-client` entry point of DIR/bin;
  - otherwise from the source tree (clients/python/reactd_client.py run by
    this python)."""
import json
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
SOURCE = os.path.join(REPO, "clients", "python")
VENV = os.environ.get("REACTD_CLIENT_VENV")
if VENV:
    VENV = os.path.abspath(VENV)
    CLI = [os.path.join(VENV, "bin", "reactd-client")]
else:
    sys.path.insert(0, SOURCE)
    CLI = [sys.executable, os.path.join(SOURCE, "reactd_client.py")]
import reactd_client as rc  # noqa: E402

DATA = os.path.join(os.path.dirname(REPO), "shared", "data")
REACTGAN = os.path.join(REPO, "build", "reactgan")


@pytest.fixture(scope="module")
def client(url):
    return rc.Client(url)


def run(cmd, env=None, **kw):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=e, **kw)


def maxdiff(a, b):
    return max(abs(x - y) for p, q in zip(a, b) for u, v in zip(p, q) for x, y in zip(u, v))


def test_where_the_module_comes_from():
    if VENV:
        assert os.path.realpath(rc.__file__).startswith(os.path.realpath(VENV)), rc.__file__
        assert os.access(CLI[0], os.X_OK)
        assert os.path.realpath(sys.prefix) == os.path.realpath(VENV)
    else:
        assert os.path.dirname(os.path.abspath(rc.__file__)) == SOURCE
    p = run([*CLI, "--version"])
    assert p.returncode == 0 and p.stdout.split()[-1] == rc.__version__


def test_type_hints_and_exports():
    import inspect
    import typing
    for name in rc.__all__:
        assert hasattr(rc, name), name
    for obj in (rc.Client.react, rc.Client.stream, rc.Client.example, rc.Stream.step,
                rc.read_motion, rc.read_pose, rc.write_csv, rc.main):
        hints = typing.get_type_hints(obj)
        params = [p for p in inspect.signature(obj).parameters if p != "self"]
        assert "return" in hints and all(p in hints for p in params), obj.__qualname__


# ---- the library ------------------------------------------------------------------

def test_python_health_models(client):
    assert client.health() == {"status": "ok"}
    m = client.models()
    assert m["default"] == "hh8"
    assert [x["name"] for x in m["models"]] == ["hh8", "hh8-online", "sbu15-synth"]
    assert client.model("hh8-online")["start"] == "seeded"
    with pytest.raises(rc.ReactdError) as e:
        client.model("nope")
    assert e.value.status == 404 and e.value.type == "not_found"


def test_python_module_functions(url, monkeypatch):
    monkeypatch.setenv("REACTD_URL", url)
    assert rc.health() == {"status": "ok"}
    assert rc.models()["default"] == "hh8"
    assert len(rc.examples()["examples"]) == 12
    b = rc.Client(url).example("hh8", "shaking", frames=12)
    r = rc.react(b["actor"], model="hh8", want=["classes", "attention"])
    assert r["frames"] == 12 and len(r["attention"]) == 12
    assert r["classes"]["labels"][-1] == "synthesized"


def test_python_react_matches_raw_post(client):
    b = client.example("hh8", "rocket", model="hh8-online", frames=20)
    r = client.react(b["actor"], model="hh8-online", want=["classes"],
                     reactor_start=b["reactor_start"])
    raw = client.request("POST", "/v1/react", {"model": "hh8-online", "actor": b["actor"],
                                               "reactor_start": b["reactor_start"],
                                               "return": ["classes"]})
    assert r == raw
    with pytest.raises(rc.ReactdError) as e:
        client.react(b["actor"], model="hh8-online")
    assert e.value.status == 400 and "reactor_start" in e.value.message


def test_python_stream(url, client, tmp_path):
    b = client.example("hh8", "waving", model="hh8-online", frames=12)
    with client.stream(model="hh8-online", want=["attention"],
                       reactor_start=b["reactor_start"]) as s:
        assert s.ready["type"] == "ready" and s.ready["joints"] == 8
        answers = [s.step(p) for p in b["actor"]]
        summary = s.end()
    assert [a["t"] for a in answers] == list(range(12))
    assert all(len(a["attention"]) == a["t"] + 1 for a in answers)
    assert summary["type"] == "summary" and summary["frames"] == 12
    # the stream's poses are the causal model's offline reaction
    off = client.react(b["actor"], model="hh8-online", reactor_start=b["reactor_start"])
    assert maxdiff([a["pose"] for a in answers], off["reaction"]) < 1e-4
    with client.stream(model="hh8-online", reactor_start=b["reactor_start"],
                       encoding="f32") as s:
        poses = [s.step(p) for p in b["actor"][:3]]
        s.end()
    assert len(poses) == 3 and len(poses[0]) == 8
    assert maxdiff(poses, off["reaction"][:3]) < 1e-4
    with pytest.raises(rc.ReactdError) as e:
        client.stream(model="hh8-online")
    assert e.value.status == 400 and e.value.message == "reactor_start: required by this model"


# ---- motion files ------------------------------------------------------------------

def test_csv_round_trip(client, tmp_path):
    b = client.example("hh8", "waving", frames=15)
    p = tmp_path / "motion.csv"
    rc.write_csv(p, b["actor"])
    lines = p.read_text().splitlines()
    assert len(lines) == 15 and all(len(x.split(",")) == 24 for x in lines)
    assert rc.read_csv(str(p)) == b["actor"]  # repr() of a float reads back exactly
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n1,2\n")
    with pytest.raises(ValueError, match="bad.csv:2: 2 values, expected 3"):
        rc.read_csv(str(bad))


def test_csv_variants(tmp_path):
    """A header line, semicolons, tabs, spaces, CRLF, a BOM and millimetres
    are all the same motion."""
    frames = [[[0.1, 1.2, 0.3], [0.4, 1.5, -0.6]], [[0.2, 1.25, 0.3], [0.45, 1.5, -0.6]]]
    flat = [[c for j in f for c in j] for f in frames]
    variants = {
        "header.csv": "x0,y0,z0,x1,y1,z1\n" + "".join(",".join(map(repr, r)) + "\n" for r in flat),
        "semi.csv": "".join(";".join(map(repr, r)) + "\r\n" for r in flat),
        "tabs.tsv": "\ufeff" + "".join("\t".join(map(repr, r)) + "\n" for r in flat),
        "spaces.txt": "# a comment\n\n" + "".join(" ".join(map(repr, r)) + "\n" for r in flat),
    }
    for name, text in variants.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
        got = rc.read_motion(str(tmp_path / name))["actor"]
        assert maxdiff(got, frames) < 1e-12, name
    mm = tmp_path / "mm.csv"
    mm.write_text("".join(",".join(repr(1000 * c) for c in r) + "\n" for r in flat))
    assert maxdiff(rc.read_motion(str(mm), units="mm")["actor"], frames) < 1e-12
    for text, msg in (("1,2,3\n1,x,3\n", "m.csv:2: not a number: 'x'"),
                      ("1,2,3,4\n", "m.csv:1: 4 values: expected J*3"),
                      ("# nothing\n", "m.csv: no frames"),
                      ("1,2,inf\n", "m.csv:1: not a finite number")):
        (tmp_path / "m.csv").write_text(text)
        with pytest.raises(ValueError) as e:
            rc.read_motion(str(tmp_path / "m.csv"))
        assert str(e.value).startswith(str(tmp_path / msg)), str(e.value)


@pytest.fixture(scope="module")
def synth_hh(tmp_path_factory):
    """hh-layout files written by `reactgan synth` (the real format)."""
    d = tmp_path_factory.mktemp("synhh")
    p = run([REACTGAN, "synth", "--skeleton", "hh8", "--out", str(d), "--per-class", "1",
             "--seed", "3"])
    assert p.returncode == 0, p.stderr
    return d


def test_hh_dataset_lines(synth_hh, client):
    f = sorted(synth_hh.glob("waving/pair_*_user_1.txt"))[0]
    lines = [ln.split() for ln in f.read_text().splitlines() if ln.strip()]
    assert all(ln[1] == "8" and len(ln) == 26 for ln in lines)
    body = rc.read_motion(str(f))
    assert len(body["actor"]) == len(lines)
    want = [[[float(v) * 0.001 for v in ln[2 + 3 * j: 5 + 3 * j]] for j in range(8)]
            for ln in lines]
    assert maxdiff(body["actor"], want) < 1e-12  # millimetres -> metres
    r = client.react(body["actor"][:40], model="hh8")
    assert r["frames"] == 40
    bad = synth_hh / "bad.txt"
    bad.write_text(" ".join(lines[0]) + "\n" + " ".join(lines[1][:-1]) + "\n")
    with pytest.raises(ValueError, match=r"bad.txt:2: 25 values, expected 26"):
        rc.read_motion(str(bad))
    bad.write_text(" ".join(lines[0]) + "\n" + " ".join(lines[1][:1] + ["7"] + lines[1][2:]) + "\n")
    with pytest.raises(ValueError, match=r"bad.txt:2: joint count 7, expected 8"):
        rc.read_motion(str(bad))


def test_real_dataset_files(client, url, tmp_path):
    """The datasets' own files from ../shared/data, as they are."""
    hh = os.path.join(DATA, "hh", "shaking", "pair_2_rec_1_user_1.txt")
    sbu = os.path.join(DATA, "sbu-sample", "skeleton_pos.txt")
    assert os.path.exists(hh) and os.path.exists(sbu), f"{DATA} is missing: CI must provide it"
    a = rc.read_motion(hh)["actor"]
    assert len(a) > 100 and len(a[0]) == 8
    torso, head = a[0][0], a[0][1]
    assert 0.1 < head[1] - torso[1] < 0.8  # metres, y up
    b = rc.read_pose(hh.replace("user_1", "user_2"))
    r = client.react(a[:60], model="hh8-online", reactor_start=b)
    assert r["frames"] == 60
    s1 = rc.read_motion(sbu)["actor"]
    s2 = rc.read_motion(sbu, person=2)["actor"]
    assert len(s1) == len(s2) > 10 and len(s1[0]) == 15
    assert s1[0][0][1] > s1[0][11][1]  # the head above the left foot
    with open(sbu) as f:
        v = [float(x) for x in f.readline().split(",")]
    assert abs(s2[0][0][0] - (1280 - 2560 * v[46]) / 1000) < 1e-12
    assert abs(s2[0][0][2] - v[48] * 10000 / 7.8125 / 1000) < 1e-12
    assert client.react(s1, model="sbu15-synth")["frames"] == len(s1)
    out = tmp_path / "r.csv"
    p = run([*CLI, "react", "--url", url, "-i", hh, "-o", str(out), "--want", "classes"])
    assert p.returncode == 0, p.stderr
    assert len(rc.read_csv(str(out))) == len(a)


# ---- the command line -------------------------------------------------------------

def test_cli(url, tmp_path):
    p = run([*CLI, "health", "--url", url])
    assert p.returncode == 0 and json.loads(p.stdout) == {"status": "ok"}
    p = run([*CLI, "--url", url, "health"])  # before the command too
    assert p.returncode == 0 and json.loads(p.stdout) == {"status": "ok"}, p.stderr
    p = run([*CLI, "--url", "http://127.0.0.1:9", "health", "--url", url])  # the later wins
    assert p.returncode == 0, p.stderr
    p = run([*CLI, "models"], env={"REACTD_URL": url})
    assert p.returncode == 0 and json.loads(p.stdout)["default"] == "hh8"
    req = tmp_path / "request.json"
    p = run([*CLI, "examples", "--url", url, "--get", "hh8/waving", "--frames", "30",
             "--output", str(req)])
    assert p.returncode == 0, p.stderr
    # JSON in, CSV out
    out_csv = tmp_path / "reaction.csv"
    p = run([*CLI, "react", "--url", url, "--input", str(req), "--output", str(out_csv),
             "--model", "hh8", "--want", "classes,attention"])
    assert p.returncode == 0, p.stderr
    assert "30 frames of hh8" in p.stderr and "predicted" in p.stderr
    reaction = rc.read_csv(str(out_csv))
    direct = rc.Client(url).react(json.loads(req.read_text())["actor"], model="hh8")
    assert reaction == direct["reaction"]
    # CSV in, JSON out
    motion = tmp_path / "motion.csv"
    rc.write_csv(motion, json.loads(req.read_text())["actor"])
    out_json = tmp_path / "reaction.json"
    p = run([*CLI, "react", "--url", url, "-i", str(motion), "-o", str(out_json),
             "--want", "classes"])
    assert p.returncode == 0, p.stderr
    r = json.loads(out_json.read_text())
    assert r["reaction"] == direct["reaction"] and "classes" in r and "attention" not in r
    # a seeded model from CSV needs --reactor-start, and the error says how to give it
    p = run([*CLI, "react", "--url", url, "-i", str(motion), "--model", "hh8-online"])
    assert p.returncode == 1 and "reactor_start: required by this model" in p.stderr
    assert "hh8-online is a seeded model: give --reactor-start" in p.stderr
    seeded = tmp_path / "seeded.json"
    seeded.write_text(json.dumps(rc.Client(url).example("hh8", "waving", model="hh8-online",
                                                        frames=30)))
    p = run([*CLI, "react", "--url", url, "-i", str(motion), "--model", "hh8-online",
             "--reactor-start", str(seeded)])
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["model"] == "hh8-online"
    # no server
    p = run([*CLI, "health", "--url", "http://127.0.0.1:9"])
    assert p.returncode == 2 and "reactd_client:" in p.stderr
    p = run([*CLI, "react", "--url", url, "-i", str(tmp_path / "missing.json")])
    assert p.returncode == 2 and "missing.json" in p.stderr


def test_cli_stream(url, client, tmp_path):
    b = client.example("hh8", "waving", model="hh8-online", frames=12)
    out = tmp_path / "streamed.csv"
    req = tmp_path / "req.json"
    req.write_text(json.dumps(b))
    p = run([*CLI, "--url", url, "stream", "-i", str(req), "-o", str(out)])
    assert p.returncode == 0, p.stderr
    streamed = rc.read_csv(str(out))
    off = client.react(b["actor"], model="hh8-online", reactor_start=b["reactor_start"])
    assert maxdiff(streamed, off["reaction"]) < 1e-4
    p = run([*CLI, "stream", "--url", url, "-i", str(req), "--f32", "--attention"])
    assert p.returncode == 1 and "attention" in p.stderr  # refused at start (proto/streaming.md §4)
    p = run([*CLI, "stream", "--url", url, "-i", str(req), "--attention", "-o",
             str(tmp_path / "s.json")])
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["frames"] == 12 and [len(a) for a in s["attention"]] == list(range(1, 13))


# ---- BVH ----------------------------------------------------------------------------

BVH_FIX = os.path.join(REPO, "tests", "fixtures", "bvh")
WEIGHTS = os.path.join(REPO, "model", "weights")


def reactgan_json(*args):
    p = subprocess.run([REACTGAN, *map(str, args)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


@pytest.mark.parametrize("name,skeleton", [("cmu_wave.bvh", "hh8"), ("mixamo_wave.bvh", "sbu15")])
def test_read_bvh_is_reactgans(name, skeleton):
    """The client's reader maps a take as `reactgan bvh import` does (float32 there)."""
    src = os.path.join(BVH_FIX, name)
    for fps in (30.0, 0.0):
        ours = rc.read_bvh(src, skeleton=skeleton, fps=fps)
        theirs = reactgan_json("bvh", "import", src, "--skeleton", skeleton, "--fps", fps,
                               "-o", "-")["actor"]
        assert len(ours) == len(theirs)
        assert maxdiff(ours, theirs) < 1e-6
    assert rc.bvh_detect_units(rc.parse_bvh(open(src).read(), name), skeleton) == \
        ("cmu" if name.startswith("cmu") else "cm")
    assert rc.read_motion(src, skeleton=skeleton)["actor"] == rc.read_bvh(src, skeleton=skeleton)


@pytest.mark.parametrize("text,want", [
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0\n}", "t.bvh:5: OFFSET: expected a number, got \"}\""),
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 7", "t.bvh:5: CHANNELS: 7 channels, expected 0..6"),
    ("HIERARCHY\nROOT r\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xrotation Yrotation Zrotation\n}\n"
     "MOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n0 0 zz\n",
     "t.bvh:11: frame 1, r Zrotation: expected a number, got \"zz\""),
    ("HIERARCHY\nROOT r\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xrotation Yrotation Zrotation\n}\n"
     "MOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n0 0",
     "t.bvh:11: the file ends in frame 1 of 2 (after 5 values of 6)"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n}\nMOTION", "t.bvh:6: no joint has CHANNELS"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nEnd Site\n{\nOFFSET 0 0 0\n}\nEnd Site",
     "t.bvh:9: End Site: r has one already"),
])
def test_bvh_errors_are_reactgans(text, want, tmp_path):
    with pytest.raises(ValueError) as e:
        rc.parse_bvh(text, "t.bvh")
    assert want in str(e.value)
    f = tmp_path / "t.bvh"
    f.write_text(text)
    p = subprocess.run([REACTGAN, "bvh", "map", str(f)], capture_output=True, text=True,
                       cwd=str(tmp_path), timeout=60)
    assert p.returncode == 1 and want in p.stderr, p.stderr  # the same words as the C reader


def test_write_bvh_round_trip(tmp_path):
    """write_bvh's file, read back by reactgan: exact with stretch, and rigid
    within each frame's bone-length changes along the chain; the same
    numbers as `reactgan bvh export` writes."""
    actor = rc.read_bvh(os.path.join(BVH_FIX, "mixamo_wave.bvh"), skeleton="hh8")
    # lengths that change from frame to frame: hands 2 cm further out every 10 frames
    moved = [[list(j) for j in p] for p in actor]
    for t, p in enumerate(moved):
        for h, e in ((6, 4), (7, 5)):
            d = [p[h][k] - p[e][k] for k in range(3)]
            p[h] = [p[h][k] + d[k] * 0.02 * (t // 10) for k in range(3)]
    for stretch in (True, False):
        out = tmp_path / "py.bvh"
        rc.write_bvh(out, moved, skeleton="hh8", stretch=stretch)
        back = reactgan_json("bvh", "import", out, "--fps", "0", "--units", "cm", "-o",
                             "-")["actor"]
        assert len(back) == len(moved)
        err = maxdiff(back, moved)
        if stretch:
            assert err < 1e-5
        else:
            assert 0.005 < err < 0.05  # the forearms' changes, at most 6 x 2% of ~0.24 m
    # the same file reactgan writes (float32 poses there: the 5th decimal may differ)
    p = subprocess.run([REACTGAN, "bvh", "export", "-", "-o", "-"], input=json.dumps(
        {"actor": moved}), capture_output=True, text=True, timeout=60)
    ours, theirs = (tmp_path / "py.bvh").read_text().split(), p.stdout.split()
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        try:
            assert abs(float(a) - float(b)) < 1e-3, (a, b)
        except ValueError:
            assert a == b


@pytest.fixture(scope="module")
def shipped_url(start_daemon):
    """reactd with the shipped (trained) models, whose reactions move."""
    d = start_daemon(["--models", WEIGHTS, "--threads", "2"])
    return f"http://127.0.0.1:{d.port}"


def test_cli_bvh_in_and_out(shipped_url, tmp_path):
    src = os.path.join(BVH_FIX, "cmu_wave.bvh")
    out = tmp_path / "reaction.bvh"
    p = run([*CLI, "--url", shipped_url, "react", "-i", src, "-o", str(out), "--want", "classes"])
    assert p.returncode == 0, p.stderr
    assert "31 frames of hh8" in p.stderr
    direct = rc.Client(shipped_url).react(rc.read_bvh(src), model="hh8")["reaction"]
    back = reactgan_json("bvh", "import", out, "--fps", "0", "--units", "cm", "-o",
                         "-")["actor"]
    assert len(back) == 31
    # the model's skeleton by default: sbu15 from /v1/models, 15 joints out
    p = run([*CLI, "--url", shipped_url, "react", "-i", src, "--model", "sbu15-synth", "-o",
             str(tmp_path / "s.bvh"), "--stretch"])
    assert p.returncode == 0, p.stderr
    s = (tmp_path / "s.bvh").read_text()
    assert s.count("JOINT ") == 14 + 4 and "JOINT neck_to_shoulder_l" in s
    # stretch: the file is the reaction
    p = run([*CLI, "--url", shipped_url, "react", "-i", src, "-o", str(tmp_path / "x.bvh"),
             "--stretch"])
    assert p.returncode == 0, p.stderr
    back = reactgan_json("bvh", "import", tmp_path / "x.bvh", "--fps", "0", "--units", "cm",
                         "-o", "-")["actor"]
    assert maxdiff(back, direct) < 1e-4
    # a broken BVH: file and line, exit 2
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT r\n{\nOFFSET 0 x 0\n")
    p = run([*CLI, "--url", shipped_url, "react", "-i", str(bad)])
    assert p.returncode == 2 and "bad.bvh:4: OFFSET: expected a number" in p.stderr


@pytest.fixture(scope="module")
def noise_url(start_daemon, tmp_path_factory):
    """A daemon with a small noise model (`reactgan init --noise 8`)."""
    d = tmp_path_factory.mktemp("noise")
    p = run([REACTGAN, "init", "--skeleton", "hh8", "--noise", "8", "--causal", "--he", "8",
             "--ha", "8", "--hd", "8", "--hdisc", "4", "-o", str(d / "hh8-noise.safetensors")])
    assert p.returncode == 0, p.stderr
    return start_daemon(["--models", str(d), "--threads", "2"]).url("")


def test_samples_and_seed(noise_url):
    c = rc.Client(noise_url)
    a = [[[0.1 * j, 1 + 0.01 * t, 0.05 * j] for j in range(8)] for t in range(6)]
    r = c.react(a, samples=3, seed=4, want=["classes"])
    assert r["samples"] == 3 and [s["seed"] for s in r["reactions"]] == [4, 5, 6]
    assert c.react(a, seed=5)["reaction"] == r["reactions"][1]["reaction"]
    assert rc.react(a, url=noise_url, seed=5)["reaction"] == r["reactions"][1]["reaction"]
    with c.stream(seed=9) as s:
        assert s.ready["seed"] == 9 and s.ready["noise"] == 8
        first = s.step(a[0])["pose"]
    with c.stream(seed=9) as s:
        assert s.step(a[0])["pose"] == first


def test_units(client):
    stand = [[0, 1.2, 0], [0, 1.65, 0], [0.18, 1.45, 0], [-0.18, 1.45, 0], [0.25, 1.2, 0.1],
             [-0.25, 1.2, 0.1], [0.3, 1.0, 0.3], [-0.3, 1.0, 0.3]]
    a = [[[x + 0.01 * t, y, z] for x, y, z in stand] for t in range(5)]
    mm = [[[c * 1000 for c in j] for j in p] for p in a]
    with pytest.raises(rc.ReactdError) as e:
        client.react(mm, model="hh8")
    assert e.value.status == 400 and "look like millimetres" in str(e.value)
    got = client.react(mm, model="hh8", units="mm")["reaction"]
    ref = client.react(a, model="hh8")["reaction"]
    assert maxdiff([[[c / 1000 for c in j] for j in p] for p in got], ref) < 1e-4
    with client.stream(model="hh8", units="mm") as s:
        assert s.ready["units"] == "mm"
        first = s.step(mm[0])["pose"]
    with client.stream(model="hh8") as s:
        ref0 = s.step(a[0])["pose"]
    assert max(abs(x / 1000 - y) for p, q in zip(first, ref0) for x, y in zip(p, q)) < 1e-4
