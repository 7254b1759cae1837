/* test.h -- a tiny unit-test harness.  Each test binary ends with the line
 * "N passed, M failed" (", K skipped" when some were) that tests/run counts. */
#ifndef RG_TEST_H
#define RG_TEST_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int test_passed, test_failed, test_skipped, test_cur_failed, test_cur_skipped;

#define CHECK(cond, ...)                                                                  \
    do {                                                                                  \
        if (!(cond)) {                                                                    \
            test_cur_failed++;                                                            \
            fprintf(stderr, "  %s:%d: check failed: %s: ", __FILE__, __LINE__, #cond);    \
            fprintf(stderr, __VA_ARGS__);                                                 \
            fputc('\n', stderr);                                                          \
        }                                                                                 \
    } while (0)

/* |a - b| <= tol * max(1, |a|, |b|) */
#define CHECK_NEAR(a, b, tol)                                                             \
    do {                                                                                  \
        double a_ = (double)(a), b_ = (double)(b);                                        \
        double s_ = fmax(1.0, fmax(fabs(a_), fabs(b_)));                                  \
        CHECK(fabs(a_ - b_) <= (tol) * s_, "%s = %.9g, %s = %.9g", #a, a_, #b, b_);       \
    } while (0)

#define RUN(fn)                                                                           \
    do {                                                                                  \
        test_cur_failed = 0;                                                              \
        test_cur_skipped = 0;                                                             \
        fn();                                                                             \
        if (test_cur_skipped && !test_cur_failed) {                                       \
            test_skipped++;                                                               \
            printf("skip %s\n", #fn);                                                     \
        } else if (test_cur_failed) {                                                     \
            test_failed++;                                                                \
            printf("FAIL %s\n", #fn);                                                     \
        } else {                                                                          \
            test_passed++;                                                                \
            printf("ok   %s\n", #fn);                                                     \
        }                                                                                 \
        fflush(stdout);                                                                   \
    } while (0)

#define TEST_END()                                                                        \
    do {                                                                                  \
        if (test_skipped)                                                                 \
            printf("%d passed, %d failed, %d skipped\n", test_passed, test_failed,         \
                   test_skipped);                                                         \
        else                                                                              \
            printf("%d passed, %d failed\n", test_passed, test_failed);                   \
        return test_failed ? 1 : 0;                                                       \
    } while (0)

/* The real recordings (docs/data.md) are not part of the repository: they
 * are read in place from ../shared/data, relative to the repository root
 * the tests run from.  A test that needs one starts with
 * TEST_NEED_DATA(path): without the file it is skipped with a note on where
 * the data comes from -- or fails when REACTD_REQUIRE_DATA=1, which CI sets
 * where the data is present, so that a broken setup cannot pass as a skip. */
#define TEST_DATA_DIR "../shared/data"

static int test_need_data(const char *path)
{
    FILE *f = fopen(path, "r");
    if (f) {
        fclose(f);
        return 1;
    }
    const char *req = getenv("REACTD_REQUIRE_DATA");
    if (req && strcmp(req, "1") == 0) {
        test_cur_failed++;
        fprintf(stderr, "  %s is missing, and REACTD_REQUIRE_DATA=1 says the real data must be "
                        "there (run from the repository root)\n", path);
    } else {
        test_cur_skipped++;
        fprintf(stderr, "  %s is missing: this test reads the real recordings from %s, the hh "
                        "interactions of Buetepage et al. 2020 and an SBU Kinect Interaction "
                        "file; docs/data.md says where to obtain them\n", path, TEST_DATA_DIR);
    }
    return 0;
}

#define TEST_NEED_DATA(path)                                                              \
    do {                                                                                  \
        if (!test_need_data(path))                                                        \
            return;                                                                       \
    } while (0)

#endif
