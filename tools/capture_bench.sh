#!/usr/bin/env bash
# tools/capture_bench.sh MTC — end-to-end frames per second of `mtc capture` at 640x480:
# 60 frames of franck.mp4 scaled to 640x480 by ffmpeg into a Y4M file (decoded outside the
# timing), run with --threads 1 and 2, --quiet; prints the capture summary (frames/s, mean ms
# per stage). No peer runs this whole pipeline; stage peers are in bench-measure / bench-flow.
set -euo pipefail
MTC=${1:-build/mtc}; N=${N:-60}
cd "$(dirname "$0")/.."
FRANCK=$(bash tools/assets.sh file franck.mp4)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$N" -vf scale=640:480 -f yuv4mpegpipe -pix_fmt yuv420p "$T/in.y4m"
for th in 1 2; do
  echo "== $N frames 640x480, --threads $th, --upper-body"
  "$MTC" capture "$T/in.y4m" -o "$T/out$th" --upper-body --threads "$th" --quiet 2>&1 | grep -v '^  wrote:'
done
