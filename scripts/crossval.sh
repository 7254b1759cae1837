#!/usr/bin/env bash
# scripts/crossval.sh -- the documented long run behind model/weights/ and
# docs/results.md: trains the shipped models on all five hh pairs, then every
# configuration of the evaluation on leave-one-pair-out folds, then runs
# `reactgan eval` on them.  Real data is read from ../shared/data in place.
#
#   scripts/crossval.sh [RUNS_DIR]        (default runs/; about an hour on 2 cores)
#   STAGES="ship cv eval" EPOCHS=15 scripts/crossval.sh
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-runs}
DATA=${DATA:-../shared/data/hh}
EPOCHS=${EPOCHS:-15}
THREADS=${THREADS:-2}
STAGES=${STAGES:-"ship cv eval"}
TOOL=build/reactgan
COMMON=(--format hh --lr 0.001 --epochs "$EPOCHS" --threads "$THREADS" --seed 1 --checkpoint-every 0)
mkdir -p "$RUNS"

# name: the flags of each configuration
declare -A CONFIG=(
    [gen]=""
    [seeded]="--start seeded --output residual"
    [online]="--causal --start seeded --output residual"
    [l1]="--terms l1"
    [no_dm]="--terms adv,bone,con,l1"
    [adv]="--terms adv,cls"
    [adv_bone]="--terms adv,cls,bone"
    [adv_bone_con]="--terms adv,cls,bone,con"
)
ORDER=(gen seeded online l1 no_dm adv adv_bone adv_bone_con)

train() { # $1 config, $2 holdout (0: all data), $3 output
    [ -f "$3" ] && { echo "skip $3 (exists)"; return; }
    # shellcheck disable=SC2086
    "$TOOL" train --data "$DATA" "${COMMON[@]}" ${CONFIG[$1]} --holdout "$2" --out "$3" \
        2> "${3%.safetensors}.log"
    tail -n 1 "${3%.safetensors}.log"
}

if [[ " $STAGES " == *" ship "* ]]; then
    mkdir -p model/weights
    train gen 0 model/weights/hh8.safetensors
    train seeded 0 model/weights/hh8-seeded.safetensors
    train online 0 model/weights/hh8-online.safetensors
    if [ ! -f model/weights/sbu15-synth.safetensors ]; then
        "$TOOL" synth --skeleton sbu15 --out "$RUNS/synth-sbu15" --per-class 20 --seed 1
        "$TOOL" train --data "$RUNS/synth-sbu15" --format sbu --lr 0.001 --epochs "$EPOCHS" \
            --threads "$THREADS" --seed 1 --checkpoint-every 0 \
            --out model/weights/sbu15-synth.safetensors 2> model/weights/sbu15-synth.log
    fi
    rm -f model/weights/*.ckpt
fi

if [[ " $STAGES " == *" cv "* ]]; then
    for c in "${ORDER[@]}"; do
        mkdir -p "$RUNS/$c"
        for k in 1 2 3 4 5; do
            echo "== $c fold $k"
            train "$c" "$k" "$RUNS/$c/fold$k.safetensors"
        done
        rm -f "$RUNS/$c"/*.ckpt
    done
fi

if [[ " $STAGES " == *" eval "* ]]; then
    models=""
    for c in "${ORDER[@]}"; do models+="${models:+,}$c=$RUNS/$c/fold{k}.safetensors"; done
    "$TOOL" eval --data "$DATA" --format hh --models "$models" --json "$RUNS/eval.json" \
        | tee "$RUNS/eval.txt"
fi
