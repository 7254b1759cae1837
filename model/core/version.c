/* version.c -- what a program asks the library it loaded: the version and
 * the kind of rg_real (react.h, "version, exports, ABI"). */
#include "react.h"

/* Defined under the name of this build's rg_real only: every unit that
 * includes react.h refers to the one of its own kind (react.h's guard), so
 * a program built for the other kind fails to link or to load. */
const int RG_ABI_REAL = (int)sizeof(rg_real);

const char *rg_version(void) { return RG_VERSION; }

size_t rg_real_size(void) { return sizeof(rg_real); }
