/* bvh.h -- BVH motion files (Biovision Hierarchy) in and out.  Prefix rg_bvh_.
 *
 * In: rg_bvh_parse reads the text of a BVH file (HIERARCHY with one ROOT,
 * JOINTs and End Sites, OFFSET, CHANNELS of Xposition..Zrotation in any order
 * and subset; MOTION with "Frames:" and "Frame Time:" and the values);
 * rg_bvh_fk gives a frame's joint positions; rg_bvh_to_poses maps those onto
 * a skeleton of the model (hh8, sbu15, or one whose joint names the file
 * has), in metres, y up, optionally resampled to the model's frame rate.
 *
 * Out: rg_bvh_solve builds a BVH from a skeleton, its bone lengths and a
 * sequence of positions (rotations solved per bone, see below), and
 * rg_bvh_write prints it.
 *
 * Conventions (those of Blender's and three.js's BVH readers):
 *   - A joint's local rotation is the product of its rotation channels in
 *     file order: channels "Zrotation Xrotation Yrotation" with values
 *     (a, b, c) degrees are R = Rz(a) Rx(b) Ry(c), acting on column vectors.
 *   - A joint's position is parent position + G_parent * t, where G_parent
 *     is the parent's global rotation and t its OFFSET, in which a position
 *     channel, when the joint has one, replaces that component (so a root
 *     with Xposition.. channels is placed at their values; roots' OFFSETs
 *     are zero in practice anyway).  An End Site is placed the same way
 *     under its joint.
 *   - y is up (the BVH convention); lengths are the file's own units.
 *
 * Parsing is bounded: at most RG_BVH_MAX_JOINTS joints, names of less than
 * RG_BVH_NAME_LEN bytes, and frames x channels values only once the file
 * has been seen to be long enough to hold them (each value takes at least
 * two bytes), and at most max_frames frames.  Errors name the file and the
 * line: "walk.bvh:12: CHANNELS: 7 channels, expected 0..6". */
#ifndef RG_BVH_H
#define RG_BVH_H

#include <stddef.h>

#include "react.h"

#define RG_BVH_MAX_JOINTS 256
#define RG_BVH_NAME_LEN 64

/* Channel kinds. */
enum { RG_BVH_XPOS, RG_BVH_YPOS, RG_BVH_ZPOS, RG_BVH_XROT, RG_BVH_YROT, RG_BVH_ZROT };

typedef struct rg_bvh_joint {
    char name[RG_BVH_NAME_LEN];
    int parent;       /* index of the parent joint; -1 for the root */
    double offset[3]; /* OFFSET, file units */
    int n_channels;   /* 0..6 */
    int channel[6];   /* RG_BVH_* in file order */
    int first;        /* index of its first channel within a frame's values */
    int has_end;      /* 1 when it has an End Site */
    double end[3];    /* the End Site's OFFSET */
} rg_bvh_joint;

typedef struct rg_bvh {
    int n_joints;
    rg_bvh_joint *joints; /* [n_joints], parents before children */
    int n_channels;       /* values per frame */
    int frames;
    double frame_time;    /* seconds per frame */
    double *motion;       /* [frames][n_channels]; degrees, file units */
} rg_bvh;

/* Parse text[0..len) (need not be NUL-terminated); name is the file name
 * used in messages.  max_frames <= 0: no limit but the file's size.  On
 * failure *out is empty (rg_bvh_free on it is harmless). */
int rg_bvh_parse(const char *text, size_t len, const char *name, int max_frames, rg_bvh *out,
                 char *err, size_t errlen);
void rg_bvh_free(rg_bvh *b);

/* Index of the joint called name (exact), or -1. */
int rg_bvh_find(const rg_bvh *b, const char *name);

/* Forward kinematics.  frame -1 is the rest pose (every channel 0, the
 * root at its OFFSET).  pos: [n_joints][3]; end (or NULL): [n_joints][3],
 * the End Site's position of joints that have one, else the joint's own.
 * -1 when frame is out of range. */
int rg_bvh_fk(const rg_bvh *b, int frame, double *pos, double *end);

/* ---- onto a skeleton of the model ------------------------------------------
 *
 * The joint map.  A skeleton joint is taken from the BVH joint of exactly
 * its name when there is one (so a BVH that rg_bvh_solve wrote maps back
 * joint for joint); else from the landmarks of a human skeleton found by
 * the usual names of CMU, Mixamo ("mixamorig:" and other "prefix:" are
 * ignored), Blender/Rigify, Unity/VRM, DAZ/Poser and Biovision files.  Names
 * are compared lowercased without "_", ".", "-" and spaces:
 *
 *   hips        Hips, Hip, Pelvis, Root (else the BVH's root joint)
 *   neck        Neck, Neck1
 *   head        Head
 *   shoulder_l  LeftArm, LeftUpperArm, LeftUpArm, upper_arm.L, lShldr, LeftShoulderJoint
 *   elbow_l     LeftForeArm, LeftLowerArm, LeftLowArm, forearm.L, lForeArm, LeftElbow
 *   hand_l      LeftHand, hand.L, lHand, LeftWrist
 *   hip_l       LeftUpLeg, LeftUpperLeg, LeftThigh, thigh.L, lThigh, LeftHip
 *   knee_l      LeftLeg, LeftLowerLeg, LeftLowLeg, shin.L, lShin, LeftKnee
 *   foot_l      LeftFoot, foot.L, lFoot, LeftAnkle
 *   (and _r: Right..., ....R, r...)
 *
 * ("LeftShoulder" is the clavicle in CMU and Mixamo files, so it is not a
 * shoulder here.)  The skeleton's joints are then:
 *
 *   shoulder_*, elbow_*, hand_*, hip_*, knee_*, foot_*   the landmark of that name
 *   head    the head's centre, as a Kinect tracks it: halfway from the Head
 *           joint (the base of the skull) to its End Site (the top), or the
 *           Head joint when it has no End Site and no child
 *   neck    the Neck landmark, else the shoulders' midpoint
 *   torso   on the line from the shoulders' midpoint S to the hips' centre
 *           H (the midpoint of hip_l and hip_r, else the hips landmark):
 *           S + 0.3 (H - S) for hh8 (its recordings put the torso joint
 *           about 0.15 m below the shoulders), S + 0.5 (H - S) for sbu15
 *           (Kinect v1's TORSO, halfway down the spine in the SBU data)
 *
 * A joint that cannot be made from the file is an error naming it and the
 * BVH names it looked for. */

/* Units: file units per metre. */
#define RG_BVH_METRES 1.0
#define RG_BVH_CENTIMETRES 100.0
#define RG_BVH_MILLIMETRES 1000.0
#define RG_BVH_INCHES (1.0 / 0.0254)
/* The CMU motion-capture database's ASF length unit, 1/0.45 inch, which the
 * common BVH conversions of it keep. */
#define RG_BVH_CMU (0.45 / 0.0254)

/* "m", "cm", "mm", "in", "cmu" -> units per metre; "auto" -> 0; -1 otherwise. */
double rg_bvh_units_parse(const char *s);
/* 1 -> "m", 100 -> "cm", ...; "?" for anything else. */
const char *rg_bvh_units_name(double units);

/* Which BVH joints make each skeleton joint: for joint j, up to 4 BVH
 * joint indices src[j][k] (-1 past the last) with weights w[j][k] summing to
 * 1, and end[j][k] set when the End Site of that joint is meant. */
typedef struct rg_bvh_map {
    int n_joints;
    int src[RG_MAX_JOINTS][4];
    double w[RG_MAX_JOINTS][4];
    int end[RG_MAX_JOINTS][4];
} rg_bvh_map;

int rg_bvh_map_make(const rg_bvh *b, const rg_skeleton *s, rg_bvh_map *map, char *err,
                    size_t errlen);
/* One line per joint, "torso <- 0.7 LeftArm+RightArm midpoint ...", into out. */
void rg_bvh_map_describe(const rg_bvh *b, const rg_skeleton *s, const rg_bvh_map *map,
                         char *out, size_t outlen);

/* The file's units told from its rest pose: the skeleton's bone lengths,
 * summed, against those of a nominal adult (the table of bvh.c), give file
 * units per metre; the nearest of m, cm, mm, inches and CMU's unit is taken when it is
 * within a factor of 1.4, else an error says to give the units.  *ratio
 * (when not NULL) is the measured units per metre. */
int rg_bvh_detect_units(const rg_bvh *b, const rg_skeleton *s, const rg_bvh_map *map,
                        double *units, double *ratio, char *err, size_t errlen);

/* The skeleton's poses from b: *out is malloc'd [*frames][J][3] metres.
 * units: file units per metre, 0 to detect them (*units_used says which).
 * fps > 0 resamples the motion to that rate by linear interpolation of the
 * positions (so a 120 fps CMU take feeds a 30 fps model in real time); 0
 * keeps the file's frames.  max_frames > 0 bounds the result. */
int rg_bvh_to_poses(const rg_bvh *b, const rg_skeleton *s, double units, double fps,
                    int max_frames, rg_real **out, int *frames, double *units_used, char *err,
                    size_t errlen);

/* ---- out -------------------------------------------------------------------
 *
 * The hierarchy is the skeleton's tree from its root: a BVH joint per
 * skeleton joint, of the same name, plus, for each child but the first of
 * a joint with several children, a joint "<parent>_to_<child>" at the
 * parent's place (OFFSET 0) that carries that child's bone (in hh8,
 * torso_to_shoulder_l and torso_to_shoulder_r, the clavicles).  Every bone
 * is then turned by a rotation of its own, so every bone's direction is
 * reproduced exactly; the positions differ from the input only by the
 * difference between the input's bone lengths and bone_len.  Leaves get an
 * End Site continuing their bone.  The root has 6 channels (Xposition
 * Yposition Zposition Zrotation Xrotation Yrotation), the others 3.
 *
 * The rest pose is a T-pose facing +z (left +x, y up) built from the
 * nominal adult's directions for the joint names of hh8 and sbu15, +y for
 * other names, scaled to bone_len.
 *
 * Rotations: a joint's rotation is the shortest-arc swing taking its bone's
 * rest direction onto the bone's direction in the frame (both seen from the
 * parent's frame), so each bone's twist is the least rotation about its
 * axis (the "swing" solution; twist does not move the joints), except the
 * root's, whose twist turns the rest facing (left minus right shoulder,
 * skeleton->facing) towards the frame's: the root's rotation is the body's
 * heading.  Euler angles (ZXY) are unwrapped from frame to frame (of the
 * two solutions and their 360-degree turns, the nearest to the previous
 * frame) so players interpolate them without flips.
 *
 * poses: [frames][J][3] metres.  bone_len: [n_bones] metres in skeleton
 * bone order; NULL or a value <= 0 takes that bone's mean length over the
 * frames.  units: file units per metre (100 for the usual centimetres).
 * fps: the Frame Time is 1/fps.
 *
 * A rigid skeleton cannot follow positions whose bone lengths change from
 * frame to frame (a Kinect's, or a generated motion's): each joint is then
 * off by at most the sum, along its chain from the root, of its bones'
 * |length in the frame - bone_len|, and every bone's direction is still
 * exact.  stretch 1 gives every skeleton joint but the root 6 channels
 * (Xposition Yposition Zposition first), the position channels carrying
 * the bone at the frame's own length, so the positions come back exactly
 * (Blender and MotionBuilder read position channels on any joint; some
 * game-engine importers ignore them). */
int rg_bvh_solve(const rg_skeleton *s, const double *bone_len, int frames, const rg_real *poses,
                 double fps, double units, int stretch, rg_bvh *out, char *err, size_t errlen);

/* The text of b, malloc'd and NUL-terminated (caller frees), its length in
 * *len; NULL on allocation failure.  Values with 6 decimals, the Frame Time with 10 digits. */
char *rg_bvh_write(const rg_bvh *b, size_t *len);

/* The largest distance between a skeleton's positions and the BVH-made
 * positions of the same joints (metres), over all frames: the round trip's
 * error.  map from rg_bvh_map_make; units as for rg_bvh_to_poses (not 0). */
double rg_bvh_max_error(const rg_bvh *b, const rg_bvh_map *map, double units, int frames,
                        const rg_real *poses);

#endif
