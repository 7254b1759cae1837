/* data_opts.c -- the loader of the shared dataset options (data_opts.h). */
#include "data_opts.h"

#include <stdio.h>

int tool_data_load(const tool_opt *o, rg_dataset *ds, char *err, size_t errlen)
{
    rg_data_opts dopt = {0};
    if (opts_get(o, "--actor-travel"))
        dopt.actor_rule = RG_ACTOR_TRAVEL;
    if (!opts_get(o, "--data")) {
        snprintf(err, errlen, "--data DIR is required");
        return RG_EINVAL;
    }
    return rg_data_load(opts_get(o, "--data"), opts_get(o, "--format"), &dopt, ds, err, errlen);
}
