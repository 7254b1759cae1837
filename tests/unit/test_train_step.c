/* test_train_step.c -- the trainer's update step: the output layer's
 * decoupled weight decay (rg_train_opts.out_decay) shrinks W_out and b_out
 * by exactly 1 − lr·decay after the RMSprop step and leaves every other
 * parameter bit for bit as the same step without it; a learning rate
 * raised past 1/decay after the trainer's check clears the layer.  And the
 * despiked real windows D is shown (rg_train_opts.disc_real_despiked). */
#include "model.h"
#include "test.h"
#include "train.h"

#include <stdlib.h>
#include <string.h>

static const char *classes[] = {"waving", "shaking", "rocket", "parachute"};

enum { NB = 3, NT = 6 };

static rg_model *tiny(void)
{
    rg_config c = {.n_classes = 4, .he = 4, .ha = 4, .hd = 5, .hdisc = 4, .fps = 30,
                   .start = RG_START_SEEDED, .output = RG_OUTPUT_RESIDUAL | RG_OUTPUT_ACTOR_SKIP};
    char err[256];
    rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 7, err, sizeof err);
    CHECK(m, "rg_model_init: %s", err);
    return m;
}

static rg_real wave(unsigned i) { return (rg_real)sin(0.37 * i + 0.11 * (i % 5)); }

/* The fixed batch of these tests: NB seeded windows of NT frames of D <= 64
 * values, filled with waves (one buffer set: each test fills it before use). */
static rg_batch wave_batch(int D)
{
    static rg_real xa[NB * NT * 64], xb[NB * NT * 64], x0[NB * 64];
    static int y[NB] = {0, 2, 3};
    CHECK(D <= 64, "D %d", D);
    if (D > 64)
        D = 64;
    for (unsigned i = 0; i < (unsigned)(NB * NT * D); i++)
        xa[i] = wave(i), xb[i] = wave(3 * i + 1);
    for (unsigned i = 0; i < (unsigned)(NB * D); i++)
        x0[i] = wave(7 * i + 2);
    return (rg_batch){.B = NB, .T = NT, .xa = xa, .xb = xb, .x0 = x0, .y = y};
}

/* One step of a fresh tiny skip model on a fixed batch, the trainer made
 * at lr and the step taken at lr_step (a schedule's rg_trainer_set_lr). */
static rg_model *stepped_at(double decay, double lr, double lr_step)
{
    rg_model *m = tiny();
    if (!m)
        return NULL;
    rg_batch b = wave_batch(m->lay.d.D);
    rg_train_opts o;
    rg_train_opts_default(&o);
    o.lr = lr;
    o.out_decay = decay;
    char err[256];
    rg_trainer *tr = rg_trainer_new(m, NB, NT, &o, err, sizeof err);
    CHECK(tr, "rg_trainer_new: %s", err);
    if (tr && lr_step != lr)
        rg_trainer_set_lr(tr, lr_step, 0);
    rg_losses l;
    CHECK(tr && rg_trainer_step(tr, &b, &l) == 0, "step failed");
    rg_trainer_free(tr);
    return m;
}

static rg_model *stepped(double decay, double lr) { return stepped_at(decay, lr, lr); }

/* The trainer refuses lr·decay >= 1, but a schedule may raise lr later;
 * then the layer is cleared to zero, not flipped in sign and grown. */
static void test_out_decay_clamps_a_raised_rate(void)
{
    rg_model *m = stepped_at(50, 0.01, 0.05); /* 1 - 0.05·50 = -1.5 */
    if (!m)
        return;
    const rg_dims *d = &m->lay.d;
    size_t nonzero = 0;
    for (size_t i = 0; i < (size_t)d->D * d->hd; i++)
        nonzero += m->w.out_w[i] != 0;
    for (int i = 0; i < d->D; i++)
        nonzero += m->w.out_b[i] != 0;
    CHECK(nonzero == 0, "%zu output values survive a decay factor below zero", nonzero);
    rg_model_free(m);
}

static void test_out_decay_shrinks_the_output_layer_only(void)
{
    const double lr = 0.01, decay = 5;
    rg_model *plain = stepped(0, lr), *decayed = stepped(decay, lr);
    if (!plain || !decayed)
        return;
    const rg_dims *d = &plain->lay.d;
    const rg_real *w0 = plain->w.out_w, *b0 = plain->w.out_b;
    size_t nw = (size_t)d->D * d->hd, bad = 0, changed = 0;
    for (size_t i = 0; i < plain->lay.total; i++) {
        const rg_real *p = plain->buf + i;
        int in_out = (p >= w0 && p < w0 + nw) || (p >= b0 && p < b0 + d->D);
        rg_real want = in_out ? (rg_real)(*p * (1 - lr * decay)) : *p;
        bad += decayed->buf[i] != want;
        changed += in_out && *p != 0;
    }
    CHECK(bad == 0, "%zu of %zu parameters differ from the plain step (shrunk on W_out, b_out)",
          bad, plain->lay.total);
    CHECK(changed > nw / 2, "only %zu output weights are non-zero: the check proves little", changed);
    rg_model_free(plain);
    rg_model_free(decayed);
}

static void test_out_decay_refuses_bad_values(void)
{
    rg_model *m = tiny();
    if (!m)
        return;
    const double bad[][2] = {{-1, 0.01}, {NAN, 0.01}, {100, 0.01}, {INFINITY, 0.001}};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        rg_train_opts o;
        rg_train_opts_default(&o);
        o.out_decay = bad[k][0];
        o.lr = bad[k][1];
        char err[256] = "";
        rg_trainer *tr = rg_trainer_new(m, NB, NT, &o, err, sizeof err);
        CHECK(!tr && strstr(err, "output decay"), "decay %g lr %g: %s", bad[k][0], bad[k][1], err);
        rg_trainer_free(tr);
    }
    rg_model_free(m);
}

/* The two-thread trainer's summed gradients (split over the threads by
 * range) against a one-thread trainer's on the same batch: the same sums in
 * another order, so within 1e-5 of the largest (1.6e-7 seen), and every
 * value there (a slice dropped from the sum leaves its values at 0). */
static void check_split_sum_against_one_thread(rg_model *m, rg_trainer *tr2, const rg_batch *b)
{
    rg_train_opts o;
    rg_train_opts_default(&o);
    char err[256];
    rg_trainer *tr1 = rg_trainer_new(m, NB, NT, &o, err, sizeof err);
    CHECK(tr1, "rg_trainer_new: %s", err);
    if (!tr1)
        return;
    const rg_layout *l = &m->lay;
    for (int which = 0; which < 2; which++) {
        if (which) {
            rg_trainer_loss_g(tr1, b, 1, NULL);
            rg_trainer_loss_g(tr2, b, 1, NULL);
        } else {
            rg_trainer_loss_d(tr1, b, 1, NULL);
            rg_trainer_loss_d(tr2, b, 1, NULL);
        }
        size_t lo = which ? l->g_begin : l->d_begin, hi = which ? l->g_end : l->d_end;
        const rg_real *g1 = rg_trainer_grad(tr1), *g2 = rg_trainer_grad(tr2);
        double big = 0, worst = 0;
        size_t lost = 0; /* a value one thread has and the split sum left at 0 */
        for (size_t j = lo; j < hi; j++) {
            big = fmax(big, fabs(g1[j]));
            worst = fmax(worst, fabs(g1[j] - g2[j]));
            lost += g1[j] != 0 && g2[j] == 0;
        }
        CHECK(big > 0 && worst <= 1e-5 * big, "%s: gradients differ by %g (largest %g)",
              which ? "G" : "D", worst, big);
        CHECK(lost == 0, "%s: %zu gradient values missing from the split sum", which ? "G" : "D",
              lost);
    }
    rg_trainer_free(tr1);
}

/* The RMSprop update of a two-thread step against its formula, value by
 * value: a generator past train.c's SLICE_MIN (65,536 values), so that
 * its gradient sum and update are split over the two threads, and a small
 * discriminator, done on one.  After the step the trainer's gradient holds
 * D's (the D step) and G's (the G step), each the one its update used; v
 * starts at 0.  With and without clipping (the norm over each range, in
 * order, as train.c sums it). */
static void test_rmsprop_step_matches_its_formula(void)
{
    for (int clipped = 0; clipped < 2; clipped++) {
        rg_config c = {.n_classes = 4, .he = 16, .ha = 64, .hd = 128, .hdisc = 4, .fps = 30};
        char err[256];
        rg_model *m = rg_model_init(rg_skeleton_builtin("hh8"), classes, &c, 3, err, sizeof err);
        CHECK(m, "rg_model_init: %s", err);
        if (!m)
            return;
        const rg_layout *l = &m->lay;
        CHECK(l->g_end - l->g_begin > 65536, "G has %zu values: the split is not taken",
              l->g_end - l->g_begin);
        rg_real *p0 = malloc(l->total * sizeof *p0);
        CHECK(p0, "out of memory");
        if (!p0)
            return;
        memcpy(p0, m->buf, l->total * sizeof *p0);
        rg_batch b = wave_batch(l->d.D);
        rg_train_opts o;
        rg_train_opts_default(&o);
        o.threads = 2;
        o.clip = clipped ? 0.5 : 0;
        rg_trainer *tr = rg_trainer_new(m, NB, NT, &o, err, sizeof err);
        CHECK(tr, "rg_trainer_new: %s", err);
        if (tr && !clipped)
            check_split_sum_against_one_thread(m, tr, &b);
        rg_losses loss;
        if (tr && rg_trainer_step(tr, &b, &loss) == 0) {
            const rg_real *g = rg_trainer_grad(tr), *v = rg_trainer_rms(tr);
            const size_t range[2][2] = {{l->d_begin, l->d_end}, {l->g_begin, l->g_end}};
            size_t bad = 0, moved = 0, scaled = 0;
            for (int r = 0; r < 2; r++) {
                double n2 = 0, scale = 1;
                for (size_t i = range[r][0]; i < range[r][1]; i++)
                    n2 += (double)g[i] * g[i];
                if (o.clip > 0 && n2 > o.clip * o.clip)
                    scale = o.clip / sqrt(n2), scaled++;
                for (size_t i = range[r][0]; i < range[r][1]; i++) {
                    double gi = g[i] * scale;
                    rg_real vi = (rg_real)(o.rho * 0 + (1 - o.rho) * gi * gi);
                    rg_real pi = p0[i] - (rg_real)(o.lr * gi / (sqrt((double)vi) + o.eps));
                    bad += v[i] != vi || m->buf[i] != pi;
                    moved += m->buf[i] != p0[i];
                }
            }
            CHECK(bad == 0, "%zu of %zu values are not the formula's", bad, l->total);
            CHECK(moved > l->total / 2, "only %zu of %zu values moved", moved, l->total);
            CHECK(scaled == (size_t)(clipped ? 2 : 0), "%zu ranges clipped", scaled);
        } else {
            CHECK(0, "step failed");
        }
        rg_trainer_free(tr);
        free(p0);
        rg_model_free(m);
    }
}

/* L_D with D shown B and, for its gradient's range, a copy of the trainer's
 * gradient (the caller frees it); NULL when the trainer cannot be made. */
static rg_real *loss_d_of(rg_model *m, int despiked, const rg_batch *b, double *ld, double *lg)
{
    rg_train_opts o;
    rg_train_opts_default(&o);
    o.disc_real_despiked = despiked;
    char err[256];
    rg_trainer *tr = rg_trainer_new(m, NB, NT, &o, err, sizeof err);
    CHECK(tr, "rg_trainer_new: %s", err);
    if (!tr)
        return NULL;
    rg_losses l;
    *ld = rg_trainer_loss_d(tr, b, 1, &l);
    rg_real *g = malloc(m->lay.total * sizeof *g);
    CHECK(g, "out of memory");
    if (g)
        memcpy(g, rg_trainer_grad(tr), m->lay.total * sizeof *g);
    *lg = rg_trainer_loss_g(tr, b, 0, &l);
    rg_trainer_free(tr);
    return g;
}

/* --disc-real despiked: D's real windows are B through a 3-frame median in
 * time, ends kept.  Against this test's own median: L_D and D's gradient
 * with the option on a batch with a one-frame glitch are, bit for bit, those
 * without it on the batch the test despiked itself; the glitch does change
 * L_D as recorded; and G's loss still sees the recording (the option is D's
 * real input only). */
static void test_disc_real_despiked(void)
{
    rg_model *m = tiny();
    if (!m)
        return;
    const rg_layout *l = &m->lay;
    const int D = l->d.D;
    rg_batch b = wave_batch(D);
    static rg_real spiky[NB * NT * 64], med[NB * NT * 64];
    memcpy(spiky, b.xb, (size_t)NB * NT * D * sizeof *spiky);
    spiky[(1 * NT + 2) * D + 3] += 4; /* window 1, frame 2: a one-frame jump */
    spiky[(2 * NT + 0) * D + 5] -= 3; /* window 2, frame 0: an end, kept */
    for (int w = 0; w < NB; w++)
        for (int t = 0; t < NT; t++)
            for (int i = 0; i < D; i++) {
                const rg_real *x = spiky + ((size_t)w * NT + t) * D + i;
                rg_real v = x[0];
                if (t > 0 && t < NT - 1) {
                    rg_real a = x[-D], c = x[D];
                    v = a > v ? (v > c ? v : (a > c ? c : a)) : (a > c ? a : (v > c ? c : v));
                }
                med[((size_t)w * NT + t) * D + i] = v;
            }
    CHECK(med[(2 * NT + 0) * D + 5] == spiky[(2 * NT + 0) * D + 5], "the test's median moved an end");
    rg_batch bs = b, bm = b;
    bs.xb = spiky, bm.xb = med;
    double ld_on, lg_on, ld_ref, lg_ref, ld_rec, lg_rec;
    rg_real *g_on = loss_d_of(m, 1, &bs, &ld_on, &lg_on);
    rg_real *g_ref = loss_d_of(m, 0, &bm, &ld_ref, &lg_ref);
    rg_real *g_rec = loss_d_of(m, 0, &bs, &ld_rec, &lg_rec);
    if (g_on && g_ref && g_rec) {
        CHECK(ld_on == ld_ref, "L_D %.9g despiked against %.9g on the test's median", ld_on, ld_ref);
        size_t bad = 0;
        for (size_t i = l->d_begin; i < l->d_end; i++)
            bad += g_on[i] != g_ref[i];
        CHECK(bad == 0, "%zu of D's %zu gradient values differ from the test's median's", bad,
              l->d_end - l->d_begin);
        CHECK(ld_rec != ld_on, "the glitch changed nothing in L_D as recorded (%.9g)", ld_rec);
        CHECK(lg_on == lg_rec && lg_on != lg_ref, "L_G %.9g: not the recording's %.9g (median %.9g)",
              lg_on, lg_rec, lg_ref);
    }
    free(g_on), free(g_ref), free(g_rec);
    rg_model_free(m);
}

int main(void)
{
    RUN(test_disc_real_despiked);
    RUN(test_rmsprop_step_matches_its_formula);
    RUN(test_out_decay_shrinks_the_output_layer_only);
    RUN(test_out_decay_refuses_bad_values);
    RUN(test_out_decay_clamps_a_raised_rate);
    TEST_END();
}
