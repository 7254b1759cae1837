/* config.c -- flags, environment twins and --help, in the llama.cpp-server
 * style: one table drives the defaults, parsing, the environment and the
 * help text, so none of them can disagree with another.  A default is the
 * text a flag would be given, parsed by the same set() as the flag (--help
 * prints that text); the few that depend on other settings (--max-inflight
 * is 2 x --threads) have none, and a note of how they are computed. */
#include "config.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "log.h"
#include "react.h"

enum { T_STR, T_INT, T_SIZE, T_LOGFMT, T_KEY, T_KEYFILE, T_BOOL, T_PRECISION };

typedef struct opt {
    const char *flag, *env, *arg;
    const char *def;  /* the default as a flag's value; NULL: computed after parsing */
    const char *note; /* --help's default when def is NULL, or a note after def */
    const char *help;
    int type;
    size_t off, cap; /* T_STR: buffer size; T_INT: upper bound */
    long min;
} opt;

#define STR(f, cap_) offsetof(cfg, f), cap_
static const opt opts[] = {
    {"--host", "REACTD_HOST", "ADDR", "127.0.0.1", NULL, "address to listen on (IPv4 or IPv6)",
     T_STR, STR(host, sizeof ((cfg *)0)->host), 0},
    {"--port", "REACTD_PORT", "N", "8080", NULL, "port; 0 picks a free one (printed at startup)",
     T_INT, offsetof(cfg, port), 65535, 0},
    {"--threads", "REACTD_THREADS", "N", "2", NULL, "HTTP worker threads, and as many work threads that run the inferences (a probe is never queued behind one; with --batch-max, --batch-max x --batch-threads of them if more, up to 256)",
     T_INT, offsetof(cfg, threads), WORK_THREADS_MAX, 1},
    {"--models", "REACTD_MODELS", "DIR", "model/weights", NULL, "directory of *.safetensors models",
     T_STR, STR(models, sizeof ((cfg *)0)->models), 0},
    {"--default-model", "REACTD_DEFAULT_MODEL", "NAME", NULL, "hh8 or the first",
     "model used when a request names none", T_STR,
     STR(default_model, sizeof ((cfg *)0)->default_model), 0},
    {"--api-key", "REACTD_API_KEY", "KEY", NULL, "none",
     "require \"Authorization: Bearer KEY\" (health endpoints exempt; 1-511 characters)",
     T_KEY, STR(api_key, sizeof ((cfg *)0)->api_key), 0},
    {"--api-key-file", "REACTD_API_KEY_FILE", "FILE", NULL, "none",
     "the API key is FILE's first line (a warning when others may read FILE)", T_KEYFILE,
     STR(api_key, sizeof ((cfg *)0)->api_key), 0},
    {"--max-body", "REACTD_MAX_BODY", "BYTES", "8388608", "(8 MiB)",
     "largest request body (413 above)", T_SIZE, offsetof(cfg, max_body), 0, 1},
    {"--max-frames", "REACTD_MAX_FRAMES", "N", "1024", NULL, "longest actor sequence (413 above)",
     T_INT, offsetof(cfg, max_frames), 1 << 16, 1},
    {"--max-inflight", "REACTD_MAX_INFLIGHT", "N", NULL, "--max-connections",
     "inferences running or waiting for a work thread; more get 503 at once", T_INT, offsetof(cfg, max_inflight), 4096, 1},
    {"--timeout", "REACTD_TIMEOUT", "SECONDS", "30", NULL, "idle timeout of a connection", T_INT,
     offsetof(cfg, timeout), 86400, 1},
    {"--header-timeout", "REACTD_HEADER_TIMEOUT", "SECONDS", "10", NULL,
     "a request's headers must be in within this time (408 after)", T_INT,
     offsetof(cfg, header_timeout), 86400, 1},
    {"--body-timeout", "REACTD_BODY_TIMEOUT", "SECONDS", "60", NULL,
     "a request's body must be in within this time of its headers (408 after)", T_INT,
     offsetof(cfg, body_timeout), 86400, 1},
    {"--max-connections", "REACTD_MAX_CONNECTIONS", "N", "256", NULL,
     "open connections at most (the slowest are closed for new ones; a few more for "
     "health probes)",
     T_INT, offsetof(cfg, max_connections), 65536, 1},
    {"--max-inflight-bytes", "REACTD_MAX_INFLIGHT_BYTES", "BYTES", NULL, "8 x --max-body",
     "request bodies and responses held in memory at once (503 above)", T_SIZE,
     offsetof(cfg, max_inflight_bytes), 0, 1},
    {"--max-coord", "REACTD_MAX_COORD", "METRES", "10000", NULL,
     "largest |x|, |y|, |z| of a pose coordinate (400 above)", T_INT, offsetof(cfg, max_coord),
     1000000, 1},
    {"--reuse-port", "REACTD_REUSE_PORT", "[0|1]", "0", NULL,
     "share the port with other processes that set it too (SO_REUSEPORT; zero-downtime "
     "restarts); off: a port in use is an error",
     T_BOOL, offsetof(cfg, reuse_port), 0, 0},
    {"--cors-origin", "REACTD_CORS_ORIGIN", "LIST", NULL, "off",
     "comma-separated origins allowed by CORS", T_STR,
     STR(cors_origin, sizeof ((cfg *)0)->cors_origin), 0},
    {"--precision", "REACTD_PRECISION", "f32|bf16|int8", "f32", NULL,
     "weights of the per-step products: bf16 or int8 (per-row scales) copies of the "
     "decoder's (docs/performance.md)",
     T_PRECISION, offsetof(cfg, precision), 0, 0},
    {"--intra-threads", "REACTD_INTRA_THREADS", "1|2", "1", NULL,
     "threads per inference: 2 splits each sequence's steps over a helper thread per "
     "workspace, for latency (same answers; docs/performance.md, step 4)",
     T_INT, offsetof(cfg, intra_threads), 2, 1},
    {"--log-format", "REACTD_LOG_FORMAT", "text|json", "text", NULL, "stderr log format", T_LOGFMT,
     offsetof(cfg, log_format), 0, 0},
    {"--drain-timeout", "REACTD_DRAIN_TIMEOUT", "SECONDS", "10", NULL,
     "on SIGTERM, how long requests in flight may take to finish", T_INT,
     offsetof(cfg, drain_timeout), 3600, 0},
    {"--max-sessions", "REACTD_MAX_SESSIONS", "N", "64", NULL,
     "WebSocket sessions (GET /v1/stream) at once; more get 503", T_INT,
     offsetof(cfg, max_sessions), 65536, 1},
    {"--stream-idle-timeout", "REACTD_STREAM_IDLE_TIMEOUT", "SECONDS", NULL, "--timeout",
     "a WebSocket session with no frame for this long is closed (1008)", T_INT,
     offsetof(cfg, stream_idle_timeout), 86400, 0},
    {"--batch-max", "REACTD_BATCH_MAX", "N", "1", "(off)",
     "run up to N requests of one model and length as one batch",
     T_INT,
     offsetof(cfg, batch_max), 256, 1},
    {"--batch-delay-us", "REACTD_BATCH_DELAY_US", "US", "2000", NULL,
     "with --batch-max > 1, how long a batch's first request waits for more", T_INT,
     offsetof(cfg, batch_delay_us), 1000000, 0},
    {"--batch-threads", "REACTD_BATCH_THREADS", "N", NULL, "the number of cores",
     "with --batch-max > 1, threads that run the batches (the work threads only wait)", T_INT,
     offsetof(cfg, batch_threads), 256, 1},
};
#define N_OPTS (sizeof opts / sizeof opts[0])

static void help(void)
{
    printf("usage: reactd [options]\n\n"
           "The HTTP/JSON reaction service (docs/api.md).  Every flag has an environment\n"
           "variable twin; the flag wins.  SIGHUP reloads the models; SIGTERM drains.\n\n");
    for (size_t i = 0; i < N_OPTS; i++) {
        const opt *o = &opts[i];
        char left[64];
        snprintf(left, sizeof left, "%s %s", o->flag, o->arg);
        printf("  %-30s %s\n  %-30s env %s, default %s%s%s\n", left, o->help, "", o->env,
               o->def ? o->def : "", o->def && o->note ? " " : "", o->note ? o->note : "");
    }
    printf("  %-30s this text\n  %-30s the version\n", "--help, -h", "--version");
}

/* An API key from --api-key or --api-key-file: the same rules for both.
 * from names where it came from in the message. */
static int check_key(const char *key, size_t n, const char *from)
{
    if (n == 0) {
        fprintf(stderr, "reactd: %s: the key is empty\n", from);
        return -1;
    }
    if (n > CFG_KEY_MAX) {
        fprintf(stderr, "reactd: %s: the key is longer than the limit of %d characters\n", from,
                CFG_KEY_MAX);
        return -1;
    }
    for (size_t i = 0; i < n; i++) {
        unsigned char ch = (unsigned char)key[i];
        if (ch < 0x20 || ch == 0x7f) {
            fprintf(stderr, "reactd: %s: the key has a control character at %zu (no header "
                            "can carry it)\n", from, i);
            return -1;
        }
    }
    if (key[0] == ' ' || key[n - 1] == ' ') {
        fprintf(stderr, "reactd: %s: the key starts or ends with a space (HTTP drops it)\n",
                from);
        return -1;
    }
    return 0;
}

/* Read a key file: its first line, without trailing whitespace.  At most
 * CFG_KEY_MAX + 2 bytes are read: a longer line is refused, not cut. */
static int read_key_file(cfg *c, const char *path, const char *from, char *out)
{
    char buf[CFG_KEY_MAX + 3], name[300];
    struct stat sb;
    snprintf(name, sizeof name, "%s %s", from, path);
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "reactd: %s: %s\n", name, strerror(errno));
        return -1;
    }
    if (fstat(fileno(f), &sb) != 0 || !S_ISREG(sb.st_mode)) {
        fprintf(stderr, "reactd: %s: %s\n", name,
                errno && !S_ISREG(sb.st_mode) ? "not a regular file" : strerror(errno));
        fclose(f);
        return -1;
    }
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    int rerr = ferror(f);
    fclose(f);
    if (rerr) {
        fprintf(stderr, "reactd: %s: read failed\n", name);
        return -1;
    }
    buf[n] = '\0';
    char *nl = memchr(buf, '\n', n);
    size_t len = nl ? (size_t)(nl - buf) : n;
    while (len > 0 && (buf[len - 1] == '\r' || buf[len - 1] == ' ' || buf[len - 1] == '\t'))
        len--;
    if (check_key(buf, len, name) < 0)
        return -1;
    memcpy(out, buf, len);
    out[len] = '\0';
    if (sb.st_mode & 077)
        snprintf(c->warn, sizeof c->warn,
                 "%s: group or others may read the API key (mode %04o); chmod 600 it", name,
                 (unsigned)(sb.st_mode & 07777));
    else
        c->warn[0] = '\0';
    return 0;
}

static int set(cfg *c, const opt *o, const char *v, const char *from)
{
    char *p = (char *)c + o->off, *end;
    switch (o->type) {
    case T_STR:
        if (strlen(v) >= o->cap) {
            fprintf(stderr, "reactd: %s: too long\n", from);
            return -1;
        }
        memcpy(p, v, strlen(v) + 1);
        return 0;
    case T_KEY:
        if (check_key(v, strlen(v), from) < 0)
            return -1;
        memcpy(p, v, strlen(v) + 1);
        c->warn[0] = '\0'; /* a key file's warning is about a key no longer used */
        return 0;
    case T_KEYFILE:
        return read_key_file(c, v, from, p);
    case T_BOOL:
        if (!strcmp(v, "1") || !strcmp(v, "true") || !strcmp(v, "yes") || !strcmp(v, "on"))
            *(int *)p = 1;
        else if (!strcmp(v, "0") || !strcmp(v, "false") || !strcmp(v, "no") || !strcmp(v, "off"))
            *(int *)p = 0;
        else {
            fprintf(stderr, "reactd: %s: expected 0 or 1, got \"%s\"\n", from, v);
            return -1;
        }
        return 0;
    case T_PRECISION: {
        rg_precision pr;
        char why[128];
        if (rg_precision_parse(v, &pr, why, sizeof why) < 0) {
            fprintf(stderr, "reactd: %s: %s\n", from, why);
            return -1;
        }
        *(int *)p = (int)pr;
        return 0;
    }
    case T_LOGFMT:
        if (strcmp(v, "text") == 0)
            *(int *)p = LOG_TEXT;
        else if (strcmp(v, "json") == 0)
            *(int *)p = LOG_JSON;
        else {
            fprintf(stderr, "reactd: %s: expected text or json, got \"%s\"\n", from, v);
            return -1;
        }
        return 0;
    case T_INT: {
        errno = 0;
        long n = strtol(v, &end, 10);
        if (errno || end == v || *end || n < o->min || n > (long)o->cap) {
            fprintf(stderr, "reactd: %s: expected an integer in [%ld, %zu], got \"%s\"\n", from,
                    o->min, o->cap, v);
            return -1;
        }
        *(int *)p = (int)n;
        return 0;
    }
    case T_SIZE: {
        errno = 0;
        unsigned long long n = strtoull(v, &end, 10);
        if (errno || end == v || *end || v[0] == '-' || n < 1 || n > (1ull << 32)) {
            fprintf(stderr, "reactd: %s: expected a byte count in [1, 4 GiB], got \"%s\"\n",
                    from, v);
            return -1;
        }
        *(size_t *)p = (size_t)n;
        return 0;
    }
    }
    return -1;
}

int cfg_parse(cfg *c, int argc, char **argv)
{
    /* The defaults of the table, as if each were given as its flag; the
     * computed ones stay 0 (or "") until everything else is known. */
    memset(c, 0, sizeof *c);
    for (size_t k = 0; k < N_OPTS; k++)
        if (opts[k].def && set(c, &opts[k], opts[k].def, opts[k].flag) < 0)
            return -1; /* a default its own flag refuses: a bug in the table */

    for (int i = 1; i < argc; i++)
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            help();
            return 1;
        } else if (strcmp(argv[i], "--version") == 0) {
            char kerr[256];
            if (rg_kernels_init(kerr, sizeof kerr) < 0) {
                fprintf(stderr, "reactd: %s\n", kerr);
                return -1;
            }
            return printf("reactd %s\nkernels %s\n", rg_version(), rg_kernels()) > 0 ? 1 : -1;
        }
    /* The environment first, so that flags override it.  --api-key and
     * --api-key-file write the same field; the file comes second. */
    for (size_t k = 0; k < N_OPTS; k++) {
        const char *v = getenv(opts[k].env);
        if (v && *v && set(c, &opts[k], v, opts[k].env) < 0)
            return -1;
    }
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = NULL, *eq = strchr(a, '=');
        size_t k, n = eq ? (size_t)(eq - a) : strlen(a);
        for (k = 0; k < N_OPTS; k++)
            if (strlen(opts[k].flag) == n && strncmp(opts[k].flag, a, n) == 0)
                break;
        if (k == N_OPTS) {
            fprintf(stderr, "reactd: unknown option \"%s\" (see --help)\n", a);
            return -1;
        }
        if (eq)
            v = eq + 1;
        else if (opts[k].type == T_BOOL) /* --reuse-port alone: on */
            v = "1";
        else if (i + 1 < argc)
            v = argv[++i];
        else {
            fprintf(stderr, "reactd: %s needs a value\n", opts[k].flag);
            return -1;
        }
        if (set(c, &opts[k], v, opts[k].flag) < 0)
            return -1;
    }
    if (c->batch_threads == 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        c->batch_threads = n < 1 ? 1 : n > 256 ? 256 : (int)n;
    }
    /* each waits on a condition variable when batching, but a thread is
     * still a stack: at most WORK_THREADS_MAX, whatever the product */
    c->work_threads = c->threads;
    if (c->batch_max > 1 && c->batch_max * c->batch_threads > c->work_threads)
        c->work_threads = c->batch_max * c->batch_threads;
    if (c->work_threads > WORK_THREADS_MAX) /* never below --threads: its own limit is 256 too */
        c->work_threads = WORK_THREADS_MAX;
    /* by default every open connection's request may wait for a work
     * thread, as it waited for its HTTP thread before the pool; a lower
     * --max-inflight refuses the rest at once */
    if (c->max_inflight == 0)
        c->max_inflight = c->max_connections;
    if (c->max_inflight_bytes == 0)
        c->max_inflight_bytes = 8 * c->max_body;
    if (c->max_inflight_bytes < c->max_body) {
        fprintf(stderr, "reactd: --max-inflight-bytes %zu is less than --max-body %zu: no body "
                        "that large could ever be taken\n", c->max_inflight_bytes, c->max_body);
        return -1;
    }
    return 0;
}
