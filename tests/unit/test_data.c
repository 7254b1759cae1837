/* test_data.c -- the dataset loaders on the real data in ../shared/data
 * (test_real_*), the synthetic generator through the same loaders (round
 * trip, determinism, plausibility of the motion), and the loaders' refusals
 * of broken files.
 *
 * Tests run from the repository root.  Without ../shared/data the test_real_*
 * tests are skipped, with where to get the data (docs/data.md); with
 * REACTD_REQUIRE_DATA=1 (CI) they fail instead. */
#include "data.h"
#include "synth.h"
#include "test.h"

#include <dirent.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define HH_DIR TEST_DATA_DIR "/hh"
#define SBU_SAMPLE TEST_DATA_DIR "/sbu-sample/skeleton_pos.txt"

/* ---- helpers ------------------------------------------------------------ */

static const rg_real *joint(const rg_real *p, int joints, int t, int j)
{
    return p + ((size_t)t * joints + j) * 3;
}

static double dist(const rg_real *a, const rg_real *b)
{
    double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
    return sqrt(dx * dx + dy * dy + dz * dz);
}

/* Visit every entry below dir: files get fn(path, rel) (rel: path below the
 * top), directories are visited first and, with rmdirs, removed after. */
static int walk(const char *dir, const char *rel, int (*fn)(const char *, const char *),
                int rmdirs)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    int rc = 0;
    if (!d)
        return -1;
    while (rc == 0 && (e = readdir(d)) != NULL) {
        char path[1024], sub[1024];
        struct stat st;
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
            continue;
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        snprintf(sub, sizeof sub, "%s/%s", rel, e->d_name);
        if (lstat(path, &st) != 0)
            rc = -1;
        else if (S_ISDIR(st.st_mode))
            rc = walk(path, sub, fn, rmdirs) || (rmdirs && rmdir(path) != 0) ? -1 : 0;
        else
            rc = fn(path, sub);
    }
    closedir(d);
    return rc;
}

static int rm_file(const char *path, const char *rel)
{
    (void)rel;
    return remove(path);
}

static void rm_rf(const char *dir)
{
    if (walk(dir, "", rm_file, 1) != 0 || rmdir(dir) != 0)
        fprintf(stderr, "  warning: could not remove %s\n", dir);
}

/* A fresh directory under /tmp; the template is overwritten with its name. */
static int temp_dir(char *buf, size_t n)
{
    snprintf(buf, n, "/tmp/reactd-test-data-XXXXXX");
    if (!mkdtemp(buf)) {
        buf[0] = '\0';
        CHECK(0, "mkdtemp failed");
        return -1;
    }
    return 0;
}

static int write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    if (!f) {
        CHECK(0, "cannot create %s", path);
        return -1;
    }
    int bad = fputs(text, f) == EOF;
    if (fclose(f) != 0 || bad) {
        CHECK(0, "cannot write %s", path);
        return -1;
    }
    return 0;
}

static int make_dir(const char *path)
{
    if (mkdir(path, 0777) != 0) {
        CHECK(0, "cannot create directory %s", path);
        return -1;
    }
    return 0;
}

/* Largest change over time of any bone length of either person, metres. */
static double bone_drift(const rg_sequence *s, const rg_skeleton *sk)
{
    double worst = 0;
    for (int who = 0; who < 2; who++) {
        const rg_real *p = who ? s->b : s->a;
        for (int k = 0; k < sk->n_bones; k++) {
            double lo = 1e9, hi = -1e9;
            for (int t = 0; t < s->frames; t++) {
                double d = dist(joint(p, s->joints, t, sk->bones[k][0]),
                                joint(p, s->joints, t, sk->bones[k][1]));
                lo = fmin(lo, d);
                hi = fmax(hi, d);
            }
            worst = fmax(worst, hi - lo);
        }
    }
    return worst;
}

/* First frame in which some joint is more than 12 cm from where it started
 * (frames when it never is): the onset of a person's motion. */
static int onset(const rg_real *p, int frames, int joints)
{
    for (int t = 0; t < frames; t++)
        for (int j = 0; j < joints; j++)
            if (dist(joint(p, joints, t, j), joint(p, joints, 0, j)) > 0.12)
                return t;
    return frames;
}

/* Farthest any joint of p gets from its first position. */
static double reach(const rg_real *p, int frames, int joints)
{
    double m = 0;
    for (int t = 0; t < frames; t++)
        for (int j = 0; j < joints; j++)
            m = fmax(m, dist(joint(p, joints, t, j), joint(p, joints, 0, j)));
    return m;
}

/* Closest the two right hands come. */
static double hands_min(const rg_sequence *s, int hand)
{
    double m = 1e9;
    for (int t = 0; t < s->frames; t++)
        m = fmin(m, dist(joint(s->a, s->joints, t, hand), joint(s->b, s->joints, t, hand)));
    return m;
}

/* How much farther B's root gets from A's starting root than it started. */
static double retreat(const rg_sequence *s, int root)
{
    const rg_real *a0 = joint(s->a, s->joints, 0, root);
    double d0 = dist(joint(s->b, s->joints, 0, root), a0), m = 0;
    for (int t = 0; t < s->frames; t++)
        m = fmax(m, dist(joint(s->b, s->joints, t, root), a0) - d0);
    return m;
}

/* Highest B's hands get above its head (negative: they stay below). */
static double hands_over_head(const rg_sequence *s)
{
    double m = -1e9;
    for (int t = 0; t < s->frames; t++)
        for (int h = 6; h <= 7; h++)
            m = fmax(m, joint(s->b, 8, t, h)[1] - joint(s->b, 8, t, 1)[1]);
    return m;
}

/* ---- real data ------------------------------------------------------------ */

typedef struct note {
    char c;
    int pair, rec, start, stop, leader;
} note;

/* annotation.txt read here independently of the loader. */
static int read_notes(note *v, int max)
{
    FILE *f = fopen(HH_DIR "/annotation.txt", "r");
    int n = 0;
    if (!f)
        return -1;
    while (n < max && fscanf(f, " %c %d %d %d %d %d", &v[n].c, &v[n].pair, &v[n].rec,
                             &v[n].start, &v[n].stop, &v[n].leader) == 6)
        n++;
    fclose(f);
    return n;
}

/* The first coordinates of line `line` (1-based) of a user file, in mm. */
static int user_line(const char *path, int line, double *xyz)
{
    FILE *f = fopen(path, "r");
    char buf[4096];
    int ok = 0;
    if (!f)
        return -1;
    for (int i = 0; i < line && fgets(buf, sizeof buf, f); i++)
        if (i == line - 1)
            ok = sscanf(buf, "%*f %*d %lf %lf %lf", &xyz[0], &xyz[1], &xyz[2]) == 3;
    fclose(f);
    return ok ? 0 : -1;
}

/* Torso-head length, head above torso, the two people apart: metres, y up. */
static void check_hh_geometry(const rg_sequence *s)
{
    double th = 0, up = 0, apart = 0;
    for (int t = 0; t < s->frames; t++)
        for (int who = 0; who < 2; who++) {
            const rg_real *p = who ? s->b : s->a;
            th += dist(joint(p, 8, t, 0), joint(p, 8, t, 1));
            up += joint(p, 8, t, 1)[1] - joint(p, 8, t, 0)[1];
            if (who)
                apart += dist(joint(s->a, 8, t, 0), joint(s->b, 8, t, 0));
        }
    th /= 2.0 * s->frames;
    up /= 2.0 * s->frames;
    apart /= s->frames;
    CHECK(th > 0.1 && th < 0.6, "%s: mean torso-head %.3f m", s->source, th);
    CHECK(up > 0.1, "%s: head only %.3f m above the torso", s->source, up);
    CHECK(apart > 0.5 && apart < 2.0, "%s: people %.2f m apart", s->source, apart);
}

static void test_real_hh(void)
{
    TEST_NEED_DATA(HH_DIR "/annotation.txt");
    rg_dataset d;
    char err[512];
    note notes[64];
    int nn = read_notes(notes, 64);
    int rc = rg_data_load(HH_DIR, "hh", NULL, &d, err, sizeof err);
    CHECK(rc == 0, "%s", err);
    if (rc < 0)
        return;
    CHECK(d.n == 40 && nn == 40, "%d interactions, %d annotations", d.n, nn);
    CHECK(d.n_classes == 4 && strcmp(d.classes[0], "waving") == 0 &&
              strcmp(d.classes[3], "parachute") == 0 && strcmp(d.skeleton, "hh8") == 0,
          "classes / skeleton");
    CHECK(d.fps == 30, "fps %g", d.fps);
    int per_class[4] = {0}, per_subject[6] = {0};
    for (int i = 0; i < d.n && i < nn; i++) {
        const rg_sequence *s = &d.seq[i];
        CHECK(s->joints == 8, "joints %d", s->joints);
        CHECK(s->frames == notes[i].stop - notes[i].start, "%s: %d frames, annotated %d",
              s->source, s->frames, notes[i].stop - notes[i].start);
        CHECK(s->label >= 0 && s->label < 4 && "wsrp"[s->label] == notes[i].c, "label");
        CHECK(s->subject == notes[i].pair, "subject %d, pair %d", s->subject, notes[i].pair);
        if (s->label >= 0 && s->label < 4)
            per_class[s->label]++;
        if (s->subject >= 1 && s->subject <= 5)
            per_subject[s->subject]++;
        check_hh_geometry(s);
    }
    for (int c = 0; c < 4; c++)
        CHECK(per_class[c] == 10, "class %d: %d interactions", c, per_class[c]);
    for (int p = 1; p <= 5; p++)
        CHECK(per_subject[p] == 8, "pair %d: %d interactions", p, per_subject[p]);
    /* the leader is A, in metres: annotation line 1 (w 1 0, user 1 leads) and
     * line 2 (w 1 1, user 2 leads) against the raw files */
    double mm[3];
    const char *files[2] = {HH_DIR "/waving/pair_1_rec_0_user_1.txt",
                            HH_DIR "/waving/pair_1_rec_1_user_2.txt"};
    for (int i = 0; i < 2 && d.n >= 2; i++) {
        int lead = notes[i].leader;
        CHECK(lead == i, "annotation line %d leader %d", i + 1, lead);
        if (user_line(files[i], notes[i].start + 1, mm) < 0) {
            CHECK(0, "cannot read %s", files[i]);
            continue;
        }
        for (int k = 0; k < 3; k++)
            CHECK_NEAR(d.seq[i].a[k], mm[k] / 1000, 1e-5);
    }
    rg_dataset_free(&d);
}

static void test_real_sbu_sample(void)
{
    TEST_NEED_DATA(SBU_SAMPLE);
    rg_sequence s;
    char err[512];
    int rc = rg_data_load_sbu_file(SBU_SAMPLE, NULL, &s, err, sizeof err);
    CHECK(rc == 0, "%s", err);
    if (rc < 0)
        return;
    int lines = 0, ch;
    FILE *f = fopen(SBU_SAMPLE, "r");
    while (f && (ch = fgetc(f)) != EOF)
        lines += ch == '\n';
    if (f)
        fclose(f);
    CHECK(s.frames == lines && s.frames > 0, "%d frames, %d lines", s.frames, lines);
    CHECK(s.joints == 15 && s.label == -1 && s.subject == 0, "joints/label/subject");
    /* line 1, person 1, head x = 0.28719: X = 1280 - 2560 x mm */
    CHECK_NEAR(s.a[0], (1280 - 2560 * 0.28719) / 1000, 1e-5);
    for (int t = 0; t < s.frames; t++) {
        for (int who = 0; who < 2; who++) {
            const rg_real *p = who ? s.b : s.a;
            double head = joint(p, 15, t, 0)[1];
            /* one foot may be up (the sample has a kick), the other stands */
            double lo = fmin(joint(p, 15, t, 11)[1], joint(p, 15, t, 14)[1]);
            double hi = fmax(joint(p, 15, t, 11)[1], joint(p, 15, t, 14)[1]);
            CHECK(head > hi + 0.3 && head > lo + 1.0, "frame %d person %d: head y %.2f, feet "
                  "%.2f, %.2f", t, who + 1, head, lo, hi);
            for (int j = 0; j < 15; j++) {
                const rg_real *q = joint(p, 15, t, j);
                CHECK(fabs(q[0]) < 3 && fabs(q[1]) < 2.5 && q[2] > 0.5 && q[2] < 6,
                      "frame %d joint %d at (%.2f, %.2f, %.2f) m", t, j, q[0], q[1], q[2]);
            }
        }
        double apart = dist(joint(s.a, 15, t, 2), joint(s.b, 15, t, 2));
        CHECK(apart > 0.5 && apart < 2.0, "frame %d: people %.2f m apart", t, apart);
    }
    rg_sequence_free(&s);
    rg_data_opts o = {RG_ACTOR_TRAVEL, 0};
    rc = rg_data_load_sbu_file(SBU_SAMPLE, &o, &s, err, sizeof err);
    CHECK(rc == 0, "%s", err);
    if (rc == 0)
        CHECK(rg_data_travel(s.a, s.frames, 15) >= rg_data_travel(s.b, s.frames, 15),
              "actor_rule 1 picked the person who moved less");
    rg_sequence_free(&s);
}

/* ---- synthetic data through the loaders ------------------------------------- */

static void check_bones(const rg_dataset *d)
{
    const rg_skeleton *sk = rg_skeleton_builtin(d->skeleton);
    for (int i = 0; i < d->n; i++) {
        double drift = bone_drift(&d->seq[i], sk);
        CHECK(drift < 1e-3, "%s: a bone length changes by %.2f mm", d->seq[i].source,
              1000 * drift);
    }
}

/* The reactor moves, and after the actor has started. */
static void check_response(const rg_dataset *d, int skip_classes)
{
    int later = 0, n = 0;
    for (int i = 0; i < d->n; i++) {
        const rg_sequence *s = &d->seq[i];
        if (s->label < skip_classes)
            continue;
        n++;
        CHECK(reach(s->b, s->frames, s->joints) > 0.15, "%s: the reactor hardly moves",
              s->source);
        later += onset(s->b, s->frames, s->joints) > onset(s->a, s->frames, s->joints);
    }
    CHECK(later >= 0.9 * n, "the reactor starts after the actor in only %d of %d", later, n);
}

static void test_synth_hh(void)
{
    char dir[64], err[512];
    if (temp_dir(dir, sizeof dir) < 0)
        return;
    int rc = rg_synth_write("hh8", dir, 5, 7, err, sizeof err);
    CHECK(rc == 0, "%s", err);
    rg_dataset d;
    if (rc == 0 && (rc = rg_data_load(dir, "hh", NULL, &d, err, sizeof err)) != 0)
        CHECK(0, "%s", err);
    if (rc == 0) {
        int cnt[4][6] = {{0}};
        for (int i = 0; i < d.n; i++) {
            const rg_sequence *s = &d.seq[i];
            if (s->label >= 0 && s->label < 4 && s->subject >= 1 && s->subject <= 5)
                cnt[s->label][s->subject]++;
            CHECK(s->frames >= 60 && s->frames <= 300, "%s: %d frames", s->source, s->frames);
            check_hh_geometry(s);
        }
        CHECK(d.n == 20, "%d interactions", d.n);
        for (int c = 0; c < 4; c++)
            for (int p = 1; p <= 5; p++)
                CHECK(cnt[c][p] == 1, "class %d pair %d: %d", c, p, cnt[c][p]);
        check_bones(&d);
        check_response(&d, 0);
        /* B's hands go over its head when waving back or bumping up, not when
         * shaking; in shaking the hands meet */
        double over[4] = {0};
        int met = 0;
        for (int i = 0; i < d.n; i++) {
            over[d.seq[i].label] += hands_over_head(&d.seq[i]) / 5;
            if (d.seq[i].label == 1)
                met += hands_min(&d.seq[i], 7) < 0.15;
        }
        CHECK(over[0] > over[1] + 0.1 && over[2] > over[1] + 0.1,
              "B's hands over its head: waving %.2f, shaking %.2f, rocket %.2f", over[0],
              over[1], over[2]);
        CHECK(met >= 4, "hands met in %d of 5 handshakes", met);
        rg_dataset_free(&d);
    }
    rm_rf(dir);
}

static void test_synth_sbu(void)
{
    char dir[64], err[512];
    if (temp_dir(dir, sizeof dir) < 0)
        return;
    int rc = rg_synth_write("sbu15", dir, 5, 7, err, sizeof err);
    CHECK(rc == 0, "%s", err);
    rg_dataset d;
    rg_data_opts all = {RG_ACTOR_PERSON1, 1};
    if (rc == 0 && (rc = rg_data_load(dir, "sbu", &all, &d, err, sizeof err)) != 0)
        CHECK(0, "%s", err);
    if (rc == 0) {
        int cnt[8][6] = {{0}};
        for (int i = 0; i < d.n; i++) {
            const rg_sequence *s = &d.seq[i];
            if (s->label >= 0 && s->label < 8 && s->subject >= 1 && s->subject <= 5)
                cnt[s->label][s->subject]++;
            CHECK(s->frames >= 60 && s->frames <= 120, "%s: %d frames", s->source, s->frames);
        }
        CHECK(d.n == 40 && d.n_classes == 8, "%d sequences, %d classes", d.n, d.n_classes);
        for (int c = 0; c < 8; c++)
            for (int f = 1; f <= 5; f++)
                CHECK(cnt[c][f] == 1, "class %d fold %d: %d", c, f, cnt[c][f]);
        check_bones(&d);
        check_response(&d, 2);
        /* pushed and kicked reactors are driven back, shaking ones are not;
         * in shaking and exchanging the right hands meet */
        double back[8] = {0};
        int met = 0;
        for (int i = 0; i < d.n; i++) {
            back[d.seq[i].label] += retreat(&d.seq[i], 2) / 5;
            if (d.seq[i].label == 4 || d.seq[i].label == 6)
                met += hands_min(&d.seq[i], 8) < 0.15;
        }
        CHECK(back[3] > back[4] + 0.15 && back[2] > back[4] + 0.08,
              "B driven back: kicking %.2f, pushing %.2f, shaking %.2f m", back[2], back[3],
              back[4]);
        CHECK(met >= 9, "hands met in %d of 10 handshakes and exchanges", met);
        rg_dataset_free(&d);
    }
    /* the default leaves approaching and departing out and renumbers */
    if (rc == 0 && (rc = rg_data_load(dir, "sbu", NULL, &d, err, sizeof err)) != 0)
        CHECK(0, "%s", err);
    if (rc == 0) {
        CHECK(d.n == 30 && d.n_classes == 6 && strcmp(d.classes[0], "kicking") == 0 &&
                  strcmp(d.classes[5], "punching") == 0,
              "%d sequences, %d classes, first %s", d.n, d.n_classes, d.classes[0]);
        for (int i = 0; i < d.n; i++)
            CHECK(d.seq[i].label >= 0 && d.seq[i].label < 6, "label %d", d.seq[i].label);
        rg_dataset_free(&d);
    }
    rm_rf(dir);
}

/* ---- determinism ---------------------------------------------------------------- */

static const char *cmp_other; /* the tree compared against */
static int cmp_files, cmp_diff;

static int cmp_file(const char *path, const char *rel)
{
    char other[1024];
    snprintf(other, sizeof other, "%s%s", cmp_other, rel);
    cmp_files++;
    FILE *a = fopen(path, "rb"), *b = fopen(other, "rb");
    int same = a && b;
    while (same) {
        int x = fgetc(a), y = fgetc(b);
        same = x == y;
        if (x == EOF || y == EOF)
            break;
    }
    if (a)
        fclose(a);
    if (b)
        fclose(b);
    cmp_diff += !same;
    return 0;
}

/* Files of tree d0 that differ from (or are missing in) tree d1; -1 on error. */
static int tree_diff(const char *d0, const char *d1, int *files)
{
    cmp_other = d1;
    cmp_files = cmp_diff = 0;
    if (walk(d0, "", cmp_file, 0) != 0)
        return -1;
    *files = cmp_files;
    return cmp_diff;
}

static void check_determinism(const char *skeleton, int per_class, int want_files)
{
    char dir[3][64], err[512];
    int ok = 1;
    for (int i = 0; i < 3; i++)
        ok &= temp_dir(dir[i], sizeof dir[i]) == 0;
    unsigned long long seeds[3] = {3, 3, 4};
    for (int i = 0; i < 3 && ok; i++) {
        ok = rg_synth_write(skeleton, dir[i], per_class, seeds[i], err, sizeof err) == 0;
        CHECK(ok, "%s", err);
    }
    if (ok) {
        int files = 0, files2 = 0;
        int same = tree_diff(dir[0], dir[1], &files), other = tree_diff(dir[0], dir[2], &files2);
        CHECK(files == want_files, "%s: %d files, expected %d", skeleton, files, want_files);
        CHECK(same == 0, "%s: %d files differ for the same seed", skeleton, same);
        CHECK(other > 0, "%s: a different seed gave the same files", skeleton);
    }
    for (int i = 0; i < 3; i++)
        if (dir[i][0])
            rm_rf(dir[i]);
}

static void test_determinism(void)
{
    check_determinism("hh8", 2, 1 + 4 * 2 * 2);
    check_determinism("sbu15", 1, 8);
    rg_sequence a, b, c;
    char err[512];
    int rc = rg_synth_sequence("sbu15", 3, 11, &a, err, sizeof err);
    rc |= rg_synth_sequence("sbu15", 3, 11, &b, err, sizeof err);
    rc |= rg_synth_sequence("sbu15", 3, 12, &c, err, sizeof err);
    CHECK(rc == 0, "%s", err);
    if (rc == 0) {
        size_t n = (size_t)a.frames * a.joints * 3;
        CHECK(a.frames == b.frames && memcmp(a.a, b.a, n * sizeof *a.a) == 0 &&
                  memcmp(a.b, b.b, n * sizeof *a.b) == 0,
              "same seed, different sequence");
        CHECK(a.frames != c.frames || memcmp(a.a, c.a, n * sizeof *a.a) != 0,
              "different seed, same sequence");
    }
    rg_sequence_free(&a);
    rg_sequence_free(&b);
    rg_sequence_free(&c);
}

static void test_synth_sequence(void)
{
    const char *sks[2] = {"hh8", "sbu15"};
    char err[512];
    for (int k = 0; k < 2; k++) {
        const rg_skeleton *sk = rg_skeleton_builtin(sks[k]);
        int nc = rg_synth_n_classes(sks[k]);
        CHECK(nc == (k ? 8 : 4), "%s: %d classes", sks[k], nc);
        for (int c = 0; c < nc; c++) {
            rg_sequence s;
            int rc = rg_synth_sequence(sks[k], c, 5, &s, err, sizeof err);
            CHECK(rc == 0, "%s", err);
            if (rc < 0)
                continue;
            CHECK(s.joints == sk->n_joints && s.label == c && s.frames >= 60 &&
                      s.frames <= (k ? 120 : 300),
                  "%s class %d: %d frames of %d joints", sks[k], c, s.frames, s.joints);
            CHECK(bone_drift(&s, sk) < 1e-5, "%s class %d: bones drift", sks[k], c);
            rg_sequence_free(&s);
        }
    }
    rg_sequence s;
    CHECK(rg_synth_sequence("hh8", 4, 1, &s, err, sizeof err) < 0 && strstr(err, "class"),
          "class 4 of hh8 accepted");
    CHECK(rg_synth_sequence("xyz", 0, 1, &s, err, sizeof err) < 0 && strstr(err, "xyz"),
          "skeleton xyz accepted");
    CHECK(rg_synth_write("hh8", "/tmp", 0, 1, err, sizeof err) < 0, "per_class 0 accepted");
    CHECK(rg_synth_class("sbu15", 4) && strcmp(rg_synth_class("sbu15", 4), "shaking_hands") == 0,
          "sbu15 class 4");
}

/* ---- broken input --------------------------------------------------------------- */

/* A user file of n frames; line bad_line (1-based) replaced by bad. */
static int hh_user_file(const char *path, int n, int bad_line, const char *bad)
{
    FILE *f = fopen(path, "w");
    int fail = !f;
    for (int t = 1; t <= n && !fail; t++) {
        if (t == bad_line) {
            fail = fprintf(f, "%s\n", bad) < 0;
            continue;
        }
        fail = fprintf(f, "0.033 8") < 0;
        for (int i = 0; i < 24 && !fail; i++)
            fail = fprintf(f, " %d", (i % 3 == 1 ? 100 : 500) + t + i) < 0;
        fail = fail || fputc('\n', f) == EOF;
    }
    if (f && fclose(f) != 0)
        fail = 1;
    CHECK(!fail, "cannot write %s", path);
    return fail ? -1 : 0;
}

/* An hh directory with one interaction (w 1 0) and the given defects; load it
 * and expect an error that mentions each of want1 and want2. */
static void hh_case(const char *notes, int bad_line, const char *bad, int user2, const char *want1,
                    const char *want2)
{
    char dir[64], path[256], err[512] = "";
    if (temp_dir(dir, sizeof dir) < 0)
        return;
    snprintf(path, sizeof path, "%s/waving", dir);
    int ok = make_dir(path) == 0;
    snprintf(path, sizeof path, "%s/annotation.txt", dir);
    ok = ok && write_text(path, notes) == 0;
    snprintf(path, sizeof path, "%s/waving/pair_1_rec_0_user_1.txt", dir);
    ok = ok && hh_user_file(path, 6, bad_line, bad) == 0;
    snprintf(path, sizeof path, "%s/waving/pair_1_rec_0_user_2.txt", dir);
    ok = ok && (!user2 || hh_user_file(path, 7, 0, NULL) == 0);
    if (ok) {
        rg_dataset d;
        int rc = rg_data_load(dir, "hh", NULL, &d, err, sizeof err);
        if (!want1) {
            CHECK(rc == 0 && d.n == 1 && d.seq[0].frames == 4, "good hh file: %s", err);
            if (rc == 0) /* millimetres to metres, user 1 leads */
                CHECK_NEAR(d.seq[0].a[0], (500 + 2) / 1000.0, 1e-6);
        } else {
            CHECK(rc < 0 && strstr(err, want1) && (!want2 || strstr(err, want2)),
                  "expected an error naming \"%s\" and \"%s\", got rc %d: %s", want1,
                  want2 ? want2 : "", rc, err);
            CHECK(d.n == 0 && d.seq == NULL, "dataset not emptied after an error");
        }
        if (rc == 0)
            rg_dataset_free(&d);
    }
    rm_rf(dir);
}

static void test_bad_hh(void)
{
    const char *good = "w 1 0 1 5 0\n";
    char ragged[1024] = "0.033 8", longline[70000];
    for (int i = 0; i < 23; i++)
        strcat(ragged, " 1.5");
    hh_case(good, 0, NULL, 1, NULL, NULL);
    hh_case(good, 0, NULL, 0, "pair_1_rec_0_user_2.txt", "cannot open");
    hh_case(good, 3, ragged, 1, "pair_1_rec_0_user_1.txt:3", "25 values");
    hh_case(good, 2, "0.033 8 1 2 abc 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24",
            1, "pair_1_rec_0_user_1.txt:2", "\"abc\" is not a number");
    hh_case(good, 4, "0.033 8 1 2 3 nan 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24",
            1, "pair_1_rec_0_user_1.txt:4", "nan");
    hh_case(good, 5, "0.033 8 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 inf",
            1, "pair_1_rec_0_user_1.txt:5", "finite");
    hh_case(good, 2, "0.033 7 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21", 1,
            "pair_1_rec_0_user_1.txt:2", "joint count 7");
    hh_case(good, 3, "", 1, "pair_1_rec_0_user_1.txt:3", "empty line inside the frames");
    hh_case("w 1 0 1 5 0\nw 1 0 2 9 1\n", 0, NULL, 1, "annotation.txt:2", "again");
    hh_case("w 1 0 2 7 0\n", 0, NULL, 1, "annotation.txt:1", "past the 6 frames");
    hh_case("w 1 0 3 3 0\n", 0, NULL, 1, "annotation.txt:1", "empty interaction");
    hh_case("w 1 0 -1 3 0\n", 0, NULL, 1, "annotation.txt:1", "start");
    hh_case("\nx 1 0 1 3 0\n", 0, NULL, 1, "annotation.txt:2", "unknown class");
    hh_case("w 1 0 1 3\n", 0, NULL, 1, "annotation.txt:1", "leader");
    hh_case("", 0, NULL, 1, "annotation.txt", "no interactions");
    memset(longline, '1', sizeof longline - 1);
    longline[sizeof longline - 1] = '\0';
    hh_case(good, 2, longline, 1, "pair_1_rec_0_user_1.txt:2", "longer than");
    char err[512];
    rg_dataset d;
    CHECK(rg_data_load("/nonexistent-reactd", "hh", NULL, &d, err, sizeof err) < 0 &&
              strstr(err, "/nonexistent-reactd/annotation.txt"),
          "missing directory: %s", err);
    CHECK(rg_data_load("/tmp", "xyz", NULL, &d, err, sizeof err) < 0 && strstr(err, "xyz"),
          "unknown format: %s", err);
}

/* An SBU tree s01s02/03/001/skeleton_pos.txt with line bad_line replaced by
 * bad, plus an optional extra folder; expect errors mentioning want1, want2. */
static void sbu_case(int bad_line, const char *bad, const char *extra, int take_file,
                     const char *want1, const char *want2)
{
    char dir[64], path[256], err[512] = "";
    if (temp_dir(dir, sizeof dir) < 0)
        return;
    static const char *const subdirs[] = {"/s01s02", "/s01s02/03", "/s01s02/03/001"};
    int ok = 1;
    for (int i = 0; i < 3 && ok; i++) {
        snprintf(path, sizeof path, "%s%s", dir, subdirs[i]);
        ok = make_dir(path) == 0;
    }
    char text[16384] = "";
    for (int t = 1; t <= 3; t++) {
        char line[2048];
        if (t == bad_line) {
            snprintf(line, sizeof line, "%s\r\n", bad);
        } else {
            int k = snprintf(line, sizeof line, "%d", t);
            for (int i = 0; i < 90; i++)
                k += snprintf(line + k, sizeof line - k, ",%.3f", i % 3 == 2 ? 2.0 : 0.5);
            snprintf(line + k, sizeof line - k, "\r\n");
        }
        strncat(text, line, sizeof text - strlen(text) - 1);
    }
    snprintf(path, sizeof path, "%s/s01s02/03/001/skeleton_pos.txt", dir);
    ok = ok && (!take_file || write_text(path, text) == 0);
    if (ok && extra) {
        snprintf(path, sizeof path, "%s/%s", dir, extra);
        ok = make_dir(path) == 0;
    }
    if (ok) {
        rg_dataset d;
        int rc = rg_data_load(dir, "sbu", NULL, &d, err, sizeof err);
        if (!want1) {
            CHECK(rc == 0 && d.n == 1 && d.seq[0].frames == 3 && d.seq[0].label == 0 &&
                      d.seq[0].subject == 1,
                  "good SBU tree: %s", err);
        } else {
            CHECK(rc < 0 && strstr(err, want1) && (!want2 || strstr(err, want2)),
                  "expected an error naming \"%s\" and \"%s\", got rc %d: %s", want1,
                  want2 ? want2 : "", rc, err);
        }
        if (rc == 0)
            rg_dataset_free(&d);
    }
    rm_rf(dir);
}

static void test_bad_sbu(void)
{
    char ragged[2048] = "2", nonnum[2048] = "1", nan_line[2048] = "3";
    for (int i = 0; i < 89; i++)
        strcat(ragged, ",0.5");
    for (int i = 0; i < 90; i++) {
        strcat(nonnum, i == 7 ? ",zz" : ",0.5");
        strcat(nan_line, i == 40 ? ",NaN" : ",0.5");
    }
    sbu_case(0, NULL, NULL, 1, NULL, NULL);
    sbu_case(2, ragged, NULL, 1, "s01s02/03/001/skeleton_pos.txt:2", "90 values");
    sbu_case(1, nonnum, NULL, 1, "skeleton_pos.txt:1", "\"zz\" is not a number");
    sbu_case(3, nan_line, NULL, 1, "skeleton_pos.txt:3", "NaN");
    sbu_case(0, NULL, "s01s02/09", 1, "s01s02/09", "unknown class folder");
    sbu_case(0, NULL, "s09s09", 1, "s09s09", "official 5-fold split");
    sbu_case(0, NULL, NULL, 0, "s01s02/03/001/skeleton_pos.txt", "cannot open");
    sbu_case(2, "2,0.5,,0.5", NULL, 1, "skeleton_pos.txt:2", "value 3 is empty");
    sbu_case(2, "2,0.5,0.5,", NULL, 1, "skeleton_pos.txt:2", "value 4 is empty");
}

int main(void)
{
    RUN(test_real_hh);
    RUN(test_real_sbu_sample);
    RUN(test_synth_sequence);
    RUN(test_synth_hh);
    RUN(test_synth_sbu);
    RUN(test_determinism);
    RUN(test_bad_hh);
    RUN(test_bad_sbu);
    TEST_END();
}
