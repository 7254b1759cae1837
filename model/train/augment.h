/* augment.h -- training-set augmentation of interaction windows.
 *
 * Five pairs of people are little data: the shipped generators memorized
 * the training pairs and, on a new pair, fell back to a still mean.  Every
 * epoch re-draws each training window from its recording with random,
 * label-preserving transforms, so the epoch costs the same and the network
 * never sees the same window twice:
 *
 *   swap    the roles exchanged: B acts and A reacts (each recording then
 *           also teaches the other person's reaction);
 *   mirror  left and right exchanged: x -> -x in the canonical frame and
 *           every left joint swapped with its right partner (the canonical
 *           frame of the mirrored window is again canonical, because the
 *           facing pair swaps too);
 *   warp    time resampled by a rate in [warp_lo, warp_hi] (linear
 *           interpolation), a faster or slower performance of the same act;
 *   noise   Gaussian noise of actor_noise metres on every actor coordinate;
 *   amp     both people's motion scaled about their first pose of the
 *           window by one factor in [amp_lo, amp_hi] (log-uniform): a
 *           smaller or larger performance of the same act.  The pairs of
 *           the hh data differ in amplitude (pair 4's actors move about
 *           0.6x the others'), and a model that saw only the training
 *           pairs' amplitude answers a quiet actor with a full reaction;
 *   shift   the reactor's whole window moved in the floor plane (x and z)
 *           by Gaussian offsets of shift metres: people stand at other
 *           distances and angles than the five recorded pairs;
 *   scale   each person scaled, motion and all, about their own root in
 *           the window's first frame, by a factor in [scale_lo, scale_hi]
 *           drawn for each: taller and shorter people.
 *
 * Windows are canonical metres [T][J][3] as rg_windows_make makes them. */
#ifndef RG_AUGMENT_H
#define RG_AUGMENT_H

#include "rng.h"
#include "windows.h"

typedef struct rg_augment {
    int swap, mirror;        /* each applied with probability 1/2 when set */
    double warp_lo, warp_hi; /* rates; 1, 1 (or 0, 0) = off */
    double actor_noise;      /* metres; 0 = off */
    double amp_lo, amp_hi;   /* motion scale factors; 0, 0 = off */
    double shift;            /* metres (std); 0 = off */
    double scale_lo, scale_hi; /* body scale factors; 0, 0 = off */
} rg_augment;

/* "swap,mirror,warp,noise,amp,shift,scale" (or "none") into o with the
 * default ranges (warp 0.8-1.25, noise 0.01 m, amp 0.7-1.4, shift 0.15 m,
 * scale 0.9-1.1); -1 with a message on an unknown word. */
int rg_augment_parse(const char *list, rg_augment *o, char *err, size_t errlen);
int rg_augment_active(const rg_augment *o);

/* The joint each joint becomes in a mirror image: partners by name ("_l" /
 * "_r" suffixes, "left" / "right" anywhere, either case); unpaired joints
 * map to themselves.  -1 when a name has no partner but says it is sided. */
int rg_skeleton_mirror_map(const rg_skeleton *s, int *map, char *err, size_t errlen);

/* One window of T frames from sequence s starting at frame start, roles
 * swapped or not, mirrored or not, at a time rate (1 = as recorded; the
 * start moves back when the resampled span would run past the end), in
 * the canonical frame of its actor's first frame.  a, b: [T][J][3]. */
int rg_window_extract(const rg_skeleton *sk, const int *mirror_map, const rg_sequence *s,
                      int start, int T, int swap, int mirror, double rate, rg_real *a,
                      rg_real *b, char *err, size_t errlen);

/* Re-draw every window of base (same sequences and starts) into out with
 * random transforms; out has base's shape and is allocated by the caller
 * (rg_windows_alloc_like).  Canonical metres, not standardized. */
int rg_windows_augment(const rg_windows *base, const rg_dataset *ds, const rg_augment *o,
                       rg_rng *rng, rg_windows *out, char *err, size_t errlen);

/* Every window of base in each of the swap x mirror variants that o turns
 * on (1, 2 or 4 copies), for the normalization statistics of an augmented
 * training set. */
int rg_windows_variants(const rg_windows *base, const rg_dataset *ds, const rg_augment *o,
                        rg_windows *out, char *err, size_t errlen);

/* A window set of base's shape (n, T, D; labels, sequences and starts
 * copied), its poses uninitialized. */
int rg_windows_alloc_like(const rg_windows *base, int copies, rg_windows *out, char *err,
                          size_t errlen);

#endif
