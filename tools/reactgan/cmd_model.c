/* cmd_model.c -- reactgan init, reactgan info and reactgan set. */
#include "model.h"
#include "model_io.h"
#include "safetensors.h"
#include "opts.h"
#include "tool.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Split "a,b,c" into at most max names; -1 on an empty name or too many. */
static int split_classes(char *list, char **names, int max)
{
    int n = 0;
    for (char *save = NULL, *tok = strtok_r(list, ",", &save); tok;
         tok = strtok_r(NULL, ",", &save)) {
        if (n == max)
            return -1;
        names[n++] = tok;
    }
    return n;
}

static const char *default_classes(const char *skeleton)
{
    if (strcmp(skeleton, "sbu15") == 0)
        return "kicking,pushing,shaking_hands,hugging,exchanging,punching";
    return "waving,shaking,rocket,parachute";
}

int cmd_init(int argc, char **argv)
{
    tool_opt o[] = {
        {"--skeleton", NULL, "NAME", "hh8", "hh8 or sbu15", NULL},
        {"--classes", NULL, "A,B,...", NULL,
         "interaction classes (default: the dataset's, e.g. waving,shaking,rocket,parachute)", NULL},
        {"--he", NULL, "N", "60", "encoder LSTM size per body part", NULL},
        {"--ha", NULL, "N", "300", "attention size", NULL},
        {"--hd", NULL, "N", "300", "decoder LSTM size", NULL},
        {"--hdisc", NULL, "N", "64", "discriminator LSTM size", NULL},
        {"--causal", NULL, NULL, NULL, "causal attention (streaming) instead of offline", NULL},
        {"--start", NULL, "zero|seeded", "zero", "x̂_0: zero (the paper's) or B's first pose", NULL},
        {"--output", NULL, "absolute|residual|anchored", "absolute",
         "output layer: the paper's absolute pose, or the residual or anchored extension "
         "(docs/model.md §3.5)", NULL},
        {"--skip", NULL, "none|actor|actor-median3", "none",
         "a linear skip from the actor's motion to the pose, starting at 0; actor-median3 reads "
         "the actor through a causal 3-frame median (docs/model.md §3.5)",
         NULL},
        {"--disc-input", NULL, "pose|pose+velocity", "pose",
         "what the discriminator reads: B's pose (the paper's), or its velocity too "
         "(docs/model.md §4)",
         NULL},
        {"--fps", NULL, "F", NULL, "frames per second (default: 30 for hh8, 15 for sbu15)", NULL},
        {"--noise", NULL, "Z", "0",
         "a noise input of Z values, one reaction per draw (docs/model.md §3.7)", NULL},
        {"--seed", NULL, "S", "1", "random seed of the weights", NULL},
        {"--out", "-o", "FILE", NULL, "the model file to write", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan init --skeleton hh8 [options] -o model.safetensors", o,
                        argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    const char *skel_name = opts_get(o, "--skeleton"), *out = opts_get(o, "--out");
    const rg_skeleton *s = rg_skeleton_builtin(skel_name);
    if (!s) {
        fprintf(stderr, "reactgan: --skeleton %s: expected hh8 or sbu15\n", skel_name);
        return 2;
    }
    if (!out) {
        fprintf(stderr, "reactgan: -o FILE is required\n");
        return 2;
    }
    rg_config c = {0};
    unsigned long long seed;
    const char *start = opts_get(o, "--start");
    if (opts_int(o, "--he", 1, RG_MAX_HIDDEN, &c.he) || opts_int(o, "--ha", 1, RG_MAX_HIDDEN, &c.ha) ||
        opts_int(o, "--hd", 1, RG_MAX_HIDDEN, &c.hd) ||
        opts_int(o, "--hdisc", 1, RG_MAX_HIDDEN, &c.hdisc) ||
        opts_int(o, "--noise", 0, RG_MAX_NOISE, &c.noise) || opts_u64(o, "--seed", &seed))
        return 2;
    c.fps = strcmp(skel_name, "sbu15") == 0 ? 15 : 30;
    if (opts_get(o, "--fps") && opts_double(o, "--fps", 0.1, 1000, &c.fps))
        return 2;
    if (strcmp(start, "zero") && strcmp(start, "seeded")) {
        fprintf(stderr, "reactgan: --start %s: expected zero or seeded\n", start);
        return 2;
    }
    c.start = strcmp(start, "seeded") == 0 ? RG_START_SEEDED : RG_START_ZERO;
    c.attention = opts_get(o, "--causal") ? RG_ATT_CAUSAL : RG_ATT_OFFLINE;
    if (tool_parse_output(opts_get(o, "--output"), &c.output) < 0 ||
        tool_parse_skip(opts_get(o, "--skip"), &c.output) < 0 ||
        tool_parse_disc_input(opts_get(o, "--disc-input"), &c.output) < 0)
        return 2;
    char list[RG_MAX_CLASSES * RG_NAME_LEN];
    const char *classes = opts_get(o, "--classes");
    snprintf(list, sizeof list, "%s", classes ? classes : default_classes(skel_name));
    char *names[RG_MAX_CLASSES];
    c.n_classes = split_classes(list, names, RG_MAX_CLASSES - 1);
    if (c.n_classes < 1) {
        fprintf(stderr, "reactgan: --classes: expected 1..%d comma-separated names\n",
                RG_MAX_CLASSES - 1);
        return 2;
    }
    char err[512];
    rg_status st;
    rg_model *m = rg_model_init_ex(s, (const char *const *)names, &c, seed, &st, err, sizeof err);
    if (m)
        st = rg_model_save(m, out, err, sizeof err);
    if (st != RG_OK) {
        fprintf(stderr, "reactgan: %s\n", err);
        rg_model_free(m);
        return tool_exit(st);
    }
    fprintf(stderr, "reactgan: wrote %s (%zu parameters)\n", out, rg_model_param_count(m));
    rg_model_free(m);
    return 0;
}

int cmd_info(int argc, char **argv)
{
    tool_opt o[] = {{0}};
    if (argc >= 1 && (strcmp(argv[0], "--help") == 0 || strcmp(argv[0], "-h") == 0)) {
        printf("usage: reactgan info MODEL.safetensors\n");
        return 0;
    }
    (void)o;
    if (argc != 1) {
        fprintf(stderr, "usage: reactgan info MODEL.safetensors\n");
        return 2;
    }
    char err[512];
    rg_status st;
    rg_model *m = rg_model_load_ex(argv[0], &st, err, sizeof err);
    if (!m) {
        fprintf(stderr, "reactgan: %s\n", err);
        return tool_exit(st);
    }
    const rg_skeleton *s = rg_model_skeleton(m);
    const rg_config *c = rg_model_config(m);
    const rg_layout *l = &m->lay;
    printf("model      %s\n", argv[0]);
    printf("skeleton   %s: %d joints, %d bones, %d parts\n", s->name, s->n_joints, s->n_bones,
           s->n_parts);
    printf("joints    ");
    for (int j = 0; j < s->n_joints; j++)
        printf(" %s", s->joints[j]);
    printf("\nclasses   ");
    for (int k = 0; k < c->n_classes; k++)
        printf(" %s", m->classes[k]);
    printf("\nsizes      He %d, Ha %d, Hd %d, Hdisc %d\n", c->he, c->ha, c->hd, c->hdisc);
    printf("attention  %s\n", c->attention == RG_ATT_CAUSAL ? "causal" : "offline");
    printf("start      %s\n", c->start == RG_START_SEEDED ? "seeded" : "zero");
    printf("output     %s%s\n", RG_OUTPUT_MODE(c->output) == RG_OUTPUT_RESIDUAL   ? "residual"
                           : RG_OUTPUT_MODE(c->output) == RG_OUTPUT_ANCHORED ? "anchored"
                                                             : "absolute",
           c->output & RG_OUTPUT_SKIP_MEDIAN  ? ", with the actor skip through a 3-frame median"
           : c->output & RG_OUTPUT_ACTOR_SKIP ? ", with the actor skip"
                                              : "");
    if (c->noise)
        printf("noise      %d values (one reaction per draw)\n", c->noise);
    if (c->output & RG_OUTPUT_DISC_VELOCITY)
        printf("D reads    pose and velocity (training only)\n");
    if (rg_model_preroll(m))
        printf("preroll    %d frames of the first actor pose, unshown\n", rg_model_preroll(m));
    printf("fps        %g\n", c->fps);
    printf("parameters %zu (generator %zu, discriminator %zu)\n", rg_model_param_count(m),
           l->g_end - l->g_begin, l->d_end - l->d_begin);
    for (int i = 0; i < RG_INFO_KEYS; i++) {
        const char *v = rg_model_info(m, rg_info_keys[i]);
        if (v)
            printf("%-10s %s\n", rg_info_keys[i] + 6, v); /* "train.subjects" -> "subjects" */
    }
    rg_model_free(m);
    return 0;
}

/* A file that holds more than the model (a training checkpoint's state, another
 * tool's keys or tensors, or a provenance value too long to keep) would lose
 * it in a rewrite: refused, naming the first such key or tensor. */
static rg_status only_the_model(const char *path, const rg_model *m, char *err, size_t errlen)
{
    size_t len = 0;
    rg_status st = RG_OK;
    unsigned char *buf = rg_model_file_read(path, &len, err, errlen);
    st_file f;
    if (!buf)
        return RG_EIO;
    if (st_parse(buf, len, &f, err, errlen) < 0) {
        free(buf);
        return RG_EINVAL;
    }
    for (int i = 0; st == RG_OK && i < f.n_tensors; i++)
        if (!rg_layout_find(&m->lay, f.tensors[i].name))
            st = rg_fail(err, errlen, "%s: tensor %s is not the model's (a checkpoint keeps its "
                         "training state in such tensors; set rewrites models only)", path,
                         f.tensors[i].name);
    for (int i = 0; st == RG_OK && i < f.n_meta; i++) {
        const char *k = f.meta[i].key, *v = f.meta[i].value;
        if (!rg_model_meta_key(k))
            st = rg_fail(err, errlen, "%s: metadata %s is not the model's (a checkpoint keeps its "
                         "training state in such keys; set rewrites models only)", path, k);
        else if (strncmp(k, "train.", 6) == 0 && !rg_model_info(m, k) && v[0])
            st = rg_fail(err, errlen, "%s: metadata %s (%zu bytes) is too long to be kept", path, k,
                         strlen(v));
    }
    st_free(&f);
    free(buf);
    return st;
}

/* reactgan set: a model's inference settings changed without retraining;
 * every tensor and every other metadata key is written back as read (a
 * file with more than the model in it is refused, only_the_model). */
int cmd_set(int argc, char **argv)
{
    tool_opt o[] = {
        {"--model", "-m", "FILE", NULL, "the model to read", NULL},
        {"--preroll", NULL, "K", NULL,
         "frames of the actor's first pose a zero-start model settles on before frame 0, unshown "
         "(0..32; docs/model.md §3.6)",
         NULL},
        {"--out", "-o", "FILE", NULL, "the model file to write (may be --model itself)", NULL},
        {0},
    };
    int rc = opts_parse("usage: reactgan set --model IN.safetensors --preroll K -o OUT.safetensors",
                        o, argc, argv);
    if (rc)
        return rc > 0 ? 0 : 2;
    const char *in = opts_get(o, "--model"), *out = opts_get(o, "--out");
    int preroll = 0;
    if (!in || !out || !opts_get(o, "--preroll")) {
        fprintf(stderr, "reactgan: set needs --model, --preroll and --out\n");
        return 2;
    }
    if (opts_int(o, "--preroll", 0, RG_MAX_PREROLL, &preroll))
        return 2;
    char err[512];
    rg_status st;
    rg_model *m = rg_model_load_ex(in, &st, err, sizeof err);
    if (m)
        st = only_the_model(in, m, err, sizeof err);
    if (m && st == RG_OK)
        st = rg_model_set_preroll(m, preroll, err, sizeof err);
    if (m && st == RG_OK)
        st = rg_model_save(m, out, err, sizeof err);
    if (st != RG_OK)
        fprintf(stderr, "reactgan: %s\n", err);
    else
        fprintf(stderr, "reactgan: wrote %s (preroll %d)\n", out, preroll);
    rg_model_free(m);
    return tool_exit(st);
}
