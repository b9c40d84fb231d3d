#!/bin/bash
# Runs the Slurm sweep of deploy/slurm/ on a real, single-node Slurm cluster on this machine:
# brings up munged, slurmctld and slurmd from Debian's packages (slurm-wlm, munge; installed with
# apt-get when missing and run as root) under a private state folder with a minimal slurm.conf
# for localhost, submits deploy/slurm/submit.sh with PARTS=3 as a user does, waits for the array
# and the merge with squeue, and checks that the merged reports/regress.json and regress.md are
# the bytes of the unpartitioned run. Stops every daemon and job it started on every path out
# (success, failure, Ctrl-C) and leaves nothing running; fails (exit 1) with the reason when a
# step cannot run, never skips.
#
# Usage (from anywhere): deploy/slurm/local-cluster.sh
# Environment (optional):
#   BENCH      the bench binary (default: `bench` on the PATH, else target/release/bench)
#   SCENARIOS  the sweep's scenario folder, relative to the repository (default deploy/slurm/smoke)
#   SEEDS      seeds per scenario (default 3)
#   PARTS      array tasks (default 3)
#   TIMEOUT_S  how long the jobs may take, s (default 900)
# The system's own Slurm and munge (/etc/slurm, /etc/munge, their services) are not used or
# changed; two runs at once do not meet (own state folder, socket, ports and cluster name).
# tests/it/slurm.rs runs this script (the README's test command runs it in CI).
set -euo pipefail

repo="$(cd "$(dirname "$0")/../.." && pwd)"
SCENARIOS="${SCENARIOS:-deploy/slurm/smoke}"
SEEDS="${SEEDS:-3}"
PARTS="${PARTS:-3}"
TIMEOUT_S="${TIMEOUT_S:-900}"
t_start=$SECONDS

say() { echo "local-cluster: $*"; }
fail() {
    echo "local-cluster: FAILED: $*" >&2
    exit 1
}

# --- the packages -------------------------------------------------------------------------

tools=(munged munge unmunge slurmctld slurmd sbatch squeue scontrol scancel)
missing_tools() {
    local t
    for t in "${tools[@]}"; do
        command -v "$t" >/dev/null 2>&1 || PATH="$PATH:/usr/sbin:/sbin" command -v "$t" >/dev/null 2>&1 || echo "$t"
    done
}
install_packages() {
    local missing
    missing="$(missing_tools | tr '\n' ' ')"
    [ -z "$missing" ] && return 0
    [ "$(id -u)" -eq 0 ] || fail "missing $missing and not root: install Debian's slurm-wlm and munge (apt-get install slurm-wlm munge)"
    command -v apt-get >/dev/null 2>&1 || fail "missing $missing and no apt-get: install Slurm (slurmctld, slurmd, sbatch) and munge"
    say "installing slurm-wlm and munge (missing: $missing)"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq || fail "apt-get update failed"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null ||
        fail "apt-get install slurm-wlm munge failed"
    missing="$(missing_tools | tr '\n' ' ')"
    [ -z "$missing" ] || fail "still missing after apt-get install: $missing"
}
install_packages
export PATH="$PATH:/usr/sbin:/sbin"

if [ -n "${BENCH:-}" ]; then
    bench="$BENCH"
elif command -v bench >/dev/null 2>&1; then
    bench="$(command -v bench)"
else
    bench="$repo/target/release/bench"
fi
[ -f "$bench" ] && [ -x "$bench" ] || fail "no bench binary at $bench (cargo build --release, or set BENCH)"
[ -e "$repo/$SCENARIOS" ] || fail "$repo/$SCENARIOS: no such scenario folder"

# --- the private state folder and the cleanup -----------------------------------------------

state="$(mktemp -d "${TMPDIR:-/tmp}/qcbench-slurm.XXXXXXXX")"
chmod 711 "$state" # munged wants its socket folder's parents searchable; nothing is listable
# Every process of this cluster (daemons, job steps, the jobs) carries this marker in its
# environment (given to the daemons and to submit.sh, not to this shell), so the cleanup finds
# exactly them and nothing else.
marker="QCBENCH_LOCAL_CLUSTER=$state"
pids=()

# The processes whose environment carries this run's marker (never this shell or its parents).
marked_pids() {
    local f p
    for f in /proc/[0-9]*/environ; do
        p="${f#/proc/}"
        p="${p%/environ}"
        [ "$p" = "$$" ] && continue
        [ "$p" = "$BASHPID" ] && continue
        if grep -qzxF "$marker" "$f" 2>/dev/null; then
            echo "$p"
        fi
    done
}

# Stops one daemon this script started: SIGTERM, up to 10 s to exit, then SIGKILL.
stop_pid() {
    local p=$1
    kill -TERM "$p" 2>/dev/null || return 0
    for _ in $(seq 100); do
        kill -0 "$p" 2>/dev/null || break
        sleep 0.1
    done
    kill -KILL "$p" 2>/dev/null
    wait "$p" 2>/dev/null
}

cleanup() {
    local rc=$? p left i
    trap - EXIT INT TERM HUP
    set +e
    if [ "${#pids[@]}" -ge 2 ]; then
        # slurmctld runs: cancel this cluster's jobs (SLURM_CONF names it, no other).
        SLURM_CONF="$state/slurm.conf" scancel --quiet --user="$(id -un)" 2>/dev/null
    fi
    # The daemons this script started, slurmd first (it ends its job steps), then the rest.
    for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
        stop_pid "${pids[i]}"
    done
    # Anything else of this cluster (a job step or a job that outlived its slurmd).
    for i in 1 2 3 4 5 6 7 8 9 10; do
        left="$(marked_pids | tr '\n' ' ')"
        [ -z "$left" ] && break
        for p in $left; do kill -TERM "$p" 2>/dev/null; done
        [ "$i" -ge 5 ] && for p in $left; do kill -KILL "$p" 2>/dev/null; done
        sleep 0.2
    done
    left="$(marked_pids | tr '\n' ' ')"
    if [ -n "$left" ]; then
        echo "local-cluster: FAILED: processes of the cluster still running: $left" >&2
        rc=1
    fi
    if [ "$rc" -ne 0 ]; then
        for f in "$state"/log/*.log "$state"/work/parts/slurm-*.out; do
            [ -f "$f" ] || continue
            echo "---- $f (last 30 lines)" >&2
            tail -n 30 "$f" >&2
        done
    fi
    rm -rf "$state"
    [ -z "$left" ] && say "stopped; nothing of the cluster is running (state folder removed)"
    exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
trap 'exit 129' HUP

mkdir -p "$state/munge" "$state/log" "$state/ctld" "$state/spool" "$state/work"
chmod 711 "$state/munge"

# --- munge ---------------------------------------------------------------------------------

socket="$state/munge/munge.socket"
dd if=/dev/urandom of="$state/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$state/munge/munge.key"
env "$marker" munged --foreground --force --socket="$socket" --key-file="$state/munge/munge.key" \
    --pid-file="$state/munge/munged.pid" --log-file="$state/log/munged.log" \
    --seed-file="$state/munge/munged.seed" &
pids+=($!)
# munged is ready when a credential made on its socket decodes.
for _ in $(seq 100); do
    if munge -n -S "$socket" 2>/dev/null | unmunge -S "$socket" >/dev/null 2>&1; then
        break
    fi
    kill -0 "${pids[0]}" 2>/dev/null || fail "munged exited at start (log above)"
    sleep 0.1
done
munge -n -S "$socket" | unmunge -S "$socket" >/dev/null || fail "munged does not answer on $socket"

# --- slurm.conf for this host ----------------------------------------------------------------

# A free TCP port on loopback (nothing listens on it now).
free_port() {
    local p
    for _ in $(seq 200); do
        p=$((20000 + RANDOM % 40000))
        if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then
            echo "$p"
            return 0
        fi
    done
    return 1
}
ctld_port="$(free_port)" || fail "no free port for slurmctld"
slurmd_port="$(free_port)" || fail "no free port for slurmd"
[ "$ctld_port" != "$slurmd_port" ] || slurmd_port=$((slurmd_port + 1))
host="$(hostname -s)"
user="$(id -un)"
cpus="$(nproc)"
cluster="qcb$(echo "${state##*.}" | tr '[:upper:]' '[:lower:]' | tr -dc 'a-z0-9')"
export SLURM_CONF="$state/slurm.conf"
cat >"$SLURM_CONF" <<EOF
# Written by deploy/slurm/local-cluster.sh for one run; removed with its state folder.
ClusterName=$cluster
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MinJobAge=3600
SlurmdTimeout=60
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

# --- slurmctld and slurmd ----------------------------------------------------------------------

env "$marker" slurmctld -D -i -f "$SLURM_CONF" >"$state/log/slurmctld.stdout" 2>&1 &
pids+=($!)
for _ in $(seq 150); do
    [[ "$(scontrol ping 2>/dev/null)" == *"is UP"* ]] && break
    kill -0 "${pids[1]}" 2>/dev/null || fail "slurmctld exited at start"
    sleep 0.2
done
[[ "$(scontrol ping 2>&1)" == *"is UP"* ]] || fail "slurmctld does not answer on port $ctld_port"
env "$marker" slurmd -D -f "$SLURM_CONF" -N "$host" >"$state/log/slurmd.stdout" 2>&1 &
pids+=($!)
for _ in $(seq 150); do
    st="$(sinfo -h -n "$host" -o %T 2>/dev/null || true)"
    [ "$st" = "idle" ] && break
    kill -0 "${pids[2]}" 2>/dev/null || fail "slurmd exited at start"
    sleep 0.2
done
[ "$st" = "idle" ] || fail "node $host is '$st', not idle"
t_up=$((SECONDS - t_start))
say "cluster $cluster up in ${t_up} s: node $host ($cpus CPUs), slurmctld :$ctld_port, slurmd :$slurmd_port, state $state"

# --- the sweep, as a user submits it --------------------------------------------------------------

work="$state/work"
# A copy of what the sweep reads, laid out as in the repository (the jobs write parts/ and
# reports/ here, not into the repository's own reports/).
mkdir -p "$work/deploy/slurm" "$work/$(dirname "$SCENARIOS")"
cp "$repo"/deploy/slurm/submit.sh "$repo"/deploy/slurm/*.sbatch "$work/deploy/slurm/"
cp -r "$repo/$SCENARIOS" "$work/$SCENARIOS"
mkdir -p "$work/bin"
ln -s "$bench" "$work/bin/bench"
export PATH="$work/bin:$PATH"
cd "$work"
export SCENARIOS SEEDS PARTS

t_whole=$SECONDS
say "the unpartitioned run: bench regress $SCENARIOS --seeds $SEEDS --reports whole"
bench regress "$SCENARIOS" --seeds "$SEEDS" --reports whole >"$state/log/whole.out" 2>&1 ||
    { cat "$state/log/whole.out" >&2; fail "the unpartitioned run failed"; }
t_whole=$((SECONDS - t_whole))

t_sweep=$SECONDS
say "submitting: PARTS=$PARTS SEEDS=$SEEDS SCENARIOS=$SCENARIOS deploy/slurm/submit.sh"
ids="$(env "$marker" deploy/slurm/submit.sh)" || fail "deploy/slurm/submit.sh failed"
array_id="$(echo "$ids" | sed -n 1p)"
merge_id="$(echo "$ids" | sed -n 2p)"
[ -n "$array_id" ] && [ -n "$merge_id" ] || fail "submit.sh printed no job ids: $ids"
say "array job $array_id ($PARTS tasks), merge job $merge_id (afterok)"

# The states of every job of the sweep (array tasks and merge), one "id state" a line.
states() { squeue -h -t all -j "$array_id,$merge_id" -o "%i %T" 2>/dev/null; }
done_state='^(COMPLETED|FAILED|CANCELLED|TIMEOUT|NODE_FAIL|OUT_OF_MEMORY|PREEMPTED|BOOT_FAIL|DEADLINE)$'
while :; do
    s="$(states)"
    merge_state="$(echo "$s" | awk -v m="$merge_id" '$1 == m { print $2 }')"
    [[ "$merge_state" =~ $done_state ]] && break
    if [[ "$s" =~ (FAILED|CANCELLED|TIMEOUT|NODE_FAIL|OUT_OF_MEMORY|BOOT_FAIL) ]]; then
        fail "a job of the sweep failed: $(echo "$s" | tr '\n' ';')"
    fi
    [ $((SECONDS - t_sweep)) -lt "$TIMEOUT_S" ] || fail "the sweep did not end in $TIMEOUT_S s: $(echo "$s" | tr '\n' ';')"
    sleep 0.5
done
t_sweep=$((SECONDS - t_sweep))
s="$(states)"
say "jobs: $(echo "$s" | tr '\n' ';')"
tasks_done="$(echo "$s" | awk -v a="$array_id" 'index($1, a "_") == 1 && $2 == "COMPLETED"' | wc -l)"
[ "$tasks_done" -eq "$PARTS" ] || fail "$tasks_done of $PARTS array tasks COMPLETED: $(echo "$s" | tr '\n' ';')"
[ "$merge_state" = "COMPLETED" ] ||
    fail "the merge job ended $merge_state ($(scontrol show job "$merge_id" | grep -o 'ExitCode=[^ ]*'))"

# --- the merged reports are the whole run's bytes -----------------------------------------------

for f in regress.json regress.md; do
    [ -f "reports/$f" ] || fail "the merge wrote no reports/$f"
    cmp "whole/$f" "reports/$f" || fail "reports/$f of the merge differs from the unpartitioned run's"
done
[ -s reports/regress.junit.xml ] || fail "the merge wrote no reports/regress.junit.xml"
parts_written="$(find parts -name 'regress.part-*.json' | wc -l)"
[ "$parts_written" -eq "$PARTS" ] || fail "$parts_written part files, expected $PARTS"
say "merged reports/regress.json ($(wc -c <reports/regress.json) bytes) and reports/regress.md ($(wc -c <reports/regress.md) bytes) equal the unpartitioned run's byte for byte"
say "times: cluster up ${t_up} s, unpartitioned run ${t_whole} s, Slurm sweep ($PARTS parts + merge) ${t_sweep} s, total $((SECONDS - t_start)) s"
cd /
