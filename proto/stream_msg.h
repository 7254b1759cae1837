/* stream_msg.h -- the wire format of a streaming session (proto/streaming.md):
 * the client's start, frame and end messages parsed, the server's ready,
 * reaction, summary and error messages encoded, and the binary f32 poses
 * both ways.  Prefix sm_.
 *
 * The parsers judge a message on its own: what it means for a session
 * (whether it has started, the model's joints, whether the model takes a
 * reactor_start) is the session's, server/stream.c, which calls them in the
 * order of streaming.md's checks.  Errors are pj_error's (json_read.h) with
 * the messages of streaming.md §3.  Every function is reentrant. */
#ifndef SM_STREAM_MSG_H
#define SM_STREAM_MSG_H

#include <stddef.h>
#include <stdint.h>

#include "pose_json.h"

#ifdef __cplusplus
extern "C" {
#endif

/* JSON values one text message may hold: a pose (J lists of 3 numbers) and
 * a few keys.  More is a 413 before any tree is built. */
#define SM_MAX_VALUES (RG_MAX_JOINTS * 4 + 1024)

enum { SM_START = 1, SM_FRAME, SM_END };

typedef struct sm_msg {
    cJSON *root; /* the whole message; owned */
    int type;    /* SM_* */
} sm_msg;

/* A text message: one JSON object of at most max_len bytes and
 * SM_MAX_VALUES values with a "type" of start, frame or end.  The errors of
 * pj_parse_json name the message ("message: not valid JSON near byte 0");
 * "type: duplicate key", "type: missing, expected \"start\", \"frame\" or
 * \"end\"", "type: unknown message type \"dance\" (expected start, frame
 * or end)".  On failure *m is empty (sm_msg_free on it is harmless). */
int sm_parse(const char *data, size_t len, size_t max_len, sm_msg *m, pj_error *e);
void sm_msg_free(sm_msg *m);

typedef struct sm_start {
    const char *model;          /* NULL: the default model; points into the message */
    int want;                   /* RG_WANT_* from "return" */
    int f32;                    /* "encoding": "f32" (binary poses) rather than "json" */
    const cJSON *reactor_start; /* NULL when absent; sm_pose checks it against the model */
    unsigned long long seed;    /* "seed" (pj_parse_seed), 0 when absent: a noise model's draw */
    double scale;               /* "units" (pj_parse_units): metres per unit of the poses, 1 */
} sm_start;

/* The fields of a start message: "start: a key is given twice", "model:
 * expected a string", the "return" list (pj_parse_return), "encoding:
 * expected \"json\" or \"f32\", got \"f16\"", the "seed" of pj_parse_seed, the "units" of pj_parse_units, and "return: \"attention\" is
 * not sent in f32 encoding; ...".  Unknown keys are ignored. */
int sm_parse_start(const sm_msg *m, sm_start *s, pj_error *e);
/* The "pose" of a frame message: J [x, y, z] triples of finite numbers
 * within |x| <= max_coord into pose [J][3] ("pose: duplicate key", "pose:
 * missing, expected a list of 8 joints", "pose[3]: expected 3 numbers, got
 * 2", ...). */
int sm_parse_frame(const sm_msg *m, int joints, double max_coord, rg_real *pose, pj_error *e);
/* A binary frame of the f32 encoding: exactly J * 3 little-endian float32
 * values, each finite and within |x| <= max_coord ("binary frame: 20 bytes,
 * expected 96 (8 joints x 3 float32)", "binary frame: value 7 (joint 2,
 * coordinate 1) is not a finite number"). */
int sm_parse_f32(const uint8_t *data, size_t len, int joints, double max_coord, rg_real *pose,
                 pj_error *e);
/* A reactor pose [J][3] as the J * 3 * 4 bytes of a binary answer. */
void sm_encode_f32(const rg_real *pose, int joints, uint8_t *out);

/* The server's text messages, malloc'd (length in *len), NULL when out of
 * memory: {"type":"ready","session","model","joints","fps","max_frames",
 * "encoding","noise","seed","units"} (noise: the model's noise size; seed:
 * the session's draw, and units the poses' unit, echoed); {"type":"reaction","t","pose"[,"attention": t+1 weights]}
 * (attention NULL: none); {"type":"summary","frames","classes":{"labels",
 * "probabilities","predicted"},"realism"} over n_labels = N + 1 labels,
 * the last "synthesized", "predicted" the most probable of the N real ones;
 * {"type":"error","error":{"code","type","message"}}. */
char *sm_encode_ready(const char *session, const char *model, int joints, double fps,
                      int max_frames, int f32, int noise, unsigned long long seed,
                      const char *units, size_t *len);
char *sm_encode_reaction(int t, const rg_real *pose, int joints, const rg_real *attention,
                         size_t *len);
char *sm_encode_summary(int frames, const char *const *labels, int n_labels,
                        const rg_real *probabilities, rg_real realism, size_t *len);
char *sm_encode_error(int status, const char *type, const char *message, size_t *len);

#ifdef __cplusplus
}
#endif
#endif
