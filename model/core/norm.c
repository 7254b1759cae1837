/* norm.c -- the canonical frame and standardization of docs/model.md §2. */
#include "norm.h"
#include "base.h"

#include <math.h>

rg_status rg_frame_from_pose(const rg_skeleton *s, const rg_real *pose, rg_frame *f, char *err,
                             size_t errlen)
{
    const rg_real *l = pose + 3 * s->facing[0], *r = pose + 3 * s->facing[1];
    double ax = (double)l[0] - r[0], az = (double)l[2] - r[2];
    double len = sqrt(ax * ax + az * az);
    if (!(len >= 1e-6))
        return rg_fail(err, errlen,
                       "degenerate pose: joints %s and %s coincide seen from above (%.3g m apart)",
                       s->joints[s->facing[0]], s->joints[s->facing[1]], len);
    /* forward = normalize(cross(across, up)) with up = +y: (-az, 0, ax) / len */
    double fx = -az / len, fz = ax / len;
    /* The rotation about y that takes (fx, 0, fz) to +z. */
    const double R[9] = {fz, 0, -fx, 0, 1, 0, fx, 0, fz};
    for (int i = 0; i < 9; i++)
        f->rot[i] = (rg_real)R[i];
    for (int i = 0; i < 3; i++)
        f->origin[i] = pose[3 * s->root + i];
    return 0;
}

void rg_frame_apply(const rg_frame *f, int n_points, const rg_real *in, rg_real *out)
{
    const rg_real *R = f->rot;
    for (int p = 0; p < n_points; p++) {
        rg_real x = in[3 * p] - f->origin[0], y = in[3 * p + 1] - f->origin[1],
                z = in[3 * p + 2] - f->origin[2];
        out[3 * p] = R[0] * x + R[1] * y + R[2] * z;
        out[3 * p + 1] = R[3] * x + R[4] * y + R[5] * z;
        out[3 * p + 2] = R[6] * x + R[7] * y + R[8] * z;
    }
}

void rg_frame_invert(const rg_frame *f, int n_points, const rg_real *in, rg_real *out)
{
    const rg_real *R = f->rot;
    for (int p = 0; p < n_points; p++) {
        rg_real x = in[3 * p], y = in[3 * p + 1], z = in[3 * p + 2];
        out[3 * p] = R[0] * x + R[3] * y + R[6] * z + f->origin[0];
        out[3 * p + 1] = R[1] * x + R[4] * y + R[7] * z + f->origin[1];
        out[3 * p + 2] = R[2] * x + R[5] * y + R[8] * z + f->origin[2];
    }
}

void rg_standardize(int n, int D, const rg_real *mean, const rg_real *std, const rg_real *in,
                    rg_real *out)
{
    for (int r = 0; r < n; r++)
        for (int i = 0; i < D; i++)
            out[(size_t)r * D + i] = (in[(size_t)r * D + i] - mean[i]) / std[i];
}

void rg_destandardize(int n, int D, const rg_real *mean, const rg_real *std, const rg_real *in,
                      rg_real *out)
{
    for (int r = 0; r < n; r++)
        for (int i = 0; i < D; i++)
            out[(size_t)r * D + i] = in[(size_t)r * D + i] * std[i] + mean[i];
}

int rg_check_finite(const rg_real *x, size_t n, const char *what, int J, char *err, size_t errlen)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i])) {
            size_t t = i / (3 * (size_t)J), j = i / 3 % (size_t)J, c = i % 3;
            return rg_fail(err, errlen, "%s[%zu][%zu][%zu]: not a finite number", what, t, j, c);
        }
    return 0;
}

void rg_moments(const rg_real *x, size_t rows, int D, rg_real *mean, rg_real *std)
{
    for (int i = 0; i < D; i++) {
        double s = 0, s2 = 0;
        for (size_t r = 0; r < rows; r++)
            s += x[r * D + i];
        double mu = s / rows;
        for (size_t r = 0; r < rows; r++)
            s2 += (x[r * D + i] - mu) * (x[r * D + i] - mu);
        mean[i] = (rg_real)mu;
        std[i] = (rg_real)fmax(sqrt(s2 / rows), 1e-3);
    }
}
