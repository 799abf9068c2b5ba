#!/usr/bin/env bash
# tools/track_eval/bars.sh [MTC] [TRACK_EVAL] [OUT] — `make eval-track-bars`: every accuracy bar of
# stage 3 (issue #6) in one table, for one setting of the tracker:
#   synthetic 01_03 (track_eval synth --mode gt, 150 frames): seeds 1, 2 and 3 (seed 3 at yaw 30°);
#     bar: pelvis-aligned acceleration error −30 % or better, MPJPE not worse;
#   franck.mp4 --upper-body, frames 0–299 and 288–587 at its own 360x288, and 0–299 scaled to 640x480
#     (the bench clip's size); bar: mean joint acceleration −30 % or better, all joints and the
#     joints inside the frame (those with image evidence).
# TRACK_ARGS (environment) adds options to the tracked mtc capture runs (e.g. "--track fast");
# the synthetic runs read the tracker's XT_* overrides from the environment (track_eval.cpp).
# BARS (environment) picks a subset: any of "s1 s2 s3 f0 f288 f640" (default: all).
set -euo pipefail
MTC=${1:-build/mtc}; EVAL=${2:-build/track_eval}; OUT=${3:-build/track_bars}
cd "$(dirname "$0")/../.."
BARS=${BARS:-s1 s2 s3 f0 f288 f640}
BVH=$(bash tools/assets.sh file 01_03.bvh); BG=$(bash tools/assets.sh file building.jpg)
FRANCK=$(bash tools/assets.sh file franck.mp4)
FRANCK_SIZE=$(ffprobe -v error -select_streams v:0 -show_entries stream=width,height -of csv=s=x:p=0 "$FRANCK")
mkdir -p "$OUT"
rows=()
pct() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%+.1f", 100 * (a / b - 1) }'; }
verdict() { awk -v p="$1" 'BEGIN { print (p <= -30 ? "pass" : "FAIL") }'; }
for b in $BARS; do
  case $b in
    s1|s2|s3)
      seed=${b#s}; extra=""; [ "$seed" = 3 ] && extra="--yaw 30"
      line=$("$EVAL" synth --bvh "$BVH" --background "$BG" --mode gt --frames 150 --seed "$seed" $extra | grep '^RESULT')
      get() { echo "$line" | sed -n "s/.* $1=\([-0-9.e+]*\).*/\1/p"; }
      a0=$(get accel0); a1=$(get accel1); m0=$(get mpjpe0); m1=$(get mpjpe1)
      p=$(pct "$a1" "$a0"); dm=$(awk -v a="$m1" -v b="$m0" 'BEGIN { printf "%+.1f", a - b }')
      v=$(verdict "$p"); awk -v d="$dm" 'BEGIN { exit !(d > 0) }' && v=FAIL
      rows+=("synthetic seed $seed${extra:+ (yaw 30)}|accel $p %, MPJPE $dm mm|$v");;
    f0|f288|f640)
      start=0; vf=""; tag=$b
      [ "$b" = f288 ] && start=288
      [ "$b" = f640 ] && vf=",scale=640:480"
      y4m="$OUT/franck_$tag.y4m"
      [ -s "$y4m" ] || ffmpeg -loglevel error -nostdin -y -i "$FRANCK" \
        -vf "select=between(n\,$start\,$((start + 299)))$vf" -vsync 0 -frames:v 300 \
        -f yuv4mpegpipe -pix_fmt yuv420p "$y4m"
      rm -rf "$OUT/$tag-track" "$OUT/$tag-notrack"
      "$MTC" capture "$y4m" -o "$OUT/$tag-track" --upper-body --quiet --max-people 1 ${TRACK_ARGS:-} >"$OUT/$tag-track.log" 2>&1 ||
        { cat "$OUT/$tag-track.log" >&2; exit 1; }
      "$MTC" capture "$y4m" -o "$OUT/$tag-notrack" --upper-body --no-track --quiet --max-people 1 >"$OUT/$tag-notrack.log" 2>&1 ||
        { cat "$OUT/$tag-notrack.log" >&2; exit 1; }
      size=$FRANCK_SIZE; [ "$b" = f640 ] && size=640x480
      line=$("$EVAL" video "$OUT/$tag-track/joints.csv" "$OUT/$tag-notrack/joints.csv" --size "$size" | grep '^RESULT')
      get() { echo "$line" | sed -n "s/.* $1=\([-0-9.e+]*\).*/\1/p"; }
      pa=$(pct "$(get accel_track)" "$(get accel_notrack)"); ps=$(pct "$(get seen_accel_track)" "$(get seen_accel_notrack)")
      v=$(verdict "$ps"); [ "$(verdict "$pa")" = pass ] || v=FAIL
      name="franck $start–$((start + 299))"; [ "$b" = f640 ] && name="franck 0–299 at 640x480"
      rows+=("$name|all joints $pa %, inside the frame $ps %|$v");;
    *) echo "bars.sh: unknown bar '$b' (s1 s2 s3 f0 f288 f640)" >&2; exit 2;;
  esac
done
echo "== stage 3 accuracy bars${TRACK_ARGS:+ (TRACK_ARGS=$TRACK_ARGS)}:"
for r in "${rows[@]}"; do IFS='|' read -r n m v <<<"$r"; printf "  %-30s %-48s %s\n" "$n" "$m" "$v"; done
