"""GET /v1/stream: WebSocket sessions of online reactions (proto/streaming.md,
issue #6).

Parity of the streamed reaction with `reactgan infer --causal`, text and
binary (f32) poses, the protocol errors with their close codes (a raw-socket
client writes the malformed frames), limits, the API key and origin checks
at the upgrade, drain, reload under a running session, and a load of 64
concurrent sessions at 30 frames per second.  REACTD_BIN=build-asan/reactd
runs it on the sanitizer build; REACT_STREAM_LOAD_SECONDS shortens the load
test there."""
import asyncio
import base64
import hashlib
import json
import os
import re
import signal
import socket
import statistics
import struct
import subprocess
import sys
import time

import pytest
import requests
import websockets

from reactd_testlib import (BLAS_ENVS, actor, copy_models, make_model, pose, reactd_bin,
                            reactgan_for_daemon)

GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"
KEY = base64.b64encode(b"0123456789abcdef").decode()
LOAD_SECONDS = float(os.environ.get("REACT_STREAM_LOAD_SECONDS", "10"))
TIMEOUT = 30


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def flat(p):
    return [c for j in p for c in j]


def pack(p):
    v = flat(p)
    return struct.pack("<%df" % len(v), *v)


def unpack(b):
    v = struct.unpack("<%df" % (len(b) // 4), b)
    return [list(v[i:i + 3]) for i in range(0, len(v), 3)]


def metric(d, name):
    text = requests.get(d.url("/metrics"), timeout=TIMEOUT).text
    m = re.search(r"^%s (\S+)$" % re.escape(name), text, re.M)
    return float(m.group(1)) if m else None


def wait_sessions(d, n=0, timeout=10):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if metric(d, "reactd_stream_sessions_active") == n:
            return
        time.sleep(0.05)
    raise AssertionError(f"reactd_stream_sessions_active is "
                         f"{metric(d, 'reactd_stream_sessions_active')}, expected {n}")


# ---- a raw client, for what a real client would never send -------------------------


class Raw:
    def __init__(self, port):
        self.s = socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT)
        self.buf = b""

    def _read(self):
        data = self.s.recv(65536)
        if not data:
            raise EOFError
        self.buf += data

    def http(self, path="/v1/stream", key=KEY, version="13", headers=None, method="GET",
             upgrade="websocket", connection="Upgrade"):
        h = {"Host": "127.0.0.1", "Upgrade": upgrade, "Connection": connection,
             "Sec-WebSocket-Version": version, "Sec-WebSocket-Key": key, **(headers or {})}
        lines = [f"{method} {path} HTTP/1.1"] + [f"{k}: {v}" for k, v in h.items() if v is not None]
        self.s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        while b"\r\n\r\n" not in self.buf:
            self._read()
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        first, *rest = head.decode().split("\r\n")
        status = int(first.split()[1])
        hdrs = {k.lower(): v.strip() for k, v in (r.split(":", 1) for r in rest)}
        body = b""
        if status != 101:
            n = int(hdrs.get("content-length", "0"))
            while len(self.buf) < n:
                self._read()
            body, self.buf = self.buf[:n], self.buf[n:]
        self.status, self.headers, self.body = status, hdrs, body
        return self

    def open(self, **kw):
        self.http(**kw)
        assert self.status == 101, (self.status, self.body)
        want = base64.b64encode(hashlib.sha1((KEY + GUID).encode()).digest()).decode()
        assert self.headers["sec-websocket-accept"] == want
        return self

    def frame(self, opcode, payload=b"", fin=True, mask=True, rsv=0, length=None):
        if isinstance(payload, str):
            payload = payload.encode()
        n = len(payload) if length is None else length
        b0 = (0x80 if fin else 0) | rsv << 4 | opcode
        mbit = 0x80 if mask else 0
        if n < 126:
            hdr = struct.pack("!BB", b0, mbit | n)
        elif n < 65536:
            hdr = struct.pack("!BBH", b0, mbit | 126, n)
        else:
            hdr = struct.pack("!BBQ", b0, mbit | 127, n)
        if mask:
            key = os.urandom(4)
            payload = bytes(c ^ key[i % 4] for i, c in enumerate(payload))
            hdr += key
        self.s.sendall(hdr + payload)

    def text(self, obj, **kw):
        self.frame(1, obj if isinstance(obj, (str, bytes)) else json.dumps(obj), **kw)

    def binary(self, data, **kw):
        self.frame(2, data, **kw)

    def recv(self):
        """One server frame: (opcode, payload); the server never masks or fragments."""
        while True:
            if len(self.buf) >= 2:
                b0, b1 = self.buf[0], self.buf[1]
                assert b1 & 0x80 == 0, "a server frame must not be masked"
                n, off = b1 & 0x7F, 2
                if n == 126 and len(self.buf) >= 4:
                    n, off = struct.unpack("!H", self.buf[2:4])[0], 4
                elif n == 127 and len(self.buf) >= 10:
                    n, off = struct.unpack("!Q", self.buf[2:10])[0], 10
                if (n < 126 or off > 2) and len(self.buf) >= off + n:
                    assert b0 & 0x80, "the server does not fragment"
                    p, self.buf = self.buf[off:off + n], self.buf[off + n:]
                    return b0 & 0x0F, p
            self._read()

    def json(self):
        op, p = self.recv()
        assert op == 1, (op, p)
        return json.loads(p)

    def error(self, status=400):
        m = self.json()
        assert m["type"] == "error" and set(m) == {"type", "error"}, m
        e = m["error"]
        assert e["code"] == status and set(e) == {"code", "type", "message"}, m
        return e["message"]

    def closed(self):
        """The server's Close: (code, reason); then the server ends the TCP connection."""
        op, p = self.recv()
        assert op == 8, (op, p)
        code = struct.unpack("!H", p[:2])[0] if len(p) >= 2 else None
        self.frame(8, p[:2])
        self.s.settimeout(5)
        try:
            while self.s.recv(65536):
                pass
        except ConnectionResetError:
            pass
        return code, p[2:].decode()

    def start(self, model="hh8-online", **extra):
        msg = {"type": "start", "model": model, **extra}
        if model == "hh8-online" and "reactor_start" not in extra:
            msg["reactor_start"] = pose(8, seed=99)
        self.text(msg)
        r = self.json()
        assert r["type"] == "ready", r
        return r

    def close(self):
        self.s.close()


# ---- fixtures -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sd(start_daemon, models_dir):
    """The module's daemon: the three small models, room for the load test."""
    return start_daemon(["--models", models_dir, "--threads", "4", "--max-sessions", "64"])


def uri(d, q=""):
    return f"ws://127.0.0.1:{d.port}/v1/stream{q}"


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 300))


def start_msg(model, **kw):
    m = {"type": "start", "model": model, **kw}
    if model == "hh8-online":
        m["reactor_start"] = pose(8, seed=99)
    return m


async def stream_text(d, model, frames, ret=("attention",)):
    async with websockets.connect(uri(d)) as ws:
        await ws.send(json.dumps(start_msg(model, **({"return": list(ret)} if ret else {}))))
        ready = json.loads(await ws.recv())
        out = []
        for p in frames:
            await ws.send(json.dumps({"type": "frame", "pose": p}))
            out.append(json.loads(await ws.recv()))
        await ws.send(json.dumps({"type": "end"}))
        summary = json.loads(await ws.recv())
        with pytest.raises(websockets.ConnectionClosedOK):
            await ws.recv()
        assert ws.close_code == 1000
        return ready, out, summary


async def stream_binary(d, model, frames):
    async with websockets.connect(uri(d)) as ws:
        await ws.send(json.dumps(start_msg(model, encoding="f32")))
        ready = json.loads(await ws.recv())
        assert ready["encoding"] == "f32"
        out = []
        for p in frames:
            await ws.send(pack(p))
            b = await ws.recv()
            assert isinstance(b, bytes) and len(b) == 4 * 3 * ready["joints"]
            out.append(unpack(b))
        await ws.send(json.dumps({"type": "end"}))
        summary = json.loads(await ws.recv())
        return out, summary


def reactgan_infer(models_dir, model, request, tmp_path, causal=True):
    path = os.path.join(str(models_dir), model + ".safetensors")
    req = tmp_path / "req.json"
    req.write_text(json.dumps(request))
    p = subprocess.run([reactgan_for_daemon(), "infer", "-m", path, "-i", str(req)] +
                       (["--causal"] if causal else []), capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def close_all(a, b, tol):
    fa, fb = flat(a) if isinstance(a[0], list) else a, flat(b) if isinstance(b[0], list) else b
    assert len(fa) == len(fb)
    return all(abs(x - y) <= tol for x, y in zip(fa, fb))


# ---- handshake ------------------------------------------------------------------------


def test_handshake(sd):
    r = Raw(sd.port).open()
    assert r.headers["upgrade"].lower() == "websocket"
    assert "upgrade" in r.headers["connection"].lower()
    assert "sec-websocket-protocol" not in r.headers
    assert "sec-websocket-extensions" not in r.headers
    r.close()
    # offered extensions (permessage-deflate) and subprotocols are ignored
    r = Raw(sd.port).open(headers={"Sec-WebSocket-Extensions": "permessage-deflate",
                                   "Sec-WebSocket-Protocol": "chat"})
    assert "sec-websocket-extensions" not in r.headers
    r.start()
    r.close()

    r = Raw(sd.port).http(version="8")
    assert r.status == 426 and r.headers["sec-websocket-version"] == "13"
    assert json.loads(r.body)["error"]["code"] == 426
    r = Raw(sd.port).http(version=None)
    assert r.status == 426
    for kw in ({"key": "c2hvcnQ="}, {"key": None}, {"key": "not base64 at all!!!!!!!"},
               {"upgrade": None}, {"connection": "keep-alive"}):
        r = Raw(sd.port).http(**kw)
        assert r.status == 400, (kw, r.status)
        e = json.loads(r.body)["error"]
        assert e["code"] == 400 and e["type"] == "invalid_request"
    r = Raw(sd.port).http(connection="keep-alive, Upgrade")
    assert r.status == 101
    r = Raw(sd.port).http(method="POST")
    assert r.status == 405
    # a plain GET is not an upgrade
    r = requests.get(sd.url("/v1/stream"), timeout=TIMEOUT)
    assert r.status_code in (400, 426)


# ---- parity ---------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["hh8-online", "hh8"])
def test_parity_with_reactgan_infer(sd, models_dir, tmp_path, model):
    seq = actor(40, 8, seed=7)
    ready, out, summary = run(stream_text(sd, model, seq))
    assert ready["model"] == model and ready["joints"] == 8 and ready["fps"] == 30
    assert ready["encoding"] == "json" and ready["max_frames"] == 1024
    assert re.fullmatch(r"[0-9a-f]{16}", ready["session"])
    req = {"model": model, "actor": seq, "return": ["classes", "attention"]}
    if model == "hh8-online":
        req["reactor_start"] = pose(8, seed=99)
    want = reactgan_infer(models_dir, model, req, tmp_path)
    assert [m["type"] for m in out] == ["reaction"] * 40
    assert [m["t"] for m in out] == list(range(40))
    for t, m in enumerate(out):
        assert close_all(m["pose"], want["reaction"][t], 1e-5), t
        att = m["attention"]
        assert len(att) == t + 1 and abs(sum(att) - 1) < 1e-5
        assert close_all(att, want["attention"][t][:t + 1], 1e-5), t
        assert all(abs(x) < 1e-6 for x in want["attention"][t][t + 1:])
    assert summary["type"] == "summary" and summary["frames"] == 40
    assert summary["classes"]["labels"] == want["classes"]["labels"]
    assert close_all(summary["classes"]["probabilities"], want["classes"]["probabilities"], 1e-5)
    assert summary["classes"]["predicted"] == want["classes"]["predicted"]
    assert abs(summary["realism"] - want["realism"]) < 1e-5

    # binary poses give the same numbers, to float32 rounding
    bout, bsum = run(stream_binary(sd, model, seq))
    for t in range(40):
        assert flat(bout[t]) == [f32(x) for x in flat(out[t]["pose"])], t
    # the binary session's input is the f32 rounding of the text one: same model state
    # only when the text poses are exact float32 values; compare loosely for the summary
    assert close_all(bsum["classes"]["probabilities"], summary["classes"]["probabilities"], 1e-5)


def test_preroll_model(start_daemon, tmp_path):
    """A zero-start model with a pre-roll (`reactgan set --preroll 3`): the
    model list says so, and a streamed session gives `reactgan infer`'s reaction,
    attention rows (the pre-roll folded into frame 0) and classes; the same
    weights without it react otherwise."""
    d = tmp_path / "models"
    d.mkdir()
    plain = make_model(d / "plain.safetensors", "--skeleton", "hh8", seed=4)
    p = subprocess.run([reactgan_for_daemon(), "set", "--model", plain, "--preroll", "3",
                        "-o", str(d / "settled.safetensors")], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0, p.stderr
    daemon = start_daemon(["--models", str(d)])
    models = {m["name"]: m for m in requests.get(daemon.url("/v1/models"), timeout=TIMEOUT).json()["models"]}
    assert models["settled"]["preroll"] == 3 and models["plain"]["preroll"] == 0
    seq = actor(30, 8, seed=8)
    req = {"model": "settled", "actor": seq, "return": ["classes", "attention"]}
    want = reactgan_infer(d, "settled", req, tmp_path)  # causal, as a stream runs
    other = reactgan_infer(d, "plain", {**req, "model": "plain"}, tmp_path)
    assert not close_all(other["reaction"][0], want["reaction"][0], 1e-3)
    served = requests.post(daemon.url("/v1/react"), json=req, timeout=TIMEOUT).json()
    assert len(served["reaction"]) == 30 and len(served["attention"]) == 30
    ready, out, summary = run(stream_text(daemon, "settled", seq))
    assert [m["t"] for m in out] == list(range(30))
    for t, m in enumerate(out):
        assert close_all(m["pose"], want["reaction"][t], 1e-5), t
        assert len(m["attention"]) == t + 1 and abs(sum(m["attention"]) - 1) < 1e-5
        assert close_all(m["attention"], want["attention"][t][:t + 1], 1e-5), t
    assert summary["frames"] == 30
    assert close_all(summary["classes"]["probabilities"], want["classes"]["probabilities"], 1e-5)


# ---- a real client ------------------------------------------------------------------------


def test_client_session_text_binary_ping(sd):
    async def go():
        async with websockets.connect(uri(sd)) as ws:
            pong = await ws.ping(b"hello")
            await asyncio.wait_for(pong, 5)
            await ws.send(json.dumps({"type": "start"}))  # the default model
            ready = json.loads(await ws.recv())
            assert ready["model"] == "hh8" and ready["encoding"] == "json"
            assert "attention" not in ready
            for t, p in enumerate(actor(5, 8, seed=3)):
                await ws.send(json.dumps({"type": "frame", "pose": p}))
                m = json.loads(await ws.recv())
                assert m["type"] == "reaction" and m["t"] == t and "attention" not in m
                assert len(m["pose"]) == 8
            await ws.send(json.dumps({"type": "end"}))
            s = json.loads(await ws.recv())
            assert s["frames"] == 5 and 0 < s["realism"] < 1
        async with websockets.connect(uri(sd)) as ws:
            await ws.send(json.dumps(start_msg("hh8-online", encoding="f32")))
            assert json.loads(await ws.recv())["encoding"] == "f32"
            seq = actor(4, 8, seed=4)
            await ws.send(pack(seq[0]))
            assert isinstance(await ws.recv(), bytes)
            # a text frame is still fine in f32 mode, answered in text
            await ws.send(json.dumps({"type": "frame", "pose": seq[1]}))
            m = json.loads(await ws.recv())
            assert m["type"] == "reaction" and m["t"] == 1
            await ws.send(pack(seq[2])[:-4])
            e = json.loads(await ws.recv())
            assert e["error"]["message"] == ("binary frame: 92 bytes, expected 96 "
                                             "(8 joints x 3 float32)")
            await ws.send(struct.pack("<24f", *([float("nan")] + flat(seq[2])[1:])))
            e = json.loads(await ws.recv())
            assert e["error"]["code"] == 400 and "not a finite number" in e["error"]["message"]
            await ws.send(pack(seq[3]))
            assert isinstance(await ws.recv(), bytes)
            await ws.send(json.dumps({"type": "end"}))
            assert json.loads(await ws.recv())["frames"] == 3
    run(go())


def test_bad_messages(sd):
    r = Raw(sd.port).open()
    r.text("not json")
    assert r.error() == "message: not valid JSON near byte 0"
    r.text("[1,2]")
    assert "expected a JSON object" in r.error()
    r.text({"type": "dance"})
    assert r.error() == 'type: unknown message type "dance" (expected start, frame or end)'
    r.text({"pose": []})
    assert r.error().startswith("type: missing")
    r.text({"type": 3})
    assert r.error().startswith("type: expected a string")
    r.text({"type": "frame", "pose": pose()})
    assert "send {\"type\":\"start\"} first" in r.error()
    r.text({"type": "end"})
    assert r.error() == "end: the session has not started"
    # bad starts; the client may try again
    r.text({"type": "start", "model": "nope"})
    assert r.error(404) == 'model: unknown model "nope"'
    r.text({"type": "start", "model": "hh8-online"})
    assert r.error() == "reactor_start: required by this model"
    r.text({"type": "start", "model": "hh8", "reactor_start": pose()})
    assert r.error() == "reactor_start: not accepted by this model"
    r.text({"type": "start", "model": "hh8", "encoding": "f16"})
    assert r.error() == 'encoding: expected "json" or "f32", got "f16"'
    r.text({"type": "start", "model": "hh8", "encoding": "f32", "return": ["attention"]})
    assert "attention" in r.error()
    r.text({"type": "start", "model": "hh8", "return": ["bogus"]})
    assert "return[0]" in r.error()
    r.text({"type": "start", "model": "hh8-online", "reactor_start": pose()[:7]})
    assert r.error() == "reactor_start: expected 8 joints, got 7"
    r.start("hh8-online")
    r.text({"type": "start", "model": "hh8"})
    assert r.error().startswith("start: the session has already started")
    # bad poses: no t is taken
    r.text({"type": "frame", "pose": [[0, 1.1, 0]]})
    assert r.error() == "pose: expected 8 joints, got 1"
    r.text({"type": "frame"})
    assert r.error() == "pose: missing, expected a list of 8 joints"
    bad = pose()
    bad[3] = [0, 1]
    r.text({"type": "frame", "pose": bad})
    assert r.error() == "pose[3]: expected 3 numbers, got 2"
    r.text('{"type":"frame","pose":[[NaN,1,0]]}')
    assert r.error() == "message: not valid JSON near byte 25: NaN and Infinity are not JSON " \
        "numbers (every number must be finite)"
    r.text('{"type":"frame","type":"end"}')
    assert r.error() == "type: duplicate key"
    big = pose()
    r.text(json.dumps({"type": "frame", "pose": big}).replace(str(big[2][1]), "1e999", 1))
    assert r.error() == "pose[2][1]: not a finite number"
    r.text({"type": "frame", "pose": [[0, 0, 0]] * 8})  # degenerate first pose
    assert r.error()
    r.binary(pack(pose()))  # binary outside f32 mode: fatal
    assert r.closed()[0] == 1003
    r.close()

    r = Raw(sd.port).open()
    r.start("hh8-online")
    r.text({"type": "frame", "pose": pose()})
    m = r.json()
    assert m["type"] == "reaction" and m["t"] == 0  # the refused frames took no t
    r.text({"type": "end"})
    assert r.json()["type"] == "summary"
    assert r.closed()[0] == 1000
    r.close()

    r = Raw(sd.port).open()  # end with no frame: error, then 1000
    r.start("hh8")
    r.text({"type": "end"})
    assert r.error() == "end: no frames in this session, so no summary"
    assert r.closed()[0] == 1000
    r.close()


def test_framing_errors(sd):
    cases = [
        (lambda r: r.text({"type": "end"}, mask=False), 1002, "masked"),
        (lambda r: r.frame(1, b"{}", rsv=4), 1002, "RSV"),
        (lambda r: r.frame(3, b"x"), 1002, "opcode"),
        (lambda r: r.frame(9, b"x", fin=False), 1002, None),
        (lambda r: r.frame(0, b"x"), 1002, None),
        (lambda r: r.frame(1, b"\xc3\x28"), 1007, None),
        (lambda r: r.frame(1, b"", length=70000), 1009, None),  # judged from the header
        (lambda r: (r.frame(1, b"[" * 40000, fin=False), r.frame(0, b"[" * 40000)), 1009, None),
        (lambda r: r.frame(8, b"\x03\xe8"[:1]), 1002, None),
    ]
    for send, code, word in cases:
        r = Raw(sd.port).open()
        send(r)
        got, reason = r.closed()
        assert got == code, (code, got, reason)
        if word:
            assert word in reason, reason
        r.close()


def test_fragments_ping_close(sd):
    r = Raw(sd.port).open()
    msg = json.dumps(start_msg("hh8-online", **{"return": ["attention"]})).encode()
    r.frame(1, msg[:10], fin=False)
    r.frame(9, b"between")  # a ping between fragments
    assert r.recv() == (10, b"between")
    r.frame(0, msg[10:20], fin=False)
    r.frame(10, b"unsolicited pong")  # ignored
    r.frame(0, msg[20:])
    assert r.json()["type"] == "ready"
    r.frame(9, b"")
    assert r.recv() == (10, b"")
    r.text({"type": "frame", "pose": pose()})
    assert r.json()["t"] == 0
    r.frame(8, struct.pack("!H", 4000) + b"bye")  # the client closes: echoed
    op, p = r.recv()
    assert op == 8 and struct.unpack("!H", p[:2])[0] == 4000
    r.close()
    r = Raw(sd.port).open()
    r.frame(8, b"")  # no code: none echoed
    assert r.recv() == (8, b"")
    r.close()
    # pipelined frames are all answered, in order
    r = Raw(sd.port).open()
    r.start("hh8-online")
    for p in actor(10, 8, seed=11):
        r.text({"type": "frame", "pose": p})
    assert [r.json()["t"] for _ in range(10)] == list(range(10))
    r.close()


def test_abrupt_disconnects(sd):
    wait_sessions(sd, 0)
    before = metric(sd, 'reactd_stream_sessions_total{outcome="disconnected"}')
    raws = []
    for i in range(6):
        r = Raw(sd.port).open()
        if i % 3 >= 1:
            r.start("hh8-online")
            r.text({"type": "frame", "pose": pose()})
        if i % 3 == 2:
            r.frame(1, b'{"type":', fin=False)  # mid-message
            r.frame(1, b"", length=1000)  # mid-frame: a header and no payload
        raws.append(r)
    wait_sessions(sd, 6)
    for i, r in enumerate(raws):
        if i % 2:  # a reset rather than a FIN
            r.s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        r.close()
    # a handshake that never completes holds nothing either
    s = socket.create_connection(("127.0.0.1", sd.port))
    s.sendall(b"GET /v1/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n")
    s.close()
    wait_sessions(sd, 0)
    after = metric(sd, 'reactd_stream_sessions_total{outcome="disconnected"}')
    assert after - before == 6
    assert metric(sd, "reactd_stream_frames_total") > 0
    text = requests.get(sd.url("/metrics"), timeout=TIMEOUT).text
    assert "reactd_stream_frame_duration_seconds_count" in text


# ---- limits, key, origin -----------------------------------------------------------------


def test_session_limit(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir, "--max-sessions", "2"])
    a, b = Raw(d.port).open(), Raw(d.port).open()
    r = Raw(d.port).http()
    assert r.status == 503
    e = json.loads(r.body)["error"]
    assert e == {"code": 503, "type": "overloaded",
                 "message": "server: 2 streaming sessions open, the limit; retry later"}
    # plain HTTP is not held back by the sessions
    assert requests.get(d.url("/healthz"), timeout=TIMEOUT).status_code == 200
    a.frame(8, struct.pack("!H", 1000))
    assert a.recv()[0] == 8
    a.close()
    wait_sessions(d, 1)
    c = Raw(d.port).open()
    c.start("hh8")
    b.close()
    c.close()
    wait_sessions(d, 0)


def test_api_key_and_origin(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir, "--api-key", "s3cret",
                      "--cors-origin", "http://ok.example, http://also.example"])
    r = Raw(d.port).http()
    assert r.status == 401 and json.loads(r.body)["error"]["type"] == "unauthorized"
    r = Raw(d.port).http(headers={"Authorization": "Bearer nope"})
    assert r.status == 401
    r = Raw(d.port).http(path="/v1/stream?api_key=nope")
    assert r.status == 401
    Raw(d.port).open(headers={"Authorization": "Bearer s3cret"}).start("hh8")
    Raw(d.port).open(path="/v1/stream?api_key=s3cret").start("hh8")
    Raw(d.port).open(path="/v1/stream?api_key=s3cret",
                     headers={"Origin": "http://also.example"}).start("hh8")
    r = Raw(d.port).http(path="/v1/stream?api_key=s3cret", headers={"Origin": "http://evil.example"})
    assert r.status == 403
    assert json.loads(r.body)["error"]["message"] == 'origin: "http://evil.example" is not allowed'
    # the query key is for /v1/stream only
    assert requests.get(d.url("/v1/models?api_key=s3cret"), timeout=TIMEOUT).status_code == 401

    async def go():
        async with websockets.connect(uri(d), extra_headers={"Authorization": "Bearer s3cret"},
                                      origin="http://ok.example") as ws:
            await ws.send(json.dumps({"type": "start"}))
            assert json.loads(await ws.recv())["type"] == "ready"
    run(go())


def test_frame_limit_and_idle(start_daemon, models_dir):
    d = start_daemon(["--models", models_dir, "--max-frames", "5", "--timeout", "1",
                      "--stream-idle-timeout", "2"])
    r = Raw(d.port).open()
    assert r.start("hh8-online")["max_frames"] == 5
    for t, p in enumerate(actor(5, 8, seed=1)):
        r.text({"type": "frame", "pose": p})
        assert r.json()["t"] == t
    r.text({"type": "frame", "pose": pose()})
    assert r.error(413) == "stream: the session's limit of 5 frames is reached"
    assert r.closed()[0] == 1008
    r.close()
    # pings keep a session alive past --timeout (HTTP's) and under the idle limit
    r = Raw(d.port).open()
    r.start("hh8")
    for _ in range(4):
        time.sleep(0.8)
        r.frame(9, b"k")
        assert r.recv() == (10, b"k")
    t0 = time.time()
    code, reason = r.closed()
    assert code == 1008 and reason == "idle timeout" and 1.5 < time.time() - t0 < 15
    r.close()
    wait_sessions(d, 0)
    assert metric(d, 'reactd_stream_sessions_total{outcome="idle_timeout"}') == 1
    assert metric(d, 'reactd_stream_sessions_total{outcome="frame_limit"}') == 1


@pytest.mark.parametrize("blas", list(BLAS_ENVS))
def test_drain(start_daemon, models_dir, blas):
    d = start_daemon(["--models", models_dir], env=BLAS_ENVS[blas])
    raws = [Raw(d.port).open() for _ in range(3)]
    raws[0].start("hh8-online")
    raws[0].text({"type": "frame", "pose": pose()})
    assert raws[0].json()["t"] == 0
    raws[1].start("hh8")
    wait_sessions(d, 3)
    d.signal(signal.SIGTERM)
    for r in raws:
        assert r.error(503) == "server: shutting down"
        assert r.closed()[0] == 1001
        r.close()
    assert d.wait(30) == 0
    d.check()
    assert "streaming sessions" in d.log()


@pytest.mark.parametrize("blas", list(BLAS_ENVS))
def test_reload_keeps_the_session_model(start_daemon, models_dir, tmp_path, blas):
    md = copy_models(models_dir, tmp_path / "models")
    d = start_daemon(["--models", md], env=BLAS_ENVS[blas])
    seq = actor(12, 8, seed=21)
    _, ref, _ = run(stream_text(d, "hh8-online", seq, ret=()))
    r = Raw(d.port).open()
    r.start("hh8-online")
    got = []
    for p in seq[:6]:
        r.text({"type": "frame", "pose": p})
        got.append(r.json()["pose"])
    make_model(os.path.join(md, "hh8-online.safetensors.tmp"), "--skeleton", "hh8", "--causal",
               "--start", "seeded", seed=77)
    os.replace(os.path.join(md, "hh8-online.safetensors.tmp"),
               os.path.join(md, "hh8-online.safetensors"))
    d.signal(signal.SIGHUP)
    deadline = time.time() + 30
    while "model hh8-online: reloaded" not in d.log():
        assert time.time() < deadline, d.log()
        time.sleep(0.05)
    for p in seq[6:]:
        r.text({"type": "frame", "pose": p})
        got.append(r.json()["pose"])
    assert got == [m["pose"] for m in ref]  # the old version, to the bit
    r.close()
    _, new, _ = run(stream_text(d, "hh8-online", seq, ret=()))
    assert [m["pose"] for m in new] != got  # a new session gets the new version


# ---- load --------------------------------------------------------------------------------


def reference(d, seq):
    """A single session's answers for one actor, in f32, pipelined."""
    r = Raw(d.port).open()
    r.start("hh8-online", encoding="f32")
    r.s.sendall(b"")
    for p in seq:
        r.binary(pack(p))
    out = []
    for _ in seq:
        op, b = r.recv()
        assert op == 2
        out.append(b)
    r.close()
    return out


def test_load_64_sessions(sd):
    wait_sessions(sd, 0)
    n_sessions, fps = 64, 30
    frames = max(int(LOAD_SECONDS * fps), 10)
    actors = [actor(frames, 8, seed=1000 + i) for i in range(n_sessions)]
    refs = [reference(sd, a) for a in actors]
    assert len({r[5] for r in refs}) == n_sessions  # the actors are told apart
    lat = []

    async def one(i):
        binary = i % 2 == 1
        async with websockets.connect(uri(sd), max_queue=None) as ws:
            await ws.send(json.dumps(start_msg("hh8-online", encoding="f32" if binary else "json")))
            assert json.loads(await ws.recv())["type"] == "ready"
            t0 = time.perf_counter()
            for t, p in enumerate(actors[i]):
                ts = time.perf_counter()
                if binary:
                    await ws.send(pack(p))
                    b = await ws.recv()
                    assert b == refs[i][t], (i, t)
                else:
                    await ws.send(json.dumps({"type": "frame", "pose": p}))
                    m = json.loads(await ws.recv())
                    assert m["t"] == t, (i, t, m)
                    assert [f32(x) for x in flat(m["pose"])] == list(
                        struct.unpack("<24f", refs[i][t])), (i, t)
                lat.append(time.perf_counter() - ts)
                delay = t0 + (t + 1) / fps - time.perf_counter()
                if delay > 0:
                    await asyncio.sleep(delay)
            await ws.send(json.dumps({"type": "end"}))
            s = json.loads(await ws.recv())
            assert s["frames"] == frames
            return time.perf_counter() - t0

    async def all_():
        return await asyncio.gather(*(one(i) for i in range(n_sessions)))
    f0 = metric(sd, "reactd_stream_frames_total")
    durations = run(all_())
    assert len(lat) == n_sessions * frames
    assert metric(sd, "reactd_stream_frames_total") - f0 == n_sessions * frames
    lat.sort()
    med, p99 = statistics.median(lat), lat[int(0.99 * len(lat))]
    print(f"\nstream load: {n_sessions} sessions x {frames} frames at {fps} fps: "
          f"per-frame round trip median {med * 1e3:.2f} ms, p99 {p99 * 1e3:.2f} ms, "
          f"longest session {max(durations):.2f} s (nominal {frames / fps:.2f} s)",
          file=sys.stderr)
    # none starved: the slowest session took about as long as the typical
    # one (relative, not a wall-clock limit: a slow machine slows them all)
    assert max(durations) < 2 * statistics.median(durations) + 2, sorted(durations)
    wait_sessions(sd, 0)


def test_long_session_in_lockstep(sd, models_dir, tmp_path):
    """300 frames in one session, each sent once the previous one is answered:
    one reaction per frame, in order, equal to `reactgan infer --causal` on the
    whole sequence (the session's state carried over 300 steps), a summary of
    300 frames, and 300 frames counted by /metrics.  The round trip is printed
    for information only: timing is `make bench`'s business, not a test's."""
    wait_sessions(sd, 0)
    f0 = metric(sd, "reactd_stream_frames_total")
    seq = actor(300, 8, seed=5)
    r = Raw(sd.port).open()
    r.start("hh8-online")
    out, lat = [], []
    for p in seq:
        ts = time.perf_counter()
        r.text({"type": "frame", "pose": p})
        out.append(r.json())
        lat.append(time.perf_counter() - ts)
    r.text({"type": "end"})
    summary = r.json()
    r.close()
    assert [m["type"] for m in out] == ["reaction"] * 300
    assert [m["t"] for m in out] == list(range(300))
    want = reactgan_infer(models_dir, "hh8-online", {"model": "hh8-online", "actor": seq,
                                                      "reactor_start": pose(8, seed=99)}, tmp_path)
    for t, m in enumerate(out):
        assert close_all(m["pose"], want["reaction"][t], 1e-5), t
    assert summary["type"] == "summary" and summary["frames"] == 300, summary
    wait_sessions(sd, 0)
    assert metric(sd, "reactd_stream_frames_total") - f0 == 300
    lat.sort()
    print(f"\nstream one session: 300 frames, round trip median "
          f"{statistics.median(lat) * 1e3:.3f} ms, p99 {lat[int(0.99 * len(lat))] * 1e3:.3f} ms",
          file=sys.stderr)


# ---- the stock interactive client ------------------------------------------------------------


def test_interactive_client(sd):
    lines = [json.dumps({"type": "start", "model": "hh8-online", "return": ["attention"],
                         "reactor_start": pose(8, seed=99)}),
             json.dumps({"type": "frame", "pose": pose()}),
             json.dumps({"type": "frame", "pose": [[0, 1.1, 0]]}),
             json.dumps({"type": "end"})]
    p = subprocess.Popen(["/usr/bin/python3", "-m", "websockets", uri(sd)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    for ln in lines:
        p.stdin.write((ln + "\n").encode())
        p.stdin.flush()
        time.sleep(0.3)
    try:
        out, _ = p.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        p.kill()
        out, _ = p.communicate()
    out = out.decode("utf-8", "replace")
    assert '< {"type":"ready"' in out
    assert '< {"type":"reaction","t":0,' in out
    assert '"message":"pose: expected 8 joints, got 1"' in out
    assert '< {"type":"summary","frames":1,' in out
    assert "Connection closed: 1000 (OK)." in out


# ---- issue #12: coordinates out of range, non-finite outputs, message size ------------------


def test_coordinates_out_of_range(sd):
    """A far pose is refused with a named error and the session goes on (a
    first f32 frame of 3.4e38 used to answer NaN and poison the session)."""
    far = pose()
    far[3][1] = 3.4e38
    r = Raw(sd.port).open()
    r.start("hh8", encoding="f32")
    r.binary(pack(far))
    assert r.error() == ("binary frame: value 10 (joint 3, coordinate 1): 3.39999995e+38 is out "
                         "of range, |x| <= 10000")
    r.binary(pack(pose()))
    op, b = r.recv()
    assert op == 2 and all(abs(x) < 100 for x in struct.unpack("<24f", b))
    r.close()
    r = Raw(sd.port).open()
    r.start("hh8")
    r.text({"type": "frame", "pose": far})
    assert r.error() == "pose[3][1]: 3.4e+38 is out of range, |x| <= 10000"
    r.text({"type": "frame", "pose": pose()})
    assert r.json()["t"] == 0
    rs = pose(8, seed=99)
    rs[0][0] = -2e4
    r2 = Raw(sd.port).open()
    r2.text({"type": "start", "model": "hh8-online", "reactor_start": rs})
    assert r2.error() == "reactor_start[0][0]: -20000 is out of range, |x| <= 10000"
    r.close()
    r2.close()


def test_a_message_of_many_values_is_refused(sd):
    r = Raw(sd.port).open()
    r.start("hh8")
    r.text('{"type": "frame", "pose": [' + ",".join(["0"] * 30000) + "]}")
    assert r.error(413).startswith("message: more than ")
    r.text({"type": "frame", "pose": pose()})
    assert r.json()["t"] == 0
    r.close()


def test_non_finite_output_ends_the_session(start_daemon, tmp_path):
    from test_server import huge_weights_model
    huge_weights_model(tmp_path, "hh8-online", ("--skeleton", "hh8", "--causal", "--start",
                                                "seeded"))
    d = start_daemon(["--models", str(tmp_path)])
    for enc in ("json", "f32"):
        r = Raw(d.port).open()
        r.start("hh8-online", encoding=enc)
        if enc == "f32":
            r.binary(pack(pose()))
        else:
            r.text({"type": "frame", "pose": pose()})
        m = r.error(500)
        assert m.startswith("model hh8-online: produced a non-finite number (reaction, value "), m
        assert r.closed()[0] == 1011
        r.close()


def test_memory_after_sessions_end(start_daemon, models_dir):
    """Issue #12: RSS after rounds of concurrent sessions comes back down.
    It used to rise and stay: ended sessions' threads were joined only when
    the next session started (their stacks stayed), and glibc's moving mmap
    threshold put the next round's stream states on the heap.  Normal build
    only (the sanitizers' memory would swamp the figures)."""
    if any(x in reactd_bin() for x in ("asan", "valgrind")):
        pytest.skip("RSS figures on the normal build only")
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(__file__)), "bench"))
    import session_rss
    d = start_daemon(["--models", models_dir, "--max-sessions", "64", "--max-frames", "4096"])
    start = session_rss.rss_mb(d.proc.pid)
    rounds = [session_rss.round_(d.port, d.proc.pid, 64, 5) for _ in range(3)]
    print(f"\nRSS {start} MB at start; with 64 sessions open / after: {rounds}", file=sys.stderr)
    assert rounds[-1][1] - start < 8, (start, rounds)
