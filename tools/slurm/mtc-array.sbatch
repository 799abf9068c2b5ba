#!/usr/bin/env bash
# tools/slurm/mtc-array.sbatch — one Slurm array task per shard of a `mtc batch` LIST.
#
#   sbatch --array=0-$((N - 1)) --cpus-per-task=C tools/slurm/mtc-array.sbatch LIST ROOT [-- capture options]
#
# Task I of an array 0..N-1 runs `mtc batch LIST -o ROOT --shard I/N --threads C`, C from
# SLURM_CPUS_PER_TASK (1 when unset). N is SLURM_ARRAY_TASK_MAX + 1 (the array must start at 0;
# set MTC_SHARDS to override, e.g. for --array=0-99%10 it stays 100). MTC names the binary (default:
# mtc on PATH). Paths in LIST are taken relative to the submit folder (Slurm starts tasks there).
#
# Logs: one per task, mtc-<array job id>_<task>.log in the submit folder (--output below, or your
# own -o/--output), opened in append mode so a requeued task adds to its log; every input's capture
# log is ROOT/<name>/capture.log.
# Requeue-safe: --requeue lets Slurm requeue the task after a node failure or `scontrol requeue`;
# the rerun skips every input already finished (status.json with the same options), removes the
# abandoned NAME.tmp folder of the killed run and does that input again. The per-input locks of
# mtc batch keep a requeued task and a leftover process of its first run from doing one input
# twice. ROOT must be on a file system every node sees (flock works across nodes on NFSv4 and
# Lustre/GPFS with locking enabled).
# Exit status: mtc batch's (0: the shard is finished, failed inputs included; 1: LIST or ROOT
# unusable; 130: stopped by a signal, e.g. scancel, the next run resumes).
#SBATCH --job-name=mtc-batch
#SBATCH --output=mtc-%A_%a.log
#SBATCH --open-mode=append
#SBATCH --requeue
#SBATCH --cpus-per-task=2
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=0-(N-1) [--cpus-per-task=C] mtc-array.sbatch LIST ROOT [-- capture options]" >&2
  exit 2
fi
LIST=$1; ROOT=$2; shift 2
: "${SLURM_ARRAY_TASK_ID:?not an array task: submit with sbatch --array=0-(N-1)}"
if [ -z "${MTC_SHARDS:-}" ] && [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ]; then
  echo "mtc-array.sbatch: the array starts at ${SLURM_ARRAY_TASK_MIN}; use --array=0-(N-1) or set MTC_SHARDS" >&2
  exit 2
fi
SHARDS=${MTC_SHARDS:-$((SLURM_ARRAY_TASK_MAX + 1))}
THREADS=${SLURM_CPUS_PER_TASK:-1}
MTC=${MTC:-mtc}
echo "mtc-array: job ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} on $(hostname -s), shard ${SLURM_ARRAY_TASK_ID}/${SHARDS}," \
  "--threads ${THREADS}, run $((${SLURM_RESTART_COUNT:-0} + 1)) (restarts: ${SLURM_RESTART_COUNT:-0})"
# exec: mtc batch is the task's process, so Slurm's signals reach it directly.
exec "$MTC" batch "$LIST" -o "$ROOT" --shard "${SLURM_ARRAY_TASK_ID}/${SHARDS}" --threads "$THREADS" "$@"
