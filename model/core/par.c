/* par.c -- the two-thread team of par.h. */
#define _GNU_SOURCE /* pthread_setaffinity_np, sched_getcpu, CPU_SET */
#include "par.h"
#include "base.h"

#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifdef __linux__
#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

struct rg_par {
    /* each counter on its own cache line: the caller writes go, the helper
     * done, and a shared line would bounce at every spin */
    _Alignas(64) atomic_uint go;  /* tasks published by the caller */
    _Alignas(64) atomic_uint done; /* tasks the helper has finished */
    _Alignas(64) atomic_int sleeping; /* the helper is (about to be) blocked on go */
    /* the last task whose part 1 someone took: the helper, or the caller
     * when the helper had not started it by the time part 0 was done */
    atomic_uint taken;
    /* the task: written before go's release store, read after its acquire */
    rg_par_fn fn;
    void *arg;
    /* set by rg_par_free before its last publish; atomic, since a helper
     * that lost a task to the caller may read it while the caller sets it */
    atomic_int quit;
    pthread_t thread;
};

static inline void cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

static long long now_ns(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0)
        return 0; /* cannot fail for CLOCK_MONOTONIC; 0 only ends the spin early */
    return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

/* Blocks while *word == seen.  The wait is timed (1 s) only as a guard: a
 * wake that failed would then cost a delay, not a hang.  EAGAIN (the word
 * changed first), EINTR and ETIMEDOUT all send the caller back to its
 * check; any other error falls back to sleeping briefly. */
static void wait_word(atomic_uint *word, unsigned seen)
{
#ifdef __linux__
    struct timespec limit = {1, 0};
    long rc = syscall(SYS_futex, (unsigned *)word, FUTEX_WAIT_PRIVATE, seen, &limit, NULL, 0);
    if (rc == 0 || errno == EAGAIN || errno == EINTR || errno == ETIMEDOUT)
        return;
#endif
    (void)word, (void)seen;
    struct timespec nap = {0, 100000};
    while (nanosleep(&nap, &nap) != 0 && errno == EINTR)
        ;
}

static void wake_word(atomic_uint *word)
{
#ifdef __linux__
    /* returns the number woken; -1 cannot happen for a valid private
     * futex, and if it did the helper's timed wait still ends */
    if (syscall(SYS_futex, (unsigned *)word, FUTEX_WAKE_PRIVATE, INT_MAX, NULL, NULL, 0) < 0)
        return;
#else
    (void)word;
#endif
}

/* Spins until go moves past seen, then blocks; returns the new count.
 * sleeping is set, and go re-read, before blocking, both seq_cst, against
 * the caller's store of go and then load of sleeping: one of the two sees
 * the other, so a wake is never lost. */
static unsigned helper_wait(rg_par *p, unsigned seen)
{
    for (;;) {
        long long start = now_ns();
        for (unsigned i = 1;; i++) {
            unsigned g = atomic_load_explicit(&p->go, memory_order_acquire);
            if (g != seen)
                return g;
            if ((i & 255) == 0 && now_ns() - start > RG_PAR_SPIN_NS)
                break;
            cpu_relax();
        }
        atomic_store(&p->sleeping, 1);
        if (atomic_load(&p->go) == seen)
            wait_word(&p->go, seen);
        atomic_store(&p->sleeping, 0);
    }
}

static void *helper_main(void *arg)
{
    rg_par *p = arg;
    unsigned seen = 0;
    for (;;) {
        seen = helper_wait(p, seen);
        if (atomic_load_explicit(&p->quit, memory_order_acquire))
            return NULL;
        /* go moves only once the last task is over (its part 1 run by us,
         * and joined, or taken by the caller), so seen - 1 is in taken
         * unless the caller took this one too: then fn is not ours to read */
        unsigned prev = seen - 1;
        if (!atomic_compare_exchange_strong(&p->taken, &prev, seen))
            continue;
        if (p->fn)
            p->fn(p->arg, 1);
        atomic_store_explicit(&p->done, seen, memory_order_release);
    }
}

/* Publishes the task: the seq_cst store orders it before the load of
 * sleeping (helper_wait's comment). */
static unsigned publish(rg_par *p, rg_par_fn fn, void *arg)
{
    p->fn = fn;
    p->arg = arg;
    unsigned s = atomic_load_explicit(&p->go, memory_order_relaxed) + 1;
    atomic_store(&p->go, s);
    if (atomic_load(&p->sleeping))
        wake_word(&p->go);
    return s;
}

/* Waits for the helper's part.  Past a few hundred spins (~10 us, longer
 * than a step's half) the helper is likely off its core, or on this one:
 * yield, so that it may run. */
static void join(rg_par *p, unsigned s)
{
    for (unsigned i = 1; atomic_load_explicit(&p->done, memory_order_acquire) != s; i++) {
        if ((i & 255) == 0)
            sched_yield();
        else
            cpu_relax();
    }
}

/* Part 1 is the helper's if it claims it first; when it has not by the
 * time part 0 is done (off its core on a loaded machine, or still waking),
 * the caller runs it itself rather than wait: the same code on the same
 * rows, so the results are the same either way. */
void rg_par_run(rg_par *p, rg_par_fn fn, void *arg)
{
    unsigned s = publish(p, fn, arg);
    fn(arg, 0);
    unsigned prev = s - 1;
    if (atomic_compare_exchange_strong(&p->taken, &prev, s))
        fn(arg, 1);
    else
        join(p, s);
}

void rg_par_warm(rg_par *p)
{
    if (atomic_load(&p->sleeping))
        wake_word(&p->go);
}

/* Keeps the helper off the caller's current CPU.  Unpinned, a helper
 * woken on a machine whose cores are all busy is placed beside its waker
 * (wake-affine) and, spinning, is never balanced away: measured here, both
 * threads then shared one core and a sequence took 20 ms instead of 1.6.
 * The caller stays free to move.  A failure leaves the helper unpinned,
 * which is correct, only slower. */
static void pin_away(pthread_t th)
{
#ifdef __linux__
    cpu_set_t allowed, one;
    int here = sched_getcpu();
    if (here < 0 || sched_getaffinity(0, sizeof allowed, &allowed) != 0 ||
        CPU_COUNT(&allowed) < 2)
        return;
    for (int k = 1; k < CPU_SETSIZE; k++) {
        int c = (here + k) % CPU_SETSIZE;
        if (!CPU_ISSET(c, &allowed))
            continue;
        CPU_ZERO(&one);
        CPU_SET(c, &one);
        if (pthread_setaffinity_np(th, sizeof one, &one) != 0)
            return;
        return;
    }
#else
    (void)th;
#endif
}

rg_status rg_par_new(rg_par **out, char *err, size_t errlen)
{
    *out = NULL;
    rg_par *p = aligned_alloc(64, (sizeof *p + 63) & ~(size_t)63);
    if (!p)
        return rg_errorf(err, errlen, RG_ENOMEM, "out of memory for an intra-op thread");
    memset(p, 0, sizeof *p);
    atomic_init(&p->go, 0);
    atomic_init(&p->done, 0);
    atomic_init(&p->sleeping, 0);
    atomic_init(&p->taken, 0);
    atomic_init(&p->quit, 0);
    int rc = pthread_create(&p->thread, NULL, helper_main, p);
    if (rc != 0) {
        free(p);
        return rg_errorf(err, errlen, RG_EINTERNAL, "intra-op thread: pthread_create: %s",
                         strerror(rc));
    }
    pin_away(p->thread);
    *out = p;
    return RG_OK;
}

void rg_par_free(rg_par *p)
{
    if (!p)
        return;
    atomic_store_explicit(&p->quit, 1, memory_order_release);
    publish(p, NULL, NULL);
    /* pthread_join fails only for a thread not joinable, which this one
     * is until here; there is nothing to undo if it did */
    if (pthread_join(p->thread, NULL) != 0)
        return;
    free(p);
}
