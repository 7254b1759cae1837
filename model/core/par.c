/* par.c -- the two-thread team of par.h. */
#define _GNU_SOURCE /* pthread_setaffinity_np, sched_getcpu, CPU_SET */
#include "par.h"
#include "base.h"

#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifdef __linux__
#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

/* The task's chunks are claimed from both ends of one word: the caller
 * takes 0, 1, ... from the low end, the helper n-1, n-2, ... from the high
 * end, until they meet.  With both threads running, each takes about half,
 * and the same half at every step, so each half of a weight matrix stays
 * in its core's L2; when the helper is off its core (a loaded machine) or
 * still waking, the caller takes what is left and waits only for a chunk
 * already under way.  The word holds the task's number too, so a helper
 * that sees a task late cannot claim a chunk of the next one. */
#define W_SEQ(w) ((unsigned)((w) >> 32))
#define W_LO(w) ((unsigned)((w) >> 16) & 0xffffu)
#define W_HI(w) ((unsigned)(w)&0xffffu)
#define W_MAKE(seq, lo, hi) (((uint64_t)(seq) << 32) | ((uint64_t)(lo) << 16) | (uint64_t)(hi))

struct rg_par {
    /* each on its own cache line: go and work are written by the caller
     * once per task, work and finished by both once per chunk */
    _Alignas(64) atomic_uint go;          /* tasks published by the caller */
    _Alignas(64) _Atomic uint64_t work;   /* W_MAKE(task, next low, next high + 1) */
    _Alignas(64) atomic_uint finished;    /* chunks of the task done */
    _Alignas(64) atomic_int sleeping;     /* the helper is (about to be) blocked on go */
    /* set by rg_par_free before its last publish */
    atomic_int quit;
    /* the task: written before go's release, read only by a thread that
     * holds a claimed chunk of it, so never while the caller rewrites it */
    rg_par_fn fn;
    void *arg;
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

/* Claims the next chunk of task seq from the low or the high end; -1 when
 * none is left or the task is no longer seq. */
static int claim(rg_par *p, unsigned seq, int high)
{
    uint64_t w = atomic_load_explicit(&p->work, memory_order_acquire);
    for (;;) {
        unsigned lo = W_LO(w), hi = W_HI(w);
        if (W_SEQ(w) != seq || lo >= hi)
            return -1;
        uint64_t next = high ? W_MAKE(seq, lo, hi - 1) : W_MAKE(seq, lo + 1, hi);
        if (atomic_compare_exchange_weak_explicit(&p->work, &w, next, memory_order_acq_rel,
                                                  memory_order_acquire))
            return high ? (int)hi - 1 : (int)lo;
    }
}

/* Runs chunks of task seq until none is left. */
static void run_chunks(rg_par *p, unsigned seq, int high)
{
    for (int c; (c = claim(p, seq, high)) >= 0;) {
        p->fn(p->arg, c);
        atomic_fetch_add_explicit(&p->finished, 1, memory_order_release);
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
        run_chunks(p, seen, 1);
    }
}

/* Waits for the chunks under way on the helper.  Past a few hundred spins
 * (~10 us, longer than a chunk) the helper is likely off its core, or on
 * this one: yield, so that it may run. */
static void join(rg_par *p, unsigned n)
{
    for (unsigned i = 1; atomic_load_explicit(&p->finished, memory_order_acquire) != n; i++) {
        if ((i & 255) == 0)
            sched_yield();
        else
            cpu_relax();
    }
}

/* Publishes task n of fn (n = 0: the quit task); the seq_cst store of go
 * orders it before the load of sleeping (helper_wait's comment). */
static unsigned publish(rg_par *p, int n, rg_par_fn fn, void *arg)
{
    p->fn = fn;
    p->arg = arg;
    unsigned s = atomic_load_explicit(&p->go, memory_order_relaxed) + 1;
    atomic_store_explicit(&p->finished, 0, memory_order_relaxed);
    atomic_store_explicit(&p->work, W_MAKE(s, 0, (unsigned)n), memory_order_relaxed);
    atomic_store(&p->go, s);
    if (atomic_load(&p->sleeping))
        wake_word(&p->go);
    return s;
}

void rg_par_run(rg_par *p, int n, rg_par_fn fn, void *arg)
{
    if (n < 1)
        return;
    unsigned s = publish(p, n > 0xffff ? 0xffff : n, fn, arg);
    run_chunks(p, s, 0);
    join(p, (unsigned)(n > 0xffff ? 0xffff : n));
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
    atomic_init(&p->work, 0);
    atomic_init(&p->finished, 0);
    atomic_init(&p->sleeping, 0);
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
    publish(p, 0, NULL, NULL);
    /* pthread_join fails only for a thread not joinable, which this one
     * is until here; there is nothing to undo if it did */
    if (pthread_join(p->thread, NULL) != 0)
        return;
    free(p);
}
