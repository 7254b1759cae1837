"""The Unity (C#) client, clients/unity, built by Debian's mono-devel (mcs)
and run by mono against live daemons: its test program
(tests/clients/unity/ClientTest.cs: HTTP, the stream in JSON and f32, errors,
the API key, the JSON reader and writer under a comma-decimal locale), the
check that it refers to no type outside .NET Standard 2.1
(tests/clients/unity/ApiCheck.cs, Mono.Cecil), the Unity sample compiled
against a stub of the UnityEngine types it uses, and the console demo of
clients/README.md.  What the C# client read and wrote is compared here with
this test's own requests."""
import glob
import json
import os
import re
import shutil
import subprocess

import pytest
import requests

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
UNITY = os.path.join(REPO, "clients", "unity")
RUNTIME = sorted(glob.glob(os.path.join(UNITY, "Runtime", "*.cs")))
TESTS = os.path.join(HERE, "unity")
NETSTANDARD = "/usr/lib/mono/4.5/Facades/netstandard.dll"
CECIL = glob.glob("/usr/lib/mono/gac/Mono.Cecil/0.11.*/Mono.Cecil.dll")
KEY = "k3y-unity"


def run(cmd, timeout=300, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)


def mcs(out, sources, *args):
    p = run(["mcs", "-warnaserror", "-nologo", "-out:" + str(out), "-r:System.Net.Http", *args, *sources])
    assert p.returncode == 0, f"mcs {out}:\n{p.stdout}\n{p.stderr}"
    return str(out)


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    assert shutil.which("mcs") and shutil.which("mono"), \
        "mcs and mono are not installed (apt-get install mono-devel; .ci/run installs it)"
    d = tmp_path_factory.mktemp("unity")
    return {
        "dll": mcs(d / "Reactd.dll", RUNTIME, "-target:library"),
        "test": mcs(d / "ClientTest.exe", RUNTIME + [os.path.join(TESTS, "ClientTest.cs")]),
        "demo": mcs(d / "demo.exe", RUNTIME + [os.path.join(UNITY, "Samples~", "Console", "ConsoleDemo.cs")]),
        "dir": d,
    }


def test_runtime_is_netstandard_2_1(build):
    assert CECIL, "Mono.Cecil 0.11 is not in Mono's GAC (Debian: libmono-cecil-private-cil, from mono-devel)"
    assert os.path.exists(NETSTANDARD), NETSTANDARD
    exe = mcs(build["dir"] / "ApiCheck.exe", [os.path.join(TESTS, "ApiCheck.cs")], "-r:" + CECIL[0])
    p = run(["mono", exe, build["dll"], NETSTANDARD])
    assert p.returncode == 0, p.stdout + p.stderr
    assert re.search(r"apicheck: \d{2,} type references of Reactd.dll, 0 outside .NET Standard 2\.1", p.stdout)
    # the Runtime sources name no Unity type, so they build outside Unity too
    for f in RUNTIME:
        with open(f) as fh:
            assert "UnityEngine" not in re.sub(r"//.*", "", fh.read()), f


def test_unity_sample_compiles(build):
    sources = RUNTIME + [os.path.join(UNITY, "Samples~", "Streamer", "ReactdStreamer.cs"),
                         os.path.join(TESTS, "UnityEngineStub.cs")]
    mcs(build["dir"] / "Sample.dll", sources, "-target:library")


@pytest.fixture(scope="module")
def keyed(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir, "--api-key", KEY])
    return f"http://127.0.0.1:{d.port}"


def test_client_against_reactd(build, url, keyed, tmp_path):
    p = run(["mono", build["test"], url, keyed, KEY, str(tmp_path)])
    out = p.stdout + p.stderr
    last = out.strip().splitlines()[-1] if out.strip() else ""
    assert p.returncode == 0 and re.fullmatch(r"\d+ passed, 0 failed", last), out[-6000:]
    assert int(last.split()[0]) >= 8, out
    # what it read (the example, the reaction) and wrote back, against our own requests
    got = json.loads((tmp_path / "react.json").read_text())
    ex = requests.get(url + "/v1/examples/hh8/waving?model=hh8-online&frames=20").json()
    close = lambda a, b, eps: all(abs(x - y) <= eps * max(1.0, abs(y))  # noqa: E731
                                  for p_, q in zip(a, b) for u, v in zip(p_, q) for x, y in zip(u, v))
    assert len(got["actor"]) == 20 and close(got["actor"], ex["actor"], 1e-6)
    assert close([got["reactor_start"]], [ex["reactor_start"]], 1e-6)
    r = requests.post(url + "/v1/react", json={"model": "hh8-online", "actor": got["actor"],
                                               "reactor_start": got["reactor_start"]}).json()
    assert close(got["reaction"], r["reaction"], 1e-6)
    streamed = json.loads((tmp_path / "stream.json").read_text())
    assert len(streamed) == 20 and close(streamed, r["reaction"], 1e-4)


def test_console_demo(build, url):
    p = run(["mono", build["demo"], url])
    assert p.returncode == 0, p.stdout + p.stderr
    assert re.search(r"^offline: 40 frames, predicted \w+$", p.stdout, re.M), p.stdout
    assert re.search(r"^stream: 40 frames, predicted \w+$", p.stdout, re.M), p.stdout


def test_unity_package_layout():
    """package.json (Unity's package manifest) and a .meta with a unique guid
    beside every file and folder Unity imports (an immutable package ignores
    assets without one); Samples~ is not imported, so it has none."""
    with open(os.path.join(UNITY, "package.json")) as f:
        pkg = json.load(f)
    assert re.fullmatch(r"com\.[a-z0-9-]+\.[a-z0-9.-]+", pkg["name"]) and pkg["unity"] >= "2021.2"
    with open(os.path.join(UNITY, "Runtime", "ReactdClient.cs")) as f:
        assert f'Version = "{pkg["version"]}"' in f.read()
    for s in pkg["samples"]:
        assert os.path.isdir(os.path.join(UNITY, s["path"]))
    guids = set()
    for root, dirs, files in os.walk(UNITY):
        dirs[:] = [d for d in dirs if not d.endswith("~")]
        for name in dirs + [f for f in files if not f.endswith(".meta")]:
            p = os.path.join(root, name)
            if p == UNITY:
                continue
            with open(p + ".meta") as f:
                meta = f.read()
            g = re.search(r"^guid: ([0-9a-f]{32})$", meta, re.M).group(1)
            assert g not in guids, p
            guids.add(g)
    with open(os.path.join(UNITY, "Runtime", "Reactd.Runtime.asmdef")) as f:
        assert json.load(f)["noEngineReferences"] is True
