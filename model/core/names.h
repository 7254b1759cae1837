/* names.h -- lists of class names, the same for a model and a classifier:
 * what a name must be, and the JSON list of a file's "classes" metadata. */
#ifndef RG_NAMES_H
#define RG_NAMES_H

#include "react.h"

#include <stddef.h>

/* One name: 1..RG_NAME_LEN-1 bytes without control characters; RG_EINVAL
 * "WHAT: expected a name of 1..47 characters" if not. */
int rg_name_check(const char *what, const char *s, char *err, size_t errlen);
/* n names: each 1..RG_NAME_LEN-1 bytes without control characters (names
 * end up in JSON answers and log lines), none twice.  RG_EINVAL naming the
 * first bad one: "classes[2]: \"a\" appears twice" (what = "classes"). */
int rg_names_check(const char *what, const char *const *names, int n, char *err,
                   size_t errlen);
/* The JSON list ["a","b",...] of n names, malloc'd (free it); NULL when
 * out of memory. */
char *rg_names_to_json(const char (*names)[RG_NAME_LEN], int n);
/* A JSON list of min..max names into names[] and *n.  RG_EINVAL naming what
 * is wrong ("metadata classes: 1 classes, expected 2..32",
 * "metadata classes[1]: expected a name of 1..47 characters"); what names
 * the list in messages ("metadata classes").  Duplicates are
 * rg_names_check's. */
int rg_names_from_json(const char *json, const char *what, int min, int max,
                       char (*names)[RG_NAME_LEN], int *n, char *err, size_t errlen);

#endif
