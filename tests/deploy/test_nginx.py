"""Three reactd replicas behind nginx with deploy/nginx/reactd.conf: load is
spread over all of them, answers equal one replica's, a replica killed
with SIGKILL or restarted with SIGTERM under load costs no offline request,
and a stream on a killed replica ends and reconnects to a live one.

Small and bounded: the models are the integration tests' tiny ones, a few
client threads, a few hundred requests, every wait has a deadline."""
import asyncio
import base64
import json
import math
import os
import re
import signal
import socket
import threading
import time

import pytest
import requests

THREADS = 3
N_LOAD = 300
T_FRAMES = 24


def pose(t, k):
    """An hh8 pose (README's) moved a little with frame t and variant k."""
    base = [[0.0, 1.2, 0.0], [0.0, 1.65, 0.0], [0.18, 1.45, 0.0], [-0.18, 1.45, 0.0],
            [0.25, 1.2, 0.1], [-0.25, 1.2, 0.1], [0.3, 1.0, 0.3], [-0.3, 1.0, 0.3]]
    a = 0.05 * math.sin(0.3 * t + k)
    return [[x + (a if j >= 4 else 0.0), y + 0.5 * a * (j % 2), z + 0.01 * k]
            for j, (x, y, z) in enumerate(base)]


def bodies(n=6):
    return [json.dumps({"model": "hh8", "actor": [pose(t, k) for t in range(T_FRAMES)],
                        "return": ["classes"]}) for k in range(n)]


BODIES = bodies()


def react_count(url):
    """reactd_requests_total{endpoint="/v1/react",status="200"} of one replica, summed
    over its model label."""
    text = requests.get(url, timeout=10).text
    return sum(int(n) for n in re.findall(
        r'^reactd_requests_total\{endpoint="/v1/react",model="[^"]*",status="200"\} (\d+)', text,
        re.M))


def counts(cluster):
    return [react_count(cluster.url(i, "/metrics")) for i in range(len(cluster.ports))]


def settled_counts(cluster, timeout=10):
    """counts() once they stop moving: a replica counts a request when its
    response has gone out, which a client can see a moment before."""
    last = counts(cluster)
    deadline = time.time() + timeout
    while time.time() < deadline:
        time.sleep(0.1)
        now = counts(cluster)
        if now == last:
            return now
        last = now
    raise AssertionError(f"the replicas' request counts kept moving: {last}")


@pytest.fixture(scope="module")
def expected(cluster):
    """Each body's answer from one replica, straight."""
    out = []
    for b in BODIES:
        r = requests.post(cluster.url(0, "/v1/react"), data=b, timeout=30,
                          headers={"Content-Type": "application/json"})
        assert r.status_code == 200, r.text
        out.append(r.json())
    return out


class Load:
    """THREADS client threads posting BODIES through nginx, round robin over
    the bodies, until `total` requests are done or stop() (bounded by
    `limit` requests and `seconds` in any case), each thread pausing `pause`
    seconds between requests."""

    def __init__(self, url, total=None, limit=3000, seconds=120, pause=0.0):
        self.url, self.total, self.limit, self.pause = url, total, limit, pause
        self.deadline = time.time() + seconds
        self.lock = threading.Lock()
        self.sent = 0
        self.results = []  # (body index, status, parsed json or error text)
        self.stopping = threading.Event()
        self.threads = [threading.Thread(target=self.run, daemon=True) for _ in range(THREADS)]
        for t in self.threads:
            t.start()

    def next(self):
        with self.lock:
            cap = self.total if self.total is not None else self.limit
            if self.stopping.is_set() or self.sent >= cap or time.time() > self.deadline:
                return None
            self.sent += 1
            return self.sent - 1

    def run(self):
        s = requests.Session()
        while (n := self.next()) is not None:
            k = n % len(BODIES)
            try:
                r = s.post(self.url, data=BODIES[k], timeout=30,
                           headers={"Content-Type": "application/json"})
                res = (k, r.status_code, r.json() if r.status_code == 200 else r.text)
            except (requests.RequestException, ValueError) as e:
                res = (k, None, repr(e))
            with self.lock:
                self.results.append(res)
            if self.pause:
                time.sleep(self.pause)

    def done(self):
        with self.lock:
            return len(self.results)

    def wait_done(self, n, timeout=60):
        deadline = time.time() + timeout
        while self.done() < n and time.time() < deadline:
            time.sleep(0.01)
        assert self.done() >= n, f"only {self.done()} requests done"

    def stop(self):
        self.stopping.set()
        return self.join()

    def join(self):
        for t in self.threads:
            t.join(60)
            assert not t.is_alive(), "a load thread hangs"
        return self.results


def check_all_ok(results, expected, nginx):
    bad = [(k, st, str(body)[:300]) for k, st, body in results if st != 200]
    assert not bad, f"{len(bad)} of {len(results)} failed, e.g. {bad[:3]}\n" \
                    f"nginx: {nginx.error_log()[-2000:]}"
    wrong = [k for k, _, body in results if body != expected[k]]
    assert not wrong, f"{len(wrong)} answers differ from a single replica's"


def settle(nginx, cluster, timeout=20):
    """Send requests through nginx until every replica has served one: a
    replica that failed is out of nginx's rotation for fail_timeout (3 s in
    reactd.conf), and a rolling restart must not take the next one down
    before the last one is back in."""
    before = counts(cluster)
    deadline = time.time() + timeout
    s = requests.Session()
    while time.time() < deadline:
        r = s.post(nginx.url("/v1/react"), data=BODIES[0], timeout=30,
                   headers={"Content-Type": "application/json"})
        assert r.status_code == 200, r.text
        if all(a > b for a, b in zip(counts(cluster), before)):
            return
        time.sleep(0.1)
    raise AssertionError(f"nginx did not take every replica back: {before} -> {counts(cluster)}")


def back_in_rotation(cluster, i, load, timeout=20):
    """Wait (while `load` runs) until replica i serves requests from nginx."""
    base = react_count(cluster.url(i, "/metrics"))
    deadline = time.time() + timeout
    while time.time() < deadline:
        if react_count(cluster.url(i, "/metrics")) > base:
            return
        assert load.threads[0].is_alive(), "the load ended early"
        time.sleep(0.1)
    raise AssertionError(f"replica {i} not back in nginx's rotation after {timeout} s")


def test_load_spreads_over_every_replica(cluster, nginx, expected):
    before = settled_counts(cluster)
    load = Load(nginx.url("/v1/react"), total=N_LOAD)
    results = load.join()
    assert len(results) == N_LOAD
    check_all_ok(results, expected, nginx)
    grown = [a - b for a, b in zip(settled_counts(cluster), before)]
    assert all(g > 0 for g in grown), f"a replica got nothing: {grown}"
    assert sum(grown) == N_LOAD, grown
    # the KServe v2 health passes through too
    assert requests.get(nginx.url("/v2/health/ready"), timeout=5).status_code == 200


def test_body_limit_matches_the_daemon(nginx):
    """nginx refuses bodies over 8 MiB itself, as reactd would."""
    big = b'{"actor": [' + b" " * (8 * 1024 * 1024 + 16) + b"]}"
    r = requests.post(nginx.url("/v1/react"), data=big, timeout=60,
                      headers={"Content-Type": "application/json"})
    assert r.status_code == 413


def test_failover_sigkill(cluster, nginx, expected):
    """SIGKILL one replica under load: every offline request still succeeds
    (nginx sends it to the next replica)."""
    load = Load(nginx.url("/v1/react"), total=N_LOAD)
    load.wait_done(N_LOAD // 3)
    cluster.kill(1)
    results = load.join()
    assert len(results) == N_LOAD
    check_all_ok(results, expected, nginx)
    assert cluster.replicas[1].proc.poll() is not None
    cluster.start(1)
    settle(nginx, cluster)


def test_rolling_restart_sigterm(cluster, nginx, expected):
    """SIGTERM each replica in turn (a fresh one on the same port once it has
    exited, and the next only once nginx sends it requests again) while the
    load runs: zero failed offline requests, and every replica drained and
    exited 0."""
    # paced (about 100 requests a second) so that it lasts the three restarts
    load = Load(nginx.url("/v1/react"), limit=4000, seconds=90, pause=0.03)
    try:
        load.wait_done(30)
        for i in range(len(cluster.ports)):
            start = load.done()
            held = HeldRequest(cluster, i)  # in flight when SIGTERM comes
            cluster.replicas[i].signal(signal.SIGTERM)
            status, answer = held.finish()
            assert status == 200 and answer == expected[0], (status, str(answer)[:300])
            rc = cluster.term(i, sent=True)
            assert rc == 0, cluster.retired[-1][0].log()[-2000:]
            cluster.start(i)
            load.wait_done(start + 30)  # requests went on meanwhile
            back_in_rotation(cluster, i, load)
    finally:
        results = load.stop()
    assert len(results) >= 120
    check_all_ok(results, expected, nginx)
    for d, how in cluster.retired[-len(cluster.ports):]:
        assert how == "term" and d.rc == 0
        assert re.search(r"draining: [1-9]\d* requests in flight", d.log()), d.log()[-2000:]


class HeldRequest:
    """A POST /v1/react straight to replica i whose last body byte is held
    back: the daemon counts it in flight (its headers are in) until finish()
    sends that byte and reads the answer."""

    def __init__(self, cluster, i, body=BODIES[0]):
        self.body = body.encode()
        port = cluster.ports[i]
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=30)
        self.sock.sendall((f"POST /v1/react HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                           f"Content-Type: application/json\r\n"
                           f"Content-Length: {len(self.body)}\r\nConnection: close\r\n\r\n"
                           ).encode() + self.body[:-1])
        # in flight: the gauge counts this request and the /metrics one
        deadline = time.time() + 10
        while time.time() < deadline:
            text = requests.get(cluster.url(i, "/metrics"), timeout=5).text
            m = re.search(r"^reactd_inflight_requests (\d+)", text, re.M)
            if m and int(m.group(1)) >= 2:
                return
            time.sleep(0.02)
        raise AssertionError("the held request never got in flight")

    def finish(self):
        time.sleep(0.5)  # longer than the drain's quiet period: it must wait for us
        self.sock.sendall(self.body[-1:])
        data = b""
        while chunk := self.sock.recv(65536):
            data += chunk
        self.sock.close()
        head, _, body = data.partition(b"\r\n\r\n")
        status = int(head.split(b" ")[1])
        return status, (json.loads(body) if status == 200 else body.decode(errors="replace"))


# ---- streaming -------------------------------------------------------------------------

def has_stream(host, port):
    """Does the daemon answer a WebSocket upgrade on /v1/stream (101)?"""
    key = base64.b64encode(os.urandom(16)).decode()
    with socket.create_connection((host, port), timeout=5) as s:
        s.sendall((f"GET /v1/stream HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                   f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                   f"Sec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n" not in head:
            chunk = s.recv(1024)
            if not chunk:
                break
            head += chunk
    return head.split(b" ")[1:2] == [b"101"] if head else False


def sessions_active(cluster):
    out = []
    for i in range(len(cluster.ports)):
        try:
            text = requests.get(cluster.url(i, "/metrics"), timeout=5).text
        except requests.RequestException:
            out.append(None)
            continue
        m = re.search(r"^reactd_stream_sessions_active (\d+)", text, re.M)
        out.append(int(m.group(1)) if m else None)
    return out


def wait_for(pred, timeout=10):
    deadline = time.time() + timeout
    while time.time() < deadline:
        v = pred()
        if v is not None:
            return v
        time.sleep(0.05)
    return None


def test_stream_failover(cluster, nginx):
    """A stream through nginx whose replica is killed ends with a close; a
    reconnect (same client, same hash key) lands on a live replica."""
    websockets = pytest.importorskip("websockets")
    if not has_stream("127.0.0.1", cluster.ports[0]):
        pytest.skip("reactd has no /v1/stream yet: a WebSocket upgrade is not answered 101")
    url = f"ws://127.0.0.1:{nginx.port}/v1/stream"
    start = {"type": "start", "model": "hh8-online", "reactor_start": pose(0, 9)}

    async def session(ws, frames):
        await ws.send(json.dumps(start))
        ready = json.loads(await asyncio.wait_for(ws.recv(), 10))
        assert ready.get("type") == "ready", ready
        for t in range(frames):
            await ws.send(json.dumps({"type": "frame", "pose": pose(t, 0)}))
            msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
            assert msg.get("type") == "reaction" and msg.get("t") == t, msg

    def on_replica():
        a = sessions_active(cluster)
        return a.index(1) if a.count(1) == 1 and sum(x or 0 for x in a) == 1 else None

    async def main():
        ws = await websockets.connect(url, open_timeout=10, close_timeout=2)
        await session(ws, 3)
        victim = await asyncio.get_running_loop().run_in_executor(None, wait_for, on_replica)
        assert victim is not None, f"sessions per replica: {sessions_active(cluster)}"
        cluster.kill(victim)
        try:
            with pytest.raises(websockets.ConnectionClosed):
                for t in range(3, 200):  # bounded: the close comes long before
                    await ws.send(json.dumps({"type": "frame", "pose": pose(t, 0)}))
                    await asyncio.wait_for(ws.recv(), 10)
        finally:
            await ws.close()
        ws2 = await websockets.connect(url, open_timeout=10, close_timeout=2)
        try:
            await session(ws2, 3)
            now = await asyncio.get_running_loop().run_in_executor(None, wait_for, on_replica)
            assert now is not None and now != victim, (victim, sessions_active(cluster))
            await ws2.send(json.dumps({"type": "end"}))
            summary = json.loads(await asyncio.wait_for(ws2.recv(), 10))
            assert summary.get("type") == "summary" and summary.get("frames") == 3, summary
        finally:
            await ws2.close()
        return victim

    victim = asyncio.run(asyncio.wait_for(main(), 90))
    cluster.start(victim)
    settle(nginx, cluster)
