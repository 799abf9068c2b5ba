#!/usr/bin/env bash
# tools/holistic_peer/bench.sh MTC — stage 1 speed, tracking mode (no detector per frame),
# blazepose-full + 2 hands + face: messi5.jpg fed as a 20-frame video (both hands + face tracked)
# and the first 100 frames of franck.mp4 (body + face), on 1 and 2 threads; the detector frame is
# reported separately. Beside it, MediaPipe Holistic's per-frame time (CPU mode) as recorded by
# tools/holistic_peer/run.sh in fixtures/holistic/ on this machine. Noisy when the machine is shared:
# besides the wall time it prints the CPU time per tracked frame (all threads of the process) and,
# for 2 threads (body, hands and face nets as concurrent tasks), the wall time an idle machine
# would give, estimated by scheduling the tasks' measured thread-CPU times on 2 workers.
# Env: MESSI_N (20) frames of messi5, FRANCK_N (100) frames of franck.
set -euo pipefail
MTC=${1:?usage: bench.sh path/to/mtc}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
W=${W:-$ROOT/build/bench_measure}
mkdir -p "$W/messi" "$W/franck"
M=$("$ROOT/tools/assets.sh" file messi5.jpg)
MESSI_N=${MESSI_N:-20}; FRANCK_N=${FRANCK_N:-100}
rm -f "$W/messi/"*.jpg
for i in $(seq -w 1 "$MESSI_N"); do cp -f "$M" "$W/messi/frame_$i.jpg"; done
[ -f "$W/franck/frame_0100.png" ] || ffmpeg -v error -y -i "$("$ROOT/tools/assets.sh" file franck.mp4)" -frames:v 100 -start_number 1 "$W/franck/frame_%04d.png"
peer_ms() { awk '/^frame /{n++; if (n>1) {s+=$5; c++}} END {if (c) printf "%.1f", s/c; else print "n/a"}' "$1"; }
echo "load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
peer_tracked() { awk '/^frame /{print ($6 ? $6 : "n/a"); exit}' "$1"; }
for t in 1 2; do
  for clip in messi franck; do
    n=$MESSI_N; [ "$clip" = franck ] && n=$FRANCK_N
    out=$("$MTC" landmarks "$W/$clip" -o "$W/out_${clip}_$t" --no-overlay --threads "$t" --max-frames "$n")
    det=$(echo "$out" | grep -m1 detected | sed -E 's/.*detector ([0-9.]+).*/\1/')
    sum=$(echo "$out" | grep "tracked frames:")
    trk=$(echo "$sum" | sed -E 's/.*median wall ([0-9.]+) ms.*/\1/')
    cpu=$(echo "$sum" | sed -E 's/.*median cpu ([0-9.]+) ms.*/\1/')
    est=$(echo "$sum" | grep -q "estimated" && echo "$sum" | sed -E 's/.*task CPU times ([0-9.]+) ms.*/\1/' || echo "-")
    if [ "$clip" = messi ]; then peer=$(peer_tracked "$ROOT/fixtures/holistic/messi5.txt"); else peer=$(peer_ms "$ROOT/fixtures/holistic/franck_seq.txt"); fi
    printf "%-7s threads %d: mtc tracked frame median %6s ms wall, %6s ms cpu (all threads), idle 2-thread estimate %5s ms | detector %6s ms | MediaPipe Holistic (CPU, recorded) %s ms/frame\n" "$clip" "$t" "$trk" "$cpu" "$est" "$det" "$peer"
  done
done
