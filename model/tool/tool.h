/* tool.h -- shared pieces of the reactgan subcommands. */
#ifndef RG_TOOL_H
#define RG_TOOL_H

#include <stddef.h>

/* Read a whole file (at most max bytes) into a malloc'd NUL-terminated
 * buffer; NULL with a message in err on failure. */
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

#endif
