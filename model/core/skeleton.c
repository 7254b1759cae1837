/* skeleton.c -- the built-in skeletons of docs/model.md §1 and their checks. */
#include "skeleton.h"
#include "base.h"

#include <string.h>

static const rg_skeleton hh8 = {
    .name = "hh8",
    .n_joints = 8,
    .joints = {"torso", "head", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "hand_l",
               "hand_r"},
    .n_bones = 7,
    .bones = {{0, 1}, {0, 2}, {0, 3}, {2, 4}, {4, 6}, {3, 5}, {5, 7}},
    .n_parts = 3,
    .part_len = {2, 3, 3},
    .parts = {{0, 1}, {2, 4, 6}, {3, 5, 7}},
    .root = 0,
    .facing = {2, 3},
};

static const rg_skeleton sbu15 = {
    .name = "sbu15",
    .n_joints = 15,
    .joints = {"head", "neck", "torso", "shoulder_l", "elbow_l", "hand_l", "shoulder_r",
               "elbow_r", "hand_r", "hip_l", "knee_l", "foot_l", "hip_r", "knee_r", "foot_r"},
    .n_bones = 14,
    .bones = {{0, 1}, {1, 2}, {1, 3}, {3, 4}, {4, 5}, {1, 6}, {6, 7}, {7, 8}, {2, 9}, {9, 10},
              {10, 11}, {2, 12}, {12, 13}, {13, 14}},
    .n_parts = 5,
    .part_len = {3, 3, 3, 3, 3},
    .parts = {{0, 1, 2}, {3, 4, 5}, {6, 7, 8}, {9, 10, 11}, {12, 13, 14}},
    .root = 2,
    .facing = {3, 6},
};

const rg_skeleton *rg_skeleton_builtin(const char *name)
{
    if (name && strcmp(name, "hh8") == 0)
        return &hh8;
    if (name && strcmp(name, "sbu15") == 0)
        return &sbu15;
    return NULL;
}

int rg_skeleton_check(const rg_skeleton *s, char *err, size_t errlen)
{
    int J = s->n_joints;
    if (J < 2 || J > RG_MAX_JOINTS)
        return rg_fail(err, errlen, "skeleton: %d joints, expected 2..%d", J, RG_MAX_JOINTS);
    if (s->n_bones < 0 || s->n_bones > RG_MAX_BONES)
        return rg_fail(err, errlen, "skeleton: %d bones, expected 0..%d", s->n_bones,
                       RG_MAX_BONES);
    for (int b = 0; b < s->n_bones; b++)
        for (int e = 0; e < 2; e++)
            if (s->bones[b][e] < 0 || s->bones[b][e] >= J)
                return rg_fail(err, errlen, "skeleton: bones[%d][%d] = %d is not a joint", b, e,
                               s->bones[b][e]);
    if (s->n_parts < 1 || s->n_parts > RG_MAX_PARTS)
        return rg_fail(err, errlen, "skeleton: %d parts, expected 1..%d", s->n_parts,
                       RG_MAX_PARTS);
    for (int k = 0; k < s->n_parts; k++) {
        if (s->part_len[k] < 1 || s->part_len[k] > J)
            return rg_fail(err, errlen, "skeleton: parts[%d] has %d joints", k, s->part_len[k]);
        for (int i = 0; i < s->part_len[k]; i++)
            if (s->parts[k][i] < 0 || s->parts[k][i] >= J)
                return rg_fail(err, errlen, "skeleton: parts[%d][%d] = %d is not a joint", k, i,
                               s->parts[k][i]);
    }
    if (s->root < 0 || s->root >= J)
        return rg_fail(err, errlen, "skeleton: root %d is not a joint", s->root);
    for (int e = 0; e < 2; e++)
        if (s->facing[e] < 0 || s->facing[e] >= J)
            return rg_fail(err, errlen, "skeleton: facing[%d] = %d is not a joint", e,
                           s->facing[e]);
    if (s->facing[0] == s->facing[1])
        return rg_fail(err, errlen, "skeleton: facing joints must differ");
    return 0;
}
