/* test_proto.c -- the pose / request / response JSON codec (proto/pose_json.h). */
#include <stdarg.h>
#include <float.h>
#include <stdint.h>
#include <stdlib.h>

#include "pose_json.h"
#include "stream_msg.h"
#include "test.h"

#define J8 8

/* ---- helpers ------------------------------------------------------------- */

/* A growable string for building bodies. */
typedef struct sb {
    char *s;
    size_t n, cap;
} sb;

static void sb_add(sb *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void sb_add(sb *b, const char *fmt, ...)
{
    va_list ap;
    int k;
    for (;;) {
        va_start(ap, fmt);
        k = vsnprintf(b->s ? b->s + b->n : NULL, b->s ? b->cap - b->n : 0, fmt, ap);
        va_end(ap);
        if (k < 0)
            abort();
        if (b->s && b->n + (size_t)k < b->cap) {
            b->n += (size_t)k;
            return;
        }
        b->cap = (b->cap + (size_t)k + 1) * 2;
        b->s = realloc(b->s, b->cap);
        if (!b->s)
            abort();
    }
}

/* The value of coordinate (t, j, k) in generated bodies. */
static double coord(int t, int j, int k)
{
    return (t * 0.37 - j * 0.113 + k * 1.0001) * (k == 1 ? -1.0 : 1.0) + 1e-3 * t * j;
}

/* A pose of J joints with coord(t, ., .), written with %.9g. */
static void sb_pose(sb *b, int t, int joints)
{
    int j;
    sb_add(b, "[");
    for (j = 0; j < joints; j++)
        sb_add(b, "%s[%.9g,%.9g,%.9g]", j ? "," : "", coord(t, j, 0), coord(t, j, 1),
               coord(t, j, 2));
    sb_add(b, "]");
}

static void sb_seq(sb *b, int frames, int joints)
{
    int t;
    sb_add(b, "[");
    for (t = 0; t < frames; t++) {
        if (t)
            sb_add(b, ",");
        sb_pose(b, t, joints);
    }
    sb_add(b, "]");
}

/* Both stages; returns 0 or -1 with e filled.  rq is freed. */
static int run_req(const char *body, int joints, int seeded, const pj_limits *lim, pj_error *e)
{
    pj_request rq;
    int rc;
    memset(e, 0, sizeof *e);
    rc = pj_parse_react_request(body, strlen(body), lim, &rq, e);
    if (rc == 0) {
        rc = pj_request_decode(&rq, joints, seeded, lim, e);
        if (rc == 0 && (rq.actor == NULL || rq.frames <= 0))
            rc = -2;
    }
    pj_request_free(&rq);
    return rc;
}

static const pj_limits LIM = {1 << 24, 1024, 0, 0};

/* code_: the rg_status the codec refuses with (RG_EINVAL, RG_ERANGE) */
#define EXPECT_ERR(body, code_, msg)                                                               \
    do {                                                                                           \
        pj_error e_;                                                                               \
        int rc_ = run_req((body), J8, -1, &LIM, &e_);                                              \
        CHECK(rc_ == -1, "rc %d for %s", rc_, (body));                                             \
        CHECK(e_.code == (code_), "code %d for %s", e_.code, (body));                              \
        CHECK(strcmp(e_.message, (msg)) == 0, "message \"%s\", want \"%s\"", e_.message, (msg));   \
    } while (0)

/* ---- request parsing --------------------------------------------------------- */

static void test_valid_round_trip(void)
{
    sb b = {0};
    pj_request rq;
    pj_error e;
    int t, j, k, bad = 0;

    sb_add(&b, "{\"model\":\"hh8\",\"return\":[\"classes\",\"attention\"],\"extra\":{\"x\":[1]},"
               "\"actor\":");
    sb_seq(&b, 5, J8);
    sb_add(&b, ",\"reactor_start\":");
    sb_pose(&b, 7, J8);
    sb_add(&b, "}");

    CHECK(pj_parse_react_request(b.s, b.n, &LIM, &rq, &e) == 0, "%s", e.message);
    CHECK(rq.model && strcmp(rq.model, "hh8") == 0, "model");
    CHECK(rq.want == (RG_WANT_CLASSES | RG_WANT_ATTENTION), "want %d", rq.want);
    CHECK(rq.actor == NULL, "stage 1 decodes nothing");
    CHECK(pj_request_decode(&rq, J8, 1, &LIM, &e) == 0, "%s", e.message);
    CHECK(rq.frames == 5 && rq.joints == J8, "frames %d joints %d", rq.frames, rq.joints);
    CHECK(rq.actor != NULL && rq.reactor_start != NULL, "arrays");
    if (rq.actor && rq.reactor_start) {
        for (t = 0; t < 5; t++)
            for (j = 0; j < J8; j++)
                for (k = 0; k < 3; k++) {
                    char s[32];
                    snprintf(s, sizeof s, "%.9g", coord(t, j, k));
                    if (rq.actor[(t * J8 + j) * 3 + k] != (rg_real)strtod(s, NULL))
                        bad++;
                }
        for (j = 0; j < J8; j++)
            for (k = 0; k < 3; k++) {
                char s[32];
                snprintf(s, sizeof s, "%.9g", coord(7, j, k));
                if (rq.reactor_start[j * 3 + k] != (rg_real)strtod(s, NULL))
                    bad++;
            }
    }
    CHECK(bad == 0, "%d values differ", bad);
    /* decoding again (another model) replaces the arrays */
    CHECK(pj_request_decode(&rq, 4, -1, &LIM, &e) == -1, "J=4 must fail");
    CHECK(strcmp(e.message, "actor[0]: expected 4 joints, got 8") == 0, "%s", e.message);
    CHECK(rq.actor == NULL && rq.reactor_start == NULL, "freed on failure");
    pj_request_free(&rq);
    pj_request_free(&rq);

    /* minimal body: no model, no return; body not NUL-terminated */
    b.n = 0;
    sb_add(&b, "  {\"actor\":");
    sb_seq(&b, 1, J8);
    sb_add(&b, "}\r\n garbage after len");
    CHECK(pj_parse_react_request(b.s, strlen(b.s) - strlen("garbage after len"), NULL, &rq,
                                 &e) == 0,
          "%s", e.message);
    CHECK(rq.model == NULL && rq.want == 0, "defaults");
    CHECK(pj_request_decode(&rq, J8, 0, NULL, &e) == 0, "%s", e.message);
    CHECK(rq.frames == 1 && rq.reactor_start == NULL, "one frame");
    pj_request_free(&rq);

    /* exactly max_frames is fine */
    {
        pj_limits lim = {0, 3, 0, 0};
        b.n = 0;
        sb_add(&b, "{\"actor\":");
        sb_seq(&b, 3, J8);
        sb_add(&b, "}");
        CHECK(run_req(b.s, J8, -1, &lim, &e) == 0, "%s", e.message);
        CHECK(run_req(b.s, J8, 0, &lim, &e) == 0, "%s", e.message);
    }
    free(b.s);
}

static void test_body_errors(void)
{
    pj_error e;
    pj_request rq;
    char big[64];

    EXPECT_ERR("", RG_EINVAL, "body: empty, expected a JSON object");
    EXPECT_ERR(" \n", RG_EINVAL, "body: empty, expected a JSON object");
    EXPECT_ERR("{\"actor\": [}", RG_EINVAL, "body: not valid JSON near byte 11");
    EXPECT_ERR("hello", RG_EINVAL, "body: not valid JSON near byte 0");
    EXPECT_ERR("{} {}", RG_EINVAL, "body: not valid JSON near byte 3");
    EXPECT_ERR("{\"actor\":[]}x", RG_EINVAL, "body: not valid JSON near byte 12");
    EXPECT_ERR("[1,2,3]", RG_EINVAL, "body: expected a JSON object, got a list");
    EXPECT_ERR("\"actor\"", RG_EINVAL, "body: expected a JSON object, got a string");
    EXPECT_ERR("null", RG_EINVAL, "body: expected a JSON object, got null");
    /* NaN and Infinity are not JSON */
    EXPECT_ERR("{\"actor\":[[[NaN,0,0]]]}", RG_EINVAL, "body: not valid JSON near byte 12: NaN and Infinity are not JSON numbers (every number must be finite)");
    EXPECT_ERR("{\"actor\":[[[0,Infinity,0]]]}", RG_EINVAL, "body: not valid JSON near byte 14: NaN and Infinity are not JSON numbers (every number must be finite)");
    EXPECT_ERR("{\"actor\":[[[0,0,-Infinity]]]}", RG_EINVAL, "body: not valid JSON near byte 16: NaN and Infinity are not JSON numbers (every number must be finite)");
    EXPECT_ERR("{\"actor\": info}", RG_EINVAL, "body: not valid JSON near byte 10");
    EXPECT_ERR("{\"actor\":[[[nan,0,0]]]}", RG_EINVAL, "body: not valid JSON near byte 12: NaN and Infinity are not JSON numbers (every number must be finite)");
    /* too big */
    {
        pj_limits lim = {10, 0, 0, 0};
        memset(&e, 0, sizeof e);
        CHECK(pj_parse_react_request("{\"actor\":[[[1,2,3]]]}", 21, &lim, &rq, &e) == -1,
              "too big");
        CHECK(e.code == RG_ERANGE, "%d %s", e.code, e.message);
        CHECK(strcmp(e.message, "body: 21 bytes, more than the limit of 10") == 0, "%s",
              e.message);
        CHECK(rq.root == NULL, "nothing held");
        pj_request_free(&rq);
    }
    /* NULL body */
    CHECK(pj_parse_react_request(NULL, 5, NULL, &rq, &e) == -1, "NULL body");
    /* deep nesting is refused by the parser, not a crash */
    {
        sb b = {0};
        int i;
        sb_add(&b, "{\"actor\":");
        for (i = 0; i < 5000; i++)
            sb_add(&b, "[");
        for (i = 0; i < 5000; i++)
            sb_add(&b, "]");
        sb_add(&b, "}");
        CHECK(run_req(b.s, J8, -1, &LIM, &e) == -1, "deep nesting");
        CHECK(strcmp(e.message, "body: not valid JSON near byte 1008: nested more than 1000 "
                                "levels deep") == 0,
              "%s", e.message);
        free(b.s);
    }
    /* the error offset counts from the start of the body, not a copy */
    snprintf(big, sizeof big, "{\"model\":\"x\",\"actor\":[1,]}");
    EXPECT_ERR(big, RG_EINVAL, "body: not valid JSON near byte 24");
}

static void test_number_errors(void)
{
    sb b = {0};
    pj_error e;

    /* a body with frame 0 joint 1 coordinate 2 replaced */
#define WITH_VALUE(v)                                                                     \
    do {                                                                                  \
        b.n = 0;                                                                          \
        sb_add(&b, "{\"actor\":[[[0,0,0],[0,0," v "],[0,0,0],[0,0,0],[0,0,0],[0,0,0],"     \
                   "[0,0,0],[0,0,0]]]}");                                                 \
    } while (0)
    WITH_VALUE("1e999");
    EXPECT_ERR(b.s, RG_EINVAL, "actor[0][1][2]: not a finite number");
    WITH_VALUE("-1e999");
    EXPECT_ERR(b.s, RG_EINVAL, "actor[0][1][2]: not a finite number");
#ifndef RG_DOUBLE
    WITH_VALUE("1e300"); /* finite double, infinite float */
    EXPECT_ERR(b.s, RG_EINVAL, "actor[0][1][2]: not a finite number");
    WITH_VALUE("3.40282347e+38"); /* FLT_MAX as %.9g writes it: fine */
    CHECK(run_req(b.s, J8, -1, &LIM, &e) == 0, "%s", e.message);
    WITH_VALUE("3.5e38");
    EXPECT_ERR(b.s, RG_EINVAL, "actor[0][1][2]: not a finite number");
#endif
    WITH_VALUE("\"1\"");
    EXPECT_ERR(b.s, RG_EINVAL, "actor[0][1][2]: expected a number, got a string");
    WITH_VALUE("null");
    EXPECT_ERR(b.s, RG_EINVAL, "actor[0][1][2]: expected a number, got null");
    WITH_VALUE("true");
    EXPECT_ERR(b.s, RG_EINVAL, "actor[0][1][2]: expected a number, got a boolean");
    WITH_VALUE("1e-400"); /* underflows to 0: fine */
    CHECK(run_req(b.s, J8, -1, &LIM, &e) == 0, "%s", e.message);
    /* coordinate limit */
    {
        pj_limits lim = {0, 0, 100, 0};
        WITH_VALUE("-150.5");
        CHECK(run_req(b.s, J8, -1, &lim, &e) == -1, "limit");
        CHECK(strcmp(e.message, "actor[0][1][2]: -150.5 is out of range, |x| <= 100") == 0,
              "%s", e.message);
        WITH_VALUE("99.5");
        CHECK(run_req(b.s, J8, -1, &lim, &e) == 0, "%s", e.message);
    }
#undef WITH_VALUE
    free(b.s);
}

static void test_shape_errors(void)
{
    sb b = {0};
    int t;

    /* wrong depth */
    EXPECT_ERR("{\"actor\":[[1,2,3]]}", RG_EINVAL, "actor[0]: expected 8 joints, got 3");
    EXPECT_ERR("{\"actor\":[1,2,3]}", RG_EINVAL,
               "actor[0]: expected a list of 8 joints, got a number");
    EXPECT_ERR("{\"actor\":{\"0\":[]}}", RG_EINVAL,
               "actor: expected a non-empty list of frames, got an object");
    EXPECT_ERR("{\"actor\":\"walk\"}", RG_EINVAL,
               "actor: expected a non-empty list of frames, got a string");
    b.n = 0;
    sb_add(&b, "{\"actor\":[[");
    for (t = 0; t < J8; t++)
        sb_add(&b, "%s[[1,2,3]]", t ? "," : "");
    sb_add(&b, "]]}");
    EXPECT_ERR(b.s, RG_EINVAL, "actor[0][0]: expected 3 numbers, got 1");
    b.n = 0;
    sb_add(&b, "{\"actor\":[[");
    for (t = 0; t < J8; t++)
        sb_add(&b, "%s%s", t ? "," : "", t == 6 ? "7" : "[1,2,3]");
    sb_add(&b, "]]}");
    EXPECT_ERR(b.s, RG_EINVAL, "actor[0][6]: expected a list of 3 numbers, got a number");
    {
        /* one joint per frame, each coordinate a list */
        pj_error e;
        CHECK(run_req("{\"actor\":[[[[1,2,3],[1,2,3],[1,2,3]]]]}", 1, -1, &LIM, &e) == -1,
              "too deep");
        CHECK(strcmp(e.message, "actor[0][0][0]: expected a number, got a list") == 0, "%s",
              e.message);
    }

    /* frame 5 has 7 joints */
    b.n = 0;
    sb_add(&b, "{\"actor\":[");
    for (t = 0; t < 8; t++) {
        if (t)
            sb_add(&b, ",");
        sb_pose(&b, t, t == 5 ? 7 : J8);
    }
    sb_add(&b, "]}");
    EXPECT_ERR(b.s, RG_EINVAL, "actor[5]: expected 8 joints, got 7");

    /* frame 3 joint 2 has 2 numbers */
    b.n = 0;
    sb_add(&b, "{\"actor\":[");
    for (t = 0; t < 5; t++) {
        if (t)
            sb_add(&b, ",");
        if (t == 3)
            sb_add(&b, "[[0,0,0],[0,0,0],[0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0]]");
        else
            sb_pose(&b, t, J8);
    }
    sb_add(&b, "]}");
    EXPECT_ERR(b.s, RG_EINVAL, "actor[3][2]: expected 3 numbers, got 2");

    /* empty and missing */
    EXPECT_ERR("{\"actor\":[]}", RG_EINVAL, "actor: expected a non-empty list of frames");
    EXPECT_ERR("{\"model\":\"hh8\"}", RG_EINVAL,
               "actor: missing, expected a non-empty list of frames");
    EXPECT_ERR("{\"actor\":[[]]}", RG_EINVAL, "actor[0]: expected 8 joints, got 0");

    /* too many frames: 413, checked before anything is decoded */
    b.n = 0;
    sb_add(&b, "{\"actor\":[");
    for (t = 0; t < 5000; t++)
        sb_add(&b, "%s[[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0]]",
               t ? "," : "");
    sb_add(&b, "]}");
    EXPECT_ERR(b.s, RG_ERANGE, "actor: 5000 frames, more than the limit of 1024");
    b.n = 0;
    sb_add(&b, "{\"actor\":[");
    for (t = 0; t < 1025; t++)
        sb_add(&b, "%s\"not even a pose\"", t ? "," : "");
    sb_add(&b, "]}");
    EXPECT_ERR(b.s, RG_ERANGE, "actor: 1025 frames, more than the limit of 1024");

    /* duplicate keys */
    EXPECT_ERR("{\"actor\":[],\"actor\":[]}", RG_EINVAL, "actor: duplicate key");
    EXPECT_ERR("{\"model\":\"a\",\"model\":\"b\",\"actor\":[]}", RG_EINVAL, "model: duplicate key");
    free(b.s);
}

static void test_reactor_start(void)
{
    sb b = {0};
    pj_error e;

#define WITH_START(s)                                                                     \
    do {                                                                                  \
        b.n = 0;                                                                          \
        sb_add(&b, "{\"actor\":");                                                        \
        sb_seq(&b, 2, J8);                                                                \
        sb_add(&b, ",\"reactor_start\":%s}", s);                                          \
    } while (0)
    WITH_START("[[1,2,3],[4,5,6]]");
    EXPECT_ERR(b.s, RG_EINVAL, "reactor_start: expected 8 joints, got 2");
    WITH_START("[[1,2,3],[1,2,3,4],[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3]]");
    EXPECT_ERR(b.s, RG_EINVAL, "reactor_start[1]: expected 3 numbers, got 4");
    WITH_START("[[[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3]]]");
    EXPECT_ERR(b.s, RG_EINVAL, "reactor_start: expected 8 joints, got 1");
    WITH_START("[[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,1e999],[1,2,3]]");
    EXPECT_ERR(b.s, RG_EINVAL, "reactor_start[6][2]: not a finite number");
    WITH_START("{}");
    EXPECT_ERR(b.s, RG_EINVAL, "reactor_start: expected a list of 8 joints, got an object");

    /* required / refused */
    WITH_START("[[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3],[1,2,3]]");
    CHECK(run_req(b.s, J8, 1, &LIM, &e) == 0, "%s", e.message);
    CHECK(run_req(b.s, J8, -1, &LIM, &e) == 0, "%s", e.message);
    CHECK(run_req(b.s, J8, 0, &LIM, &e) == -1, "refused");
    CHECK(strcmp(e.message, "reactor_start: not accepted by this model") == 0, "%s", e.message);
    CHECK(run_req("{\"actor\":[[[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],"
                  "[0,0,0]]]}",
                  J8, 1, &LIM, &e) == -1,
          "required");
    CHECK(strcmp(e.message, "reactor_start: required by this model, a list of 8 joints") == 0,
          "%s", e.message);
#undef WITH_START
    free(b.s);
}

static void test_model_and_return(void)
{
    pj_request rq;
    pj_error e;
    const char *ok = "{\"return\":[\"attention\",\"attention\"],\"actor\":[]}";

    EXPECT_ERR("{\"model\":42,\"actor\":[]}", RG_EINVAL, "model: expected a string");
    EXPECT_ERR("{\"model\":null,\"actor\":[]}", RG_EINVAL, "model: expected a string");
    EXPECT_ERR("{\"model\":[\"hh8\"],\"actor\":[]}", RG_EINVAL, "model: expected a string");
    EXPECT_ERR("{\"return\":[\"classes\",\"foo\"],\"actor\":[]}", RG_EINVAL,
               "return[1]: unknown output \"foo\", expected classes or attention");
    EXPECT_ERR("{\"return\":[\"Classes\"]}", RG_EINVAL,
               "return[0]: unknown output \"Classes\", expected classes or attention");
    EXPECT_ERR("{\"return\":\"classes\"}", RG_EINVAL,
               "return: expected a list of outputs (classes, attention), got a string");
    EXPECT_ERR("{\"return\":[\"classes\",3]}", RG_EINVAL,
               "return[1]: expected a string, got a number");
    /* user text in a message is escaped and cut short */
    EXPECT_ERR("{\"return\":[\"a\\\"b\\n\\u0001\\\\\"]}", RG_EINVAL,
               "return[0]: unknown output \"a\\\"b\\x0a\\x01\\\\\", expected classes or attention");
    EXPECT_ERR("{\"return\":[\"caf\u00e9\",\"x\"]}", RG_EINVAL,
               "return[0]: unknown output \"caf\xc3\xa9\", expected classes or attention");
    EXPECT_ERR("{\"return\":[\"\xff\xc3\"]}", RG_EINVAL,
               "return[0]: unknown output \"\\xff\\xc3\", expected classes or attention");
    EXPECT_ERR("{\"return\":[\"0123456789012345678901234567890123456789abcdefgh\"]}", RG_EINVAL,
               "return[0]: unknown output \"0123456789012345678901234567890123456789...\", "
               "expected classes or attention");

    CHECK(pj_parse_react_request(ok, strlen(ok), NULL, &rq, &e) == 0, "%s", e.message);
    CHECK(rq.want == RG_WANT_ATTENTION, "want %d", rq.want);
    pj_request_free(&rq);
    ok = "{\"return\":[],\"model\":\"\"}";
    CHECK(pj_parse_react_request(ok, strlen(ok), NULL, &rq, &e) == 0, "%s", e.message);
    CHECK(rq.want == 0 && rq.model && rq.model[0] == '\0', "empty return, empty model");
    pj_request_free(&rq);
}

static void test_parse_pose(void)
{
    const char *txt = "{\"a\":[[1,2,3],[4,5,6],[7,8,9.5]],\"b\":[[1,2,3],[4,5,6]],"
                      "\"c\":[[1,2,3],[4,1e999,6],[7,8,9]],\"d\":[[1,2,3],[4,5,6],[7,8]]}";
    cJSON *root = cJSON_Parse(txt);
    rg_real out[9];
    pj_error e;
    int i;

    CHECK(root != NULL, "fixture");
    CHECK(pj_parse_pose(cJSON_GetObjectItem(root, "a"), 3, "pose", out, &e) == 0, "%s",
          e.message);
    for (i = 0; i < 8; i++)
        CHECK(out[i] == i + 1, "out[%d] = %g", i, (double)out[i]);
    CHECK(out[8] == (rg_real)9.5, "out[8]");
    CHECK(pj_parse_pose(cJSON_GetObjectItem(root, "a"), 3, "pose", NULL, &e) == 0,
          "validate only");
    CHECK(pj_parse_pose(cJSON_GetObjectItem(root, "b"), 3, "pose", out, &e) == -1, "b");
    CHECK(strcmp(e.message, "pose: expected 3 joints, got 2") == 0, "%s", e.message);
    CHECK(e.code == RG_EINVAL, "code %d", e.code);
    CHECK(pj_parse_pose(cJSON_GetObjectItem(root, "c"), 3, "pose", out, &e) == -1, "c");
    CHECK(strcmp(e.message, "pose[1][1]: not a finite number") == 0, "%s", e.message);
    CHECK(pj_parse_pose(cJSON_GetObjectItem(root, "d"), 3, "frame.pose", out, &e) == -1, "d");
    CHECK(strcmp(e.message, "frame.pose[2]: expected 3 numbers, got 2") == 0, "%s", e.message);
    CHECK(pj_parse_pose(cJSON_GetObjectItem(root, "missing"), 3, "pose", out, &e) == -1, "NULL");
    CHECK(strcmp(e.message, "pose: expected a list of 3 joints, got nothing") == 0, "%s",
          e.message);
    CHECK(pj_parse_pose(cJSON_GetObjectItem(root, "a"), 0, "pose", out, &e) == -1, "J=0");
    CHECK(e.code == RG_EINTERNAL, "bad J is the caller's fault");
    CHECK(pj_parse_pose(cJSON_GetObjectItem(root, "a"), RG_MAX_JOINTS + 1, "pose", out, &e) ==
              -1,
          "J too big");
    /* NULL pj_error is allowed */
    CHECK(pj_parse_pose(cJSON_GetObjectItem(root, "b"), 3, "pose", out, NULL) == -1, "no e");
    cJSON_Delete(root);
}

static void test_parse_json_generic(void)
{
    cJSON *root;
    pj_error e;
    const char *m = "{\"type\":\"frame\",\"pose\":[]}";
    CHECK(pj_parse_json(m, strlen(m), NULL, &root, &e) == 0, "%s", e.message);
    CHECK(cJSON_IsObject(root), "object");
    cJSON_Delete(root);
    /* a NUL inside the length is not whitespace */
    CHECK(pj_parse_json("{}\0", 3, NULL, &root, &e) == -1 && root == NULL, "NUL");
    CHECK(strcmp(e.message, "body: not valid JSON near byte 2: a control character (byte 0x00) "
                            "between values, where JSON allows only space, tab, CR and LF") == 0,
          "%s", e.message);
    /* what cJSON would read otherwise than other readers: a \u0000 escape
     * (its string would end there), raw control bytes, and the nesting past
     * its limit named as such */
    {
        static const struct {
            const char *body, *want;
        } bad[] = {
            {"{\"model\":\"hh8\\u0000zzz\"}",
             "body: a string holds \\u0000 (a NUL character) near byte 13; no field takes one"},
            {"{\"model\":\"h\x01h8\"}",
             "body: not valid JSON near byte 11: a raw control character (byte 0x01) in a string; "
             "escape it"},
            {"{\x01\"model\":\"hh8\"}",
             "body: not valid JSON near byte 1: a control character (byte 0x01) between values, "
             "where JSON allows only space, tab, CR and LF"},
        };
        for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
            CHECK(pj_parse_json(bad[k].body, strlen(bad[k].body), NULL, &root, &e) == -1 &&
                      root == NULL,
                  "accepted %s", bad[k].body);
            CHECK(strcmp(e.message, bad[k].want) == 0, "%s: %s", bad[k].body, e.message);
        }
        /* an escaped backslash followed by "u0000" is text, not a NUL; other escapes stay */
        const char *ok = "{\"a\":\"x\\\\u0000\",\"b\":\"\\u0041\\t\"}";
        CHECK(pj_parse_json(ok, strlen(ok), NULL, &root, &e) == 0, "%s: %s", ok, e.message);
        if (root) {
            CHECK(strcmp(cJSON_GetObjectItem(root, "a")->valuestring, "x\\u0000") == 0 &&
                      strcmp(cJSON_GetObjectItem(root, "b")->valuestring, "A\t") == 0,
                  "escapes");
            cJSON_Delete(root);
        }
    }
    /* a UTF-8 BOM is refused, by name (JSON text has none; cJSON would
     * skip it, other readers of the same body would not) */
    CHECK(pj_parse_json("\xef\xbb\xbf{}", 5, NULL, &root, &e) == -1 && root == NULL, "BOM");
    CHECK(strcmp(e.message,
                 "body: starts with a UTF-8 byte order mark (send the JSON without one)") == 0,
          "%s", e.message);
    /* the value count is checked before any tree is built */
    pj_limits few = {0, 0, 0, 5};
    CHECK(pj_parse_json("{\"a\": [1, 2, 3]}", 16, &few, &root, &e) == 0, "5 values: %s",
          e.message);
    cJSON_Delete(root);
    CHECK(pj_parse_json("{\"a\": [1, 2, 3, 4]}", 19, &few, &root, &e) == -1 && e.code == RG_ERANGE,
          "6 values");
    CHECK(strncmp(e.message, "body: more than 5 JSON values", 29) == 0, "%s", e.message);
    CHECK(pj_parse_json("{\"a\": \"[,,,,,\\\",,,\"}", 20, &few, &root, &e) == 0,
          "commas in a string: %s", e.message);
    cJSON_Delete(root);
}

/* ---- encoding ------------------------------------------------------------------ */

static int same_real(double parsed, rg_real want)
{
    return (rg_real)parsed == want && signbit((rg_real)parsed) == signbit(want);
}

static void test_encode_response(void)
{
    enum { T = 6, J = 8, NL = 4 };
    const char *labels[NL] = {"waving", "punch \"hard\"", "hugging", "synthesized"};
    rg_real reaction[T * J * 3], probs[NL], att[T * T];
    rg_reaction r;
    char *txt;
    size_t len;
    cJSON *root, *it, *row, *cell;
    int i, t, s, bad = 0;

    for (i = 0; i < T * J * 3; i++)
        reaction[i] = (rg_real)(sin(i * 0.7) * pow(10.0, (i % 13) - 6));
    reaction[5] = (rg_real)-0.0;
    reaction[6] = (rg_real)0.1;
    reaction[7] = (rg_real)FLT_MAX;
    reaction[8] = (rg_real)FLT_MIN;
    probs[0] = (rg_real)0.1;
    probs[1] = (rg_real)0.3;
    probs[2] = (rg_real)0.2;
    probs[3] = (rg_real)0.4; /* synthesized is the most probable: never predicted */
    for (t = 0; t < T; t++)
        for (s = 0; s < T; s++)
            att[t * T + s] = (rg_real)(s <= t ? 1.0 / (t + 1) : 0.0);
    memset(&r, 0, sizeof r);
    r.frames = T;
    r.joints = J;
    r.n_labels = NL;
    r.reaction = reaction;
    r.probabilities = probs;
    r.realism = (rg_real)0.93;
    r.attention = att;

    txt = pj_encode_react_response("hh8", &r, labels, RG_WANT_CLASSES | RG_WANT_ATTENTION, &len);
    CHECK(txt != NULL && strlen(txt) == len, "text");
    if (!txt)
        return;
    CHECK(strncmp(txt, "{\"model\":\"hh8\",\"frames\":6,\"joints\":8,\"reaction\":[[[", 50) == 0,
          "%.60s", txt);
    CHECK(strstr(txt, "nan") == NULL && strstr(txt, "inf") == NULL, "finite");
    root = cJSON_ParseWithLength(txt, len);
    CHECK(root != NULL, "response is JSON: %.200s", txt);
    if (!root) {
        free(txt);
        return;
    }
    /* key order */
    {
        const char *order[] = {"model", "frames", "joints", "reaction", "classes", "realism",
                               "attention"};
        i = 0;
        cJSON_ArrayForEach(it, root) {
            CHECK(i < 7 && strcmp(it->string, order[i]) == 0, "key %d %s", i, it->string);
            i++;
        }
        CHECK(i == 7, "%d keys", i);
    }
    CHECK(strcmp(cJSON_GetObjectItem(root, "model")->valuestring, "hh8") == 0, "model");
    CHECK(cJSON_GetObjectItem(root, "frames")->valueint == T, "frames");
    CHECK(cJSON_GetObjectItem(root, "joints")->valueint == J, "joints");
    it = cJSON_GetObjectItem(root, "reaction");
    CHECK(cJSON_GetArraySize(it) == T, "T");
    for (t = 0; t < T; t++) {
        const cJSON *pose = cJSON_GetArrayItem(it, t);
        CHECK(cJSON_GetArraySize(pose) == J, "J");
        for (i = 0; i < J; i++) {
            const cJSON *xyz = cJSON_GetArrayItem(pose, i);
            int k;
            CHECK(cJSON_GetArraySize(xyz) == 3, "3");
            for (k = 0; k < 3; k++)
                if (!same_real(cJSON_GetArrayItem(xyz, k)->valuedouble,
                               reaction[(t * J + i) * 3 + k]))
                    bad++;
        }
    }
    CHECK(bad == 0, "%d reaction values differ", bad);
    {
        cJSON *cl = cJSON_GetObjectItem(root, "classes");
        cJSON *lab = cJSON_GetObjectItem(cl, "labels");
        cJSON *pr = cJSON_GetObjectItem(cl, "probabilities");
        cJSON *pred = cJSON_GetObjectItem(cl, "predicted");
        CHECK(cJSON_GetArraySize(lab) == NL && cJSON_GetArraySize(pr) == NL, "N+1");
        for (i = 0; i < NL; i++) {
            CHECK(strcmp(cJSON_GetArrayItem(lab, i)->valuestring, labels[i]) == 0, "label %d",
                  i);
            CHECK(same_real(cJSON_GetArrayItem(pr, i)->valuedouble, probs[i]), "prob %d", i);
        }
        CHECK(cJSON_IsString(pred) && strcmp(pred->valuestring, "punch \"hard\"") == 0,
              "predicted %s", pred ? pred->valuestring : "(none)");
        CHECK(same_real(cJSON_GetObjectItem(root, "realism")->valuedouble, r.realism), "realism");
    }
    it = cJSON_GetObjectItem(root, "attention");
    CHECK(cJSON_GetArraySize(it) == T, "attention rows");
    bad = 0;
    t = 0;
    cJSON_ArrayForEach(row, it) {
        CHECK(cJSON_GetArraySize(row) == T, "attention row %d", t);
        s = 0;
        cJSON_ArrayForEach(cell, row) {
            if (!same_real(cell->valuedouble, att[t * T + s]))
                bad++;
            s++;
        }
        t++;
    }
    CHECK(bad == 0, "%d attention values differ", bad);
    cJSON_Delete(root);
    free(txt);

    /* want = 0: no classes, realism or attention */
    txt = pj_encode_react_response("hh8", &r, labels, 0, &len);
    CHECK(txt && !strstr(txt, "classes") && !strstr(txt, "realism") && !strstr(txt, "attention"),
          "want 0");
    free(txt);
    txt = pj_encode_react_response("hh8", &r, labels, RG_WANT_ATTENTION, &len);
    CHECK(txt && !strstr(txt, "classes") && !strstr(txt, "realism") && strstr(txt, "attention"),
          "want attention");
    free(txt);
    txt = pj_encode_react_response("hh8", &r, labels, RG_WANT_CLASSES, &len);
    CHECK(txt && strstr(txt, "\"classes\"") && strstr(txt, "\"realism\":") &&
              !strstr(txt, "attention"),
          "want classes: %s", txt ? txt : "(null)");
    if (txt && strstr(txt, "\"realism\":")) {
        char *end = NULL;
        double v = strtod(strstr(txt, "\"realism\":") + 10, &end);
        CHECK(same_real(v, r.realism) && strcmp(end, "}") == 0, "realism last: %s", end);
    }
#ifndef RG_DOUBLE
    CHECK(txt && strstr(txt, "\"realism\":0.930000007}"), "realism as %%.9g");
#endif
    free(txt);

    /* non-finite numbers become null; predicted skips them */
    probs[1] = (rg_real)NAN;
    reaction[0] = (rg_real)INFINITY;
    txt = pj_encode_react_response(NULL, &r, labels, RG_WANT_CLASSES, &len);
    CHECK(txt && strncmp(txt, "{\"model\":null,\"frames\":6,\"joints\":8,\"reaction\":[[[null,", 55) == 0,
          "%.60s", txt ? txt : "(null)");
    root = txt ? cJSON_Parse(txt) : NULL;
    CHECK(root != NULL, "still JSON");
    if (root) {
        cJSON *cl = cJSON_GetObjectItem(root, "classes");
        CHECK(cJSON_IsNull(cJSON_GetArrayItem(cJSON_GetObjectItem(cl, "probabilities"), 1)),
              "null prob");
        CHECK(strcmp(cJSON_GetObjectItem(cl, "predicted")->valuestring, "hugging") == 0,
              "predicted skips NaN");
    }
    cJSON_Delete(root);
    free(txt);

    /* a single real class, and no real class at all */
    {
        rg_reaction r1 = r;
        const char *l1[2] = {"only", "synthesized"};
        probs[0] = (rg_real)0.01;
        r1.n_labels = 2;
        txt = pj_encode_react_response("m", &r1, l1, RG_WANT_CLASSES, &len);
        CHECK(txt && strstr(txt, "\"predicted\":\"only\""), "one class");
        free(txt);
        r1.n_labels = 1;
        txt = pj_encode_react_response("m", &r1, l1 + 1, RG_WANT_CLASSES, &len);
        CHECK(txt && strstr(txt, "\"predicted\":null"), "no class");
        free(txt);
        r1.frames = 0;
        r1.reaction = NULL;
        txt = pj_encode_react_response("m", &r1, l1, 0, &len);
        CHECK(txt && strcmp(txt, "{\"model\":\"m\",\"frames\":0,\"joints\":8,\"reaction\":[]}") == 0,
              "%s", txt ? txt : "(null)");
        free(txt);
        CHECK(pj_encode_react_response("m", NULL, l1, 0, &len) == NULL, "NULL r");
    }
}

static void test_encode_error(void)
{
    size_t len;
    char *txt = pj_encode_error(400, "invalid_request", "actor[3][2]: expected 3 numbers, got 2",
                                &len);
    const char *want = "{\"error\":{\"code\":400,\"type\":\"invalid_request\",\"message\":"
                       "\"actor[3][2]: expected 3 numbers, got 2\"}}";
    cJSON *root;
    CHECK(txt && strcmp(txt, want) == 0 && len == strlen(want), "%s", txt ? txt : "(null)");
    free(txt);

    txt = pj_encode_error(404, "not_found", "model \"a\\b\"\n\t\x01\x1f caf\xc3\xa9 \xff\xc3 end",
                          &len);
    want = "{\"error\":{\"code\":404,\"type\":\"not_found\",\"message\":"
           "\"model \\\"a\\\\b\\\"\\n\\t\\u0001\\u001f caf\xc3\xa9 \\ufffd\\ufffd end\"}}";
    CHECK(txt && strcmp(txt, want) == 0, "%s", txt ? txt : "(null)");
    root = txt ? cJSON_Parse(txt) : NULL;
    CHECK(root != NULL, "escaped error is JSON");
    if (root) {
        cJSON *er = cJSON_GetObjectItem(root, "error");
        CHECK(cJSON_GetObjectItem(er, "code")->valueint == 404, "code");
        CHECK(strcmp(cJSON_GetObjectItem(er, "message")->valuestring,
                     "model \"a\\b\"\n\t\x01\x1f caf\xc3\xa9 \xef\xbf\xbd\xef\xbf\xbd end") == 0,
              "message round trip");
    }
    cJSON_Delete(root);
    free(txt);

    /* overlong, surrogate and out-of-range UTF-8 are replaced */
    txt = pj_encode_error(400, "t", "\xc0\xaf|\xed\xa0\x80|\xf4\x90\x80\x80|\xf0\x9f\x98\x80", &len);
    CHECK(txt && strstr(txt, "\"\\ufffd\\ufffd|\\ufffd\\ufffd\\ufffd|\\ufffd\\ufffd\\ufffd\\ufffd|"
                             "\xf0\x9f\x98\x80\"") != NULL,
          "%s", txt ? txt : "(null)");
    free(txt);

    /* a sequence cut short by the end of the string */
    txt = pj_encode_error(400, "t", "ab\xe2\x82", &len);
    CHECK(txt && strstr(txt, "\"ab\\ufffd\\ufffd\"") != NULL, "%s", txt ? txt : "(null)");
    free(txt);

    /* a pj_error: the code and the message, formatted once */
    {
        pj_error e;
        CHECK(pj_fail(&e, RG_ERANGE, "actor: %d frames, more than the limit of %d", 5000, 1024) ==
                      -1 &&
                  e.code == RG_ERANGE &&
                  strcmp(e.message, "actor: 5000 frames, more than the limit of 1024") == 0,
              "%d %s", e.code, e.message);
        CHECK(pj_bad(&e, "x") == -1 && e.code == RG_EINVAL, "%d", e.code);
        CHECK(pj_fail(NULL, RG_EINVAL, "no error struct") == -1, "NULL e");
    }
}

#ifndef RG_DOUBLE
static uint32_t xs32(uint32_t *s)
{
    uint32_t x = *s;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    return *s = x;
}

/* The float appender: exact round trip, %.9g-style text. */
static void test_float_format(void)
{
    static const float fixed[] = {0.0f, 1.0f, -1.0f, 0.1f, 0.5f, 1e-5f, 1e-4f, 0.00012345f,
                                  123456789.0f, 999999999.0f, 1e9f, 1e10f, 12345.678f,
                                  FLT_MAX, -FLT_MAX, FLT_MIN, 1.4e-45f, 3e-40f, 100.0f,
                                  0.3f, 2.5f, 1234567.0f, 16777216.0f, 9.99999999e-5f};
    uint32_t seed = 12345;
    int i, bad = 0, differ = 0;
    pj_buf b;

    for (i = 0; i < (int)(sizeof fixed / sizeof fixed[0]); i++) {
        char want[40];
        pj_buf_init(&b);
        pj_buf_real(&b, fixed[i]);
        pj_buf_char(&b, 0);
        snprintf(want, sizeof want, "%.9g", (double)fixed[i]);
        CHECK(b.data && strcmp(b.data, want) == 0, "%s vs %%.9g %s", b.data, want);
        pj_buf_free(&b);
    }
    pj_buf_init(&b);
    pj_buf_real(&b, -0.0f);
    pj_buf_char(&b, 0);
    CHECK(strcmp(b.data, "-0") == 0, "-0: %s", b.data);
    pj_buf_free(&b);

    /* random bit patterns over the whole range, and over poses' range */
    pj_buf_init(&b);
    for (i = 0; i < 400000; i++) {
        uint32_t u = xs32(&seed);
        float f;
        char want[40];
        if (i & 1)
            u = (u & 0x807fffffu) | ((0x70u + (u >> 23) % 24u) << 23); /* ~1e-5 .. 1e3 */
        memcpy(&f, &u, sizeof f);
        if (!isfinite(f))
            continue;
        b.len = 0;
        pj_buf_real(&b, f);
        pj_buf_char(&b, 0);
        if (strtof(b.data, NULL) != f)
            bad++;
        snprintf(want, sizeof want, "%.9g", (double)f);
        if (strcmp(want, b.data) != 0)
            differ++;
    }
    pj_buf_free(&b);
    CHECK(bad == 0, "%d floats do not round trip", bad);
    /* near (not at) a tie the last digit may differ from glibc: ~1 in 4e7 */
    CHECK(differ <= 2, "%d floats differ from %%.9g", differ);
}
#endif

static void test_buf(void)
{
    pj_buf b;
    char *p;
    size_t len;
    int i;
    pj_buf_init(&b);
    pj_buf_int(&b, 0);
    pj_buf_char(&b, ',');
    pj_buf_int(&b, -9223372036854775807LL - 1);
    pj_buf_char(&b, ',');
    pj_buf_double(&b, 30.0);
    pj_buf_char(&b, ',');
    pj_buf_double(&b, NAN);
    for (i = 0; i < 1000; i++)
        pj_buf_puts(&b, ",xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx");
    p = pj_buf_finish(&b, &len);
    CHECK(p && len == strlen(p), "finish");
    CHECK(p && strncmp(p, "0,-9223372036854775808,30,null,xx", 33) == 0, "%.40s", p);
    CHECK(b.data == NULL, "ownership moved");
    free(p);
}


/* "samples" and "seed": parsed, bounded, named when wrong; the samples
 * encoder writes every reaction with its seed; a stream start's "seed". */
static void test_samples_and_seed(void)
{
    pj_request rq;
    pj_error e;
    const char *ok = "{\"actor\":[[[0,1,0]]],\"samples\":4,\"seed\":9007199254740991}";
    CHECK(pj_parse_react_request(ok, strlen(ok), &LIM, &rq, &e) == 0, "%s", e.message);
    CHECK(rq.samples == 4, "samples %d", rq.samples);
    CHECK(rq.seed == 9007199254740991ULL, "seed %llu", rq.seed);
    pj_request_free(&rq);
    const char *none = "{\"actor\":[[[0,1,0]]]}";
    CHECK(pj_parse_react_request(none, strlen(none), &LIM, &rq, &e) == 0, "%s", e.message);
    CHECK(rq.samples == 0 && rq.seed == 0, "defaults: samples %d seed %llu", rq.samples, rq.seed);
    pj_request_free(&rq);
    static const struct {
        const char *body, *msg;
    } bad[] = {
        {"{\"samples\":0}", "samples: expected an integer from 1 to 16, got 0"},
        {"{\"samples\":2.5}", "samples: expected an integer from 1 to 16, got 2.5"},
        {"{\"samples\":\"3\"}", "samples: expected an integer from 1 to 16, got a string"},
        {"{\"samples\":17}", "samples: 17 is more than the limit of 16 reactions a request"},
        {"{\"samples\":1e300}", "samples: 1e+300 is more than the limit of 16 reactions a request"},
        {"{\"samples\":1,\"samples\":2}", "samples: duplicate key"},
        {"{\"seed\":-1}", "seed: expected an integer from 0 to 9007199254740991, got -1"},
        {"{\"seed\":1.5}", "seed: expected an integer from 0 to 9007199254740991, got 1.5"},
        {"{\"seed\":9007199254740992}", "seed: expected an integer from 0 to 9007199254740991, got 9007199254740992"},
        {"{\"seed\":null}", "seed: expected an integer from 0 to 9007199254740991, got null"},
        {"{\"seed\":1,\"seed\":1}", "seed: duplicate key"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        int rc = pj_parse_react_request(bad[i].body, strlen(bad[i].body), &LIM, &rq, &e);
        CHECK(rc == -1 && e.code == RG_EINVAL, "%s: rc %d code %d", bad[i].body, rc, e.code);
        CHECK(rc == 0 || strcmp(e.message, bad[i].msg) == 0, "%s: \"%s\", want \"%s\"",
              bad[i].body, e.message, bad[i].msg);
        CHECK(rq.root == NULL, "nothing held");
        pj_request_free(&rq);
    }

    enum { T = 2, J = 1, NL = 2 };
    const char *labels[NL] = {"waving", "synthesized"};
    rg_real pose[2][T * J * 3] = {{1, 2, 3, 4, 5, 6}, {-1, -2, -3, -4, -5, -6}};
    rg_real probs[NL] = {(rg_real)0.75, (rg_real)0.25};
    rg_reaction r[2];
    memset(r, 0, sizeof r);
    for (int i = 0; i < 2; i++) {
        r[i].frames = T;
        r[i].joints = J;
        r[i].n_labels = NL;
        r[i].reaction = pose[i];
        r[i].probabilities = probs;
        r[i].realism = (rg_real)0.5;
    }
    unsigned long long seeds[2] = {7, 8};
    size_t len;
    char *txt = pj_encode_react_samples("m", r, 2, seeds, labels, RG_WANT_CLASSES, &len);
    const char *want =
        "{\"model\":\"m\",\"frames\":2,\"joints\":1,\"samples\":2,\"seed\":7,\"reactions\":["
        "{\"seed\":7,\"reaction\":[[[1,2,3]],[[4,5,6]]],\"classes\":{\"labels\":[\"waving\","
        "\"synthesized\"],\"probabilities\":[0.75,0.25],\"predicted\":\"waving\"},"
        "\"realism\":0.5},"
        "{\"seed\":8,\"reaction\":[[[-1,-2,-3]],[[-4,-5,-6]]],\"classes\":{\"labels\":[\"waving\","
        "\"synthesized\"],\"probabilities\":[0.75,0.25],\"predicted\":\"waving\"},"
        "\"realism\":0.5}]}";
    CHECK(txt && strcmp(txt, want) == 0 && len == strlen(want), "%s", txt ? txt : "(null)");
    free(txt);
    /* without classes asked for, none are written */
    txt = pj_encode_react_samples("m", r, 1, seeds, labels, 0, &len);
    CHECK(txt && strcmp(txt, "{\"model\":\"m\",\"frames\":2,\"joints\":1,\"samples\":1,\"seed\":7,"
                             "\"reactions\":[{\"seed\":7,\"reaction\":[[[1,2,3]],[[4,5,6]]]}]}") == 0,
          "%s", txt ? txt : "(null)");
    free(txt);
    r[1].frames = 1; /* samples of one request have one length */
    CHECK(pj_encode_react_samples("m", r, 2, seeds, labels, 0, &len) == NULL, "mixed lengths");
    CHECK(pj_encode_react_samples("m", r, 0, seeds, labels, 0, &len) == NULL, "no samples");

    /* the stream's start message and its ready answer */
    sm_msg m;
    sm_start st;
    const char *start = "{\"type\":\"start\",\"seed\":42,\"units\":\"cm\"}";
    CHECK(sm_parse(start, strlen(start), 4096, &m, &e) == 0, "%s", e.message);
    CHECK(sm_parse_start(&m, &st, &e) == 0 && st.seed == 42 && st.scale == 0.01,
          "%s seed %llu scale %g", e.message, st.seed, st.scale);
    sm_msg_free(&m);
    const char *bad_start = "{\"type\":\"start\",\"seed\":\"x\"}";
    CHECK(sm_parse(bad_start, strlen(bad_start), 4096, &m, &e) == 0, "%s", e.message);
    CHECK(sm_parse_start(&m, &st, &e) == -1 &&
              strcmp(e.message, "seed: expected an integer from 0 to 9007199254740991, got a string") == 0,
          "%s", e.message);
    sm_msg_free(&m);
    txt = sm_encode_ready("s1", "m", 8, 30, 1024, 0, 8, 42, "mm", &len);
    CHECK(txt && strcmp(txt, "{\"type\":\"ready\",\"session\":\"s1\",\"model\":\"m\",\"joints\":8,"
                             "\"fps\":30,\"max_frames\":1024,\"encoding\":\"json\",\"noise\":8,"
                             "\"seed\":42,\"units\":\"mm\"}") == 0,
          "%s", txt ? txt : "(null)");
    free(txt);
}

/* "units" and the scale check: millimetres and centimetres named, metres
 * and a scaled request accepted, the scale applied and undone. */
static void test_units_and_scale(void)
{
    const rg_skeleton *sk = rg_skeleton_builtin("hh8");
    pj_request rq;
    pj_error e;
    rg_real pose[8 * 3];
    /* a standing hh8 in metres: torso, head, shoulders, elbows, hands */
    static const double m[8][3] = {{0, 1.2, 0},     {0, 1.65, 0},     {0.18, 1.45, 0},
                                   {-0.18, 1.45, 0}, {0.25, 1.2, 0.1}, {-0.25, 1.2, 0.1},
                                   {0.3, 1.0, 0.3},  {-0.3, 1.0, 0.3}};
    for (int j = 0; j < 8; j++)
        for (int k = 0; k < 3; k++)
            pose[j * 3 + k] = (rg_real)m[j][k];
    CHECK(sk != NULL && pj_check_scale(pose, sk, "actor", 1, &e) == 0, "metres: %s", e.message);
    for (int i = 0; i < 24; i++)
        pose[i] *= 1000;
    CHECK(pj_check_scale(pose, sk, "actor", 1, &e) == -1 && e.code == RG_EINVAL, "mm accepted");
    CHECK(strstr(e.message, "actor: bone lengths look like millimetres (median ") == e.message &&
              strstr(e.message, "send \"units\": \"mm\" or divide by 1000") != NULL,
          "%s", e.message);
    for (int i = 0; i < 24; i++)
        pose[i] /= 10;
    CHECK(pj_check_scale(pose, sk, "pose", 0, &e) == -1 &&
              strstr(e.message, "pose: bone lengths look like centimetres") == e.message &&
              strstr(e.message, "metres: divide by 100") != NULL,
          "%s", e.message);
    CHECK(pj_check_scale(NULL, sk, "reactor_start", 1, &e) == 0, "absent is fine");

    /* the same pose in millimetres with "units": "mm" decodes to metres */
    char body[1024];
    size_t n = (size_t)snprintf(body, sizeof body, "{\"units\":\"mm\",\"actor\":[[");
    for (int j = 0; j < 8; j++)
        n += (size_t)snprintf(body + n, sizeof body - n, "%s[%g,%g,%g]", j ? "," : "",
                              m[j][0] * 1000, m[j][1] * 1000, m[j][2] * 1000);
    n += (size_t)snprintf(body + n, sizeof body - n, "]]}");
    pj_limits lim = {1 << 20, 16, 10, 0}; /* |x| <= 10 m, so 1650 mm passes */
    CHECK(pj_parse_react_request(body, n, &lim, &rq, &e) == 0, "%s", e.message);
    CHECK(rq.scale == 0.001, "scale %g", rq.scale);
    CHECK(pj_request_decode(&rq, 8, 0, &lim, &e) == 0, "%s", e.message);
    int bad = 0;
    for (int i = 0; rq.actor && i < 24; i++)
        bad += fabs(rq.actor[i] - m[i / 3][i % 3]) > 1e-6;
    CHECK(bad == 0, "%d values not in metres", bad);
    CHECK(rq.actor && pj_check_scale(rq.actor, sk, "actor", 1, &e) == 0, "%s", e.message);
    rg_reaction r = {.frames = 1, .joints = 8, .reaction = rq.actor};
    pj_unscale_reaction(&r, rq.scale);
    CHECK(fabs(rq.actor[4] - 1650) < 1e-3, "back in mm: %g", (double)rq.actor[4]);
    pj_request_free(&rq);
    CHECK(strcmp(pj_units_name(0.01), "cm") == 0 && strcmp(pj_units_name(1), "m") == 0, "names");

    static const struct {
        const char *body, *msg;
    } badu[] = {
        {"{\"units\":\"km\"}", "units: expected \"m\", \"cm\" or \"mm\", got \"km\""},
        {"{\"units\":1000}", "units: expected \"m\", \"cm\" or \"mm\", got a number"},
        {"{\"units\":\"m\",\"units\":\"m\"}", "units: duplicate key"},
    };
    for (size_t i = 0; i < sizeof badu / sizeof badu[0]; i++) {
        int rc = pj_parse_react_request(badu[i].body, strlen(badu[i].body), &LIM, &rq, &e);
        CHECK(rc == -1 && strcmp(e.message, badu[i].msg) == 0, "%s: \"%s\"", badu[i].body,
              e.message);
        pj_request_free(&rq);
    }
}

int main(void)
{
    RUN(test_valid_round_trip);
    RUN(test_body_errors);
    RUN(test_number_errors);
    RUN(test_shape_errors);
    RUN(test_reactor_start);
    RUN(test_model_and_return);
    RUN(test_parse_pose);
    RUN(test_parse_json_generic);
    RUN(test_encode_response);
    RUN(test_encode_error);
    RUN(test_samples_and_seed);
    RUN(test_units_and_scale);
#ifndef RG_DOUBLE
    RUN(test_float_format);
#endif
    RUN(test_buf);
    TEST_END();
}
