/* ws.c -- the RFC 6455 WebSocket codec (see ws.h). */
#include "ws.h"
#include "base.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <nettle/base64.h>
#include <nettle/sha1.h>

/* ---- errors and small helpers -------------------------------------------- */

__attribute__((format(printf, 4, 5))) static int fail(ws_error *e, int status, int close_code,
                                                      const char *fmt, ...)
{
    if (e) {
        va_list ap;
        e->status = status;
        e->close_code = close_code;
        va_start(ap, fmt);
        rg_verrorf(e->message, sizeof e->message, RG_EINVAL, fmt, ap); /* the one formatter */
        va_end(ap);
    }
    return -1;
}

static void clear_error(ws_error *e)
{
    if (e) {
        e->status = 0;
        e->close_code = 0;
        e->message[0] = '\0';
    }
}

/* A header value for a message: printable ASCII, others as '?', cut at 32
 * characters with "...". */
static const char *quote(char *dst, size_t cap, const char *s, size_t n)
{
    size_t i, o = 0, max = 32;
    for (i = 0; i < n && i < max && o + 1 < cap; i++) {
        unsigned char c = (unsigned char)s[i];
        dst[o++] = (c >= 0x20 && c < 0x7f && c != '"' && c != '\\') ? (char)c : '?';
    }
    if (i < n && o + 4 < cap) {
        memcpy(dst + o, "...", 3);
        o += 3;
    }
    dst[o] = '\0';
    return dst;
}

static int is_ows(char c) { return c == ' ' || c == '\t'; }

/* s trimmed of spaces and tabs: start in *b, length returned. */
static size_t trim(const char *s, const char **b)
{
    size_t n = strlen(s);
    while (n && is_ows(*s))
        s++, n--;
    while (n && is_ows(s[n - 1]))
        n--;
    *b = s;
    return n;
}

static int lower(int c) { return c >= 'A' && c <= 'Z' ? c + ('a' - 'A') : c; }

/* 1 when the comma-separated list s holds token (ASCII case-insensitive). */
static int list_has(const char *s, const char *token)
{
    size_t tn = strlen(token);
    while (*s) {
        const char *b = s, *end;
        size_t n;
        while (*s && *s != ',')
            s++;
        end = s;
        while (b < end && is_ows(*b))
            b++;
        while (end > b && is_ows(end[-1]))
            end--;
        n = (size_t)(end - b);
        if (n == tn) {
            size_t i;
            for (i = 0; i < n && lower((unsigned char)b[i]) == lower((unsigned char)token[i]); i++)
                ;
            if (i == n)
                return 1;
        }
        if (*s == ',')
            s++;
    }
    return 0;
}

static const char *op_name(int op)
{
    switch (op) {
    case WS_OP_CONT: return "continuation";
    case WS_OP_TEXT: return "text";
    case WS_OP_BINARY: return "binary";
    case WS_OP_CLOSE: return "close";
    case WS_OP_PING: return "ping";
    case WS_OP_PONG: return "pong";
    default: return "unknown";
    }
}

static int op_known(int op)
{
    return op == WS_OP_CONT || op == WS_OP_TEXT || op == WS_OP_BINARY || op == WS_OP_CLOSE ||
           op == WS_OP_PING || op == WS_OP_PONG;
}

/* ---- the opening handshake ------------------------------------------------ */

static int b64_char(unsigned char c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '+' ||
           c == '/';
}

int ws_check_handshake(const ws_handshake *h, ws_error *e)
{
    char q[40];
    const char *b;
    size_t n, i;

    clear_error(e);
    if (!h)
        return fail(e, 500, 0, "handshake: no request");
    if (!h->method || strcmp(h->method, "GET") != 0)
        return fail(e, 405, 0, "method: a WebSocket upgrade must be GET, got \"%s\"",
                    h->method ? quote(q, sizeof q, h->method, strlen(h->method)) : "");
    if (h->http_version && strcmp(h->http_version, "HTTP/1.1") != 0)
        return fail(e, 400, 0, "HTTP version: a WebSocket upgrade needs HTTP/1.1, got \"%s\"",
                    quote(q, sizeof q, h->http_version, strlen(h->http_version)));
    if (!h->upgrade)
        return fail(e, 400, 0, "Upgrade: missing, expected \"websocket\"");
    if (!list_has(h->upgrade, "websocket"))
        return fail(e, 400, 0, "Upgrade: expected \"websocket\", got \"%s\"",
                    quote(q, sizeof q, h->upgrade, strlen(h->upgrade)));
    if (!h->connection)
        return fail(e, 400, 0, "Connection: missing, expected \"Upgrade\"");
    if (!list_has(h->connection, "upgrade"))
        return fail(e, 400, 0, "Connection: expected a list with \"Upgrade\", got \"%s\"",
                    quote(q, sizeof q, h->connection, strlen(h->connection)));
    if (!h->version)
        return fail(e, 426, 0, "Sec-WebSocket-Version: missing, this server speaks version 13");
    n = trim(h->version, &b);
    if (n != 2 || b[0] != '1' || b[1] != '3')
        return fail(e, 426, 0,
                    "Sec-WebSocket-Version: \"%s\" is not supported, this server speaks version 13",
                    quote(q, sizeof q, b, n));
    if (!h->key)
        return fail(e, 400, 0, "Sec-WebSocket-Key: missing");
    n = trim(h->key, &b);
    if (n != 24)
        return fail(e, 400, 0,
                    "Sec-WebSocket-Key: expected base64 of 16 bytes (24 characters), got %zu "
                    "characters",
                    n);
    for (i = 0; i < 22; i++)
        if (!b64_char((unsigned char)b[i]))
            return fail(e, 400, 0, "Sec-WebSocket-Key: not base64 at character %zu", i);
    if (b[22] != '=' || b[23] != '=')
        return fail(e, 400, 0,
                    "Sec-WebSocket-Key: expected base64 of 16 bytes, ending in \"==\"");
    {
        struct base64_decode_ctx ctx;
        uint8_t raw[BASE64_DECODE_LENGTH(24)];
        size_t got = sizeof raw;
        base64_decode_init(&ctx);
        if (!base64_decode_update(&ctx, &got, raw, 24, b) || !base64_decode_final(&ctx) ||
            got != 16)
            return fail(e, 400, 0,
                        "Sec-WebSocket-Key: not a canonical base64 encoding of 16 bytes");
    }
    return 0;
}

int ws_accept_key(const char *key, char out[WS_ACCEPT_SIZE])
{
    struct sha1_ctx ctx;
    uint8_t digest[SHA1_DIGEST_SIZE];
    const char *b;
    size_t n;

    if (!key || !out) {
        if (out)
            out[0] = '\0';
        return -1;
    }
    n = trim(key, &b);
    sha1_init(&ctx);
    sha1_update(&ctx, n, (const uint8_t *)b);
    sha1_update(&ctx, sizeof WS_GUID - 1, (const uint8_t *)WS_GUID);
    sha1_digest(&ctx, sizeof digest, digest);
    base64_encode_raw(out, sizeof digest, digest); /* 28 characters with the '=' */
    out[WS_ACCEPT_SIZE - 1] = '\0';
    return 0;
}

/* ---- frames ------------------------------------------------------------- */

void ws_mask(uint8_t *p, size_t n, const uint8_t key[4], size_t offset)
{
    uint8_t k[8];
    uint64_t k8, w;
    size_t i;

    for (i = 0; i < 8; i++)
        k[i] = key[(offset + i) & 3];
    memcpy(&k8, k, 8);
    for (i = 0; i + 8 <= n; i += 8) {
        memcpy(&w, p + i, 8);
        w ^= k8;
        memcpy(p + i, &w, 8);
    }
    for (; i < n; i++)
        p[i] ^= k[i & 3];
}

int ws_parse_frame(uint8_t *buf, size_t len, ws_role role, size_t max_payload, ws_frame *out,
                   size_t *consumed, ws_error *e)
{
    ws_frame f;
    size_t hl, len7;
    uint64_t plen;

    memset(&f, 0, sizeof f);
    if (out)
        *out = f;
    if (consumed)
        *consumed = 0;
    clear_error(e);
    if (!out || !consumed || (!buf && len))
        return fail(e, 0, WS_CLOSE_INTERNAL, "frame: bad arguments");
    if (len < 1)
        return 0;

    f.fin = buf[0] >> 7;
    f.opcode = buf[0] & 0x0f;
    if (buf[0] & 0x70)
        return fail(e, 0, WS_CLOSE_PROTOCOL, "frame: %s%s%sset, no extension was negotiated",
                    buf[0] & 0x40 ? "RSV1 " : "", buf[0] & 0x20 ? "RSV2 " : "",
                    buf[0] & 0x10 ? "RSV3 " : "");
    if (!op_known(f.opcode))
        return fail(e, 0, WS_CLOSE_PROTOCOL, "frame: unknown opcode 0x%x", (unsigned)f.opcode);
    if (f.opcode >= 8 && !f.fin)
        return fail(e, 0, WS_CLOSE_PROTOCOL, "frame: %s frame fragmented (FIN 0)",
                    op_name(f.opcode));
    if (len < 2) {
        *out = f;
        return 0;
    }

    f.masked = buf[1] >> 7;
    len7 = buf[1] & 0x7f;
    if (role == WS_SERVER && !f.masked)
        return fail(e, 0, WS_CLOSE_PROTOCOL, "frame: a client frame must be masked");
    if (role != WS_SERVER && f.masked)
        return fail(e, 0, WS_CLOSE_PROTOCOL, "frame: a server frame must not be masked");
    if (f.opcode >= 8 && len7 > WS_MAX_CONTROL)
        return fail(e, 0, WS_CLOSE_PROTOCOL, "frame: %s payload over 125 bytes",
                    op_name(f.opcode));

    if (len7 == 126) {
        if (len < 4) {
            *out = f;
            return 0;
        }
        plen = (uint64_t)buf[2] << 8 | buf[3];
        if (plen < 126)
            return fail(e, 0, WS_CLOSE_PROTOCOL,
                        "frame: length %u in the 16-bit form, expected the 7-bit form",
                        (unsigned)plen);
        hl = 4;
    } else if (len7 == 127) {
        int i;
        if (len >= 3 && (buf[2] & 0x80))
            return fail(e, 0, WS_CLOSE_PROTOCOL,
                        "frame: 64-bit length with its most significant bit set");
        if (len < 10) {
            *out = f;
            return 0;
        }
        plen = 0;
        for (i = 2; i < 10; i++)
            plen = plen << 8 | buf[i];
        if (plen < 65536)
            return fail(e, 0, WS_CLOSE_PROTOCOL,
                        "frame: length %llu in the 64-bit form, expected a shorter form",
                        (unsigned long long)plen);
        hl = 10;
    } else {
        plen = len7;
        hl = 2;
    }
    if (plen > max_payload || plen > (uint64_t)(SIZE_MAX - WS_MAX_HEADER))
        return fail(e, 0, WS_CLOSE_TOO_BIG, "frame: payload of %llu bytes, over the limit of %zu",
                    (unsigned long long)plen, max_payload);

    if (f.masked) {
        if (len < hl + 4) {
            *out = f;
            return 0;
        }
        memcpy(f.mask, buf + hl, 4);
        hl += 4;
    }
    f.header_len = hl;
    f.length = (size_t)plen;
    if (len - hl < f.length) {
        *out = f;
        return 0;
    }
    f.payload = buf + hl;
    if (f.masked)
        ws_mask(f.payload, f.length, f.mask, 0);
    *out = f;
    *consumed = hl + f.length;
    return 1;
}

/* ---- UTF-8 ---------------------------------------------------------------- */

/* Validator state: 0 between characters; else bits 0-7 the continuation
 * bytes still expected, 8-15 and 16-23 the range of the next one (this is
 * what rules out overlong forms, surrogates and values over U+10FFFF). */
#define UTF8_REJECT 0xffffffffu

static uint32_t utf8_state(unsigned need, unsigned lo, unsigned hi)
{
    return need | lo << 8 | hi << 16;
}

/* Run s[0..n) from state st; the new state, or UTF8_REJECT with *at the
 * offset of the offending byte. */
static uint32_t utf8_run(uint32_t st, const uint8_t *s, size_t n, size_t *at)
{
    size_t i;
    for (i = 0; i < n; i++) {
        unsigned c = s[i];
        if (st == 0) {
            if (c < 0x80)
                continue;
            else if (c < 0xc2)
                goto bad; /* a stray continuation byte, or C0/C1 (overlong) */
            else if (c < 0xe0)
                st = utf8_state(1, 0x80, 0xbf);
            else if (c == 0xe0)
                st = utf8_state(2, 0xa0, 0xbf); /* no overlong 3-byte forms */
            else if (c == 0xed)
                st = utf8_state(2, 0x80, 0x9f); /* no surrogates D800-DFFF */
            else if (c < 0xf0)
                st = utf8_state(2, 0x80, 0xbf);
            else if (c == 0xf0)
                st = utf8_state(3, 0x90, 0xbf); /* no overlong 4-byte forms */
            else if (c < 0xf4)
                st = utf8_state(3, 0x80, 0xbf);
            else if (c == 0xf4)
                st = utf8_state(3, 0x80, 0x8f); /* nothing over U+10FFFF */
            else
                goto bad;
        } else {
            unsigned need = st & 0xff, lo = (st >> 8) & 0xff, hi = (st >> 16) & 0xff;
            if (c < lo || c > hi)
                goto bad;
            st = need > 1 ? utf8_state(need - 1, 0x80, 0xbf) : 0;
        }
    }
    return st;
bad:
    if (at)
        *at = i;
    return UTF8_REJECT;
}

int ws_utf8_valid(const uint8_t *s, size_t n)
{
    if (!s)
        return n == 0;
    return utf8_run(0, s, n, NULL) == 0;
}

/* ---- messages ----------------------------------------------------------- */

static const uint8_t empty[1];

int ws_close_code_valid(int code)
{
    return (code >= 1000 && code <= 1003) || (code >= 1007 && code <= 1014) ||
           (code >= 3000 && code <= 4999);
}

int ws_parse_close(const uint8_t *p, size_t n, int *code, const char **reason,
                   size_t *reason_len, ws_error *e)
{
    int c;
    size_t at = 0;

    clear_error(e);
    if (code)
        *code = WS_CLOSE_NO_STATUS;
    if (reason)
        *reason = (const char *)empty;
    if (reason_len)
        *reason_len = 0;
    if (n == 0)
        return 0;
    if (!p)
        return fail(e, 0, WS_CLOSE_INTERNAL, "close: bad arguments");
    if (n == 1)
        return fail(e, 0, WS_CLOSE_PROTOCOL,
                    "close: payload of 1 byte, expected none or a 2-byte code");
    if (n > WS_MAX_CONTROL)
        return fail(e, 0, WS_CLOSE_PROTOCOL, "close: payload over 125 bytes");
    c = p[0] << 8 | p[1];
    if (!ws_close_code_valid(c))
        return fail(e, 0, WS_CLOSE_PROTOCOL, "close: code %d may not be sent", c);
    if (utf8_run(0, p + 2, n - 2, &at) != 0)
        return fail(e, 0, WS_CLOSE_INVALID_DATA, "close: reason not valid UTF-8 at byte %zu",
                    at);
    if (code)
        *code = c;
    if (reason)
        *reason = (const char *)p + 2;
    if (reason_len)
        *reason_len = n - 2;
    return 0;
}

void ws_assembler_init(ws_assembler *a, size_t max_message)
{
    memset(a, 0, sizeof *a);
    a->max_message = max_message;
}

void ws_assembler_free(ws_assembler *a)
{
    if (!a)
        return;
    free(a->buf);
    memset(a, 0, sizeof *a);
}

static void drop(ws_assembler *a)
{
    a->opcode = 0;
    a->len = 0;
    a->utf8 = 0;
}

static int append(ws_assembler *a, const uint8_t *p, size_t n, ws_error *e)
{
    size_t need = a->len + n; /* <= max_message, checked by the caller */
    if (need > a->cap) {
        size_t cap = a->cap ? a->cap : 4096;
        uint8_t *nb;
        while (cap < need)
            cap = cap > SIZE_MAX / 2 ? need : cap * 2;
        if (cap > a->max_message)
            cap = a->max_message > need ? a->max_message : need;
        nb = realloc(a->buf, cap);
        if (!nb) {
            drop(a);
            return fail(e, 0, WS_CLOSE_INTERNAL, "message: out of memory for %zu bytes", need);
        }
        a->buf = nb;
        a->cap = cap;
    }
    if (n)
        memcpy(a->buf + a->len, p, n);
    a->len = need;
    return 0;
}

int ws_assembler_feed(ws_assembler *a, const ws_frame *f, ws_message *msg, ws_error *e)
{
    const uint8_t *p;
    size_t at = 0;
    uint32_t st;

    if (msg)
        memset(msg, 0, sizeof *msg);
    clear_error(e);
    if (!a || !f || !msg || (!f->payload && f->length))
        return fail(e, 0, WS_CLOSE_INTERNAL, "message: bad arguments");
    p = f->payload ? f->payload : empty;

    switch (f->opcode) {
    case WS_OP_CLOSE:
        if (ws_parse_close(p, f->length, &msg->close_code, &msg->reason, &msg->reason_len, e) < 0)
            return -1;
        /* fall through */
    case WS_OP_PING:
    case WS_OP_PONG:
        if (!f->fin || f->length > WS_MAX_CONTROL)
            return fail(e, 0, WS_CLOSE_PROTOCOL, "frame: bad %s frame", op_name(f->opcode));
        msg->opcode = f->opcode;
        msg->data = p;
        msg->len = f->length;
        return 1;

    case WS_OP_TEXT:
    case WS_OP_BINARY:
        if (a->opcode) {
            int was = a->opcode;
            drop(a);
            return fail(e, 0, WS_CLOSE_PROTOCOL,
                        "message: a new %s frame inside a fragmented %s message",
                        op_name(f->opcode), op_name(was));
        }
        if (f->length > a->max_message)
            return fail(e, 0, WS_CLOSE_TOO_BIG, "message: %zu bytes, over the limit of %zu",
                        f->length, a->max_message);
        st = 0;
        if (f->opcode == WS_OP_TEXT) {
            st = utf8_run(0, p, f->length, &at);
            if (st == UTF8_REJECT)
                return fail(e, 0, WS_CLOSE_INVALID_DATA, "message: text not valid UTF-8 at byte %zu",
                            at);
            if (f->fin && st != 0)
                return fail(e, 0, WS_CLOSE_INVALID_DATA,
                            "message: text ends inside a UTF-8 sequence");
        }
        if (f->fin) {
            msg->opcode = f->opcode;
            msg->data = p;
            msg->len = f->length;
            return 1;
        }
        a->len = 0;
        if (append(a, p, f->length, e) < 0)
            return -1;
        a->opcode = f->opcode;
        a->utf8 = st;
        return 0;

    case WS_OP_CONT:
        if (!a->opcode)
            return fail(e, 0, WS_CLOSE_PROTOCOL,
                        "message: continuation frame with no message to continue");
        if (f->length > a->max_message - a->len) {
            drop(a);
            return fail(e, 0, WS_CLOSE_TOO_BIG, "message: over the limit of %zu bytes",
                        a->max_message);
        }
        if (a->opcode == WS_OP_TEXT) {
            st = utf8_run(a->utf8, p, f->length, &at);
            if (st == UTF8_REJECT) {
                size_t where = a->len + at;
                drop(a);
                return fail(e, 0, WS_CLOSE_INVALID_DATA,
                            "message: text not valid UTF-8 at byte %zu", where);
            }
            if (f->fin && st != 0) {
                drop(a);
                return fail(e, 0, WS_CLOSE_INVALID_DATA,
                            "message: text ends inside a UTF-8 sequence");
            }
            a->utf8 = st;
        }
        if (append(a, p, f->length, e) < 0)
            return -1;
        if (!f->fin)
            return 0;
        msg->opcode = a->opcode;
        msg->data = a->buf ? a->buf : empty;
        msg->len = a->len;
        a->opcode = 0;
        a->utf8 = 0;
        return 1;

    default:
        drop(a);
        return fail(e, 0, WS_CLOSE_PROTOCOL, "frame: unknown opcode 0x%x", (unsigned)f->opcode);
    }
}

/* ---- writers ------------------------------------------------------------ */

size_t ws_header_size(size_t len, int masked)
{
    size_t n = len < 126 ? 2 : len <= 0xffff ? 4 : 10;
    return n + (masked ? 4 : 0);
}

static int frame_ok(int opcode, int fin, const void *payload, size_t len)
{
    if (!op_known(opcode))
        return 0;
    if (opcode >= 8 && (len > WS_MAX_CONTROL || !fin))
        return 0;
    if (len && !payload)
        return 0;
    if ((uint64_t)len >> 63)
        return 0;
    return 1;
}

/* out has room for ws_header_size(len, mask != NULL) + len bytes. */
static size_t put_frame(uint8_t *out, int opcode, int fin, const void *payload, size_t len,
                        const uint8_t *mask)
{
    size_t hl = 2;
    uint8_t mb = mask ? 0x80 : 0;

    out[0] = (uint8_t)((fin ? 0x80 : 0) | opcode);
    if (len < 126) {
        out[1] = (uint8_t)(mb | len);
    } else if (len <= 0xffff) {
        out[1] = mb | 126;
        out[2] = (uint8_t)(len >> 8);
        out[3] = (uint8_t)len;
        hl = 4;
    } else {
        int i;
        uint64_t l = len;
        out[1] = mb | 127;
        for (i = 9; i >= 2; i--, l >>= 8)
            out[i] = (uint8_t)l;
        hl = 10;
    }
    if (mask) {
        memcpy(out + hl, mask, 4);
        hl += 4;
    }
    if (len) {
        memmove(out + hl, payload, len);
        if (mask)
            ws_mask(out + hl, len, mask, 0);
    }
    return hl + len;
}

static size_t write_frame(uint8_t *out, size_t cap, int opcode, int fin, const void *payload,
                          size_t len, const uint8_t *mask)
{
    size_t hl;
    if (!out || !frame_ok(opcode, fin, payload, len))
        return 0;
    hl = ws_header_size(len, mask != NULL);
    if (cap < hl || len > cap - hl)
        return 0;
    return put_frame(out, opcode, fin, payload, len, mask);
}

size_t ws_write_frame(uint8_t *out, size_t cap, int opcode, int fin, const void *payload,
                      size_t len)
{
    return write_frame(out, cap, opcode, fin, payload, len, NULL);
}

size_t ws_write_client_frame(uint8_t *out, size_t cap, int opcode, int fin, const void *payload,
                             size_t len, const uint8_t mask[4])
{
    if (!mask)
        return 0;
    return write_frame(out, cap, opcode, fin, payload, len, mask);
}

int ws_close_payload(uint8_t out[WS_MAX_CONTROL], int code, const char *reason)
{
    size_t rl = reason ? strlen(reason) : 0;

    if (!out)
        return -1;
    if (code == 0)
        return rl ? -1 : 0;
    if (!ws_close_code_valid(code) || !ws_utf8_valid((const uint8_t *)reason, rl))
        return -1;
    if (rl > WS_MAX_CLOSE_REASON) {
        rl = WS_MAX_CLOSE_REASON;
        while (rl > 0 && ((unsigned char)reason[rl] & 0xc0) == 0x80)
            rl--;
    }
    out[0] = (uint8_t)(code >> 8);
    out[1] = (uint8_t)code;
    if (rl)
        memcpy(out + 2, reason, rl);
    return (int)(2 + rl);
}

size_t ws_write_close(uint8_t *out, size_t cap, int code, const char *reason)
{
    uint8_t p[WS_MAX_CONTROL];
    int n = ws_close_payload(p, code, reason);
    if (n < 0)
        return 0;
    return ws_write_frame(out, cap, WS_OP_CLOSE, 1, p, (size_t)n);
}

int ws_buf_frame(ws_buf *b, int opcode, int fin, const void *payload, size_t len,
                 const uint8_t *mask)
{
    size_t need;
    if (!b || !frame_ok(opcode, fin, payload, len))
        return -1;
    need = ws_header_size(len, mask != NULL);
    if (len > SIZE_MAX - need || b->len > SIZE_MAX - need - len)
        return -1;
    need += len + b->len;
    if (need > b->cap) {
        size_t cap = b->cap ? b->cap : 256;
        uint8_t *nb;
        while (cap < need)
            cap = cap > SIZE_MAX / 2 ? need : cap * 2;
        nb = realloc(b->data, cap);
        if (!nb)
            return -1;
        b->data = nb;
        b->cap = cap;
    }
    b->len += put_frame(b->data + b->len, opcode, fin, payload, len, mask);
    return 0;
}

int ws_buf_close(ws_buf *b, int code, const char *reason, const uint8_t *mask)
{
    uint8_t p[WS_MAX_CONTROL];
    int n = ws_close_payload(p, code, reason);
    if (n < 0)
        return -1;
    return ws_buf_frame(b, WS_OP_CLOSE, 1, p, (size_t)n, mask);
}

void ws_buf_free(ws_buf *b)
{
    if (!b)
        return;
    free(b->data);
    memset(b, 0, sizeof *b);
}
