#!/usr/bin/env bash
# tools/capture_bench.sh MTC — end-to-end frames per second of `mtc capture` at 640x480:
# N (default 60) frames of franck.mp4 scaled to 640x480 by ffmpeg into a Y4M file (decoded
# outside the timing), --upper-body --quiet, stage 3 on and off (--no-track), on 1 thread and on
# 2 threads (the default pipelined mode, capture/pipeline.h; PIPELINE_MODES="share split off" adds
# the other 2-thread schedules). For each run it prints the capture's summary: wall fps, mean wall
# and thread-CPU ms per stage, and the critical-path estimate sum_frames max(caller thread CPU,
# stage-1 thread CPU), i.e. the fps if each thread had a core to itself. On a shared, loaded
# machine the wall figures are low and noisy; the CPU figures and the estimate are what carries
# over to an idle one (an estimate: it leaves out memory-bandwidth and cache contention).
# REPS=k repeats every run k times (compare the best: load only ever slows a run down).
# Stage 3 runs with each preset of TRACK_PRESETS (default "accurate fast"; mtc capture --track).
# Every run is the one-person pipeline (--max-people 1); then the default --max-people 8 (the
# several-people pipeline, capture/people.h) runs the first preset on 1 and 2 threads, to compare
# its one-person rate with the one-person pipeline's (docs/people.md "One person: the cost").
# No peer runs this whole pipeline; stage peers are in bench-measure / bench-flow.
set -euo pipefail
MTC=${1:-build/mtc}; N=${N:-60}; MODES=${PIPELINE_MODES:-share}; REPS=${REPS:-1}; PRESETS=${TRACK_PRESETS:-accurate fast}
cd "$(dirname "$0")/.."
FRANCK=$(bash tools/assets.sh file franck.mp4)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$N" -vf scale=640:480 -f yuv4mpegpipe -pix_fmt yuv420p "$T/in.y4m"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) CPUs"
run() {  # label, args...
  local label=$1; shift
  for ((r = 1; r <= REPS; ++r)); do
    echo "== $N frames 640x480 --upper-body, $label (run $r/$REPS, load $(cut -d' ' -f1 /proc/loadavg))"
    "$MTC" capture "$T/in.y4m" -o "$T/out" --upper-body --quiet "$@" 2>&1 | grep -v '^  wrote:'
    rm -rf "$T/out"
  done
}
for track in $(for p in $PRESETS; do echo "--track=$p"; done) "--no-track"; do
  if [ "$track" = --no-track ]; then tl=--no-track; set -- --no-track; else tl="stage 3 ${track#--track=}"; set -- --track "${track#--track=}"; fi
  run "$tl, --threads 1" --threads 1 --max-people 1 "$@"
  for m in $MODES; do run "$tl, --threads 2 --pipeline $m" --threads 2 --pipeline "$m" --max-people 1 "$@"; done
done
P1=${PRESETS%% *}
run "stage 3 $P1, --threads 1, --max-people 8 (default)" --threads 1 --track "$P1" --max-people 8
run "stage 3 $P1, --threads 2, --max-people 8 (default)" --threads 2 --track "$P1" --max-people 8
