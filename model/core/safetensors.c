/* safetensors.c -- the strict reader and the writer of safetensors.h. */
#include "safetensors.h"
#include "base.h"

#include <cjson/cJSON.h>

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* The values are copied bit for bit between float and uint32_t. */
_Static_assert(sizeof(float) == 4, "float must be IEEE-754 binary32");

/* JSON numbers are doubles: above 2^53 integers are no longer exact, and no
 * buffer we can hold in memory is that large anyway. */
#define ST_MAX_INT 9007199254740992.0

const char *st_printable(const char *s, char *out, size_t outlen)
{
    if (!outlen)
        return out;
    size_t i = 0, n = 0;
    for (; s && s[i] && n + 1 < outlen && i < 64; i++)
        out[n++] = (s[i] >= 0x20 && s[i] < 0x7f) ? s[i] : '?';
    if (s && s[i] && n + 4 < outlen) {
        memcpy(out + n, "...", 3); /* say that the name was cut */
        n += 3;
    }
    out[n] = '\0';
    return out;
}

/* ---- reader ------------------------------------------------------------ */

static uint64_t get_le64(const unsigned char *p)
{
    uint64_t v = 0;
    for (int i = 7; i >= 0; i--)
        v = v << 8 | p[i];
    return v;
}

float st_f32_at(const st_tensor *t, uint64_t i)
{
    const unsigned char *p = t->data + 4 * i;
    uint32_t u = (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 |
                 (uint32_t)p[3] << 24;
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

/* Length of the UTF-8 sequence that starts at s[0..n), 0 when invalid
 * (overlong forms, surrogates and code points past U+10FFFF included). */
static size_t utf8_seq(const unsigned char *s, size_t n)
{
    unsigned c = s[0];
    size_t len;
    unsigned lo = 0x80, hi = 0xbf; /* allowed range of the second byte */
    if (c < 0x80)
        return 1;
    if (c >= 0xc2 && c <= 0xdf)
        len = 2;
    else if (c >= 0xe0 && c <= 0xef) {
        len = 3;
        if (c == 0xe0)
            lo = 0xa0;
        if (c == 0xed)
            hi = 0x9f;
    } else if (c >= 0xf0 && c <= 0xf4) {
        len = 4;
        if (c == 0xf0)
            lo = 0x90;
        if (c == 0xf4)
            hi = 0x8f;
    } else
        return 0;
    if (len > n || s[1] < lo || s[1] > hi)
        return 0;
    for (size_t i = 2; i < len; i++)
        if (s[i] < 0x80 || s[i] > 0xbf)
            return 0;
    return len;
}

/* The reference requires UTF-8.  Raw control characters cannot appear in
 * JSON except as whitespace; rejecting them also keeps NUL bytes, which
 * would end cJSON's strings early, out of the header. */
static int check_text(const unsigned char *s, size_t n, char *err, size_t errlen)
{
    for (size_t i = 0; i < n;) {
        if (s[i] < 0x20 && s[i] != '\t' && s[i] != '\n' && s[i] != '\r')
            return rg_fail(err, errlen, "header: control byte 0x%02x at offset %zu", s[i], i);
        size_t k = utf8_seq(s + i, n - i);
        if (!k)
            return rg_fail(err, errlen, "header: invalid UTF-8 at offset %zu", i);
        i += k;
    }
    return 0;
}

static int is_ws(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

/* Parse hdr[0..n) (NUL-terminated at n) as one JSON object followed by
 * nothing but whitespace (the writer's padding). */
static cJSON *parse_header(const char *hdr, size_t n, char *err, size_t errlen)
{
    const char *end = NULL;
    cJSON *root = cJSON_ParseWithLengthOpts(hdr, n, &end, 0);
    if (!root) {
        size_t at = (end && end >= hdr && end <= hdr + n) ? (size_t)(end - hdr) : 0;
        rg_fail(err, errlen, "header is not valid JSON (near offset %zu)", at);
        return NULL;
    }
    for (const char *p = end; p < hdr + n; p++)
        if (!is_ws(*p)) {
            rg_fail(err, errlen, "header: unexpected text after the JSON at offset %zu",
                    (size_t)(p - hdr));
            cJSON_Delete(root);
            return NULL;
        }
    if (!cJSON_IsObject(root)) {
        rg_fail(err, errlen, "header is not a JSON object");
        cJSON_Delete(root);
        return NULL;
    }
    /* As the reference: no leading whitespace, and no byte-order mark
     * (which cJSON would skip). */
    if (hdr[0] != '{') {
        rg_fail(err, errlen, "header does not start with '{'");
        cJSON_Delete(root);
        return NULL;
    }
    return root;
}

/* A JSON number that is a non-negative integer small enough to be exact. */
static int json_uint(const cJSON *v, uint64_t *out)
{
    if (!cJSON_IsNumber(v))
        return -1;
    double d = v->valuedouble;
    if (!(d >= 0 && d <= ST_MAX_INT) || (double)(uint64_t)d != d)
        return -1;
    *out = (uint64_t)d;
    return 0;
}

static int parse_shape(const cJSON *shape, st_tensor *t, const char *nm, char *err,
                       size_t errlen)
{
    if (!cJSON_IsArray(shape))
        return rg_fail(err, errlen, "tensor %s: shape is not an array", nm);
    int n = cJSON_GetArraySize(shape);
    if (n > ST_MAX_DIMS)
        return rg_fail(err, errlen, "tensor %s: shape has %d dimensions, at most %d", nm, n,
                       ST_MAX_DIMS);
    t->ndim = n;
    t->numel = 1;
    int i = 0;
    for (const cJSON *v = shape->child; v; v = v->next, i++) {
        if (json_uint(v, &t->shape[i]) < 0)
            return rg_fail(err, errlen, "tensor %s: shape[%d] is not a non-negative integer",
                           nm, i);
        /* The byte count numel * 4 must fit too. */
        if (t->shape[i] && t->numel > (UINT64_MAX / 4) / t->shape[i])
            return rg_fail(err, errlen, "tensor %s: shape overflows", nm);
        t->numel *= t->shape[i];
    }
    return 0;
}

static int parse_offsets(const cJSON *off, st_tensor *t, uint64_t data_len, const char *nm,
                         char *err, size_t errlen)
{
    if (!cJSON_IsArray(off) || cJSON_GetArraySize(off) != 2 ||
        json_uint(off->child, &t->begin) < 0 || json_uint(off->child->next, &t->end) < 0)
        return rg_fail(err, errlen,
                       "tensor %s: data_offsets is not [begin, end] of non-negative integers",
                       nm);
    if (t->begin > t->end)
        return rg_fail(err, errlen, "tensor %s: data_offsets [%llu, %llu] end before they begin",
                       nm, (unsigned long long)t->begin, (unsigned long long)t->end);
    if (t->end > data_len)
        return rg_fail(err, errlen,
                       "tensor %s: data_offsets [%llu, %llu] past the end of the data (%llu bytes)",
                       nm, (unsigned long long)t->begin, (unsigned long long)t->end,
                       (unsigned long long)data_len);
    if (t->end - t->begin != t->numel * 4)
        return rg_fail(err, errlen,
                       "tensor %s: data_offsets [%llu, %llu] hold %llu bytes, its shape needs %llu",
                       nm, (unsigned long long)t->begin, (unsigned long long)t->end,
                       (unsigned long long)(t->end - t->begin),
                       (unsigned long long)(t->numel * 4));
    return 0;
}

static int parse_tensor(const cJSON *item, const st_file *f, st_tensor *t, char *err,
                        size_t errlen)
{
    char nm[80];
    st_printable(item->string, nm, sizeof nm);
    memset(t, 0, sizeof *t);
    t->name = item->string;
    if (!cJSON_IsObject(item))
        return rg_fail(err, errlen, "tensor %s: not a JSON object", nm);
    const cJSON *dtype = cJSON_GetObjectItemCaseSensitive(item, "dtype");
    if (!cJSON_IsString(dtype))
        return rg_fail(err, errlen, "tensor %s: no dtype", nm);
    if (strcmp(dtype->valuestring, "F32") != 0) {
        char dt[80];
        return rg_fail(err, errlen, "tensor %s: dtype %s, expected F32", nm,
                       st_printable(dtype->valuestring, dt, sizeof dt));
    }
    if (parse_shape(cJSON_GetObjectItemCaseSensitive(item, "shape"), t, nm, err, errlen) < 0 ||
        parse_offsets(cJSON_GetObjectItemCaseSensitive(item, "data_offsets"), t, f->data_len,
                      nm, err, errlen) < 0)
        return -1;
    t->data = f->data + t->begin;
    return 0;
}

static int parse_metadata(const cJSON *md, st_file *f, char *err, size_t errlen)
{
    if (!cJSON_IsObject(md))
        return rg_fail(err, errlen, "__metadata__ is not a JSON object");
    int n = cJSON_GetArraySize(md);
    f->meta = calloc(n ? (size_t)n : 1, sizeof *f->meta);
    if (!f->meta)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for %d metadata entries", n);
    for (const cJSON *v = md->child; v; v = v->next) {
        char nm[80];
        if (!cJSON_IsString(v))
            return rg_fail(err, errlen, "__metadata__ %s: value is not a string",
                           st_printable(v->string, nm, sizeof nm));
        f->meta[f->n_meta].key = v->string;
        f->meta[f->n_meta++].value = v->valuestring;
    }
    return 0;
}

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(const char *const *)a, *(const char *const *)b);
}

/* Every key of obj once: a duplicate would make lookups ambiguous. */
static int check_unique(const cJSON *obj, const char *what, char *err, size_t errlen)
{
    int n = cJSON_GetArraySize(obj), i = 0;
    if (n < 2)
        return 0;
    const char **k = malloc((size_t)n * sizeof *k);
    if (!k)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for %d %s", n, what);
    for (const cJSON *v = obj->child; v; v = v->next)
        k[i++] = v->string;
    qsort(k, (size_t)n, sizeof *k, cmp_str);
    int rc = 0;
    for (i = 1; i < n && rc == 0; i++)
        if (strcmp(k[i - 1], k[i]) == 0) {
            char nm[80];
            rc = rg_fail(err, errlen, "%s %s appears twice", what,
                         st_printable(k[i], nm, sizeof nm));
        }
    free(k);
    return rc;
}

static int cmp_span(const void *a, const void *b)
{
    const st_tensor *x = *(const st_tensor *const *)a, *y = *(const st_tensor *const *)b;
    if (x->begin != y->begin)
        return x->begin < y->begin ? -1 : 1;
    if (x->end != y->end)
        return x->end < y->end ? -1 : 1;
    return strcmp(x->name, y->name);
}

static int report_tiling(const st_tensor *prev, const st_tensor *t, uint64_t at, char *err,
                         size_t errlen)
{
    char a[80], b[80];
    if (t->begin < at)
        return rg_fail(err, errlen, "tensors %s and %s overlap: data_offsets [%llu, %llu] and "
                                    "[%llu, %llu]",
                       st_printable(prev->name, a, sizeof a), st_printable(t->name, b, sizeof b),
                       (unsigned long long)prev->begin, (unsigned long long)prev->end,
                       (unsigned long long)t->begin, (unsigned long long)t->end);
    return rg_fail(err, errlen, "data bytes [%llu, %llu) before tensor %s belong to no tensor",
                   (unsigned long long)at, (unsigned long long)t->begin,
                   st_printable(t->name, b, sizeof b));
}

/* As in the reference, the tensors must tile the byte buffer exactly: no
 * overlap (two tensors sharing bytes), no gap, nothing after the last. */
static int check_tiling(const st_file *f, char *err, size_t errlen)
{
    int n = f->n_tensors, rc = 0;
    const st_tensor **s = malloc((n ? (size_t)n : 1) * sizeof *s);
    if (!s)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for %d tensors", n);
    for (int i = 0; i < n; i++)
        s[i] = &f->tensors[i];
    qsort(s, (size_t)n, sizeof *s, cmp_span);
    uint64_t at = 0;
    for (int i = 0; i < n && rc == 0; i++) {
        if (s[i]->begin != at)
            rc = report_tiling(i ? s[i - 1] : NULL, s[i], at, err, errlen);
        at = s[i]->end;
    }
    if (rc == 0 && at != f->data_len)
        rc = rg_fail(err, errlen, "data bytes [%llu, %llu) after the last tensor belong to no "
                                  "tensor",
                     (unsigned long long)at, (unsigned long long)f->data_len);
    free(s);
    return rc;
}

/* The header length and the split of buf into header and byte buffer. */
static int split_file(const unsigned char *buf, size_t len, uint64_t *hlen, char *err,
                      size_t errlen)
{
    if (len < 8)
        return rg_fail(err, errlen, "file of %zu bytes is shorter than the 8-byte header length",
                       len);
    uint64_t n = get_le64(buf);
    if (n > ST_MAX_HEADER)
        return rg_fail(err, errlen,
                       "header length %llu exceeds the limit of %llu bytes (not a safetensors "
                       "file?)",
                       (unsigned long long)n, (unsigned long long)ST_MAX_HEADER);
    if (n > len - 8)
        return rg_fail(err, errlen,
                       "header length %llu is past the end of the file (%zu bytes; truncated, or "
                       "not a safetensors file?)",
                       (unsigned long long)n, len);
    *hlen = n;
    return 0;
}

static int parse_entries(const cJSON *root, st_file *f, char *err, size_t errlen)
{
    int n = cJSON_GetArraySize(root);
    f->tensors = calloc(n ? (size_t)n : 1, sizeof *f->tensors);
    if (!f->tensors)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for %d tensors", n);
    for (const cJSON *v = root->child; v; v = v->next) {
        int rc = strcmp(v->string, "__metadata__") == 0
                     ? parse_metadata(v, f, err, errlen)
                     : parse_tensor(v, f, &f->tensors[f->n_tensors++], err, errlen);
        if (rc < 0)
            return rc;
    }
    return 0;
}

int st_parse(const unsigned char *buf, size_t len, st_file *out, char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    uint64_t n = 0;
    if (split_file(buf, len, &n, err, errlen) < 0 ||
        check_text(buf + 8, (size_t)n, err, errlen) < 0)
        return -1;
    /* A NUL-terminated copy: cJSON then cannot read past the header
     * whatever it contains. */
    char *hdr = malloc((size_t)n + 1);
    if (!hdr)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for a header of %llu bytes",
                         (unsigned long long)n);
    memcpy(hdr, buf + 8, (size_t)n);
    hdr[n] = '\0';
    cJSON *root = parse_header(hdr, (size_t)n, err, errlen);
    free(hdr);
    if (!root)
        return -1;
    out->json = root;
    out->data = buf + 8 + n;
    out->data_len = len - 8 - n;
    int rc;
    if ((rc = check_unique(root, "header key", err, errlen)) < 0 ||
        (rc = parse_entries(root, out, err, errlen)) < 0 ||
        (rc = check_unique(cJSON_GetObjectItemCaseSensitive(root, "__metadata__"),
                           "__metadata__ key", err, errlen)) < 0 ||
        (rc = check_tiling(out, err, errlen)) < 0) {
        st_free(out);
        return rc;
    }
    return 0;
}

void st_free(st_file *f)
{
    if (!f)
        return;
    free(f->tensors);
    free(f->meta);
    cJSON_Delete(f->json);
    memset(f, 0, sizeof *f);
}

const st_tensor *st_find(const st_file *f, const char *name)
{
    for (int i = 0; i < f->n_tensors; i++)
        if (strcmp(f->tensors[i].name, name) == 0)
            return &f->tensors[i];
    return NULL;
}

const char *st_meta_get(const st_file *f, const char *key)
{
    for (int i = 0; i < f->n_meta; i++)
        if (strcmp(f->meta[i].key, key) == 0)
            return f->meta[i].value;
    return NULL;
}

/* ---- writer ------------------------------------------------------------ */

/* cJSON does not take ownership of an item it failed to add. */
static int add_item(cJSON *obj, const char *key, cJSON *item)
{
    if (!item)
        return -1;
    cJSON_bool ok = key ? cJSON_AddItemToObject(obj, key, item) : cJSON_AddItemToArray(obj, item);
    if (!ok) {
        cJSON_Delete(item);
        return -1;
    }
    return 0;
}

static int check_out_tensor(const st_out_tensor *t, int i, uint64_t *bytes, char *err,
                            size_t errlen)
{
    char nm[80];
    if (!t->name)
        return rg_fail(err, errlen, "tensor %d: no name", i);
    if (strcmp(t->name, "__metadata__") == 0)
        return rg_fail(err, errlen, "tensor %d: the name __metadata__ is reserved", i);
    st_printable(t->name, nm, sizeof nm);
    if (t->ndim < 0 || t->ndim > ST_MAX_DIMS)
        return rg_fail(err, errlen, "tensor %s: %d dimensions, expected 0..%d", nm, t->ndim,
                       ST_MAX_DIMS);
    uint64_t numel = 1;
    for (int d = 0; d < t->ndim; d++) {
        if (t->shape[d] && numel > (uint64_t)(ST_MAX_INT / 4) / t->shape[d])
            return rg_fail(err, errlen, "tensor %s: shape overflows", nm);
        numel *= t->shape[d];
    }
    if (numel && !t->data)
        return rg_fail(err, errlen, "tensor %s: no data", nm);
    *bytes = numel * 4;
    return 0;
}

/* Each array joins o before it is filled, so that deleting o frees all. */
static cJSON *tensor_json(const st_out_tensor *t, uint64_t begin, uint64_t end)
{
    cJSON *o = cJSON_CreateObject(), *shape, *off;
    if (!o || add_item(o, "dtype", cJSON_CreateString("F32")) < 0)
        goto err;
    if (add_item(o, "shape", shape = cJSON_CreateArray()) < 0)
        goto err;
    for (int i = 0; i < t->ndim; i++)
        if (add_item(shape, NULL, cJSON_CreateNumber((double)t->shape[i])) < 0)
            goto err;
    if (add_item(o, "data_offsets", off = cJSON_CreateArray()) < 0 ||
        add_item(off, NULL, cJSON_CreateNumber((double)begin)) < 0 ||
        add_item(off, NULL, cJSON_CreateNumber((double)end)) < 0)
        goto err;
    return o;
err:
    cJSON_Delete(o);
    return NULL;
}

/* The header JSON: __metadata__ first, then the tensors in order. */
static cJSON *header_json(const st_meta *meta, int n_meta, const st_out_tensor *t, int n,
                          const uint64_t *bytes)
{
    cJSON *root = cJSON_CreateObject();
    int rc = root ? 0 : -1;
    if (rc == 0 && n_meta > 0) {
        cJSON *md = cJSON_CreateObject();
        rc = add_item(root, "__metadata__", md);
        for (int i = 0; i < n_meta && rc == 0; i++)
            rc = add_item(md, meta[i].key, cJSON_CreateString(meta[i].value));
    }
    uint64_t at = 0;
    for (int i = 0; i < n && rc == 0; i++) {
        rc = add_item(root, t[i].name, tensor_json(&t[i], at, at + bytes[i]));
        at += bytes[i];
    }
    if (rc == 0)
        return root;
    cJSON_Delete(root);
    return NULL;
}

static void put_f32(unsigned char *p, float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    for (int i = 0; i < 4; i++)
        p[i] = (unsigned char)(u >> 8 * i);
}

/* The inputs a reader would reject, refused before anything is built. */
static int check_inputs(const st_meta *meta, int n_meta, const st_out_tensor *t, int n,
                        uint64_t *bytes, uint64_t *total, char *err, size_t errlen)
{
    if (n < 0 || n_meta < 0)
        return rg_fail(err, errlen, "negative count of tensors or metadata");
    for (int i = 0; i < n_meta; i++)
        if (!meta[i].key || !meta[i].value)
            return rg_fail(err, errlen, "metadata entry %d: NULL key or value", i);
    *total = 0;
    for (int i = 0; i < n; i++) {
        if (check_out_tensor(&t[i], i, &bytes[i], err, errlen) < 0)
            return -1;
        *total += bytes[i];
        if (*total > (uint64_t)ST_MAX_INT || *total > SIZE_MAX / 2)
            return rg_fail(err, errlen, "tensors too large to write");
    }
    return 0;
}

/* Checks what check_inputs cannot: names unique.  Done on the built header
 * with the reader's own check. */
static int check_built(const cJSON *root, char *err, size_t errlen)
{
    if (check_unique(root, "tensor name", err, errlen) < 0)
        return -1;
    return check_unique(cJSON_GetObjectItemCaseSensitive(root, "__metadata__"), "__metadata__ key",
                        err, errlen);
}

static unsigned char *pack(const char *hdr, const st_out_tensor *t, int n, const uint64_t *bytes,
                           uint64_t total, size_t *outlen)
{
    size_t h = strlen(hdr), pad = (8 - h % 8) % 8, len = 8 + h + pad + (size_t)total;
    unsigned char *buf = malloc(len), *p;
    if (!buf)
        return NULL;
    for (int i = 0; i < 8; i++)
        buf[i] = (unsigned char)((uint64_t)(h + pad) >> 8 * i);
    memcpy(buf + 8, hdr, h);
    memset(buf + 8 + h, ' ', pad);
    p = buf + 8 + h + pad;
    for (int i = 0; i < n; i++)
        for (uint64_t k = 0; k < bytes[i] / 4; k++, p += 4)
            put_f32(p, t[i].data[k]);
    *outlen = len;
    return buf;
}

int st_build(const st_meta *meta, int n_meta, const st_out_tensor *t, int n_tensors,
             unsigned char **out, size_t *outlen, char *err, size_t errlen)
{
    *out = NULL;
    *outlen = 0;
    int rc = -1;
    uint64_t total = 0;
    uint64_t *bytes = malloc((n_tensors > 0 ? (size_t)n_tensors : 1) * sizeof *bytes);
    cJSON *root = NULL;
    char *hdr = NULL;
    if (!bytes) {
        rc = rg_errorf(err, errlen, RG_ENOMEM, "out of memory");
        goto err;
    }
    if ((rc = check_inputs(meta, n_meta, t, n_tensors, bytes, &total, err, errlen)) < 0)
        goto err;
    root = header_json(meta, n_meta, t, n_tensors, bytes);
    if (!root || !(hdr = cJSON_PrintUnformatted(root))) {
        rc = rg_errorf(err, errlen, RG_ENOMEM, "out of memory building the header");
        goto err;
    }
    if ((rc = check_built(root, err, errlen)) < 0)
        goto err;
    if (!(*out = pack(hdr, t, n_tensors, bytes, total, outlen))) {
        rc = rg_errorf(err, errlen, RG_ENOMEM, "out of memory for a file of %llu bytes",
                       (unsigned long long)total);
        goto err;
    }
    rc = 0;
err:
    cJSON_free(hdr);
    cJSON_Delete(root);
    free(bytes);
    return rc;
}

static int write_all(const char *tmp, const unsigned char *buf, size_t len, char *err,
                     size_t errlen)
{
    FILE *f = fopen(tmp, "wb");
    if (!f)
        return rg_errorf(err, errlen, rg_status_of_errno(errno), "%s: %s", tmp, strerror(errno));
    int rc = 0;
    if (fwrite(buf, 1, len, f) != len || fflush(f) != 0)
        rc = rg_errorf(err, errlen, RG_EIO, "%s: write failed: %s", tmp, strerror(errno));
    /* The data must be on disk before the rename makes it the model. */
    else if (fsync(fileno(f)) != 0)
        rc = rg_errorf(err, errlen, RG_EIO, "%s: fsync failed: %s", tmp, strerror(errno));
    if (fclose(f) != 0 && rc == 0)
        rc = rg_errorf(err, errlen, RG_EIO, "%s: close failed: %s", tmp, strerror(errno));
    return rc;
}

int st_write(const char *path, const st_meta *meta, int n_meta, const st_out_tensor *t,
             int n_tensors, char *err, size_t errlen)
{
    unsigned char *buf = NULL;
    size_t len = 0, plen = strlen(path);
    char *tmp = malloc(plen + 5);
    int rc = -1;
    if (!tmp) {
        rc = rg_errorf(err, errlen, RG_ENOMEM, "out of memory");
        goto err;
    }
    memcpy(tmp, path, plen);
    memcpy(tmp + plen, ".tmp", 5);
    if ((rc = st_build(meta, n_meta, t, n_tensors, &buf, &len, err, errlen)) < 0)
        goto err;
    if ((rc = write_all(tmp, buf, len, err, errlen)) < 0) {
        remove(tmp);
        goto err;
    }
    if (rename(tmp, path) != 0) {
        rc = rg_errorf(err, errlen, RG_EIO, "rename %s to %s: %s", tmp, path, strerror(errno));
        remove(tmp);
        goto err;
    }
    rc = 0;
err:
    free(buf);
    free(tmp);
    return rc;
}
