/* bvh.c -- BVH files in (parse, forward kinematics, the joint map onto a
 * skeleton, units) and out (a hierarchy from a skeleton, rotations solved
 * from positions, the text).  See bvh.h for the conventions. */
#include "bvh.h"
#include "model.h"

#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846
#define DEG (180.0 / PI)
/* Offsets and motion values beyond this are not motion capture, and would
 * overflow float poses once scaled. */
#define MAX_VALUE 1e7
/* Frames the mapped poses may have when the caller sets no limit. */
#define DEFAULT_MAX_POSE_FRAMES 65536

/* ---- small 3x3 algebra (row-major) ------------------------------------------- */

static void mat_identity(double *m)
{
    memset(m, 0, 9 * sizeof *m);
    m[0] = m[4] = m[8] = 1;
}

static void mat_mul(const double *a, const double *b, double *out)
{
    double r[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    memcpy(out, r, sizeof r);
}

static void mat_vec(const double *m, const double *v, double *out)
{
    double r[3];
    for (int i = 0; i < 3; i++)
        r[i] = m[3 * i] * v[0] + m[3 * i + 1] * v[1] + m[3 * i + 2] * v[2];
    memcpy(out, r, sizeof r);
}

static void mat_tvec(const double *m, const double *v, double *out) /* m^T v */
{
    double r[3];
    for (int i = 0; i < 3; i++)
        r[i] = m[i] * v[0] + m[3 + i] * v[1] + m[6 + i] * v[2];
    memcpy(out, r, sizeof r);
}

/* The rotation of `deg` degrees about axis 0 (x), 1 (y) or 2 (z). */
static void mat_axis(int axis, double deg, double *m)
{
    double c = cos(deg / DEG), s = sin(deg / DEG);
    mat_identity(m);
    int a = (axis + 1) % 3, b = (axis + 2) % 3;
    m[3 * a + a] = c;
    m[3 * a + b] = -s;
    m[3 * b + a] = s;
    m[3 * b + b] = c;
}

static double dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross3(const double *a, const double *b, double *out)
{
    double r[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                   a[0] * b[1] - a[1] * b[0]};
    memcpy(out, r, sizeof r);
}

/* v / |v|; 0 (and v untouched) when |v| is below eps. */
static int normalize3(double *v, double eps)
{
    double n = sqrt(dot3(v, v));
    if (!(n > eps))
        return 0;
    v[0] /= n;
    v[1] /= n;
    v[2] /= n;
    return 1;
}

/* The shortest-arc rotation taking unit u onto unit v.  Opposite vectors
 * turn half a circle about the axis perpendicular to u nearest to the
 * basis vector u is least aligned with, so the choice is deterministic. */
static void mat_swing(const double *u, const double *v, double *m)
{
    double k[3], c = dot3(u, v);
    cross3(u, v, k);
    double s = sqrt(dot3(k, k));
    if (s < 1e-12) {
        mat_identity(m);
        if (c > 0)
            return;
        double e[3] = {0, 0, 0};
        int i = fabs(u[0]) <= fabs(u[1]) && fabs(u[0]) <= fabs(u[2]) ? 0
                : fabs(u[1]) <= fabs(u[2])                          ? 1
                                                                    : 2;
        e[i] = 1;
        cross3(u, e, k);
        normalize3(k, 0);
        for (int a = 0; a < 3; a++) /* R = 2 k k^T - I */
            for (int b = 0; b < 3; b++)
                m[3 * a + b] = 2 * k[a] * k[b] - (a == b);
        return;
    }
    k[0] /= s;
    k[1] /= s;
    k[2] /= s;
    double K[9] = {0, -k[2], k[1], k[2], 0, -k[0], -k[1], k[0], 0}, K2[9];
    mat_mul(K, K, K2);
    mat_identity(m);
    for (int i = 0; i < 9; i++)
        m[i] += s * K[i] + (1 - c) * K2[i];
}

/* R = [e1 e2 e3] (columns) of the frame whose first axis is unit a and
 * whose second is b made orthogonal to a; 0 when b is (nearly) along a. */
static int mat_frame(const double *a, const double *b, double *m)
{
    double e2[3], e3[3], d = dot3(a, b);
    for (int i = 0; i < 3; i++)
        e2[i] = b[i] - d * a[i];
    if (!normalize3(e2, 1e-6))
        return 0;
    cross3(a, e2, e3);
    for (int i = 0; i < 3; i++) {
        m[3 * i] = a[i];
        m[3 * i + 1] = e2[i];
        m[3 * i + 2] = e3[i];
    }
    return 1;
}

/* ---- errors -------------------------------------------------------------------- */

typedef struct lexer {
    const char *p, *end;
    int line;
    const char *name;
    char *err;
    size_t errlen;
} lexer;

static int lex_fail(const lexer *lx, int line, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static int lex_fail(const lexer *lx, int line, const char *fmt, ...)
{
    if (lx->err && lx->errlen) {
        char msg[256];
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(msg, sizeof msg, fmt, ap);
        va_end(ap);
        snprintf(lx->err, lx->errlen, "%s:%d: %s", lx->name, line, msg);
    }
    return -1;
}

/* ---- the tokenizer: whitespace-separated words, with line numbers ------------ */

typedef struct token {
    const char *s;
    size_t n; /* 0 at the end of the text */
    int line;
} token;

static token lex_next(lexer *lx)
{
    while (lx->p < lx->end && isspace((unsigned char)*lx->p)) {
        if (*lx->p == '\n')
            lx->line++;
        lx->p++;
    }
    token t = {lx->p, 0, lx->line};
    while (lx->p < lx->end && !isspace((unsigned char)*lx->p))
        lx->p++;
    t.n = (size_t)(lx->p - t.s);
    return t;
}

static int tok_is(token t, const char *word)
{
    size_t n = strlen(word);
    return t.n == n && memcmp(t.s, word, n) == 0;
}

static int tok_is_ci(token t, const char *word)
{
    size_t n = strlen(word);
    if (t.n != n)
        return 0;
    for (size_t i = 0; i < n; i++)
        if (tolower((unsigned char)t.s[i]) != tolower((unsigned char)word[i]))
            return 0;
    return 1;
}

/* A word of the text, quoted for a message: printable ASCII, at most 24 bytes. */
static const char *tok_show(token t, char *buf, size_t cap)
{
    if (!t.n)
        return "the end of the file";
    size_t o = 0;
    buf[o++] = '"';
    for (size_t i = 0; i < t.n && o + 5 < cap; i++) {
        if (i == 24) {
            memcpy(buf + o, "...", 3);
            o += 3;
            break;
        }
        unsigned char c = (unsigned char)t.s[i];
        buf[o++] = c >= 32 && c < 127 && c != '"' ? (char)c : '?';
    }
    buf[o++] = '"';
    buf[o] = 0;
    return buf;
}

static int expect(lexer *lx, const char *word)
{
    token t = lex_next(lx);
    char b[40];
    if (!tok_is(t, word))
        return lex_fail(lx, t.line, "expected %s, got %s", word, tok_show(t, b, sizeof b));
    return 0;
}

/* A finite number of magnitude at most MAX_VALUE, the whole word: 0, or
 * -1 not a number, -2 out of range. */
static int tok_number(token t, double *out)
{
    char buf[64];
    if (t.n == 0 || t.n >= sizeof buf)
        return -1;
    memcpy(buf, t.s, t.n);
    buf[t.n] = 0;
    char *e;
    double v = strtod(buf, &e);
    if (e != buf + t.n)
        return -1;
    if (!isfinite(v) || fabs(v) > MAX_VALUE)
        return -2;
    *out = v;
    return 0;
}

static int number_fail(const lexer *lx, token t, int rc, const char *what)
{
    char b[40];
    if (rc == -2)
        return lex_fail(lx, t.line, "%s: %s is out of range (|x| <= %g)", what,
                        tok_show(t, b, sizeof b), MAX_VALUE);
    return lex_fail(lx, t.line, "%s: expected a number, got %s", what, tok_show(t, b, sizeof b));
}

static int lex_number(lexer *lx, const char *what, double *out)
{
    token t = lex_next(lx);
    int rc = tok_number(t, out);
    return rc ? number_fail(lx, t, rc, what) : 0;
}

/* A whole non-negative integer of at most max. */
static int lex_count(lexer *lx, const char *what, long max, long *out)
{
    token t = lex_next(lx);
    char b[40];
    long v = 0;
    if (t.n == 0 || t.n > 10)
        return lex_fail(lx, t.line, "%s: expected a count, got %s", what,
                        tok_show(t, b, sizeof b));
    for (size_t i = 0; i < t.n; i++) {
        if (!isdigit((unsigned char)t.s[i]))
            return lex_fail(lx, t.line, "%s: expected a count, got %s", what,
                            tok_show(t, b, sizeof b));
        v = v * 10 + (t.s[i] - '0');
    }
    if (v > max)
        return lex_fail(lx, t.line, "%s: %ld, more than the limit of %ld", what, v, max);
    *out = v;
    return 0;
}

/* ---- the parser --------------------------------------------------------------- */

static const char *const channel_names[6] = {"Xposition", "Yposition", "Zposition",
                                              "Xrotation", "Yrotation", "Zrotation"};

void rg_bvh_free(rg_bvh *b)
{
    if (!b)
        return;
    free(b->joints);
    free(b->motion);
    memset(b, 0, sizeof *b);
}

/* A new joint named by the next word, child of parent. */
static int new_joint(lexer *lx, rg_bvh *b, int parent, const char *kind)
{
    token t = lex_next(lx);
    char sb[40];
    if (!t.n || tok_is(t, "{"))
        return lex_fail(lx, t.line, "%s: expected a name, got %s", kind, tok_show(t, sb, sizeof sb));
    if (t.n >= RG_BVH_NAME_LEN)
        return lex_fail(lx, t.line, "%s %s: the name has %zu bytes, at most %d", kind,
                        tok_show(t, sb, sizeof sb), t.n, RG_BVH_NAME_LEN - 1);
    /* a NUL or another control byte would cut the name short or garble a
     * message: a name is printable (UTF-8 beyond ASCII is kept) */
    for (size_t i = 0; i < t.n; i++)
        if ((unsigned char)t.s[i] < 32 || t.s[i] == 127)
            return lex_fail(lx, t.line, "%s %s: a control character (byte %zu) in the name", kind,
                            tok_show(t, sb, sizeof sb), i);
    if (b->n_joints >= RG_BVH_MAX_JOINTS)
        return lex_fail(lx, t.line, "%s: more than %d joints", kind, RG_BVH_MAX_JOINTS);
    rg_bvh_joint *j = &b->joints[b->n_joints];
    memset(j, 0, sizeof *j);
    memcpy(j->name, t.s, t.n);
    j->name[t.n] = 0;
    j->parent = parent;
    b->n_joints++;
    if (expect(lx, "{") < 0)
        return -1;
    token o = lex_next(lx);
    if (!tok_is(o, "OFFSET"))
        return lex_fail(lx, o.line, "%s %s: expected OFFSET, got %s", kind, j->name,
                        tok_show(o, sb, sizeof sb));
    for (int k = 0; k < 3; k++)
        if (lex_number(lx, "OFFSET", &j->offset[k]) < 0)
            return -1;
    /* CHANNELS is optional (a joint without it does not move by itself) */
    const char *save = lx->p;
    int save_line = lx->line;
    token c = lex_next(lx);
    if (!tok_is(c, "CHANNELS")) {
        lx->p = save;
        lx->line = save_line;
        return 0;
    }
    long n;
    int line = c.line;
    if (lex_count(lx, "CHANNELS", 1000000000L, &n) < 0)
        return -1;
    if (n > 6)
        return lex_fail(lx, line, "CHANNELS: %ld channels, expected 0..6", n);
    j->n_channels = (int)n;
    j->first = b->n_channels;
    for (int k = 0; k < (int)n; k++) {
        token w = lex_next(lx);
        int kind_ = -1;
        for (int q = 0; q < 6; q++)
            if (tok_is_ci(w, channel_names[q]))
                kind_ = q;
        if (kind_ < 0)
            return lex_fail(lx, w.line,
                            "CHANNELS of %s: %s is not a channel (Xposition, Yposition, "
                            "Zposition, Xrotation, Yrotation, Zrotation)",
                            j->name, tok_show(w, sb, sizeof sb));
        for (int q = 0; q < k; q++)
            if (j->channel[q] == kind_)
                return lex_fail(lx, w.line, "CHANNELS of %s: %s given twice", j->name,
                                channel_names[kind_]);
        j->channel[k] = kind_;
    }
    b->n_channels += (int)n;
    return 0;
}

int rg_bvh_parse(const char *text, size_t len, const char *name, int max_frames, rg_bvh *out,
                 char *err, size_t errlen)
{
    lexer lx = {text, text ? text + len : NULL, 1, name ? name : "bvh", err, errlen};
    rg_bvh b = {0};
    int stack[RG_BVH_MAX_JOINTS], depth = 0;
    char sb[40];
    memset(out, 0, sizeof *out);
    if (!text)
        return lex_fail(&lx, 1, "no text");
    if (!(b.joints = calloc(RG_BVH_MAX_JOINTS, sizeof *b.joints))) {
        lex_fail(&lx, 1, "out of memory");
        goto fail;
    }
    token t = lex_next(&lx);
    /* a UTF-8 byte-order mark before HIERARCHY is harmless */
    if (t.n > 3 && memcmp(t.s, "\xef\xbb\xbf", 3) == 0) {
        t.s += 3;
        t.n -= 3;
    }
    if (!tok_is(t, "HIERARCHY")) {
        lex_fail(&lx, t.line, "expected HIERARCHY, got %s (not a BVH file?)",
                 tok_show(t, sb, sizeof sb));
        goto fail;
    }
    t = lex_next(&lx);
    if (!tok_is(t, "ROOT")) {
        lex_fail(&lx, t.line, "expected ROOT, got %s", tok_show(t, sb, sizeof sb));
        goto fail;
    }
    if (new_joint(&lx, &b, -1, "ROOT") < 0)
        goto fail;
    stack[depth++] = 0;
    /* the rest of the hierarchy: JOINT, End Site and closing braces, with the
     * open joints on a stack (no recursion, so no depth limit but the joints') */
    while (depth > 0) {
        t = lex_next(&lx);
        int top = stack[depth - 1];
        if (tok_is(t, "JOINT")) {
            if (new_joint(&lx, &b, top, "JOINT") < 0)
                goto fail;
            stack[depth++] = b.n_joints - 1;
        } else if (tok_is(t, "End")) {
            rg_bvh_joint *j = &b.joints[top];
            int line = t.line;
            if (expect(&lx, "Site") < 0)
                goto fail;
            if (j->has_end) {
                lex_fail(&lx, line, "End Site: %s has one already", j->name);
                goto fail;
            }
            if (expect(&lx, "{") < 0 || expect(&lx, "OFFSET") < 0)
                goto fail;
            for (int k = 0; k < 3; k++)
                if (lex_number(&lx, "End Site OFFSET", &j->end[k]) < 0)
                    goto fail;
            if (expect(&lx, "}") < 0)
                goto fail;
            j->has_end = 1;
        } else if (tok_is(t, "}")) {
            depth--;
        } else {
            lex_fail(&lx, t.line, "in %s: expected JOINT, End Site or }, got %s",
                     b.joints[top].name, tok_show(t, sb, sizeof sb));
            goto fail;
        }
    }
    t = lex_next(&lx);
    if (tok_is(t, "ROOT")) {
        lex_fail(&lx, t.line, "a second ROOT: one skeleton a file is read");
        goto fail;
    }
    if (!tok_is(t, "MOTION")) {
        lex_fail(&lx, t.line, "expected MOTION after the hierarchy, got %s",
                 tok_show(t, sb, sizeof sb));
        goto fail;
    }
    if (b.n_channels == 0) {
        lex_fail(&lx, t.line, "no joint has CHANNELS: nothing moves");
        goto fail;
    }
    /* "Frames:" N, also written "Frames :" */
    t = lex_next(&lx);
    if (tok_is(t, "Frames")) {
        if (expect(&lx, ":") < 0)
            goto fail;
    } else if (!tok_is(t, "Frames:")) {
        lex_fail(&lx, t.line, "expected Frames:, got %s", tok_show(t, sb, sizeof sb));
        goto fail;
    }
    long frames, limit = max_frames > 0 ? max_frames : 1000000000L;
    int frames_line = lx.line;
    if (lex_count(&lx, "Frames", limit, &frames) < 0)
        goto fail;
    t = lex_next(&lx);
    if (!tok_is(t, "Frame")) {
        lex_fail(&lx, t.line, "expected Frame Time:, got %s", tok_show(t, sb, sizeof sb));
        goto fail;
    }
    t = lex_next(&lx);
    if (tok_is(t, "Time")) {
        if (expect(&lx, ":") < 0)
            goto fail;
    } else if (!tok_is(t, "Time:")) {
        lex_fail(&lx, t.line, "expected Frame Time:, got Frame %s", tok_show(t, sb, sizeof sb));
        goto fail;
    }
    int ft_line = lx.line;
    if (lex_number(&lx, "Frame Time", &b.frame_time) < 0)
        goto fail;
    if (!(b.frame_time > 0 && b.frame_time <= 10)) {
        lex_fail(&lx, ft_line, "Frame Time: %g seconds, expected more than 0 and at most 10",
                 b.frame_time);
        goto fail;
    }
    /* every value takes at least one character and a separator: a file too
     * short for what Frames says is refused before anything is allocated */
    size_t count = (size_t)frames * (size_t)b.n_channels;
    size_t left = (size_t)(lx.end - lx.p);
    if (count > left / 2 + 1) {
        lex_fail(&lx, frames_line,
                 "Frames: %ld frames of %d values cannot fit in the %zu bytes left", frames,
                 b.n_channels, left);
        goto fail;
    }
    b.frames = (int)frames;
    if (count && !(b.motion = malloc(count * sizeof *b.motion))) {
        lex_fail(&lx, frames_line, "out of memory for %ld frames", frames);
        goto fail;
    }
    /* which joint and channel each value of a frame is, for messages */
    int owner[RG_BVH_MAX_JOINTS * 6];
    for (int j = 0; j < b.n_joints; j++)
        for (int k = 0; k < b.joints[j].n_channels; k++)
            owner[b.joints[j].first + k] = j * 6 + b.joints[j].channel[k];
    for (size_t i = 0; i < count; i++) {
        token v = lex_next(&lx);
        int rc = tok_number(v, &b.motion[i]);
        if (rc) {
            size_t f = i / (size_t)b.n_channels;
            if (!v.n) {
                lex_fail(&lx, v.line, "the file ends in frame %zu of %ld (after %zu values of %zu)",
                         f, frames, i, count);
            } else {
                char what[160];
                int o = owner[i % (size_t)b.n_channels];
                snprintf(what, sizeof what, "frame %zu, %s %s", f, b.joints[o / 6].name,
                         channel_names[o % 6]);
                number_fail(&lx, v, rc, what);
            }
            goto fail;
        }
    }
    t = lex_next(&lx);
    if (t.n) {
        lex_fail(&lx, t.line, "%s after the %ld frames that Frames: gives",
                 tok_show(t, sb, sizeof sb), frames);
        goto fail;
    }
    *out = b;
    return 0;
fail:
    rg_bvh_free(&b);
    return -1;
}

int rg_bvh_find(const rg_bvh *b, const char *name)
{
    for (int j = 0; j < b->n_joints; j++)
        if (strcmp(b->joints[j].name, name) == 0)
            return j;
    return -1;
}

/* ---- forward kinematics --------------------------------------------------------- */

/* A joint's local rotation and translation in a frame (NULL: the rest pose). */
static void joint_local(const rg_bvh_joint *j, const double *v, double *R, double *t)
{
    mat_identity(R);
    memcpy(t, j->offset, 3 * sizeof *t);
    if (!v)
        return;
    for (int k = 0; k < j->n_channels; k++) {
        int c = j->channel[k];
        double x = v[j->first + k];
        if (c <= RG_BVH_ZPOS) {
            t[c] = x;
        } else {
            double A[9];
            mat_axis(c - RG_BVH_XROT, x, A);
            mat_mul(R, A, R);
        }
    }
}

/* Positions and global rotations of every joint. */
static void fk_full(const rg_bvh *b, const double *v, double *pos, double *G)
{
    for (int j = 0; j < b->n_joints; j++) {
        const rg_bvh_joint *J = &b->joints[j];
        double R[9], t[3];
        joint_local(J, v, R, t);
        if (J->parent < 0) {
            memcpy(pos + 3 * j, t, sizeof t);
            memcpy(G + 9 * j, R, sizeof R);
        } else {
            const double *Gp = G + 9 * J->parent, *pp = pos + 3 * J->parent;
            double d[3];
            mat_vec(Gp, t, d);
            for (int k = 0; k < 3; k++)
                pos[3 * j + k] = pp[k] + d[k];
            mat_mul(Gp, R, G + 9 * j);
        }
    }
}

int rg_bvh_fk(const rg_bvh *b, int frame, double *pos, double *end)
{
    if (frame < -1 || frame >= b->frames)
        return -1;
    double G[RG_BVH_MAX_JOINTS * 9];
    const double *v = frame < 0 ? NULL : b->motion + (size_t)frame * (size_t)b->n_channels;
    fk_full(b, v, pos, G);
    if (end)
        for (int j = 0; j < b->n_joints; j++) {
            double d[3] = {0, 0, 0};
            if (b->joints[j].has_end)
                mat_vec(G + 9 * j, b->joints[j].end, d);
            for (int k = 0; k < 3; k++)
                end[3 * j + k] = pos[3 * j + k] + d[k];
        }
    return 0;
}

/* ---- the joint map ------------------------------------------------------------- */

/* Landmarks of a human skeleton, and the names they go by (normalized). */
enum {
    L_HIPS, L_NECK, L_HEAD, L_SHOULDER_L, L_ELBOW_L, L_HAND_L, L_HIP_L, L_KNEE_L, L_FOOT_L,
    L_SHOULDER_R, L_ELBOW_R, L_HAND_R, L_HIP_R, L_KNEE_R, L_FOOT_R, L_COUNT
};

static const struct {
    const char *joint; /* the skeleton joint name it gives, or NULL */
    const char *shown; /* the names as a file writes them, for messages */
    const char *names[10];
} landmarks[L_COUNT] = {
    {NULL, "Hips, Hip, Pelvis", {"hips", "hip", "pelvis"}},
    {"neck", "Neck, Neck1", {"neck", "neck1"}},
    {"head", "Head", {"head"}},
    {"shoulder_l", "LeftArm, LeftUpperArm, LeftUpArm, upper_arm.L, lShldr",
     {"leftarm", "leftupperarm", "leftuparm", "upperarml", "lupperarm", "lshldr", "larm"}},
    {"elbow_l", "LeftForeArm, LeftLowerArm, LeftLowArm, forearm.L, lForeArm, LeftElbow",
     {"leftforearm", "leftlowerarm", "leftlowarm", "forearml", "lowerarml", "lforearm",
      "leftelbow", "lelbow"}},
    {"hand_l", "LeftHand, hand.L, lHand, LeftWrist", {"lefthand", "handl", "lhand", "leftwrist",
                                                       "lwrist"}},
    {"hip_l", "LeftUpLeg, LeftUpperLeg, LeftThigh, thigh.L, lThigh, LeftHip",
     {"leftupleg", "leftupperleg", "leftthigh", "thighl", "upperlegl", "lthigh", "lefthip",
      "lhip"}},
    {"knee_l", "LeftLeg, LeftLowerLeg, LeftLowLeg, shin.L, lShin, LeftKnee",
     {"leftleg", "leftlowerleg", "leftlowleg", "shinl", "lowerlegl", "lshin", "leftshin",
      "leftknee", "lknee", "calfl"}},
    {"foot_l", "LeftFoot, foot.L, lFoot, LeftAnkle", {"leftfoot", "footl", "lfoot", "leftankle",
                                                       "lankle"}},
    {"shoulder_r", "RightArm, RightUpperArm, RightUpArm, upper_arm.R, rShldr",
     {"rightarm", "rightupperarm", "rightuparm", "upperarmr", "rupperarm", "rshldr", "rarm"}},
    {"elbow_r", "RightForeArm, RightLowerArm, RightLowArm, forearm.R, rForeArm, RightElbow",
     {"rightforearm", "rightlowerarm", "rightlowarm", "forearmr", "lowerarmr", "rforearm",
      "rightelbow", "relbow"}},
    {"hand_r", "RightHand, hand.R, rHand, RightWrist",
     {"righthand", "handr", "rhand", "rightwrist", "rwrist"}},
    {"hip_r", "RightUpLeg, RightUpperLeg, RightThigh, thigh.R, rThigh, RightHip",
     {"rightupleg", "rightupperleg", "rightthigh", "thighr", "upperlegr", "rthigh", "righthip",
      "rhip"}},
    {"knee_r", "RightLeg, RightLowerLeg, RightLowLeg, shin.R, rShin, RightKnee",
     {"rightleg", "rightlowerleg", "rightlowleg", "shinr", "lowerlegr", "rshin", "rightshin",
      "rightknee", "rknee", "calfr"}},
    {"foot_r", "RightFoot, foot.R, rFoot, RightAnkle",
     {"rightfoot", "footr", "rfoot", "rightankle", "rankle"}},
};

/* "mixamorig:Left_Fore-Arm" -> "leftforearm" */
static void norm_name(const char *s, char *out, size_t cap)
{
    const char *c = strrchr(s, ':');
    if (c)
        s = c + 1;
    size_t o = 0;
    for (; *s && o + 1 < cap; s++)
        if (*s != '_' && *s != '.' && *s != '-' && *s != ' ')
            out[o++] = (char)tolower((unsigned char)*s);
    out[o] = 0;
}

static void find_landmarks(const rg_bvh *b, int *lm)
{
    char n[RG_BVH_NAME_LEN];
    for (int l = 0; l < L_COUNT; l++)
        lm[l] = -1;
    /* in file order, so the first of two joints with one name (CMU's Neck
     * and Neck1: Neck) is taken */
    for (int j = 0; j < b->n_joints; j++) {
        norm_name(b->joints[j].name, n, sizeof n);
        for (int l = 0; l < L_COUNT; l++)
            for (int k = 0; k < 10 && landmarks[l].names[k]; k++)
                if (lm[l] < 0 && strcmp(n, landmarks[l].names[k]) == 0)
                    lm[l] = j;
    }
}

static int first_child(const rg_bvh *b, int j)
{
    for (int k = j + 1; k < b->n_joints; k++)
        if (b->joints[k].parent == j)
            return k;
    return -1;
}

/* Add weight w of BVH joint j (its End Site when end) to map entry e. */
static void add_src(rg_bvh_map *map, int e, int j, double w, int end)
{
    for (int k = 0; k < 4; k++)
        if (map->src[e][k] < 0 || (map->src[e][k] == j && map->end[e][k] == end)) {
            map->src[e][k] = j;
            map->w[e][k] += w;
            map->end[e][k] = end;
            return;
        }
}

static int landmark_of(const char *joint)
{
    for (int l = 0; l < L_COUNT; l++)
        if (landmarks[l].joint && strcmp(landmarks[l].joint, joint) == 0)
            return l;
    return -1;
}

int rg_bvh_map_make(const rg_bvh *b, const rg_skeleton *s, rg_bvh_map *map, char *err,
                    size_t errlen)
{
    int lm[L_COUNT];
    find_landmarks(b, lm);
    memset(map, 0, sizeof *map);
    map->n_joints = s->n_joints;
    for (int j = 0; j < s->n_joints; j++)
        for (int k = 0; k < 4; k++)
            map->src[j][k] = -1;
    for (int j = 0; j < s->n_joints; j++) {
        const char *name = s->joints[j];
        int exact = rg_bvh_find(b, name);
        if (exact >= 0) {
            add_src(map, j, exact, 1, 0);
            continue;
        }
        int l = landmark_of(name);
        if (strcmp(name, "head") == 0 && lm[L_HEAD] >= 0) {
            int h = lm[L_HEAD], c = first_child(b, h);
            if (b->joints[h].has_end) {
                add_src(map, j, h, 0.5, 0);
                add_src(map, j, h, 0.5, 1);
            } else if (c >= 0) {
                add_src(map, j, h, 0.5, 0);
                add_src(map, j, c, 0.5, 0);
            } else {
                add_src(map, j, h, 1, 0);
            }
        } else if (strcmp(name, "neck") == 0 && lm[L_NECK] < 0 && lm[L_SHOULDER_L] >= 0 &&
                   lm[L_SHOULDER_R] >= 0) {
            add_src(map, j, lm[L_SHOULDER_L], 0.5, 0);
            add_src(map, j, lm[L_SHOULDER_R], 0.5, 0);
        } else if (strcmp(name, "torso") == 0) {
            if (lm[L_SHOULDER_L] < 0 || lm[L_SHOULDER_R] < 0)
                return rg_fail(err, errlen,
                               "skeleton %s: joint torso needs both shoulders; the BVH has "
                               "none of %s",
                               s->name,
                               landmarks[lm[L_SHOULDER_L] < 0 ? L_SHOULDER_L : L_SHOULDER_R].shown);
            double f = strcmp(s->name, "hh8") == 0 ? 0.3 : 0.5;
            add_src(map, j, lm[L_SHOULDER_L], (1 - f) / 2, 0);
            add_src(map, j, lm[L_SHOULDER_R], (1 - f) / 2, 0);
            if (lm[L_HIP_L] >= 0 && lm[L_HIP_R] >= 0) {
                add_src(map, j, lm[L_HIP_L], f / 2, 0);
                add_src(map, j, lm[L_HIP_R], f / 2, 0);
            } else {
                add_src(map, j, lm[L_HIPS] >= 0 ? lm[L_HIPS] : 0, f, 0);
            }
        } else if (l >= 0 && lm[l] >= 0) {
            add_src(map, j, lm[l], 1, 0);
        } else if (l >= 0) {
            return rg_fail(err, errlen, "skeleton %s: joint %s: the BVH has none of %s", s->name,
                           name, landmarks[l].shown);
        } else {
            return rg_fail(err, errlen,
                           "skeleton %s: joint %s: no BVH joint of that name, and not a joint "
                           "the map knows (bvh.h)",
                           s->name, name);
        }
    }
    return 0;
}

void rg_bvh_map_describe(const rg_bvh *b, const rg_skeleton *s, const rg_bvh_map *map,
                         char *out, size_t outlen)
{
    size_t o = 0;
    if (!outlen)
        return;
    out[0] = 0;
    for (int j = 0; j < map->n_joints && j < s->n_joints; j++) {
        int n = snprintf(out + o, outlen - o, "%-11s <-", s->joints[j]);
        o = n < 0 || (size_t)n >= outlen - o ? outlen - 1 : o + (size_t)n;
        for (int k = 0; k < 4 && map->src[j][k] >= 0; k++) {
            const char *bn = b->joints[map->src[j][k]].name;
            if (map->w[j][k] == 1)
                n = snprintf(out + o, outlen - o, " %s%s", bn, map->end[j][k] ? " (End Site)" : "");
            else
                n = snprintf(out + o, outlen - o, "%s %.2f %s%s", k ? " +" : "", map->w[j][k], bn,
                             map->end[j][k] ? " End Site" : "");
            o = n < 0 || (size_t)n >= outlen - o ? outlen - 1 : o + (size_t)n;
        }
        if (o + 1 < outlen) {
            out[o++] = '\n';
            out[o] = 0;
        }
    }
}

/* Positions [J][3] (file units) of the skeleton's joints from FK output. */
static void map_apply(const rg_bvh_map *map, const double *pos, const double *end, double *out)
{
    for (int j = 0; j < map->n_joints; j++) {
        double p[3] = {0, 0, 0};
        for (int k = 0; k < 4 && map->src[j][k] >= 0; k++) {
            const double *q = (map->end[j][k] ? end : pos) + 3 * map->src[j][k];
            for (int c = 0; c < 3; c++)
                p[c] += map->w[j][k] * q[c];
        }
        memcpy(out + 3 * j, p, sizeof p);
    }
}

/* ---- a nominal adult (metres, T-pose, facing +z, left +x, y up) -------------- *
 * Proportions from the hh recordings (shoulders 0.28 m apart, upper arm 0.29,
 * forearm 0.24, head centre 0.21 above the shoulders, torso 0.15 below) and
 * the SBU sample (neck at the shoulders, torso halfway to the hips, hips
 * 0.21 apart). */
static const struct {
    const char *name;
    double p[3];
} nominal[] = {
    {"head", {0, 1.66, 0}},        {"neck", {0, 1.45, 0}},
    {"shoulder_l", {0.14, 1.45, 0}}, {"shoulder_r", {-0.14, 1.45, 0}},
    {"elbow_l", {0.43, 1.45, 0}},  {"elbow_r", {-0.43, 1.45, 0}},
    {"hand_l", {0.67, 1.45, 0}},   {"hand_r", {-0.67, 1.45, 0}},
    {"hip_l", {0.105, 0.95, 0}},   {"hip_r", {-0.105, 0.95, 0}},
    {"knee_l", {0.105, 0.52, 0}},  {"knee_r", {-0.105, 0.52, 0}},
    {"foot_l", {0.105, 0.08, 0}},  {"foot_r", {-0.105, 0.08, 0}},
};

/* The nominal position of a joint of skeleton s ("torso" depends on it). */
static const double *nominal_of(const rg_skeleton *s, const char *name, double *buf)
{
    if (strcmp(name, "torso") == 0) {
        double f = strcmp(s->name, "hh8") == 0 ? 0.3 : 0.5;
        buf[0] = buf[2] = 0;
        buf[1] = 1.45 + f * (0.95 - 1.45);
        return buf;
    }
    for (size_t i = 0; i < sizeof nominal / sizeof nominal[0]; i++)
        if (strcmp(nominal[i].name, name) == 0)
            return nominal[i].p;
    return NULL;
}

double rg_bvh_units_parse(const char *s)
{
    if (!s)
        return -1;
    if (strcmp(s, "auto") == 0)
        return 0;
    if (strcmp(s, "m") == 0)
        return RG_BVH_METRES;
    if (strcmp(s, "cm") == 0)
        return RG_BVH_CENTIMETRES;
    if (strcmp(s, "mm") == 0)
        return RG_BVH_MILLIMETRES;
    if (strcmp(s, "in") == 0 || strcmp(s, "inch") == 0)
        return RG_BVH_INCHES;
    if (strcmp(s, "cmu") == 0)
        return RG_BVH_CMU;
    return -1;
}

const char *rg_bvh_units_name(double u)
{
    if (u == RG_BVH_METRES)
        return "m";
    if (u == RG_BVH_CENTIMETRES)
        return "cm";
    if (u == RG_BVH_MILLIMETRES)
        return "mm";
    if (u == RG_BVH_INCHES)
        return "in";
    if (u == RG_BVH_CMU)
        return "cmu";
    return "?";
}

int rg_bvh_detect_units(const rg_bvh *b, const rg_skeleton *s, const rg_bvh_map *map,
                        double *units, double *ratio, char *err, size_t errlen)
{
    double pos[RG_BVH_MAX_JOINTS * 3], end[RG_BVH_MAX_JOINTS * 3], q[RG_MAX_JOINTS * 3];
    rg_bvh_fk(b, -1, pos, end);
    map_apply(map, pos, end, q);
    double file = 0, nom = 0;
    for (int k = 0; k < s->n_bones; k++) {
        int a = s->bones[k][0], c = s->bones[k][1];
        double ba[3], bc[3];
        const double *na = nominal_of(s, s->joints[a], ba), *nc = nominal_of(s, s->joints[c], bc);
        if (!na || !nc)
            continue;
        double d[3] = {q[3 * c] - q[3 * a], q[3 * c + 1] - q[3 * a + 1], q[3 * c + 2] - q[3 * a + 2]};
        double e[3] = {nc[0] - na[0], nc[1] - na[1], nc[2] - na[2]};
        file += sqrt(dot3(d, d));
        nom += sqrt(dot3(e, e));
    }
    if (!(nom > 0))
        return rg_fail(err, errlen,
                       "cannot tell the units: skeleton %s has no bone the nominal adult "
                       "knows (give the units)",
                       s->name);
    double r = file / nom;
    if (ratio)
        *ratio = r;
    static const double cand[] = {RG_BVH_METRES, RG_BVH_CENTIMETRES, RG_BVH_MILLIMETRES,
                                  RG_BVH_INCHES, RG_BVH_CMU};
    double best = 0, bestd = INFINITY;
    for (size_t i = 0; i < sizeof cand / sizeof cand[0]; i++) {
        double d = fabs(log(r / cand[i]));
        if (d < bestd) {
            bestd = d;
            best = cand[i];
        }
    }
    if (!(r > 0) || bestd > log(1.4))
        return rg_fail(err, errlen,
                       "cannot tell the units: the skeleton's bones sum to %.4g file units, "
                       "%.4g units a metre of a nominal adult's, not near m, cm, mm, inches or "
                       "CMU's unit "
                       "(give the units)",
                       file, r);
    *units = best;
    return 0;
}

int rg_bvh_to_poses(const rg_bvh *b, const rg_skeleton *s, double units, double fps,
                    int max_frames, rg_real **out, int *frames, double *units_used, char *err,
                    size_t errlen)
{
    rg_bvh_map map;
    *out = NULL;
    *frames = 0;
    if (s->n_joints < 1 || s->n_joints > RG_MAX_JOINTS)
        return rg_fail(err, errlen, "skeleton: %d joints", s->n_joints);
    if (b->frames < 1)
        return rg_fail(err, errlen, "the BVH has no frames");
    if (rg_bvh_map_make(b, s, &map, err, errlen) < 0)
        return -1;
    if (units == 0 && rg_bvh_detect_units(b, s, &map, &units, NULL, err, errlen) < 0)
        return -1;
    if (!(units > 0 && isfinite(units)))
        return rg_fail(err, errlen, "units: %g file units a metre", units);
    if (units_used)
        *units_used = units;
    if (!(fps >= 0 && fps <= 1000))
        return rg_fail(err, errlen, "fps: %g, expected 0 (keep the file's) to 1000", fps);
    long limit = max_frames > 0 ? max_frames : DEFAULT_MAX_POSE_FRAMES;
    double duration = (b->frames - 1) * b->frame_time; /* first to last frame, seconds */
    /* a thousandth of a frame of slack: Frame Time is written rounded
     * (0.00833333 for 120 fps), and the last frame must not be lost to it */
    double n = fps > 0 ? floor(duration * fps + 1e-3) + 1 : b->frames;
    if (n > limit)
        return rg_fail(err, errlen, "%.0f frames%s, more than the limit of %ld", n,
                       fps > 0 ? " at the model's frame rate" : "", limit);
    int T = (int)n, J = s->n_joints;
    rg_real *p = malloc((size_t)T * (size_t)J * 3 * sizeof *p);
    if (!p)
        return rg_fail(err, errlen, "out of memory for %d frames", T);
    double pos[RG_BVH_MAX_JOINTS * 3], end[RG_BVH_MAX_JOINTS * 3];
    double qa[RG_MAX_JOINTS * 3], qb[RG_MAX_JOINTS * 3];
    int have_a = -1, have_b = -1; /* source frames in qa and qb */
    for (int t = 0; t < T; t++) {
        double src = fps > 0 ? t / fps / b->frame_time : t, f;
        int i0 = (int)floor(src + 1e-9);
        if (i0 >= b->frames - 1) {
            i0 = b->frames - 1;
            f = 0;
        } else {
            f = src - i0;
            if (f < 1e-9)
                f = 0;
        }
        if (have_a != i0) {
            if (have_b == i0) {
                memcpy(qa, qb, sizeof qa);
            } else {
                rg_bvh_fk(b, i0, pos, end);
                map_apply(&map, pos, end, qa);
            }
            have_a = i0;
        }
        if (f > 0 && have_b != i0 + 1) {
            rg_bvh_fk(b, i0 + 1, pos, end);
            map_apply(&map, pos, end, qb);
            have_b = i0 + 1;
        }
        for (int k = 0; k < 3 * J; k++) {
            double v = f > 0 ? qa[k] + f * (qb[k] - qa[k]) : qa[k];
            p[(size_t)t * 3 * J + k] = (rg_real)(v / units);
        }
    }
    *out = p;
    *frames = T;
    return 0;
}

/* ---- out: the hierarchy, the rotations ----------------------------------------- */

/* A node of the written hierarchy: a skeleton joint, or the branch joint
 * that carries bone (joint -> child) for a secondary child. */
typedef struct node {
    int joint;     /* the skeleton joint at this node's place */
    int child;     /* the skeleton joint its rotation aims at; -1 for a leaf */
    int bone;      /* the skeleton bone joint -> child; -1 for a leaf */
    int parent;    /* node index; -1 for the root */
    int aim_node;  /* the node of `child` (its OFFSET is the bone's rest vector) */
} node;

static void rest_dir(const rg_skeleton *s, int a, int c, double *d)
{
    double ba[3], bc[3];
    const double *na = nominal_of(s, s->joints[a], ba), *nc = nominal_of(s, s->joints[c], bc);
    d[0] = 0;
    d[1] = 1;
    d[2] = 0;
    if (na && nc) {
        double e[3] = {nc[0] - na[0], nc[1] - na[1], nc[2] - na[2]};
        if (normalize3(e, 1e-9))
            memcpy(d, e, sizeof e);
    }
}

/* Euler angles (degrees) of R = Rz(z) Rx(x) Ry(y), the solution nearest prev. */
static void euler_zxy(const double *R, const double *prev, double *zxy)
{
    double x = asin(fmax(-1.0, fmin(1.0, R[7]))), y, z;
    if (fabs(cos(x)) > 1e-9) {
        y = atan2(-R[6], R[8]);
        z = atan2(-R[1], R[4]);
    } else { /* gimbal lock: z and y turn about one axis; put it all in z */
        y = 0;
        z = atan2(R[3], R[0]);
    }
    double cand[2][3] = {{z * DEG, x * DEG, y * DEG},
                         {z * DEG + 180, 180 - x * DEG, y * DEG + 180}};
    double best = INFINITY;
    for (int c = 0; c < 2; c++) {
        /* the second solution is exact away from gimbal lock only */
        double A[9], B[9], M[9], bad = 0;
        mat_axis(2, cand[c][0], A);
        mat_axis(0, cand[c][1], B);
        mat_mul(A, B, M);
        mat_axis(1, cand[c][2], A);
        mat_mul(M, A, M);
        for (int k = 0; k < 9; k++)
            bad = fmax(bad, fabs(M[k] - R[k]));
        if (c > 0 && bad > 1e-9)
            continue;
        double a[3], d = 0;
        for (int k = 0; k < 3; k++) {
            a[k] = cand[c][k];
            if (prev)
                a[k] += 360.0 * round((prev[k] - a[k]) / 360.0);
            else if (a[k] > 180)
                a[k] -= 360;
            d += prev ? fabs(a[k] - prev[k]) : fabs(a[k]);
        }
        if (d < best) {
            best = d;
            memcpy(zxy, a, sizeof a);
        }
    }
}

int rg_bvh_solve(const rg_skeleton *s, const double *bone_len, int frames, const rg_real *poses,
                 double fps, double units, int stretch, rg_bvh *out, char *err, size_t errlen)
{
    int J = s->n_joints;
    memset(out, 0, sizeof *out);
    if (J < 2 || J > RG_MAX_JOINTS || s->n_bones != J - 1)
        return rg_fail(err, errlen, "skeleton %s: %d joints and %d bones, not a tree", s->name, J,
                       s->n_bones);
    if (frames < 1)
        return rg_fail(err, errlen, "no frames");
    if (!(fps > 0 && fps <= 1000))
        return rg_fail(err, errlen, "fps: %g, expected more than 0 and at most 1000", fps);
    if (!(units > 0 && units <= 1e4))
        return rg_fail(err, errlen, "units: %g file units a metre", units);
    for (int j = 0; j < J; j++) {
        if (!s->joints[j][0])
            return rg_fail(err, errlen, "skeleton %s: joint %d has no name", s->name, j);
        for (const char *c = s->joints[j]; *c; c++)
            if (isspace((unsigned char)*c) || *c == '{' || *c == '}')
                return rg_fail(err, errlen, "skeleton %s: joint name \"%s\" cannot be a BVH name",
                               s->name, s->joints[j]);
    }
    for (size_t i = 0; i < (size_t)frames * J * 3; i++)
        if (!isfinite(poses[i]))
            return rg_fail(err, errlen, "frame %zu joint %zu: not a finite number", i / (3 * J),
                           i / 3 % J);

    /* the tree from the root: parent and children in bone order */
    int par[RG_MAX_JOINTS], parbone[RG_MAX_JOINTS], order[RG_MAX_JOINTS], n_order = 0;
    for (int j = 0; j < J; j++)
        par[j] = parbone[j] = -2;
    par[s->root] = -1;
    order[n_order++] = s->root;
    for (int q = 0; q < n_order; q++) { /* breadth first over the undirected bones */
        int a = order[q];
        for (int k = 0; k < s->n_bones; k++) {
            int e = s->bones[k][0] == a ? 1 : s->bones[k][1] == a ? 0 : -1;
            if (e < 0)
                continue;
            int c = s->bones[k][e];
            if (c == par[a] && parbone[a] == k)
                continue;
            if (par[c] != -2)
                return rg_fail(err, errlen, "skeleton %s: bones form a cycle at %s", s->name,
                               s->joints[c]);
            par[c] = a;
            parbone[c] = k;
            order[n_order++] = c;
        }
    }
    if (n_order != J)
        return rg_fail(err, errlen, "skeleton %s: not every joint is reachable from the root %s",
                       s->name, s->joints[s->root]);

    /* bone lengths: given, else the mean over the frames */
    double len[RG_MAX_BONES];
    for (int k = 0; k < s->n_bones; k++) {
        len[k] = bone_len ? bone_len[k] : 0;
        if (!(len[k] > 0 && isfinite(len[k]))) {
            double sum = 0;
            for (int t = 0; t < frames; t++) {
                const rg_real *p = poses + (size_t)t * J * 3;
                int a = s->bones[k][0], c = s->bones[k][1];
                double d[3] = {p[3 * c] - p[3 * a], p[3 * c + 1] - p[3 * a + 1],
                               p[3 * c + 2] - p[3 * a + 2]};
                sum += sqrt(dot3(d, d));
            }
            len[k] = sum / frames;
        }
        if (!(len[k] > 1e-6))
            return rg_fail(err, errlen, "bone %s-%s has no length", s->joints[s->bones[k][0]],
                           s->joints[s->bones[k][1]]);
        if (len[k] > 100)
            return rg_fail(err, errlen, "bone %s-%s: %g m long (poses are metres)",
                           s->joints[s->bones[k][0]], s->joints[s->bones[k][1]], len[k]);
    }

    /* the nodes, depth first (the file's order): a joint, then for each of
     * its children in order, the branch node of a secondary child, then the
     * child's subtree */
    node nodes[2 * RG_MAX_JOINTS];
    int n_nodes = 0, node_of[RG_MAX_JOINTS];
    struct {
        int joint, parent_node, via_branch;
    } st[2 * RG_MAX_JOINTS];
    int sp = 0;
    st[sp].joint = s->root;
    st[sp].parent_node = -1;
    st[sp++].via_branch = 0;
    while (sp > 0) {
        sp--;
        int j = st[sp].joint, pn = st[sp].parent_node;
        if (st[sp].via_branch) { /* the branch node of bone par[j] -> j first */
            node *b = &nodes[n_nodes];
            b->joint = par[j];
            b->child = j;
            b->bone = parbone[j];
            b->parent = pn;
            pn = n_nodes++;
        }
        int me = n_nodes++;
        node_of[j] = me;
        nodes[me].joint = j;
        nodes[me].parent = pn;
        nodes[me].child = nodes[me].bone = -1;
        int kids[RG_MAX_JOINTS], nk = 0;
        for (int k = 0; k < s->n_bones; k++) {
            int c = s->bones[k][0] == j ? s->bones[k][1] : s->bones[k][1] == j ? s->bones[k][0] : -1;
            if (c >= 0 && par[c] == j && parbone[c] == k)
                kids[nk++] = c;
        }
        if (nk) {
            nodes[me].child = kids[0];
            nodes[me].bone = parbone[kids[0]];
        }
        for (int k = nk - 1; k >= 0; k--) { /* pushed in reverse: popped in order */
            st[sp].joint = kids[k];
            st[sp].parent_node = me;
            st[sp++].via_branch = k > 0;
        }
    }
    for (int n = 0; n < n_nodes; n++)
        if (nodes[n].child >= 0)
            nodes[n].aim_node = node_of[nodes[n].child];

    /* the BVH: joints, offsets, channels */
    rg_bvh b = {0};
    b.n_joints = n_nodes;
    b.frames = frames;
    b.frame_time = 1.0 / fps;
    if (!(b.joints = calloc((size_t)n_nodes, sizeof *b.joints)))
        return rg_fail(err, errlen, "out of memory");
    for (int n = 0; n < n_nodes; n++) {
        rg_bvh_joint *bj = &b.joints[n];
        const node *nd = &nodes[n];
        int is_branch = nd->child >= 0 && node_of[nd->joint] != n;
        if (is_branch) {
            int w = snprintf(bj->name, sizeof bj->name, "%s_to_%s", s->joints[nd->joint],
                             s->joints[nd->child]);
            if (w < 0 || (size_t)w >= sizeof bj->name) {
                rg_bvh_free(&b);
                return rg_fail(err, errlen, "joint names %s and %s too long for a BVH name",
                               s->joints[nd->joint], s->joints[nd->child]);
            }
        } else {
            snprintf(bj->name, sizeof bj->name, "%s", s->joints[nd->joint]);
        }
        bj->parent = nd->parent;
        int j = nd->joint;
        if (!is_branch && par[j] >= 0) { /* the bone into j, in its parent's rest frame */
            double d[3];
            rest_dir(s, par[j], j, d);
            for (int k = 0; k < 3; k++)
                bj->offset[k] = d[k] * len[parbone[j]] * units;
        }
        if (nd->child < 0) { /* a leaf: an End Site continuing its bone */
            double d[3];
            rest_dir(s, par[j], j, d);
            bj->has_end = 1;
            for (int k = 0; k < 3; k++)
                bj->end[k] = d[k] * 0.4 * len[parbone[j]] * units;
        }
        bj->first = b.n_channels;
        if (n == 0 || (stretch && !is_branch)) {
            static const int root_ch[6] = {RG_BVH_XPOS, RG_BVH_YPOS, RG_BVH_ZPOS,
                                           RG_BVH_ZROT, RG_BVH_XROT, RG_BVH_YROT};
            bj->n_channels = 6;
            memcpy(bj->channel, root_ch, sizeof root_ch);
        } else {
            bj->n_channels = 3;
            bj->channel[0] = RG_BVH_ZROT;
            bj->channel[1] = RG_BVH_XROT;
            bj->channel[2] = RG_BVH_YROT;
        }
        b.n_channels += bj->n_channels;
    }
    if (!(b.motion = malloc((size_t)frames * (size_t)b.n_channels * sizeof *b.motion))) {
        rg_bvh_free(&b);
        return rg_fail(err, errlen, "out of memory for %d frames", frames);
    }

    /* the rest facing of the root's twist */
    double face_rest[3] = {1, 0, 0};
    {
        double ba[3], bc[3];
        const double *l = nominal_of(s, s->joints[s->facing[0]], ba),
                     *r = nominal_of(s, s->joints[s->facing[1]], bc);
        if (l && r) {
            double f[3] = {l[0] - r[0], l[1] - r[1], l[2] - r[2]};
            if (normalize3(f, 1e-9))
                memcpy(face_rest, f, sizeof f);
        }
    }

    /* the rotations, frame by frame */
    double *G = malloc((size_t)n_nodes * 9 * sizeof *G);
    if (!G) {
        rg_bvh_free(&b);
        return rg_fail(err, errlen, "out of memory");
    }
    for (int t = 0; t < frames; t++) {
        const rg_real *pf = poses + (size_t)t * J * 3;
        double *v = b.motion + (size_t)t * b.n_channels;
        const double *pv = t ? v - b.n_channels : NULL;
        double P[RG_MAX_JOINTS][3];
        for (int j = 0; j < J; j++)
            for (int k = 0; k < 3; k++)
                P[j][k] = pf[3 * j + k];
        for (int n = 0; n < n_nodes; n++) {
            const node *nd = &nodes[n];
            double R[9], Gp[9];
            if (nd->parent < 0)
                mat_identity(Gp);
            else
                memcpy(Gp, G + 9 * nd->parent, sizeof Gp);
            mat_identity(R);
            if (nd->child >= 0) {
                double u[3], d[3], w[3];
                memcpy(u, b.joints[nd->aim_node].offset, sizeof u);
                normalize3(u, 0);
                for (int k = 0; k < 3; k++)
                    d[k] = P[nd->child][k] - P[nd->joint][k];
                /* a bone of zero length keeps its rest direction */
                if (normalize3(d, 1e-9)) {
                    mat_tvec(Gp, d, w);
                    double Fr[9], Ft[9], f[3];
                    int twisted = 0;
                    if (n == 0) { /* the root: twist by the facing */
                        for (int k = 0; k < 3; k++)
                            f[k] = P[s->facing[0]][k] - P[s->facing[1]][k];
                        if (normalize3(f, 1e-9) && mat_frame(u, face_rest, Fr) &&
                            mat_frame(w, f, Ft)) {
                            double FrT[9];
                            for (int a = 0; a < 3; a++)
                                for (int c = 0; c < 3; c++)
                                    FrT[3 * a + c] = Fr[3 * c + a];
                            mat_mul(Ft, FrT, R);
                            twisted = 1;
                        }
                    }
                    if (!twisted)
                        mat_swing(u, w, R);
                }
            }
            mat_mul(Gp, R, G + 9 * n);
            double *vals = v + b.joints[n].first;
            const double *prev = pv ? pv + b.joints[n].first : NULL;
            if (n == 0) {
                for (int k = 0; k < 3; k++)
                    vals[k] = P[nd->joint][k] * units;
                euler_zxy(R, prev ? prev + 3 : NULL, vals + 3);
            } else if (b.joints[n].n_channels == 6) {
                /* stretch: the bone into this joint at this frame's length,
                 * along its rest direction (the rotations above turn it) */
                int j = nd->joint;
                double d[3], u[3];
                for (int k = 0; k < 3; k++)
                    d[k] = P[j][k] - P[par[j]][k];
                double l = sqrt(dot3(d, d));
                memcpy(u, b.joints[n].offset, sizeof u);
                normalize3(u, 0);
                for (int k = 0; k < 3; k++)
                    vals[k] = u[k] * l * units;
                euler_zxy(R, prev ? prev + 3 : NULL, vals + 3);
            } else {
                euler_zxy(R, prev, vals);
            }
        }
    }
    free(G);
    *out = b;
    return 0;
}

/* ---- the text ----------------------------------------------------------------- */

typedef struct wbuf {
    char *s;
    size_t n, cap;
    int failed;
} wbuf;

static void wprintf_(wbuf *w, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static void wprintf_(wbuf *w, const char *fmt, ...)
{
    if (w->failed)
        return;
    for (;;) {
        va_list ap;
        va_start(ap, fmt);
        int k = vsnprintf(w->s + w->n, w->cap - w->n, fmt, ap);
        va_end(ap);
        if (k < 0) {
            w->failed = 1;
            return;
        }
        if ((size_t)k < w->cap - w->n) {
            w->n += (size_t)k;
            return;
        }
        size_t nc = w->cap * 2 + (size_t)k + 1;
        char *ns = realloc(w->s, nc);
        if (!ns) {
            w->failed = 1;
            return;
        }
        w->s = ns;
        w->cap = nc;
    }
}

static void write_joint(const rg_bvh *b, int j, int depth, wbuf *w)
{
    const rg_bvh_joint *J = &b->joints[j];
    wprintf_(w, "%*s%s %s\n%*s{\n", depth, "", J->parent < 0 ? "ROOT" : "JOINT", J->name, depth,
             "");
    wprintf_(w, "%*sOFFSET %.6f %.6f %.6f\n", depth + 1, "", J->offset[0], J->offset[1],
             J->offset[2]);
    if (J->n_channels) {
        wprintf_(w, "%*sCHANNELS %d", depth + 1, "", J->n_channels);
        for (int k = 0; k < J->n_channels; k++)
            wprintf_(w, " %s", channel_names[J->channel[k]]);
        wprintf_(w, "\n");
    }
    for (int k = j + 1; k < b->n_joints; k++)
        if (b->joints[k].parent == j)
            write_joint(b, k, depth + 1, w);
    if (J->has_end)
        wprintf_(w, "%*sEnd Site\n%*s{\n%*sOFFSET %.6f %.6f %.6f\n%*s}\n", depth + 1, "",
                 depth + 1, "", depth + 2, "", J->end[0], J->end[1], J->end[2], depth + 1, "");
    wprintf_(w, "%*s}\n", depth, "");
}

char *rg_bvh_write(const rg_bvh *b, size_t *len)
{
    wbuf w = {NULL, 0, 0, 0};
    if (!(w.s = malloc(w.cap = 4096)))
        return NULL;
    w.s[0] = 0;
    wprintf_(&w, "HIERARCHY\n");
    if (b->n_joints > 0)
        write_joint(b, 0, 0, &w);
    wprintf_(&w, "MOTION\nFrames: %d\nFrame Time: %.10g\n", b->frames, b->frame_time);
    for (int t = 0; t < b->frames; t++) {
        const double *v = b->motion + (size_t)t * b->n_channels;
        for (int c = 0; c < b->n_channels; c++)
            wprintf_(&w, c ? " %.6f" : "%.6f", v[c]);
        wprintf_(&w, "\n");
    }
    if (w.failed) {
        free(w.s);
        return NULL;
    }
    if (len)
        *len = w.n;
    return w.s;
}

double rg_bvh_max_error(const rg_bvh *b, const rg_bvh_map *map, double units, int frames,
                        const rg_real *poses)
{
    double pos[RG_BVH_MAX_JOINTS * 3], end[RG_BVH_MAX_JOINTS * 3], q[RG_MAX_JOINTS * 3];
    double worst = 0;
    int J = map->n_joints;
    for (int t = 0; t < frames && t < b->frames; t++) {
        rg_bvh_fk(b, t, pos, end);
        map_apply(map, pos, end, q);
        for (int j = 0; j < J; j++) {
            double d[3];
            for (int k = 0; k < 3; k++)
                d[k] = q[3 * j + k] / units - poses[((size_t)t * J + j) * 3 + k];
            worst = fmax(worst, sqrt(dot3(d, d)));
        }
    }
    return worst;
}
