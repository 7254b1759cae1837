/* names.c -- lists of class names (names.h). */
#include "names.h"
#include "base.h"

#include <cjson/cJSON.h>

#include <stdio.h>
#include <string.h>

int rg_name_check(const char *what, const char *s, char *err, size_t errlen)
{
    size_t len = s ? strlen(s) : 0;
    if (len == 0 || len >= RG_NAME_LEN)
        return rg_fail(err, errlen, "%s: expected a name of 1..%d characters", what,
                       RG_NAME_LEN - 1);
    for (size_t i = 0; i < len; i++)
        if ((unsigned char)s[i] < 0x20 || s[i] == 0x7f)
            return rg_fail(err, errlen, "%s: control character in the name", what);
    return 0;
}

int rg_names_check(const char *what, const char *const *names, int n, char *err, size_t errlen)
{
    for (int k = 0; k < n; k++) {
        const char *s = names[k];
        char item[64];
        snprintf(item, sizeof item, "%s[%d]", what, k);
        int rc = rg_name_check(item, s, err, errlen);
        if (rc < 0)
            return rc;
        for (int j = 0; j < k; j++)
            if (strcmp(names[j], s) == 0)
                return rg_fail(err, errlen, "%s[%d]: \"%s\" appears twice", what, k, s);
    }
    return 0;
}

char *rg_names_to_json(const char (*names)[RG_NAME_LEN], int n)
{
    cJSON *a = cJSON_CreateArray();
    char *txt = NULL;
    for (int k = 0; a && k < n; k++) {
        cJSON *s = cJSON_CreateString(names[k]);
        if (!s || !cJSON_AddItemToArray(a, s)) { /* not taken over: ours to free */
            cJSON_Delete(s);
            goto done;
        }
    }
    if (a && (txt = cJSON_PrintUnformatted(a))) {
        /* cJSON's allocator may not be malloc: hand out a plain copy */
        char *copy = strdup(txt);
        cJSON_free(txt);
        txt = copy;
    }
done:
    cJSON_Delete(a);
    return txt;
}

int rg_names_from_json(const char *json, const char *what, int min, int max,
                       char (*names)[RG_NAME_LEN], int *n, char *err, size_t errlen)
{
    cJSON *a = json ? cJSON_Parse(json) : NULL;
    int rc = RG_EINVAL, count = cJSON_IsArray(a) ? cJSON_GetArraySize(a) : -1, k = 0;
    *n = 0;
    if (count < 0) {
        rg_fail(err, errlen, "%s: not a JSON list of names", what);
        goto done;
    }
    if (count < min || count > max) {
        rg_fail(err, errlen, "%s: %d classes, expected %d..%d", what, count, min, max);
        goto done;
    }
    for (const cJSON *v = a->child; v; v = v->next, k++) {
        size_t len = cJSON_IsString(v) ? strlen(v->valuestring) : 0;
        if (len == 0 || len >= RG_NAME_LEN) {
            rg_fail(err, errlen, "%s[%d]: expected a name of 1..%d characters", what, k,
                    RG_NAME_LEN - 1);
            goto done;
        }
        memcpy(names[k], v->valuestring, len + 1);
    }
    *n = count;
    rc = 0;
done:
    cJSON_Delete(a);
    return rc;
}
