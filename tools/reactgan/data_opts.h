/* data_opts.h -- the dataset options of the commands that read one (train,
 * classifier train, classifier eval): one table, spliced into each
 * command's option table, and the one function that loads what they name,
 * so that the names, defaults, help and meaning agree everywhere. */
#ifndef RG_DATA_OPTS_H
#define RG_DATA_OPTS_H

#include "data.h"
#include "opts.h"

#include <stddef.h>

/* The entries of tool_opt for --data, --format and --actor-travel, in a
 * command's table:  tool_opt o[] = {TOOL_DATA_OPTS, {"--out", ...}, {0}}; */
#define TOOL_DATA_OPTS                                                                  \
    {"--data", NULL, "DIR", NULL, "dataset directory", NULL},                           \
    {"--format", NULL, "hh|sbu", "hh", "dataset layout", NULL},                         \
    {"--actor-travel", NULL, NULL, NULL, "SBU: the person who travels farther is A", NULL}

/* The training-set transforms of train and classifier train. */
#define TOOL_AUGMENT_OPT                                                                \
    {"--augment", NULL, "LIST", "none",                                                 \
     "re-draw the training windows every epoch: swap,mirror,warp,noise,amp,shift,scale (or none)", NULL}

/* Load the dataset the options of TOOL_DATA_OPTS name into *ds: 0, or the
 * status of what failed with a message in err ("--data DIR is required"
 * is RG_EINVAL). */
int tool_data_load(const tool_opt *o, rg_dataset *ds, char *err, size_t errlen);

#endif
