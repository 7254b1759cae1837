/* opts.c -- table-driven option parsing for reactgan. */
#include "opts.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void print_usage(const char *usage, const tool_opt *opts)
{
    printf("%s\n\noptions:\n", usage);
    for (const tool_opt *o = opts; o->name; o++) {
        char left[64];
        snprintf(left, sizeof left, "%s%s%s%s%s", o->alias ? o->alias : "", o->alias ? ", " : "",
                 o->name, o->arg ? " " : "", o->arg ? o->arg : "");
        /* a long left column gets a line of its own, so that the help
         * text always starts in the same column */
        if (strlen(left) > 28)
            printf("  %s\n  %-28s %s", left, "", o->help);
        else
            printf("  %-28s %s", left, o->help);
        if (o->def)
            printf(" (default: %s)", o->def);
        printf("\n");
    }
}

int opts_parse(const char *usage, tool_opt *opts, int argc, char **argv)
{
    for (tool_opt *o = opts; o->name; o++)
        o->val = o->def;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            print_usage(usage, opts);
            return 1;
        }
        tool_opt *o = opts;
        for (; o->name; o++)
            if (strcmp(a, o->name) == 0 || (o->alias && strcmp(a, o->alias) == 0))
                break;
        if (!o->name) {
            fprintf(stderr, "reactgan: unknown option %s (see --help)\n", a);
            return -1;
        }
        if (!o->arg) {
            o->val = "1";
            continue;
        }
        if (i + 1 >= argc) {
            fprintf(stderr, "reactgan: %s needs a value (%s)\n", o->name, o->arg);
            return -1;
        }
        o->val = argv[++i];
    }
    return 0;
}

const char *opts_get(const tool_opt *opts, const char *name)
{
    for (const tool_opt *o = opts; o->name; o++)
        if (strcmp(o->name, name) == 0)
            return o->val;
    return NULL;
}

int opts_int(const tool_opt *opts, const char *name, long lo, long hi, int *out)
{
    const char *v = opts_get(opts, name);
    char *end;
    if (!v) {
        fprintf(stderr, "reactgan: %s is required\n", name);
        return -1;
    }
    errno = 0;
    long x = strtol(v, &end, 10);
    if (errno || end == v || *end || x < lo || x > hi) {
        fprintf(stderr, "reactgan: %s %s: expected an integer in %ld..%ld\n", name, v, lo, hi);
        return -1;
    }
    *out = (int)x;
    return 0;
}

int opts_double(const tool_opt *opts, const char *name, double lo, double hi, double *out)
{
    const char *v = opts_get(opts, name);
    char *end;
    if (!v) {
        fprintf(stderr, "reactgan: %s is required\n", name);
        return -1;
    }
    errno = 0;
    double x = strtod(v, &end);
    if (errno || end == v || *end || !isfinite(x) || x < lo || x > hi) {
        fprintf(stderr, "reactgan: %s %s: expected a number in [%g, %g]\n", name, v, lo, hi);
        return -1;
    }
    *out = x;
    return 0;
}

int opts_u64(const tool_opt *opts, const char *name, unsigned long long *out)
{
    const char *v = opts_get(opts, name);
    char *end;
    if (!v) {
        fprintf(stderr, "reactgan: %s is required\n", name);
        return -1;
    }
    errno = 0;
    unsigned long long x = strtoull(v, &end, 10);
    if (errno || end == v || *end || v[0] == '-') {
        fprintf(stderr, "reactgan: %s %s: expected a non-negative integer\n", name, v);
        return -1;
    }
    *out = x;
    return 0;
}
