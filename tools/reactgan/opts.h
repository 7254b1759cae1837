/* opts.h -- the command-line options of reactgan's subcommands: a table per
 * command, so that parsing and --help (with the defaults) come from one place. */
#ifndef RG_OPTS_H
#define RG_OPTS_H

typedef struct tool_opt {
    const char *name;  /* "--skeleton" */
    const char *alias; /* "-o", or NULL */
    const char *arg;   /* "NAME"; NULL for a switch */
    const char *def;   /* default value, or NULL */
    const char *help;
    const char *val;   /* after parsing: the value, "1" for a given switch, or def */
} tool_opt;

/* Parse argv[0..argc) against opts (terminated by a zero entry).  Prints one
 * line on stderr and returns -1 on an unknown option or a missing value;
 * returns 1 when --help was asked for (usage printed on stdout). */
int opts_parse(const char *usage, tool_opt *opts, int argc, char **argv);
const char *opts_get(const tool_opt *opts, const char *name);
/* Numbers with range checks; -1 with a message naming the option. */
int opts_int(const tool_opt *opts, const char *name, long lo, long hi, int *out);
int opts_double(const tool_opt *opts, const char *name, double lo, double hi, double *out);
int opts_u64(const tool_opt *opts, const char *name, unsigned long long *out);

#endif
