#!/usr/bin/python3
"""The daemon's figures of `make bench`: POST /v1/react under a loopback load
generator (wrk when installed, else a bounded Python client), and, when the
daemon has GET /v1/stream, per-frame round trips of a live WebSocket session.

  daemon_bench.py --reactd build/reactd --model FILE [--connections 16]
                  [--seconds 5] [--threads N] [--reactd-arg=--precision=bf16 ...]
                  [--user-env]

The model file is copied into a temporary models directory as hh8; the daemon
runs on 127.0.0.1 with --port 0 and --threads N (default: the core count),
and any --reactd-arg flags (repeatable).  It runs with OPENBLAS_NUM_THREADS=1,
as the figures of docs/performance.md did; --user-env leaves the environment
as a user's shell has it.
One JSON line per figure, as tests/bench/bench.c prints them.  Loopback only.
"""
import argparse
import base64
import http.client
import json
import os
import re
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(REPO, "tests", "ref"))

import benchlib  # noqa: E402  (tests/bench, beside this file)
from benchlib import CORES, quantile  # noqa: E402


def emit(figure, threads, load, **kv):
    benchlib.emit("c", figure, threads, load, **kv)


def make_actor(frames):
    """A plausible hh8 actor sequence [T][8][3] (the parity tests' generator)."""
    import numpy as np
    import reactgan_ref as R
    actor, _ = R.make_request("hh8", frames, 30, np.random.default_rng(5), False)
    return actor.tolist()


class Daemon:
    def __init__(self, exe, models, threads, extra=(), user_env=False):
        self.log = tempfile.NamedTemporaryFile(prefix="reactd-bench-", suffix=".log", delete=False)
        env = dict(os.environ) if user_env else dict(os.environ, OPENBLAS_NUM_THREADS="1")
        self.proc = subprocess.Popen([exe, "--models", models, "--port", "0", "--host",
                                      "127.0.0.1", "--threads", str(threads), *extra],
                                     stdout=subprocess.DEVNULL, stderr=self.log, env=env)
        deadline = time.time() + 30
        while time.time() < deadline:
            with open(self.log.name, "rb") as f:
                m = re.search(rb"reactd listening on http://(\S+):(\d+)", f.read())
            if m:
                self.port = int(m.group(2))
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        self.stop()
        with open(self.log.name, errors="replace") as f:
            tail = f.read()[-1500:].strip()
        raise SystemExit(f"reactd did not start ({' '.join(extra) or 'no extra flags'});"
                         f" its log, {self.log.name}, ends:\n{tail}")

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


# ---- POST /v1/react ----------------------------------------------------------

def run_wrk(port, body, conns, seconds, wrk_threads):
    lua = tempfile.NamedTemporaryFile("w", suffix=".lua", delete=False)
    lua.write('wrk.method = "POST"\nwrk.headers["Content-Type"] = "application/json"\n'
              f"wrk.body = {json.dumps(body)}\n")
    lua.close()
    try:
        out = subprocess.run(["wrk", "-t", str(wrk_threads), "-c", str(conns), "-d",
                              f"{seconds}s", "--latency", "-s", lua.name,
                              f"http://127.0.0.1:{port}/v1/react"],
                             capture_output=True, text=True, timeout=seconds + 60).stdout
    finally:
        os.unlink(lua.name)

    def lat(label):
        m = re.search(rf"^\s+{label}%\s+([\d.]+)(us|ms|s)\s*$", out, re.M)
        if not m:
            return None
        return float(m.group(1)) * {"us": 1e-3, "ms": 1.0, "s": 1e3}[m.group(2)]

    rps = re.search(r"Requests/sec:\s+([\d.]+)", out)
    non2xx = re.search(r"Non-2xx or 3xx responses:\s+(\d+)", out)
    errs = re.search(r"Socket errors:.*", out)
    return {"client": "wrk", "req_per_s": float(rps.group(1)) if rps else None,
            "p50_ms": lat("50"), "p90_ms": lat("90"), "p99_ms": lat("99"),
            "non_2xx": int(non2xx.group(1)) if non2xx else 0,
            "socket_errors": errs.group(0) if errs else None}


def run_python_client(port, body, conns, seconds):
    data = body.encode()
    lats, bad = [], [0]
    lock = threading.Lock()
    stop_at = time.perf_counter() + seconds

    def worker():
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        mine = []
        while time.perf_counter() < stop_at:
            t0 = time.perf_counter()
            c.request("POST", "/v1/react", data, {"Content-Type": "application/json"})
            r = c.getresponse()
            r.read()
            mine.append(time.perf_counter() - t0)
            if r.status != 200:
                with lock:
                    bad[0] += 1
        c.close()
        with lock:
            lats.extend(mine)

    t0 = time.perf_counter()
    th = [threading.Thread(target=worker) for _ in range(conns)]
    for t in th:
        t.start()
    for t in th:
        t.join()
    wall = time.perf_counter() - t0
    return {"client": "python (GIL-bound: a floor, not the daemon's limit)",
            "req_per_s": len(lats) / wall, "p50_ms": quantile(lats, .5) * 1e3,
            "p90_ms": quantile(lats, .9) * 1e3, "p99_ms": quantile(lats, .99) * 1e3,
            "non_2xx": bad[0]}


# ---- GET /v1/stream ------------------------------------------------------------

class WS:
    """A minimal RFC 6455 client: masked frames out, unfragmented frames in."""

    def __init__(self, port):
        self.s = socket.create_connection(("127.0.0.1", port), timeout=10)
        self.s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        key = base64.b64encode(os.urandom(16)).decode()
        self.s.sendall((f"GET /v1/stream HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                        "Upgrade: websocket\r\nConnection: Upgrade\r\n"
                        f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: {key}\r\n\r\n").encode())
        buf = b""
        while b"\r\n\r\n" not in buf:
            chunk = self.s.recv(4096)
            if not chunk:
                break
            buf += chunk
        head, _, self.rest = buf.partition(b"\r\n\r\n")
        self.status = int(head.split(b" ", 2)[1]) if head.startswith(b"HTTP/1.1 ") else 0

    def send(self, payload, opcode):
        n, mask = len(payload), os.urandom(4)
        hdr = bytes([0x80 | opcode])
        if n < 126:
            hdr += bytes([0x80 | n])
        elif n < 65536:
            hdr += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            hdr += bytes([0x80 | 127]) + struct.pack(">Q", n)
        masked = bytes(b ^ mask[i & 3] for i, b in enumerate(payload))
        self.s.sendall(hdr + mask + masked)

    def _read(self, n):
        while len(self.rest) < n:
            chunk = self.s.recv(65536)
            if not chunk:
                raise ConnectionError("closed")
            self.rest += chunk
        out, self.rest = self.rest[:n], self.rest[n:]
        return out

    def recv(self):
        b0, b1 = self._read(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", self._read(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", self._read(8))[0]
        return b0 & 0x0F, self._read(n)

    def close(self):
        try:
            self.send(struct.pack(">H", 1000), 8)
        except OSError:
            pass
        self.s.close()


def stream_figure(port, actor, seconds, encoding):
    ws = WS(port)
    if ws.status != 101:
        ws.s.close()
        return None, f"GET /v1/stream answered {ws.status or 'nothing'}, not 101"
    ws.close()
    frames = [struct.pack("<%df" % (3 * len(p)), *[c for j in p for c in j]) for p in actor]
    texts = [json.dumps({"type": "frame", "pose": p}).encode() for p in actor]
    per_frame, sessions = [], 0
    end = time.perf_counter() + seconds
    while sessions < 5 or time.perf_counter() < end:
        ws = WS(port)
        ws.send(json.dumps({"type": "start", "model": "hh8", "encoding": encoding}).encode(), 1)
        op, msg = ws.recv()
        if json.loads(msg).get("type") != "ready":
            ws.close()
            return None, f"start refused: {msg[:200]!r}"
        for t in range(len(actor)):
            t0 = time.perf_counter()
            if encoding == "f32":
                ws.send(frames[t], 2)
            else:
                ws.send(texts[t], 1)
            op, msg = ws.recv()
            dt = time.perf_counter() - t0
            if op == 1 and json.loads(msg).get("type") == "error":
                ws.close()
                return None, f"frame refused: {msg[:200]!r}"
            if sessions:  # session 0 warms up
                per_frame.append(dt)
        ws.send(b'{"type":"end"}', 1)
        ws.recv()
        ws.close()
        sessions += 1
    return per_frame, sessions


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reactd", default=os.path.join(REPO, "build", "reactd"))
    ap.add_argument("--model", required=True)
    ap.add_argument("--connections", type=int, default=16)
    ap.add_argument("--seconds", type=float, default=5)
    ap.add_argument("--threads", type=int, default=CORES)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--reactd-arg", action="append", default=[],
                    help="one more reactd flag, e.g. --reactd-arg=--precision=bf16 (repeatable)")
    ap.add_argument("--user-env", action="store_true",
                    help="leave OPENBLAS_NUM_THREADS as the environment has it")
    args = ap.parse_args()
    if not os.access(args.reactd, os.X_OK):
        emit("daemon_react", args.threads, os.getloadavg()[0], skipped=f"{args.reactd} not built")
        return
    models = tempfile.mkdtemp(prefix="reactd-bench-models-")
    shutil.copy(args.model, os.path.join(models, "hh8.safetensors"))
    actor = make_actor(args.frames)
    body = json.dumps({"model": "hh8", "actor": actor})
    try:
        d = Daemon(args.reactd, models, args.threads, args.reactd_arg, args.user_env)
    except SystemExit:
        shutil.rmtree(models, ignore_errors=True)
        raise
    try:
        c = http.client.HTTPConnection("127.0.0.1", d.port, timeout=30)
        c.request("POST", "/v1/react", body, {"Content-Type": "application/json"})
        r = c.getresponse()
        r.read()
        c.close()
        if r.status != 200:
            raise SystemExit(f"POST /v1/react answered {r.status}")
        load = os.getloadavg()[0]
        wrk_threads = max(1, min(2, CORES))
        if shutil.which("wrk"):
            res = run_wrk(d.port, body, args.connections, int(args.seconds), wrk_threads)
            res["wrk_threads"] = wrk_threads
        else:
            res = run_python_client(d.port, body, args.connections, args.seconds)
        emit("daemon_react", args.threads, load, T=args.frames, connections=args.connections,
             reactd_args=" ".join(args.reactd_arg), user_env=args.user_env,
             seconds=args.seconds, body_bytes=len(body), unit="req/s", **res)
        for enc in ("f32", "json"):
            load = os.getloadavg()[0]
            per_frame, info = stream_figure(d.port, actor, min(args.seconds, 2.0), enc)
            if per_frame is None:
                emit("daemon_stream", 1, load, skipped=info)
                break
            emit("daemon_stream", 1, load, T=args.frames, encoding=enc, sessions=info,
                 us_per_frame_median=quantile(per_frame, .5) * 1e6,
                 us_per_frame_p99=quantile(per_frame, .99) * 1e6, unit="us/frame",
                 note="round trip of one frame over a live WebSocket session, loopback")
    finally:
        d.stop()
        shutil.rmtree(models, ignore_errors=True)


if __name__ == "__main__":
    main()
