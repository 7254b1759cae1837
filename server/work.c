/* work.c -- the work pool (work.h). */
#include "work.h"

#include <pthread.h>
#include <stdlib.h>

struct work_pool {
    pthread_mutex_t mu;
    pthread_cond_t cv; /* an item queued, or stop */
    work_item *head, **tail;
    int stop;
    int n, started;
    pthread_t *th;
};

static void *worker(void *arg)
{
    work_pool *p = arg;
    pthread_mutex_lock(&p->mu);
    for (;;) {
        while (!p->head && !p->stop)
            pthread_cond_wait(&p->cv, &p->mu);
        if (!p->head) /* stopping, and nothing left */
            break;
        work_item *it = p->head;
        if (!(p->head = it->next))
            p->tail = &p->head;
        int cancelled = p->stop;
        pthread_mutex_unlock(&p->mu);
        it->run(it, cancelled);
        pthread_mutex_lock(&p->mu);
    }
    pthread_mutex_unlock(&p->mu);
    return NULL;
}

work_pool *work_new(int n)
{
    if (n < 1)
        return NULL;
    work_pool *p = calloc(1, sizeof *p);
    if (!p)
        return NULL;
    if (!(p->th = calloc((size_t)n, sizeof *p->th)) || pthread_mutex_init(&p->mu, NULL) != 0) {
        free(p->th);
        free(p);
        return NULL;
    }
    if (pthread_cond_init(&p->cv, NULL) != 0) {
        pthread_mutex_destroy(&p->mu);
        free(p->th);
        free(p);
        return NULL;
    }
    p->tail = &p->head;
    p->n = n;
    for (; p->started < n; p->started++)
        if (pthread_create(&p->th[p->started], NULL, worker, p) != 0) {
            work_free(p);
            return NULL;
        }
    return p;
}

int work_submit(work_pool *p, work_item *it)
{
    pthread_mutex_lock(&p->mu);
    if (p->stop) {
        pthread_mutex_unlock(&p->mu);
        return -1;
    }
    it->next = NULL;
    *p->tail = it;
    p->tail = &it->next;
    pthread_cond_signal(&p->cv);
    pthread_mutex_unlock(&p->mu);
    return 0;
}

void work_stop(work_pool *p)
{
    if (!p)
        return;
    pthread_mutex_lock(&p->mu);
    p->stop = 1;
    pthread_cond_broadcast(&p->cv);
    pthread_mutex_unlock(&p->mu);
    for (int i = 0; i < p->started; i++)
        pthread_join(p->th[i], NULL);
    p->started = 0;
}

void work_free(work_pool *p)
{
    if (!p)
        return;
    work_stop(p);
    pthread_cond_destroy(&p->cv);
    pthread_mutex_destroy(&p->mu);
    free(p->th);
    free(p);
}
