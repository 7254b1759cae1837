/* test_losses.c -- the loss terms of docs/model.md §5 against values
 * worked out by hand here. */
#include "losses.h"
#include "model.h"
#include "test.h"

static void test_bce(void)
{
    rg_real dz;
    /* z = 0: sigmoid 1/2; loss = -(y log .5 + (1-y) log .5) = log 2 */
    CHECK_NEAR(loss_bce_logits(0, (rg_real)0.9, &dz), log(2.0), 1e-6);
    CHECK_NEAR(dz, 0.5 - 0.9, 1e-6);
    /* z = 2, y = 1: -log sigmoid(2) = log(1 + e^-2) */
    CHECK_NEAR(loss_bce_logits(2, 1, &dz), log1p(exp(-2.0)), 1e-6);
    /* large |z| does not overflow: z = -100, y = 1 -> 100 */
    CHECK_NEAR(loss_bce_logits(-100, 1, &dz), 100.0, 1e-5);
    CHECK_NEAR(dz, -1.0, 1e-6);
}

static void test_ce(void)
{
    rg_real logits[5] = {1, 1, 1, 1, 1}, d[5];
    CHECK_NEAR(loss_ce(logits, 5, 2, d), log(5.0), 1e-6);
    CHECK_NEAR(d[2], 0.2 - 1, 1e-6);
    CHECK_NEAR(d[0], 0.2, 1e-6);
    rg_real l2[3] = {0, (rg_real)log(3.0), 0};
    /* p = (1/5, 3/5, 1/5) */
    CHECK_NEAR(loss_ce(l2, 3, 1, NULL), -log(0.6), 1e-6);
}

static rg_dims hh_dims(void)
{
    rg_dims d;
    rg_config c = {.n_classes = 4, .he = 2, .ha = 2, .hd = 2, .hdisc = 2, .fps = 30};
    rg_dims_make(rg_skeleton_builtin("hh8"), &c, &d, NULL, 0);
    return d;
}

/* One window, T = 2 frames of an hh8 pose with known bone lengths. */
static void test_bone(void)
{
    rg_dims d = hh_dims();
    rg_real mean[24] = {0}, std[24], ref[7];
    for (int i = 0; i < 24; i++)
        std[i] = 2; /* features are half the metres */
    rg_weights w = {.b_mean = mean, .b_std = std, .bone_ref = ref};
    rg_real x[2 * 24] = {0};
    /* every joint at the origin except the head 0.5 m up (features 0.25) */
    x[3 * 1 + 1] = (rg_real)0.25;
    x[24 + 3 * 1 + 1] = (rg_real)0.25;
    for (int k = 0; k < 7; k++)
        ref[k] = (rg_real)0.1;
    /* torso-head: |0.5 - 0.1| = 0.4; six zero-length bones: 0.1 each; two frames */
    CHECK_NEAR(loss_bone(&d, &w, 1, 2, x, 0, NULL), 2 * (0.4 + 6 * 0.1), 1e-6);
    rg_real dx[48] = {0};
    loss_bone(&d, &w, 1, 2, x, 1, dx);
    /* d/d(head y feature) = sign(0.4) * 1 * std = 2 */
    CHECK_NEAR(dx[3 * 1 + 1], 2.0, 1e-6);
    CHECK_NEAR(dx[1], -2.0, 1e-6); /* the torso, the bone's parent */
}

/* A ramp x_t = t (every value): ‖x_{t+1} − x_t‖² = D, ‖x_{t+5} − x_t‖² = 25 D. */
static void test_continuity(void)
{
    rg_dims d = hh_dims();
    enum { T = 8 };
    rg_real x[T * 24];
    for (int t = 0; t < T; t++)
        for (int i = 0; i < 24; i++)
            x[t * 24 + i] = (rg_real)t;
    loss_con_cfg c = {1, 5, 0.1};
    /* t + 5 < 8: t = 0, 1, 2 -> 3 terms of |24 - 600 + 0.1| */
    CHECK_NEAR(loss_continuity(&d, &c, 1, T, x, 0, NULL), 3 * (600 - 24 - 0.1), 1e-4);
}

static void test_l1(void)
{
    rg_dims d = hh_dims();
    rg_real x[24], y[24], dx[24] = {0};
    for (int i = 0; i < 24; i++) {
        x[i] = (rg_real)i;
        y[i] = (rg_real)(i % 2 ? i + 1 : i - 0.5);
    }
    CHECK_NEAR(loss_l1(&d, 1, 1, x, y, (rg_real)0.5, dx), 12 * 1.0 + 12 * 0.5, 1e-6);
    CHECK_NEAR(dx[1], -0.5, 1e-6);
    CHECK_NEAR(dx[2], 0.5, 1e-6);
}

/* The speed term sees only how fast a joint moves: a reaction that moves
 * each joint by (3, 4, 0) per frame where the target moves it by (0, 0, 5)
 * -- the same speed, another direction -- costs nothing; a still one pays
 * the target's speed, 5 per joint and frame; over a lag of 2 frames the
 * speeds double.  The gradient of a joint that moves too fast points along
 * its motion. */
static void test_speed(void)
{
    rg_dims d = hh_dims();
    enum { T = 4, J = 8 };
    rg_real x[T * 24], y[T * 24], still[T * 24] = {0}, dx[T * 24] = {0};
    for (int t = 0; t < T; t++)
        for (int j = 0; j < J; j++) {
            rg_real *xt = x + t * 24 + 3 * j, *yt = y + t * 24 + 3 * j;
            xt[0] = (rg_real)(3 * t), xt[1] = (rg_real)(4 * t), xt[2] = 0;
            yt[0] = 0, yt[1] = 0, yt[2] = (rg_real)(5 * t);
        }
    CHECK_NEAR(loss_speed(&d, 1, T, 1, x, y, 1, NULL), 0, 1e-9);
    CHECK_NEAR(loss_speed(&d, 1, T, 1, still, y, 1, NULL), (T - 1) * J * 5.0, 1e-4);
    CHECK_NEAR(loss_speed(&d, 1, T, 2, still, y, 1, NULL), (T - 2) * J * 10.0, 1e-4);
    /* twice the target's speed: d/dx_t = +direction of motion (0.6, 0.8, 0) */
    for (int i = 0; i < T * 24; i++)
        x[i] *= 2;
    CHECK_NEAR(loss_speed(&d, 1, T, 1, x, y, 1, dx), (T - 1) * J * 5.0, 1e-4);
    CHECK_NEAR(dx[0], -0.6, 1e-6); /* frame 0 is only ever the earlier end */
    CHECK_NEAR(dx[24], 0, 1e-6);   /* frame 1: +0.6 from (1, 0), -0.6 from (2, 1) */
    CHECK_NEAR(dx[(T - 1) * 24 + 1], 0.8, 1e-6);
}

/* The speed term pooled over the window compares how far each joint went in
 * the window, not when: a joint that makes the target's two steps of 5 two
 * frames later costs nothing (frame by frame it costs all four steps); a
 * still one pays the target's whole path.  Windows are not pooled with each
 * other: one that moves 20 too far and one 20 too short both pay, and the
 * gradient of each points along its own motion, forward or back. */
static void test_speed_window(void)
{
    rg_dims d = hh_dims();
    enum { T = 5, J = 8, D = 24 };
    rg_real x[T * D], y[T * D], still[T * D] = {0};
    for (int t = 0; t < T; t++)
        for (int j = 0; j < J; j++) {
            rg_real *xt = x + t * D + 3 * j, *yt = y + t * D + 3 * j;
            xt[0] = xt[1] = yt[0] = yt[1] = 0;
            yt[2] = (rg_real)(5 * (t < 2 ? t : 2));     /* steps 1, 2 */
            xt[2] = (rg_real)(5 * (t > 2 ? t - 2 : 0)); /* steps 3, 4 */
        }
    CHECK_NEAR(loss_speed_window(&d, 1, T, 1, x, y, 1, NULL), 0, 1e-9);
    CHECK_NEAR(loss_speed(&d, 1, T, 1, x, y, 1, NULL), 4 * J * 5.0, 1e-4);
    CHECK_NEAR(loss_speed_window(&d, 1, T, 1, still, y, 1, NULL), J * 10.0, 1e-4);

    /* two windows, [T][B][D]: window 0 moves 10 a step where the target
     * moves 5, window 1 moves 5 where it moves 10 */
    rg_real x2[T * 2 * D], y2[T * 2 * D], dx[T * 2 * D] = {0};
    for (int t = 0; t < T; t++)
        for (int b = 0; b < 2; b++)
            for (int i = 0; i < D; i++) {
                size_t k = ((size_t)t * 2 + b) * D + i;
                int z = i % 3 == 2;
                x2[k] = (rg_real)(z * t * (b ? 5 : 10));
                y2[k] = (rg_real)(z * t * (b ? 10 : 5));
            }
    CHECK_NEAR(loss_speed_window(&d, 2, T, 1, x2, y2, 1, dx), 2 * J * 20.0, 1e-4);
    size_t last = (size_t)(T - 1) * 2 * D;
    CHECK_NEAR(dx[last + 2], 1, 1e-6);      /* window 0, last frame: go less far */
    CHECK_NEAR(dx[last + D + 2], -1, 1e-6); /* window 1: further */
    CHECK_NEAR(dx[2], -1, 1e-6);            /* window 0, frame 0 */
    CHECK_NEAR(dx[2 * D + 2], 0, 1e-6);     /* window 0, frame 1: +1 and -1 */
    CHECK_NEAR(dx[last], 0, 1e-6);          /* no motion along x */

    /* one step of 10 and then none, against 5 every step: too fast at that
     * frame but too short over the window, so the gradient asks that step
     * to grow (its later end -1, its earlier +1: descent moves them apart),
     * where the frame-by-frame sign would shrink it */
    rg_real x3[T * D] = {0}, dx3[T * D] = {0};
    for (int t = 1; t < T; t++)
        for (int j = 0; j < J; j++)
            x3[t * D + 3 * j + 2] = 10;
    for (int t = 0; t < T; t++)
        for (int j = 0; j < J; j++)
            y[t * D + 3 * j + 2] = (rg_real)(5 * t), y[t * D + 3 * j] = y[t * D + 3 * j + 1] = 0;
    CHECK_NEAR(loss_speed_window(&d, 1, T, 1, x3, y, 1, dx3), J * 10.0, 1e-4);
    CHECK_NEAR(dx3[2], 1, 1e-6);
    CHECK_NEAR(dx3[D + 2], -1, 1e-6);
    CHECK_NEAR(dx3[2 * D + 2], 0, 1e-6); /* frame 2 does not move: no direction */
}

int main(void)
{
    RUN(test_bce);
    RUN(test_ce);
    RUN(test_bone);
    RUN(test_continuity);
    RUN(test_l1);
    RUN(test_speed);
    RUN(test_speed_window);
    TEST_END();
}
