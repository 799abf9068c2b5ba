#!/usr/bin/env bash
# tools/track_eval/bench.sh TRACK_EVAL OPENCV_FLOW — `make bench-track`: stage 3 per frame at
# 640x480 (track_eval synth --mode bench, 2 threads then 1), and the OpenCV 4.6 Farneback peer on
# an image of the size stage 3's flow actually runs on (the person ROI at its downscale), with
# stage 3's parameters, single threaded, interleaved with ours (tools/opencv_flow bench; franck.mp4
# frames resized to that size).
# The machine is shared with other jobs: the numbers are indicative.
set -euo pipefail
EVAL=${1:-build/track_eval}; CV=${2:-build/opencv_flow}
cd "$(dirname "$0")/../.."
BVH=$(bash tools/assets.sh file 01_03.bvh); BG=$(bash tools/assets.sh file building.jpg)
out2=$("$EVAL" synth --bvh "$BVH" --background "$BG" --mode bench --frames 31 --threads 2)
echo "$out2"
"$EVAL" synth --bvh "$BVH" --background "$BG" --mode bench --frames 31 --threads 1
w=$(echo "$out2" | sed -n 's/.*flow_w=\([0-9]*\).*/\1/p'); h=$(echo "$out2" | sed -n 's/.*flow_h=\([0-9]*\).*/\1/p')
video=$(bash tools/assets.sh file franck.mp4)
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
ffmpeg -v error -y -i "$video" -vf 'select=between(n\,60\,61)' -vsync 0 -frames:v 2 -pix_fmt gray "$tmp/f_%d.pgm"
# Stage 3's parameters (track::TrackOptions: levels 3, 7 px Gaussian window, 3 iterations); the
# peer computes the dense flow, as does ours here (stage 3 itself evaluates only the pixels its
# forward-backward check reads at the finest level: Farneback::compute_pair_at).
echo "== one direction of stage 3's flow size (${w}x${h}), dense; stage 3 runs both directions, sparse at the finest level:"
"$CV" bench "$tmp/f_1.pgm" "$tmp/f_2.pgm" "$w" "$h" 20 --gaussian --winsize 7
