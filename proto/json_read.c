/* json_read.c -- JSON text in (json_read.h). */
#include "json_read.h"
#include "base.h"

#include <ctype.h>
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* ---- errors ------------------------------------------------------------------ */

static int vfail(pj_error *e, int code, const char *fmt, va_list ap)
{
    if (e == NULL)
        return -1;
    e->code = code;
    /* the library's one formatter (model/core/base.h); the code is kept here, in
     * e, where it may also be one of the daemon's own */
    rg_verrorf(e->message, sizeof e->message, RG_EINVAL, fmt, ap);
    return -1;
}

int pj_fail(pj_error *e, int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfail(e, code, fmt, ap);
    va_end(ap);
    return -1;
}

int pj_bad(pj_error *e, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfail(e, RG_EINVAL, fmt, ap);
    va_end(ap);
    return -1;
}

/* ---- values -------------------------------------------------------------------- */

const char *pj_type_name(const cJSON *n)
{
    if (n == NULL)
        return "nothing";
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

size_t pj_list_len(const cJSON *node)
{
    const cJSON *it;
    size_t n = 0;
    cJSON_ArrayForEach(it, node)
        n++;
    return n;
}

int pj_member(const cJSON *obj, const char *key, const char *field, const cJSON **out,
              pj_error *e)
{
    const cJSON *it, *found = NULL;
    *out = NULL;
    cJSON_ArrayForEach(it, obj) {
        if (it->string && strcmp(it->string, key) == 0) {
            if (found) {
                if (field && *field)
                    return pj_bad(e, "%s.%s: duplicate key", field, key);
                return pj_bad(e, "%s: duplicate key", key);
            }
            found = it;
        }
    }
    *out = found;
    return 0;
}

/* Largest magnitude that converts to a finite rg_real (half an ulp above
 * FLT_MAX rounds to infinity). */
#ifdef RG_DOUBLE
#define REAL_OK(d) (fabs(d) <= DBL_MAX)
#else
#define REAL_OK(d) (fabs(d) < 0x1.ffffffp127)
#endif

int pj_real(const cJSON *n, double max_coord, rg_real *out)
{
    if (!cJSON_IsNumber(n))
        return PJ_REAL_NOT_NUMBER;
    double d = n->valuedouble;
    if (!isfinite(d) || !REAL_OK(d))
        return PJ_REAL_NOT_FINITE;
    if (max_coord > 0 && fabs(d) > max_coord)
        return PJ_REAL_RANGE;
    if (out)
        *out = (rg_real)d;
    return PJ_REAL_OK;
}

int pj_real_error(pj_error *e, int why, const cJSON *n, double max_coord, const char *field)
{
    if (why == PJ_REAL_NOT_NUMBER)
        return pj_bad(e, "%s: expected a number, got %s", field, pj_type_name(n));
    if (why == PJ_REAL_RANGE)
        return pj_bad(e, "%s: %.9g is out of range, |x| <= %g", field, n->valuedouble,
                      max_coord);
    return pj_bad(e, "%s: not a finite number", field);
}

/* ---- a whole message ---------------------------------------------------------------- */

static int is_ws(char c)
{
    return c == ' ' || c == '\t' || c == '\n' || c == '\r';
}

/* What cJSON lets through but another JSON reader (RFC 8259) would read
 * otherwise or refuse, so that no two readers of one body disagree (as
 * duplicate keys are refused): a \u0000 escape (cJSON's strings end at a
 * NUL, so "hh8\u0000zzz" would name hh8 here and something else elsewhere),
 * a raw control byte in a string, a byte below 0x20 other than space, tab,
 * CR and LF between values (cJSON skips them all as space); and nesting
 * deeper than cJSON's own limit, whose failure would name no reason.  One
 * pass, before any tree is built. */
static int scan_body(const char *body, size_t len, size_t *values, pj_error *e)
{
    int in_str = 0;
    size_t depth = 0;
    /* and, on the way, an upper bound on the values cJSON would make of the
     * body: the root, and one per '[', '{' or ',' outside strings (every list
     * item and object member follows one of those) */
    *values = 1;
    for (size_t i = 0; i < len; i++) {
        unsigned char c = (unsigned char)body[i];
        if (in_str) {
            if (c == '\\') {
                if (i + 5 < len && memcmp(body + i + 1, "u0000", 5) == 0)
                    return pj_bad(e, "body: a string holds \\u0000 (a NUL character) near byte "
                                     "%zu; no field takes one",
                                  i);
                i++;
            } else if (c == '"') {
                in_str = 0;
            } else if (c < 0x20) {
                return pj_bad(e, "body: not valid JSON near byte %zu: a raw control character "
                                 "(byte 0x%02x) in a string; escape it",
                              i, c);
            }
        } else if (c == '"') {
            in_str = 1;
        } else if (c == ',') {
            ++*values;
        } else if (c == '[' || c == '{') {
            ++*values;
            if (++depth > CJSON_NESTING_LIMIT)
                return pj_bad(e, "body: not valid JSON near byte %zu: nested more than %d levels "
                                 "deep",
                              i, CJSON_NESTING_LIMIT);
        } else if (c == ']' || c == '}') {
            depth -= depth > 0;
        } else if (c < 0x20 && !is_ws((char)c)) {
            return pj_bad(e, "body: not valid JSON near byte %zu: a control character (byte "
                             "0x%02x) between values, where JSON allows only space, tab, CR and LF",
                          i, c);
        }
    }
    return 0;
}

/* "near byte pos" and, where the text there says why, the reason. */
static int syntax_error(const char *body, size_t len, size_t pos, pj_error *e)
{
    size_t k = pos < len && (body[pos] == '-' || body[pos] == '+') ? pos + 1 : pos, w = k;
    while (w < len && isalpha((unsigned char)body[w]))
        w++;
    /* the word there, as a whole: nan, inf or infinity in any case ("info" is not) */
    if ((w - k == 3 && (strncasecmp(body + k, "nan", 3) == 0 || strncasecmp(body + k, "inf", 3) == 0)) ||
        (w - k == 8 && strncasecmp(body + k, "infinity", 8) == 0))
        return pj_bad(e, "body: not valid JSON near byte %zu: NaN and Infinity are not JSON "
                         "numbers (every number must be finite)",
                      pos);
    return pj_bad(e, "body: not valid JSON near byte %zu", pos);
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
    if (lim != NULL && lim->max_body > 0 && len > lim->max_body)
        return pj_fail(e, RG_ERANGE, "body: %zu bytes, more than the limit of %zu", len,
                       lim->max_body);
    if (len >= 3 && (unsigned char)body[0] == 0xef && (unsigned char)body[1] == 0xbb &&
        (unsigned char)body[2] == 0xbf)
        return pj_bad(e, "body: starts with a UTF-8 byte order mark (send the JSON without one)");
    for (i = 0; i < len && is_ws(body[i]); i++)
        ;
    if (i == len)
        return pj_bad(e, "body: empty, expected a JSON object");
    size_t values;
    if (scan_body(body, len, &values, e) < 0)
        return -1;
    if (lim != NULL && lim->max_values > 0 && values > lim->max_values)
        return pj_fail(e, RG_ERANGE,
                       "body: more than %zu JSON values, more than a request within the limits "
                       "holds",
                       lim->max_values);
    /* cJSON reads a length-bounded buffer, but a NUL after it costs one copy
     * and makes any reader that looks one byte too far harmless. */
    copy = malloc(len + 1);
    if (copy == NULL)
        return pj_fail(e, RG_ENOMEM, "body: out of memory");
    memcpy(copy, body, len);
    copy[len] = '\0';
    root = cJSON_ParseWithLengthOpts(copy, len, &end, 0);
    pos = (end != NULL && end >= copy && end <= copy + len) ? (size_t)(end - copy) : 0;
    free(copy);
    if (root == NULL)
        return syntax_error(body, len, pos, e);
    for (i = pos; i < len && is_ws(body[i]); i++)
        ;
    if (i < len) {
        cJSON_Delete(root);
        return pj_bad(e, "body: not valid JSON near byte %zu", i);
    }
    if (!cJSON_IsObject(root)) {
        pj_bad(e, "body: expected a JSON object, got %s", pj_type_name(root));
        cJSON_Delete(root);
        return -1;
    }
    *out = root;
    return 0;
}
