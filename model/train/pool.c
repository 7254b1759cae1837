/* pool.c -- the batch split over worker threads of pool.h. */
#include "pool.h"
#include "base.h"

#include <pthread.h>

void rg_pool_slice(int B, int n, int i, int *first, int *count)
{
    int per = n > 0 ? (B + n - 1) / n : B;
    *first = i * per;
    *count = B - *first < per ? B - *first : per;
}

int rg_pool_busy(int B, int n)
{
    int per = n > 0 ? (B + n - 1) / n : B;
    return per > 0 ? (B + per - 1) / per : 0;
}

void rg_pool_run(void *items, size_t size, int n, void *(*fn)(void *))
{
    pthread_t th[RG_MAX_THREADS];
    int started[RG_MAX_THREADS] = {0};
    char *p = items;
    for (int i = 1; i < n; i++) {
        void *item = p + (size_t)i * size;
        /* past RG_MAX_THREADS (no caller asks for more) the items run inline */
        if (i < RG_MAX_THREADS && pthread_create(&th[i], NULL, fn, item) == 0)
            started[i] = 1;
        else
            fn(item);
    }
    if (n > 0)
        fn(p);
    for (int i = 1; i < n && i < RG_MAX_THREADS; i++)
        if (started[i])
            pthread_join(th[i], NULL);
}
