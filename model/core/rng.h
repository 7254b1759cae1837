/* rng.h -- a small deterministic generator (splitmix64) so that the same
 * seed gives the same model, data and training run on every machine. */
#ifndef RG_RNG_H
#define RG_RNG_H

#include <math.h>
#include <stdint.h>

typedef struct rg_rng {
    uint64_t s;
} rg_rng;

static inline uint64_t rg_rng_next(rg_rng *r)
{
    uint64_t z = (r->s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

/* Uniform in [0, 1). */
static inline double rg_rng_uniform(rg_rng *r)
{
    return (double)(rg_rng_next(r) >> 11) * (1.0 / 9007199254740992.0);
}

static inline double rg_rng_range(rg_rng *r, double lo, double hi)
{
    return lo + (hi - lo) * rg_rng_uniform(r);
}

/* Standard normal (Box-Muller). */
static inline double rg_rng_normal(rg_rng *r)
{
    double u = rg_rng_uniform(r), v = rg_rng_uniform(r);
    if (u < 1e-300)
        u = 1e-300;
    return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

/* Uniform integer in [0, n). */
static inline int rg_rng_int(rg_rng *r, int n)
{
    return (int)(rg_rng_uniform(r) * n);
}

#endif
