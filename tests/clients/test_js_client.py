"""The JavaScript client (clients/js) with Node's test runner against live
daemons: `node --test clients/js/test/client.test.js` with the ws package's
WebSocket, then again with Node's own global WebSocket (Node 22, or Node 20
with --experimental-websocket); its TypeScript types checked by tsc
(strict) on a usage file; and what `npm pack` would ship.  The
devDependencies (ws, typescript) come from the npm registry by `npm ci`
(package-lock.json)."""
import json
import os
import re
import subprocess

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
PKG = os.path.join(REPO, "clients", "js")
DATA = os.path.join(os.path.dirname(REPO), "shared", "data")
KEY = "k3y-js"


def run(cmd, env=None, timeout=300):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=e, cwd=PKG)


@pytest.fixture(scope="module")
def npm_deps():
    p = run(["node", "--version"])
    assert p.returncode == 0, "node is not installed (apt-get install nodejs npm)"
    if not all(os.path.isdir(os.path.join(PKG, "node_modules", m)) for m in ("ws", "typescript")):
        p = run(["npm", "ci", "--no-audit", "--no-fund", "--loglevel=error"])
        assert p.returncode == 0, f"npm ci in clients/js failed:\n{p.stdout}\n{p.stderr}"


@pytest.fixture(scope="module")
def env(url, start_daemon, models_dir):
    keyed = start_daemon(["--models", models_dir, "--api-key", KEY])
    return {"REACTD_URL": url, "REACTD_KEYED_URL": f"http://127.0.0.1:{keyed.port}",
            "REACTD_KEY": KEY, "REACTD_DATA": DATA}


def node_test(args, env):
    p = run(["node", *args, "--test", "test/client.test.js"], env=env)
    out = p.stdout + p.stderr
    counts = {k: int(v) for k, v in re.findall(r"^# (pass|fail|skipped|cancelled) (\d+)$", out, re.M)}
    assert p.returncode == 0 and counts.get("fail") == 0 and counts.get("cancelled") == 0, out[-6000:]
    assert counts.get("skipped") == 0, "skipped tests:\n" + "\n".join(
        ln for ln in out.splitlines() if "# SKIP" in ln)
    return out, counts


def test_node_with_ws_package(npm_deps, env):
    assert os.path.isdir(DATA), f"{DATA} is missing: CI must provide ../shared/data"
    out, counts = node_test([], env)
    assert re.search(r"^ok \d+ - stream with the ws package$", out, re.M), out[-3000:]
    assert re.search(r"^ok \d+ - seed: sent on react and in the stream's start message$", out, re.M), out[-3000:]
    assert counts["pass"] >= 13


def test_node_with_global_websocket(npm_deps, env):
    has = run(["node", "-e", "process.exit(typeof WebSocket === 'function' ? 0 : 1)"]).returncode == 0
    flag = [] if has else ["--experimental-websocket"]
    if not has:
        p = run(["node", *flag, "-e", "process.exit(typeof WebSocket === 'function' ? 0 : 1)"])
        if p.returncode != 0:
            pytest.skip("this Node has no WebSocket of its own (Node 20.10+ with the flag, or 22)")
    out, _ = node_test(flag, env)
    assert re.search(r"^ok \d+ - stream with the global WebSocket$", out, re.M), out[-3000:]


def test_typescript_types(npm_deps):
    p = run([os.path.join("node_modules", ".bin", "tsc"), "-p", "test/tsconfig.json"])
    assert p.returncode == 0, p.stdout + p.stderr


def test_npm_pack_contents(npm_deps):
    p = run(["npm", "pack", "--dry-run", "--json", "--loglevel=error"])
    assert p.returncode == 0, p.stderr
    (info,) = json.loads(p.stdout)
    with open(os.path.join(PKG, "package.json")) as f:
        pkg = json.load(f)
    assert info["name"] == "reactd-client" and info["version"] == pkg["version"]
    assert sorted(f["path"] for f in info["files"]) == [
        "README.md", "package.json", "reactd-client.d.ts", "reactd-client.js"]
    assert "dependencies" not in pkg  # nothing at run time
    lock = json.load(open(os.path.join(PKG, "package-lock.json")))
    assert set(lock["packages"][""]["devDependencies"]) == set(pkg["devDependencies"])
