"""The Godot client (clients/godot: addons/reactd, GDScript on the Godot 3
API, HTTPRequest and WebSocketClient) headless with Debian's godot3-server
against live daemons: tests/clients/godot/test_client.gd runs the client
(HTTP, the stream in JSON and f32, errors, the API key) and the scene
snippet example/ReactdDemo.tscn in a scratch copy of the project.  What
it read and sent is compared here with this test's own request."""
import json
import os
import re
import shutil
import subprocess

import pytest
import requests

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
PROJECT = os.path.join(REPO, "clients", "godot")
KEY = "k3y-godot"


def godot():
    for name in ("godot3-server", "godot3"):
        if shutil.which(name):
            return name
    pytest.fail("godot3-server is not installed (apt-get install godot3-server; .ci/run installs it)")


@pytest.fixture(scope="module")
def keyed(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir, "--api-key", KEY])
    return f"http://127.0.0.1:{d.port}"


def run_godot(project, script, env, timeout=180):
    home = project.parent / "home"
    home.mkdir(exist_ok=True)
    e = dict(os.environ, HOME=str(home), **env)
    args = [godot(), "--path", str(project), "-s", script]
    if args[0] == "godot3":
        args.insert(1, "--no-window")
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=e)


def test_gdscript_client(url, keyed, tmp_path):
    project = tmp_path / "project"
    shutil.copytree(PROJECT, project, ignore=shutil.ignore_patterns(".import"))
    shutil.copy(os.path.join(HERE, "godot", "test_client.gd"), project / "test_client.gd")
    out = tmp_path / "out"
    out.mkdir()
    p = run_godot(project, "res://test_client.gd", {"REACTD_URL": url, "REACTD_KEYED_URL": keyed,
                                                    "REACTD_KEY": KEY, "OUT_DIR": str(out)})
    text = p.stdout + p.stderr
    m = re.search(r"^(\d+) passed, (\d+) failed$", p.stdout, re.M)
    assert m and m.group(2) == "0" and p.returncode == 0, text[-6000:]
    assert int(m.group(1)) >= 8, text
    # a GDScript error in a coroutine does not stop the test: none may show
    assert "SCRIPT ERROR" not in text, text[-6000:]
    got = json.loads((out / "react.json").read_text())
    ex = requests.get(url + "/v1/examples/hh8/waving?model=hh8-online&frames=20").json()
    close = lambda a, b, eps: all(abs(x - y) <= eps for p_, q in zip(a, b)  # noqa: E731
                                  for u, v in zip(p_, q) for x, y in zip(u, v))
    assert len(got["actor"]) == 20 and close(got["actor"], ex["actor"], 1e-9)
    assert close([got["reactor_start"]], [ex["reactor_start"]], 1e-9)
    r = requests.post(url + "/v1/react", json={"model": "hh8-online", "actor": ex["actor"],
                                               "reactor_start": ex["reactor_start"]}).json()
    assert close(got["reaction"], r["reaction"], 1e-8)


def test_project_files():
    """project.godot names the demo scene; the scene's script exists; the
    addon's scripts declare the Godot 3 API they need."""
    with open(os.path.join(PROJECT, "project.godot")) as f:
        proj = f.read()
    assert "config_version=4" in proj  # Godot 3
    main = re.search(r'run/main_scene="res://([^"]+)"', proj).group(1)
    with open(os.path.join(PROJECT, main)) as f:
        scene = f.read()
    for res in re.findall(r'path="res://([^"]+)"', scene):
        assert os.path.exists(os.path.join(PROJECT, res)), res
    with open(os.path.join(PROJECT, "addons", "reactd", "reactd_stream.gd")) as f:
        assert "WebSocketClient.new()" in f.read()
    with open(os.path.join(PROJECT, "addons", "reactd", "reactd_client.gd")) as f:
        src = f.read()
    assert "HTTPRequest.new()" in src
    assert re.search(r'^const VERSION = "0\.1\.0"$', src, re.M)
