#!/usr/bin/env python3
"""reactd_client -- a client of the reactd HTTP API (docs/api.md,
proto/openapi.yaml) and of its WebSocket stream (proto/streaming.md), in
the Python standard library alone: urllib, json, socket.

As a library:

    import reactd_client as rc
    c = rc.Client("http://127.0.0.1:8080")        # api_key="..." when needed
    c.health()                                     # {"status": "ok"}
    ex = c.example("hh8", "waving", frames=40)     # a ready-to-POST body
    r = c.react(ex["actor"], model=ex["model"], want=["classes", "attention"],
                reactor_start=ex.get("reactor_start"))
    r["reaction"], r["classes"]["predicted"], r["attention"]

    with c.stream(model="hh8-online", want=["attention"],
                  reactor_start=ex.get("reactor_start")) as s:
        for pose in ex["actor"]:
            answer = s.step(pose)                  # {"type":"reaction","t":..,"pose":..}
        summary = s.end()

Module-level react(), models(), health(), examples() do the same on a
default Client (REACTD_URL, default http://127.0.0.1:8080; REACTD_API_KEY).

The WebSocket client is written here too (RFC 6455, client side: masked
frames, fragments reassembled, pings answered): Debian 12's
python3-websockets (10.4) has only an asyncio API, and a blocking
step-per-frame client is what a game loop or a script wants.

From the command line:

    reactd_client.py health
    reactd_client.py models
    reactd_client.py examples [--get hh8/waving --frames 40 --output request.json]
    reactd_client.py react --input motion.json|motion.csv --output reaction.json|reaction.csv
                           [--model hh8] [--want classes,attention] [--reactor-start pose.json]
    reactd_client.py stream --input motion.json|motion.csv [--output reaction.csv]
                            [--model hh8-online] [--attention] [--f32]

Every command takes --url (default $REACTD_URL or http://127.0.0.1:8080)
and --api-key (default $REACTD_API_KEY).  CSV motion files hold one frame a
line: J*3 comma-separated numbers x0,y0,z0,x1,... in the model's joint
order; lines that are empty or start with # are skipped.  A JSON input is a
/v1/react request body ({"actor": [...], "reactor_start": [...], "model":
...}) or a bare list of frames.
"""
import argparse
import base64
import hashlib
import json
import os
import socket
import struct
import sys
import urllib.error
import urllib.parse
import urllib.request

DEFAULT_URL = "http://127.0.0.1:8080"
WS_GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"


class ReactdError(Exception):
    """An error answer of reactd: {"error": {"code", "type", "message"}}."""

    def __init__(self, status, type_, message):
        super().__init__(f"{status} {type_}: {message}")
        self.status, self.type, self.message = status, type_, message


def _error_from(status, body):
    try:
        e = json.loads(body)["error"]
        return ReactdError(e.get("code", status), e.get("type", "error"), e.get("message", ""))
    except (ValueError, KeyError, TypeError):
        text = body.decode("utf-8", "replace") if isinstance(body, bytes) else str(body)
        return ReactdError(status, "http_error", text.strip()[:200])


class Client:
    """One reactd server.  Every method returns the decoded JSON answer or
    raises ReactdError (an error answer) or OSError (no connection)."""

    def __init__(self, url=None, api_key=None, timeout=120):
        self.url = (url or os.environ.get("REACTD_URL") or DEFAULT_URL).rstrip("/")
        self.api_key = api_key if api_key is not None else os.environ.get("REACTD_API_KEY")
        self.timeout = timeout

    def _headers(self):
        h = {"Accept": "application/json"}
        if self.api_key:
            h["Authorization"] = "Bearer " + self.api_key
        return h

    def request(self, method, path, body=None):
        data = None
        headers = self._headers()
        if body is not None:
            data = json.dumps(body, separators=(",", ":")).encode()
            headers["Content-Type"] = "application/json"
        rq = urllib.request.Request(self.url + path, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(rq, timeout=self.timeout) as r:
                return json.loads(r.read())
        except urllib.error.HTTPError as e:
            raise _error_from(e.code, e.read()) from None

    def health(self):
        try:
            return self.request("GET", "/healthz")
        except ReactdError as e:  # 503 {"status":"draining"} is an answer too
            if e.status == 503:
                return {"status": "draining"}
            raise

    def models(self):
        return self.request("GET", "/v1/models")

    def model(self, name):
        return self.request("GET", "/v1/models/" + urllib.parse.quote(name, safe=""))

    def examples(self):
        return self.request("GET", "/v1/examples")

    def example(self, skeleton, cls, model=None, frames=None):
        q = {k: v for k, v in (("model", model), ("frames", frames)) if v is not None}
        path = "/v1/examples/%s/%s" % (urllib.parse.quote(skeleton, safe=""),
                                       urllib.parse.quote(cls, safe=""))
        return self.request("GET", path + ("?" + urllib.parse.urlencode(q) if q else ""))

    def react(self, actor, model=None, want=None, reactor_start=None):
        body = {"actor": actor}
        if model is not None:
            body["model"] = model
        if want:
            body["return"] = list(want)
        if reactor_start is not None:
            body["reactor_start"] = reactor_start
        return self.request("POST", "/v1/react", body)

    def stream(self, model=None, want=None, reactor_start=None, encoding="json"):
        """A started streaming session (Stream.ready holds the ready message)."""
        s = Stream(self.url, api_key=self.api_key, timeout=self.timeout)
        try:
            s.start(model=model, want=want, reactor_start=reactor_start, encoding=encoding)
        except BaseException:
            s.close()
            raise
        return s


# ---- the module-level API: one default client -----------------------------------

def health(url=None):
    return Client(url).health()


def models(url=None):
    return Client(url).models()


def examples(url=None):
    return Client(url).examples()


def react(actor, model=None, want=None, reactor_start=None, url=None):
    return Client(url).react(actor, model=model, want=want, reactor_start=reactor_start)


# ---- WebSocket (RFC 6455, client side) ------------------------------------------

class WebSocketClosed(Exception):
    def __init__(self, code, reason):
        super().__init__(f"WebSocket closed: {code} {reason}".strip())
        self.code, self.reason = code, reason


class WebSocket:
    """A minimal blocking RFC 6455 client: text and binary messages, masked
    frames, fragmented messages reassembled, pings answered with pongs."""

    def __init__(self, url, headers=None, timeout=60):
        u = urllib.parse.urlsplit(url)
        if u.scheme not in ("ws", "http"):
            raise ValueError(f"{url}: only ws:// and http:// URLs (no TLS in this client)")
        host, port = u.hostname, u.port or 80
        path = (u.path or "/") + ("?" + u.query if u.query else "")
        self.sock = socket.create_connection((host, port), timeout=timeout)
        self.buf = b""
        self.closed = None
        key = base64.b64encode(os.urandom(16)).decode()
        hostport = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
        lines = [f"GET {path} HTTP/1.1", f"Host: {hostport}", "Upgrade: websocket",
                 "Connection: Upgrade", "Sec-WebSocket-Version: 13", f"Sec-WebSocket-Key: {key}"]
        for k, v in (headers or {}).items():
            lines.append(f"{k}: {v}")
        self.sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        head = self._read_until(b"\r\n\r\n")
        status_line, *hdr_lines = head.decode("latin-1").split("\r\n")
        parts = status_line.split(" ", 2)
        status = int(parts[1]) if len(parts) > 1 and parts[1].isdigit() else 0
        hdrs = {}
        for h in hdr_lines:
            if ":" in h:
                k, v = h.split(":", 1)
                hdrs[k.strip().lower()] = v.strip()
        if status != 101:
            n = int(hdrs.get("content-length", "0") or 0)
            body = self._read_exact(n) if n else b""
            self.sock.close()
            raise _error_from(status, body)
        want = base64.b64encode(hashlib.sha1((key + WS_GUID).encode()).digest()).decode()
        if hdrs.get("sec-websocket-accept") != want:
            self.sock.close()
            raise ReactdError(status, "protocol_error", "bad Sec-WebSocket-Accept")

    def _read_until(self, mark):
        while mark not in self.buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise WebSocketClosed(1006, "connection dropped")
            self.buf += chunk
        head, self.buf = self.buf.split(mark, 1)
        return head

    def _read_exact(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise WebSocketClosed(1006, "connection dropped")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def send_frame(self, opcode, payload, fin=True):
        n = len(payload)
        head = bytes([(0x80 if fin else 0) | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 65536:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        body = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self.sock.sendall(head + mask + body)

    def send(self, message):
        """A str goes as a text message, bytes as a binary one."""
        if isinstance(message, str):
            self.send_frame(0x1, message.encode())
        else:
            self.send_frame(0x2, bytes(message))

    def _frame(self):
        b0, b1 = self._read_exact(2)
        fin, opcode, n = b0 & 0x80, b0 & 0x0F, b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", self._read_exact(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", self._read_exact(8))[0]
        mask = self._read_exact(4) if b1 & 0x80 else None
        data = self._read_exact(n)
        if mask:
            data = bytes(b ^ mask[i % 4] for i, b in enumerate(data))
        return bool(fin), opcode, data

    def recv(self):
        """The next data message: str (text) or bytes (binary).  A Close from
        the server is answered and raises WebSocketClosed(code, reason)."""
        if self.closed:
            raise WebSocketClosed(*self.closed)
        parts, kind = [], None
        while True:
            fin, opcode, data = self._frame()
            if opcode == 0x9:  # ping
                self.send_frame(0xA, data)
                continue
            if opcode == 0xA:  # pong
                continue
            if opcode == 0x8:  # close
                code = struct.unpack(">H", data[:2])[0] if len(data) >= 2 else 1005
                reason = data[2:].decode("utf-8", "replace")
                try:
                    self.send_frame(0x8, data[:2])
                except OSError:
                    pass
                self.closed = (code, reason)
                self.sock.close()
                raise WebSocketClosed(code, reason)
            if opcode in (0x1, 0x2):
                kind = opcode
            parts.append(data)
            if fin:
                msg = b"".join(parts)
                return msg.decode("utf-8") if kind == 0x1 else msg

    def close(self, code=1000):
        if self.closed:
            return
        try:
            self.sock.settimeout(2)
            self.send_frame(0x8, struct.pack(">H", code))
            while True:  # wait for the server's Close
                self._frame_until_close()
        except (OSError, WebSocketClosed, ValueError):
            pass
        self.closed = (code, "")
        try:
            self.sock.close()
        except OSError:
            pass

    def _frame_until_close(self):
        _, opcode, _ = self._frame()
        if opcode == 0x8:
            raise WebSocketClosed(1000, "")


class Stream:
    """One streaming session on GET /v1/stream (proto/streaming.md)."""

    def __init__(self, url=None, api_key=None, timeout=60):
        base = (url or os.environ.get("REACTD_URL") or DEFAULT_URL).rstrip("/")
        u = urllib.parse.urlsplit(base)
        ws_url = urllib.parse.urlunsplit(("ws", u.netloc, u.path + "/v1/stream", "", ""))
        headers = {"Authorization": "Bearer " + api_key} if api_key else None
        self.ws = WebSocket(ws_url, headers=headers, timeout=timeout)
        self.ready = None
        self.encoding = "json"
        self.joints = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _recv_json(self):
        m = self.ws.recv()
        if isinstance(m, bytes):
            return m
        j = json.loads(m)
        if j.get("type") == "error":
            e = j.get("error", {})
            raise ReactdError(e.get("code", 0), e.get("type", "error"), e.get("message", ""))
        return j

    def start(self, model=None, want=None, reactor_start=None, encoding="json"):
        msg = {"type": "start"}
        if model is not None:
            msg["model"] = model
        if want:
            msg["return"] = list(want)
        if reactor_start is not None:
            msg["reactor_start"] = reactor_start
        if encoding != "json":
            msg["encoding"] = encoding
        self.ws.send(json.dumps(msg))
        self.ready = self._recv_json()
        self.encoding = self.ready.get("encoding", "json")
        self.joints = self.ready.get("joints", 0)
        return self.ready

    def step(self, pose):
        """Send one actor pose; the reaction message (json encoding) or the
        reactor pose as [[x,y,z], ...] (f32 encoding)."""
        if self.encoding == "f32":
            flat = [float(v) for p in pose for v in p]
            self.ws.send(struct.pack("<%df" % len(flat), *flat))
            m = self._recv_json()
            vals = struct.unpack("<%df" % (len(m) // 4), m)
            return [list(vals[i:i + 3]) for i in range(0, len(vals), 3)]
        self.ws.send(json.dumps({"type": "frame", "pose": pose}))
        return self._recv_json()

    def end(self):
        """The summary ({"type":"summary","frames","classes","realism"})."""
        self.ws.send(json.dumps({"type": "end"}))
        s = self._recv_json()
        try:
            self.ws.recv()  # the server's Close 1000
        except WebSocketClosed:
            pass
        return s

    def close(self):
        self.ws.close()


# ---- motion files --------------------------------------------------------------

def read_csv(path):
    """Frames of a CSV motion file: one frame a line, J*3 numbers."""
    frames = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            try:
                v = [float(x) for x in s.split(",")]
            except ValueError:
                raise ValueError(f"{path}:{n}: not a list of numbers") from None
            if len(v) % 3:
                raise ValueError(f"{path}:{n}: {len(v)} values, not a multiple of 3")
            if frames and len(v) != 3 * len(frames[0]):
                raise ValueError(f"{path}:{n}: {len(v)} values, expected {3 * len(frames[0])}")
            frames.append([v[i:i + 3] for i in range(0, len(v), 3)])
    if not frames:
        raise ValueError(f"{path}: no frames")
    return frames


def write_csv(path, frames):
    with open(path, "w") as f:
        for pose in frames:
            f.write(",".join(repr(float(x)) for p in pose for x in p) + "\n")


def read_motion(path):
    """A request body from a motion file: {"actor": ..., maybe "reactor_start", "model"}."""
    if path.lower().endswith(".csv"):
        return {"actor": read_csv(path)}
    with open(path) as f:
        j = json.load(f)
    if isinstance(j, list):
        return {"actor": j}
    if isinstance(j, dict) and "actor" in j:
        return j
    raise ValueError(f"{path}: expected a request body with \"actor\", or a list of frames")


def read_pose(path):
    if path.lower().endswith(".csv"):
        return read_csv(path)[0]
    with open(path) as f:
        j = json.load(f)
    return j.get("reactor_start") if isinstance(j, dict) else j


# ---- command line --------------------------------------------------------------

def _print(obj, out=None):
    text = json.dumps(obj, indent=None if out else 2) + "\n"
    if out:
        with open(out, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="reactd_client.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--url", default=os.environ.get("REACTD_URL") or DEFAULT_URL,
                        help="reactd's base URL (default $REACTD_URL or %(default)s)")
    common.add_argument("--api-key", default=os.environ.get("REACTD_API_KEY"),
                        help="API key (default $REACTD_API_KEY)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("health", parents=[common], help="GET /healthz")
    sub.add_parser("models", parents=[common], help="GET /v1/models")
    p = sub.add_parser("examples", parents=[common], help="GET /v1/examples, or one example body")
    p.add_argument("--get", metavar="SKELETON/CLASS", help="one example, e.g. hh8/waving")
    p.add_argument("--model", help="the model the example body is for")
    p.add_argument("--frames", type=int, help="keep the first N frames")
    p.add_argument("--output", "-o", help="write the JSON here instead of stdout")
    for name, helptext in (("react", "POST /v1/react"), ("stream", "frame by frame on /v1/stream")):
        p = sub.add_parser(name, parents=[common], help=helptext)
        p.add_argument("--input", "-i", required=True, help="motion.json or motion.csv")
        p.add_argument("--output", "-o", help="reaction.json (the whole answer) or reaction.csv "
                       "(the reaction's frames); default: JSON on stdout")
        p.add_argument("--model", help="model name (default: the input's, else the server's)")
        p.add_argument("--reactor-start", metavar="FILE",
                       help="B's first pose (JSON pose or request, or CSV) for seeded models")
        if name == "react":
            p.add_argument("--want", default="", help="comma-separated: classes,attention")
        else:
            p.add_argument("--attention", action="store_true", help="ask for attention weights")
            p.add_argument("--f32", action="store_true", help="binary float32 poses")
    a = ap.parse_args(argv)
    c = Client(a.url, api_key=a.api_key)
    try:
        if a.cmd == "health":
            _print(c.health())
        elif a.cmd == "models":
            _print(c.models())
        elif a.cmd == "examples":
            if a.get:
                sk, _, cls = a.get.partition("/")
                _print(c.example(sk, cls, model=a.model, frames=a.frames), a.output)
            else:
                _print(c.examples(), a.output)
        else:
            body = read_motion(a.input)
            model = a.model or body.get("model")
            rs = read_pose(a.reactor_start) if a.reactor_start else body.get("reactor_start")
            if a.cmd == "react":
                want = [w for w in a.want.split(",") if w]
                r = c.react(body["actor"], model=model, want=want, reactor_start=rs)
                reaction = r["reaction"]
            else:
                want = ["attention"] if a.attention else None
                reaction, answers = [], []
                with c.stream(model=model, want=want, reactor_start=rs,
                              encoding="f32" if a.f32 else "json") as s:
                    for pose in body["actor"]:
                        m = s.step(pose)
                        reaction.append(m if a.f32 else m["pose"])
                        if not a.f32:
                            answers.append(m)
                    summary = s.end()
                r = {"model": s.ready.get("model"), "frames": len(reaction),
                     "joints": s.ready.get("joints"), "reaction": reaction,
                     "classes": summary.get("classes"), "realism": summary.get("realism")}
                if a.attention:
                    r["attention"] = [m.get("attention") for m in answers]
            if a.output and a.output.lower().endswith(".csv"):
                write_csv(a.output, reaction)
            else:
                _print(r, a.output)
            if a.output:
                pred = (r.get("classes") or {}).get("predicted")
                print(f"{a.cmd}: {len(reaction)} frames of {r.get('model')} -> {a.output}"
                      + (f" (predicted {pred})" if pred else ""), file=sys.stderr)
    except ReactdError as e:
        print(f"reactd_client: {e}", file=sys.stderr)
        return 1
    except (OSError, ValueError, WebSocketClosed) as e:
        print(f"reactd_client: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
