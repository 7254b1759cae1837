/* json_write.h -- JSON text out, for every codec and writer of the project:
 * the /v1/react and KServe responses, the streaming messages, the daemon's
 * log lines and /metrics text, `reactgan infer`.  Prefix pj_ (the proto
 * module's JSON).
 *
 * The appenders never fail loudly: on an allocation failure the buffer is
 * marked failed, later appends do nothing, and pj_buf_finish returns NULL,
 * so a writer checks once, at the end.
 *
 * Numbers: an rg_real is written with enough digits to read back exactly
 * (9 significant digits for float, "%.9g" style but computed without
 * printf, which is most of the cost of a large response; 17 for double),
 * always with '.' whatever the locale; a value that is not finite (JSON has
 * no NaN or Infinity) is written as null.
 *
 * Thread safety: every function here is reentrant. */
#ifndef PJ_JSON_WRITE_H
#define PJ_JSON_WRITE_H

#include <stddef.h>

#include "react.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A growable output buffer. */
typedef struct pj_buf {
    char *data;
    size_t len, cap;
    int failed;
} pj_buf;

void pj_buf_init(pj_buf *b);
void pj_buf_free(pj_buf *b);
/* Make room for n more bytes; returns a pointer to write at, or NULL. */
char *pj_buf_reserve(pj_buf *b, size_t n);
void pj_buf_raw(pj_buf *b, const char *s, size_t n);
void pj_buf_puts(pj_buf *b, const char *s);
void pj_buf_char(pj_buf *b, char c);
void pj_buf_int(pj_buf *b, long long v);
/* An rg_real with enough digits to round-trip it exactly (9 significant
 * digits for float, like "%.9g"; 17 for double); null when not finite. */
void pj_buf_real(pj_buf *b, rg_real v);
/* A double, "%.17g"; null when not finite. */
void pj_buf_double(pj_buf *b, double v);
/* A JSON string, quoted and escaped ("\"", "\\", control characters as
 * \n or \u00XX; invalid UTF-8 bytes become \ufffd).  NULL gives null. */
void pj_buf_string(pj_buf *b, const char *s);
/* [v0,v1,...] */
void pj_buf_reals(pj_buf *b, const rg_real *v, int n);
/* [[x,y,z],...] of `joints` joints */
void pj_buf_pose(pj_buf *b, const rg_real *v, int joints);
/* [[[x,y,z],...],...] of frames x joints */
void pj_buf_poses(pj_buf *b, const rg_real *v, int frames, int joints);
/* The NUL-terminated text (caller frees), its length in *len when len is not
 * NULL; NULL (and the buffer freed) if an allocation failed. */
char *pj_buf_finish(pj_buf *b, size_t *len);

/* User text quoted in a message: at most max_in bytes of s (then "..."),
 * printable ASCII kept, '"' and '\\' escaped, valid UTF-8 kept, other bytes
 * as \xNN; out (cap >= 16) is always NUL-terminated and one line. */
void pj_quote(char *out, size_t cap, const char *s, size_t max_in);
/* Length of the valid UTF-8 sequence at s (at most n bytes), 0 if it is not
 * one (overlong forms, surrogates and code points past U+10FFFF included). */
size_t pj_utf8_len(const unsigned char *s, size_t n);

#ifdef __cplusplus
}
#endif
#endif
