/* test_model_io.c -- model files (docs/model.md §7): the round trip, the
 * skeleton JSON, and the rejection of corrupt files with a message that says
 * what is wrong. */
#include "model.h"
#include "model_io.h"
#include "rng.h"
#include "safetensors.h"
#include "test.h"

#include <cjson/cJSON.h>

#include <limits.h>
#include <stdint.h>
#include <stdlib.h>
#include <unistd.h>

static char tmp_path[256];

static const char *tmp_file(const char *tag)
{
    const char *dir = getenv("TMPDIR");
    snprintf(tmp_path, sizeof tmp_path, "%s/test_model_io.%d.%s.safetensors",
             dir && *dir ? dir : "/tmp", (int)getpid(), tag);
    return tmp_path;
}

static rg_model *make_model(const char *skel, int h, int attention, int start, double fps,
                            unsigned long long seed)
{
    static const char *classes[] = {"wave", "hug", "push"};
    rg_config c = {.n_classes = 3, .he = h, .ha = h + 1, .hd = h + 2, .hdisc = h + 3,
                   .attention = attention, .start = start, .fps = fps};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin(skel), classes, &c, seed, err, sizeof err);
    CHECK(m, "rg_model_init: %s", err);
    return m;
}

static unsigned char *read_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    unsigned char *buf = NULL;
    long n;
    if (!f)
        return NULL;
    if (fseek(f, 0, SEEK_END) == 0 && (n = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0 &&
        (buf = malloc((size_t)n + 1)) && fread(buf, 1, (size_t)n, f) == (size_t)n)
        *len = (size_t)n;
    else {
        free(buf);
        buf = NULL;
    }
    fclose(f);
    return buf;
}

/* The bytes of m's model file, written by rg_model_save. */
static unsigned char *model_bytes(const rg_model *m, size_t *len)
{
    char err[256];
    const char *path = tmp_file("bytes");
    if (rg_model_save(m, path, err, sizeof err) < 0) {
        CHECK(0, "rg_model_save: %s", err);
        return NULL;
    }
    unsigned char *buf = read_all(path, len);
    CHECK(buf, "cannot read back %s", path);
    remove(path);
    return buf;
}

/* A valid small hh8 model file: the material the corruptions start from. */
static unsigned char *valid_file(size_t *len)
{
    rg_model *m = make_model("hh8", 2, RG_ATT_OFFLINE, RG_START_ZERO, 30, 7);
    unsigned char *buf = m ? model_bytes(m, len) : NULL;
    rg_model_free(m);
    return buf;
}

/* rg_model_from_memory must fail with want in its message. */
static void expect_reject_(const unsigned char *buf, size_t len, const char *want,
                           const char *what, int line)
{
    char err[512] = "";
    rg_model *m = rg_model_from_memory(buf, len, err, sizeof err);
    if (getenv("TEST_VERBOSE")) /* to read the messages themselves */
        printf("  %-40.40s -> %s\n", what, err);
    if (m || !strstr(err, want) || strchr(err, '\n')) {
        test_cur_failed++;
        fprintf(stderr, "  line %d: %s: %s, message \"%s\", expected \"%s\"\n", line, what,
                m ? "accepted" : "rejected", err, want);
    }
    rg_model_free(m);
}
#define expect_reject(buf, len, want, what) expect_reject_(buf, len, want, what, __LINE__)

static void put_le64(unsigned char *p, uint64_t v)
{
    for (int i = 0; i < 8; i++)
        p[i] = (unsigned char)(v >> 8 * i);
}

/* ---- raw header edits: the header JSON of a valid file, changed ---------- */

typedef struct raw {
    unsigned char *file;
    size_t len;
    cJSON *hdr;
    const unsigned char *data;
    size_t data_len;
} raw;

static int raw_open(raw *r)
{
    memset(r, 0, sizeof *r);
    if (!(r->file = valid_file(&r->len)))
        return -1;
    uint64_t n = 0;
    for (int i = 7; i >= 0; i--)
        n = n << 8 | r->file[i];
    r->hdr = cJSON_ParseWithLength((const char *)r->file + 8, (size_t)n);
    r->data = r->file + 8 + n;
    r->data_len = r->len - 8 - (size_t)n;
    CHECK(r->hdr, "cannot parse the header of a valid file");
    return r->hdr ? 0 : -1;
}

static void raw_close(raw *r)
{
    cJSON_Delete(r->hdr);
    free(r->file);
}

/* A file of header text hdr (unpadded) and the given data bytes. */
static unsigned char *assemble(const char *hdr, const unsigned char *data, size_t dlen,
                               size_t *len)
{
    size_t h = strlen(hdr);
    unsigned char *buf = malloc(8 + h + dlen + 1);
    if (!buf)
        return NULL;
    put_le64(buf, h);
    memcpy(buf + 8, hdr, h);
    if (dlen)
        memcpy(buf + 8 + h, data, dlen);
    *len = 8 + h + dlen;
    return buf;
}

/* The edited header of r over r's data must be rejected with want. */
static void raw_expect(const raw *r, const char *want, const char *what)
{
    char *txt = cJSON_PrintUnformatted(r->hdr);
    size_t len = 0;
    unsigned char *buf = txt ? assemble(txt, r->data, r->data_len, &len) : NULL;
    CHECK(buf, "out of memory");
    if (buf)
        expect_reject(buf, len, want, what);
    free(buf);
    cJSON_free(txt);
}

static cJSON *entry(const raw *r, const char *name, const char *field)
{
    cJSON *t = cJSON_GetObjectItemCaseSensitive(r->hdr, name);
    return field ? cJSON_GetObjectItemCaseSensitive(t, field) : t;
}

static void set_field(raw *r, const char *name, const char *field, const char *json)
{
    cJSON *v = cJSON_Parse(json), *t = entry(r, name, NULL);
    CHECK(v && t && cJSON_ReplaceItemInObjectCaseSensitive(t, field, v), "cannot set %s.%s",
          name, field);
}

static double offset_of(const raw *r, const char *name, int i)
{
    cJSON *off = entry(r, name, "data_offsets");
    return cJSON_GetArrayItem(off, i) ? cJSON_GetArrayItem(off, i)->valuedouble : -1;
}

/* ---- rebuilt files: the tensors and metadata of a valid file, changed ------ */

typedef struct variant {
    st_file f;
    unsigned char *file;
    st_meta meta[16];
    int n_meta;
    st_out_tensor t[RG_MAX_TENSORS + 4];
    int n;
    float *values;
} variant;

/* Big enough for any reshaped tensor of the small test models. */
static float filler[1 << 14];

static int variant_open(variant *v)
{
    size_t len = 0;
    char err[256];
    memset(v, 0, sizeof *v);
    if (!(v->file = valid_file(&len)) || st_parse(v->file, len, &v->f, err, sizeof err) < 0 ||
        !(v->values = malloc(len)))
        return -1;
    for (int i = 0; i < v->f.n_meta && i < 16; i++)
        v->meta[v->n_meta++] = v->f.meta[i];
    float *p = v->values;
    for (int i = 0; i < v->f.n_tensors && i < RG_MAX_TENSORS; i++) {
        const st_tensor *t = &v->f.tensors[i];
        st_out_tensor *o = &v->t[v->n++];
        *o = (st_out_tensor){.name = t->name, .ndim = t->ndim, .data = p};
        memcpy(o->shape, t->shape, sizeof o->shape);
        for (uint64_t k = 0; k < t->numel; k++)
            *p++ = st_f32_at(t, k);
    }
    return 0;
}

static void variant_close(variant *v)
{
    st_free(&v->f);
    free(v->file);
    free(v->values);
}

/* Set (value) or remove (NULL) a metadata key. */
static void variant_meta(variant *v, const char *key, const char *value)
{
    for (int i = 0; i < v->n_meta; i++)
        if (strcmp(v->meta[i].key, key) == 0) {
            if (value)
                v->meta[i].value = value;
            else
                v->meta[i] = v->meta[--v->n_meta];
            return;
        }
    if (value && v->n_meta < 16)
        v->meta[v->n_meta++] = (st_meta){key, value};
}

static st_out_tensor *variant_tensor(variant *v, const char *name)
{
    for (int i = 0; i < v->n; i++)
        if (strcmp(v->t[i].name, name) == 0)
            return &v->t[i];
    CHECK(0, "no tensor %s", name);
    return &v->t[0];
}

static void variant_drop(variant *v, const char *name)
{
    st_out_tensor *t = variant_tensor(v, name);
    *t = v->t[--v->n];
}

static void variant_reshape(variant *v, const char *name, int ndim, uint64_t a, uint64_t b)
{
    st_out_tensor *t = variant_tensor(v, name);
    *t = (st_out_tensor){.name = t->name, .ndim = ndim, .shape = {a, b}, .data = filler};
}

static unsigned char *variant_build(const variant *v, size_t *len)
{
    unsigned char *buf = NULL;
    char err[256];
    if (st_build(v->meta, v->n_meta, v->t, v->n, &buf, len, err, sizeof err) < 0)
        CHECK(0, "st_build: %s", err);
    return buf;
}

static void variant_expect(const variant *v, const char *want, const char *what)
{
    size_t len = 0;
    unsigned char *buf = variant_build(v, &len);
    if (buf)
        expect_reject(buf, len, want, what);
    free(buf);
}

/* ---- tests ------------------------------------------------------------------ */

static void check_same_model(const rg_model *a, const rg_model *b)
{
    CHECK(a->cfg.n_classes == b->cfg.n_classes && a->cfg.he == b->cfg.he &&
              a->cfg.ha == b->cfg.ha && a->cfg.hd == b->cfg.hd && a->cfg.hdisc == b->cfg.hdisc,
          "sizes differ");
    CHECK(a->cfg.attention == b->cfg.attention, "attention %d vs %d", a->cfg.attention,
          b->cfg.attention);
    CHECK(a->cfg.start == b->cfg.start, "start %d vs %d", a->cfg.start, b->cfg.start);
    CHECK(a->cfg.fps == b->cfg.fps, "fps %.17g vs %.17g", a->cfg.fps, b->cfg.fps);
    CHECK(memcmp(&a->skel, &b->skel, sizeof a->skel) == 0, "skeletons differ");
    for (int k = 0; k < a->cfg.n_classes; k++)
        CHECK(strcmp(a->classes[k], b->classes[k]) == 0, "class %d: %s vs %s", k, a->classes[k],
              b->classes[k]);
    CHECK(a->lay.total == b->lay.total, "%zu vs %zu parameters", a->lay.total, b->lay.total);
    size_t bad = 0;
    for (size_t i = 0; i < a->lay.total && i < b->lay.total; i++) {
        /* Bitwise in the float build; the F32 rounding of the value in the
         * double build. */
        rg_real want = (rg_real)(float)a->buf[i];
        bad += memcmp(&want, &b->buf[i], sizeof want) != 0;
    }
    CHECK(bad == 0, "%zu parameters differ", bad);
}

/* The metadata value of key in the model file at path, copied into out
 * ("" when the file has no such key); -1 when the file cannot be parsed. */
static int saved_meta(const char *path, const char *key, char *out, size_t n)
{
    size_t len = 0;
    char err[256];
    unsigned char *bytes = read_all(path, &len);
    st_file f = {0};
    int rc = bytes && st_parse(bytes, len, &f, err, sizeof err) == 0 ? 0 : -1;
    const char *v = rc ? NULL : st_meta_get(&f, key);
    snprintf(out, n, "%s", v ? v : "");
    if (!rc)
        st_free(&f);
    free(bytes);
    return rc;
}

static void round_trip(const char *skel, int h, int attention, int start, double fps)
{
    char err[256];
    rg_model *m = make_model(skel, h, attention, start, fps, 42), *l = NULL, *l2 = NULL;
    if (!m)
        return;
    const char *path = tmp_file("rt");
    CHECK(rg_model_save(m, path, err, sizeof err) == 0, "save: %s", err);
    l = rg_model_load(path, err, sizeof err);
    CHECK(l, "load: %s", err);
    if (l)
        check_same_model(m, l);
    size_t len1 = 0, len2 = 0;
    unsigned char *b1 = read_all(path, &len1), *b2 = l ? model_bytes(l, &len2) : NULL;
    /* Saving what was loaded gives the same bytes: the format is stable. */
    CHECK(b1 && b2 && len1 == len2 && memcmp(b1, b2, len1) == 0, "re-saved file differs");
    CHECK(b1 && (len1 - 8) % 8 == 0 && ((b1[0] | b1[1] << 8) % 8) == 0,
          "header not padded to 8 bytes");
    if (b1) {
        /* The loader must not assume that the buffer is aligned. */
        unsigned char *odd = malloc(len1 + 1);
        if (odd) {
            memcpy(odd + 1, b1, len1);
            l2 = rg_model_from_memory(odd + 1, len1, err, sizeof err);
            CHECK(l2, "unaligned load: %s", err);
            if (l2)
                check_same_model(m, l2);
            free(odd);
        }
    }
    CHECK(access(tmp_file("rt.tmp"), F_OK) != 0, "temporary file left behind");
    remove(path);
    free(b1);
    free(b2);
    rg_model_free(l2);
    rg_model_free(l);
    rg_model_free(m);
}

static void test_round_trip_hh8(void) { round_trip("hh8", 3, RG_ATT_CAUSAL, RG_START_SEEDED, 1 / 3.0); }
static void test_round_trip_sbu15(void) { round_trip("sbu15", 4, RG_ATT_OFFLINE, RG_START_ZERO, 15); }

static void test_skeleton_json(void)
{
    const char *names[] = {"hh8", "sbu15"};
    for (int i = 0; i < 2; i++) {
        const rg_skeleton *s = rg_skeleton_builtin(names[i]);
        char *j = rg_skeleton_to_json(s), err[256];
        rg_skeleton back;
        CHECK(j, "to_json %s", names[i]);
        if (!j)
            continue;
        CHECK(rg_skeleton_from_json(j, &back, err, sizeof err) == 0, "%s: %s", names[i], err);
        CHECK(memcmp(s, &back, sizeof back) == 0, "%s differs after the round trip", names[i]);
        free(j);
    }
    char *j = rg_skeleton_to_json(rg_skeleton_builtin("hh8"));
    const char *want = "{\"name\":\"hh8\",\"joints\":[\"torso\",\"head\",\"shoulder_l\","
                       "\"shoulder_r\",\"elbow_l\",\"elbow_r\",\"hand_l\",\"hand_r\"],"
                       "\"bones\":[[0,1],[0,2],[0,3],[2,4],[4,6],[3,5],[5,7]],"
                       "\"parts\":[[0,1],[2,4,6],[3,5,7]],\"root\":0,\"facing\":[2,3]}";
    CHECK(j && strcmp(j, want) == 0, "hh8 JSON: %s", j ? j : "NULL");
    free(j);
}

static void skel_reject(const char *json, const char *want)
{
    char err[256] = "";
    rg_skeleton s;
    int rc = rg_skeleton_from_json(json, &s, err, sizeof err);
    CHECK(rc < 0 && strstr(err, want), "%s: rc %d, message \"%s\", expected \"%s\"", json, rc,
          err, want);
}

#define SK_J "\"name\":\"s\",\"joints\":[\"a\",\"b\",\"c\"]"
static void test_skeleton_json_bad(void)
{
    skel_reject("[1]", "not a JSON object");
    skel_reject("{\"name\":", "not a JSON object");
    skel_reject("{\"name\":\"s\"}", "joints: expected an array");
    skel_reject("{" SK_J ",\"bones\":[[0,9]],\"parts\":[[0]],\"root\":0,\"facing\":[1,2]}",
                "bones[0][1] = 9 is not a joint");
    skel_reject("{" SK_J ",\"bones\":[[0]],\"parts\":[[0]],\"root\":0,\"facing\":[1,2]}",
                "bones[0]: expected an array of 2 integers");
    skel_reject("{" SK_J ",\"bones\":[[0,1.5]],\"parts\":[[0]],\"root\":0,\"facing\":[1,2]}",
                "bones[0][1]: expected an integer");
    skel_reject("{" SK_J ",\"bones\":[],\"parts\":[[]],\"root\":0,\"facing\":[1,2]}",
                "parts[0] has 0 joints");
    skel_reject("{" SK_J ",\"bones\":[],\"parts\":[[0]],\"root\":\"x\",\"facing\":[1,2]}",
                "root: expected an integer");
    skel_reject("{" SK_J ",\"bones\":[],\"parts\":[[0]],\"root\":0,\"facing\":[1,1]}",
                "facing joints must differ");
    skel_reject("{" SK_J ",\"bones\":[],\"parts\":[[0]],\"root\":0,\"facing\":[1]}",
                "facing: expected [left, right]");
    skel_reject("{\"name\":\"s\",\"joints\":[\"a\",\"a\"],\"bones\":[],\"parts\":[[0]],"
                "\"root\":0,\"facing\":[0,1]}",
                "joints[1]: \"a\" appears twice");
    char big[2048] = "{\"name\":\"s\",\"joints\":[";
    for (int i = 0; i < RG_MAX_JOINTS + 1; i++)
        snprintf(big + strlen(big), sizeof big - strlen(big), "%s\"j%d\"", i ? "," : "", i);
    strcat(big, "]}");
    skel_reject(big, "joints: 33 entries, at most 32");
}

static void test_format_errors(void)
{
    size_t len = 0;
    unsigned char *v = valid_file(&len), four[4] = {1, 0, 0, 0};
    if (!v)
        return;
    expect_reject(four, 4, "shorter than the 8-byte header length", "file of 4 bytes");
    expect_reject(v, len - 10, "past the end of the data", "file cut inside the data");
    unsigned char *c = malloc(len + 4);
    memcpy(c, v, len);
    put_le64(c, len - 8 + 1);
    expect_reject(c, len, "is past the end of the file", "header length past the end");
    put_le64(c, 200000000);
    expect_reject(c, len, "exceeds the limit", "huge header length");
    put_le64(c, UINT64_MAX);
    expect_reject(c, len, "exceeds the limit", "header length 2^64-1");
    memcpy(c, v, len);
    memset(c + len, 0, 4);
    expect_reject(c, len + 4, "after the last tensor belong to no tensor", "bytes after the data");
    memcpy(c, v, len);
    c[20] = 0xff;
    expect_reject(c, len, "invalid UTF-8", "invalid UTF-8 in the header");
    c[20] = 0x01;
    expect_reject(c, len, "control byte 0x01", "control byte in the header");
    free(c);
    const char *bad[][2] = {
        {"{not json", "not valid JSON"},
        {"", "not valid JSON"},
        {"[1, 2, 3]", "not a JSON object"},
        {"\"str\"", "not a JSON object"},
        {"{} x", "unexpected text after the JSON"},
        {"{\"__metadata__\": 3}", "__metadata__ is not a JSON object"},
        {"{\"__metadata__\": {\"format\": 1}}", "__metadata__ format: value is not a string"},
        {"{\"__metadata__\": {\"a\": \"1\", \"a\": \"2\"}}", "__metadata__ key a appears twice"},
        {"{\"t\": 5}", "tensor t: not a JSON object"},
        {"{\"t\": {\"shape\": [], \"data_offsets\": [0, 4]}}", "tensor t: no dtype"},
        {"{\"t\": {\"dtype\": \"F32\", \"shape\": [1, 1, 1, 1, 1], \"data_offsets\": [0, 4]}}",
         "shape has 5 dimensions, at most 4"},
        {"{\"t\": {\"dtype\": \"F32\", \"shape\": [-1], \"data_offsets\": [0, 4]}}",
         "shape[0] is not a non-negative integer"},
        {"{\"t\": {\"dtype\": \"F32\", \"shape\": [2.5], \"data_offsets\": [0, 4]}}",
         "shape[0] is not a non-negative integer"},
        {"{\"t\": {\"dtype\": \"F32\", \"shape\": [4294967296, 4294967296], \"data_offsets\": "
         "[0, 4]}}",
         "tensor t: shape overflows"},
        {"{\"t\": {\"dtype\": \"F32\", \"shape\": [1], \"data_offsets\": [4, 0]}}",
         "end before they begin"},
        {"{\"t\": {\"dtype\": \"F32\", \"shape\": [1], \"data_offsets\": [0]}}",
         "data_offsets is not [begin, end]"},
        {"{\"t\": {\"dtype\": \"F32\", \"shape\": [1], \"data_offsets\": [0, 4]}}",
         "tensor t: data_offsets [0, 4] past the end of the data (0 bytes)"},
        {"{\"t\": {\"dtype\": \"F32\", \"shape\": [0], \"data_offsets\": [0, 0]}, \"t\": {}}",
         "header key t appears twice"},
        {"{}", "metadata: missing format"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        unsigned char *b = assemble(bad[i][0], NULL, 0, &len);
        if (b)
            expect_reject(b, len, bad[i][1], bad[i][0]);
        free(b);
    }
    free(v);
}

static void test_header_edits(void)
{
    raw r;
    if (raw_open(&r) < 0)
        return;
    char json[128];
    /* Same span for two tensors of equal size. */
    snprintf(json, sizeof json, "[%.0f, %.0f]", offset_of(&r, "att.b", 0),
             offset_of(&r, "att.b", 1));
    set_field(&r, "att.v", "data_offsets", json);
    raw_expect(&r, "tensors att.b and att.v overlap", "overlapping offsets");
    raw_close(&r);

    if (raw_open(&r) < 0)
        return;
    snprintf(json, sizeof json, "[%zu, %zu]", r.data_len, r.data_len + 4 * 24);
    set_field(&r, "norm.a_mean", "data_offsets", json);
    snprintf(json, sizeof json, "tensor norm.a_mean: data_offsets [%zu, %zu] past the end of the data (%zu bytes)",
             r.data_len, r.data_len + 4 * 24, r.data_len);
    raw_expect(&r, json, "out-of-bounds offsets");
    raw_close(&r);

    if (raw_open(&r) < 0)
        return;
    set_field(&r, "dec.bias", "shape", "[17]");
    raw_expect(&r, "tensor dec.bias: data_offsets", "size not matching the shape");
    raw_expect(&r, "hold 64 bytes, its shape needs 68", "size not matching the shape");
    raw_close(&r);

    if (raw_open(&r) < 0)
        return;
    set_field(&r, "enc.part0.bias", "dtype", "\"F16\"");
    raw_expect(&r, "tensor enc.part0.bias: dtype F16, expected F32", "dtype F16");
    raw_close(&r);

    if (raw_open(&r) < 0)
        return;
    cJSON_DeleteItemFromObjectCaseSensitive(r.hdr, "att.w_h");
    raw_expect(&r, "belong to no tensor", "a gap where a tensor was");
    raw_close(&r);

    if (raw_open(&r) < 0)
        return;
    /* hh8, he = 2, hd = 4: dec.weight_ih is [16, 24 + 6]; the transpose has
     * the same size and so passes the safetensors checks. */
    set_field(&r, "dec.weight_ih", "shape", "[30, 16]");
    raw_expect(&r, "tensor dec.weight_ih: shape [30, 16], expected [16, 30]", "wrong shape");
    raw_close(&r);

    if (raw_open(&r) < 0)
        return;
    set_field(&r, "norm.bone_ref", "shape", "[1, 7]");
    raw_expect(&r, "tensor norm.bone_ref: shape [1, 7], expected [7]", "matrix for a vector");
    raw_close(&r);
}

static void test_model_errors(void)
{
    variant v;
    if (variant_open(&v) < 0) {
        CHECK(0, "variant_open");
        variant_close(&v);
        return;
    }
    /* Sizes of the valid file: hh8, N = 3, he 2, ha 3, hd 4, hdisc 5. */
    variant_drop(&v, "att.w_d");
    variant_expect(&v, "missing tensor att.w_d", "missing tensor");
    variant_close(&v);

    variant_open(&v);
    variant_reshape(&v, "att.w_d", 2, 3, 5);
    variant_expect(&v, "tensor att.w_d: shape [3, 5], expected [3, 4]", "Hd disagreeing");
    variant_close(&v);

    variant_open(&v);
    variant_reshape(&v, "disc.m.weight", 2, 5, 10);
    variant_expect(&v, "tensor disc.m.weight: shape [5, 10], expected [4, 10]", "N disagreeing");
    variant_close(&v);

    variant_open(&v);
    variant_reshape(&v, "enc.part0.weight_hh", 2, 7, 2);
    variant_expect(&v, "tensor enc.part0.weight_hh: shape [7, 2], expected [4H, H]", "bad He");
    variant_close(&v);

    variant_open(&v);
    variant_reshape(&v, "att.v", 1, 5000, 0);
    variant_expect(&v, "tensor att.v: shape [5000], expected [H] with H in 1..4096",
                   "Ha too large");
    variant_close(&v);

    variant_open(&v);
    variant_reshape(&v, "att.v", 1, 0, 0);
    variant_expect(&v, "tensor att.v: shape [0], expected [H]", "Ha zero");
    variant_close(&v);

    variant_open(&v);
    variant_drop(&v, "disc.fwd.weight_hh");
    variant_expect(&v, "missing tensor disc.fwd.weight_hh", "no Hdisc");
    variant_close(&v);

    const char *meta[][3] = {
        {"format", NULL, "metadata: missing format"},
        {"format", "reactgan-2", "metadata format: \"reactgan-2\", expected \"reactgan-1\""},
        {"skeleton", NULL, "metadata: missing skeleton"},
        {"skeleton", "{\"name\":", "skeleton: not a JSON object"},
        {"skeleton",
         "{\"name\":\"hh8\",\"joints\":[\"a\",\"b\",\"c\",\"d\",\"e\",\"f\",\"g\",\"h\"],"
         "\"bones\":[[0,1],[0,2],[0,3],[2,4],[4,6],[3,5],[5,8]],"
         "\"parts\":[[0,1],[2,4,6],[3,5,7]],\"root\":0,\"facing\":[2,3]}",
         "skeleton: bones[6][1] = 8 is not a joint"},
        {"classes", "\"wave\"", "metadata classes: not a JSON list of names"},
        {"classes", "[]", "metadata classes: 0 classes"},
        {"classes", "[\"a\", 3, \"c\"]", "metadata classes[1]: expected a name"},
        {"classes", "[\"a\", \"b\", \"a\"]", "classes[2]: \"a\" appears twice"},
        {"classes", "[\"a\", \"b\"]", "tensor disc.m.weight: shape [4, 10], expected [3, 10]"},
        {"attention", NULL, "metadata: missing attention"},
        {"attention", "bidirectional", "metadata attention: \"bidirectional\", expected offline or causal"},
        {"fps", NULL, "metadata: missing fps"},
        {"fps", "fast", "metadata fps: \"fast\" is not a number"},
        {"fps", "30x", "metadata fps: \"30x\" is not a number"},
        {"fps", "nan", "metadata fps: \"nan\" is not a number"},
        {"fps", "-5", "fps: -5, expected a number in (0, 1000]"},
        {"start", "random", "metadata start: \"random\", expected zero or seeded"},
        {"noise", "0", "metadata noise: \"0\", expected a size 1..256"},
        {"noise", "many", "metadata noise: \"many\", expected a size 1..256"},
        {"noise", "4", "missing tensor dec.weight_z"},
        {"skip", "yes", "metadata skip: \"yes\", expected actor or actor-median3"},
        {"skip", "actor", "missing tensor out.weight_skip"},
        {"disc_input", "velocity", "metadata disc_input: \"velocity\", expected pose or pose+velocity"},
        {"disc_input", "pose+velocity", "missing tensor disc.fwd.weight_vel"},
        {"disc_input", "pose", NULL}, /* the paper's D, said out loud: loads */
        {"preroll", "three", "metadata preroll: \"three\", expected frames 0..32"},
        {"preroll", "33", "metadata preroll: \"33\", expected frames 0..32"},
        {"preroll", "-1", "metadata preroll: \"-1\", expected frames 0..32"},
        {"preroll", "3", NULL},
    };
    for (size_t i = 0; i < sizeof meta / sizeof meta[0]; i++) {
        variant_open(&v);
        variant_meta(&v, meta[i][0], meta[i][1]);
        if (meta[i][2]) {
            variant_expect(&v, meta[i][2], meta[i][2]);
        } else { /* a value that must load */
            size_t len = 0;
            unsigned char *buf = variant_build(&v, &len);
            char err[256] = "";
            rg_model *m = buf ? rg_model_from_memory(buf, len, err, sizeof err) : NULL;
            CHECK(m, "%s = %s: %s", meta[i][0], meta[i][1], err);
            rg_model_free(m);
            free(buf);
        }
        variant_close(&v);
    }
}

/* A NaN or an infinity written into the bytes of a tensor. */
static void test_non_finite(void)
{
    const uint32_t bits[] = {0x7fc00000u, 0x7f800000u, 0xff800000u};
    for (int i = 0; i < 3; i++) {
        raw r;
        if (raw_open(&r) < 0)
            return;
        size_t at = 8 + (r.len - 8 - r.data_len) + (size_t)offset_of(&r, "out.bias", 0) + 4 * 2;
        for (int k = 0; k < 4; k++)
            r.file[at + k] = (unsigned char)(bits[i] >> 8 * k);
        expect_reject(r.file, r.len, "tensor out.bias: value 2 is not finite", "NaN or Inf");
        raw_close(&r);
    }
}

/* The noise extension and the provenance keys survive a save and a load;
 * a file without them is the original contract's layout exactly (docs/model.md §7). */
static void test_noise_and_provenance(void)
{
    static const char *classes[] = {"wave", "hug", "push"};
    rg_config c = {.n_classes = 3, .he = 3, .ha = 4, .hd = 5, .hdisc = 6, .fps = 30, .noise = 7};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
    CHECK(m, "%s", err);
    if (!m)
        return;
    const rg_tensor_spec *wz = rg_layout_find(&m->lay, "dec.weight_z");
    CHECK(wz && wz->rows == 20 && wz->cols == 7 && wz->group == RG_GROUP_G, "dec.weight_z spec");
    CHECK(rg_model_set_info(m, "train.subjects", "[1,2,4]", err, sizeof err) == 0, "%s", err);
    CHECK(rg_model_set_info(m, "train.colour", "blue", err, sizeof err) < 0 &&
              strstr(err, "unknown key train.colour"),
          "unknown key: %s", err);
    const char *path = tmp_file("noise");
    CHECK(rg_model_save(m, path, err, sizeof err) == 0, "%s", err);
    rg_model *l = rg_model_load(path, err, sizeof err);
    CHECK(l, "%s", err);
    if (l) {
        CHECK(l->cfg.noise == 7, "noise %d", l->cfg.noise);
        check_same_model(m, l);
        const char *s = rg_model_info(l, "train.subjects");
        CHECK(s && strcmp(s, "[1,2,4]") == 0, "train.subjects: %s", s ? s : "(none)");
        CHECK(rg_model_info(l, "train.recipe") == NULL, "absent key");
    }
    rg_model_free(l);
    remove(path);
    rg_model_free(m);
}

/* The actor skip survives a save and a load, on the residual layer and
 * with noise; its tensor is [D, D] in G, after dec.weight_z. */
static void test_actor_skip_round_trip(void)
{
    static const char *classes[] = {"wave", "hug", "push"};
    rg_config c = {.n_classes = 3, .he = 3, .ha = 4, .hd = 5, .hdisc = 6, .fps = 30, .noise = 2,
                   .start = RG_START_SEEDED, .output = RG_OUTPUT_RESIDUAL | RG_OUTPUT_ACTOR_SKIP};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
    CHECK(m, "%s", err);
    if (!m)
        return;
    const rg_tensor_spec *ws = rg_layout_find(&m->lay, "out.weight_skip"),
                         *wz = rg_layout_find(&m->lay, "dec.weight_z");
    CHECK(ws && ws->rows == 24 && ws->cols == 24 && ws->group == RG_GROUP_G && wz &&
              ws->offset > wz->offset,
          "out.weight_skip spec");
    for (int i = 0; i < 24 * 24; i++) /* a new model's skip is zero */
        CHECK(m->w.out_skip[i] == 0, "skip[%d] = %g", i, m->w.out_skip[i]);
    for (int i = 0; i < 24 * 24; i++)
        m->w.out_skip[i] = (rg_real)(0.001 * (i % 17) - 0.008);
    const char *path = tmp_file("skip");
    CHECK(rg_model_save(m, path, err, sizeof err) == 0, "%s", err);
    rg_model *l = rg_model_load(path, err, sizeof err);
    CHECK(l, "%s", err);
    if (l) {
        CHECK(l->cfg.output == (RG_OUTPUT_RESIDUAL | RG_OUTPUT_ACTOR_SKIP), "output %d",
              l->cfg.output);
        check_same_model(m, l);
    }
    rg_model_free(l);
    /* the median flag travels in the same key, and reads back as written */
    m->cfg.output |= RG_OUTPUT_SKIP_MEDIAN;
    CHECK(rg_model_save(m, path, err, sizeof err) == 0, "%s", err);
    char skip[64];
    CHECK(saved_meta(path, "skip", skip, sizeof skip) == 0 && strcmp(skip, "actor-median3") == 0,
          "metadata skip \"%s\"", skip);
    l = rg_model_load(path, err, sizeof err);
    CHECK(l && l->cfg.output == (RG_OUTPUT_RESIDUAL | RG_OUTPUT_ACTOR_SKIP | RG_OUTPUT_SKIP_MEDIAN) &&
              l->lay.d.skip_median,
          "output %d: %s", l ? l->cfg.output : -1, err);
    rg_model_free(l);
    remove(path);
    rg_model_free(m);
    /* an output value with other bits is refused, and the median without the skip */
    const int bad[] = {RG_OUTPUT_RESIDUAL | 128, RG_OUTPUT_RESIDUAL | RG_OUTPUT_SKIP_MEDIAN};
    for (int k = 0; k < 2; k++) {
        c.output = bad[k];
        m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
        CHECK(!m && strstr(err, "actor skip"), "output %d accepted: %s", bad[k], err);
        rg_model_free(m);
    }
}

/* D's velocity input survives a save and a load: two [4 Hdisc, D] tensors
 * in D's group after disc.m.bias, the metadata key "disc_input"; a model
 * without it writes no such key. */
static void test_disc_velocity_round_trip(void)
{
    static const char *classes[] = {"wave", "hug", "push"};
    rg_config c = {.n_classes = 3, .he = 3, .ha = 4, .hd = 5, .hdisc = 6, .fps = 30,
                   .output = RG_OUTPUT_DISC_VELOCITY};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
    CHECK(m, "%s", err);
    if (!m)
        return;
    const rg_tensor_spec *vf = rg_layout_find(&m->lay, "disc.fwd.weight_vel"),
                         *vb = rg_layout_find(&m->lay, "disc.bwd.weight_vel"),
                         *mb = rg_layout_find(&m->lay, "disc.m.bias");
    CHECK(vf && vb && mb && vf->rows == 24 && vf->cols == 24 && vf->group == RG_GROUP_D &&
              vb->group == RG_GROUP_D && vf->offset > mb->offset && vb->offset > vf->offset &&
              vb->offset + 24 * 24 <= m->lay.d_end,
          "disc.*.weight_vel spec");
    CHECK(m->w.disc_fwd_wv && m->w.disc_bwd_wv, "bound");
    const char *path = tmp_file("discvel");
    CHECK(rg_model_save(m, path, err, sizeof err) == 0, "%s", err);
    char v[64];
    CHECK(saved_meta(path, "disc_input", v, sizeof v) == 0 && strcmp(v, "pose+velocity") == 0,
          "metadata disc_input \"%s\"", v);
    rg_model *l = rg_model_load(path, err, sizeof err);
    CHECK(l && l->cfg.output == RG_OUTPUT_DISC_VELOCITY && l->lay.d.disc_vel, "output %d: %s",
          l ? l->cfg.output : -1, err);
    if (l)
        check_same_model(m, l);
    rg_model_free(l);
    rg_model_free(m);
    /* the paper's D: no key, no tensor */
    c.output = 0;
    m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
    CHECK(m && !rg_layout_find(&m->lay, "disc.fwd.weight_vel") && !m->w.disc_fwd_wv, "plain D");
    CHECK(m && rg_model_save(m, path, err, sizeof err) == 0, "%s", err);
    CHECK(saved_meta(path, "disc_input", v, sizeof v) == 0 && v[0] == 0,
          "a plain model writes disc_input \"%s\"", v);
    remove(path);
    rg_model_free(m);
}

/* The pre-roll survives a save and a load (metadata "preroll", written only
 * when set); a seeded model, a value out of range and a workspace made
 * before it was set are refused with a reason. */
static void test_preroll(void)
{
    static const char *classes[] = {"wave", "hug", "push"};
    rg_config c = {.n_classes = 3, .he = 3, .ha = 4, .hd = 5, .hdisc = 6, .fps = 30};
    char err[256], v[64];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
    CHECK(m, "%s", err);
    if (!m)
        return;
    const char *path = tmp_file("preroll");
    CHECK(rg_model_save(m, path, err, sizeof err) == 0 &&
              saved_meta(path, "preroll", v, sizeof v) == 0 && v[0] == 0,
          "a model without a pre-roll writes preroll \"%s\"", v);
    rg_workspace *ws = rg_workspace_new(m, 1, 10);
    CHECK(rg_model_set_preroll(m, 3, err, sizeof err) == RG_OK && rg_model_preroll(m) == 3, "%s", err);
    rg_real actor[10 * 24] = {0};
    for (int t = 0; t < 10; t++) /* shoulders apart, so that a facing exists */
        actor[t * 24 + 6] = 0.2f, actor[t * 24 + 9] = -0.2f;
    rg_reaction r;
    CHECK(rg_react(m, ws, 10, actor, NULL, -1, 0, &r, err, sizeof err) == RG_EINVAL &&
              strstr(err, "before the model's preroll was set"),
          "old workspace: %s", err);
    rg_workspace_free(ws);
    CHECK(rg_model_save(m, path, err, sizeof err) == 0 &&
              saved_meta(path, "preroll", v, sizeof v) == 0 && strcmp(v, "3") == 0,
          "metadata preroll \"%s\"", v);
    rg_model *l = rg_model_load(path, err, sizeof err);
    CHECK(l && rg_model_preroll(l) == 3, "%s", err);
    if (l)
        check_same_model(m, l);
    rg_model_free(l);
    /* every key the writer wrote is one rg_model_meta_key knows (reactgan set
     * refuses files with others): the list and the writer agree */
    m->cfg.output |= RG_OUTPUT_DISC_VELOCITY; /* a key more: a save reads cfg only */
    CHECK(rg_model_save(m, path, err, sizeof err) == 0, "%s", err);
    m->cfg.output &= ~RG_OUTPUT_DISC_VELOCITY;
    size_t len = 0;
    unsigned char *bytes = read_all(path, &len);
    st_file f = {0};
    CHECK(bytes && st_parse(bytes, len, &f, err, sizeof err) == 0, "%s", err);
    for (int i = 0; i < f.n_meta; i++)
        CHECK(rg_model_meta_key(f.meta[i].key), "written key %s unknown", f.meta[i].key);
    CHECK(!rg_model_meta_key("train.epoch") && !rg_model_meta_key("optim.rms"), "checkpoint keys");
    /* a stream whose frames and pre-roll together overflow its count */
    rg_status sst = RG_OK;
    CHECK(!rg_stream_new_ex(m, INT_MAX, NULL, 0, &sst, err, sizeof err) && sst == RG_ERANGE &&
              strstr(err, "pre-roll of 3"),
          "stream of INT_MAX frames: %d %s", sst, err);
    st_free(&f);
    free(bytes);
    CHECK(rg_model_set_preroll(m, RG_MAX_PREROLL + 1, err, sizeof err) == RG_EINVAL &&
              strstr(err, "expected 0..32") && rg_model_preroll(m) == 3,
          "%s", err);
    rg_model_free(m);
    c.start = RG_START_SEEDED;
    m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 5, err, sizeof err);
    CHECK(m && rg_model_set_preroll(m, 2, err, sizeof err) == RG_EINVAL &&
              strstr(err, "seeded model"),
          "seeded: %s", err);
    CHECK(m && rg_model_set_preroll(m, 0, err, sizeof err) == RG_OK, "%s", err);
    rg_model_free(m);
    remove(path);
}

/* What the contract leaves open must load: no "start" (zero), extra
 * tensors and metadata keys. */
static void test_extensions(void)
{
    variant v;
    char err[256];
    if (variant_open(&v) < 0) {
        variant_close(&v);
        return;
    }
    variant_meta(&v, "start", NULL);
    variant_meta(&v, "trainer", "reactd 0.1");
    v.t[v.n++] = (st_out_tensor){.name = "extra.future", .ndim = 3, .shape = {2, 2, 2},
                                 .data = filler};
    size_t len = 0;
    unsigned char *buf = variant_build(&v, &len);
    rg_model *m = buf ? rg_model_from_memory(buf, len, err, sizeof err) : NULL;
    CHECK(m, "extended file rejected: %s", err);
    CHECK(!m || m->cfg.start == RG_START_ZERO, "start should default to zero");
    rg_model_free(m);
    free(buf);
    variant_close(&v);
}

/* Every prefix of a valid file is rejected, and random byte changes never
 * crash the loader (ASan and UBSan watch). */
static void test_truncations_and_flips(void)
{
    size_t len = 0;
    unsigned char *v = valid_file(&len);
    char err[256];
    if (!v)
        return;
    int accepted = 0;
    for (size_t n = 0; n < len; n++) {
        unsigned char *c = malloc(n ? n : 1); /* exact size: ASan sees any overread */
        memcpy(c, v, n);
        rg_model *m = rg_model_from_memory(c, n, err, sizeof err);
        accepted += m != NULL;
        rg_model_free(m);
        free(c);
    }
    CHECK(accepted == 0, "%d truncated files accepted", accepted);
    rg_rng r = {99};
    unsigned char *c = malloc(len);
    for (int it = 0; it < 3000; it++) {
        memcpy(c, v, len);
        int flips = 1 + rg_rng_int(&r, 4);
        for (int k = 0; k < flips; k++)
            c[rg_rng_int(&r, (int)len)] ^= (unsigned char)(1 + rg_rng_int(&r, 255));
        rg_model *m = rg_model_from_memory(c, len, err, sizeof err);
        CHECK(m || err[0], "rejected without a message");
        rg_model_free(m);
    }
    free(c);
    free(v);
}

/* The generic layer: what st_build writes, st_parse reads back. */
static void test_safetensors_layer(void)
{
    const float a[6] = {1, -2, 3.5f, 0, 1e-30f, 6}, one = 42;
    const st_meta meta[] = {{"k", "v \"quoted\"\n"}, {"empty", ""}};
    st_out_tensor t[] = {
        {.name = "a", .ndim = 2, .shape = {2, 3}, .data = a},
        {.name = "scalar", .ndim = 0, .data = &one},
        {.name = "empty", .ndim = 2, .shape = {0, 5}, .data = NULL},
        {.name = "x.y\u00e9", .ndim = 1, .shape = {1}, .data = &one},
    };
    unsigned char *buf = NULL;
    size_t len = 0;
    char err[256];
    st_file f;
    CHECK(st_build(meta, 2, t, 4, &buf, &len, err, sizeof err) == 0, "st_build: %s", err);
    if (!buf)
        return;
    uint64_t h = 0;
    for (int i = 7; i >= 0; i--)
        h = h << 8 | buf[i];
    CHECK(h % 8 == 0 && buf[8 + h - 1] != '\0', "header of %llu bytes", (unsigned long long)h);
    CHECK(len == 8 + h + 4 * 8, "file of %zu bytes", len);
    CHECK(st_parse(buf, len, &f, err, sizeof err) == 0, "st_parse: %s", err);
    const st_tensor *ta = st_find(&f, "a"), *ts = st_find(&f, "scalar"), *te = st_find(&f, "empty");
    CHECK(ta && ta->ndim == 2 && ta->shape[0] == 2 && ta->shape[1] == 3 && ta->numel == 6,
          "tensor a");
    for (int i = 0; ta && i < 6; i++)
        CHECK(st_f32_at(ta, (uint64_t)i) == a[i], "a[%d] = %g", i, st_f32_at(ta, (uint64_t)i));
    CHECK(ts && ts->ndim == 0 && ts->numel == 1 && st_f32_at(ts, 0) == 42, "scalar");
    CHECK(te && te->numel == 0 && te->begin == te->end, "empty tensor");
    CHECK(st_find(&f, "x.y\u00e9") && !st_find(&f, "nope"), "lookup by name");
    const char *k = st_meta_get(&f, "k"), *e = st_meta_get(&f, "empty");
    CHECK(k && strcmp(k, "v \"quoted\"\n") == 0 && e && !*e && !st_meta_get(&f, "v"),
          "metadata lookup");
    st_free(&f);
    st_free(&f); /* harmless twice */
    /* The reference rejects a header that does not start with '{'. */
    unsigned char *c = assemble(" {}", NULL, 0, &len);
    CHECK(c && st_parse(c, len, &f, err, sizeof err) < 0 && strstr(err, "start with '{'"),
          "leading space: %s", err);
    free(c);
    c = assemble("\xef\xbb\xbf{}", NULL, 0, &len);
    CHECK(c && st_parse(c, len, &f, err, sizeof err) < 0 && strstr(err, "start with '{'"),
          "byte-order mark: %s", err);
    free(c);
    free(buf);
    /* The writer refuses what a reader would reject. */
    st_out_tensor dup[] = {t[0], t[0]};
    CHECK(st_build(NULL, 0, dup, 2, &buf, &len, err, sizeof err) < 0 &&
              strstr(err, "tensor name a appears twice") && !buf,
          "duplicate names: %s", err);
    st_out_tensor md = {.name = "__metadata__", .ndim = 0, .data = &one};
    CHECK(st_build(NULL, 0, &md, 1, &buf, &len, err, sizeof err) < 0 &&
              strstr(err, "__metadata__ is reserved"),
          "reserved name: %s", err);
    st_out_tensor five = {.name = "f", .ndim = 5, .data = &one};
    CHECK(st_build(NULL, 0, &five, 1, &buf, &len, err, sizeof err) < 0 &&
              strstr(err, "tensor f: 5 dimensions"),
          "5 dimensions: %s", err);
    const st_meta dmeta[] = {{"k", "1"}, {"k", "2"}};
    CHECK(st_build(dmeta, 2, NULL, 0, &buf, &len, err, sizeof err) < 0 &&
              strstr(err, "__metadata__ key k appears twice"),
          "duplicate metadata: %s", err);
    CHECK(st_write("/nonexistent/dir/x.safetensors", NULL, 0, t, 1, err, sizeof err) < 0 &&
              strstr(err, "/nonexistent/dir/x.safetensors.tmp"),
          "unwritable path: %s", err);
}

static void test_file_errors(void)
{
    char err[512] = "";
    rg_model *m = rg_model_load("/nonexistent/dir/model.safetensors", err, sizeof err);
    CHECK(!m && strstr(err, "/nonexistent/dir/model.safetensors: "), "load: %s", err);
    m = rg_model_load("/tmp", err, sizeof err);
    CHECK(!m && strstr(err, "not a regular file"), "load of a directory: %s", err);
    m = make_model("hh8", 2, RG_ATT_OFFLINE, RG_START_ZERO, 30, 1);
    if (!m)
        return;
    CHECK(rg_model_save(m, "/nonexistent/dir/m.safetensors", err, sizeof err) < 0 &&
              strstr(err, "/nonexistent/dir/m.safetensors.tmp"),
          "save to a missing directory: %s", err);
    m->buf[5] = (rg_real)NAN;
    CHECK(rg_model_save(m, tmp_file("nan"), err, sizeof err) < 0 &&
              strstr(err, "enc.part0.weight_ih: value 5 is not finite"),
          "save of a NaN: %s", err);
    CHECK(access(tmp_file("nan"), F_OK) != 0, "file written despite the NaN");
    rg_model_free(m);
}

int main(void)
{
    for (size_t i = 0; i < sizeof filler / sizeof filler[0]; i++)
        filler[i] = 0.25f;
    RUN(test_round_trip_hh8);
    RUN(test_round_trip_sbu15);
    RUN(test_skeleton_json);
    RUN(test_skeleton_json_bad);
    RUN(test_format_errors);
    RUN(test_header_edits);
    RUN(test_model_errors);
    RUN(test_non_finite);
    RUN(test_extensions);
    RUN(test_noise_and_provenance);
    RUN(test_actor_skip_round_trip);
    RUN(test_disc_velocity_round_trip);
    RUN(test_preroll);
    RUN(test_truncations_and_flips);
    RUN(test_safetensors_layer);
    RUN(test_file_errors);
    TEST_END();
}
