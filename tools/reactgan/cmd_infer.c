/* cmd_infer.c -- reactgan infer: a POST /v1/react request in, its response out.
 * An input FILE.bvh (or --bvh) is an actor in BVH (model/data/bvh.h: mapped onto
 * the model's skeleton, resampled to its frame rate); an output FILE.bvh (or
 * --bvh) is the reaction as a BVH at the model's reference bone lengths. */
#include "bvh.h"
#include "model.h"
#include "opts.h"
#include "pose_json.h"
#include "tool.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int cmd_infer(int argc, char **argv)
{
    tool_opt o[] = {
        {"--model", "-m", "FILE", NULL, "the model (.safetensors)", NULL},
        {"--input", "-i", "FILE", "-", "the request JSON (docs/api.md POST /v1/react)", NULL},
        {"--output", "-o", "FILE", "-", "where the response JSON goes", NULL},
        {"--causal", NULL, NULL, NULL, "causal attention even if the model is offline", NULL},
        {"--max-frames", NULL, "N", "4096", "longest actor sequence accepted", NULL},
        {"--samples", NULL, "N", NULL, "N reactions drawn with seeds S, S+1, ... (noise models; "
         "default: the request's \"samples\", else one in the single-reaction shape)", NULL},
        {"--seed", NULL, "S", NULL, "the noise draw, 0 = the mean reaction (default: the "
         "request's \"seed\", else 0)", NULL},
        {"--bvh", NULL, NULL, NULL, "the input is an actor in BVH and the output the reaction in "
         "BVH (also chosen by a name ending in .bvh)", NULL},
        {"--units", NULL, "U", "auto", "a BVH input's units: auto, m, cm, mm, in or cmu", NULL},
        {"--reactor-start", NULL, "FILE.bvh", NULL, "a BVH input's reactor start for seeded "
         "models: the first frame of this BVH", NULL},
        {"--stretch", NULL, NULL, NULL, "a BVH output keeps the reaction's bone lengths exactly "
         "(position channels on every joint)", NULL},
        {"--precision", NULL, "f32|bf16|int8", "f32", "weights of the step products: bf16 or "
         "int8 (per-row scales) copies of the decoder's W_hh and W_d (docs/performance.md)", NULL},
        {"--intra-threads", NULL, "1|2", "1", "threads for the sequence: 2 splits its steps "
         "over a helper thread (the same answer; docs/performance.md, step 4)", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan infer -m MODEL -i request.json|actor.bvh "
                        "[-o response.json|reaction.bvh]",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    const char *mpath = opts_get(o, "--model"), *in = opts_get(o, "--input");
    int max_frames;
    if (!mpath) {
        fprintf(stderr, "reactgan: -m MODEL is required\n");
        return 2;
    }
    int intra;
    if (opts_int(o, "--max-frames", 1, 1 << 16, &max_frames) ||
        opts_int(o, "--intra-threads", 1, 2, &intra))
        return 2;
    char err[512], name[256];
    size_t len = 0;
    rg_model *m = NULL;
    rg_workspace *ws = NULL;
    char *body = NULL, *resp = NULL;
    pj_request rq = {0};
    pj_error e;
    rg_reaction r[PJ_MAX_SAMPLES];
    unsigned long long seeds[PJ_MAX_SAMPLES];
    int status = 1, samples = 0;
    rg_status st = RG_EINVAL; /* the kind of a failure below, for the exit status */
    unsigned long long seed = 0;
    double bvh_err = 0; /* the BVH output's largest position difference (m) */
    int seed_given = opts_get(o, "--seed") != NULL;
    memset(r, 0, sizeof r);
    if (opts_get(o, "--samples") && opts_int(o, "--samples", 1, PJ_MAX_SAMPLES, &samples))
        return 2;
    if (seed_given && (opts_u64(o, "--seed", &seed) || seed > PJ_MAX_SEED)) {
        fprintf(stderr, "reactgan: --seed: expected an integer from 0 to %llu\n", PJ_MAX_SEED);
        return 2;
    }
    const char *out = opts_get(o, "--output");
    int bvh = opts_get(o, "--bvh") != NULL, bvh_in = bvh || tool_is_bvh(in),
        bvh_out = bvh || tool_is_bvh(out);
    double units = rg_bvh_units_parse(opts_get(o, "--units"));
    if (units < 0) {
        fprintf(stderr, "reactgan: --units %s: expected auto, m, cm, mm, in or cmu\n",
                opts_get(o, "--units"));
        return 2;
    }
    rg_precision prec;
    if (rg_precision_parse(opts_get(o, "--precision"), &prec, err, sizeof err) < 0) {
        fprintf(stderr, "reactgan: --precision: %s\n", err);
        return 2;
    }
    if (!(m = rg_model_load_ex(mpath, &st, err, sizeof err)) ||
        (st = rg_model_set_precision(m, prec, err, sizeof err)) < 0)
        goto fail;
    st = RG_EINVAL;
    pj_limits lim = {.max_frames = max_frames};
    const rg_config *c = rg_model_config(m);
    const rg_skeleton *sk = rg_model_skeleton(m);
    if (bvh_in) { /* the actor from a BVH; a reactor start from another */
        const char *rs = opts_get(o, "--reactor-start");
        int T2;
        if (strcmp(in, "-") == 0) {
            snprintf(err, sizeof err, "a BVH input is read from a file, not stdin");
            goto fail;
        }
        if (tool_bvh_read(in, sk, units, c->fps, max_frames, &rq.actor, &rq.frames, NULL, NULL,
                          err, sizeof err) < 0)
            goto fail;
        rq.joints = sk->n_joints;
        if (c->start == RG_START_SEEDED && !rs) {
            snprintf(err, sizeof err, "%s is a seeded model: give --reactor-start B.bvh", mpath);
            goto fail;
        }
        if (c->start != RG_START_SEEDED && rs) {
            snprintf(err, sizeof err, "--reactor-start: %s is not a seeded model", mpath);
            goto fail;
        }
        if (rs && tool_bvh_read(rs, sk, units, c->fps, max_frames, &rq.reactor_start, &T2, NULL,
                                NULL, err, sizeof err) < 0)
            goto fail;
        rq.want = bvh_out ? 0 : RG_WANT_CLASSES;
    } else {
        body = tool_read_file_ex(strcmp(in, "-") == 0 ? "/dev/stdin" : in, 256u << 20, &len, &st,
                                 err, sizeof err);
        if (!body)
            goto fail;
        if (pj_parse_react_request(body, len, &lim, &rq, &e) < 0 ||
            pj_request_decode(&rq, sk->n_joints, c->start == RG_START_SEEDED, &lim, &e) < 0 ||
            pj_check_scale(rq.actor, sk, "actor", 1, &e) < 0 ||
            pj_check_scale(rq.reactor_start, sk, "reactor_start", 1, &e) < 0) {
            st = e.code < 0 ? (rg_status)e.code : RG_EINVAL;
            snprintf(err, sizeof err, "%s: %s", in, e.message);
            goto fail;
        }
    }
    st = RG_EINVAL; /* what the refusals below are (the file reads left RG_OK) */
    /* the flags win over the request's own "samples" and "seed" */
    const char *samples_from = "--samples";
    if (!samples) {
        samples = rq.samples;
        samples_from = "the request's \"samples\"";
    }
    if (!seed_given)
        seed = rq.seed;
    if (samples > 1 && c->noise == 0) {
        snprintf(err, sizeof err, "%s %d: %s has no noise input, so it has one reaction "
                 "per actor", samples_from, samples, mpath);
        goto fail;
    }
    if (samples > 1 && bvh_out) {
        snprintf(err, sizeof err, "%s %d: a BVH output holds one reaction", samples_from, samples);
        goto fail;
    }
    if (!(ws = rg_workspace_new_ex(m, 1, rq.frames, &st, err, sizeof err)) ||
        (st = rg_workspace_set_intra_threads(ws, intra, err, sizeof err)) < 0)
        goto fail;
    /* sample i is drawn with seed + i, as the daemon draws it */
    for (int i = 0; i < (samples ? samples : 1); i++) {
        seeds[i] = seed + (unsigned long long)i;
        if ((st = rg_react_sampled(m, ws, rq.frames, rq.actor, rq.reactor_start,
                                   opts_get(o, "--causal") ? 1 : -1, rq.want, seeds[i], &r[i],
                                   err, sizeof err)) < 0)
            goto fail;
        /* a JSON answer in the request's units, as the daemon's */
        if (!bvh_out)
            pj_unscale_reaction(&r[i], rq.scale);
    }
    const char *labels[RG_MAX_CLASSES + 1];
    for (int k = 0; k <= c->n_classes; k++)
        labels[k] = rg_model_class(m, k);
    tool_model_name(mpath, name, sizeof name);
    if (bvh_out) {
        double bl[RG_MAX_BONES];
        tool_model_bone_lengths(m, bl);
        resp = tool_bvh_text(sk, bl, r[0].frames, r[0].reaction, c->fps, RG_BVH_CENTIMETRES,
                             opts_get(o, "--stretch") != NULL, &len, &bvh_err, err, sizeof err);
        if (!resp)
            goto fail;
    } else if (!(resp = samples ? pj_encode_react_samples(rq.model ? rq.model : name, r, samples,
                                                          seeds, labels, rq.want, &len)
                                : pj_encode_react_response(rq.model ? rq.model : name, &r[0],
                                                           labels, rq.want, &len))) {
        st = RG_ENOMEM;
        snprintf(err, sizeof err, "out of memory encoding the response");
        goto fail;
    }
    if ((st = tool_write_file(out, resp, len, err, sizeof err)) < 0)
        goto fail;
    if (bvh_out) /* as bvh export says it: how far the fixed bones put the joints */
        fprintf(stderr, "reactgan: %s: %d frames of %s at %.4g fps; positions back from it within "
                "%.3g m%s\n", strcmp(out, "-") == 0 ? "stdout" : out, r[0].frames, sk->name,
                (double)c->fps, bvh_err, opts_get(o, "--stretch") ? " (--stretch)" : "");
    status = 0;
fail:
    if (status) {
        fprintf(stderr, "reactgan: %s\n", err);
        status = tool_exit(st);
    }
    free(resp);
    for (int i = 0; i < PJ_MAX_SAMPLES; i++)
        rg_reaction_free(&r[i]);
    rg_workspace_free(ws);
    pj_request_free(&rq);
    free(body);
    rg_model_free(m);
    return status;
}
