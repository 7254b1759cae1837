/* config.h -- reactd's settings: command-line flags, each with an
 * environment-variable twin (REACTD_PORT for --port; the flag wins).
 * Prefix cfg_. */
#ifndef RD_CONFIG_H
#define RD_CONFIG_H

#include <stddef.h>

/* The work threads batching may add (config.c: work_threads). */
#define WORK_THREADS_MAX 256

typedef struct cfg {
    char host[256];
    int port;           /* 0: any free port */
    int threads;        /* HTTP worker threads (MHD thread pool) */
    char models[4096];  /* directory of *.safetensors */
    char default_model[256]; /* "" : hh8 if present, else the first by name */
    char api_key[512];  /* "" : no authentication; at most CFG_KEY_MAX characters */
    size_t max_body;    /* bytes */
    int max_frames;
    int max_inflight;   /* concurrent inferences */
    int timeout;        /* seconds of connection inactivity */
    int max_connections;
    char cors_origin[2048]; /* "" : no CORS; else comma-separated origins */
    int log_format;     /* LOG_TEXT / LOG_JSON */
    int drain_timeout;  /* seconds */
    int max_sessions;   /* WebSocket sessions at once (GET /v1/stream) */
    int stream_idle_timeout; /* seconds without a frame from the client; 0: --timeout */
    int batch_max;      /* requests run as one batch at most; 1: no batching */
    int batch_delay_us; /* how long a batch's first request waits for more */
    int batch_threads;  /* batcher threads (--batch-max > 1); default: the cores */
    /* derived: the work threads that run the model routes' handlers
     * (server/work.h): --threads, and with batching enough for every
     * batcher thread's batch to fill (each request's work thread waits in
     * the batcher for its answer), --batch-max x --batch-threads */
    int work_threads;   /* at most WORK_THREADS_MAX */
    int header_timeout; /* seconds a request's headers may take in all */
    int body_timeout;   /* seconds a request's body may take in all */
    size_t max_inflight_bytes; /* request bodies and responses held at once */
    int max_coord;      /* |x|, |y|, |z| of a pose at most, in metres */
    int reuse_port;     /* SO_REUSEPORT: share the port with another process */
    int precision;      /* rg_precision of every model loaded (--precision) */
    int intra_threads;  /* threads per inference, 1 or 2 (--intra-threads) */
    char warn[600];     /* a warning for the log once it is set up ("" none) */
} cfg;

#define CFG_KEY_MAX 511

/* Fill c from defaults, then the environment, then argv.  Returns 0 to
 * run, 1 when --help was printed (exit 0), -1 on a bad setting (message on
 * stderr, exit 2). */
int cfg_parse(cfg *c, int argc, char **argv);

#endif
