/* fuzz_model.c -- libFuzzer target for the model loader: whatever the bytes,
 * rg_model_from_memory must either build a model or fail with a message,
 * and never read out of bounds, leak or hit undefined behaviour.
 * Build and run: make fuzz-model (seeds in tests/fuzz/corpus/model/). */
#include "react.h"

#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[256];
    err[0] = '\0';
    rg_model *m = rg_model_from_memory(data, size, err, sizeof err);
    /* A rejection always says why. */
    if (!m && !err[0])
        abort();
    rg_model_free(m);
    return 0;
}
