/* model.h -- the rg_model struct, shared by the library's own files. */
#ifndef RG_MODEL_H
#define RG_MODEL_H

#include "params.h"

/* Upper bounds that keep allocation from a model file bounded. */
#define RG_MAX_HIDDEN 4096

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

/* An empty model with the layout for s and c and a zeroed buffer. */
rg_model *rg_model_alloc(const rg_skeleton *s, const char *const *classes, const rg_config *c,
                         char *err, size_t errlen);

/* For the *_walk functions that lay several buffers out in one allocation:
 * with mem NULL count `count` more values in n; otherwise also point ptr at
 * mem + n.  One walk both sizes and binds, so the two cannot disagree. */
#define RG_SLOT(mem, n, ptr, count)                                                       \
    do {                                                                                 \
        if (mem)                                                                         \
            (ptr) = (mem) + (n);                                                         \
        (n) += (count);                                                                  \
    } while (0)

/* printf into err when it is usable; always returns -1. */
int rg_fail(char *err, size_t errlen, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Joint, bone, part and facing indices in range; -1 with a message if not. */
int rg_skeleton_check(const rg_skeleton *s, char *err, size_t errlen);
#endif
