/* react.h -- public API of libreact, the reactive-motion model of docs/model.md.
 *
 * This is the one installed header (`make install` puts it in
 * include/libreact/; `pkg-config --cflags libreact` points there): every
 * function declared here is exported from libreact.so (RG_API), nothing
 * else is.  The other headers of model/ and proto/ are the library's own.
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
 * caller's world frame, laid out [T][J][3].
 *
 * Errors (the "errors" section below): a function that can fail returns an
 * rg_status, RG_OK (0) on success and a negative code on failure, with a
 * one-line message in err (when err is not NULL and errlen > 0) that names
 * what was wrong.  Constructors return the object or NULL with the message;
 * each has an _ex form that also says why, through an rg_status out-parameter.
 * Code written for the 0 / -1 convention keeps working: failure is < 0. */
#ifndef REACT_H
#define REACT_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- version, exports, ABI ---------------------------------------------- */

/* The library's version; the shared library's SONAME is libreact.so.MAJOR,
 * and MAJOR changes whenever a program built against an older header could
 * misbehave with the new library (a changed struct, signature or meaning). */
#define RG_VERSION_MAJOR 0
#define RG_VERSION_MINOR 1
#define RG_VERSION_PATCH 0
#define RG_VERSION "0.1.0"

/* What libreact.so exports: the library is built with -fvisibility=hidden,
 * and RG_API marks the declarations of this header visible again. */
#if defined(__GNUC__) || defined(__clang__)
#define RG_API __attribute__((visibility("default")))
#else
#define RG_API
#endif

/* The math runs in rg_real: float, or double in the gradient-check build
 * (-DRG_DOUBLE).  The two are different ABIs: every pose and result array
 * changes element size.  So that a program cannot silently use a library
 * built the other way, the double build is its own library (libreact-f64,
 * whose .pc passes -DRG_DOUBLE), every unit that includes this header
 * references rg_abi_real_float or rg_abi_real_double (linking against the
 * other kind fails, at link time for libreact.a and at load time for the
 * .so), and rg_real_size() says at run time which kind was loaded. */
#ifdef RG_DOUBLE
typedef double rg_real;
#define RG_ABI_REAL rg_abi_real_double
#else
typedef float rg_real;
#define RG_ABI_REAL rg_abi_real_float
#endif
RG_API extern const int RG_ABI_REAL;
#if defined(__GNUC__) || defined(__clang__)
__attribute__((used)) static const int *const rg_abi_guard_ = &RG_ABI_REAL;
#endif

/* ---- errors -------------------------------------------------------------- */

/* What went wrong.  The kind is for the program (a server answers 400 for
 * RG_EINVAL and 500 for RG_ENOMEM, a tool picks its exit status); the
 * message in err is for the person.  The values are fixed: a later release
 * may add codes, never renumber one.  RG_EINVAL is -1, the failure value of
 * the 0 / -1 convention, since invalid input is the common case. */
typedef enum rg_status {
    RG_OK = 0,
    RG_EINVAL = -1,    /* invalid input: an argument, a pose, a skeleton, a file's contents */
    RG_ENOMEM = -2,    /* out of memory */
    RG_EIO = -3,       /* a file could not be read or written (the message has errno's text) */
    RG_ENOTFOUND = -4, /* no such file or directory */
    RG_ERANGE = -5,    /* over a limit: more frames than a workspace or a stream holds, a
                        * file or a value too large */
    RG_EINTERNAL = -6  /* a state the library should never reach: a bug to report */
} rg_status;

/* "ok", "invalid input", "out of memory", "input/output error", "not found",
 * "over a limit", "internal error"; "unknown status" for any other value. */
RG_API const char *rg_status_str(rg_status status);

/* The library's version string, RG_VERSION of the header it was built from. */
RG_API const char *rg_version(void);
/* sizeof(rg_real) in the library: equal to this header's unless something
 * went wrong around the guard above (e.g. a dlopen'ed library). */
RG_API size_t rg_real_size(void);

/* The vector kernels (docs/performance.md, "Runtime CPU dispatch"): chosen
 * once per process, from the environment variable REACTD_KERNELS (portable,
 * avx2, avx512; auto or unset: the best the CPU runs).  RG_EINVAL, with a
 * message that names the variable, for an unknown value or a variant this
 * build or this CPU lacks; every later call returns the same.  Making a
 * model calls it (and fails with its error); a program calls it first to
 * report the error before anything else. */
RG_API rg_status rg_kernels_init(char *err, size_t errlen);
/* The name of the kernels in use ("portable", "avx2", "avx512"), after
 * rg_kernels_init (which it calls; "portable" if that failed). */
RG_API const char *rg_kernels(void);

#define RG_MAX_JOINTS 32
#define RG_MAX_BONES 64
#define RG_MAX_PARTS 8
#define RG_MAX_CLASSES 32 /* labels: N real classes + "synthesized", so N <= 31 */
#define RG_NAME_LEN 48
#define RG_MAX_NOISE 256
#define RG_MAX_PREROLL 32 /* frames a zero-start model may settle on before frame 0 */

/* ---- skeletons (docs/model.md §1) ----------------------------------- */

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
RG_API const rg_skeleton *rg_skeleton_builtin(const char *name);
/* Parse the skeleton JSON of a model file's metadata and validate it. */
RG_API rg_status rg_skeleton_from_json(const char *json, rg_skeleton *out, char *err,
                                       size_t errlen);
/* The same JSON, malloc'd (caller frees); NULL on allocation failure. */
RG_API char *rg_skeleton_to_json(const rg_skeleton *s);

/* ---- canonical frame and standardization (docs/model.md §2) ---------- */

typedef struct rg_frame {
    rg_real origin[3];
    rg_real rot[9]; /* row-major R: canonical = R (world - origin) */
} rg_frame;

/* The frame fixed by the actor's first pose [J][3]; RG_EINVAL if degenerate. */
RG_API rg_status rg_frame_from_pose(const rg_skeleton *s, const rg_real *pose, rg_frame *f,
                                    char *err, size_t errlen);
/* n poses of J joints: world -> canonical, and back. In and out may alias. */
RG_API void rg_frame_apply(const rg_frame *f, int n_points, const rg_real *in, rg_real *out);
RG_API void rg_frame_invert(const rg_frame *f, int n_points, const rg_real *in, rg_real *out);

/* ---- model ------------------------------------------------------------ */

enum { RG_ATT_OFFLINE = 0, RG_ATT_CAUSAL = 1 };
enum { RG_START_ZERO = 0, RG_START_SEEDED = 1 };
/* Output layer (a project extension, docs/model.md §3.5, metadata "output"):
 * absolute x̂_t = W_out ĥ_t + b_out (the paper's, the default); residual
 * x̂_t = x̂_{t-1} + W_out ĥ_t + b_out, which starts from B's previous pose;
 * anchored x̂_t = x̂_0 + W_out ĥ_t + b_out, B's displacement from its
 * (seeded) first pose, which does not integrate its errors over time. */
enum { RG_OUTPUT_ABSOLUTE = 0, RG_OUTPUT_RESIDUAL = 1, RG_OUTPUT_ANCHORED = 2 };
/* [extension] OR'd into rg_config.output: a linear skip from the actor's
 * motion to the pose (docs/model.md §3.5, metadata "skip" = "actor").  A
 * flag of output rather than a field of its own, so that rg_config keeps
 * its size and layout for programs built against an earlier header. */
#define RG_OUTPUT_ACTOR_SKIP 16
/* [extension] OR'd in with RG_OUTPUT_ACTOR_SKIP: the skip reads the actor
 * through a causal 3-frame median per value (metadata "skip" =
 * "actor-median3", docs/model.md §3.5), so that a one-frame tracking glitch
 * of the actor does not pass through the skip into the reactor's pose. */
#define RG_OUTPUT_SKIP_MEDIAN 32
/* [extension] OR'd into rg_config.output: the discriminator also reads B's
 * frame-to-frame velocity x_t - x_{t-1} (docs/model.md §4.1, metadata
 * "disc_input" = "pose+velocity"), so that a reaction slower than real ones
 * can be told from them.  A flag of output for the same reason as the skip's:
 * rg_config keeps its size.  Training only; generation is unchanged. */
#define RG_OUTPUT_DISC_VELOCITY 64
/* The output layer of an rg_config.output value, without the flags. */
#define RG_OUTPUT_MODE(o) ((o) & 15)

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
RG_API rg_model *rg_model_init(const rg_skeleton *s, const char *const *classes,
                               const rg_config *cfg, unsigned long long seed, char *err,
                               size_t errlen);
RG_API rg_model *rg_model_load(const char *path, char *err, size_t errlen);
/* Parse a model from memory (the loader's core; used by the fuzzer). */
RG_API rg_model *rg_model_from_memory(const unsigned char *buf, size_t len, char *err,
                                      size_t errlen);
/* The same three with the reason of a failure in *status (when status is not
 * NULL; RG_OK on success): RG_EINVAL (bad sizes or names; a file that is not
 * a valid model), RG_ENOMEM, and for a file RG_ENOTFOUND, RG_EIO, RG_ERANGE
 * (larger than the loader takes). */
RG_API rg_model *rg_model_init_ex(const rg_skeleton *s, const char *const *classes,
                                  const rg_config *cfg, unsigned long long seed,
                                  rg_status *status, char *err, size_t errlen);
RG_API rg_model *rg_model_load_ex(const char *path, rg_status *status, char *err, size_t errlen);
RG_API rg_model *rg_model_from_memory_ex(const unsigned char *buf, size_t len, rg_status *status,
                                         char *err, size_t errlen);
RG_API rg_status rg_model_save(const rg_model *m, const char *path, char *err, size_t errlen);
RG_API void rg_model_free(rg_model *m);

/* Inference precision of the step products (docs/performance.md, "bf16
 * weights").  RG_PRECISION_BF16 keeps bf16 copies (round to nearest even)
 * of the matrices every step of a sequence streams from memory: the
 * decoder's W_hh and the query's W_d, for streaming also the decoder's
 * W_ih and the key's W_h, and for a batch of more than 4 sequences the
 * decoder's W_ih (packed, kern.h); each product rounds its input vector to
 * bf16 too and sums in f32.  Everything else, and training, stays f32; so do the
 * weights in the model (rg_model_save writes f32).  Set it after loading
 * and before the model is shared between threads: it allocates the copies
 * (RG_ENOMEM), and RG_EINVAL in the double build.  RG_PRECISION_F32 frees
 * them; results are then bit for bit those of a model never set.
 * RG_PRECISION_INT8 (docs/performance.md, "Step 9") keeps int8 copies of the
 * same W_hh, W_d, W_ih and W_h with one f32 scale per row (symmetric,
 * max |row| / 127, round to nearest); each product quantizes its input
 * vector to int8 with one scale per vector and sums the integer products
 * exactly; at int8 the decoder's whole input product W_ih [x̂ ; r] runs
 * from the copy too (pose and context quantized apart), and every product
 * of a window makes the same sums at every batch size (the f32 ones too:
 * per window or per row), so rg_react_batch's reactions are bit for bit
 * rg_react's.  RG_EINVAL when a weight of those matrices is not finite. */
typedef enum rg_precision {
    RG_PRECISION_F32 = 0,
    RG_PRECISION_BF16 = 1,
    RG_PRECISION_INT8 = 2
} rg_precision;
RG_API rg_status rg_model_set_precision(rg_model *m, rg_precision p, char *err, size_t errlen);
RG_API rg_precision rg_model_precision(const rg_model *m);
/* "f32", "bf16", "int8"; and back: RG_EINVAL, with a message, for another name. */
RG_API const char *rg_precision_name(rg_precision p);
RG_API rg_status rg_precision_parse(const char *name, rg_precision *p, char *err, size_t errlen);
/* [extension] Pre-roll (docs/model.md §3.6, metadata "preroll"): a
 * zero-start model runs K frames of the actor's first pose before frame 0
 * and shows only what follows, so that its reactor has settled when the
 * sequence starts (without it the first step is about 3 times a real one's,
 * docs/results.md).  Every path honours it: rg_react, the batch, the stream
 * (the first rg_stream_step runs K + 1 steps) and reactgan eval; the
 * attention on the K copies of frame 0 is added to frame 0's, and D judges
 * the shown frames only.  0..RG_MAX_PREROLL; a seeded model takes only 0
 * (its start is given).  Set it before the model is shared between threads
 * and before its workspaces and streams are made. */
RG_API int rg_model_preroll(const rg_model *m);
RG_API rg_status rg_model_set_preroll(rg_model *m, int frames, char *err, size_t errlen);
RG_API const rg_skeleton *rg_model_skeleton(const rg_model *m);
RG_API const rg_config *rg_model_config(const rg_model *m);
RG_API const char *rg_model_class(const rg_model *m, int k); /* k < N; k == N is "synthesized" */
RG_API size_t rg_model_param_count(const rg_model *m); /* trainable parameters, G and D */
/* Training provenance (docs/model.md §7.3): "train.subjects" (JSON list of
 * the subjects trained on), "train.data", "train.recipe" (the training
 * command), "train.kept" (which epoch was kept and why).  NULL when the file
 * has none; set_info fails on another key or a value of 1024 bytes or more. */
RG_API const char *rg_model_info(const rg_model *m, const char *key);
RG_API rg_status rg_model_set_info(rg_model *m, const char *key, const char *value, char *err,
                                   size_t errlen);

/* ---- whole-sequence inference ----------------------------------------- */

typedef struct rg_workspace rg_workspace;

/* A workspace for up to max_batch sequences of up to max_frames frames;
 * NULL when a size is below 1 or memory is short (the _ex form says which). */
RG_API rg_workspace *rg_workspace_new(const rg_model *m, int max_batch, int max_frames);
/* The same with the reason of a failure: RG_EINVAL (no model, a size below
 * 1), RG_ERANGE (sizes whose buffers would not fit in memory's address
 * range), RG_ENOMEM; in *status when not NULL, and the message in err. */
RG_API rg_workspace *rg_workspace_new_ex(const rg_model *m, int max_batch, int max_frames,
                                         rg_status *status, char *err, size_t errlen);
RG_API void rg_workspace_free(rg_workspace *ws);
/* Intra-op threads of the workspace's sequences (`--intra-threads`,
 * docs/performance.md "Step 4"): 1 (the default) runs everything on the
 * calling thread; 2 starts one helper thread, owned by the workspace, that
 * takes half of each decoder step's W_d and W_hh products (by output rows)
 * and half of the encoder's parts, for a lower latency of one sequence at
 * the cost of a second core.  Results are bit for bit those of 1 thread
 * (the split leaves every sum's order unchanged: the GEMVs and, for
 * batches of more than 4 sequences, the packed kernel of kern.h).  The helper
 * spins briefly after each step, then blocks: an idle workspace uses no
 * CPU.  RG_EINVAL for another n (or no workspace), RG_ENOMEM or
 * RG_EINTERNAL if the thread cannot be made (the workspace then stays at
 * 1).  Not while the workspace is in use; 1 again stops the helper. */
RG_API rg_status rg_workspace_set_intra_threads(rg_workspace *ws, int n, char *err,
                                                size_t errlen);
RG_API int rg_workspace_intra_threads(const rg_workspace *ws);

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
RG_API rg_status rg_react(const rg_model *m, rg_workspace *ws, int frames,
                          const rg_real *actor, const rg_real *reactor_start, int causal,
                          int want, rg_reaction *out, char *err, size_t errlen);
/* n sequences of the same length in one pass (G, and D when classes are
 * wanted, with batch size n): out[i] is what rg_react would give for
 * actors[i] and reactor_starts[i] alone, up to float rounding.  Each is
 * canonicalized in its own frame.  reactor_starts is NULL for zero-start
 * models.  The workspace needs max_batch >= n.  On failure nothing is left
 * in out and the message names the sequence ("actor 3: ..."). */
RG_API rg_status rg_react_batch(const rg_model *m, rg_workspace *ws, int n, int frames,
                                const rg_real *const *actors,
                                const rg_real *const *reactor_starts, int causal, int want,
                                rg_reaction *out, char *err, size_t errlen);
RG_API void rg_reaction_free(rg_reaction *r);

/* Models with a noise input (rg_config.noise > 0, docs/model.md §3.7) give
 * a different plausible reaction for every noise vector z ~ N(0, I).  The
 * _sampled calls draw z from a seed: the same seed gives the same reaction,
 * seed 0 is z = 0 (what rg_react and rg_react_batch give: the mean sample).
 * For a model without noise the seed changes nothing.  seeds: one per
 * sequence (NULL: all 0). */
RG_API rg_status rg_react_sampled(const rg_model *m, rg_workspace *ws, int frames,
                                  const rg_real *actor, const rg_real *reactor_start,
                                  int causal, int want, unsigned long long seed,
                                  rg_reaction *out, char *err, size_t errlen);
RG_API rg_status rg_react_batch_sampled(const rg_model *m, rg_workspace *ws, int n,
                                        int frames, const rg_real *const *actors,
                                        const rg_real *const *reactor_starts, int causal,
                                        int want, const unsigned long long *seeds,
                                        rg_reaction *out, char *err, size_t errlen);
/* The noise vector of a seed: Z values, 0 for seed 0, else N(0, 1) draws of
 * splitmix64 seeded with the seed. */
RG_API void rg_noise_from_seed(unsigned long long seed, int Z, rg_real *z);

/* ---- streaming (causal attention, one frame in, one frame out) -------- */

typedef struct rg_stream rg_stream;

/* A session of at most max_frames frames.  reactor_start as for rg_react. */
RG_API rg_stream *rg_stream_new(const rg_model *m, int max_frames, const rg_real *reactor_start,
                                char *err, size_t errlen);
/* The same for a noise model, its noise drawn from seed (rg_noise_from_seed). */
RG_API rg_stream *rg_stream_new_sampled(const rg_model *m, int max_frames,
                                        const rg_real *reactor_start, unsigned long long seed,
                                        char *err, size_t errlen);
/* rg_stream_new_sampled with the reason of a failure in *status (when not
 * NULL): RG_EINVAL (max_frames below 1, a reactor_start the model refuses
 * or lacks, a non-finite one), RG_ENOMEM. */
RG_API rg_stream *rg_stream_new_ex(const rg_model *m, int max_frames,
                                   const rg_real *reactor_start, unsigned long long seed,
                                   rg_status *status, char *err, size_t errlen);
/* Feed actor pose [J][3]; writes reactor pose [J][3] and, when attn is not
 * NULL, the t+1 attention weights of this frame over actor frames 0..t.
 * RG_ERANGE once max_frames frames have been fed; RG_EINVAL for a
 * non-finite pose or a degenerate first one (nothing changes on a failure:
 * a session waits for a usable first frame). */
RG_API rg_status rg_stream_step(rg_stream *st, const rg_real *actor_pose,
                                rg_real *reactor_pose, rg_real *attn, char *err, size_t errlen);
RG_API int rg_stream_frames(const rg_stream *st);
/* Dm probabilities [N+1] and realism of the reaction generated so far;
 * RG_EINVAL when no frame has been fed yet. */
RG_API rg_status rg_stream_summary(rg_stream *st, rg_real *probabilities, rg_real *realism,
                                   char *err, size_t errlen);
RG_API void rg_stream_free(rg_stream *st);

/* ---- synthetic interactions ------------------------------------------- */

/* Procedural two-person interactions, the same the daemon's GET /v1/examples
 * serves and `reactgan synth` writes as datasets: an actor to try a model
 * on without any recording. */
typedef struct rg_sequence {
    int frames, joints;
    rg_real *a, *b;   /* [frames][joints][3], metres, y up; a = actor (A), b = reactor (B) */
    int label;        /* class index (a dataset's classes, or rg_synth_class); -1 unknown */
    int subject;      /* hh: pair number 1..5; sbu: fold 1..5 of the official split; 0 unknown */
    char source[256]; /* file path(s) it came from, for messages */
} rg_sequence;

/* The classes the generator knows for a skeleton, in dataset folder order:
 * hh8 -> waving, shaking, rocket, parachute; sbu15 -> the 8 SBU classes
 * approaching .. punching.  Count 0 / NULL for an unknown skeleton or k. */
RG_API int rg_synth_n_classes(const char *skeleton);
RG_API const char *rg_synth_class(const char *skeleton, int k);
/* One synthetic interaction of class class_index (numbered as in
 * rg_synth_class) in memory: metres, y up, a = actor, b = reactor, the frames
 * a loader would return (for hh the annotated part only).  label =
 * class_index, subject = 0.  The same seed gives the same poses.  Release
 * with rg_sequence_free. */
RG_API rg_status rg_synth_sequence(const char *skeleton, int class_index,
                                   unsigned long long seed, rg_sequence *out, char *err,
                                   size_t errlen);
/* Release the arrays of a sequence (one not owned by a dataset). */
RG_API void rg_sequence_free(rg_sequence *s);

#ifdef __cplusplus
}
#endif
#endif
