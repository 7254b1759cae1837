/* fuzz_classifier.c -- libFuzzer target for the recognition classifier's
 * loader: whatever the bytes, rg_cls_from_memory builds a classifier or
 * fails with a message, without reading out of bounds, leaking or undefined
 * behaviour.  Seeds in tests/fuzz/corpus/classifier/. */
#include "classifier.h"

#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[256];
    err[0] = '\0';
    rg_classifier *c = rg_cls_from_memory(data, size, err, sizeof err);
    if (!c && !err[0])
        abort();
    rg_cls_free(c);
    return 0;
}
