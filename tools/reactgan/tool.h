/* tool.h -- shared pieces of the reactgan subcommands. */
#ifndef RG_TOOL_H
#define RG_TOOL_H

#include <stddef.h>

/* Read a whole file (at most max bytes; "-" is stdin) into a malloc'd
 * NUL-terminated buffer; NULL with a message in err on failure. */
char *tool_read_file(const char *path, size_t max, size_t *len, char *err, size_t errlen);
/* Write buf to path ("-" or NULL: stdout); -1 with a message on failure. */
int tool_write_file(const char *path, const char *buf, size_t len, char *err, size_t errlen);
/* "dir/hh8.safetensors" -> "hh8" into out. */
void tool_model_name(const char *path, char *out, size_t outlen);

/* "absolute", "residual" or "anchored" into RG_OUTPUT_*; -1 with a message otherwise. */
int tool_parse_output(const char *s, int *out);

int cmd_init(int argc, char **argv);
int cmd_info(int argc, char **argv);
int cmd_infer(int argc, char **argv);
int cmd_synth(int argc, char **argv);
int cmd_train(int argc, char **argv);
int cmd_classifier(int argc, char **argv);
int cmd_eval(int argc, char **argv);
int cmd_attention(int argc, char **argv);
int cmd_bvh(int argc, char **argv);

/* BVH (cmd_bvh.c, model/bvh.h), for `bvh` and `infer`. */
#include "react.h"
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
