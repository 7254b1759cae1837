/* dist.h -- data-parallel `reactgan train` over MPI ranks (docs/training.md).
 *
 * Built with `make mpi` (RG_MPI, mpicc, Debian's Open MPI), every rank runs
 * the same training loop on the same data, shuffling and augmentation; each
 * computes the gradient of its slice of every batch, and dist_reduce sums
 * the slices before every update, so every rank holds the same weights.
 * Rank 0 alone writes the model, the checkpoint and the curve and prints
 * progress.  Without MPI the functions describe one rank and cost nothing.
 * Prefix dist_. */
#ifndef RG_TOOL_DIST_H
#define RG_TOOL_DIST_H

#include "react.h"

#include <stddef.h>

/* MPI_Init when built with MPI (a job launched by mpirun, srun or the MPI
 * Operator; a plain start is a job of one); 0, or -1 with a message. */
int dist_init(int *argc, char ***argv, char *err, size_t errlen);
void dist_finalize(void);
int dist_rank(void);
int dist_size(void);
/* "Open MPI v4.1.4" and the like, or "none (built without MPI)". */
const char *dist_library(void);

/* The trainer's reduce hook (rg_train_opts.reduce): sums grad [n] and loss
 * [n_loss] over the ranks in place.  ctx points at an int: 0 sums with
 * MPI_Allreduce (the MPI library's order: the same from run to run for a
 * given rank count, within float rounding of one process), 1 gathers every
 * rank's values and adds them in rank order, which gives exactly what one
 * process with as many threads gives.  -1 (and a message on stderr) when
 * MPI fails. */
int dist_reduce(void *ctx, rg_real *grad, size_t n, double *loss, int n_loss);

/* Ends the whole job: every rank, with status (MPI_Abort under MPI). */
void dist_abort(int status);

#endif
