/* tool.h -- shared pieces of the reactgan subcommands. */
#ifndef RG_TOOL_H
#define RG_TOOL_H

#include "react.h"

#include <stddef.h>
#include <stdio.h>

/* reactgan's exit statuses, one per kind of failure (reactgan --help lists
 * them, docs/architecture.md "Errors"): 0 done; 2 the command line itself
 * (an unknown option, a missing or out-of-range value), as before any work;
 * the rest are the rg_status of what failed, by tool_exit. */
enum {
    TOOL_EXIT_OK = 0,
    TOOL_EXIT_INVALID = 1,  /* RG_EINVAL: a file's or a request's contents, a model that does
                               not fit; also a failure a command reports with no finer kind */
    TOOL_EXIT_USAGE = 2,    /* the command line */
    TOOL_EXIT_IO = 3,       /* RG_EIO: a file could not be read or written */
    TOOL_EXIT_NOTFOUND = 4, /* RG_ENOTFOUND: no such file or directory */
    TOOL_EXIT_NOMEM = 5,    /* RG_ENOMEM: out of memory */
    TOOL_EXIT_RANGE = 6,    /* RG_ERANGE: over a limit (frames, a file's size) */
    TOOL_EXIT_INTERNAL = 7, /* RG_EINTERNAL: a bug to report */
};
/* The exit status for a library status (RG_OK: 0; an unknown one: 1). */
int tool_exit(rg_status st);
/* "exit status:" and one line per status, for --help. */
void tool_print_exit_codes(FILE *f);

/* Read a whole file (at most max bytes; "-" is stdin) into a malloc'd
 * NUL-terminated buffer; NULL with a message in err on failure. */
char *tool_read_file(const char *path, size_t max, size_t *len, char *err, size_t errlen);
/* The same, with the kind of a failure in *st (RG_ENOTFOUND, RG_EIO,
 * RG_ERANGE for a file over max, RG_ENOMEM). */
char *tool_read_file_ex(const char *path, size_t max, size_t *len, rg_status *st, char *err,
                        size_t errlen);
/* Write buf to path ("-" or NULL: stdout); 0, or the status of the failure
 * (RG_EIO, RG_ENOTFOUND; < 0) with a message. */
int tool_write_file(const char *path, const char *buf, size_t len, char *err, size_t errlen);
/* "dir/hh8.safetensors" -> "hh8" into out. */
void tool_model_name(const char *path, char *out, size_t outlen);

/* "absolute", "residual" or "anchored" into RG_OUTPUT_*; -1 with a message otherwise. */
int tool_parse_output(const char *s, int *out);
/* --skip "none", "actor" (RG_OUTPUT_ACTOR_SKIP ORed into *out) or
 * "actor-median3" (and RG_OUTPUT_SKIP_MEDIAN); -1 with a
 * message otherwise.  After tool_parse_output. */
int tool_parse_skip(const char *s, int *out);
/* --disc-input pose|pose+velocity: ORs RG_OUTPUT_DISC_VELOCITY into *out */
int tool_parse_disc_input(const char *s, int *out);

int cmd_init(int argc, char **argv);
int cmd_info(int argc, char **argv);
int cmd_set(int argc, char **argv);
int cmd_infer(int argc, char **argv);
int cmd_synth(int argc, char **argv);
int cmd_train(int argc, char **argv);
int cmd_classifier(int argc, char **argv);
int cmd_eval(int argc, char **argv);
int cmd_attention(int argc, char **argv);
int cmd_bvh(int argc, char **argv);

/* BVH (cmd_bvh.c, model/data/bvh.h), for `bvh` and `infer`. */
struct rg_model;
/* 1 when path ends in .bvh */
int tool_is_bvh(const char *path);
/* The skeleton's poses from a BVH file (malloc'd [*frames][J][3] metres);
 * units 0 detects them; fps > 0 resamples.  file_fps (or NULL): the file's. */
int tool_bvh_read(const char *path, const rg_skeleton *s, double units, double fps,
                  int max_frames, rg_real **poses, int *frames, double *units_used,
                  double *file_fps, char *err, size_t errlen);
/* The BVH text of poses (rg_bvh_solve, rg_bvh_write), malloc'd; *max_err
 * (or NULL) the largest distance of its positions from poses, metres. */
char *tool_bvh_text(const rg_skeleton *s, const double *bone_len, int frames,
                    const rg_real *poses, double fps, double units, int stretch, size_t *n,
                    double *max_err, char *err, size_t errlen);
/* The model's reference bone lengths (norm.bone_ref), 0 where it has none. */
void tool_model_bone_lengths(const struct rg_model *m, double *len);

#endif
