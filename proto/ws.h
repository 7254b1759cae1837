/* ws.h -- the RFC 6455 WebSocket codec of GET /v1/stream (proto/streaming.md):
 * the opening handshake's checks and accept key, an incremental frame parser,
 * a message assembler, and frame writers.  No I/O: the daemon reads and writes
 * the socket that libmicrohttpd hands it after the 101 response
 * (MHD_create_response_for_upgrade), and this file turns bytes into messages
 * and messages into bytes.  Prefix ws_.
 *
 * The handshake, in the daemon's access handler:
 *
 *     ws_handshake h = { method, http_version,
 *                        MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Upgrade"),
 *                        ... "Connection", "Sec-WebSocket-Version", "Sec-WebSocket-Key" };
 *     ws_error e;
 *     if (ws_check_handshake(&h, &e) < 0)
 *         // answer e.status with e.message; 426 adds "Sec-WebSocket-Version: 13",
 *         // 405 adds "Allow: GET"
 *     char accept[WS_ACCEPT_SIZE];
 *     ws_accept_key(h.key, accept);
 *     // 101 via MHD_create_response_for_upgrade, adding "Upgrade: websocket"
 *     // and "Sec-WebSocket-Accept: <accept>"; the 101 must also carry
 *     // "Connection: Upgrade" (libmicrohttpd 0.9.x sets it itself in
 *     // MHD_create_response_for_upgrade: check with curl -i that it is
 *     // there once).
 *
 * No subprotocol and no extension is negotiated: Sec-WebSocket-Protocol and
 * Sec-WebSocket-Extensions (permessage-deflate) offers are ignored, so the
 * 101 carries neither header and every RSV bit must stay 0.
 *
 * Reading, on the upgraded socket (in[] holds in_len bytes read so far; its
 * size need not exceed max_payload + WS_MAX_HEADER):
 *
 *     ws_frame f; ws_message m; size_t used; int r;
 *     while ((r = ws_parse_frame(in, in_len, WS_SERVER, max_payload, &f, &used, &e)) > 0) {
 *         r = ws_assembler_feed(&as, &f, &m, &e);
 *         if (r < 0) break;
 *         if (r > 0) handle(&m);   // m.data: valid until the next feed and memmove
 *         memmove(in, in + used, in_len - used);
 *         in_len -= used;
 *     }
 *     if (r < 0) // send ws_write_close(..., e.close_code, e.message), then close
 *
 * A protocol error gives the close code to send: 1002 protocol error, 1007
 * invalid UTF-8 in a text message or close reason, 1009 frame or message over
 * the limit, 1011 out of memory.  Messages ("frame: RSV1 set, no extension
 * was negotiated") are one line, ASCII, under 128 bytes, so they fit a close
 * reason (123 bytes are kept) and a JSON error message.
 *
 * Thread safety: no globals; a ws_assembler belongs to one connection.
 * SHA-1 and base64 come from nettle (-lnettle). */
#ifndef REACT_WS_H
#define REACT_WS_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

enum {
    WS_OP_CONT = 0x0,
    WS_OP_TEXT = 0x1,
    WS_OP_BINARY = 0x2,
    WS_OP_CLOSE = 0x8,
    WS_OP_PING = 0x9,
    WS_OP_PONG = 0xA,
};

/* Close codes (RFC 6455 7.4.1; 1012-1014 from the IANA registry). */
enum {
    WS_CLOSE_NORMAL = 1000,
    WS_CLOSE_GOING_AWAY = 1001,
    WS_CLOSE_PROTOCOL = 1002,
    WS_CLOSE_UNSUPPORTED = 1003,
    WS_CLOSE_NO_STATUS = 1005, /* never sent: "the close frame had no code" */
    WS_CLOSE_ABNORMAL = 1006,  /* never sent: "the connection dropped" */
    WS_CLOSE_INVALID_DATA = 1007,
    WS_CLOSE_POLICY = 1008,
    WS_CLOSE_TOO_BIG = 1009,
    WS_CLOSE_EXTENSION = 1010,
    WS_CLOSE_INTERNAL = 1011,
};

#define WS_GUID "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"
#define WS_ACCEPT_SIZE 29      /* 28 base64 characters and a NUL */
#define WS_MAX_HEADER 14       /* 2 + 8 (64-bit length) + 4 (mask key) */
#define WS_MAX_CONTROL 125     /* payload bytes of a close, ping or pong */
#define WS_MAX_CLOSE_REASON 123

typedef struct ws_error {
    int status;        /* handshake errors: the HTTP status (400, 405, 426); else 0 */
    int close_code;    /* frame and message errors: the code to close with; else 0 */
    char message[128]; /* one line, ASCII */
} ws_error;

/* ---- the opening handshake ---------------------------------------------- */

/* Header values as the HTTP layer gives them; NULL means absent.  Leading
 * and trailing spaces and tabs are ignored. */
typedef struct ws_handshake {
    const char *method;       /* must be "GET" (else 405) */
    const char *http_version; /* must be "HTTP/1.1"; NULL: not checked */
    const char *upgrade;      /* a list holding the token "websocket", any case */
    const char *connection;   /* a comma-separated list holding "Upgrade", any case */
    const char *version;      /* Sec-WebSocket-Version: exactly "13" (else 426) */
    const char *key;          /* Sec-WebSocket-Key: base64 of 16 bytes (24 characters) */
} ws_handshake;

/* 0 when h is a valid version-13 upgrade request; else -1 with e->status
 * 405 (method), 426 (version: the answer must carry "Sec-WebSocket-Version:
 * 13") or 400 (the rest), and a message naming the header, e.g.
 * "Sec-WebSocket-Key: expected base64 of 16 bytes, got 12 characters". */
int ws_check_handshake(const ws_handshake *h, ws_error *e);

/* Sec-WebSocket-Accept for a key: base64(SHA-1(key WS_GUID)), NUL-terminated,
 * into out[WS_ACCEPT_SIZE].  The key is used with its surrounding spaces and
 * tabs trimmed, as ws_check_handshake reads it.  -1 when key is NULL. */
int ws_accept_key(const char *key, char out[WS_ACCEPT_SIZE]);

/* ---- frames ------------------------------------------------------------- */

typedef enum ws_role {
    WS_SERVER = 0, /* we are the server: frames read must be masked */
    WS_CLIENT = 1, /* we are the client: frames read must not be masked */
} ws_role;

typedef struct ws_frame {
    int fin;           /* 1 on the last fragment of a message (always for control) */
    int opcode;        /* WS_OP_* */
    int masked;        /* the frame carried a mask key */
    uint8_t mask[4];   /* that key */
    size_t header_len; /* 2 to 14; 0 while the header is incomplete */
    size_t length;     /* payload bytes */
    uint8_t *payload;  /* buf + header_len: length bytes, unmasked */
} ws_frame;

/* Parse the frame at the start of buf[0..len).  Returns
 *    1  a whole frame: *out describes it, its payload is unmasked in place
 *       (so parse a frame once: drop *consumed bytes before the next call);
 *    0  need more bytes (*consumed = 0; when out->header_len != 0 the header
 *       is complete and out->length tells how much payload is still coming);
 *   -1  a protocol error, e->close_code 1002 or 1009 (*consumed = 0).
 * Errors are found as soon as the bytes that show them are in: RSV bits set,
 * unknown opcode, fragmented control frame, control payload over 125 bytes,
 * masking wrong for role, 64-bit length with its top bit set, a length not
 * in its shortest encoding, and a length over max_payload (1009, from the
 * header alone, before any payload is buffered).  max_payload applies to
 * every frame; SIZE_MAX lifts the limit. */
int ws_parse_frame(uint8_t *buf, size_t len, ws_role role, size_t max_payload, ws_frame *out,
                   size_t *consumed, ws_error *e);

/* XOR p[0..n) with the mask key, key[(offset + i) % 4] for byte i (offset:
 * where p starts within the payload).  Masking and unmasking are the same. */
void ws_mask(uint8_t *p, size_t n, const uint8_t key[4], size_t offset);

/* ---- messages ----------------------------------------------------------- */

typedef struct ws_message {
    int opcode;          /* WS_OP_TEXT, BINARY, CLOSE, PING or PONG */
    const uint8_t *data; /* len bytes (text: valid UTF-8, not NUL-terminated) */
    size_t len;
    /* WS_OP_CLOSE only: */
    int close_code;      /* 1005 (WS_CLOSE_NO_STATUS) when the payload was empty */
    const char *reason;  /* reason_len bytes of valid UTF-8, not NUL-terminated */
    size_t reason_len;
} ws_message;

/* Joins fragmented data messages.  A message's data points into the frame's
 * payload when it came in one frame, else into the assembler's buffer; either
 * way it stays valid until the next ws_assembler_feed or the caller's next
 * change of the input buffer. */
typedef struct ws_assembler {
    size_t max_message; /* bytes of one data message */
    int opcode;         /* of the fragmented message in progress; 0: none */
    uint8_t *buf;       /* its bytes so far (malloc'd) */
    size_t len, cap;
    uint32_t utf8;      /* UTF-8 validator state across text fragments */
} ws_assembler;

void ws_assembler_init(ws_assembler *a, size_t max_message);
void ws_assembler_free(ws_assembler *a); /* then init again to reuse */

/* Feed one frame from ws_parse_frame.  Returns
 *    1  *msg is a message: a data message complete with this frame, or a
 *       control frame (these may come between the fragments of a message);
 *       a close frame's code and reason are checked and split out;
 *    0  a fragment was stored, the message goes on;
 *   -1  an error: e->close_code 1002 (continuation with no message to
 *       continue, a new text or binary frame inside a fragmented message,
 *       a close payload of 1 byte or with a code not allowed on the wire),
 *       1007 (text or close reason not UTF-8: overlong forms, surrogates,
 *       code points over U+10FFFF, truncated sequences; found in the first
 *       fragment that shows it), 1009 (message over max_message), 1011 (out
 *       of memory).  The message in progress is dropped. */
int ws_assembler_feed(ws_assembler *a, const ws_frame *f, ws_message *msg, ws_error *e);

/* A close payload p[0..n): 0 with *code (1005 when n == 0) and the reason,
 * or -1: n == 1, n > 125, a code that may not be sent (RFC 6455 7.4: below
 * 1000, 1004-1006, 1015-2999, 5000 and above), or a reason not UTF-8 (1007). */
int ws_parse_close(const uint8_t *p, size_t n, int *code, const char **reason,
                   size_t *reason_len, ws_error *e);

/* 1 when s[0..n) is valid UTF-8 (no overlong forms, surrogates or code
 * points over U+10FFFF), else 0. */
int ws_utf8_valid(const uint8_t *s, size_t n);

/* 1 for the close codes an endpoint may send or receive: 1000-1003,
 * 1007-1014, 3000-4999. */
int ws_close_code_valid(int code);

/* ---- writers ------------------------------------------------------------ */

/* Bytes of a frame's header for a payload of len bytes: 2, 4 or 10, plus 4
 * when masked. */
size_t ws_header_size(size_t len, int masked);

/* One server-to-client frame (unmasked) into out[0..cap): the number of
 * bytes written, or 0 when cap is too small, the opcode unknown, or a control
 * frame is over 125 bytes or not fin.  Lengths use the 7-, 16- or 64-bit
 * form, the shortest that fits.  payload may be NULL when len is 0. */
size_t ws_write_frame(uint8_t *out, size_t cap, int opcode, int fin, const void *payload,
                      size_t len);
/* The same, client-to-server: masked with the given key. */
size_t ws_write_client_frame(uint8_t *out, size_t cap, int opcode, int fin, const void *payload,
                             size_t len, const uint8_t mask[4]);

/* A close frame's payload into out[WS_MAX_CONTROL]: the code (big-endian)
 * and the reason (may be NULL), cut to 123 bytes at a character boundary.
 * code 0 gives an empty payload (no code, no reason).  Returns the payload
 * length, or -1 for a code that may not be sent or a reason not UTF-8. */
int ws_close_payload(uint8_t out[WS_MAX_CONTROL], int code, const char *reason);
/* A server close frame: ws_close_payload then ws_write_frame; 0 on error. */
size_t ws_write_close(uint8_t *out, size_t cap, int code, const char *reason);

/* A growable output buffer: frames are appended to data[0..len). */
typedef struct ws_buf {
    uint8_t *data;
    size_t len, cap;
} ws_buf;

/* Append a server frame (mask NULL) or a client frame masked with mask.
 * 0 on success, -1 on bad arguments (as ws_write_frame) or out of memory,
 * leaving b as it was.  payload must not point into b->data. */
int ws_buf_frame(ws_buf *b, int opcode, int fin, const void *payload, size_t len,
                 const uint8_t *mask);
int ws_buf_close(ws_buf *b, int code, const char *reason, const uint8_t *mask);
void ws_buf_free(ws_buf *b); /* frees data and zeroes b */

#ifdef __cplusplus
}
#endif
#endif
