#!/usr/bin/env python3
"""reactd_client -- a client of the reactd HTTP API (docs/api.md,
proto/openapi.yaml) and of its WebSocket stream (proto/streaming.md), in
the Python standard library alone: urllib, json, socket.

Installed (`pip install ./clients/python`, see clients/README.md) it is the
module `reactd_client` and the command `reactd-client`; uninstalled, the
same file runs as `python3 clients/python/reactd_client.py`.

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

    body = rc.read_motion("pair_1_rec_0_user_1.txt")   # a dataset file, in metres

Module-level react(), models(), health(), examples() do the same on a
default Client (REACTD_URL, default http://127.0.0.1:8080; REACTD_API_KEY).

The WebSocket client is written here too (RFC 6455, client side: masked
frames, fragments reassembled, pings answered): Debian 12's
python3-websockets (10.4) has only an asyncio API, and a blocking
step-per-frame client is what a game loop or a script wants.

From the command line:

    reactd-client health
    reactd-client models
    reactd-client examples [--get hh8/waving --frames 40 --output request.json]
    reactd-client react --input MOTION --output reaction.json|reaction.csv
                        [--model hh8] [--want classes,attention] [--reactor-start MOTION]
    reactd-client stream --input MOTION [--output reaction.csv]
                         [--model hh8-online] [--attention] [--f32]

--url (default $REACTD_URL or http://127.0.0.1:8080) and --api-key
(default $REACTD_API_KEY) go before or after the command.  A MOTION file
is any of (told apart by their content, not their names):

  - JSON: a /v1/react request body ({"actor": [...], "reactor_start": [...],
    "model": ...}), an answer ({"reaction": [...]}) or a bare list of frames;
  - CSV: one frame a line, J*3 numbers x0,y0,z0,x1,... in the model's joint
    order (commas, semicolons, tabs or spaces), metres unless --units mm; a
    first line that is not numbers is a header and skipped;
  - the hh dataset's own lines, `<dt> <J> x0 y0 z0 ...` in millimetres
    (pair_<P>_rec_<R>_user_<U>.txt), read in metres;
  - the SBU dataset's skeleton_pos.txt lines, a frame number then 15 joints
    of person 1 and of person 2 in normalized image coordinates, read in
    metres with the dataset's own conversion (--person 2 for the second).

Lines that are empty or start with # are skipped.
"""
from __future__ import annotations

import argparse
import base64
import hashlib
import json
import os
import re
import socket
import struct
import sys
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

__version__ = "0.1.0"
__all__ = ["Client", "Stream", "WebSocket", "ReactdError", "WebSocketClosed", "health",
           "models", "examples", "react", "read_motion", "read_pose", "read_csv",
           "write_csv", "main", "DEFAULT_URL", "__version__"]

DEFAULT_URL = "http://127.0.0.1:8080"
WS_GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"

Joint = List[float]          # [x, y, z], metres
Pose = List[Joint]           # J joints
Sequence3D = List[Pose]      # T frames
JSON = Dict[str, Any]


class ReactdError(Exception):
    """An error answer of reactd: {"error": {"code", "type", "message"}}."""

    def __init__(self, status: int, type_: str, message: str) -> None:
        super().__init__(f"{status} {type_}: {message}")
        self.status, self.type, self.message = status, type_, message


def _error_from(status: int, body: Union[bytes, str]) -> ReactdError:
    try:
        e = json.loads(body)["error"]
        return ReactdError(e.get("code", status), e.get("type", "error"), e.get("message", ""))
    except (ValueError, KeyError, TypeError, AttributeError):
        text = body.decode("utf-8", "replace") if isinstance(body, bytes) else str(body)
        return ReactdError(status, "http_error", text.strip()[:200])


class Client:
    """One reactd server.  Every method returns the decoded JSON answer or
    raises ReactdError (an error answer) or OSError (no connection)."""

    def __init__(self, url: Optional[str] = None, api_key: Optional[str] = None,
                 timeout: float = 120) -> None:
        self.url: str = (url or os.environ.get("REACTD_URL") or DEFAULT_URL).rstrip("/")
        self.api_key: Optional[str] = (api_key if api_key is not None
                                       else os.environ.get("REACTD_API_KEY"))
        self.timeout = timeout

    def _headers(self) -> Dict[str, str]:
        h = {"Accept": "application/json", "User-Agent": "reactd-client-python/" + __version__}
        if self.api_key:
            h["Authorization"] = "Bearer " + self.api_key
        return h

    def request(self, method: str, path: str, body: Optional[Any] = None) -> Any:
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

    def health(self) -> JSON:
        try:
            return self.request("GET", "/healthz")
        except ReactdError as e:  # 503 {"status":"draining"} is an answer too
            if e.status == 503:
                return {"status": "draining"}
            raise

    def models(self) -> JSON:
        return self.request("GET", "/v1/models")

    def model(self, name: str) -> JSON:
        return self.request("GET", "/v1/models/" + urllib.parse.quote(name, safe=""))

    def examples(self) -> JSON:
        return self.request("GET", "/v1/examples")

    def example(self, skeleton: str, cls: str, model: Optional[str] = None,
                frames: Optional[int] = None) -> JSON:
        q = {k: v for k, v in (("model", model), ("frames", frames)) if v is not None}
        path = "/v1/examples/%s/%s" % (urllib.parse.quote(skeleton, safe=""),
                                       urllib.parse.quote(cls, safe=""))
        return self.request("GET", path + ("?" + urllib.parse.urlencode(q) if q else ""))

    def react(self, actor: Sequence3D, model: Optional[str] = None,
              want: Optional[Iterable[str]] = None,
              reactor_start: Optional[Pose] = None) -> JSON:
        body: JSON = {"actor": actor}
        if model is not None:
            body["model"] = model
        if want:
            body["return"] = list(want)
        if reactor_start is not None:
            body["reactor_start"] = reactor_start
        return self.request("POST", "/v1/react", body)

    def stream(self, model: Optional[str] = None, want: Optional[Iterable[str]] = None,
               reactor_start: Optional[Pose] = None, encoding: str = "json") -> "Stream":
        """A started streaming session (Stream.ready holds the ready message)."""
        s = Stream(self.url, api_key=self.api_key, timeout=self.timeout)
        try:
            s.start(model=model, want=want, reactor_start=reactor_start, encoding=encoding)
        except BaseException:
            s.close()
            raise
        return s


# ---- the module-level API: one default client -----------------------------------

def health(url: Optional[str] = None) -> JSON:
    return Client(url).health()


def models(url: Optional[str] = None) -> JSON:
    return Client(url).models()


def examples(url: Optional[str] = None) -> JSON:
    return Client(url).examples()


def react(actor: Sequence3D, model: Optional[str] = None, want: Optional[Iterable[str]] = None,
          reactor_start: Optional[Pose] = None, url: Optional[str] = None) -> JSON:
    return Client(url).react(actor, model=model, want=want, reactor_start=reactor_start)


# ---- WebSocket (RFC 6455, client side) ------------------------------------------

class WebSocketClosed(Exception):
    def __init__(self, code: int, reason: str) -> None:
        super().__init__(f"WebSocket closed: {code} {reason}".strip())
        self.code, self.reason = code, reason


class WebSocket:
    """A minimal blocking RFC 6455 client: text and binary messages, masked
    frames, fragmented messages reassembled, pings answered with pongs."""

    def __init__(self, url: str, headers: Optional[Dict[str, str]] = None,
                 timeout: float = 60) -> None:
        u = urllib.parse.urlsplit(url)
        if u.scheme not in ("ws", "http"):
            raise ValueError(f"{url}: only ws:// and http:// URLs (no TLS in this client)")
        host, port = u.hostname or "127.0.0.1", u.port or 80
        path = (u.path or "/") + ("?" + u.query if u.query else "")
        self.sock = socket.create_connection((host, port), timeout=timeout)
        self.buf = b""
        self.closed: Optional[Tuple[int, str]] = None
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
        hdrs: Dict[str, str] = {}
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

    def _read_until(self, mark: bytes) -> bytes:
        while mark not in self.buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise WebSocketClosed(1006, "connection dropped")
            self.buf += chunk
        head, self.buf = self.buf.split(mark, 1)
        return head

    def _read_exact(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise WebSocketClosed(1006, "connection dropped")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def send_frame(self, opcode: int, payload: bytes, fin: bool = True) -> None:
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

    def send(self, message: Union[str, bytes]) -> None:
        """A str goes as a text message, bytes as a binary one."""
        if isinstance(message, str):
            self.send_frame(0x1, message.encode())
        else:
            self.send_frame(0x2, bytes(message))

    def _frame(self) -> Tuple[bool, int, bytes]:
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

    def recv(self) -> Union[str, bytes]:
        """The next data message: str (text) or bytes (binary).  A Close from
        the server is answered and raises WebSocketClosed(code, reason)."""
        if self.closed:
            raise WebSocketClosed(*self.closed)
        parts: List[bytes] = []
        kind = None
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

    def close(self, code: int = 1000) -> None:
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

    def _frame_until_close(self) -> None:
        _, opcode, _ = self._frame()
        if opcode == 0x8:
            raise WebSocketClosed(1000, "")


class Stream:
    """One streaming session on GET /v1/stream (proto/streaming.md)."""

    def __init__(self, url: Optional[str] = None, api_key: Optional[str] = None,
                 timeout: float = 60) -> None:
        base = (url or os.environ.get("REACTD_URL") or DEFAULT_URL).rstrip("/")
        u = urllib.parse.urlsplit(base)
        ws_url = urllib.parse.urlunsplit(("ws", u.netloc, u.path + "/v1/stream", "", ""))
        headers = {"Authorization": "Bearer " + api_key} if api_key else None
        self.ws = WebSocket(ws_url, headers=headers, timeout=timeout)
        self.ready: Optional[JSON] = None
        self.encoding = "json"
        self.joints = 0

    def __enter__(self) -> "Stream":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _recv_json(self) -> Any:
        m = self.ws.recv()
        if isinstance(m, bytes):
            return m
        j = json.loads(m)
        if j.get("type") == "error":
            e = j.get("error", {})
            raise ReactdError(e.get("code", 0), e.get("type", "error"), e.get("message", ""))
        return j

    def start(self, model: Optional[str] = None, want: Optional[Iterable[str]] = None,
              reactor_start: Optional[Pose] = None, encoding: str = "json") -> JSON:
        msg: JSON = {"type": "start"}
        if model is not None:
            msg["model"] = model
        if want:
            msg["return"] = list(want)
        if reactor_start is not None:
            msg["reactor_start"] = reactor_start
        if encoding != "json":
            msg["encoding"] = encoding
        self.ws.send(json.dumps(msg))
        ready: JSON = self._recv_json()
        self.ready = ready
        self.encoding = ready.get("encoding", "json")
        self.joints = ready.get("joints", 0)
        return ready

    def step(self, pose: Pose) -> Any:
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

    def end(self) -> JSON:
        """The summary ({"type":"summary","frames","classes","realism"})."""
        self.ws.send(json.dumps({"type": "end"}))
        s: JSON = self._recv_json()
        try:
            self.ws.recv()  # the server's Close 1000
        except WebSocketClosed:
            pass
        return s

    def close(self) -> None:
        self.ws.close()


# ---- motion files --------------------------------------------------------------

_SEP = re.compile(r"[,;\s]+")
SBU_JOINTS = 15


def _sbu_metres(x: float, y: float, z: float) -> Joint:
    """SBU's normalized image coordinates to metres, y up: the dataset's own
    conversion to millimetres (X = 1280 - 2560 x, Y = 960 - 1920 y,
    Z = z 10000 / 7.8125), as reactgan's loader (model/data_sbu.c) does."""
    return [(1280.0 - 2560.0 * x) * 0.001, (960.0 - 1920.0 * y) * 0.001,
            z * (10000.0 / 7.8125) * 0.001]


def _numbers(text: str, path: str) -> List[Tuple[int, List[float]]]:
    """(line number, values) of each data line; a first line that is not
    numbers (a CSV header) is skipped."""
    rows: List[Tuple[int, List[float]]] = []
    for n, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = [f for f in _SEP.split(s) if f]
        try:
            v = [float(x) for x in fields]
        except ValueError:
            if not rows and not any(_is_number(f) for f in fields):
                continue  # a header line: x0,y0,z0,...
            bad = next(f for f in fields if not _is_number(f))
            raise ValueError(f"{path}:{n}: not a number: {bad[:40]!r}") from None
        if not all(x == x and abs(x) != float("inf") for x in v):
            raise ValueError(f"{path}:{n}: not a finite number")
        rows.append((n, v))
    return rows


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def parse_motion_text(text: str, path: str = "<motion>", units: Optional[str] = None,
                      person: int = 1) -> JSON:
    """A request body ({"actor": ...}) from the text of a motion file: JSON,
    CSV, an hh dataset file or an SBU skeleton_pos.txt (see the module's
    help).  The kind is told from the numbers of the first data line: J*3
    is CSV, 2 + 3J with J as its second number is hh, 1 + 2*15*3 is SBU."""
    t = text.strip()
    if t[:1] in ("{", "["):
        try:
            j = json.loads(t)
        except ValueError as e:
            raise ValueError(f"{path}: not valid JSON: {e}") from None
        if isinstance(j, list):
            return {"actor": j}
        if isinstance(j, dict) and isinstance(j.get("actor"), list):
            return j
        if isinstance(j, dict) and isinstance(j.get("reaction"), list):
            return {"actor": j["reaction"]}
        raise ValueError(f"{path}: expected a request body with \"actor\", or a list of frames")
    if units not in (None, "m", "mm"):
        raise ValueError(f"units: expected m or mm, got {units!r}")
    if person not in (1, 2):
        raise ValueError(f"person: expected 1 or 2, got {person!r}")
    rows = _numbers(text, path)
    if not rows:
        raise ValueError(f"{path}: no frames")
    n0, v0 = rows[0]
    nv = len(v0)
    if nv % 3 == 0 and nv:
        kind = "csv"
    elif nv % 3 == 2 and nv >= 5 and v0[1] == (nv - 2) // 3:
        kind = "hh"
    elif nv == 1 + 2 * 3 * SBU_JOINTS:
        kind = "sbu"
    else:
        raise ValueError(
            f"{path}:{n0}: {nv} values: expected J*3 (CSV x0,y0,z0,...), <dt> <J> and J*3 "
            f"millimetres (the hh dataset's lines), or a frame number and 2 x 15 x 3 "
            f"(SBU skeleton_pos.txt)")
    scale = 0.001 if (kind == "hh" or units == "mm") else 1.0
    frames: Sequence3D = []
    for n, v in rows:
        if len(v) != nv:
            raise ValueError(f"{path}:{n}: {len(v)} values, expected {nv} (as line {n0})")
        if kind == "hh":
            if v[1] != v0[1]:
                raise ValueError(f"{path}:{n}: joint count {v[1]:g}, expected {v0[1]:g}")
            xyz = v[2:]
        elif kind == "sbu":
            off = 1 + 3 * SBU_JOINTS * (person - 1)
            xyz = [c for j in range(SBU_JOINTS)
                   for c in _sbu_metres(*v[off + 3 * j: off + 3 * j + 3])]
        else:
            xyz = v
        frames.append([[c * scale for c in xyz[i:i + 3]] for i in range(0, len(xyz), 3)])
    return {"actor": frames}


def read_motion(path: str, units: Optional[str] = None, person: int = 1) -> JSON:
    """A request body from a motion file: {"actor": ..., maybe "reactor_start", "model"}.
    JSON, CSV, hh dataset .txt and SBU skeleton_pos.txt are told apart by content."""
    with open(path, encoding="utf-8-sig") as f:
        text = f.read()
    return parse_motion_text(text, path, units=units, person=person)


def read_csv(path: str, units: Optional[str] = None) -> Sequence3D:
    """Frames of a CSV motion file (or of any motion file read_motion reads)."""
    return read_motion(path, units=units)["actor"]


def write_csv(path: Union[str, "os.PathLike[str]"], frames: Sequence3D) -> None:
    with open(path, "w") as f:
        for pose in frames:
            f.write(",".join(repr(float(x)) for p in pose for x in p) + "\n")


def read_pose(path: str, units: Optional[str] = None, person: int = 1) -> Pose:
    """One pose: a JSON pose, the reactor_start of a JSON request, or the
    first frame of any motion file."""
    with open(path, encoding="utf-8-sig") as f:
        text = f.read()
    if text.strip()[:1] in ("{", "["):
        j = json.loads(text)
        if isinstance(j, dict) and "reactor_start" in j:
            return j["reactor_start"]
        if isinstance(j, list) and j and isinstance(j[0], list) and j[0] and \
                isinstance(j[0][0], (int, float)):
            return j  # a bare pose [[x,y,z], ...]
    return parse_motion_text(text, path, units=units, person=person)["actor"][0]


# ---- command line --------------------------------------------------------------

def _print(obj: Any, out: Optional[str] = None) -> None:
    text = json.dumps(obj, indent=None if out else 2) + "\n"
    if out:
        with open(out, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)


def _parser(prog: str) -> argparse.ArgumentParser:
    def connection(p: argparse.ArgumentParser, default: Any) -> None:
        # the same options on the main parser and on each command: given before
        # the command they set the value, after it they override it (the
        # commands' default SUPPRESS leaves the main parser's value alone)
        p.add_argument("--url", default=default,
                       help="reactd's base URL (default $REACTD_URL or %s)" % DEFAULT_URL)
        p.add_argument("--api-key", default=default, help="API key (default $REACTD_API_KEY)")

    ap = argparse.ArgumentParser(prog=prog, description=(__doc__ or "").split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version="%(prog)s " + __version__)
    connection(ap, None)
    common = argparse.ArgumentParser(add_help=False)
    connection(common, argparse.SUPPRESS)
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="COMMAND")
    sub.add_parser("health", parents=[common], help="GET /healthz")
    sub.add_parser("models", parents=[common], help="GET /v1/models")
    p = sub.add_parser("examples", parents=[common], help="GET /v1/examples, or one example body")
    p.add_argument("--get", metavar="SKELETON/CLASS", help="one example, e.g. hh8/waving")
    p.add_argument("--model", help="the model the example body is for")
    p.add_argument("--frames", type=int, help="keep the first N frames")
    p.add_argument("--output", "-o", help="write the JSON here instead of stdout")
    for name, helptext in (("react", "POST /v1/react"), ("stream", "frame by frame on /v1/stream")):
        p = sub.add_parser(name, parents=[common], help=helptext)
        p.add_argument("--input", "-i", required=True, metavar="MOTION",
                       help="JSON, CSV, an hh dataset .txt or an SBU skeleton_pos.txt")
        p.add_argument("--output", "-o", help="reaction.json (the whole answer) or reaction.csv "
                       "(the reaction's frames); default: JSON on stdout")
        p.add_argument("--model", help="model name (default: the input's, else the server's)")
        p.add_argument("--reactor-start", metavar="MOTION",
                       help="B's first pose for seeded models (a JSON pose or request, or "
                       "the first frame of a motion file)")
        p.add_argument("--units", choices=("m", "mm"),
                       help="units of CSV input (default m; hh dataset files are mm)")
        p.add_argument("--person", type=int, choices=(1, 2), default=1,
                       help="which person of an SBU file is the actor (default 1)")
        if name == "react":
            p.add_argument("--want", default="", help="comma-separated: classes,attention")
        else:
            p.add_argument("--attention", action="store_true", help="ask for attention weights")
            p.add_argument("--f32", action="store_true", help="binary float32 poses")
    return ap


def _seeded_hint(e: ReactdError, model: Optional[str]) -> str:
    if e.message.startswith("reactor_start: required"):
        return (f" ({model or 'the model'} is a seeded model: give --reactor-start MOTION, or "
                f"an input with \"reactor_start\", e.g. from "
                f"`examples --get hh8/waving --model {model or 'MODEL'}`)")
    return ""


def main(argv: Optional[Sequence[str]] = None) -> int:
    prog = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "reactd-client"
    if prog in ("__main__.py", "-c", ""):
        prog = "reactd-client"
    a = _parser(prog).parse_args(argv)
    url = a.url or os.environ.get("REACTD_URL") or DEFAULT_URL
    c = Client(url, api_key=a.api_key)
    model: Optional[str] = None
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
            body = read_motion(a.input, units=a.units, person=a.person)
            model = a.model or body.get("model")
            rs = (read_pose(a.reactor_start, units=a.units, person=a.person)
                  if a.reactor_start else body.get("reactor_start"))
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
                ready = s.ready or {}
                r = {"model": ready.get("model"), "frames": len(reaction),
                     "joints": ready.get("joints"), "reaction": reaction,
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
        print(f"reactd_client: {e}{_seeded_hint(e, model)}", file=sys.stderr)
        return 1
    except (OSError, ValueError, WebSocketClosed) as e:
        print(f"reactd_client: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
