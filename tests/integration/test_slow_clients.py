"""Slow clients and memory (issue #12, defects 3-5): upgrade requests with a
body, connections that never finish their headers or their body, and
bodies that would cost memory out of proportion.  The attacks are small,
bounded versions of tests/bench/slow_clients.py; nothing here asserts how
long anything takes, only that the probes are answered while it lasts and
what the attacking connections get.  RSS figures are checked on the normal
build only (the sanitizers' own memory would swamp them)."""
import json
import os
import socket
import sys
import time

import pytest
import requests

from reactd_testlib import REPO, actor, reactd_bin

sys.path.insert(0, os.path.join(REPO, "tests", "bench"))
import slow_clients  # noqa: E402  (tests/bench/slow_clients.py)

TIMEOUT = 30
PLAIN_BUILD = not any(x in reactd_bin() for x in ("asan", "valgrind"))


def vm(pid, field):
    """VmRSS / VmHWM of pid in MB."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024
    raise AssertionError(f"no {field}")


def raw(port, data, timeout=TIMEOUT):
    """Send data, read until the server closes or one whole response is in."""
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    try:
        s.sendall(data)
        out = b""
        while True:
            d = s.recv(65536)
            if not d:
                break
            out += d
            h, sep, body = out.partition(b"\r\n\r\n")
            if sep and h.startswith(b"HTTP/1.1 101"):
                break
            if sep:
                n = [int(x.split(b":")[1]) for x in h.split(b"\r\n")
                     if x.lower().startswith(b"content-length:")]
                if n and len(body) >= n[0]:
                    break
    finally:
        s.close()
    h, _, body = out.partition(b"\r\n\r\n")
    return int(h.split(b" ")[1]), h.decode("latin-1"), body


def error_json(hdr, body, status):
    assert "application/json" in hdr.lower(), hdr
    e = json.loads(body)["error"]
    assert e["code"] == status and set(e) == {"code", "type", "message"}, e
    return e


def test_upgrade_with_a_body_is_refused(start_daemon, models_dir):
    """Defect 3: upgrade requests that trickle a body held every session slot
    (the slot was reserved at the headers, the 101 waited for the body)."""
    d = start_daemon(["--models", models_dir, "--max-sessions", "2"])
    a = slow_clients.Attacker(d.port, "upgrade", 6, 0.5, 100)
    a.start()
    try:
        time.sleep(1)
        st, hdr, body = raw(d.port, b"GET /v1/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                            b"Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                            b"Sec-WebSocket-Key: " + slow_clients.KEY.encode() + b"\r\n\r\n")
        assert st == 101, (st, body)
    finally:
        a.finish()
    assert a.answers == {400: 6}, a.answers
    st, hdr, body = raw(d.port, b"GET /v1/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                        b"Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                        b"Sec-WebSocket-Key: " + slow_clients.KEY.encode() + b"\r\n"
                        b"Content-Length: 3\r\n\r\nabc")
    assert error_json(hdr, body, 400)["message"] == \
        "stream: an upgrade request has no body (Content-Length or Transfer-Encoding given)"


@pytest.mark.parametrize("attack", ["headers", "idle"])
def test_probes_answer_under_slowloris(start_daemon, models_dir, attack):
    """Defect 4: twice --max-connections connections that send their headers
    one byte a second (or nothing): /healthz and /v2/health/* still answer,
    and the slow ones are closed at --header-timeout with a 408."""
    d = start_daemon(["--models", models_dir, "--max-connections", "24", "--header-timeout", "2",
                      "--threads", "2"])
    r = slow_clients.run(d.port, attack, connections=48, seconds=5, probe_every=0.2,
                         probe_timeout=5, byte_every=1.0, settle=1.0)
    print(json.dumps(r), file=sys.stderr)
    assert r["probes"] >= 5 and r["probes_ok"] == r["probes"], r
    assert r["after_ok"] == 3, r
    # each attacker was cut off: by the header deadline (408) or to make room
    assert set(r["answers"]) <= {"408", "503", "closed", "open"}, r
    assert sum(r["answers"].get(k, 0) for k in ("408", "503", "closed")) >= 24, r
    for path in ("/v2/health/live", "/v2/health/ready", "/v1/models"):
        assert requests.get(d.url(path), timeout=TIMEOUT).status_code == 200


def test_header_and_body_deadlines(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir, "--header-timeout", "1", "--body-timeout", "2",
                      "--timeout", "60"])
    s = socket.create_connection(("127.0.0.1", d.port), timeout=TIMEOUT)
    s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
    got = b""
    while True:  # one header line now and then: the deadline is for all of them
        try:
            s.sendall(b"X-A: b\r\n")
        except OSError:
            break
        s.settimeout(0.3)
        try:
            d_ = s.recv(4096)
            if not d_:
                break
            got += d_
        except socket.timeout:
            pass
    s.close()
    hdr, _, body = got.partition(b"\r\n\r\n")
    assert hdr.startswith(b"HTTP/1.1 408"), got
    assert json.loads(body)["error"] == {
        "code": 408, "type": "timeout",
        "message": "request: the headers took longer than --header-timeout (1 s)"}
    st, hdr, body = raw(d.port, b"POST /v1/react HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\n"
                        b"\r\n{")
    assert st == 408 and error_json(hdr, body, 408)["message"] == \
        "request: the body took longer than --body-timeout (2 s)"
    assert requests.get(d.url("/healthz"), timeout=TIMEOUT).status_code == 200
    assert 'reactd_connections_closed_total{reason="header_timeout"} 1' in \
        requests.get(d.url("/metrics"), timeout=TIMEOUT).text


def test_bodies_in_flight_are_bounded(start_daemon, models_dir):
    """Defect 5: 40 connections each holding an 8 MiB - 1 body (the default
    --max-body) used to cost 40 x 8 MiB; the in-flight budget
    (--max-inflight-bytes, 8 x --max-body by default) bounds them, the
    rest are told 503 when their body ends (or time out)."""
    d = start_daemon(["--models", models_dir, "--body-timeout", "30"])
    pid = d.proc.pid
    r = slow_clients.run(d.port, "hold-body", connections=40, seconds=2, probe_every=0.2,
                         probe_timeout=5, body_bytes=(8 << 20) - 1, pid=pid, settle=0.5)
    print(json.dumps(r), file=sys.stderr)
    assert r["probes_ok"] == r["probes"] and r["after_ok"] == 3, r
    if PLAIN_BUILD:
        rise = r["rss_mb"]["max"] - r["rss_mb"]["start"]
        assert rise < 64 + 48, f"RSS rose {rise:.0f} MB: {r}"
    # a finished body over the budget is answered 503, in the error JSON
    blocker = slow_clients.Attacker(d.port, "hold-body", 8, 1.0, (8 << 20) - 1)
    blocker.start()
    try:
        deadline = time.time() + TIMEOUT
        while "reactd_inflight_bytes" not in (t := requests.get(d.url("/metrics"),
                                                                timeout=TIMEOUT).text) or \
                float(t.split("\nreactd_inflight_bytes ")[1].split()[0]) < 8 * ((8 << 20) - 1):
            assert time.time() < deadline, t[-2000:]
            time.sleep(0.05)
        body = json.dumps({"actor": actor(3)}).encode() + b" " * (1 << 20)
        st, hdr, b = raw(d.port, b"POST /v1/react HTTP/1.1\r\nHost: x\r\n"
                         b"Content-Length: %d\r\n\r\n" % len(body) + body)
        e = error_json(hdr, b, 503)
        assert e["type"] == "overloaded" and e["message"].startswith("server: "), e
        assert "--max-inflight-bytes" in e["message"], e
    finally:
        blocker.finish()
    assert requests.post(d.url("/v1/react"), json={"actor": actor(3)},
                         timeout=TIMEOUT).status_code == 200


def test_a_body_of_many_numbers_is_refused_before_parsing(start_daemon, models_dir):
    """Defect 5: one 8 MiB body of 4 M numbers built a 370 MB JSON tree
    before its 413; the values are counted first."""
    d = start_daemon(["--models", models_dir])
    pid = d.proc.pid
    hwm0 = vm(pid, "VmHWM")
    body = b'{"actor": [' + b"0," * ((8 << 20) // 2 - 16) + b"0]}"
    assert len(body) < 8 << 20
    st, hdr, b = raw(d.port, b"POST /v1/react HTTP/1.1\r\nHost: x\r\nContent-Length: %d\r\n\r\n"
                     % len(body) + body)
    e = error_json(hdr, b, 413)
    assert e["type"] == "too_large" and e["message"].startswith("body: more than "), e
    if PLAIN_BUILD:
        rise = vm(pid, "VmHWM") - hwm0
        assert rise < 60, f"peak RSS rose {rise:.0f} MB"
    # the same for KServe
    body = b'{"inputs": [{"name": "actor", "datatype": "FP32", "shape": [1, 8, 3], "data": [' + \
        b"0," * ((8 << 20) // 2 - 64) + b"0]}]}"
    st, hdr, b = raw(d.port, b"POST /v2/models/hh8/infer HTTP/1.1\r\nHost: x\r\n"
                     b"Content-Length: %d\r\n\r\n" % len(body) + body)
    assert st == 413, hdr
    assert json.loads(b)["error"].startswith("body: more than "), b[:300]  # the protocol's shape
