/* pose_json.h -- the JSON codec for poses, reaction requests and responses
 * (docs/api.md), shared by `reactgan infer`, the HTTP daemon, the WebSocket
 * messages (stream_msg.h) and the tests.  Prefix pj_ (the proto module's
 * JSON; the generic reading and writing are json_read.h and json_write.h,
 * which this header includes).
 *
 * Parsing a POST /v1/react body happens in two stages, because the joint
 * count J is only known once the model is chosen:
 *
 *     pj_request rq;
 *     pj_error e;
 *     if (pj_parse_react_request(body, len, &lim, &rq, &e) < 0)      // stage 1
 *         return reply_error(e.code, e.message);
 *     model = rq.model ? find(rq.model) : default_model;              // 404 if unknown
 *     if (pj_request_decode(&rq, J, seeded, &lim, &e) < 0) {          // stage 2
 *         pj_request_free(&rq);
 *         return reply_error(e.code, e.message);
 *     }
 *     rg_react(m, ws, rq.frames, rq.actor, rq.reactor_start, -1, rq.want, ...);
 *     pj_request_free(&rq);
 *
 * Stage 1 checks the body is a JSON object, that "model" (optional) is a
 * string, that "return" (optional) is a list of "classes" / "attention",
 * "samples" (optional) an integer 1..PJ_MAX_SAMPLES, "seed" (optional)
 * one of pj_parse_seed and "units" (optional) "m", "cm" or "mm": stage 2
 * scales the poses to metres (and --max-coord bounds them in metres), and
 * pj_unscale_reaction gives the reaction back in the caller's units.
 * Whether the model has the noise input that makes
 * samples differ is the caller's check (it knows the model).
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
 * Errors (json_read.h): messages name the offending field and index the way
 * docs/api.md does: "actor[3][2]: expected 3 numbers, got 2".  The code is
 * RG_EINVAL for bad input, RG_ERANGE for a body or a sequence over the
 * limits, RG_ENOMEM for an allocation failure, RG_EINTERNAL for a bad
 * argument from the caller (a joint count out of range).  User text quoted
 * in a message ("return[1]: unknown output \"foo\"...") is cut short and
 * escaped.
 *
 * Memory: nothing is allocated in proportion to anything but the body
 * (a NUL-terminated copy of it and cJSON's tree), plus T*J*3 rg_real once
 * T <= max_frames has been checked.
 *
 * Thread safety: every function here is reentrant. */
#ifndef POSE_JSON_H
#define POSE_JSON_H

#include <stddef.h>

#include <cjson/cJSON.h>

#include "json_read.h"
#include "json_write.h"
#include "react.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- parsing -------------------------------------------------------------- */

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

/* Reactions one request may ask for ("samples"): each is a whole inference,
 * so the bound keeps one request's cost within a small multiple of one. */
#define PJ_MAX_SAMPLES 16
/* The largest "seed": JSON numbers are doubles, exact up to 2^53. */
#define PJ_MAX_SEED 9007199254740991ULL

/* A "seed" (absent: *seed untouched): an integer 0..PJ_MAX_SEED ("seed:
 * expected an integer from 0 to 9007199254740991"). */
int pj_parse_seed(const cJSON *node, const char *field, unsigned long long *seed, pj_error *e);

typedef struct pj_request {
    cJSON *root;                     /* the whole body; owned */
    const char *model;               /* NULL: the default model; points into root */
    int want;                        /* RG_WANT_* from "return" */
    int samples;                     /* "samples", 1..PJ_MAX_SAMPLES; 0: absent (one reaction) */
    unsigned long long seed;         /* "seed" (0 when absent): sample i is drawn with seed + i */
    double scale;                    /* metres per unit of "units": 1 (m, the default), 0.01, 0.001 */
    const cJSON *actor_json;         /* NULL when absent */
    const cJSON *reactor_start_json; /* NULL when absent */
    /* filled by pj_request_decode: */
    int frames, joints;
    rg_real *actor;         /* [frames][joints][3], malloc'd */
    rg_real *reactor_start; /* [joints][3], malloc'd; NULL when not given */
} pj_request;

/* Stage 1: JSON, "model", "return", "samples", "seed".  On failure *out holds nothing (it is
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

/* Bone lengths far outside a human's: a body given in millimetres (the
 * datasets' unit) or centimetres instead of metres is squeezed by the model
 * into a point, so it is refused with a message that says so.  The median
 * bone length of the first pose of `poses` [frames][J][3] must be at most
 * PJ_MAX_BONE metres (a human's longest bone is about 0.5 m): "actor: bone
 * lengths look like millimetres (median 312 in frame 0, a person's are
 * 0.05 to 0.6 m); poses are metres: send \"units\": \"mm\" or divide by
 * 1000" (units_ok 0, where there is no "units" to send: "poses are
 * metres: divide by 1000").  0, or -1 with e (RG_EINVAL). */
#define PJ_MAX_BONE 3.0
int pj_check_scale(const rg_real *poses, const rg_skeleton *sk, const char *field,
                   int units_ok, pj_error *e);
/* A "units" value (node NULL: absent, metres) into *scale, metres per unit:
 * "units: expected \"m\", \"cm\" or \"mm\", got \"km\"". */
int pj_parse_units(const cJSON *node, double *scale, pj_error *e);
/* The name of a scale of pj_request ("m", "cm", "mm"). */
const char *pj_units_name(double scale);
/* The reaction's poses from metres into the request's units (scale of
 * pj_request; 0 and 1 change nothing). */
void pj_unscale_reaction(rg_reaction *r, double scale);

/* Free everything rq holds and zero it.  Safe on a zeroed request, twice. */
void pj_request_free(pj_request *rq);

/* ---- encoding ------------------------------------------------------------- */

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

/* The 200 response of a request with "samples": {"model","frames","joints",
 * "samples":n,"seed":seeds[0],"reactions":[...]}, each item {"seed",
 * "reaction"} and, as for one, "classes", "realism" and "attention" when
 * want asks for them.  r[i] was drawn with seeds[i]. */
char *pj_encode_react_samples(const char *model_name, const rg_reaction *r, int n,
                              const unsigned long long *seeds, const char *const *labels,
                              int want, size_t *len);

/* {"error":{"code":status,"type":type,"message":message}}, escaped: the
 * error body of docs/api.md (the daemon picks status and type, server/errors.h). */
char *pj_encode_error(int status, const char *type, const char *message, size_t *len);

#ifdef __cplusplus
}
#endif
#endif
