#!/usr/bin/env bash
# tools/slurm/test_slurm.sh MTC — `make test-slurm`: mtc batch on a real single-node Slurm, and
# the README's GNU parallel recipe. Needs root (the daemons run as root with SlurmUser=root) and
# the Debian packages of `tools/deps.sh slurm parallel`.
#
#  1. Inputs: 7 clips cut from franck.mp4 by ffmpeg, 180x144 Y4M: five of 4 frames, one of 90
#     (the one killed midway), one corrupt (a 4-frame clip cut inside its third frame).
#  2. A cluster in a temporary folder: munged with its own key and socket, slurmctld and slurmd
#     (slurm.conf: SlurmUser=root, auth/munge on that socket, proctrack/linuxproc, task/none,
#     select/cons_tres, 13 ports from PORT_BASE (default: from the shell's pid, 40000-55999),
#     bound to 127.0.0.1 only).
#  3. sbatch --array=0-2 -c 1 tools/slurm/mtc-array.sbatch LIST ROOT: 3 shards; task 0's first
#     input is the long clip. Once that capture has written 2 frames, `scontrol requeue` kills the
#     task and requeues it (then StartTime=now, as a requeued job otherwise waits ~2 min).
#  4. Waits (at most WAIT_S, default 300 s) for the array to leave the queue, then checks: every
#     task COMPLETED with exit 0, task 0 restarted once and its log shows both runs; every input
#     has ROOT/<name>/status.json: 6 done with all their frames (params.jsonl lines), the corrupt
#     one failed with the Y4M reader's message; no NAME.tmp is left; `mtc batch --report` agrees.
#  5. GNU parallel: `parallel -j2 mtc batch LIST -o ROOT2 --shard {}/2 ::: 0 1`; the same states,
#     and every params.jsonl byte-identical to the Slurm run's (the requeued input included: a
#     redone input gives the same output).
#  6. Stops every daemon it started, by the pid in its pid file (SIGTERM, then SIGKILL after 10 s).
# KEEP=1 keeps the temporary folder.
set -euo pipefail
MTC=$(readlink -f "${1:-build/mtc}")
cd "$(dirname "$0")/../.."
REPO=$PWD
WAIT_S=${WAIT_S:-300}
PORT_BASE=${PORT_BASE:-$((40000 + ($$ % 1000) * 16))}  # 13 ports from here; differs per run
t_start=$SECONDS
say() { echo "test-slurm: $*"; }
fail() { say "FAIL: $*" >&2; exit 1; }
if [ "$(id -u)" -ne 0 ]; then say "SKIPPED: needs root (slurmd and slurmctld run as root, SlurmUser=root)"; exit 0; fi
for c in munged slurmctld slurmd sbatch squeue scontrol sinfo parallel ffmpeg; do
  command -v "$c" >/dev/null || fail "$c not found: bash tools/deps.sh slurm parallel"
done
MODELS=$(readlink -f "${MTC_MODELS:-models}")
[ -f "$MODELS/blazepose-full.mtcnet" ] || fail "no models in $MODELS (make models)"
FRANCK=$(bash tools/assets.sh file franck.mp4)

T=$(mktemp -d /tmp/mtc-slurm.XXXXXX)
chmod 755 "$T"
PIDFILES=("$T/slurmd.pid" "$T/slurmctld.pid" "$T/munge/munged.pid")
cleanup() {
  local rc=$?
  for f in "${PIDFILES[@]}"; do
    [ -s "$f" ] || continue
    local pid; pid=$(cat "$f")
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    if kill -0 "$pid" 2>/dev/null; then say "pid $pid ($f) ignored SIGTERM: SIGKILL"; kill -9 "$pid" 2>/dev/null || true; fi
  done
  if [ "$rc" -ne 0 ]; then
    for l in "$T"/log/*.log "$T"/mtc-*.log; do [ -f "$l" ] && { echo "== $l (last 30 lines)"; tail -30 "$l"; }; done
  fi
  if [ "${KEEP:-0}" = 1 ]; then say "kept $T"; else rm -rf "$T"; fi
  say "$([ "$rc" -eq 0 ] && echo passed || echo FAILED) in $((SECONDS - t_start)) s"
}
trap cleanup EXIT

# 1. inputs
mkdir -p "$T/in"
clip() {  # name start_s frames
  ffmpeg -loglevel error -nostdin -y -ss "$2" -i "$FRANCK" -frames:v "$3" -vf scale=180:144 -f yuv4mpegpipe \
    -pix_fmt yuv420p "$T/in/$1.y4m"
}
clip long 1 90
for i in 0 1 2 3 4; do clip "c$i" $((10 + 20 * i)) 4; done
clip corrupt_src 150 4
fsize=$(( $(stat -c %s "$T/in/corrupt_src.y4m") * 5 / 8 ))  # ends inside the third frame
head -c "$fsize" "$T/in/corrupt_src.y4m" > "$T/in/corrupt.y4m"
rm "$T/in/corrupt_src.y4m"
# shard 0: long, corrupt, c4; shard 1: c0, c2; shard 2: c1, c3 (every 3rd line from 0, 1, 2)
printf '%s\n' "$T/in/long.y4m" "$T/in/c0.y4m" "$T/in/c1.y4m" "$T/in/corrupt.y4m" "$T/in/c2.y4m" "$T/in/c3.y4m" \
  "$T/in/c4.y4m" > "$T/list"
declare -A FRAMES=([long]=90 [c0]=4 [c1]=4 [c2]=4 [c3]=4 [c4]=4)
name_of() { "$MTC" batch --name-of "$T/in/$1.y4m"; }

# 2. the cluster
mkdir -p "$T/munge" "$T/state" "$T/spool" "$T/log"
chmod 700 "$T/munge"
dd if=/dev/urandom of="$T/munge/munge.key" bs=1024 count=1 2>/dev/null
chmod 400 "$T/munge/munge.key"
munged --force --key-file="$T/munge/munge.key" --socket="$T/munge/sock" --pid-file="$T/munge/munged.pid" \
  --log-file="$T/log/munged.log" --seed-file="$T/munge/seed"
H=$(hostname -s)
cat > "$T/slurm.conf" <<EOF
ClusterName=mtctest
SlurmctldHost=$H(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$T/munge/sock
CredType=cred/munge
CommunicationParameters=NoInAddrAny,NoCtldInAddrAny
SlurmctldPort=$PORT_BASE
SlurmdPort=$((PORT_BASE + 1))
SrunPortRange=$((PORT_BASE + 2))-$((PORT_BASE + 12))
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
KillWait=10
MinJobAge=3600
NodeName=$H NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=batch Nodes=$H Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$T/slurm.conf
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 1 60); do
  [ "$(sinfo -h -o %t 2>/dev/null)" = idle ] && break
  sleep 0.5
done
[ "$(sinfo -h -o %t 2>/dev/null)" = idle ] || fail "the node did not come up idle in 30 s: $(sinfo 2>&1)"
if command -v ss >/dev/null; then
  listening=$(ss -ltnpH | grep -E 'slurm(ctld|d)' || true)
  echo "$listening" | grep -qv '127\.0\.0\.1:' && [ -n "$listening" ] && fail "a daemon listens beyond localhost: $listening"
fi
say "cluster up in $((SECONDS - t_start)) s: $(sinfo -h -o '%P %t %c CPUs %N')"

# 3. the array, and the requeue of task 0 midway
cd "$T"
export MTC MTC_MODELS=$MODELS
JOB=$(sbatch --parsable --array=0-2 -c 1 "$REPO/tools/slurm/mtc-array.sbatch" "$T/list" "$T/root" -- --max-people 1)
say "submitted array job $JOB"
LONG_TMP="$T/root/$(name_of long).tmp"
deadline=$((SECONDS + WAIT_S))
until [ -f "$LONG_TMP/params.jsonl" ] && [ "$(wc -l < "$LONG_TMP/params.jsonl")" -ge 2 ]; do
  [ $SECONDS -lt $deadline ] || fail "task 0 never got 2 frames into the long clip"
  sleep 0.2
done
say "task 0 has $(wc -l < "$LONG_TMP/params.jsonl") frames of the long clip: scontrol requeue ${JOB}_0"
scontrol requeue "${JOB}_0"
for _ in $(seq 1 100); do
  st=$(squeue -h -j "${JOB}_0" -o %T 2>/dev/null || true)
  [ "$st" = PENDING ] && break
  sleep 0.2
done
[ "$st" = PENDING ] || fail "task 0 is $st after the requeue, expected PENDING"
scontrol update jobid="${JOB}_0" StartTime=now
until [ -z "$(squeue -h -j "$JOB" 2>/dev/null)" ]; do
  [ $SECONDS -lt $deadline ] || fail "the array did not finish in ${WAIT_S} s: $(squeue -j "$JOB")"
  sleep 0.5
done
say "array finished at $((SECONDS - t_start)) s"

# 4. checks
for k in 0 1 2; do
  info=$(scontrol -o show job "${JOB}_$k")
  grep -q 'JobState=COMPLETED' <<<"$info" || fail "task $k: $(grep -o 'JobState=[A-Z]*' <<<"$info")"
  grep -q 'ExitCode=0:0' <<<"$info" || fail "task $k: $(grep -o 'ExitCode=[0-9:]*' <<<"$info")"
  log="$T/mtc-${JOB}_$k.log"
  [ -f "$log" ] || fail "no log $log"
  grep -q "shard $k/3, --threads 1" "$log" || fail "task $k log does not name its shard: $(head -3 "$log")"
done
grep -q 'Restarts=1' <<<"$(scontrol -o show job "${JOB}_0")" || fail "task 0 did not restart once"
log0="$T/mtc-${JOB}_0.log"
grep -q 'run 1 (restarts: 0)' "$log0" && grep -q 'run 2 (restarts: 1)' "$log0" || fail "task 0's log lacks its two runs"
check_root() {  # ROOT
  local root=$1 n
  for c in "${!FRAMES[@]}"; do
    n=$(name_of "$c")
    [ -f "$root/$n/status.json" ] || fail "$root/$n: no status.json"
    grep -q '"state": "done"' "$root/$n/status.json" || fail "$c: $(grep state "$root/$n/status.json")"
    grep -q "\"frames\": ${FRAMES[$c]}," "$root/$n/status.json" || fail "$c: $(grep '"frames"' "$root/$n/status.json")"
    [ "$(wc -l < "$root/$n/params.jsonl")" -eq "${FRAMES[$c]}" ] || fail "$c: params.jsonl lines"
    for f in joints.csv motion.bvh motion.glb capture.log; do [ -s "$root/$n/$f" ] || fail "$c: no $f"; done
  done
  n=$(name_of corrupt)
  grep -q '"state": "failed"' "$root/$n/status.json" || fail "corrupt: $(grep state "$root/$n/status.json")"
  grep -q '"frames": 2,' "$root/$n/status.json" || fail "corrupt: $(grep '"frames"' "$root/$n/status.json")"
  grep -q 'truncated' "$root/$n/status.json" || fail "corrupt: error $(grep error "$root/$n/status.json")"
  ls -d "$root"/*.tmp 2>/dev/null && fail "unfinished folders left in $root"
  local rep; rep=$("$MTC" batch --report "$root")
  grep -q 'inputs 7: done 6, empty 0, failed 1; incomplete (NAME.tmp) 0' <<<"$rep" || fail "report: $rep"
  return 0
}
check_root "$T/root"
grep -q "\] stopped  $(name_of long)" "$log0" || fail "task 0's first run does not say it stopped the long clip"
[ "$(grep -c "\] done     $(name_of long)" "$log0")" -eq 1 ] || fail "the long clip is not done exactly once in task 0's log"
say "Slurm: 3 tasks COMPLETED, task 0 requeued midway and resumed; 6 done, 1 failed (corrupt), no NAME.tmp left"

# 5. GNU parallel, the README recipe
parallel -j2 "$MTC" batch "$T/list" -o "$T/root2" --shard '{}/2' --threads 1 -- --max-people 1 ::: 0 1 > "$T/parallel.log" 2>&1 ||
  { cat "$T/parallel.log"; fail "parallel run"; }
check_root "$T/root2"
for c in "${!FRAMES[@]}" corrupt; do
  n=$(name_of "$c")
  cmp -s "$T/root/$n/params.jsonl" "$T/root2/$n/params.jsonl" || fail "$c: params.jsonl differs between the Slurm and parallel runs"
done
say "GNU parallel: 6 done, 1 failed; every params.jsonl identical to the Slurm run's"
