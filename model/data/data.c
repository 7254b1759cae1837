/* data.c -- what the dataset loaders share: a bounded line reader, number
 * parsing with messages that name file and line, geometric growth, and the
 * dataset container itself. */
#include "data.h"
#include "model.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* A coordinate beyond a kilometre (in the file's own unit, millimetres or
 * normalized image coordinates) is a corrupt file, not a pose. */
#define RG_DATA_MAX_ABS 1e6

int rg_lines_open(rg_lines *r, const char *path, char *err, size_t errlen)
{
    r->path = path;
    r->line = 0;
    r->buf = NULL;
    r->f = fopen(path, "rb");
    if (!r->f)
        return rg_fail(err, errlen, "%s: cannot open: %s", path, strerror(errno));
    r->buf = malloc(RG_DATA_MAX_LINE);
    if (!r->buf) {
        fclose(r->f);
        r->f = NULL;
        return rg_errorf(err, errlen, RG_ENOMEM, "%s: out of memory", path);
    }
    return 0;
}

int rg_lines_next(rg_lines *r, char *err, size_t errlen)
{
    if (!fgets(r->buf, RG_DATA_MAX_LINE, r->f)) {
        if (ferror(r->f))
            return rg_fail(err, errlen, "%s:%ld: read error", r->path, r->line + 1);
        return 0;
    }
    r->line++;
    if (r->line > RG_DATA_MAX_LINES)
        return rg_fail(err, errlen, "%s:%ld: more than %d lines", r->path, r->line,
                       RG_DATA_MAX_LINES);
    size_t len = strlen(r->buf);
    /* fgets filled the buffer without reaching a newline: the line is longer
     * than the bound (unless this is the unterminated last line). */
    if (len == RG_DATA_MAX_LINE - 1 && r->buf[len - 1] != '\n' && !feof(r->f))
        return rg_fail(err, errlen, "%s:%ld: line longer than %d bytes", r->path, r->line,
                       RG_DATA_MAX_LINE - 1);
    /* Files come with \n or \r\n endings (the SBU files are \r\n). */
    while (len > 0 && (r->buf[len - 1] == '\n' || r->buf[len - 1] == '\r'))
        r->buf[--len] = '\0';
    return 1;
}

void rg_lines_close(rg_lines *r)
{
    if (r->f)
        fclose(r->f);
    free(r->buf);
    r->f = NULL;
    r->buf = NULL;
}

int rg_blank(const char *s)
{
    while (*s && isspace((unsigned char)*s))
        s++;
    return *s == '\0';
}

int rg_lines_next_frame(rg_lines *r, long *blank, char *err, size_t errlen)
{
    int rc;
    while ((rc = rg_lines_next(r, err, errlen)) > 0) {
        if (!rg_blank(r->buf)) {
            if (*blank)
                return rg_fail(err, errlen, "%s:%ld: empty line inside the frames", r->path,
                               *blank);
            return 1;
        }
        if (!*blank)
            *blank = r->line;
    }
    return rc;
}

/* The token at s, shortened for a message. */
static const char *token_text(const char *s, int comma, char *buf, size_t n)
{
    size_t i = 0;
    while (s[i] && !isspace((unsigned char)s[i]) && !(comma && s[i] == ',') && i + 1 < n) {
        buf[i] = s[i];
        i++;
    }
    buf[i] = '\0';
    return buf;
}

static const char *skip_space(const char *s)
{
    while (*s && isspace((unsigned char)*s))
        s++;
    return s;
}

/* One number at *s; advances *s past it.  A number must end at white space,
 * the end of the line or (comma mode) a comma: "1.5abc" is not a number. */
static int parse_one(const rg_lines *r, const char **s, int comma, int index, double *out,
                     char *err, size_t errlen)
{
    char tok[32];
    char *end;
    double v = strtod(*s, &end);
    if (end == *s || (*end && !isspace((unsigned char)*end) && !(comma && *end == ',')))
        return rg_fail(err, errlen, "%s:%ld: value %d: \"%s\" is not a number", r->path, r->line,
                       index + 1, token_text(*s, comma, tok, sizeof tok));
    /* strtod reads "nan" and "inf" happily; a pose coordinate must be finite. */
    if (!isfinite(v) || fabs(v) > RG_DATA_MAX_ABS)
        return rg_fail(err, errlen, "%s:%ld: value %d: \"%s\" is not a finite coordinate",
                       r->path, r->line, index + 1, token_text(*s, comma, tok, sizeof tok));
    *out = v;
    *s = end;
    return 0;
}

int rg_parse_numbers(const rg_lines *r, int comma, double *v, int max, int *n, char *err,
                     size_t errlen)
{
    const char *s = skip_space(r->buf);
    int k = 0;
    *n = 0;
    while (*s) {
        if (comma && *s == ',')
            return rg_fail(err, errlen, "%s:%ld: value %d is empty", r->path, r->line, k + 1);
        if (k == max)
            return rg_fail(err, errlen, "%s:%ld: more than %d values", r->path, r->line, max);
        if (parse_one(r, &s, comma, k, &v[k], err, errlen) < 0)
            return -1;
        k++;
        s = skip_space(s);
        if (comma && *s == ',') {
            s = skip_space(s + 1);
            if (!*s) /* a trailing comma */
                return rg_fail(err, errlen, "%s:%ld: value %d is empty", r->path, r->line,
                               k + 1);
        } else if (comma && *s) {
            return rg_fail(err, errlen, "%s:%ld: expected a comma after value %d", r->path,
                           r->line, k);
        }
    }
    *n = k;
    return 0;
}

int rg_grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap)
        return 0;
    size_t c = *cap ? *cap : 64;
    while (c < need) {
        if (c > SIZE_MAX / 2)
            return -1;
        c *= 2;
    }
    if (elem && c > SIZE_MAX / elem)
        return -1;
    void *q = realloc(*p, c * elem);
    if (!q)
        return -1;
    *p = q;
    *cap = c;
    return 0;
}

rg_sequence *rg_dataset_push(rg_dataset *d, char *err, size_t errlen)
{
    if (d->n >= RG_DATA_MAX_SEQUENCES) {
        rg_fail(err, errlen, "more than %d sequences", RG_DATA_MAX_SEQUENCES);
        return NULL;
    }
    /* rg_dataset keeps no capacity field: growing by one at a time from 0
     * through rg_grow always leaves 64 * 2^k slots, the least such >= n. */
    size_t cap = 0;
    if (d->n > 0)
        for (cap = 64; cap < (size_t)d->n; cap *= 2)
            ;
    void *p = d->seq;
    if (rg_grow(&p, &cap, (size_t)d->n + 1, sizeof *d->seq) < 0) {
        rg_errorf(err, errlen, RG_ENOMEM, "out of memory for %d sequences", d->n + 1);
        return NULL;
    }
    d->seq = p;
    rg_sequence *s = &d->seq[d->n++];
    memset(s, 0, sizeof *s);
    return s;
}

/* rg_sequence_free is public and in libreact (model/infer/synth.c). */

void rg_dataset_free(rg_dataset *d)
{
    if (!d)
        return;
    for (int i = 0; i < d->n; i++)
        rg_sequence_free(&d->seq[i]);
    free(d->seq);
    memset(d, 0, sizeof *d);
}

double rg_data_travel(const rg_real *p, int frames, int joints)
{
    double sum = 0;
    for (int t = 1; t < frames; t++)
        for (int j = 0; j < joints; j++) {
            const rg_real *q = p + ((size_t)t * joints + j) * 3, *o = q - (size_t)joints * 3;
            double dx = q[0] - o[0], dy = q[1] - o[1], dz = q[2] - o[2];
            sum += sqrt(dx * dx + dy * dy + dz * dz);
        }
    return sum;
}

int rg_data_load(const char *dir, const char *format, const rg_data_opts *opts, rg_dataset *out,
                 char *err, size_t errlen)
{
    static const rg_data_opts defaults = {RG_ACTOR_PERSON1, 0};
    memset(out, 0, sizeof *out);
    if (!opts)
        opts = &defaults;
    if (!dir || !format)
        return rg_fail(err, errlen, "data: a directory and a format are required");
    if (opts->actor_rule != RG_ACTOR_PERSON1 && opts->actor_rule != RG_ACTOR_TRAVEL)
        return rg_fail(err, errlen, "data: actor_rule %d, expected 0 or 1", opts->actor_rule);
    int rc;
    if (strcmp(format, "hh") == 0)
        rc = rg_data_load_hh(dir, out, err, errlen);
    else if (strcmp(format, "sbu") == 0)
        rc = rg_data_load_sbu(dir, opts, out, err, errlen);
    else
        return rg_fail(err, errlen, "data: format \"%s\", expected hh or sbu", format);
    if (rc < 0)
        rg_dataset_free(out);
    return rc;
}
