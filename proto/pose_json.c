/* pose_json.c -- the JSON codec of pose_json.h. */
#include "pose_json.h"

#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- errors ---------------------------------------------------------------- */

void pj_errorf(pj_error *e, int status, const char *type, const char *fmt, ...)
{
    va_list ap;
    if (e == NULL)
        return;
    e->status = status;
    snprintf(e->type, sizeof e->type, "%s", type);
    va_start(ap, fmt);
    vsnprintf(e->message, sizeof e->message, fmt, ap);
    va_end(ap);
}

static int bad(pj_error *e, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static int bad(pj_error *e, const char *fmt, ...)
{
    va_list ap;
    if (e != NULL) {
        e->status = 400;
        snprintf(e->type, sizeof e->type, "invalid_request");
        va_start(ap, fmt);
        vsnprintf(e->message, sizeof e->message, fmt, ap);
        va_end(ap);
    }
    return -1;
}

static int oom(pj_error *e, const char *field)
{
    pj_errorf(e, 500, "internal_error", "%s: out of memory", field);
    return -1;
}

static const char *type_name(const cJSON *n)
{
    if (cJSON_IsNumber(n))
        return "a number";
    if (cJSON_IsString(n))
        return "a string";
    if (cJSON_IsArray(n))
        return "a list";
    if (cJSON_IsObject(n))
        return "an object";
    if (cJSON_IsBool(n))
        return "a boolean";
    if (cJSON_IsNull(n))
        return "null";
    return "something else";
}

/* Items in a list, counted in size_t (cJSON_GetArraySize's int can wrap). */
static size_t list_len(const cJSON *node)
{
    const cJSON *it;
    size_t n = 0;
    cJSON_ArrayForEach(it, node)
        n++;
    return n;
}

/* Length of the valid UTF-8 sequence at s (at most n bytes), 0 if invalid. */
static size_t utf8_len(const unsigned char *s, size_t n)
{
    unsigned c = s[0];
    size_t k, i;
    unsigned cp, min;
    if (c < 0x80)
        return 1;
    if (c >= 0xc2 && c <= 0xdf) {
        k = 2, cp = c & 0x1f, min = 0x80;
    } else if (c >= 0xe0 && c <= 0xef) {
        k = 3, cp = c & 0x0f, min = 0x800;
    } else if (c >= 0xf0 && c <= 0xf4) {
        k = 4, cp = c & 0x07, min = 0x10000;
    } else {
        return 0;
    }
    if (n < k)
        return 0;
    for (i = 1; i < k; i++) {
        if ((s[i] & 0xc0) != 0x80)
            return 0;
        cp = (cp << 6) | (s[i] & 0x3f);
    }
    if (cp < min || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff))
        return 0;
    return k;
}

void pj_quote(char *out, size_t cap, const char *s, size_t max_in)
{
    size_t o = 0, i = 0, n = strlen(s);
    while (i < n && o + 8 < cap) {
        unsigned char c = (unsigned char)s[i];
        if (i >= max_in) {
            memcpy(out + o, "...", 3);
            o += 3;
            break;
        }
        if (c == '"' || c == '\\') {
            out[o++] = '\\';
            out[o++] = (char)c;
            i++;
        } else if (c >= 0x20 && c < 0x7f) {
            out[o++] = (char)c;
            i++;
        } else {
            size_t k = c >= 0x80 ? utf8_len((const unsigned char *)s + i, n - i) : 0;
            if (k > 0) {
                memcpy(out + o, s + i, k);
                o += k;
                i += k;
            } else {
                o += (size_t)snprintf(out + o, cap - o, "\\x%02x", c);
                i++;
            }
        }
    }
    out[o] = '\0';
}

/* "field[i]" into buf; truncates a long field name. */
static const char *sub(char *buf, size_t cap, const char *field, int i)
{
    snprintf(buf, cap, "%s[%d]", field, i);
    return buf;
}

/* ---- parsing ----------------------------------------------------------------- */

static int is_ws(char c)
{
    return c == ' ' || c == '\t' || c == '\n' || c == '\r';
}

/* An upper bound on the values cJSON would make of body: the root, and one
 * per '[', '{' or ',' outside strings (every list item and object member
 * follows one of those). */
static size_t count_values(const char *body, size_t len)
{
    size_t n = 1;
    int in_str = 0;
    for (size_t i = 0; i < len; i++) {
        char c = body[i];
        if (in_str) {
            if (c == '\\')
                i++;
            else if (c == '"')
                in_str = 0;
        } else if (c == '"') {
            in_str = 1;
        } else if (c == '[' || c == '{' || c == ',') {
            n++;
        }
    }
    return n;
}

int pj_parse_json(const char *body, size_t len, const pj_limits *lim, cJSON **out, pj_error *e)
{
    const char *end = NULL;
    char *copy;
    cJSON *root;
    size_t i, pos;

    *out = NULL;
    if (body == NULL)
        len = 0;
    if (lim != NULL && lim->max_body > 0 && len > lim->max_body) {
        pj_errorf(e, 413, "too_large", "body: %zu bytes, more than the limit of %zu", len,
                  lim->max_body);
        return -1;
    }
    if (len >= 3 && (unsigned char)body[0] == 0xef && (unsigned char)body[1] == 0xbb &&
        (unsigned char)body[2] == 0xbf)
        return bad(e, "body: starts with a UTF-8 byte order mark (send the JSON without one)");
    for (i = 0; i < len && is_ws(body[i]); i++)
        ;
    if (i == len)
        return bad(e, "body: empty, expected a JSON object");
    if (lim != NULL && lim->max_values > 0 && count_values(body, len) > lim->max_values) {
        pj_errorf(e, 413, "too_large",
                  "body: more than %zu JSON values, more than a request within the limits holds",
                  lim->max_values);
        return -1;
    }
    /* cJSON reads a length-bounded buffer, but a NUL after it costs one copy
     * and makes any reader that looks one byte too far harmless. */
    copy = malloc(len + 1);
    if (copy == NULL)
        return oom(e, "body");
    memcpy(copy, body, len);
    copy[len] = '\0';
    root = cJSON_ParseWithLengthOpts(copy, len, &end, 0);
    pos = (end != NULL && end >= copy && end <= copy + len) ? (size_t)(end - copy) : 0;
    free(copy);
    if (root == NULL)
        return bad(e, "body: not valid JSON near byte %zu", pos);
    for (i = pos; i < len && is_ws(body[i]); i++)
        ;
    if (i < len) {
        cJSON_Delete(root);
        return bad(e, "body: not valid JSON near byte %zu", i);
    }
    if (!cJSON_IsObject(root)) {
        bad(e, "body: expected a JSON object, got %s", type_name(root));
        cJSON_Delete(root);
        return -1;
    }
    *out = root;
    return 0;
}

/* Largest magnitude that converts to a finite rg_real (half an ulp above
 * FLT_MAX rounds to infinity). */
#ifdef RG_DOUBLE
#define REAL_LIMIT DBL_MAX
#define REAL_OK(d) (fabs(d) <= REAL_LIMIT)
#else
#define REAL_LIMIT 0x1.ffffffp127
#define REAL_OK(d) (fabs(d) < REAL_LIMIT)
#endif

int pj_parse_pose_lim(const cJSON *node, int joints, const char *field, const pj_limits *lim,
                      rg_real *out, pj_error *e)
{
    const cJSON *joint, *num;
    int j, k;
    size_t n;
    double max_coord = (lim != NULL && lim->max_coord > 0) ? lim->max_coord : 0;

    if (field == NULL)
        field = "pose";
    if (joints < 1 || joints > RG_MAX_JOINTS) {
        pj_errorf(e, 500, "internal_error", "%s: bad joint count %d", field, joints);
        return -1;
    }
    if (!cJSON_IsArray(node))
        return bad(e, "%s: expected a list of %d joints, got %s", field, joints,
                   node ? type_name(node) : "nothing");
    n = list_len(node);
    if (n != (size_t)joints)
        return bad(e, "%s: expected %d joints, got %zu", field, joints, n);
    j = 0;
    cJSON_ArrayForEach(joint, node) {
        if (!cJSON_IsArray(joint))
            return bad(e, "%s[%d]: expected a list of 3 numbers, got %s", field, j,
                       type_name(joint));
        n = list_len(joint);
        if (n != 3)
            return bad(e, "%s[%d]: expected 3 numbers, got %zu", field, j, n);
        k = 0;
        cJSON_ArrayForEach(num, joint) {
            double d;
            if (!cJSON_IsNumber(num))
                return bad(e, "%s[%d][%d]: expected a number, got %s", field, j, k,
                           type_name(num));
            d = num->valuedouble;
            if (!isfinite(d) || !REAL_OK(d))
                return bad(e, "%s[%d][%d]: not a finite number", field, j, k);
            if (max_coord > 0 && fabs(d) > max_coord)
                return bad(e, "%s[%d][%d]: %.9g is out of range, |x| <= %g", field, j, k, d,
                           max_coord);
            if (out != NULL)
                out[j * 3 + k] = (rg_real)d;
            k++;
        }
        j++;
    }
    return 0;
}

int pj_parse_pose(const cJSON *node, int joints, const char *field, rg_real *out, pj_error *e)
{
    return pj_parse_pose_lim(node, joints, field, NULL, out, e);
}

int pj_parse_sequence(const cJSON *node, int joints, const char *field, const pj_limits *lim,
                      rg_real **out, int *frames, pj_error *e)
{
    const cJSON *pose;
    char name[96];
    rg_real *buf;
    size_t per, n;
    int t;

    *out = NULL;
    *frames = 0;
    if (field == NULL)
        field = "actor";
    if (joints < 1 || joints > RG_MAX_JOINTS) {
        pj_errorf(e, 500, "internal_error", "%s: bad joint count %d", field, joints);
        return -1;
    }
    if (node == NULL)
        return bad(e, "%s: missing, expected a non-empty list of frames", field);
    if (!cJSON_IsArray(node))
        return bad(e, "%s: expected a non-empty list of frames, got %s", field,
                   type_name(node));
    n = list_len(node);
    if (n == 0)
        return bad(e, "%s: expected a non-empty list of frames", field);
    if (lim != NULL && lim->max_frames > 0 && n > (size_t)lim->max_frames) {
        pj_errorf(e, 413, "too_large", "%s: %zu frames, more than the limit of %d", field, n,
                  lim->max_frames);
        return -1;
    }
    if (n > INT_MAX) {
        pj_errorf(e, 413, "too_large", "%s: %zu frames, more than the limit of %d", field, n,
                  INT_MAX);
        return -1;
    }
    per = (size_t)joints * 3;
    if (n > SIZE_MAX / sizeof(rg_real) / per)
        return oom(e, field);
    buf = malloc(n * per * sizeof(rg_real));
    if (buf == NULL)
        return oom(e, field);
    t = 0;
    cJSON_ArrayForEach(pose, node) {
        if (pj_parse_pose_lim(pose, joints, sub(name, sizeof name, field, t), lim,
                              buf + (size_t)t * per, e) < 0) {
            free(buf);
            return -1;
        }
        t++;
    }
    *out = buf;
    *frames = (int)n;
    return 0;
}

int pj_parse_return(const cJSON *node, const char *field, int *want, pj_error *e)
{
    const cJSON *it;
    int i = 0, w = 0;

    *want = 0;
    if (field == NULL)
        field = "return";
    if (node == NULL)
        return 0;
    if (!cJSON_IsArray(node))
        return bad(e, "%s: expected a list of outputs (classes, attention), got %s", field,
                   type_name(node));
    cJSON_ArrayForEach(it, node) {
        if (!cJSON_IsString(it) || it->valuestring == NULL)
            return bad(e, "%s[%d]: expected a string, got %s", field, i, type_name(it));
        if (strcmp(it->valuestring, "classes") == 0) {
            w |= RG_WANT_CLASSES;
        } else if (strcmp(it->valuestring, "attention") == 0) {
            w |= RG_WANT_ATTENTION;
        } else {
            char q[200];
            pj_quote(q, sizeof q, it->valuestring, 40);
            return bad(e, "%s[%d]: unknown output \"%s\", expected classes or attention", field,
                       i, q);
        }
        i++;
    }
    *want = w;
    return 0;
}

int pj_parse_react_request(const char *body, size_t len, const pj_limits *lim, pj_request *out,
                           pj_error *e)
{
    cJSON *root, *it;
    const cJSON *model = NULL, *ret = NULL, *actor = NULL, *rstart = NULL;

    memset(out, 0, sizeof *out);
    if (pj_parse_json(body, len, lim, &root, e) < 0)
        return -1;
    cJSON_ArrayForEach(it, root) {
        const cJSON **slot = NULL;
        const char *k = it->string;
        if (k == NULL)
            continue;
        if (strcmp(k, "model") == 0)
            slot = &model;
        else if (strcmp(k, "return") == 0)
            slot = &ret;
        else if (strcmp(k, "actor") == 0)
            slot = &actor;
        else if (strcmp(k, "reactor_start") == 0)
            slot = &rstart;
        if (slot == NULL)
            continue; /* unknown keys are ignored */
        if (*slot != NULL) {
            bad(e, "%s: duplicate key", k);
            cJSON_Delete(root);
            return -1;
        }
        *slot = it;
    }
    if (model != NULL && (!cJSON_IsString(model) || model->valuestring == NULL)) {
        bad(e, "model: expected a string");
        cJSON_Delete(root);
        return -1;
    }
    if (pj_parse_return(ret, "return", &out->want, e) < 0) {
        cJSON_Delete(root);
        return -1;
    }
    out->root = root;
    out->model = model ? model->valuestring : NULL;
    out->actor_json = actor;
    out->reactor_start_json = rstart;
    return 0;
}

int pj_request_decode(pj_request *rq, int joints, int seeded, const pj_limits *lim,
                      pj_error *e)
{
    free(rq->actor);
    free(rq->reactor_start);
    rq->actor = rq->reactor_start = NULL;
    rq->frames = rq->joints = 0;
    if (joints < 1 || joints > RG_MAX_JOINTS) {
        pj_errorf(e, 500, "internal_error", "model: bad joint count %d", joints);
        return -1;
    }
    if (pj_parse_sequence(rq->actor_json, joints, "actor", lim, &rq->actor, &rq->frames, e) < 0)
        return -1;
    if (rq->reactor_start_json != NULL) {
        if (seeded == 0) {
            bad(e, "reactor_start: not accepted by this model");
            goto fail;
        }
        rq->reactor_start = malloc((size_t)joints * 3 * sizeof(rg_real));
        if (rq->reactor_start == NULL) {
            oom(e, "reactor_start");
            goto fail;
        }
        if (pj_parse_pose_lim(rq->reactor_start_json, joints, "reactor_start", lim,
                              rq->reactor_start, e) < 0)
            goto fail;
    } else if (seeded == 1) {
        bad(e, "reactor_start: required by this model, a list of %d joints", joints);
        goto fail;
    }
    rq->joints = joints;
    return 0;
fail:
    free(rq->actor);
    free(rq->reactor_start);
    rq->actor = rq->reactor_start = NULL;
    rq->frames = 0;
    return -1;
}

void pj_request_free(pj_request *rq)
{
    if (rq == NULL)
        return;
    cJSON_Delete(rq->root);
    free(rq->actor);
    free(rq->reactor_start);
    memset(rq, 0, sizeof *rq);
}

/* ---- output buffer ------------------------------------------------------------ */

void pj_buf_init(pj_buf *b)
{
    memset(b, 0, sizeof *b);
}

void pj_buf_free(pj_buf *b)
{
    free(b->data);
    memset(b, 0, sizeof *b);
}

char *pj_buf_reserve(pj_buf *b, size_t n)
{
    if (b->failed)
        return NULL;
    if (n > SIZE_MAX - b->len - 1) {
        b->failed = 1;
        return NULL;
    }
    if (b->len + n + 1 > b->cap) {
        size_t cap = b->cap ? b->cap : 256;
        char *p;
        while (cap < b->len + n + 1)
            cap = cap > SIZE_MAX / 2 ? SIZE_MAX : cap * 2;
        p = realloc(b->data, cap);
        if (p == NULL) {
            b->failed = 1;
            return NULL;
        }
        b->data = p;
        b->cap = cap;
    }
    return b->data + b->len;
}

void pj_buf_raw(pj_buf *b, const char *s, size_t n)
{
    char *p = pj_buf_reserve(b, n);
    if (p == NULL)
        return;
    memcpy(p, s, n);
    b->len += n;
}

void pj_buf_puts(pj_buf *b, const char *s)
{
    pj_buf_raw(b, s, strlen(s));
}

void pj_buf_char(pj_buf *b, char c)
{
    char *p = pj_buf_reserve(b, 1);
    if (p == NULL)
        return;
    *p = c;
    b->len++;
}

/* Writes v in decimal at p; returns the length. */
static size_t fmt_u64(char *p, unsigned long long v)
{
    char tmp[24];
    size_t n = 0, i;
    do {
        tmp[n++] = (char)('0' + v % 10);
        v /= 10;
    } while (v);
    for (i = 0; i < n; i++)
        p[i] = tmp[n - 1 - i];
    return n;
}

void pj_buf_int(pj_buf *b, long long v)
{
    char *p = pj_buf_reserve(b, 24);
    size_t n = 0;
    unsigned long long u;
    if (p == NULL)
        return;
    if (v < 0) {
        p[n++] = '-';
        u = 0ULL - (unsigned long long)v;
    } else {
        u = (unsigned long long)v;
    }
    n += fmt_u64(p + n, u);
    b->len += n;
}

/* snprintf follows LC_NUMERIC; JSON wants '.'. */
static size_t fix_decimal_point(char *p, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++)
        if (p[i] == ',')
            p[i] = '.';
    return n;
}

static size_t fmt_double17(char *p, size_t cap, double v)
{
    int n = snprintf(p, cap, "%.17g", v);
    if (n < 0 || (size_t)n >= cap)
        return 0;
    return fix_decimal_point(p, (size_t)n);
}

#ifndef RG_DOUBLE
static const double pow10_tab[] = {
    1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11, 1e12, 1e13,
    1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22, 1e23, 1e24, 1e25, 1e26, 1e27,
    1e28, 1e29, 1e30, 1e31, 1e32, 1e33, 1e34, 1e35, 1e36, 1e37, 1e38, 1e39, 1e40, 1e41,
    1e42, 1e43, 1e44, 1e45, 1e46, 1e47, 1e48, 1e49, 1e50, 1e51, 1e52, 1e53, 1e54, 1e55};

/* d * 10^k for |k| <= 55 */
static double scale10(double d, int k)
{
    return k >= 0 ? d * pow10_tab[k] : d / pow10_tab[-k];
}

/* A finite float in "%.9g" style: 9 significant digits, trailing zeros
 * dropped, exponent form below 1e-4 and from 1e9.  Computed in double: d *
 * 10^k has a relative error of at most ~2^-52, so the 9 digits are the
 * correctly rounded ones (ties to even, like printf) except within ~1e-7
 * units of a tie, where the last digit may differ from printf's; either
 * way within 0.5000001 units of the 9th digit, far inside half a float ulp
 * (2^-25 relative): strtof always gives the float back.  Writes at most 16
 * bytes ("-1.23456789e-45"). */
static size_t fmt_f32(char *p, float f)
{
    char dig[16];
    double d = f;
    size_t o = 0, nd, i;
    int e10, e2;
    unsigned long long n;
    double s;

    if (d == 0) {
        if (signbit(d))
            p[o++] = '-';
        p[o++] = '0';
        return o;
    }
    if (d < 0) {
        p[o++] = '-';
        d = -d;
    }
    /* d = m 2^e2, m in [0.5, 1): log10(d) in [(e2-1) log10(2), e2 log10(2)),
     * so this guess is right or one too low; the check below fixes it */
    (void)frexp(d, &e2);
    e10 = (int)floor((e2 - 1) * 0.30102999566398120);
    if (e10 < -46)
        e10 = -46;
    if (e10 > 38)
        e10 = 38;
    s = scale10(d, 8 - e10);
    if (s < 99999999.5) {
        e10--;
        s = scale10(d, 8 - e10);
    } else if (s >= 999999999.5) {
        e10++;
        s = scale10(d, 8 - e10);
    }
    /* round half to even, as printf does: an exact tie (a float times 10^k
     * with k <= 22 that ends in .5) is computed exactly */
    n = (unsigned long long)s;
    if (s - (double)n > 0.5 || (s - (double)n == 0.5 && (n & 1)))
        n++;
    if (n >= 1000000000ULL) {
        n /= 10;
        e10++;
    }
    nd = fmt_u64(dig, n); /* 9 digits */
    while (nd > 1 && dig[nd - 1] == '0')
        nd--;
    if (e10 < -4 || e10 >= 9) {
        int x = e10 < 0 ? -e10 : e10;
        p[o++] = dig[0];
        if (nd > 1) {
            p[o++] = '.';
            memcpy(p + o, dig + 1, nd - 1);
            o += nd - 1;
        }
        p[o++] = 'e';
        p[o++] = e10 < 0 ? '-' : '+';
        if (x < 10)
            p[o++] = '0';
        o += fmt_u64(p + o, (unsigned long long)x);
    } else if (e10 >= 0) {
        size_t ip = (size_t)e10 + 1; /* integer digits */
        for (i = 0; i < ip; i++)
            p[o++] = i < nd ? dig[i] : '0';
        if (nd > ip) {
            p[o++] = '.';
            memcpy(p + o, dig + ip, nd - ip);
            o += nd - ip;
        }
    } else {
        p[o++] = '0';
        p[o++] = '.';
        for (i = 0; i < (size_t)(-e10 - 1); i++)
            p[o++] = '0';
        memcpy(p + o, dig, nd);
        o += nd;
    }
    return o;
}
#endif

/* An rg_real or null; at most REAL_CHARS bytes. */
#define REAL_CHARS 32
static size_t fmt_real(char *p, rg_real v)
{
    if (!isfinite(v)) {
        memcpy(p, "null", 4);
        return 4;
    }
#ifdef RG_DOUBLE
    return fmt_double17(p, REAL_CHARS, v);
#else
    return fmt_f32(p, v);
#endif
}

void pj_buf_real(pj_buf *b, rg_real v)
{
    char *p = pj_buf_reserve(b, REAL_CHARS);
    if (p == NULL)
        return;
    b->len += fmt_real(p, v);
}

void pj_buf_double(pj_buf *b, double v)
{
    char *p;
    if (!isfinite(v)) {
        pj_buf_raw(b, "null", 4);
        return;
    }
    p = pj_buf_reserve(b, 32);
    if (p == NULL)
        return;
    b->len += fmt_double17(p, 32, v);
}

void pj_buf_string(pj_buf *b, const char *s)
{
    static const char hex[] = "0123456789abcdef";
    const unsigned char *u = (const unsigned char *)s;
    size_t n, i, run;
    if (s == NULL) {
        pj_buf_raw(b, "null", 4);
        return;
    }
    n = strlen(s);
    pj_buf_char(b, '"');
    i = 0;
    while (i < n) {
        /* copy the longest run that needs no escaping */
        run = i;
        while (run < n && u[run] >= 0x20 && u[run] < 0x80 && u[run] != '"' && u[run] != '\\')
            run++;
        if (run > i) {
            pj_buf_raw(b, s + i, run - i);
            i = run;
            continue;
        }
        if (u[i] >= 0x80) {
            size_t k = utf8_len(u + i, n - i);
            if (k > 0) {
                pj_buf_raw(b, s + i, k);
                i += k;
            } else {
                pj_buf_raw(b, "\\ufffd", 6);
                i++;
            }
            continue;
        }
        switch (u[i]) {
        case '"': pj_buf_raw(b, "\\\"", 2); break;
        case '\\': pj_buf_raw(b, "\\\\", 2); break;
        case '\b': pj_buf_raw(b, "\\b", 2); break;
        case '\f': pj_buf_raw(b, "\\f", 2); break;
        case '\n': pj_buf_raw(b, "\\n", 2); break;
        case '\r': pj_buf_raw(b, "\\r", 2); break;
        case '\t': pj_buf_raw(b, "\\t", 2); break;
        default: {
            char esc[6] = {'\\', 'u', '0', '0', hex[u[i] >> 4], hex[u[i] & 15]};
            pj_buf_raw(b, esc, 6);
        }
        }
        i++;
    }
    pj_buf_char(b, '"');
}

void pj_buf_reals(pj_buf *b, const rg_real *v, int n)
{
    int i;
    char *p;
    size_t o = 0;
    if (n < 0)
        n = 0;
    if ((size_t)n > (SIZE_MAX - 2) / (REAL_CHARS + 1)) {
        b->failed = 1;
        return;
    }
    p = pj_buf_reserve(b, (size_t)n * (REAL_CHARS + 1) + 2);
    if (p == NULL)
        return;
    p[o++] = '[';
    for (i = 0; i < n; i++) {
        if (i)
            p[o++] = ',';
        o += fmt_real(p + o, v[i]);
    }
    p[o++] = ']';
    b->len += o;
}

void pj_buf_pose(pj_buf *b, const rg_real *v, int joints)
{
    int j;
    pj_buf_char(b, '[');
    for (j = 0; j < joints; j++) {
        if (j)
            pj_buf_char(b, ',');
        pj_buf_reals(b, v + (size_t)j * 3, 3);
    }
    pj_buf_char(b, ']');
}

void pj_buf_poses(pj_buf *b, const rg_real *v, int frames, int joints)
{
    int t;
    pj_buf_char(b, '[');
    for (t = 0; t < frames; t++) {
        if (t)
            pj_buf_char(b, ',');
        pj_buf_pose(b, v + (size_t)t * joints * 3, joints);
    }
    pj_buf_char(b, ']');
}

char *pj_buf_finish(pj_buf *b, size_t *len)
{
    char *p;
    if (len != NULL)
        *len = 0;
    if (pj_buf_reserve(b, 0) == NULL) { /* failed, or cannot NUL-terminate */
        pj_buf_free(b);
        return NULL;
    }
    b->data[b->len] = '\0';
    if (len != NULL)
        *len = b->len;
    p = b->data;
    memset(b, 0, sizeof *b);
    return p;
}

/* ---- responses ---------------------------------------------------------------- */

char *pj_encode_react_response(const char *model_name, const rg_reaction *r,
                               const char *const *labels, int want, size_t *len)
{
    pj_buf b;
    int T, J, k, t;

    if (len != NULL)
        *len = 0;
    if (r == NULL || r->frames < 0 || r->joints < 0 ||
        (r->reaction == NULL && r->frames > 0 && r->joints > 0))
        return NULL;
    T = r->frames;
    J = r->joints;
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"model\":");
    pj_buf_string(&b, model_name);
    pj_buf_puts(&b, ",\"frames\":");
    pj_buf_int(&b, T);
    pj_buf_puts(&b, ",\"joints\":");
    pj_buf_int(&b, J);
    pj_buf_puts(&b, ",\"reaction\":");
    pj_buf_poses(&b, r->reaction, T, J);
    if ((want & RG_WANT_CLASSES) && r->probabilities != NULL && r->n_labels > 0) {
        int n = r->n_labels, best = -1;
        pj_buf_puts(&b, ",\"classes\":{\"labels\":[");
        for (k = 0; k < n; k++) {
            if (k)
                pj_buf_char(&b, ',');
            pj_buf_string(&b, labels ? labels[k] : NULL);
        }
        pj_buf_puts(&b, "],\"probabilities\":");
        pj_buf_reals(&b, r->probabilities, n);
        /* the most probable real class: the last label is "synthesized" */
        for (k = 0; k < n - 1; k++)
            if (isfinite(r->probabilities[k]) &&
                (best < 0 || r->probabilities[k] > r->probabilities[best]))
                best = k;
        pj_buf_puts(&b, ",\"predicted\":");
        pj_buf_string(&b, best >= 0 && labels ? labels[best] : NULL);
        pj_buf_puts(&b, "},\"realism\":");
        pj_buf_real(&b, r->realism);
    }
    if ((want & RG_WANT_ATTENTION) && r->attention != NULL) {
        pj_buf_puts(&b, ",\"attention\":[");
        for (t = 0; t < T; t++) {
            if (t)
                pj_buf_char(&b, ',');
            pj_buf_reals(&b, r->attention + (size_t)t * T, T);
        }
        pj_buf_char(&b, ']');
    }
    pj_buf_char(&b, '}');
    return pj_buf_finish(&b, len);
}

char *pj_encode_error(int status, const char *type, const char *message, size_t *len)
{
    pj_buf b;
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"error\":{\"code\":");
    pj_buf_int(&b, status);
    pj_buf_puts(&b, ",\"type\":");
    pj_buf_string(&b, type ? type : "error");
    pj_buf_puts(&b, ",\"message\":");
    pj_buf_string(&b, message ? message : "");
    pj_buf_puts(&b, "}}");
    return pj_buf_finish(&b, len);
}

char *pj_encode_pj_error(const pj_error *e, size_t *len)
{
    return pj_encode_error(e->status, e->type, e->message, len);
}
