#!/usr/bin/env bash
# tools/holistic_peer/bench.sh MTC — stage 1 speed, tracking mode (no detector per frame),
# blazepose-full + 2 hands + face: messi5.jpg fed as a MESSI_N-frame video (both hands + face
# tracked) and the first FRANCK_N frames of franck.mp4 (body + face), on 1 and 2 threads; the
# detector frame is reported separately. In the same run, MediaPipe Holistic (CPU mode, in headless
# chromium via tools/holistic_peer/run.sh, written to $W/peer, not to fixtures/) on the same
# inputs: messi5 as 5 tracked re-sends of the still (median), franck as a tracked sequence
# (median over the frames after the first).
# Columns (ours): wall = real elapsed time per tracked frame, median and best frame over the run
# (the 2-thread wall is the concurrent body/hands/face run, measured, not estimated); cpu = CPU
# time of the whole process per tracked frame (all threads); idle 2-thread estimate = the tasks'
# thread-CPU times scheduled on 2 workers (what an idle 2-core machine would give). The machine is
# shared by other jobs: the load average is printed, and wall times above the CPU times are the
# load, not the code. Holistic's column is the wall time of its send() (its CPU time is spread over
# chromium's processes and not measured).
# Env: MESSI_N (20), FRANCK_N (100), PEER=0 skips Holistic (then nothing is reported for it).
set -euo pipefail
MTC=${1:?usage: bench.sh path/to/mtc}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
W=${W:-$ROOT/build/bench_measure}
mkdir -p "$W/messi" "$W/franck"
M=$("$ROOT/tools/assets.sh" file messi5.jpg)
MESSI_N=${MESSI_N:-20}; FRANCK_N=${FRANCK_N:-100}; PEER=${PEER:-1}
rm -f "$W/messi/"*.jpg
for i in $(seq -w 1 "$MESSI_N"); do cp -f "$M" "$W/messi/frame_$i.jpg"; done
rm -f "$W/franck/"*.png
ffmpeg -v error -y -i "$("$ROOT/tools/assets.sh" file franck.mp4)" -frames:v "$FRANCK_N" -start_number 1 "$W/franck/frame_%04d.png"
echo "load average before mtc: $(cut -d' ' -f1-3 /proc/loadavg)"
median() { awk '{v[NR]=$1} END {if (NR) print v[int((NR+1)/2)]; else print "n/a"}'; }  # of sorted input
declare -A OURS
for t in 1 2; do
  for clip in messi franck; do
    n=$MESSI_N; [ "$clip" = franck ] && n=$FRANCK_N
    out=$("$MTC" landmarks "$W/$clip" -o "$W/out_${clip}_$t" --no-overlay --threads "$t" --max-frames "$n" --fps 25)
    det=$(echo "$out" | grep -m1 "(detected" | sed -E 's/.*detector ([0-9.]+).*/\1/')
    # per tracked frame: wall (ms) and cpu (ms) from the per-frame lines
    lines=$(echo "$out" | grep "(tracked" | sed -E 's/.*\| ([0-9.]+) ms \(tracked.*cpu ([0-9.]+) ms.*/\1 \2/')
    ntr=$(echo "$lines" | grep -c .)
    wmed=$(echo "$lines" | cut -d' ' -f1 | sort -g | median)
    wmin=$(echo "$lines" | cut -d' ' -f1 | sort -g | head -1)
    cmed=$(echo "$lines" | cut -d' ' -f2 | sort -g | median)
    sum=$(echo "$out" | grep "tracked frames:")
    est=$(echo "$sum" | grep -q "estimated" && echo "$sum" | sed -E 's/.*task CPU times ([0-9.]+) ms.*/\1/' || echo "-")
    OURS[$clip$t]=$(printf "%-7s threads %d: mtc tracked frame wall median %6s ms (best %6s), cpu %6s ms, idle 2-thread estimate %5s ms (%d tracked frames) | detector frame %6s ms" \
      "$clip" "$t" "$wmed" "$wmin" "$cmed" "$est" "$ntr" "$det")
  done
done
peer_messi="not run"; peer_franck="not run"
if [ "$PEER" != 0 ]; then
  echo "load average before Holistic: $(cut -d' ' -f1-3 /proc/loadavg)"
  mkdir -p "$W/peer"
  STILLS="messi5.jpg" SEQ_N="$FRANCK_N" OUT="$W/peer" W="$ROOT/build/holistic_peer" bash "$ROOT/tools/holistic_peer/run.sh" > "$W/peer.log" 2>&1 ||
    { echo "bench.sh: the Holistic run failed, see $W/peer.log" >&2; exit 1; }
  peer_messi="$(awk '/^frame /{print $6; exit}' "$W/peer/messi5.txt") ms (median of 5 tracked sends)"
  peer_franck="$(awk '/^frame /{n++; if (n>1) print $5}' "$W/peer/franck_seq.txt" | sort -g | median) ms (median, $((FRANCK_N - 1)) tracked frames)"
fi
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
for t in 1 2; do
  echo "${OURS[messi$t]} | MediaPipe Holistic (CPU mode, same run) $peer_messi"
  echo "${OURS[franck$t]} | MediaPipe Holistic (CPU mode, same run) $peer_franck"
done
