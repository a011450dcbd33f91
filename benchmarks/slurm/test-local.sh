#!/usr/bin/env bash
# End-to-end test of benchmarks/slurm/reproduce.sbatch against a real Slurm: installs Debian's
# slurm-wlm and munge (when missing), starts a single-node cluster on 127.0.0.1 (its own munge
# key and socket, its own slurm.conf, ports and state folder under a temporary directory; no
# accounting), and then
#   1. checks that a request for more CPUs than the node has is refused at submission (instead of
#      pending forever with Reason PartitionConfig);
#   2. runs a small predictive sweep (a scenario file with a [sweep]) as 3 shards + merge and
#      compares the merged table.csv / table.parquet / aggregate.csv with an unsharded
#      `fastslow run` of the same file;
#   3. makes one shard fail: the merge must end (not pend) with an error naming the shard; then
#      resubmits that shard alone (--only 2, an array of one task: the shard count must come from
#      the submission) and checks the new merge equals the unsharded run;
#   4. checks that a refused merge (incomplete shards, or a non-empty --out) writes nothing;
#   5. with TEST_ALL=1 (about 2 minutes more), `reproduce all --quick` as 2 shards: the merge of
#      several experiments writes summary.md and REPRODUCTION.md, and equals an unsharded run
#      apart from the wall-clock step times.
# Every wait has a timeout; the daemons it started are stopped on exit, whatever happens.
#
# Usage (as root, on Debian/Ubuntu, from anywhere; needs the release binary):
#     cargo build --release -p fastslow
#     bash benchmarks/slurm/test-local.sh
# Environment: FASTSLOW_BIN (default target/release/fastslow of this checkout, or
# $CARGO_TARGET_DIR/release/fastslow), TEST_TIMEOUT (seconds per wait, default 300), TEST_ALL=1,
# KEEP=1 keeps the temporary folder (logs, results) for inspection.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
SBATCH_SCRIPT="${ROOT}/benchmarks/slurm/reproduce.sbatch"
TIMEOUT="${TEST_TIMEOUT:-300}"
START=$(date +%s)

fail() {
    echo "test-local: FAIL: $*" >&2
    exit 1
}
step() { echo "test-local: [$(($(date +%s) - START)) s] $*"; }

if [[ -z "${FASTSLOW_BIN:-}" ]]; then
    FASTSLOW_BIN="${ROOT}/target/release/fastslow"
    [[ -x "${FASTSLOW_BIN}" || -z "${CARGO_TARGET_DIR:-}" ]] || FASTSLOW_BIN="${CARGO_TARGET_DIR}/release/fastslow"
fi
[[ -x "${FASTSLOW_BIN}" ]] || fail "${FASTSLOW_BIN} not found; build it first (cargo build --release -p fastslow) or set FASTSLOW_BIN"
[[ "$(id -u)" == 0 ]] || fail "run as root: it installs packages and starts the Slurm daemons"

# ---- install ---------------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null ||
    ! command -v sbatch >/dev/null; then
    step "installing slurm-wlm and munge (apt-get)"
    export DEBIAN_FRONTEND=noninteractive
    timeout 300 apt-get update -q >/dev/null || fail "apt-get update failed or timed out"
    timeout 600 apt-get install -y -q --no-install-recommends slurm-wlm munge >/dev/null ||
        fail "apt-get install slurm-wlm munge failed or timed out"
fi

# ---- a private single-node cluster -----------------------------------------------------------
WORK=$(mktemp -d /tmp/fastslow-slurm-test.XXXXXX)
chmod 0755 "${WORK}"
PIDS=()
cleanup() {
    local rc=$?
    # Jobs first (so slurmd does not leave job steps behind), then the daemons we started.
    # Only on our own cluster: a SLURM_CONF inherited from the caller may name a real one.
    if [[ "${OWN_CLUSTER:-0}" == 1 ]]; then
        timeout 10 scancel --user=root >/dev/null 2>&1 || true
    fi
    local p
    for p in "${PIDS[@]}"; do kill "${p}" 2>/dev/null || true; done
    for p in "${PIDS[@]}"; do
        # Bounded: a daemon that ignores SIGTERM for 10 s gets SIGKILL.
        timeout 10 tail --pid="${p}" -f /dev/null 2>/dev/null || kill -9 "${p}" 2>/dev/null || true
    done
    if ((rc != 0)); then
        echo "test-local: logs in ${WORK} (slurmctld.log, slurmd.log, */slurm/*.out)" >&2
    elif [[ "${KEEP:-0}" != 1 ]]; then
        rm -rf "${WORK}"
    fi
    step "finished with status ${rc}"
    exit "${rc}"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

HOST=$(hostname -s)
# Ports and the munge socket are our own, so a Slurm or munge already on the machine is untouched.
CTLD_PORT=16817
SLURMD_PORT=16818
for port in "${CTLD_PORT}" "${SLURMD_PORT}"; do
    if ss -ltn "( sport = :${port} )" | grep -q LISTEN; then
        fail "port ${port} is in use (another test still running?)"
    fi
done

mkdir -p "${WORK}/munge" "${WORK}/ctld" "${WORK}/slurmd"
chmod 0711 "${WORK}/munge" # munged wants its socket folder searchable by all
MUNGE_SOCKET="${WORK}/munge/munge.socket"
# A fresh key: 1 KiB of randomness, readable by its owner only (munged checks).
dd if=/dev/urandom of="${WORK}/munge/munge.key" bs=1024 count=1 status=none
chmod 0400 "${WORK}/munge/munge.key"
munged --foreground --force --key-file="${WORK}/munge/munge.key" --socket="${MUNGE_SOCKET}" \
    --pid-file="${WORK}/munge/munged.pid" --seed-file="${WORK}/munge/munged.seed" \
    --log-file="${WORK}/munge/munged.log" 2>/dev/null &
PIDS+=($!)

# The node's real CPU count and memory, as slurmd detects them: a node configured with more is
# drained by slurmd, and the CPU check of reproduce.sbatch must see the real count.
read -r CPUS MEM_MB < <(slurmd -C | sed -n 's/.*CPUs=\([0-9]*\).*RealMemory=\([0-9]*\).*/\1 \2/p')
[[ -n "${CPUS}" && -n "${MEM_MB}" ]] || fail "slurmd -C did not report CPUs and RealMemory"

export SLURM_CONF="${WORK}/slurm.conf"
OWN_CLUSTER=1
cat >"${SLURM_CONF}" <<EOF
# Single-node test cluster of benchmarks/slurm/test-local.sh (loopback only, no accounting).
ClusterName=fastslow-test
SlurmctldHost=${HOST}(127.0.0.1)
SlurmctldPort=${CTLD_PORT}
SlurmdPort=${SLURMD_PORT}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=${MUNGE_SOCKET}
StateSaveLocation=${WORK}/ctld
SlurmdSpoolDir=${WORK}/slurmd
SlurmctldPidFile=${WORK}/slurmctld.pid
SlurmdPidFile=${WORK}/slurmd.pid
SlurmctldLogFile=${WORK}/slurmctld.log
SlurmdLogFile=${WORK}/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
MailProg=/bin/true
# No cgroups (containers and CI runners often lack a writable cgroup tree).
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
SchedulerType=sched/backfill
# Start dependent jobs soon after their dependency ends (the default main loop is 60 s).
SchedulerParameters=sched_interval=2,bf_interval=2
ReturnToService=2
# Finished jobs stay visible to squeue for 10 min: the test reads their final state.
MinJobAge=600
NodeName=${HOST} NodeAddr=127.0.0.1 NodeHostname=${HOST} CPUs=${CPUS} RealMemory=${MEM_MB} State=UNKNOWN
PartitionName=test Nodes=${HOST} Default=YES MaxTime=INFINITE State=UP
EOF

# Wait for munge before starting the Slurm daemons, which need it at once.
for ((i = 0; i < 50; i++)); do [[ -S "${MUNGE_SOCKET}" ]] && break; sleep 0.2; done
[[ -S "${MUNGE_SOCKET}" ]] || fail "munged did not start (see ${WORK}/munge/munged.log)"

step "starting slurmctld and slurmd on 127.0.0.1 (${CPUS} CPUs, ${MEM_MB} MB)"
slurmctld -D -i >/dev/null 2>&1 &
PIDS+=($!)
slurmd -D -N "${HOST}" >/dev/null 2>&1 &
PIDS+=($!)

deadline=$(($(date +%s) + 60))
until [[ "$(timeout 5 sinfo -h -n "${HOST}" -o '%T' 2>/dev/null)" == idle ]]; do
    (($(date +%s) < deadline)) || fail "the node did not become idle in 60 s (sinfo: $(timeout 5 sinfo -h -N -o '%T %E' 2>&1)); see ${WORK}/slurmctld.log"
    sleep 1
done
step "cluster up"

# ---- helpers ---------------------------------------------------------------------------------

# Waits until every task of job $1 has ended; fails on timeout and when a job pends on a
# dependency that can never be satisfied (the bug this script guards against).
wait_job() {
    local id="$1" deadline=$(($(date +%s) + TIMEOUT)) states
    while true; do
        states=$(timeout 10 squeue -h -j "${id}" -t all -o '%T %r' 2>/dev/null || true)
        [[ -n "${states}" ]] || fail "job ${id} is unknown to squeue"
        if grep -q DependencyNeverSatisfied <<<"${states}"; then
            fail "job ${id} pends forever (DependencyNeverSatisfied)"
        fi
        if ! grep -qE '^(PENDING|CONFIGURING|RUNNING|COMPLETING|SUSPENDED|REQUEUED)' <<<"${states}"; then
            return 0
        fi
        if (($(date +%s) >= deadline)); then
            fail "job ${id} still not finished after ${TIMEOUT} s: $(tr '\n' ';' <<<"${states}")"
        fi
        sleep 1
    done
}

# The final state(s) of job $1, one per task, sorted and unique (e.g. "COMPLETED").
job_states() { timeout 10 squeue -h -j "$1" -t all -o '%T' | sort -u | tr '\n' ' ' | sed 's/ $//'; }

# Submits through reproduce.sbatch; sets ARRAY_ID and MERGE_ID from its last line.
submit() {
    local out
    out=$(cd "${WORK}" && bash "${SBATCH_SCRIPT}" "$@") || fail "submission refused: reproduce.sbatch $*"
    echo "${out}" | sed 's/^/    /'
    read -r _ ARRAY_ID MERGE_ID < <(tail -n 1 <<<"${out}")
    [[ "${ARRAY_ID}" =~ ^[0-9]+$ && "${MERGE_ID}" =~ ^[0-9]+$ ]] || fail "no job ids in: ${out}"
}

# Compares the merged experiment $1 with the unsharded one $2: the tables and aggregates must be
# the same. (A predictive scenario has no timing columns, so whole files are compared.)
same_results() {
    local a="$1" b="$2" f
    for f in table.csv aggregate.csv table.parquet; do
        [[ -f "${a}/${f}" ]] || fail "${a}/${f} missing"
        cmp -s "${a}/${f}" "${b}/${f}" || fail "${a}/${f} differs from the unsharded ${b}/${f}"
    done
}

# Every file under $1 with its checksum: a refused merge must leave it unchanged.
snapshot() { (cd "$1" && find . -type f -print0 | sort -z | xargs -0r sha256sum); }

# ---- the sweep -------------------------------------------------------------------------------
# A small predictive sweep (3 settings x 2 learners): predictive tables have no timing columns,
# so the merged tables must equal the unsharded ones byte for byte.
SCENARIO="${WORK}/tiny-sweep.toml"
cat >"${SCENARIO}" <<'EOF'
name = "tiny-sweep"
description = "test-local.sh: prior strength n0 of fast adaptation, a few short runs"
kind = "predictive"
course = "fig4"
desired_speed = 2.0
runs = 3
replicates = 1
learners = ["fast", "fastslow"]
propagators = ["ekf"]
backends = ["osqp"]
axis = "omega"

[seeds]
base = 40

[[configurations]]
runs = "1"
config = "nominal"

[[configurations]]
runs = "2-3"
config = "loaded"

[controller]
horizon_s = 3.0

[sweep]
"learner.n0" = [10, 100, 1000]
EOF

step "unsharded run of the sweep"
"${FASTSLOW_BIN}" run "${SCENARIO}" --jobs 1 --out "${WORK}/unsharded" >"${WORK}/unsharded.log" 2>&1 ||
    fail "unsharded fastslow run failed (see ${WORK}/unsharded.log)"
UNSHARDED="${WORK}/unsharded/tiny-sweep"

# 1. More CPUs than any node has: refused at submission, with the reason.
step "1. --cpus $((CPUS + 1)) on a ${CPUS}-CPU node must be refused at submission"
if msg=$(cd "${WORK}" && FASTSLOW_BIN="${FASTSLOW_BIN}" bash "${SBATCH_SCRIPT}" --cpus $((CPUS + 1)) \
    --out "${WORK}/too-big" "${SCENARIO}" 2>&1); then
    fail "a request for $((CPUS + 1)) CPUs was submitted: ${msg}"
fi
grep -q "no node of partition" <<<"${msg}" || fail "unexpected refusal message: ${msg}"
echo "    refused: ${msg}"
[[ ! -e "${WORK}/too-big" ]] || fail "the refused submission created ${WORK}/too-big"

# Flags the script sets itself are refused, --dry-run submits nothing.
if (cd "${WORK}" && FASTSLOW_BIN="${FASTSLOW_BIN}" bash "${SBATCH_SCRIPT}" --out "${WORK}/bad" "${SCENARIO}" --shard 1/2 >/dev/null 2>&1); then
    fail "a --shard passed on to fastslow was accepted"
fi
(cd "${WORK}" && FASTSLOW_BIN="${FASTSLOW_BIN}" bash "${SBATCH_SCRIPT}" --dry-run --shards 3 --cpus 1 --out "${WORK}/dry" \
    "${SCENARIO}" --quick >"${WORK}/dry-run.log" 2>&1) || fail "--dry-run failed: $(cat "${WORK}/dry-run.log")"
[[ ! -e "${WORK}/dry" && -z "$(timeout 10 squeue -h -o %i)" ]] || fail "--dry-run submitted or wrote something"

# 2. 3 shards + merge, compared with the unsharded run.
step "2. sweep as 3 shards + merge"
export FASTSLOW_BIN
submit --shards 3 --cpus 1 --mem 1G --time 00:10:00 --out "${WORK}/ok" "${SCENARIO}"
wait_job "${ARRAY_ID}"
wait_job "${MERGE_ID}"
[[ "$(job_states "${ARRAY_ID}")" == COMPLETED ]] || fail "shards ended $(job_states "${ARRAY_ID}")"
[[ "$(job_states "${MERGE_ID}")" == COMPLETED ]] ||
    fail "merge ended $(job_states "${MERGE_ID}"): $(cat "${WORK}/ok/slurm/merge-${MERGE_ID}.out")"
for k in 1 2 3; do
    [[ -f "${WORK}/ok/slurm/shard-${k}-${ARRAY_ID}.out" ]] || fail "no log shard-${k}-${ARRAY_ID}.out"
done
[[ -f "${WORK}/ok/slurm/merge-${MERGE_ID}.out" ]] || fail "no merge log merge-${MERGE_ID}.out"
same_results "${WORK}/ok/merged/tiny-sweep" "${UNSHARDED}"
[[ -f "${WORK}/ok/merged/tiny-sweep/summary.md" ]] || fail "merged summary.md missing"
echo "    merged tables equal the unsharded run"

# 4a. A non-empty --out: merge refuses and changes nothing; so does the submission.
step "4. refused merges write nothing"
before=$(snapshot "${WORK}/ok/merged")
if "${FASTSLOW_BIN}" merge "${WORK}"/ok/shards/{1,2,3} --out "${WORK}/ok/merged" >/dev/null 2>&1; then
    fail "merge into a non-empty --out without --force succeeded"
fi
[[ "$(snapshot "${WORK}/ok/merged")" == "${before}" ]] || fail "a refused merge changed ${WORK}/ok/merged"
if (cd "${WORK}" && bash "${SBATCH_SCRIPT}" --shards 3 --cpus 1 --out "${WORK}/ok" "${SCENARIO}" >/dev/null 2>&1); then
    fail "a submission into a non-empty merged/ without --force was accepted"
fi
# 4b. Incomplete shards: refused, and no units/*.json (nor anything else) left behind.
if "${FASTSLOW_BIN}" merge "${WORK}"/ok/shards/{1,2} --out "${WORK}/partial" >/dev/null 2>&1; then
    fail "merge of 2 of 3 shards succeeded"
fi
[[ -z "$(find "${WORK}/partial" -type f 2>/dev/null)" ]] ||
    fail "a refused merge left files behind: $(find "${WORK}/partial" -type f | head -n 3)"
echo "    refused merges left nothing behind"

# 3. A failing shard: the merge must end with a clear error, then shard 2 is resubmitted alone.
step "3. shard 2 fails: the merge must fail, not pend"
FAILING="${WORK}/failing-fastslow"
cat >"${FAILING}" <<EOF
#!/usr/bin/env bash
# fastslow, except that shard 2 fails (as a node failure or a bug would).
for a in "\$@"; do [[ "\${a}" == 2/* ]] && { echo "injected failure of shard \${a}" >&2; exit 3; }; done
exec "${FASTSLOW_BIN}" "\$@"
EOF
chmod +x "${FAILING}"
FASTSLOW_BIN="${FAILING}" submit --shards 3 --cpus 1 --mem 1G --time 00:10:00 --out "${WORK}/retry" "${SCENARIO}"
wait_job "${ARRAY_ID}"
wait_job "${MERGE_ID}"
[[ "$(job_states "${MERGE_ID}")" == FAILED ]] || fail "merge after a failed shard ended $(job_states "${MERGE_ID}")"
grep -q "shard(s) 2 of 3 did not finish" "${WORK}/retry/slurm/merge-${MERGE_ID}.out" ||
    fail "the failed merge does not name shard 2: $(cat "${WORK}/retry/slurm/merge-${MERGE_ID}.out")"
grep -q -- "--only 2" "${WORK}/retry/slurm/merge-${MERGE_ID}.out" || fail "the failed merge gives no resubmission command"
echo "    merge failed clearly: $(head -n 1 "${WORK}/retry/slurm/merge-${MERGE_ID}.out")"

step "3. resubmitting shard 2 alone (--only 2) and the merge"
submit --out "${WORK}/retry" --only 2 --cpus 1 --mem 1G --time 00:10:00
wait_job "${ARRAY_ID}"
wait_job "${MERGE_ID}"
[[ "$(job_states "${ARRAY_ID}")" == COMPLETED ]] ||
    fail "resubmitted shard ended $(job_states "${ARRAY_ID}"): $(cat "${WORK}/retry/slurm/shard-2-${ARRAY_ID}.out")"
grep -q "shard 2/3" "${WORK}/retry/slurm/shard-2-${ARRAY_ID}.out" || fail "the resubmitted shard did not run as 2/3"
[[ "$(job_states "${MERGE_ID}")" == COMPLETED ]] ||
    fail "merge after the resubmission ended $(job_states "${MERGE_ID}"): $(cat "${WORK}/retry/slurm/merge-${MERGE_ID}.out")"
same_results "${WORK}/retry/merged/tiny-sweep" "${UNSHARDED}"
echo "    resubmitted shard ran as 2/3; merged tables equal the unsharded run"

# 3b. Slurm can start an afterany dependent beside the array's last task (seen here once in ~6
# runs; also reported with Slurm 17.11 in marbl/canu#1175), so the merge waits for tasks of the
# array still queued or running. Exercised directly: a merge started beside a running "shard".
step "3b. a merge started while a shard task still runs must wait for it"
SLEEPER=$(timeout 30 sbatch --parsable --cpus-per-task=1 --mem=64M --output=/dev/null --wrap 'sleep 4') ||
    fail "could not submit the stand-in shard"
EARLY=$(timeout 30 sbatch --parsable --cpus-per-task=1 --mem=1G --job-name=fastslow-merge \
    --output="${WORK}/retry/slurm/early-merge-%j.out" \
    --export="ALL,FASTSLOW_STEP=merge,FASTSLOW_SHARDS=3,FASTSLOW_OUT=${WORK}/retry,FASTSLOW_BIN=${FASTSLOW_BIN},FASTSLOW_FORCE=1,FASTSLOW_ARRAY_JOB=${SLEEPER}" \
    "${SBATCH_SCRIPT}") || fail "could not submit the early merge"
wait_job "${EARLY}"
[[ "$(job_states "${EARLY}")" == COMPLETED ]] ||
    fail "the early merge ended $(job_states "${EARLY}"): $(cat "${WORK}/retry/slurm/early-merge-${EARLY}.out")"
grep -q "waiting for shard task" "${WORK}/retry/slurm/early-merge-${EARLY}.out" ||
    fail "the early merge did not wait for the running shard task"
same_results "${WORK}/retry/merged/tiny-sweep" "${UNSHARDED}"
echo "    the early merge waited for the running task, then merged"

# 5 (opt-in, TEST_ALL=1, about 2 more minutes): the paper's `reproduce all --quick` as 2 shards.
# Several experiments: the merge must also write the top-level summary.md and REPRODUCTION.md.
# Closed-loop tables hold wall-clock step times (step_ms_*), so those columns (table.csv) and rows
# (aggregate.csv) are left out of the comparison; everything else must be equal.
without_timing() {
    awk -F, -v OFS=, '
        NR == 1 { for (i = 1; i <= NF; i++) { if ($i ~ /^step_ms_/) drop[i] = 1; if ($i == "metric") m = i } }
        m && $m ~ /^step_ms_/ { next }
        { line = ""; sep = ""; for (i = 1; i <= NF; i++) if (!(i in drop)) { line = line sep $i; sep = OFS }; print line }' "$1"
}
if [[ "${TEST_ALL:-0}" == 1 ]]; then
    step "5. reproduce all --quick as 2 shards + merge (unsharded run alongside)"
    timeout "${TIMEOUT}" "${FASTSLOW_BIN}" reproduce all --quick --jobs 1 --out "${WORK}/all-unsharded" \
        >"${WORK}/all-unsharded.log" 2>&1 &
    UNSHARDED_PID=$!
    submit --shards 2 --cpus 1 --mem 2G --time 00:20:00 --out "${WORK}/all" all --quick
    wait_job "${ARRAY_ID}"
    wait_job "${MERGE_ID}"
    wait "${UNSHARDED_PID}" || fail "unsharded reproduce all --quick failed (see ${WORK}/all-unsharded.log)"
    [[ "$(job_states "${MERGE_ID}")" == COMPLETED ]] ||
        fail "merge of all ended $(job_states "${MERGE_ID}"): $(cat "${WORK}/all/slurm/merge-${MERGE_ID}.out")"
    for f in summary.md REPRODUCTION.md; do
        [[ -s "${WORK}/all/merged/${f}" ]] || fail "the merge of several experiments wrote no ${f}"
    done
    for d in "${WORK}"/all-unsharded/*/; do
        e=$(basename "${d}")
        for f in table.csv aggregate.csv; do
            [[ -f "${WORK}/all/merged/${e}/${f}" ]] || fail "merged ${e}/${f} missing"
            cmp -s <(without_timing "${d}/${f}") <(without_timing "${WORK}/all/merged/${e}/${f}") ||
                fail "merged ${e}/${f} differs from the unsharded run (timing aside)"
        done
    done
    echo "    merged all --quick equals the unsharded run (step_ms_* aside); summary.md and REPRODUCTION.md written"
fi

step "all checks passed"
