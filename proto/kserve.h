/* kserve.h -- the KServe v2 (Open Inference Protocol) codec of reactd's
 * POST /v2/models/{m}/infer (docs/api.md).  Prefix ks_.
 *
 * Like pose_json.h, parsing is two-staged because J is known only once the
 * model is chosen (it comes from the path here, but the codec does not care):
 *
 *     ks_request rq;
 *     if (ks_parse_infer(body, len, &lim, &rq, &e) < 0) ...            // JSON shape
 *     if (ks_request_decode(&rq, J, seeded, &lim, &e) < 0) ...         // tensors
 *     rg_react(..., rq.frames, rq.actor, rq.reactor_start, -1, ks_want(rq.outputs), &r, ...);
 *     txt = ks_encode_infer_response(model, "1", &rq, &r, &len);
 *     ks_request_free(&rq);
 *
 * Request: {"id"?: string, "parameters"?: object, "inputs": [{"name", "datatype": "FP32",
 * "shape": [...], "data": [...]}...], "outputs"?: [{"name"}...]}.  Inputs: "actor"
 * [T, J, 3] or, with a leading batch dimension, [N, T, J, 3] (1 <= N <=
 * KS_MAX_BATCH: N actors of one length, N reactions), required; and
 * "reactor_start" [J, 3] (one for every actor) or [N, J, 3] (seeded models
 * only).  "data" is
 * flat (row-major) or nested exactly as the shape says.  Outputs: "reaction",
 * "class_probabilities", "realism", "attention"; absent means all four.
 *
 * Errors are pj_error's (json_read.h): RG_EINVAL naming the field and index
 * ("inputs[0].data[17]: not a finite number"), RG_ERANGE for T over the
 * limit or a body over max_body, RG_ENOMEM on allocation failure.  The
 * reading pieces are json_read.h's, the same as pose_json.c's.  Every
 * function is reentrant. */
#ifndef KSERVE_H
#define KSERVE_H

#include <stddef.h>

#include "pose_json.h"

#ifdef __cplusplus
extern "C" {
#endif

enum {
    KS_OUT_REACTION = 0,
    KS_OUT_PROBABILITIES = 1,
    KS_OUT_REALISM = 2,
    KS_OUT_ATTENTION = 3,
    KS_N_OUTPUTS = 4
};

/* Actors of one batched request ([N, T, J, 3]): each is one inference. */
#define KS_MAX_BATCH 16

typedef struct ks_request {
    cJSON *root;              /* the whole body; owned */
    const char *id;           /* NULL when absent; points into root */
    int n_outputs;            /* outputs in the order asked for */
    int outputs[KS_N_OUTPUTS];
    const cJSON *actor_json, *reactor_start_json; /* the input objects; NULL if absent */
    int actor_index, reactor_start_index;         /* their index in "inputs" */
    /* filled by ks_request_decode: */
    int batch;              /* N of [N, T, J, 3]; 0: the actor has no batch dimension */
    int frames, joints;
    rg_real *actor;         /* [max(batch, 1)][frames][joints][3], malloc'd */
    rg_real *reactor_start; /* [joints][3], malloc'd; NULL when not given */
    int start_batched;      /* reactor_start is [batch][joints][3] */
} ks_request;

/* Actor i of a decoded request ([frames][joints][3]) and its reactor start
 * (NULL when none). */
const rg_real *ks_actor(const ks_request *rq, int i);
const rg_real *ks_reactor_start(const ks_request *rq, int i);

/* The output tensor names, by KS_OUT_*. */
const char *ks_output_name(int k);

/* Stage 1: JSON, "id", "inputs" (names, datatypes, no duplicates),
 * "outputs".  On failure *out is zeroed.  lim may be NULL. */
int ks_parse_infer(const char *body, size_t len, const pj_limits *lim, ks_request *out,
                   pj_error *e);
/* Stage 2: shapes and data against J.  seeded as for pj_request_decode. */
int ks_request_decode(ks_request *rq, int joints, int seeded, const pj_limits *lim,
                      pj_error *e);
/* RG_WANT_* bits that the requested outputs need. */
int ks_want(const ks_request *rq);
void ks_request_free(ks_request *rq);

/* {"model_name","model_version","id"?,"outputs":[{"name","datatype":"FP32",
 * "shape","data"}...]} with flat data, outputs in the request's order.
 * r: n reactions (n = rq->batch, or 1 without a batch dimension); with one,
 * every shape gains the leading N: reaction [N, T, J, 3],
 * class_probabilities [N, N+1], realism [N, 1], attention [N, T, T].
 * malloc'd; NULL on allocation failure or when r lacks something asked for. */
char *ks_encode_infer_response(const char *model_name, const char *version,
                               const ks_request *rq, const rg_reaction *r, int n, size_t *len);

#ifdef __cplusplus
}
#endif
#endif
