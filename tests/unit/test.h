/* test.h -- a tiny unit-test harness.  Each test binary ends with the line
 * "N passed, M failed" that tests/run counts. */
#ifndef RG_TEST_H
#define RG_TEST_H

#include <math.h>
#include <stdio.h>
#include <string.h>

static int test_passed, test_failed, test_cur_failed;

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
        fn();                                                                             \
        if (test_cur_failed) {                                                            \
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
        printf("%d passed, %d failed\n", test_passed, test_failed);                       \
        return test_failed ? 1 : 0;                                                       \
    } while (0)

#endif
