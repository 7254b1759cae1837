"""GET /openapi.yaml (issue #16): the daemon serves proto/openapi.yaml as it
was built with it, byte for byte, without an API key; and the document
names every route of the daemon's table (server/http.c), so that a route
cannot be added without its schema.  The validators (redocly lint,
swagger-cli validate) run in tests/openapi/run.sh."""
import os
import re

import requests
import yaml

from reactd_testlib import REPO

DOC = os.path.join(REPO, "proto", "openapi.yaml")


def test_served_document_is_the_file(daemon):
    r = requests.get(daemon.url("/openapi.yaml"), timeout=30)
    assert r.status_code == 200
    assert r.headers["Content-Type"] == "application/yaml"
    with open(DOC, "rb") as f:
        assert r.content == f.read()
    assert yaml.safe_load(r.content)["openapi"].startswith("3.")
    assert requests.post(daemon.url("/openapi.yaml"), timeout=30).status_code == 405


def test_public_with_an_api_key(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir, "--api-key", "k3y"])
    assert requests.get(d.url("/v1/models"), timeout=30).status_code == 401
    r = requests.get(d.url("/openapi.yaml"), timeout=30)
    assert r.status_code == 200 and r.content.startswith(b"openapi: 3.")


def test_every_route_is_described():
    with open(os.path.join(REPO, "server", "http.c")) as f:
        src = f.read()
    table = src[src.index("static const route routes[]"):]
    table = table[:table.index("};")]
    routes = re.findall(r'\{"([^"]+)", EP_\w+, (M_GET|M_POST)', table)
    assert len(routes) >= 17, routes
    with open(DOC) as f:
        paths = yaml.safe_load(f)["paths"]

    def as_template(p):  # "/v2/models/*/ready" matches "/v2/models/{name}/ready"
        return re.compile("^" + re.sub(r"\\\{[^/]+\\\}", "[^/]+", re.escape(p)) + "$")

    for pattern, method in routes:
        concrete = pattern.replace("*", "x")
        hits = [p for p in paths if as_template(p).match(concrete)]
        assert hits, f"{pattern} is not in proto/openapi.yaml"
        want = "get" if method == "M_GET" else "post"
        assert any(want in paths[p] for p in hits), f"{want.upper()} {pattern} is not described"
