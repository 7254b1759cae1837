/* reactgan -- the command-line tool of libreact: make, inspect, train and
 * run reactive-motion models (docs/model.md). */
#include "base.h"
#include "react.h"
#include "tool.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const struct {
    const char *name;
    int (*run)(int, char **);
    const char *help;
} commands[] = {
    {"init", cmd_init, "write a randomly initialized model"},
    {"info", cmd_info, "print a model's skeleton, classes and sizes"},
    {"set", cmd_set, "change a model's inference settings (its pre-roll) without retraining"},
    {"infer", cmd_infer, "generate the reaction to a POST /v1/react request"},
    {"synth", cmd_synth, "write synthetic two-person interactions in a dataset's layout"},
    {"train", cmd_train, "train a model on a dataset"},
    {"classifier", cmd_classifier, "train or score the recognition classifier"},
    {"attention", cmd_attention, "render an attention map to a PNG"},
    {"eval", cmd_eval, "cross-validated evaluation of model sets against baselines"},
    {"bvh", cmd_bvh, "BVH motion files: import an actor, export a reaction, show the joint map"},
};

/* The exit status of each library status: one table for tool_exit and
 * --help, so that what is documented is what is returned. */
static const struct {
    rg_status st;
    int code;
    const char *what;
} exit_codes[] = {
    {RG_OK, TOOL_EXIT_OK, "done"},
    {RG_EINVAL, TOOL_EXIT_INVALID, "invalid input (a file's or a request's contents), or a "
                                   "failure of no finer kind"},
    /* no library status is a usage error: tool_exit skips this line */
    {RG_OK, TOOL_EXIT_USAGE, "usage: an unknown command or option, a missing or bad value"},
    {RG_EIO, TOOL_EXIT_IO, "a file could not be read or written"},
    {RG_ENOTFOUND, TOOL_EXIT_NOTFOUND, "no such file or directory"},
    {RG_ENOMEM, TOOL_EXIT_NOMEM, "out of memory"},
    {RG_ERANGE, TOOL_EXIT_RANGE, "over a limit (frames, a file's size)"},
    {RG_EINTERNAL, TOOL_EXIT_INTERNAL, "internal error (a bug to report)"},
};
#define N_EXIT_CODES (sizeof exit_codes / sizeof exit_codes[0])

int tool_exit(rg_status st)
{
    for (size_t i = 0; i < N_EXIT_CODES; i++)
        if (exit_codes[i].st == st && exit_codes[i].code != TOOL_EXIT_USAGE)
            return exit_codes[i].code;
    return TOOL_EXIT_INVALID;
}

void tool_print_exit_codes(FILE *f)
{
    fprintf(f, "\nexit status:\n");
    for (size_t i = 0; i < N_EXIT_CODES; i++)
        fprintf(f, "  %d  %s\n", exit_codes[i].code, exit_codes[i].what);
}

static void usage(FILE *f)
{
    fprintf(f, "usage: reactgan COMMAND [options]   (reactgan COMMAND --help for its options)\n"
               "       reactgan --version\n\n");
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        fprintf(f, "  %-11s %s\n", commands[i].name, commands[i].help);
    tool_print_exit_codes(f);
}

char *tool_read_file(const char *path, size_t max, size_t *len, char *err, size_t errlen)
{
    return tool_read_file_ex(path, max, len, NULL, err, errlen);
}

char *tool_read_file_ex(const char *path, size_t max, size_t *len, rg_status *st, char *err,
                        size_t errlen)
{
    /* "-" is stdin, read as it comes (a pipe or a socket, which /dev/stdin
     * cannot always be opened as) */
    int is_stdin = strcmp(path, "-") == 0;
    FILE *f = is_stdin ? stdin : fopen(path, "rb");
    char *buf = NULL;
    size_t cap = 0, n = 0;
    rg_status dummy;
    st = st ? st : &dummy;
    *st = RG_OK;
    if (!f) {
        *st = rg_status_of_errno(errno);
        snprintf(err, errlen, "%s: %s", path, strerror(errno));
        return NULL;
    }
    errno = 0;
    for (;;) {
        if (n + 1 >= cap) {
            size_t ncap = cap ? 2 * cap : 65536;
            char *nb = ncap > max + 1 ? NULL : realloc(buf, ncap);
            if (!nb && cap < max + 1) {
                ncap = max + 1;
                nb = realloc(buf, ncap);
            }
            if (!nb) {
                *st = ncap > max + 1 ? RG_ERANGE : RG_ENOMEM;
                if (*st == RG_ERANGE)
                    snprintf(err, errlen, "%s: larger than %zu bytes", path, max);
                else
                    snprintf(err, errlen, "%s: out of memory (%zu bytes)", path, ncap);
                goto fail;
            }
            buf = nb;
            cap = ncap;
        }
        size_t r = fread(buf + n, 1, cap - 1 - n, f);
        n += r;
        if (r == 0)
            break;
        if (n > max) {
            *st = RG_ERANGE;
            snprintf(err, errlen, "%s: larger than %zu bytes", path, max);
            goto fail;
        }
    }
    if (ferror(f)) {
        *st = RG_EIO;
        int e = errno; /* fread's, cleared before the loop: 0 if it set none */
        snprintf(err, errlen, "%s: read error%s%s%s", is_stdin ? "stdin" : path, e ? " (" : "",
                 e == EISDIR ? "a directory, not a file" : e ? strerror(e) : "", e ? ")" : "");
        goto fail;
    }
    if (!is_stdin)
        fclose(f);
    buf[n] = 0;
    *len = n;
    return buf;
fail:
    if (!is_stdin)
        fclose(f);
    free(buf);
    return NULL;
}

int tool_write_file(const char *path, const char *buf, size_t len, char *err, size_t errlen)
{
    int to_stdout = !path || strcmp(path, "-") == 0;
    FILE *f = to_stdout ? stdout : fopen(path, "wb");
    if (!f) {
        rg_status st = rg_status_of_errno(errno);
        snprintf(err, errlen, "%s: %s", path, strerror(errno));
        return st;
    }
    int bad = fwrite(buf, 1, len, f) != len;
    bad |= to_stdout ? fflush(f) != 0 : fclose(f) != 0;
    if (bad) {
        snprintf(err, errlen, "%s: write failed: %s", to_stdout ? "stdout" : path, strerror(errno));
        return RG_EIO;
    }
    return 0;
}

void tool_model_name(const char *path, char *out, size_t outlen)
{
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    size_t n = strlen(base);
    const char *ext = ".safetensors";
    if (n > strlen(ext) && strcmp(base + n - strlen(ext), ext) == 0)
        n -= strlen(ext);
    snprintf(out, outlen, "%.*s", (int)n, base);
}

int tool_parse_skip(const char *s, int *out)
{
    if (!s || strcmp(s, "none") == 0)
        return 0;
    if (strcmp(s, "actor") == 0) {
        *out |= RG_OUTPUT_ACTOR_SKIP;
        return 0;
    }
    if (strcmp(s, "actor-median3") == 0) {
        *out |= RG_OUTPUT_ACTOR_SKIP | RG_OUTPUT_SKIP_MEDIAN;
        return 0;
    }
    fprintf(stderr, "reactgan: --skip %s: expected none, actor or actor-median3\n", s);
    return -1;
}

int tool_parse_disc_input(const char *s, int *out)
{
    if (!s || strcmp(s, "pose") == 0)
        return 0;
    if (strcmp(s, "pose+velocity") == 0) {
        *out |= RG_OUTPUT_DISC_VELOCITY;
        return 0;
    }
    fprintf(stderr, "reactgan: --disc-input %s: expected pose or pose+velocity\n", s);
    return -1;
}

int tool_parse_output(const char *s, int *out)
{
    if (s && strcmp(s, "absolute") == 0)
        *out = 0;
    else if (s && strcmp(s, "residual") == 0)
        *out = 1;
    else if (s && strcmp(s, "anchored") == 0)
        *out = 2;
    else {
        fprintf(stderr, "reactgan: --output %s: expected absolute, residual or anchored\n",
                s ? s : "");
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2 || strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    /* An unusable REACTD_KERNELS is a usage error, before any command runs. */
    char kerr[256];
    if (rg_kernels_init(kerr, sizeof kerr) < 0) {
        fprintf(stderr, "reactgan: %s\n", kerr);
        return 2;
    }
    if (strcmp(argv[1], "--version") == 0) {
        printf("reactgan %s\nkernels %s\n", rg_version(), rg_kernels());
        return fflush(stdout) == 0 ? 0 : 1;
    }
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        if (strcmp(argv[1], commands[i].name) == 0)
            return commands[i].run(argc - 2, argv + 2);
    fprintf(stderr, "reactgan: unknown command %s\n", argv[1]);
    usage(stderr);
    return 2;
}
