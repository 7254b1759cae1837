/* test_train_step.c -- the trainer's update step: the output layer's
 * decoupled weight decay (rg_train_opts.out_decay) shrinks W_out and b_out
 * by exactly 1 − lr·decay after the RMSprop step and leaves every other
 * parameter bit for bit as the same step without it; a learning rate
 * raised past 1/decay after the trainer's check clears the layer. */
#include "model.h"
#include "test.h"
#include "train.h"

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

/* One step of a fresh tiny skip model on a fixed batch, the trainer made
 * at lr and the step taken at lr_step (a schedule's rg_trainer_set_lr). */
static rg_model *stepped_at(double decay, double lr, double lr_step)
{
    rg_model *m = tiny();
    if (!m)
        return NULL;
    const int D = m->lay.d.D;
    static rg_real xa[NB * NT * 64], xb[NB * NT * 64], x0[NB * 64];
    static int y[NB] = {0, 2, 3};
    CHECK(D <= 64, "D %d", D);
    for (unsigned i = 0; i < (unsigned)(NB * NT * D); i++)
        xa[i] = wave(i), xb[i] = wave(3 * i + 1);
    for (unsigned i = 0; i < (unsigned)(NB * D); i++)
        x0[i] = wave(7 * i + 2);
    rg_train_opts o;
    rg_train_opts_default(&o);
    o.lr = lr;
    o.out_decay = decay;
    char err[256];
    rg_trainer *tr = rg_trainer_new(m, NB, NT, &o, err, sizeof err);
    CHECK(tr, "rg_trainer_new: %s", err);
    if (tr && lr_step != lr)
        rg_trainer_set_lr(tr, lr_step, 0);
    rg_batch b = {.B = NB, .T = NT, .xa = xa, .xb = xb, .x0 = x0, .y = y};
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

int main(void)
{
    RUN(test_out_decay_shrinks_the_output_layer_only);
    RUN(test_out_decay_refuses_bad_values);
    RUN(test_out_decay_clamps_a_raised_rate);
    TEST_END();
}
