/* fuzz_bvh.c -- libFuzzer target for the BVH reader (model/data/bvh.c): whatever
 * the bytes, rg_bvh_parse reads a file or fails with a message naming
 * file:line, without reading out of bounds, leaking, allocating beyond what
 * the input can hold, or undefined behaviour.  What it reads goes on
 * through forward kinematics, the joint map onto hh8 and sbu15, and the
 * writer, whose text must parse again to the same hierarchy.  Seeds in
 * tests/fuzz/corpus/bvh/. */
#include "bvh.h"

#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[256];
    rg_bvh b, c;
    err[0] = 0;
    if (rg_bvh_parse((const char *)data, size, "fuzz.bvh", 2000, &b, err, sizeof err) < 0) {
        if (strncmp(err, "fuzz.bvh:", 9) != 0)
            abort(); /* every parse error names the file and line */
        return 0;
    }
    double pos[RG_BVH_MAX_JOINTS * 3], end[RG_BVH_MAX_JOINTS * 3];
    for (int t = -1; t < b.frames && t < 64; t++)
        if (rg_bvh_fk(&b, t, pos, end) < 0)
            abort();
    static const char *const skels[] = {"hh8", "sbu15"};
    for (int k = 0; k < 2; k++) {
        const rg_skeleton *s = rg_skeleton_builtin(skels[k]);
        rg_real *p = NULL;
        int T = 0;
        double units = 0;
        err[0] = 0;
        if (rg_bvh_to_poses(&b, s, 0, 30, 512, &p, &T, &units, err, sizeof err) == 0) {
            rg_bvh out;
            if (rg_bvh_solve(s, NULL, T, p, 30, 100, k, &out, err, sizeof err) == 0)
                rg_bvh_free(&out);
            free(p);
        } else if (!err[0] || p) {
            abort();
        }
    }
    size_t n;
    char *text = rg_bvh_write(&b, &n);
    if (!text)
        abort();
    if (rg_bvh_parse(text, n, "again.bvh", 0, &c, err, sizeof err) < 0)
        abort(); /* what was read is written so that it reads again */
    if (c.n_joints != b.n_joints || c.n_channels != b.n_channels || c.frames != b.frames)
        abort();
    for (int j = 0; j < b.n_joints; j++)
        if (strcmp(c.joints[j].name, b.joints[j].name) != 0 ||
            c.joints[j].parent != b.joints[j].parent ||
            c.joints[j].has_end != b.joints[j].has_end)
            abort();
    rg_bvh_free(&c);
    free(text);
    rg_bvh_free(&b);
    return 0;
}
