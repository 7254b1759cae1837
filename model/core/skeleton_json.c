/* skeleton_json.c -- the skeleton JSON of a model file's metadata
 * (docs/model.md §7): {"name", "joints": [names], "bones": [[p, c], ...],
 * "parts": [[...], ...], "root", "facing": [l, r]}.  Unknown keys are
 * ignored so that the contract can grow by adding. */
#include "base.h"
#include "safetensors.h"
#include "skeleton.h"

#include <cjson/cJSON.h>

#include <stdlib.h>
#include <string.h>

/* A JSON number that is an int; range checks are rg_skeleton_check's. */
static int json_int(const cJSON *v, int *out)
{
    if (!cJSON_IsNumber(v))
        return -1;
    double d = v->valuedouble;
    if (!(d >= -1e9 && d <= 1e9) || (double)(int)d != d)
        return -1;
    *out = (int)d;
    return 0;
}

static int get_name(const cJSON *v, char *out, const char *what, int i, char *err,
                    size_t errlen)
{
    size_t n = cJSON_IsString(v) ? strlen(v->valuestring) : 0;
    if (n == 0 || n >= RG_NAME_LEN)
        return i < 0 ? rg_fail(err, errlen, "skeleton: %s: expected a name of 1..%d characters",
                               what, RG_NAME_LEN - 1)
                     : rg_fail(err, errlen,
                               "skeleton: %s[%d]: expected a name of 1..%d characters", what, i,
                               RG_NAME_LEN - 1);
    memcpy(out, v->valuestring, n + 1);
    return 0;
}

/* An array of at most max elements; its size in *n. */
static const cJSON *get_array(const cJSON *o, const char *key, int max, int *n, char *err,
                              size_t errlen)
{
    const cJSON *a = cJSON_GetObjectItemCaseSensitive(o, key);
    if (!cJSON_IsArray(a)) {
        rg_fail(err, errlen, "skeleton: %s: expected an array", key);
        return NULL;
    }
    *n = cJSON_GetArraySize(a);
    if (*n > max) {
        rg_fail(err, errlen, "skeleton: %s: %d entries, at most %d", key, *n, max);
        return NULL;
    }
    return a;
}

/* An array of exactly n ints (n < 0: up to -n, count in *got). */
static int get_ints(const cJSON *a, int *out, int n, int *got, const char *what, int i,
                    char *err, size_t errlen)
{
    int size = cJSON_IsArray(a) ? cJSON_GetArraySize(a) : -1;
    if (size < 0 || (n >= 0 && size != n) || (n < 0 && size > -n))
        return rg_fail(err, errlen, "skeleton: %s[%d]: expected an array of %s%d integers", what,
                       i, n < 0 ? "at most " : "", n < 0 ? -n : n);
    int k = 0;
    for (const cJSON *v = a->child; v; v = v->next, k++)
        if (json_int(v, &out[k]) < 0)
            return rg_fail(err, errlen, "skeleton: %s[%d][%d]: expected an integer", what, i, k);
    if (got)
        *got = size;
    return 0;
}

static int get_joints(const cJSON *o, rg_skeleton *s, char *err, size_t errlen)
{
    const cJSON *a = get_array(o, "joints", RG_MAX_JOINTS, &s->n_joints, err, errlen);
    if (!a)
        return -1;
    int i = 0;
    for (const cJSON *v = a->child; v; v = v->next, i++) {
        if (get_name(v, s->joints[i], "joints", i, err, errlen) < 0)
            return -1;
        for (int j = 0; j < i; j++)
            if (strcmp(s->joints[j], s->joints[i]) == 0) {
                char nm[80];
                return rg_fail(err, errlen, "skeleton: joints[%d]: \"%s\" appears twice", i,
                               st_printable(s->joints[i], nm, sizeof nm));
            }
    }
    return 0;
}

static int get_bones_parts(const cJSON *o, rg_skeleton *s, char *err, size_t errlen)
{
    const cJSON *a = get_array(o, "bones", RG_MAX_BONES, &s->n_bones, err, errlen);
    if (!a)
        return -1;
    int i = 0;
    for (const cJSON *v = a->child; v; v = v->next, i++)
        if (get_ints(v, s->bones[i], 2, NULL, "bones", i, err, errlen) < 0)
            return -1;
    if (!(a = get_array(o, "parts", RG_MAX_PARTS, &s->n_parts, err, errlen)))
        return -1;
    i = 0;
    for (const cJSON *v = a->child; v; v = v->next, i++)
        if (get_ints(v, s->parts[i], -RG_MAX_JOINTS, &s->part_len[i], "parts", i, err,
                     errlen) < 0)
            return -1;
    return 0;
}

static int get_fields(const cJSON *o, rg_skeleton *s, char *err, size_t errlen)
{
    if (get_name(cJSON_GetObjectItemCaseSensitive(o, "name"), s->name, "name", -1, err,
                 errlen) < 0 ||
        get_joints(o, s, err, errlen) < 0 || get_bones_parts(o, s, err, errlen) < 0)
        return -1;
    if (json_int(cJSON_GetObjectItemCaseSensitive(o, "root"), &s->root) < 0)
        return rg_fail(err, errlen, "skeleton: root: expected an integer");
    const cJSON *f = cJSON_GetObjectItemCaseSensitive(o, "facing");
    int size = cJSON_IsArray(f) ? cJSON_GetArraySize(f) : 0;
    if (size != 2 || json_int(f->child, &s->facing[0]) < 0 ||
        json_int(f->child->next, &s->facing[1]) < 0)
        return rg_fail(err, errlen, "skeleton: facing: expected [left, right] joint indices");
    return 0;
}

rg_status rg_skeleton_from_json(const char *json, rg_skeleton *out, char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    cJSON *o = json ? cJSON_Parse(json) : NULL;
    int rc = -1;
    if (!cJSON_IsObject(o)) {
        rg_fail(err, errlen, "skeleton: not a JSON object");
        goto err;
    }
    if (get_fields(o, out, err, errlen) < 0 || rg_skeleton_check(out, err, errlen) < 0)
        goto err;
    rc = 0;
err:
    cJSON_Delete(o);
    if (rc < 0)
        memset(out, 0, sizeof *out);
    return rc;
}

/* cJSON does not take ownership of an item it failed to add. */
static int add(cJSON *obj, const char *key, cJSON *item)
{
    if (!item)
        return -1;
    if (!(key ? cJSON_AddItemToObject(obj, key, item) : cJSON_AddItemToArray(obj, item))) {
        cJSON_Delete(item);
        return -1;
    }
    return 0;
}

/* The int array joins obj (under key, or appended when key is NULL). */
static int add_ints(cJSON *obj, const char *key, const int *v, int n)
{
    cJSON *a = cJSON_CreateArray();
    if (add(obj, key, a) < 0)
        return -1;
    for (int i = 0; i < n; i++)
        if (add(a, NULL, cJSON_CreateNumber(v[i])) < 0)
            return -1;
    return 0;
}

static int build(cJSON *o, const rg_skeleton *s)
{
    cJSON *joints, *bones, *parts;
    if (add(o, "name", cJSON_CreateString(s->name)) < 0 ||
        add(o, "joints", joints = cJSON_CreateArray()) < 0)
        return -1;
    for (int i = 0; i < s->n_joints; i++)
        if (add(joints, NULL, cJSON_CreateString(s->joints[i])) < 0)
            return -1;
    if (add(o, "bones", bones = cJSON_CreateArray()) < 0)
        return -1;
    for (int i = 0; i < s->n_bones; i++)
        if (add_ints(bones, NULL, s->bones[i], 2) < 0)
            return -1;
    if (add(o, "parts", parts = cJSON_CreateArray()) < 0)
        return -1;
    for (int k = 0; k < s->n_parts; k++)
        if (add_ints(parts, NULL, s->parts[k], s->part_len[k]) < 0)
            return -1;
    if (add(o, "root", cJSON_CreateNumber(s->root)) < 0 || add_ints(o, "facing", s->facing, 2) < 0)
        return -1;
    return 0;
}

char *rg_skeleton_to_json(const rg_skeleton *s)
{
    /* Out-of-range counts would index past the arrays: NULL for those too. */
    if (rg_skeleton_check(s, NULL, 0) < 0)
        return NULL;
    cJSON *o = cJSON_CreateObject();
    char *txt = NULL, *out = NULL;
    if (!o || build(o, s) < 0 || !(txt = cJSON_PrintUnformatted(o)))
        goto err;
    /* The caller frees with free(), whatever allocator cJSON was given. */
    size_t n = strlen(txt) + 1;
    if ((out = malloc(n)))
        memcpy(out, txt, n);
err:
    cJSON_free(txt);
    cJSON_Delete(o);
    return out;
}
