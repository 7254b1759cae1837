/* skeleton.h -- the library's own check of a skeleton (skeleton.c); the
 * built-in skeletons and the JSON form are public, in react.h. */
#ifndef RG_SKELETON_H
#define RG_SKELETON_H

#include "react.h"

#include <stddef.h>

/* Joint, bone, part and facing indices in range; RG_EINVAL with a message
 * naming the first one that is not. */
int rg_skeleton_check(const rg_skeleton *s, char *err, size_t errlen);

#endif
