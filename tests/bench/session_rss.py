#!/usr/bin/python3
"""RSS of reactd around N concurrent WebSocket sessions (issue #12: "the
200-concurrent-sessions RSS rise"), under several allocator settings.

  session_rss.py [--reactd build/reactd] [--models model/weights]
                 [--sessions 200] [--frames 30] [--rounds 3]
                 [--env NAME=VALUE ...]

For each setting (the default allocator, then each --env, e.g.
MALLOC_ARENA_MAX=1), a fresh daemon on --port 0; then --rounds times: N
sessions of hh8-online open at once, each streams --frames f32 frames,
all stay open until every one has, then all end.  Prints one JSON line per
setting: VmRSS (MB) at start, with the N sessions open, and after they
ended, per round, and the daemon's malloc_stats-like view is left to the
reader (run it under `MALLOC_ARENA_MAX=...` to compare).  Loopback only,
bounded: at most 1000 sessions, 10 rounds."""
import argparse
import base64
import json
import os
import re
import socket
import struct
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
KEY = base64.b64encode(b"0123456789abcdef").decode()


def rss_mb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return round(int(line.split()[1]) / 1024, 1)
    return None


def frame(opcode, payload):
    n = len(payload)
    hdr = struct.pack("!BB", 0x80 | opcode, 0x80 | n) if n < 126 else \
        struct.pack("!BBH", 0x80 | opcode, 0x80 | 126, n)
    mask = os.urandom(4)
    return hdr + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(payload))


def read_frame(s, buf):
    while True:
        if len(buf) >= 2:
            n, off = buf[1] & 0x7F, 2
            if n == 126 and len(buf) >= 4:
                n, off = struct.unpack("!H", buf[2:4])[0], 4
            if (n < 126 or off > 2) and len(buf) >= off + n:
                return buf[0] & 0x0F, buf[off:off + n], buf[off + n:]
        d = s.recv(65536)
        if not d:
            raise EOFError
        buf += d


POSE = [[0, 1.1, 0], [0, 1.65, 0], [0, 1.45, -0.2], [0, 1.45, 0.2], [0, 1.2, -0.25],
        [0, 1.2, 0.25], [0.05, 0.95, -0.27], [0.05, 0.95, 0.27]]
START = [[1, 1.1, 0], [1, 1.65, 0], [1, 1.45, 0.2], [1, 1.45, -0.2], [1, 1.2, 0.25],
         [1, 1.2, -0.25], [0.95, 0.95, 0.27], [0.95, 0.95, -0.27]]


def open_session(port):
    s = socket.create_connection(("127.0.0.1", port), timeout=60)
    s.sendall(("GET /v1/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: {KEY}\r\n\r\n").encode())
    buf = b""
    while b"\r\n\r\n" not in buf:
        buf += s.recv(4096)
    head, buf = buf.split(b"\r\n\r\n", 1)
    assert head.startswith(b"HTTP/1.1 101"), head
    s.sendall(frame(1, json.dumps({"type": "start", "model": "hh8-online", "encoding": "f32",
                                   "reactor_start": START}).encode()))
    op, p, buf = read_frame(s, buf)
    assert op == 1 and b'"ready"' in p, p
    return s, buf


def round_(port, pid, n, frames):
    socks = [open_session(port) for _ in range(n)]
    flat = struct.pack("<24f", *[c for j in POSE for c in j])
    for t in range(frames):
        for i, (s, buf) in enumerate(socks):
            s.sendall(frame(2, flat))
        for i, (s, buf) in enumerate(socks):
            op, p, buf = read_frame(s, buf)
            assert op == 2, (op, p[:100])
            socks[i] = (s, buf)
    peak = rss_mb(pid)
    for s, _ in socks:
        s.sendall(frame(8, struct.pack("!H", 1000)))
        s.close()
    time.sleep(1.5)
    return peak, rss_mb(pid)


def measure(exe, models, n, frames, rounds, env_extra):
    log = tempfile.NamedTemporaryFile(prefix="reactd-rss-", suffix=".log", delete=False)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", **env_extra)
    p = subprocess.Popen([exe, "--models", models, "--port", "0", "--max-sessions", str(n),
                          "--max-connections", str(n + 16)], stdout=subprocess.DEVNULL,
                         stderr=log, env=env)
    try:
        deadline = time.time() + 60
        port = None
        while port is None:
            assert time.time() < deadline and p.poll() is None, open(log.name).read()
            m = re.search(r"listening on http://\S+:(\d+)", open(log.name).read())
            port = int(m.group(1)) if m else None
            time.sleep(0.05)
        out = {"env": env_extra, "sessions": n, "frames": frames, "start_mb": rss_mb(p.pid),
               "rounds": []}
        for _ in range(rounds):
            peak, after = round_(port, p.pid, n, frames)
            out["rounds"].append({"open_mb": peak, "after_mb": after})
        return out
    finally:
        p.terminate()
        p.wait(60)
        os.unlink(log.name)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reactd", default=os.path.join(REPO, "build", "reactd"))
    ap.add_argument("--models", default=os.path.join(REPO, "model", "weights"))
    ap.add_argument("--sessions", type=int, default=200)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--env", action="append", default=[],
                    help="NAME=VALUE for one more run (repeat for more runs)")
    o = ap.parse_args()
    if o.sessions > 1000 or o.rounds > 10:
        sys.exit("session_rss.py: at most 1000 sessions and 10 rounds")
    settings = [{}] + [dict([e.split("=", 1)]) for e in o.env]
    for s in settings:
        print(json.dumps(measure(o.reactd, o.models, o.sessions, o.frames, o.rounds, s)),
              flush=True)


if __name__ == "__main__":
    main()
