/* cmd_synth.c -- reactgan synth: synthetic two-person interactions written
 * as a dataset (model/infer/synth.c), in the layout of the real one so that
 * they go through the same loaders. */
#include "opts.h"
#include "synth.h"
#include "tool.h"

#include <stdio.h>

int cmd_synth(int argc, char **argv)
{
    tool_opt o[] = {
        {"--skeleton", NULL, "NAME", "hh8", "hh8 (hh layout) or sbu15 (SBU layout)", NULL},
        {"--out", "-o", "DIR", NULL, "the dataset directory to write", NULL},
        {"--per-class", NULL, "N", "10", "recordings per class", NULL},
        {"--seed", NULL, "S", "1", "random seed", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan synth --skeleton hh8|sbu15 --out DIR [--per-class N] "
                        "[--seed S]",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    int per;
    unsigned long long seed;
    const char *dir = opts_get(o, "--out");
    if (!dir) {
        fprintf(stderr, "reactgan: --out DIR is required\n");
        return 2;
    }
    if (opts_int(o, "--per-class", 1, 10000, &per) || opts_u64(o, "--seed", &seed))
        return 2;
    char err[512];
    int st = rg_synth_write(opts_get(o, "--skeleton"), dir, per, seed, err, sizeof err);
    if (st < 0) {
        fprintf(stderr, "reactgan: %s\n", err);
        return tool_exit((rg_status)st);
    }
    fprintf(stderr, "reactgan: wrote %d recordings per class to %s\n", per, dir);
    return 0;
}
