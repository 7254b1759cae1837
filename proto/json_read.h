/* json_read.h -- JSON text in, the pieces every codec of proto/ shares
 * (pose_json.h, kserve.h, stream_msg.h): the error of a refused message,
 * the limits a message is parsed within, one object parsed strictly, and
 * the checks of one key and of one number.  Prefix pj_ (the proto module's
 * JSON).
 *
 * Errors.  A codec function returns 0, or -1 with a pj_error filled: its
 * code says what kind of refusal it is, its message names the field the
 * way docs/api.md does ("actor[3][2]: expected 3 numbers, got 2").  The
 * codes are react.h's rg_status: RG_EINVAL for bad input, RG_ERANGE for a
 * message or a sequence over the limits, RG_ENOMEM, RG_EINTERNAL for a bad
 * argument from the caller.  The codec says nothing of HTTP: the daemon
 * maps a code to a status and an error type in one table (server/errors.h),
 * and puts codes of its own, above 0, in the same struct.  User text quoted
 * in a message is cut short and escaped, so a message is always printable,
 * one line and under 256 bytes.
 *
 * Thread safety: every function here is reentrant.  (cJSON's parser itself
 * writes a global error position on each call, which nobody reads; we use
 * the return_parse_end out-parameter, never cJSON_GetErrorPtr.) */
#ifndef PJ_JSON_READ_H
#define PJ_JSON_READ_H

#include <stddef.h>

#include <cjson/cJSON.h>

#include "react.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct pj_limits {
    size_t max_body;   /* bytes; 0: no limit here (the caller enforces one) */
    int max_frames;    /* frames in a sequence; 0: no limit */
    double max_coord;  /* |x|, |y|, |z| in metres; 0: any finite rg_real */
    size_t max_values; /* JSON values (numbers, lists, ...) in a body; 0: no limit */
} pj_limits;

typedef struct pj_error {
    int code;          /* an rg_status (< 0); the daemon's own kinds are > 0 */
    char message[256]; /* "actor[5]: expected 8 joints, got 7" */
} pj_error;

/* Fill e (when not NULL) with code and a printf-style message; returns -1. */
int pj_fail(pj_error *e, int code, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
/* pj_fail with RG_EINVAL: bad input, the common refusal. */
int pj_bad(pj_error *e, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Parse body[0..len) (need not be NUL-terminated) as one JSON object, with
 * nothing but whitespace after it.  *out is the tree (cJSON_Delete it).
 * Errors: "body: N bytes, more than the limit of M" (RG_ERANGE), "body: more
 * than M JSON values, ..." (RG_ERANGE: lim->max_values, counted before any
 * tree is built, so a body of millions of numbers costs a scan, not a tree
 * of 80 bytes a value), "body: empty, expected a JSON object", "body:
 * starts with a UTF-8 byte order mark" (JSON text has none, RFC 8259 8.1),
 * "body: not valid JSON near byte N" (N counts from 0 at the start of
 * body), "body: expected a JSON object, got a list".  lim may be NULL.
 * Numbers: JSON has no NaN or Infinity, so those literals are a parse error. */
int pj_parse_json(const char *body, size_t len, const pj_limits *lim, cJSON **out,
                  pj_error *e);

/* "a number", "a string", "a list", "an object", "a boolean", "null";
 * "nothing" for NULL (a missing value). */
const char *pj_type_name(const cJSON *n);
/* Items in a list, counted in size_t (cJSON_GetArraySize's int can wrap). */
size_t pj_list_len(const cJSON *node);

/* The member key of obj into *out (NULL when absent), refusing a key given
 * twice, so that no two readers of one message can disagree on what it
 * says: "FIELD.KEY: duplicate key", or "KEY: duplicate key" when field is
 * NULL or "". */
int pj_member(const cJSON *obj, const char *key, const char *field, const cJSON **out,
              pj_error *e);

/* One number as an rg_real: 0, or which check it failed.  Numbers the
 * parser reads as infinite (1e999) and finite numbers too large for rg_real
 * (1e300 in the float build) are not finite; max_coord > 0 also bounds |x|
 * (poses are metres; huge coordinates overflow the model's math). */
enum { PJ_REAL_OK = 0, PJ_REAL_NOT_NUMBER, PJ_REAL_NOT_FINITE, PJ_REAL_RANGE };
int pj_real(const cJSON *n, double max_coord, rg_real *out);
/* The refusal of pj_real's why for the number n named field: "FIELD:
 * expected a number, got a string", "FIELD: not a finite number", "FIELD:
 * 3.4e+38 is out of range, |x| <= 10000".  Returns -1. */
int pj_real_error(pj_error *e, int why, const cJSON *n, double max_coord, const char *field);

#ifdef __cplusplus
}
#endif
#endif
