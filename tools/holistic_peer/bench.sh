#!/usr/bin/env bash
# tools/holistic_peer/bench.sh MTC — stage 1 speed, tracking mode (no detector per frame),
# blazepose-full + 2 hands + face: messi5.jpg fed as a 20-frame video (both hands + face tracked)
# and the first 100 frames of franck.mp4 (body + face), on 1 and 2 threads; the detector frame is
# reported separately. Beside it, MediaPipe Holistic's per-frame time (CPU mode) as recorded by
# tools/holistic_peer/run.sh in fixtures/holistic/ on this machine. Noisy when the machine is shared.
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
peer_tracked() { awk '/^frame /{print ($6 ? $6 : "n/a"); exit}' "$1"; }
for t in 1 2; do
  for clip in messi franck; do
    n=$MESSI_N; [ "$clip" = franck ] && n=$FRANCK_N
    out=$("$MTC" landmarks "$W/$clip" -o "$W/out_${clip}_$t" --no-overlay --threads "$t" --max-frames "$n")
    det=$(echo "$out" | grep -m1 detected | sed -E 's/.*detector ([0-9.]+).*/\1/')
    trk=$(echo "$out" | awk '/\(tracked:/{for(i=1;i<=NF;i++) if ($i=="|") {s+=$(i+1); c++}} END {if (c) printf "%.1f", s/c; else print "n/a"}')
    if [ "$clip" = messi ]; then peer=$(peer_tracked "$ROOT/fixtures/holistic/messi5.txt"); else peer=$(peer_ms "$ROOT/fixtures/holistic/franck_seq.txt"); fi
    printf "%-7s threads %d: mtc tracked frame %8s ms | detector %8s ms | MediaPipe Holistic (CPU, recorded) %s ms/frame\n" "$clip" "$t" "$trk" "$det" "$peer"
  done
done
