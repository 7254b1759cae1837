/* losses.c -- loss terms of docs/model.md §5 with their gradients. */
#include "losses.h"
#include "mathx.h"

#include <math.h>

static rg_real sgn(double v) { return (rg_real)(v > 0 ? 1 : v < 0 ? -1 : 0); }

double loss_bce_logits(rg_real z, rg_real y, rg_real *dz)
{
    /* max(z, 0) − z y + log(1 + e^−|z|): exact for any z, no overflow. */
    double zz = z;
    if (dz)
        *dz = rg_sigmoid(z) - y;
    return fmax(zz, 0) - zz * y + log1p(exp(-fabs(zz)));
}

double loss_ce(const rg_real *logits, int n, int y, rg_real *dlogits)
{
    double mx = logits[0], sum = 0;
    for (int i = 1; i < n; i++)
        mx = fmax(mx, logits[i]);
    for (int i = 0; i < n; i++)
        sum += exp(logits[i] - mx);
    if (dlogits)
        for (int i = 0; i < n; i++)
            dlogits[i] = (rg_real)(exp(logits[i] - mx) / sum) - (i == y);
    return log(sum) + mx - logits[y];
}

double loss_bone(const rg_dims *d, const rg_weights *w, int B, int T, const rg_real *x,
                 rg_real scale, rg_real *dx)
{
    double total = 0;
    size_t rows = (size_t)T * B;
    for (size_t r = 0; r < rows; r++) {
        const rg_real *xr = x + r * d->D;
        for (int k = 0; k < d->n_bones; k++) {
            int p = d->bones[k][0], c = d->bones[k][1];
            double v[3], len = 0;
            for (int a = 0; a < 3; a++) {
                int ic = 3 * c + a, ip = 3 * p + a;
                v[a] = ((double)xr[ic] * w->b_std[ic] + w->b_mean[ic]) -
                       ((double)xr[ip] * w->b_std[ip] + w->b_mean[ip]);
                len += v[a] * v[a];
            }
            len = sqrt(len);
            double diff = len - w->bone_ref[k];
            total += fabs(diff);
            if (!dx || len < 1e-12)
                continue;
            for (int a = 0; a < 3; a++) {
                int ic = 3 * c + a, ip = 3 * p + a;
                double g = scale * sgn(diff) * v[a] / len;
                dx[r * d->D + ic] += (rg_real)(g * w->b_std[ic]);
                dx[r * d->D + ip] -= (rg_real)(g * w->b_std[ip]);
            }
        }
    }
    return total;
}

/* ‖x_s − x_t‖² of window b. */
static double dist2(const rg_real *x, int B, int D, int b, int s, int t)
{
    const rg_real *xs = x + ((size_t)s * B + b) * D, *xt = x + ((size_t)t * B + b) * D;
    double n = 0;
    for (int i = 0; i < D; i++)
        n += ((double)xs[i] - xt[i]) * ((double)xs[i] - xt[i]);
    return n;
}

double loss_continuity(const rg_dims *d, const loss_con_cfg *c, int B, int T, const rg_real *x,
                       rg_real scale, rg_real *dx)
{
    const int D = d->D, s1 = c->delta, sk = c->k * c->delta;
    double total = 0;
    for (int b = 0; b < B; b++)
        for (int t = 0; t + sk < T; t++) {
            double inner = dist2(x, B, D, b, t + s1, t) - dist2(x, B, D, b, t + sk, t) + c->lambda;
            total += fabs(inner);
            if (!dx)
                continue;
            double g = scale * sgn(inner);
            const rg_real *x0 = x + ((size_t)t * B + b) * D, *x1 = x + ((size_t)(t + s1) * B + b) * D,
                          *xk = x + ((size_t)(t + sk) * B + b) * D;
            rg_real *d0 = dx + ((size_t)t * B + b) * D, *d1 = dx + ((size_t)(t + s1) * B + b) * D,
                    *dk = dx + ((size_t)(t + sk) * B + b) * D;
            for (int i = 0; i < D; i++) {
                double a1 = 2.0 * ((double)x1[i] - x0[i]), ak = 2.0 * ((double)xk[i] - x0[i]);
                d1[i] += (rg_real)(g * a1);
                dk[i] -= (rg_real)(g * ak);
                d0[i] += (rg_real)(g * (ak - a1));
            }
        }
    return total;
}

double loss_l1(const rg_dims *d, int B, int T, const rg_real *x, const rg_real *target,
               rg_real scale, rg_real *dx)
{
    size_t n = (size_t)T * B * d->D;
    double total = 0;
    for (size_t i = 0; i < n; i++) {
        double e = (double)x[i] - target[i];
        total += fabs(e);
        if (dx)
            dx[i] += scale * sgn(e);
    }
    return total;
}

double loss_velocity(const rg_dims *d, int B, int T, const rg_real *x, const rg_real *target,
                     rg_real scale, rg_real *dx)
{
    const size_t row = (size_t)B * d->D; /* one frame of every window */
    double total = 0;
    for (int t = 1; t < T; t++)
        for (size_t i = 0; i < row; i++) {
            size_t k = (size_t)t * row + i;
            double e = ((double)x[k] - x[k - row]) - ((double)target[k] - target[k - row]);
            total += fabs(e);
            if (dx) {
                rg_real g = scale * sgn(e);
                dx[k] += g;
                dx[k - row] -= g;
            }
        }
    return total;
}

/* ‖p_t − p_{t−lag}‖ of one joint (3 values), the difference into v. */
static double joint_step(const rg_real *now, const rg_real *then, double v[3])
{
    double n = 0;
    for (int a = 0; a < 3; a++) {
        v[a] = (double)now[a] - then[a];
        n += v[a] * v[a];
    }
    return sqrt(n);
}

/* d‖v‖ = v / ‖v‖ onto the step's two ends, times g (the term's sign and
 * weight over ‖v‖: the caller's). */
static void step_backward(rg_real *now, rg_real *then, double g, const double v[3])
{
    for (int a = 0; a < 3; a++) {
        now[a] += (rg_real)(g * v[a]);
        then[a] -= (rg_real)(g * v[a]);
    }
}

double loss_speed(const rg_dims *d, int B, int T, int lag, const rg_real *x,
                  const rg_real *target, rg_real scale, rg_real *dx)
{
    const size_t row = (size_t)B * d->D; /* one frame of every window */
    const size_t back = (size_t)lag * row;
    double total = 0;
    for (int t = lag; t < T; t++)
        for (size_t i = 0; i + 3 <= row; i += 3) {
            size_t k = (size_t)t * row + i;
            double v[3], u[3];
            double s = joint_step(x + k, x + k - back, v);
            double e = s - joint_step(target + k, target + k - back, u);
            total += fabs(e);
            if (!dx || s < 1e-12) /* no direction to move a still joint along */
                continue;
            step_backward(dx + k, dx + k - back, scale * sgn(e) / s, v);
        }
    return total;
}

double loss_speed_window(const rg_dims *d, int B, int T, int lag, const rg_real *x,
                         const rg_real *target, rg_real scale, rg_real *dx)
{
    const size_t row = (size_t)B * d->D; /* one frame of every window */
    const size_t back = (size_t)lag * row;
    double total = 0;
    double v[3], u[3];
    for (size_t i = 0; i + 3 <= row; i += 3) { /* one joint of one window */
        double e = 0;
        for (int t = lag; t < T; t++) {
            size_t k = (size_t)t * row + i;
            e += joint_step(x + k, x + k - back, v) - joint_step(target + k, target + k - back, u);
        }
        total += fabs(e);
        if (!dx || e == 0)
            continue;
        for (int t = lag; t < T; t++) {
            size_t k = (size_t)t * row + i;
            double s = joint_step(x + k, x + k - back, v);
            if (s < 1e-12) /* no direction to move a still joint along */
                continue;
            step_backward(dx + k, dx + k - back, scale * sgn(e) / s, v);
        }
    }
    return total;
}
