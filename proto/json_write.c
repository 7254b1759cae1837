/* json_write.c -- JSON text out (json_write.h): the growable buffer, numbers
 * that read back exactly, escaped strings, and user text quoted in a
 * message. */
#include "json_write.h"

#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- text -------------------------------------------------------------------- */

/* Length of the valid UTF-8 sequence at s (at most n bytes), 0 if invalid. */
size_t pj_utf8_len(const unsigned char *s, size_t n)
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
            size_t k = c >= 0x80 ? pj_utf8_len((const unsigned char *)s + i, n - i) : 0;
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
            size_t k = pj_utf8_len(u + i, n - i);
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
