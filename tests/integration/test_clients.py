"""The clients of clients/ against a live reactd: the curl scripts, the C
examples (embedded libreact and the HTTP client), and GET /v1/examples
behind them.  The Python, JavaScript, Unity and Godot clients have their
suites in tests/clients/ (the Python client's is run against the package
pip-installed in a venv)."""
import json
import os
import subprocess
import sys

import pytest

from reactd_testlib import REPO, make_model

sys.path.insert(0, os.path.join(REPO, "clients", "python"))
import reactd_client as rc  # noqa: E402

CURL = os.path.join(REPO, "clients", "curl")
EXAMPLES_BIN = os.path.join(REPO, "build", "examples")


@pytest.fixture(scope="module")
def url(daemon):
    return f"http://127.0.0.1:{daemon.port}"


@pytest.fixture(scope="module")
def client(url):
    return rc.Client(url)


def run(cmd, env=None, **kw):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=e, **kw)


# ---- /v1/examples ---------------------------------------------------------------

def test_examples_list(client):
    ex = client.examples()
    assert ex["seed"] == 7
    got = {(e["skeleton"], e["class"]) for e in ex["examples"]}
    assert ("hh8", "waving") in got and ("sbu15", "punching") in got
    assert len(got) == 4 + 8
    for e in ex["examples"]:
        assert e["url"] == f"/v1/examples/{e['skeleton']}/{e['class']}"
        assert e["frames"] > 10
        assert e["models"] == (["hh8", "hh8-online"] if e["skeleton"] == "hh8" else ["sbu15-synth"])


def test_example_body_is_ready_to_post(client):
    b = client.example("hh8", "waving")
    assert b["model"] == "hh8" and "reactor_start" not in b  # the default, zero-start
    assert b["example"] == {"skeleton": "hh8", "class": "waving", "seed": 7,
                            "frames": len(b["actor"])}
    assert all(len(p) == 8 and all(len(j) == 3 for j in p) for p in b["actor"])
    again = client.example("hh8", "waving")
    assert again == b  # a fixed seed: the same bytes every time
    r = client.request("POST", "/v1/react", b)
    assert r["frames"] == len(b["actor"])
    s = client.example("hh8", "rocket", model="hh8-online", frames=9)  # seeded
    assert s["model"] == "hh8-online" and len(s["actor"]) == 9 and len(s["reactor_start"]) == 8
    assert client.request("POST", "/v1/react", s)["frames"] == 9
    q = client.example("sbu15", "kicking")
    assert q["model"] == "sbu15-synth" and len(q["actor"][0]) == 15


@pytest.mark.parametrize("path,status,message", [
    ("/v1/examples/hh8/dancing", 404, 'class: no example "dancing" for hh8 (see /v1/examples)'),
    ("/v1/examples/nope/waving", 404, 'skeleton: no examples for "nope" (hh8, sbu15)'),
    ("/v1/examples/sbu15/kicking?model=hh8", 400, 'model: "hh8" has skeleton hh8, not sbu15'),
    ("/v1/examples/hh8/waving?model=zz", 404, 'model: unknown model "zz"'),
    ("/v1/examples/hh8/waving?frames=0", 400, 'frames: expected an integer >= 1, got "0"'),
    ("/v1/examples/hh8/waving?frames=x", 400, 'frames: expected an integer >= 1, got "x"'),
])
def test_example_errors(client, path, status, message):
    with pytest.raises(rc.ReactdError) as e:
        client.request("GET", path)
    assert (e.value.status, e.value.message) == (status, message)


def test_viewer_files_are_served(url):
    import urllib.request
    with urllib.request.urlopen(url + "/") as r:
        page = r.read().decode()
        assert r.headers["Content-Type"] == "text/html; charset=utf-8"
    assert "/web/viewer.js" in page and "/web/viewer.css" in page
    # reactd-client.js is clients/js's module (clients/web holds a symlink to it)
    assert os.path.realpath(os.path.join(REPO, "clients", "web", "reactd-client.js")) == os.path.realpath(
        os.path.join(REPO, "clients", "js", "reactd-client.js"))
    for name, ctype in (("viewer.js", "text/javascript"), ("viewer.css", "text/css"),
                        ("reactd-client.js", "text/javascript")):
        with urllib.request.urlopen(url + "/web/" + name) as r:
            assert r.headers["Content-Type"].startswith(ctype)
            with open(os.path.join(REPO, "clients", "web", name), "rb") as f:
                assert r.read() == f.read()
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(url + "/web/nope.js")
    assert e.value.code == 404
    # an encoded slash is refused before routing (issue #12: it was routed
    # as a separator)
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(url + "/web/..%2Fhttp.c")
    assert e.value.code == 400
    assert json.loads(e.value.read())["error"]["message"] == \
        "path: an encoded slash (%2F) is not allowed"


# ---- the curl scripts ---------------------------------------------------------------

def curl(script, url, *args):
    return run([os.path.join(CURL, script), *args], env={"REACTD_URL": url})


def test_curl_scripts(url):
    p = curl("health.sh", url)
    assert p.returncode == 0 and json.loads(p.stdout) == {"status": "ok"}, p.stderr
    p = curl("models.sh", url)
    assert p.returncode == 0 and json.loads(p.stdout)["default"] == "hh8"
    p = curl("models.sh", url, "hh8-online")
    assert p.returncode == 0 and json.loads(p.stdout)["name"] == "hh8-online"
    p = curl("examples.sh", url)
    assert p.returncode == 0 and len(json.loads(p.stdout)["examples"]) == 12
    p = curl("examples.sh", url, "hh8/waving", "40", "hh8")
    assert p.returncode == 0
    ex = json.loads(p.stdout)
    p = curl("react.sh", url)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["model"] == "hh8" and r["frames"] == 40 and r["joints"] == 8 and "classes" in r
    assert abs(sum(r["classes"]["probabilities"]) - 1) < 1e-5
    assert len(r["attention"]) == 40 and all(abs(sum(row) - 1) < 1e-4 for row in r["attention"])
    # request-hh8.json is what /v1/examples gives (so it stays true to the server)
    with open(os.path.join(CURL, "request-hh8.json")) as f:
        req = json.load(f)
    assert req["actor"] == ex["actor"] and req["example"] == ex["example"]
    # an error answer: curl exits 22 and prints reactd's JSON error
    p = curl("models.sh", url, "nope")
    assert p.returncode == 22 and json.loads(p.stdout.strip())["error"]["code"] == 404


def test_curl_scripts_api_key(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir, "--api-key", "k3y"])
    url = f"http://127.0.0.1:{d.port}"
    assert curl("models.sh", url).returncode == 22
    p = run([os.path.join(CURL, "react.sh")], env={"REACTD_URL": url, "REACTD_API_KEY": "k3y"})
    assert p.returncode == 0 and json.loads(p.stdout)["frames"] == 40
    assert rc.Client(url, api_key="k3y").examples()["seed"] == 7
    with pytest.raises(rc.ReactdError) as e:
        rc.Client(url, api_key="").examples()
    assert e.value.status == 401
    import urllib.request
    with urllib.request.urlopen(url + "/") as r:  # the page itself is public
        assert r.status == 200


# ---- the C examples -------------------------------------------------------------------

def example_bin(name):
    p = os.path.join(EXAMPLES_BIN, name)
    assert os.access(p, os.X_OK), f"{p} not built (make examples)"
    return p


@pytest.mark.parametrize("args,cls", [(["--skeleton", "hh8"], 0),
                                      (["--skeleton", "hh8", "--causal", "--start", "seeded"], 2),
                                      (["--skeleton", "sbu15"], 5)])
def test_c_embed(tmp_path, args, cls):
    model = make_model(tmp_path / "m.safetensors", *args, seed=4)
    p = run([example_bin("embed"), model, str(cls)])
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert out.rstrip().endswith("ok")
    assert "rg_react:" in out and "rg_stream:" in out and "predicted" in out
    frames = int(out.split("rg_react: ")[1].split(" frames")[0])
    assert f"rg_stream: {frames} frames stepped" in out
    diff = float(out.split("max |stream - rg_react(causal)| = ")[1].split()[0])
    assert diff < 1e-4  # the step API gives the causal reaction


def test_c_embed_errors(tmp_path):
    p = run([example_bin("embed"), str(tmp_path / "missing.safetensors")])
    assert p.returncode == 1 and "embed:" in p.stderr
    p = run([example_bin("embed")])
    assert p.returncode == 2 and "usage" in p.stderr


def test_c_http_client(url, tmp_path):
    out = tmp_path / "reaction.json"
    req = os.path.join(CURL, "request-hh8.json")
    p = run([example_bin("http_client"), "-o", str(out), url, req])
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("HTTP 200: model hh8, 40 frames x 8 joints")
    saved = json.loads(out.read_text())
    with open(req) as f:
        body = json.load(f)
    assert saved == rc.Client(url).request("POST", "/v1/react", body)
    bad = tmp_path / "bad.json"
    bad.write_text('{"model":"nope","actor":[[[0,0,0]]]}')
    p = run([example_bin("http_client"), url, str(bad)])
    assert p.returncode == 1 and json.loads(p.stdout)["error"]["code"] == 404
    bad.write_text('{"model":')
    p = run([example_bin("http_client"), url, str(bad)])
    assert p.returncode == 2 and "not valid JSON" in p.stderr
    p = run([example_bin("http_client"), "http://127.0.0.1:9", req])
    assert p.returncode == 2 and "connect" in p.stderr
