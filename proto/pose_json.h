/* pose_json.h -- the JSON codec for poses, reaction requests and responses
 * (docs/api.md), shared by `reactgan infer`, the HTTP daemon, the WebSocket
 * sessions and the tests.  Prefix pj_ ("pose JSON").
 *
 * Parsing a POST /v1/react body happens in two stages, because the joint
 * count J is only known once the model is chosen:
 *
 *     pj_request rq;
 *     pj_error e;
 *     if (pj_parse_react_request(body, len, &lim, &rq, &e) < 0)      // stage 1
 *         return reply_error(e.status, e.type, e.message);
 *     model = rq.model ? find(rq.model) : default_model;              // 404 if unknown
 *     if (pj_request_decode(&rq, J, seeded, &lim, &e) < 0) {          // stage 2
 *         pj_request_free(&rq);
 *         return reply_error(e.status, e.type, e.message);
 *     }
 *     rg_react(m, ws, rq.frames, rq.actor, rq.reactor_start, -1, rq.want, ...);
 *     pj_request_free(&rq);
 *
 * Stage 1 checks the body is a JSON object, that "model" (optional) is a
 * string and that "return" (optional) is a list of "classes" / "attention".
 * Stage 2 checks "actor" is a non-empty list of at most lim->max_frames
 * frames of J [x,y,z] triples of finite numbers, and "reactor_start" a list
 * of J triples, and converts them into malloc'd rg_real arrays.
 *
 * Unknown top-level keys are ignored (clients may send more, the API may
 * grow).  A known key given twice is an error ("actor: duplicate key"), so
 * no two readers of one body can disagree on what it says.
 *
 * Numbers: JSON has no NaN or Infinity, so those literals are a parse error
 * ("body: not valid JSON near byte N").  Numbers the parser reads as
 * infinite (1e999) and finite numbers too large for rg_real (1e300 in the
 * float build) are "not a finite number".  lim->max_coord, when > 0, also
 * bounds |x| (poses are metres; huge coordinates overflow the model's math).
 *
 * Error messages name the offending field and index the way docs/api.md
 * does: "actor[3][2]: expected 3 numbers, got 2".  Status 400 type
 * "invalid_request" for bad input; 413 type "too_large" for a body or a
 * sequence over the limits; 500 type "internal_error" for an allocation
 * failure or a bad argument from the caller.  User text quoted in a message
 * ("return[1]: unknown output \"foo\"...") is cut short and escaped, so a
 * message is always printable, one line and under 256 bytes.
 *
 * Memory: nothing is allocated in proportion to anything but the body
 * (a NUL-terminated copy of it and cJSON's tree), plus T*J*3 rg_real once
 * T <= max_frames has been checked.
 *
 * Thread safety: every function here is reentrant.  (cJSON's parser itself
 * writes a global error position on each call, which nobody reads; we use
 * the return_parse_end out-parameter, never cJSON_GetErrorPtr.) */
#ifndef POSE_JSON_H
#define POSE_JSON_H

#include <stddef.h>

#include <cjson/cJSON.h>

#include "react.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- limits and errors ---------------------------------------------------- */

typedef struct pj_limits {
    size_t max_body; /* bytes; 0: no limit here (the caller enforces one) */
    int max_frames;  /* frames in a sequence; 0: no limit */
    double max_coord; /* |x|, |y|, |z| in metres; 0: any finite rg_real */
    size_t max_values; /* JSON values (numbers, lists, ...) in a body; 0: no limit */
} pj_limits;

typedef struct pj_error {
    int status;        /* 400, 413, or 500 */
    char type[32];     /* "invalid_request", "too_large", "internal_error" */
    char message[256]; /* "actor[5]: expected 8 joints, got 7" */
} pj_error;

/* User text quoted in a message: at most max_in bytes of s (then "..."),
 * printable ASCII kept, '"' and '\\' escaped, valid UTF-8 kept, other bytes
 * as \xNN; out (cap >= 16) is always NUL-terminated and one line. */
void pj_quote(char *out, size_t cap, const char *s, size_t max_in);

/* Fill e (when not NULL) with a printf-style message. */
void pj_errorf(pj_error *e, int status, const char *type, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/* ---- parsing -------------------------------------------------------------- */

/* Parse body[0..len) (need not be NUL-terminated) as one JSON object, with
 * nothing but whitespace after it.  *out is the tree (cJSON_Delete it).
 * Errors: "body: N bytes, more than the limit of M" (413), "body: more
 * than M JSON values, ..." (413: lim->max_values, counted before any tree
 * is built, so a body of millions of numbers costs a scan, not a tree of
 * 80 bytes a value), "body: empty, expected a JSON object", "body: starts
 * with a UTF-8 byte order mark" (JSON text has none, RFC 8259 8.1),
 * "body: not valid JSON near byte N" (N counts from 0 at the start of
 * body), "body: expected a JSON object, got a list".
 * For any JSON message: the /v1/react body, a WebSocket message, KServe. */
int pj_parse_json(const char *body, size_t len, const pj_limits *lim, cJSON **out,
                  pj_error *e);

/* One pose: node must be a list of exactly `joints` lists of 3 finite
 * numbers.  Writes joints*3 values to out (when out is not NULL).  field
 * names the node in messages: "pose", "actor[4]", "reactor_start".
 * lim may be NULL (only max_coord is used). */
int pj_parse_pose(const cJSON *node, int joints, const char *field, rg_real *out,
                  pj_error *e);
int pj_parse_pose_lim(const cJSON *node, int joints, const char *field, const pj_limits *lim,
                      rg_real *out, pj_error *e);

/* A sequence: a non-empty list of at most lim->max_frames poses.  On success
 * *out is malloc'd [frames][joints][3] (caller frees) and *frames its length;
 * on failure *out is NULL and *frames 0.  node NULL means the field is
 * missing ("actor: missing, expected a non-empty list of frames"). */
int pj_parse_sequence(const cJSON *node, int joints, const char *field, const pj_limits *lim,
                      rg_real **out, int *frames, pj_error *e);

/* A "return" list: strings "classes" and "attention" (repeats allowed) ->
 * RG_WANT_* bits in *want.  node NULL (absent) gives 0. */
int pj_parse_return(const cJSON *node, const char *field, int *want, pj_error *e);

typedef struct pj_request {
    cJSON *root;                     /* the whole body; owned */
    const char *model;               /* NULL: the default model; points into root */
    int want;                        /* RG_WANT_* from "return" */
    const cJSON *actor_json;         /* NULL when absent */
    const cJSON *reactor_start_json; /* NULL when absent */
    /* filled by pj_request_decode: */
    int frames, joints;
    rg_real *actor;         /* [frames][joints][3], malloc'd */
    rg_real *reactor_start; /* [joints][3], malloc'd; NULL when not given */
} pj_request;

/* Stage 1: JSON, "model", "return".  On failure *out holds nothing (it is
 * zeroed; pj_request_free on it is harmless).  lim may be NULL. */
int pj_parse_react_request(const char *body, size_t len, const pj_limits *lim, pj_request *out,
                           pj_error *e);

/* Stage 2: "actor" and "reactor_start" against the model's joint count.
 * seeded: 1 the model needs reactor_start ("reactor_start: required by this
 * model"), 0 it refuses one ("reactor_start: not accepted by this model"),
 * -1 take it when present.  On failure rq->actor and rq->reactor_start are
 * NULL; pj_request_free still must be called for rq->root. */
int pj_request_decode(pj_request *rq, int joints, int seeded, const pj_limits *lim,
                      pj_error *e);

/* Free everything rq holds and zero it.  Safe on a zeroed request, twice. */
void pj_request_free(pj_request *rq);

/* ---- encoding ------------------------------------------------------------- */

/* A growable output buffer.  Appenders never fail loudly: on allocation
 * failure the buffer is marked failed and pj_buf_finish returns NULL. */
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

/* The 200 response of POST /v1/react, compact, keys in docs/api.md order:
 * {"model","frames","joints","reaction"} then, when want has RG_WANT_CLASSES
 * and r->probabilities is set, "classes":{"labels","probabilities",
 * "predicted"} and "realism", then, when want has RG_WANT_ATTENTION and
 * r->attention is set, "attention" [T][T].  labels: r->n_labels names, the
 * last one "synthesized"; "predicted" is the most probable of the first
 * n_labels - 1 (the real classes), null if there are none.  A non-finite
 * number (never produced by the model) is written as null.  Returns
 * malloc'd NUL-terminated text and its length in *len; NULL on allocation
 * failure or when r is NULL or lacks its reaction. */
char *pj_encode_react_response(const char *model_name, const rg_reaction *r,
                               const char *const *labels, int want, size_t *len);

/* {"error":{"code":status,"type":type,"message":message}}, escaped. */
char *pj_encode_error(int status, const char *type, const char *message, size_t *len);
/* The same from a pj_error. */
char *pj_encode_pj_error(const pj_error *e, size_t *len);

#ifdef __cplusplus
}
#endif
#endif
