#!/usr/bin/env bash
# tools/holistic_peer/eval.sh MTC — agreement of `mtc landmarks` with MediaPipe Holistic's landmarks
# (fixtures/holistic/, from run.sh): the three stills, then the first 100 frames of franck.mp4 as
# one tracked sequence. Prints per-frame lines and a summary per input. Scratch: build/eval_measure.
set -euo pipefail
MTC=${1:?usage: eval.sh path/to/mtc}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
W=${W:-$ROOT/build/eval_measure}
mkdir -p "$W/franck"
[ -f "$W/franck/frame_0100.png" ] || ffmpeg -v error -y -i "$("$ROOT/tools/assets.sh" file franck.mp4)" -frames:v 100 -start_number 1 "$W/franck/frame_%04d.png"
# two person detectors: ours (TFJS blazepose-detector; a still gets one in-frame re-crop) and
# Holistic's own weights in the same graph (blazepose-detector-holistic; one pass, as Holistic)
for det in "blazepose-detector --roi-refine 1" "blazepose-detector-holistic --roi-refine 0"; do
  echo "== detector ${det%% *}"
  for f in messi5.jpg astronaut.png grace_hopper.jpg; do
    # shellcheck disable=SC2086
    "$MTC" landmarks "$("$ROOT/tools/assets.sh" file "$f")" -o "$W/${f%.*}" --detector $det --compare "$ROOT/fixtures/holistic/${f%.*}.txt" | grep -E "  vs holistic"
  done
  # shellcheck disable=SC2086
  "$MTC" landmarks "$ROOT/fixtures/holistic/noperson.png" -o "$W/noperson" --detector $det --compare "$ROOT/fixtures/holistic/noperson.txt" | grep -E "  vs holistic"
  # shellcheck disable=SC2086
  "$MTC" landmarks "$W/franck" -o "$W/franck_out" --fps 25 --detector $det --compare "$ROOT/fixtures/holistic/franck_seq.txt" | tail -2
done
