"""The documentation test: every fenced block of README.md and
clients/README.md marked runnable runs, as written, against a fresh reactd,
so that the examples cannot drift from the code.

A block is marked by an HTML comment on the line before its fence (GitHub
shows neither):

    <!-- runnable -->          the block runs; its language says how:
      sh        bash -e (no pipefail, as an interactive shell: `curl | head` is fine)
      python    python3, with clients/python on the path
      js        node, as an ES module, with reactd-client and ws installed
      csharp    statements of an async method (using Reactd), built by mcs, run by mono
      gdscript  statements of a Node's _ready() in Godot 3, headless (godot3-server)
    <!-- runnable: transcript -->  a WebSocket session as `python3 -m websockets URL`
                                 prints it: each "> " line is sent, and the answer must
                                 have the "< " line's type, keys, and its values that are
                                 not elided (…) or floating-point
    <!-- not runnable: WHY -->  a command block that does not run here (it
                                 installs packages, serves forever, trains for hours)

Every sh block must carry one of the two, so a new command cannot go
untested by accident.  The blocks of one document run in order in one
scratch directory (later blocks use the files earlier ones wrote), which
looks like the repository: its entries are symlinks to the repository's,
and ../shared is the repository's ../shared.  The daemon is the one
README.md starts (build/reactd serving model/weights) on a free port:
127.0.0.1:8080 and localhost:8080 in a block are replaced by its address,
and REACTD_URL is set to it."""
import json
import os
import re
import shutil
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
DOCS = ["README.md", os.path.join("clients", "README.md")]
MARK = re.compile(r"^<!--\s*(runnable(?::\s*\w+)?|not runnable:[^>]*?)\s*-->\s*$")
FENCE = re.compile(r"^```\s*([\w+-]*)")
LANGS = {"sh", "python", "js", "csharp", "gdscript", "transcript"}
KEY_LANGS = {"sh", "bash", "shell", "console"}


def blocks(doc):
    """(line, mark, lang, text) of each fenced block of doc."""
    with open(os.path.join(REPO, doc)) as f:
        lines = f.read().split("\n")
    out, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        lang, start = m.group(1), i
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        prev = lines[start - 1] if start > 0 else ""
        mk = MARK.match(prev)
        mark = mk.group(1) if mk else None
        if mark and mark.startswith("runnable:"):  # <!-- runnable: LANG --> names the runner
            mark, lang = "runnable", mark.split(":", 1)[1].strip()
        out.append((start + 1, mark, lang, "\n".join(lines[start + 1:j])))
        i = j + 1
    return out


def runnable():
    for doc in DOCS:
        for line, mark, lang, text in blocks(doc):
            if mark == "runnable":
                yield pytest.param(doc, line, lang, text, id=f"{doc}:{line}")


def test_every_command_block_is_classified():
    unmarked, bad = [], []
    for doc in DOCS:
        for line, mark, lang, _ in blocks(doc):
            if mark is None and lang in KEY_LANGS:
                unmarked.append(f"{doc}:{line}")
            if mark == "runnable" and lang not in LANGS:
                bad.append(f"{doc}:{line} ({lang or 'no language'})")
    assert not unmarked, "mark these blocks <!-- runnable --> or <!-- not runnable: why -->: " + \
        ", ".join(unmarked)
    assert not bad, "runnable blocks in a language this test cannot run: " + ", ".join(bad)
    n = sum(1 for _ in runnable())
    assert n >= 12, f"only {n} runnable blocks"


@pytest.fixture(scope="module")
def shipped(start_daemon):
    d = start_daemon(["--models", os.path.join(REPO, "model", "weights"), "--threads", "2"])
    return f"127.0.0.1:{d.port}"


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """doc -> its scratch repository (made on first use)."""
    made = {}

    def get(doc):
        if doc not in made:
            top = tmp_path_factory.mktemp("doc")
            repo = top / "repo"
            repo.mkdir()
            for name in os.listdir(REPO):
                if name not in (".git",):
                    os.symlink(os.path.join(REPO, name), repo / name)
            shared = os.path.join(os.path.dirname(REPO), "shared")
            if os.path.isdir(shared):
                os.symlink(shared, top / "shared")
            made[doc] = repo
        return made[doc]
    return get


@pytest.fixture(scope="module")
def js_modules(scratch):
    """node_modules for js blocks: reactd-client (clients/js) and ws (its devDependency)."""
    pkg = os.path.join(REPO, "clients", "js")
    if not os.path.isdir(os.path.join(pkg, "node_modules", "ws")):
        p = subprocess.run(["npm", "ci", "--no-audit", "--no-fund", "--loglevel=error"], cwd=pkg,
                           capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, "npm ci in clients/js: " + p.stderr
    return pkg


def python_first(tmp_path):
    """PATH with the tests' python3 (Debian's, which has setuptools and wheel
    for the offline install) ahead of any other."""
    py = "/usr/bin/python3" if os.access("/usr/bin/python3", os.X_OK) else sys.executable
    d = tmp_path / "bin"
    d.mkdir(exist_ok=True)
    for name in ("python3", "python"):
        if not (d / name).exists():
            os.symlink(py, d / name)
    return str(d) + os.pathsep + os.environ.get("PATH", "")


def substitute(text, addr):
    return text.replace("127.0.0.1:8080", addr).replace("localhost:8080", addr)


def run(cmd, cwd, env, timeout=600):
    e = dict(os.environ)
    e.update(env)
    p = subprocess.run(cmd, cwd=str(cwd), env=e, capture_output=True, text=True, timeout=timeout)
    return p, (p.stdout + p.stderr)[-6000:]


CSHARP = """using System;
using System.Threading.Tasks;
using Reactd;

static class DocBlock
{
    static void Main() { Run().GetAwaiter().GetResult(); }

    static async Task Run()
    {
%s
    }
}
"""

GD_RUNNER = """extends SceneTree
func _initialize():
	var n = load("res://doc_block.gd").new()
	n.connect("done", self, "_done")
	root.add_child(n)
func _done():
	quit(0)
"""

GD_BLOCK = """extends Node
const ReactdClient = preload("res://addons/reactd/reactd_client.gd")
const ReactdStream = preload("res://addons/reactd/reactd_stream.gd")
signal done
func _ready():
    yield(get_tree(), "idle_frame")
%s
    emit_signal("done")
"""


@pytest.mark.parametrize("doc,line,lang,text", list(runnable()))
def test_block(doc, line, lang, text, shipped, scratch, js_modules, tmp_path):
    cwd = scratch(doc)
    code = substitute(text, shipped)
    env = {"REACTD_URL": "http://" + shipped, "PYTHONPATH": os.path.join(REPO, "clients", "python"),
           "HOME": str(tmp_path), "PATH": python_first(tmp_path)}
    if lang == "sh":
        p, out = run(["bash", "-e", "-c", code], cwd, env)
    elif lang == "python":
        p, out = run(["python3", "-c", code], cwd, env)
    elif lang == "js":
        nm = cwd / "node_modules"
        if not nm.exists():
            nm.mkdir()
            os.symlink(js_modules, nm / "reactd-client")
            os.symlink(os.path.join(js_modules, "node_modules", "ws"), nm / "ws")
        f = cwd / f"doc-{line}.mjs"
        f.write_text(code + "\n")
        p, out = run(["node", str(f)], cwd, env)
    elif lang == "csharp":
        assert shutil.which("mcs"), "mcs is not installed (apt-get install mono-devel)"
        src = tmp_path / "block.cs"
        body = "\n".join("        " + ln for ln in code.split("\n"))
        src.write_text(CSHARP % body)
        runtime = sorted(os.path.join(REPO, "clients", "unity", "Runtime", n)
                         for n in os.listdir(os.path.join(REPO, "clients", "unity", "Runtime"))
                         if n.endswith(".cs"))
        p, out = run(["mcs", "-nologo", "-out:" + str(tmp_path / "block.exe"), "-r:System.Net.Http",
                      *runtime, str(src)], cwd, env)
        assert p.returncode == 0, f"{doc}:{line}: mcs:\n{out}"
        p, out = run(["mono", str(tmp_path / "block.exe")], cwd, env)
    elif lang == "gdscript":
        assert shutil.which("godot3-server"), "godot3-server is not installed (apt-get install godot3-server)"
        proj = tmp_path / "project"
        shutil.copytree(os.path.join(REPO, "clients", "godot"), proj,
                        ignore=shutil.ignore_patterns(".import"))
        (proj / "doc_runner.gd").write_text(GD_RUNNER)
        body = "\n".join("    " + ln for ln in code.split("\n"))
        (proj / "doc_block.gd").write_text(GD_BLOCK % body)
        p, out = run(["timeout", "120", "godot3-server", "--path", str(proj), "-s",
                      "res://doc_runner.gd"], cwd, env)
        assert "SCRIPT ERROR" not in out, f"{doc}:{line}:\n{out}"
    elif lang == "transcript":
        replay(code, doc, line)
        return
    else:
        pytest.fail(f"{doc}:{line}: no runner for {lang}")
    assert p.returncode == 0, f"{doc}:{line} ({lang}) exited with {p.returncode}:\n{code}\n---\n{out}"


def replay(code, doc, line):
    sys.path.insert(0, os.path.join(REPO, "clients", "python"))
    import reactd_client as rc
    lines = code.split("\n")
    m = re.match(r"^\$ python3 -m websockets (ws://\S+)$", lines[0])
    assert m, f"{doc}:{line}: a transcript starts with $ python3 -m websockets URL"
    ws = rc.WebSocket(m.group(1))
    try:
        for n, ln in enumerate(lines[1:], line + 2):
            if ln.startswith("> "):
                ws.send(ln[2:])
            elif ln.startswith("< "):
                got = json.loads(ws.recv())
                want = ln[2:]
                where = f"{doc}:{n}: got {json.dumps(got)[:300]}"
                for key in re.findall(r'"(\w+)":', want):
                    assert key in got or any(key in v for v in got.values() if isinstance(v, dict)), where
                assert got.get("type") == re.search(r'"type":"(\w+)"', want).group(1), where
                for key, val in re.findall(r'"(\w+)":("[^"…]*"|-?\d+)(?=[,}])', want):
                    if key in got and key != "session":
                        assert got[key] == json.loads(val), f"{where}: {key} should be {val}"
                # the numbers shown are the model's: a number to the digits it has,
                # and the first joint of a pose to 1e-4 (kernels differ in the last bits; a retrained file shows)
                for key, val in re.findall(r'"(\w+)":(-?\d+\.\d+)(?=[,}])', want):
                    tol = 0.5 * 10 ** -len(val.split(".")[1])
                    assert abs(got[key] - float(val)) <= tol, f"{where}: {key} should be {val}"
                m = re.search(r'"pose":\[\[([-\d.e+]+),([-\d.e+]+),([-\d.e+]+)\]', want)
                if m:
                    for a, b in zip(got["pose"][0], map(float, m.groups())):
                        assert abs(a - b) <= 1e-4 * max(1, abs(b)), f"{where}: pose[0] should be {m.groups()}"
    finally:
        ws.close()
