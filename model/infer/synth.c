/* synth.c -- procedurally animated two-person interactions, written in the
 * on-disk formats of the real datasets (hh, SBU) so that they go through the
 * same loaders.
 *
 * A person is a forward-kinematic body: a rigid trunk (pelvis, torso, neck,
 * head, shoulders, hips) placed by a root position, a facing angle, a lean and
 * a roll, and two-bone limbs solved toward hand and foot targets.  Every bone
 * length is therefore constant per person, whatever the targets.
 *
 * An interaction is choreographed in a scene frame: floor at y = 0, the actor
 * at x = -D/2 facing +x, the reactor at x = +D/2 facing -x.  The actor's
 * motion is laid out first, from its own randomly drawn timing; the reactor's
 * is then laid out from the actor's schedule (its hit time, the moment its
 * hand approaches) and from the actor's posed joints (where its hand really
 * is), so B depends on what A does and when.  A rigid motion then puts the
 * scene into the camera frame of the dataset.
 *
 * Everything is drawn from rg_rng in a fixed order (never two draws in one
 * expression, whose evaluation order C leaves open), so a seed gives the same
 * files everywhere. */
#include "synth.h"
#include "model.h"
#include "rng.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define PI 3.14159265358979323846

/* ---- small vector algebra ----------------------------------------------- */

typedef struct v3 {
    double x, y, z;
} v3;

static v3 V(double x, double y, double z)
{
    v3 v = {x, y, z};
    return v;
}
static v3 add(v3 a, v3 b) { return V(a.x + b.x, a.y + b.y, a.z + b.z); }
static v3 sub(v3 a, v3 b) { return V(a.x - b.x, a.y - b.y, a.z - b.z); }
static v3 mul(v3 a, double s) { return V(a.x * s, a.y * s, a.z * s); }
static double dot(v3 a, v3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static double norm3(v3 a) { return sqrt(dot(a, a)); }
static v3 lerp3(v3 a, v3 b, double w) { return add(a, mul(sub(b, a), w)); }

static v3 cross(v3 a, v3 b)
{
    return V(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

static v3 unit(v3 a, v3 fallback)
{
    double n = norm3(a);
    return n > 1e-9 ? mul(a, 1 / n) : fallback;
}

static double clampd(double x, double lo, double hi) { return x < lo ? lo : x > hi ? hi : x; }
static double maxd(double a, double b) { return a > b ? a : b; }

/* Smooth 0 -> 1 as t goes from a to b (a step when b <= a). */
static double ramp(double t, double a, double b)
{
    if (b <= a)
        return t >= a;
    double u = clampd((t - a) / (b - a), 0, 1);
    return u * u * (3 - 2 * u);
}

/* Up from a to b, down from c to d. */
static double pulse(double t, double a, double b, double c, double d)
{
    return ramp(t, a, b) * (1 - ramp(t, c, d));
}

/* ---- the body ------------------------------------------------------------ */

/* Internal points: the 15 SBU joints in SBU order, then the hh torso (hh's
 * Kinect puts its torso joint higher than SBU's). */
enum {
    P_HEAD, P_NECK, P_TORSO, P_SHL, P_ELBL, P_HANDL, P_SHR, P_ELBR, P_HANDR,
    P_HIPL, P_KNEEL, P_FOOTL, P_HIPR, P_KNEER, P_FOOTR, P_HHTORSO, NP
};

static const int hh_points[8] = {P_HHTORSO, P_HEAD, P_SHL, P_SHR, P_ELBL, P_ELBR, P_HANDL, P_HANDR};
static const int trunk_points[] = {P_HEAD, P_NECK, P_TORSO, P_SHL,
                                   P_SHR,  P_HIPL, P_HIPR,  P_HHTORSO};

typedef struct body {
    v3 off[NP]; /* trunk points: (left, up, forward) offsets from the pelvis */
    double upper, fore, thigh, shin;
    double ankle; /* height of the foot joint above the floor */
    double stand; /* pelvis height above the floor, standing */
} body;

/* Proportions of an adult, scaled by a random height and per-segment factors:
 * about +-10% on every bone. */
static void body_make(rg_rng *r, body *b)
{
    double s = rg_rng_range(r, 0.93, 1.07), seg[8];
    for (int i = 0; i < 8; i++)
        seg[i] = s * rg_rng_range(r, 0.975, 1.025);
    double trunk = seg[0], shw = seg[1], hipw = seg[2], head = seg[3];
    memset(b, 0, sizeof *b);
    b->upper = 0.28 * seg[4];
    b->fore = 0.27 * seg[5];
    b->thigh = 0.43 * seg[6];
    b->shin = 0.42 * seg[7];
    b->ankle = 0.07 * s;
    b->off[P_HIPL] = V(0.095 * hipw, 0, 0);
    b->off[P_HIPR] = V(-0.095 * hipw, 0, 0);
    b->off[P_TORSO] = V(0, 0.22 * trunk, 0.01 * trunk);
    b->off[P_HHTORSO] = V(0, 0.30 * trunk, 0);
    b->off[P_NECK] = V(0, 0.45 * trunk, 0);
    b->off[P_SHL] = V(0.17 * shw, 0.43 * trunk, -0.01 * trunk);
    b->off[P_SHR] = V(-0.17 * shw, 0.43 * trunk, -0.01 * trunk);
    b->off[P_HEAD] = V(0, 0.45 * trunk + 0.21 * head, 0.03 * head);
    b->stand = b->ankle + 0.985 * (b->thigh + b->shin); /* knees slightly bent */
}

/* What places a person in one frame. */
typedef struct ctrl {
    v3 root; /* pelvis */
    double yaw, lean, roll;
    v3 hand[2], foot[2]; /* limb targets, 0 = left, 1 = right */
} ctrl;

typedef struct trunk {
    v3 o, l, u, f; /* pelvis; left, up, forward axes */
} trunk;

/* Facing yaw: forward (sin yaw, 0, cos yaw), left = up x forward. */
static v3 yaw_fwd(double yaw) { return V(sin(yaw), 0, cos(yaw)); }
static v3 yaw_left(double yaw) { return V(cos(yaw), 0, -sin(yaw)); }

static trunk trunk_of(const ctrl *c)
{
    trunk k;
    v3 f = yaw_fwd(c->yaw), u = V(0, 1, 0), l = yaw_left(c->yaw);
    /* lean: pitch about the left axis, positive tips the chest forward */
    v3 f1 = sub(mul(f, cos(c->lean)), mul(u, sin(c->lean)));
    v3 u1 = add(mul(u, cos(c->lean)), mul(f, sin(c->lean)));
    /* roll about the forward axis */
    k.u = add(mul(u1, cos(c->roll)), mul(l, sin(c->roll)));
    k.l = sub(mul(l, cos(c->roll)), mul(u1, sin(c->roll)));
    k.f = f1;
    k.o = c->root;
    return k;
}

static v3 at(const trunk *k, v3 off)
{
    return add(k->o, add(mul(k->l, off.x), add(mul(k->u, off.y), mul(k->f, off.z))));
}

/* Two bones of lengths l1, l2 from a toward target, the middle joint bent
 * toward pole.  The lengths come out exact even for an unreachable target:
 * the chain then stretches toward it. */
static void ik2(v3 a, v3 target, double l1, double l2, v3 pole, v3 *mid, v3 *end)
{
    v3 d = sub(target, a);
    v3 dir = unit(d, V(0, -1, 0));
    double dist = clampd(norm3(d), fabs(l1 - l2) + 1e-4, 0.9995 * (l1 + l2));
    double ca = clampd((l1 * l1 + dist * dist - l2 * l2) / (2 * l1 * dist), -1, 1);
    double sa = sqrt(1 - ca * ca);
    v3 side = cross(dir, fabs(dir.y) < 0.9 ? V(0, 1, 0) : V(1, 0, 0));
    v3 n = unit(sub(pole, mul(dir, dot(pole, dir))), unit(side, V(1, 0, 0)));
    *mid = add(a, mul(add(mul(dir, ca), mul(n, sa)), l1));
    v3 e = add(a, mul(dir, dist));
    *end = add(*mid, mul(unit(sub(e, *mid), dir), l2));
}

static void pose_of(const body *b, const ctrl *c, v3 *p)
{
    trunk k = trunk_of(c);
    for (size_t i = 0; i < sizeof trunk_points / sizeof trunk_points[0]; i++)
        p[trunk_points[i]] = at(&k, b->off[trunk_points[i]]);
    for (int s = 0; s < 2; s++) {
        v3 out = mul(k.l, s ? -1 : 1);
        /* elbows point down, out and back; knees forward */
        v3 apole = add(mul(k.u, -0.5), add(mul(out, 0.6), mul(k.f, -0.4)));
        v3 lpole = add(k.f, mul(out, 0.1));
        /* in SBU order each shoulder and hip is followed by its elbow and
         * hand, knee and foot */
        int sh = s ? P_SHR : P_SHL, hip = s ? P_HIPR : P_HIPL;
        ik2(p[sh], c->hand[s], b->upper, b->fore, apole, &p[sh + 1], &p[sh + 2]);
        ik2(p[hip], c->foot[s], b->thigh, b->shin, lpole, &p[hip + 1], &p[hip + 2]);
    }
}

/* ---- the scene ------------------------------------------------------------ */

enum { K_HH, K_SBU };
enum {
    A_WAVE, A_SHAKE, A_ROCKET, A_PARACHUTE, A_APPROACH, A_DEPART, A_KICK, A_PUSH, A_HUG,
    A_EXCHANGE, A_PUNCH
};
static const int hh_acts[4] = {A_WAVE, A_SHAKE, A_ROCKET, A_PARACHUTE};
static const int sbu_acts[8] = {A_APPROACH, A_DEPART, A_KICK, A_PUSH,
                                A_SHAKE, A_HUG, A_EXCHANGE, A_PUNCH};
static const char *const hh_class_names[4] = {"waving", "shaking", "rocket", "parachute"};
static const char *const sbu_class_names[8] = {"approaching", "departing", "kicking",
                                               "pushing", "shaking_hands", "hugging",
                                               "exchanging", "punching"};

/* What the choreography asks of one person in one frame. */
typedef struct motion {
    double adv, side, turn; /* root moved along / left of the initial facing (m); turn (rad) */
    double lean, roll, crouch;
    double swing;           /* arm swing of walking (m) */
    v3 goal[2];             /* hand goals, scene frame */
    double w[2];            /* their weights against the resting arm */
    v3 fgoal;               /* a foot goal (kicking) */
    double fw;
    int foot;
} motion;

/* Timing and placement drawn by a class; the meaning of the fields is the
 * class's own, written next to its code. */
typedef struct plan {
    double k;                        /* actor's speed: durations are divided by it */
    double t[8], tb[8];              /* key times of A and B, design seconds */
    double f, fb, amp, ampb;
    double step, stepb, lean, leanb;
    double x[6];
    int ha, hb, n;
    v3 M;                            /* a meeting point */
} plan;

typedef struct scene {
    int act, T;
    double fps;
    double ts;   /* the actor's onset, seconds from frame 0 */
    double late; /* fraction of the spare time to wait before the onset */
    double S;    /* design seconds available after the onset */
    double warp; /* design time runs this much faster than real time (>= 0.75) */
    double len;  /* design seconds from the onset until all is settled */
    double D;    /* starting distance of the pelvises */
    body b[2];   /* 0 = actor, 1 = reactor */
    motion *m;   /* [2][T] */
    ctrl *c;     /* [2][T] */
    v3 *p;       /* [2][T][NP] */
    plan pl;
    rg_rng *r;
} scene;

static motion *mo(scene *sc, int who, int t) { return &sc->m[(size_t)who * sc->T + t]; }
static ctrl *co(const scene *sc, int who, int t) { return &sc->c[(size_t)who * sc->T + t]; }
static v3 jnt(const scene *sc, int who, int t, int point)
{
    return sc->p[((size_t)who * sc->T + t) * NP + point];
}

/* Design time of frame t, relative to the actor's onset. */
static double tau(const scene *sc, int t) { return (t / sc->fps - sc->ts) * sc->warp; }

/* The first frame at or after design time x (the last frame if none). */
static int frame_at(const scene *sc, double x)
{
    for (int t = 0; t < sc->T; t++)
        if (tau(sc, t) >= x)
            return t;
    return sc->T - 1;
}

/* Person who's joint as posed in frame t, but no later than frame last. */
static v3 jnt_until(const scene *sc, int who, int t, int last, int point)
{
    return jnt(sc, who, t < last ? t : last, point);
}

/* A person's starting pelvis (on the floor plane) and facing. */
static v3 base_of(const scene *sc, int who) { return V(who ? sc->D / 2 : -sc->D / 2, 0, 0); }
static double yaw0_of(int who) { return who ? -PI / 2 : PI / 2; }

/* The world point of a trunk-local offset of person who in frame t. */
static v3 loc(const scene *sc, int who, int t, v3 off)
{
    trunk k = trunk_of(co(sc, who, t));
    return at(&k, off);
}

/* A point relative to a shoulder: out (away from the body's midline), up and
 * forward, in the person's trunk frame. */
static v3 from_shoulder(const scene *sc, int who, int t, int s, double out, double up,
                        double fwd)
{
    v3 sh = sc->b[who].off[s ? P_SHR : P_SHL];
    return loc(sc, who, t, add(sh, V(s ? -out : out, up, fwd)));
}

static void set_hand(scene *sc, int who, int t, int s, v3 goal, double w)
{
    motion *m = mo(sc, who, t);
    m->goal[s] = goal;
    m->w[s] = clampd(w, 0, 1);
}

/* ---- slow wobble and sensor jitter ----------------------------------------- */

typedef struct wobble {
    double a[3], f[3], ph[3];
} wobble;

static void wobble_make(rg_rng *r, wobble *w, double amp, double fmin, double fmax)
{
    for (int i = 0; i < 3; i++) {
        w->a[i] = amp * rg_rng_range(r, 0.3, 1.0) / 2;
        w->f[i] = rg_rng_range(r, fmin, fmax);
        w->ph[i] = rg_rng_range(r, 0, 2 * PI);
    }
}

static double wobble_at(const wobble *w, double t)
{
    double v = 0;
    for (int i = 0; i < 3; i++)
        v += w->a[i] * sin(2 * PI * w->f[i] * t + w->ph[i]);
    return v;
}

/* Root, facing and trunk of person who for every frame: its base, what the
 * choreography asked for, the sway of someone standing, and jitter. */
static void place(scene *sc, int who)
{
    wobble wx, wz, wyaw, wlean, wroll;
    wobble_make(sc->r, &wx, 0.012, 0.1, 0.5);
    wobble_make(sc->r, &wz, 0.012, 0.1, 0.5);
    wobble_make(sc->r, &wyaw, 0.04, 0.1, 0.4);
    wobble_make(sc->r, &wlean, 0.02, 0.1, 0.4);
    wobble_make(sc->r, &wroll, 0.015, 0.1, 0.4);
    v3 base = base_of(sc, who);
    double yaw0 = yaw0_of(who);
    v3 f0 = yaw_fwd(yaw0), l0 = yaw_left(yaw0);
    for (int t = 0; t < sc->T; t++) {
        const motion *m = mo(sc, who, t);
        ctrl *c = co(sc, who, t);
        double s = t / sc->fps;
        double jx = 0.002 * rg_rng_normal(sc->r);
        double jz = 0.002 * rg_rng_normal(sc->r);
        v3 r = add(base, add(mul(f0, m->adv), mul(l0, m->side)));
        c->root = add(r, V(wobble_at(&wx, s) + jx, sc->b[who].stand - m->crouch,
                           wobble_at(&wz, s) + jz));
        c->yaw = yaw0 + m->turn + wobble_at(&wyaw, s);
        c->lean = m->lean + wobble_at(&wlean, s);
        c->roll = m->roll + wobble_at(&wroll, s);
    }
}

/* Where a resting hand hangs: below the shoulder (by gravity, not along the
 * leaning trunk), a little forward and out, swinging when walking. */
static v3 rest_hand(const scene *sc, int who, int t, int s, double swing, double phase)
{
    const ctrl *c = co(sc, who, t);
    const body *b = &sc->b[who];
    v3 f0 = yaw_fwd(c->yaw), out = mul(yaw_left(c->yaw), s ? -1 : 1);
    v3 sh = loc(sc, who, t, b->off[s ? P_SHR : P_SHL]);
    double sw = swing * sin(phase + (s ? PI : 0));
    return add(sh, add(V(0, -0.93 * (b->upper + b->fore), 0),
                       add(mul(f0, 0.06 + sw), mul(out, 0.05))));
}

/* Hand targets of every frame: the resting arm blended toward the
 * choreography's goal, plus a little tremor and sensor jitter. */
static void hands(scene *sc, int who)
{
    wobble wh[2][3];
    for (int s = 0; s < 2; s++)
        for (int i = 0; i < 3; i++)
            wobble_make(sc->r, &wh[s][i], 0.012, 0.2, 0.8);
    for (int t = 0; t < sc->T; t++) {
        const motion *m = mo(sc, who, t);
        ctrl *c = co(sc, who, t);
        double sec = t / sc->fps;
        for (int s = 0; s < 2; s++) {
            v3 rest = rest_hand(sc, who, t, s, m->swing, 2 * PI * 0.9 * sec);
            v3 goal = m->w[s] > 0 ? lerp3(rest, m->goal[s], m->w[s]) : rest;
            double jx = 0.003 * rg_rng_normal(sc->r);
            double jy = 0.003 * rg_rng_normal(sc->r);
            double jz = 0.003 * rg_rng_normal(sc->r);
            v3 wob = V(wobble_at(&wh[s][0], sec), wobble_at(&wh[s][1], sec),
                       wobble_at(&wh[s][2], sec));
            c->hand[s] = add(goal, add(wob, V(jx, jy, jz)));
        }
    }
}

/* Nominal foot position under the hip of side s in frame t. */
static v3 foot_home(const scene *sc, int who, int t, int s)
{
    const ctrl *c = co(sc, who, t);
    const body *b = &sc->b[who];
    v3 l = mul(yaw_left(c->yaw), (s ? -1 : 1) * b->off[P_HIPL].x);
    return V(c->root.x + l.x, b->ankle, c->root.z + l.z);
}

/* Feet stay planted until the body has moved off them; then one foot at a
 * time swings to where it will be needed, in an arc. */
static void feet(scene *sc, int who)
{
    int ns = (int)lround(0.35 * sc->fps), swing = -1, t0 = 0;
    v3 planted[2], from = V(0, 0, 0), to = V(0, 0, 0);
    for (int s = 0; s < 2; s++)
        planted[s] = foot_home(sc, who, 0, s);
    for (int t = 0; t < sc->T; t++) {
        ctrl *c = co(sc, who, t);
        int ahead = t + ns < sc->T ? t + ns : sc->T - 1;
        if (swing < 0) {
            double worst = 0.07;
            for (int s = 0; s < 2; s++) {
                double d = norm3(sub(foot_home(sc, who, ahead, s), planted[s]));
                if (d > worst) {
                    worst = d;
                    swing = s;
                }
            }
            if (swing >= 0) {
                t0 = t;
                from = planted[swing];
                to = foot_home(sc, who, ahead, swing);
            }
        }
        for (int s = 0; s < 2; s++)
            c->foot[s] = planted[s];
        if (swing >= 0) {
            double u = (double)(t - t0) / ns;
            c->foot[swing] = add(lerp3(from, to, ramp(u, 0, 1)), V(0, 0.08 * sin(PI * u), 0));
            if (t - t0 >= ns) {
                planted[swing] = to;
                swing = -1;
            }
        }
        const motion *m = mo(sc, who, t);
        if (m->fw > 0)
            c->foot[m->foot] = lerp3(c->foot[m->foot], m->fgoal, m->fw);
    }
}

static void pose_all(scene *sc, int who)
{
    for (int t = 0; t < sc->T; t++)
        pose_of(&sc->b[who], co(sc, who, t), &sc->p[((size_t)who * sc->T + t) * NP]);
}

/* ---- the classes ------------------------------------------------------------- */

/* Each class is called in four phases: plan (draw its timing into sc->pl,
 * set sc->len and sc->D), body (roots, facing, trunks of both people), actor
 * (A's hands and feet goals) and reactor (B's, which may read A's posed
 * joints). */
enum { PH_PLAN, PH_BODY, PH_ACTOR, PH_REACTOR };

static double rr(scene *sc, double lo, double hi) { return rg_rng_range(sc->r, lo, hi); }
static int coin(scene *sc, double p) { return rg_rng_uniform(sc->r) < p; }

/* Waving: A raises a hand and waves; B waves back once A's hand is up, at a
 * frequency near A's, and stops a little after A does.
 * t: 0 raise, 1 up, 2 lowering, 3 down; tb: the same for B. */
static void cls_wave(scene *sc, int phase)
{
    plan *p = &sc->pl;
    if (phase == PH_PLAN) {
        sc->D = rr(sc, 0.9, 1.1);
        p->k = rr(sc, 0.8, 1.25);
        p->ha = coin(sc, 0.8);
        p->hb = coin(sc, 0.8);
        p->f = rr(sc, 1.3, 2.2);
        p->fb = p->f * rr(sc, 0.85, 1.15);
        p->amp = rr(sc, 0.07, 0.14);
        p->ampb = rr(sc, 0.06, 0.14);
        double rd = rr(sc, 0.3, 0.8), rd2 = rr(sc, 0.2, 0.6), upb = rr(sc, 0.4, 0.7);
        double downb = rr(sc, 0.4, 0.7), idle = rr(sc, 0.0, 0.5);
        p->t[0] = 0;
        p->t[1] = 0.5 / p->k;
        double w = maxd(maxd(1.2, rd + upb + 0.8 - rd2),
                        sc->S - p->t[1] - rd2 - downb - 0.2 - idle);
        p->t[2] = p->t[1] + w;
        p->t[3] = p->t[2] + 0.5 / p->k;
        p->tb[0] = p->t[1] + rd;
        p->tb[1] = p->tb[0] + upb;
        p->tb[2] = maxd(p->t[2] + rd2, p->tb[1] + 0.8);
        p->tb[3] = p->tb[2] + downb;
        sc->len = p->tb[3] + 0.2;
        return;
    }
    if (phase == PH_BODY)
        return;
    int who = phase == PH_REACTOR;
    const double *tt = who ? p->tb : p->t;
    int h = who ? p->hb : p->ha;
    double f = who ? p->fb : p->f, amp = who ? p->ampb : p->amp;
    for (int t = 0; t < sc->T; t++) {
        double x = tau(sc, t);
        double osc = amp * sin(2 * PI * f * (x - tt[1]));
        v3 g = from_shoulder(sc, who, t, h, 0.15 + osc, 0.30 + 0.02 * cos(4 * PI * f * x), 0.10);
        set_hand(sc, who, t, h, g, pulse(x, tt[0], tt[1], tt[2], tt[3]));
    }
}

/* B's step toward A when their hands are to meet: its own wish, or as much
 * as it takes for two arms to span the gap that A left. */
static double meet_step(double gap, double wish) { return maxd(wish, gap - 0.9); }

/* Shaking hands: A (maybe after a step) holds out its right hand toward the
 * middle; B starts reaching once A's hand is on its way and takes it where it
 * is; they pump together a few times and let go, B just after A.
 * t: 0 reach, 1 A there, 2 grasp, 3 pumping done, 4 release; tb: 0 reach,
 * 1 B there, 2 release. */
static void cls_shake(scene *sc, int phase)
{
    plan *p = &sc->pl;
    int hh = sc->fps > 20;
    if (phase == PH_PLAN) {
        sc->D = hh ? rr(sc, 0.9, 1.1) : rr(sc, 0.9, 1.2);
        p->k = rr(sc, 0.8, 1.25);
        p->step = hh ? rr(sc, 0.05, 0.18) : rr(sc, 0.0, 0.25);
        p->stepb = meet_step(sc->D - p->step, rr(sc, 0.0, 0.1));
        p->lean = rr(sc, 0.06, 0.16);
        p->leanb = rr(sc, 0.04, 0.14);
        double reach = rr(sc, 0.6, 1.0) / p->k, rd = rr(sc, 0.15, 0.45);
        double reachb = rr(sc, 0.5, 0.8), hold = rr(sc, 0.1, 0.4);
        p->x[0] = rr(sc, 0.05, 0.25); /* B's delay in letting go */
        p->x[1] = rr(sc, 0.5, 0.8);   /* B's retraction */
        p->f = rr(sc, 1.5, 2.5);
        p->amp = rr(sc, 0.025, 0.05);
        double mx = rr(sc, -0.02, 0.02), my = rr(sc, 0.15, 0.3), mz = rr(sc, -0.03, 0.03);
        p->t[0] = 0.2 / p->k;
        p->t[1] = p->t[0] + reach;
        p->tb[0] = p->t[0] + 0.4 * reach + rd;
        p->tb[1] = p->tb[0] + reachb;
        p->t[2] = maxd(p->t[1], p->tb[1]) + 0.05;
        double fixed = p->t[2] + hold + p->x[0] + p->x[1] + 0.3;
        p->n = (int)clampd(floor((sc->S - fixed) * p->f), 2, 5);
        p->t[3] = p->t[2] + p->n / p->f;
        p->t[4] = p->t[3] + hold;
        p->tb[2] = p->t[4] + p->x[0];
        sc->len = p->tb[2] + p->x[1] + 0.3;
        double ax = -sc->D / 2 + p->step, bx = sc->D / 2 - p->stepb;
        p->M = V((ax + bx) / 2 + mx, (sc->b[0].stand + sc->b[1].stand) / 2 + my, mz);
        return;
    }
    if (phase == PH_BODY) {
        for (int t = 0; t < sc->T; t++) {
            double x = tau(sc, t);
            motion *a = mo(sc, 0, t), *b = mo(sc, 1, t);
            a->adv = p->step * ramp(x, 0, 0.6 / p->k);
            a->lean = p->lean * pulse(x, p->t[0], p->t[1], p->t[4], p->t[4] + 0.6 / p->k);
            b->adv = p->stepb * ramp(x, p->tb[0] - 0.2, p->tb[0] + 0.3);
            b->lean = p->leanb * pulse(x, p->tb[0], p->tb[1], p->tb[2], p->tb[2] + p->x[1]);
        }
        return;
    }
    for (int t = 0; t < sc->T; t++) {
        double x = tau(sc, t);
        if (phase == PH_ACTOR) {
            double pump = p->amp * sin(2 * PI * p->f * (x - p->t[2])) *
                          pulse(x, p->t[2] - 0.05, p->t[2] + 0.1, p->t[3] - 0.1, p->t[3]);
            set_hand(sc, 0, t, 1, add(p->M, V(-0.03, pump, 0)),
                     pulse(x, p->t[0], p->t[1], p->t[4], p->t[4] + 0.6 / p->k));
        } else {
            /* B aims at the meeting point, then holds A's real hand where it
             * is until A lets go */
            v3 held = add(jnt_until(sc, 0, t, frame_at(sc, p->t[4]), P_HANDR), V(0.05, 0, 0));
            v3 g = lerp3(add(p->M, V(0.03, 0, 0)), held, ramp(x, p->tb[1] - 0.2, p->t[2]));
            set_hand(sc, 1, t, 1, g, pulse(x, p->tb[0], p->tb[1], p->tb[2], p->tb[2] + p->x[1]));
        }
    }
}

/* Rocket and parachute fist bumps: fists meet in the middle; then A's hand
 * shoots up (rocket) or goes up and floats down swaying (parachute), and B
 * does the same a moment later, mirroring A's sway.
 * t: 0 reach, 1 A there, 2 contact, 3 up, 4 high, 5 falling done, 6 lowered;
 * tb: 0 reach, 1 B there, 2.. B's copy of A's t[2..6] shifted by its lag. */
static void cls_bump(scene *sc, int phase)
{
    plan *p = &sc->pl;
    int chute = sc->act == A_PARACHUTE;
    if (phase == PH_PLAN) {
        sc->D = rr(sc, 0.9, 1.1);
        p->k = rr(sc, 0.8, 1.25);
        p->step = rr(sc, 0.05, 0.18);
        p->stepb = rr(sc, 0.0, 0.1);
        p->lean = rr(sc, 0.06, 0.15);
        p->leanb = rr(sc, 0.04, 0.12);
        double reach = rr(sc, 0.4, 0.7) / p->k, rd = rr(sc, 0.15, 0.4);
        double reachb = rr(sc, 0.35, 0.6), lag = rr(sc, 0.15, 0.5);
        double rise = rr(sc, 0.35, 0.6) / p->k, hold = rr(sc, 0.2, 0.5);
        double fall = chute ? rr(sc, 1.2, 2.2) / p->k : 0, down = 0.7 / p->k;
        p->f = rr(sc, 0.6, 1.0);     /* parachute sway */
        p->amp = rr(sc, 0.08, 0.15);
        p->ampb = rr(sc, 0.06, 0.15);
        p->x[0] = rr(sc, 0.05, 0.15); /* high point: out, up, forward */
        p->x[1] = rr(sc, 0.45, 0.6);
        p->x[2] = rr(sc, 0.1, 0.25);
        double my = rr(sc, 0.25, 0.4), mz = rr(sc, -0.03, 0.03);
        p->t[0] = 0.15 / p->k;
        p->t[1] = p->t[0] + reach;
        p->tb[0] = p->t[0] + 0.4 * reach + rd;
        p->tb[1] = p->tb[0] + reachb;
        p->t[2] = maxd(p->t[1], p->tb[1]) + 0.05;
        p->t[3] = p->t[2] + 0.05;
        p->t[4] = p->t[3] + rise;
        /* the rocket holds its pose as long as the span allows */
        double extra = maxd(0, sc->S - (p->t[4] + hold + fall + down + lag + 0.5));
        if (!chute)
            hold += rr(sc, 0, 1) * extra;
        p->t[5] = p->t[4] + hold + fall;
        p->t[6] = p->t[5] + down;
        for (int i = 2; i <= 6; i++)
            p->tb[i] = p->t[i] + (i == 2 ? 0 : lag);
        sc->len = p->tb[6] + 0.3;
        p->x[3] = hold;
        double ax = -sc->D / 2 + p->step, bx = sc->D / 2 - p->stepb;
        p->M = V((ax + bx) / 2, (sc->b[0].stand + sc->b[1].stand) / 2 + my, mz);
        return;
    }
    if (phase == PH_BODY) {
        for (int t = 0; t < sc->T; t++) {
            double x = tau(sc, t);
            motion *a = mo(sc, 0, t), *b = mo(sc, 1, t);
            a->adv = p->step * ramp(x, 0, 0.5 / p->k);
            a->lean = p->lean * pulse(x, p->t[0], p->t[1], p->t[2], p->t[4]);
            b->adv = p->stepb * ramp(x, p->tb[0] - 0.2, p->tb[0] + 0.3);
            b->lean = p->leanb * pulse(x, p->tb[0], p->tb[1], p->tb[2], p->tb[4]);
        }
        return;
    }
    int who = phase == PH_REACTOR;
    const double *tt = who ? p->tb : p->t;
    double amp = who ? p->ampb : p->amp, toward = who ? 0.04 : -0.04;
    for (int t = 0; t < sc->T; t++) {
        double x = tau(sc, t);
        /* B's fist goes to A's real fist, where it was at the contact */
        v3 meet = add(p->M, V(toward, 0, 0));
        if (who)
            meet = add(jnt_until(sc, 0, t, frame_at(sc, p->t[2]), P_HANDR), V(0.07, 0, 0));
        if (who)
            meet = lerp3(add(p->M, V(toward, 0, 0)), meet, ramp(x, tt[1] - 0.2, p->t[2]));
        v3 high = from_shoulder(sc, who, t, 1, p->x[0], p->x[1], p->x[2]);
        v3 low = from_shoulder(sc, who, t, 1, 0.1, -0.1, 0.3);
        double tf = tt[4] + p->x[3]; /* the fall begins */
        double u = ramp(x, tf, tt[5]);
        double sway = chute ? amp * sin(2 * PI * p->f * (x - tf)) * sin(PI * u) : 0;
        v3 g = lerp3(meet, high, ramp(x, tt[3], tt[4]));
        if (chute)
            g = add(lerp3(g, low, u), mul(yaw_left(co(sc, who, t)->yaw), sway));
        set_hand(sc, who, t, 1, g, pulse(x, tt[0], tt[1], tt[5], tt[6]));
    }
}

/* Approaching: A walks up to B; B, standing, leans back a little and may
 * give way a step as A arrives.  t: 0 walk, 1 arrival; tb: 0 B's response. */
static void cls_approach(scene *sc, int phase)
{
    plan *p = &sc->pl;
    if (phase == PH_PLAN) {
        sc->D = rr(sc, 1.6, 2.1);
        p->step = sc->D - rr(sc, 0.75, 1.05);
        double v = rr(sc, 0.8, 1.3);
        p->t[0] = 0;
        p->t[1] = 1.5 * p->step / v; /* smoothstep peaks at 1.5x the mean speed */
        p->tb[0] = 0.7 * p->t[1] + rr(sc, 0.2, 0.5);
        p->leanb = rr(sc, 0.03, 0.08);
        p->stepb = coin(sc, 0.4) ? rr(sc, 0.03, 0.12) : 0;
        p->amp = rr(sc, 0.08, 0.14);
        sc->len = p->tb[0] + 1.2;
        return;
    }
    if (phase != PH_BODY)
        return;
    for (int t = 0; t < sc->T; t++) {
        double x = tau(sc, t);
        motion *a = mo(sc, 0, t), *b = mo(sc, 1, t);
        a->adv = p->step * ramp(x, p->t[0], p->t[1]);
        a->swing = p->amp * pulse(x, 0, 0.3 * p->t[1], 0.7 * p->t[1], p->t[1]);
        a->lean = 0.05 * pulse(x, 0, 0.3 * p->t[1], 0.7 * p->t[1], p->t[1]);
        b->lean = -p->leanb * ramp(x, p->tb[0], p->tb[0] + 0.6);
        b->adv = -p->stepb * ramp(x, p->tb[0], p->tb[0] + 0.5);
    }
}

/* Departing: A turns away and walks off; B's gaze follows A a little.
 * t: 0 turn, 1 turned, 2 walk, 3 gone; tb: 0 B turns. */
static void cls_depart(scene *sc, int phase)
{
    plan *p = &sc->pl;
    if (phase == PH_PLAN) {
        sc->D = rr(sc, 0.8, 1.1);
        p->k = rr(sc, 0.8, 1.25);
        double turn = rr(sc, 1.2, 2.6);
        p->x[0] = coin(sc, 0.5) ? turn : -turn;
        p->step = rr(sc, 0.6, 1.1);
        double v = rr(sc, 0.8, 1.3);
        p->t[0] = 0;
        p->t[1] = 0.8 / p->k;
        p->t[2] = 0.4 / p->k;
        p->t[3] = p->t[2] + 1.5 * p->step / v;
        p->tb[0] = p->t[2] + rr(sc, 0.3, 0.7);
        p->x[1] = rr(sc, -0.25, 0.25);
        p->amp = rr(sc, 0.08, 0.14);
        sc->len = maxd(p->t[3], p->tb[0] + 1.0) + 0.3;
        return;
    }
    if (phase != PH_BODY)
        return;
    for (int t = 0; t < sc->T; t++) {
        double x = tau(sc, t);
        motion *a = mo(sc, 0, t), *b = mo(sc, 1, t);
        a->turn = p->x[0] * ramp(x, p->t[0], p->t[1]);
        a->adv = -p->step * ramp(x, p->t[2], p->t[3]);
        a->swing = p->amp * pulse(x, p->t[2], p->t[2] + 0.4, p->t[3] - 0.4, p->t[3]);
        b->turn = p->x[1] * ramp(x, p->tb[0], p->tb[0] + 1.0);
    }
}

/* Kicking: A steps in, chambers and kicks at B's front; when the kick lands
 * (t[2]) B doubles over, steps back and covers the spot, then recovers.
 * t: 0 chamber, 1 chambered, 2 hit, 3 retracting, 4 chambered, 5 down;
 * tb: 0 B's reaction, 1 back, x: kick height, B's step, recovery. */
static void cls_kick(scene *sc, int phase)
{
    plan *p = &sc->pl;
    if (phase == PH_PLAN) {
        sc->D = rr(sc, 0.9, 1.15);
        p->k = rr(sc, 0.8, 1.25);
        p->step = rr(sc, 0.1, 0.3);
        p->ha = coin(sc, 0.8); /* kicking foot */
        p->x[0] = rr(sc, 0.45, 0.95);
        p->x[1] = rr(sc, 0.15, 0.35);
        p->x[2] = rr(sc, 0.0, 0.5);
        p->leanb = rr(sc, 0.15, 0.35);
        double rd = rr(sc, 0.03, 0.15), back = rr(sc, 0.5, 0.8);
        p->t[0] = 0.45 / p->k;
        p->t[1] = p->t[0] + 0.25 / p->k;
        p->t[2] = p->t[1] + 0.18 / p->k;
        p->t[3] = p->t[2] + 0.1;
        p->t[4] = p->t[3] + 0.2 / p->k;
        p->t[5] = p->t[4] + 0.25 / p->k;
        p->tb[0] = p->t[2] + rd;
        p->tb[1] = p->tb[0] + back;
        sc->len = p->tb[1] + 1.5;
        return;
    }
    if (phase == PH_BODY) {
        for (int t = 0; t < sc->T; t++) {
            double x = tau(sc, t);
            motion *a = mo(sc, 0, t), *b = mo(sc, 1, t);
            double kick = pulse(x, p->t[0], p->t[1], p->t[4], p->t[5]);
            a->adv = p->step * ramp(x, 0, 0.5 / p->k) + 0.15 * kick; /* hips into the kick */
            a->lean = -0.15 * kick;
            double hit = pulse(x, p->tb[0], p->tb[0] + 0.2, p->tb[0] + 0.5, p->tb[1] + 0.7);
            b->adv = -p->x[1] * ramp(x, p->tb[0], p->tb[1]) +
                     p->x[1] * p->x[2] * ramp(x, p->tb[1] + 0.3, p->tb[1] + 1.2);
            b->lean = p->leanb * hit;
            b->crouch = 0.04 * hit;
        }
        return;
    }
    for (int t = 0; t < sc->T; t++) {
        double x = tau(sc, t);
        if (phase == PH_ACTOR) {
            motion *a = mo(sc, 0, t);
            const ctrl *c = co(sc, 0, t);
            v3 f0 = yaw_fwd(c->yaw);
            v3 hip = loc(sc, 0, t, sc->b[0].off[p->ha ? P_HIPR : P_HIPL]);
            v3 chamber = add(V(hip.x, 0.45 + sc->b[0].ankle, hip.z), mul(f0, 0.3));
            v3 target = V(sc->D / 2 - 0.12, p->x[0], p->ha ? 0.06 : -0.06);
            a->foot = p->ha;
            a->fgoal = lerp3(chamber, target, pulse(x, p->t[1], p->t[2], p->t[3], p->t[4]));
            a->fw = pulse(x, p->t[0], p->t[1], p->t[4], p->t[5]);
            for (int s = 0; s < 2; s++) /* arms out for balance */
                set_hand(sc, 0, t, s, from_shoulder(sc, 0, t, s, 0.25, -0.15, 0.2), 0.6 * a->fw);
        } else {
            /* B covers the spot the kick landed on */
            v3 spot = loc(sc, 1, t, V(0, p->x[0] - sc->b[1].stand + 0.1, 0.25));
            double w = 0.7 * pulse(x, p->tb[0], p->tb[0] + 0.25, p->tb[1], p->tb[1] + 0.8);
            for (int s = 0; s < 2; s++)
                set_hand(sc, 1, t, s, add(spot, V(0, 0, s ? 0.08 : -0.08)), w);
        }
    }
}

/* Pushing: A steps in and shoves B's chest with both hands, following it a
 * moment; B is thrown back, leaning back with its arms flung forward, and
 * catches itself.  t: 0 reach, 1 contact, 2 push ends, 3 retracted;
 * tb: 0 B's reaction, 1 stopped. x: B's displacement. */
static void cls_push(scene *sc, int phase)
{
    plan *p = &sc->pl;
    if (phase == PH_PLAN) {
        sc->D = rr(sc, 0.8, 1.05);
        p->k = rr(sc, 0.8, 1.25);
        p->step = rr(sc, 0.1, 0.3);
        p->lean = rr(sc, 0.1, 0.2);
        p->leanb = rr(sc, 0.12, 0.25);
        p->x[0] = rr(sc, 0.3, 0.6);
        double reach = rr(sc, 0.35, 0.5) / p->k, dur = rr(sc, 0.5, 0.8);
        p->t[0] = 0.3 / p->k;
        p->t[1] = p->t[0] + reach;
        p->t[2] = p->t[1] + 0.3 / p->k;
        p->t[3] = p->t[2] + 0.5 / p->k;
        p->tb[0] = p->t[1] + rr(sc, 0.03, 0.08);
        p->tb[1] = p->tb[0] + dur;
        sc->len = p->tb[1] + 1.1;
        return;
    }
    if (phase == PH_BODY) {
        for (int t = 0; t < sc->T; t++) {
            double x = tau(sc, t);
            motion *a = mo(sc, 0, t), *b = mo(sc, 1, t);
            double push = pulse(x, p->t[0], p->t[1], p->t[2], p->t[3]);
            a->adv = p->step * ramp(x, 0, 0.5 / p->k) + 0.1 * ramp(x, p->t[1], p->t[2]);
            a->lean = p->lean * push;
            b->adv = -p->x[0] * ramp(x, p->tb[0], p->tb[1]);
            b->lean = -p->leanb * pulse(x, p->tb[0], p->tb[0] + 0.15, p->tb[1], p->tb[1] + 0.8);
        }
        return;
    }
    for (int t = 0; t < sc->T; t++) {
        double x = tau(sc, t);
        for (int s = 0; s < 2; s++) {
            if (phase == PH_ACTOR) {
                /* B's chest where B is now: A's hands follow it back */
                v3 chest = loc(sc, 1, t, V(s ? 0.12 : -0.12, 0.35, 0.10));
                set_hand(sc, 0, t, s, chest, pulse(x, p->t[0], p->t[1], p->t[2], p->t[3]));
            } else {
                v3 g = from_shoulder(sc, 1, t, s, 0.25, -0.05, 0.3);
                set_hand(sc, 1, t, s, g,
                         0.6 * pulse(x, p->tb[0], p->tb[0] + 0.2, p->tb[1], p->tb[1] + 0.5));
            }
        }
    }
}

/* Hugging: A walks into B and wraps its arms around B's shoulders; B steps in
 * a little after and puts its arms around A's back; they hold, let go (B
 * after A) and A steps back.
 * t: 0 walk, 1 closed, 2 arms around, 3 release, 4 step back;
 * tb: 0 step in, 1 arms around, 2 release. x: distance closed by A, B. */
static void cls_hug(scene *sc, int phase)
{
    plan *p = &sc->pl;
    if (phase == PH_PLAN) {
        sc->D = rr(sc, 0.9, 1.2);
        p->k = rr(sc, 0.8, 1.25);
        double close = sc->D - rr(sc, 0.32, 0.42), frac = rr(sc, 0.65, 0.9);
        p->x[0] = close * frac;
        p->x[1] = close * (1 - frac);
        p->x[2] = rr(sc, 0.2, 0.35);
        p->lean = rr(sc, 0.06, 0.14);
        p->leanb = rr(sc, 0.04, 0.12);
        double walk = rr(sc, 0.8, 1.2) / p->k, rd = rr(sc, 0.2, 0.5), rd2 = rr(sc, 0.1, 0.4);
        p->t[0] = 0;
        p->t[1] = walk;
        p->t[2] = walk + 0.1;
        p->tb[0] = 0.3 / p->k + rd;
        p->tb[1] = maxd(p->t[2], p->tb[0] + 0.8) + 0.1;
        double fixed = p->tb[1] + rd2 + 0.6 + 0.9 + 0.3;
        double hold = clampd(sc->S - fixed - rr(sc, 0, 0.4), 0.8, 2.5);
        p->t[3] = p->tb[1] + hold;
        p->t[4] = p->t[3] + 0.2;
        p->tb[2] = p->t[3] + rd2;
        sc->len = maxd(p->tb[2] + 0.6, p->t[4] + 0.7) + 0.3;
        return;
    }
    if (phase == PH_BODY) {
        for (int t = 0; t < sc->T; t++) {
            double x = tau(sc, t);
            motion *a = mo(sc, 0, t), *b = mo(sc, 1, t);
            a->adv = p->x[0] * ramp(x, p->t[0], p->t[1]) -
                     p->x[2] * ramp(x, p->t[4], p->t[4] + 0.7);
            a->lean = p->lean * pulse(x, p->t[1] - 0.3, p->t[2], p->t[3], p->t[3] + 0.5);
            a->swing = 0.06 * pulse(x, 0, 0.2, p->t[1] - 0.3, p->t[1]);
            b->adv = p->x[1] * ramp(x, p->tb[0], p->tb[0] + 0.6);
            b->lean = p->leanb * pulse(x, p->tb[0], p->tb[1], p->tb[2], p->tb[2] + 0.5);
        }
        return;
    }
    int who = phase == PH_REACTOR, other = 1 - who;
    /* A's arms go over B's shoulders, B's around A's waist */
    double up = who ? 0.12 : 0.33;
    double a0 = who ? p->tb[0] + 0.2 : 0.3 / p->k, a1 = who ? p->tb[1] : p->t[2];
    double r0 = who ? p->tb[2] : p->t[3];
    for (int t = 0; t < sc->T; t++) {
        double x = tau(sc, t);
        for (int s = 0; s < 2; s++) {
            /* my right hand goes round the other's left side, which faces it */
            v3 g = loc(sc, other, t, V(s ? 0.14 : -0.14, up, -0.12));
            set_hand(sc, who, t, s, g, pulse(x, a0, a1, r0, r0 + 0.6));
        }
    }
}

/* Exchanging objects: A holds out its right hand with the object; B reaches
 * for it once A's hand is half way, takes it where A's hand is, and draws it
 * in after A lets go; A's hand goes back empty.
 * t: 0 reach, 1 A there, 2 B has it, 3 A lets go; tb: 0 reach, 1 there,
 * 2 B draws in, 3 B lowers it. */
static void cls_exchange(scene *sc, int phase)
{
    plan *p = &sc->pl;
    if (phase == PH_PLAN) {
        sc->D = rr(sc, 1.0, 1.3);
        p->k = rr(sc, 0.8, 1.25);
        p->step = rr(sc, 0.0, 0.15);
        p->stepb = meet_step(sc->D - p->step, rr(sc, 0.0, 0.1));
        p->lean = rr(sc, 0.05, 0.12);
        p->leanb = rr(sc, 0.05, 0.12);
        double reach = rr(sc, 0.7, 1.0) / p->k, rd = rr(sc, 0.15, 0.4);
        double reachb = rr(sc, 0.5, 0.8), hold = rr(sc, 0.3, 0.7), rd2 = rr(sc, 0.05, 0.2);
        double keep = rr(sc, 0.5, 1.0);
        double mx = rr(sc, -0.03, 0.03), my = rr(sc, 0.1, 0.3), mz = rr(sc, -0.03, 0.03);
        p->t[0] = 0.15 / p->k;
        p->t[1] = p->t[0] + reach;
        p->tb[0] = p->t[0] + 0.5 * reach + rd;
        p->tb[1] = p->tb[0] + reachb;
        p->t[2] = maxd(p->t[1], p->tb[1]) + 0.05;
        p->t[3] = p->t[2] + hold;
        p->tb[2] = p->t[3] + rd2;
        p->tb[3] = p->tb[2] + 0.5 + keep;
        sc->len = p->tb[3] + 0.6 + 0.3;
        double ax = -sc->D / 2 + p->step, bx = sc->D / 2 - p->stepb;
        p->M = V((ax + bx) / 2 + mx, (sc->b[0].stand + sc->b[1].stand) / 2 + my, mz);
        return;
    }
    if (phase == PH_BODY) {
        for (int t = 0; t < sc->T; t++) {
            double x = tau(sc, t);
            motion *a = mo(sc, 0, t), *b = mo(sc, 1, t);
            a->adv = p->step * ramp(x, 0, 0.5 / p->k);
            a->lean = p->lean * pulse(x, p->t[0], p->t[1], p->t[3], p->t[3] + 0.6 / p->k);
            b->adv = p->stepb * ramp(x, p->tb[0] - 0.2, p->tb[0] + 0.3);
            b->lean = p->leanb * pulse(x, p->tb[0], p->tb[1], p->tb[2], p->tb[2] + 0.5);
        }
        return;
    }
    for (int t = 0; t < sc->T; t++) {
        double x = tau(sc, t);
        if (phase == PH_ACTOR) {
            set_hand(sc, 0, t, 1, add(p->M, V(-0.04, 0, 0)),
                     pulse(x, p->t[0], p->t[1], p->t[3], p->t[3] + 0.6 / p->k));
        } else {
            /* B takes the object from A's real hand; once A lets go, B draws
             * it in and keeps it in front of itself */
            v3 obj = add(jnt_until(sc, 0, t, frame_at(sc, p->t[3]), P_HANDR), V(0.08, 0, 0));
            v3 g = lerp3(add(p->M, V(0.04, 0, 0)), obj, ramp(x, p->tb[1] - 0.2, p->t[2]));
            g = lerp3(g, from_shoulder(sc, 1, t, 1, 0.1, -0.15, 0.25),
                      ramp(x, p->tb[2], p->tb[2] + 0.5));
            set_hand(sc, 1, t, 1, g, pulse(x, p->tb[0], p->tb[1], p->tb[3], p->tb[3] + 0.6));
        }
    }
}

/* Punching: A raises its guard, steps in and punches at B's face or chest,
 * maybe twice; each time a punch lands B's head snaps back, it steps back and
 * its hands come up to cover.  For punch i: t[2i] start, t[2i+1] hit;
 * tb[i] B's reaction to punch i; t[6] guard down. */
static void cls_punch(scene *sc, int phase)
{
    plan *p = &sc->pl;
    if (phase == PH_PLAN) {
        sc->D = rr(sc, 0.75, 0.95);
        p->k = rr(sc, 0.8, 1.25);
        p->step = rr(sc, 0.1, 0.3);
        p->ha = coin(sc, 0.8);
        p->n = coin(sc, 0.4) ? 2 : 1;
        p->x[0] = rr(sc, 0.35, 0.6); /* target height above B's pelvis */
        p->leanb = rr(sc, 0.15, 0.3);
        p->stepb = rr(sc, 0.1, 0.3);
        p->t[0] = (0.6 + rr(sc, 0, 0.3)) / p->k;
        p->t[1] = p->t[0] + rr(sc, 0.15, 0.25) / p->k;
        p->t[2] = p->t[1] + 0.05 + 0.3 / p->k + rr(sc, 0.1, 0.3);
        p->t[3] = p->t[2] + rr(sc, 0.15, 0.25) / p->k;
        double last = p->n == 2 ? p->t[3] : p->t[1];
        p->t[6] = last + 0.05 + 0.3 / p->k + 0.5;
        for (int i = 0; i < p->n; i++)
            p->tb[i] = p->t[2 * i + 1] + rr(sc, 0.03, 0.15);
        sc->len = maxd(p->tb[p->n - 1] + 1.8, p->t[6] + 0.5) + 0.3;
        return;
    }
    if (phase == PH_BODY) {
        for (int t = 0; t < sc->T; t++) {
            double x = tau(sc, t);
            motion *a = mo(sc, 0, t), *b = mo(sc, 1, t);
            a->adv = p->step * ramp(x, 0.2 / p->k, 0.7 / p->k);
            a->lean = 0.08 * pulse(x, 0, 0.4 / p->k, p->t[6], p->t[6] + 0.5);
            for (int i = 0; i < p->n; i++) /* the shoulder goes into each punch */
                a->lean += 0.12 * pulse(x, p->t[2 * i], p->t[2 * i + 1], p->t[2 * i + 1] + 0.05,
                                        p->t[2 * i + 1] + 0.05 + 0.3 / p->k);
            b->lean = 0;
            b->adv = 0;
            for (int i = 0; i < p->n; i++) {
                double r0 = p->tb[i], g = i ? 0.6 : 1.0;
                b->lean -= g * p->leanb * pulse(x, r0, r0 + 0.15, r0 + 0.4, r0 + 1.3);
                b->adv -= g * p->stepb * ramp(x, r0, r0 + 0.5);
            }
        }
        return;
    }
    for (int t = 0; t < sc->T; t++) {
        double x = tau(sc, t);
        for (int s = 0; s < 2; s++) {
            if (phase == PH_ACTOR) {
                v3 g = from_shoulder(sc, 0, t, s, -0.05, 0.12, 0.22);
                for (int i = 0; i < p->n; i++) {
                    int hand = i ? !p->ha : p->ha;
                    double a0 = p->t[2 * i], a1 = p->t[2 * i + 1];
                    if (hand != s)
                        continue;
                    v3 face = loc(sc, 1, t, V(0, p->x[0], 0.08));
                    g = lerp3(g, face, pulse(x, a0, a1, a1 + 0.05, a1 + 0.05 + 0.3 / p->k));
                }
                set_hand(sc, 0, t, s, g, pulse(x, 0, 0.4 / p->k, p->t[6], p->t[6] + 0.5));
            } else {
                v3 g = from_shoulder(sc, 1, t, s, -0.05, 0.15, 0.18);
                double r0 = p->tb[0], r1 = p->tb[p->n - 1];
                set_hand(sc, 1, t, s, g, pulse(x, r0, r0 + 0.25, r1 + 1.2, r1 + 1.8));
            }
        }
    }
}

typedef void (*class_fn)(scene *sc, int phase);

static class_fn class_of(int act)
{
    switch (act) {
    case A_WAVE: return cls_wave;
    case A_SHAKE: return cls_shake;
    case A_ROCKET:
    case A_PARACHUTE: return cls_bump;
    case A_APPROACH: return cls_approach;
    case A_DEPART: return cls_depart;
    case A_KICK: return cls_kick;
    case A_PUSH: return cls_push;
    case A_HUG: return cls_hug;
    case A_EXCHANGE: return cls_exchange;
    default: return cls_punch;
    }
}

/* ---- one recording ----------------------------------------------------------- */

/* A synthetic recording in the dataset's camera frame. */
typedef struct take {
    int T, J, start, stop; /* frames; the interaction is [start, stop) */
    double *p[2];          /* [T][J][3] metres, y up; 0 = actor, 1 = reactor */
} take;

static void take_free(take *k)
{
    free(k->p[0]);
    free(k->p[1]);
    k->p[0] = k->p[1] = NULL;
}

static int scene_alloc(scene *sc)
{
    size_t n = 2 * (size_t)sc->T;
    sc->m = calloc(n, sizeof *sc->m);
    sc->c = calloc(n, sizeof *sc->c);
    sc->p = calloc(n * NP, sizeof *sc->p);
    return sc->m && sc->c && sc->p ? 0 : -1;
}

static void scene_free(scene *sc)
{
    free(sc->m);
    free(sc->c);
    free(sc->p);
}

/* Lay out the whole interaction in the scene frame. */
static void choreograph(scene *sc)
{
    class_fn fn = class_of(sc->act);
    fn(sc, PH_PLAN);
    /* An interaction longer than the recording is played faster; a shorter
     * one somewhat slower (down to 3/4 speed) and, in SBU, later by part of
     * the time that is still left over. */
    sc->warp = maxd(sc->len / sc->S, 0.75);
    sc->ts += sc->late * (sc->S - sc->len / sc->warp);
    fn(sc, PH_BODY);
    place(sc, 0);
    place(sc, 1);
    fn(sc, PH_ACTOR);
    hands(sc, 0);
    feet(sc, 0);
    pose_all(sc, 0);
    fn(sc, PH_REACTOR);
    hands(sc, 1);
    feet(sc, 1);
    pose_all(sc, 1);
}

/* Turn the scene about y by phi into a camera frame. */
static v3 turned(v3 q, double c, double s) { return V(q.x * c + q.z * s, q.y, -q.x * s + q.z * c); }

/* Where the scene's x extent lies once turned, so that SBU's people can be
 * kept inside the image. */
static void x_extent(const scene *sc, double c, double s, double *lo, double *hi)
{
    *lo = 1e9;
    *hi = -1e9;
    for (int who = 0; who < 2; who++)
        for (int t = 0; t < sc->T; t++)
            for (int j = 0; j < NP; j++) {
                double x = turned(jnt(sc, who, t, j), c, s).x;
                *lo = x < *lo ? x : *lo;
                *hi = x > *hi ? x : *hi;
            }
}

/* The scene's rigid move into the camera frame: a turn about y by phi, then
 * a shift.  hh: the pair stands along x about 1.5 m from the camera, floor
 * about 1.25 m below it; SBU: person 1 (the actor) on the image's left,
 * which is +X, 2 to 2.5 m away, both inside the image (|X| < 1.28 m) as far
 * as the motion allows. */
static void to_camera(const scene *sc, int kind, int actor_on_plus_x, rg_rng *r, take *k)
{
    double phi = rg_rng_range(r, -0.1, 0.1) + (actor_on_plus_x ? PI : 0);
    double shift = rg_rng_range(r, -1, 1);
    double fy = kind == K_HH ? rg_rng_range(r, -1.3, -1.2) : rg_rng_range(r, -1.33, -1.25);
    double cz = kind == K_HH ? rg_rng_range(r, 1.4, 1.7) : rg_rng_range(r, 2.0, 2.5);
    double c = cos(phi), s = sin(phi), cx = 0.125 + 0.075 * shift, lo, hi;
    if (kind == K_SBU) {
        x_extent(sc, c, s, &lo, &hi);
        cx = -(lo + hi) / 2 + shift * clampd((2.4 - (hi - lo)) / 2, 0, 0.1);
    }
    for (int who = 0; who < 2; who++)
        for (int t = 0; t < sc->T; t++)
            for (int j = 0; j < k->J; j++) {
                v3 q = turned(jnt(sc, who, t, kind == K_HH ? hh_points[j] : j), c, s);
                double *o = k->p[who] + ((size_t)t * k->J + j) * 3;
                o[0] = q.x + cx;
                o[1] = q.y + fy;
                o[2] = q.z + cz;
            }
}

/* The frame counts and the onset: hh recordings are 150..300 frames at 30 fps
 * with idle frames before and after the annotated interaction, SBU ones
 * 60..120 frames at 15 fps, all interaction. */
static void take_times(int kind, rg_rng *r, scene *sc, take *k)
{
    if (kind == K_HH) {
        sc->fps = 30;
        k->T = 150 + rg_rng_int(r, 151);
        k->start = 10 + rg_rng_int(r, 26);
        k->stop = k->T - 8 - rg_rng_int(r, 18);
        double onset = rg_rng_range(r, 0.1, 0.4);
        sc->ts = k->start / sc->fps + onset;
        sc->S = (k->stop - k->start) / sc->fps - onset - 0.2;
    } else {
        sc->fps = 15;
        k->T = 60 + rg_rng_int(r, 61);
        k->start = 0;
        k->stop = k->T;
        sc->ts = rg_rng_range(r, 0.2, 0.7);
        sc->S = k->T / sc->fps - sc->ts - 0.3;
        sc->late = rg_rng_range(r, 0, 0.6);
    }
    sc->T = k->T;
}

static int make_take(int kind, int act, rg_rng *r, const body *actor, const body *reactor,
                     int actor_on_plus_x, take *k)
{
    scene sc;
    memset(&sc, 0, sizeof sc);
    memset(k, 0, sizeof *k);
    sc.act = act;
    sc.r = r;
    sc.b[0] = *actor;
    sc.b[1] = *reactor;
    take_times(kind, r, &sc, k);
    k->J = kind == K_HH ? 8 : 15;
    int rc = -1;
    if (scene_alloc(&sc) < 0)
        goto out;
    k->p[0] = malloc((size_t)k->T * k->J * 3 * sizeof(double));
    k->p[1] = malloc((size_t)k->T * k->J * 3 * sizeof(double));
    if (!k->p[0] || !k->p[1])
        goto out;
    choreograph(&sc);
    to_camera(&sc, kind, actor_on_plus_x, r, k);
    rc = 0;
out:
    scene_free(&sc);
    if (rc < 0)
        take_free(k);
    return rc;
}

/* ---- seeds ------------------------------------------------------------------ */

/* Independent streams for (seed, a, b): recording i of class c, or a
 * participant's body. */
static rg_rng stream(unsigned long long seed, uint64_t a, uint64_t b)
{
    rg_rng r = {seed ^ (a * 0x9e3779b97f4a7c15ULL) ^ (b * 0xc2b2ae3d27d4eb4fULL)};
    r.s = rg_rng_next(&r) ^ 0x5851f42d4c957f2dULL;
    return r;
}

static int kind_of(const char *skeleton)
{
    if (skeleton && strcmp(skeleton, "hh8") == 0)
        return K_HH;
    if (skeleton && strcmp(skeleton, "sbu15") == 0)
        return K_SBU;
    return -1;
}

int rg_synth_n_classes(const char *skeleton)
{
    int kind = kind_of(skeleton);
    return kind == K_HH ? 4 : kind == K_SBU ? 8 : 0;
}

const char *rg_synth_class(const char *skeleton, int k)
{
    if (k < 0 || k >= rg_synth_n_classes(skeleton))
        return NULL;
    return kind_of(skeleton) == K_HH ? hh_class_names[k] : sbu_class_names[k];
}

static int act_of(int kind, int cls) { return kind == K_HH ? hh_acts[cls] : sbu_acts[cls]; }

/* Here rather than beside the loaders (model/data/data.c, which calls it for
 * every sequence of a dataset): it is public, and libreact, which has the
 * generator, has no loaders. */
void rg_sequence_free(rg_sequence *s)
{
    if (!s)
        return;
    free(s->a);
    free(s->b);
    s->a = s->b = NULL;
    s->frames = 0;
}

rg_status rg_synth_sequence(const char *skeleton, int class_index, unsigned long long seed,
                            rg_sequence *out, char *err, size_t errlen)
{
    int kind = kind_of(skeleton);
    memset(out, 0, sizeof *out);
    if (kind < 0)
        return rg_fail(err, errlen, "synth: skeleton \"%s\", expected hh8 or sbu15",
                       skeleton ? skeleton : "(null)");
    if (class_index < 0 || class_index >= rg_synth_n_classes(skeleton))
        return rg_fail(err, errlen, "synth: class %d, expected 0..%d", class_index,
                       rg_synth_n_classes(skeleton) - 1);
    rg_rng r = stream(seed, (uint64_t)class_index + 1, 0x5e9);
    body ba, bb;
    body_make(&r, &ba);
    body_make(&r, &bb);
    int side = rg_rng_uniform(&r) < 0.5;
    take k;
    if (make_take(kind, act_of(kind, class_index), &r, &ba, &bb, kind == K_SBU || side, &k) < 0)
        return rg_errorf(err, errlen, RG_ENOMEM, "synth: out of memory");
    int T = k.stop - k.start, J = k.J;
    out->a = malloc((size_t)T * J * 3 * sizeof *out->a);
    out->b = malloc((size_t)T * J * 3 * sizeof *out->b);
    if (!out->a || !out->b) {
        take_free(&k);
        rg_sequence_free(out);
        return rg_errorf(err, errlen, RG_ENOMEM, "synth: out of memory");
    }
    for (size_t i = 0; i < (size_t)T * J * 3; i++) {
        out->a[i] = (rg_real)k.p[0][(size_t)k.start * J * 3 + i];
        out->b[i] = (rg_real)k.p[1][(size_t)k.start * J * 3 + i];
    }
    out->frames = T;
    out->joints = J;
    out->label = class_index;
    out->subject = 0;
    snprintf(out->source, sizeof out->source, "synth:%s/%s/seed %llu", skeleton,
             rg_synth_class(skeleton, class_index), seed);
    take_free(&k);
    return 0;
}

/* ---- writing files ---------------------------------------------------------- */

static int is_dir(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* mkdir -p. */
static int make_dirs(const char *path, char *err, size_t errlen)
{
    char buf[4096];
    size_t n = strlen(path);
    if (n == 0 || n >= sizeof buf)
        return rg_fail(err, errlen, "%s: bad directory name", path);
    memcpy(buf, path, n + 1);
    for (size_t i = 1; i <= n; i++) {
        if (buf[i] != '/' && buf[i] != '\0')
            continue;
        char c = buf[i];
        buf[i] = '\0';
        if (mkdir(buf, 0777) < 0 && !(errno == EEXIST && is_dir(buf)))
            return rg_fail(err, errlen, "%s: cannot create directory: %s", buf, strerror(errno));
        buf[i] = c;
    }
    return 0;
}

static int path_of(char *buf, size_t n, char *err, size_t errlen, const char *fmt, ...)
    __attribute__((format(printf, 5, 6)));

static int path_of(char *buf, size_t n, char *err, size_t errlen, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int k = vsnprintf(buf, n, fmt, ap);
    va_end(ap);
    if (k < 0 || (size_t)k >= n)
        return rg_fail(err, errlen, "synth: path too long");
    return 0;
}

/* Close f, reporting a failed write or close of path. */
static int close_file(FILE *f, const char *path, int failed, char *err, size_t errlen)
{
    int bad = failed || ferror(f);
    if (fclose(f) != 0)
        bad = 1;
    return bad ? rg_fail(err, errlen, "%s: write failed: %s", path, strerror(errno)) : 0;
}

/* One hh user file: "<dt> 8 x0 y0 z0 ... x7 y7 z7" in millimetres; dt jitters
 * around 1/30 s as the Kinect's does. */
static int write_hh_user(const char *path, const take *k, int who, rg_rng *r, char *err,
                         size_t errlen)
{
    FILE *f = fopen(path, "w");
    if (!f)
        return rg_fail(err, errlen, "%s: cannot create: %s", path, strerror(errno));
    int bad = 0;
    for (int t = 0; t < k->T && !bad; t++) {
        double dt = clampd(1 / 30.0 + 0.004 * rg_rng_normal(r), 0.022, 0.05);
        bad = fprintf(f, "%.6f %d", dt, k->J) < 0;
        for (int i = 0; i < k->J * 3 && !bad; i++)
            bad = fprintf(f, " %.4f", 1000 * k->p[who][(size_t)t * k->J * 3 + i]) < 0;
        if (!bad)
            bad = fputc('\n', f) == EOF;
    }
    return close_file(f, path, bad, err, errlen);
}

static const char hh_letter[4] = {'w', 's', 'r', 'p'};

/* Recording i of class c: pair i % 5 + 1, recording i / 5, so that every pair
 * has every class once per_class >= 5.  A pair's two people keep their bodies
 * across recordings. */
static int write_hh_take(const char *dir, int c, int i, unsigned long long seed, FILE *notes,
                         const char *notes_path, char *err, size_t errlen)
{
    int pair = i % 5 + 1, rec = i / 5;
    rg_rng r = stream(seed, (uint64_t)c + 1, (uint64_t)i + 1);
    int leader = rg_rng_uniform(&r) < 0.5; /* 0: user 1 leads */
    int side = rg_rng_uniform(&r) < 0.5;
    body users[2];
    for (int u = 0; u < 2; u++) {
        rg_rng br = stream(seed, 0xb0d1, (uint64_t)(pair * 10 + u + 1));
        body_make(&br, &users[u]);
    }
    take k;
    if (make_take(K_HH, hh_acts[c], &r, &users[leader], &users[1 - leader], side, &k) < 0)
        return rg_errorf(err, errlen, RG_ENOMEM, "synth: out of memory");
    int rc = 0;
    for (int u = 0; u < 2 && rc == 0; u++) {
        char path[4096];
        rc = path_of(path, sizeof path, err, errlen, "%s/%s/pair_%d_rec_%d_user_%d.txt", dir,
                     hh_class_names[c], pair, rec, u + 1);
        if (rc == 0) /* the leader is character A, take person 0 */
            rc = write_hh_user(path, &k, u == leader ? 0 : 1, &r, err, errlen);
    }
    if (rc == 0 && fprintf(notes, "%c %d %d %d %d %d\n", hh_letter[c], pair, rec, k.start,
                           k.stop, leader) < 0)
        rc = rg_fail(err, errlen, "%s: write failed: %s", notes_path, strerror(errno));
    take_free(&k);
    return rc;
}

static int write_hh(const char *dir, int per_class, unsigned long long seed, char *err,
                    size_t errlen)
{
    char path[4096];
    for (int c = 0; c < 4; c++)
        if (path_of(path, sizeof path, err, errlen, "%s/%s", dir, hh_class_names[c]) < 0 ||
            make_dirs(path, err, errlen) < 0)
            return -1;
    if (path_of(path, sizeof path, err, errlen, "%s/annotation.txt", dir) < 0)
        return -1;
    FILE *notes = fopen(path, "w");
    if (!notes)
        return rg_fail(err, errlen, "%s: cannot create: %s", path, strerror(errno));
    int rc = 0;
    for (int i = 0; i < per_class && rc == 0; i++)
        for (int c = 0; c < 4 && rc == 0; c++)
            rc = write_hh_take(dir, c, i, seed, notes, path, err, errlen);
    if (close_file(notes, path, 0, rc < 0 ? NULL : err, errlen) < 0)
        rc = -1;
    return rc;
}

/* One skeleton_pos.txt: "<frame>,x,y,z,..." in normalized image coordinates
 * (the inverse of the loader's conversion), CRLF line ends like the real
 * files. */
static int write_sbu_file(const char *path, const take *k, char *err, size_t errlen)
{
    FILE *f = fopen(path, "w");
    if (!f)
        return rg_fail(err, errlen, "%s: cannot create: %s", path, strerror(errno));
    int bad = 0;
    for (int t = 0; t < k->T && !bad; t++) {
        bad = fprintf(f, "%d", t + 1) < 0;
        for (int who = 0; who < 2 && !bad; who++)
            for (int j = 0; j < k->J && !bad; j++) {
                const double *q = k->p[who] + ((size_t)t * k->J + j) * 3;
                double x = (1280 - 1000 * q[0]) / 2560, y = (960 - 1000 * q[1]) / 1920;
                double z = 1000 * q[2] * 7.8125 / 10000;
                bad = fprintf(f, ",%.6f,%.6f,%.6f", x, y, z) < 0;
            }
        if (!bad)
            bad = fputs("\r\n", f) == EOF;
    }
    return close_file(f, path, bad, err, errlen);
}

/* The participant sets of each fold of the official split. */
static const char *const sbu_sets[5][5] = {
    {"s01s02", "s03s04", "s05s02", "s06s04", NULL},
    {"s02s03", "s02s07", "s03s05", "s05s03", NULL},
    {"s01s03", "s01s07", "s07s01", "s07s03", NULL},
    {"s02s01", "s02s06", "s03s02", "s03s06", NULL},
    {"s04s02", "s04s03", "s04s06", "s06s02", "s06s03"},
};

static int sets_in(int fold) { return sbu_sets[fold][4] ? 5 : 4; }

/* Recording i of class c: fold i % 5, rotating over the fold's participant
 * sets; person 1 is participant sXX, person 2 sYY, each with one body. */
static int write_sbu_take(const char *dir, int c, int i, unsigned long long seed, int *takes,
                          char *err, size_t errlen)
{
    int fold = i % 5, si = (i / 5 + c) % sets_in(fold);
    const char *set = sbu_sets[fold][si];
    int take_no = ++takes[(fold * 5 + si) * 8 + c];
    body person[2];
    for (int u = 0; u < 2; u++) {
        int id = (set[1 + 3 * u] - '0') * 10 + (set[2 + 3 * u] - '0'); /* sXX, sYY */
        rg_rng br = stream(seed, 0xb0d2, (uint64_t)id);
        body_make(&br, &person[u]);
    }
    rg_rng r = stream(seed, (uint64_t)c + 101, (uint64_t)i + 1);
    char path[4096];
    if (path_of(path, sizeof path, err, errlen, "%s/%s/%02d/%03d", dir, set, c + 1, take_no) < 0 ||
        make_dirs(path, err, errlen) < 0 ||
        path_of(path, sizeof path, err, errlen, "%s/%s/%02d/%03d/skeleton_pos.txt", dir, set,
                c + 1, take_no) < 0)
        return -1;
    take k;
    if (make_take(K_SBU, sbu_acts[c], &r, &person[0], &person[1], 1, &k) < 0)
        return rg_errorf(err, errlen, RG_ENOMEM, "synth: out of memory");
    int rc = write_sbu_file(path, &k, err, errlen);
    take_free(&k);
    return rc;
}

static int write_sbu(const char *dir, int per_class, unsigned long long seed, char *err,
                     size_t errlen)
{
    int takes[5 * 5 * 8] = {0}; /* takes so far of (fold, set, class) */
    if (make_dirs(dir, err, errlen) < 0)
        return -1;
    for (int i = 0; i < per_class; i++)
        for (int c = 0; c < 8; c++)
            if (write_sbu_take(dir, c, i, seed, takes, err, errlen) < 0)
                return -1;
    return 0;
}

int rg_synth_write(const char *skeleton, const char *dir, int per_class, unsigned long long seed,
                   char *err, size_t errlen)
{
    int kind = kind_of(skeleton);
    if (kind < 0)
        return rg_fail(err, errlen, "synth: skeleton \"%s\", expected hh8 or sbu15",
                       skeleton ? skeleton : "(null)");
    /* hh recording numbers and SBU take folders have room for this many */
    int most = kind == K_HH ? 500 : 999;
    if (per_class < 1 || per_class > most)
        return rg_fail(err, errlen, "synth: %d recordings per class, expected 1..%d", per_class,
                       most);
    if (!dir || !*dir)
        return rg_fail(err, errlen, "synth: no directory");
    return kind == K_HH ? write_hh(dir, per_class, seed, err, errlen)
                        : write_sbu(dir, per_class, seed, err, errlen);
}
