/* cmd_attention.c -- reactgan attention: an attention map (paper Fig. 8) as a
 * PNG.  Row t is reaction frame t, column s actor frame s; the colour is
 * alpha(s, t) on a perceptual scale, each row scaled to its own maximum (a
 * causal row t spreads over t + 1 frames, so one scale for the whole map
 * would leave all but the first rows dark). */
#include "data.h"
#include "model.h"
#include "opts.h"
#include "pose_json.h"
#include "tool.h"

#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A few stops of matplotlib's viridis, interpolated. */
static void colour(double v, unsigned char *rgb)
{
    static const double stops[6][3] = {{68, 1, 84},    {65, 68, 135},  {42, 120, 142},
                                       {34, 168, 132}, {122, 209, 81}, {253, 231, 37}};
    v = v < 0 ? 0 : v > 1 ? 1 : v;
    double x = v * 5;
    int i = (int)x;
    if (i > 4)
        i = 4;
    double f = x - i;
    for (int c = 0; c < 3; c++)
        rgb[c] = (unsigned char)(stops[i][c] + f * (stops[i + 1][c] - stops[i][c]) + 0.5);
}

static int write_png(const char *path, int T, const rg_real *att, int scale, char *err,
                     size_t errlen)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return rg_fail(err, errlen, "%s: cannot write", path);
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    int W = T * scale;
    unsigned char *row = malloc((size_t)W * 3);
    int rc = -1;
    if (!png || !info || !row) {
        rg_fail(err, errlen, "out of memory for the image");
        goto done;
    }
    if (setjmp(png_jmpbuf(png))) {
        rg_fail(err, errlen, "%s: libpng failed to write", path);
        goto done;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, W, W, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < W; y++) {
        const rg_real *a = att + (size_t)(y / scale) * T;
        double mx = 0;
        for (int s = 0; s < T; s++)
            mx = a[s] > mx ? a[s] : mx;
        for (int x = 0; x < W; x++)
            colour(mx > 0 ? a[x / scale] / mx : 0, row + 3 * x);
        png_write_row(png, row);
    }
    png_write_end(png, NULL);
    rc = 0;
done:
    png_destroy_write_struct(&png, &info);
    free(row);
    if (fclose(f) != 0 && rc == 0)
        rc = rg_fail(err, errlen, "%s: write failed", path);
    return rc;
}

/* The actor (and seed) of sequence `index` of a dataset, from frame `first`. */
static int from_dataset(const tool_opt *o, const rg_model *m, rg_real **actor, rg_real **seed,
                        int *T, char *err, size_t errlen)
{
    rg_dataset ds;
    int index, first, frames;
    if (opts_int(o, "--sequence", 0, 1 << 20, &index) || opts_int(o, "--first", 0, 1 << 20, &first) ||
        opts_int(o, "--frames", 2, 4096, &frames))
        return rg_fail(err, errlen, "bad option");
    if (rg_data_load(opts_get(o, "--data"), opts_get(o, "--format"), NULL, &ds, err, errlen) < 0)
        return -1;
    int rc = -1;
    if (index >= ds.n) {
        rg_fail(err, errlen, "--sequence %d: the dataset has %d", index, ds.n);
        goto done;
    }
    const rg_sequence *s = &ds.seq[index];
    if (first + frames > s->frames) {
        rg_fail(err, errlen, "%s: %d frames, fewer than --first %d + --frames %d", s->source,
                s->frames, first, frames);
        goto done;
    }
    size_t D = (size_t)3 * s->joints;
    *actor = malloc((size_t)frames * D * sizeof **actor);
    *seed = malloc(D * sizeof **seed);
    if (!*actor || !*seed) {
        rg_fail(err, errlen, "out of memory");
        goto done;
    }
    memcpy(*actor, s->a + first * D, (size_t)frames * D * sizeof **actor);
    memcpy(*seed, s->b + first * D, D * sizeof **seed);
    if (rg_model_config(m)->start != RG_START_SEEDED) {
        free(*seed);
        *seed = NULL;
    }
    *T = frames;
    fprintf(stderr, "reactgan: %s (%s), frames %d..%d\n", s->source, ds.classes[s->label], first,
            first + frames - 1);
    rc = 0;
done:
    rg_dataset_free(&ds);
    return rc;
}

static int from_request(const char *path, const rg_model *m, rg_real **actor, rg_real **seed,
                        int *T, char *err, size_t errlen)
{
    size_t len;
    char *body = tool_read_file(path, 256u << 20, &len, err, errlen);
    if (!body)
        return -1;
    pj_request rq = {0};
    pj_error e;
    pj_limits lim = {.max_frames = 4096};
    int rc = -1;
    if (pj_parse_react_request(body, len, &lim, &rq, &e) < 0 ||
        pj_request_decode(&rq, rg_model_skeleton(m)->n_joints,
                          rg_model_config(m)->start == RG_START_SEEDED, &lim, &e) < 0) {
        rg_fail(err, errlen, "%s: %s", path, e.message);
    } else {
        *actor = rq.actor;
        *seed = rq.reactor_start;
        *T = rq.frames;
        rq.actor = rq.reactor_start = NULL;
        rc = 0;
    }
    pj_request_free(&rq);
    free(body);
    return rc;
}

int cmd_attention(int argc, char **argv)
{
    tool_opt o[] = {
        {"--model", "-m", "FILE", NULL, "the model", NULL},
        {"--input", "-i", "FILE", NULL, "a POST /v1/react request to take the actor from", NULL},
        {"--data", NULL, "DIR", NULL, "or: a dataset to take an interaction from", NULL},
        {"--format", NULL, "hh|sbu", "hh", "dataset layout", NULL},
        {"--sequence", NULL, "N", "0", "which interaction of the dataset", NULL},
        {"--first", NULL, "F", "0", "its first frame", NULL},
        {"--frames", NULL, "T", "40", "how many frames", NULL},
        {"--causal", NULL, NULL, NULL, "causal attention", NULL},
        {"--scale", NULL, "PX", "8", "pixels per frame", NULL},
        {"--out", "-o", "FILE", NULL, "the PNG to write", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan attention -m MODEL (-i request.json | --data DIR "
                        "[--sequence N]) -o map.png",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    const char *mp = opts_get(o, "--model"), *out = opts_get(o, "--out");
    int scale;
    if (!mp || !out || (!opts_get(o, "--input") == !opts_get(o, "--data"))) {
        fprintf(stderr, "reactgan: -m MODEL, -o FILE and one of -i or --data are required\n");
        return 2;
    }
    if (opts_int(o, "--scale", 1, 64, &scale))
        return 2;
    char err[512];
    rg_real *actor = NULL, *seed = NULL;
    rg_reaction r = {0};
    rg_workspace *ws = NULL;
    int T = 0, status = 1;
    rg_model *m = rg_model_load(mp, err, sizeof err);
    if (!m)
        goto done;
    if ((opts_get(o, "--input") ? from_request(opts_get(o, "--input"), m, &actor, &seed, &T, err,
                                               sizeof err)
                                : from_dataset(o, m, &actor, &seed, &T, err, sizeof err)) < 0)
        goto done;
    if (!(ws = rg_workspace_new(m, 1, T))) {
        snprintf(err, sizeof err, "out of memory");
        goto done;
    }
    if (rg_react(m, ws, T, actor, seed, opts_get(o, "--causal") ? 1 : -1, RG_WANT_ATTENTION, &r,
                 err, sizeof err) < 0 ||
        write_png(out, T, r.attention, scale, err, sizeof err) < 0)
        goto done;
    fprintf(stderr, "reactgan: wrote %s (%d x %d frames)\n", out, T, T);
    status = 0;
done:
    if (status)
        fprintf(stderr, "reactgan: %s\n", err);
    rg_reaction_free(&r);
    rg_workspace_free(ws);
    free(actor);
    free(seed);
    rg_model_free(m);
    return status;
}
