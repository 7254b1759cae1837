#!/usr/bin/env bash
# scripts/crossval.sh -- the documented long run behind model/weights/ and
# docs/results.md.  Real data is read from ../shared/data in place.
#
#   scripts/crossval.sh [RUNS_DIR]            (default runs/)
#   STAGES="cv study decay zero online levers cls ship eval plot" EPOCHS=100 THREADS=1 JOBS=2 scripts/crossval.sh
#
# Stages:
#   cv      the three shipped recipes on the five leave-one-pair-out folds (at
#           half the windows, to fit two cores: CV_STRIDE, CV_EPOCHS)
#   study   the speed term at full size on fold 5 (an earlier session's recipe study)
#   decay   the actor skip with the output layer's weight decay, on the five folds
#   zero    the same levers on the zero-start recipe, on the five folds
#   online  the online recipe with stronger speed terms, on the five folds
#   levers  each lever of the motion work alone, at a smaller size, on the five folds
#   cls     the recognition classifier (docs/model.md §6) per fold, augmented
#   ship    the shipped models on all five pairs, and the shipped classifier
#   eval    reactgan eval over every fold of everything -> RUNS/eval.json, RUNS/eval.txt
#   plot    training curves of the shipped models -> docs/img/curves-*.png
#
# Every run is resumable: a run whose model exists is skipped; one that was
# interrupted continues from its checkpoint (OUT.ckpt, written every 10
# epochs), so one invocation can span sessions.  JOBS runs go at once, each
# with THREADS threads (JOBS x THREADS = the machine's cores).  Wall times
# go to RUNS/times.tsv.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-runs}
DATA=${DATA:-../shared/data/hh}
EPOCHS=${EPOCHS:-100}       # the shipped models
CV_EPOCHS=${CV_EPOCHS:-60}  # the folds, at CV_STRIDE
LEVER_EPOCHS=${LEVER_EPOCHS:-25}
CV_STRIDE=${CV_STRIDE:-10}
CLS_EPOCHS=${CLS_EPOCHS:-40}
THREADS=${THREADS:-1}
JOBS=${JOBS:-2}
STAGES=${STAGES:-"cv study decay zero online levers cls ship eval plot"}
TOOL=${TOOL:-build/reactgan}
PY=${PYTHON:-/usr/bin/python3}
mkdir -p "$RUNS"
[ -d "$DATA" ] || { echo "crossval: no data at $DATA (docs/data.md says where to get it)" >&2; exit 1; }

# ---- the recipes ----------------------------------------------------------
# The paper's sizes for the shipped models; RMSprop with a cosine decay of
# the learning rate; the last epoch is kept (the decay ends there), so no
# test fold is looked at to choose it.
SIZES="--he 60 --ha 300 --hd 300 --hdisc 64"
COMMON="--format hh --seed 1 --checkpoint-every 10 --keep last --lr-schedule cosine"
# The speed term (--speed 3 --speed-lag 5, over 1/6 s) is in every shipped
# recipe since the fold-5 study below (docs/results.md, "The speed term").
# hh8-sampled-v1 is the noise recipe shipped before the term, kept on the
# folds as its reference.
SPEED="--speed 3 --speed-lag 5"
# last session's seeded recipe, the speed study's reference
SEEDED_REF="$SIZES --start seeded --output residual --lr 0.001 --augment swap,warp --vel 1 --guide 5"
# The seeded and online models since the output decay (docs/results.md,
# "The decoder's share"): the actor skip (docs/model.md §3.5), started
# from the seeded linear baseline, a smaller generator (Ha = Hd = 128) and
# decoupled weight decay of the output layer, so that the decoder only
# corrects the linear reaction; the seeded one with a stronger speed term.
# The shipped two read the actor through the skip's 3-frame median, so that
# the Kinect's one-frame glitches do not pass into the reactor.
SEEDED_SMALL="--he 60 --ha 128 --hd 128 --hdisc 64 --start seeded --output residual --lr 0.001"
SEEDED_SMALL+=" --augment swap,warp --vel 1 --guide 5 --skip actor"
SEEDED_MEDIAN="${SEEDED_SMALL/--skip actor/--skip actor-median3}"
# hh8 trains on 80-frame windows since this session's long-window study
# (docs/results.md, "Tried: training on 80-frame windows"), guided
# attention's free band kept at 8 frames (0.1 of 80, as 0.2 of 40 was).
W80="--window 80 --guide-width 0.1"
SEEDED_SHIP="$SEEDED_MEDIAN --speed 8 --speed-lag 5 --out-decay 300"
ONLINE_SHIP="--causal $SEEDED_MEDIAN $SPEED --out-decay 100"
declare -A RECIPE=(
    [hh8]="$SIZES --lr 0.01 --guide 5 $SPEED $W80"
    # folds only: hh8 as shipped until then, on 40-frame windows
    [hh8-w40]="$SIZES --lr 0.01 --guide 5 $SPEED"
    # folds only: hh8 with the velocity term (docs/results.md, "Tried: the
    # velocity term on the zero-start recipe"): better on the folds'
    # 40-frame windows, not shipped (its shipped candidate jittered on
    # long sequences and moved less in the viewer's examples)
    [hh8-vel1]="$SIZES --lr 0.01 --guide 5 $SPEED --vel 1"
    # the seeded and online models train on 80-frame windows too since the
    # sixth session (docs/results.md, "The seeded and online models on
    # 80-frame windows"), the online one with the speed term at 5, the
    # seeded one with hh8-sampled's noise input ("Tried: a noise input on
    # the seeded and online models"); since the seventh the online one's
    # speed term is pooled over the window ("The speed term pooled over the
    # window"; its folds there are runs/r9/hh8-online-spw5)
    [hh8-seeded]="$SEEDED_SHIP $W80 --noise 8 --noise-k 3"
    [hh8-online]="${ONLINE_SHIP/--speed 3/--speed 5} $W80 --speed-pool window"
    # folds only: the online one as shipped in the sixth session
    [hh8-online-w80-speed5]="${ONLINE_SHIP/--speed 3/--speed 5} $W80"
    # folds only: the seeded one without the noise input
    [hh8-seeded-w80]="$SEEDED_SHIP $W80"
    # folds only: both as shipped until then, on 40-frame windows; and the
    # online one on 80-frame windows with the speed term at 3
    [hh8-seeded-w40]="$SEEDED_SHIP"
    [hh8-online-w40]="$ONLINE_SHIP"
    [hh8-online-w80-speed3]="$ONLINE_SHIP $W80"
    # folds only: the shipped online recipe with the noise input, and with
    # the speed term at 8
    [hh8-online-noise]="${ONLINE_SHIP/--speed 3/--speed 5} $W80 --noise 8 --noise-k 3"
    # folds only (ninth session): the shipped online recipe with the noise
    # input and a tenth of the output decay, so that the decoder, where the
    # noise enters, has more of the pose (does the streamed reactor then wave
    # as hh8-sampled does? A little more, 0.72 against 0.68, at 0.814x zero
    # velocity: not adopted)
    [hh8-online-noise-d10]="--causal $SEEDED_MEDIAN --speed 5 --speed-lag 5 --out-decay 10 $W80 --speed-pool window --noise 8 --noise-k 3"
    [hh8-online-w80-speed8]="${ONLINE_SHIP/--speed 3/--speed 8} $W80"
    # folds only (tenth session): the same with eight draws a window for the
    # variety loss instead of three (does a reaction commit to a wave's phase
    # when the best of eight is trained?), at the shipped decay and at a tenth
    # of it; and the seeded recipe with eight draws. Not adopted: waving 0.68-0.71
    # over 1/6 s, the rest within the seed's spread (docs/results.md)
    [hh8-online-noise-k8]="${ONLINE_SHIP/--speed 3/--speed 5} $W80 --speed-pool window --noise 8 --noise-k 8"
    [hh8-online-noise-k8-d10]="--causal $SEEDED_MEDIAN --speed 5 --speed-lag 5 --out-decay 10 $W80 --speed-pool window --noise 8 --noise-k 8"
    [hh8-seeded-noise-k8]="$SEEDED_SHIP $W80 --noise 8 --noise-k 8"
    # folds only (seventh session): the speed term at 8 with the noise input
    [hh8-online-speed8-noise]="${ONLINE_SHIP/--speed 3/--speed 8} $W80 --noise 8 --noise-k 3"
    # folds only (seventh session): the speed term pooled over the window
    # (--speed-pool window: how far each joint goes in the window, not when)
    [hh8-online-spw8]="${ONLINE_SHIP/--speed 3/--speed 8} $W80 --speed-pool window"
    [hh8-seeded-spw]="$SEEDED_SHIP $W80 --noise 8 --noise-k 3 --speed-pool window"
    [hh8-seeded-spw4]="${SEEDED_SHIP/--speed 8/--speed 4} $W80 --noise 8 --noise-k 3 --speed-pool window"
    [hh8-seeded-spw2]="${SEEDED_SHIP/--speed 8/--speed 2} $W80 --noise 8 --noise-k 3 --speed-pool window"
    [hh8-spw]="$SIZES --lr 0.01 --guide 5 $SPEED $W80 --speed-pool window"
    [hh8-spw1]="$SIZES --lr 0.01 --guide 5 --speed 1 --speed-lag 5 $W80 --speed-pool window"
    # folds only: the shipped online recipe and the one it replaced at
    # another seed (the run-to-run noise of the pooled term's gain)
    [hh8-online-seed2]="${ONLINE_SHIP/--speed 3/--speed 5} $W80 --speed-pool window --seed 2"
    [hh8-online-w80-speed5-seed2]="${ONLINE_SHIP/--speed 3/--speed 5} $W80 --seed 2"
    # folds only (eighth session): the discriminator reads the velocity too
    # (--disc-input pose+velocity), and the adversarial terms weigh more in
    # G's loss (--adv); the last one is the weight alone, as the control
    [hh8-online-dv]="${ONLINE_SHIP/--speed 3/--speed 5} $W80 --speed-pool window --disc-input pose+velocity"
    [hh8-online-dv-adv10]="${ONLINE_SHIP/--speed 3/--speed 5} $W80 --speed-pool window --disc-input pose+velocity --adv 10"
    [hh8-online-dv-adv30]="${ONLINE_SHIP/--speed 3/--speed 5} $W80 --speed-pool window --disc-input pose+velocity --adv 30"
    [hh8-online-adv10]="${ONLINE_SHIP/--speed 3/--speed 5} $W80 --speed-pool window --adv 10"
    # the same velocity D learning ten times faster than G (it stayed near chance at G's rate)
    [hh8-online-dv-adv10-lrd]="${ONLINE_SHIP/--speed 3/--speed 5} $W80 --speed-pool window --disc-input pose+velocity --adv 10 --lr-d 0.01"
    [hh8-dv]="$SIZES --lr 0.01 --guide 5 $SPEED $W80 --disc-input pose+velocity"
    [hh8-dv-adv10]="$SIZES --lr 0.01 --guide 5 $SPEED $W80 --disc-input pose+velocity --adv 10"
    [hh8-adv10]="$SIZES --lr 0.01 --guide 5 $SPEED $W80 --adv 10"
    # folds only (tenth session): D shown the real reactions through a 3-frame
    # median (--disc-real despiked), so that the recording's one-frame glitches
    # are no sign of realness and a wobble looks generated: on hh8's recipe and
    # at --adv 10 (which bought a tremble with the recorded ones). Not adopted:
    # the tremble stayed at --adv 10 (jitter 1.46) and AFD rose 6%; on hh8's
    # recipe jitter tripled (docs/results.md, "Eight draws ... and D shown the
    # despiked recording")
    [hh8-despiked]="$SIZES --lr 0.01 --guide 5 $SPEED $W80 --disc-real despiked"
    [hh8-adv10-despiked]="$SIZES --lr 0.01 --guide 5 $SPEED $W80 --adv 10 --disc-real despiked"
    # folds only (eighth session): hh8 trained with the pre-roll it is served with
    [hh8-preroll6]="$SIZES --lr 0.01 --guide 5 $SPEED $W80 --preroll 6"
    # folds only: the same without the median
    [hh8-seeded-v3]="$SEEDED_SMALL --speed 8 --speed-lag 5 --out-decay 300"
    [hh8-online-v2]="--causal $SEEDED_SMALL $SPEED --out-decay 100"
    [hh8-sampled]="$SIZES --lr 0.01 --guide 5 --noise 8 --noise-k 3 $SPEED"
    # folds only (ninth session): hh8's recipe with hh8-sampled's noise input
    # (hh8-sampled on 80-frame windows: the waving reactor's phase is not in
    # the actor's motion, and a noise model's reaction commits to one;
    # docs/results.md, "The hand-speed band against the recording itself")
    # (not adopted: it trembles, jitter 2.1); the same with the velocity
    # term, and at half the learning rate, against the tremble (neither
    # adopted: the first loses the motion, the second the error)
    [hh8-noise]="$SIZES --lr 0.01 --guide 5 $SPEED $W80 --noise 8 --noise-k 3"
    [hh8-noise-vel1]="$SIZES --lr 0.01 --guide 5 $SPEED $W80 --noise 8 --noise-k 3 --vel 1"
    [hh8-noise-lr5]="$SIZES --lr 0.005 --guide 5 $SPEED $W80 --noise 8 --noise-k 3"
    # folds only (shipped until the speed term): the noise recipe without it
    [hh8-sampled-v1]="$SIZES --lr 0.01 --guide 5 --noise 8 --noise-k 3"
    # folds only: hh8-seeded as shipped until the skip; the skip on the
    # online recipe; and both kept at the best epoch on the next pair
    # (which then is not trained on) instead of the last
    [hh8-seeded-noskip]="$SEEDED_REF $SPEED"
    # folds only: hh8-seeded and hh8-online as shipped until the output
    # decay (the skip at the paper's sizes; the online one without it)
    [hh8-seeded-v2]="$SEEDED_REF $SPEED --skip actor"
    [hh8-online-v1]="--causal $SEEDED_REF $SPEED"
    [hh8-online-skip]="--causal $SEEDED_REF $SPEED --skip actor"
    [hh8-seeded-skip-best]="$SEEDED_REF $SPEED --skip actor --keep best --val VAL"
    [hh8-online-skip-best]="--causal $SEEDED_REF $SPEED --skip actor --keep best --val VAL"
)
# Inference settings the ship stage adds to a trained file (reactgan set):
# hh8's pre-roll since the eighth session (docs/results.md, "A discriminator
# that reads velocities, and a pre-roll"), hh8-sampled's since the ninth
# ("hh8-sampled's pre-roll"); the folds are scored with it by reactgan eval
# --preroll 6 (3)
declare -A SET=([hh8]="--preroll 6" [hh8-sampled]="--preroll 3")
# The models the ship stage trains (SHIP_RECIPES="..." to choose)
read -r -a SHIPPED <<< "${SHIP_RECIPES:-hh8 hh8-seeded hh8-online hh8-sampled}"
# The recipes the folds run (CV_RECIPES="..." to choose; hh8-sampled's
# variety loss makes three forward passes a window, 3-4x the time of hh8).
read -r -a CV_SET <<< "${CV_RECIPES:-hh8 hh8-w40 hh8-vel1 hh8-seeded hh8-online hh8-seeded-w40 hh8-online-w40 hh8-online-w80-speed3 hh8-seeded-w80 hh8-online-noise hh8-online-noise-d10 hh8-online-noise-k8 hh8-online-noise-k8-d10 hh8-seeded-noise-k8 hh8-online-w80-speed5 hh8-online-w80-speed8 hh8-online-speed8-noise hh8-online-spw8 hh8-seeded-spw hh8-seeded-spw4 hh8-seeded-spw2 hh8-spw hh8-spw1 hh8-online-seed2 hh8-online-w80-speed5-seed2 hh8-online-dv hh8-online-dv-adv10 hh8-online-dv-adv30 hh8-online-adv10 hh8-online-dv-adv10-lrd hh8-dv hh8-dv-adv10 hh8-adv10 hh8-despiked hh8-adv10-despiked hh8-preroll6 hh8-noise hh8-noise-vel1 hh8-noise-lr5 hh8-sampled hh8-sampled-v1 hh8-seeded-v3 hh8-online-v2 hh8-seeded-v2 hh8-online-v1 hh8-seeded-noskip hh8-online-skip hh8-seeded-skip-best hh8-online-skip-best}"

# The levers, each alone against its own reference row, at a smaller size
# (as the paper's loss ablations were run) and fewer epochs: zero start
# (reference: the paper's recipe, constant learning rate 0.01) and seeded
# (reference: the residual layer at a constant 0.001).
SMALL="--he 32 --ha 128 --hd 128 --hdisc 32 --stride 10"
ZERO="$SMALL --lr 0.01 --lr-schedule constant"
SEEDED="$SMALL --start seeded --output residual --lr 0.001 --lr-schedule constant"
declare -A LEVER=(
    [z_ref]="$ZERO"
    [z_cosine]="$ZERO --lr-schedule cosine"
    [z_guide]="$ZERO --guide 5"
    [z_vel]="$ZERO --vel 1"
    [z_swap_warp]="$ZERO --augment swap,warp"
    [z_mirror]="$ZERO --augment swap,warp,mirror"
    [z_mean_terms]="$ZERO --reduce mean --gamma 20"
    [z_teacher]="$ZERO --teacher 0.5"
    [z_noise]="$ZERO --noise 8 --noise-k 4"
    [s_ref]="$SEEDED"
    [s_cosine]="$SEEDED --lr-schedule cosine"
    [s_anchored]="$SEEDED --output anchored"
    [s_vel]="$SEEDED --vel 1"
    [s_guide]="$SEEDED --guide 5"
    [s_swap_warp]="$SEEDED --augment swap,warp"
    [s_mean_terms]="$SEEDED --reduce mean --gamma 20 --vel 20"
    [s_teacher]="$SEEDED --teacher 0.5"
    [s_best_val]="$SEEDED --keep best --val VAL"
)
LEVERS=(z_ref z_cosine z_guide z_vel z_swap_warp z_mirror z_mean_terms z_teacher z_noise
        s_ref s_cosine s_anchored s_vel s_guide s_swap_warp s_mean_terms s_teacher s_best_val)
# LEVER_SET="z_ref z_guide" runs some of them (two invocations can share the list)
read -r -a LEVER_RUN <<< "${LEVER_SET:-${LEVERS[*]}}"

# The speed study: full size, the folds' settings (CV_EPOCHS at CV_STRIDE),
# on fold 5 only (trained on pairs 1-4).  Each row is a shipped recipe of
# last session with the speed term added (--speed W --speed-lag L); the
# shipped recipes' own fold-5 runs of the cv stage are the references.
declare -A STUDY=(
    [s_speed1]="$SEEDED_REF --speed 1"
    [s_speed3]="$SEEDED_REF --speed 3"
    [s_speed3_lag5]="$SEEDED_REF --speed 3 --speed-lag 5"
    [s_speed3_lag5_lr3]="${SEEDED_REF/--lr 0.001/--lr 0.003} --speed 3 --speed-lag 5"
    [s_speed10_lag5]="$SEEDED_REF --speed 10 --speed-lag 5"
    [z_speed3_lag5]="$SIZES --lr 0.01 --guide 5 --speed 3 --speed-lag 5"
    [z_speed3_lag5_vel1]="$SIZES --lr 0.01 --guide 5 --speed 3 --speed-lag 5 --vel 1"
)
STUDIES=(s_speed1 s_speed3 s_speed3_lag5 s_speed3_lag5_lr3 s_speed10_lag5 z_speed3_lag5
         z_speed3_lag5_vel1)

# The decay study (docs/results.md, "The decoder's share"): the actor skip
# with a smaller generator and the output layer's weight decay, on all five
# folds at the cv stage's settings, seeded and online.  hh8-seeded and
# hh8-online (RECIPE above) are two of its rows.
SKIP_SMALL="$SEEDED_SMALL $SPEED"
declare -A DECAY=(
    [h128]="$SKIP_SMALL"
    [h64]="${SKIP_SMALL/--ha 128 --hd 128/--ha 64 --hd 64}"
    [h128_d5]="$SKIP_SMALL --out-decay 5"
    [h128_d30]="$SKIP_SMALL --out-decay 30"
    [h128_d100]="$SKIP_SMALL --out-decay 100"
    [h128_d300]="$SKIP_SMALL --out-decay 300"
    [h128_d100_speed8]="${SKIP_SMALL/--speed 3/--speed 8} --out-decay 100"
    [h300_d100]="${SKIP_SMALL/--ha 128 --hd 128/--ha 300 --hd 300} --out-decay 100"
    [h128_d100_noise]="$SKIP_SMALL --out-decay 100 --noise 8 --noise-k 3"
    [online_h128_d300]="--causal $SKIP_SMALL --out-decay 300"
    [online_h128_d100_speed5]="--causal ${SKIP_SMALL/--speed 3/--speed 5} --out-decay 100"
    [online_h128_d100_speed8]="--causal ${SKIP_SMALL/--speed 3/--speed 8} --out-decay 100"
)
DECAYS=(h128 h64 h128_d5 h128_d30 h128_d100 h128_d300 h128_d100_speed8 h300_d100
        h128_d100_noise online_h128_d300 online_h128_d100_speed5 online_h128_d100_speed8)

# The zero-start study (docs/results.md, "Where B stands"): the seeded
# models' levers on hh8's recipe.  The skip adds the linear reaction
# S (a_t - a_1) to the pose; with a zero start an anchored layer is the
# absolute one but starts at W_out = 0, so the output decay pulls the pose
# towards B's mean pose plus that reaction.
ZERO_SMALL="--he 60 --ha 128 --hd 128 --hdisc 64 --lr 0.003 --guide 5 --output anchored --skip actor-median3"
declare -A ZERO=(
    [z_skip]="${RECIPE[hh8-w40]} --skip actor-median3"
    [z_h128_skip_d30]="$ZERO_SMALL $SPEED --out-decay 30"
    [z_h128_skip_d30_speed8]="$ZERO_SMALL --speed 8 --speed-lag 5 --out-decay 30"
    [z_h128_skip_d100]="$ZERO_SMALL $SPEED --out-decay 100"
)
ZEROS=(z_skip z_h128_skip_d30 z_h128_skip_d30_speed8 z_h128_skip_d100)
# The online recipe with stronger speed terms, through the median (the decay
# study's speed 5 and 8 rows were on the plain skip)
declare -A ONLINE=(
    [online_median_speed5]="--causal $SEEDED_MEDIAN --speed 5 --speed-lag 5 --out-decay 100"
    [online_median_speed8]="--causal $SEEDED_MEDIAN --speed 8 --speed-lag 5 --out-decay 100"
)
ONLINES=(online_median_speed5 online_median_speed8)

# ---- running ----------------------------------------------------------------
now() { date +%s; }

# train NAME HOLDOUT OUT EPOCHS FLAGS...: one run, resumed if interrupted
train() {
    local name=$1 k=$2 out=$3 epochs=$4
    shift 4
    [ -f "$out" ] && [ ! -f "$out.ckpt" ] && return 0 # done
    local flags=("$@") resume=() t0
    [ -f "$out.ckpt" ] && resume=(--resume "$out.ckpt")
    # --val VAL: the pair after the held-out one validates (and is not trained on)
    local v=$((k % 5 + 1))
    flags=("${flags[@]/VAL/$v}")
    t0=$(now)
    # shellcheck disable=SC2068
    if ! "$TOOL" train --data "$DATA" $COMMON --threads "$THREADS" ${flags[@]} --holdout "$k" \
        --epochs "$epochs" "${resume[@]}" --out "$out" 2>> "${out%.safetensors}.log"; then
        echo "crossval: $name fold $k failed; see ${out%.safetensors}.log" >&2
        return 1
    fi
    rm -f "$out.ckpt"
    printf '%s\t%s\t%s\t%d\n' "$name" "$k" "$out" $(($(now) - t0)) >> "$RUNS/times.tsv"
    echo "crossval: $name fold $k: $(tail -n 1 "${out%.safetensors}.log")"
}

# Up to JOBS trainings at once.
pool() {
    while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n || true; done
    "$@" &
}

# five_folds MAP DIR NAME...: each recipe NAME of the associative array MAP
# on the five folds at the cv settings, into DIR/NAME/fold{k}.safetensors
five_folds() {
    local -n recipes=$1
    local dir=$2 c k
    shift 2
    for c in "$@"; do
        mkdir -p "$dir/$c"
        for k in 1 2 3 4 5; do
            # shellcheck disable=SC2086
            pool train "$c" "$k" "$dir/$c/fold$k.safetensors" "$CV_EPOCHS" ${recipes[$c]} \
                --stride "$CV_STRIDE"
        done
    done
    wait
}

# done_folds DIR NAME...: "NAME=DIR/NAME/fold{k}.safetensors,..." for each
# NAME whose five folds are trained (a model and no checkpoint beside it)
done_folds() {
    local dir=$1 c k n models=""
    shift
    for c in "$@"; do
        n=$(for k in 1 2 3 4 5; do [ -f "$dir/$c/fold$k.safetensors" ] &&
            [ ! -f "$dir/$c/fold$k.safetensors.ckpt" ] && echo "$k"; done | wc -l)
        [ "$n" -eq 5 ] && models+="${models:+,}$c=$dir/$c/fold{k}.safetensors"
    done
    echo "$models"
}

if [[ " $STAGES " == *" cv "* ]]; then
    five_folds RECIPE "$RUNS" "${CV_SET[@]}"
fi

if [[ " $STAGES " == *" study "* ]]; then
    for c in "${STUDIES[@]}"; do
        mkdir -p "$RUNS/study/$c"
        # shellcheck disable=SC2086
        pool train "$c" 5 "$RUNS/study/$c/fold5.safetensors" "$CV_EPOCHS" ${STUDY[$c]} \
            --stride "$CV_STRIDE"
    done
    wait
fi

if [[ " $STAGES " == *" decay "* ]]; then
    five_folds DECAY "$RUNS/decay" "${DECAYS[@]}"
fi

if [[ " $STAGES " == *" zero "* ]]; then
    five_folds ZERO "$RUNS/zero" "${ZEROS[@]}"
fi

if [[ " $STAGES " == *" online "* ]]; then
    five_folds ONLINE "$RUNS/online" "${ONLINES[@]}"
fi

if [[ " $STAGES " == *" levers "* ]]; then
    for c in "${LEVER_RUN[@]}"; do
        mkdir -p "$RUNS/levers/$c"
        for k in 1 2 3 4 5; do
            # shellcheck disable=SC2086
            pool train "$c" "$k" "$RUNS/levers/$c/fold$k.safetensors" "$LEVER_EPOCHS" ${LEVER[$c]}
        done
    done
    wait
fi

# The recognition classifier (docs/model.md §6): two LSTM layers and a
# linear layer, trained per fold on the real pairs of the other folds, with
# every label-preserving augmentation (mirroring keeps the class).  128
# units, not the paper's 512: on the hardest fold (pair 1) both reached 57%
# after 20 epochs, and 128 trains 10x faster.  The reactor moved on the
# floor and both people rescaled (shift, scale) lift the held-out pairs'
# prototype from 0.71 to 0.84 at 40 epochs (docs/results.md).
CLS_FLAGS=(--format hh --hidden "${CLS_HIDDEN:-128}" --epochs "$CLS_EPOCHS"
           --augment swap,mirror,warp,noise,shift,scale --seed 1)
cls() { # $1 fold (0: all pairs), $2 out
    local k=$1 out=$2 t0
    [ -f "$out" ] && return 0
    t0=$(now)
    "$TOOL" classifier train --data "$DATA" "${CLS_FLAGS[@]}" --holdout "$k" --threads "$THREADS" \
        --out "$out.part" > "${out%.safetensors}.txt" 2> "${out%.safetensors}.log"
    mv "$out.part" "$out"
    printf 'classifier\t%s\t%s\t%d\n' "$k" "$out" $(($(now) - t0)) >> "$RUNS/times.tsv"
}
if [[ " $STAGES " == *" cls "* ]]; then
    mkdir -p "$RUNS/cls"
    for k in 1 2 3 4 5; do pool cls "$k" "$RUNS/cls/fold$k.safetensors"; done
    wait
fi

if [[ " $STAGES " == *" ship "* ]]; then
    mkdir -p "$RUNS/ship"
    for c in "${SHIPPED[@]}"; do
        # shellcheck disable=SC2086
        pool train "$c" 0 "$RUNS/ship/$c.safetensors" "$EPOCHS" ${RECIPE[$c]}
    done
    wait
    # the recognition classifier on all five pairs; beside the generators in
    # a folder of its own, so that reactd (which serves *.safetensors of
    # model/weights) does not take it for a generator
    pool cls 0 "$RUNS/ship/hh8-classifier.safetensors"
    wait
    for c in "${SHIPPED[@]}"; do
        if [ -n "${SET[$c]:-}" ]; then
            # shellcheck disable=SC2086
            "$TOOL" set --model "$RUNS/ship/$c.safetensors" ${SET[$c]} -o "$RUNS/ship/$c.safetensors"
        fi
        cp "$RUNS/ship/$c.safetensors" "model/weights/$c.safetensors"
        cp "$RUNS/ship/$c.log" "model/weights/$c.log"
        cp "$RUNS/ship/$c.safetensors.curve.jsonl" "model/weights/$c.curve.jsonl"
    done
    mkdir -p model/weights/classifier
    cp "$RUNS/ship/hh8-classifier.safetensors" "$RUNS/ship/hh8-classifier.log" model/weights/classifier/
fi

# score NAME MODELS: reactgan eval of MODELS (at most 16 sets) with the fold
# classifiers into RUNS/NAME.json and RUNS/NAME.txt, a compact table's input
score() {
    "$TOOL" eval --data "$DATA" --format hh --models "$2" \
        --classifier "$RUNS/cls/fold{k}.safetensors" --json "$RUNS/$1.json" > "$RUNS/$1.txt"
    lever_json+=("$RUNS/$1.json")
}

if [[ " $STAGES " == *" eval "* ]]; then
    # reactgan eval takes at most 16 model sets at once: the shipped recipes'
    # folds in eval.json (the full tables), every other recipe whose five
    # folds are done in cv-N.json, 16 at a time (compact tables)
    models=$(done_folds "$RUNS" "${SHIPPED[@]}")
    [ -n "$models" ] || { echo "crossval: eval: no shipped recipe has its five folds in $RUNS" >&2; exit 1; }
    "$TOOL" eval --data "$DATA" --format hh --models "$models" \
        --classifier "$RUNS/cls/fold{k}.safetensors" --json "$RUNS/eval.json" | tee "$RUNS/eval.txt"
    lever_json=()
    rest=()
    for c in "${CV_SET[@]}"; do [[ " ${SHIPPED[*]} " == *" $c "* ]] || rest+=("$c"); done
    for ((i = 0; i < ${#rest[@]}; i += 16)); do
        models=$(done_folds "$RUNS" "${rest[@]:i:16}")
        [ -z "$models" ] || score "cv-$((i / 16 + 1))" "$models"
    done
    if [ -d "$RUNS/levers" ]; then
        # the levers whose five folds are done, zero-start and seeded apart
        for group in z s; do
            group_levers=()
            for c in "${LEVERS[@]}"; do [[ $c == "${group}"_* ]] && group_levers+=("$c"); done
            models=$(done_folds "$RUNS/levers" "${group_levers[@]}")
            [ -z "$models" ] || score "levers-$group" "$models"
        done
    fi
    # the decay, zero-start and online studies' rows whose five folds are
    # done; the zero-start rows beside hh8's folds, the online ones beside
    # hh8-online's
    models=$(done_folds "$RUNS/decay" "${DECAYS[@]}")
    [ -z "$models" ] || score decay "$models"
    models=$(done_folds "$RUNS/zero" "${ZEROS[@]}")
    [ -z "$models" ] || score zero "hh8=$RUNS/hh8/fold{k}.safetensors,$models"
    models=$(done_folds "$RUNS/online" "${ONLINES[@]}")
    [ -z "$models" ] || score online "hh8-online=$RUNS/hh8-online/fold{k}.safetensors,$models"
    "$PY" scripts/results_tables.py "$RUNS/eval.json" "${lever_json[@]}" > "$RUNS/tables.md"
fi

if [[ " $STAGES " == *" plot "* ]]; then
    mkdir -p docs/img
    curves=() folds=()
    for c in "${SHIPPED[@]}"; do
        curves+=("$RUNS/ship/$c.safetensors.curve.jsonl")
    done
    # fold 5 of the shipped recipes only: the CV set has dozens of folds-only
    # recipes, and a picture of all of them is unreadable (docs/results.md
    # shows "fold 5 of the four recipes")
    for c in "${SHIPPED[@]}"; do folds+=("$RUNS/$c/fold5.safetensors.curve.jsonl"); done
    "$PY" scripts/plot_curves.py "${curves[@]}" -o docs/img/curves-shipped.png
    "$PY" scripts/plot_curves.py "${folds[@]}" -o docs/img/curves-fold5.png
fi
