/* metrics.c -- the /metrics numbers, kept in fixed arrays of atomics. */
#include "metrics.h"

#include <dirent.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "json_write.h"
#include "react.h"

static const char *const ep_names[EP_COUNT] = {
    "/", "/v1/react", "/v1/models", "/v1/models/{name}", "/healthz", "/metrics", "/v2",
    "/v2/health/live", "/v2/health/ready", "/v2/models/{m}", "/v2/models/{m}/ready",
    "/v2/models/{m}/infer", "/v1/stream", "/web/{file}", "/openapi.yaml", "/v1/examples",
    "/v1/examples/{skeleton}/{class}", "other",
};

/* Status codes the daemon answers with; anything else counts as "other". */
static const int statuses[] = {101, 200, 204, 400, 401, 403, 404, 405, 408, 413, 414,
                                426, 431, 500, 501, 503, 505};
#define N_STATUS (sizeof statuses / sizeof statuses[0] + 1)

static const double lat_buckets[] = {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05,
                                     0.1,    0.25,  0.5,    1,     2.5,  5,     10};
#define N_BUCKETS (sizeof lat_buckets / sizeof lat_buckets[0])

typedef struct hist {
    atomic_ullong bucket[N_BUCKETS]; /* non-cumulative; summed when rendered */
    atomic_ullong count;
    atomic_ullong sum_ns;
} hist;

/* model ids: 0 none, 1..MET_MAX_MODELS the names in order of first use,
 * MET_MAX_MODELS + 1 "other" */
#define N_MODEL (MET_MAX_MODELS + 2)
static char model_names[N_MODEL][256];
static atomic_int n_model_names; /* names 1..n are set and never change */
static pthread_mutex_t model_mu = PTHREAD_MUTEX_INITIALIZER;

static atomic_ullong requests[N_MODEL][EP_COUNT][N_STATUS];
static hist req_hist[N_MODEL][EP_COUNT], inf_hist[N_MODEL];
static double start_time; /* seconds since the epoch */
static atomic_llong inflight;
static atomic_int models;
static atomic_ullong reloads_ok, reloads_failed;

/* streaming: a frame takes microseconds, so its histogram starts lower */
static const double frame_buckets[] = {0.00005, 0.0001, 0.00025, 0.0005, 0.001, 0.0025,
                                       0.005,   0.01,   0.025,   0.05,   0.1,   0.25, 1};
#define N_FBUCKETS (sizeof frame_buckets / sizeof frame_buckets[0])
static atomic_ullong frame_bucket[N_FBUCKETS], frame_count, frame_sum_ns, stream_frames;
static atomic_llong stream_active;
static atomic_llong conns_open, inflight_bytes;
static atomic_ullong conns_closed[MET_CC_COUNT];
static const char *const cc_names[MET_CC_COUNT] = {"header_timeout", "body_timeout",
                                                    "limit", "dropped"};
static atomic_llong worker_conns[MET_MAX_WORKERS];
static atomic_int n_workers;

void met_connections(int delta)
{
    atomic_fetch_add(&conns_open, delta);
}

void met_set_workers(int n)
{
    atomic_store(&n_workers, n < MET_MAX_WORKERS ? n : MET_MAX_WORKERS);
}

void met_worker_connections(int worker, int delta)
{
    if (worker >= 0 && worker < MET_MAX_WORKERS)
        atomic_fetch_add(&worker_conns[worker], delta);
}

static void render_workers(pj_buf *b)
{
    char line[128];
    pj_buf_puts(b, "# HELP reactd_worker_connections HTTP connections open now on each "
                   "worker thread (--threads).\n"
                   "# TYPE reactd_worker_connections gauge\n");
    for (int i = 0; i < atomic_load(&n_workers); i++) {
        snprintf(line, sizeof line, "reactd_worker_connections{worker=\"%d\"} %lld\n", i,
                 (long long)atomic_load(&worker_conns[i]));
        pj_buf_puts(b, line);
    }
}

void met_conn_closed(int reason)
{
    if (reason >= 0 && reason < MET_CC_COUNT)
        atomic_fetch_add(&conns_closed[reason], 1);
}

void met_inflight_bytes(long long delta)
{
    atomic_fetch_add(&inflight_bytes, delta);
}
static atomic_ullong stream_ended[MET_SO_COUNT];
static const char *const outcome_names[MET_SO_COUNT] = {
    "none", "completed", "client_closed", "disconnected", "protocol_error",
    "idle_timeout", "frame_limit", "shutdown", "internal_error",
};

const char *met_stream_outcome_name(int outcome)
{
    return outcome >= 0 && outcome < MET_SO_COUNT ? outcome_names[outcome] : "none";
}

void met_stream_session(int delta)
{
    atomic_fetch_add(&stream_active, delta);
}

void met_stream_end(int outcome)
{
    if (outcome < 0 || outcome >= MET_SO_COUNT)
        outcome = MET_SO_NONE;
    /* counted as ended before it stops counting as active: whoever sees
     * the active gauge drop also sees the outcome */
    atomic_fetch_add(&stream_ended[outcome], 1);
    atomic_fetch_sub(&stream_active, 1);
}

void met_stream_frames(int n)
{
    atomic_fetch_add(&stream_frames, (unsigned long long)n);
}

void met_stream_frame(double s)
{
    size_t i = 0;
    while (i < N_FBUCKETS && s > frame_buckets[i])
        i++;
    if (i < N_FBUCKETS)
        atomic_fetch_add(&frame_bucket[i], 1);
    atomic_fetch_add(&frame_count, 1);
    atomic_fetch_add(&frame_sum_ns, (unsigned long long)(s * 1e9));
}

static void render_stream(pj_buf *b)
{
    char line[256];
    unsigned long long cum = 0;
    snprintf(line, sizeof line,
             "# HELP reactd_stream_sessions_active WebSocket sessions open now.\n"
             "# TYPE reactd_stream_sessions_active gauge\nreactd_stream_sessions_active %lld\n",
             (long long)atomic_load(&stream_active));
    pj_buf_puts(b, line);
    pj_buf_puts(b, "# HELP reactd_stream_sessions_total WebSocket sessions ended, by outcome.\n"
                   "# TYPE reactd_stream_sessions_total counter\n");
    for (int k = 1; k < MET_SO_COUNT; k++) {
        snprintf(line, sizeof line, "reactd_stream_sessions_total{outcome=\"%s\"} %llu\n",
                 outcome_names[k], atomic_load(&stream_ended[k]));
        pj_buf_puts(b, line);
    }
    snprintf(line, sizeof line,
             "# HELP reactd_stream_frames_total Streamed frames answered (rate(): frames per "
             "second).\n# TYPE reactd_stream_frames_total counter\nreactd_stream_frames_total %llu\n",
             atomic_load(&stream_frames));
    pj_buf_puts(b, line);
    pj_buf_puts(b, "# HELP reactd_stream_frame_duration_seconds Time from a frame's bytes read "
                   "to its answer written.\n"
                   "# TYPE reactd_stream_frame_duration_seconds histogram\n");
    for (size_t i = 0; i < N_FBUCKETS; i++) {
        cum += atomic_load(&frame_bucket[i]);
        snprintf(line, sizeof line, "reactd_stream_frame_duration_seconds_bucket{le=\"%g\"} %llu\n",
                 frame_buckets[i], cum);
        pj_buf_puts(b, line);
    }
    unsigned long long n = atomic_load(&frame_count);
    snprintf(line, sizeof line,
             "reactd_stream_frame_duration_seconds_bucket{le=\"+Inf\"} %llu\n"
             "reactd_stream_frame_duration_seconds_sum %.9f\n"
             "reactd_stream_frame_duration_seconds_count %llu\n",
             n, (double)atomic_load(&frame_sum_ns) / 1e9, n);
    pj_buf_puts(b, line);
}

int met_model_id(const char *name)
{
    if (!name || !*name)
        return 0;
    int n = atomic_load(&n_model_names);
    for (int i = 1; i <= n; i++) /* the common case: no lock */
        if (strcmp(model_names[i], name) == 0)
            return i;
    pthread_mutex_lock(&model_mu);
    n = atomic_load(&n_model_names);
    int id = MET_MAX_MODELS + 1;
    for (int i = 1; i <= n; i++)
        if (strcmp(model_names[i], name) == 0)
            id = i;
    if (id > MET_MAX_MODELS && n < MET_MAX_MODELS && strlen(name) < sizeof model_names[0]) {
        id = n + 1;
        snprintf(model_names[id], sizeof model_names[id], "%s", name);
        atomic_store(&n_model_names, id); /* published after the name is written */
    }
    pthread_mutex_unlock(&model_mu);
    return id;
}

void met_start(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    start_time = (double)ts.tv_sec + (double)ts.tv_nsec / 1e9;
}

const char *met_endpoint_name(int ep)
{
    return ep >= 0 && ep < EP_COUNT ? ep_names[ep] : "other";
}

static void observe(hist *h, double s)
{
    size_t i = 0;
    while (i < N_BUCKETS && s > lat_buckets[i])
        i++;
    if (i < N_BUCKETS)
        atomic_fetch_add(&h->bucket[i], 1);
    atomic_fetch_add(&h->count, 1);
    atomic_fetch_add(&h->sum_ns, (unsigned long long)(s * 1e9));
}

static int model_ok(int model)
{
    return model >= 0 && model < N_MODEL ? model : MET_MAX_MODELS + 1;
}

void met_request(int ep, int model, int status, double seconds)
{
    size_t k = 0;
    if (ep < 0 || ep >= EP_COUNT)
        ep = EP_OTHER;
    model = model_ok(model);
    while (k < N_STATUS - 1 && statuses[k] != status)
        k++;
    atomic_fetch_add(&requests[model][ep][k], 1);
    if (status != 101) /* a WebSocket session's life is not a request's duration */
        observe(&req_hist[model][ep], seconds);
}

void met_inference(int model, double seconds)
{
    observe(&inf_hist[model_ok(model)], seconds);
}

/* dynamic batching: requests per rg_react_batch call */
static const int batch_buckets[] = {1, 2, 4, 8, 16, 32, 64, 128, 256};
#define N_BBUCKETS (sizeof batch_buckets / sizeof batch_buckets[0])
static atomic_ullong batch_bucket[N_BBUCKETS], batch_count, batch_sum;

void met_batch(int n)
{
    size_t i = 0;
    while (i < N_BBUCKETS && n > batch_buckets[i])
        i++;
    if (i < N_BBUCKETS)
        atomic_fetch_add(&batch_bucket[i], 1);
    atomic_fetch_add(&batch_count, 1);
    atomic_fetch_add(&batch_sum, (unsigned long long)n);
}

static void render_batch(pj_buf *b)
{
    char line[160];
    unsigned long long cum = 0, n = atomic_load(&batch_count);
    if (!n)
        return;
    pj_buf_puts(b, "# HELP reactd_batch_size Requests per batched inference (--batch-max).\n"
                   "# TYPE reactd_batch_size histogram\n");
    for (size_t i = 0; i < N_BBUCKETS; i++) {
        cum += atomic_load(&batch_bucket[i]);
        snprintf(line, sizeof line, "reactd_batch_size_bucket{le=\"%d\"} %llu\n",
                 batch_buckets[i], cum);
        pj_buf_puts(b, line);
    }
    snprintf(line, sizeof line,
             "reactd_batch_size_bucket{le=\"+Inf\"} %llu\nreactd_batch_size_sum %llu\n"
             "reactd_batch_size_count %llu\n",
             n, atomic_load(&batch_sum), n);
    pj_buf_puts(b, line);
}

void met_inflight_add(int delta)
{
    atomic_fetch_add(&inflight, delta);
}

void met_set_models(int n)
{
    atomic_store(&models, n);
}

void met_reload(int ok)
{
    atomic_fetch_add(ok ? &reloads_ok : &reloads_failed, 1);
}

static void render_hist(pj_buf *b, const char *name, const char *labels, hist *h)
{
    char line[1024];
    unsigned long long cum = 0;
    for (size_t i = 0; i < N_BUCKETS; i++) {
        cum += atomic_load(&h->bucket[i]);
        snprintf(line, sizeof line, "%s_bucket{%s%sle=\"%g\"} %llu\n", name, labels,
                 *labels ? "," : "", lat_buckets[i], cum);
        pj_buf_puts(b, line);
    }
    unsigned long long n = atomic_load(&h->count);
    snprintf(line, sizeof line, "%s_bucket{%s%sle=\"+Inf\"} %llu\n", name, labels,
             *labels ? "," : "", n);
    pj_buf_puts(b, line);
    snprintf(line, sizeof line, "%s_sum%s%s%s %.9f\n%s_count%s%s%s %llu\n", name,
             *labels ? "{" : "", labels, *labels ? "}" : "",
             (double)atomic_load(&h->sum_ns) / 1e9, name, *labels ? "{" : "", labels,
             *labels ? "}" : "", n);
    pj_buf_puts(b, line);
}

/* A model id's label value, escaped for the text format (a file name may
 * hold a quote or a backslash). */
static void model_label(char *out, size_t cap, int model)
{
    const char *name = model == 0                  ? ""
                       : model <= MET_MAX_MODELS   ? model_names[model]
                                                   : "other";
    size_t o = 0;
    for (; *name && o + 3 < cap; name++) {
        if (*name == '"' || *name == '\\')
            out[o++] = '\\';
        if (*name == '\n') {
            out[o++] = '\\';
            out[o++] = 'n';
            continue;
        }
        out[o++] = *name;
    }
    out[o] = '\0';
}

/* Read one line of /proc/self/FILE's numbers; 0 when it is missing. */
static int proc_numbers(const char *path, const char *fmt, void *a, void *b)
{
    FILE *f = fopen(path, "r");
    if (!f)
        return 0;
    int n = fscanf(f, fmt, a, b);
    fclose(f);
    return n;
}

/* The standard process metrics of Prometheus' client libraries: memory from
 * /proc/self/statm, CPU from getrusage, descriptors from /proc/self/fd. */
static void render_process(pj_buf *b)
{
    char line[512];
    unsigned long vm_pages = 0, rss_pages = 0;
    long page = sysconf(_SC_PAGESIZE);
    proc_numbers("/proc/self/statm", "%lu %lu", &vm_pages, &rss_pages);
    struct rusage ru;
    double cpu = 0;
    if (getrusage(RUSAGE_SELF, &ru) == 0)
        cpu = (double)ru.ru_utime.tv_sec + (double)ru.ru_utime.tv_usec / 1e6 +
              (double)ru.ru_stime.tv_sec + (double)ru.ru_stime.tv_usec / 1e6;
    long fds = 0;
    DIR *d = opendir("/proc/self/fd");
    if (d) {
        struct dirent *e;
        while ((e = readdir(d)))
            fds += e->d_name[0] != '.';
        fds--; /* the descriptor of the listing itself */
        closedir(d);
    }
    struct rlimit rl;
    double max_fds = getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY
                         ? (double)rl.rlim_cur
                         : -1;
    snprintf(line, sizeof line,
             "# HELP process_cpu_seconds_total Total user and system CPU time spent in seconds.\n"
             "# TYPE process_cpu_seconds_total counter\nprocess_cpu_seconds_total %.6f\n"
             "# HELP process_resident_memory_bytes Resident memory size in bytes.\n"
             "# TYPE process_resident_memory_bytes gauge\nprocess_resident_memory_bytes %.0f\n"
             "# HELP process_virtual_memory_bytes Virtual memory size in bytes.\n"
             "# TYPE process_virtual_memory_bytes gauge\nprocess_virtual_memory_bytes %.0f\n",
             cpu, (double)rss_pages * (double)page, (double)vm_pages * (double)page);
    pj_buf_puts(b, line);
    snprintf(line, sizeof line,
             "# HELP process_open_fds Number of open file descriptors.\n"
             "# TYPE process_open_fds gauge\nprocess_open_fds %ld\n"
             "# HELP process_start_time_seconds Start time of the process since unix epoch in "
             "seconds.\n"
             "# TYPE process_start_time_seconds gauge\nprocess_start_time_seconds %.3f\n",
             fds, start_time);
    pj_buf_puts(b, line);
    if (max_fds >= 0) {
        snprintf(line, sizeof line,
                 "# HELP process_max_fds Maximum number of open file descriptors.\n"
                 "# TYPE process_max_fds gauge\nprocess_max_fds %.0f\n",
                 max_fds);
        pj_buf_puts(b, line);
    }
}

/* Which build answers: the version, the vector kernels in use (portable,
 * avx2, avx512: rg_kernels) and rg_real. */
static void render_build_info(pj_buf *b)
{
    const char *kernels = rg_kernels(); /* the variant in use (REACTD_KERNELS, the CPU) */
    char line[320];
    snprintf(line, sizeof line,
             "# HELP reactd_build_info The daemon's build: version, vector kernels, float "
             "type; always 1.\n"
             "# TYPE reactd_build_info gauge\n"
             "reactd_build_info{version=\"%s\",kernels=\"%s\",real=\"%s\"} 1\n",
             rg_version(), kernels, rg_real_size() == sizeof(double) ? "f64" : "f32");
    pj_buf_puts(b, line);
}

char *met_render(size_t *len)
{
    pj_buf b;
    char line[640], model[520];
    int nm = atomic_load(&n_model_names);
    pj_buf_init(&b);
    render_build_info(&b);
    pj_buf_puts(&b, "# HELP reactd_requests_total HTTP requests by endpoint, model and status.\n"
                    "# TYPE reactd_requests_total counter\n");
    for (int m = 0; m < N_MODEL; m++) {
        if (m > nm && m <= MET_MAX_MODELS)
            continue;
        model_label(model, sizeof model, m);
        for (int ep = 0; ep < EP_COUNT; ep++)
            for (size_t k = 0; k < N_STATUS; k++) {
                unsigned long long n = atomic_load(&requests[m][ep][k]);
                if (!n)
                    continue;
                char st[16];
                if (k < N_STATUS - 1)
                    snprintf(st, sizeof st, "%d", statuses[k]);
                else
                    snprintf(st, sizeof st, "other");
                snprintf(line, sizeof line,
                         "reactd_requests_total{endpoint=\"%s\",model=\"%s\",status=\"%s\"} "
                         "%llu\n",
                         ep_names[ep], model, st, n);
                pj_buf_puts(&b, line);
            }
    }
    pj_buf_puts(&b, "# HELP reactd_request_duration_seconds Time from request headers to "
                    "response completion.\n"
                    "# TYPE reactd_request_duration_seconds histogram\n");
    for (int m = 0; m < N_MODEL; m++) {
        if (m > nm && m <= MET_MAX_MODELS)
            continue;
        model_label(model, sizeof model, m);
        for (int ep = 0; ep < EP_COUNT; ep++) {
            if (!atomic_load(&req_hist[m][ep].count))
                continue;
            snprintf(line, sizeof line, "endpoint=\"%s\",model=\"%s\"", ep_names[ep], model);
            render_hist(&b, "reactd_request_duration_seconds", line, &req_hist[m][ep]);
        }
    }
    pj_buf_puts(&b, "# HELP reactd_inference_duration_seconds Time spent in rg_react, by "
                    "model.\n"
                    "# TYPE reactd_inference_duration_seconds histogram\n");
    for (int m = 1; m < N_MODEL; m++) {
        if ((m > nm && m <= MET_MAX_MODELS) || !atomic_load(&inf_hist[m].count))
            continue;
        model_label(model, sizeof model, m);
        snprintf(line, sizeof line, "model=\"%s\"", model);
        render_hist(&b, "reactd_inference_duration_seconds", line, &inf_hist[m]);
    }
    snprintf(line, sizeof line,
             "# HELP reactd_inflight_requests Requests being handled now.\n"
             "# TYPE reactd_inflight_requests gauge\nreactd_inflight_requests %lld\n",
             (long long)atomic_load(&inflight));
    pj_buf_puts(&b, line);
    snprintf(line, sizeof line,
             "# HELP reactd_models_loaded Models being served.\n"
             "# TYPE reactd_models_loaded gauge\nreactd_models_loaded %d\n",
             atomic_load(&models));
    pj_buf_puts(&b, line);
    snprintf(line, sizeof line,
             "# HELP reactd_reloads_total Model reloads (SIGHUP) by result.\n"
             "# TYPE reactd_reloads_total counter\n"
             "reactd_reloads_total{result=\"ok\"} %llu\n"
             "reactd_reloads_total{result=\"failed\"} %llu\n",
             atomic_load(&reloads_ok), atomic_load(&reloads_failed));
    pj_buf_puts(&b, line);
    snprintf(line, sizeof line,
             "# HELP reactd_connections_open HTTP connections open now.\n"
             "# TYPE reactd_connections_open gauge\nreactd_connections_open %lld\n",
             (long long)atomic_load(&conns_open));
    pj_buf_puts(&b, line);
    render_workers(&b);
    snprintf(line, sizeof line,
             "# HELP reactd_inflight_bytes Request and response bytes held now "
             "(--max-inflight-bytes).\n"
             "# TYPE reactd_inflight_bytes gauge\nreactd_inflight_bytes %lld\n",
             (long long)atomic_load(&inflight_bytes));
    pj_buf_puts(&b, line);
    pj_buf_puts(&b, "# HELP reactd_connections_closed_total Connections the daemon closed: "
                    "headers or body past their deadline, pushed out at the limit, or dropped "
                    "at once (out of descriptors or memory).\n"
                    "# TYPE reactd_connections_closed_total counter\n");
    for (int k = 0; k < MET_CC_COUNT; k++) {
        snprintf(line, sizeof line, "reactd_connections_closed_total{reason=\"%s\"} %llu\n",
                 cc_names[k], atomic_load(&conns_closed[k]));
        pj_buf_puts(&b, line);
    }
    render_batch(&b);
    render_stream(&b);
    render_process(&b);
    return pj_buf_finish(&b, len);
}
