/* dist.c -- data-parallel training over MPI ranks, or one rank (dist.h). */
#include "dist.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef RG_MPI
#include <mpi.h>

static int rank_, size_ = 1, started;
static char library[96];

#ifdef RG_DOUBLE
#define RG_MPI_REAL MPI_DOUBLE
#else
#define RG_MPI_REAL MPI_FLOAT
#endif

/* A failed MPI call names itself and the rank; MPI_ERRORS_RETURN lets us
 * say so before the job ends (the default handler aborts without a word
 * of ours). */
static int check(int rc, const char *what)
{
    if (rc == MPI_SUCCESS)
        return 0;
    char msg[MPI_MAX_ERROR_STRING];
    int len = 0;
    MPI_Error_string(rc, msg, &len);
    fprintf(stderr, "reactgan: rank %d of %d: %s failed: %.*s\n", rank_, size_, what, len, msg);
    return -1;
}

int dist_init(int *argc, char ***argv, char *err, size_t errlen)
{
    if (MPI_Init(argc, argv) != MPI_SUCCESS) {
        snprintf(err, errlen, "MPI_Init failed");
        return -1;
    }
    started = 1;
    MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    char v[MPI_MAX_LIBRARY_VERSION_STRING];
    int len = 0;
    MPI_Get_library_version(v, &len);
    snprintf(library, sizeof library, "%.*s", (int)strcspn(v, ",\n"), v);
    return 0;
}

void dist_finalize(void)
{
    if (started)
        MPI_Finalize();
    started = 0;
}

int dist_rank(void) { return rank_; }
int dist_size(void) { return size_; }
const char *dist_library(void) { return library; }

/* Every rank's values gathered, then added in rank order from zero: the
 * order in which one process adds its threads' slices. */
static int ordered_sum(rg_real *grad, size_t n, double *loss, int n_loss)
{
    rg_real *g = n ? malloc(n * (size_t)size_ * sizeof *g) : NULL;
    double *l = malloc((size_t)n_loss * size_ * sizeof *l);
    int rc = -1;
    if ((n && !g) || !l) {
        fprintf(stderr, "reactgan: rank %d: out of memory for the gradients of %d ranks\n", rank_,
                size_);
        goto done;
    }
    if (n && check(MPI_Allgather(grad, (int)n, RG_MPI_REAL, g, (int)n, RG_MPI_REAL, MPI_COMM_WORLD),
                   "MPI_Allgather (gradients)") < 0)
        goto done;
    if (check(MPI_Allgather(loss, n_loss, MPI_DOUBLE, l, n_loss, MPI_DOUBLE, MPI_COMM_WORLD),
              "MPI_Allgather (losses)") < 0)
        goto done;
    for (size_t j = 0; j < n; j++) {
        rg_real s = 0;
        for (int r = 0; r < size_; r++)
            s += g[(size_t)r * n + j];
        grad[j] = s;
    }
    for (int k = 0; k < n_loss; k++) {
        double s = 0;
        for (int r = 0; r < size_; r++)
            s += l[r * n_loss + k];
        loss[k] = s;
    }
    rc = 0;
done:
    free(g);
    free(l);
    return rc;
}

int dist_reduce(void *ctx, rg_real *grad, size_t n, double *loss, int n_loss)
{
    if (size_ == 1)
        return 0;
    if (ctx && *(const int *)ctx)
        return ordered_sum(grad, n, loss, n_loss);
    if (n && check(MPI_Allreduce(MPI_IN_PLACE, grad, (int)n, RG_MPI_REAL, MPI_SUM, MPI_COMM_WORLD),
                   "MPI_Allreduce (gradients)") < 0)
        return -1;
    return check(MPI_Allreduce(MPI_IN_PLACE, loss, n_loss, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD),
                 "MPI_Allreduce (losses)");
}

void dist_abort(int status)
{
    if (started && size_ > 1)
        MPI_Abort(MPI_COMM_WORLD, status);
    exit(status);
}

#else /* one rank */

int dist_init(int *argc, char ***argv, char *err, size_t errlen)
{
    (void)argc, (void)argv, (void)err, (void)errlen;
    return 0;
}
void dist_finalize(void) {}
int dist_rank(void) { return 0; }
int dist_size(void) { return 1; }
const char *dist_library(void) { return "none (built without MPI: make mpi)"; }
int dist_reduce(void *ctx, rg_real *grad, size_t n, double *loss, int n_loss)
{
    (void)ctx, (void)grad, (void)n, (void)loss, (void)n_loss;
    return 0;
}
void dist_abort(int status) { exit(status); }

#endif
