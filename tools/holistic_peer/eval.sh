#!/usr/bin/env bash
# tools/holistic_peer/eval.sh MTC — agreement of `mtc landmarks` with MediaPipe Holistic's landmarks
# (fixtures/holistic/, from run.sh): the three stills, then the first 100 frames of franck.mp4 as
# one tracked sequence. Prints per-frame lines and a summary per input. Scratch: build/eval_measure.
set -euo pipefail
MTC=${1:?usage: eval.sh path/to/mtc}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
W=${W:-$ROOT/build/eval_measure}
mkdir -p "$W/franck"
for f in messi5.jpg astronaut.png grace_hopper.jpg; do
  "$MTC" landmarks "$("$ROOT/tools/assets.sh" file "$f")" -o "$W/${f%.*}" --compare "$ROOT/fixtures/holistic/${f%.*}.txt" | grep -E "vs holistic"
done
"$MTC" landmarks "$ROOT/fixtures/holistic/noperson.png" -o "$W/noperson" --compare "$ROOT/fixtures/holistic/noperson.txt" | grep -E "vs holistic"
[ -f "$W/franck/frame_0100.png" ] || ffmpeg -v error -y -i "$("$ROOT/tools/assets.sh" file franck.mp4)" -frames:v 100 -start_number 1 "$W/franck/frame_%04d.png"
"$MTC" landmarks "$W/franck" -o "$W/franck_out" --fps 25 --compare "$ROOT/fixtures/holistic/franck_seq.txt" | tail -3
