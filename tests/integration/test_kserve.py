"""KServe v2 / Open Inference Protocol conformance (issue #16), written from
the protocol's text (the "Predict Protocol - Version 2" of KServe, adopted as
the Open Inference Protocol), against the real build/reactd:

- Health: GET v2/health/live and v2/health/ready, GET v2/models/{m}[/versions/{v}]/ready.
- Server metadata: GET v2 -> {"name", "version", "extensions": [...]}.
- Model metadata: GET v2/models/{m}[/versions/{v}] -> {"name", "versions": [str],
  "platform": str, "inputs": [$metadata_tensor], "outputs": [$metadata_tensor]},
  a metadata tensor being {"name", "datatype", "shape"} with -1 for a
  variable-size dimension.
- Inference: POST v2/models/{m}[/versions/{v}]/infer, response {"model_name",
  "model_version", "id" (the request's), "outputs": [{"name", "datatype",
  "shape", "data"}]}.
- Errors: any failure is a non-2xx status with the body {"error": "<message>"}.

The batch dimension is the protocol's usual leading dimension: an actor of
shape [N, T, J, 3] answers N reactions."""
import requests

import pytest

from reactd_testlib import actor, pose

TIMEOUT = 60


def flat(x):
    return [v for item in x for v in flat(item)] if isinstance(x, list) else [x]


def oip_error(r, status):
    """The protocol's error body: exactly {"error": "<message>"}."""
    assert r.status_code == status, r.text
    assert r.headers["Content-Type"].startswith("application/json")
    body = r.json()
    assert set(body) == {"error"} and isinstance(body["error"], str) and body["error"], body
    return body["error"]


def get(d, path):
    return requests.get(d.url(path), timeout=TIMEOUT)


def infer(d, path, body):
    return requests.post(d.url(path), json=body, timeout=TIMEOUT)


def version_of(d, model):
    return get(d, f"/v2/models/{model}").json()["versions"][0]


def test_server_metadata_and_health(daemon):
    m = get(daemon, "/v2").json()
    assert isinstance(m["name"], str) and isinstance(m["version"], str)
    assert isinstance(m["extensions"], list)
    assert get(daemon, "/v2/health/live").status_code == 200
    assert get(daemon, "/v2/health/ready").status_code == 200


@pytest.mark.parametrize("model", ["hh8", "hh8-online"])
def test_model_metadata(daemon, model):
    m = get(daemon, f"/v2/models/{model}").json()
    assert set(m) == {"name", "versions", "platform", "inputs", "outputs"}
    assert m["name"] == model and isinstance(m["platform"], str)
    assert m["versions"] and all(isinstance(v, str) for v in m["versions"])
    for t in m["inputs"] + m["outputs"]:
        assert set(t) == {"name", "datatype", "shape"}, t
        assert t["datatype"] == "FP32" and all(isinstance(k, int) and k >= -1 for k in t["shape"])
    v = m["versions"][0]
    assert get(daemon, f"/v2/models/{model}/versions/{v}").json() == m


def test_versions_routes(daemon):
    v = version_of(daemon, "hh8")
    r = get(daemon, f"/v2/models/hh8/versions/{v}/ready")
    assert r.status_code == 200 and r.json() == {"name": "hh8", "ready": True}
    a = actor(5)
    body = {"id": "v-1", "inputs": [{"name": "actor", "datatype": "FP32", "shape": [5, 8, 3],
                                     "data": flat(a)}]}
    plain = infer(daemon, "/v2/models/hh8/infer", body).json()
    by_version = infer(daemon, f"/v2/models/hh8/versions/{v}/infer", body).json()
    assert by_version == plain and by_version["model_version"] == v
    assert by_version["id"] == "v-1"
    for path in (f"/v2/models/hh8/versions/99", f"/v2/models/hh8/versions/99/ready"):
        assert oip_error(get(daemon, path), 404) == \
            f'model hh8: no version "99" (the loaded version is {v})'
    assert oip_error(infer(daemon, "/v2/models/hh8/versions/99/infer", body), 404).startswith(
        'model hh8: no version "99"')
    assert oip_error(get(daemon, "/v2/models/nope/versions/1"), 404) == \
        'model: unknown model "nope"'


def test_errors_are_one_string(daemon):
    oip_error(infer(daemon, "/v2/models/hh8/infer", {"inputs": []}), 400)
    oip_error(infer(daemon, "/v2/models/hh8/infer", {"inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [2000, 8, 3], "data": []}]}), 413)
    assert oip_error(get(daemon, "/v2/models/nope"), 404) == 'model: unknown model "nope"'
    assert oip_error(get(daemon, "/v2/models/hh8/nope"), 404) == \
        'path: no endpoint "/v2/models/hh8/nope"'
    oip_error(requests.delete(daemon.url("/v2/models/hh8/infer"), timeout=TIMEOUT), 405)
    oip_error(requests.post(daemon.url("/v2/models/hh8/infer"), data="{", timeout=TIMEOUT), 400)
    # the native API keeps its own shape
    e = requests.post(daemon.url("/v1/react"), data="{", timeout=TIMEOUT).json()["error"]
    assert set(e) == {"code", "type", "message"}


def test_errors_with_an_api_key(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir, "--api-key", "k"])
    assert oip_error(get(d, "/v2/models/hh8"), 401)
    assert get(d, "/v2/health/ready").status_code == 200


@pytest.mark.parametrize("nested", [False, True])
def test_batch_dimension(daemon, nested):
    T, N = 7, 3
    actors = [actor(T, seed=20 + i) for i in range(N)]
    data = actors if nested else flat(actors)
    b = infer(daemon, "/v2/models/hh8/infer", {"inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [N, T, 8, 3], "data": data}]})
    assert b.status_code == 200, b.text
    outs = {o["name"]: o for o in b.json()["outputs"]}
    assert outs["reaction"]["shape"] == [N, T, 8, 3]
    assert outs["class_probabilities"]["shape"][0] == N
    assert outs["realism"]["shape"] == [N, 1]
    assert outs["attention"]["shape"] == [N, T, T]
    one = [{o["name"]: o for o in infer(daemon, "/v2/models/hh8/infer", {"inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [T, 8, 3], "data": flat(a)}]}).json()[
        "outputs"]} for a in actors]
    for name in ("reaction", "class_probabilities", "realism", "attention"):
        assert outs[name]["data"] == [x for o in one for x in o[name]["data"]], name
    # N = 1 keeps its batch dimension
    b1 = infer(daemon, "/v2/models/hh8/infer", {"inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [1, T, 8, 3], "data": flat(actors[0])}],
        "outputs": [{"name": "reaction"}]}).json()
    assert b1["outputs"][0]["shape"] == [1, T, 8, 3]
    assert b1["outputs"][0]["data"] == one[0]["reaction"]["data"]


def test_batch_seeded_starts(daemon):
    T, N = 4, 2
    actors = [actor(T, seed=30 + i) for i in range(N)]
    starts = [pose(8, seed=40 + i) for i in range(N)]

    def reaction(inputs):
        r = infer(daemon, "/v2/models/hh8-online/infer",
                  {"inputs": inputs, "outputs": [{"name": "reaction"}]})
        assert r.status_code == 200, r.text
        return r.json()["outputs"][0]["data"]
    each = reaction([{"name": "actor", "datatype": "FP32", "shape": [N, T, 8, 3],
                      "data": flat(actors)},
                     {"name": "reactor_start", "datatype": "FP32", "shape": [N, 8, 3],
                      "data": flat(starts)}])
    alone = [reaction([{"name": "actor", "datatype": "FP32", "shape": [T, 8, 3],
                        "data": flat(a)},
                       {"name": "reactor_start", "datatype": "FP32", "shape": [8, 3],
                        "data": flat(s)}]) for a, s in zip(actors, starts)]
    assert each == alone[0] + alone[1]
    shared = reaction([{"name": "actor", "datatype": "FP32", "shape": [N, T, 8, 3],
                        "data": flat(actors)},
                       {"name": "reactor_start", "datatype": "FP32", "shape": [8, 3],
                        "data": flat(starts[0])}])
    assert shared[:len(alone[0])] == alone[0]


def test_batch_attention_bounded(daemon):
    a = flat([actor(300, seed=i) for i in range(16)])
    body = {"inputs": [{"name": "actor", "datatype": "FP32", "shape": [16, 300, 8, 3],
                        "data": a}]}
    assert oip_error(infer(daemon, "/v2/models/hh8/infer", body), 413).startswith(
        "inputs: a batch of 16 actors of 300 frames makes 16 x 300 x 300 attention weights, "
        "more than the 1024 x 1024 of one request")
    body["outputs"] = [{"name": "reaction"}]
    r = infer(daemon, "/v2/models/hh8/infer", body)
    assert r.status_code == 200 and r.json()["outputs"][0]["shape"] == [16, 300, 8, 3]


def test_batch_limits(daemon):
    assert oip_error(infer(daemon, "/v2/models/hh8/infer", {"inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [17, 1, 8, 3], "data": []}]}), 413) == \
        "inputs[0].shape: a batch of 17 actors, more than the limit of 16"
    assert oip_error(infer(daemon, "/v2/models/hh8/infer", {"inputs": [
        {"name": "actor", "datatype": "FP32", "shape": [0, 1, 8, 3], "data": []}]}), 400) == \
        "inputs[0].shape: an empty batch, expected at least 1 actor"


@pytest.mark.parametrize("body, message", [
    ({"inputs": [{"name": "actor", "datatype": "FP32", "shape": [1, 8, 3],
                  "parameters": {"binary_data_size": 96}}]},
     'inputs[0].parameters.binary_data_size: the binary tensor extension is not supported; '
     'send the tensors as JSON "data"'),
    ({"inputs": [{"name": "actor", "datatype": "FP32", "shape": [1, 8, 3], "data": [0.5] * 24}],
      "outputs": [{"name": "reaction", "parameters": {"binary_data": True}}]},
     'outputs[0].parameters.binary_data: the binary tensor extension is not supported; '
     'send the tensors as JSON "data"'),
    ({"inputs": [{"name": "actor", "datatype": "FP32", "shape": [1, 8, 3], "data": [0.5] * 24}],
      "parameters": {"binary_data_output": True}},
     'parameters.binary_data_output: the binary tensor extension is not supported; '
     'send the tensors as JSON "data"'),
])
def test_binary_extension_refused_by_name(daemon, body, message):
    assert oip_error(infer(daemon, "/v2/models/hh8/infer", body), 400) == message


def test_binary_header_refused(daemon):
    body = b'{"inputs":[{"name":"actor","datatype":"FP32","shape":[1,8,3],' \
           b'"parameters":{"binary_data_size":96}}]}'
    r = requests.post(daemon.url("/v2/models/hh8/infer"), data=body + b"\0" * 96,
                      headers={"Inference-Header-Content-Length": str(len(body)),
                               "Content-Type": "application/octet-stream"}, timeout=TIMEOUT)
    assert oip_error(r, 400).startswith("Inference-Header-Content-Length: the binary tensor "
                                        "extension is not supported")


def test_binary_false_is_plain_json(daemon):
    b = infer(daemon, "/v2/models/hh8/infer", {
        "inputs": [{"name": "actor", "datatype": "FP32", "shape": [1, 8, 3],
                    "data": flat(actor(1)), "parameters": {"binary_data_size": False}}],
        "outputs": [{"name": "reaction", "parameters": {"binary_data": False}}]})
    assert b.status_code == 200, b.text
