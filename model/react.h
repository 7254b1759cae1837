/* react.h -- public API of libreact, the reactive-motion model of docs/model.md.
 *
 * Character A (the actor) goes in, character B (the reactor) comes out.
 * A loaded rg_model is immutable: share it between threads freely.  Every
 * mutable buffer lives in an rg_workspace (whole sequences) or an rg_stream
 * (one streaming session) that its caller owns and uses from one thread.
 *
 * The library runs OpenBLAS on the calling thread (it sets OpenBLAS's
 * thread count to 1 when the first model is made): its matrices are too
 * small for BLAS threads to pay, and callers parallelize over requests or
 * batch slices instead.
 *
 * Poses handed to the rg_react / rg_stream functions are metres, y up, in the
 * caller's world frame, laid out [T][J][3].  Functions that can fail return 0
 * on success and -1 on failure with a one-line message in err (when err is
 * not NULL and errlen > 0). */
#ifndef REACT_H
#define REACT_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The math runs in rg_real: float, or double in the gradient-check build. */
#ifdef RG_DOUBLE
typedef double rg_real;
#else
typedef float rg_real;
#endif

#define RG_MAX_JOINTS 32
#define RG_MAX_BONES 64
#define RG_MAX_PARTS 8
#define RG_MAX_CLASSES 32
#define RG_NAME_LEN 48
#define RG_MAX_NOISE 256

/* ---- skeletons (model.md §1) ---------------------------------------- */

typedef struct rg_skeleton {
    char name[RG_NAME_LEN];
    int n_joints;
    char joints[RG_MAX_JOINTS][RG_NAME_LEN];
    int n_bones;
    int bones[RG_MAX_BONES][2]; /* parent, child */
    int n_parts;
    int part_len[RG_MAX_PARTS];
    int parts[RG_MAX_PARTS][RG_MAX_JOINTS];
    int root;
    int facing[2]; /* left, right */
} rg_skeleton;

/* Built-in skeletons: "hh8" and "sbu15".  NULL when the name is unknown. */
const rg_skeleton *rg_skeleton_builtin(const char *name);
/* Parse the skeleton JSON of a model file's metadata and validate it. */
int rg_skeleton_from_json(const char *json, rg_skeleton *out, char *err, size_t errlen);
/* The same JSON, malloc'd (caller frees); NULL on allocation failure. */
char *rg_skeleton_to_json(const rg_skeleton *s);

/* ---- canonical frame and standardization (model.md §2) --------------- */

typedef struct rg_frame {
    rg_real origin[3];
    rg_real rot[9]; /* row-major R: canonical = R (world - origin) */
} rg_frame;

/* The frame fixed by the actor's first pose [J][3]; -1 if degenerate. */
int rg_frame_from_pose(const rg_skeleton *s, const rg_real *pose, rg_frame *f, char *err,
                       size_t errlen);
/* n poses of J joints: world -> canonical, and back. In and out may alias. */
void rg_frame_apply(const rg_frame *f, int n_points, const rg_real *in, rg_real *out);
void rg_frame_invert(const rg_frame *f, int n_points, const rg_real *in, rg_real *out);

/* ---- model ------------------------------------------------------------ */

enum { RG_ATT_OFFLINE = 0, RG_ATT_CAUSAL = 1 };
enum { RG_START_ZERO = 0, RG_START_SEEDED = 1 };
/* Output layer (a project extension of model.md §3, metadata "output"):
 * absolute x̂_t = W_out ĥ_t + b_out (model.md, the default); residual
 * x̂_t = x̂_{t-1} + W_out ĥ_t + b_out, which starts from B's previous pose;
 * anchored x̂_t = x̂_0 + W_out ĥ_t + b_out, B's displacement from its
 * (seeded) first pose, which does not integrate its errors over time. */
enum { RG_OUTPUT_ABSOLUTE = 0, RG_OUTPUT_RESIDUAL = 1, RG_OUTPUT_ANCHORED = 2 };

typedef struct rg_config {
    int n_classes;    /* N */
    int he, ha, hd, hdisc;
    int attention;    /* RG_ATT_* */
    int start;        /* RG_START_* */
    int output;       /* RG_OUTPUT_* */
    int noise;        /* size Z of the noise input (extension, metadata "noise"); 0: none */
    double fps;
} rg_config;

typedef struct rg_model rg_model;

/* A fresh model with small random weights and identity normalization. */
rg_model *rg_model_init(const rg_skeleton *s, const char *const *classes, const rg_config *cfg,
                        unsigned long long seed, char *err, size_t errlen);
rg_model *rg_model_load(const char *path, char *err, size_t errlen);
/* Parse a model from memory (the loader's core; used by the fuzzer). */
rg_model *rg_model_from_memory(const unsigned char *buf, size_t len, char *err, size_t errlen);
int rg_model_save(const rg_model *m, const char *path, char *err, size_t errlen);
void rg_model_free(rg_model *m);

const rg_skeleton *rg_model_skeleton(const rg_model *m);
const rg_config *rg_model_config(const rg_model *m);
const char *rg_model_class(const rg_model *m, int k); /* k < N; k == N is "synthesized" */
size_t rg_model_param_count(const rg_model *m);     /* trainable parameters, G and D */
/* Training provenance (docs/extensions.md): "train.subjects" (JSON list of
 * the subjects trained on), "train.data", "train.recipe" (the training
 * command), "train.kept" (which epoch was kept and why).  NULL when the file
 * has none; set_info fails on another key or a value of 1024 bytes or more. */
const char *rg_model_info(const rg_model *m, const char *key);
int rg_model_set_info(rg_model *m, const char *key, const char *value, char *err, size_t errlen);

/* ---- whole-sequence inference ----------------------------------------- */

typedef struct rg_workspace rg_workspace;

/* A workspace for up to max_batch sequences of up to max_frames frames. */
rg_workspace *rg_workspace_new(const rg_model *m, int max_batch, int max_frames);
void rg_workspace_free(rg_workspace *ws);

enum { RG_WANT_CLASSES = 1, RG_WANT_ATTENTION = 2 };

typedef struct rg_reaction {
    int frames, joints, n_labels; /* n_labels = N + 1 */
    rg_real *reaction;      /* [T][J][3], world frame */
    rg_real *probabilities; /* [N+1] when RG_WANT_CLASSES, else NULL */
    rg_real realism;        /* sigmoid(Db) when RG_WANT_CLASSES */
    rg_real *attention;     /* [T][T], row t = alpha(., t), when RG_WANT_ATTENTION */
} rg_reaction;

/* Generate B for one actor sequence [T][J][3].  reactor_start [J][3] is
 * required by seeded models and must be NULL for the others.  causal < 0
 * uses the model's attention mode, 0 forces offline, 1 causal.  The result's
 * arrays are malloc'd; rg_reaction_free releases them. */
int rg_react(const rg_model *m, rg_workspace *ws, int frames, const rg_real *actor,
             const rg_real *reactor_start, int causal, int want, rg_reaction *out, char *err,
             size_t errlen);
/* n sequences of the same length in one pass (G, and D when classes are
 * wanted, with batch size n): out[i] is what rg_react would give for
 * actors[i] and reactor_starts[i] alone, up to float rounding.  Each is
 * canonicalized in its own frame.  reactor_starts is NULL for zero-start
 * models.  The workspace needs max_batch >= n.  On failure nothing is left
 * in out and the message names the sequence ("actor 3: ..."). */
int rg_react_batch(const rg_model *m, rg_workspace *ws, int n, int frames,
                   const rg_real *const *actors, const rg_real *const *reactor_starts,
                   int causal, int want, rg_reaction *out, char *err, size_t errlen);
void rg_reaction_free(rg_reaction *r);

/* Models with a noise input (rg_config.noise > 0, docs/extensions.md) give
 * a different plausible reaction for every noise vector z ~ N(0, I).  The
 * _sampled calls draw z from a seed: the same seed gives the same reaction,
 * seed 0 is z = 0 (what rg_react and rg_react_batch give: the mean sample).
 * For a model without noise the seed changes nothing.  seeds: one per
 * sequence (NULL: all 0). */
int rg_react_sampled(const rg_model *m, rg_workspace *ws, int frames, const rg_real *actor,
                     const rg_real *reactor_start, int causal, int want,
                     unsigned long long seed, rg_reaction *out, char *err, size_t errlen);
int rg_react_batch_sampled(const rg_model *m, rg_workspace *ws, int n, int frames,
                           const rg_real *const *actors, const rg_real *const *reactor_starts,
                           int causal, int want, const unsigned long long *seeds,
                           rg_reaction *out, char *err, size_t errlen);
/* The noise vector of a seed: Z values, 0 for seed 0, else N(0, 1) draws of
 * splitmix64 seeded with the seed. */
void rg_noise_from_seed(unsigned long long seed, int Z, rg_real *z);

/* ---- streaming (causal attention, one frame in, one frame out) -------- */

typedef struct rg_stream rg_stream;

/* A session of at most max_frames frames.  reactor_start as for rg_react. */
rg_stream *rg_stream_new(const rg_model *m, int max_frames, const rg_real *reactor_start,
                         char *err, size_t errlen);
/* Feed actor pose [J][3]; writes reactor pose [J][3] and, when attn is not
 * NULL, the t+1 attention weights of this frame over actor frames 0..t. */
/* The same for a noise model, its noise drawn from seed (rg_noise_from_seed). */
rg_stream *rg_stream_new_sampled(const rg_model *m, int max_frames,
                                 const rg_real *reactor_start, unsigned long long seed,
                                 char *err, size_t errlen);
int rg_stream_step(rg_stream *st, const rg_real *actor_pose, rg_real *reactor_pose,
                   rg_real *attn, char *err, size_t errlen);
int rg_stream_frames(const rg_stream *st);
/* Dm probabilities [N+1] and realism of the reaction generated so far. */
int rg_stream_summary(rg_stream *st, rg_real *probabilities, rg_real *realism, char *err,
                      size_t errlen);
void rg_stream_free(rg_stream *st);

#ifdef __cplusplus
}
#endif
#endif
