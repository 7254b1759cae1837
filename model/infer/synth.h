/* synth.h -- the synthetic generator's dataset writer (synth.c).
 *
 * The in-memory side (rg_synth_n_classes, rg_synth_class,
 * rg_synth_sequence, rg_sequence_free) is public: react.h, in libreact.
 * This writer is for the tool and the tests; it lives beside the generator,
 * in libreact too, and needs nothing of the data loaders (model/data/). */
#ifndef RG_SYNTH_H
#define RG_SYNTH_H

#include "react.h"

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Write per_class procedurally animated recordings of every class into dir
 * (created if missing), in the on-disk format of the real dataset:
 * hh8 -> the hh layout, sbu15 -> the SBU layout.  Recordings are spread over
 * pairs 1..5 (hh) or the participant sets of all 5 SBU folds, so that
 * leave-one-subject-out cross-validation has data in every fold.  In SBU
 * files person 1 is always the actor.  The same seed gives the same bytes.
 * 0, or -1 with a message in err. */
int rg_synth_write(const char *skeleton, const char *dir, int per_class, unsigned long long seed,
                   char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
