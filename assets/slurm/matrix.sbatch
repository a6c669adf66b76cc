#!/bin/bash
# Run a cpsbench matrix as a Slurm job array: one array task per shard.
#
#   mkdir -p logs     # Slurm opens the --output file below before the script runs
#   sbatch --array=0-7 assets/slurm/matrix.sbatch assets/matrices/paper.toml
#
# Each task runs shard $SLURM_ARRAY_TASK_ID of $SLURM_ARRAY_TASK_COUNT into its
# own folder on shared storage ($OUT_ROOT/NAME-i, default results/shards/NAME-i);
# afterwards combine them:
#
#   cpsbench merge results/shards/paper-* --out results/paper
#
# Shards are deterministic: task i always runs the same cells, so a failed task
# can simply be resubmitted (`--resume` keeps the cells it had finished).
# sbatch passes the submitting shell's environment on, so OUT_ROOT and CPSBENCH
# (the binary to run, default `cpsbench` on PATH) can be set there.
# scripts/slurm-check runs this file on a one-node Slurm cluster.
#SBATCH --job-name=cpsbench-matrix
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=01:00:00
#SBATCH --output=logs/cpsbench-%A_%a.out

set -euo pipefail
MATRIX=${1:?usage: sbatch --array=0-N matrix.sbatch MATRIX.toml}
NAME=$(basename "$MATRIX" .toml)
COUNT=${SLURM_ARRAY_TASK_COUNT:?run as a job array (sbatch --array=0-N)}
INDEX=${SLURM_ARRAY_TASK_ID:?}
OUT=${OUT_ROOT:-results/shards}/${NAME}-${INDEX}

"${CPSBENCH:-cpsbench}" matrix "$MATRIX" --shard "${INDEX}/${COUNT}" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --out "$OUT" --resume --quiet
