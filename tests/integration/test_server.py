"""reactd, the HTTP/JSON reaction service (docs/api.md, issue #5).

Every endpoint, the error classes with their exact messages, parity of
POST /v1/react with `reactgan infer`, concurrency, reload under load and
drain.  REACTD_BIN=build-asan/reactd runs the same tests on the sanitizer
build (the fixtures fail a test whose daemon reported anything)."""
import json
import os
import re
import signal
import socket
import struct
import subprocess
import threading
import time
import urllib.parse

import pytest
import requests

from reactd_testlib import BLAS_ENVS, actor, copy_models, make_model, pose, reactd_bin, reactgan_for_daemon

J = {"hh8": 8, "hh8-online": 8, "sbu15-synth": 15}
TIMEOUT = 60


def post(d, path, body, **kw):
    data = body if isinstance(body, (bytes, str)) else json.dumps(body)
    return requests.post(d.url(path), data=data, timeout=TIMEOUT,
                         headers={"Content-Type": "application/json", **kw.pop("headers", {})},
                         **kw)


def get(d, path, **kw):
    return requests.get(d.url(path), timeout=TIMEOUT, **kw)


def error_of(r, status):
    """The message of an error answer: {"error": {"code", "type", "message"}},
    or under /v2 the Open Inference Protocol's {"error": "message"}."""
    assert r.status_code == status, f"{r.status_code} {r.text[:300]}"
    assert r.headers["Content-Type"].startswith("application/json")
    body = r.json()
    if urllib.parse.urlsplit(r.request.url).path.startswith("/v2"):
        assert set(body) == {"error"} and isinstance(body["error"], str), body
        return body["error"]
    e = body["error"]
    assert e["code"] == status and set(e) == {"code", "type", "message"}
    return e["message"]


def reactgan_infer(models_dir, model, request, tmp_path):
    """`reactgan infer` on the same request: the parsed response."""
    path = os.path.join(str(models_dir), model + ".safetensors")
    req = tmp_path / "req.json"
    req.write_text(json.dumps(request))
    p = subprocess.run([reactgan_for_daemon(), "infer", "-m", path, "-i",
                        str(req)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


# ---- basics ---------------------------------------------------------------------


def test_startup_line(daemon):
    assert daemon.n_models == 3 and daemon.default == "hh8"


def test_healthz_and_root(daemon):
    r = get(daemon, "/healthz")
    assert r.status_code == 200 and r.json() == {"status": "ok"}
    r = get(daemon, "/")
    assert r.status_code == 200 and r.headers["Content-Type"].startswith("text/html")
    assert "reactd is running" in r.text and 'href="/v1/models"' in r.text


def test_models(daemon):
    r = get(daemon, "/v1/models")
    assert r.status_code == 200
    body = r.json()
    assert body["default"] == "hh8"
    names = [m["name"] for m in body["models"]]
    assert names == ["hh8", "hh8-online", "sbu15-synth"]
    by = {m["name"]: m for m in body["models"]}
    assert by["hh8"]["attention"] == "offline" and by["hh8"]["start"] == "zero"
    assert by["hh8-online"]["attention"] == "causal" and by["hh8-online"]["start"] == "seeded"
    assert by["sbu15-synth"]["joints"] == 15 and len(by["sbu15-synth"]["skeleton"]["joints"]) == 15
    assert by["hh8"]["skeleton"]["bones"] and by["hh8"]["labels"][-1] == "synthesized"
    assert by["hh8"]["sizes"] == {"he": 8, "ha": 8, "hd": 8, "hdisc": 4}
    assert by["hh8"]["preroll"] == 0 and by["hh8-online"]["preroll"] == 0
    assert by["hh8"]["default"] is True and by["hh8-online"]["default"] is False
    one = get(daemon, "/v1/models/hh8-online")
    assert one.status_code == 200 and one.json() == by["hh8-online"]
    assert error_of(get(daemon, "/v1/models/nope"), 404) == 'model: unknown model "nope"'


# ---- POST /v1/react ----------------------------------------------------------------


@pytest.mark.parametrize("model,T,ret", [
    ("hh8", 12, ["classes", "attention"]),
    ("hh8", 5, []),
    (None, 7, ["attention"]),
    ("hh8-online", 9, ["classes", "attention"]),
    ("sbu15-synth", 6, ["classes"]),
])
def test_react_equals_reactgan_infer(daemon, models_dir, tmp_path, model, T, ret):
    name = model or "hh8"
    req = {"actor": actor(T, J[name], seed=T)}
    if model:
        req["model"] = model
    if ret:
        req["return"] = ret
    if name == "hh8-online":
        req["reactor_start"] = pose(8, seed=99)
    r = post(daemon, "/v1/react", req)
    assert r.status_code == 200, r.text
    want = reactgan_infer(models_dir, name, req, tmp_path)
    assert r.json() == want
    assert r.json()["model"] == name


def test_react_40_frames(daemon):
    r = post(daemon, "/v1/react", {"model": "hh8", "actor": actor(40),
                                   "return": ["classes", "attention"]})
    assert r.status_code == 200
    b = r.json()
    assert b["frames"] == 40 and b["joints"] == 8
    assert len(b["reaction"]) == 40 and all(len(p) == 8 and all(len(j) == 3 for j in p)
                                             for p in b["reaction"])
    att = b["attention"]
    assert len(att) == 40 and all(len(row) == 40 for row in att)
    for row in att:
        assert abs(sum(row) - 1) < 1e-4 and min(row) >= 0
    probs = b["classes"]["probabilities"]
    assert len(probs) == len(b["classes"]["labels"]) == 5
    assert abs(sum(probs) - 1) < 1e-5
    assert b["classes"]["predicted"] in b["classes"]["labels"][:-1]
    assert 0 < b["realism"] < 1


A8 = json.dumps(actor(3))


@pytest.mark.parametrize("body,status,message", [
    ('{"actor": [', 400, "body: not valid JSON near byte 10"),
    ('', 400, "body: empty, expected a JSON object"),
    ('[1, 2]', 400, "body: expected a JSON object, got a list"),
    ('{"actor": [[[0, 1, NaN]]]}', 400, "body: not valid JSON near byte 19: NaN and Infinity "
     "are not JSON numbers (every number must be finite)"),
    # one reader's string must be every reader's: cJSON's would end at the NUL
    ('{"model": "hh8\\u0000zzz", "actor": []}', 400,
     "body: a string holds \\u0000 (a NUL character) near byte 14; no field takes one"),
    ('{"actor": [[[0, 1, 2]]],\x01"model": "hh8"}', 400, "body: not valid JSON near byte 24: a "
     "control character (byte 0x01) between values, where JSON allows only space, tab, CR and LF"),
    ('{"actor": [[1, 2, 3]]}', 400, "actor[0]: expected 8 joints, got 3"),
    ('{"actor": 5}', 400, "actor: expected a non-empty list of frames, got a number"),
    ('{"actor": []}', 400, "actor: expected a non-empty list of frames"),
    ('{}', 400, "actor: missing, expected a non-empty list of frames"),
    ('{"model": 3, "actor": []}', 400, None),
    ('{"actor": %s, "return": ["foo"]}' % A8, 400, None),
    ('{"actor": %s, "actor": %s}' % (A8, A8), 400, "actor: duplicate key"),
])
def test_react_codec_errors(daemon, body, status, message):
    got = error_of(post(daemon, "/v1/react", body), status)
    if message:
        assert got == message
    else:
        assert re.match(r"^(model|return\[0\]): ", got), got
    assert r'"' not in got or got.count('"') % 2 == 0


def test_react_shape_errors(daemon):
    a = actor(5)
    a[3] = a[3][:7]
    assert error_of(post(daemon, "/v1/react", {"actor": a}), 400) == \
        "actor[3]: expected 8 joints, got 7"
    a = actor(5)
    a[3][2] = a[3][2][:2]
    assert error_of(post(daemon, "/v1/react", {"actor": a}), 400) == \
        "actor[3][2]: expected 3 numbers, got 2"
    a = actor(5)
    a[1][4] = 0.5
    assert error_of(post(daemon, "/v1/react", {"actor": a}), 400) == \
        "actor[1][4]: expected a list of 3 numbers, got a number"
    text = json.dumps({"actor": actor(3)})
    text = text.replace(str(actor(3)[1][2][0]), "1e999", 1)
    assert error_of(post(daemon, "/v1/react", text), 400) == "actor[1][2][0]: not a finite number"
    m = error_of(post(daemon, "/v1/react", {"model": "sbu15-synth", "actor": actor(2)}), 400)
    assert m == "actor[0]: expected 15 joints, got 8"


def test_react_limits(daemon):
    m = error_of(post(daemon, "/v1/react", {"actor": actor(1025)}), 413)
    assert m == "actor: 1025 frames, more than the limit of 1024"
    big = b'{"actor": [' + b" " * (9 << 20) + b"]}"
    m = error_of(post(daemon, "/v1/react", big), 413)
    assert m == f"body: {len(big)} bytes, more than the limit of {8 << 20}"


def raw_request(port, head, chunks=(), timeout=20):
    """Send raw bytes, read one response: (status, headers text, body)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    try:
        s.sendall(head)
        for c in chunks:
            try:
                s.sendall(c)
            except OSError:
                break  # the server may answer and close before the body is in
        out = b""
        while True:
            m = re.search(rb"\r\n\r\n", out)
            if m:
                hdr = out[:m.start()]
                cl = re.search(rb"(?i)content-length: (\d+)", hdr)
                if cl and len(out) - m.end() >= int(cl.group(1)):
                    break
            d = s.recv(65536)
            if not d:
                break
            out += d
    finally:
        s.close()
    hdr, _, body = out.partition(b"\r\n\r\n")
    status = int(hdr.split(b" ")[1])
    return status, hdr.decode(), body


def test_body_limit_raw(daemon):
    limit = 8 << 20
    # a Content-Length over the limit: 413 at once, before any body is read
    t = time.time()
    st, _, body = raw_request(daemon.port, b"POST /v1/react HTTP/1.1\r\nHost: x\r\n"
                              b"Content-Type: application/json\r\n"
                              b"Content-Length: 1000000000\r\n\r\n", [b'{"actor": ['])
    assert st == 413 and time.time() - t < 5
    assert json.loads(body)["error"]["message"] == \
        f"body: 1000000000 bytes, more than the limit of {limit}"
    # no Content-Length (chunked): the cap is enforced on the stream
    chunk = b" " * 65536
    piece = b"%x\r\n%s\r\n" % (len(chunk), chunk)
    st, _, body = raw_request(daemon.port, b"POST /v1/react HTTP/1.1\r\nHost: x\r\n"
                              b"Transfer-Encoding: chunked\r\n\r\n",
                              [b"b\r\n{\"actor\": [\r\n"] + [piece] * 130 + [b"0\r\n\r\n"])
    assert st == 413
    assert json.loads(body)["error"]["message"] == f"body: more than the limit of {limit} bytes"
    # a small chunked body is fine
    req = json.dumps({"actor": actor(2)}).encode()
    st, _, body = raw_request(daemon.port, b"POST /v1/react HTTP/1.1\r\nHost: x\r\n"
                              b"Transfer-Encoding: chunked\r\n\r\n",
                              [b"%x\r\n%s\r\n0\r\n\r\n" % (len(req), req)])
    assert st == 200 and json.loads(body)["frames"] == 2
    # still serving
    assert get(daemon, "/healthz").status_code == 200


def test_reactor_start(daemon):
    m = error_of(post(daemon, "/v1/react", {"model": "hh8-online", "actor": actor(4)}), 400)
    assert m == "reactor_start: required by this model, a list of 8 joints"
    m = error_of(post(daemon, "/v1/react", {"model": "hh8", "actor": actor(4),
                                            "reactor_start": pose()}), 400)
    assert m == "reactor_start: not accepted by this model"
    m = error_of(post(daemon, "/v1/react", {"model": "hh8-online", "actor": actor(4),
                                            "reactor_start": pose()[:6]}), 400)
    assert m == "reactor_start: expected 8 joints, got 6"


def test_degenerate_pose(daemon):
    m = error_of(post(daemon, "/v1/react", {"actor": [[[0, 0, 0]] * 8] * 3}), 400)
    assert m.startswith("actor[0]: degenerate pose: "), m


def test_not_found_and_method(daemon):
    assert error_of(post(daemon, "/v1/react", {"model": "nope", "actor": actor(2)}), 404) == \
        'model: unknown model "nope"'
    assert error_of(get(daemon, "/v1/nope"), 404) == 'path: no endpoint "/v1/nope"'
    assert error_of(get(daemon, "/v2/models/hh8/nope"), 404) == \
        'path: no endpoint "/v2/models/hh8/nope"'
    r = get(daemon, "/v1/react")
    assert error_of(r, 405) == "method: GET not allowed on /v1/react (allowed: POST, OPTIONS)"
    assert r.headers["Allow"] == "POST, OPTIONS"  # the message's list
    r = post(daemon, "/v1/models", {})
    assert error_of(r, 405) == "method: POST not allowed on /v1/models (allowed: GET, HEAD, OPTIONS)"
    assert r.headers["Allow"] == "GET, HEAD, OPTIONS"
    r = requests.delete(daemon.url("/v2/models/hh8/infer"), timeout=TIMEOUT)
    assert error_of(r, 405).startswith("method: DELETE not allowed")


def test_request_id(daemon):
    r = get(daemon, "/healthz", headers={"X-Request-Id": "abc-123.x:y_z"})
    assert r.headers["X-Request-Id"] == "abc-123.x:y_z"
    r = get(daemon, "/healthz", headers={"X-Request-Id": "bad id\twith spaces"})
    assert re.fullmatch(r"[0-9a-f]{16}", r.headers["X-Request-Id"])
    r1, r2 = get(daemon, "/healthz"), get(daemon, "/healthz")
    assert r1.headers["X-Request-Id"] != r2.headers["X-Request-Id"]
    r = post(daemon, "/v1/react", "{", headers={"X-Request-Id": "err-1"})
    assert r.status_code == 400 and r.headers["X-Request-Id"] == "err-1"


def test_no_cors_by_default(daemon):
    r = requests.options(daemon.url("/v1/react"), timeout=TIMEOUT,
                         headers={"Origin": "http://a.example",
                                  "Access-Control-Request-Method": "POST"})
    assert r.status_code == 403 and "Access-Control-Allow-Origin" not in r.headers
    r = get(daemon, "/v1/models", headers={"Origin": "http://a.example"})
    assert r.status_code == 200 and "Access-Control-Allow-Origin" not in r.headers


# ---- KServe v2 --------------------------------------------------------------------


def flat(x):
    if isinstance(x, list):
        return [v for item in x for v in flat(item)]
    return [x]


def test_v2_health_and_metadata(daemon):
    assert get(daemon, "/v2/health/live").json() == {"live": True}
    assert get(daemon, "/v2/health/ready").json() == {"ready": True}
    assert get(daemon, "/v2").json()["name"] == "reactd"
    m = get(daemon, "/v2/models/hh8-online").json()
    assert m["name"] == "hh8-online" and m["platform"] == "reactd"
    assert m["inputs"] == [{"name": "actor", "datatype": "FP32", "shape": [-1, 8, 3]},
                           {"name": "reactor_start", "datatype": "FP32", "shape": [8, 3]}]
    assert [o["name"] for o in m["outputs"]] == ["reaction", "class_probabilities", "realism",
                                                  "attention"]
    labels = get(daemon, "/v1/models/hh8-online").json()["labels"]
    assert m["outputs"][1]["shape"] == [len(labels)]
    assert len(get(daemon, "/v2/models/hh8").json()["inputs"]) == 1
    assert get(daemon, "/v2/models/hh8/ready").json() == {"name": "hh8", "ready": True}
    assert error_of(get(daemon, "/v2/models/nope"), 404) == 'model: unknown model "nope"'
    assert error_of(get(daemon, "/v2/models/nope/ready"), 404) == 'model: unknown model "nope"'


@pytest.mark.parametrize("model", ["hh8", "hh8-online", "sbu15-synth"])
@pytest.mark.parametrize("nested", [False, True])
def test_v2_infer_equals_v1(daemon, model, nested):
    T, j = 11, J[model]
    a = actor(T, j, seed=3)
    v1 = {"model": model, "actor": a, "return": ["classes", "attention"]}
    inputs = [{"name": "actor", "datatype": "FP32", "shape": [T, j, 3],
               "data": a if nested else flat(a)}]
    if model == "hh8-online":
        v1["reactor_start"] = pose(8, 7)
        inputs.append({"name": "reactor_start", "datatype": "FP32", "shape": [8, 3],
                       "data": v1["reactor_start"] if nested else flat(v1["reactor_start"])})
    want = post(daemon, "/v1/react", v1).json()
    r = post(daemon, f"/v2/models/{model}/infer", {"id": "req-7", "inputs": inputs})
    assert r.status_code == 200, r.text
    b = r.json()
    assert b["model_name"] == model and b["id"] == "req-7"
    outs = {o["name"]: o for o in b["outputs"]}
    assert [o["name"] for o in b["outputs"]] == ["reaction", "class_probabilities", "realism",
                                                  "attention"]
    assert outs["reaction"]["shape"] == [T, j, 3] and outs["reaction"]["datatype"] == "FP32"
    assert outs["reaction"]["data"] == flat(want["reaction"])
    assert outs["class_probabilities"]["shape"] == [len(want["classes"]["labels"])]
    assert outs["class_probabilities"]["data"] == want["classes"]["probabilities"]
    assert outs["realism"] == {"name": "realism", "datatype": "FP32", "shape": [1],
                               "data": [want["realism"]]}
    assert outs["attention"]["shape"] == [T, T]
    assert outs["attention"]["data"] == flat(want["attention"])


def test_v2_outputs_selection(daemon):
    a = actor(6)
    body = {"inputs": [{"name": "actor", "datatype": "FP32", "shape": [6, 8, 3],
                        "data": flat(a)}],
            "outputs": [{"name": "attention"}, {"name": "realism"}]}
    b = post(daemon, "/v2/models/hh8/infer", body).json()
    assert [o["name"] for o in b["outputs"]] == ["attention", "realism"] and "id" not in b
    body["outputs"] = [{"name": "reaction"}]
    b = post(daemon, "/v2/models/hh8/infer", body).json()
    assert [o["name"] for o in b["outputs"]] == ["reaction"]


@pytest.mark.parametrize("inputs,extra,status,message", [
    ([{"name": "actor", "datatype": "FP32", "shape": [4, 7, 3], "data": [0.5] * 84}], {}, 400,
     "inputs[0].shape: expected [T, 8, 3] or [N, T, 8, 3], got [4, 7, 3]"),
    ([{"name": "actor", "datatype": "FP32", "shape": [2, 8, 3], "data": [0.5] * 47}], {}, 400,
     "inputs[0].data: expected 48 numbers, got 47"),
    ([{"name": "actor", "datatype": "INT64", "shape": [2, 8, 3], "data": [1] * 48}], {}, 400,
     'inputs[0].datatype: expected "FP32", got "INT64"'),
    ([{"name": "actor", "datatype": "FP32", "shape": [0, 8, 3], "data": []}], {}, 400,
     "inputs[0].shape: empty sequence, expected at least 1 frame"),
    ([{"name": "actor", "datatype": "FP32", "shape": [2000, 8, 3], "data": []}], {}, 413,
     "inputs[0].shape: 2000 frames, more than the limit of 1024"),
    ([{"name": "pose", "datatype": "FP32", "shape": [1, 8, 3], "data": []}], {}, 400,
     'inputs[0].name: unknown input "pose" (expected actor or reactor_start)'),
    ([], {}, 400, 'inputs: missing the "actor" tensor'),
    ([{"name": "actor", "datatype": "FP32", "shape": [1, 8, 3], "data": [0.5] * 24}],
     {"outputs": [{"name": "votes"}]}, 400,
     'outputs[0].name: unknown output "votes" (expected reaction, class_probabilities, '
     'realism or attention)'),
    ([{"name": "actor", "datatype": "FP32", "shape": [1, 8, 3], "data": [[[0.5] * 3] * 7]}], {},
     400, "inputs[0].data[0]: expected 8 items, got 7"),
    ([{"name": "actor", "datatype": "FP32", "shape": [1, 8, 3], "data": [0.5] * 24},
      {"name": "reactor_start", "datatype": "FP32", "shape": [8, 3], "data": [0.5] * 24}], {},
     400, 'inputs[1]: "reactor_start" is not accepted by this model'),
])
def test_v2_errors(daemon, inputs, extra, status, message):
    r = post(daemon, "/v2/models/hh8/infer", {"inputs": inputs, **extra})
    assert error_of(r, status) == message


def test_v2_errors_raw(daemon):
    txt = json.dumps({"inputs": [{"name": "actor", "datatype": "FP32", "shape": [1, 8, 3],
                                  "data": [0.25] * 24}]}).replace("0.25", "1e999", 1)
    assert error_of(post(daemon, "/v2/models/hh8/infer", txt), 400) == \
        "inputs[0].data[0]: not a finite number"
    assert error_of(post(daemon, "/v2/models/hh8/infer", "{"), 400) == \
        "body: not valid JSON near byte 0"
    assert error_of(post(daemon, "/v2/models/hh8-online/infer", {"inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [1, 8, 3], "data": [0.5] * 24}]}), 400) \
        == 'inputs: "reactor_start" [8, 3] is required by this model'
    assert error_of(post(daemon, "/v2/models/nope/infer", {"inputs": []}), 404) == \
        'model: unknown model "nope"'


# ---- operations ----------------------------------------------------------------------


def test_metrics_and_access_log(daemon):
    post(daemon, "/v1/react", {"actor": actor(3)}, headers={"X-Request-Id": "metrics-probe-1"})
    post(daemon, "/v1/react", "{")
    # a request leaves the gauges when its response has gone out, which the
    # client can see a moment before: read until only this one is in flight
    deadline = time.time() + 30
    while True:
        r = get(daemon, "/metrics")
        assert r.status_code == 200 and r.headers["Content-Type"].startswith("text/plain")
        t = r.text
        if re.search(r"^reactd_inflight_requests 1$", t, re.M) or time.time() > deadline:
            break
        time.sleep(0.01)
    # the model label: the default model's name once it is known, "" for a body
    # that never named one
    n200 = re.search(r'^reactd_requests_total\{endpoint="/v1/react",model="hh8",status="200"\} '
                     r'(\d+)$', t, re.M)
    n400 = re.search(r'^reactd_requests_total\{endpoint="/v1/react",model="",status="400"\} '
                     r'(\d+)$', t, re.M)
    assert n200 and int(n200.group(1)) >= 1 and n400 and int(n400.group(1)) >= 1
    assert re.search(r'^reactd_request_duration_seconds_bucket\{endpoint="/v1/react",'
                     r'model="hh8",le="\+Inf"\} \d+$', t, re.M)
    assert re.search(r'^reactd_inference_duration_seconds_count\{model="hh8"\} [1-9]\d*$', t,
                     re.M)
    assert re.search(r'^reactd_build_info\{version="[0-9.]+",kernels="[a-z0-9+]+",'
                     r'real="f(32|64)"\} 1$', t, re.M)
    assert re.search(r"^reactd_inflight_requests 1$", t, re.M)  # this request
    assert re.search(r"^reactd_models_loaded 3$", t, re.M)
    assert 'reactd_reloads_total{result="ok"} 0' in t
    assert "# TYPE reactd_request_duration_seconds histogram" in t
    daemon.wait_log(r'access: POST "/v1/react" 200 \d+B \d+us id=metrics-probe-1')
    daemon.wait_log(r'access: GET "/metrics" 200')


def test_concurrency(daemon):
    """16 clients x 50 requests, mixed: every answer equals the serial one."""
    cases = []
    for i, model in enumerate(["hh8", "hh8-online", "sbu15-synth", "hh8"]):
        req = {"model": model, "actor": actor(5 + 7 * i, J[model], seed=i),
               "return": ["classes", "attention"][: i % 3]}
        if model == "hh8-online":
            req["reactor_start"] = pose(8, i)
        cases.append(("/v1/react", json.dumps(req)))
    cases.append(("/v1/react", '{"actor": [[1,2,3]]}'))
    cases.append(("/v1/react", '{"model": "nope", "actor": [[1,2,3]]}'))
    cases.append(("/v1/react", '{"actor": ['))
    cases.append(("/v2/models/hh8/infer", json.dumps({"id": "x", "inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [4, 8, 3], "data": flat(actor(4))}]})))
    cases.append(("/v2/models/hh8/infer", json.dumps({"inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [4, 8, 3], "data": [1.0]}]})))
    serial = []
    for path, body in cases:
        r = post(daemon, path, body)
        serial.append((r.status_code, r.content))
    assert sorted({s for s, _ in serial}) == [200, 400, 404]
    failures, counts = [], [0] * 16

    def client(k):
        s = requests.Session()
        for n in range(50):
            i = (k * 7 + n) % len(cases)
            path, body = cases[i]
            try:
                r = s.post(daemon.url(path), data=body, timeout=TIMEOUT)
                if (r.status_code, r.content) != serial[i]:
                    failures.append((k, n, i, r.status_code, r.text[:200]))
                counts[k] += 1
            except Exception as e:  # noqa: BLE001 -- every failure is reported
                failures.append((k, n, i, repr(e)))

    threads = [threading.Thread(target=client, args=(k,)) for k in range(16)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures, failures[:5]
    assert counts == [50] * 16


def test_head(daemon):
    r = requests.head(daemon.url("/v1/models"), timeout=TIMEOUT)
    assert r.status_code == 200 and r.content == b""


# ---- daemons of their own -----------------------------------------------------------------


def test_startup_errors(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    for d in (str(empty), str(tmp_path / "missing")):
        p = subprocess.run([reactd_bin(), "--models", d, "--port", "0"], capture_output=True,
                           text=True, timeout=60)
        assert p.returncode == 1 and f"no models in {d}" in p.stderr, p.stderr
        assert "Sanitizer" not in p.stderr
    p = subprocess.run([reactd_bin(), "--help"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0
    for flag, env, default in [("--host", "REACTD_HOST", "127.0.0.1"),
                               ("--port", "REACTD_PORT", "8080"),
                               ("--threads", "REACTD_THREADS", "2"),
                               ("--max-body", "REACTD_MAX_BODY", "8388608"),
                               ("--max-frames", "REACTD_MAX_FRAMES", "1024"),
                               ("--drain-timeout", "REACTD_DRAIN_TIMEOUT", "10"),
                               ("--log-format", "REACTD_LOG_FORMAT", "text")]:
        assert flag in p.stdout and f"env {env}, default {default}" in p.stdout
    for flag in ("--models", "--default-model", "--api-key", "--api-key-file", "--max-inflight",
                 "--timeout", "--cors-origin"):
        assert flag in p.stdout
    p = subprocess.run([reactd_bin(), "--port", "x"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--port" in p.stderr
    p = subprocess.run([reactd_bin(), "--models", str(tmp_path / "missing"), "--bogus", "1"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "unknown option" in p.stderr


def test_auth_cors_env(start_daemon, models_dir, tmp_path):
    key = tmp_path / "key"
    key.write_text("s3cret-key\n")
    d = start_daemon(["--models", models_dir, "--max-frames", "60", "--default-model",
                      "sbu15-synth", "--cors-origin", "http://a.example, http://b.example",
                      "--log-format", "json"],
                     env={"REACTD_API_KEY_FILE": str(key), "REACTD_MAX_FRAMES": "50"})
    assert d.default == "sbu15-synth"
    ok = {"Authorization": "Bearer s3cret-key"}
    assert error_of(get(d, "/v1/models"), 401) == \
        'authorization: missing, expected "Authorization: Bearer KEY"'
    r = get(d, "/v1/models", headers={"Authorization": "Bearer s3cret-kez"})
    assert error_of(r, 401) == "authorization: wrong API key"
    assert error_of(get(d, "/v1/models", headers={"Authorization": "Bearer s3cret-key2"}), 401)
    assert error_of(post(d, "/v1/react", {"actor": actor(2, 15)}), 401)
    assert error_of(get(d, "/metrics"), 401)
    assert get(d, "/v1/models", headers=ok).json()["default"] == "sbu15-synth"
    for path in ("/healthz", "/v2/health/live", "/v2/health/ready"):
        assert get(d, path).status_code == 200
    # the flag beats the environment: the limit is 60, not 50
    m = error_of(post(d, "/v1/react", {"actor": actor(61, 15)}, headers=ok), 413)
    assert m == "actor: 61 frames, more than the limit of 60"
    assert post(d, "/v1/react", {"actor": actor(55, 15)}, headers=ok).status_code == 200
    # CORS: preflight (no key needed), allowed and denied origins
    r = requests.options(d.url("/v1/react"), timeout=TIMEOUT,
                         headers={"Origin": "http://b.example",
                                  "Access-Control-Request-Method": "POST",
                                  "Access-Control-Request-Headers": "authorization, content-type"})
    assert r.status_code == 204
    assert r.headers["Access-Control-Allow-Origin"] == "http://b.example"
    assert "POST" in r.headers["Access-Control-Allow-Methods"]
    assert "Authorization" in r.headers["Access-Control-Allow-Headers"]
    r = requests.options(d.url("/v1/react"), timeout=TIMEOUT,
                         headers={"Origin": "http://evil.example",
                                  "Access-Control-Request-Method": "POST"})
    assert error_of(r, 403) == 'origin: "http://evil.example" is not allowed'
    assert "Access-Control-Allow-Origin" not in r.headers
    r = get(d, "/v1/models", headers={**ok, "Origin": "http://a.example"})
    assert r.headers["Access-Control-Allow-Origin"] == "http://a.example"
    assert "Access-Control-Allow-Origin" not in get(
        d, "/v1/models", headers={**ok, "Origin": "http://evil.example"}).headers
    # JSON log lines
    d.wait_log(r'^\{.*"msg": ?"access".*"status": ?401')
    lines = [json.loads(x) for x in d.log().splitlines() if x.startswith("{")]
    acc = [x for x in lines if x.get("msg") == "access"]
    assert acc and {"method", "path", "status", "bytes", "us", "request_id"} <= set(acc[0])
    assert any(x["status"] == 401 for x in acc)


def slow_model(tmp_path_factory):
    d = tmp_path_factory.mktemp("slow")
    make_model(d / "mid.safetensors", "--skeleton", "hh8", "--he", "32", "--ha", "128",
               "--hd", "128", "--hdisc", "32", seed=4)
    return str(d)


def test_overload(start_daemon, tmp_path_factory):
    """More concurrent inferences than --max-inflight: 503 at once, no queue."""
    d = start_daemon(["--models", slow_model(tmp_path_factory), "--threads", "4",
                      "--max-inflight", "1"])
    body = json.dumps({"actor": actor(300)})
    results = []

    def one():
        r = post(d, "/v1/react", body)
        results.append((r.status_code, r.text))

    threads = [threading.Thread(target=one) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    codes = sorted(c for c, _ in results)
    assert set(codes) <= {200, 503} and 200 in codes and 503 in codes, codes
    msg = [json.loads(t)["error"] for c, t in results if c == 503][0]
    assert msg == {"code": 503, "type": "overloaded",
                   "message": "server: 1 inferences running or waiting, the limit (--max-inflight); retry later"}


@pytest.mark.parametrize("blas", list(BLAS_ENVS))
def test_reload_under_load(start_daemon, models_dir, tmp_path, tmp_path_factory, blas):
    mdir = copy_models(models_dir, tmp_path_factory.mktemp("reload"))
    d = start_daemon(["--models", mdir, "--threads", "3"], env=BLAS_ENVS[blas])
    req_off = {"model": "hh8", "actor": actor(8), "return": ["classes"]}
    req_on = {"model": "hh8-online", "actor": actor(8), "reactor_start": pose()}
    req_sbu = {"model": "sbu15-synth", "actor": actor(8, 15)}
    old_on = reactgan_infer(mdir, "hh8-online", req_on, tmp_path)
    want = {"hh8": [reactgan_infer(mdir, "hh8", req_off, tmp_path)],
            "hh8-online": [old_on],
            "sbu15-synth": [reactgan_infer(mdir, "sbu15-synth", req_sbu, tmp_path)]}
    new_on_path = tmp_path / "new.safetensors"
    make_model(new_on_path, "--skeleton", "hh8", "--causal", "--start", "seeded", seed=77)
    new_on = reactgan_infer(str(tmp_path), "new", {**req_on}, tmp_path)
    new_on["model"] = "hh8-online"
    assert new_on != old_on
    want["hh8-online"].append(new_on)

    stop, failures, done = threading.Event(), [], [0]

    def client(req):
        s = requests.Session()
        while not stop.is_set():
            try:
                r = s.post(d.url("/v1/react"), data=json.dumps(req), timeout=TIMEOUT)
                if r.status_code != 200 or r.json() not in want[req["model"]]:
                    failures.append((r.status_code, r.text[:200]))
                done[0] += 1
            except Exception as e:  # noqa: BLE001
                failures.append(repr(e))

    threads = [threading.Thread(target=client, args=(q,))
               for q in (req_off, req_on, req_sbu, req_on)]
    for t in threads:
        t.start()

    def reload_and_wait(n):
        d.signal(signal.SIGHUP)
        deadline = time.time() + 30
        while d.log().count("reactd: info: reload: ") < n:
            assert time.time() < deadline, d.log()[-3000:]
            time.sleep(0.02)

    try:
        time.sleep(0.3)
        reload_and_wait(1)  # nothing changed
        time.sleep(0.2)
        os.replace(new_on_path, os.path.join(mdir, "hh8-online.safetensors"))
        reload_and_wait(2)
        time.sleep(0.2)
        bad = os.path.join(mdir, "sbu15-synth.tmp")
        with open(bad, "wb") as f:
            f.write(b"\x08\x00\x00\x00\x00\x00\x00\x00{garbage" + os.urandom(100))
        os.replace(bad, os.path.join(mdir, "sbu15-synth.safetensors"))
        reload_and_wait(3)
        time.sleep(0.3)
    finally:
        stop.set()
        for t in threads:
            t.join()
    assert not failures, failures[:5]
    assert done[0] > 20
    # the new hh8-online serves now; the corrupt sbu15-synth kept its old version
    assert post(d, "/v1/react", req_on).json() == new_on
    assert post(d, "/v1/react", req_sbu).json() == want["sbu15-synth"][0]
    log = d.log()
    assert "model sbu15-synth: reload failed, keeping version" in log
    assert "model hh8-online: reloaded version" in log
    models = get(d, "/v1/models").json()["models"]
    assert [m["name"] for m in models] == ["hh8", "hh8-online", "sbu15-synth"]
    t = get(d, "/metrics").text
    assert 'reactd_reloads_total{result="ok"} 2' in t
    assert 'reactd_reloads_total{result="failed"} 1' in t


@pytest.mark.parametrize("blas", list(BLAS_ENVS))
def test_drain(start_daemon, tmp_path_factory, blas):
    """SIGTERM with slow requests in flight: each is answered 200, then exit 0."""
    d = start_daemon(["--models", slow_model(tmp_path_factory), "--threads", "6",
                      "--drain-timeout", "60"], env=BLAS_ENVS[blas])
    body = json.dumps({"actor": actor(400), "return": ["attention"]})
    results = []
    keep = requests.Session()
    assert keep.get(d.url("/v2/health/ready"), timeout=TIMEOUT).status_code == 200

    connected = threading.Barrier(5)

    def one():
        # connect first (a keep-alive GET), so that no client can still be
        # connecting when SIGTERM closes the listener
        s = requests.Session()
        try:
            s.get(d.url("/healthz"), timeout=TIMEOUT)
            connected.wait(timeout=TIMEOUT)
            r = s.post(d.url("/v1/react"), data=body, timeout=TIMEOUT)
            results.append((r.status_code, len(r.json().get("reaction", []))))
        except Exception as e:  # noqa: BLE001
            results.append(repr(e))

    threads = [threading.Thread(target=one) for _ in range(4)]
    for t in threads:
        t.start()
    connected.wait(timeout=TIMEOUT)
    # wait until they are in; some may wait on a connection a busy worker
    # thread accepted, which the drain must also let finish
    d.wait_inflight()
    d.signal(signal.SIGTERM)
    # readiness turns false on a connection that was already open
    deadline = time.time() + 30
    while True:
        r = keep.get(d.url("/v2/health/ready"), timeout=TIMEOUT)
        if r.status_code != 200:
            break
        assert time.time() < deadline, "readiness never turned false"
        time.sleep(0.005)
    assert r.status_code == 503 and r.json() == {"ready": False}
    assert r.headers.get("Connection", "").lower() == "close"
    # and, a moment later (the listener closes right after), no new
    # connections are taken
    deadline = time.time() + 30
    while True:
        try:
            requests.get(d.url("/healthz"), timeout=5)
        except requests.ConnectionError:
            break
        assert time.time() < deadline, "the listener stayed open"
        time.sleep(0.005)
    for t in threads:
        t.join()
    assert results == [(200, 400)] * 4, results
    assert d.wait(60) == 0
    d.check()
    assert "SIGTERM: shutting down" in d.log()


# ---- issue #12: coordinates, non-finite outputs, the port, the key file -------------------


def huge_weights_model(dst, name="hh8", args=("--skeleton", "hh8")):
    """A model whose output layer and reactor scale hold finite values of
    3e38: every output overflows."""
    path = make_model(os.path.join(str(dst), name + ".safetensors"), *args, seed=9)
    with open(path, "rb") as f:
        b = bytearray(f.read())
    n = int.from_bytes(b[:8], "little")
    header = json.loads(b[8:8 + n])
    for name_ in ("out.weight", "out.bias", "norm.b_std"):
        lo, hi = (8 + n + o for o in header[name_]["data_offsets"])
        b[lo:hi] = struct.pack("<f", 3e38) * ((hi - lo) // 4)
    with open(path, "wb") as f:
        f.write(b)
    return path


def test_coordinates_out_of_range(daemon):
    a = actor(4)
    a[2][1][0] = 3.4e38  # finite, and used to come back as null everywhere
    assert error_of(post(daemon, "/v1/react", {"actor": a}), 400) == \
        "actor[2][1][0]: 3.4e+38 is out of range, |x| <= 10000"
    a[2][1][0] = -10000.5
    assert error_of(post(daemon, "/v1/react", {"actor": a}), 400) == \
        "actor[2][1][0]: -10000.5 is out of range, |x| <= 10000"
    a[2][1][0] = 9999.0  # far, but in range: an answer of numbers only
    r = post(daemon, "/v1/react", {"actor": a, "return": ["classes", "attention"]})
    assert r.status_code == 200 and "null" not in r.text
    rs = pose()
    rs[0][2] = 1e30
    assert error_of(post(daemon, "/v1/react", {"model": "hh8-online", "actor": actor(3),
                                               "reactor_start": rs}), 400) == \
        "reactor_start[0][2]: 1e+30 is out of range, |x| <= 10000"
    data = flat(actor(2))
    data[5] = 3.4e38
    r = post(daemon, "/v2/models/hh8/infer", {"inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [2, 8, 3], "data": data}]})
    assert "is out of range, |x| <= 10000" in error_of(r, 400)


def test_max_coord_flag(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir], env={"REACTD_MAX_COORD": "5"})
    a = actor(3)
    a[0][0][1] = 5.5
    assert error_of(post(d, "/v1/react", {"actor": a}), 400) == \
        "actor[0][0][1]: 5.5 is out of range, |x| <= 5"


def test_non_finite_output_is_a_named_500(start_daemon, tmp_path):
    huge_weights_model(tmp_path)
    d = start_daemon(["--models", str(tmp_path)])
    for ret in ([], ["classes", "attention"]):
        m = error_of(post(d, "/v1/react", {"actor": actor(5), "return": ret}), 500)
        assert m.startswith("model hh8: produced a non-finite number (reaction, value "), m
    r = post(d, "/v2/models/hh8/infer", {"inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [2, 8, 3], "data": flat(actor(2))}]})
    assert error_of(r, 500).startswith("model hh8: produced a non-finite number")


def test_port_in_use(start_daemon, models_dir, tmp_path):
    """A second reactd on a port in use is refused (it used to share the
    port silently); --reuse-port, set on both, shares it on purpose."""
    a = start_daemon(["--models", models_dir])
    p = subprocess.run([reactd_bin(), "--models", models_dir, "--port", str(a.port)],
                       capture_output=True, text=True, timeout=60,
                       env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    assert p.returncode == 1, p.stderr
    assert f"port {a.port} is in use" in p.stderr, p.stderr
    r1 = start_daemon(["--models", models_dir, "--reuse-port"])
    r2 = start_daemon(["--models", models_dir], env={"REACTD_REUSE_PORT": "1"}, port=r1.port)
    assert r2.port == r1.port
    assert requests.get(r1.url("/healthz"), timeout=TIMEOUT).status_code == 200
    p = subprocess.run([reactd_bin(), "--models", models_dir, "--port", str(r1.port)],
                       capture_output=True, text=True, timeout=60,
                       env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    assert p.returncode == 1 and f"port {r1.port} is in use" in p.stderr, p.stderr


def test_api_key_file_limits_mode_and_scheme(start_daemon, models_dir, tmp_path):
    def refused(*args, env=None):
        p = subprocess.run([reactd_bin(), "--models", models_dir, "--port", "0", *args],
                           capture_output=True, text=True, timeout=60,
                           env={**os.environ, "OPENBLAS_NUM_THREADS": "1", **(env or {})})
        assert p.returncode == 2, p.stderr
        return p.stderr.strip()

    long_key = "k" * 600
    f = tmp_path / "long"
    f.write_text(long_key + "\n")
    f.chmod(0o600)
    # the same limit, the same words, for the flag and the file
    assert refused("--api-key", long_key) == \
        "reactd: --api-key: the key is longer than the limit of 511 characters"
    assert refused("--api-key-file", str(f)) == \
        f"reactd: --api-key-file {f}: the key is longer than the limit of 511 characters"
    assert refused(env={"REACTD_API_KEY_FILE": str(f)}) == \
        f"reactd: REACTD_API_KEY_FILE {f}: the key is longer than the limit of 511 characters"
    f.write_text("k" * 511 + "\n")  # the longest there is: taken whole
    d = start_daemon(["--models", models_dir, "--api-key-file", str(f)])
    assert get(d, "/v1/models", headers={"Authorization": "Bearer " + "k" * 511}).status_code == 200
    assert get(d, "/v1/models", headers={"Authorization": "Bearer " + "k" * 510}).status_code == 401
    assert "group or others may read" not in d.log()
    empty = tmp_path / "empty"
    empty.write_text("\n")
    assert refused("--api-key-file", str(empty)) == \
        f"reactd: --api-key-file {empty}: the key is empty"
    ctl = tmp_path / "ctl"
    ctl.write_text("ab\x01cd\n")
    assert "control character" in refused("--api-key-file", str(ctl))
    # readable by others: a warning in the log, and the key works
    k = tmp_path / "key"
    k.write_text("s3cret\n")
    k.chmod(0o644)
    d = start_daemon(["--models", models_dir, "--api-key-file", str(k)])
    assert f"reactd: warn: --api-key-file {k}: group or others may read the API key " \
        "(mode 0644); chmod 600 it" in d.log()
    # the scheme is case-insensitive (RFC 7235), with any run of spaces
    for h in ("Bearer s3cret", "bearer s3cret", "BEARER  s3cret", "Bearer\ts3cret"):
        assert get(d, "/v1/models", headers={"Authorization": h}).status_code == 200, h
    for h in ("Bearers3cret", "Basic s3cret", "Bearer s3cret2"):
        assert get(d, "/v1/models", headers={"Authorization": h}).status_code == 401, h
