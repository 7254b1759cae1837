/* routes_web.c -- the web viewer and the synthetic examples it plays:
 *
 *   GET /                              clients/web/index.html
 *   GET /web/{file}                    clients/web/{file} (viewer.js, viewer.css)
 *   GET /openapi.yaml                  proto/openapi.yaml, the API's schema
 *   GET /v1/examples                   the example list
 *   GET /v1/examples/{skeleton}/{class}  a ready-to-POST /v1/react body
 *
 * The viewer's files are compiled into the daemon: the Makefile runs
 * clients/web/embed.sh, which turns them into C arrays (web_names,
 * web_data, web_lens, web_count in $(B)/gen/web_assets.c).  So the binary
 * is self-contained (it serves the viewer from any working directory, in a
 * container with nothing but the binary and the models), and no request
 * path ever reaches the file system: only the embedded names are served.
 *
 * Examples are made by rg_synth_sequence (model/core/react.h) with a fixed seed,
 * so the same daemon build always answers the same bytes, and no real data
 * is ever served.  Query parameters of the example body: model=NAME picks
 * the model (default: the default model when its skeleton matches, else
 * the first of that skeleton by name), frames=N keeps the first N frames
 * (never more than the model's --max-frames). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <microhttpd.h>

#include "metrics.h"
#include "react.h"
#include "routes.h"

#define EXAMPLE_SEED 7ULL

extern const char *const web_names[];
extern const unsigned char *const web_data[];
extern const unsigned int web_lens[];
extern const int web_count;

static const char JSON[] = "application/json";

static const char *content_type(const char *name)
{
    static const struct {
        const char *ext, *type;
    } types[] = {
        {".html", "text/html; charset=utf-8"}, {".js", "text/javascript; charset=utf-8"},
        {".css", "text/css; charset=utf-8"},   {".json", "application/json"},
        {".svg", "image/svg+xml"},             {".png", "image/png"},
        {".yaml", "application/yaml"}, /* RFC 9512 */
    };
    const char *dot = strrchr(name, '.');
    for (size_t i = 0; dot && i < sizeof types / sizeof types[0]; i++)
        if (strcmp(dot, types[i].ext) == 0)
            return types[i].type;
    return "application/octet-stream";
}

static void serve_asset(http_req *rq, const char *name)
{
    for (int i = 0; i < web_count; i++)
        if (strcmp(web_names[i], name) == 0) {
            char *body = malloc(web_lens[i] + 1u);
            if (body)
                memcpy(body, web_data[i], web_lens[i]);
            rd_reply(rq, 200, content_type(name), body, web_lens[i]);
            return;
        }
    char q[400];
    rd_quote(q, sizeof q, name);
    rd_error(rq, RD_E_NOT_FOUND, "path: no file \"%s\" in the web viewer", q);
}

void web_root(http_req *rq)
{
    serve_asset(rq, "index.html");
}

void web_file(http_req *rq)
{
    serve_asset(rq, rq->param);
}

/* Embedded at build time like the viewer: the schema of this very binary,
 * whatever the working directory. */
void web_openapi(http_req *rq)
{
    serve_asset(rq, "openapi.yaml");
}

/* ---- examples ---------------------------------------------------------------- */

/* The synthetic generator's name of a model's skeleton, or NULL. */
static const char *synth_skeleton(const reg_model *v)
{
    const char *name = rg_model_skeleton(v->m)->name;
    return rg_synth_n_classes(name) > 0 ? name : NULL;
}

/* Append "/v1/examples/{skeleton}/{class}" (both are plain identifiers). */
static void example_url(pj_buf *b, const char *skeleton, const char *cls)
{
    char url[256];
    snprintf(url, sizeof url, "/v1/examples/%s/%s", skeleton, cls);
    pj_buf_string(b, url);
}

void web_examples(http_req *rq)
{
    reg_model **v;
    int def, n = reg_snapshot(rq->srv->reg, &v, &def);
    pj_buf b;
    size_t len;
    char err[256];
    if (n < 0) {
        rd_error(rq, RG_ENOMEM, "server: out of memory");
        return;
    }
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"seed\":");
    pj_buf_int(&b, (long long)EXAMPLE_SEED);
    pj_buf_puts(&b, ",\"examples\":[");
    int first = 1;
    for (int i = 0; i < n; i++) {
        const char *sk = synth_skeleton(v[i]);
        int seen = 0;
        for (int j = 0; j < i && sk; j++)
            seen |= synth_skeleton(v[j]) && strcmp(synth_skeleton(v[j]), sk) == 0;
        if (!sk || seen)
            continue; /* one block per skeleton, in the order models come */
        for (int k = 0; k < rg_synth_n_classes(sk); k++) {
            rg_sequence q;
            if (rg_synth_sequence(sk, k, EXAMPLE_SEED, &q, err, sizeof err) < 0) {
                b.failed = 1;
                break;
            }
            int frames = q.frames < v[i]->max_frames ? q.frames : v[i]->max_frames;
            rg_sequence_free(&q);
            if (!first)
                pj_buf_char(&b, ',');
            first = 0;
            pj_buf_puts(&b, "{\"skeleton\":");
            pj_buf_string(&b, sk);
            pj_buf_puts(&b, ",\"class\":");
            pj_buf_string(&b, rg_synth_class(sk, k));
            pj_buf_puts(&b, ",\"frames\":");
            pj_buf_int(&b, frames);
            pj_buf_puts(&b, ",\"url\":");
            example_url(&b, sk, rg_synth_class(sk, k));
            pj_buf_puts(&b, ",\"models\":[");
            for (int j = 0, m = 0; j < n; j++)
                if (synth_skeleton(v[j]) && strcmp(synth_skeleton(v[j]), sk) == 0) {
                    if (m++)
                        pj_buf_char(&b, ',');
                    pj_buf_string(&b, v[j]->name);
                }
            pj_buf_puts(&b, "]}");
        }
    }
    pj_buf_puts(&b, "]}");
    reg_release_all(v, n);
    char *body = pj_buf_finish(&b, &len);
    rd_reply(rq, 200, JSON, body, len);
}

/* Split "/v1/examples/{skeleton}/{class}" (the route matched it, so both
 * segments are there and non-empty). */
static int example_path(const char *path, char *skeleton, char *cls, size_t cap)
{
    const char *p = path + strlen("/v1/examples/");
    const char *slash = strchr(p, '/');
    if (!slash || (size_t)(slash - p) >= cap || strlen(slash + 1) >= cap)
        return -1;
    memcpy(skeleton, p, (size_t)(slash - p));
    skeleton[slash - p] = '\0';
    snprintf(cls, cap, "%s", slash + 1);
    return 0;
}

void web_example(http_req *rq)
{
    char skeleton[128], cls[128], q[400], err[256];
    const char *want_model = MHD_lookup_connection_value(rq->conn, MHD_GET_ARGUMENT_KIND, "model");
    const char *frames_arg = MHD_lookup_connection_value(rq->conn, MHD_GET_ARGUMENT_KIND, "frames");
    reg_model *v = NULL;
    if (example_path(rq->path, skeleton, cls, sizeof skeleton) < 0) {
        rd_quote(q, sizeof q, rq->path);
        rd_error(rq, RD_E_NOT_FOUND, "path: no example \"%s\"", q);
        return;
    }
    int n_classes = rg_synth_n_classes(skeleton), k;
    if (n_classes == 0) {
        rd_quote(q, sizeof q, skeleton);
        rd_error(rq, RD_E_NOT_FOUND, "skeleton: no examples for \"%s\" (hh8, sbu15)", q);
        return;
    }
    for (k = 0; k < n_classes; k++)
        if (strcmp(rg_synth_class(skeleton, k), cls) == 0)
            break;
    if (k == n_classes) {
        rd_quote(q, sizeof q, cls);
        rd_error(rq, RD_E_NOT_FOUND, "class: no example \"%s\" for %s (see /v1/examples)", q,
                 skeleton);
        return;
    }
    long max = 0;
    if (frames_arg) {
        char *end;
        max = strtol(frames_arg, &end, 10);
        if (end == frames_arg || *end || max < 1 || max > 1 << 16) {
            rd_quote(q, sizeof q, frames_arg);
            rd_error(rq, RD_E_INVALID, "frames: expected an integer >= 1, got \"%s\"", q);
            return;
        }
    }
    if (want_model) {
        if (!(v = reg_acquire(rq->srv->reg, want_model))) {
            rd_unknown_model(rq, want_model);
            return;
        }
        if (!synth_skeleton(v) || strcmp(synth_skeleton(v), skeleton) != 0) {
            rd_quote(q, sizeof q, want_model);
            rd_error(rq, RD_E_INVALID, "model: \"%s\" has skeleton %s, not %s", q,
                     rg_model_skeleton(v->m)->name, skeleton);
            reg_release(v);
            return;
        }
    } else { /* the default model when it fits, else the first of this skeleton */
        reg_model **all;
        int def, n = reg_snapshot(rq->srv->reg, &all, &def);
        if (n < 0) {
            rd_error(rq, RG_ENOMEM, "server: out of memory");
            return;
        }
        char name[sizeof all[0]->name] = "";
        for (int i = -1; i < n && !name[0]; i++) {
            if (i < 0 && (def < 0 || def >= n))
                continue;
            const reg_model *c = all[i < 0 ? def : i]; /* the default first */
            if (synth_skeleton(c) && strcmp(synth_skeleton(c), skeleton) == 0)
                snprintf(name, sizeof name, "%s", c->name);
        }
        reg_release_all(all, n);
        if (name[0])
            v = reg_acquire(rq->srv->reg, name);
        if (!v) {
            rd_error(rq, RD_E_NOT_FOUND, "model: no model of skeleton %s is loaded", skeleton);
            return;
        }
    }
    rq->met_model = met_model_id(v->name); /* a loaded model's name, never the client's */
    rg_sequence s;
    if (rg_synth_sequence(skeleton, k, EXAMPLE_SEED, &s, err, sizeof err) < 0) {
        rd_error(rq, RD_E_INTERNAL, "%s", err);
        reg_release(v);
        return;
    }
    int frames = s.frames < v->max_frames ? s.frames : v->max_frames;
    if (max && max < frames)
        frames = (int)max;
    int seeded = rg_model_config(v->m)->start == RG_START_SEEDED;
    pj_buf b;
    size_t len;
    pj_buf_init(&b);
    pj_buf_puts(&b, "{\"model\":");
    pj_buf_string(&b, v->name);
    pj_buf_puts(&b, ",\"example\":{\"skeleton\":");
    pj_buf_string(&b, skeleton);
    pj_buf_puts(&b, ",\"class\":");
    pj_buf_string(&b, rg_synth_class(skeleton, k));
    pj_buf_puts(&b, ",\"seed\":");
    pj_buf_int(&b, (long long)EXAMPLE_SEED);
    pj_buf_puts(&b, ",\"frames\":");
    pj_buf_int(&b, frames);
    pj_buf_puts(&b, "},\"actor\":");
    pj_buf_poses(&b, s.a, frames, s.joints);
    if (seeded) {
        pj_buf_puts(&b, ",\"reactor_start\":");
        pj_buf_pose(&b, s.b, s.joints);
    }
    pj_buf_char(&b, '}');
    rg_sequence_free(&s);
    reg_release(v);
    char *body = pj_buf_finish(&b, &len);
    rd_reply(rq, 200, JSON, body, len);
}
