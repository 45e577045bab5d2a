#!/bin/bash
# A night of frames over a Slurm job array: each task solves one shard (whole seed chains) and
# writes results/results-KofN.jsonl; resubmitting resumes (frames already done are skipped).
# docs/batch.md.
#SBATCH --job-name=skyreg-night
#SBATCH --array=1-20
#SBATCH --cpus-per-task=4
#SBATCH --time=00:30:00
#SBATCH --output=logs/%x-%A_%a.log
set -euo pipefail
SKYREG=${SKYREG:-skyreg}
srun "$SKYREG" batch night/manifest.txt --out results/ \
     --shard "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" \
     --threads "${SLURM_CPUS_PER_TASK}" --no-progress
