"""reactgan init / info / infer as a person runs them: the foundation's
"done when" (a 40-frame hh8 request gives a 40 x 8 x 3 reaction, a 40 x 40
attention map whose rows sum to 1, N+1 probabilities that sum to 1) and one
clear line on stderr with a non-zero exit for every kind of bad input."""
import json
import math
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOOL = Path(os.environ.get("REACTGAN", ROOT / "build" / "reactgan"))


def run(*args, check=True):
    p = subprocess.run([str(TOOL), *map(str, args)], capture_output=True, text=True, timeout=120)
    if check:
        assert p.returncode == 0, p.stderr
    return p


def pose(t, x0=0.0):
    """A standing hh8 figure 1 m from the origin, hands moving."""
    base = [(0, 1.2, 0), (0, 1.65, 0), (0.18, 1.45, 0), (-0.18, 1.45, 0),
            (0.25, 1.2, 0.1), (-0.25, 1.2, 0.1), (0.3, 1.0, 0.3), (-0.3, 1.0, 0.3)]
    return [[x0 + x, y + (0.1 * math.sin(0.2 * t + j) if j >= 4 else 0), z + 1.0]
            for j, (x, y, z) in enumerate(base)]


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    path = d / "m.safetensors"
    run("init", "--skeleton", "hh8", "--classes", "waving,shaking,rocket,parachute", "--he", "60",
        "--hd", "300", "--ha", "300", "--hdisc", "64", "--seed", "1", "-o", path)
    return path


def test_info(model):
    out = run("info", model).stdout
    assert "skeleton   hh8: 8 joints" in out
    assert "classes    waving shaking rocket parachute" in out
    assert "He 60, Ha 300, Hd 300, Hdisc 64" in out
    assert "attention  offline" in out


def test_infer_40_frames(model, tmp_path):
    req = {"actor": [pose(t) for t in range(40)], "return": ["classes", "attention"]}
    (tmp_path / "req.json").write_text(json.dumps(req))
    run("infer", "-m", model, "-i", tmp_path / "req.json", "-o", tmp_path / "out.json")
    r = json.loads((tmp_path / "out.json").read_text())
    assert r["frames"] == 40 and r["joints"] == 8
    assert len(r["reaction"]) == 40 and all(len(f) == 8 and all(len(j) == 3 for j in f)
                                            for f in r["reaction"])
    att = r["attention"]
    assert len(att) == 40 and all(len(row) == 40 for row in att)
    assert all(abs(sum(row) - 1) < 1e-5 for row in att)
    probs = r["classes"]["probabilities"]
    assert r["classes"]["labels"] == ["waving", "shaking", "rocket", "parachute", "synthesized"]
    assert len(probs) == 5 and abs(sum(probs) - 1) < 1e-5
    assert r["classes"]["predicted"] in r["classes"]["labels"][:4]
    assert 0 <= r["realism"] <= 1


def test_stdin_and_stdout(model):
    req = json.dumps({"actor": [pose(t) for t in range(5)]})
    p = subprocess.run([str(TOOL), "infer", "-m", str(model)], input=req, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert len(r["reaction"]) == 5 and "attention" not in r and "classes" not in r


BAD = {
    "bad JSON": ('{"actor": [', "not valid JSON near byte"),
    "wrong nesting": (json.dumps({"actor": [pose(0)[0]]}), "actor[0]: expected 8 joints, got 3"),
    "too deep": (json.dumps({"actor": [[[[0, 1, 2]]] * 8]}), "actor[0][0]"),
    "wrong joint count": (json.dumps({"actor": [pose(0), pose(1)[:7]]}),
                          "actor[1]: expected 8 joints, got 7"),
    "short triple": (json.dumps({"actor": [pose(0)[:2] + [[1, 2]] + pose(0)[3:]]}),
                     "actor[0][2]: expected 3 numbers, got 2"),
    "non-finite": ('{"actor": [[[1e999, 0, 0]' + ", [0,0,0]" * 7 + "]]}", "not a finite number"),
    "empty": ('{"actor": []}', "actor: expected a non-empty list of frames"),
    "degenerate": (json.dumps({"actor": [[[0, 1, 0]] * 8]}), "actor[0]: degenerate pose"),
    "seed refused": (json.dumps({"actor": [pose(0)], "reactor_start": pose(0)}),
                     "reactor_start: not accepted"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_request(model, tmp_path, case):
    body, expect = BAD[case]
    (tmp_path / "req.json").write_text(body)
    p = run("infer", "-m", model, "-i", tmp_path / "req.json", check=False)
    assert p.returncode != 0
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("reactgan: "), p.stderr
    assert expect in p.stderr, p.stderr


def test_bad_model_file(tmp_path):
    (tmp_path / "bad.safetensors").write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json}......")
    (tmp_path / "req.json").write_text(json.dumps({"actor": [pose(0)]}))
    for path, expect in ((tmp_path / "missing.safetensors", "No such file"),
                         (tmp_path / "bad.safetensors", "JSON")):
        p = run("infer", "-m", path, "-i", tmp_path / "req.json", check=False)
        assert p.returncode != 0 and p.stderr.count("\n") == 1, p.stderr
        assert expect in p.stderr, p.stderr


def test_what_a_wrong_file_is_called(model, tmp_path):
    """A text file given as a model is said not to be a safetensors file, not
    only that its 'header length' is huge; a directory given as a request is
    called a directory."""
    (tmp_path / "notes.txt").write_text("root:x:0:0:root:/root:/bin/bash\n" * 4)
    p = run("info", tmp_path / "notes.txt", check=False)
    assert p.returncode != 0 and "(not a safetensors file?)" in p.stderr, p.stderr
    p = run("infer", "-m", model, "-i", tmp_path, check=False)
    assert p.returncode != 0 and f"{tmp_path}: read error (a directory, not a file)" in p.stderr, \
        p.stderr


def test_long_option_names_keep_the_help_column():
    """An option whose name and argument pass the 28-column gutter gets a
    line of its own; the help text starts in column 31 on every line."""
    out = run("train", "--help").stdout
    lines = out[out.index("options:"):].splitlines()[1:]
    for k, line in enumerate(lines):
        if line.startswith("  --output "):
            assert line.strip() == "--output absolute|residual|anchored", line
            assert lines[k + 1].startswith(" " * 31 + "new model:"), lines[k + 1]
            break
    else:
        raise AssertionError("no --output in train --help")
    for line in lines:
        if line.startswith("  -") and len(line) > 31 and line[30] == " ":
            assert line[31] != " ", line


def test_bad_options(tmp_path):
    p = run("init", "--skeleton", "nope", "-o", tmp_path / "x", check=False)
    assert p.returncode == 2 and "hh8 or sbu15" in p.stderr
    p = run("init", "--he", "0", "-o", tmp_path / "x", check=False)
    assert p.returncode == 2 and "--he" in p.stderr
    p = run("frobnicate", check=False)
    assert p.returncode == 2 and "unknown command" in p.stderr
    assert "(default: 60)" in run("init", "--help").stdout


# reactgan's exit statuses (reactgan --help, tools/reactgan/tool.h): the
# kind of each failure, not just "non-zero".
EXIT = {"invalid": 1, "usage": 2, "io": 3, "not found": 4, "range": 6}


def test_exit_status_names_the_kind(model, tmp_path):
    (tmp_path / "req.json").write_text(json.dumps({"actor": [pose(t) for t in range(3)]}))
    (tmp_path / "bad.json").write_text('{"actor": [[[0, 1]]]}')
    cases = [
        (("info", tmp_path / "missing.safetensors"), "not found", "No such file"),
        (("infer", "-m", model, "-i", tmp_path / "missing.json"), "not found", "No such file"),
        (("infer", "-m", model, "-i", tmp_path / "bad.json"), "invalid", "actor"),
        (("infer", "-m", model, "-i", tmp_path / "req.json", "--max-frames", "2"), "range",
         "more than the limit of 2"),
        (("infer", "-m", model, "-i", tmp_path / "req.json", "-o", "/dev/full"), "io",
         "write failed"),
        (("init", "-o", tmp_path / "no-such-dir" / "m.safetensors"), "not found", "No such file"),
        (("infer", "--frobnicate"), "usage", "unknown option"),
    ]
    for args, kind, want in cases:
        p = run(*args, check=False)
        assert p.returncode == EXIT[kind] and want in p.stderr, (args, p.returncode, p.stderr)


def test_set_preroll(model, tmp_path):
    """reactgan set adds a pre-roll without touching the weights: every
    tensor byte and every other metadata key is what it read; `info` and
    `infer` see it (the reaction differs, still 40 frames); what it refuses
    it names, with the kind's exit status."""
    out = tmp_path / "settled.safetensors"
    run("set", "--model", model, "--preroll", "4", "-o", out)
    assert "preroll    4 frames of the first actor pose, unshown" in run("info", out).stdout

    def parts(path):
        b = Path(path).read_bytes()
        n = int.from_bytes(b[:8], "little")
        header = json.loads(b[8:8 + n])
        return header.pop("__metadata__"), header, b[8 + n:]
    m0, h0, d0 = parts(model)
    m1, h1, d1 = parts(out)
    assert d0 == d1 and h0 == h1 and m1.pop("preroll") == "4" and m0 == m1
    (tmp_path / "req.json").write_text(json.dumps({"actor": [pose(t) for t in range(40)]}))
    a = json.loads(run("infer", "-m", model, "-i", tmp_path / "req.json").stdout)
    b = json.loads(run("infer", "-m", out, "-i", tmp_path / "req.json").stdout)
    assert len(b["reaction"]) == 40 and b["reaction"] != a["reaction"]
    run("set", "--model", out, "--preroll", "0", "-o", tmp_path / "back.safetensors")
    assert Path(tmp_path / "back.safetensors").read_bytes() == Path(model).read_bytes()
    seeded = tmp_path / "seeded.safetensors"
    run("init", "--skeleton", "hh8", "--start", "seeded", "--seed", "2", "-o", seeded)
    cases = [
        (("set", "--model", seeded, "--preroll", "2", "-o", tmp_path / "x.safetensors"), "invalid",
         "for a seeded model"),
        (("set", "--model", model, "--preroll", "33", "-o", tmp_path / "x.safetensors"), "usage",
         "--preroll 33"),
        (("set", "--model", tmp_path / "missing.safetensors", "--preroll", "2", "-o",
          tmp_path / "x.safetensors"), "not found", "No such file"),
        (("set", "--model", model, "-o", tmp_path / "x.safetensors"), "usage", "--preroll"),
    ]
    for args, kind, want in cases:
        p = run(*args, check=False)
        assert p.returncode == EXIT[kind] and want in p.stderr, (args, p.returncode, p.stderr)


def test_help_lists_the_exit_statuses():
    out = run("--help").stdout
    listed = {}
    for line in out[out.index("exit status:"):].splitlines()[1:]:
        code, _, what = line.strip().partition("  ")
        listed[int(code)] = what
    assert sorted(listed) == list(range(8)), out
    assert listed[4] == "no such file or directory" and listed[2].startswith("usage")


def test_data_options_are_one_table():
    """train, classifier train and classifier eval list --data, --format and
    --actor-travel with the same words (tools/reactgan/data_opts.h)."""
    def data_lines(*cmd):
        return [ln for ln in run(*cmd, "--help").stdout.splitlines()
                if ln.strip().startswith(("--data ", "--format ", "--actor-travel "))]
    want = data_lines("train")
    assert len(want) == 3, want
    assert data_lines("classifier", "train") == want
    assert data_lines("classifier", "eval") == want
