/* model.h -- the rg_model struct, shared by the library's own files.  It
 * includes base.h (rg_fail, the limits) and skeleton.h (rg_skeleton_check)
 * for the files that have always reached those through it. */
#ifndef RG_MODEL_H
#define RG_MODEL_H

#include "base.h"
#include "kern.h"
#include "params.h"
#include "skeleton.h"

/* The training provenance a model file may carry (metadata keys, a project
 * extension): kept on load and written back on save. */
#define RG_INFO_KEYS 4
#define RG_INFO_LEN 1024
extern const char *const rg_info_keys[RG_INFO_KEYS];

/* The bf16 copies of --precision bf16 (rg_model_set_precision): the
 * matrices that every step of one sequence reads, 1.4-1.9 MB of the
 * 2-3.3 MB a step streams in f32 (docs/performance.md).  NULL pointers
 * (the whole struct unused) in f32. */
typedef struct rg_bf16_weights {
    rg_bf16 *dec_whh; /* [4Hd][Hd]: every decoder step */
    rg_bf16 *att_wd;  /* [Ha][Hd]: the query, every decoder step */
    rg_bf16 *dec_wih; /* [4Hd][D+E]: the streaming step's input product
                       * (offline reads enc_proj instead, generator.c) */
    rg_bf16 *att_wh;  /* [Ha][E]: the streaming step's key */
    /* dec_whh, att_wd and dec_wih again, packed for kern.h's small-M
     * kernel (rg_pack16): a batch's decoder products (B > 4; the input
     * product of fewer rows reads enc_proj, generator.c) */
    rg_bf16 *dec_whh_p, *att_wd_p, *dec_wih_p;
} rg_bf16_weights;

/* The int8 copies of --precision int8: the same matrices as the bf16 ones,
 * no packed forms (a batch runs the same GEMV per row); dec_wih serves the
 * offline decoder too (generator.c's i8_gates), not only the stream. */
typedef struct rg_i8_weights {
    rg_i8_mat dec_whh, att_wd, dec_wih, att_wh;
    /* the encoder parts' W_hh [4He][He]: 200 per-step products of a
     * sequence at hh8's sizes, which as f32 GEMVs through the BLAS were a
     * sixth of a sequence at int8 (docs/performance.md, step 10) */
    rg_i8_mat enc_whh[RG_MAX_PARTS];
} rg_i8_weights;

struct rg_model {
    rg_skeleton skel;
    rg_config cfg;
    char classes[RG_MAX_CLASSES][RG_NAME_LEN];
    rg_layout lay;
    rg_real *buf; /* lay.total values */
    rg_weights w;
    char info[RG_INFO_KEYS][RG_INFO_LEN]; /* "" when absent */
    rg_precision precision;               /* RG_PRECISION_F32 unless set */
    int preroll;                          /* frames of pre-roll (metadata "preroll"); 0: none */
    rg_bf16 *bf16_buf;                    /* the copies' one allocation */
    rg_bf16_weights bf16;
    void *i8_buf;                         /* the int8 copies' one allocation */
    rg_i8_weights i8;
};

/* An empty model with the layout for s and c and a zeroed buffer; NULL
 * with the reason in *status (when not NULL) and err. */
rg_model *rg_model_alloc(const rg_skeleton *s, const char *const *classes, const rg_config *c,
                         rg_status *status, char *err, size_t errlen);

/* For the *_walk functions that lay several buffers out in one allocation:
 * with mem NULL count `count` more values in n; otherwise also point ptr at
 * mem + n.  One walk both sizes and binds, so the two cannot disagree. */
#define RG_SLOT(mem, n, ptr, count)                                                       \
    do {                                                                                 \
        if (mem)                                                                         \
            (ptr) = (mem) + (n);                                                         \
        (n) += (count);                                                                  \
    } while (0)

#endif
