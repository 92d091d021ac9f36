#!/usr/bin/env bash
# Usage: scripts/slurm-test.sh HYDRO_BINARY
#
# End-to-end test of examples/slurm/: brings up a throwaway single-node Slurm
# cluster on this machine (munged + slurmctld + slurmd, all state in one
# temporary directory, the system's /etc/slurm and /etc/munge untouched),
# runs a small sweep once on one machine and once as a 4-task Slurm job
# array (sweep.sbatch) plus the dependent merge job (merge.sbatch), and
# checks that the merged table is byte-for-byte the one-machine table.
# Stops exactly the daemons it started and removes the temporary directory.
#
# Needs root (slurmd runs jobs as root here; without root it runs itself again
# under password-less sudo) and, if Slurm/munge are missing, apt-get (Debian/Ubuntu). Bounded: startup <= 60 s, jobs <= SLURM_TEST_JOB_TIMEOUT.
#
# Environment (all optional):
#   SAMPLES=12 T_END=0.5 SEED=7     the study (small by default)
#   SLURM_TEST_JOB_TIMEOUT=120      seconds for the one-machine sweep, and again for the Slurm jobs
#   SLURM_TEST_KEEP=1               keep the temporary directory (logs, parts, tables) for inspection
#
# Exit status 0 only when the merged table equals the one-machine table.

set -euo pipefail

T0=$(date +%s%N)
elapsed() { local ms=$((($(date +%s%N) - T0) / 1000000)); printf '%d.%03d' $((ms / 1000)) $((ms % 1000)); }
say() { echo "slurm-test [$(elapsed) s]: $*"; }
FAILURE=
die() { FAILURE=$*; echo "slurm-test [$(elapsed) s]: FAIL: $*" >&2; exit 1; }

if [[ $# -ne 1 || $1 == -h || $1 == --help ]]; then
    sed -n '2,/^$/s/^# \{0,1\}//p' "$0" >&2
    exit 2
fi
if [[ $1 == */* ]]; then
    [[ -f $1 && -x $1 ]] || die "hydro binary '$1' does not exist or is not executable"
    HYDRO=$(realpath -e "$1")
else
    HYDRO=$(command -v "$1") || die "hydro binary '$1' not found in PATH"
    HYDRO=$(realpath -e "$HYDRO")
fi
REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
MODEL=$REPO/models/lifting_system.hyd
EXAMPLES=$REPO/examples/slurm
[[ -f $MODEL ]] || die "model file $MODEL not found"
[[ -f $EXAMPLES/sweep.sbatch && -f $EXAMPLES/merge.sbatch ]] || die "$EXAMPLES/{sweep,merge}.sbatch not found"

SAMPLES=${SAMPLES:-12}
T_END=${T_END:-0.5}
SEED=${SEED:-7}
JOB_TIMEOUT=${SLURM_TEST_JOB_TIMEOUT:-120}
STARTUP_TIMEOUT=60
NTASKS=4 # must match the --array=0-3 used below

if [[ $EUID -ne 0 ]]; then
    if command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
        say "not root: running again under sudo"
        exec sudo -n -E "$0" "$HYDRO"
    fi
    die "must run as root, or with password-less sudo (the test cluster runs slurmd and the jobs as root)"
fi
export PATH=$PATH:/usr/sbin:/sbin

# ---------------------------------------------------------------- install
missing=()
for c in slurmctld slurmd sbatch sinfo scontrol squeue scancel munged munge unmunge; do
    command -v "$c" >/dev/null || missing+=("$c")
done
if ((${#missing[@]})); then
    say "missing ${missing[*]}: installing slurmctld slurmd slurm-client munge"
    command -v apt-get >/dev/null || die "apt-get not available; install Slurm (slurmctld slurmd slurm-client) and munge yourself"
    export DEBIAN_FRONTEND=noninteractive
    apt_install() { timeout 240 apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge; }
    if ! apt_install; then
        timeout 120 apt-get update || die "apt-get update failed or timed out"
        apt_install || die "apt-get install of slurmctld slurmd slurm-client munge failed or timed out"
    fi
    for c in "${missing[@]}"; do command -v "$c" >/dev/null || die "still missing $c after installing"; done
fi
say "$(slurmctld -V 2>&1 | head -n 1), $(munged -V 2>&1 | head -n 1)"

# ---------------------------------------------------------------- temp dir and cleanup
T=$(mktemp -d "${TMPDIR:-/tmp}/hydro-slurm.XXXXXX")
chmod 711 "$T" # munged wants others to be able to traverse to its socket
NODE=hydronode
mkdir -p "$T"/{etc,munge,state,run,log,work} "$T/spool/$NODE"
MUNGE_SOCKET=$T/munge/munge.socket
((${#MUNGE_SOCKET} < 100)) || die "temporary directory path too long for a unix socket: $T (set TMPDIR=/tmp)"

declare -A PID=()    # daemon name -> process id (only processes this script started)
JOBIDS=()            # Slurm jobs this script submitted
WAITER=              # pid of the background `timeout sbatch --wait`
DAEMONS=(munged slurmctld slurmd)
# munged runs in the foreground (so that $! is its pid) and then logs to stderr.
declare -A DLOG=([munged]=$T/log/munged.stderr [slurmctld]=$T/log/slurmctld.log [slurmd]=$T/log/slurmd.log)

alive() { # true if process $1 exists and is not a zombie
    local st
    st=$(sed -E 's/^.*\) ([A-Za-z]).*$/\1/' "/proc/$1/stat" 2>/dev/null) || return 1
    [[ -n $st && $st != Z ]]
}

tail_log() { # name file [lines]
    if [[ -s $2 ]]; then
        echo "----- $1: last ${3:-25} lines of $2 -----" >&2
        tail -n "${3:-25}" "$2" >&2
    else
        echo "----- $1: $2 is empty or missing -----" >&2
    fi
}

daemon_logs() {
    local d
    for d in "${DAEMONS[@]}"; do
        [[ -n ${PID[$d]:-} ]] || continue
        if [[ -s ${DLOG[$d]} || ! -s $T/log/$d.stderr ]]; then
            tail_log "$d" "${DLOG[$d]}"
        else # died before it opened its log file
            tail_log "$d (stderr)" "$T/log/$d.stderr"
        fi
    done
}

cleanup() {
    local rc=$? d pid i
    set +e
    trap - INT TERM HUP
    if ((rc != 0)); then
        echo "slurm-test: failed (exit $rc); daemon logs follow" >&2
        daemon_logs
    fi
    # The background sbatch --wait, if still waiting.
    if [[ -n $WAITER ]] && alive "$WAITER"; then
        kill -TERM "$WAITER" 2>/dev/null
        wait "$WAITER" 2>/dev/null
    fi
    # Cancel our jobs first so that no slurmstepd / job process outlives slurmd.
    if ((${#JOBIDS[@]})) && [[ -n ${PID[slurmctld]:-} ]] && alive "${PID[slurmctld]}"; then
        timeout 10 scancel "${JOBIDS[@]}" 2>/dev/null
        for ((i = 0; i < 50; i++)); do
            [[ -z $(timeout 5 squeue -h -o %i 2>/dev/null) ]] && break
            sleep 0.2
        done
    fi
    for d in slurmd slurmctld munged; do
        pid=${PID[$d]:-}
        [[ -n $pid ]] || continue
        kill -TERM "$pid" 2>/dev/null
        for ((i = 0; i < 50; i++)); do alive "$pid" || break; sleep 0.2; done
        if alive "$pid"; then
            echo "slurm-test: $d (pid $pid) did not stop on SIGTERM, killing it" >&2
            kill -KILL "$pid" 2>/dev/null
        fi
        wait "$pid" 2>/dev/null
    done
    # Safety net: job steps (slurmstepd and the job scripts) are started by our
    # slurmd and carry our SLURM_CONF in their environment; none should be left,
    # but if cancelling did not finish them, stop those (and only those).
    if [[ -n ${PID[slurmd]:-} ]]; then
        local left=() p
        for p in /proc/[0-9]*; do
            p=${p#/proc/}
            [[ $p == "$$" || $p == "$BASHPID" ]] && continue
            tr '\0' '\n' 2>/dev/null <"/proc/$p/environ" | grep -qxF "SLURM_CONF=$SLURM_CONF" && left+=("$p")
        done
        if ((${#left[@]})); then
            echo "slurm-test: stopping leftover job processes ${left[*]}" >&2
            kill -TERM "${left[@]}" 2>/dev/null
            sleep 1
            kill -KILL "${left[@]}" 2>/dev/null
        fi
    fi
    if [[ ${SLURM_TEST_KEEP:-} == 1 ]]; then
        echo "slurm-test: kept $T" >&2
    else
        rm -rf "$T"
    fi
    if ((rc == 0)); then
        echo "slurm-test: PASSED in $(elapsed) s"
    else
        echo "slurm-test: FAILED in $(elapsed) s${FAILURE:+: $FAILURE}"
    fi
    exit "$rc"
}
trap cleanup EXIT
trap 'FAILURE="interrupted by SIGINT"; exit 130' INT
trap 'FAILURE="interrupted by SIGTERM"; exit 143' TERM
trap 'FAILURE="interrupted by SIGHUP"; exit 129' HUP

# ---------------------------------------------------------------- configuration
HOST=$(hostname -s 2>/dev/null || uname -n)
HOST=${HOST%%.*}
NCPU=$(nproc)
MEM_MB=$(awk '/^MemTotal:/ { m = int($2 / 1024 / 2); print (m < 100 ? 100 : m) }' /proc/meminfo)

port_free() { ! (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
CTLD_PORT=
for ((p = 16817; p < 17017; p += 2)); do
    if port_free "$p" && port_free $((p + 1)); then CTLD_PORT=$p; break; fi
done
[[ -n $CTLD_PORT ]] || die "no free TCP port pair in 16817-17017 for slurmctld/slurmd"
SLURMD_PORT=$((CTLD_PORT + 1))

export SLURM_CONF=$T/etc/slurm.conf
cat >"$SLURM_CONF" <<EOF
# Throwaway single-node cluster written by scripts/slurm-test.sh
ClusterName=hydrotest
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$MUNGE_SOCKET
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool/%n
SlurmctldPidFile=$T/run/slurmctld.pid
SlurmdPidFile=$T/run/slurmd.pid
SlurmctldLogFile=${DLOG[slurmctld]}
SlurmdLogFile=${DLOG[slurmd]}
SlurmctldDebug=info
SlurmdDebug=info
# no cgroups, no accounting database
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
# start batch jobs at once instead of the default 3 s batching delay
SchedulerParameters=batch_sched_delay=0
MailProg=/bin/true
# a merge whose array failed is cancelled instead of pending forever
DependencyParameters=kill_invalid_depend
ReturnToService=2
# Finished jobs stay visible to scontrol (and to sbatch --wait) for at least
# MinJobAge s. sbatch --wait polls every 2 s while MinJobAge < 6; with the
# default 300 s it backs off to 2, 8, 32, 32... s (a 10 s run would wait 42 s).
MinJobAge=5
InactiveLimit=0
KillWait=5
SlurmctldTimeout=30
SlurmdTimeout=60
NodeName=$NODE NodeHostname=$HOST NodeAddr=127.0.0.1 CPUs=$NCPU RealMemory=$MEM_MB State=UNKNOWN
PartitionName=hydro Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF

# ---------------------------------------------------------------- daemons
DEADLINE=$((SECONDS + STARTUP_TIMEOUT))

not_up() { # daemon message...: fail naming the daemon that did not come up
    local d=$1; shift
    FAILURE="$d did not come up: $*"
    echo "slurm-test [$(elapsed) s]: FAIL: $FAILURE" >&2
    exit 1 # the cleanup prints the daemons' log tails
}

if command -v mungekey >/dev/null; then
    mungekey --create --keyfile="$T/munge/munge.key" --bits=1024 >/dev/null 2>&1 ||
        dd if=/dev/urandom of="$T/munge/munge.key" bs=1 count=1024 status=none
else
    dd if=/dev/urandom of="$T/munge/munge.key" bs=1 count=1024 status=none
fi
chmod 400 "$T/munge/munge.key"

say "starting munged (socket $MUNGE_SOCKET)"
munged --foreground --force --socket="$MUNGE_SOCKET" --key-file="$T/munge/munge.key" \
    --pid-file="$T/run/munged.pid" --log-file="$T/log/munged.log" --seed-file="$T/munge/munged.seed" \
    >"$T/log/munged.stderr" 2>&1 &
PID[munged]=$!
until [[ -S $MUNGE_SOCKET ]] && munge -n -S "$MUNGE_SOCKET" 2>/dev/null | unmunge -S "$MUNGE_SOCKET" >/dev/null 2>&1; do
    alive "${PID[munged]}" || not_up munged "the process exited"
    ((SECONDS < DEADLINE)) || not_up munged "no working socket within ${STARTUP_TIMEOUT} s"
    sleep 0.2
done

say "starting slurmctld (port $CTLD_PORT)"
slurmctld -D -i -f "$SLURM_CONF" >"$T/log/slurmctld.stderr" 2>&1 &
PID[slurmctld]=$!
until timeout 5 scontrol ping 2>/dev/null | grep -q ' is UP'; do
    alive "${PID[slurmctld]}" || not_up slurmctld "the process exited"
    ((SECONDS < DEADLINE)) || not_up slurmctld "'scontrol ping' not UP within ${STARTUP_TIMEOUT} s"
    sleep 0.3
done

say "starting slurmd (node $NODE, $NCPU CPUs, port $SLURMD_PORT)"
slurmd -D -N "$NODE" -f "$SLURM_CONF" >"$T/log/slurmd.stderr" 2>&1 &
PID[slurmd]=$!
state=
while :; do
    state=$(timeout 5 sinfo -h -n "$NODE" -o %T 2>/dev/null | head -n 1) || state=
    [[ $state == idle ]] && break
    alive "${PID[slurmd]}" || not_up slurmd "the process exited (node state '${state:-?}')"
    alive "${PID[slurmctld]}" || not_up slurmctld "slurmctld exited while waiting for the node"
    if ((SECONDS >= DEADLINE)); then
        timeout 5 scontrol show node "$NODE" >&2 || true
        not_up slurmd "node $NODE is '${state:-unknown}', not idle, after ${STARTUP_TIMEOUT} s"
    fi
    sleep 0.3
done
say "cluster up: node $NODE idle"

# ---------------------------------------------------------------- the study
W=$T/work
cp "$EXAMPLES/sweep.sbatch" "$EXAMPLES/merge.sbatch" "$W/"
mkdir -p "$W/logs"
cd "$W"

# Settings for the sbatch scripts (sbatch passes the environment on to the jobs).
export HYDRO HYDRO_MODEL_FILE=$MODEL T_END SAMPLES SEED PARTS=parts OUT=sweep.csv

# The one-machine reference: the command of sweep.sbatch without --shard.
say "one-machine sweep: SAMPLES=$SAMPLES T_END=$T_END SEED=$SEED"
rc=0
timeout "$JOB_TIMEOUT" "$HYDRO" sweep "$MODEL" --model Fig16 --t-end "$T_END" \
    --sample 'F_A=uniform(40e3,80e3)' \
    --sample 'F_B=uniform(40e3,80e3)' \
    --samples "$SAMPLES" --seed "$SEED" \
    --metric 'max(abs(cylA.x - cylB.x))' \
    --metric 'final(cylA.x)' \
    --out single.csv >single.log 2>&1 || rc=$?
if ((rc != 0)); then
    tail_log "one-machine hydro sweep" single.log 40
    ((rc == 124)) && die "one-machine 'hydro sweep' timed out after $JOB_TIMEOUT s"
    die "one-machine 'hydro sweep' exited with status $rc"
fi
[[ -s single.csv ]] || die "one-machine 'hydro sweep' wrote no single.csv"

JOB_DEADLINE=$((SECONDS + JOB_TIMEOUT))
jid=$(timeout 30 sbatch --parsable --array=0-$((NTASKS - 1)) sweep.sbatch) || die "sbatch of sweep.sbatch failed"
jid=${jid%%;*}
[[ $jid =~ ^[0-9]+$ ]] || die "sbatch --parsable printed '$jid', not a job id"
JOBIDS+=("$jid")
say "submitted sweep array job $jid (tasks 0-$((NTASKS - 1)))"

# sbatch --wait runs in the background so that a signal to this script is handled at once.
remaining=$((JOB_DEADLINE - SECONDS))
((remaining > 0)) || remaining=1 # (timeout 0 would mean no limit)
timeout "$remaining" sbatch --wait --parsable --dependency=afterok:"$jid" merge.sbatch \
    >merge.sbatch.out 2>merge.sbatch.err &
WAITER=$!
# Learn the merge job id as soon as sbatch prints it (for the cleanup's scancel).
mjid=
for ((i = 0; i < 100; i++)); do
    mjid=$(head -n 1 merge.sbatch.out 2>/dev/null) && mjid=${mjid%%;*}
    [[ $mjid =~ ^[0-9]+$ ]] && { JOBIDS+=("$mjid"); break; }
    mjid=
    alive "$WAITER" || break
    sleep 0.1
done
merge_rc=0
wait "$WAITER" || merge_rc=$?
WAITER=
if [[ -z $mjid ]]; then
    mjid=$(head -n 1 merge.sbatch.out 2>/dev/null) && mjid=${mjid%%;*}
    [[ $mjid =~ ^[0-9]+$ ]] && JOBIDS+=("$mjid") || mjid=
fi
# NB: sbatch --wait exits 0 also when the merge was cancelled (a failed array
# task makes afterok unsatisfiable): the merge's log is checked below.
mstate=
[[ -n $mjid ]] && mstate=$(timeout 10 scontrol -o show job "$mjid" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -n 1 || true)
say "merge job ${mjid:-?} ended (${mstate:-state no longer known}), sbatch --wait exit status $merge_rc"

# Per-task outcome. A task succeeded if its log has the last line sweep.sbatch
# prints, after hydro succeeded (no accounting here, so no sacct); the
# controller's view (scontrol, while it still remembers the job) is shown too.
declare -A TSTATE=()
while read -r line; do
    [[ $line =~ ArrayTaskId=([0-9,-]+) ]] || continue
    ids=${BASH_REMATCH[1]} # one task, or the still pending ones as a list of ranges "2-3"
    [[ $line =~ JobState=([A-Z_]+) ]] && s=${BASH_REMATCH[1]} || s='?'
    [[ $line =~ ExitCode=([0-9:]+) ]] && e=${BASH_REMATCH[1]} || e='?'
    IFS=, read -ra ranges <<<"$ids"
    for r in "${ranges[@]}"; do
        for ((t = ${r%-*}; t <= ${r#*-}; t++)); do TSTATE[$t]="$s, exit code $e"; done
    done
done < <(timeout 10 scontrol -o show job "$jid" 2>/dev/null || true)
if ((merge_rc == 124)); then
    for ((t = 0; t < NTASKS; t++)); do
        echo "slurm-test: array task $t of job $jid: ${TSTATE[$t]:-no longer known to Slurm}" >&2
        tail_log "array task $t" "logs/sweep-${jid}_$t.out" 10
    done
    timeout 10 squeue >&2 || true
    die "Slurm jobs did not finish within $JOB_TIMEOUT s (SLURM_TEST_JOB_TIMEOUT)"
fi
failed=()
for ((t = 0; t < NTASKS; t++)); do
    lg=logs/sweep-${jid}_$t.out
    if ! grep -q "^hydro-sweep: task $t wrote " "$lg" 2>/dev/null; then
        echo "slurm-test: array task $t of job $jid failed (Slurm: ${TSTATE[$t]:-no longer known})" >&2
        tail_log "array task $t" "$lg" 30
        failed+=("$t")
    fi
done
((${#failed[@]} == 0)) || die "array task(s) ${failed[*]} of job $jid failed (logs above)"
if ((merge_rc != 0)) || [[ -z $mjid ]] || ! grep -q '^hydro-merge: wrote ' "logs/merge-$mjid.out" 2>/dev/null; then
    [[ -s merge.sbatch.err ]] && tail_log "sbatch --wait (merge)" merge.sbatch.err 10
    [[ -n $mjid ]] && tail_log "merge job $mjid" "logs/merge-$mjid.out" 30
    [[ -n $mjid ]] && { timeout 10 scontrol -o show job "$mjid" >&2 || true; }
    die "merge job ${mjid:-?} failed (${mstate:-state unknown}, sbatch --wait exit status $merge_rc)"
fi
say "all $NTASKS array tasks and the merge job completed"

# ---------------------------------------------------------------- checks
shopt -s nullglob
parts=(parts/part-*.csv)
shopt -u nullglob
((${#parts[@]} == NTASKS)) || die "expected $NTASKS part files, found ${#parts[@]}: ${parts[*]:-none}"
for ((t = 0; t < NTASKS; t++)); do
    p=parts/part-$t.csv
    [[ -f $p ]] || die "missing part file $p"
    head -n 1 "$p" | grep -q '^# hydro sweep part' || die "$p does not begin with '# hydro sweep part': $(head -n 1 "$p")"
done
[[ -s sweep.csv ]] || die "merge wrote no sweep.csv"

if ! cmp sweep.csv single.csv; then
    echo "----- diff single.csv (one machine) sweep.csv (Slurm, merged) -----" >&2
    diff -u single.csv sweep.csv | head -n 60 >&2 || true
    die "merged table differs from the one-machine table"
fi
say "OK: merged table of $NTASKS shards ($(($(wc -l <sweep.csv))) lines, $(wc -c <sweep.csv) bytes) equals the one-machine table"
