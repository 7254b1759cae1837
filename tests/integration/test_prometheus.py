"""GET /metrics as Prometheus reads it (issue #16): `promtool check metrics`
(Debian's prometheus package) passes on a live daemon's exposition with no
lint finding; reactd_build_info; the "model" label of the request, latency
and inference metrics (only names of loaded models, never a client's); the
standard process metrics with plausible values."""
import os
import re
import shutil
import subprocess
import time

import pytest
import requests

from reactd_testlib import actor

TIMEOUT = 60


def metrics(d):
    r = requests.get(d.url("/metrics"), timeout=TIMEOUT)
    assert r.status_code == 200 and r.headers["Content-Type"].startswith("text/plain")
    return r.text


def value(text, name):
    m = re.search(r"^%s (\S+)$" % re.escape(name), text, re.M)
    assert m, f"no {name}"
    return float(m.group(1))


@pytest.fixture(scope="module")
def busy(daemon):
    """The shared daemon after requests of every kind: models named, unknown
    ones, bad bodies, KServe, a model page."""
    for m in ("hh8", "sbu15-synth"):
        j = 8 if m == "hh8" else 15
        assert requests.post(daemon.url("/v1/react"), json={"model": m, "actor": actor(4, j)},
                             timeout=TIMEOUT).status_code == 200
    requests.post(daemon.url("/v1/react"), json={"model": 'evil"name', "actor": actor(2)},
                  timeout=TIMEOUT)
    requests.post(daemon.url("/v1/react"), data="{", timeout=TIMEOUT)
    requests.get(daemon.url("/v2/models/hh8-online"), timeout=TIMEOUT)
    requests.get(daemon.url("/v1/models/hh8"), timeout=TIMEOUT)
    return daemon


def test_promtool_check_metrics(busy):
    promtool = shutil.which("promtool")
    if not promtool:
        pytest.fail("promtool is not installed: apt-get install prometheus (.ci/run installs it)")
    text = metrics(busy)
    p = subprocess.run([promtool, "check", "metrics"], input=text, capture_output=True,
                       text=True, timeout=TIMEOUT)
    assert p.returncode == 0 and not p.stdout.strip() and not p.stderr.strip(), \
        f"promtool: {p.returncode}\n{p.stdout}{p.stderr}"


def test_build_info(busy):
    text = metrics(busy)
    m = re.search(r'^reactd_build_info\{version="([^"]+)",kernels="([a-z0-9+]+)",'
                  r'real="(f32|f64)"\} 1$', text, re.M)
    assert m, text[:500]
    v = subprocess.run([busy.args[0], "--version"], capture_output=True, text=True,
                       timeout=TIMEOUT)
    assert m.group(1) in v.stdout + v.stderr


def test_model_label(busy):
    text = metrics(busy)
    for m in ("hh8", "sbu15-synth"):
        assert re.search(r'^reactd_requests_total\{endpoint="/v1/react",model="%s",'
                         r'status="200"\} [1-9]' % re.escape(m), text, re.M), m
        assert re.search(r'^reactd_request_duration_seconds_count\{endpoint="/v1/react",'
                         r'model="%s"\} [1-9]' % re.escape(m), text, re.M), m
        assert re.search(r'^reactd_inference_duration_seconds_count\{model="%s"\} [1-9]'
                         % re.escape(m), text, re.M), m
    assert re.search(r'^reactd_requests_total\{endpoint="/v2/models/\{m\}",model="hh8-online",'
                     r'status="200"\} [1-9]', text, re.M)
    assert re.search(r'^reactd_requests_total\{endpoint="/v1/models/\{name\}",model="hh8",'
                     r'status="200"\} [1-9]', text, re.M)
    # an unknown model (a 404) and a body that never named one count under model=""
    assert re.search(r'^reactd_requests_total\{endpoint="/v1/react",model="",status="404"\} [1-9]',
                     text, re.M)
    assert re.search(r'^reactd_requests_total\{endpoint="/v1/react",model="",status="400"\} [1-9]',
                     text, re.M)
    assert "evil" not in text
    labels = set(re.findall(r'model="([^"]*)"', text))
    assert labels <= {"", "hh8", "hh8-online", "sbu15-synth"}, labels


def test_every_route_has_its_own_endpoint_label(daemon):
    """The viewer's routes and the examples count under their patterns, not
    under "other" with unknown paths; an example named by ?model= carries its
    model; a path no route has is "other"."""
    for path in ("/v1/examples", "/v1/examples/hh8/waving?frames=3&model=hh8", "/openapi.yaml",
                 "/web/viewer.js", "/no/such/path"):
        requests.get(daemon.url(path), timeout=TIMEOUT)
    text = metrics(daemon)
    for ep, model, status in (("/v1/examples", "", 200),
                              ("/v1/examples/{skeleton}/{class}", "hh8", 200),
                              ("/openapi.yaml", "", 200), ("/web/{file}", "", 200),
                              ("other", "", 404)):
        assert re.search(r'^reactd_requests_total\{endpoint="%s",model="%s",status="%d"\} [1-9]'
                         % (re.escape(ep), model, status), text, re.M), (ep, model, status)
    assert not re.search(r'^reactd_requests_total\{endpoint="other",model="",status="200"\}', text,
                         re.M), "a known route counted as other"


def test_process_metrics(busy):
    t0 = time.time()
    text = metrics(busy)
    rss = value(text, "process_resident_memory_bytes")
    with open(f"/proc/{busy.proc.pid}/status") as f:
        vmrss = int(re.search(r"^VmRSS:\s+(\d+) kB", f.read(), re.M).group(1)) * 1024
    assert 0.5 * vmrss < rss < 2 * vmrss + (16 << 20), (rss, vmrss)
    assert value(text, "process_virtual_memory_bytes") >= rss
    assert 0 < value(text, "process_cpu_seconds_total") < 3600
    fds = value(text, "process_open_fds")
    assert 3 <= fds <= value(text, "process_max_fds")
    start = value(text, "process_start_time_seconds")
    assert t0 - 3600 < start <= t0 + 1
    # what the kernel says of the process's start, within a second or two
    with open(f"/proc/{busy.proc.pid}/stat") as f:
        ticks = int(f.read().rsplit(")", 1)[1].split()[19]) / os.sysconf("SC_CLK_TCK")
    with open("/proc/stat") as f:
        btime = int(re.search(r"^btime (\d+)$", f.read(), re.M).group(1))
    assert abs(btime + ticks - start) < 3, (btime + ticks, start)
