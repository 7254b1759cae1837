"""The heavy routes run on the work pool, not on the HTTP threads
(server/work.h).  Before it, each libmicrohttpd worker ran its own
inferences, so two long requests on the two default workers held every
other connection: GET /healthz took as long as they did (8 s in a user's
try), past a Kubernetes probe's 2-3 s timeout (deploy/k8s).  These tests
run the daemon as a user does (the shipped models, the default --threads,
no OpenBLAS variables) and check the order of the answers, not their
times: the probes and the light routes come back while the heavy requests
are still running."""
import json
import os
import signal
import threading
import time

import requests

from reactd_testlib import BLAS_ENVS, REPO, actor

WEIGHTS = os.path.join(REPO, "model", "weights")
TIMEOUT = 120


def heavy_body(k):
    # the longest sequence and the most samples the defaults allow: seconds of work
    return json.dumps({"model": "hh8-sampled", "actor": actor(1024, 8, seed=k), "samples": 16,
                       "seed": k + 1})


def test_probes_answer_while_every_worker_has_a_long_request(start_daemon):
    d = start_daemon(["--models", WEIGHTS], env=BLAS_ENVS["user-env"])
    done, errors = {}, []

    def one(name, method, path, body=None):
        try:
            r = requests.request(method, d.url(path), data=body, timeout=TIMEOUT,
                                 headers={"Content-Type": "application/json"})
            done[name] = (time.monotonic(), r.status_code)
        except Exception as e:  # noqa: BLE001 -- every failure is reported
            errors.append((name, repr(e)))

    heavy = [threading.Thread(target=one, args=(f"heavy{k}", "POST", "/v1/react", heavy_body(k)))
             for k in range(4)]
    for t in heavy:
        t.start()
    # until the daemon has all four (its in-flight gauge counts this probe
    # too), at most 30 s, and a moment for their 0.5 MB bodies to come in
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not errors:
        m = requests.get(d.url("/metrics"), timeout=TIMEOUT).text
        if any(l.startswith("reactd_inflight_requests ") and float(l.split()[1]) >= 5
               for l in m.splitlines()):
            break
        time.sleep(0.02)
    time.sleep(0.3)
    light = [("healthz", "GET", "/healthz"), ("live", "GET", "/v2/health/live"),
             ("ready", "GET", "/v2/health/ready"), ("models", "GET", "/v1/models"),
             ("metrics", "GET", "/metrics")]
    for name, method, path in light:
        one(name, method, path)
    for t in heavy:
        t.join()
    assert not errors, errors
    first_heavy = min(done[f"heavy{k}"][0] for k in range(4))
    for name, _, path in light:
        assert done[name][1] == 200, (path, done[name])
        assert done[name][0] < first_heavy, f"{path} waited for a long inference to finish"
    assert all(done[f"heavy{k}"][1] == 200 for k in range(4)), done


def post_all(d, bodies):
    """POST each body at once from its own thread: [(status, message) or repr(error)]."""
    out = [None] * len(bodies)

    def one(k):
        try:
            r = requests.post(d.url("/v1/react"), data=bodies[k], timeout=TIMEOUT,
                              headers={"Content-Type": "application/json"})
            out[k] = (r.status_code, r.json().get("error", {}).get("message", ""))
        except Exception as e:  # noqa: BLE001 -- every failure is reported
            out[k] = repr(e)

    threads = [threading.Thread(target=one, args=(k,)) for k in range(len(bodies))]
    for t in threads:
        t.start()
    return out, threads


def test_max_inflight_bounds_what_waits(start_daemon):
    """--max-inflight counts the requests running or waiting for a work
    thread: with one work thread and a limit of 2, of four long requests sent
    together one runs, one waits and two are refused at once."""
    d = start_daemon(["--models", WEIGHTS, "--threads", "1", "--max-inflight", "2"],
                     env=BLAS_ENVS["user-env"])
    out, threads = post_all(d, [heavy_body(k) for k in range(4)])
    for t in threads:
        t.join()
    assert sorted(o[0] for o in out) == [200, 200, 503, 503], out
    assert all("running or waiting, the limit (--max-inflight)" in o[1] for o in out if o[0] == 503)


def test_sigterm_answers_every_request_the_pool_held(start_daemon):
    """SIGTERM with a drain timeout shorter than the work: the running
    inferences finish, the waiting ones are told the server is shutting down,
    and every client gets a whole answer (libmicrohttpd closes what is still
    open when it stops, so the daemon waits for the answers to go out first)."""
    d = start_daemon(["--models", WEIGHTS, "--drain-timeout", "1"], env=BLAS_ENVS["user-env"])
    out, threads = post_all(d, [heavy_body(k) for k in range(6)])
    d.wait_inflight()
    time.sleep(0.3)
    d.signal(signal.SIGTERM)
    for t in threads:
        t.join()
    assert all(isinstance(o, tuple) for o in out), out  # an answer each, no dropped connection
    assert {o[0] for o in out} <= {200, 503} and 200 in {o[0] for o in out}, out
    assert d.wait(120) == 0
