/* data_hh.c -- the hh dataset (Bütepage et al. 2020): annotation.txt names
 * each interaction, its annotated frames and its leader; the two people's
 * Kinect frames are in <class>/pair_<P>_rec_<R>_user_<U>.txt, millimetres,
 * y up, 8 upper-body joints (docs/data.md). */
#include "data.h"
#include "model.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#define HH_JOINTS 8
#define HH_VALUES (2 + 3 * HH_JOINTS) /* dt, joint count, coordinates */
#define HH_MAX_PAIR 99
#define HH_MAX_REC 99

static const char hh_letters[] = "wsrp";
static const char *const hh_names[] = {"waving", "shaking", "rocket", "parachute"};

/* One user's file: frames of 8 joints, in metres. */
typedef struct hh_user {
    int frames;
    rg_real *p; /* [frames][8][3] */
} hh_user;

/* One line of annotation.txt. */
typedef struct hh_note {
    int cls, pair, rec, start, stop, leader;
} hh_note;

/* Check one parsed frame line of a user file and append it to u. */
static int add_frame(const rg_lines *r, const double *v, int nv, hh_user *u, size_t *cap,
                     char *err, size_t errlen)
{
    if (nv < 2)
        return rg_fail(err, errlen, "%s:%ld: %d values, expected <dt> <joint count> and %d "
                       "coordinates", r->path, r->line, nv, 3 * HH_JOINTS);
    if (v[0] < 0)
        return rg_fail(err, errlen, "%s:%ld: negative frame time %g", r->path, r->line, v[0]);
    if (v[1] != HH_JOINTS)
        return rg_fail(err, errlen, "%s:%ld: joint count %g, expected %d", r->path, r->line,
                       v[1], HH_JOINTS);
    if (nv != HH_VALUES)
        return rg_fail(err, errlen, "%s:%ld: %d values, expected %d (dt, joint count %d, "
                       "%d coordinates)", r->path, r->line, nv, HH_VALUES, HH_JOINTS,
                       3 * HH_JOINTS);
    void *p = u->p;
    if (rg_grow(&p, cap, ((size_t)u->frames + 1) * 3 * HH_JOINTS, sizeof(rg_real)) < 0)
        return rg_errorf(err, errlen, RG_ENOMEM, "%s:%ld: out of memory", r->path, r->line);
    u->p = p;
    rg_real *dst = u->p + (size_t)u->frames * 3 * HH_JOINTS;
    for (int i = 0; i < 3 * HH_JOINTS; i++)
        dst[i] = (rg_real)(v[2 + i] * 0.001); /* millimetres -> metres */
    u->frames++;
    return 0;
}

/* Read a user file.  Line n is frame n - 1 and lines of the two users are
 * matched by number, so a blank line inside the file would shift every frame
 * after it: only trailing blank lines are allowed. */
static int read_user(const char *path, hh_user *u, char *err, size_t errlen)
{
    rg_lines r;
    double v[HH_VALUES];
    size_t cap = 0;
    long blank = 0;
    int nv, rc;
    u->frames = 0;
    u->p = NULL;
    if (rg_lines_open(&r, path, err, errlen) < 0)
        return -1;
    while ((rc = rg_lines_next_frame(&r, &blank, err, errlen)) > 0) {
        if (rg_parse_numbers(&r, 0, v, HH_VALUES, &nv, err, errlen) < 0 ||
            add_frame(&r, v, nv, u, &cap, err, errlen) < 0) {
            rc = -1;
            break;
        }
    }
    if (rc == 0 && u->frames == 0)
        rc = rg_fail(err, errlen, "%s: no frames", path);
    rg_lines_close(&r);
    if (rc < 0) {
        free(u->p);
        u->p = NULL;
        u->frames = 0;
        return -1;
    }
    return 0;
}

/* A whole white-space separated integer token at *s; advances *s. */
static int int_token(const char **s, long lo, long hi, int *out)
{
    const char *p = *s;
    while (*p == ' ' || *p == '\t')
        p++;
    char *end;
    errno = 0;
    long v = strtol(p, &end, 10);
    if (end == p || errno || (*end && *end != ' ' && *end != '\t') || v < lo || v > hi)
        return -1;
    *out = (int)v;
    *s = end;
    return 0;
}

static int parse_note(const rg_lines *r, hh_note *n, char *err, size_t errlen)
{
    const char *s = r->buf;
    while (*s == ' ' || *s == '\t')
        s++;
    const char *c = strchr(hh_letters, *s);
    if (!*s || !c || (s[1] && s[1] != ' ' && s[1] != '\t'))
        return rg_fail(err, errlen, "%s:%ld: unknown class \"%.8s\" (expected w, s, r or p)",
                       r->path, r->line, s);
    n->cls = (int)(c - hh_letters);
    s++;
    const char *what[] = {"pair 1..99", "recording 0..99", "start frame", "stop frame",
                          "leader 0 or 1"};
    long lo[] = {1, 0, 0, 0, 0}, hi[] = {HH_MAX_PAIR, HH_MAX_REC, RG_DATA_MAX_LINES,
                                         RG_DATA_MAX_LINES, 1};
    int *dst[] = {&n->pair, &n->rec, &n->start, &n->stop, &n->leader};
    for (int i = 0; i < 5; i++)
        if (int_token(&s, lo[i], hi[i], dst[i]) < 0)
            return rg_fail(err, errlen, "%s:%ld: field %d: expected %s (line format: <w|s|r|p> "
                           "<pair> <rec> <start> <stop> <leader>)", r->path, r->line, i + 2,
                           what[i]);
    if (!rg_blank(s))
        return rg_fail(err, errlen, "%s:%ld: more than 6 fields", r->path, r->line);
    if (n->stop <= n->start)
        return rg_fail(err, errlen, "%s:%ld: empty interaction: start %d, stop %d", r->path,
                       r->line, n->start, n->stop);
    return 0;
}

/* Read annotation.txt whole; duplicates are refused, as they would put one
 * interaction in the data twice. */
static int read_notes(const char *path, hh_note **notes, long **lines, int *count, char *err,
                      size_t errlen)
{
    rg_lines r;
    size_t cap = 0, lcap = 0;
    int rc;
    *notes = NULL;
    *lines = NULL;
    *count = 0;
    if (rg_lines_open(&r, path, err, errlen) < 0)
        return -1;
    while ((rc = rg_lines_next(&r, err, errlen)) > 0) {
        hh_note n;
        if (rg_blank(r.buf))
            continue;
        if (parse_note(&r, &n, err, errlen) < 0) {
            rc = -1;
            break;
        }
        for (int i = 0; i < *count && rc > 0; i++) {
            const hh_note *o = &(*notes)[i];
            if (o->cls == n.cls && o->pair == n.pair && o->rec == n.rec)
                rc = rg_fail(err, errlen, "%s:%ld: the interaction of line %ld again", path,
                             r.line, (*lines)[i]);
        }
        void *p = *notes, *q = *lines;
        if (rc > 0 && (rg_grow(&p, &cap, (size_t)*count + 1, sizeof n) < 0 ||
                       rg_grow(&q, &lcap, (size_t)*count + 1, sizeof(long)) < 0))
            rc = rg_errorf(err, errlen, RG_ENOMEM, "%s:%ld: out of memory", path, r.line);
        *notes = p;
        *lines = q;
        if (rc < 0)
            break;
        (*notes)[*count] = n;
        (*lines)[(*count)++] = r.line;
    }
    if (rc == 0 && *count == 0)
        rc = rg_fail(err, errlen, "%s: no interactions", path);
    rg_lines_close(&r);
    return rc < 0 ? -1 : 0;
}

static int user_path(char *buf, size_t n, const char *dir, const hh_note *a, int user)
{
    int k = snprintf(buf, n, "%s/%s/pair_%d_rec_%d_user_%d.txt", dir, hh_names[a->cls], a->pair,
                     a->rec, user);
    return k < 0 || (size_t)k >= n ? -1 : 0;
}

/* Frames [start, stop) of one user into a new array. */
static rg_real *window(const hh_user *u, int start, int stop)
{
    size_t n = (size_t)(stop - start) * 3 * HH_JOINTS;
    rg_real *p = malloc(n * sizeof *p);
    if (p)
        memcpy(p, u->p + (size_t)start * 3 * HH_JOINTS, n * sizeof *p);
    return p;
}

/* Load the two users of one annotated interaction into s. */
static int load_note(const char *dir, const char *notes_path, long line, const hh_note *a,
                     rg_sequence *s, char *err, size_t errlen)
{
    char p1[4096], p2[4096];
    hh_user u[2] = {{0, NULL}, {0, NULL}};
    int rc = -1;
    if (user_path(p1, sizeof p1, dir, a, 1) < 0 || user_path(p2, sizeof p2, dir, a, 2) < 0)
        return rg_fail(err, errlen, "%s:%ld: path too long", notes_path, line);
    if (read_user(p1, &u[0], err, errlen) < 0 || read_user(p2, &u[1], err, errlen) < 0) {
        /* say which annotation wanted the file */
        size_t n = err && errlen ? strlen(err) : 0;
        if (n + 1 < errlen)
            snprintf(err + n, errlen - n, " (for %s:%ld)", notes_path, line);
        goto out;
    }
    /* The files may differ in length; only frames present in both are
     * simultaneous recordings of the pair. */
    int frames = u[0].frames < u[1].frames ? u[0].frames : u[1].frames;
    if (a->stop > frames) {
        rg_fail(err, errlen, "%s:%ld: frames [%d, %d) past the %d frames in both %s and %s",
                notes_path, line, a->start, a->stop, frames, p1, p2);
        goto out;
    }
    const hh_user *lead = &u[a->leader], *other = &u[1 - a->leader];
    s->frames = a->stop - a->start;
    s->joints = HH_JOINTS;
    s->label = a->cls;
    s->subject = a->pair;
    s->a = window(lead, a->start, a->stop);
    s->b = window(other, a->start, a->stop);
    if (!s->a || !s->b) {
        rg_errorf(err, errlen, RG_ENOMEM, "%s: out of memory", p1);
        goto out;
    }
    snprintf(s->source, sizeof s->source, "%s/%s/pair_%d_rec_%d_user_{1,2}.txt", dir,
             hh_names[a->cls], a->pair, a->rec);
    rc = 0;
out:
    free(u[0].p);
    free(u[1].p);
    return rc;
}

int rg_data_load_hh(const char *dir, rg_dataset *out, char *err, size_t errlen)
{
    char path[4096];
    hh_note *notes = NULL;
    long *lines = NULL;
    int count = 0, rc = -1;
    int k = snprintf(path, sizeof path, "%s/annotation.txt", dir);
    if (k < 0 || (size_t)k >= sizeof path)
        return rg_fail(err, errlen, "%s: path too long", dir);
    strcpy(out->skeleton, "hh8");
    out->n_classes = 4;
    for (int c = 0; c < 4; c++)
        strcpy(out->classes[c], hh_names[c]);
    out->fps = 30;
    if (read_notes(path, &notes, &lines, &count, err, errlen) < 0)
        goto out;
    for (int i = 0; i < count; i++) {
        rg_sequence *s = rg_dataset_push(out, err, errlen);
        if (!s || load_note(dir, path, lines[i], &notes[i], s, err, errlen) < 0)
            goto out;
    }
    rc = 0;
out:
    free(notes);
    free(lines);
    return rc;
}
