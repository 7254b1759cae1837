/* metrics.h -- Prometheus counters, gauges and histograms of the daemon.
 * Prefix met_.  Lock-free (C11 atomics): updated from every HTTP thread. */
#ifndef RD_METRICS_H
#define RD_METRICS_H

#include <stddef.h>

/* The endpoints requests are counted by: route patterns, not raw paths, so
 * a client cannot grow the label set. */
enum {
    EP_ROOT, EP_V1_REACT, EP_V1_MODELS, EP_V1_MODEL, EP_HEALTHZ, EP_METRICS, EP_V2,
    EP_V2_LIVE, EP_V2_READY, EP_V2_MODEL, EP_V2_MODEL_READY, EP_V2_INFER, EP_V1_STREAM,
    EP_WEB, EP_OPENAPI, EP_V1_EXAMPLES, EP_V1_EXAMPLE,
    EP_OTHER, EP_COUNT /* EP_OTHER: a path no route has */
};

/* The "model" label: an id per model name the registry loaded (never a
 * name a client sent, so clients cannot grow the label set), 0 for none
 * (model=""), the first MET_MAX_MODELS names, later ones "other". */
#define MET_MAX_MODELS 64
int met_model_id(const char *name);

/* When the process started (process_start_time_seconds): call first thing. */
void met_start(void);

const char *met_endpoint_name(int ep);
void met_request(int ep, int model, int status, double seconds);
void met_inference(int model, double seconds);
void met_batch(int n); /* a batch of n requests ran (--batch-max > 1) */
void met_inflight_add(int delta); /* requests being handled */
void met_set_models(int n);
void met_reload(int ok);
/* WebSocket sessions (stream.c): how each one ended. */
enum {
    MET_SO_NONE, MET_SO_COMPLETED, MET_SO_CLIENT_CLOSED, MET_SO_DISCONNECTED, MET_SO_PROTOCOL,
    MET_SO_IDLE, MET_SO_FRAME_LIMIT, MET_SO_SHUTDOWN, MET_SO_ERROR, MET_SO_COUNT
};
const char *met_stream_outcome_name(int outcome);
void met_stream_session(int delta);   /* a session starts (+1) */
void met_stream_end(int outcome);     /* a session ended: the gauge -1, the outcome +1 */
void met_stream_frames(int n);        /* frames answered */
void met_stream_frame(double seconds); /* one frame: bytes in to answer out */

/* Connections (guard.c): open now, and those the daemon closed itself
 * ("dropped": accepted and closed at once, spread.c). */
enum { MET_CC_HEADER_TIMEOUT, MET_CC_BODY_TIMEOUT, MET_CC_LIMIT, MET_CC_DROPPED, MET_CC_COUNT };
void met_connections(int delta);
/* Connections open now on each HTTP worker (spread.c); the first
 * MET_MAX_WORKERS workers are shown. */
#define MET_MAX_WORKERS 256
void met_set_workers(int n);
void met_worker_connections(int worker, int delta);
void met_conn_closed(int reason);
/* Request and response bytes held now (the --max-inflight-bytes budget). */
void met_inflight_bytes(long long delta);

/* The /metrics text, malloc'd; NULL on allocation failure. */
char *met_render(size_t *len);

#endif
