/* data_sbu.c -- the SBU Kinect Interaction dataset (Yun et al. 2012):
 * sXXsYY/<class 01..08>/<take>/skeleton_pos.txt, one frame a line, the frame
 * number then 15 joints x,y,z of person 1 and of person 2 in normalized image
 * coordinates (docs/data.md). */
#include "data.h"
#include "model.h"

#include <dirent.h>
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define SBU_JOINTS 15
#define SBU_VALUES (1 + 2 * 3 * SBU_JOINTS)
#define SBU_CLASSES 8
#define SBU_MAX_ENTRIES 100000 /* names in one directory */

static const char *const sbu_names[SBU_CLASSES] = {
    "approaching", "departing", "kicking",    "pushing",
    "shaking_hands", "hugging", "exchanging", "punching"};

/* The official 5-fold split by participant set. */
static const struct {
    const char *set;
    int fold;
} sbu_split[] = {
    {"s01s02", 1}, {"s03s04", 1}, {"s05s02", 1}, {"s06s04", 1},
    {"s02s03", 2}, {"s02s07", 2}, {"s03s05", 2}, {"s05s03", 2},
    {"s01s03", 3}, {"s01s07", 3}, {"s07s01", 3}, {"s07s03", 3},
    {"s02s01", 4}, {"s02s06", 4}, {"s03s02", 4}, {"s03s06", 4},
    {"s04s02", 5}, {"s04s03", 5}, {"s04s06", 5}, {"s06s02", 5}, {"s06s03", 5},
};

int rg_sbu_fold(const char *set)
{
    for (size_t i = 0; i < sizeof sbu_split / sizeof sbu_split[0]; i++)
        if (strcmp(set, sbu_split[i].set) == 0)
            return sbu_split[i].fold;
    return 0;
}

/* Normalized image coordinates to metres, y up: the dataset's own conversion
 * to millimetres, X = 1280 - 2560 x, Y = 960 - 1920 y, Z = z 10000 / 7.8125.
 * Image y grows downward, so Y already points up (the head is above the feet);
 * X, Y, Z is a right-handed frame. */
static void to_metres(const double *v, rg_real *out)
{
    out[0] = (rg_real)((1280.0 - 2560.0 * v[0]) * 0.001);
    out[1] = (rg_real)((960.0 - 1920.0 * v[1]) * 0.001);
    out[2] = (rg_real)(v[2] * (10000.0 / 7.8125) * 0.001);
}

typedef struct sbu_people {
    int frames;
    size_t cap[2];
    rg_real *p[2]; /* person 1, person 2: [frames][15][3] */
} sbu_people;

static int add_frame(const rg_lines *r, const double *v, int nv, sbu_people *pp, char *err,
                     size_t errlen)
{
    if (nv != SBU_VALUES)
        return rg_fail(err, errlen, "%s:%ld: %d values, expected %d (frame number, then 15 "
                       "joints x,y,z of person 1 and of person 2)", r->path, r->line, nv,
                       SBU_VALUES);
    for (int k = 0; k < 2; k++) {
        void *q = pp->p[k];
        if (rg_grow(&q, &pp->cap[k], ((size_t)pp->frames + 1) * 3 * SBU_JOINTS,
                    sizeof(rg_real)) < 0)
            return rg_errorf(err, errlen, RG_ENOMEM, "%s:%ld: out of memory", r->path, r->line);
        pp->p[k] = q;
        rg_real *dst = pp->p[k] + (size_t)pp->frames * 3 * SBU_JOINTS;
        for (int j = 0; j < SBU_JOINTS; j++)
            to_metres(v + 1 + 3 * (k * SBU_JOINTS + j), dst + 3 * j);
    }
    pp->frames++;
    return 0;
}

/* Read one skeleton_pos.txt.  The frame numbers are not checked for order:
 * the real files are not always in order (the sample runs 566..594 then
 * 350..366); lines are frames in file order. */
static int read_file(const char *path, sbu_people *pp, char *err, size_t errlen)
{
    rg_lines r;
    double v[SBU_VALUES];
    long blank = 0;
    int nv, rc;
    memset(pp, 0, sizeof *pp);
    if (rg_lines_open(&r, path, err, errlen) < 0)
        return -1;
    while ((rc = rg_lines_next_frame(&r, &blank, err, errlen)) > 0) {
        if (rg_parse_numbers(&r, 1, v, SBU_VALUES, &nv, err, errlen) < 0 ||
            add_frame(&r, v, nv, pp, err, errlen) < 0) {
            rc = -1;
            break;
        }
    }
    if (rc == 0 && pp->frames == 0)
        rc = rg_fail(err, errlen, "%s: no frames", path);
    rg_lines_close(&r);
    if (rc < 0) {
        free(pp->p[0]);
        free(pp->p[1]);
        memset(pp, 0, sizeof *pp);
        return -1;
    }
    return 0;
}

/* Load one file into s, choosing A by the actor rule. */
static int load_file(const char *path, const rg_data_opts *opts, rg_sequence *s, char *err,
                     size_t errlen)
{
    sbu_people pp;
    if (read_file(path, &pp, err, errlen) < 0)
        return -1;
    int a = 0;
    if (opts && opts->actor_rule == RG_ACTOR_TRAVEL &&
        rg_data_travel(pp.p[1], pp.frames, SBU_JOINTS) >
            rg_data_travel(pp.p[0], pp.frames, SBU_JOINTS))
        a = 1;
    s->frames = pp.frames;
    s->joints = SBU_JOINTS;
    s->a = pp.p[a];
    s->b = pp.p[1 - a];
    s->label = -1;
    s->subject = 0;
    snprintf(s->source, sizeof s->source, "%s", path);
    return 0;
}

int rg_data_load_sbu_file(const char *path, const rg_data_opts *opts, rg_sequence *out, char *err,
                          size_t errlen)
{
    memset(out, 0, sizeof *out);
    if (opts && opts->actor_rule != RG_ACTOR_PERSON1 && opts->actor_rule != RG_ACTOR_TRAVEL)
        return rg_fail(err, errlen, "data: actor_rule %d, expected 0 or 1", opts->actor_rule);
    return load_file(path, opts, out, err, errlen);
}

/* ---- the directory tree ------------------------------------------------- */

typedef struct names {
    int n;
    size_t cap;
    char **v;
} names;

static void names_free(names *l)
{
    for (int i = 0; i < l->n; i++)
        free(l->v[i]);
    free(l->v);
    memset(l, 0, sizeof *l);
}

static int by_name(const void *x, const void *y)
{
    return strcmp(*(char *const *)x, *(char *const *)y);
}

static int add_name(names *l, const char *name)
{
    size_t len = strlen(name);
    void *p = l->v;
    if (l->n >= SBU_MAX_ENTRIES || rg_grow(&p, &l->cap, (size_t)l->n + 1, sizeof(char *)) < 0)
        return -1;
    l->v = p;
    if ((l->v[l->n] = malloc(len + 1)) == NULL)
        return -1;
    memcpy(l->v[l->n++], name, len + 1);
    return 0;
}

/* The entries of dir, hidden ones left out, sorted so that the dataset's
 * order does not depend on the file system. */
static int list_dir(const char *dir, names *l, char *err, size_t errlen)
{
    memset(l, 0, sizeof *l);
    DIR *d = opendir(dir);
    if (!d)
        return rg_fail(err, errlen, "%s: cannot open directory: %s", dir, strerror(errno));
    struct dirent *e;
    int rc = 0;
    while (rc == 0 && (e = readdir(d)) != NULL)
        if (e->d_name[0] != '.' && add_name(l, e->d_name) < 0)
            rc = rg_errorf(err, errlen, RG_ENOMEM, "%s: out of memory or more than %d entries", dir,
                           SBU_MAX_ENTRIES);
    closedir(d);
    if (rc < 0) {
        names_free(l);
        return -1;
    }
    if (l->n > 1)
        qsort(l->v, (size_t)l->n, sizeof *l->v, by_name);
    return 0;
}

static int join(char *buf, size_t n, const char *a, const char *b, char *err, size_t errlen)
{
    int k = snprintf(buf, n, "%s/%s", a, b);
    if (k < 0 || (size_t)k >= n)
        return rg_fail(err, errlen, "%s/%s: path too long", a, b);
    return 0;
}

static int is_dir(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* The class of a folder name "01".."08", or 0. */
static int class_folder(const char *name)
{
    if (strlen(name) != 2 || name[0] != '0' || name[1] < '1' || name[1] > '0' + SBU_CLASSES)
        return 0;
    return name[1] - '0';
}

/* Every take of one class folder: each take folder must hold a
 * skeleton_pos.txt. */
static int load_class(const char *cdir, int label, int fold, const rg_data_opts *opts,
                      rg_dataset *out, char *err, size_t errlen)
{
    names takes;
    char tdir[4096], file[4096];
    int rc = 0;
    if (list_dir(cdir, &takes, err, errlen) < 0)
        return -1;
    for (int i = 0; i < takes.n && rc == 0; i++) {
        rg_sequence *s;
        if (join(tdir, sizeof tdir, cdir, takes.v[i], err, errlen) < 0)
            rc = -1;
        else if (!is_dir(tdir))
            continue; /* a stray file beside the take folders */
        else if (join(file, sizeof file, tdir, "skeleton_pos.txt", err, errlen) < 0 ||
                 (s = rg_dataset_push(out, err, errlen)) == NULL ||
                 load_file(file, opts, s, err, errlen) < 0)
            rc = -1;
        else {
            s->label = label;
            s->subject = fold;
        }
    }
    names_free(&takes);
    return rc;
}

/* One participant set folder sXXsYY: its class folders 01..08. */
static int load_set(const char *sdir, int fold, const rg_data_opts *opts, rg_dataset *out,
                    char *err, size_t errlen)
{
    names cls;
    char cdir[4096];
    int rc = 0;
    if (list_dir(sdir, &cls, err, errlen) < 0)
        return -1;
    for (int i = 0; i < cls.n && rc == 0; i++) {
        if (join(cdir, sizeof cdir, sdir, cls.v[i], err, errlen) < 0) {
            rc = -1;
            break;
        }
        if (!is_dir(cdir))
            continue;
        int c = class_folder(cls.v[i]);
        if (c == 0) {
            rc = rg_fail(err, errlen, "%s: unknown class folder (expected 01..08)", cdir);
            break;
        }
        /* Approaching and departing (01, 02) are left out by default: the
         * paper excludes them, the reactor stands still in them. */
        int skip = opts->include_approach_depart ? 0 : 2;
        if (c <= skip)
            continue;
        rc = load_class(cdir, c - 1 - skip, fold, opts, out, err, errlen);
    }
    names_free(&cls);
    return rc;
}

int rg_data_load_sbu(const char *dir, const rg_data_opts *opts, rg_dataset *out, char *err,
                     size_t errlen)
{
    static const rg_data_opts defaults = {RG_ACTOR_PERSON1, 0};
    names sets;
    char sdir[4096];
    int rc = 0;
    if (!opts)
        opts = &defaults;
    int skip = opts->include_approach_depart ? 0 : 2;
    strcpy(out->skeleton, "sbu15");
    out->n_classes = SBU_CLASSES - skip;
    for (int c = 0; c < out->n_classes; c++)
        strcpy(out->classes[c], sbu_names[c + skip]);
    out->fps = 15;
    if (list_dir(dir, &sets, err, errlen) < 0)
        return -1;
    for (int i = 0; i < sets.n && rc == 0; i++) {
        if (join(sdir, sizeof sdir, dir, sets.v[i], err, errlen) < 0) {
            rc = -1;
            break;
        }
        if (!is_dir(sdir))
            continue; /* README files and the like */
        int fold = rg_sbu_fold(sets.v[i]);
        if (fold == 0)
            rc = rg_fail(err, errlen, "%s: not a participant set of the official 5-fold split",
                         sdir);
        else
            rc = load_set(sdir, fold, opts, out, err, errlen);
    }
    names_free(&sets);
    if (rc == 0 && out->n == 0)
        rc = rg_fail(err, errlen, "%s: no sequences (expected sXXsYY/CC/NNN/skeleton_pos.txt)",
                     dir);
    return rc;
}
