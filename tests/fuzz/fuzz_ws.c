/* fuzz_ws.c -- libFuzzer target for the WebSocket codec (proto/ws.h).
 *
 * The first input byte picks a mode, the rest is the byte stream:
 *   bit 7 set:   the rest is up to six NUL-separated handshake header values
 *                (method, HTTP version, Upgrade, Connection, version, key)
 *                for ws_check_handshake and ws_accept_key;
 *   else bit 0:  0 we are the server (frames must be masked), 1 the client;
 *        bit 1:  the stream arrives one byte at a time, else in chunks of
 *                1-17 bytes from a generator seeded by bits 2-6.
 * The stream goes through ws_parse_frame and ws_assembler_feed twice, in
 * those chunks and in chunks as large as the input buffer allows, into a
 * buffer of max frame + 14 bytes as the daemon's is; both runs must agree.
 * Every message is checked (size, UTF-8, close code) and written back with
 * ws_write_frame and parsed again.  ws_utf8_valid is checked against a
 * plain decoder on the whole input. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "ws.h"

#define MAX_FRAME 256
#define MAX_MSG 1024

typedef struct result {
    int messages;
    uint32_t hash;
    int error; /* close code of the error that ended the stream; 0: none */
    char message[128];
} result;

static uint32_t mix(uint32_t h, const uint8_t *p, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++)
        h = (h ^ p[i]) * 16777619u;
    return h;
}

/* A second, plainer UTF-8 check: decode each code point, then judge it. */
static int ref_utf8(const uint8_t *s, size_t n)
{
    size_t i = 0;
    while (i < n) {
        uint32_t c = s[i], min;
        size_t k, j;
        if (c < 0x80) {
            i++;
            continue;
        } else if ((c & 0xe0) == 0xc0) {
            k = 1, c &= 0x1f, min = 0x80;
        } else if ((c & 0xf0) == 0xe0) {
            k = 2, c &= 0x0f, min = 0x800;
        } else if ((c & 0xf8) == 0xf0) {
            k = 3, c &= 0x07, min = 0x10000;
        } else {
            return 0;
        }
        if (n - i <= k)
            return 0;
        for (j = 1; j <= k; j++) {
            if ((s[i + j] & 0xc0) != 0x80)
                return 0;
            c = c << 6 | (s[i + j] & 0x3f);
        }
        if (c < min || c > 0x10ffff || (c >= 0xd800 && c <= 0xdfff))
            return 0;
        i += k + 1;
    }
    return 1;
}

static void check_text(const char *s)
{
    size_t i, n = strlen(s);
    if (n == 0 || n >= 128)
        abort();
    for (i = 0; i < n; i++)
        if ((unsigned char)s[i] < 0x20 || (unsigned char)s[i] >= 0x7f)
            abort();
}

static void check_message(const ws_message *m)
{
    static uint8_t out[MAX_MSG + WS_MAX_HEADER];
    ws_frame f;
    ws_error e;
    size_t n, used;
    int control = m->opcode >= 8;

    if (!m->data || m->len > (control ? (size_t)WS_MAX_CONTROL : (size_t)MAX_MSG))
        abort();
    if (m->opcode == WS_OP_TEXT && !ws_utf8_valid(m->data, m->len))
        abort();
    if (m->opcode == WS_OP_CLOSE) {
        if (m->len == 0 ? m->close_code != WS_CLOSE_NO_STATUS
                        : !ws_close_code_valid(m->close_code) || m->reason_len != m->len - 2 ||
                              m->reason != (const char *)m->data + 2)
            abort();
        if (!ws_utf8_valid((const uint8_t *)m->reason, m->reason_len))
            abort();
    }
    if (m->opcode != WS_OP_TEXT && m->opcode != WS_OP_BINARY && !control)
        abort();
    /* write it back as a server would, and read it as a client */
    n = ws_write_frame(out, sizeof out, m->opcode, 1, m->data, m->len);
    if (n != ws_header_size(m->len, 0) + m->len)
        abort();
    if (ws_parse_frame(out, n, WS_CLIENT, MAX_MSG, &f, &used, &e) != 1 || used != n ||
        f.length != m->len || f.opcode != m->opcode || !f.fin ||
        (m->len && memcmp(f.payload, m->data, m->len) != 0))
        abort();
}

/* Feed data[0..size) in chunks (chunk 0: as large as fits). */
static void run(const uint8_t *data, size_t size, ws_role role, int chunk, uint32_t seed,
                result *res)
{
    static uint8_t in[MAX_FRAME + WS_MAX_HEADER];
    size_t have = 0, off = 0;
    ws_assembler a;

    memset(res, 0, sizeof *res);
    res->hash = 2166136261u;
    ws_assembler_init(&a, MAX_MSG);
    while (off < size) {
        size_t want = sizeof in - have;
        if (chunk == 1) {
            want = 1;
        } else if (chunk) {
            seed = seed * 1103515245u + 12345u;
            want = 1 + (seed >> 16) % 17;
        }
        if (want > sizeof in - have)
            want = sizeof in - have;
        if (want > size - off)
            want = size - off;
        if (want == 0)
            abort(); /* the buffer is full and the parser still wants more */
        memcpy(in + have, data + off, want);
        have += want;
        off += want;
        for (;;) {
            ws_frame f;
            ws_message m;
            ws_error e;
            size_t used = 1;
            int r = ws_parse_frame(in, have, role, MAX_FRAME, &f, &used, &e);
            if (r == 0) {
                if (used != 0 || (f.header_len && f.header_len + f.length <= have))
                    abort();
                break;
            }
            if (r < 0) {
                if (e.close_code != WS_CLOSE_PROTOCOL && e.close_code != WS_CLOSE_TOO_BIG)
                    abort();
                check_text(e.message);
                res->error = e.close_code;
                memcpy(res->message, e.message, sizeof res->message);
                goto done;
            }
            if (r != 1 || used > have || used != f.header_len + f.length ||
                f.length > MAX_FRAME || f.payload != in + f.header_len ||
                f.masked != (role == WS_SERVER))
                abort();
            r = ws_assembler_feed(&a, &f, &m, &e);
            if (r < 0) {
                if (e.close_code != WS_CLOSE_PROTOCOL && e.close_code != WS_CLOSE_TOO_BIG &&
                    e.close_code != WS_CLOSE_INVALID_DATA && e.close_code != WS_CLOSE_INTERNAL)
                    abort();
                check_text(e.message);
                res->error = e.close_code;
                memcpy(res->message, e.message, sizeof res->message);
                goto done;
            }
            if (r == 1) {
                uint8_t op = (uint8_t)m.opcode;
                check_message(&m);
                res->messages++;
                res->hash = mix(mix(res->hash, &op, 1), m.data, m.len);
            }
            memmove(in, in + used, have - used);
            have -= used;
        }
    }
done:
    ws_assembler_free(&a);
}

static void handshake(const uint8_t *data, size_t size)
{
    char buf[512];
    const char *v[6] = {0};
    ws_handshake h;
    ws_error e;
    size_t i, n = size < sizeof buf - 1 ? size : sizeof buf - 1;
    int k = 0;

    memcpy(buf, data, n);
    buf[n] = '\0';
    v[k++] = buf;
    for (i = 0; i < n && k < 6; i++)
        if (buf[i] == '\0')
            v[k++] = buf + i + 1;
    h.method = v[0];
    h.http_version = v[1];
    h.upgrade = v[2];
    h.connection = v[3];
    h.version = v[4];
    h.key = v[5];
    if (ws_check_handshake(&h, &e) == 0) {
        char acc[WS_ACCEPT_SIZE];
        if (ws_accept_key(h.key, acc) != 0 || strlen(acc) != 28 || acc[27] != '=')
            abort();
    } else {
        if (e.status != 400 && e.status != 405 && e.status != 426)
            abort();
        check_text(e.message);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    result a, b;
    ws_role role;
    uint8_t *copy;

    if (size < 1)
        return 0;
    if (data[0] & 0x80) {
        handshake(data + 1, size - 1);
        return 0;
    }
    if (ws_utf8_valid(data + 1, size - 1) != ref_utf8(data + 1, size - 1))
        abort();
    role = (data[0] & 1) ? WS_CLIENT : WS_SERVER;
    /* the parser unmasks in place, and run copies into its own buffer, so
     * data itself is never written; the copy keeps libFuzzer's input const */
    copy = malloc(size - 1 + 1);
    if (!copy)
        return 0;
    memcpy(copy, data + 1, size - 1);
    run(copy, size - 1, role, (data[0] & 2) ? 1 : 2, (uint32_t)(data[0] >> 2), &a);
    run(copy, size - 1, role, 0, 0, &b);
    if (a.messages != b.messages || a.hash != b.hash || a.error != b.error ||
        strcmp(a.message, b.message) != 0)
        abort();
    free(copy);
    return 0;
}
