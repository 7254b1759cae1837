/* model.h -- the rg_model struct, shared by the library's own files.  It
 * includes base.h (rg_fail, the limits) and skeleton.h (rg_skeleton_check)
 * for the files that have always reached those through it. */
#ifndef RG_MODEL_H
#define RG_MODEL_H

#include "base.h"
#include "params.h"
#include "skeleton.h"

/* The training provenance a model file may carry (metadata keys, a project
 * extension): kept on load and written back on save. */
#define RG_INFO_KEYS 4
#define RG_INFO_LEN 1024
extern const char *const rg_info_keys[RG_INFO_KEYS];

struct rg_model {
    rg_skeleton skel;
    rg_config cfg;
    char classes[RG_MAX_CLASSES][RG_NAME_LEN];
    rg_layout lay;
    rg_real *buf; /* lay.total values */
    rg_weights w;
    char info[RG_INFO_KEYS][RG_INFO_LEN]; /* "" when absent */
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
