#!/usr/bin/env bash
# scripts/crossval.sh -- the documented long run behind model/weights/ and
# docs/results.md: trains the shipped models on all five hh pairs, then every
# configuration of the evaluation on leave-one-pair-out folds, then runs
# `reactgan eval` on them.  Real data is read from ../shared/data in place.
#
#   scripts/crossval.sh [RUNS_DIR]        (default runs/; about 40 minutes on 2 cores)
#   STAGES="ship cv cls eval" EPOCHS=15 CV_EPOCHS=10 CLS_EPOCHS=6 scripts/crossval.sh
#
# The seeded models (residual output layer, which starts at zero: a new
# model holds B's first pose) train at learning rate 1e-4; at 1e-3 they moved
# away from the zero-velocity baseline within an epoch (docs/results.md).
#
# The shipped models and the cross-validated generators use the paper's HHOI
# sizes (He 60, Ha = Hd 300); the loss ablations run at a smaller size
# (He 32, Ha = Hd 128) with their own full-loss reference row ("abl_full"),
# so that each ablation is compared with the same network.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-runs}
DATA=${DATA:-../shared/data/hh}
EPOCHS=${EPOCHS:-15}
CV_EPOCHS=${CV_EPOCHS:-10}
THREADS=${THREADS:-2}
STAGES=${STAGES:-"ship cv cls eval"}
CLS_EPOCHS=${CLS_EPOCHS:-6}
TOOL=build/reactgan
COMMON=(--format hh --lr 0.001 --threads "$THREADS" --seed 1 --checkpoint-every 0)
SMALL="--he 32 --ha 128 --hd 128 --hdisc 32"
mkdir -p "$RUNS"

# name: the flags of each configuration
declare -A CONFIG=(
    [gen]=""
    [seeded]="--start seeded --output residual --lr 0.0001"
    [online]="--causal --start seeded --output residual --lr 0.0001"
    [l1]="--terms l1"
    [abl_full]="$SMALL"
    [abl_no_dm]="$SMALL --terms adv,bone,con,l1"
    [abl_adv]="$SMALL --terms adv,cls"
    [abl_adv_bone]="$SMALL --terms adv,cls,bone"
    [abl_adv_bone_con]="$SMALL --terms adv,cls,bone,con"
)
ORDER=(gen seeded online l1 abl_full abl_no_dm abl_adv abl_adv_bone abl_adv_bone_con)

train() { # $1 config, $2 holdout (0: all data), $3 output, rest: more flags
    local c=$1 k=$2 out=$3
    shift 3
    [ -f "$out" ] && { echo "skip $out (exists)"; return; }
    # shellcheck disable=SC2086
    "$TOOL" train --data "$DATA" "${COMMON[@]}" ${CONFIG[$c]} --holdout "$k" "$@" --out "$out" \
        2> "${out%.safetensors}.log"
    tail -n 1 "${out%.safetensors}.log"
}

if [[ " $STAGES " == *" ship "* ]]; then
    mkdir -p model/weights
    train gen 0 model/weights/hh8.safetensors --epochs "$EPOCHS"
    train seeded 0 model/weights/hh8-seeded.safetensors --epochs "$EPOCHS"
    train online 0 model/weights/hh8-online.safetensors --epochs "$EPOCHS"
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
            train "$c" "$k" "$RUNS/$c/fold$k.safetensors" --epochs "$CV_EPOCHS" --stride 10
        done
        rm -f "$RUNS/$c"/*.ckpt
    done
fi

# The recognition classifier of docs/model.md §6 (two LSTM layers of 512 and a
# linear layer), one per fold, trained on the real pairs of the other folds.
if [[ " $STAGES " == *" cls "* ]]; then
    mkdir -p "$RUNS/cls"
    for k in 1 2 3 4 5; do
        out="$RUNS/cls/fold$k.safetensors"
        [ -f "$out" ] && continue
        "$TOOL" classifier train --data "$DATA" --format hh --hidden 512 --epochs "$CLS_EPOCHS" \
            --holdout "$k" --threads "$THREADS" --seed 1 --out "$out" 2> "$RUNS/cls/fold$k.log"
        tail -n 1 "$RUNS/cls/fold$k.log"
    done
fi

if [[ " $STAGES " == *" eval "* ]]; then
    models=""
    for c in "${ORDER[@]}"; do models+="${models:+,}$c=$RUNS/$c/fold{k}.safetensors"; done
    "$TOOL" eval --data "$DATA" --format hh --models "$models" \
        --classifier "$RUNS/cls/fold{k}.safetensors" --json "$RUNS/eval.json" | tee "$RUNS/eval.txt"
    python3 scripts/results_tables.py "$RUNS/eval.json" > "$RUNS/tables.md"
fi
