/* test_motion.c -- the motion measures, the augmentation transforms, the
 * seeded and sequence nearest-neighbour baselines and the velocity loss,
 * each against values worked out here by hand or against an independent
 * computation. */
#include "augment.h"
#include "baselines.h"
#include "generator.h"
#include "norm.h"
#include "losses.h"
#include "metrics.h"
#include "motion.h"
#include "test.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const rg_skeleton *hh8(void) { return rg_skeleton_builtin("hh8"); }

/* A pose sequence where only joint j moves, by step metres along x each frame. */
static void moving_joint(int T, int J, int j, double step, rg_real *p)
{
    for (int t = 0; t < T; t++)
        for (int k = 0; k < J; k++) {
            p[(t * J + k) * 3] = (rg_real)(k == j ? step * t : 0.1 * k);
            p[(t * J + k) * 3 + 1] = (rg_real)(0.2 * k);
            p[(t * J + k) * 3 + 2] = 0;
        }
}

static void test_speed_and_hands(void)
{
    enum { T = 10, J = 8 };
    rg_real p[T * J * 3];
    int hands[RG_MAX_JOINTS];
    CHECK(rg_hand_joints(hh8(), hands) == 2 && hands[0] == 6 && hands[1] == 7, "hh8 hands");
    CHECK(rg_hand_joints(rg_skeleton_builtin("sbu15"), hands) == 2 && hands[0] == 5 &&
              hands[1] == 8,
          "sbu15 hands");
    rg_hand_joints(hh8(), hands);
    moving_joint(T, J, 7, 0.02, p); /* hand_r: 20 mm/frame */
    int all[J];
    for (int j = 0; j < J; j++)
        all[j] = j;
    CHECK_NEAR(rg_speed(T, J, p, hands, 2), 0.01, 1e-6); /* one of two hands moves */
    CHECK_NEAR(rg_speed(T, J, p, all, J), 0.02 / 8, 1e-6);
    /* straight motion: the same speed over any lag */
    CHECK_NEAR(rg_speed_lag(T, J, p, hands, 2, RG_SLOW_LAG), 0.01, 1e-6);
    /* a tremble back and forth: fast frame to frame, still over two frames */
    for (int t = 0; t < T; t++)
        p[(t * J + 7) * 3] = (rg_real)(t % 2 ? 0.01 : 0);
    CHECK_NEAR(rg_speed_lag(T, J, p, hands, 2, 1), 0.005, 1e-6);
    CHECK_NEAR(rg_speed_lag(T, J, p, hands, 2, 2), 0, 1e-6);
    moving_joint(T, J, 7, 0.02, p);
    /* constant velocity: no jitter */
    CHECK_NEAR(rg_jitter(T, J, p), 0, 1e-6);
    /* the ratios of an accumulator pool windows */
    rg_motion m = {0};
    rg_real still[T * J * 3];
    moving_joint(T, J, 7, 0, still);
    rg_motion_add(&m, hh8(), T, still, p, NULL, 0);
    rg_motion_add(&m, hh8(), T, p, p, NULL, 0);
    CHECK_NEAR(rg_motion_hand_ratio(&m), 0.5, 1e-6);
    CHECK(m.n == 2 && m.n_att == 0, "counts %ld %ld", m.n, m.n_att);
    CHECK(isnan(rg_motion_mean(m.att_entropy, m.n_att)), "no attention measured");
}

/* Both hands of hh8 moving, steps worked out by hand (metres):
 *   t          1     2     3     4     5
 *   hand_r   0.10  0.02  0.03  0.02  0.09   (frame 1 along (0.6, 0.8, 0))
 *   hand_l   0.03  0.04  0.01  0.01  0
 *   faster   0.10  0.04  0.03  0.02  0.09
 * The start step is 0.10 (hand_r's, not the hands' mean 0.065, nor the
 * 0.04 of frame 1 -> 2); the later steps t >= 2 have mean 0.03 over
 * frames 0..4 and 0.045 over 0..5 (where their median is 0.035). */
static void two_hands(rg_real *p)
{
    static const double rx[6] = {0, 0.06, 0.08, 0.11, 0.13, 0.22},
                        ry[6] = {0, 0.08, 0.08, 0.08, 0.08, 0.08},
                        ly[6] = {0, 0.03, 0.07, 0.08, 0.09, 0.09};
    moving_joint(6, 8, 0, 0, p);
    for (int t = 0; t < 6; t++) {
        p[(t * 8 + 7) * 3] += (rg_real)rx[t];
        p[(t * 8 + 7) * 3 + 1] += (rg_real)ry[t];
        p[(t * 8 + 6) * 3 + 1] += (rg_real)ly[t];
    }
}

static void test_start_step(void)
{
    enum { J = 8 };
    rg_real p[6 * J * 3], still[6 * J * 3];
    int hands[RG_MAX_JOINTS], nh = rg_hand_joints(hh8(), hands);
    two_hands(p);
    CHECK_NEAR(rg_start_step(5, J, p, hands, nh), 0.10, 1e-6);
    CHECK_NEAR(rg_hand_step(5, J, p, hands, nh, 2), 0.04, 1e-6);
    CHECK_NEAR(rg_hand_step(5, J, p, hands, nh, 0), 0, 0); /* no step into frame 0 */
    CHECK_NEAR(rg_later_step_mean(5, J, p, hands, nh), 0.03, 1e-6);
    CHECK_NEAR(rg_later_step_mean(6, J, p, hands, nh), 0.045, 1e-6);
    CHECK(isnan(rg_later_step_mean(2, J, p, hands, nh)), "no later step in 2 frames");
    /* pooled: generated still then as real, against real; a window too
     * short for a later step is left out of both sums */
    rg_motion m = {0};
    moving_joint(6, J, 7, 0, still);
    rg_motion_add(&m, hh8(), 5, still, p, NULL, 0);
    rg_motion_add(&m, hh8(), 5, p, p, NULL, 0);
    rg_motion_add(&m, hh8(), 2, p, still, NULL, 0);
    CHECK(m.n == 3 && m.n_start == 2, "counts %ld %ld", m.n, m.n_start);
    CHECK_NEAR(m.start_gen, 0.10, 1e-6);
    CHECK_NEAR(m.start_real, 0.20, 1e-6);
    CHECK_NEAR(rg_motion_start_ratio(&m), 0.5, 1e-6);
    CHECK_NEAR(rg_motion_start_vs_later(&m), 0.10 / 0.03, 1e-5);
    rg_motion merged = {0};
    rg_motion_merge(&merged, &m);
    rg_motion_merge(&merged, &m);
    CHECK(merged.n_start == 4, "merged %ld", merged.n_start);
    CHECK_NEAR(rg_motion_start_vs_later(&merged), 0.10 / 0.03, 1e-5);
    rg_motion none = {0}; /* still against still: nothing to divide by */
    rg_motion_add(&none, hh8(), 5, still, still, NULL, 0);
    CHECK(isnan(rg_motion_start_ratio(&none)) && isnan(rg_motion_start_vs_later(&none)),
          "0/0 is not measured");
}

static void test_attention_sharpness(void)
{
    enum { T = 4 };
    rg_real uniform[T * T], diag[T * T], causal[T * T];
    for (int t = 0; t < T; t++)
        for (int s = 0; s < T; s++) {
            uniform[t * T + s] = (rg_real)(1.0 / T);
            diag[t * T + s] = s == t;
            causal[t * T + s] = s <= t ? (rg_real)(1.0 / (t + 1)) : 0;
        }
    double e, v;
    rg_attention_sharpness(T, 0, uniform, &e, &v);
    CHECK_NEAR(e, 1, 1e-6);
    CHECK_NEAR(v, 0, 1e-6);
    /* one frame per row: entropy 0; mean row uniform, each row 3/4 away */
    rg_attention_sharpness(T, 0, diag, &e, &v);
    CHECK_NEAR(e, 0, 1e-6);
    CHECK_NEAR(v, 0.75, 1e-6);
    /* a uniform causal row over t + 1 frames has normalized entropy 1 */
    rg_attention_sharpness(T, 1, causal, &e, &v);
    CHECK_NEAR(e, 1, 1e-6);
}

static void test_velocity_loss(void)
{
    rg_dims d;
    rg_config c = {.n_classes = 4, .he = 2, .ha = 2, .hd = 2, .hdisc = 2, .fps = 30};
    rg_dims_make(hh8(), &c, &d, NULL, 0);
    enum { T = 3 };
    rg_real x[T * 24] = {0}, y[T * 24] = {0}, dx[T * 24] = {0};
    /* the target moves value 0 by 1 per frame; the prediction holds still */
    for (int t = 0; t < T; t++)
        y[t * 24] = (rg_real)t;
    CHECK_NEAR(loss_velocity(&d, 1, T, x, y, 1, dx), 2.0, 1e-9);
    /* e_1 = e_2 = -1: dx_0 += 1, dx_1 += -1 + 1, dx_2 += -1 */
    CHECK_NEAR(dx[0], 1, 1e-9);
    CHECK_NEAR(dx[24], 0, 1e-9);
    CHECK_NEAR(dx[48], -1, 1e-9);
    /* an offset does not cost anything: only motion does */
    for (int t = 0; t < T; t++)
        x[t * 24] = (rg_real)(t + 5);
    CHECK_NEAR(loss_velocity(&d, 1, T, x, y, 0, NULL), 0, 1e-9);
}

static void test_mirror_map(void)
{
    int map[RG_MAX_JOINTS];
    char err[256];
    CHECK(rg_skeleton_mirror_map(hh8(), map, err, sizeof err) == 0, "%s", err);
    static const int want_hh[8] = {0, 1, 3, 2, 5, 4, 7, 6};
    for (int j = 0; j < 8; j++)
        CHECK(map[j] == want_hh[j], "hh8 joint %d -> %d", j, map[j]);
    CHECK(rg_skeleton_mirror_map(rg_skeleton_builtin("sbu15"), map, err, sizeof err) == 0, "%s",
          err);
    CHECK(map[3] == 6 && map[5] == 8 && map[9] == 12 && map[14] == 11 && map[0] == 0,
          "sbu15 map");
    rg_skeleton s = *hh8();
    snprintf(s.joints[7], RG_NAME_LEN, "hand_x"); /* hand_l loses its partner */
    CHECK(rg_skeleton_mirror_map(&s, map, err, sizeof err) < 0 && strstr(err, "hand_l"),
          "unpaired: %s", err);
    snprintf(s.joints[6], RG_NAME_LEN, "LeftHand");
    snprintf(s.joints[7], RG_NAME_LEN, "RightHand");
    CHECK(rg_skeleton_mirror_map(&s, map, err, sizeof err) == 0 && map[6] == 7, "Left/Right: %s",
          err);
}

/* A synthetic dataset of one recording, for the window transforms. */
static int one_recording(rg_dataset *ds, int frames)
{
    char err[256];
    memset(ds, 0, sizeof *ds);
    snprintf(ds->skeleton, sizeof ds->skeleton, "hh8");
    ds->n_classes = 1;
    snprintf(ds->classes[0], sizeof ds->classes[0], "waving");
    ds->fps = 30;
    rg_sequence *s = rg_dataset_push(ds, err, sizeof err);
    if (!s)
        return -1;
    rg_sequence tmp;
    if (rg_synth_sequence("hh8", 0, 7, &tmp, err, sizeof err) < 0 || tmp.frames < frames) {
        fprintf(stderr, "synth: %s\n", err);
        return -1;
    }
    *s = tmp;
    s->subject = 1;
    return 0;
}

/* amp alone: each window is the plain one with both people's motion about
 * their first pose scaled by one factor in [0.7, 1.4]; and adding amp to
 * a recipe leaves the windows of the draws before it as they were
 * (prev_b: base's B augmented with swap,mirror,warp,noise from rng
 * state 5). */
static void check_amp(const rg_windows *base, const rg_dataset *ds, const rg_real *prev_b)
{
    char err[256];
    rg_augment o;
    CHECK(rg_augment_parse("amp", &o, err, sizeof err) == 0 && rg_augment_active(&o), "%s", err);
    rg_windows w;
    rg_windows_alloc_like(base, 1, &w, err, sizeof err);
    rg_rng r = {9};
    CHECK(rg_windows_augment(base, ds, &o, &r, &w, err, sizeof err) == 0, "%s", err);
    const int T = base->T, D = base->D;
    const size_t per = (size_t)T * D;
    rg_real *a = malloc(per * sizeof *a), *b = malloc(per * sizeof *b);
    int map[RG_MAX_JOINTS];
    rg_skeleton_mirror_map(hh8(), map, err, sizeof err);
    double gmin = 10, gmax = 0, worst = 0;
    for (int i = 0; i < base->n; i++) {
        rg_window_extract(hh8(), map, &ds->seq[base->seq[i]], base->start[i], T, 0, 0, 1, a, b, err,
                          sizeof err);
        const rg_real *x[2] = {a, b}, *y[2] = {w.a + i * per, w.b + i * per};
        /* the factor from the largest displacement of A, then every value */
        double big = 0, g = 1;
        for (size_t k = D; k < per; k++)
            if (fabs(a[k] - a[k % D]) > big)
                big = fabs(a[k] - a[k % D]), g = (y[0][k] - y[0][k % D]) / (a[k] - a[k % D]);
        gmin = fmin(gmin, g), gmax = fmax(gmax, g);
        for (int p = 0; p < 2; p++)
            for (size_t k = 0; k < per; k++) {
                double want = x[p][k % D] + g * (x[p][k] - x[p][k % D]);
                worst = fmax(worst, fabs(y[p][k] - want));
            }
    }
    CHECK(worst < 1e-5, "amp: a value is %g m from its scaled motion", worst);
    CHECK(gmin >= 0.7 - 1e-4 && gmax <= 1.4 + 1e-4 && gmax > gmin, "amp factors %g..%g", gmin,
          gmax);
    /* amp after swap,mirror,warp,noise: window 0 draws its swap, mirror and
     * rate as before, so its B (no noise on B) is the earlier B rescaled */
    rg_augment_parse("swap,mirror,warp,noise,amp", &o, err, sizeof err);
    rg_rng r5 = {5};
    CHECK(rg_windows_augment(base, ds, &o, &r5, &w, err, sizeof err) == 0, "%s", err);
    double big = 0, g = 1;
    for (int k = D; k < T * D; k++)
        if (fabs(prev_b[k] - prev_b[k % D]) > big)
            big = fabs(prev_b[k] - prev_b[k % D]),
            g = (w.b[k] - w.b[k % D]) / (prev_b[k] - prev_b[k % D]);
    worst = 0;
    for (int k = 0; k < T * D; k++)
        worst = fmax(worst, fabs(w.b[k] - (prev_b[k % D] + g * (prev_b[k] - prev_b[k % D]))));
    CHECK(worst < 1e-5 && g >= 0.7 - 1e-4 && g <= 1.4 + 1e-4,
          "amp changed the draws before it: %g m off at factor %g", worst, g);
    rg_windows_free(&w);
    free(a);
    free(b);
}

/* shift moves the whole reactor window by one floor offset (y untouched)
 * and leaves the actor; scale multiplies each person's offsets from their
 * first-frame root by a factor of its own in [0.9, 1.1]. */
static void check_shift_scale(const rg_windows *base, const rg_dataset *ds)
{
    char err[256];
    const int T = base->T, D = base->D;
    const size_t per = (size_t)T * D;
    rg_real *a = malloc(per * sizeof *a), *b = malloc(per * sizeof *b);
    int map[RG_MAX_JOINTS];
    rg_skeleton_mirror_map(hh8(), map, err, sizeof err);
    rg_windows w;
    rg_windows_alloc_like(base, 1, &w, err, sizeof err);
    for (int mode = 0; mode < 2; mode++) {
        rg_augment o;
        CHECK(rg_augment_parse(mode ? "scale" : "shift", &o, err, sizeof err) == 0 &&
                  rg_augment_active(&o),
              "%s", err);
        rg_rng r = {11};
        CHECK(rg_windows_augment(base, ds, &o, &r, &w, err, sizeof err) == 0, "%s", err);
        double worst = 0, lo = 10, hi = 0, moved = 0;
        for (int i = 0; i < base->n; i++) {
            rg_window_extract(hh8(), map, &ds->seq[base->seq[i]], base->start[i], T, 0, 0, 1, a,
                              b, err, sizeof err);
            const rg_real *x[2] = {a, b}, *y[2] = {w.a + i * per, w.b + i * per};
            for (int p = 0; p < 2; p++) {
                const int root = 3 * hh8()->root;
                if (mode == 0) { /* a constant offset, for B only, none in y */
                    double off[3];
                    for (int c = 0; c < 3; c++)
                        off[c] = y[p][c] - x[p][c];
                    moved = fmax(moved, fabs(off[0]) + fabs(off[2]));
                    for (size_t k = 0; k < per; k++)
                        worst = fmax(worst, fabs(y[p][k] - x[p][k] - off[k % 3]));
                    worst = fmax(worst, fabs(off[1]) + (p == 0 ? fabs(off[0]) + fabs(off[2]) : 0));
                    continue;
                }
                /* the factor from a hand's offset, then every value */
                size_t k0 = 3 * 7;
                double g = (y[p][k0] - x[p][root]) / (x[p][k0] - x[p][root]);
                lo = fmin(lo, g), hi = fmax(hi, g);
                for (size_t k = 0; k < per; k++)
                    worst = fmax(worst, fabs(y[p][k] - (x[p][root + k % 3] +
                                                        g * (x[p][k] - x[p][root + k % 3]))));
            }
        }
        CHECK(worst < 1e-5, "%s: %g m off", mode ? "scale" : "shift", worst);
        if (mode == 0)
            CHECK(moved > 0.05, "shift moved no window (%g m at most)", moved);
        else
            CHECK(lo >= 0.9 - 1e-4 && hi <= 1.1 + 1e-4 && hi > lo, "scale factors %g..%g", lo, hi);
    }
    rg_windows_free(&w);
    free(a);
    free(b);
}

static void test_window_transforms(void)
{
    rg_dataset ds;
    enum { T = 20 };
    if (one_recording(&ds, T + 10) < 0) {
        CHECK(0, "no synthetic recording");
        return;
    }
    char err[256];
    rg_windows base;
    CHECK(rg_windows_make(&ds, T, 10, NULL, NULL, &base, err, sizeof err) == 0, "%s", err);
    int map[RG_MAX_JOINTS];
    rg_skeleton_mirror_map(hh8(), map, err, sizeof err);
    const int D = 24;
    rg_real *a = malloc(sizeof(rg_real) * T * D), *b = malloc(sizeof(rg_real) * T * D);
    rg_real *a2 = malloc(sizeof(rg_real) * T * D), *b2 = malloc(sizeof(rg_real) * T * D);
    /* no transform: exactly the window rg_windows_make made */
    CHECK(rg_window_extract(hh8(), map, &ds.seq[0], base.start[1], T, 0, 0, 1, a, b, err,
                            sizeof err) == 0,
          "%s", err);
    double diff = 0;
    for (int i = 0; i < T * D; i++)
        diff = fmax(diff, fabs(a[i] - base.a[(size_t)T * D + i]) + fabs(b[i] - base.b[(size_t)T * D + i]));
    CHECK(diff < 1e-6, "plain extract differs by %g", diff);
    /* swap: the actor is the recording's B, in its own canonical frame */
    rg_window_extract(hh8(), map, &ds.seq[0], 0, T, 1, 0, 1, a2, b2, err, sizeof err);
    rg_frame f;
    rg_frame_from_pose(hh8(), ds.seq[0].b, &f, err, sizeof err);
    rg_real want[24];
    rg_frame_apply(&f, 8, ds.seq[0].b + 5 * D, want);
    diff = 0;
    for (int i = 0; i < D; i++)
        diff = fmax(diff, fabs(a2[5 * D + i] - want[i]));
    CHECK(diff < 1e-5, "swapped actor differs by %g", diff);
    /* mirror: x negated, left and right exchanged; the window stays canonical
     * (the actor's left shoulder at +x in its first frame), and mirroring
     * twice gives the window back */
    rg_window_extract(hh8(), map, &ds.seq[0], 0, T, 0, 1, 1, a2, b2, err, sizeof err);
    rg_window_extract(hh8(), map, &ds.seq[0], 0, T, 0, 0, 1, a, b, err, sizeof err);
    CHECK(a2[3 * 2] > 0 && a[3 * 2] > 0, "shoulder_l at +x: %g %g", a2[6], a[6]);
    diff = 0;
    for (int t = 0; t < T; t++)
        for (int j = 0; j < 8; j++) {
            const rg_real *p = a + (t * 8 + map[j]) * 3, *q = a2 + (t * 8 + j) * 3;
            diff = fmax(diff, fabs(q[0] + p[0]) + fabs(q[1] - p[1]) + fabs(q[2] - p[2]));
        }
    CHECK(diff < 1e-5, "mirror image differs by %g", diff);
    /* warp: rate 2 takes every other frame */
    rg_window_extract(hh8(), map, &ds.seq[0], 0, T / 2, 0, 0, 2, a2, b2, err, sizeof err);
    rg_window_extract(hh8(), map, &ds.seq[0], 0, T, 0, 0, 1, a, b, err, sizeof err);
    diff = 0;
    for (int t = 0; t < T / 2; t++)
        for (int i = 0; i < D; i++)
            diff = fmax(diff, fabs(a2[t * D + i] - a[2 * t * D + i]));
    CHECK(diff < 1e-5, "rate 2 differs from every other frame by %g", diff);
    /* a rate too slow for the recording is clamped, never read past its end */
    CHECK(rg_window_extract(hh8(), map, &ds.seq[0], ds.seq[0].frames - T, T, 0, 0, 50, a, b, err,
                            sizeof err) == 0,
          "%s", err);
    /* augmentation keeps labels and shapes; the same rng state, the same draw */
    rg_augment o;
    CHECK(rg_augment_parse("swap,mirror,warp,noise", &o, err, sizeof err) == 0, "%s", err);
    CHECK(rg_augment_parse("swap,flip", &o, err, sizeof err) < 0 && strstr(err, "flip"), "bad word");
    rg_augment_parse("swap,mirror,warp,noise", &o, err, sizeof err);
    rg_windows w1, w2;
    rg_windows_alloc_like(&base, 1, &w1, err, sizeof err);
    rg_windows_alloc_like(&base, 1, &w2, err, sizeof err);
    rg_rng r1 = {5}, r2 = {5};
    CHECK(rg_windows_augment(&base, &ds, &o, &r1, &w1, err, sizeof err) == 0, "%s", err);
    rg_windows_augment(&base, &ds, &o, &r2, &w2, err, sizeof err);
    CHECK(memcmp(w1.a, w2.a, sizeof(rg_real) * base.n * T * D) == 0, "not deterministic");
    CHECK(w1.label[0] == base.label[0] && w1.n == base.n, "labels");
    rg_windows all;
    CHECK(rg_windows_variants(&base, &ds, &o, &all, err, sizeof err) == 0 && all.n == 4 * base.n,
          "variants: %d", all.n);
    check_amp(&base, &ds, w1.b);
    check_shift_scale(&base, &ds);
    rg_windows_free(&all);
    rg_windows_free(&w1);
    rg_windows_free(&w2);
    rg_windows_free(&base);
    free(a);
    free(b);
    free(a2);
    free(b2);
    rg_dataset_free(&ds);
}

/* Two training windows and one test window, built by hand: the searches
 * pick the window whose actor is nearest, and the seeded forms move the
 * neighbour's motion onto the test window's own first pose. */
static void test_nn_baselines(void)
{
    enum { T = 3, D = 24 };
    rg_real ta[2 * T * D], tb[2 * T * D], qa[T * D], qb[T * D];
    int lab[2] = {0, 0}, seq[2] = {0, 1}, st[2] = {0, 0};
    for (int i = 0; i < 2 * T * D; i++) {
        int w = i / (T * D), t = (i / D) % T;
        ta[i] = (rg_real)(w * 10 + t * 0.1 + (i % D) * 0.01); /* window 1 far from window 0 */
        tb[i] = (rg_real)(w * 100 + t + (i % D) * 0.1); /* B moves by 1 per frame */
    }
    for (int i = 0; i < T * D; i++) {
        qa[i] = (rg_real)(10 + (i / D) * 0.1 + (i % D) * 0.01); /* window 1's actor itself */
        qb[i] = (rg_real)(7 + (i % D) * 0.5);
    }
    rg_windows train = {2, T, D, ta, tb, lab, seq, st}, test = {1, T, D, qa, qb, lab, seq, st};
    rg_real pred[T * D];
    char err[256];
    CHECK(rg_baseline_nn_seq(&train, &test, 0, pred, err, sizeof err) == 0, "%s", err);
    CHECK_NEAR(pred[2 * D + 3], 100 + 2 + 0.3, 1e-5);
    CHECK(rg_baseline_nn_seq(&train, &test, 1, pred, err, sizeof err) == 0, "%s", err);
    /* test's first B pose (7 + 0.5 i) plus the neighbour's motion (+t) */
    CHECK_NEAR(pred[2 * D + 3], 7 + 1.5 + 2, 1e-5);
    CHECK(rg_baseline_nn_seeded(&train, &test, pred, err, sizeof err) == 0, "%s", err);
    CHECK_NEAR(pred[1 * D + 3], 7 + 1.5 + 1, 1e-5);
    CHECK(rg_baseline_nn(&train, &test, pred, err, sizeof err) == 0, "%s", err);
    CHECK_NEAR(pred[1 * D + 3], 100 + 1 + 0.3, 1e-5);
}

/* The actor skip's warm start: a new residual skip model (zero output
 * layer) with S from rg_baseline_skip_init answers exactly as the linear
 * baseline (want: its prediction for test), whatever its normalization. */
/* The largest distance, over the test window's frames, between a fresh
 * residual skip model (output flags `output`) started by
 * rg_baseline_skip_init on train and want [T][D]; -1 when it failed. */
static double skip_init_error(const rg_windows *train, const rg_windows *test, int output,
                              const rg_real *want)
{
    static const char *classes[] = {"waving", "shaking", "rocket", "parachute"};
    rg_config c = {.n_classes = 4, .he = 3, .ha = 4, .hd = 5, .hdisc = 3, .fps = 30,
                   .start = RG_START_SEEDED, .output = output};
    char err[256];
    rg_model *m = rg_model_init(hh8(), classes, &c, 3, err, sizeof err);
    CHECK(m, "%s", err);
    if (!m)
        return -1;
    const int T = test->T, D = test->D;
    rg_rng r = {17};
    for (int i = 0; i < D; i++) {
        m->w.a_mean[i] = (rg_real)rg_rng_range(&r, -1, 1);
        m->w.a_std[i] = (rg_real)rg_rng_range(&r, 0.5, 2);
        m->w.b_mean[i] = (rg_real)rg_rng_range(&r, -1, 1);
        m->w.b_std[i] = (rg_real)rg_rng_range(&r, 0.5, 2);
    }
    int ok = rg_baseline_skip_init(train, 1e-6, m, err, sizeof err) == 0;
    CHECK(ok, "%s", err);
    const rg_dims *d = &m->lay.d;
    rg_real *mem = malloc(gen_acts_size(d, 1, T) * sizeof *mem);
    rg_real *xa = malloc((size_t)T * D * sizeof *xa), x0[3 * RG_MAX_JOINTS],
            out[3 * RG_MAX_JOINTS];
    double worst = -1;
    if (ok && mem && xa) {
        gen_acts a;
        gen_acts_bind(&a, d, 1, T, mem);
        rg_standardize(T, D, m->w.a_mean, m->w.a_std, test->a, xa);
        rg_standardize(1, D, m->w.b_mean, m->w.b_std, test->b, x0);
        gen_forward(&m->w, d, &a, 1, T, xa, x0, NULL, 0);
        worst = 0;
        for (int t = 0; t < T; t++) {
            rg_destandardize(1, D, m->w.b_mean, m->w.b_std, a.xhat + (size_t)t * D, out);
            for (int i = 0; i < D; i++)
                worst = fmax(worst, fabs(out[i] - want[(size_t)t * D + i]));
        }
    }
    free(mem);
    free(xa);
    rg_model_free(m);
    return worst;
}

static void check_skip_init(const rg_windows *train, const rg_windows *test, const rg_real *want)
{
    double worst = skip_init_error(train, test, RG_OUTPUT_RESIDUAL | RG_OUTPUT_ACTOR_SKIP, want);
    CHECK(worst >= 0 && worst < 1e-3, "skip warm start: %g from the linear baseline", worst);
    /* a model without the skip is refused */
    static const char *classes[] = {"waving", "shaking", "rocket", "parachute"};
    rg_config c = {.n_classes = 4, .he = 3, .ha = 4, .hd = 5, .hdisc = 3, .fps = 30,
                   .start = RG_START_SEEDED, .output = RG_OUTPUT_RESIDUAL};
    char err[256];
    rg_model *m = rg_model_init(hh8(), classes, &c, 3, err, sizeof err);
    CHECK(m && rg_baseline_skip_init(train, 1, m, err, sizeof err) < 0 && strstr(err, "no actor skip"),
          "no skip: %s", err);
    rg_model_free(m);
}

/* The skip's start for an actor-median3 model fits on the median's view:
 * training B moves by a linear map of the median-filtered actor's motion,
 * and A has one-frame glitches.  The median model started from the fit
 * reproduces a test window exactly; a plain skip, fitted on the raw view,
 * cannot (the glitches are in its inputs and not in B).  The reference
 * median here sorts the three values. */
static double med3_ref(double x, double y, double z)
{
    double v[3] = {x, y, z};
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2 - i; j++)
            if (v[j] > v[j + 1]) {
                double t = v[j];
                v[j] = v[j + 1];
                v[j + 1] = t;
            }
    return v[1];
}

static void test_skip_init_median(void)
{
    enum { N = 40, T = 10, D = 24 };
    static rg_real ta[N * T * D], tb[N * T * D], qa[T * D], qb[T * D];
    int lab[N] = {0}, seq[N] = {0}, st[N] = {0};
    rg_rng rng = {5};
    rg_real *as[2] = {ta, qa}, *bs[2] = {tb, qb};
    int ns[2] = {N, 1};
    for (int set = 0; set < 2; set++)
        for (int w = 0; w < ns[set]; w++) {
            rg_real *a = as[set] + (size_t)w * T * D, *b = bs[set] + (size_t)w * T * D;
            for (int t = 0; t < T; t++) /* a smooth walk ... */
                for (int k = 0; k < D; k++)
                    a[t * D + k] = (rg_real)((t ? a[(t - 1) * D + k] : 0) + rg_rng_normal(&rng));
            for (int t = 2; t < T; t += 3) /* ... with a one-frame glitch every third frame */
                a[t * D + (t * 7 + w) % D] += 25;
            for (int t = 0; t < T; t++)
                for (int k = 0; k < D; k++) {
                    const rg_real *x = a + k;
                    double m = med3_ref(x[(t > 1 ? t - 2 : 0) * D], x[(t > 0 ? t - 1 : 0) * D],
                                        x[t * D]);
                    b[t * D + k] = (rg_real)(5 + k + (k % 2 ? 2 : -1.5) * (m - a[k]));
                }
        }
    rg_windows train = {N, T, D, ta, tb, lab, seq, st}, test = {1, T, D, qa, qb, lab, seq, st};
    double med = skip_init_error(
        &train, &test, RG_OUTPUT_RESIDUAL | RG_OUTPUT_ACTOR_SKIP | RG_OUTPUT_SKIP_MEDIAN, qb);
    double plain = skip_init_error(&train, &test, RG_OUTPUT_RESIDUAL | RG_OUTPUT_ACTOR_SKIP, qb);
    CHECK(med >= 0 && med < 1e-3, "median skip start: %g from the reaction", med);
    CHECK(plain > 0.1, "a plain skip fits the median's reaction too well: %g", plain);
}

/* The linear baseline recovers an exact linear reaction: training B moves
 * by twice A's motion (mirrored in z) plus a tenth of the next value's
 * motion; on a new actor it predicts that from the test window's own first
 * B pose.  Random actors keep X'X full rank. */
static void test_linear_baseline(void)
{
    enum { N = 40, T = 8, D = 24 };
    static rg_real ta[N * T * D], tb[N * T * D], qa[T * D], qb[T * D], pred[T * D];
    int lab[N] = {0}, seq[N] = {0}, st[N] = {0};
    rg_rng rng = {3};
    rg_real *as[2] = {ta, qa}, *bs[2] = {tb, qb};
    int ns[2] = {N, 1};
    for (int set = 0; set < 2; set++)
        for (int w = 0; w < ns[set]; w++) {
            rg_real *a = as[set] + (size_t)w * T * D, *b = bs[set] + (size_t)w * T * D;
            for (int i = 0; i < T * D; i++)
                a[i] = (rg_real)rg_rng_normal(&rng);
            for (int t = 0; t < T; t++)
                for (int k = 0; k < D; k++) {
                    int k1 = (k + 1) % D;
                    double gain = k % 3 == 2 ? -2 : 2;
                    b[t * D + k] = (rg_real)(5 + k + w + gain * (a[t * D + k] - a[k]) +
                                             0.1 * (a[t * D + k1] - a[k1]));
                }
        }
    rg_windows train = {N, T, D, ta, tb, lab, seq, st}, test = {1, T, D, qa, qb, lab, seq, st};
    char err[256];
    CHECK(rg_baseline_linear_seeded(&train, &test, 0, pred, err, sizeof err) < 0 &&
              strstr(err, "lambda"),
          "lambda 0 accepted");
    CHECK(rg_baseline_linear_seeded(&train, &test, 1e-6, pred, err, sizeof err) == 0, "%s", err);
    double worst = 0, still = 0;
    for (int i = 0; i < T * D; i++) {
        worst = fmax(worst, fabs(pred[i] - qb[i]));
        still = fmax(still, fabs(qb[i % D] - qb[i]));
    }
    CHECK(worst < 1e-3 && still > 1, "linear baseline: %g off (holding still: %g)", worst, still);
    check_skip_init(&train, &test, pred);
}

/* The smoothed reference: a constant pose stays itself, a ramp keeps its
 * value where the Gaussian fits in the window (it is symmetric), and at the
 * window's first frame the one-sided weights pull towards the later frames
 * by exactly their weighted mean. */
static void test_smoothed_reference(void)
{
    enum { T = 20, D = 24 };
    rg_real b[T * D], a[T * D] = {0}, pred[T * D];
    int lab[1] = {0}, seq[1] = {0}, st[1] = {0};
    for (int i = 0; i < T * D; i++)
        b[i] = (rg_real)((i % D) == 0 ? i / D : 3); /* value 0 ramps, the rest constant */
    rg_windows test = {1, T, D, a, b, lab, seq, st};
    rg_baseline_smoothed(&test, 2.0, pred);
    CHECK_NEAR(pred[5 * D + 1], 3, 1e-6);
    CHECK_NEAR(pred[10 * D], 10, 1e-5);
    double num = 0, den = 0; /* frame 0: frames 0..6 weighted by exp(-s^2/8) */
    for (int s = 0; s <= 6; s++) {
        num += s * exp(-s * s / 8.0);
        den += exp(-s * s / 8.0);
    }
    CHECK_NEAR(pred[0], num / den, 1e-5);
}

/* The despiked reference: a one-frame glitch goes; a ramp and a square
 * wave of three-frame plateaus (a median's fixed points) stay; the window's
 * first and last frames are kept as they are, glitch or not. */
static void test_despiked_reference(void)
{
    enum { T = 12, D = 24 };
    rg_real b[T * D], a[T * D] = {0}, pred[T * D];
    int lab[1] = {0}, seq[1] = {0}, st[1] = {0};
    for (int t = 0; t < T; t++)
        for (int i = 0; i < D; i++)
            b[t * D + i] = (rg_real)(i == 0   ? t              /* a ramp */
                                     : i == 1 ? (t == 5 ? 9 : 1) /* a glitch at frame 5 */
                                     : i == 2 ? (t % 6 < 3)      /* 1,1,1,0,0,0,... */
                                              : 0);
    b[3] = -7;               /* glitches at the first and last frames */
    b[(T - 1) * D + 3] = 7;
    rg_windows test = {1, T, D, a, b, lab, seq, st};
    rg_baseline_despiked(&test, pred);
    for (int t = 0; t < T; t++) {
        CHECK_NEAR(pred[t * D], t, 0);
        CHECK_NEAR(pred[t * D + 1], 1, 0);
        CHECK_NEAR(pred[t * D + 2], b[t * D + 2], 0);
    }
    CHECK_NEAR(pred[3], -7, 0);
    CHECK_NEAR(pred[(T - 1) * D + 3], 7, 0);
    CHECK_NEAR(pred[1 * D + 3], 0, 0); /* next to the glitch: the median of -7, 0, 0 */
}

/* AFD with B's placement given: a reactor standing in the wrong place
 * scores 0; one whose arm is off keeps that error; a root that sways about
 * the truth with zero mean is not moved, so the figure is the plain AFD.
 * From the first frame alone: the offset is that frame's. */
static void test_afd_placed(void)
{
    enum { T = 12, J = 8, D = J * 3 };
    const int root = hh8()->root;
    rg_real truth[T * D], pred[T * D];
    for (int i = 0; i < T * D; i++)
        truth[i] = (rg_real)(0.1 * sin(0.7 * i) + 0.01 * (i / D));
    /* placed 0.4 m across and 0.1 m up: only the placement is wrong */
    for (int i = 0; i < T * D; i++)
        pred[i] = truth[i] + (rg_real)((i % 3) == 0 ? 0.4 : (i % 3) == 1 ? 0.1 : 0);
    CHECK_NEAR(rg_afd_placed(T, J, root, pred, truth), 0, 1e-6);
    rg_metrics m = {0};
    rg_metrics_add(&m, T, J, pred, truth);
    CHECK_NEAR(m.afd, sqrt(J * (0.16 + 0.01)), 1e-5); /* the plain AFD sees every joint off */
    /* and one hand 0.3 m off along z as well: that error stays */
    for (int t = 0; t < T; t++)
        pred[(t * J + 7) * 3 + 2] += (rg_real)0.3;
    CHECK_NEAR(rg_afd_placed(T, J, root, pred, truth), 0.3, 1e-6);
    /* the root sways ±5 mm about the truth (zero mean): nothing moves */
    memcpy(pred, truth, sizeof pred);
    double plain = 0;
    for (int t = 0; t < T; t++) {
        pred[(t * J + root) * 3] += (rg_real)(t % 2 ? 0.005 : -0.005);
        plain += 0.005;
    }
    CHECK_NEAR(rg_afd_placed(T, J, root, pred, truth), plain / T, 1e-6);
    /* placed from the first frame alone: that frame's root is -5 mm off in
     * x, so every joint of every frame moves +5 mm; the other 7 joints end
     * 5 mm off, the root 0 on even frames and 10 mm on odd ones */
    double even = sqrt((J - 1) * 25e-6), odd = sqrt((J - 1) * 25e-6 + 1e-4);
    CHECK_NEAR(rg_afd_start_placed(T, J, root, pred, truth), (even + odd) / 2, 1e-6);
    /* a reactor placed wrong by a constant: the first frame finds it too */
    for (int i = 0; i < T * D; i++)
        pred[i] = truth[i] + (rg_real)((i % 3) == 2 ? -0.25 : 0);
    CHECK_NEAR(rg_afd_start_placed(T, J, root, pred, truth), 0, 1e-6);
    /* and a reactor walking away at 1 cm a frame: the first frame does not
     * know where it goes, the window mean halves the error */
    for (int t = 0; t < T; t++)
        for (int j = 0; j < J; j++)
            pred[(t * J + j) * 3] = truth[(t * J + j) * 3] + (rg_real)(0.01 * t);
    double walk = 0;
    for (int t = 0; t < T; t++)
        walk += sqrt(J) * 0.01 * t;
    CHECK_NEAR(rg_afd_start_placed(T, J, root, pred, truth), walk / T, 1e-5);
}

int main(void)
{
    RUN(test_speed_and_hands);
    RUN(test_start_step);
    RUN(test_attention_sharpness);
    RUN(test_velocity_loss);
    RUN(test_mirror_map);
    RUN(test_window_transforms);
    RUN(test_nn_baselines);
    RUN(test_linear_baseline);
    RUN(test_smoothed_reference);
    RUN(test_despiked_reference);
    RUN(test_afd_placed);
    RUN(test_skip_init_median);
    TEST_END();
}
