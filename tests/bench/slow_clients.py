#!/usr/bin/python3
"""Slow clients against a running reactd, bounded in time and connections,
with health probes and the daemon's RSS sampled (issue #12, defects 3-5).

  slow_clients.py --port N [--pid PID] --attack KIND [--connections 300]
                  [--seconds 10] [--probe-every 0.2] [--probe-timeout 3]

KIND:
  idle        connect and send nothing
  headers     send a request's headers one byte per --byte-every seconds
  body        whole headers with Content-Length: --body-bytes, then the
              body one chunk per --byte-every seconds
  hold-body   send all of a --body-bytes body but its last byte, then hold
  upgrade     GET /v1/stream upgrade requests announcing a body, trickled

Meanwhile GET /healthz is probed on a fresh connection every --probe-every
seconds.  Prints one JSON object: probes sent / answered 200 / failed,
what the attacking connections were answered (status counts, "closed" when
the daemon closed without an answer), and the daemon's RSS (VmRSS, MB) at
the start, the highest seen and the end.  Loopback only; every socket is
closed at the end.  tests/integration/test_slow_clients.py runs small
versions of these; run larger ones by hand."""
import argparse
import json
import re
import selectors
import socket
import sys
import threading
import time

KEY = "MDEyMzQ1Njc4OWFiY2RlZg=="


def rss_mb(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def head(kind, body_bytes):
    if kind == "upgrade":
        return (b"GET /v1/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                b"Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                b"Sec-WebSocket-Key: " + KEY.encode() + b"\r\n"
                b"Content-Length: %d\r\n\r\n" % body_bytes)
    if kind in ("body", "hold-body"):
        return (b"POST /v1/react HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                b"Content-Length: %d\r\n\r\n" % body_bytes)
    return (b"GET /v1/models HTTP/1.1\r\nHost: x\r\nUser-Agent: slow-clients\r\n"
            b"Accept: */*\r\nX-Padding: " + b"p" * 200 + b"\r\n\r\n")


class Attacker:
    """n connections of one kind, driven by one thread (a selector)."""

    def __init__(self, port, kind, n, byte_every, body_bytes):
        self.port, self.kind, self.n = port, kind, n
        self.byte_every, self.body_bytes = byte_every, body_bytes
        self.answers = {}
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.loop, daemon=True)

    def note(self, what):
        self.answers[what] = self.answers.get(what, 0) + 1

    def open_one(self, sel):
        try:
            s = socket.create_connection(("127.0.0.1", self.port), timeout=5)
        except OSError:
            self.note("refused")
            return
        h = head(self.kind, self.body_bytes)
        c = {"s": s, "got": b"", "todo": b"", "next": time.time()}
        try:
            if self.kind == "headers":
                c["todo"] = h
            elif self.kind == "hold-body":
                s.settimeout(30)
                s.sendall(h + b" " * (self.body_bytes - 1))
            elif self.kind in ("body", "upgrade"):
                s.sendall(h)
                c["todo"] = b" " * self.body_bytes
        except OSError:
            pass
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ, c)

    def done(self, sel, c, what):
        sel.unregister(c["s"])
        c["s"].close()
        m = re.match(rb"HTTP/1\.[01] (\d+)", c["got"])
        self.note(int(m.group(1)) if m else what)

    def loop(self):
        sel = selectors.DefaultSelector()
        for _ in range(self.n):
            if self.stop.is_set():
                break
            self.open_one(sel)
        while not self.stop.is_set():
            for key, _ in sel.select(timeout=0.05):
                c = key.data
                try:
                    d = c["s"].recv(65536)
                except BlockingIOError:
                    continue
                except OSError:
                    d = b""
                c["got"] += d
                if not d or b"\r\n\r\n" in c["got"]:
                    self.done(sel, c, "closed")
            now = time.time()
            for key in list(sel.get_map().values()):
                c = key.data
                if c["todo"] and now >= c["next"]:
                    try:
                        c["s"].send(c["todo"][:1])
                        c["todo"] = c["todo"][1:]
                    except OSError:
                        c["todo"] = b""
                    c["next"] = now + self.byte_every
        for key in list(sel.get_map().values()):
            self.done(sel, key.data, "open")
        sel.close()

    def start(self):
        self.thread.start()

    def finish(self):
        self.stop.set()
        self.thread.join(30)


def probe(port, timeout):
    """GET /healthz on a fresh connection: the status, or None."""
    try:
        s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
        s.settimeout(timeout)
        s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        got = b""
        while b"\r\n\r\n" not in got:
            d = s.recv(4096)
            if not d:
                break
            got += d
        s.close()
        m = re.match(rb"HTTP/1\.[01] (\d+)", got)
        return int(m.group(1)) if m else None
    except OSError:
        return None


def run(port, attack, connections=300, seconds=10.0, probe_every=0.2, probe_timeout=3.0,
        byte_every=1.0, body_bytes=1000, pid=None, settle=1.0):
    """One bounded attack; returns the summary dict."""
    a = Attacker(port, attack, connections, byte_every, body_bytes)
    rss0 = rss_mb(pid) if pid else None
    rss_max = rss0
    a.start()
    time.sleep(settle)  # let the attack take hold before probing
    probes, t_end = [], time.time() + seconds
    while time.time() < t_end:
        t0 = time.time()
        probes.append(probe(port, probe_timeout))
        if pid:
            r = rss_mb(pid)
            if r is not None and (rss_max is None or r > rss_max):
                rss_max = r
        time.sleep(max(0.0, probe_every - (time.time() - t0)))
    a.finish()
    after = [probe(port, probe_timeout) for _ in range(3)]
    return {"attack": attack, "connections": connections, "seconds": seconds,
            "probes": len(probes), "probes_ok": sum(1 for p in probes if p == 200),
            "probes_failed": [p for p in probes if p != 200][:20],
            "after_ok": sum(1 for p in after if p == 200),
            "answers": {str(k): v for k, v in sorted(a.answers.items(), key=str)},
            "rss_mb": {"start": rss0, "max": rss_max, "end": rss_mb(pid) if pid else None}}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--pid", type=int, help="the daemon's pid, to sample its RSS")
    ap.add_argument("--attack", required=True,
                    choices=["idle", "headers", "body", "hold-body", "upgrade"])
    ap.add_argument("--connections", type=int, default=300)
    ap.add_argument("--seconds", type=float, default=10)
    ap.add_argument("--probe-every", type=float, default=0.2)
    ap.add_argument("--probe-timeout", type=float, default=3)
    ap.add_argument("--byte-every", type=float, default=1.0)
    ap.add_argument("--body-bytes", type=int, default=1000)
    o = ap.parse_args()
    if o.connections > 5000 or o.seconds > 600:
        sys.exit("slow_clients.py: at most 5000 connections for 600 s")
    print(json.dumps(run(o.port, o.attack, o.connections, o.seconds, o.probe_every,
                         o.probe_timeout, o.byte_every, o.body_bytes, o.pid)))


if __name__ == "__main__":
    main()
