/* blas.c -- OpenBLAS's thread count, set once (blas.h). */
#include "blas.h"

#include <pthread.h>

static void single_thread(void) { openblas_set_num_threads(1); }

void rg_blas_single_thread(void)
{
    static pthread_once_t once = PTHREAD_ONCE_INIT;
    pthread_once(&once, single_thread);
}
