/* test_bvh.c -- BVH files (model/data/bvh.c): forward kinematics against answers
 * worked out by hand, the joint map and the units on a CMU-named body, the
 * resampling, every error of the parser (each naming file:line), and the
 * round trip positions -> BVH -> positions for hh8 and sbu15 (exact bone
 * lengths: 1e-5 m; the real hh recordings with their own varying lengths:
 * every bone's direction within 1e-4 rad, positions within the bone-length
 * differences along the chain). */
#include "bvh.h"
#include "test.h"

#include <stdlib.h>

#define HH_FILE TEST_DATA_DIR "/hh/shaking/pair_2_rec_1_user_1.txt"

static int parse(const char *text, rg_bvh *b, char *err, size_t errlen)
{
    return rg_bvh_parse(text, strlen(text), "t.bvh", 0, b, err, errlen);
}

static void fk(const rg_bvh *b, int frame, double *pos, double *end)
{
    CHECK(rg_bvh_fk(b, frame, pos, end) == 0, "fk frame %d", frame);
}

#define CHECK_P(p, x, y, z)                                                                   \
    do {                                                                                      \
        CHECK_NEAR((p)[0], x, 1e-9);                                                          \
        CHECK_NEAR((p)[1], y, 1e-9);                                                          \
        CHECK_NEAR((p)[2], z, 1e-9);                                                          \
    } while (0)

/* ---- forward kinematics by hand ------------------------------------------------ */

static const char *chain_bvh =
    "HIERARCHY\n"
    "ROOT r\n"
    "{\n"
    "  OFFSET 0 0 0\n"
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "  JOINT a\n"
    "  {\n"
    "    OFFSET 1 0 0\n"
    "    CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "    End Site\n"
    "    {\n"
    "      OFFSET 0 2 0\n"
    "    }\n"
    "  }\n"
    "  JOINT b\n"
    "  {\n"
    "    OFFSET 5 5 5\n"
    "    CHANNELS 2 Xposition yrotation\n"
    "  }\n"
    "}\n"
    "MOTION\n"
    "Frames: 4\n"
    "Frame Time: 0.0333333\n"
    "1 2 3 90 0 0   0 0 0   7 0\n"
    "0 0 0 0 90 0   90 0 0  0 90\n"
    "0 0 0 0 0 0    90 90 0 0 0\n"
    "0 0 0 0 0 0    90 0 90 0 0\n";

static void test_fk_by_hand(void)
{
    rg_bvh b;
    char err[256];
    double pos[3 * 3], end[3 * 3];
    CHECK(parse(chain_bvh, &b, err, sizeof err) == 0, "%s", err);
    CHECK(b.n_joints == 3 && b.n_channels == 11 && b.frames == 4, "%d joints %d ch %d frames",
          b.n_joints, b.n_channels, b.frames);
    CHECK_NEAR(b.frame_time, 0.0333333, 1e-12);
    CHECK(b.joints[1].parent == 0 && b.joints[2].parent == 0 && b.joints[0].parent == -1,
          "parents");
    CHECK(b.joints[1].first == 6 && b.joints[2].first == 9, "channel offsets");
    CHECK(b.joints[2].channel[1] == RG_BVH_YROT, "channel names are case-insensitive");
    CHECK(b.joints[1].has_end && !b.joints[2].has_end, "End Sites");
    /* rest: the offsets */
    fk(&b, -1, pos, end);
    CHECK_P(pos + 3, 1, 0, 0);
    CHECK_P(end + 3, 1, 2, 0);
    CHECK_P(pos + 6, 5, 5, 5);
    /* frame 0: root at (1,2,3) turned 90 degrees about z: a's offset (1,0,0)
     * goes to (0,1,0), its End Site (0,2,0) to (-2,0,0); b's Xposition 7
     * replaces its offset's x: (7,5,5) turned is (-5,7,5) */
    fk(&b, 0, pos, end);
    CHECK_P(pos, 1, 2, 3);
    CHECK_P(pos + 3, 1, 3, 3);
    CHECK_P(end + 3, -1, 3, 3);
    CHECK_P(pos + 6, -4, 9, 8);
    CHECK_P(end + 6, -4, 9, 8); /* no End Site: the joint itself */
    /* frame 1: root about x by 90; a about z by 90: End Site (0,2,0) -> Rz
     * (-2,0,0) -> Rx (-2,0,0); b's own rotation moves nothing of its own */
    fk(&b, 1, pos, end);
    CHECK_P(pos + 3, 1, 0, 0);
    CHECK_P(end + 3, -1, 0, 0);
    CHECK_P(pos + 6, 0, -5, 5);
    /* frame 2: Rz(90) Rx(90) (0,2,0) = Rz (0,0,2) = (0,0,2); frame 3:
     * Rz(90) Ry(90) (0,2,0) = Rz (0,2,0) = (-2,0,0) */
    fk(&b, 2, pos, end);
    CHECK_P(end + 3, 1, 0, 2);
    fk(&b, 3, pos, end);
    CHECK_P(end + 3, -1, 0, 0);
    CHECK(rg_bvh_fk(&b, 4, pos, end) == -1 && rg_bvh_fk(&b, -2, pos, end) == -1, "range");
    rg_bvh_free(&b);
    rg_bvh_free(&b); /* twice is harmless */

    /* the same rotations in the other order differ: X then Z */
    const char *xz = "HIERARCHY ROOT r { OFFSET 0 0 0 CHANNELS 2 Xrotation Zrotation "
                     "End Site { OFFSET 0 2 0 } } MOTION Frames: 1 Frame Time: 1 90 90";
    CHECK(parse(xz, &b, err, sizeof err) == 0, "%s", err);
    fk(&b, 0, pos, end);
    CHECK_P(end, -2, 0, 0); /* Rx(90) Rz(90) (0,2,0) = Rx (-2,0,0) */
    rg_bvh_free(&b);
}

/* ---- a CMU-named body (centimetres) ---------------------------------------------- */

/* Hips at 95 cm; legs; a spine to the neck at 145; Head at 153 with its
 * top (End Site) at 179; clavicles (LeftShoulder) and arms out along x
 * (LeftArm at x = 14 cm, LeftForeArm 29 cm further, LeftHand 24 further).
 * prefix: "" (CMU) or "mixamorig:" (Mixamo). */
static char *cmu_body(const char *prefix, double scale, int frames, double frame_time,
                      const char *motion_line)
{
    static const char *fmt =
        "HIERARCHY\nROOT %1$sHips\n{\n OFFSET 0 0 0\n"
        " CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        " JOINT %1$sLeftUpLeg\n {\n  OFFSET %2$g 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "  JOINT %1$sLeftLeg\n  {\n   OFFSET 0 %3$g 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "   JOINT %1$sLeftFoot\n   {\n    OFFSET 0 %4$g 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "    End Site\n    {\n     OFFSET 0 0 %5$g\n    }\n   }\n  }\n }\n"
        " JOINT %1$sRightUpLeg\n {\n  OFFSET -%2$g 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "  JOINT %1$sRightLeg\n  {\n   OFFSET 0 %3$g 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "   JOINT %1$sRightFoot\n   {\n    OFFSET 0 %4$g 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "    End Site\n    {\n     OFFSET 0 0 %5$g\n    }\n   }\n  }\n }\n"
        " JOINT %1$sSpine\n {\n  OFFSET 0 %6$g 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "  JOINT %1$sSpine1\n  {\n   OFFSET 0 %7$g 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "   JOINT %1$sNeck\n   {\n    OFFSET 0 %7$g 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "    JOINT %1$sHead\n    {\n     OFFSET 0 %8$g 0\n     CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "     End Site\n     {\n      OFFSET 0 %9$g 0\n     }\n    }\n   }\n"
        "   JOINT %1$sLeftShoulder\n   {\n    OFFSET %10$g %11$g 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "    JOINT %1$sLeftArm\n    {\n     OFFSET %12$g %13$g 0\n     CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "     JOINT %1$sLeftForeArm\n     {\n      OFFSET %14$g 0 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "      JOINT %1$sLeftHand\n      {\n       OFFSET %15$g 0 0\n       CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "       End Site\n       {\n        OFFSET %16$g 0 0\n       }\n      }\n     }\n    }\n   }\n"
        "   JOINT %1$sRightShoulder\n   {\n    OFFSET -%10$g %11$g 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "    JOINT %1$sRightArm\n    {\n     OFFSET -%12$g %13$g 0\n     CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "     JOINT %1$sRightForeArm\n     {\n      OFFSET -%14$g 0 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "      JOINT %1$sRightHand\n      {\n       OFFSET -%15$g 0 0\n       CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "       End Site\n       {\n        OFFSET -%16$g 0 0\n       }\n      }\n     }\n    }\n   }\n"
        "  }\n }\n}\nMOTION\nFrames: %17$d\nFrame Time: %18$.8f\n";
    double s = scale;
    size_t cap = 16384 + (size_t)frames * (strlen(motion_line) + 64);
    char *out = malloc(cap);
    if (!out)
        return NULL;
    int n = snprintf(out, cap, fmt, prefix, 10.5 * s, -43 * s, -44 * s, 12 * s, 10 * s, 20 * s,
                     8 * s, 26 * s, 3 * s, 18 * s, 11 * s, 2 * s, 29 * s, 24 * s, 8 * s, frames,
                     frame_time);
    for (int t = 0; t < frames && n > 0; t++)
        n += snprintf(out + n, cap - (size_t)n, motion_line, 95 * s + t * s);
    return out;
}

/* 60 channels: the root's 6 and 18 joints' 3; the root at the %g given */
static const char *still_line = "0 %g 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 "
                                "0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0\n";

static void test_map_and_units(void)
{
    const rg_skeleton *hh8 = rg_skeleton_builtin("hh8"), *sbu = rg_skeleton_builtin("sbu15");
    char err[512], desc[2048];
    struct {
        const char *prefix;
        double scale, units;
    } cases[] = {{"", 1, 100}, {"mixamorig:", 1, 100}, {"", 0.01, 1}, {"", 10, 1000},
                 {"", 1 / 2.54, RG_BVH_INCHES}, {"", 0.45 / 2.54, RG_BVH_CMU}};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        char *text = cmu_body(cases[c].prefix, cases[c].scale, 2, 1 / 30.0, still_line);
        rg_bvh b;
        rg_bvh_map map;
        double units = 0, ratio = 0;
        CHECK(text && parse(text, &b, err, sizeof err) == 0, "case %zu: %s", c, err);
        CHECK(b.n_joints == 19 && b.n_channels == 60, "%d joints %d channels", b.n_joints,
              b.n_channels);
        CHECK(rg_bvh_map_make(&b, hh8, &map, err, sizeof err) == 0, "%s", err);
        CHECK(rg_bvh_detect_units(&b, hh8, &map, &units, &ratio, err, sizeof err) == 0, "%s", err);
        CHECK_NEAR(units, cases[c].units, 1e-12);
        CHECK_NEAR(ratio / cases[c].units, 1, 0.01); /* the body is the nominal adult */
        /* the poses: metres; the rest pose is the nominal adult, hips at 0.95 */
        rg_real *p = NULL;
        int T = 0;
        double used = 0;
        CHECK(rg_bvh_to_poses(&b, hh8, 0, 0, 0, &p, &T, &used, err, sizeof err) == 0, "%s", err);
        CHECK(T == 2 && used == cases[c].units, "T %d units %g", T, used);
        if (p) {
            static const double want[8][3] = {{0, 1.30, 0},     {0, 1.66, 0},
                                              {0.14, 1.45, 0},  {-0.14, 1.45, 0},
                                              {0.43, 1.45, 0},  {-0.43, 1.45, 0},
                                              {0.67, 1.45, 0},  {-0.67, 1.45, 0}};
            for (int j = 0; j < 8; j++)
                for (int k = 0; k < 3; k++) {
                    CHECK_NEAR(p[3 * j + k], want[j][k], 1e-5);
                    /* frame 1: the root rose one unit */
                    CHECK_NEAR(p[24 + 3 * j + k], want[j][k] + (k == 1) * cases[c].scale / cases[c].units * 1, 1e-5);
                }
        }
        free(p);
        if (c == 0) {
            rg_bvh_map_describe(&b, hh8, &map, desc, sizeof desc);
            CHECK(strstr(desc, "torso") && strstr(desc, "0.35 LeftArm") &&
                      strstr(desc, "0.15 LeftUpLeg") && strstr(desc, "Head End Site") &&
                      strstr(desc, "elbow_l     <- LeftForeArm"),
                  "%s", desc);
            /* sbu15: legs, neck, torso halfway */
            CHECK(rg_bvh_to_poses(&b, sbu, 0, 0, 0, &p, &T, &used, err, sizeof err) == 0, "%s", err);
            if (p) {
                CHECK_NEAR(p[3 * 1 + 1], 1.45, 1e-5);  /* neck */
                CHECK_NEAR(p[3 * 2 + 1], 1.20, 1e-5);  /* torso */
                CHECK_NEAR(p[3 * 11 + 1], 0.08, 1e-5); /* foot_l */
                CHECK_NEAR(p[3 * 12 + 0], -0.105, 1e-5); /* hip_r */
            }
            free(p);
        }
        rg_bvh_free(&b);
        free(text);
    }
    /* a body of 60 cm (a doll): neither cm nor inches, so it asks */
    char *text = cmu_body("", 0.6, 1, 1 / 30.0, still_line);
    rg_bvh b;
    rg_real *p = NULL;
    int T;
    double used;
    CHECK(parse(text, &b, err, sizeof err) == 0, "%s", err);
    CHECK(rg_bvh_to_poses(&b, hh8, 0, 0, 0, &p, &T, &used, err, sizeof err) == -1 &&
              strstr(err, "cannot tell the units") && strstr(err, "give the units"),
          "%s", err);
    CHECK(rg_bvh_to_poses(&b, hh8, 100, 0, 0, &p, &T, &used, err, sizeof err) == 0, "%s", err);
    free(p);
    rg_bvh_free(&b);
    free(text);
    /* a file without arms cannot make hh8 */
    const char *legs = "HIERARCHY ROOT Hips { OFFSET 0 0 0 CHANNELS 3 Xposition Yposition "
                       "Zposition JOINT Head { OFFSET 0 10 0 } } MOTION Frames: 1 "
                       "Frame Time: 0.1 0 0 0";
    CHECK(parse(legs, &b, err, sizeof err) == 0, "%s", err);
    CHECK(rg_bvh_to_poses(&b, hh8, 100, 0, 0, &p, &T, &used, err, sizeof err) == -1 &&
              strstr(err, "joint torso needs both shoulders") && strstr(err, "LeftArm"),
          "%s", err);
    rg_bvh_free(&b);
    const char *noelbow = "HIERARCHY ROOT Hips { OFFSET 0 0 0 CHANNELS 3 Xposition Yposition "
                          "Zposition JOINT Head { OFFSET 0 10 0 } JOINT upper_arm.L { OFFSET 1 0 0 } "
                          "JOINT upper_arm.R { OFFSET -1 0 0 } } MOTION Frames: 1 Frame Time: 0.1 0 0 0";
    CHECK(parse(noelbow, &b, err, sizeof err) == 0, "%s", err);
    CHECK(rg_bvh_to_poses(&b, hh8, 100, 0, 0, &p, &T, &used, err, sizeof err) == -1 &&
              strstr(err, "joint elbow_l: the BVH has none of LeftForeArm"),
          "%s", err);
    rg_bvh_free(&b);
}

static void test_resample(void)
{
    /* 120 frames a second for 1 s (121 frames), the root rising 1 cm a frame:
     * at 30 fps, 31 frames, 4 cm apart; at 45 fps the frames fall between */
    const rg_skeleton *hh8 = rg_skeleton_builtin("hh8");
    char *text = cmu_body("", 1, 121, 1 / 120.0, still_line), err[256];
    rg_bvh b;
    rg_real *p = NULL;
    int T;
    double used;
    CHECK(parse(text, &b, err, sizeof err) == 0, "%s", err);
    CHECK(rg_bvh_to_poses(&b, hh8, 0, 30, 0, &p, &T, &used, err, sizeof err) == 0, "%s", err);
    CHECK(T == 31, "%d frames at 30 fps", T);
    if (p)
        for (int t = 0; t < T; t++)
            CHECK_NEAR(p[(size_t)t * 24 + 1], 1.30 + 0.04 * t, 1e-5);
    free(p);
    CHECK(rg_bvh_to_poses(&b, hh8, 0, 45, 0, &p, &T, &used, err, sizeof err) == 0, "%s", err);
    CHECK(T == 46, "%d frames at 45 fps", T);
    if (p)
        CHECK_NEAR(p[1 * 24 + 1], 1.30 + 0.01 * 120.0 / 45, 1e-5); /* between frames 2 and 3 */
    free(p);
    CHECK(rg_bvh_to_poses(&b, hh8, 0, 30, 20, &p, &T, &used, err, sizeof err) == -1 &&
              strstr(err, "31 frames at the model's frame rate, more than the limit of 20"),
          "%s", err);
    CHECK(rg_bvh_to_poses(&b, hh8, 0, -1, 0, &p, &T, &used, err, sizeof err) == -1 &&
              strstr(err, "fps"),
          "%s", err);
    rg_bvh_free(&b);
    free(text);
}

/* ---- the parser's errors ----------------------------------------------------- */

static void test_parse_errors(void)
{
    static const char *const H = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation "
                                 "Yrotation Zrotation\n";
    static const char *const M = "}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n";
    char big[400];
    snprintf(big, sizeof big, "HIERARCHY\nROOT %070d\n{", 1);
    struct {
        const char *head, *body, *want;
    } cases[] = {
        {"", "", "t.bvh:1: expected HIERARCHY, got the end of the file (not a BVH file?)"},
        {"hierarchy", "", "t.bvh:1: expected HIERARCHY"},
        {"HIERARCHY\n\nFOO", "", "t.bvh:3: expected ROOT, got \"FOO\""},
        {"HIERARCHY\nROOT {", "", "t.bvh:2: ROOT: expected a name, got \"{\""},
        {big, "", "t.bvh:2: ROOT \"000000000000000000000000...\": the name has 70 bytes, at most 63"},
        {"HIERARCHY\nROOT r\nOFFSET", "", "t.bvh:3: expected {, got \"OFFSET\""},
        {"HIERARCHY\nROOT r\x01s", "", "t.bvh:2: ROOT \"r?s\": a control character (byte 1) in the name"},
        {"HIERARCHY\nROOT r\n{\nCHANNELS", "", "t.bvh:4: ROOT r: expected OFFSET, got \"CHANNELS\""},
        {"HIERARCHY\nROOT r\n{\nOFFSET 0 x 0", "", "t.bvh:4: OFFSET: expected a number, got \"x\""},
        {"HIERARCHY\nROOT r\n{\nOFFSET 0 1e9 0", "", "t.bvh:4: OFFSET: \"1e9\" is out of range"},
        {"HIERARCHY\nROOT r\n{\nOFFSET 0 nan 0", "", "t.bvh:4: OFFSET: \"nan\" is out of range"},
        {"HIERARCHY\nROOT r\n{\nOFFSET 0 0", "", "t.bvh:4: OFFSET: expected a number, got the end"},
        {"HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 7", "", "t.bvh:5: CHANNELS: 7 channels, expected 0..6"},
        {"HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS -1", "", "t.bvh:5: CHANNELS: expected a count, got \"-1\""},
        {"HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 99999999999", "", "t.bvh:5: CHANNELS: expected a count"},
        {"HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 1 Wrotation", "",
         "t.bvh:5: CHANNELS of r: \"Wrotation\" is not a channel"},
        {"HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 2 Xrotation\nXROTATION", "",
         "t.bvh:6: CHANNELS of r: Xrotation given twice"},
        {H, "End Site\n{\nOFFSET 0 0 0\n}\nEnd Site", "t.bvh:10: End Site: r has one already"},
        {H, "End\n{", "t.bvh:7: expected Site, got \"{\""},
        {H, "End Site\n{\nOFFSET 0 0 x\n}", "t.bvh:8: End Site OFFSET: expected a number"},
        {H, "End Site\n{\nOFFSET 0 0 0\nOFFSET", "t.bvh:9: expected }, got \"OFFSET\""},
        {H, "JOINT\n", "t.bvh:7: JOINT: expected a name, got the end of the file"},
        {H, "JOINT a\n{\nOFFSET 0 0 0\nOOPS", "t.bvh:9: in a: expected JOINT, End Site or }, got \"OOPS\""},
        {H, "", "t.bvh:6: in r: expected JOINT, End Site or }, got the end of the file"},
        {H, "}\nROOT s", "t.bvh:7: a second ROOT: one skeleton a file is read"},
        {H, "}\nMOTON", "t.bvh:7: expected MOTION after the hierarchy, got \"MOTON\""},
        {"HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n}\nMOTION", "", "t.bvh:6: no joint has CHANNELS: nothing moves"},
        {H, "}\nMOTION\nFrame: 1", "t.bvh:8: expected Frames:, got \"Frame:\""},
        {H, "}\nMOTION\nFrames 1", "t.bvh:8: expected :, got \"1\""},
        {H, "}\nMOTION\nFrames: x", "t.bvh:8: Frames: expected a count, got \"x\""},
        {H, "}\nMOTION\nFrames: 1\nTime: 1", "t.bvh:9: expected Frame Time:, got \"Time:\""},
        {H, "}\nMOTION\nFrames: 1\nFrame Tim: 1", "t.bvh:9: expected Frame Time:, got Frame \"Tim:\""},
        {H, "}\nMOTION\nFrames: 1\nFrame Time: 0\n0 0 0", "t.bvh:9: Frame Time: 0 seconds, expected more than 0"},
        {H, "}\nMOTION\nFrames: 1\nFrame Time: 11\n0 0 0", "t.bvh:9: Frame Time: 11 seconds"},
        {H, "}\nMOTION\nFrames: 100\nFrame Time: 0.1\n0 0 0", "t.bvh:8: Frames: 100 frames of 3 values cannot fit in the"},
        {H, "}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n0 x 0", "t.bvh:11: frame 1, r Yrotation: expected a number, got \"x\""},
        {H, "}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n0 1e300 0", "t.bvh:11: frame 1, r Yrotation: \"1e300\" is out of range"},
        {H, "}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n0 0", "t.bvh:11: the file ends in frame 1 of 2 (after 5 values of 6)"},
        {H, "}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n0", "t.bvh:11: \"0\" after the 1 frames that Frames: gives"},
        {H, "}\nMOTION\nFrames: 3\nFrame Time: 0.1\n0 0 0 0 0 0 0 0 0", "t.bvh:8: Frames: 3, more than the limit of 2"},
    };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        char text[1024], err[512] = "";
        rg_bvh b;
        snprintf(text, sizeof text, "%s%s", cases[c].head, cases[c].body);
        int limit = strstr(cases[c].want, "limit") ? 2 : 0;
        int rc = rg_bvh_parse(text, strlen(text), "t.bvh", limit, &b, err, sizeof err);
        CHECK(rc == -1 && strstr(err, cases[c].want), "case %zu: got \"%s\", want \"%s\"", c, err,
              cases[c].want);
        CHECK(b.joints == NULL && b.motion == NULL && b.n_joints == 0, "case %zu: not emptied", c);
    }
    /* the good file these were cut from parses; so do a BOM and "Frames :" */
    char text[1024], err[256];
    rg_bvh b;
    snprintf(text, sizeof text, "%s%s", H, M);
    CHECK(parse(text, &b, err, sizeof err) == 0, "%s", err);
    rg_bvh_free(&b);
    snprintf(text, sizeof text, "\xef\xbb\xbf%s}\nMOTION\nFrames : 1\nFrame Time : 0.1\n0 0 0", H);
    CHECK(parse(text, &b, err, sizeof err) == 0, "%s", err);
    rg_bvh_free(&b);
    /* more than RG_BVH_MAX_JOINTS joints */
    size_t cap = 64 + (RG_BVH_MAX_JOINTS + 2) * 40;
    char *many = malloc(cap);
    int n = snprintf(many, cap, "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n");
    for (int j = 0; j < RG_BVH_MAX_JOINTS; j++)
        n += snprintf(many + n, cap - (size_t)n, "JOINT j%d { OFFSET 0 0 0 }\n", j);
    CHECK(rg_bvh_parse(many, (size_t)n, "many.bvh", 0, &b, err, sizeof err) == -1 &&
              strstr(err, "many.bvh:260: JOINT: more than 256 joints"),
          "%s", err);
    free(many);
    /* the text need not end in a NUL: a length cuts it */
    snprintf(text, sizeof text, "%s%sGARBAGE", H, M);
    CHECK(rg_bvh_parse(text, strlen(text) - 7, "t.bvh", 0, &b, err, sizeof err) == 0, "%s", err);
    rg_bvh_free(&b);
    CHECK(rg_bvh_parse(NULL, 0, "t.bvh", 0, &b, err, sizeof err) == -1, "NULL text");
}

/* ---- out and back ------------------------------------------------------------ */

static unsigned long long rng = 12345;
static double uniform(void)
{
    rng = rng * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(rng >> 11) / 9007199254740992.0;
}

/* Positions with exact bone lengths len[]: from each joint's parent (in
 * the skeleton's tree from its root), a random direction around down-ish. */
static void random_poses(const rg_skeleton *s, const double *len, int T, rg_real *p)
{
    int done[RG_MAX_JOINTS];
    for (int t = 0; t < T; t++) {
        rg_real *q = p + (size_t)t * s->n_joints * 3;
        memset(done, 0, sizeof done);
        q[3 * s->root] = (rg_real)(uniform() - 0.5);
        q[3 * s->root + 1] = (rg_real)(1 + 0.2 * uniform());
        q[3 * s->root + 2] = (rg_real)(uniform() - 0.5);
        done[s->root] = 1;
        for (int pass = 0; pass < s->n_joints; pass++)
            for (int k = 0; k < s->n_bones; k++)
                for (int e = 0; e < 2; e++) {
                    int a = s->bones[k][e], c = s->bones[k][1 - e];
                    if (!done[a] || done[c])
                        continue;
                    double d[3];
                    double n;
                    do {
                        for (int i = 0; i < 3; i++)
                            d[i] = 2 * uniform() - 1;
                        n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                    } while (n < 0.1 || n > 1);
                    for (int i = 0; i < 3; i++)
                        q[3 * c + i] = (rg_real)(q[3 * a + i] + len[k] * d[i] / n);
                    done[c] = 1;
                }
    }
}

/* max |FK(BVH) - poses| over frames and joints, through the text when text. */
static double round_trip(const rg_skeleton *s, const double *len, int T, const rg_real *p,
                         double units, int text, int stretch, rg_bvh *keep)
{
    rg_bvh b, c;
    rg_bvh_map map;
    char err[256];
    CHECK(rg_bvh_solve(s, len, T, p, 30, units, stretch, &b, err, sizeof err) == 0, "%s", err);
    if (text) {
        size_t n;
        char *t = rg_bvh_write(&b, &n);
        CHECK(t && n == strlen(t), "write");
        CHECK(rg_bvh_parse(t, n, "out.bvh", 0, &c, err, sizeof err) == 0, "%s", err);
        free(t);
        rg_bvh_free(&b);
        b = c;
    }
    CHECK(rg_bvh_map_make(&b, s, &map, err, sizeof err) == 0, "%s", err);
    for (int j = 0; j < s->n_joints; j++) /* joint for joint, by name */
        CHECK(map.src[j][0] >= 0 && map.w[j][0] == 1 && map.src[j][1] < 0 &&
                  strcmp(b.joints[map.src[j][0]].name, s->joints[j]) == 0,
              "joint %s", s->joints[j]);
    double e = rg_bvh_max_error(&b, &map, units, T, p);
    if (keep)
        *keep = b;
    else
        rg_bvh_free(&b);
    return e;
}

static void test_round_trip_exact(void)
{
    const char *names[] = {"hh8", "sbu15"};
    for (int i = 0; i < 2; i++) {
        const rg_skeleton *s = rg_skeleton_builtin(names[i]);
        enum { T = 50 };
        double len[RG_MAX_BONES];
        for (int k = 0; k < s->n_bones; k++)
            len[k] = 0.1 + 0.3 * uniform();
        rg_real *p = malloc(sizeof *p * T * s->n_joints * 3);
        random_poses(s, len, T, p);
        double e_mem = round_trip(s, len, T, p, 1, 0, 0, NULL);
        double e_cm = round_trip(s, len, T, p, 100, 1, 0, NULL);
        double e_m = round_trip(s, len, T, p, 1, 1, 0, NULL);
        /* float poses (1e-7 relative) and, in the text, 6 decimals of a cm */
        CHECK(e_mem < 2e-6, "%s: in memory %g m", names[i], e_mem);
        CHECK(e_cm < 1e-5, "%s: through centimetres %g m", names[i], e_cm);
        CHECK(e_m < 2e-5, "%s: through metres %g m", names[i], e_m);
        printf("  %s exact lengths: max error %.2g m (memory), %.2g m (cm text), %.2g m (m text)\n",
               names[i], e_mem, e_cm, e_m);
        /* the hierarchy: branch joints for secondary children */
        rg_bvh b;
        char err[256];
        CHECK(rg_bvh_solve(s, len, T, p, 30, 100, 0, &b, err, sizeof err) == 0, "%s", err);
        if (i == 0)
            CHECK(b.n_joints == 10 && rg_bvh_find(&b, "torso_to_shoulder_l") == 2 &&
                      rg_bvh_find(&b, "torso_to_shoulder_r") == 6 &&
                      b.joints[rg_bvh_find(&b, "shoulder_l")].parent == 2 &&
                      b.joints[rg_bvh_find(&b, "head")].parent == 0 && b.n_channels == 6 + 9 * 3,
                  "hh8 hierarchy: %d joints", b.n_joints);
        else
            CHECK(b.n_joints == 19 && rg_bvh_find(&b, "torso_to_hip_l") >= 0 &&
                      rg_bvh_find(&b, "neck_to_shoulder_r") >= 0 &&
                      b.joints[rg_bvh_find(&b, "neck")].parent == 0,
                  "sbu15 hierarchy: %d joints", b.n_joints);
        CHECK_NEAR(b.frame_time, 1 / 30.0, 1e-12);
        rg_bvh_free(&b);
        /* wrong lengths: the error is what they are off by, at most along a chain */
        double off[RG_MAX_BONES];
        for (int k = 0; k < s->n_bones; k++)
            off[k] = len[k] + 0.01;
        double e_off = round_trip(s, off, T, p, 100, 1, 0, NULL);
        CHECK(e_off > 0.0099 && e_off < 0.01 * 4 + 1e-5, "%s: lengths 1 cm long: %g m", names[i],
              e_off);
        /* stretch follows the frames' own lengths, whatever bone_len says */
        double e_st = round_trip(s, off, T, p, 100, 1, 1, NULL);
        CHECK(e_st < 1e-5, "%s: stretch %g m", names[i], e_st);
        free(p);
    }
}

/* The rest pose in, rotations of 0 out; a turn about y is the root's alone,
 * and its Euler angles do not jump when it passes 180 degrees. */
static void test_rest_and_heading(void)
{
    const rg_skeleton *s = rg_skeleton_builtin("hh8");
    static const double rest[8][3] = {{0, 1.30, 0},    {0, 1.66, 0},   {0.14, 1.45, 0},
                                      {-0.14, 1.45, 0}, {0.43, 1.45, 0}, {-0.43, 1.45, 0},
                                      {0.67, 1.45, 0},  {-0.67, 1.45, 0}};
    enum { T = 73 };
    rg_real p[T * 8 * 3];
    for (int t = 0; t < T; t++) {
        double a = t * 10 / 57.29577951308232; /* 10 degrees a frame, two turns */
        for (int j = 0; j < 8; j++) {
            p[(t * 8 + j) * 3] = (rg_real)(cos(a) * rest[j][0] + sin(a) * rest[j][2]);
            p[(t * 8 + j) * 3 + 1] = (rg_real)rest[j][1];
            p[(t * 8 + j) * 3 + 2] = (rg_real)(-sin(a) * rest[j][0] + cos(a) * rest[j][2]);
        }
    }
    rg_bvh b;
    char err[256];
    CHECK(rg_bvh_solve(s, NULL, T, p, 30, 100, 0, &b, err, sizeof err) == 0, "%s", err);
    for (int c = 3; c < b.n_channels; c++)
        if (c != 5) /* the root's Yrotation */
            CHECK(fabs(b.motion[c]) < 1e-3, "frame 0 channel %d: %g", c, b.motion[c]);
    for (int t = 1; t < T; t++) {
        const double *v = b.motion + (size_t)t * b.n_channels;
        CHECK_NEAR(v[5] - v[5 - b.n_channels], 10, 1e-3); /* unwrapped, no jump */
        for (int c = 6; c < b.n_channels; c++)
            CHECK(fabs(v[c]) < 1e-3, "frame %d channel %d: %g", t, c, v[c]);
    }
    CHECK_NEAR(b.motion[(size_t)(T - 1) * b.n_channels + 5], 720, 1e-3);
    rg_bvh_free(&b);
    /* gimbal lock: the head straight forward (x rotation of 90 degrees) */
    rg_real q[8 * 3];
    for (int j = 0; j < 8; j++)
        for (int k = 0; k < 3; k++)
            q[3 * j + k] = (rg_real)rest[j][k];
    q[3 * 1 + 1] = (rg_real)1.30;
    q[3 * 1 + 2] = (rg_real)0.36;
    double len[7] = {0.36, 0, 0, 0, 0, 0, 0};
    double e = round_trip(s, len, 1, q, 100, 1, 0, NULL);
    CHECK(e < 1e-5, "gimbal: %g m", e);
    /* the head straight down, and the forearm folded back onto the upper
     * arm (the shortest arc's half turn) */
    q[3 * 1 + 1] = (rg_real)(1.30 - 0.36);
    q[3 * 1 + 2] = 0;
    q[3 * 6] = (rg_real)(0.43 - 0.24);
    e = round_trip(s, len, 1, q, 100, 1, 0, NULL);
    CHECK(e < 1e-5, "half turn: %g m", e);
}

static void test_solve_errors(void)
{
    const rg_skeleton *hh8 = rg_skeleton_builtin("hh8");
    rg_real p[8 * 3] = {0};
    rg_bvh b;
    char err[256];
    CHECK(rg_bvh_solve(hh8, NULL, 1, p, 30, 100, 0, &b, err, sizeof err) == -1 &&
              strstr(err, "bone torso-head has no length"),
          "%s", err);
    for (int j = 0; j < 8; j++)
        p[3 * j] = (rg_real)(0.1 * j);
    p[5] = NAN;
    CHECK(rg_bvh_solve(hh8, NULL, 1, p, 30, 100, 0, &b, err, sizeof err) == -1 &&
              strstr(err, "frame 0 joint 1: not a finite number"),
          "%s", err);
    p[5] = 0;
    CHECK(rg_bvh_solve(hh8, NULL, 0, p, 30, 100, 0, &b, err, sizeof err) == -1 &&
              strstr(err, "no frames"),
          "%s", err);
    CHECK(rg_bvh_solve(hh8, NULL, 1, p, 0, 100, 0, &b, err, sizeof err) == -1 && strstr(err, "fps"),
          "%s", err);
    CHECK(rg_bvh_solve(hh8, NULL, 1, p, 30, 0, 0, &b, err, sizeof err) == -1 && strstr(err, "units"),
          "%s", err);
    double big[7] = {500, 0, 0, 0, 0, 0, 0};
    CHECK(rg_bvh_solve(hh8, big, 1, p, 30, 100, 0, &b, err, sizeof err) == -1 &&
              strstr(err, "500 m long"),
          "%s", err);
    rg_skeleton cyc = *hh8;
    cyc.bones[6][1] = 0; /* elbow_r - torso instead of elbow_r - hand_r */
    CHECK(rg_bvh_solve(&cyc, NULL, 1, p, 30, 100, 0, &b, err, sizeof err) == -1 &&
              strstr(err, "cycle"),
          "%s", err);
    rg_skeleton sp = *hh8;
    strcpy(sp.joints[3], "shoulder r");
    CHECK(rg_bvh_solve(&sp, NULL, 1, p, 30, 100, 0, &b, err, sizeof err) == -1 &&
              strstr(err, "cannot be a BVH name"),
          "%s", err);
    CHECK(rg_bvh_units_parse("cm") == 100 && rg_bvh_units_parse("auto") == 0 &&
              rg_bvh_units_parse("ft") == -1 && strcmp(rg_bvh_units_name(RG_BVH_INCHES), "in") == 0,
          "units names");
}

/* The real recordings: bone lengths vary frame to frame (the Kinect's), so
 * the BVH (mean lengths) keeps every bone's direction and is off by the
 * lengths' deviation, summed along the chain from the root. */
static void test_round_trip_real(void)
{
    TEST_NEED_DATA(HH_FILE);
    FILE *f = fopen(HH_FILE, "r");
    if (!f) {
        CHECK(0, "%s: cannot open", HH_FILE);
        return;
    }
    enum { T = 200, J = 8 };
    rg_real *p = malloc(sizeof *p * T * J * 3);
    int t = 0;
    char line[4096];
    while (t < T && fgets(line, sizeof line, f)) {
        char *s = line;
        strtod(s, &s);
        strtod(s, &s);
        for (int k = 0; k < J * 3; k++)
            p[t * J * 3 + k] = (rg_real)(strtod(s, &s) / 1000);
        t++;
    }
    fclose(f);
    CHECK(t == T, "%d frames", t);
    const rg_skeleton *s = rg_skeleton_builtin("hh8");
    rg_bvh b;
    double e = round_trip(s, NULL, T, p, 100, 1, 0, &b);
    double pos[RG_BVH_MAX_JOINTS * 3], worst_dir = 0, worst_excess = 0;
    double mean[7] = {0};
    for (int i = 0; i < T; i++)
        for (int k = 0; k < 7; k++) {
            const rg_real *q = p + i * J * 3;
            int a = s->bones[k][0], c = s->bones[k][1];
            mean[k] += sqrt(pow(q[3 * c] - q[3 * a], 2) + pow(q[3 * c + 1] - q[3 * a + 1], 2) +
                            pow(q[3 * c + 2] - q[3 * a + 2], 2)) / T;
        }
    for (int i = 0; i < T; i++) {
        rg_bvh_fk(&b, i, pos, NULL);
        const rg_real *q = p + i * J * 3;
        double chain[8] = {0}; /* summed |length - mean| from the root */
        for (int k = 0; k < 7; k++) {
            int a = s->bones[k][0], c = s->bones[k][1];
            int na = rg_bvh_find(&b, s->joints[a]), nc = rg_bvh_find(&b, s->joints[c]);
            double d1[3], d2[3], n1 = 0, n2 = 0, dot = 0;
            for (int x = 0; x < 3; x++) {
                d1[x] = q[3 * c + x] - q[3 * a + x];
                d2[x] = (pos[3 * nc + x] - pos[3 * na + x]) / 100;
                n1 += d1[x] * d1[x];
                n2 += d2[x] * d2[x];
                dot += d1[x] * d2[x];
            }
            n1 = sqrt(n1);
            n2 = sqrt(n2);
            worst_dir = fmax(worst_dir, acos(fmin(1, dot / (n1 * n2))));
            chain[c] = chain[a] + fabs(n1 - mean[k]);
        }
        for (int j = 0; j < J; j++) {
            int n = rg_bvh_find(&b, s->joints[j]);
            double d = 0;
            for (int x = 0; x < 3; x++)
                d += pow(pos[3 * n + x] / 100 - q[3 * j + x], 2);
            worst_excess = fmax(worst_excess, sqrt(d) - chain[j]);
        }
    }
    /* stretch: the bones at each frame's own length, so exact */
    double e_stretch = round_trip(s, NULL, T, p, 100, 1, 1, NULL);
    printf("  hh8 real recording, rigid at mean lengths: max position error %.3g m (the "
           "Kinect's bone-length changes), bone directions within %.2g rad; stretch: %.2g m\n",
           e, worst_dir, e_stretch);
    CHECK(worst_dir < 1e-4, "direction off by %g rad", worst_dir);
    CHECK(worst_excess < 1e-5, "error beyond the chain's length deviation: %g m", worst_excess);
    CHECK(e > 0.01, "the recording's bone lengths do vary: %g m", e);
    CHECK(e_stretch < 1e-5, "stretch: %g m", e_stretch);
    rg_bvh_free(&b);
    free(p);
}

int main(void)
{
    RUN(test_fk_by_hand);
    RUN(test_map_and_units);
    RUN(test_resample);
    RUN(test_parse_errors);
    RUN(test_round_trip_exact);
    RUN(test_rest_and_heading);
    RUN(test_solve_errors);
    RUN(test_round_trip_real);
    TEST_END();
}
