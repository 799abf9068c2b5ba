#!/usr/bin/env bash
# tools/anim/foot_sliding.sh — foot sliding and MPJPE with and without the contact clean-up
# (capture/foot_contact.h) on track_eval's synthetic video with ground truth (README "Feet"):
#   bash tools/anim/foot_sliding.sh [BUILD_DIR]      (default build; needs build/mtc, build/track_eval)
# Two clips of CMU 01_03 (every 4th frame at 120 Hz = 30 fps, 120 frames, 640x480): the tuning
# clip (seed 7, yaw 40°, on which FootPlantOptions was chosen) and the held-out clip (seed 2,
# yaw 0°). Each is captured by `mtc capture` (stages 1-3 on the rendered frames) with and
# without --no-plant; tools/anim/foot_sliding.py prints the RESULT lines. CAPTURE_ARGS
# (environment) adds options to both captures, e.g. CAPTURE_ARGS="--smooth 0" (causal).
set -euo pipefail
B=${1:-build}
BVH=$(bash tools/assets.sh file 01_03.bvh); BG=$(bash tools/assets.sh file building.jpg)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
for clip in "tuning 7 40" "held-out 2 0"; do
  set -- $clip
  mkdir -p "$T/$1"
  "$B/track_eval" synth --bvh "$BVH" --background "$BG" --models models --mode gt --frames 120 --step 4 \
    --seed "$2" --yaw "$3" --threads 2 --write "$T/$1" > /dev/null
  for p in plant no-plant; do
    "$B/mtc" capture "$T/$1" -o "$T/$1-$p" --fps 30 --quiet --max-people 1 $([ $p = no-plant ] && echo --no-plant) ${CAPTURE_ARGS:-}
    echo -n "$1 (seed $2, yaw $3) $p: "
    python3 tools/anim/foot_sliding.py "$T/$1" "$T/$1-$p"
  done
done
