/* test_version.c -- what react.h says about the library against what the
 * library says about itself: the version string of the header equals the
 * one compiled in, spells RG_VERSION_MAJOR.MINOR.PATCH, and the library's
 * rg_real is the header's (the ABI guard's variable holds its size). */
#include "react.h"
#include "test.h"

#include <stdio.h>

static void test_version_string(void)
{
    char want[32];
    snprintf(want, sizeof want, "%d.%d.%d", RG_VERSION_MAJOR, RG_VERSION_MINOR, RG_VERSION_PATCH);
    CHECK(strcmp(RG_VERSION, want) == 0, "RG_VERSION \"%s\", parts say \"%s\"", RG_VERSION, want);
    CHECK(strcmp(rg_version(), RG_VERSION) == 0, "library %s, header %s", rg_version(),
          RG_VERSION);
}

static void test_real_kind(void)
{
    CHECK(rg_real_size() == sizeof(rg_real), "library %zu bytes, header %zu", rg_real_size(),
          sizeof(rg_real));
    CHECK(RG_ABI_REAL == (int)sizeof(rg_real), "guard %d", RG_ABI_REAL);
#ifdef RG_DOUBLE
    CHECK(sizeof(rg_real) == 8, "double build");
#else
    CHECK(sizeof(rg_real) == 4, "float build");
#endif
}

int main(void)
{
    RUN(test_version_string);
    RUN(test_real_kind);
    TEST_END();
}
