/* test_kserve.c -- the KServe v2 infer codec (proto/kserve.h). */
#include <stdlib.h>
#include <string.h>

#include "kserve.h"
#include "test.h"

/* Parse and decode body against J = 2 (a tiny skeleton keeps bodies short). */
static int decode(const char *body, int seeded, int max_frames, ks_request *rq, pj_error *e)
{
    pj_limits lim = {1 << 20, max_frames, 0, 0};
    memset(e, 0, sizeof *e);
    if (ks_parse_infer(body, strlen(body), &lim, rq, e) < 0)
        return -1;
    return ks_request_decode(rq, 2, seeded, &lim, e);
}

/* code: the rg_status the codec refuses with (RG_EINVAL, RG_ERANGE) */
static void expect_error(const char *body, int seeded, int code, const char *message)
{
    ks_request rq;
    pj_error e;
    int rc = decode(body, seeded, 10, &rq, &e);
    CHECK(rc < 0, "accepted %s", body);
    CHECK(e.code == code, "%s: code %d, expected %d", body, e.code, code);
    CHECK(strcmp(e.message, message) == 0, "%s:\n    got  %s\n    want %s", body, e.message,
          message);
    CHECK(rq.actor == NULL && rq.reactor_start == NULL, "arrays left behind");
    ks_request_free(&rq);
}

#define ACTOR_FLAT                                                                        \
    "{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[2,2,3],"                       \
    "\"data\":[1,2,3,4,5,6,7,8,9,10,11,12]}"
#define ACTOR_NESTED                                                                      \
    "{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[2,2,3],"                       \
    "\"data\":[[[1,2,3],[4,5,6]],[[7,8,9],[10,11,12]]]}"

static void test_flat_and_nested(void)
{
    const char *bodies[2] = {"{\"id\":\"a1\",\"inputs\":[" ACTOR_FLAT "]}",
                             "{\"inputs\":[" ACTOR_NESTED "]}"};
    for (int b = 0; b < 2; b++) {
        ks_request rq;
        pj_error e;
        CHECK(decode(bodies[b], 0, 10, &rq, &e) == 0, "%s", e.message);
        CHECK(rq.frames == 2 && rq.joints == 2, "frames %d joints %d", rq.frames, rq.joints);
        for (int i = 0; rq.actor && i < 12; i++)
            CHECK(rq.actor[i] == (rg_real)(i + 1), "actor[%d] = %g", i, (double)rq.actor[i]);
        CHECK(rq.n_outputs == KS_N_OUTPUTS, "%d outputs", rq.n_outputs);
        CHECK(ks_want(&rq) == (RG_WANT_CLASSES | RG_WANT_ATTENTION), "want %d", ks_want(&rq));
        CHECK(b == 0 ? rq.id && strcmp(rq.id, "a1") == 0 : rq.id == NULL, "id");
        ks_request_free(&rq);
    }
}

static void test_outputs(void)
{
    ks_request rq;
    pj_error e;
    CHECK(decode("{\"inputs\":[" ACTOR_FLAT "],\"outputs\":[{\"name\":\"attention\"},"
                 "{\"name\":\"reaction\"},{\"name\":\"attention\"}]}",
                 0, 10, &rq, &e) == 0,
          "%s", e.message);
    CHECK(rq.n_outputs == 2 && rq.outputs[0] == KS_OUT_ATTENTION &&
              rq.outputs[1] == KS_OUT_REACTION,
          "outputs");
    CHECK(ks_want(&rq) == RG_WANT_ATTENTION, "want %d", ks_want(&rq));

    /* encode a fake reaction and read it back */
    rg_real att[4] = {0.25f, 0.75f, 1, 0};
    rg_reaction r = {2, 2, 3, rq.actor, NULL, 0, att};
    size_t len;
    char *txt = ks_encode_infer_response("m", "3", &rq, &r, 1, &len);
    CHECK(txt != NULL && strlen(txt) == len, "encode");
    if (txt)
        CHECK(strcmp(txt, "{\"model_name\":\"m\",\"model_version\":\"3\",\"outputs\":["
                          "{\"name\":\"attention\",\"datatype\":\"FP32\",\"shape\":[2,2],"
                          "\"data\":[0.25,0.75,1,0]},"
                          "{\"name\":\"reaction\",\"datatype\":\"FP32\",\"shape\":[2,2,3],"
                          "\"data\":[1,2,3,4,5,6,7,8,9,10,11,12]}]}") == 0,
              "%s", txt);
    free(txt);
    /* asking for probabilities the reaction lacks fails rather than lies */
    rq.outputs[0] = KS_OUT_PROBABILITIES;
    CHECK(ks_encode_infer_response("m", "3", &rq, &r, 1, &len) == NULL, "encoded missing output");
    ks_request_free(&rq);
}

static void test_reactor_start(void)
{
    const char *rs = "{\"name\":\"reactor_start\",\"datatype\":\"FP32\",\"shape\":[2,3],"
                     "\"data\":[[0,1,2],[3,4,5]]}";
    char body[512];
    ks_request rq;
    pj_error e;
    snprintf(body, sizeof body, "{\"inputs\":[%s,%s]}", rs, ACTOR_FLAT);
    CHECK(decode(body, 1, 10, &rq, &e) == 0, "%s", e.message);
    CHECK(rq.reactor_start && rq.reactor_start[5] == 5, "reactor_start");
    ks_request_free(&rq);
    expect_error(body, 0, RG_EINVAL, "inputs[0]: \"reactor_start\" is not accepted by this model");
    expect_error("{\"inputs\":[" ACTOR_FLAT "]}", 1, RG_EINVAL,
                 "inputs: \"reactor_start\" [2, 3] is required by this model");
}

static void test_errors(void)
{
    expect_error("", 0, RG_EINVAL, "body: empty, expected a JSON object");
    expect_error("[]", 0, RG_EINVAL, "body: expected a JSON object, got a list");
    expect_error("{}", 0, RG_EINVAL, "inputs: missing, expected a list of tensors");
    expect_error("{\"inputs\":{}}", 0, RG_EINVAL,
                 "inputs: expected a list of tensors, got an object");
    expect_error("{\"inputs\":[]}", 0, RG_EINVAL, "inputs: missing the \"actor\" tensor");
    expect_error("{\"inputs\":[1]}", 0, RG_EINVAL, "inputs[0]: expected an object, got a number");
    expect_error("{\"id\":5,\"inputs\":[]}", 0, RG_EINVAL, "id: expected a string, got a number");
    expect_error("{\"inputs\":[],\"inputs\":[]}", 0, RG_EINVAL, "inputs: duplicate key");
    expect_error("{\"inputs\":[{\"name\":\"actor\"}]}", 0, RG_EINVAL,
                 "inputs[0].datatype: expected \"FP32\", got nothing");
    expect_error("{\"inputs\":[" ACTOR_FLAT "," ACTOR_FLAT "]}", 0, RG_EINVAL,
                 "inputs[1].name: duplicate input \"actor\"");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[2,3,3],"
                 "\"data\":[]}]}",
                 0, RG_EINVAL, "inputs[0].shape: expected [T, 2, 3] or [N, T, 2, 3], got [2, 3, 3]");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[1.5,2,3],"
                 "\"data\":[]}]}",
                 0, RG_EINVAL, "inputs[0].shape[0]: expected an integer >= 0, got 1.5");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[-1,2,3],"
                 "\"data\":[]}]}",
                 0, RG_EINVAL, "inputs[0].shape[0]: -1 is negative, expected an integer >= 0");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[9999999999,2,3],"
                 "\"data\":[]}]}",
                 0, RG_ERANGE, "inputs[0].shape[0]: 9999999999 is over the limit of 1073741824");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[1e300,2,3],"
                 "\"data\":[]}]}",
                 0, RG_ERANGE, "inputs[0].shape[0]: 1e+300 is over the limit of 1073741824");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[\"2\",2,3],"
                 "\"data\":[]}]}",
                 0, RG_EINVAL, "inputs[0].shape[0]: expected an integer >= 0, got a string");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[11,2,3],"
                 "\"data\":[]}]}",
                 0, RG_ERANGE, "inputs[0].shape: 11 frames, more than the limit of 10");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[1,2,3],"
                 "\"data\":[1,2,3,4,5]}]}",
                 0, RG_EINVAL, "inputs[0].data: expected 6 numbers, got 5");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[1,2,3],"
                 "\"data\":[1,2,3,4,5,1e999]}]}",
                 0, RG_EINVAL, "inputs[0].data[5]: not a finite number");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[1,2,3],"
                 "\"data\":[1,2,3,4,5,\"x\"]}]}",
                 0, RG_EINVAL, "inputs[0].data[5]: expected a number, got a string");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[1,2,3],"
                 "\"data\":[[[1,2,3],[4,5]]]}]}",
                 0, RG_EINVAL, "inputs[0].data[0][1]: expected 3 items, got 2");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[1,2,3],"
                 "\"data\":[[[1,2,3],[4,5,-1e999]]]}]}",
                 0, RG_EINVAL, "inputs[0].data[0][1][2]: not a finite number");
#ifndef RG_DOUBLE
    /* finite for the parser, infinite as a float */
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[1,2,3],"
                 "\"data\":[1e300,2,3,4,5,6]}]}",
                 0, RG_EINVAL, "inputs[0].data[0]: not a finite number");
#endif
    expect_error("{\"inputs\":[" ACTOR_FLAT "],\"outputs\":[{\"name\":\"x\\ny\"}]}", 0, RG_EINVAL,
                 "outputs[0].name: unknown output \"x\\x0ay\" (expected reaction, "
                 "class_probabilities, realism or attention)");
}

/* A leading batch dimension: [N, T, J, 3] is N actors, reactor_start one
 * for all or one each, the answer's shapes gain N. */
static void test_batch(void)
{
    ks_request rq;
    pj_error e;
    const char *body =
        "{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[2,1,2,3],"
        "\"data\":[1,2,3,4,5,6,7,8,9,10,11,12]},{\"name\":\"reactor_start\",\"datatype\":"
        "\"FP32\",\"shape\":[2,2,3],\"data\":[0,0,0,0,0,1,0,0,2,0,0,3]}],"
        "\"outputs\":[{\"name\":\"reaction\"},{\"name\":\"realism\"}]}";
    CHECK(decode(body, 1, 10, &rq, &e) == 0, "%s", e.message);
    CHECK(rq.batch == 2 && rq.frames == 1 && rq.start_batched, "batch %d frames %d", rq.batch,
          rq.frames);
    CHECK(ks_actor(&rq, 1)[0] == 7 && ks_reactor_start(&rq, 1)[5] == 3, "second actor");
    rg_real probs[2] = {(rg_real)0.5, (rg_real)0.5};
    rg_reaction r[2] = {{1, 2, 2, (rg_real *)ks_actor(&rq, 0), probs, (rg_real)0.25, NULL},
                        {1, 2, 2, (rg_real *)ks_actor(&rq, 1), probs, (rg_real)0.75, NULL}};
    size_t len;
    char *txt = ks_encode_infer_response("m", "1", &rq, r, 2, &len);
    const char *want = "{\"model_name\":\"m\",\"model_version\":\"1\",\"outputs\":["
                       "{\"name\":\"reaction\",\"datatype\":\"FP32\",\"shape\":[2,1,2,3],"
                       "\"data\":[1,2,3,4,5,6,7,8,9,10,11,12]},"
                       "{\"name\":\"realism\",\"datatype\":\"FP32\",\"shape\":[2,1],"
                       "\"data\":[0.25,0.75]}]}";
    CHECK(txt && strcmp(txt, want) == 0, "%s", txt ? txt : "(null)");
    free(txt);
    CHECK(ks_encode_infer_response("m", "1", &rq, r, 1, &len) == NULL, "n must be the batch");
    ks_request_free(&rq);
    /* one reactor_start for every actor */
    const char *shared =
        "{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[2,1,2,3],"
        "\"data\":[1,2,3,4,5,6,7,8,9,10,11,12]},{\"name\":\"reactor_start\",\"datatype\":"
        "\"FP32\",\"shape\":[2,3],\"data\":[0,0,0,0,0,9]}]}";
    CHECK(decode(shared, 1, 10, &rq, &e) == 0, "%s", e.message);
    CHECK(!rq.start_batched && ks_reactor_start(&rq, 1)[5] == 9, "shared start");
    ks_request_free(&rq);
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[0,1,2,3],"
                 "\"data\":[]}]}",
                 0, RG_EINVAL, "inputs[0].shape: an empty batch, expected at least 1 actor");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[2,0,2,3],"
                 "\"data\":[]}]}",
                 0, RG_EINVAL, "inputs[0].shape: empty sequence, expected at least 1 frame");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[17,1,2,3],"
                 "\"data\":[]}]}",
                 0, RG_ERANGE, "inputs[0].shape: a batch of 17 actors, more than the limit of 16");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[2,11,2,3],"
                 "\"data\":[]}]}",
                 0, RG_ERANGE, "inputs[0].shape: 11 frames, more than the limit of 10");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[2,1,3,3],"
                 "\"data\":[]}]}",
                 0, RG_EINVAL, "inputs[0].shape: expected [N, T, 2, 3], got [2, 1, 3, 3]");
    expect_error("{\"inputs\":[{\"name\":\"actor\",\"datatype\":\"FP32\",\"shape\":[2,1,2,3],"
                 "\"data\":[1,2,3,4,5,6,7,8,9,10,11,12]},{\"name\":\"reactor_start\",\"datatype\":"
                 "\"FP32\",\"shape\":[3,2,3],\"data\":[]}]}",
                 1, RG_EINVAL, "inputs[1].shape: expected [2, 3] or [2, 2, 3], got [3, 2, 3]");
}

int main(void)
{
    RUN(test_flat_and_nested);
    RUN(test_outputs);
    RUN(test_reactor_start);
    RUN(test_errors);
    RUN(test_batch);
    TEST_END();
}
