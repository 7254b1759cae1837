/* fuzz_kserve.c -- libFuzzer target for the KServe v2 infer codec
 * (proto/kserve.h).
 *
 * The input is a POST /v2/models/{m}/infer body.  It is parsed, decoded
 * against J = 8 with at most 64 frames, and whatever it decoded is encoded
 * back as a response (the actor standing in for every output), which must
 * parse again with the shapes and numbers it was made from.  Errors must be
 * 400/413 with a one-line printable message.  Any crash, sanitizer report,
 * leak or failed check is a bug.  `make fuzz` builds it into build-fuzz/;
 * seeds are in tests/fuzz/corpus/kserve/. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kserve.h"

#define FUZZ_J 8
#define FUZZ_FRAMES 64

#define REQUIRE(c)                                                                       \
    do {                                                                                 \
        if (!(c)) {                                                                      \
            fprintf(stderr, "fuzz_kserve: check failed: %s (line %d)\n", #c, __LINE__);  \
            abort();                                                                     \
        }                                                                                \
    } while (0)

static void check_error(const pj_error *e)
{
    size_t n = strnlen(e->message, sizeof e->message);
    REQUIRE(e->code == RG_EINVAL || e->code == RG_ERANGE);
    REQUIRE(n > 0 && n < sizeof e->message);
    REQUIRE(strstr(e->message, ": ") != NULL);
    for (size_t i = 0; i < n; i++) /* one printable line */
        REQUIRE((unsigned char)e->message[i] >= 0x20 && e->message[i] != 0x7f);
}

static void check_encode(const ks_request *rq)
{
    int T = rq->frames, n = T * FUZZ_J * 3;
    rg_real *att = malloc((size_t)T * T * sizeof *att), probs[3];
    REQUIRE(att != NULL);
    for (int i = 0; i < T * T; i++)
        att[i] = rq->actor[i % n];
    for (int i = 0; i < 3; i++)
        probs[i] = rq->actor[i % n];
    /* a batched request: one reaction per actor, each actor as its own */
    int nr = rq->batch ? rq->batch : 1;
    REQUIRE(nr <= KS_MAX_BATCH);
    rg_reaction rs[KS_MAX_BATCH];
    for (int i = 0; i < nr; i++)
        rs[i] = (rg_reaction){T, FUZZ_J, 3, (rg_real *)ks_actor(rq, i), probs, rq->actor[0], att};
    size_t len;
    char *txt = ks_encode_infer_response("m", "1", rq, rs, nr, &len);
    REQUIRE(txt != NULL && strlen(txt) == len);
    cJSON *root = cJSON_ParseWithLength(txt, len);
    REQUIRE(root != NULL);
    cJSON *outs = cJSON_GetObjectItemCaseSensitive(root, "outputs"), *o;
    REQUIRE(cJSON_GetArraySize(outs) == rq->n_outputs);
    int k = 0;
    cJSON_ArrayForEach(o, outs) {
        cJSON *name = cJSON_GetObjectItemCaseSensitive(o, "name");
        cJSON *data = cJSON_GetObjectItemCaseSensitive(o, "data");
        REQUIRE(cJSON_IsString(name) &&
                strcmp(name->valuestring, ks_output_name(rq->outputs[k])) == 0);
        int want = nr * (rq->outputs[k] == KS_OUT_REACTION        ? n
                         : rq->outputs[k] == KS_OUT_PROBABILITIES ? 3
                         : rq->outputs[k] == KS_OUT_REALISM       ? 1
                                                                  : T * T);
        REQUIRE(cJSON_GetArraySize(data) == want);
        if (rq->outputs[k] == KS_OUT_REACTION) {
            int i = 0;
            cJSON *v;
            cJSON_ArrayForEach(v, data) /* round-trips exactly */
                REQUIRE((rg_real)v->valuedouble == rq->actor[i++]);
        }
        k++;
    }
    if (rq->id)
        REQUIRE(cJSON_IsString(cJSON_GetObjectItemCaseSensitive(root, "id")));
    cJSON_Delete(root);
    free(txt);
    free(att);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    pj_limits lim = {1 << 20, FUZZ_FRAMES, size % 5 == 2 ? 100 : 0, 0};
    int seeded = (int)(size % 3) - 1;
    ks_request rq;
    pj_error e;
    memset(&e, 0, sizeof e);
    if (ks_parse_infer((const char *)data, size, &lim, &rq, &e) < 0) {
        REQUIRE(rq.root == NULL);
        check_error(&e);
        return 0;
    }
    REQUIRE(rq.actor_json != NULL && rq.n_outputs >= 1 && rq.n_outputs <= KS_N_OUTPUTS);
    if (ks_request_decode(&rq, FUZZ_J, seeded, &lim, &e) < 0) {
        REQUIRE(rq.actor == NULL && rq.reactor_start == NULL);
        check_error(&e);
    } else {
        REQUIRE(rq.frames >= 1 && rq.frames <= FUZZ_FRAMES && rq.joints == FUZZ_J);
        REQUIRE(seeded == -1 || (rq.reactor_start != NULL) == (seeded == 1));
        check_encode(&rq);
    }
    ks_request_free(&rq);
    return 0;
}
