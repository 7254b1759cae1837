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
