#!/usr/bin/env bash
# Run one fastslow experiment (or scenario file) on a Slurm cluster: a job array whose task K
# runs shard K/N of the sweep, then a merge job that unions the shards into OUT/merged.
#
# Usage (from the repository root, on a login node; build first: cargo build --release -p fastslow):
#
#     bash benchmarks/slurm/reproduce.sbatch [OPTIONS] [--] EXPERIMENT|FILE.toml [FASTSLOW FLAGS...]
#
#   EXPERIMENT      fig4, fig5, fig6, fig7, timing, all, ablations or an ablation's name
#                   (runs `fastslow reproduce EXPERIMENT`)
#   FILE.toml       a scenario file, sweeps included (runs `fastslow run FILE.toml`)
#   FASTSLOW FLAGS  passed on to every shard: --quick, --seed S, --backend B, --learner L, ...
#                   (not --shard, --out, --jobs: the script sets them)
#
# Options:
#   --shards N       number of shards (array tasks)                           [8]
#   --cpus C         CPUs per shard = fastslow --jobs; checked against the partition's nodes
#                    [2, or fewer when the largest node has fewer]
#   --mem M          memory per shard (sbatch --mem; checked against the nodes)  [4G]
#   --time T         time limit per shard (sbatch --time)                     [02:00:00]
#   --partition P    partition (default: the cluster's default partition)
#   --account A      account to charge
#   --sbatch-arg X   one more argument for both sbatch calls (repeatable), e.g. --sbatch-arg=--qos=long
#   --out DIR        results folder: shards in DIR/shards/K, merge in DIR/merged, logs in DIR/slurm [results]
#   --only K[,K...]  resubmit only these shards (and a new merge); the experiment, flags and N of the
#                    last submission into DIR are reused when not given again
#   --force          replace results already in DIR/merged
#   --dry-run        check everything and print the sbatch commands without submitting
#   FASTSLOW_BIN     environment variable: the binary                         [target/release/fastslow]
#
# Run with bash, the script checks its arguments and submits itself twice: the array
# (`sbatch --array=1-N`, so the array index is the shard number K) and the merge job
# (`--dependency=afterany:<array>`). Slurm then runs this same file with FASTSLOW_STEP=shard or
# FASTSLOW_STEP=merge. The merge starts once every shard has ended, successfully or not, and
# fails with the list of missing shards and the exact command to resubmit them: a failed shard
# never leaves the merge pending forever (as `afterok` would: DependencyNeverSatisfied).
#
# Sharding is deterministic (`--shard K/N` runs the units whose index i has i mod N == K-1), so a
# failed shard can be resubmitted alone: `bash benchmarks/slurm/reproduce.sbatch --out DIR --only K`.
# Units already finished by an earlier attempt are skipped (their result files under
# DIR/shards/K/<experiment>/units/ exist and match), so a shard killed at its time limit resumes
# where it stopped (give it more time: `--only K --time 08:00:00`).
#
# The #SBATCH lines below are only the defaults of a job submitted by hand; the submission passes
# every resource on sbatch's command line, which overrides them.
#
#SBATCH --job-name=fastslow
#SBATCH --output=slurm-fastslow-%j.out

set -euo pipefail

die() {
    echo "error: $*" >&2
    exit 2
}

# Turns a path into an absolute one (the jobs may start in another folder on some sites).
absolute() {
    case "$1" in
    /*) printf '%s\n' "$1" ;;
    *) printf '%s\n' "${PWD}/$1" ;;
    esac
}

# Memory such as 4G, 512M, 4096 (MB, sbatch's unit) -> megabytes.
mem_mb() {
    local v="$1"
    [[ "${v}" =~ ^([0-9]+)([KkMmGgTt]?)$ ]] || return 1
    local n="${BASH_REMATCH[1]}" u="${BASH_REMATCH[2]}"
    case "${u}" in
    K | k) echo $(((n + 1023) / 1024)) ;;
    "" | M | m) echo "${n}" ;;
    G | g) echo $((n * 1024)) ;;
    T | t) echo $((n * 1024 * 1024)) ;;
    esac
}

# ---- inside a job ---------------------------------------------------------------------------

run_shard() {
    # The shard count comes from the submission (FASTSLOW_SHARDS), not from
    # SLURM_ARRAY_TASK_COUNT: a shard resubmitted alone (--array=K) is an array of one task.
    local n="${FASTSLOW_SHARDS:?FASTSLOW_SHARDS is not set: submit with bash benchmarks/slurm/reproduce.sbatch}"
    local k="${SLURM_ARRAY_TASK_ID:?not an array task: submit with bash benchmarks/slurm/reproduce.sbatch}"
    local out="${FASTSLOW_OUT:?}" bin="${FASTSLOW_BIN:?}" argfile="${FASTSLOW_ARGS:?}"
    ((k >= 1 && k <= n)) || die "array index ${k} is not a shard of 1..${n}"
    local -a cmd
    mapfile -d '' -t cmd <"${argfile}"
    local cpus="${SLURM_CPUS_PER_TASK:-1}"
    echo "fastslow shard ${k}/${n} on $(hostname), ${cpus} CPUs: ${cmd[*]}"
    rm -f "${out}/slurm/shard-${k}.done"
    # --jobs: units run in parallel on the task's own CPUs (runs inside a unit are sequential).
    # Slurm output is not a terminal, so no progress bar is drawn.
    "${bin}" "${cmd[@]}" --shard "${k}/${n}" --jobs "${cpus}" --out "${out}/shards/${k}"
    # The marker tells the merge that this shard ran to completion under this submission.
    : >"${out}/slurm/shard-${k}.done"
    echo "fastslow shard ${k}/${n} done"
}

run_merge() {
    local n="${FASTSLOW_SHARDS:?FASTSLOW_SHARDS is not set: submit with bash benchmarks/slurm/reproduce.sbatch}"
    local out="${FASTSLOW_OUT:?}" bin="${FASTSLOW_BIN:?}"
    local -a missing=() dirs=()
    local k left
    # Slurm 22.05 can start an afterany dependent in the same scheduling pass that starts the
    # array's last task (seen in test-local.sh: the merge found shard 3 "not finished" while it
    # had just started; marbl/canu#1175 reports the same with Slurm 17.11). So wait here until no task of the array is pending or running; the
    # merge's time limit (that of a shard) bounds the wait.
    if [[ -n "${FASTSLOW_ARRAY_JOB:-}" ]] && command -v squeue >/dev/null; then
        while left=$(timeout 60 squeue -h -j "${FASTSLOW_ARRAY_JOB}" -t PD,CF,R,CG,S,RQ,RS -o '%i' 2>/dev/null) &&
            [[ -n "${left}" ]]; do
            echo "waiting for shard task(s) still queued or running: $(tr '\n' ' ' <<<"${left}")"
            sleep 5
        done
    fi
    for ((k = 1; k <= n; k++)); do
        [[ -f "${out}/slurm/shard-${k}.done" ]] || missing+=("${k}")
        dirs+=("${out}/shards/${k}")
    done
    if ((${#missing[@]} > 0)); then
        local list
        list=$(
            IFS=,
            echo "${missing[*]}"
        )
        echo "error: shard(s) ${list} of ${n} did not finish (see ${out}/slurm/shard-<K>-*.out); nothing merged." >&2
        echo "Resubmit them, with a new merge, from the submission folder ($(pwd)):" >&2
        echo "    bash benchmarks/slurm/reproduce.sbatch --out ${out} --only ${list}" >&2
        exit 1
    fi
    local -a force=()
    [[ "${FASTSLOW_FORCE:-0}" == 1 ]] && force=(--force)
    echo "fastslow merge of ${n} shards of ${out}/shards into ${out}/merged"
    # Only the shards 1..N of this submission: a folder left by an earlier submission with
    # another N is not part of it.
    "${bin}" merge "${dirs[@]}" --out "${out}/merged" "${force[@]}"
    echo "fastslow merge done: ${out}/merged"
}

if [[ "${FASTSLOW_STEP:-}" == shard ]]; then
    run_shard
    exit 0
elif [[ "${FASTSLOW_STEP:-}" == merge ]]; then
    run_merge
    exit 0
elif [[ -n "${SLURM_JOB_ID:-}" ]]; then
    die "this job was submitted with sbatch directly; submit with: bash benchmarks/slurm/reproduce.sbatch [OPTIONS] EXPERIMENT|FILE.toml"
fi

# ---- submission (on the login node) ---------------------------------------------------------

SHARDS="" CPUS="" MEM=4G TIME=02:00:00 PARTITION="" ACCOUNT="" OUT=results ONLY="" FORCE=0 DRY=0
SBATCH_EXTRA=()
BIN="${FASTSLOW_BIN:-target/release/fastslow}"

need() { [[ $# -ge 2 && -n "$2" ]] || die "$1 needs a value"; }
while [[ $# -gt 0 ]]; do
    case "$1" in
    --shards) need "$@"; SHARDS="$2"; shift 2 ;;
    --shards=*) SHARDS="${1#*=}"; shift ;;
    --cpus) need "$@"; CPUS="$2"; shift 2 ;;
    --cpus=*) CPUS="${1#*=}"; shift ;;
    --mem) need "$@"; MEM="$2"; shift 2 ;;
    --mem=*) MEM="${1#*=}"; shift ;;
    --time) need "$@"; TIME="$2"; shift 2 ;;
    --time=*) TIME="${1#*=}"; shift ;;
    --partition) need "$@"; PARTITION="$2"; shift 2 ;;
    --partition=*) PARTITION="${1#*=}"; shift ;;
    --account) need "$@"; ACCOUNT="$2"; shift 2 ;;
    --account=*) ACCOUNT="${1#*=}"; shift ;;
    --sbatch-arg) need "$@"; SBATCH_EXTRA+=("$2"); shift 2 ;;
    --sbatch-arg=*) SBATCH_EXTRA+=("${1#*=}"); shift ;;
    --out) need "$@"; OUT="$2"; shift 2 ;;
    --out=*) OUT="${1#*=}"; shift ;;
    --only) need "$@"; ONLY="$2"; shift 2 ;;
    --only=*) ONLY="${1#*=}"; shift ;;
    --force) FORCE=1; shift ;;
    --dry-run) DRY=1; shift ;;
    -h | --help) awk 'NR > 1 && (/^#SBATCH/ || !/^#/) { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; exit 0 ;;
    --) shift; break ;;
    -*) die "unknown option '$1' (options go before the experiment; see --help)" ;;
    *) break ;;
    esac
done
TARGET=("$@") # the experiment or scenario file, then fastslow's flags

[[ -n "${SHARDS}" && ! "${SHARDS}" =~ ^[1-9][0-9]*$ ]] && die "--shards must be a positive whole number, got '${SHARDS}'"
[[ -n "${CPUS}" && ! "${CPUS}" =~ ^[1-9][0-9]*$ ]] && die "--cpus must be a positive whole number, got '${CPUS}'"
MEM_MB=$(mem_mb "${MEM}") || die "--mem must be a size such as 4G or 4096M, got '${MEM}'"
[[ "${TIME}" =~ ^[0-9:-]+$ ]] || die "--time must be a Slurm time such as 02:00:00 or 1-00:00:00, got '${TIME}'"

# Paths go to the jobs through sbatch --export, whose values cannot hold commas.
OUT=$(absolute "${OUT}")
BIN=$(absolute "${BIN}")
[[ "${OUT}${BIN}" != *,* ]] && [[ "${OUT}${BIN}" != *[[:space:]]* ]] ||
    die "--out and FASTSLOW_BIN may not contain commas or spaces (sbatch --export cannot pass them): '${OUT}', '${BIN}'"
[[ -x "${BIN}" ]] || die "${BIN} not found or not executable; build it first (cargo build --release -p fastslow) or set FASTSLOW_BIN"
for tool in sbatch sinfo; do
    command -v "${tool}" >/dev/null || die "'${tool}' not found: run this on a Slurm login node"
done

LAST="${OUT}/slurm/last-submission"
if [[ -n "${ONLY}" ]]; then
    # Resubmission: the shard count and the command must be those of the shards already there,
    # or the merge would mix two different sweeps.
    [[ -f "${LAST}.args" && -f "${LAST}.shards" ]] ||
        die "--only: ${OUT} has no earlier submission (${LAST}.* missing); submit the whole sweep first"
    LAST_SHARDS=$(<"${LAST}.shards")
    mapfile -d '' -t LAST_ARGS <"${LAST}.args"
    [[ -z "${SHARDS}" || "${SHARDS}" == "${LAST_SHARDS}" ]] ||
        die "--only: the shards in ${OUT} were submitted with --shards ${LAST_SHARDS}, not ${SHARDS}"
    SHARDS="${LAST_SHARDS}"
    [[ "${ONLY}" =~ ^[1-9][0-9]*(,[1-9][0-9]*)*$ ]] || die "--only must be shard numbers such as 3 or 2,5, got '${ONLY}'"
    IFS=, read -r -a ONLY_LIST <<<"${ONLY}"
    for k in "${ONLY_LIST[@]}"; do
        ((k <= SHARDS)) || die "--only: shard ${k} does not exist (1..${SHARDS})"
    done
fi
SHARDS="${SHARDS:-8}"

if [[ ${#TARGET[@]} -eq 0 ]]; then
    [[ -n "${ONLY}" ]] || die "no experiment or scenario file given (e.g. fig4, all, my-scenario.toml); see --help"
    CMD=("${LAST_ARGS[@]}")
else
    # What fastslow runs: reproduce NAME or run FILE.toml (made absolute), then the flags.
    if [[ "${TARGET[0]}" == *.toml ]]; then
        [[ -f "${TARGET[0]}" ]] || die "scenario file '${TARGET[0]}' not found"
        CMD=(run "$(absolute "${TARGET[0]}")")
    else
        [[ "${TARGET[0]}" =~ ^[A-Za-z0-9][A-Za-z0-9_.-]*$ ]] || die "'${TARGET[0]}' is neither an experiment name nor a .toml scenario file"
        CMD=(reproduce "${TARGET[0]}")
    fi
    for a in "${TARGET[@]:1}"; do
        case "${a}" in
        --shard | --shard=* | --out | --out=* | --jobs | --jobs=* | --oversubscribe)
            die "'${a}' is set by the script (use its --shards, --out, --cpus)" ;;
        esac
    done
    CMD+=("${TARGET[@]:1}")
    if [[ -n "${ONLY}" ]] && [[ "${CMD[*]}" != "${LAST_ARGS[*]}" ]]; then
        die "--only: the shards in ${OUT} were submitted as 'fastslow ${LAST_ARGS[*]}', not 'fastslow ${CMD[*]}'; give the same, or nothing"
    fi
fi

# ---- check the resources against the partition ----
# A request no node can satisfy is accepted by sbatch and then pends forever (Reason
# PartitionConfig) without any error; refuse it here instead.
# Every Slurm command is bounded: an unreachable controller makes them retry for minutes.
PARTITIONS=$(timeout 60 sinfo -h -o '%P' 2>&1) ||
    die "sinfo cannot reach the Slurm controller: ${PARTITIONS}"
if [[ -z "${PARTITION}" ]]; then
    # The default partition is the one sinfo marks with '*'.
    PARTITION=$(sed -n 's/\*$//p' <<<"${PARTITIONS}" | head -n 1)
    [[ -n "${PARTITION}" ]] || die "the cluster has no default partition; pass --partition (sinfo lists them)"
fi
NODES=$(timeout 60 sinfo -h -N -p "${PARTITION}" -o '%c %m') || die "sinfo failed for partition '${PARTITION}'"
[[ -n "${NODES}" ]] || die "partition '${PARTITION}' does not exist or has no nodes (sinfo lists the partitions)"
MAX_CPUS=$(awk '$1 > m { m = $1 } END { print m + 0 }' <<<"${NODES}")
if [[ -z "${CPUS}" ]]; then
    CPUS=$((MAX_CPUS < 2 ? MAX_CPUS : 2))
fi
FIT=$(awk -v c="${CPUS}" -v m="${MEM_MB}" '$1 >= c && $2 + 0 >= m { n++ } END { print n + 0 }' <<<"${NODES}")
if ((FIT == 0)); then
    MAX_MEM=$(awk '$2 + 0 > m { m = $2 + 0 } END { print m + 0 }' <<<"${NODES}")
    die "no node of partition '${PARTITION}' has ${CPUS} CPUs and ${MEM_MB} MB of memory (the largest have ${MAX_CPUS} CPUs, ${MAX_MEM} MB): pass a smaller --cpus or --mem, or another --partition"
fi

# Refuse now rather than hours later in the merge job.
if [[ "${FORCE}" == 0 && -d "${OUT}/merged" && -n "$(ls -A "${OUT}/merged")" ]]; then
    die "${OUT}/merged already holds results; choose another --out or pass --force to replace them"
fi

# ---- submit ----
if [[ -n "${ONLY}" ]]; then
    ARRAY="${ONLY}"
else
    ARRAY="1-${SHARDS}"
fi
COMMON=(--parsable --partition="${PARTITION}" "${SBATCH_EXTRA[@]}")
[[ -n "${ACCOUNT}" ]] && COMMON+=(--account="${ACCOUNT}")
LOGS="${OUT}/slurm"
STAMP="$(date -u +%Y%m%dT%H%M%SZ)-$$"
ARGFILE="${LOGS}/args-${STAMP}"
EXPORT="ALL,FASTSLOW_SHARDS=${SHARDS},FASTSLOW_OUT=${OUT},FASTSLOW_BIN=${BIN},FASTSLOW_ARGS=${ARGFILE}"
ARRAY_CMD=(sbatch "${COMMON[@]}" --job-name=fastslow-shard --array="${ARRAY}"
    --cpus-per-task="${CPUS}" --mem="${MEM}" --time="${TIME}"
    --output="${LOGS}/shard-%a-%A.out" --export="${EXPORT},FASTSLOW_STEP=shard" "$0")
# The merge gets the shards' time limit: it may have to wait for the last shard (see run_merge).
MERGE_CMD=(sbatch "${COMMON[@]}" --job-name=fastslow-merge --kill-on-invalid-dep=yes
    --cpus-per-task=1 --mem="${MEM}" --time="${TIME}" --output="${LOGS}/merge-%j.out")
MERGE_EXPORT="${EXPORT},FASTSLOW_STEP=merge,FASTSLOW_FORCE=${FORCE}"
if [[ "${DRY}" == 1 ]]; then
    echo "would run: fastslow ${CMD[*]} --shard K/${SHARDS} --jobs ${CPUS} --out ${OUT}/shards/K for K in ${ARRAY}"
    echo "${ARRAY_CMD[*]}"
    echo "${MERGE_CMD[*]} --export=${MERGE_EXPORT},FASTSLOW_ARRAY_JOB=<array job> --dependency=afterany:<array job> $0"
    exit 0
fi

mkdir -p "${OUT}/shards" "${LOGS}"
# The command is stored per submission (a job still pending keeps reading its own file), and as
# the last submission for --only; NUL-separated, since fastslow flags may hold commas or spaces.
printf '%s\0' "${CMD[@]}" >"${ARGFILE}"
cp "${ARGFILE}" "${LAST}.args"
echo "${SHARDS}" >"${LAST}.shards"
# The shards about to run must run again before the merge counts them as done.
if [[ -n "${ONLY}" ]]; then
    for k in "${ONLY_LIST[@]}"; do rm -f "${LOGS}/shard-${k}.done"; done
else
    rm -f "${LOGS}"/shard-*.done
fi

ARRAY_ID=$(timeout 120 "${ARRAY_CMD[@]}") || die "sbatch refused the shard array"
ARRAY_ID="${ARRAY_ID%%;*}" # --parsable prints "id" or "id;cluster"
MERGE_ID=$(timeout 120 "${MERGE_CMD[@]}" --export="${MERGE_EXPORT},FASTSLOW_ARRAY_JOB=${ARRAY_ID}" \
    --dependency="afterany:${ARRAY_ID}" "$0") || {
    timeout 60 scancel "${ARRAY_ID}" || true
    die "sbatch refused the merge job; the shard array ${ARRAY_ID} was cancelled"
}
MERGE_ID="${MERGE_ID%%;*}"
echo "submitted fastslow ${CMD[*]}: shards ${ARRAY} of ${SHARDS} as job array ${ARRAY_ID} (${CPUS} CPUs each), merge as job ${MERGE_ID}"
echo "logs: ${LOGS}/shard-<K>-${ARRAY_ID}.out and ${LOGS}/merge-${MERGE_ID}.out"
echo "results: ${OUT}/merged once job ${MERGE_ID} has finished (squeue -j ${ARRAY_ID},${MERGE_ID})"
# For scripts (test-local.sh): the two job ids on the last line.
echo "jobs ${ARRAY_ID} ${MERGE_ID}"
