/* test_ws.c -- the WebSocket codec (proto/ws.h): RFC 6455's own examples,
 * incremental parsing, malformed frames and messages, the handshake. */
#include <stdint.h>
#include <stdlib.h>

#include "test.h"
#include "ws.h"

static const uint8_t MASK[4] = {0x37, 0xfa, 0x21, 0x3d}; /* RFC 6455 5.7 */

/* Parse exactly one whole frame from a copy of b[0..n). */
static int parse1(const uint8_t *b, size_t n, ws_role role, size_t max, ws_frame *f,
                  uint8_t *copy, ws_error *e)
{
    size_t used = 0;
    int r;
    memcpy(copy, b, n);
    r = ws_parse_frame(copy, n, role, max, f, &used, e);
    if (r == 1 && used != n)
        return 99;
    return r;
}

static ws_handshake good_handshake(void)
{
    ws_handshake h = {"GET", "HTTP/1.1", "websocket", "Upgrade", "13", "dGhlIHNhbXBsZSBub25jZQ=="};
    return h;
}

/* ---- RFC 6455 examples ------------------------------------------------------ */

static void test_accept_key(void)
{
    char acc[WS_ACCEPT_SIZE];
    CHECK(ws_accept_key("dGhlIHNhbXBsZSBub25jZQ==", acc) == 0, "accept");
    CHECK(strcmp(acc, "s3pPLMBiTxaQ9kYGzzhZRbK+xOo=") == 0, "got %s", acc);
    CHECK(ws_accept_key("  dGhlIHNhbXBsZSBub25jZQ==\t", acc) == 0, "accept trimmed");
    CHECK(strcmp(acc, "s3pPLMBiTxaQ9kYGzzhZRbK+xOo=") == 0, "trimmed: got %s", acc);
    /* another key (Wikipedia's example), checked against Python's hashlib */
    CHECK(ws_accept_key("x3JJHMbDL1EzLkh9GBhXDw==", acc) == 0, "accept 2");
    CHECK(strcmp(acc, "HSmrc0sMlYUkAGmm5OPpG2HaGWk=") == 0, "got %s", acc);
    CHECK(ws_accept_key(NULL, acc) == -1 && acc[0] == '\0', "NULL key");
}

static void test_rfc_unmasked_text(void)
{
    const uint8_t b[] = {0x81, 0x05, 0x48, 0x65, 0x6c, 0x6c, 0x6f};
    uint8_t c[sizeof b], out[16];
    ws_frame f;
    ws_error e;
    CHECK(parse1(b, sizeof b, WS_CLIENT, 1024, &f, c, &e) == 1, "%s", e.message);
    CHECK(f.fin == 1 && f.opcode == WS_OP_TEXT && !f.masked && f.header_len == 2, "header");
    CHECK(f.length == 5 && memcmp(f.payload, "Hello", 5) == 0, "payload");
    CHECK(ws_write_frame(out, sizeof out, WS_OP_TEXT, 1, "Hello", 5) == sizeof b, "write");
    CHECK(memcmp(out, b, sizeof b) == 0, "bytes");
    /* a server must refuse it: a client frame must be masked */
    CHECK(parse1(b, sizeof b, WS_SERVER, 1024, &f, c, &e) == -1, "unmasked accepted");
    CHECK(e.close_code == 1002, "code %d", e.close_code);
}

static void test_rfc_masked_text(void)
{
    const uint8_t b[] = {0x81, 0x85, 0x37, 0xfa, 0x21, 0x3d, 0x7f, 0x9f, 0x4d, 0x51, 0x58};
    uint8_t c[sizeof b], out[16];
    ws_frame f;
    ws_error e;
    CHECK(parse1(b, sizeof b, WS_SERVER, 1024, &f, c, &e) == 1, "%s", e.message);
    CHECK(f.fin && f.opcode == WS_OP_TEXT && f.masked && f.header_len == 6, "header");
    CHECK(memcmp(f.mask, MASK, 4) == 0, "mask key");
    CHECK(f.length == 5 && memcmp(f.payload, "Hello", 5) == 0, "unmasked in place");
    CHECK(f.payload == c + 6, "payload points into buf");
    CHECK(ws_write_client_frame(out, sizeof out, WS_OP_TEXT, 1, "Hello", 5, MASK) == sizeof b,
          "write");
    CHECK(memcmp(out, b, sizeof b) == 0, "bytes");
    CHECK(parse1(b, sizeof b, WS_CLIENT, 1024, &f, c, &e) == -1 && e.close_code == 1002,
          "a client must refuse a masked frame");
}

static void test_rfc_fragmented(void)
{
    const uint8_t b[] = {0x01, 0x03, 0x48, 0x65, 0x6c, 0x80, 0x02, 0x6c, 0x6f};
    uint8_t c[sizeof b], out[16];
    ws_frame f;
    ws_message m;
    ws_error e;
    ws_assembler a;
    size_t used;

    memcpy(c, b, sizeof b);
    ws_assembler_init(&a, 1024);
    CHECK(ws_parse_frame(c, sizeof b, WS_CLIENT, 1024, &f, &used, &e) == 1, "%s", e.message);
    CHECK(used == 5 && !f.fin && f.opcode == WS_OP_TEXT && f.length == 3, "first");
    CHECK(ws_assembler_feed(&a, &f, &m, &e) == 0, "first fragment stored: %s", e.message);
    CHECK(ws_parse_frame(c + 5, 4, WS_CLIENT, 1024, &f, &used, &e) == 1, "%s", e.message);
    CHECK(used == 4 && f.fin && f.opcode == WS_OP_CONT && f.length == 2, "second");
    CHECK(ws_assembler_feed(&a, &f, &m, &e) == 1, "message: %s", e.message);
    CHECK(m.opcode == WS_OP_TEXT && m.len == 5 && memcmp(m.data, "Hello", 5) == 0, "Hello");
    ws_assembler_free(&a);

    CHECK(ws_write_frame(out, sizeof out, WS_OP_TEXT, 0, "Hel", 3) == 5, "write 1");
    CHECK(ws_write_frame(out + 5, sizeof out - 5, WS_OP_CONT, 1, "lo", 2) == 4, "write 2");
    CHECK(memcmp(out, b, sizeof b) == 0, "bytes");
}

static void test_rfc_ping_pong(void)
{
    const uint8_t ping[] = {0x89, 0x05, 0x48, 0x65, 0x6c, 0x6c, 0x6f};
    const uint8_t pong[] = {0x8a, 0x85, 0x37, 0xfa, 0x21, 0x3d, 0x7f, 0x9f, 0x4d, 0x51, 0x58};
    uint8_t c[16], out[16];
    ws_frame f;
    ws_message m;
    ws_error e;
    ws_assembler a;

    ws_assembler_init(&a, 1024);
    CHECK(parse1(ping, sizeof ping, WS_CLIENT, 1024, &f, c, &e) == 1, "%s", e.message);
    CHECK(f.opcode == WS_OP_PING && f.length == 5 && memcmp(f.payload, "Hello", 5) == 0, "ping");
    CHECK(ws_assembler_feed(&a, &f, &m, &e) == 1 && m.opcode == WS_OP_PING && m.len == 5, "msg");
    CHECK(parse1(pong, sizeof pong, WS_SERVER, 1024, &f, c, &e) == 1, "%s", e.message);
    CHECK(f.opcode == WS_OP_PONG && f.length == 5 && memcmp(f.payload, "Hello", 5) == 0, "pong");
    CHECK(ws_assembler_feed(&a, &f, &m, &e) == 1 && m.opcode == WS_OP_PONG, "msg");
    ws_assembler_free(&a);

    CHECK(ws_write_frame(out, sizeof out, WS_OP_PING, 1, "Hello", 5) == sizeof ping, "write ping");
    CHECK(memcmp(out, ping, sizeof ping) == 0, "ping bytes");
    CHECK(ws_write_client_frame(out, sizeof out, WS_OP_PONG, 1, "Hello", 5, MASK) == sizeof pong,
          "write pong");
    CHECK(memcmp(out, pong, sizeof pong) == 0, "pong bytes");
}

static void test_rfc_long_lengths(void)
{
    size_t sizes[2] = {256, 65536};
    int k;
    for (k = 0; k < 2; k++) {
        size_t n = sizes[k], hl = k == 0 ? 4 : 10, i;
        uint8_t *p = malloc(n), *out = malloc(n + 14), *c = malloc(n + 14);
        ws_frame f;
        ws_error e;
        for (i = 0; i < n; i++)
            p[i] = (uint8_t)(i * 7 + 1);
        CHECK(ws_header_size(n, 0) == hl, "header size");
        CHECK(ws_write_frame(out, n + hl, WS_OP_BINARY, 1, p, n) == n + hl, "write %zu", n);
        CHECK(ws_write_frame(out, n + hl - 1, WS_OP_BINARY, 1, p, n) == 0, "cap too small");
        if (k == 0) {
            const uint8_t h[] = {0x82, 0x7e, 0x01, 0x00};
            CHECK(memcmp(out, h, 4) == 0, "256-byte header");
        } else {
            const uint8_t h[] = {0x82, 0x7f, 0, 0, 0, 0, 0, 0x01, 0x00, 0x00};
            CHECK(memcmp(out, h, 10) == 0, "64 KiB header");
        }
        CHECK(parse1(out, n + hl, WS_CLIENT, n, &f, c, &e) == 1, "%s", e.message);
        CHECK(f.header_len == hl && f.length == n && memcmp(f.payload, p, n) == 0, "payload");
        /* masked, as a client sends it */
        CHECK(ws_write_client_frame(out, n + hl + 4, WS_OP_BINARY, 1, p, n, MASK) == n + hl + 4,
              "client write");
        CHECK(out[1] == (k == 0 ? 0xfe : 0xff), "mask bit and length form");
        CHECK(parse1(out, n + hl + 4, WS_SERVER, n, &f, c, &e) == 1, "%s", e.message);
        CHECK(f.length == n && memcmp(f.payload, p, n) == 0, "unmasked payload");
        /* one byte over the limit */
        CHECK(parse1(out, n + hl + 4, WS_SERVER, n - 1, &f, c, &e) == -1, "limit");
        CHECK(e.close_code == 1009, "code %d", e.close_code);
        free(p);
        free(out);
        free(c);
    }
}

/* ---- incremental parsing ---------------------------------------------------- */

/* A client's stream: masked "Hel" + ping + "lo" (fragmented), a 300-byte
 * binary, an empty text, a close 1000 "bye". */
static size_t build_stream(ws_buf *b, uint8_t *big)
{
    size_t i;
    for (i = 0; i < 300; i++)
        big[i] = (uint8_t)i;
    ws_buf_frame(b, WS_OP_TEXT, 0, "Hel", 3, MASK);
    ws_buf_frame(b, WS_OP_PING, 1, "p", 1, MASK);
    ws_buf_frame(b, WS_OP_CONT, 1, "lo", 2, MASK);
    ws_buf_frame(b, WS_OP_BINARY, 1, big, 300, MASK);
    ws_buf_frame(b, WS_OP_TEXT, 1, NULL, 0, MASK);
    ws_buf_close(b, 1000, "bye", MASK);
    return b->len;
}

static void test_byte_by_byte(void)
{
    ws_buf b = {0};
    uint8_t big[300], *in;
    size_t total = build_stream(&b, big), have = 0, fed, used;
    int nmsg = 0, nzero = 0;
    ws_assembler a;
    ws_frame f;
    ws_message m;
    ws_error e;

    CHECK(b.len == 6 + 3 + 6 + 1 + 6 + 2 + 8 + 300 + 6 + 6 + 5, "stream length %zu", b.len);
    in = malloc(total);
    ws_assembler_init(&a, 1000);
    for (fed = 0; fed < total; fed++) {
        int r;
        in[have++] = b.data[fed]; /* one more byte arrives */
        while ((r = ws_parse_frame(in, have, WS_SERVER, 1000, &f, &used, &e)) == 1) {
            r = ws_assembler_feed(&a, &f, &m, &e);
            CHECK(r >= 0, "feed: %s", e.message);
            if (r == 1) {
                switch (nmsg) {
                case 0:
                    CHECK(m.opcode == WS_OP_PING && m.len == 1 && m.data[0] == 'p', "ping");
                    break;
                case 1:
                    CHECK(m.opcode == WS_OP_TEXT && m.len == 5 && !memcmp(m.data, "Hello", 5),
                          "Hello");
                    break;
                case 2:
                    CHECK(m.opcode == WS_OP_BINARY && m.len == 300 && !memcmp(m.data, big, 300),
                          "binary");
                    break;
                case 3: CHECK(m.opcode == WS_OP_TEXT && m.len == 0, "empty text"); break;
                case 4:
                    CHECK(m.opcode == WS_OP_CLOSE && m.close_code == 1000 && m.reason_len == 3 &&
                              !memcmp(m.reason, "bye", 3),
                          "close");
                    break;
                default: CHECK(0, "extra message"); break;
                }
                nmsg++;
            }
            memmove(in, in + used, have - used);
            have -= used;
        }
        CHECK(r == 0, "parse: %s", e.message);
        if (r == 0) {
            nzero++;
            CHECK(used == 0, "consumed on need-more");
        }
    }
    CHECK(nmsg == 5 && have == 0, "%d messages, %zu left", nmsg, have);
    CHECK(nzero == (int)total, "need-more count %d", nzero);
    ws_assembler_free(&a);
    ws_buf_free(&b);
    free(in);
}

static void test_prefixes_need_more(void)
{
    /* every strict prefix of a valid frame is "need more"; the header is
     * reported complete once it is */
    const uint8_t b[] = {0x82, 0xfe, 0x00, 0x80, 1, 2, 3, 4};
    uint8_t buf[4 + 4 + 128];
    size_t i, used;
    ws_frame f;
    ws_error e;
    memset(buf, 0xaa, sizeof buf);
    memcpy(buf, b, sizeof b);
    for (i = 0; i < sizeof buf; i++) {
        int r = ws_parse_frame(buf, i, WS_SERVER, 128, &f, &used, &e);
        CHECK(r == 0 && used == 0, "prefix %zu: %d %s", i, r, e.message);
        CHECK(f.header_len == (i >= 8 ? 8u : 0u), "prefix %zu header_len %zu", i, f.header_len);
        if (i >= 8)
            CHECK(f.length == 128, "length known");
        CHECK(buf[8] == 0xaa, "no unmasking before the frame is whole");
    }
    CHECK(ws_parse_frame(buf, sizeof buf, WS_SERVER, 128, &f, &used, &e) == 1, "%s", e.message);
    CHECK(used == sizeof buf && f.payload[0] == (0xaa ^ 1) && f.payload[5] == (0xaa ^ 2), "ok");
    /* two frames in one buffer: only the first is consumed */
    {
        uint8_t two[22];
        memcpy(two, (const uint8_t[]){0x81, 0x85, 0x37, 0xfa, 0x21, 0x3d, 0x7f, 0x9f, 0x4d, 0x51,
                                      0x58},
               11);
        memcpy(two + 11, two, 11);
        CHECK(ws_parse_frame(two, 22, WS_SERVER, 10, &f, &used, &e) == 1 && used == 11, "two");
        CHECK(ws_parse_frame(two + 11, 11, WS_SERVER, 10, &f, &used, &e) == 1 && used == 11 &&
                  !memcmp(f.payload, "Hello", 5),
              "second");
    }
    CHECK(ws_parse_frame(buf, 0, WS_SERVER, 128, &f, &used, &e) == 0, "empty");
    /* the same with a 64-bit length: need more up to the mask key's end */
    {
        uint8_t h[14] = {0x82, 0xff, 0, 0, 0, 0, 0, 0x01, 0x00, 0x00, 1, 2, 3, 4};
        for (i = 0; i <= sizeof h; i++) {
            int r = ws_parse_frame(h, i, WS_SERVER, 1 << 17, &f, &used, &e);
            CHECK(r == 0 && f.header_len == (i == 14 ? 14u : 0u), "64-bit prefix %zu: %d", i, r);
        }
        CHECK(f.length == 65536, "64-bit length");
    }
}

/* ---- malformed frames ------------------------------------------------------- */

/* Expect -1 with code from b[0..n) (exactly those bytes, nothing after). */
static void expect_frame_error(const uint8_t *b, size_t n, ws_role role, size_t max, int code,
                               const char *what)
{
    uint8_t c[64];
    ws_frame f;
    ws_error e;
    size_t used = 7;
    int r;
    memcpy(c, b, n);
    r = ws_parse_frame(c, n, role, max, &f, &used, &e);
    CHECK(r == -1, "%s: returned %d", what, r);
    CHECK(e.close_code == code, "%s: close code %d, expected %d (%s)", what, e.close_code, code,
          e.message);
    CHECK(e.status == 0 && e.message[0] && strlen(e.message) < sizeof e.message, "%s: message",
          what);
    CHECK(used == 0, "%s: consumed %zu", what, used);
}

static void test_bad_frames(void)
{
    {
        const uint8_t b[] = {0x81, 0x05, 'H', 'e', 'l', 'l', 'o'};
        expect_frame_error(b, 2, WS_SERVER, 100, 1002, "unmasked client frame (header only)");
        expect_frame_error(b, sizeof b, WS_SERVER, 100, 1002, "unmasked client frame");
    }
    {
        const uint8_t b[] = {0xc1};
        expect_frame_error(b, 1, WS_SERVER, 100, 1002, "RSV1 (first byte only)");
        expect_frame_error((const uint8_t[]){0xa1, 0x80, 0, 0, 0, 0}, 6, WS_SERVER, 100, 1002,
                           "RSV2");
        expect_frame_error((const uint8_t[]){0x91, 0x80, 0, 0, 0, 0}, 6, WS_SERVER, 100, 1002,
                           "RSV3");
    }
    {
        int op;
        for (op = 0; op < 16; op++) {
            uint8_t b[6] = {(uint8_t)(0x80 | op), 0x80, 0, 0, 0, 0};
            int known = op <= 2 || (op >= 8 && op <= 10);
            if (!known)
                expect_frame_error(b, 1, WS_SERVER, 100, 1002, "reserved opcode");
        }
    }
    expect_frame_error((const uint8_t[]){0x09, 0x80, 0, 0, 0, 0}, 6, WS_SERVER, 100, 1002,
                       "fragmented ping");
    expect_frame_error((const uint8_t[]){0x08}, 1, WS_SERVER, 100, 1002,
                       "fragmented close (first byte only)");
    expect_frame_error((const uint8_t[]){0x0a, 0x80, 0, 0, 0, 0}, 6, WS_SERVER, 100, 1002,
                       "fragmented pong");
    expect_frame_error((const uint8_t[]){0x89, 0xfe}, 2, WS_SERVER, 1000, 1002,
                       "ping over 125 (16-bit length)");
    expect_frame_error((const uint8_t[]){0x88, 0xff}, 2, WS_SERVER, 1000, 1002,
                       "close over 125 (64-bit length)");
    expect_frame_error((const uint8_t[]){0x82, 0xff, 0x80}, 3, WS_SERVER, SIZE_MAX, 1002,
                       "64-bit length MSB (3 bytes in)");
    expect_frame_error((const uint8_t[]){0x82, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff,
                                         0xff},
                       10, WS_SERVER, SIZE_MAX, 1002, "64-bit length all ones");
    expect_frame_error((const uint8_t[]){0x82, 0xfe, 0x00, 0x7d}, 4, WS_SERVER, 1000, 1002,
                       "16-bit form for 125");
    expect_frame_error((const uint8_t[]){0x82, 0xff, 0, 0, 0, 0, 0, 0, 0xff, 0xff}, 10,
                       WS_SERVER, 1 << 20, 1002, "64-bit form for 65535");
    /* too big: known from the header alone, before the mask key or payload */
    expect_frame_error((const uint8_t[]){0x82, 0xfe, 0x04, 0x01}, 4, WS_SERVER, 1024, 1009,
                       "16-bit length over the limit");
    expect_frame_error((const uint8_t[]){0x82, 0xff, 0x00, 0x00, 0x00, 0x01, 0, 0, 0, 0}, 10,
                       WS_SERVER, 1 << 20, 1009, "4 GiB frame");
    expect_frame_error((const uint8_t[]){0x82, 0xff, 0x7f, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff,
                                         0xff},
                       10, WS_SERVER, 1 << 20, 1009, "2^63-1 bytes");
    {
        /* with no limit (SIZE_MAX) the same header is merely incomplete
         * (64-bit size_t), or too big for memory (32-bit) */
        uint8_t b[14] = {0x82, 0xff, 0x7f, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 1, 2, 3, 4};
        ws_frame f;
        ws_error e;
        size_t used;
        int r = ws_parse_frame(b, sizeof b, WS_SERVER, SIZE_MAX, &f, &used, &e);
        if (SIZE_MAX > UINT32_MAX)
            CHECK(r == 0 && f.header_len == 14 && f.length == (size_t)INT64_MAX, "no limit");
        else
            CHECK(r == -1 && e.close_code == 1009, "no limit, 32-bit");
    }
    expect_frame_error((const uint8_t[]){0x81, 0x8b}, 2, WS_SERVER, 10, 1009,
                       "7-bit length over the limit");
    /* at the limit is fine */
    {
        uint8_t b[6 + 10] = {0x82, 0x8a};
        uint8_t c[sizeof b];
        ws_frame f;
        ws_error e;
        CHECK(parse1(b, sizeof b, WS_SERVER, 10, &f, c, &e) == 1, "at the limit: %s", e.message);
    }
    /* bad arguments */
    {
        ws_frame f;
        ws_error e;
        CHECK(ws_parse_frame(NULL, 3, WS_SERVER, 10, &f, NULL, &e) == -1, "NULL consumed");
    }
}

/* ---- the assembler ---------------------------------------------------------- */

/* Feed a client stream built in b through parser and assembler; return the
 * first error's close code (0: none), with the messages counted in *nmsg. */
static int run_stream(const ws_buf *b, size_t max_frame, size_t max_msg, int *nmsg,
                      ws_message *last, ws_error *e)
{
    uint8_t *in = malloc(b->len + 1);
    size_t off = 0, used;
    ws_assembler a;
    ws_frame f;
    ws_message m;
    int code = 0, r;
    static uint8_t keep[4096];

    memcpy(in, b->data, b->len);
    ws_assembler_init(&a, max_msg);
    *nmsg = 0;
    while ((r = ws_parse_frame(in + off, b->len - off, WS_SERVER, max_frame, &f, &used, e)) == 1) {
        r = ws_assembler_feed(&a, &f, &m, e);
        if (r < 0)
            break;
        if (r == 1) {
            (*nmsg)++;
            if (last) {
                *last = m;
                if (m.len <= sizeof keep) { /* keep a copy past the free below */
                    memcpy(keep, m.data, m.len);
                    last->data = keep;
                    if (m.opcode == WS_OP_CLOSE)
                        last->reason = (const char *)keep + 2;
                }
            }
        }
        off += used;
    }
    if (r < 0)
        code = e->close_code;
    ws_assembler_free(&a);
    free(in);
    return code;
}

static void test_fragments(void)
{
    ws_buf b = {0};
    ws_error e;
    ws_message m;
    int n;

    /* interleaved control frames, and an empty first fragment */
    ws_buf_frame(&b, WS_OP_BINARY, 0, NULL, 0, MASK);
    ws_buf_frame(&b, WS_OP_PONG, 1, NULL, 0, MASK);
    ws_buf_frame(&b, WS_OP_CONT, 0, "ab", 2, MASK);
    ws_buf_frame(&b, WS_OP_PING, 1, "x", 1, MASK);
    ws_buf_frame(&b, WS_OP_CONT, 1, "cd", 2, MASK);
    CHECK(run_stream(&b, 100, 100, &n, &m, &e) == 0, "%s", e.message);
    CHECK(n == 3 && m.opcode == WS_OP_BINARY && m.len == 4 && !memcmp(m.data, "abcd", 4), "abcd");
    ws_buf_free(&b);

    /* a message, then another one reusing the buffer */
    ws_buf_frame(&b, WS_OP_TEXT, 0, "one ", 4, MASK);
    ws_buf_frame(&b, WS_OP_CONT, 1, "two", 3, MASK);
    ws_buf_frame(&b, WS_OP_TEXT, 0, "x", 1, MASK);
    ws_buf_frame(&b, WS_OP_CONT, 0, NULL, 0, MASK);
    ws_buf_frame(&b, WS_OP_CONT, 1, "y", 1, MASK);
    CHECK(run_stream(&b, 100, 100, &n, &m, &e) == 0, "%s", e.message);
    CHECK(n == 2 && m.opcode == WS_OP_TEXT && m.len == 2 && !memcmp(m.data, "xy", 2), "xy");
    ws_buf_free(&b);

    /* continuation with no message to continue */
    ws_buf_frame(&b, WS_OP_CONT, 1, "lo", 2, MASK);
    CHECK(run_stream(&b, 100, 100, &n, NULL, &e) == 1002, "continuation first");
    ws_buf_free(&b);
    ws_buf_frame(&b, WS_OP_TEXT, 1, "Hel", 3, MASK);
    ws_buf_frame(&b, WS_OP_CONT, 1, "lo", 2, MASK);
    CHECK(run_stream(&b, 100, 100, &n, NULL, &e) == 1002 && n == 1, "continuation after fin");
    ws_buf_free(&b);

    /* a new data frame inside a fragmented message */
    ws_buf_frame(&b, WS_OP_TEXT, 0, "Hel", 3, MASK);
    ws_buf_frame(&b, WS_OP_TEXT, 1, "lo", 2, MASK);
    CHECK(run_stream(&b, 100, 100, &n, NULL, &e) == 1002, "text inside text");
    CHECK(strstr(e.message, "inside") != NULL, "message: %s", e.message);
    ws_buf_free(&b);
    ws_buf_frame(&b, WS_OP_TEXT, 0, "Hel", 3, MASK);
    ws_buf_frame(&b, WS_OP_BINARY, 0, "lo", 2, MASK);
    CHECK(run_stream(&b, 100, 100, &n, NULL, &e) == 1002, "binary inside text");
    ws_buf_free(&b);

    /* the total size cap */
    ws_buf_frame(&b, WS_OP_BINARY, 0, "123456", 6, MASK);
    ws_buf_frame(&b, WS_OP_CONT, 0, "78", 2, MASK);
    ws_buf_frame(&b, WS_OP_CONT, 1, "9ab", 3, MASK);
    CHECK(run_stream(&b, 100, 10, &n, NULL, &e) == 1009, "11 bytes over 10");
    CHECK(run_stream(&b, 100, 11, &n, &m, &e) == 0 && m.len == 11, "11 bytes at 11");
    ws_buf_free(&b);
    ws_buf_frame(&b, WS_OP_TEXT, 1, "12345678901", 11, MASK);
    CHECK(run_stream(&b, 100, 10, &n, NULL, &e) == 1009, "one frame over the message limit");
    ws_buf_free(&b);
}

static int text_code(const char *const *parts, int nparts)
{
    ws_buf b = {0};
    ws_error e;
    int n, i, code;
    for (i = 0; i < nparts; i++)
        ws_buf_frame(&b, i == 0 ? WS_OP_TEXT : WS_OP_CONT, i == nparts - 1, parts[i],
                     strlen(parts[i]), MASK);
    code = run_stream(&b, 1000, 1000, &n, NULL, &e);
    ws_buf_free(&b);
    return code;
}

static void test_utf8(void)
{
    static const char *const good[] = {
        "",
        "plain ASCII",
        "\xce\xba\xe1\xbd\xb9\xcf\x83\xce\xbc\xce\xb5", /* kosme */
        "\xc2\x80",                                     /* U+0080 */
        "\xdf\xbf",                                     /* U+07FF */
        "\xe0\xa0\x80",                                 /* U+0800 */
        "\xed\x9f\xbf",                                 /* U+D7FF */
        "\xee\x80\x80",                                 /* U+E000 */
        "\xef\xbf\xbf",                                 /* U+FFFF */
        "\xf0\x90\x80\x80",                             /* U+10000 */
        "\xf1\x80\x80\x80",                             /* U+40000 */
        "\xf4\x8f\xbf\xbf",                             /* U+10FFFF */
    };
    static const char *const bad[] = {
        "\xc0\xaf",             /* overlong '/' */
        "\xc1\xbf",             /* overlong */
        "\xe0\x80\xaf",         /* overlong 3-byte */
        "\xe0\x9f\xbf",         /* overlong 3-byte, top */
        "\xf0\x80\x80\xaf",     /* overlong 4-byte */
        "\xf0\x8f\xbf\xbf",     /* overlong 4-byte, top */
        "\xed\xa0\x80",         /* U+D800, a surrogate */
        "\xed\xbf\xbf",         /* U+DFFF */
        "\xed\xa0\x80\xed\xb0\x80", /* a surrogate pair */
        "\xf4\x90\x80\x80",     /* U+110000 */
        "\xf5\x80\x80\x80",     /* beyond */
        "\xff",
        "\x80",                 /* a stray continuation byte */
        "ok\xe2\x82",           /* truncated at the end */
        "\xe2\x82(",            /* truncated in the middle */
        "\xf0\x9f\x98",         /* truncated 4-byte */
    };
    size_t i;
    for (i = 0; i < sizeof good / sizeof *good; i++) {
        CHECK(ws_utf8_valid((const uint8_t *)good[i], strlen(good[i])), "good %zu", i);
        CHECK(text_code(&good[i], 1) == 0, "good text %zu", i);
    }
    for (i = 0; i < sizeof bad / sizeof *bad; i++) {
        CHECK(!ws_utf8_valid((const uint8_t *)bad[i], strlen(bad[i])), "bad %zu", i);
        CHECK(text_code(&bad[i], 1) == 1007, "bad text %zu", i);
    }
    CHECK(ws_utf8_valid((const uint8_t *)"a\0b", 3), "NUL is valid UTF-8");

    /* characters split across fragments */
    {
        const char *euro[] = {"\xe2", "\x82", "\xac!"};
        const char *pile[] = {"a\xf0\x9f", "", "\x92\xa9"};
        const char *cut[] = {"abc\xe2\x82", "\xac", "\xe2\x82"};      /* ends inside */
        const char *split_bad[] = {"\xed", "\xa0\x80"};             /* a surrogate */
        const char *bin_ok[] = {"\xff\xfe", "\x80"};                /* not text: anything */
        ws_buf b = {0};
        ws_error e;
        int n;
        CHECK(text_code(euro, 3) == 0, "euro in three fragments");
        CHECK(text_code(pile, 3) == 0, "U+1F4A9 over an empty fragment");
        CHECK(text_code(cut, 3) == 1007, "text ends inside a sequence");
        CHECK(text_code(split_bad, 2) == 1007, "surrogate split over fragments");
        ws_buf_frame(&b, WS_OP_BINARY, 0, bin_ok[0], 2, MASK);
        ws_buf_frame(&b, WS_OP_CONT, 1, bin_ok[1], 1, MASK);
        CHECK(run_stream(&b, 100, 100, &n, NULL, &e) == 0 && n == 1, "binary is not checked");
        ws_buf_free(&b);
    }
    /* an invalid first fragment fails at once, before the rest arrives */
    {
        ws_buf b = {0};
        ws_error e;
        int n;
        ws_buf_frame(&b, WS_OP_TEXT, 0, "ab\xc0\xaf", 4, MASK);
        CHECK(run_stream(&b, 100, 100, &n, NULL, &e) == 1007, "fail fast");
        CHECK(strstr(e.message, "byte 2") != NULL, "offset: %s", e.message);
        ws_buf_free(&b);
    }
}

/* ---- close frames ----------------------------------------------------------- */

static void test_close(void)
{
    uint8_t p[WS_MAX_CONTROL + 2] = {0}, out[256];
    int code, c;
    const char *reason;
    size_t rl, n;
    ws_error e;
    static const int valid[] = {1000, 1001, 1002, 1003, 1007, 1008, 1009, 1010, 1011,
                                1012, 1013, 1014, 3000, 3999, 4000, 4999};
    static const int invalid[] = {0,    999,  1004, 1005, 1006, 1015, 1016,
                                  1100, 2000, 2999, 5000, 65535};

    CHECK(ws_parse_close(p, 0, &code, &reason, &rl, &e) == 0 && code == 1005 && rl == 0,
          "empty close");
    p[0] = 0x03;
    CHECK(ws_parse_close(p, 1, &code, &reason, &rl, &e) == -1 && e.close_code == 1002,
          "1-byte close payload");
    for (size_t i = 0; i < sizeof valid / sizeof *valid; i++) {
        p[0] = (uint8_t)(valid[i] >> 8), p[1] = (uint8_t)valid[i];
        CHECK(ws_parse_close(p, 2, &code, &reason, &rl, &e) == 0 && code == valid[i],
              "code %d: %s", valid[i], e.message);
        CHECK(ws_close_code_valid(valid[i]), "valid %d", valid[i]);
    }
    for (size_t i = 0; i < sizeof invalid / sizeof *invalid; i++) {
        p[0] = (uint8_t)(invalid[i] >> 8), p[1] = (uint8_t)invalid[i];
        CHECK(ws_parse_close(p, 2, &code, &reason, &rl, &e) == -1 && e.close_code == 1002,
              "code %d accepted", invalid[i]);
        CHECK(!ws_close_code_valid(invalid[i]), "invalid %d", invalid[i]);
        CHECK(ws_close_payload(p, invalid[i], NULL) == (invalid[i] == 0 ? 0 : -1),
              "close_payload %d", invalid[i]);
    }
    memcpy(p, "\x03\xe8\xce\xba\xe1\xbd\xb9", 7);
    CHECK(ws_parse_close(p, 7, &code, &reason, &rl, &e) == 0 && code == 1000 && rl == 5 &&
              reason == (const char *)p + 2,
          "reason");
    memcpy(p, "\x03\xe8\xed\xa0\x80", 5);
    CHECK(ws_parse_close(p, 5, &code, &reason, &rl, &e) == -1 && e.close_code == 1007,
          "reason with a surrogate");

    /* through the parser and the assembler */
    {
        ws_buf b = {0};
        ws_message m;
        int nm;
        ws_buf_frame(&b, WS_OP_CLOSE, 1, "\x03", 1, MASK);
        CHECK(run_stream(&b, 200, 200, &nm, NULL, &e) == 1002, "1-byte close frame");
        ws_buf_free(&b);
        ws_buf_frame(&b, WS_OP_CLOSE, 1, "\x03\xed", 2, MASK); /* 1005 */
        CHECK(run_stream(&b, 200, 200, &nm, NULL, &e) == 1002, "close 1005");
        ws_buf_free(&b);
        ws_buf_frame(&b, WS_OP_CLOSE, 1, "\x03\xee", 2, MASK); /* 1006 */
        CHECK(run_stream(&b, 200, 200, &nm, NULL, &e) == 1002, "close 1006");
        ws_buf_free(&b);
        ws_buf_frame(&b, WS_OP_CLOSE, 1, "\x03\xe7", 2, MASK); /* 999 */
        CHECK(run_stream(&b, 200, 200, &nm, NULL, &e) == 1002, "close 999");
        ws_buf_free(&b);
        ws_buf_frame(&b, WS_OP_CLOSE, 1, NULL, 0, MASK);
        CHECK(run_stream(&b, 200, 200, &nm, &m, &e) == 0 && nm == 1 && m.opcode == WS_OP_CLOSE &&
                  m.close_code == 1005,
              "empty close frame");
        ws_buf_free(&b);
        CHECK(ws_buf_close(&b, 4001, "custom", MASK) == 0, "buf_close");
        CHECK(run_stream(&b, 200, 200, &nm, &m, &e) == 0 && m.close_code == 4001 &&
                  m.reason_len == 6 && !memcmp(m.reason, "custom", 6),
              "close 4001");
        ws_buf_free(&b);
    }

    /* writing */
    n = ws_write_close(out, sizeof out, 1000, "bye");
    CHECK(n == 7 && !memcmp(out, "\x88\x05\x03\xe8" "bye", 7), "close 1000 bye: %zu", n);
    CHECK(ws_write_close(out, sizeof out, 0, NULL) == 2 && out[0] == 0x88 && out[1] == 0,
          "close, no code");
    CHECK(ws_write_close(out, sizeof out, 0, "why") == 0, "reason without a code");
    CHECK(ws_write_close(out, sizeof out, 1005, NULL) == 0, "1005 may not be sent");
    CHECK(ws_write_close(out, sizeof out, 1000, "\xc0\xaf") == 0, "reason not UTF-8");
    CHECK(ws_write_close(out, 6, 1000, "bye") == 0, "cap too small");
    {
        char longr[301];
        for (c = 0; c < 150; c++)
            memcpy(longr + 2 * c, "\xc3\xa9", 2); /* e-acute, 2 bytes */
        longr[300] = '\0';
        n = ws_write_close(out, sizeof out, 1011, longr);
        CHECK(n == 2 + 2 + 122 && out[1] == 124, "reason cut at a boundary: %zu", n);
        CHECK(ws_utf8_valid(out + 4, n - 4), "cut reason still UTF-8");
        memset(longr, 'a', 300);
        n = ws_write_close(out, sizeof out, 1011, longr);
        CHECK(n == 2 + 125 && out[1] == 125, "ASCII reason cut at 123: %zu", n);
    }
}

/* ---- writers ---------------------------------------------------------------- */

static void test_writers(void)
{
    uint8_t out[300], pay[200] = {0};
    ws_buf b = {0};
    size_t sizes[] = {0, 1, 125, 126, 127, 65535, 65536, 70000};
    size_t i;

    CHECK(ws_write_frame(out, sizeof out, WS_OP_PING, 1, pay, 126) == 0, "ping of 126");
    CHECK(ws_write_frame(out, sizeof out, WS_OP_PING, 1, pay, 125) == 127, "ping of 125");
    CHECK(ws_write_frame(out, sizeof out, WS_OP_PING, 0, pay, 1) == 0, "fragmented ping");
    CHECK(ws_write_frame(out, sizeof out, 3, 1, pay, 1) == 0, "opcode 3");
    CHECK(ws_write_frame(out, sizeof out, WS_OP_TEXT, 1, NULL, 1) == 0, "NULL payload");
    CHECK(ws_write_frame(out, sizeof out, WS_OP_TEXT, 1, NULL, 0) == 2, "empty");
    CHECK(ws_write_frame(out, 1, WS_OP_TEXT, 1, NULL, 0) == 0, "cap 1");
    CHECK(ws_write_client_frame(out, sizeof out, WS_OP_TEXT, 1, "a", 1, NULL) == 0, "no mask");
    CHECK(ws_buf_frame(&b, WS_OP_PONG, 1, pay, 126, NULL) == -1 && b.len == 0, "buf pong 126");
    CHECK(ws_header_size(125, 0) == 2 && ws_header_size(126, 0) == 4 &&
              ws_header_size(65535, 0) == 4 && ws_header_size(65536, 0) == 10 &&
              ws_header_size(0, 1) == 6 && ws_header_size(65536, 1) == 14,
          "header sizes");

    /* round trips through the growable buffer, both directions */
    for (int masked = 0; masked < 2; masked++) {
        size_t off = 0, used;
        uint8_t *big = malloc(70000);
        for (i = 0; i < 70000; i++)
            big[i] = (uint8_t)(i ^ (i >> 8));
        for (i = 0; i < sizeof sizes / sizeof *sizes; i++)
            CHECK(ws_buf_frame(&b, WS_OP_BINARY, 1, big, sizes[i], masked ? MASK : NULL) == 0,
                  "buf %zu", sizes[i]);
        for (i = 0; i < sizeof sizes / sizeof *sizes; i++) {
            ws_frame f;
            ws_error e;
            int r = ws_parse_frame(b.data + off, b.len - off, masked ? WS_SERVER : WS_CLIENT,
                                   70000, &f, &used, &e);
            CHECK(r == 1, "size %zu: %s", sizes[i], e.message);
            if (r != 1)
                break;
            CHECK(f.length == sizes[i] && f.header_len == ws_header_size(sizes[i], masked),
                  "size %zu", sizes[i]);
            CHECK(!f.length || !memcmp(f.payload, big, f.length), "payload %zu", sizes[i]);
            off += used;
        }
        CHECK(off == b.len, "all consumed");
        ws_buf_free(&b);
        CHECK(b.data == NULL && b.len == 0 && b.cap == 0, "freed");
        free(big);
    }

    /* ws_mask with an offset: masking in two pieces equals masking at once */
    {
        uint8_t x[37], y[37];
        for (i = 0; i < sizeof x; i++)
            x[i] = y[i] = (uint8_t)(i * 13);
        ws_mask(x, sizeof x, MASK, 0);
        ws_mask(y, 11, MASK, 0);
        ws_mask(y + 11, sizeof y - 11, MASK, 11);
        CHECK(!memcmp(x, y, sizeof x), "offset");
        for (i = 0; i < sizeof x; i++)
            CHECK(x[i] == (uint8_t)((i * 13) ^ MASK[i % 4]), "byte %zu", i);
    }
}

/* ---- the handshake ---------------------------------------------------------- */

static void expect_hs(ws_handshake h, int status, const char *needle, const char *what)
{
    ws_error e;
    int r = ws_check_handshake(&h, &e);
    if (status == 0) {
        CHECK(r == 0, "%s: %d %s", what, e.status, e.message);
        return;
    }
    CHECK(r == -1 && e.status == status, "%s: status %d, expected %d (%s)", what, e.status, status,
          e.message);
    CHECK(e.close_code == 0, "%s: close code set", what);
    CHECK(!needle || strstr(e.message, needle), "%s: message \"%s\" lacks \"%s\"", what,
          e.message, needle);
}

static void test_handshake(void)
{
    ws_handshake h;
    expect_hs(good_handshake(), 0, NULL, "RFC example");
    h = good_handshake(), h.http_version = NULL;
    expect_hs(h, 0, NULL, "version not checked");

    h = good_handshake(), h.method = "POST";
    expect_hs(h, 405, "method", "POST");
    h = good_handshake(), h.method = "get";
    expect_hs(h, 405, "method", "lower-case get");
    h = good_handshake(), h.method = NULL;
    expect_hs(h, 405, "method", "no method");
    h = good_handshake(), h.http_version = "HTTP/1.0";
    expect_hs(h, 400, "HTTP/1.1", "HTTP/1.0");

    h = good_handshake(), h.upgrade = "WebSocket";
    expect_hs(h, 0, NULL, "Upgrade any case");
    h = good_handshake(), h.upgrade = " websocket ";
    expect_hs(h, 0, NULL, "Upgrade padded");
    h = good_handshake(), h.upgrade = "foo/2, websocket";
    expect_hs(h, 0, NULL, "Upgrade list");
    h = good_handshake(), h.upgrade = NULL;
    expect_hs(h, 400, "Upgrade: missing", "no Upgrade");
    h = good_handshake(), h.upgrade = "h2c";
    expect_hs(h, 400, "Upgrade", "Upgrade h2c");
    h = good_handshake(), h.upgrade = "websockets";
    expect_hs(h, 400, "Upgrade", "Upgrade websockets");
    h = good_handshake(), h.upgrade = "websocket/13";
    expect_hs(h, 400, "Upgrade", "Upgrade websocket/13");

    h = good_handshake(), h.connection = "keep-alive, Upgrade";
    expect_hs(h, 0, NULL, "Firefox's Connection");
    h = good_handshake(), h.connection = "upgrade,keep-alive";
    expect_hs(h, 0, NULL, "Connection lower case, no space");
    h = good_handshake(), h.connection = " ,\tUPGRADE\t, ";
    expect_hs(h, 0, NULL, "Connection with empty elements");
    h = good_handshake(), h.connection = NULL;
    expect_hs(h, 400, "Connection: missing", "no Connection");
    h = good_handshake(), h.connection = "keep-alive";
    expect_hs(h, 400, "Connection", "Connection keep-alive");
    h = good_handshake(), h.connection = "Upgraded, keep-alive";
    expect_hs(h, 400, "Connection", "Connection Upgraded");
    h = good_handshake(), h.connection = "keep-alive Upgrade";
    expect_hs(h, 400, "Connection", "Connection without a comma");

    h = good_handshake(), h.version = " 13 ";
    expect_hs(h, 0, NULL, "version padded");
    h = good_handshake(), h.version = "8";
    expect_hs(h, 426, "13", "version 8");
    h = good_handshake(), h.version = "13, 8";
    expect_hs(h, 426, "13", "version list");
    h = good_handshake(), h.version = "130";
    expect_hs(h, 426, "13", "version 130");
    h = good_handshake(), h.version = NULL;
    expect_hs(h, 426, "Sec-WebSocket-Version: missing", "no version");

    h = good_handshake(), h.key = NULL;
    expect_hs(h, 400, "Sec-WebSocket-Key: missing", "no key");
    h = good_handshake(), h.key = "";
    expect_hs(h, 400, "0 characters", "empty key");
    h = good_handshake(), h.key = "dGhlIHNhbXBsZSBub25jZQ";
    expect_hs(h, 400, "22 characters", "key without padding");
    h = good_handshake(), h.key = "dGhlIHNhbXBsZSBub25jZQ==dGhl";
    expect_hs(h, 400, "Sec-WebSocket-Key", "key too long");
    h = good_handshake(), h.key = "dGhlIHNhbXBsZSBub25jZ!==";
    expect_hs(h, 400, "not base64", "key with '!'");
    h = good_handshake(), h.key = "dGhlIHNhbXBs ZSBub25jZ==";
    expect_hs(h, 400, "not base64", "key with a space inside");
    h = good_handshake(), h.key = "dGhlIHNhbXBsZSBub25jZQE=";
    expect_hs(h, 400, "Sec-WebSocket-Key", "key of 17 bytes");
    h = good_handshake(), h.key = "dGhlIHNhbXBsZSBub25jZR==";
    expect_hs(h, 400, "canonical", "key with stray low bits");
    h = good_handshake(), h.key = "dGhlIHNhbXBsZSBub25jZQ-_";
    expect_hs(h, 400, "Sec-WebSocket-Key", "base64url key");
    h = good_handshake(), h.key = "\tx3JJHMbDL1EzLkh9GBhXDw== ";
    expect_hs(h, 0, NULL, "key padded");

    /* messages quote user text safely */
    {
        ws_error e;
        h = good_handshake(), h.upgrade = "\x01\"\\evil\nheader-injection-attempt-that-is-long";
        CHECK(ws_check_handshake(&h, &e) == -1, "evil Upgrade");
        CHECK(!strchr(e.message, '\n') && !strchr(e.message, '\x01') && strstr(e.message, "..."),
              "quoted: %s", e.message);
    }
}

int main(void)
{
    RUN(test_accept_key);
    RUN(test_rfc_unmasked_text);
    RUN(test_rfc_masked_text);
    RUN(test_rfc_fragmented);
    RUN(test_rfc_ping_pong);
    RUN(test_rfc_long_lengths);
    RUN(test_byte_by_byte);
    RUN(test_prefixes_need_more);
    RUN(test_bad_frames);
    RUN(test_fragments);
    RUN(test_utf8);
    RUN(test_close);
    RUN(test_writers);
    RUN(test_handshake);
    TEST_END();
}
