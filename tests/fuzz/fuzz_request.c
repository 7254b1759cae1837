/* fuzz_request.c -- libFuzzer target for the request codec (proto/pose_json.h).
 *
 * The input is a POST /v1/react body.  It is parsed (stage 1), decoded
 * against J = 8 with at most 64 frames (stage 2), and then, to exercise the
 * encoders on whatever it produced, the decoded actor is encoded back as a
 * reaction response (and any error as an error body), the text is parsed
 * again and compared.  Any crash, sanitizer report, leak or failed check is
 * a bug.
 *
 * Build and run (from the repository root):
 *   clang -g -O1 -fsanitize=fuzzer,address,undefined -std=c11 -Imodel -Iproto \
 *       proto/pose_json.c tests/fuzz/fuzz_request.c -lcjson -lm -o /tmp/fuzz_request
 *   /tmp/fuzz_request -max_total_time=60 -max_len=8192 tests/fuzz/corpus-request \
 *       tests/fuzz/corpus/request
 * (the first corpus directory, ignored by git, collects new inputs). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pose_json.h"

#define FUZZ_J 8
#define FUZZ_FRAMES 64

#define REQUIRE(c)                                                                        \
    do {                                                                                  \
        if (!(c)) {                                                                       \
            fprintf(stderr, "fuzz_request: check failed: %s (line %d)\n", #c, __LINE__);  \
            abort();                                                                      \
        }                                                                                 \
    } while (0)

/* Is s[0..n) valid UTF-8 (no overlongs, surrogates or values past U+10FFFF)? */
static int valid_utf8(const unsigned char *s, size_t n)
{
    size_t i = 0;
    while (i < n) {
        unsigned c = s[i], cp, min;
        size_t k, j;
        if (c < 0x80) {
            i++;
            continue;
        }
        if (c >= 0xc2 && c <= 0xdf)
            k = 2, cp = c & 0x1f, min = 0x80;
        else if (c >= 0xe0 && c <= 0xef)
            k = 3, cp = c & 0x0f, min = 0x800;
        else if (c >= 0xf0 && c <= 0xf4)
            k = 4, cp = c & 0x07, min = 0x10000;
        else
            return 0;
        if (n - i < k)
            return 0;
        for (j = 1; j < k; j++) {
            if ((s[i + j] & 0xc0) != 0x80)
                return 0;
            cp = (cp << 6) | (s[i + j] & 0x3f);
        }
        if (cp < min || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff))
            return 0;
        i += k;
    }
    return 1;
}

static void check_error(const pj_error *e)
{
    const char *nul = memchr(e->message, '\0', sizeof e->message);
    size_t n = nul ? (size_t)(nul - e->message) : sizeof e->message, i, len;
    char *txt;
    cJSON *root;
    /* no RG_ENOMEM (the fuzzer never runs out) and no RG_EINTERNAL (a caller's bug) */
    REQUIRE(e->code == RG_EINVAL || e->code == RG_ERANGE);
    REQUIRE(n > 0 && n < sizeof e->message);
    REQUIRE(strstr(e->message, ": ") != NULL);
    for (i = 0; i < n; i++) /* one printable line */
        REQUIRE((unsigned char)e->message[i] >= 0x20 && e->message[i] != 0x7f);
    REQUIRE(valid_utf8((const unsigned char *)e->message, n));

    txt = pj_encode_error(e->code == RG_ERANGE ? 413 : 400, "t", e->message, &len);
    REQUIRE(txt != NULL && strlen(txt) == len);
    REQUIRE(valid_utf8((const unsigned char *)txt, len));
    root = cJSON_ParseWithLength(txt, len);
    REQUIRE(root != NULL);
    {
        cJSON *er = cJSON_GetObjectItemCaseSensitive(root, "error");
        cJSON *msg = cJSON_GetObjectItemCaseSensitive(er, "message");
        cJSON *code = cJSON_GetObjectItemCaseSensitive(er, "code");
        REQUIRE(cJSON_IsString(msg) && strcmp(msg->valuestring, e->message) == 0);
        REQUIRE(cJSON_IsNumber(code) && code->valueint == (e->code == RG_ERANGE ? 413 : 400));
    }
    cJSON_Delete(root);
    free(txt);
}

static int same(double parsed, rg_real want)
{
    return (rg_real)parsed == want && signbit((rg_real)parsed) == signbit(want);
}

/* Encode the decoded actor as a response, parse it back, compare. */
static void check_encode(const pj_request *rq)
{
    static const char *const labels[3] = {"a", "b \"q\"\n", "synthesized"};
    int T = rq->frames, n = T * FUZZ_J * 3, i, t;
    rg_real probs[3];
    rg_reaction r;
    size_t len;
    char *txt;
    cJSON *root, *it;

    memset(&r, 0, sizeof r);
    r.frames = T;
    r.joints = FUZZ_J;
    r.n_labels = 3;
    r.reaction = rq->actor;
    for (i = 0; i < 3; i++)
        probs[i] = rq->actor[i % n];
    r.probabilities = probs;
    r.realism = rq->actor[n - 1];
    r.attention = malloc((size_t)T * T * sizeof(rg_real));
    REQUIRE(r.attention != NULL);
    for (i = 0; i < T * T; i++)
        r.attention[i] = rq->actor[i % n];

    txt = pj_encode_react_response(rq->model, &r, labels, rq->want, &len);
    REQUIRE(txt != NULL && strlen(txt) == len);
    REQUIRE(valid_utf8((const unsigned char *)txt, len));
    root = cJSON_ParseWithLength(txt, len);
    REQUIRE(root != NULL && cJSON_IsObject(root));
    REQUIRE(cJSON_GetObjectItemCaseSensitive(root, "frames")->valueint == T);
    REQUIRE(cJSON_GetObjectItemCaseSensitive(root, "joints")->valueint == FUZZ_J);
    it = cJSON_GetObjectItemCaseSensitive(root, "model");
    REQUIRE(rq->model ? cJSON_IsString(it) : cJSON_IsNull(it));
    if (rq->model && valid_utf8((const unsigned char *)rq->model, strlen(rq->model)))
        REQUIRE(strcmp(it->valuestring, rq->model) == 0);
    /* the reaction comes back bit for bit */
    {
        rg_real *back = malloc((size_t)n * sizeof(rg_real));
        pj_error e;
        REQUIRE(back != NULL);
        REQUIRE(pj_parse_pose(cJSON_GetArrayItem(cJSON_GetObjectItemCaseSensitive(root,
                                                                                  "reaction"),
                                                 0),
                              FUZZ_J, "reaction[0]", back, &e) == 0);
        t = 0;
        cJSON_ArrayForEach(it, cJSON_GetObjectItemCaseSensitive(root, "reaction")) {
            REQUIRE(t < T);
            REQUIRE(pj_parse_pose(it, FUZZ_J, "reaction", back + (size_t)t * FUZZ_J * 3, &e) ==
                    0);
            t++;
        }
        REQUIRE(t == T);
        for (i = 0; i < n; i++)
            REQUIRE(same(back[i], rq->actor[i]));
        free(back);
    }
    it = cJSON_GetObjectItemCaseSensitive(root, "classes");
    REQUIRE(!!(rq->want & RG_WANT_CLASSES) == (it != NULL));
    if (it) {
        cJSON *pred = cJSON_GetObjectItemCaseSensitive(it, "predicted");
        REQUIRE(cJSON_IsString(pred));
        REQUIRE(strcmp(pred->valuestring, "synthesized") != 0);
        REQUIRE(same(cJSON_GetObjectItemCaseSensitive(root, "realism")->valuedouble,
                     r.realism));
    }
    it = cJSON_GetObjectItemCaseSensitive(root, "attention");
    REQUIRE(!!(rq->want & RG_WANT_ATTENTION) == (it != NULL));
    if (it)
        REQUIRE(cJSON_GetArraySize(it) == T);
    cJSON_Delete(root);
    free(txt);
    /* a request with "samples": that many copies, each with its seed */
    if (rq->samples > 0) {
        rg_reaction rs[PJ_MAX_SAMPLES];
        unsigned long long seeds[PJ_MAX_SAMPLES];
        REQUIRE(rq->samples <= PJ_MAX_SAMPLES && rq->seed <= PJ_MAX_SEED);
        for (i = 0; i < rq->samples; i++) {
            rs[i] = r;
            seeds[i] = rq->seed + (unsigned long long)i;
        }
        txt = pj_encode_react_samples(rq->model, rs, rq->samples, seeds, labels, rq->want, &len);
        REQUIRE(txt != NULL && strlen(txt) == len);
        root = cJSON_ParseWithLength(txt, len);
        REQUIRE(root != NULL);
        it = cJSON_GetObjectItemCaseSensitive(root, "reactions");
        REQUIRE(cJSON_GetArraySize(it) == rq->samples);
        REQUIRE(cJSON_GetObjectItemCaseSensitive(root, "seed")->valuedouble == (double)rq->seed);
        cJSON_Delete(root);
        free(txt);
    }
    free(r.attention);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    pj_limits lim = {1 << 20, FUZZ_FRAMES, 0, 0};
    pj_request rq;
    pj_error e;
    int seeded, i;

    /* the body's length picks seeded -1/0/1 and, sometimes, a coordinate
     * limit, so every input stays a plain body */
    seeded = (int)(size % 3) - 1;
    if (size % 7 == 3)
        lim.max_coord = 100;

    memset(&e, 0, sizeof e);
    if (pj_parse_react_request((const char *)data, size, &lim, &rq, &e) < 0) {
        REQUIRE(rq.root == NULL && rq.actor == NULL);
        check_error(&e);
        pj_request_free(&rq);
        return 0;
    }
    REQUIRE(rq.root != NULL && cJSON_IsObject(rq.root));
    REQUIRE((rq.want & ~(RG_WANT_CLASSES | RG_WANT_ATTENTION)) == 0);
    if (pj_request_decode(&rq, FUZZ_J, seeded, &lim, &e) < 0) {
        REQUIRE(rq.actor == NULL && rq.reactor_start == NULL && rq.frames == 0);
        check_error(&e);
    } else {
        REQUIRE(rq.frames >= 1 && rq.frames <= FUZZ_FRAMES && rq.joints == FUZZ_J);
        REQUIRE(rq.actor != NULL);
        for (i = 0; i < rq.frames * FUZZ_J * 3; i++)
            REQUIRE(isfinite(rq.actor[i]));
        REQUIRE(seeded == -1 || (rq.reactor_start != NULL) == (seeded == 1));
        if (rq.reactor_start)
            for (i = 0; i < FUZZ_J * 3; i++)
                REQUIRE(isfinite(rq.reactor_start[i]));
        check_encode(&rq);
    }
    pj_request_free(&rq);
    return 0;
}
