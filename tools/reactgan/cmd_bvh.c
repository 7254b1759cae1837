/* cmd_bvh.c -- reactgan bvh: BVH motion files in and out (model/data/bvh.h).
 *
 *   reactgan bvh import actor.bvh --skeleton hh8 -o request.json
 *       a POST /v1/react body: the BVH's joints mapped onto the skeleton,
 *       in metres, resampled to the model's frame rate
 *   reactgan bvh export response.json --skeleton hh8 -o reaction.bvh
 *       the reaction (or a request's actor) as a BVH: the skeleton's
 *       hierarchy at the model's reference bone lengths (-m) or the
 *       motion's mean ones, rotations solved from the positions
 *   reactgan bvh map actor.bvh --skeleton hh8
 *       which BVH joints make each skeleton joint, the units, the frames
 *
 * The helpers tool_bvh_read and tool_bvh_text serve `reactgan infer` too. */
#include "bvh.h"
#include "model.h"
#include "opts.h"
#include "pose_json.h"
#include "tool.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_FILE (256u << 20)

int tool_is_bvh(const char *path)
{
    size_t n = path ? strlen(path) : 0;
    return n > 4 && (strcmp(path + n - 4, ".bvh") == 0 || strcmp(path + n - 4, ".BVH") == 0);
}

int tool_bvh_read(const char *path, const rg_skeleton *s, double units, double fps,
                  int max_frames, rg_real **poses, int *frames, double *units_used,
                  double *file_fps, char *err, size_t errlen)
{
    size_t len;
    rg_bvh b;
    *poses = NULL;
    const char *name = strcmp(path, "-") == 0 ? "stdin" : path;
    char *text = tool_read_file(path, MAX_FILE, &len, err, errlen);
    if (!text)
        return -1;
    int rc = rg_bvh_parse(text, len, name, 0, &b, err, errlen);
    free(text);
    if (rc < 0)
        return -1;
    char e2[384];
    rc = rg_bvh_to_poses(&b, s, units, fps, max_frames, poses, frames, units_used, e2, sizeof e2);
    if (rc < 0)
        snprintf(err, errlen, "%s: %s", name, e2);
    if (file_fps)
        *file_fps = 1 / b.frame_time;
    rg_bvh_free(&b);
    return rc;
}

char *tool_bvh_text(const rg_skeleton *s, const double *bone_len, int frames,
                    const rg_real *poses, double fps, double units, int stretch, size_t *n,
                    double *max_err, char *err, size_t errlen)
{
    rg_bvh b;
    rg_bvh_map map;
    if (rg_bvh_solve(s, bone_len, frames, poses, fps, units, stretch, &b, err, errlen) < 0)
        return NULL;
    char *text = rg_bvh_write(&b, n);
    if (!text)
        snprintf(err, errlen, "out of memory writing %d frames of BVH", frames);
    else if (max_err) /* the round trip, joint for joint (the names are the skeleton's) */
        *max_err = rg_bvh_map_make(&b, s, &map, NULL, 0) == 0
                       ? rg_bvh_max_error(&b, &map, units, frames, poses)
                       : NAN;
    rg_bvh_free(&b);
    return text;
}

void tool_model_bone_lengths(const rg_model *m, double *len)
{
    for (int k = 0; k < m->skel.n_bones; k++)
        len[k] = m->w.bone_ref[k] > 0 ? (double)m->w.bone_ref[k] : 0;
}

/* ---- the common options ------------------------------------------------------- */

/* The skeleton (and the model's fps and bone lengths when -m is given). */
typedef struct target {
    rg_model *m;
    rg_skeleton skel;
    double fps;
    char name[256]; /* the model's name, "" without -m */
} target;

static int target_get(const tool_opt *o, int joints_hint, target *t)
{
    const char *mpath = opts_get(o, "--model"), *sk = opts_get(o, "--skeleton");
    char err[512];
    memset(t, 0, sizeof *t);
    t->fps = 30;
    if (mpath) {
        if (!(t->m = rg_model_load(mpath, err, sizeof err))) {
            fprintf(stderr, "reactgan: %s\n", err);
            return -1;
        }
        t->skel = *rg_model_skeleton(t->m);
        t->fps = rg_model_config(t->m)->fps;
        tool_model_name(mpath, t->name, sizeof t->name);
        if (sk && strcmp(sk, t->skel.name) != 0) {
            fprintf(stderr, "reactgan: --skeleton %s, but %s is a %s model\n", sk, mpath,
                    t->skel.name);
            return -1;
        }
        return 0;
    }
    if (!sk)
        sk = joints_hint == 15 ? "sbu15" : joints_hint == 8 || joints_hint == 0 ? "hh8" : NULL;
    const rg_skeleton *s = rg_skeleton_builtin(sk);
    if (!s) {
        if (sk)
            fprintf(stderr, "reactgan: --skeleton %s: expected hh8 or sbu15 (or -m MODEL)\n", sk);
        else
            fprintf(stderr, "reactgan: %d joints a frame: give --skeleton or -m MODEL\n",
                    joints_hint);
        return -1;
    }
    t->skel = *s;
    return 0;
}

static int units_get(const tool_opt *o, int allow_auto, double *units)
{
    const char *u = opts_get(o, "--units");
    *units = rg_bvh_units_parse(u);
    if (*units < 0 || (*units == 0 && !allow_auto)) {
        fprintf(stderr, "reactgan: --units %s: expected %sm, cm, mm, in or cmu\n", u ? u : "",
                allow_auto ? "auto, " : "");
        return -1;
    }
    return 0;
}

/* argv[0], when it is not an option, is the input file. */
static const char *positional(int *argc, char ***argv)
{
    if (*argc > 0 && ((*argv)[0][0] != '-' || strcmp((*argv)[0], "-") == 0)) {
        const char *f = (*argv)[0];
        (*argc)--;
        (*argv)++;
        return f;
    }
    return NULL;
}

/* ---- import ------------------------------------------------------------------- */

static int bvh_import(int argc, char **argv)
{
    const char *in = positional(&argc, &argv);
    tool_opt o[] = {
        {"--input", "-i", "FILE.bvh", NULL, "the BVH file (or give it first; - is stdin)", NULL},
        {"--output", "-o", "FILE", "-", "where the request JSON goes", NULL},
        {"--skeleton", NULL, "NAME", NULL, "hh8 or sbu15 (default: -m's, else hh8)", NULL},
        {"--model", "-m", "FILE", NULL, "the model the request is for: its skeleton, frame rate "
         "and name", NULL},
        {"--units", NULL, "U", "auto", "the file's units: auto, m, cm, mm, in or cmu", NULL},
        {"--fps", NULL, "N", NULL, "resample to N frames a second; 0 keeps the file's (default: "
         "the model's, else 30)", NULL},
        {"--reactor-start", NULL, "FILE.bvh", NULL, "B's first pose for seeded models: the first "
         "frame of this BVH", NULL},
        {"--max-frames", NULL, "N", "4096", "longest sequence accepted", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan bvh import FILE.bvh [--skeleton hh8 | -m MODEL] "
                        "[-o request.json]",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    if (!in)
        in = opts_get(o, "--input");
    if (!in) {
        fprintf(stderr, "reactgan: bvh import: give the BVH file\n");
        return 2;
    }
    target t;
    double units, fps;
    int max_frames;
    if (target_get(o, 0, &t) < 0)
        goto usage;
    if (units_get(o, 1, &units) < 0 || opts_int(o, "--max-frames", 1, 1 << 16, &max_frames) < 0)
        goto usage;
    fps = t.fps;
    if (opts_get(o, "--fps") && opts_double(o, "--fps", 0, 1000, &fps) < 0)
        goto usage;
    char err[640];
    rg_real *actor = NULL, *start = NULL;
    int T = 0, T2 = 0, status = 1;
    double used = 0, file_fps = 0, used2 = 0;
    char *json = NULL;
    if (tool_bvh_read(in, &t.skel, units, fps, max_frames, &actor, &T, &used, &file_fps, err,
                      sizeof err) < 0)
        goto fail;
    const char *rs = opts_get(o, "--reactor-start");
    if (rs && tool_bvh_read(rs, &t.skel, units, fps, max_frames, &start, &T2, &used2, NULL, err,
                            sizeof err) < 0)
        goto fail;
    if (t.m && rg_model_config(t.m)->start == RG_START_SEEDED && !start)
        fprintf(stderr, "reactgan: note: %s is a seeded model: the request needs "
                        "\"reactor_start\" (--reactor-start B.bvh)\n", t.name);
    pj_buf b;
    pj_buf_init(&b);
    pj_buf_char(&b, '{');
    if (t.name[0]) {
        pj_buf_puts(&b, "\"model\":");
        pj_buf_string(&b, t.name);
        pj_buf_char(&b, ',');
    }
    pj_buf_puts(&b, "\"actor\":");
    pj_buf_poses(&b, actor, T, t.skel.n_joints);
    if (start) {
        pj_buf_puts(&b, ",\"reactor_start\":");
        pj_buf_pose(&b, start, t.skel.n_joints);
    }
    pj_buf_puts(&b, "}\n");
    size_t len;
    if (!(json = pj_buf_finish(&b, &len))) {
        snprintf(err, sizeof err, "out of memory writing the request");
        goto fail;
    }
    if (tool_write_file(opts_get(o, "--output"), json, len, err, sizeof err) < 0)
        goto fail;
    fprintf(stderr, "reactgan: %s: %.4g fps, units %s -> %d frames of %s at %.4g fps\n", in,
            file_fps, rg_bvh_units_name(used), T, t.skel.name, fps > 0 ? fps : file_fps);
    status = 0;
fail:
    if (status)
        fprintf(stderr, "reactgan: %s\n", err);
    free(json);
    free(actor);
    free(start);
    rg_model_free(t.m);
    return status;
usage:
    rg_model_free(t.m);
    return 2;
}

/* ---- export ------------------------------------------------------------------- */

static int bvh_export(int argc, char **argv)
{
    const char *in = positional(&argc, &argv);
    tool_opt o[] = {
        {"--input", "-i", "FILE", NULL, "a response (its \"reaction\") or a request (its "
         "\"actor\"), or give it first", NULL},
        {"--output", "-o", "FILE.bvh", "-", "where the BVH goes", NULL},
        {"--skeleton", NULL, "NAME", NULL, "hh8 or sbu15 (default: -m's, else by the joint "
         "count)", NULL},
        {"--model", "-m", "FILE", NULL, "the model: its skeleton, frame rate and reference bone "
         "lengths", NULL},
        {"--field", NULL, "NAME", NULL, "the poses to write: reaction or actor (default: "
         "reaction when there is one)", NULL},
        {"--units", NULL, "U", "cm", "the BVH's units: m, cm, mm, in or cmu", NULL},
        {"--fps", NULL, "N", NULL, "the Frame Time's rate (default: the model's, else 30)", NULL},
        {"--lengths", NULL, "ref|mean", NULL, "bone lengths: the model's reference (ref, the "
         "default with -m) or the motion's mean", NULL},
        {"--stretch", NULL, NULL, NULL, "position channels on every joint, so that bone lengths "
         "that change are kept exactly", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan bvh export response.json [--skeleton hh8 | -m MODEL] "
                        "[-o reaction.bvh]",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    if (!in)
        in = opts_get(o, "--input");
    if (!in) {
        fprintf(stderr, "reactgan: bvh export: give the response JSON\n");
        return 2;
    }
    char err[640];
    size_t len;
    char *body = tool_read_file(in, MAX_FILE, &len, err, sizeof err);
    if (!body) {
        fprintf(stderr, "reactgan: %s\n", err);
        return 1;
    }
    int status = 1, T = 0;
    rg_real *poses = NULL;
    char *text = NULL;
    target t = {0};
    const char *endp = NULL;
    cJSON *root = cJSON_ParseWithLengthOpts(body, len, &endp, 0);
    const cJSON *node = NULL;
    const char *field = opts_get(o, "--field");
    if (!root) {
        snprintf(err, sizeof err, "%s: not valid JSON near byte %ld", in,
                 endp ? (long)(endp - body) : 0L);
        goto fail;
    }
    if (cJSON_IsArray(root) && !field) {
        node = root;
        field = "frames";
    } else {
        if (!field)
            field = cJSON_GetObjectItemCaseSensitive(root, "reaction") ? "reaction" : "actor";
        if (strcmp(field, "reaction") != 0 && strcmp(field, "actor") != 0) {
            fprintf(stderr, "reactgan: --field %s: expected reaction or actor\n", field);
            status = 2;
            goto out;
        }
        node = cJSON_IsObject(root) ? cJSON_GetObjectItemCaseSensitive(root, field) : NULL;
        if (!node) {
            snprintf(err, sizeof err, "%s: no \"%s\" (a POST /v1/react response or request)", in,
                     field);
            goto fail;
        }
    }
    const cJSON *first = cJSON_IsArray(node) ? cJSON_GetArrayItem(node, 0) : NULL;
    if (target_get(o, cJSON_IsArray(first) ? cJSON_GetArraySize(first) : 0, &t) < 0) {
        status = 2;
        goto out;
    }
    double units, fps = t.fps;
    if (units_get(o, 0, &units) < 0 ||
        (opts_get(o, "--fps") && opts_double(o, "--fps", 0.001, 1000, &fps) < 0)) {
        status = 2;
        goto out;
    }
    const char *lengths = opts_get(o, "--lengths");
    if (!lengths)
        lengths = t.m ? "ref" : "mean";
    if (strcmp(lengths, "ref") != 0 && strcmp(lengths, "mean") != 0) {
        fprintf(stderr, "reactgan: --lengths %s: expected ref or mean\n", lengths);
        status = 2;
        goto out;
    }
    if (strcmp(lengths, "ref") == 0 && !t.m) {
        fprintf(stderr, "reactgan: --lengths ref needs -m MODEL (its reference bone lengths)\n");
        status = 2;
        goto out;
    }
    pj_limits lim = {.max_frames = 1 << 16};
    pj_error e;
    if (pj_parse_sequence(node, t.skel.n_joints, field, &lim, &poses, &T, &e) < 0) {
        snprintf(err, sizeof err, "%s: %s", in, e.message);
        goto fail;
    }
    double bl[RG_MAX_BONES] = {0}, max_err = 0;
    if (strcmp(lengths, "ref") == 0)
        tool_model_bone_lengths(t.m, bl);
    int stretch = opts_get(o, "--stretch") != NULL;
    if (!(text = tool_bvh_text(&t.skel, bl, T, poses, fps, units, stretch, &len, &max_err, err,
                               sizeof err)))
        goto fail;
    if (tool_write_file(opts_get(o, "--output"), text, len, err, sizeof err) < 0)
        goto fail;
    fprintf(stderr,
            "reactgan: %s: %d frames of %s at %.4g fps, %s; positions back from it within "
            "%.3g m%s\n",
            opts_get(o, "--output"), T, t.skel.name, fps,
            stretch ? "stretch (bone lengths as given)"
            : strcmp(lengths, "ref") == 0 ? "the model's reference bone lengths"
                                          : "the motion's mean bone lengths",
            max_err, stretch ? "" : " (the motion's bone-length changes; --stretch keeps them)");
    status = 0;
fail:
    if (status == 1)
        fprintf(stderr, "reactgan: %s\n", err);
out:
    cJSON_Delete(root);
    free(body);
    free(poses);
    free(text);
    rg_model_free(t.m);
    return status;
}

/* ---- map ---------------------------------------------------------------------- */

static int bvh_map(int argc, char **argv)
{
    const char *in = positional(&argc, &argv);
    tool_opt o[] = {
        {"--input", "-i", "FILE.bvh", NULL, "the BVH file (or give it first)", NULL},
        {"--skeleton", NULL, "NAME", NULL, "hh8 or sbu15 (default: -m's, else hh8)", NULL},
        {"--model", "-m", "FILE", NULL, "the model whose skeleton to map onto", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan bvh map FILE.bvh [--skeleton hh8 | -m MODEL]", o, argc,
                        argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    if (!in)
        in = opts_get(o, "--input");
    if (!in) {
        fprintf(stderr, "reactgan: bvh map: give the BVH file\n");
        return 2;
    }
    target t;
    if (target_get(o, 0, &t) < 0) {
        rg_model_free(t.m);
        return 2;
    }
    char err[640], desc[4096];
    size_t len;
    int status = 1;
    rg_bvh b = {0};
    rg_bvh_map map;
    const char *name = strcmp(in, "-") == 0 ? "stdin" : in;
    char *text = tool_read_file(in, MAX_FILE, &len, err, sizeof err);
    if (!text || rg_bvh_parse(text, len, name, 0, &b, err, sizeof err) < 0)
        goto fail;
    printf("%s: %d joints, %d channels, %d frames at %.4g fps (%.3g s)\n", in, b.n_joints,
           b.n_channels, b.frames, 1 / b.frame_time, (b.frames - 1) * b.frame_time);
    char e2[512];
    if (rg_bvh_map_make(&b, &t.skel, &map, e2, sizeof e2) < 0) {
        snprintf(err, sizeof err, "%s: %s", in, e2);
        goto fail;
    }
    rg_bvh_map_describe(&b, &t.skel, &map, desc, sizeof desc);
    printf("onto %s:\n%s", t.skel.name, desc);
    double units, ratio = 0;
    if (rg_bvh_detect_units(&b, &t.skel, &map, &units, &ratio, e2, sizeof e2) == 0)
        printf("units: %s (%.4g file units a metre of a nominal adult)\n",
               rg_bvh_units_name(units), ratio);
    else
        printf("units: %s\n", e2);
    status = 0;
fail:
    if (status)
        fprintf(stderr, "reactgan: %s\n", err);
    rg_bvh_free(&b);
    free(text);
    rg_model_free(t.m);
    return status;
}

int cmd_bvh(int argc, char **argv)
{
    const char *usage =
        "usage: reactgan bvh import|export|map [options]   (--help after the subcommand for "
        "its options)\n"
        "  import  a BVH file -> a POST /v1/react request (its joints mapped onto the skeleton)\n"
        "  export  a response's reaction (or a request's actor) -> a BVH file\n"
        "  map     which BVH joints make each skeleton joint, and the file's units";
    if (argc < 1) {
        fprintf(stderr, "%s\n", usage);
        return 2;
    }
    if (strcmp(argv[0], "--help") == 0 || strcmp(argv[0], "-h") == 0) {
        printf("%s\n", usage);
        return 0;
    }
    if (strcmp(argv[0], "import") == 0)
        return bvh_import(argc - 1, argv + 1);
    if (strcmp(argv[0], "export") == 0)
        return bvh_export(argc - 1, argv + 1);
    if (strcmp(argv[0], "map") == 0)
        return bvh_map(argc - 1, argv + 1);
    fprintf(stderr, "reactgan: bvh: unknown subcommand %s\n%s\n", argv[0], usage);
    return 2;
}
