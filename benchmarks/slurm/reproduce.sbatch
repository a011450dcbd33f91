#!/usr/bin/env bash
# Reproduce every experiment of the paper on a Slurm cluster: one job array whose tasks each run
# one shard of the sweep, then one merge job that starts only when every shard succeeded.
#
# Usage (from the repository root, on a login node):
#
#     bash benchmarks/slurm/reproduce.sbatch [SHARDS] [OUT]        # default: 8 shards, results/
#
# Run with bash, the script submits itself twice: as the array (`sbatch --array=0-(SHARDS-1)`)
# and as the merge job (`--dependency=afterok:<array job>`). Slurm then runs the same file with
# SLURM_ARRAY_TASK_ID set (a shard) or with FASTSLOW_STEP=merge (the merge).
#
# Sharding is deterministic (`--shard K/N` runs the units whose index i has i mod N == K-1), so
# a failed task can be resubmitted alone (`sbatch --array=5 ...`); units already finished by an
# earlier attempt are skipped (their result files under OUT/shards/K/<experiment>/units/ exist),
# so a task killed at its time limit resumes where it stopped. Each shard writes its own folder;
# `fastslow merge` unions them into OUT/merged (tables, figures, summary.md, manifest.json).
#
# Adjust the #SBATCH lines to your cluster (partition, account). Build once before submitting:
#     cargo build --release -p fastslow      # the binary is target/release/fastslow
#
#SBATCH --job-name=fastslow-reproduce
#SBATCH --cpus-per-task=4
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --output=slurm-%x-%A_%a.out

set -euo pipefail

SHARDS="${1:-${FASTSLOW_SHARDS:-8}}"
OUT="${2:-${FASTSLOW_OUT:-results}}"
# The binary: override with FASTSLOW_BIN when it is installed elsewhere.
BIN="${FASTSLOW_BIN:-target/release/fastslow}"

if [[ -n "${SLURM_ARRAY_TASK_ID:-}" ]]; then
    # ---- one shard (inside the array) -------------------------------------------------------
    # Slurm numbers array tasks from 0; --shard is 1-based.
    K=$((SLURM_ARRAY_TASK_ID + 1))
    N="${SLURM_ARRAY_TASK_COUNT}"
    echo "fastslow shard ${K}/${N} on $(hostname), ${SLURM_CPUS_PER_TASK:-1} threads"
    # --jobs: units run in parallel on the task's own cores (runs inside a unit are sequential).
    # Quiet progress: Slurm output is not a terminal, so no progress bar is drawn.
    exec "${BIN}" reproduce all \
        --shard "${K}/${N}" \
        --jobs "${SLURM_CPUS_PER_TASK:-1}" \
        --out "${OUT}/shards/${K}"
elif [[ "${FASTSLOW_STEP:-}" == "merge" ]]; then
    # ---- merge (after every shard succeeded) ------------------------------------------------
    echo "fastslow merge of ${OUT}/shards/* into ${OUT}/merged"
    exec "${BIN}" merge "${OUT}"/shards/*/ --out "${OUT}/merged"
else
    # ---- submission (on the login node) -----------------------------------------------------
    if ! [[ "${SHARDS}" =~ ^[1-9][0-9]*$ ]]; then
        echo "error: SHARDS must be a positive whole number, got '${SHARDS}'" >&2
        exit 2
    fi
    if [[ ! -x "${BIN}" ]]; then
        echo "error: ${BIN} not found; build it first: cargo build --release -p fastslow" >&2
        exit 2
    fi
    mkdir -p "${OUT}/shards"
    # --parsable prints only the job id, which the merge job depends on.
    ARRAY_ID=$(sbatch --parsable --array="0-$((SHARDS - 1))" \
        --export="ALL,FASTSLOW_OUT=${OUT},FASTSLOW_BIN=${BIN}" "$0")
    MERGE_ID=$(sbatch --parsable --dependency="afterok:${ARRAY_ID}" \
        --job-name=fastslow-merge --cpus-per-task=1 --time=00:30:00 \
        --export="ALL,FASTSLOW_STEP=merge,FASTSLOW_OUT=${OUT},FASTSLOW_BIN=${BIN}" "$0")
    echo "submitted shards as job array ${ARRAY_ID} (${SHARDS} tasks), merge as job ${MERGE_ID}"
    echo "results: ${OUT}/merged once job ${MERGE_ID} has finished"
fi
