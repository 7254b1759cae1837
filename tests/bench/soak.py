#!/usr/bin/python3
"""A bounded soak of reactd (issue #12): a mixed load of offline requests,
streaming sessions and model reloads for a few minutes, with the daemon's
RSS sampled every second.  A measurement, not a CI test: it prints one JSON
summary (and, with --samples, every RSS sample) and exits 1 if any request
failed or the daemon did not exit 0.

  soak.py [--reactd build/reactd] [--models model/weights] [--seconds 180]
          [--clients 4] [--sessions 8] [--reload-every 10] [--threads 2]

The models directory is copied to a temporary one, so that reloads can
swap a model file (every --reload-every seconds it rewrites hh8-online with
the same bytes under a new inode, then sends SIGHUP).  --clients threads
POST /v1/react (hh8, hh8-seeded, sbu15-synth, some asking for classes and
attention) and GET /v1/models back to back; --sessions threads each run
WebSocket sessions of 60 frames at a time, JSON and f32 alternately.  The
RSS verdict compares the median of the last fifth of the samples with the
median of the second fifth (after warm-up).  Loopback only; at most 1800 s,
64 clients, 128 sessions."""
import argparse
import base64
import http.client
import json
import os
import random
import re
import shutil
import signal
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
KEY = base64.b64encode(b"0123456789abcdef").decode()


def rss_mb(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def actor(T, J, rnd):
    base = [[rnd.uniform(-0.4, 0.4), rnd.uniform(0.2, 1.8), rnd.uniform(-0.3, 0.3)]
            for _ in range(J)]
    return [[[x + 0.01 * t + rnd.uniform(-0.02, 0.02), y, z] for x, y, z in base]
            for t in range(T)]


class Stats:
    def __init__(self):
        self.lock = threading.Lock()
        self.counts = {}
        self.failures = []

    def add(self, what, ok, detail=None):
        with self.lock:
            k = (what, "ok" if ok else "failed")
            self.counts[k] = self.counts.get(k, 0) + 1
            if not ok and len(self.failures) < 20:
                self.failures.append((what, detail))


def offline_client(port, models, stop, stats, seed):
    rnd = random.Random(seed)
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    while not stop.is_set():
        try:
            if rnd.random() < 0.1:
                conn.request("GET", "/v1/models")
                r = conn.getresponse()
                body = r.read()
                stats.add("GET /v1/models", r.status == 200, (r.status, body[:200]))
                continue
            name, J, seeded = rnd.choice(models)
            req = {"model": name, "actor": actor(rnd.randint(5, 80), J, rnd),
                   "return": rnd.choice([[], ["classes"], ["classes", "attention"]])}
            if seeded:
                req["reactor_start"] = actor(1, J, rnd)[0]
            conn.request("POST", "/v1/react", json.dumps(req),
                         {"Content-Type": "application/json"})
            r = conn.getresponse()
            body = r.read()
            ok = r.status == 200 and b"null" not in body
            stats.add("POST /v1/react", ok, (r.status, body[:200]))
        except (OSError, http.client.HTTPException) as e:
            stats.add("POST /v1/react", False, repr(e))
            conn.close()
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    conn.close()


def ws_frame(opcode, payload):
    n = len(payload)
    hdr = struct.pack("!BB", 0x80 | opcode, 0x80 | n) if n < 126 else \
        struct.pack("!BBH", 0x80 | opcode, 0x80 | 126, n)
    mask = os.urandom(4)
    return hdr + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(payload))


def ws_read(s, buf):
    while True:
        if len(buf) >= 2:
            n, off = buf[1] & 0x7F, 2
            if n == 126 and len(buf) >= 4:
                n, off = struct.unpack("!H", buf[2:4])[0], 4
            if (n < 126 or off > 2) and len(buf) >= off + n:
                return buf[0] & 0x0F, buf[off:off + n], buf[off + n:]
        d = s.recv(65536)
        if not d:
            raise EOFError("closed")
        buf += d


def one_session(port, rnd, f32):
    s = socket.create_connection(("127.0.0.1", port), timeout=60)
    try:
        s.sendall(("GET /v1/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                   "Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                   f"Sec-WebSocket-Key: {KEY}\r\n\r\n").encode())
        buf = b""
        while b"\r\n\r\n" not in buf:
            d = s.recv(4096)
            if not d:
                raise EOFError("closed in the handshake")
            buf += d
        head, buf = buf.split(b"\r\n\r\n", 1)
        if not head.startswith(b"HTTP/1.1 101"):
            return False, head[:200]
        seq = actor(60, 8, rnd)
        start = {"type": "start", "model": "hh8-online", "reactor_start": actor(1, 8, rnd)[0],
                 "encoding": "f32" if f32 else "json"}
        s.sendall(ws_frame(1, json.dumps(start).encode()))
        op, p, buf = ws_read(s, buf)
        if op != 1 or b'"ready"' not in p:
            return False, p[:200]
        for t, pose in enumerate(seq):
            if f32:
                s.sendall(ws_frame(2, struct.pack("<24f", *[c for j in pose for c in j])))
            else:
                s.sendall(ws_frame(1, json.dumps({"type": "frame", "pose": pose}).encode()))
            op, p, buf = ws_read(s, buf)
            if f32:
                if op != 2 or len(p) != 96 or any(x != x for x in struct.unpack("<24f", p)):
                    return False, (t, op, p[:200])
            elif op != 1 or not p.startswith(b'{"type":"reaction"') or b"null" in p:
                return False, (t, op, p[:200])
        s.sendall(ws_frame(1, b'{"type":"end"}'))
        op, p, buf = ws_read(s, buf)
        if op != 1 or b'"summary"' not in p:
            return False, p[:200]
        op, p, buf = ws_read(s, buf)
        s.sendall(ws_frame(8, p[:2]))
        return op == 8 and p[:2] == b"\x03\xe8", p[:20]
    finally:
        s.close()


def stream_client(port, stop, stats, seed):
    rnd = random.Random(seed)
    n = 0
    while not stop.is_set():
        try:
            ok, detail = one_session(port, rnd, f32=n % 2 == 1)
        except (OSError, EOFError) as e:
            ok, detail = False, repr(e)
        stats.add("stream session", ok, detail)
        n += 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reactd", default=os.path.join(REPO, "build", "reactd"))
    ap.add_argument("--models", default=os.path.join(REPO, "model", "weights"))
    ap.add_argument("--seconds", type=float, default=180)
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--sessions", type=int, default=8)
    ap.add_argument("--reload-every", type=float, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--samples", action="store_true", help="print every RSS sample too")
    o = ap.parse_args()
    if o.seconds > 1800 or o.clients > 64 or o.sessions > 128:
        sys.exit("soak.py: at most 1800 s, 64 clients, 128 sessions")
    tmp = tempfile.mkdtemp(prefix="reactd-soak-")
    mdir = os.path.join(tmp, "models")
    shutil.copytree(o.models, mdir)
    for name in ("hh8", "hh8-online", "hh8-seeded", "sbu15-synth"):
        if not os.path.exists(os.path.join(mdir, name + ".safetensors")):
            sys.exit(f"soak.py: {o.models} has no {name}.safetensors")
    log = open(os.path.join(tmp, "reactd.log"), "wb")
    env = dict(os.environ)
    p = subprocess.Popen([o.reactd, "--models", mdir, "--port", "0", "--threads", str(o.threads),
                          "--max-sessions", str(o.sessions + 8)], stdout=subprocess.DEVNULL,
                         stderr=log, env=env)
    deadline = time.time() + 60
    port = None
    while port is None:
        if p.poll() is not None or time.time() > deadline:
            sys.exit("soak.py: reactd did not start:\n" +
                     open(os.path.join(tmp, "reactd.log")).read())
        m = re.search(r"listening on http://\S+:(\d+)", open(os.path.join(tmp, "reactd.log")).read())
        port = int(m.group(1)) if m else None
        time.sleep(0.05)
    stats, stop = Stats(), threading.Event()
    models = [("hh8", 8, False), ("hh8-seeded", 8, True), ("sbu15-synth", 15, False)]
    threads = [threading.Thread(target=offline_client, args=(port, models, stop, stats, i))
               for i in range(o.clients)]
    threads += [threading.Thread(target=stream_client, args=(port, stop, stats, 100 + i))
                for i in range(o.sessions)]
    for t in threads:
        t.start()
    samples, reloads = [], 0
    t0 = time.time()
    next_reload = t0 + o.reload_every
    while time.time() - t0 < o.seconds:
        time.sleep(1)
        samples.append((round(time.time() - t0, 1), rss_mb(p.pid)))
        if time.time() >= next_reload:
            f = os.path.join(mdir, "hh8-online.safetensors")
            shutil.copy(f, f + ".tmp")
            os.replace(f + ".tmp", f)  # a new inode: the reload loads it again
            p.send_signal(signal.SIGHUP)
            reloads += 1
            next_reload += o.reload_every
    stop.set()
    for t in threads:
        t.join(120)
    p.send_signal(signal.SIGTERM)
    rc = p.wait(120)
    log.close()
    text = open(os.path.join(tmp, "reactd.log"), errors="replace").read()
    rss = [r for _, r in samples if r is not None]
    fifth = max(1, len(rss) // 5)
    warm, last = statistics.median(rss[fifth:2 * fifth]), statistics.median(rss[-fifth:])
    out = {"seconds": o.seconds, "clients": o.clients, "sessions": o.sessions,
           "reloads_sent": reloads, "reloads_logged": text.count("reactd: info: reload: "),
           "counts": {f"{a} {b}": n for (a, b), n in sorted(stats.counts.items())},
           "failures": stats.failures,
           "rss_mb": {"first": rss[0], "after_warmup_median": warm, "last_fifth_median": last,
                      "max": max(rss), "growth_mb": round(last - warm, 1)},
           "exit": rc}
    if o.samples:
        out["samples"] = samples
    print(json.dumps(out))
    shutil.rmtree(tmp, ignore_errors=True)
    sys.exit(0 if rc == 0 and not stats.failures else 1)


if __name__ == "__main__":
    main()
