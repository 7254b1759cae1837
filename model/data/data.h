/* data.h -- the interaction datasets (hh, SBU) and the synthetic data generator.
 *
 * Every loader converts to metres with y up (docs/model.md §2) and splits each
 * recording into character A (the actor) and character B (the reactor).  The
 * on-disk formats are those of docs/data.md; the generator writes
 * the same formats, so synthetic data goes through the very code real data
 * does.
 *
 * Functions that can fail return 0 on success and -1 with a one-line message
 * in err (when err is not NULL and errlen > 0).  A message about a file names
 * the file and, where there is one, the line: "path:line: what is wrong". */
#ifndef RG_DATA_H
#define RG_DATA_H

#include "react.h"

#include <stddef.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* rg_sequence (one interaction, A and B) is public: react.h. */

typedef struct rg_dataset {
    char skeleton[16]; /* "hh8" or "sbu15" */
    int n_classes;
    char classes[32][48];
    double fps;
    int n;
    rg_sequence *seq;
} rg_dataset;

typedef struct rg_data_opts {
    int actor_rule;              /* SBU: 0 = person 1 is A (default), 1 = the person whose
                                    joints travel farther is A */
    int include_approach_depart; /* SBU: 0 (default) leaves the classes approaching and
                                    departing out, as the paper does */
} rg_data_opts;

enum { RG_ACTOR_PERSON1 = 0, RG_ACTOR_TRAVEL = 1 };

/* Load a dataset directory.  format is "hh" (annotation.txt and the
 * <class>/pair_<P>_rec_<R>_user_<U>.txt files) or "sbu" (the
 * sXXsYY/<CC>/<NNN>/skeleton_pos.txt tree).  opts may be NULL (defaults).
 * On failure *out is left empty (safe to rg_dataset_free). */
int rg_data_load(const char *dir, const char *format, const rg_data_opts *opts, rg_dataset *out,
                 char *err, size_t errlen);
void rg_dataset_free(rg_dataset *d);

/* One SBU skeleton_pos.txt file on its own: class and fold unknown, so
 * label = -1 and subject = 0.  opts may be NULL. */
int rg_data_load_sbu_file(const char *path, const rg_data_opts *opts, rg_sequence *out, char *err,
                          size_t errlen);

/* The fold (1..5) of an SBU participant set such as "s01s02"; 0 when the set
 * is not in the official split. */
int rg_sbu_fold(const char *set);

/* Sum over frames and joints of how far each joint moved, in metres: the
 * measure of actor_rule RG_ACTOR_TRAVEL. */
double rg_data_travel(const rg_real *p, int frames, int joints);

/* The synthetic generator (model/infer/synth.c) is in libreact, not here:
 * rg_synth_sequence and rg_sequence_free in react.h, rg_synth_write (the
 * same recordings written in these formats) in synth.h. */

/* ---- shared by the loaders (data.c); not part of the public API -------- */

#define RG_DATA_MAX_LINE 65536     /* bytes in one line, newline included */
#define RG_DATA_MAX_LINES 1000000  /* lines in one file */
#define RG_DATA_MAX_SEQUENCES 100000

/* A line reader with a bounded buffer that counts lines for messages. */
typedef struct rg_lines {
    FILE *f;
    const char *path;
    long line; /* number of the line last read, from 1 */
    char *buf; /* RG_DATA_MAX_LINE bytes */
} rg_lines;

int rg_lines_open(rg_lines *r, const char *path, char *err, size_t errlen);
/* 1 with the line in r->buf (no line terminator), 0 at the end, -1 on error. */
int rg_lines_next(rg_lines *r, char *err, size_t errlen);
void rg_lines_close(rg_lines *r);
int rg_blank(const char *s);
/* rg_lines_next for a file of frames: blank lines may end the file but not
 * stand between frames ("path:N: empty line inside the frames").  *blank
 * (0 at the start) keeps the first blank line seen. */
int rg_lines_next_frame(rg_lines *r, long *blank, char *err, size_t errlen);

/* Parse the numbers of one line, separated by white space (comma = 0) or by
 * commas (comma = 1), into v[0..max-1]; *n gets the count.  More than max
 * values, a value that is not a number or not finite: -1 with a message that
 * names path and line. */
int rg_parse_numbers(const rg_lines *r, int comma, double *v, int max, int *n, char *err,
                     size_t errlen);

/* Make room for need elements of size elem in *p (capacity *cap), growing
 * geometrically. */
int rg_grow(void **p, size_t *cap, size_t need, size_t elem);

/* Append an empty sequence to d and return it; NULL when out of room. */
rg_sequence *rg_dataset_push(rg_dataset *d, char *err, size_t errlen);

int rg_data_load_hh(const char *dir, rg_dataset *out, char *err, size_t errlen);
int rg_data_load_sbu(const char *dir, const rg_data_opts *opts, rg_dataset *out, char *err,
                     size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
