#!/bin/bash
# Data-parallel `reactgan train` under Slurm (docs/training.md): one rank per
# task, two threads each; srun starts the ranks (Open MPI reads Slurm's
# allocation).  Resubmitting after a failure resumes from the checkpoint.
#   sbatch deploy/mpi/train.sbatch
#SBATCH --job-name=reactgan-train
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=2
#SBATCH --cpus-per-task=2
#SBATCH --time=04:00:00
set -eu
out=runs/hh8.safetensors
resume=()
[ -f "$out.ckpt" ] && resume=(--resume "$out.ckpt")
srun --mpi=pmix build-mpi/reactgan train --data ../shared/data/hh --format hh \
    --epochs 100 --lr 0.01 --lr-schedule cosine --guide 5 --keep last \
    --threads "$SLURM_CPUS_PER_TASK" --checkpoint-every 5 "${resume[@]}" --out "$out"
