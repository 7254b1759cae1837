"""Every answer is the error JSON (issue #12, defects 9 and 10): requests
libmicrohttpd refuses before any callback of the daemon runs (its own HTML
pages until now), requests it used never to answer, and what percent-decoding
or a NUL byte used to hide.  Raw sockets: no client library would send
these."""
import json
import socket

import pytest
import requests

TIMEOUT = 30


def exchange(port, data, timeout=TIMEOUT):
    """Send data (closing our side when done), read the whole answer:
    (status, headers lowercased, body)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    try:
        try:
            s.sendall(data)
        except OSError:
            pass  # answered and closed before the request was all in
        out = b""
        while True:
            try:
                d = s.recv(65536)
            except ConnectionResetError:
                break
            if not d:
                break
            out += d
            h, sep, body = out.partition(b"\r\n\r\n")
            if sep:
                cl = [int(x.split(b":", 1)[1]) for x in h.split(b"\r\n")[1:]
                      if x.lower().startswith(b"content-length:")]
                if cl and len(body) >= cl[0]:
                    break
    finally:
        s.close()
    h, _, body = out.partition(b"\r\n\r\n")
    assert h, f"no answer to {data[:120]!r}"
    lines = h.decode("latin-1").split("\r\n")
    hdrs = {k.strip().lower(): v.strip() for k, v in (x.split(":", 1) for x in lines[1:] if ":" in x)}
    return int(lines[0].split()[1]), hdrs, body


def error_json(status, hdrs, body, want):
    assert status == want, (status, body[:300])
    assert hdrs.get("content-type", "").startswith("application/json"), (hdrs, body[:300])
    assert int(hdrs["content-length"]) == len(body)
    e = json.loads(body)["error"]
    assert e["code"] == want and set(e) == {"code", "type", "message"}, e
    return e


def post_head(extra=b"", path=b"/v1/react"):
    return b"POST " + path + b" HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n" + extra


CASES = [
    # libmicrohttpd's own refusals
    ("bad content-length", post_head(b"Content-Length: 12x\r\n\r\n{}"), 400,
     "content-length: not a valid length"),
    ("content-length 2^64", post_head(b"Content-Length: 18446744073709551616\r\n\r\n{}"), 413,
     "content-length: too large"),
    ("bad chunk", post_head(b"Transfer-Encoding: chunked\r\n\r\nzz\r\n{}\r\n0\r\n\r\n"), 400,
     "body: malformed chunked encoding"),
    ("header line without a colon", b"GET /healthz HTTP/1.1\r\nHost: x\r\nno colon here\r\n\r\n",
     400, "request: malformed HTTP (a request or header line that does not parse)"),
    ("200 KB URL", b"GET /" + b"a" * 200000 + b" HTTP/1.1\r\nHost: x\r\n\r\n", 414,
     "uri: too long"),
    ("10,000 headers", b"GET /healthz HTTP/1.1\r\nHost: x\r\n" +
     b"".join(b"X-H%d: v\r\n" % i for i in range(10000)) + b"\r\n", 431,
     "headers: too large or too many"),
    ("HTTP/2.0", b"GET /healthz HTTP/2.0\r\nHost: x\r\n\r\n", 505,
     "http version: not supported (HTTP/1.0 and HTTP/1.1 are)"),
    # never answered before
    ("5,000 query parameters", b"GET /healthz?" + b"&".join(b"a%d=1" % i for i in range(5000)) +
     b" HTTP/1.1\r\nHost: x\r\n\r\n", 400, "query: more than 64 parameters"),
    ("Transfer-Encoding: gzip", post_head(b"Transfer-Encoding: gzip\r\n\r\n\x1f\x8b\x08\x00"), 501,
     'transfer-encoding: "gzip" is not supported (only chunked)'),
    # accepted before
    ("%00 in the path", b"GET /web/viewer.js%00.png HTTP/1.1\r\nHost: x\r\n\r\n", 400,
     "uri: %00 (a NUL byte) is not allowed"),
    ("%2f in the path", b"GET /v1%2fmodels HTTP/1.1\r\nHost: x\r\n\r\n", 400,
     "path: an encoded slash (%2F) is not allowed"),
    ("HTTP/1.1 without Host", b"GET /healthz HTTP/1.1\r\n\r\n", 400,
     "host: missing (HTTP/1.1 requires a Host header)"),
    ("NUL in a header value", b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-A: b\x00junk\r\n\r\n", 400,
     "headers: a header value has a NUL byte"),
    ("UTF-8 BOM in the body", post_head(b"Content-Length: 16\r\n\r\n\xef\xbb\xbf{\"actor\": []}"),
     400, "body: starts with a UTF-8 byte order mark (send the JSON without one)"),
]


@pytest.mark.parametrize("name,data,status,message", CASES, ids=[c[0] for c in CASES])
def test_error_is_json(daemon, name, data, status, message):
    st, hdrs, body = exchange(daemon.port, data)
    assert error_json(st, hdrs, body, status)["message"] == message
    # and the daemon goes on
    assert requests.get(daemon.url("/healthz"), timeout=TIMEOUT).status_code == 200


def test_refused_requests_are_logged(daemon):
    """Those refused once the request line is in get an access-log line
    (method "-": the headers never were); one refused in the request line
    itself (HTTP/2.0, a URI too long) only libmicrohttpd's warning."""
    exchange(daemon.port, b"GET /healthz HTTP/1.1\r\nHost: x\r\n" +
             b"".join(b"X-H%d: v\r\n" % i for i in range(10000)) + b"\r\n")
    daemon.wait_log(r'access: - "/healthz" 431 ')
    exchange(daemon.port, post_head(b"Content-Length: 12x\r\n\r\n{}"))
    daemon.wait_log(r'access: - "/v1/react" 400 ')


def test_what_still_works(daemon):
    """The checks leave ordinary requests alone: HTTP/1.0 without Host,
    percent-encoding other than %00 and %2F, a lowercase chunked, a few
    query parameters."""
    st, _, body = exchange(daemon.port, b"GET /healthz HTTP/1.0\r\n\r\n")
    assert st == 200 and json.loads(body) == {"status": "ok"}
    st, _, _ = exchange(daemon.port, b"GET /v1/models/hh%38 HTTP/1.1\r\nHost: x\r\n\r\n")
    assert st == 200
    req = json.dumps({"actor": [[[0.1 * j, 1 + 0.1 * j, 0.05 * j] for j in range(8)]] * 2}).encode()
    st, _, body = exchange(daemon.port, post_head(b"Transfer-Encoding: Chunked\r\n\r\n") +
                           b"%x\r\n%s\r\n0\r\n\r\n" % (len(req), req))
    assert st == 200 and json.loads(body)["frames"] == 2
    st, _, _ = exchange(daemon.port, b"GET /healthz?" + b"&".join(b"a%d=1" % i for i in range(63)) +
                        b" HTTP/1.1\r\nHost: x\r\n\r\n")
    assert st == 200
    st, _, _ = exchange(daemon.port, b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-A:  two spaces \r\n"
                        b"X-B:none\r\n\r\n")
    assert st == 200
