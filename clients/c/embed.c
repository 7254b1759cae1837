/* embed.c -- libreact embedded in a program, the way a game would use it:
 * load a model, make an actor sequence (here a synthetic one from
 * rg_synth_sequence), generate the reaction to the whole sequence with
 * rg_react, then drive a streaming session frame by frame with
 * rg_stream_step, and free everything.
 *
 *     build/examples/embed MODEL.safetensors [CLASS [SEED]]
 *
 * It includes only the public header, so it builds in the tree (`make
 * examples`) and against an installed libreact alike:
 *
 *     cc embed.c $(pkg-config --cflags --libs libreact)
 *
 * See clients/c/README.md. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "react.h" /* the public API, rg_synth_sequence included */

static int fail(const char *what, const char *err)
{
    fprintf(stderr, "embed: %s: %s\n", what, err);
    return 1;
}

int main(int argc, char **argv)
{
    char err[256];
    if (argc < 2 || argc > 4) {
        fprintf(stderr, "usage: %s MODEL.safetensors [CLASS [SEED]]\n", argv[0]);
        return 2;
    }
    /* The library this program loaded must use its rg_real: react.h makes
     * a mismatch fail to link, and this says so at run time too. */
    if (rg_real_size() != sizeof(rg_real)) {
        fprintf(stderr, "embed: libreact %s uses %zu-byte reals, this program %zu-byte ones\n",
                rg_version(), rg_real_size(), sizeof(rg_real));
        return 1;
    }
    int cls = argc > 2 ? atoi(argv[2]) : 0;
    unsigned long long seed = argc > 3 ? strtoull(argv[3], NULL, 10) : 7;

    /* 1. Load the model: immutable, shareable between threads. */
    rg_model *m = rg_model_load(argv[1], err, sizeof err);
    if (!m)
        return fail(argv[1], err);
    const rg_skeleton *sk = rg_model_skeleton(m);
    const rg_config *cfg = rg_model_config(m);
    int J = sk->n_joints, N = cfg->n_classes;
    printf("libreact %s\n", rg_version());
    printf("model %s: skeleton %s, %d joints, %d classes, %s attention, %s start, %.0f fps, "
           "%zu parameters\n",
           argv[1], sk->name, J, N, cfg->attention == RG_ATT_CAUSAL ? "causal" : "offline",
           cfg->start == RG_START_SEEDED ? "seeded" : "zero", cfg->fps,
           rg_model_param_count(m));

    /* 2. An actor sequence [T][J][3], metres, y up, in any world frame. */
    rg_sequence seq;
    if (rg_synth_sequence(sk->name, cls, seed, &seq, err, sizeof err) < 0) {
        rg_model_free(m);
        return fail("rg_synth_sequence", err);
    }
    int T = seq.frames;
    /* Seeded models start from B's pose at the first frame; others take NULL. */
    const rg_real *start = cfg->start == RG_START_SEEDED ? seq.b : NULL;
    printf("actor: synthetic %s \"%s\", seed %llu, %d frames\n", sk->name,
           rg_synth_class(sk->name, cls), seed, T);

    /* 3. The whole sequence at once: a workspace (one per thread), rg_react. */
    rg_workspace *ws = rg_workspace_new(m, 1, T);
    rg_reaction r = {0};
    if (!ws || rg_react(m, ws, T, seq.a, start, -1, RG_WANT_CLASSES | RG_WANT_ATTENTION, &r, err,
                        sizeof err) < 0) {
        rg_workspace_free(ws);
        rg_sequence_free(&seq);
        rg_model_free(m);
        return fail("rg_react", ws ? err : "out of memory");
    }
    int best = 0;
    for (int k = 1; k < N; k++)
        if (r.probabilities[k] > r.probabilities[best])
            best = k;
    /* attention row T-1: which actor frame the last reactor frame looked at */
    int peak = 0;
    for (int s = 1; s < T; s++)
        if (r.attention[(size_t)(T - 1) * T + s] > r.attention[(size_t)(T - 1) * T + peak])
            peak = s;
    printf("rg_react: %d frames, reactor root at t=0 (%.3f, %.3f, %.3f), predicted %s "
           "(p=%.3f), realism %.3f, last frame attends most to actor frame %d\n",
           r.frames, r.reaction[0], r.reaction[1], r.reaction[2], N ? rg_model_class(m, best) : "-",
           N ? r.probabilities[best] : 0.0, r.realism, peak);

    /* 4. Streaming: one actor pose in, one reactor pose out, as a game loop
     *    would call it every tick.  Causal attention; with a causal model
     *    the poses equal rg_react's, within rounding. */
    rg_reaction rc = {0};
    int causal_ok = rg_react(m, ws, T, seq.a, start, 1, 0, &rc, err, sizeof err) == 0;
    rg_stream *st = rg_stream_new(m, T, start, err, sizeof err);
    if (!st) {
        rg_reaction_free(&r);
        rg_reaction_free(&rc);
        rg_workspace_free(ws);
        rg_sequence_free(&seq);
        rg_model_free(m);
        return fail("rg_stream_new", err);
    }
    rg_real pose[RG_MAX_JOINTS * 3], attn[1024];
    double maxdiff = 0;
    for (int t = 0; t < T; t++) {
        if (rg_stream_step(st, seq.a + (size_t)t * J * 3, pose, t < 1024 ? attn : NULL, err,
                           sizeof err) < 0) {
            fprintf(stderr, "embed: rg_stream_step at t=%d: %s\n", t, err);
            break;
        }
        for (int i = 0; causal_ok && i < J * 3; i++) {
            double d = fabs((double)pose[i] - (double)rc.reaction[(size_t)t * J * 3 + i]);
            if (d > maxdiff)
                maxdiff = d;
        }
    }
    rg_real probs[RG_MAX_CLASSES + 1], realism = 0;
    int ok = rg_stream_frames(st) == T &&
             rg_stream_summary(st, probs, &realism, err, sizeof err) == 0;
    printf("rg_stream: %d frames stepped, realism %.3f, max |stream - rg_react(causal)| = %.3g\n",
           rg_stream_frames(st), ok ? realism : 0.0, maxdiff);

    /* 5. Free: the session, results, the workspace, the sequence, the model. */
    rg_stream_free(st);
    rg_reaction_free(&rc);
    rg_reaction_free(&r);
    rg_workspace_free(ws);
    rg_sequence_free(&seq);
    rg_model_free(m);
    if (!ok)
        return fail("rg_stream_summary", err);
    printf("ok\n");
    return 0;
}
