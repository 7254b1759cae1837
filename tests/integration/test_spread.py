"""Connections spread across the HTTP workers (issue #15 step 6).

libmicrohttpd's own thread pool let whichever worker woke first accept a
burst of connections (up to ten a wake-up), and a keep-alive connection
stays on its worker: 16 connections opened at once landed 10/6 or worse,
and the loaded worker's requests queued.  reactd's acceptor (server/spread.c)
hands each connection to the worker with the fewest.  These tests run the
daemon as a user does (`--threads 2`, no OpenBLAS variables set) and read
the split from reactd_worker_connections on /metrics."""
import http.client
import json
import re
import threading

import requests

from reactd_testlib import BLAS_ENVS, actor

TIMEOUT = 60
N = 16


def worker_connections(text):
    return {int(w): int(float(v)) for w, v in
            re.findall(r'^reactd_worker_connections\{worker="(\d+)"\} (\S+)$', text, re.M)}


def body(k):
    return json.dumps({"model": "hh8", "actor": actor(40, 8, seed=k)})


def test_a_burst_of_keepalive_connections_is_balanced(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir, "--threads", "2"], env=BLAS_ENVS["user-env"])
    # all 16 connected before any request: the burst the old pool split badly
    conns = [http.client.HTTPConnection("127.0.0.1", d.port, timeout=TIMEOUT) for _ in range(N)]
    for c in conns:
        c.connect()
    answers, errors = [None] * N, []

    def one(k):
        try:
            conns[k].request("POST", "/v1/react", body(k), {"Content-Type": "application/json"})
            r = conns[k].getresponse()
            answers[k] = (r.status, r.read(), r.getheader("Connection"))
        except Exception as e:  # noqa: BLE001 -- every failure is reported
            errors.append((k, repr(e)))

    threads = [threading.Thread(target=one, args=(k,)) for k in range(N)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    # the 16 are still open (keep-alive); the probe's own connection is one more
    text = requests.get(d.url("/metrics"), headers={"Connection": "close"}, timeout=TIMEOUT).text
    split = worker_connections(text)
    assert sorted(split) == [0, 1], text
    assert sum(split.values()) == N + 1, split
    assert all(0 < n <= 10 for n in split.values()), f"unbalanced: {split}"
    # fewest-connections: 8/8, and the probe's makes one side 9
    assert sorted(split.values()) == [N // 2, N // 2 + 1], split
    for c in conns:
        c.close()
    # every answer is the one the same request gets alone
    for k in range(N):
        alone = requests.post(d.url("/v1/react"), data=body(k), timeout=TIMEOUT,
                              headers={"Content-Type": "application/json"})
        status, content, connection = answers[k]
        assert status == 200 and alone.status_code == 200, (k, status, content[:200])
        assert content == alone.content, k
        assert connection != "close", "the connection was to stay open"
        assert len(json.loads(content)["reaction"]) == 40


def test_one_worker(start_daemon, models_dir):
    """--threads 1: one worker holds every connection."""
    d = start_daemon(["--models", models_dir, "--threads", "1"], env=BLAS_ENVS["user-env"])
    s = requests.Session()
    for k in range(3):
        r = s.post(d.url("/v1/react"), data=body(k), timeout=TIMEOUT)
        assert r.status_code == 200, r.text
    split = worker_connections(s.get(d.url("/metrics"), timeout=TIMEOUT).text)
    assert split == {0: 1}, split
