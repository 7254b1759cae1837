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
    actor = rc.read_bvh("take.bvh", skeleton="hh8")     # a BVH, mapped onto hh8 at 30 fps
    rc.write_bvh("reaction.bvh", r["reaction"], skeleton="hh8")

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
    reactd-client react --input MOTION --output reaction.json|reaction.csv|reaction.bvh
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
    metres with the dataset's own conversion (--person 2 for the second);
  - BVH (a file starting with HIERARCHY): its joints mapped onto the model's
    skeleton (CMU, Mixamo, Blender, DAZ names; model/data/bvh.h has the map),
    in metres (its units told from its bones, or --units cm|m|mm|in|cmu),
    resampled to the model's frame rate.  An output named .bvh is the
    reaction as a BVH (the model's skeleton at the reaction's mean bone
    lengths, rotations solved per bone; --stretch keeps every frame's
    lengths).  read_bvh() and write_bvh() do the same from Python.

Lines that are empty or start with # are skipped.
"""
from __future__ import annotations

import argparse
import base64
import hashlib
import json
import math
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
           "write_csv", "main", "DEFAULT_URL", "__version__", "Bvh", "parse_bvh", "bvh_fk",
           "bvh_map", "bvh_detect_units", "bvh_to_poses", "read_bvh", "bvh_from_poses",
           "write_bvh", "SKELETONS", "BVH_UNITS"]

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
              reactor_start: Optional[Pose] = None, samples: Optional[int] = None,
              seed: Optional[int] = None, units: Optional[str] = None) -> JSON:
        """The reaction; with samples=N (a model with a noise input) the
        answer's "reactions" holds N of them, drawn with seeds seed, seed + 1,
        ... (seed: default 0, the mean reaction).  units "mm" or "cm": the
        poses are in those units, and so is the reaction."""
        body: JSON = {"actor": actor}
        if model is not None:
            body["model"] = model
        if want:
            body["return"] = list(want)
        if reactor_start is not None:
            body["reactor_start"] = reactor_start
        if samples is not None:
            body["samples"] = samples
        if seed is not None:
            body["seed"] = seed
        if units is not None:
            body["units"] = units
        return self.request("POST", "/v1/react", body)

    def stream(self, model: Optional[str] = None, want: Optional[Iterable[str]] = None,
               reactor_start: Optional[Pose] = None, encoding: str = "json",
               seed: Optional[int] = None, units: Optional[str] = None) -> "Stream":
        """A started streaming session (Stream.ready holds the ready message)."""
        s = Stream(self.url, api_key=self.api_key, timeout=self.timeout)
        try:
            s.start(model=model, want=want, reactor_start=reactor_start, encoding=encoding,
                    seed=seed, units=units)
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
          reactor_start: Optional[Pose] = None, url: Optional[str] = None,
          samples: Optional[int] = None, seed: Optional[int] = None,
          units: Optional[str] = None) -> JSON:
    return Client(url).react(actor, model=model, want=want, reactor_start=reactor_start,
                             samples=samples, seed=seed, units=units)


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
              reactor_start: Optional[Pose] = None, encoding: str = "json",
              seed: Optional[int] = None, units: Optional[str] = None) -> JSON:
        msg: JSON = {"type": "start"}
        if model is not None:
            msg["model"] = model
        if want:
            msg["return"] = list(want)
        if reactor_start is not None:
            msg["reactor_start"] = reactor_start
        if encoding != "json":
            msg["encoding"] = encoding
        if seed is not None:
            msg["seed"] = seed
        if units is not None:
            msg["units"] = units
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
    Z = z 10000 / 7.8125), as reactgan's loader (model/data/data_sbu.c) does."""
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
                      person: int = 1, skeleton: Union[str, JSON] = "hh8",
                      fps: float = 30.0) -> JSON:
    """A request body ({"actor": ...}) from the text of a motion file: JSON,
    CSV, an hh dataset file, an SBU skeleton_pos.txt or a BVH (see the
    module's help).  The kind is told from the content: a BVH starts with
    HIERARCHY (its joints mapped onto skeleton, resampled to fps; units its
    own, None to detect them); otherwise the numbers of the first data line:
    J*3 is CSV, 2 + 3J with J as its second number is hh, 1 + 2*15*3 is SBU."""
    t = text.strip().lstrip("\ufeff")
    if t.startswith("HIERARCHY"):
        return {"actor": bvh_to_poses(parse_bvh(text, path), skeleton, units, fps)}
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
        raise ValueError(f"units: expected m or mm for numbers (cm, in and cmu are for BVH), "
                         f"got {units!r}")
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


def read_motion(path: str, units: Optional[str] = None, person: int = 1,
                skeleton: Union[str, JSON] = "hh8", fps: float = 30.0) -> JSON:
    """A request body from a motion file: {"actor": ..., maybe "reactor_start", "model"}.
    JSON, CSV, hh dataset .txt, SBU skeleton_pos.txt and BVH (mapped onto
    skeleton at fps) are told apart by content."""
    with open(path, encoding="utf-8-sig") as f:
        text = f.read()
    return parse_motion_text(text, path, units=units, person=person, skeleton=skeleton, fps=fps)


def _is_bvh(path: str) -> bool:
    try:
        with open(path, encoding="utf-8-sig") as f:
            return f.read(64).lstrip().startswith("HIERARCHY")
    except OSError:
        return False


def read_csv(path: str, units: Optional[str] = None) -> Sequence3D:
    """Frames of a CSV motion file (or of any motion file read_motion reads)."""
    return read_motion(path, units=units)["actor"]


def write_csv(path: Union[str, "os.PathLike[str]"], frames: Sequence3D) -> None:
    with open(path, "w") as f:
        for pose in frames:
            f.write(",".join(repr(float(x)) for p in pose for x in p) + "\n")


def read_pose(path: str, units: Optional[str] = None, person: int = 1,
              skeleton: Union[str, JSON] = "hh8") -> Pose:
    """One pose: a JSON pose, the reactor_start of a JSON request, or the
    first frame of any motion file (a BVH's mapped onto skeleton)."""
    with open(path, encoding="utf-8-sig") as f:
        text = f.read()
    if text.strip()[:1] in ("{", "["):
        j = json.loads(text)
        if isinstance(j, dict) and "reactor_start" in j:
            return j["reactor_start"]
        if isinstance(j, list) and j and isinstance(j[0], list) and j[0] and \
                isinstance(j[0][0], (int, float)):
            return j  # a bare pose [[x,y,z], ...]
    return parse_motion_text(text, path, units=units, person=person,
                             skeleton=skeleton)["actor"][0]


# ---- BVH (the rules of model/data/bvh.h, in Python) ----------------------------------
#
# In: parse_bvh reads a BVH file's text (one ROOT, JOINTs, End Sites, OFFSET,
# CHANNELS of Xposition..Zrotation in any order, MOTION), bvh_to_poses maps
# its joints onto a skeleton of the model (hh8, sbu15, or any whose joint
# names the file has) in metres, y up, resampled to the model's frame rate.
# Out: bvh_from_poses writes a reaction as a BVH: the skeleton's hierarchy
# (a "<parent>_to_<child>" joint for each secondary child), the rotations
# solved per bone (shortest arc; the root's twist from the facing), ZXY
# Euler angles unwrapped from frame to frame.  reactgan's `bvh` command and
# this code give the same files, up to printing.

Vec = List[float]
SKELETONS: Dict[str, JSON] = {
    "hh8": {"name": "hh8", "joints": ["torso", "head", "shoulder_l", "shoulder_r", "elbow_l",
                                      "elbow_r", "hand_l", "hand_r"],
            "bones": [[0, 1], [0, 2], [0, 3], [2, 4], [4, 6], [3, 5], [5, 7]],
            "root": 0, "facing": [2, 3]},
    "sbu15": {"name": "sbu15", "joints": ["head", "neck", "torso", "shoulder_l", "elbow_l",
                                          "hand_l", "shoulder_r", "elbow_r", "hand_r", "hip_l",
                                          "knee_l", "foot_l", "hip_r", "knee_r", "foot_r"],
              "bones": [[0, 1], [1, 2], [1, 3], [3, 4], [4, 5], [1, 6], [6, 7], [7, 8], [2, 9],
                        [9, 10], [10, 11], [2, 12], [12, 13], [13, 14]],
              "root": 2, "facing": [3, 6]},
}
BVH_UNITS: Dict[str, float] = {"m": 1.0, "cm": 100.0, "mm": 1000.0, "in": 1 / 0.0254,
                               "cmu": 0.45 / 0.0254}
_CHANNELS = ["xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation"]
_CHANNEL_NAMES = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"]
_MAX_JOINTS, _MAX_VALUE = 256, 1e7
_LANDMARKS: Dict[str, Tuple[str, ...]] = {
    "hips": ("hips", "hip", "pelvis"),
    "neck": ("neck", "neck1"),
    "head": ("head",),
    "shoulder_l": ("leftarm", "leftupperarm", "leftuparm", "upperarml", "lupperarm", "lshldr",
                   "larm"),
    "elbow_l": ("leftforearm", "leftlowerarm", "leftlowarm", "forearml", "lowerarml", "lforearm",
                "leftelbow", "lelbow"),
    "hand_l": ("lefthand", "handl", "lhand", "leftwrist", "lwrist"),
    "hip_l": ("leftupleg", "leftupperleg", "leftthigh", "thighl", "upperlegl", "lthigh",
              "lefthip", "lhip"),
    "knee_l": ("leftleg", "leftlowerleg", "leftlowleg", "shinl", "lowerlegl", "lshin", "leftshin",
               "leftknee", "lknee", "calfl"),
    "foot_l": ("leftfoot", "footl", "lfoot", "leftankle", "lankle"),
    "shoulder_r": ("rightarm", "rightupperarm", "rightuparm", "upperarmr", "rupperarm", "rshldr",
                   "rarm"),
    "elbow_r": ("rightforearm", "rightlowerarm", "rightlowarm", "forearmr", "lowerarmr",
                "rforearm", "rightelbow", "relbow"),
    "hand_r": ("righthand", "handr", "rhand", "rightwrist", "rwrist"),
    "hip_r": ("rightupleg", "rightupperleg", "rightthigh", "thighr", "upperlegr", "rthigh",
              "righthip", "rhip"),
    "knee_r": ("rightleg", "rightlowerleg", "rightlowleg", "shinr", "lowerlegr", "rshin",
               "rightshin", "rightknee", "rknee", "calfr"),
    "foot_r": ("rightfoot", "footr", "rfoot", "rightankle", "rankle"),
}
# a nominal adult: metres, T-pose, facing +z, left +x, y up (model/data/bvh.c's)
_NOMINAL: Dict[str, Tuple[float, float, float]] = {
    "head": (0, 1.66, 0), "neck": (0, 1.45, 0),
    "shoulder_l": (0.14, 1.45, 0), "shoulder_r": (-0.14, 1.45, 0),
    "elbow_l": (0.43, 1.45, 0), "elbow_r": (-0.43, 1.45, 0),
    "hand_l": (0.67, 1.45, 0), "hand_r": (-0.67, 1.45, 0),
    "hip_l": (0.105, 0.95, 0), "hip_r": (-0.105, 0.95, 0),
    "knee_l": (0.105, 0.52, 0), "knee_r": (-0.105, 0.52, 0),
    "foot_l": (0.105, 0.08, 0), "foot_r": (-0.105, 0.08, 0),
}


class Bvh:
    """A parsed BVH file: joints (dicts name, parent, offset, channels,
    first, end), frame_time (s) and motion ([frames][channels], degrees
    and file units)."""

    def __init__(self) -> None:
        self.joints: List[JSON] = []
        self.n_channels = 0
        self.frame_time = 0.0
        self.motion: List[List[float]] = []

    @property
    def frames(self) -> int:
        return len(self.motion)

    def find(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j["name"] == name:
                return i
        return -1


def _skeleton(skeleton: Union[str, JSON]) -> JSON:
    if isinstance(skeleton, dict):
        return skeleton
    if skeleton not in SKELETONS:
        raise ValueError(f"skeleton {skeleton!r}: expected hh8 or sbu15 (or a model's "
                         f"skeleton from GET /v1/models/NAME)")
    return SKELETONS[skeleton]


def parse_bvh(text: str, path: str = "<bvh>", max_frames: Optional[int] = None) -> Bvh:
    """Parse a BVH file's text; ValueError "path:line: what" on any error."""
    toks = [(m.group(), m.start()) for m in re.finditer(r"\S+", text.lstrip("\ufeff"))]
    src = text.lstrip("\ufeff")
    pos, line = 0, 1  # the line of each token, counted incrementally
    tl: List[int] = []
    for _, at in toks:
        line += src.count("\n", pos, at)
        pos = at
        tl.append(line)
    i = 0
    last_line = line + src.count("\n", pos)

    def fail(msg: str, at: Optional[int] = None) -> ValueError:
        k = i if at is None else at
        return ValueError(f"{path}:{tl[k] if k < len(tl) else last_line}: {msg}")

    def show(k: int) -> str:
        return "the end of the file" if k >= len(toks) else json.dumps(toks[k][0][:24])

    def word() -> str:
        nonlocal i
        w = toks[i][0] if i < len(toks) else ""
        i += 1
        return w

    def expect(w: str) -> None:
        if word() != w:
            raise fail(f"expected {w}, got {show(i - 1)}", i - 1)

    def number(what: str) -> float:
        w = word()
        try:
            v = float(w)
        except ValueError:
            raise fail(f"{what}: expected a number, got {show(i - 1)}", i - 1) from None
        if not (abs(v) <= _MAX_VALUE):
            raise fail(f"{what}: {show(i - 1)} is out of range (|x| <= {_MAX_VALUE:g})", i - 1)
        return v

    b = Bvh()
    if word() != "HIERARCHY":
        raise fail(f"expected HIERARCHY, got {show(i - 1)} (not a BVH file?)", i - 1)
    if word() != "ROOT":
        raise fail(f"expected ROOT, got {show(i - 1)}", i - 1)

    def joint(parent: int, kind: str) -> None:
        nonlocal i
        name = word()
        if not name or name == "{":
            raise fail(f"{kind}: expected a name, got {show(i - 1)}", i - 1)
        if len(name.encode()) >= 64:
            raise fail(f"{kind} {show(i - 1)}: the name has {len(name.encode())} bytes, at most 63",
                       i - 1)
        if any(ord(c) < 32 or ord(c) == 127 for c in name):
            raise fail(f"{kind} {show(i - 1)}: a control character in the name", i - 1)
        if len(b.joints) >= _MAX_JOINTS:
            raise fail(f"{kind}: more than {_MAX_JOINTS} joints", i - 1)
        j: JSON = {"name": name, "parent": parent, "channels": [], "first": b.n_channels,
                   "end": None}
        b.joints.append(j)
        expect("{")
        if word() != "OFFSET":
            raise fail(f"{kind} {name}: expected OFFSET, got {show(i - 1)}", i - 1)
        j["offset"] = [number("OFFSET") for _ in range(3)]
        if i < len(toks) and toks[i][0] == "CHANNELS":
            i += 1
            at = i
            w = word()
            if not w.isdigit() or len(w) > 10:
                raise fail(f"CHANNELS: expected a count, got {show(at)}", at)
            if int(w) > 6:
                raise fail(f"CHANNELS: {int(w)} channels, expected 0..6", at)
            for _ in range(int(w)):
                c = word().lower()
                if c not in _CHANNELS:
                    raise fail(f"CHANNELS of {name}: {show(i - 1)} is not a channel "
                               f"(Xposition, ..., Zrotation)", i - 1)
                if _CHANNELS.index(c) in j["channels"]:
                    raise fail(f"CHANNELS of {name}: {_CHANNEL_NAMES[_CHANNELS.index(c)]} given "
                               f"twice", i - 1)
                j["channels"].append(_CHANNELS.index(c))
            j["first"] = b.n_channels
            b.n_channels += len(j["channels"])

    joint(-1, "ROOT")
    stack = [0]
    while stack:
        w = word()
        top = b.joints[stack[-1]]
        if w == "JOINT":
            joint(stack[-1], "JOINT")
            stack.append(len(b.joints) - 1)
        elif w == "End":
            at = i - 1
            expect("Site")
            if top["end"] is not None:
                raise fail(f"End Site: {top['name']} has one already", at)
            expect("{")
            expect("OFFSET")
            top["end"] = [number("End Site OFFSET") for _ in range(3)]
            expect("}")
        elif w == "}":
            stack.pop()
        else:
            raise fail(f"in {top['name']}: expected JOINT, End Site or }}, got {show(i - 1)}",
                       i - 1)
    w = word()
    if w == "ROOT":
        raise fail("a second ROOT: one skeleton a file is read", i - 1)
    if w != "MOTION":
        raise fail(f"expected MOTION after the hierarchy, got {show(i - 1)}", i - 1)
    if b.n_channels == 0:
        raise fail("no joint has CHANNELS: nothing moves", i - 1)
    w = word()
    if w == "Frames":
        expect(":")
    elif w != "Frames:":
        raise fail(f"expected Frames:, got {show(i - 1)}", i - 1)
    at = i
    w = word()
    if not w.isdigit() or len(w) > 10:
        raise fail(f"Frames: expected a count, got {show(at)}", at)
    frames = int(w)
    if max_frames and frames > max_frames:
        raise fail(f"Frames: {frames}, more than the limit of {max_frames}", at)
    if word() != "Frame":
        raise fail(f"expected Frame Time:, got {show(i - 1)}", i - 1)
    w = word()
    if w == "Time":
        expect(":")
    elif w != "Time:":
        raise fail(f"expected Frame Time:, got Frame {show(i - 1)}", i - 1)
    b.frame_time = number("Frame Time")
    if not 0 < b.frame_time <= 10:
        raise fail(f"Frame Time: {b.frame_time:g} seconds, expected more than 0 and at most 10",
                   i - 1)
    n = b.n_channels
    if len(toks) - i < frames * n:
        got = len(toks) - i
        raise fail(f"the file ends in frame {got // n} of {frames} (after {got} values of "
                   f"{frames * n})", len(toks))
    owner = [(j["name"], _CHANNEL_NAMES[c]) for j in b.joints for c in j["channels"]]
    for f in range(frames):
        row = []
        for c in range(n):
            w = word()
            try:
                v = float(w)
            except ValueError:
                raise fail(f"frame {f}, {owner[c][0]} {owner[c][1]}: expected a number, got "
                           f"{show(i - 1)}", i - 1) from None
            if not abs(v) <= _MAX_VALUE:
                raise fail(f"frame {f}, {owner[c][0]} {owner[c][1]}: {show(i - 1)} is out of "
                           f"range", i - 1)
            row.append(v)
        b.motion.append(row)
    if i < len(toks):
        raise fail(f"{show(i)} after the {frames} frames that Frames: gives", i)
    return b


def _mat_axis(axis: int, deg: float) -> List[List[float]]:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    m = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    a, b = (axis + 1) % 3, (axis + 2) % 3
    m[a][a], m[a][b], m[b][a], m[b][b] = c, -s, s, c
    return m


def _mm(a: List[List[float]], b: List[List[float]]) -> List[List[float]]:
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _mv(m: List[List[float]], v: Sequence[float]) -> Vec:
    return [m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2] for i in range(3)]


def _mtv(m: List[List[float]], v: Sequence[float]) -> Vec:
    return [m[0][i] * v[0] + m[1][i] * v[1] + m[2][i] * v[2] for i in range(3)]


def bvh_fk(b: Bvh, frame: int) -> Tuple[List[Vec], List[Vec]]:
    """Joint positions and End Site positions (the joint's own where it has
    none) of a frame (-1: the rest pose), file units."""
    v = b.motion[frame] if frame >= 0 else None
    pos: List[Vec] = []
    rot: List[List[List[float]]] = []
    for j in b.joints:
        r = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        t = list(j["offset"])
        if v is not None:
            for k, c in enumerate(j["channels"]):
                x = v[j["first"] + k]
                if c < 3:
                    t[c] = x
                else:
                    r = _mm(r, _mat_axis(c - 3, x))
        if j["parent"] < 0:
            pos.append(t)
            rot.append(r)
        else:
            gp, pp = rot[j["parent"]], pos[j["parent"]]
            d = _mv(gp, t)
            pos.append([pp[k] + d[k] for k in range(3)])
            rot.append(_mm(gp, r))
    end = []
    for j, p, g in zip(b.joints, pos, rot):
        d = _mv(g, j["end"]) if j["end"] is not None else [0.0, 0.0, 0.0]
        end.append([p[k] + d[k] for k in range(3)])
    return pos, end


def _norm_name(s: str) -> str:
    return re.sub(r"[_.\- ]", "", s.rsplit(":", 1)[-1]).lower()


def bvh_map(b: Bvh, skeleton: Union[str, JSON] = "hh8") -> List[List[Tuple[int, float, bool]]]:
    """For each skeleton joint, [(BVH joint, weight, its End Site?)]: the
    joint map of model/data/bvh.h."""
    sk = _skeleton(skeleton)
    lm: Dict[str, int] = {}
    for idx, j in enumerate(b.joints):
        n = _norm_name(j["name"])
        for key, names in _LANDMARKS.items():
            if key not in lm and n in names:
                lm[key] = idx
    out: List[List[Tuple[int, float, bool]]] = []
    for name in sk["joints"]:
        exact = b.find(name)
        if exact >= 0:
            out.append([(exact, 1.0, False)])
        elif name == "head" and "head" in lm:
            h = lm["head"]
            kids = [k for k, j in enumerate(b.joints) if j["parent"] == h]
            if b.joints[h]["end"] is not None:
                out.append([(h, 0.5, False), (h, 0.5, True)])
            elif kids:
                out.append([(h, 0.5, False), (kids[0], 0.5, False)])
            else:
                out.append([(h, 1.0, False)])
        elif name == "neck" and "neck" not in lm and "shoulder_l" in lm and "shoulder_r" in lm:
            out.append([(lm["shoulder_l"], 0.5, False), (lm["shoulder_r"], 0.5, False)])
        elif name == "torso":
            if "shoulder_l" not in lm or "shoulder_r" not in lm:
                raise ValueError(f"skeleton {sk['name']}: joint torso needs both shoulders; the "
                                 f"BVH has no LeftArm/RightArm (or their other names)")
            f = 0.3 if sk["name"] == "hh8" else 0.5
            e = [(lm["shoulder_l"], (1 - f) / 2, False), (lm["shoulder_r"], (1 - f) / 2, False)]
            if "hip_l" in lm and "hip_r" in lm:
                e += [(lm["hip_l"], f / 2, False), (lm["hip_r"], f / 2, False)]
            else:
                e += [(lm.get("hips", 0), f, False)]
            out.append(e)
        elif name in lm:
            out.append([(lm[name], 1.0, False)])
        elif name in _LANDMARKS:
            raise ValueError(f"skeleton {sk['name']}: joint {name}: the BVH has none of "
                             f"{', '.join(_LANDMARKS[name][:4])}")
        else:
            raise ValueError(f"skeleton {sk['name']}: joint {name}: no BVH joint of that name, "
                             f"and not a joint the map knows")
    return out


def _apply(mp: List[List[Tuple[int, float, bool]]], pos: List[Vec], end: List[Vec]) -> List[Vec]:
    return [[sum(w * (end if e else pos)[j][k] for j, w, e in src) for k in range(3)]
            for src in mp]


def _nominal(sk: JSON, name: str) -> Optional[Tuple[float, float, float]]:
    if name == "torso":
        f = 0.3 if sk["name"] == "hh8" else 0.5
        return (0.0, 1.45 + f * (0.95 - 1.45), 0.0)
    return _NOMINAL.get(name)


def _dist(a: Sequence[float], b: Sequence[float]) -> float:
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


def bvh_detect_units(b: Bvh, skeleton: Union[str, JSON] = "hh8") -> str:
    """m, cm, mm, in or cmu: the skeleton's bones in the rest pose against a
    nominal adult's; ValueError when none is within a factor of 1.4."""
    sk = _skeleton(skeleton)
    q = _apply(bvh_map(b, sk), *bvh_fk(b, -1))
    file = nom = 0.0
    for a, c in sk["bones"]:
        na, nc = _nominal(sk, sk["joints"][a]), _nominal(sk, sk["joints"][c])
        if na is None or nc is None:
            continue
        file += _dist(q[a], q[c])
        nom += _dist(na, nc)
    if nom <= 0:
        raise ValueError(f"cannot tell the units: skeleton {sk['name']} has no bone the nominal "
                         f"adult knows (give the units)")
    r = file / nom
    best = min(BVH_UNITS, key=lambda u: abs(math.log(r / BVH_UNITS[u])) if r > 0 else 0)
    if r <= 0 or abs(math.log(r / BVH_UNITS[best])) > math.log(1.4):
        raise ValueError(f"cannot tell the units: the skeleton's bones sum to {file:.4g} file "
                         f"units, {r:.4g} units a metre of a nominal adult's (give the units)")
    return best


def bvh_to_poses(b: Bvh, skeleton: Union[str, JSON] = "hh8", units: Optional[str] = None,
                 fps: float = 30.0) -> Sequence3D:
    """The skeleton's poses (metres) from a parsed BVH; units None detects
    them; fps > 0 resamples (linear in the positions), 0 keeps the frames."""
    sk = _skeleton(skeleton)
    if not b.frames:
        raise ValueError("the BVH has no frames")
    mp = bvh_map(b, sk)
    u = units or bvh_detect_units(b, sk)
    if u not in BVH_UNITS:
        raise ValueError(f"units: expected one of {', '.join(BVH_UNITS)}, got {u!r}")
    scale = 1.0 / BVH_UNITS[u]
    cache: Dict[int, List[Vec]] = {}

    def at(i: int) -> List[Vec]:
        if i not in cache:
            if len(cache) > 2:
                cache.clear()
            cache[i] = _apply(mp, *bvh_fk(b, i))
        return cache[i]

    if fps and fps > 0:
        n = int(math.floor((b.frames - 1) * b.frame_time * fps + 1e-3)) + 1
    else:
        n = b.frames
    out: Sequence3D = []
    for t in range(n):
        s = t / fps / b.frame_time if fps and fps > 0 else float(t)
        i0 = int(math.floor(s + 1e-9))
        f = 0.0
        if i0 >= b.frames - 1:
            i0 = b.frames - 1
        else:
            f = s - i0 if s - i0 > 1e-9 else 0.0
        qa = at(i0)
        qb = at(i0 + 1) if f > 0 else qa
        out.append([[(qa[j][k] + f * (qb[j][k] - qa[j][k])) * scale for k in range(3)]
                    for j in range(len(mp))])
    return out


def read_bvh(path: str, skeleton: Union[str, JSON] = "hh8", units: Optional[str] = None,
             fps: float = 30.0) -> Sequence3D:
    """The skeleton's poses (metres, resampled to fps) from a BVH file."""
    with open(path, encoding="utf-8-sig") as f:
        return bvh_to_poses(parse_bvh(f.read(), path), skeleton, units, fps)


def _unit(v: Sequence[float]) -> Optional[Vec]:
    n = math.sqrt(sum(x * x for x in v))
    return [x / n for x in v] if n > 1e-9 else None


def _cross(a: Sequence[float], b: Sequence[float]) -> Vec:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _swing(u: Vec, v: Vec) -> List[List[float]]:
    c = sum(x * y for x, y in zip(u, v))
    k = _cross(u, v)
    s = math.sqrt(sum(x * x for x in k))
    if s < 1e-12:
        if c > 0:
            return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        i = min(range(3), key=lambda a: (abs(u[a]), a))
        e = [0.0, 0.0, 0.0]
        e[i] = 1.0
        kk = _unit(_cross(u, e)) or [1.0, 0.0, 0.0]
        return [[2 * kk[a] * kk[b] - (a == b) for b in range(3)] for a in range(3)]
    k = [x / s for x in k]
    K = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]]
    K2 = _mm(K, K)
    return [[(a == b) + s * K[a][b] + (1 - c) * K2[a][b] for b in range(3)] for a in range(3)]


def _frame(a: Vec, b: Vec) -> Optional[List[List[float]]]:
    d = sum(x * y for x, y in zip(a, b))
    e2 = _unit([b[i] - d * a[i] for i in range(3)])
    if e2 is None:
        return None
    e3 = _cross(a, e2)
    return [[a[i], e2[i], e3[i]] for i in range(3)]


def _euler_zxy(R: List[List[float]], prev: Optional[Sequence[float]]) -> Vec:
    x = math.asin(max(-1.0, min(1.0, R[2][1])))
    if abs(math.cos(x)) > 1e-9:
        y, z = math.atan2(-R[2][0], R[2][2]), math.atan2(-R[0][1], R[1][1])
    else:
        y, z = 0.0, math.atan2(R[1][0], R[0][0])
    d = math.degrees
    cands = [[d(z), d(x), d(y)], [d(z) + 180, 180 - d(x), d(y) + 180]]
    best, out = math.inf, cands[0]
    for ci, c in enumerate(cands):
        M = _mm(_mm(_mat_axis(2, c[0]), _mat_axis(0, c[1])), _mat_axis(1, c[2]))
        if ci and max(abs(M[i][j] - R[i][j]) for i in range(3) for j in range(3)) > 1e-9:
            continue
        a = []
        for k in range(3):
            v = c[k]
            if prev is not None:
                v += 360.0 * round((prev[k] - v) / 360.0)
            elif v > 180:
                v -= 360
            a.append(v)
        dd = sum(abs(a[k] - (prev[k] if prev is not None else 0.0)) for k in range(3))
        if dd < best:
            best, out = dd, a
    return out


def bvh_from_poses(frames: Sequence3D, skeleton: Union[str, JSON] = "hh8", fps: float = 30.0,
                   units: str = "cm", bone_lengths: Optional[Sequence[float]] = None,
                   stretch: bool = False) -> str:
    """A BVH (text) of poses [T][J][3] in metres on a skeleton (hh8, sbu15 or
    a model's from GET /v1/models/NAME): the hierarchy and rotations of
    model/data/bvh.h.  bone_lengths (metres, the skeleton's bone order; None:
    each bone's mean) fix the rigid skeleton; stretch adds position
    channels that keep every frame's own bone lengths."""
    sk = _skeleton(skeleton)
    names, bones, root = sk["joints"], [tuple(b) for b in sk["bones"]], sk["root"]
    J, U = len(names), BVH_UNITS.get(units)
    if U is None:
        raise ValueError(f"units: expected one of {', '.join(BVH_UNITS)}, got {units!r}")
    if not frames:
        raise ValueError("no frames")
    if len(bones) != J - 1:
        raise ValueError(f"skeleton {sk['name']}: {J} joints and {len(bones)} bones, not a tree")
    for t, p in enumerate(frames):
        if len(p) != J:
            raise ValueError(f"frame {t}: {len(p)} joints, the skeleton has {J}")
    par, order = {root: (-1, -1)}, [root]
    for a in order:
        for k, (x, y) in enumerate(bones):
            if a not in (x, y):
                continue
            c = y if x == a else x
            if par[a][0] == c and par[a][1] == k:
                continue
            if c in par:
                raise ValueError(f"skeleton {sk['name']}: bones form a cycle at {names[c]}")
            par[c] = (a, k)
            order.append(c)
    if len(order) != J:
        raise ValueError(f"skeleton {sk['name']}: not every joint is reachable from the root")
    lens = []
    for k, (a, c) in enumerate(bones):
        L = bone_lengths[k] if bone_lengths and bone_lengths[k] and bone_lengths[k] > 0 else \
            sum(_dist(p[a], p[c]) for p in frames) / len(frames)
        if L <= 1e-6:
            raise ValueError(f"bone {names[a]}-{names[c]} has no length")
        lens.append(L)

    def rest_dir(a: int, c: int) -> Vec:
        na, nc = _nominal(sk, names[a]), _nominal(sk, names[c])
        if na is not None and nc is not None:
            u = _unit([nc[i] - na[i] for i in range(3)])
            if u:
                return u
        return [0.0, 1.0, 0.0]

    # nodes depth first: (joint, child or -1, parent node, is_branch)
    nodes: List[JSON] = []
    node_of: Dict[int, int] = {}
    stack: List[Tuple[int, int, bool]] = [(root, -1, False)]
    while stack:
        j, pn, via = stack.pop()
        if via:
            nodes.append({"joint": par[j][0], "child": j, "parent": pn, "branch": True})
            pn = len(nodes) - 1
        kids = [c for c in order if c in par and par[c][0] == j]
        kids.sort(key=lambda c: par[c][1])
        node_of[j] = len(nodes)
        nodes.append({"joint": j, "child": kids[0] if kids else -1, "parent": pn, "branch": False})
        me = len(nodes) - 1
        for k in reversed(range(len(kids))):
            stack.append((kids[k], me, k > 0))
    out = ["HIERARCHY"]
    first = 0
    for n in nodes:
        j = n["joint"]
        if n["branch"]:
            n["name"] = f"{names[j]}_to_{names[n['child']]}"
            n["offset"] = [0.0, 0.0, 0.0]
        else:
            n["name"] = names[j]
            n["offset"] = ([x * lens[par[j][1]] * U for x in rest_dir(par[j][0], j)]
                           if par[j][0] >= 0 else [0.0, 0.0, 0.0])
        n["six"] = n["parent"] < 0 or (stretch and not n["branch"])
        n["first"] = first
        first += 6 if n["six"] else 3
    for n in nodes:
        if n["child"] >= 0:
            n["aim"] = _unit(nodes[node_of[n["child"]]]["offset"]) or [0.0, 1.0, 0.0]

    def emit(i: int, depth: int) -> None:
        n, ind = nodes[i], " " * depth
        out.append(f"{ind}{'ROOT' if n['parent'] < 0 else 'JOINT'} {n['name']}")
        out.append(ind + "{")
        out.append(ind + " OFFSET %.6f %.6f %.6f" % tuple(n["offset"]))
        out.append(ind + (" CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
                          "Yrotation" if n["six"] else " CHANNELS 3 Zrotation Xrotation Yrotation"))
        for k, m in enumerate(nodes):
            if m["parent"] == i:
                emit(k, depth + 1)
        if n["child"] < 0:
            j = n["joint"]
            e = [x * 0.4 * lens[par[j][1]] * U for x in rest_dir(par[j][0], j)]
            out.extend([ind + " End Site", ind + " {", ind + "  OFFSET %.6f %.6f %.6f" % tuple(e),
                        ind + " }"])
        out.append(ind + "}")

    emit(0, 0)
    out += ["MOTION", f"Frames: {len(frames)}", "Frame Time: %.10g" % (1.0 / fps)]
    fl, fr = sk["facing"]
    face_rest = None
    if _nominal(sk, names[fl]) and _nominal(sk, names[fr]):
        face_rest = _unit([a - b for a, b in zip(_nominal(sk, names[fl]), _nominal(sk, names[fr]))])
    face_rest = face_rest or [1.0, 0.0, 0.0]
    prev: Optional[List[float]] = None
    for p in frames:
        G: List[List[List[float]]] = []
        vals: List[float] = []
        for i, n in enumerate(nodes):
            Gp = G[n["parent"]] if n["parent"] >= 0 else [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0],
                                                           [0.0, 0.0, 1.0]]
            R = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
            if n["child"] >= 0:
                d = _unit([p[n["child"]][k] - p[n["joint"]][k] for k in range(3)])
                if d is not None:
                    w = _mtv(Gp, d)
                    R = None  # type: ignore[assignment]
                    if i == 0:
                        f = _unit([p[fl][k] - p[fr][k] for k in range(3)])
                        Fr = _frame(n["aim"], face_rest) if f else None
                        Ft = _frame(w, f) if f else None
                        if Fr and Ft:
                            R = [[sum(Ft[a][k] * Fr[c][k] for k in range(3)) for c in range(3)]
                                 for a in range(3)]
                    if R is None:
                        R = _swing(n["aim"], w)
            G.append(_mm(Gp, R))
            pv = prev[n["first"]:n["first"] + (6 if n["six"] else 3)] if prev else None
            if i == 0:
                vals += [x * U for x in p[n["joint"]]]
                vals += _euler_zxy(R, pv[3:] if pv else None)
            elif n["six"]:
                j = n["joint"]
                L = _dist(p[j], p[par[j][0]])
                vals += [x * L * U for x in (_unit(n["offset"]) or [0.0, 1.0, 0.0])]
                vals += _euler_zxy(R, pv[3:] if pv else None)
            else:
                vals += _euler_zxy(R, pv)
        prev = vals
        out.append(" ".join("%.6f" % v for v in vals))
    return "\n".join(out) + "\n"


def write_bvh(path: Union[str, "os.PathLike[str]"], frames: Sequence3D,
              skeleton: Union[str, JSON] = "hh8", fps: float = 30.0, units: str = "cm",
              bone_lengths: Optional[Sequence[float]] = None, stretch: bool = False) -> None:
    """Write poses (metres) as a BVH file (bvh_from_poses)."""
    text = bvh_from_poses(frames, skeleton, fps, units, bone_lengths, stretch)
    with open(path, "w") as f:
        f.write(text)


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
                       help="JSON, CSV, an hh dataset .txt, an SBU skeleton_pos.txt or a BVH")
        p.add_argument("--output", "-o", help="reaction.json (the whole answer), reaction.csv "
                       "(the reaction's frames) or reaction.bvh; default: JSON on stdout")
        p.add_argument("--model", help="model name (default: the input's, else the server's)")
        p.add_argument("--reactor-start", metavar="MOTION",
                       help="B's first pose for seeded models (a JSON pose or request, or "
                       "the first frame of a motion file)")
        p.add_argument("--units", choices=("m", "mm", "cm", "in", "cmu"),
                       help="units of CSV input (m or mm; default m; hh dataset files are mm) "
                       "or of BVH input (default: told from its skeleton)")
        p.add_argument("--skeleton", choices=tuple(SKELETONS),
                       help="the skeleton a BVH input is mapped onto and a BVH output written "
                       "on (default: the model's)")
        p.add_argument("--stretch", action="store_true",
                       help="a BVH output keeps each frame's bone lengths (position channels)")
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
            bvh_out = bool(a.output and a.output.lower().endswith(".bvh"))
            info: JSON = {}
            if a.skeleton:
                skeleton: Union[str, JSON] = a.skeleton
            elif bvh_out or _is_bvh(a.input) or (a.reactor_start and _is_bvh(a.reactor_start)):
                # the model's own skeleton and frame rate, from the server
                name = a.model or c.models().get("default")
                info = c.model(name) if name else {}
                skeleton = info.get("skeleton") or "hh8"
            else:
                skeleton = "hh8"
            fps = float(info.get("fps") or 30)
            body = read_motion(a.input, units=a.units, person=a.person, skeleton=skeleton,
                               fps=fps)
            model = a.model or body.get("model")
            rs = (read_pose(a.reactor_start, units=a.units, person=a.person, skeleton=skeleton)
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
            if bvh_out:
                write_bvh(a.output, reaction, skeleton=skeleton, fps=fps,
                          stretch=a.stretch)
            elif a.output and a.output.lower().endswith(".csv"):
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
